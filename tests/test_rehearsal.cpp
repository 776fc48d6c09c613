// Driving laws: ARCs end on their circle, TURNs undo each other, a ramp is
// covered along its surface, refinement converges, runs are deterministic.
#include "assets/rover_io.hpp"
#include "sim/rehearsal.hpp"
#include "sim/synthetic_terrain.hpp"
#include "tests/sanitizer_build.hpp"
#include "tests/scenes.hpp"

#include <gtest/gtest.h>

#include <bit>
#include <cstring>
#include <functional>
#include <map>

using namespace traverse;
using test_scenes::flat;

namespace {

Command arc(double length, double radius = std::numeric_limits<double>::infinity()) { return arc_command(length, radius); }
Command turn_by(double deg) { return turn_command(deg, false); }

uint64_t hash_samples(const Rehearsal& r) {
    uint64_t h = 1469598103934665603ull;
    auto mix = [&](double v) {
        uint64_t b;
        std::memcpy(&b, &v, sizeof b);
        h = (h ^ b) * 1099511628211ull;
    };
    for (const Sample& s : r.samples) {
        mix(s.state.pose.x_m);
        mix(s.state.pose.y_m);
        mix(s.state.pose.yaw_rad);
        mix(s.state.z_m);
        mix(s.state.roll_rad);
        mix(s.state.pitch_rad);
        mix(s.state.rocker_rad);
        mix(s.state.bogie_left_rad);
        mix(s.state.bogie_right_rad);
    }
    return h;
}

}  // namespace

TEST(Rehearsal, ArcOnFlatGroundEndsOnItsCircle) {
    const RoverModel m = builtin_mer();
    for (double R : {2.0, -3.5, 8.0}) {
        const double L = 4.0;
        const Pose2 start{1.0, -2.0, deg_to_rad(30.0)};
        const Rehearsal r = rehearse(m, flat(), {arc(L, R)}, start);
        ASSERT_TRUE(r.completed);
        const Pose2 end = r.samples.back().state.pose;
        // Centre of the circle: R to the left of the start heading.
        const Vec2 centre(start.x_m - R * std::sin(start.yaw_rad), start.y_m + R * std::cos(start.yaw_rad));
        EXPECT_NEAR((Vec2(end.x_m, end.y_m) - centre).norm(), std::abs(R), 1e-6) << R;
        EXPECT_NEAR(wrap_angle_rad(end.yaw_rad - start.yaw_rad), wrap_angle_rad(L / R), 1e-9) << R;
        // The swept angle around the centre matches the heading change.
        const double a0 = std::atan2(start.y_m - centre.y(), start.x_m - centre.x());
        const double a1 = std::atan2(end.y_m - centre.y(), end.x_m - centre.x());
        EXPECT_NEAR(wrap_angle_rad(a1 - a0), wrap_angle_rad(L / R), 1e-6) << R;
        EXPECT_NEAR(r.samples.back().wheel_distance_m, L, 1e-9);
    }
}

TEST(Rehearsal, TurnThereAndBackReturns) {
    const RoverModel m = builtin_mer();
    const Terrain t = build_or_die(grid_mesh(-5, -5, 100, 100, 0.1, [](double x, double y) {
        return 0.1 * std::sin(1.3 * x) * std::cos(0.7 * y);
    }));
    const Rehearsal r = rehearse(m, t, {turn_by(73.0), turn_by(-73.0)}, {0.5, 0.2, 0.3});
    ASSERT_TRUE(r.completed);
    const RoverState& a = r.samples.front().state;
    const RoverState& b = r.samples.back().state;
    EXPECT_NEAR(b.pose.x_m, a.pose.x_m, 1e-12);
    EXPECT_NEAR(b.pose.y_m, a.pose.y_m, 1e-12);
    EXPECT_NEAR(wrap_angle_rad(b.pose.yaw_rad - a.pose.yaw_rad), 0.0, 1e-12);
    EXPECT_NEAR(b.z_m, a.z_m, 1e-6);
    EXPECT_NEAR(b.roll_rad, a.roll_rad, 1e-6);
    EXPECT_NEAR(b.pitch_rad, a.pitch_rad, 1e-6);
    EXPECT_NEAR(b.rocker_rad, a.rocker_rad, 1e-6);
    // Halfway the rover faced 73 degrees further round.
    const RoverState& mid = r.samples[r.command_first_sample[1]].state;
    EXPECT_NEAR(wrap_angle_rad(mid.pose.yaw_rad - a.pose.yaw_rad), deg_to_rad(73.0), 1e-12);
}

