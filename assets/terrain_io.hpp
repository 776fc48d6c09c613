// Terrain readers: meshes through assimp (OBJ, PLY, STL, glTF/GLB, Collada,
// ...), the PNG16 DEM descriptor (*.dem.json) and GeoTIFF DEMs through GDAL.
// All return site-frame metres, z up. A mesh terrain's triangles are kept in
// a binary cache keyed by the file's content (assets/terrain_cache.hpp), so
// only its first open pays for assimp's parse.
#pragma once

#include "assets/diagnostics.hpp"
#include "sim/terrain.hpp"

#include <cstdint>
#include <string>

namespace traverse {

// What a terrain may cost. The memory estimate covers the reader's buffers
// and the Terrain built from them: about 24 bytes per DEM cell (a DEM is kept
// as a height grid), 170 per mesh triangle (a TerrainMesh and the index built
// from it); a terrain over the budget is refused before it is decoded (DEMs)
// or before it is merged and indexed (meshes).
struct TerrainLimits {
    uint64_t max_memory_bytes = uint64_t(8) << 30;  // 8 GiB: ~50M mesh triangles; DEMs stop at their side limit first
};

// The mesh-terrain cache. `directory` empty = the standard place:
// $TRAVERSE_CACHE_DIR, else $XDG_CACHE_HOME/traverse, else ~/.cache/traverse;
// TRAVERSE_CACHE=off in the environment turns it off. A cache that cannot be
// read or written is ignored: it never makes a load fail.
struct TerrainCacheOptions {
    bool enabled = true;
    std::string directory;
};

// Estimated peak bytes to load and index a DEM of cols x rows cells, or a
// mesh of the given vertex and triangle counts.
uint64_t estimate_dem_bytes(uint64_t cols, uint64_t rows);
uint64_t estimate_mesh_bytes(uint64_t vertices, uint64_t triangles);

// Picks the reader by the file name: *.dem.json -> DEM descriptor,
// *.tif/*.tiff -> GeoTIFF, anything else -> a mesh through assimp
// (assets/mesh_import.hpp: pre-checks, then assimp in a child process).
Loaded<TerrainMesh> load_terrain_mesh(const std::string& path, const TerrainLimits& limits = {},
                                      const TerrainCacheOptions& cache = {});
// The terrain: a DEM as its height grid, a mesh through load_terrain_mesh and
// Terrain::build (the spatial index). load_terrain_mesh triangulates a DEM
// (sim/terrain.hpp triangulate()) for callers that need its triangles.
Loaded<Terrain> load_terrain(const std::string& path, const TerrainLimits& limits = {},
                             const TerrainCacheOptions& cache = {});

}  // namespace traverse
