// Synthetic terrains built from height functions: the one builder that tests,
// benchmarks and examples share (planes, ramps, bumps, steps, holes).
#pragma once

#include "sim/terrain.hpp"

#include <functional>

namespace traverse {

// A regular grid of (nx+1) x (ny+1) vertices over [x0, x0+nx*cell] x [y0, y0+ny*cell],
// two triangles per cell. Cells where `present` is false are left out (holes).
TerrainMesh grid_mesh(double x0, double y0, int nx, int ny, double cell_m,
                      const std::function<double(double, double)>& height,
                      const std::function<bool(double, double)>& present = {});

// A plane through the origin rising `slope_rad` towards the compass heading
// `uphill_rad` (CCW from east), as a grid of the given size.
TerrainMesh tilted_plane(double slope_rad, double uphill_rad, double half_size_m, double cell_m);

// Built Terrain (asserts the mesh is valid: these are programmer inputs).
Terrain build_or_die(const TerrainMesh& mesh);

}  // namespace traverse
