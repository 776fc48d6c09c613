// Reproduces section 3 of the seed paper ("Slip Validation and Prediction for
// Mars Exploration Rovers", 2008) with the bundled models; the numbers are in
// docs/paper-reproduction.md (paper beside ours). The scenes are synthetic
// stand-ins: the paper's DEMs of Victoria and Endurance craters are not public,
// so each is a surface with the slope range and drive geometry the paper gives.
#include "assets/model_io.hpp"
#include "assets/rover_io.hpp"
#include "sim/effects.hpp"
#include "sim/synthetic_terrain.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <limits>

using namespace traverse;

namespace {
Command arc(double length) { return arc_command(length); }
Command turn_to(double deg) { return turn_command(deg, true); }
}  // namespace

namespace {


std::shared_ptr<EffectsModel> bundled(const char* name) {
    Loaded<LoadedModel> m = load_model(std::string(TRAVERSE_ASSETS_DIR) + "/models/" + name);
    EXPECT_TRUE(m.ok()) << name;
    return m.ok() ? m.value->model : nullptr;
}

Rehearsal run(const Terrain& t, const std::vector<Command>& cmds, Pose2 start, const EffectsModel* fx) {
    RehearsalOptions o;
    o.effects = fx;
    Rehearsal r = rehearse(builtin_mer(), t, cmds, start, o);
    EXPECT_TRUE(r.completed);
    return r;
}

// Rover origin displacement over command i.
Vec3 displacement(const Rehearsal& r, int i) {
    const size_t a = r.command_first_sample[size_t(i)];
    const size_t b = size_t(i) + 1 < r.command_first_sample.size() ? r.command_first_sample[size_t(i) + 1]
                                                                     : r.samples.size() - 1;
    return p_site_rover(r.samples[b].state) - p_site_rover(r.samples[a].state);
}

}  // namespace

// Figs 2-5: a 14-degree ramp; 3 m ARC downhill, 3 m back up to the origin,
// TURN to heading 0, 3 m forth and back across the slope.
TEST(Paper, SyntheticFourteenDegreeSlope) {
    const double slope = deg_to_rad(14.0);
    const Terrain t = build_or_die(tilted_plane(slope, deg_to_rad(90.0), 8.0, 0.25));  // rises to the north
    const std::vector<Command> cmds = {arc(3.0), arc(-3.0), turn_to(0.0), arc(3.0), arc(-3.0)};
    const Pose2 start{0, 0, deg_to_rad(-90.0)};  // facing downhill
    auto fx = bundled("testbed-ramp.json");
    const Rehearsal rigid = run(t, cmds, start, nullptr);
    const Rehearsal slip = run(t, cmds, start, fx.get());
    const Vec3 down(0, -std::cos(slope), -std::sin(slope));  // down-slope, in the plane
    auto slip_fraction = [&](int i) { return (displacement(slip, i) - displacement(rigid, i)).dot(down) / 3.0; };
    const double downhill = slip_fraction(0), uphill = slip_fraction(1), side_fwd = slip_fraction(3),
                 side_back = slip_fraction(4);
    std::printf("[paper] 14 deg ramp: downhill %.1f %%, uphill %.1f %%, side forth %.1f %%, side back %.1f %% "
                "(down-slope slip, of the 3 m driven)\n",
                100 * downhill, 100 * uphill, 100 * side_fwd, 100 * side_back);
    // Calibration: the defaults were fitted to these two rows (docs/effects.md),
    // alpha + beta = 1 to Fig 2's 14 % and beta = 0.71 to Fig 4's 10 %, so on
    // this plane they must come back to the rounding of the fitted values:
    // (0.29 + 0.71) * S(14) = 14.0 % and 0.71 * S(14) = 9.94 %.
    EXPECT_NEAR(downhill, 0.14, 0.002);                       // Fig 2: "14 % slip"
    EXPECT_NEAR(side_fwd, 0.10, 0.002);                       // Fig 4: "about 10 %"
    // Consistency (same two parameters, other rows): the paper's ranges, read
    // to the half per cent they are quoted in.
    EXPECT_GT(uphill, 0.135);                                 // Fig 3: "14-16 % slip"
    EXPECT_LT(uphill, 0.165);
    EXPECT_NEAR(side_back, 0.10, 0.005);                      // Fig 5: "about 10 %"
    EXPECT_NEAR(side_back, side_fwd, 0.002) << "forth and back across the slope slide alike";
    // Across the slope, the slip is down-slope, not along the track.
    const Vec3 d = displacement(slip, 3) - displacement(rigid, 3);
    EXPECT_GT(d.normalized().dot(down), 0.98);
    // Without slip the rover is back at the origin after the first two ARCs.
    const Vec3 back = p_site_rover(rigid.samples[rigid.command_first_sample[2]].state);
    EXPECT_NEAR(back.head<2>().norm(), 0.0, 1e-3);
}