TEST(Rehearsal, TurnToHeadingTakesTheShortWay) {
    const RoverModel m = builtin_mer();
    Command c;
    c.kind = Command::Kind::Turn;
    c.turn_absolute = true;
    c.turn_rad = deg_to_rad(-170.0);
    const Rehearsal r = rehearse(m, flat(), {c}, {0, 0, deg_to_rad(170.0)});
    ASSERT_TRUE(r.completed);
    EXPECT_NEAR(wrap_angle_rad(r.samples.back().state.pose.yaw_rad - deg_to_rad(-170.0)), 0.0, 1e-12);
    // 20 degrees through 180, not 340 the long way: 40 steps of 0.5 degrees.
    EXPECT_EQ(r.samples.size(), 1u + 40u);
}

TEST(Rehearsal, StraightArcOnARampCoversItsLengthAlongTheSurface) {
    const RoverModel m = builtin_mer();
    const double slope = deg_to_rad(20.0);
    const Terrain t = build_or_die(tilted_plane(slope, 0.0, 10.0, 0.25));
    const double L = 5.0;
    const Rehearsal r = rehearse(m, t, {arc(L)}, {-2.5, 0.0, 0.0});  // straight uphill
    ASSERT_TRUE(r.completed);
    const Vec3 a = p_site_rover(r.samples.front().state), b = p_site_rover(r.samples.back().state);
    EXPECT_NEAR((b - a).norm(), L, 1e-6);
    EXPECT_NEAR(b.x() - a.x(), L * std::cos(slope), 1e-6);
    EXPECT_NEAR(r.samples.back().distance_m, L, 1e-6);
}

TEST(Rehearsal, HalvingTheStepConvergesOnRoughTerrain) {
    const RoverModel m = builtin_mer();
    const Terrain t = build_or_die(grid_mesh(-8, -8, 320, 320, 0.05, [](double x, double y) {
        return 0.3 * std::sin(0.9 * x) + 0.2 * std::cos(0.6 * y + 0.3 * x);
    }));
    const std::vector<Command> cmds = {arc(3.0, 6.0), arc(2.0)};
    std::vector<Vec3> ends;
    for (double step : {0.08, 0.04, 0.02, 0.01}) {
        RehearsalOptions o;
        o.step_m = step;
        const Rehearsal r = rehearse(m, t, cmds, {-2, -1, 0.2}, o);
        ASSERT_TRUE(r.completed);
        ends.push_back(p_site_rover(r.samples.back().state));
    }
    const double d1 = (ends[1] - ends[0]).norm(), d2 = (ends[2] - ends[1]).norm(), d3 = (ends[3] - ends[2]).norm();
    EXPECT_LT(d2, d1);
    EXPECT_LT(d3, d2);
    EXPECT_LT(d3, 2e-3);
}

TEST(Rehearsal, SameInputGivesBitIdenticalTrajectory) {
    const RoverModel m = builtin_mer();
    const Terrain t = build_or_die(grid_mesh(-6, -6, 240, 240, 0.05, [](double x, double y) {
        return 0.15 * std::sin(2.1 * x) * std::sin(1.7 * y);
    }));
    const std::vector<Command> cmds = {arc(2.0, 3.0), turn_by(-40), arc(-1.5)};
    const uint64_t a = hash_samples(rehearse(m, t, cmds, {0, 0, 0}));
    const uint64_t b = hash_samples(rehearse(m, t, cmds, {0, 0, 0}));
    EXPECT_EQ(a, b);
}

TEST(Rehearsal, RerunFromAnEditedCommandMatchesAFullRun) {
    const RoverModel m = builtin_mer();
    const Terrain t = build_or_die(grid_mesh(-6, -6, 240, 240, 0.05, [](double x, double y) {
        return 0.1 * std::sin(1.1 * x + 0.5 * y);
    }));
    std::vector<Command> cmds = {arc(1.5), turn_by(30), arc(2.0, 4.0)};
    const Rehearsal first = rehearse(m, t, cmds, {0, 0, 0});
    cmds[2] = arc(1.0, -3.0);  // the driver edits the last command
    const Rehearsal full = rehearse(m, t, cmds, {0, 0, 0});
    const Rehearsal part = rehearse_from(m, t, cmds, first, 2, {0, 0, 0});
    ASSERT_EQ(full.samples.size(), part.samples.size());
    for (size_t i = 0; i < full.samples.size(); ++i) {
        EXPECT_NEAR(full.samples[i].state.pose.x_m, part.samples[i].state.pose.x_m, 1e-9);
        EXPECT_NEAR(full.samples[i].state.z_m, part.samples[i].state.z_m, 1e-9);
        EXPECT_NEAR(full.samples[i].state.pitch_rad, part.samples[i].state.pitch_rad, 1e-9);
        EXPECT_EQ(full.samples[i].command, part.samples[i].command);
    }
}

