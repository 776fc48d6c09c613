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
    EXPECT_NEAR(downhill, 0.14, 0.015);                       // Fig 2: "14 % slip"
    EXPECT_GT(uphill, 0.13);                                  // Fig 3: "14-16 % slip"
    EXPECT_LT(uphill, 0.165);
    EXPECT_NEAR(side_fwd, 0.10, 0.015);                       // Figs 4-5: "about 10 %"
    EXPECT_NEAR(side_back, 0.10, 0.015);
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
    EXPECT_GT(diff, 0.4);  // paper: "about 0.5 m, a total slip of 10 %"
    EXPECT_LT(diff, 0.7);
    EXPECT_LT(b.y(), a.y() - 0.4);  // the slip is down-slope (south)
}

// Fig 7: Opportunity sol 304, Endurance Crater: 8 m west gaining 0.9 m of
// elevation on a 15-18 degree slope; "with 14 % slip".
TEST(Paper, EnduranceCraterLikeDrive) {
    const double slope = deg_to_rad(16.5);
    // Climbing 0.9 m over 8 m means a track at acos(0.1125 / tan(slope)) from the fall line.
    const double from_uphill = std::acos(0.9 / 8.0 / std::tan(slope));
    const double uphill = kPi - from_uphill;  // the track heads west (180 deg)
    const Terrain t = build_or_die(tilted_plane(slope, uphill, 14.0, 0.25));
    const double L = std::hypot(8.0, 0.9);  // wheel (surface) distance
    const std::vector<Command> cmds = {arc(L)};
    const Pose2 start{4.0, 0.0, kPi};
    auto fx = bundled("paper-mer.json");
    const Rehearsal rigid = run(t, cmds, start, nullptr);
    const Rehearsal slip = run(t, cmds, start, fx.get());
    const Vec3 p0 = p_site_rover(rigid.samples.front().state);
    const Vec3 a = p_site_rover(rigid.samples.back().state), b = p_site_rover(slip.samples.back().state);
    EXPECT_NEAR(a.x() - p0.x(), -8.0, 0.05);
    EXPECT_NEAR(a.z() - p0.z(), 0.9, 0.03);
    const double slip_pct = (a - b).norm() / L;
    std::printf("[paper] Endurance-like 8 m west +0.9 m at 16.5 deg: slip %.1f %% of the distance; slip-model end "
                "%.2f m west, %+.2f m elevation\n",
                100 * slip_pct, p0.x() - b.x(), b.z() - p0.z());
    EXPECT_NEAR(slip_pct, 0.14, 0.02);
}
