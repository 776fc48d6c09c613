// Internal to the terrain readers (terrain_io.cpp dispatches to
// terrain_mesh_io.cpp, terrain_dem_io.cpp and terrain_geotiff_io.cpp): the
// file and size checks they share, the raster grid both DEM formats
// triangulate, and each format's entry point. Not part of the assets API.
#pragma once

#include "assets/terrain_io.hpp"

#include <cstdint>
#include <string>
#include <vector>

namespace traverse::terrain_detail {

inline constexpr int kMaxDemSide = 30'000;                 // pixels per side
inline constexpr uint64_t kMaxDemTriangles = 100'000'000;

Diagnostic diag(const std::string& file, std::string message);

template <typename T>
Loaded<T> failure(const std::string& file, std::string message) {
    Loaded<T> out;
    out.errors.push_back(diag(file, std::move(message)));
    return out;
}

std::string lower(std::string s);
bool ends_with(const std::string& s, const std::string& suffix);
std::string with_commas(uint64_t n);

// Existence, kind and size (at most 2 GiB) of an input file; empty when fine.
std::string check_input_file(const std::string& path);
// Refuses a terrain whose estimated footprint passes the budget; empty when fine.
std::string check_memory(uint64_t bytes, const TerrainLimits& limits, const std::string& what);

// A raster of heights with cell-centre coordinates
// x(c) = x0_m + c * dx_m, y(r) = y0_m + r * dy_m (row 0 first in memory).
struct HeightGrid {
    int cols = 0;
    int rows = 0;
    double x0_m = 0.0, y0_m = 0.0;
    double dx_m = 1.0, dy_m = -1.0;
    std::vector<double> z_m;     // cols * rows, row-major
    std::vector<uint8_t> valid;  // 1 = height present, 0 = missing
};

// Refuses grids whose side or triangle count passes the limits; empty when fine.
std::string check_grid_size(uint64_t cols, uint64_t rows);
// A cell is a vertex at its centre; a quad of four valid cells gives two
// triangles, three give one, a missing cell touches none (holes stay holes).
TerrainMesh triangulate_grid(const HeightGrid& g);

// The readers, one per format.
Loaded<TerrainMesh> load_mesh_terrain(const std::string& path, const TerrainLimits& limits,
                                      const TerrainCacheOptions& cache);
Loaded<TerrainMesh> load_dem_descriptor(const std::string& path, const TerrainLimits& limits);
Loaded<TerrainMesh> load_geotiff(const std::string& path, const TerrainLimits& limits);

}  // namespace traverse::terrain_detail
