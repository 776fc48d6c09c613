#include "sim/synthetic_terrain.hpp"

#include <cassert>
#include <cmath>
#include <cstdio>
#include <cstdlib>

namespace traverse {

TerrainMesh grid_mesh(double x0, double y0, int nx, int ny, double cell_m,
                      const std::function<double(double, double)>& height,
                      const std::function<bool(double, double)>& present) {
    TerrainMesh m;
    m.vertices_m.reserve(size_t(nx + 1) * (ny + 1));
    for (int j = 0; j <= ny; ++j)
        for (int i = 0; i <= nx; ++i) {
            const double x = x0 + i * cell_m, y = y0 + j * cell_m;
            m.vertices_m.emplace_back(x, y, height(x, y));
        }
    m.triangles.reserve(size_t(nx) * ny * 2);
    for (int j = 0; j < ny; ++j)
        for (int i = 0; i < nx; ++i) {
            if (present && !present(x0 + (i + 0.5) * cell_m, y0 + (j + 0.5) * cell_m)) continue;
            const auto v = [&](int a, int b) { return uint32_t(b * (nx + 1) + a); };
            m.triangles.push_back({v(i, j), v(i + 1, j), v(i + 1, j + 1)});
            m.triangles.push_back({v(i, j), v(i + 1, j + 1), v(i, j + 1)});
        }
    return m;
}

TerrainMesh tilted_plane(double slope_rad, double uphill_rad, double half_size_m, double cell_m) {
    const double t = std::tan(slope_rad), c = std::cos(uphill_rad), s = std::sin(uphill_rad);
    const int n = int(std::ceil(2 * half_size_m / cell_m));
    return grid_mesh(-half_size_m, -half_size_m, n, n, cell_m,
                     [=](double x, double y) { return t * (c * x + s * y); });
}

Terrain build_or_die(const TerrainMesh& mesh) {
    std::string error;
    auto t = Terrain::build(mesh, &error);
    if (!t) {
        std::fprintf(stderr, "synthetic terrain invalid: %s\n", error.c_str());
        std::abort();
    }
    return std::move(*t);
}

}  // namespace traverse