// Fig 6: Opportunity sol 1329 inside Victoria Crater; a 4.4 m path on a
// 16-19 degree slope; alpha = 0.23, beta = 0.81.
TEST(Paper, VictoriaCraterLikeDrive) {
    // Slope rising to the north, steepening from 16 deg at x = 0 to 19 deg at x = 4.4.
    auto slope_deg = [](double x) { return 16.0 + 3.0 * std::clamp(x / 4.4, 0.0, 1.0); };
    const Terrain t = build_or_die(grid_mesh(-3.0, -4.0, 120, 80, 0.1, [&](double x, double y) {
        return y * std::tan(deg_to_rad(slope_deg(x)));
    }));
    const std::vector<Command> cmds = {arc(4.4)};  // across the slope, east
    const Pose2 start{0, 0, 0};
    auto fx = bundled("paper-mer.json");
    const Rehearsal rigid = run(t, cmds, start, nullptr);
    const Rehearsal slip = run(t, cmds, start, fx.get());
    const Vec3 a = p_site_rover(rigid.samples.back().state), b = p_site_rover(slip.samples.back().state);
    const double diff = (a - b).head<2>().norm();
    std::printf("[paper] Victoria-like 4.4 m at 16-19 deg: no-slip vs slip end differ by %.2f m (%.1f %%)\n", diff,
                100 * diff / 4.4);
    // A prediction, and one that does not reproduce the paper's "about 0.5 m,
    // a total slip of 10 %" (docs/paper-reproduction.md says why). Across the
    // slope only the slide acts: beta * S(tilt) of the distance, in the plane,
    // down-slope; with S = 1 % a degree and the tilt 16-19 degrees along the
    // path, its horizontal part is bounded by
    //   0.81 * 0.16 * 4.4 * cos 19 = 0.539 m  and  0.81 * 0.19 * 4.4 * cos 16 = 0.651 m,
    // which excludes both the paper's 10 % (0.44 m) and 16 % (0.70 m).
    EXPECT_GT(diff, 0.81 * 0.16 * 4.4 * std::cos(deg_to_rad(19.0)));
    EXPECT_LT(diff, 0.81 * 0.19 * 4.4 * std::cos(deg_to_rad(16.0)));
    EXPECT_LT(b.y(), a.y() - 0.5);  // the slip is down-slope (south)
}