TEST(Rehearsal, DrivingOffTheTerrainStopsAndKeepsThePath) {
    const RoverModel m = builtin_mer();
    const Terrain t = build_or_die(tilted_plane(0.0, 0.0, 3.0, 0.25));  // 6 x 6 m
    const Rehearsal r = rehearse(m, t, {arc(10.0), arc(1.0)}, {0, 0, 0});
    EXPECT_FALSE(r.completed);
    ASSERT_FALSE(r.events.empty());
    EXPECT_EQ(r.events.back().kind, Event::Kind::Stop);
    EXPECT_TRUE(r.events.back().code == "hole" || r.events.back().code == "off_terrain");
    // Stopped at the first 1 cm step that put the front wheel centres past
    // the map's edge (x = 3; the front wheels are 0.66 m ahead of the origin,
    // and on level ground the origin advances the wheel distance exactly).
    const double edge = 3.0, front = m.wheels[0].centre_rover_m.x();
    const double x_end = r.samples.back().state.pose.x_m;
    EXPECT_GT(x_end + front, edge);
    EXPECT_LE(x_end + front, edge + 0.01 + 1e-9);
}

TEST(Rehearsal, EnteringAKeepOutZoneIsAViolationAndHalts) {
    const RoverModel m = builtin_mer();
    Zone z;
    z.name = "crater rim";
    z.parts.push_back({{{2, -1}, {3, -1}, {3, 1}, {2, 1}}, {}});
    update_bounds(z);
    std::vector<Zone> zones = {z};
    RehearsalOptions o;
    o.keepout = &zones;
    const Rehearsal r = rehearse(m, flat(), {arc(5.0)}, {0, 0, 0}, o);
    EXPECT_FALSE(r.completed);
    ASSERT_FALSE(r.events.empty());
    EXPECT_EQ(r.events.back().code, "keepout");
    EXPECT_NE(r.events.back().message.find("crater rim"), std::string::npos);
    EXPECT_NEAR(r.samples.back().state.pose.x_m, 2.0, 0.011);
    EXPECT_TRUE(r.samples.back().flags & kFlagKeepOut);
}

TEST(Rehearsal, RoughTerrainWithStepsStaysOnTheSurfaceAndReports) {
    const RoverModel m = builtin_mer();
    // Blocky rocks: 10 cm steps on a 0.4 m checker pattern, plus an 8 cm ledge.
    const Terrain t = build_or_die(grid_mesh(-6, -6, 600, 600, 0.02, [](double x, double y) {
        const int cx = int(std::floor(x / 0.4)), cy = int(std::floor(y / 0.4));
        const double rock = ((cx * 7 + cy * 13) % 5 == 0) ? 0.10 : 0.0;
        return rock + (x > 2.0 ? 0.08 : 0.0);
    }));
    const Rehearsal r = rehearse(m, t, {arc(6.0), turn_by(45), arc(2.0, 3.0)}, {-4, 0.1, 0.0});
    ASSERT_TRUE(r.completed) << r.events.back().message;
    size_t converged = 0;
    for (const Sample& s : r.samples) {
        ASSERT_TRUE(std::isfinite(s.state.z_m) && std::isfinite(s.state.roll_rad) && std::isfinite(s.state.pitch_rad));
        if (!(s.flags & kFlagNotConverged)) ++converged;
        // No wheel sinks into the ground: every wheel centre is at least (almost) a radius above the surface.
        const auto centres = wheel_centres(m, s.state);
        for (const Vec3& c : centres) {
            const SurfacePoint sp = t.closest_point(c, m.wheel_radius_m);
            if (sp.found) { EXPECT_GT(sp.distance_m, m.wheel_radius_m - 5e-3); }
        }
    }
    EXPECT_GT(converged, r.samples.size() * 9 / 10);
    // The rover ends up on the ledge: higher than it started.
    EXPECT_GT(r.samples.back().state.z_m, r.samples.front().state.z_m + 0.05);
}

