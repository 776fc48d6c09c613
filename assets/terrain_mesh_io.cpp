// Mesh terrains: the one safe import (assets/mesh_import.hpp: pre-checks,
// limits, assimp in a child process), y-up formats turned to z-up, and the
// binary cache of the merged triangles (assets/terrain_cache.hpp) so only
// the first open of a file pays for assimp's parse.
#include "assets/mesh_import.hpp"
#include "assets/terrain_cache.hpp"
#include "assets/terrain_detail.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>

namespace traverse::terrain_detail {

namespace {

// Part of the cache key: bump when the import's output for the same bytes
// changes (a new pre-check, another merge, other assimp flags). Bit 0: y-up
// formats turned to z-up. Version 2: cached warnings hold the file's own
// path as a placeholder.
constexpr uint64_t kReaderVersion = 4;  // 3: meshes far from the origin refused; 4: OBJ faces of < 3 vertices refused
constexpr uint64_t kReaderOptions = (kReaderVersion << 8) | 1;

// A warning names the file it was read from (assimp's "Unable to locate
// ... /site/terrain.mtl"): the cache is keyed by content, so another file of
// the same bytes must see its own path. The path without its extension is
// kept as a placeholder.
constexpr const char* kPathMark = "\x01path\x01";
std::string replace_all(std::string s, const std::string& from, const std::string& to) {
    if (from.empty()) return s;
    for (size_t i = 0; (i = s.find(from, i)) != std::string::npos; i += to.size()) s.replace(i, from.size(), to);
    return s;
}
std::string path_stem(const std::string& path) { return std::filesystem::path(path).replace_extension().string(); }
// Written to the cache: only a stem with a folder in it is replaced (a bare
// "t" would match every "t" of every message).
std::string stem_to_mark(const std::string& path) {
    const std::string stem = path_stem(path);
    return stem.find('/') == std::string::npos ? std::string() : stem;
}

}  // namespace

Loaded<TerrainMesh> load_mesh_terrain(const std::string& path, const TerrainLimits& limits,
                                      const TerrainCacheOptions& cache) {
    const std::string dir = terrain_cache_directory(cache);
    std::optional<TerrainCacheKey> key;
    if (!dir.empty()) key = terrain_cache_key(path, kReaderOptions);
    const std::string entry = key ? terrain_cache_file(dir, *key) : std::string();
    if (key) {
        if (std::optional<CachedTerrain> hit = read_terrain_cache(entry, *key, limits)) {
            Loaded<TerrainMesh> out;
            for (std::string& w : hit->warnings) out.warnings.push_back(diag(path, replace_all(std::move(w), kPathMark, path_stem(path))));
            out.value = std::move(hit->mesh);
            return out;
        }
    }
    MeshImportOptions opt;
    opt.y_up_to_z_up = true;
    opt.max_memory_bytes = limits.max_memory_bytes;
    Loaded<ImportedMesh> im = import_mesh(path, opt);
    Loaded<TerrainMesh> out;
    out.errors = std::move(im.errors);
    out.warnings = std::move(im.warnings);
    if (!im.ok()) return out;
    // assimp reads coordinates in single precision (7 digits): far from the
    // origin (UTM-sized x-y) it rounds vertices by centimetres to metres,
    // which would reshape the terrain without a word. Refuse that; warn
    // where the rounding passes a millimetre.
    {
        Vec3 big = Vec3::Zero();
        for (const Vec3& v : im.value->vertices_m) big = big.cwiseMax(v.cwiseAbs());
        const char* axis = "xyz";
        int worst = 0;
        for (int k = 1; k < 3; ++k)
            if (big[k] > big[worst]) worst = k;
        // The spacing of floats at that magnitude.
        const double rounding = big[worst] > 0 ? std::ldexp(1.0, std::ilogb(big[worst]) - 23) : 0.0;
        if (rounding > 0.001) {
            char buf[400];
            std::snprintf(buf, sizeof buf,
                          "the mesh's coordinates reach |%c| = %.0f m, where the mesh reader (assimp, single "
                          "precision) rounds them to %.3g m%s. Move the mesh to a local origin (subtract a point near "
                          "its centre from every vertex), or give the terrain as a GeoTIFF or PNG16 DEM (read in double)",
                          axis[worst], big[worst], rounding,
                          rounding > 0.01 ? ": the terrain would be reshaped" : "");
            if (rounding > 0.01) {
                out.errors.push_back(diag(path, buf));
                return out;
            }
            out.warnings.push_back(diag(path, buf));
        }
    }
    TerrainMesh mesh;
    mesh.vertices_m = std::move(im.value->vertices_m);
    mesh.triangles = std::move(im.value->triangles);
    if (key) {
        // Only a file read cleanly enough to index is worth keeping; a
        // failure to write is ignored (the next open reads the file again).
        CachedTerrain c;
        for (const Diagnostic& d : out.warnings) c.warnings.push_back(replace_all(d.message, stem_to_mark(path), kPathMark));
        c.mesh = std::move(mesh);
        write_terrain_cache(entry, *key, c);
        mesh = std::move(c.mesh);
    }
    out.value = std::move(mesh);
    return out;
}

}  // namespace traverse::terrain_detail