// Fig 7: Opportunity sol 304, Endurance Crater. What the paper measured is
// the drive achieved: "The rover drove 8 meters west and gained 0.9 meters in
// elevation using VisOdom on the slope about 15-18 degrees", "with 14 % slip",
// while "the rover drivers planned the sequence with preempted corrections".
// So the commanded ARC is longer than 8 m and aimed up-slope of the target,
// and the slip-model rehearsal of it must end where VisOdom put the rover; the
// no-slip one must not.
//
// The scene: a 16.5-degree plane (the middle of 15-18) whose fall line is at
// acos(0.1125 / tan 16.5) = 67.7 degrees from west, so that a track due west
// climbs 0.9 m in 8 m (straight up a 15-18 degree slope, 8 m would climb
// 2.1-2.6 m). The command, from the paper's numbers alone: its slip is 14 % of
// its length L, down the slope (the paper's slip is a slide down-slope, Figs
// 2-5); with A the achieved displacement (-8, 0, +0.9) and d the unit
// down-slope vector in the plane, the command C = A - 0.14 L d has |C| = L:
//   (1 - 0.14^2) L^2 + 2 (0.14) (A.d) L - |A|^2 = 0,   L = 8.60 m
// (A.d = -0.9 / sin 16.5 = -3.17 m). Its heading is C's, 5.4 degrees up-slope
// of west. The tolerance: the paper's "15-18 degrees" alone moves the model's
// slide (beta * S(tilt), 12.2-14.6 % of L) by +-0.10 m about 16.5 degrees, and
// its "14 %" (read to +-0.5 %) by +-0.04 m: 0.15 m. No-slip misses by 0.14 L =
// 1.2 m, eight times that.
TEST(Paper, EnduranceCraterSol304SlipModelReachesWhereVisOdomPutTheRover) {
    const double slope = deg_to_rad(16.5);
    const double from_uphill = std::acos(0.9 / 8.0 / std::tan(slope));
    const double uphill = kPi - from_uphill;  // the fall line rises to the north-north-west
    const Terrain t = build_or_die(tilted_plane(slope, uphill, 14.0, 0.25));
    const Vec3 down(-std::cos(slope) * std::cos(uphill), -std::cos(slope) * std::sin(uphill), -std::sin(slope));
    const Vec3 A(-8.0, 0.0, 0.9);  // VisOdom: 8 m west, 0.9 m up
    ASSERT_NEAR(A.z(), std::tan(slope) * std::cos(uphill) * A.x(), 1e-9) << "the track lies in the plane";
    const double k = 0.14;
    const double Ad = A.dot(down);
    ASSERT_NEAR(Ad, -0.9 / std::sin(slope), 1e-9);
    const double L = (-2 * k * Ad + std::sqrt(4 * k * k * Ad * Ad + 4 * (1 - k * k) * A.squaredNorm())) / (2 * (1 - k * k));
    const Vec3 C = A - k * L * down;
    ASSERT_NEAR(C.norm(), L, 1e-9);
    const double heading = std::atan2(C.y(), C.x());
    std::printf("[paper] Endurance sol 304: commanded ARC %.2f m at heading %.1f deg (west = 180)\n", L,
                rad_to_deg(heading));

    const Pose2 start{4.0, 0.0, heading};
    const std::vector<Command> cmds = {arc(L)};
    auto fx = bundled("paper-mer.json");
    const Rehearsal rigid = run(t, cmds, start, nullptr);
    const Rehearsal slip = run(t, cmds, start, fx.get());
    const Vec3 p0 = p_site_rover(rigid.samples.front().state);
    const Vec3 visodom = p0 + A;
    const Vec3 a = p_site_rover(rigid.samples.back().state), b = p_site_rover(slip.samples.back().state);
    // The no-slip rehearsal drives the command exactly (a plane: ARC length along the surface).
    EXPECT_NEAR((a - (p0 + C)).norm(), 0.0, 0.01);
    const double slip_miss = (b - visodom).norm(), rigid_miss = (a - visodom).norm();
    std::printf("[paper] Endurance sol 304: slip model ends %.2f m west, %+.2f m up (VisOdom: 8 m, +0.9 m), "
                "%.2f m from VisOdom; no-slip %.2f m from it; slip %.1f %% of the distance\n",
                p0.x() - b.x(), b.z() - p0.z(), slip_miss, rigid_miss, 100 * (a - b).norm() / L);
    EXPECT_LT(slip_miss, 0.15) << "the slip model reproduces the drive achieved";
    EXPECT_NEAR(rigid_miss, k * L, 0.01);
    EXPECT_GT(rigid_miss, 1.0) << "without slip the prediction misses the rover";
    EXPECT_NEAR(b.x() - p0.x(), -8.0, 0.15);
    EXPECT_NEAR(b.z() - p0.z(), 0.9, 0.05);
}
