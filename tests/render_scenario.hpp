// A small known drive for the render tests and benchmark: rolling synthetic
// terrain, an ARC east, a TURN left and an ARC north, one square keep-out zone.
#pragma once

#include "assets/rover_io.hpp"
#include "render/scene.hpp"
#include "sim/rehearsal.hpp"
#include "sim/synthetic_terrain.hpp"

#include <cmath>
#include <limits>

namespace traverse::render_test {

// Rolling hills; `cells` per side over [-half, half].
inline Terrain hills(double half_m = 8.0, int cells = 64) {
    const double cell = 2.0 * half_m / cells;
    return build_or_die(grid_mesh(-half_m, -half_m, cells, cells, cell, [](double x, double y) {
        return 0.25 * std::sin(0.7 * x) * std::cos(0.5 * y) + 0.04 * x + 0.15 * std::sin(1.9 * x + 1.3 * y);
    }));
}

inline std::vector<Command> drive() {
    Command a;
    a.kind = Command::Kind::Arc;
    a.length_m = 5.0;
    Command t;
    t.kind = Command::Kind::Turn;
    t.turn_rad = deg_to_rad(90.0);
    Command b = a;
    b.length_m = 4.0;
    return {a, t, b};
}

inline Pose2 start() { return {-3.0, -2.0, 0.0}; }

// A square west of the second leg's end.
inline std::vector<Zone> keepout() {
    Zone z;
    z.name = "rock field";
    z.parts.push_back({{Vec2(-1.5, 0.5), Vec2(0.0, 0.5), Vec2(0.0, 2.5), Vec2(-1.5, 2.5)}, {}});
    update_bounds(z);
    return {z};
}

struct Fixture {
    Terrain terrain;
    RoverModel rover = builtin_mer();
    std::vector<Zone> zones = keepout();
    Rehearsal rehearsal;
    explicit Fixture(Terrain t) : terrain(std::move(t)) {
        RehearsalOptions o;
        o.keepout = &zones;
        rehearsal = rehearse(rover, terrain, drive(), start(), o);
    }
    Scene scene(const SceneOptions& so) const {
        SceneInputs in;
        in.terrain = &terrain;
        in.rover = &rover;
        in.keepout = &zones;
        in.drives.push_back({&rehearsal, "no slip"});
        return build_scene(in, so);
    }
};

// The fixture on the default hills, made once for the test binary.
inline const Fixture& hills_fixture() {
    static const Fixture f(hills());
    return f;
}

}  // namespace traverse::render_test
