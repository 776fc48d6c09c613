// Obstacles on rough ground: every verdict (climbed, or the one stop event)
// must be the same at 0.5, 1, 2 and 5 cm steps, and follow the kinematic
// limit: a wheel rolls onto an edge whose contact lies less than
// kMaxClimbAngle from straight below its centre -- a vertical step up to
// r (1 - cos kMaxClimbAngle) -- and is blocked by anything steeper.
#include "tests/sanitizer_build.hpp"
#include "assets/rover_io.hpp"
#include "sim/rehearsal.hpp"
#include "sim/settle.hpp"
#include "sim/synthetic_terrain.hpp"
#include "tests/scenes.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <functional>
#include <optional>

namespace traverse {
namespace {

// A terrain extruded along y from a profile z(x) given as corners; two
// corners at the same x make a vertical face. Cells of at most 0.1 m.
Terrain profile_terrain(const std::vector<std::pair<double, double>>& corners, double y0 = -3.0, double y1 = 3.0) {
    std::vector<std::pair<double, double>> pts;
    for (size_t k = 0; k + 1 < corners.size(); ++k) {
        const auto [xa, za] = corners[k];
        const auto [xb, zb] = corners[k + 1];
        const int n = std::max(1, int(std::ceil(std::abs(xb - xa) / 0.1)));
        for (int i = 0; i < n; ++i) pts.push_back({xa + (xb - xa) * i / n, za + (zb - za) * i / n});
    }
    pts.push_back(corners.back());
    const int ny = int(std::ceil((y1 - y0) / 0.1));
    TerrainMesh m;
    for (const auto& [x, z] : pts)
        for (int j = 0; j <= ny; ++j) m.vertices_m.emplace_back(x, y0 + (y1 - y0) * j / ny, z);
    const uint32_t w = uint32_t(ny + 1);
    for (uint32_t i = 0; i + 1 < pts.size(); ++i)
        for (uint32_t j = 0; j < uint32_t(ny); ++j) {
            const uint32_t a = i * w + j, b = (i + 1) * w + j;
            m.triangles.push_back({a, b, b + 1});
            m.triangles.push_back({a, b + 1, a + 1});
        }
    return build_or_die(m);
}

struct Verdict {
    bool completed = false;
    std::string stop;     // the stop event's code, "" when completed
    std::string message;
};

Verdict drive(const Terrain& t, double start_x, double yaw_deg, double length, double step_m,
              const RoverModel& rover = builtin_mer()) {
    RehearsalOptions o;
    o.step_m = step_m;
    const Rehearsal r = rehearse(rover, t, {arc_command(length)}, {start_x, 0.0, deg_to_rad(yaw_deg)}, o);
    Verdict v;
    v.completed = r.completed;
    for (const Event& e : r.events)
        if (e.kind == Event::Kind::Stop) {
            v.stop = e.code;
            v.message = e.message;
        }
    return v;
}

struct Obstacle {
    std::string name;
    std::function<Terrain()> terrain;
    double start_x, yaw_deg, length;
    // By the kinematic limit; unset where the suspension, not one wheel,
    // decides (a step between the rover's jam height and the wheel's limit).
    std::optional<bool> climbable;
    std::string stop = "";  // the stop's code where it is known ("drop": the wheel falls in)
};

double limit_height_m() { return builtin_mer().wheel_radius_m * (1.0 - std::cos(kMaxClimbAngleRad)); }

std::vector<Obstacle> obstacles() {
    const double r = builtin_mer().wheel_radius_m;
    std::vector<Obstacle> o;
    for (double h : {0.05, 0.10, 0.12, 0.20}) {
        const std::string n = std::to_string(int(std::lround(h * 100)));
        // Up: a 5 cm step is far below any jam; one higher than a wheel can
        // roll onto stops the front wheels whatever the suspension does.
        std::optional<bool> up;
        if (h <= 0.05) up = true;
        if (h > limit_height_m()) up = false;
        o.push_back({"step up " + n + " cm", [h] { return profile_terrain({{-4, 0}, {1, 0}, {1, h}, {6, h}}); }, -2.0, 0, 5.0,
                     up});
        // Down: the rover drives off the ledge; below a wheel radius it rolls down.
        o.push_back({"step down " + n + " cm", [h] { return profile_terrain({{-4, h}, {1, h}, {1, 0}, {6, 0}}); }, -2.0, 0,
                     5.0, h < r});
    }
    o.push_back({"45-degree face, 20 cm", [] { return profile_terrain({{-4, 0}, {1, 0}, {1.2, 0.2}, {6, 0.2}}); }, -2.0, 0,
                 5.0, true});
    o.push_back({"63-degree face, 20 cm", [] { return profile_terrain({{-4, 0}, {1, 0}, {1.102, 0.2}, {6, 0.2}}); }, -2.0,
                 0, 5.0, true});
    // A ditch 40 cm wide and 20 cm deep with vertical walls: each wheel drops in
    // and must climb out of 20 cm -- more than it can.
    const auto ditch = [] { return profile_terrain({{-4, 0}, {1, 0}, {1, -0.2}, {1.4, -0.2}, {1.4, 0}, {6, 0}}); };
    o.push_back({"ditch 40 cm head-on", ditch, -2.0, 0, 5.0, false, "drop"});
    o.push_back({"ditch 40 cm at 30 degrees", ditch, -2.0, 30, 5.0, false, "drop"});
    // The same ditch in a DEM: a wall spans one cell, 84 degrees at 2 cm
    // cells, 76 at 5 cm. The wheel slides down the wall (its contact never
    // reaches the axle's level) and meets the floor: still a drop, as off a
    // ledge higher than its radius. A 12 cm one (lower than the radius) is
    // rolled down as the vertical one is.
    for (double run : {0.02, 0.05}) {
        const std::string deg = std::to_string(int(std::lround(rad_to_deg(std::atan2(0.2, run)))));
        o.push_back({"ditch 40 cm, " + deg + "-degree walls",
                     [run] { return profile_terrain({{-4, 0}, {1, 0}, {1 + run, -0.2}, {1.4, -0.2}, {1.4 + run, 0}, {6, 0}}); },
                     -2.0, 0, 5.0, false, "drop"});
        o.push_back({"step down 12 cm, " + std::to_string(int(std::lround(rad_to_deg(std::atan2(0.12, run))))) + "-degree wall",
                     [run] { return profile_terrain({{-4, 0.12}, {1, 0.12}, {1 + run, 0}, {6, 0}}); }, -2.0, 0, 5.0, true});
    }
    // A ridge 45 cm tall across the path: no wheel climbs it.
    o.push_back({"ridge 45 cm", [] { return profile_terrain({{-4, 0}, {1, 0}, {1, 0.45}, {1.3, 0.45}, {1.3, 0}, {6, 0}}); },
                 -2.0, 0, 5.0, false});
    // Single rocks under the left wheels only (their track is y = 0.53):
    // 30 cm square blocks on a 2 cm grid. One low enough for any wheel; one
    // higher than a wheel can roll onto (its face is steeper than the limit).
    const auto rock = [](double h) {
        return [h] {
            return build_or_die(grid_mesh(-4, -2, 500, 200, 0.02, [h](double x, double y) {
                return (x > 1.0 && x < 1.3 && std::abs(y - 0.53) < 0.15) ? h : 0.0;
            }));
        };
    };
    o.push_back({"rock 5 cm under the left wheels", rock(0.05), -2.0, 0, 5.0, true});
    o.push_back({"rock 25 cm under the left wheels", rock(0.25), -2.0, 0, 5.0, false});
    // A 20 cm block whose faces span one DEM cell: 84 degrees at 2 cm, 76 at
    // 5 cm. Steeper than 70 degrees and higher than a wheel climbs, it blocks
    // as the vertical one does whatever the cell size. (At 2 cm the wheel had
    // been pressed into the face while the bogie swung back and the chassis
    // tipped, and the drive stopped with a 45 cm fall elsewhere; at 5 cm the
    // wheel slid up the face and then "dropped off a 20 cm ledge".)
    const auto block = [](double cell) {
        return [cell] {
            const int nx = int(std::lround(7.0 / cell)), ny = int(std::lround(4.0 / cell));
            return build_or_die(grid_mesh(-4, -2, nx, ny, cell, [](double x, double y) {
                return (x > 1.0 && x < 1.3 && std::abs(y - 0.53) < 0.15) ? 0.2 : 0.0;
            }));
        };
    };
    // A low step on a 20-degree upslope: its face is steep but 7.5 cm high,
    // measured from its foot on the slope (not from the ground under the
    // wheel, which lies lower).
    const double tan20 = std::tan(deg_to_rad(20.0));
    o.push_back({"step up 7.5 cm on a 20-degree slope",
                 [tan20] {
                     return profile_terrain({{-4, -5 * tan20}, {1, 0}, {1, 0.075}, {6, 0.075 + 5 * tan20}});
                 },
                 -2.0, 0, 5.0, true});
    o.push_back({"block 20 cm, 84-degree faces", block(0.02), -2.0, 0, 5.0, false, "blocked"});
    o.push_back({"block 20 cm, 76-degree faces", block(0.05), -2.0, 0, 5.0, false, "blocked"});
    return o;
}

// A DEM hole (cells without data) across the path: the first wheel over it
// stops the drive with "hole" at every step size, at the hole's edge.
TEST(Obstacles, AHoleInTheTerrainStopsTheDriveAtItsEdgeAtEveryStepSize) {
    const Terrain t = build_or_die(grid_mesh(
        -4, -3, 400, 300, 0.02, [](double, double) { return 0.0; },
        [](double x, double) { return !(x > 1.0 && x < 1.6); }));
    const double front = builtin_mer().wheels[0].centre_rover_m.x(), r = builtin_mer().wheel_radius_m;
    for (double step : {0.005, 0.01, 0.02, 0.05}) {
        RehearsalOptions o;
        o.step_m = step;
        const Rehearsal d = rehearse(builtin_mer(), t, {arc_command(4.0)}, {-2.0, 0.0, 0.0}, o);
        EXPECT_FALSE(d.completed) << step;
        ASSERT_FALSE(d.events.empty());
        EXPECT_EQ(d.events.back().code, "hole") << step << ": " << d.events.back().message;
        // Stopped with the front wheels at the edge, not beyond it by more than a step.
        const double front_x = d.samples.back().state.pose.x_m + front;
        EXPECT_GT(front_x, 1.0 - r - step) << step;
        EXPECT_LT(front_x, 1.0 + step + 1e-9) << step;
    }
}

TEST(Obstacles, EveryVerdictIsTheSameAtEveryStepSizeAndFollowsTheKinematicLimit) {
    for (const Obstacle& ob : obstacles()) {
        const Terrain t = ob.terrain();
        // Under the sanitizers (20-30 times slower) the 5 mm step, half of
        // this test's cost there, is left out; the Release suite drives it.
        std::vector<double> steps = {0.01, 0.02, 0.05};
        if (!testing_build::kSanitizerBuild) steps.insert(steps.begin(), 0.005);
        std::vector<Verdict> v;
        for (double step : steps) v.push_back(drive(t, ob.start_x, ob.yaw_deg, ob.length, step));
        const Verdict& at_1cm = v[testing_build::kSanitizerBuild ? 0 : 1];
        std::printf("[ obstacle ] %-28s %s\n", ob.name.c_str(),
                    at_1cm.completed ? "climbed" : (at_1cm.stop + ": " + at_1cm.message).c_str());
        for (size_t k = 1; k < v.size(); ++k) {
            EXPECT_EQ(v[k].completed, v[0].completed) << ob.name << " at step " << k;
            EXPECT_EQ(v[k].stop, v[0].stop) << ob.name << " at step " << k << ": " << v[k].message;
        }
        if (ob.climbable) { EXPECT_EQ(at_1cm.completed, *ob.climbable) << ob.name << ": " << at_1cm.message; }
        if (!ob.stop.empty()) { EXPECT_EQ(at_1cm.stop, ob.stop) << ob.name << ": " << at_1cm.message; }
    }
}

// A rover whose stiff joints let it rock (bogies +-5 deg, rocker +-8) still
// drops off a ledge higher than a wheel radius, and rolls down a low one:
// rocking onto a wheel is told from a ledge by the ground under the wheel,
// and a wheel coming down further than its radius is a drop either way.
TEST(Obstacles, AStiffRoverRollsDownALowLedgeAndDropsOffAHighOneAtEveryStepSize) {
    const RoverModel stiff = test_scenes::stiff_mer(5.0, 8.0);
    for (const double h : {0.05, 0.20}) {
        const Terrain t = profile_terrain({{-4, h}, {1, h}, {1, 0}, {6, 0}});
        for (const double step : {0.01, 0.02, 0.05}) {
            const Verdict v = drive(t, -2.0, 0, 5.0, step, stiff);
            if (h < stiff.wheel_radius_m) {
                EXPECT_TRUE(v.completed) << h << " m at step " << step << ": " << v.stop << " " << v.message;
            } else {
                EXPECT_EQ(v.stop, "drop") << h << " m at step " << step << ": " << v.message;
            }
        }
    }
}

// A vertical face taller than the axle is met square on, at the axle's
// height, wherever it falls between two rows: the front wheel stops at the
// face, not on top of it. (With the face a few millimetres past a row the
// solver had lifted the wheel onto the face's top edge within one 1.25 mm
// sub-step -- a contact 82 degrees from below, climbable -- and the drive
// went on with the front wheels up a 14 cm step until a middle wheel jammed.)
TEST(Obstacles, AFaceTallerThanTheAxleStopsTheFrontWheelsWhereverItFallsBetweenRows) {
    const RoverModel mer = builtin_mer();
    const double front = mer.wheels[0].centre_rover_m.x(), r = mer.wheel_radius_m;
    for (const double h : {0.13, 0.14}) {
        for (const double offset : {0.0013, 0.0033, 0.0071}) {
            const double face = 1.0 + offset;
            const Terrain t = profile_terrain({{-4, 0}, {face, 0}, {face, h}, {6, h}});
            for (const double step : {0.01, 0.02, 0.05}) {
                RehearsalOptions o;
                o.step_m = step;
                const Rehearsal d = rehearse(mer, t, {arc_command(5.0)}, {-2.0, 0.0, 0.0}, o);
                const std::string what = std::to_string(h) + " m face at x = " + std::to_string(face) + ", step " +
                                         std::to_string(step);
                ASSERT_FALSE(d.events.empty()) << what;
                const Event& stop = d.events.back();
                EXPECT_EQ(stop.code, "blocked") << what << ": " << stop.message;
                // A front wheel (head-on, both meet the face at once).
                EXPECT_TRUE(stop.message.find("wheel lf") != std::string::npos ||
                            stop.message.find("wheel rf") != std::string::npos)
                    << what << ": " << stop.message;
                // Stopped before the face (within a sub-step), still level on the floor.
                const Sample& last = d.samples.back();
                const double front_of_wheel = last.state.pose.x_m + front + r;
                EXPECT_LT(front_of_wheel, face + 1e-6) << what;
                EXPECT_GT(front_of_wheel, face - 0.003) << what;
                EXPECT_NEAR(last.state.z_m, r - mer.wheels[0].centre_rover_m.z() + 0.0, 1e-3) << what;
                EXPECT_NEAR(rad_to_deg(last.state.pitch_rad), 0.0, 0.05) << what;
            }
        }
    }
}

// Turning in place beside a 20 cm block with 84-degree faces sweeps a wheel
// into it: blocked, at every angular step. (It had climbed the face and then
// dropped off it.)
TEST(Obstacles, ATurnIntoASteepBlockIsBlockedAtEveryStep) {
    const Terrain t = build_or_die(grid_mesh(-3, -3, 300, 300, 0.02, [](double x, double y) {
        return (std::abs(x) < 0.1 && std::abs(y + 0.85) < 0.1) ? 0.2 : 0.0;
    }));
    for (const double step_deg : {0.25, 0.5, 2.0}) {
        RehearsalOptions o;
        o.step_rad = deg_to_rad(step_deg);
        const Rehearsal d = rehearse(builtin_mer(), t, {turn_command(-90.0, false)}, {0, 0, 0}, o);
        ASSERT_FALSE(d.events.empty()) << step_deg;
        EXPECT_EQ(d.events.back().code, "blocked") << step_deg << ": " << d.events.back().message;
        EXPECT_NE(d.events.back().message.find("blocked by a 20 cm"), std::string::npos) << d.events.back().message;
    }
}

// A vertical ledge just higher than the wheel's radius is a drop at every
// step size, and one of the radius or lower is rolled down: off the higher
// one the wheel leaves the edge for ground more than a radius below. (At 3 cm
// steps the front wheel had rolled off a 14 cm ledge unnoticed and a middle
// wheel dropped in the next command: the contact is at the axle's level for
// 20 um of driving, which the old rule needed a sub-step to end in.)
TEST(Obstacles, ALedgeJustHigherThanTheRadiusIsADropAtEveryStepSize) {
    const RoverModel mer = builtin_mer();
    for (const double h : {0.125, 0.13, 0.135, 0.14}) {
        const Terrain t = profile_terrain({{-4, h}, {1.0021, h}, {1.0021, 0}, {6, 0}});
        for (const double step : {0.01, 0.02, 0.03, 0.05}) {
            const Verdict v = drive(t, -2.0, 0, 5.0, step, mer);
            const std::string what = std::to_string(h) + " m ledge, step " + std::to_string(step);
            if (h <= mer.wheel_radius_m + 1e-9) {
                EXPECT_TRUE(v.completed) << what << ": " << v.stop << " " << v.message;
            } else {
                EXPECT_EQ(v.stop, "drop") << what << ": " << v.message;
                const std::string ledge = " drops off a " + std::to_string(int(std::lround(100 * h))) + " cm ledge";
                EXPECT_TRUE(v.message.find("wheel lf" + ledge) != std::string::npos ||
                            v.message.find("wheel rf" + ledge) != std::string::npos)  // head-on: either front wheel
                    << what << ": " << v.message;
            }
        }
    }
}

// A DEM with one missing node (2 cm cells: a gap of about 4 cm) under the
// left wheels' track: the front wheel stops at it at every step size. (At
// 5 cm steps it was driven over -- no sub-step ended with a centre over the
// gap -- and the middle wheel stopped there instead.)
TEST(Obstacles, ASmallGapInADemStopsTheFirstWheelOverItAtEveryStepSize) {
    const RoverModel mer = builtin_mer();
    const double track_y = mer.wheels[0].centre_rover_m.y();
    HeightGrid g;
    g.cols = 400;
    g.rows = 200;
    g.x0_m = -4.0;
    g.y0_m = 2.0;
    g.dx_m = 0.02;
    g.dy_m = -0.02;
    g.z_m.assign(size_t(g.cols) * g.rows, 0.0);
    g.valid.assign(g.z_m.size(), 1);
    const int gap_c = int(std::lround((1.0 - g.x0_m) / g.dx_m)), gap_r = int(std::lround((track_y - g.y0_m) / g.dy_m));
    g.valid[size_t(gap_r) * g.cols + gap_c] = 0;
    std::string err;
    const auto t = Terrain::build(g, &err);
    ASSERT_TRUE(t) << err;
    ASSERT_FALSE(t->height_at(1.0, track_y));
    for (const double step : {0.01, 0.02, 0.05}) {
        RehearsalOptions o;
        o.step_m = step;
        const Rehearsal d = rehearse(mer, *t, {arc_command(5.0)}, {-2.0, 0.0, 0.0}, o);
        ASSERT_FALSE(d.events.empty()) << step;
        const Event& stop = d.events.back();
        EXPECT_EQ(stop.code, "hole") << step << ": " << stop.message;
        EXPECT_NE(stop.message.find("wheel lf"), std::string::npos) << step << ": " << stop.message;
        // At the gap (its cells reach 2 cm either side of the node), the wheel's centre not past it.
        EXPECT_NEAR(stop.at_m.x(), 1.0, 0.021) << step;
        const double front_x = d.samples.back().state.pose.x_m + mer.wheels[0].centre_rover_m.x();
        EXPECT_LT(front_x, 1.0) << step;
        EXPECT_GT(front_x, 1.0 - 0.021 - 0.002) << step;
    }
}

// A mesh with a 2 cm square hole (two triangles missing) under the left
// wheels' track: the front wheel stops where its centre reaches the hole at
// every step size. (A mesh's gaps were found only where a sub-step ended
// over them: at 5 cm steps the hole was driven over.)
TEST(Obstacles, ASmallHoleInAMeshStopsTheFirstWheelOverItAtEveryStepSize) {
    const RoverModel mer = builtin_mer();
    const double track_y = mer.wheels[0].centre_rover_m.y();
    // 2 cm cells over x in [-4, 4], y in [-2, 2], with the cell at x in
    // [1.00, 1.02] over the track left out.
    const double cell = 0.02;
    const int nx = 400, ny = 200;
    TerrainMesh m;
    for (int i = 0; i <= nx; ++i)
        for (int j = 0; j <= ny; ++j) m.vertices_m.emplace_back(-4.0 + i * cell, -2.0 + j * cell, 0.0);
    const int hole_i = int(std::lround((1.0 + 4.0) / cell)), hole_j = int(std::floor((track_y + 2.0) / cell));
    for (int i = 0; i < nx; ++i)
        for (int j = 0; j < ny; ++j) {
            if (i == hole_i && j == hole_j) continue;
            const uint32_t a = uint32_t(i * (ny + 1) + j), b = uint32_t((i + 1) * (ny + 1) + j);
            m.triangles.push_back({a, b, b + 1});
            m.triangles.push_back({a, b + 1, a + 1});
        }
    const Terrain t = build_or_die(m);
    ASSERT_FALSE(t.height_at(1.01, track_y));
    ASSERT_TRUE(t.height_at(0.99, track_y));
    for (const double step : {0.005, 0.01, 0.02, 0.05}) {
        RehearsalOptions o;
        o.step_m = step;
        const Rehearsal d = rehearse(mer, t, {arc_command(5.0)}, {-2.0, 0.0, 0.0}, o);
        ASSERT_FALSE(d.events.empty()) << step;
        const Event& stop = d.events.back();
        EXPECT_EQ(stop.code, "hole") << step << ": " << stop.message;
        EXPECT_NE(stop.message.find("wheel lf"), std::string::npos) << step << ": " << stop.message;
        EXPECT_NE(stop.message.find("over a hole"), std::string::npos) << step << ": " << stop.message;
        EXPECT_GE(stop.at_m.x(), 1.0 - 1e-6) << step;
        EXPECT_LE(stop.at_m.x(), 1.02 + 1e-6) << step;
        // The wheel's centre has come to the hole's edge, not past it by
        // more than the narrowest gap that counts as one (1 mm: less is a
        // crack between triangles).
        const double front_x = wheel_centres(mer, d.samples.back().state)[0].x();
        EXPECT_LT(front_x, 1.0 + 1e-3 + 1e-6) << step;
        EXPECT_GT(front_x, 1.0 - 0.001) << step;
    }
    // Two sheets that meet edge to edge, or leave a 0.3 mm crack between
    // them (an unwelded seam), are no hole for a wheel, at any step.
    for (const double crack : {0.0, 0.0003}) {
        TerrainMesh two;
        for (const double x0 : {-4.0, 1.0 + crack}) {
            const uint32_t b = uint32_t(two.vertices_m.size());
            const double x1 = x0 < 0 ? 1.0 : 6.0;
            two.vertices_m.emplace_back(x0, -2.0, 0.0);
            two.vertices_m.emplace_back(x1, -2.0, 0.0);
            two.vertices_m.emplace_back(x1, 2.0, 0.0);
            two.vertices_m.emplace_back(x0, 2.0, 0.0);
            two.triangles.push_back({b, b + 1, b + 2});
            two.triangles.push_back({b, b + 2, b + 3});
        }
        const Terrain joined = build_or_die(two);
        for (const double step : {0.0071, 0.01, 0.0137, 0.05}) {
            RehearsalOptions o;
            o.step_m = step;
            const Rehearsal d = rehearse(mer, joined, {arc_command(5.0)}, {-2.0, 0.0, 0.0}, o);
            EXPECT_TRUE(d.completed) << crack << " m crack, step " << step << ": "
                                     << (d.events.empty() ? "" : d.events.back().message);
        }
    }
}

// A drop's size is in metres once it is a metre or more, and one of tens of
// metres (a DEM's undeclared -9999 cells read as heights) says what it most
// likely is: "drops off a 277119 cm ledge" helped no one.
TEST(Obstacles, ALedgeOfMetresIsGivenInMetresAndAnAbsurdOneIsCalledLikelyNoData) {
    const Verdict two = drive(profile_terrain({{-4, 2.0}, {1, 2.0}, {1, 0}, {6, 0}}), -2.0, 0, 5.0, 0.01);
    ASSERT_EQ(two.stop, "drop") << two.message;
    EXPECT_NE(two.message.find("drops off a 2.00 m ledge"), std::string::npos) << two.message;
    EXPECT_EQ(two.message.find("no-data"), std::string::npos) << two.message;
    const Verdict deep = drive(profile_terrain({{-4, 0}, {1, 0}, {1, -120.0}, {6, -120.0}}), -2.0, 0, 5.0, 0.01);
    ASSERT_EQ(deep.stop, "drop") << deep.message;
    EXPECT_NE(deep.message.find("drops off a 120 m ledge"), std::string::npos) << deep.message;
    EXPECT_NE(deep.message.find("no-data value"), std::string::npos) << deep.message;
}

// Under an overhang the highest surface over the wheel is the ledge above
// it, not the ground it stands on: the stop still gives the obstacle's real
// height (ground 0 up to a ledge top at 50 cm; it read "a 0 cm step").
TEST(Obstacles, ABlockByAnOverhangingLedgeGivesItsRealHeight) {
    const Terrain t = profile_terrain({{-4, 0}, {2, 0}, {2, 0.4}, {1.8, 0.4}, {1.8, 0.5}, {6, 0.5}});
    const Verdict v = drive(t, -2.0, 0, 5.0, 0.01);
    EXPECT_FALSE(v.completed);
    ASSERT_EQ(v.stop, "blocked") << v.message;
    EXPECT_NE(v.message.find("blocked by a 50 cm step"), std::string::npos) << v.message;
}

}  // namespace
}  // namespace traverse
