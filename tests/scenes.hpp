// Scenes that several test files drive over.
#pragma once

#include "assets/rover_io.hpp"
#include "sim/synthetic_terrain.hpp"
#include "sim/zones.hpp"

#include <cmath>
#include <filesystem>
#include <string>

namespace traverse::test_scenes {

#ifdef TRAVERSE_SHARED_DIR
// The third-party test data beside the repository (../shared/data).
inline const std::filesystem::path kSharedData = std::filesystem::path(TRAVERSE_SHARED_DIR) / "data";
#endif

// Level ground at z = 0, 12 m square round the origin in 0.5 m cells (made once).
inline const Terrain& flat() {
    static const Terrain t = build_or_die(tilted_plane(0.0, 0.0, 12.0, 0.5));
    return t;
}

// The zone [x0, x1] x [y0, y1] called `name`.
inline Zone box(const std::string& name, double x0, double y0, double x1, double y1) {
    Zone z;
    z.name = name;
    z.parts.push_back({{Vec2(x0, y0), Vec2(x1, y0), Vec2(x1, y1), Vec2(x0, y1)}, {}});
    update_bounds(z);
    return z;
}

// Undulating ground: bumps up to 10 cm high, 1.2-2 m apart, slopes up to
// about 22 degrees, no edges.
inline double undulating_height(double x, double y) {
    return 0.06 * std::sin(3.1 * x) * std::cos(2.3 * y) + 0.04 * std::sin(5.3 * y + x);
}

// That ground as a mesh of 0.04 m cells, n a side, from (x0, y0).
inline Terrain undulating_ground(double x0, double y0, int n) {
    return build_or_die(grid_mesh(x0, y0, n, n, 0.04, undulating_height));
}

// The MER with its bogies held to +-bogie_deg (and the rocker to +-rocker_deg,
// its own +-25 by default): on such ground wheels lift and joints sit at limits.
inline RoverModel stiff_mer(double bogie_deg, double rocker_deg = 25.0) {
    RoverModel m = builtin_mer();
    m.bogie_min_rad = deg_to_rad(-bogie_deg);
    m.bogie_max_rad = deg_to_rad(bogie_deg);
    m.rocker_min_rad = deg_to_rad(-rocker_deg);
    m.rocker_max_rad = deg_to_rad(rocker_deg);
    return m;
}

// A keep-in corridor "lane": |y| <= 1 from x = -1 to 5, as zones GeoJSON.
inline constexpr const char* kLaneGeojson =
    R"({"type": "FeatureCollection", "features": [{"type": "Feature", "properties": {"name": "lane"},)"
    R"( "geometry": {"type": "Polygon", "coordinates": [[[-1, -1], [5, -1], [5, 1], [-1, 1], [-1, -1]]]}}]})";

}  // namespace traverse::test_scenes