TEST(Rehearsal, AWallHigherThanTheWheelsCanClimbBlocksTheDrive) {
    const RoverModel m = builtin_mer();
    const Terrain t = build_or_die(grid_mesh(-4, -4, 400, 400, 0.02, [](double x, double) { return x > 2.0 ? 0.4 : 0.0; }));
    const Rehearsal r = rehearse(m, t, {arc(5.0)}, {0, 0, 0});
    EXPECT_FALSE(r.completed);
    ASSERT_FALSE(r.events.empty());
    EXPECT_EQ(r.events.back().kind, Event::Kind::Stop);
    EXPECT_EQ(r.events.back().code, "blocked") << r.events.back().message;
    // Stopped with the front wheels against the wall, not through it and not
    // short of it: the grid puts the face between x = 1.98 and 2.02 (the cell
    // either side of x = 2), so a wheel touching it has its centre one radius
    // before the face, give or take the 5 mm the check allows and one 1 cm step.
    const auto centres = wheel_centres(m, r.samples.back().state);
    for (int w : {0, 3}) {
        EXPECT_LT(centres[w].x(), 2.02 - m.wheel_radius_m + 0.005) << kWheelNames[w];
        EXPECT_GT(centres[w].x(), 1.98 - m.wheel_radius_m - 0.01 - 0.005) << kWheelNames[w];
    }
}

namespace {
// Stiff bogies over bumps: wheels lift off, joints sit at their limits.
RoverModel stiff_bogies() { return test_scenes::stiff_mer(5.0); }
const Terrain& bumps() {
    static const Terrain t = test_scenes::undulating_ground(-6, -6, 300);
    return t;
}
// Bit identity holds at any step; under the sanitizers (tests/sanitizer_build.hpp)
// these drives, a contact-set search at nearly every pose, run at 3 cm.
RehearsalOptions rerun_options() {
    RehearsalOptions o;
    o.step_m = testing_build::kCheapStepM;
    return o;
}
}  // namespace

TEST(Rehearsal, RerunFromACommandThatStartsWithALiftedWheelIsBitIdentical) {
    const RoverModel m = stiff_bogies();
    const Terrain& t = bumps();
    const RehearsalOptions o = rerun_options();
    std::vector<Command> cmds = {arc(1.3), arc(0.9, 4.0), arc(1.0)};
    const Rehearsal first = rehearse(m, t, cmds, {-2, 0.3, 0.1}, o);
    ASSERT_EQ(first.command_first_sample.size(), 3u);
    int lifted_at_boundary = 0;
    for (size_t k : first.command_first_sample) lifted_at_boundary += first.samples[k].contact_mask != 0x3f;
    ASSERT_GT(lifted_at_boundary, 0) << "the scene must start a command with a wheel in the air";
    cmds[2] = arc(0.7, -2.0);
    const Rehearsal full = rehearse(m, t, cmds, {-2, 0.3, 0.1}, o);
    for (int from : {1, 2}) {
        const Rehearsal part = rehearse_from(m, t, cmds, first, from, {-2, 0.3, 0.1}, o);
        EXPECT_EQ(hash_samples(full), hash_samples(part)) << "from command " << from;
        EXPECT_EQ(full.samples.back().distance_m, part.samples.back().distance_m);
        EXPECT_EQ(full.events.size(), part.events.size());
    }
}

// Appending to a completed drive continues from its last pose (its contacts
// as they were, a wheel in the air included) and gives the full run's drive
// bit for bit, events included; a drive that stopped is run again in full.
TEST(Rehearsal, AppendingToACompletedDriveContinuesFromItsEndBitIdentically) {
    const RoverModel m = stiff_bogies();
    const Terrain& t = bumps();
    const RehearsalOptions o = rerun_options();
    std::vector<Command> cmds = {arc(1.3), arc(0.9, 4.0)};
    const Rehearsal first = rehearse(m, t, cmds, {-2, 0.3, 0.1}, o);
    ASSERT_TRUE(first.completed);
    cmds.push_back(arc(1.0, -3.0));
    cmds.push_back(turn_by(25));
    const Rehearsal full = rehearse(m, t, cmds, {-2, 0.3, 0.1}, o);
    const Rehearsal part = rehearse_from(m, t, cmds, first, 2, {-2, 0.3, 0.1}, o);
    ASSERT_TRUE(part.completed);
    EXPECT_EQ(hash_samples(full), hash_samples(part));
    ASSERT_EQ(full.events.size(), part.events.size());
    for (size_t i = 0; i < full.events.size(); ++i) {
        EXPECT_EQ(full.events[i].code, part.events[i].code);
        EXPECT_EQ(full.events[i].sample, part.events[i].sample);
    }
    EXPECT_EQ(full.command_first_sample, part.command_first_sample);
    EXPECT_EQ(full.samples.back().distance_m, part.samples.back().distance_m);
    // The reuse is real: the kept samples are the first drive's, untouched.
    EXPECT_EQ(part.command_first_sample[2], first.samples.size() - 1);

    // A drive that stopped (off the map) cannot be continued: appending runs it all again.
    const Terrain small = build_or_die(tilted_plane(0.0, 0.0, 3.0, 0.25));
    const Rehearsal stopped = rehearse(m, small, {arc(10.0)}, {0, 0, 0});
    ASSERT_FALSE(stopped.completed);
    const Rehearsal again = rehearse_from(m, small, {arc(10.0), arc(1.0)}, stopped, 1, {0, 0, 0});
    EXPECT_EQ(hash_samples(again), hash_samples(rehearse(m, small, {arc(10.0), arc(1.0)}, {0, 0, 0})));
}

