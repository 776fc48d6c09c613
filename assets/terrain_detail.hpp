// Internal to the terrain readers (terrain_io.cpp dispatches to
// terrain_mesh_io.cpp, terrain_dem_io.cpp and terrain_geotiff_io.cpp): the
// file and size checks they share, the check both DEM formats make of
// their grid, and each format's entry point. Not part of the assets API.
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

bool ends_with(const std::string& s, const std::string& suffix);
std::string with_commas(uint64_t n);

// Existence, kind and size (at most 2 GiB) of an input file; empty when fine.
std::string check_input_file(const std::string& path);
// Refuses a terrain whose estimated footprint passes the budget; empty when fine.
std::string check_memory(uint64_t bytes, const TerrainLimits& limits, const std::string& what);

// Refuses grids whose side or triangle count passes the limits; empty when fine.
std::string check_grid_size(uint64_t cols, uint64_t rows);
// A raster's cells are the nodes of a HeightGrid (sim/terrain.hpp: a cell is
// a vertex at its centre; holes stay holes). Refuses a grid with no triangle.
std::string check_grid_has_triangles(const HeightGrid& g);

// The readers, one per format.
Loaded<TerrainMesh> load_mesh_terrain(const std::string& path, const TerrainLimits& limits,
                                      const TerrainCacheOptions& cache);
Loaded<HeightGrid> load_dem_descriptor(const std::string& path, const TerrainLimits& limits);
Loaded<HeightGrid> load_geotiff(const std::string& path, const TerrainLimits& limits);

}  // namespace traverse::terrain_detail
