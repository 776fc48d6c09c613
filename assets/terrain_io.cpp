// Terrain readers: the dispatch by file name and what the formats share.
// Three sources end in the same TerrainMesh (double vertices, site frame, z up):
//
// - meshes through assimp (terrain_mesh_io.cpp, on the one safe import of
//   assets/mesh_import.hpp, with the binary cache of assets/terrain_cache.hpp);
// - the PNG16 DEM descriptor (terrain_dem_io.cpp, nlohmann::json + stb_image),
//   which also holds the grid triangulation both raster formats use;
// - GeoTIFF DEMs through the GDAL C API (terrain_geotiff_io.cpp).
#include "assets/terrain_io.hpp"

#include "assets/json_util.hpp"
#include "assets/terrain_detail.hpp"

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <fstream>
#include <new>

namespace traverse {

namespace terrain_detail {

namespace fs = std::filesystem;

constexpr uintmax_t kMaxFileBytes = uintmax_t(2) << 30;  // 2 GiB

Diagnostic diag(const std::string& file, std::string message) {
    Diagnostic d;
    d.file = file;
    d.message = std::move(message);
    return d;
}

bool ends_with(const std::string& s, const std::string& suffix) {
    return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

std::string with_commas(uint64_t n) {
    const std::string digits = std::to_string(n);
    std::string s;
    for (size_t i = 0; i < digits.size(); ++i) {
        if (i > 0 && (digits.size() - i) % 3 == 0) s += ',';
        s += digits[i];
    }
    return s;
}

std::string check_input_file(const std::string& path) {
    std::error_code ec;
    const fs::file_status st = fs::status(path, ec);
    if (ec || !fs::exists(st)) return "file not found";
    if (fs::is_directory(st)) return "is a directory, not a terrain file";
    const uintmax_t size = fs::file_size(path, ec);
    if (ec) return "cannot read the file size: " + ec.message();
    if (size > kMaxFileBytes)
        return "file is " + with_commas(size) +
               " bytes; terrain files over 2 GiB are refused (decimate or tile the terrain)";
    return {};
}

std::string check_memory(uint64_t bytes, const TerrainLimits& limits, const std::string& what) {
    if (bytes <= limits.max_memory_bytes) return {};
    return what + " would need about " + with_commas(bytes >> 20) + " MiB to load and index; the limit is " +
           with_commas(limits.max_memory_bytes >> 20) + " MiB (resample, crop, decimate or tile the terrain)";
}

}  // namespace terrain_detail

using namespace terrain_detail;

uint64_t estimate_dem_bytes(uint64_t cols, uint64_t rows) {
    // Per cell: decoded pixel 2, height 8, valid flag 1 (the reader's
    // HeightGrid), the terrain's float height 4 and height range 8, and 1 of
    // slack (measured: 23.4 bytes a cell at the peak of an 8M-triangle open).
    constexpr uint64_t kPerCell = 2 + 8 + 1 + 4 + 8 + 1;
    return cols * rows * kPerCell;
}

uint64_t estimate_mesh_bytes(uint64_t vertices, uint64_t triangles) {
    // Per vertex: double + float copies. Per triangle: TerrainMesh indices 12,
    // Terrain indices 12, corners 36, bounding sphere 16, planes 64, about
    // three grid entries 12, and the importer's own face copy ~16.
    constexpr uint64_t kPerVertex = 24 + 12;
    constexpr uint64_t kPerTriangle = 12 + 12 + 36 + 16 + 64 + 12 + 16;
    return vertices * kPerVertex + triangles * kPerTriangle;
}

namespace {

// The first bytes of a file ("" when it cannot be read).
std::string file_head(const std::string& path, size_t n) {
    std::ifstream f(path, std::ios::binary);
    std::string head(n, '\0');
    f.read(head.data(), std::streamsize(n));
    head.resize(size_t(std::max<std::streamsize>(f.gcount(), 0)));
    return head;
}

// A TIFF by its magic number (classic or BigTIFF, either byte order), whatever
// its name: a GeoTIFF saved as .gtiff or .dem is still one.
bool has_tiff_magic(const std::string& path) {
    const std::string h = file_head(path, 4);
    return h == std::string("II*\0", 4) || h == std::string("MM\0*", 4) || h == std::string("II+\0", 4) ||
           h == std::string("MM\0+", 4);
}

bool is_dem_file(const std::string& path) {
    const std::string lp = ascii_lower(path);
    return ends_with(lp, ".dem.json") || ends_with(lp, ".tif") || ends_with(lp, ".tiff") || has_tiff_magic(path);
}

// A raster DEM in a format other than GeoTIFF (planetary DTMs ship as ISIS3
// cubes and PDS images): named, with the conversion, rather than assimp's
// "no suitable reader".
std::string raster_problem(const std::string& path) {
    const std::string lp = ascii_lower(path);
    const std::string head = file_head(path, 4096);
    const char* what = nullptr;
    // Only labels that open the file: a mesh may name its ISIS or PDS source in a comment.
    const size_t text = head.find_first_not_of(" \t\r\n");
    const std::string lead = text == std::string::npos ? std::string() : head.substr(text, 200);
    const bool xml_label = ends_with(lp, ".xml") || ends_with(lp, ".lblx");
    if (lead.rfind("Object = IsisCube", 0) == 0 || lead.rfind("Object=IsisCube", 0) == 0) what = "an ISIS3 cube";
    else if (head.rfind("PDS_VERSION_ID", 0) == 0 || head.rfind("ODL_VERSION_ID", 0) == 0) what = "a PDS3 image or label";
    else if (xml_label && (head.find("Product_Observational") != std::string::npos ||
                           head.find("pds.nasa.gov/pds4") != std::string::npos))
        what = "a PDS4 product label";
    else if (head.rfind("ENVI", 0) == 0) what = "an ENVI header";
    else if (ascii_lower(head.substr(0, 5)) == "ncols") what = "an Esri ASCII grid";
    else if (head.rfind("<VRTDataset", 0) == 0) what = "a GDAL virtual raster";
    else if (head.size() >= 12 && head.compare(4, 8, "jP  \r\n\x87\n") == 0) what = "a JPEG 2000 image";
    else if (ends_with(lp, ".cub")) what = "an ISIS3 cube";
    else if (ends_with(lp, ".img") || ends_with(lp, ".lbl")) what = "a PDS3 or ENVI raster";
    if (!what) return {};
    return std::string("looks like ") + what +
           " (a raster DEM), which this tool does not read: convert it to a GeoTIFF, e.g. `gdal_translate -of GTiff " +
           std::filesystem::path(path).filename().string() + " dem.tif` (GDAL reads it), and give the .tif as the terrain";
}

// An image given as the terrain: its heights need the descriptor that says
// where it lies and how high (assimp would say only "no suitable reader").
std::string image_problem(const std::string& path) {
    const std::string lp = ascii_lower(path);
    for (const char* ext : {".png", ".pgm", ".jpg", ".jpeg", ".bmp", ".gif"})
        if (ends_with(lp, ext))
            return "is an image, not a terrain: a height image needs a DEM descriptor (a *.dem.json naming it, "
                   "with cell_m, origin and z_range; formats.md \"DEM descriptor\") given as the terrain instead, "
                   "or use a GeoTIFF DEM";
    if (!is_dem_file(path)) return raster_problem(path);
    return {};
}

// A reader's outcome moved into another Loaded, its value left behind.
template <typename T, typename U>
Loaded<T> diagnostics_of(Loaded<U>& from) {
    Loaded<T> out;
    out.errors = std::move(from.errors);
    out.warnings = std::move(from.warnings);
    return out;
}

// Runs a reader, turning what it throws into an error naming the file.
template <typename T, typename F>
Loaded<T> guarded(const std::string& path, F&& read) {
    try {
        return read();
    } catch (const std::bad_alloc&) {
        return failure<T>(path, "out of memory while reading the terrain");
    } catch (const std::exception& e) {
        return failure<T>(path, std::string("cannot read the terrain: ") + e.what());
    }
}

Loaded<HeightGrid> load_height_grid(const std::string& path, const TerrainLimits& limits) {
    return ends_with(ascii_lower(path), ".dem.json") ? load_dem_descriptor(path, limits) : load_geotiff(path, limits);
}

}  // namespace

Loaded<TerrainMesh> load_terrain_mesh(const std::string& path, const TerrainLimits& limits,
                                      const TerrainCacheOptions& cache) {
    if (const std::string problem = check_input_file(path); !problem.empty())
        return failure<TerrainMesh>(path, problem);
    if (const std::string problem = image_problem(path); !problem.empty()) return failure<TerrainMesh>(path, problem);
    return guarded<TerrainMesh>(path, [&]() -> Loaded<TerrainMesh> {
        if (!is_dem_file(path)) return load_mesh_terrain(path, limits, cache);
        Loaded<HeightGrid> grid = load_height_grid(path, limits);
        Loaded<TerrainMesh> out = diagnostics_of<TerrainMesh>(grid);
        if (!out.errors.empty() || !grid.value) return out;
        // As a mesh the grid costs what a mesh costs.
        const HeightGrid& g = *grid.value;
        const uint64_t cells = uint64_t(g.cols) * uint64_t(g.rows);
        if (const std::string problem = check_memory(estimate_mesh_bytes(cells, 2 * cells), limits,
                                                     "the " + std::to_string(g.cols) + " x " + std::to_string(g.rows) +
                                                         " DEM as a mesh");
            !problem.empty())
            return failure<TerrainMesh>(path, problem);
        out.value = triangulate(g);
        return out;
    });
}

Loaded<Terrain> load_terrain(const std::string& path, const TerrainLimits& limits, const TerrainCacheOptions& cache) {
    if (const std::string problem = check_input_file(path); !problem.empty()) return failure<Terrain>(path, problem);
    if (const std::string problem = image_problem(path); !problem.empty()) return failure<Terrain>(path, problem);
    return guarded<Terrain>(path, [&]() -> Loaded<Terrain> {
        // A DEM stays a height grid (sim/terrain.hpp): a few bytes a cell.
        std::string error;
        std::optional<Terrain> terrain;
        Loaded<Terrain> out;
        if (is_dem_file(path)) {
            Loaded<HeightGrid> grid = load_height_grid(path, limits);
            out = diagnostics_of<Terrain>(grid);
            // Every reader gives a value or at least one error (the fuzz targets check it).
            if (!out.errors.empty() || !grid.value) return out;
            terrain = Terrain::build(*grid.value, &error);
        } else {
            Loaded<TerrainMesh> mesh = load_mesh_terrain(path, limits, cache);
            out = diagnostics_of<Terrain>(mesh);
            if (!out.errors.empty() || !mesh.value) return out;
            terrain = Terrain::build(*mesh.value, &error);
        }
        if (!terrain) {
            out.errors.push_back(diag(path, error.empty() ? std::string("cannot build the terrain index") : error));
            return out;
        }
        out.value = std::move(*terrain);
        return out;
    });
}

}  // namespace traverse