// Smooth bumps (slopes up to 22 degrees, no edge anywhere) cannot make a
// wheel drop off a ledge, and a rigid rover rests on three wheels or more
// wherever it stands on them. With bogies held to +-5 degrees and the rocker
// to +-8 the rover rocks from one set of wheels onto another, a wheel coming
// down a few centimetres within a millimetre of driving: that is reported as
// a rock, and the drive goes on. (Starts from tools/stiff-joints-drives,
// where these three stopped with "drop" or "fewer than three wheels touch".)
TEST(Rehearsal, StiffBogiesOnSmoothBumpsRockOntoOtherWheelsAndNeverStop) {
    const RoverModel m = test_scenes::stiff_mer(5.0, 8.0);
    const Terrain& t = bumps();
    RehearsalOptions o;
    o.step_m = testing_build::kCheapStepM;
    const Pose2 starts[] = {{0.1327, -0.3901, deg_to_rad(-94.33)},
                            {1.0692, 1.4730, deg_to_rad(154.42)},
                            {-0.6451, -1.3096, deg_to_rad(26.47)}};
    int rocks = 0;
    // (Under the sanitizers, tests/sanitizer_build.hpp, the first two: those
    // that stopped before the rock rule and the settle's retries.)
    const size_t n_starts = testing_build::kSanitizerBuild ? 2 : std::size(starts);
    for (size_t k = 0; k < n_starts; ++k) {
        const Pose2& start = starts[k];
        const std::vector<Command> cmds = {arc(0.4), arc(0.4)};
        const Rehearsal r = rehearse(m, t, cmds, start, o);
        // A re-run from the second command is the full run's, bit for bit
        // (the retries and the search depend on the pose alone).
        EXPECT_EQ(hash_samples(rehearse_from(m, t, cmds, r, 1, start, o)), hash_samples(r));
        std::string stops;
        std::map<size_t, int> rocks_at;  // rock events per sample
        for (const Event& e : r.events) {
            if (e.kind == Event::Kind::Stop) stops += e.code + ": " + e.message + "\n";
            if (e.code == "rock") {
                ++rocks;
                EXPECT_EQ(e.kind, Event::Kind::Warning);
                ASSERT_GT(e.sample, 0u);
                ++rocks_at[e.sample];
            }
        }
        // A rock is a sudden turn of the chassis: where a step rocked once
        // (not onto a set and back), the chassis tips by more than half a
        // degree between the sample before and the step's.
        for (const auto& [k, n] : rocks_at) {
            if (n != 1) continue;
            const Vec3 before = R_site_rover(r.samples[k - 1].state).col(2), now = R_site_rover(r.samples[k].state).col(2);
            EXPECT_GT(rad_to_deg(std::acos(std::clamp(before.dot(now), -1.0, 1.0))), 0.5) << "at sample " << k;
        }
        EXPECT_TRUE(r.completed) << "from (" << start.x_m << ", " << start.y_m << "):\n" << stops;
        for (const Sample& s : r.samples) {
            ASSERT_GE(std::popcount(unsigned(s.contact_mask)), 3)
                << "at " << s.time_s << " s from (" << start.x_m << ", " << start.y_m << ")";
        }
    }
    EXPECT_GT(rocks, 0) << "the scene must rock the rover";
}

TEST(Rehearsal, ATurnToTheHeadingAlreadyHeldAddsNoDistance) {
    const RoverModel m = builtin_mer();
    Command face_east = turn_command(0.0, true);
    const Rehearsal r = rehearse(m, flat(), {arc(1.0), face_east}, {-4, -3, 0.0});
    ASSERT_TRUE(r.completed);
    EXPECT_NEAR(r.samples.back().distance_m, 1.0, 1e-9);
    // Re-run from the TURN: the distance carries over, it is not measured from the site origin.
    const Rehearsal part = rehearse_from(m, flat(), {arc(1.0), face_east}, r, 1, {-4, -3, 0.0});
    EXPECT_NEAR(part.samples.back().distance_m, 1.0, 1e-9);
}
