// Configuration kinematics obeys the laws it must: level on flat ground,
// parallel to any plane, mirrored by mirrored terrain, the differential exact.
#include "assets/rover_io.hpp"
#include "sim/rehearsal.hpp"
#include "sim/settle.hpp"
#include "sim/synthetic_terrain.hpp"
#include "tests/sanitizer_build.hpp"
#include "tests/scenes.hpp"

#include <gtest/gtest.h>

#include <functional>
#include <optional>

using namespace traverse;

namespace {

SettleResult settle_cold(const RoverModel& m, const Terrain& t, Pose2 p, RoverState& s) {
    SettleScratch scratch;
    s = initial_guess(m, t, p);
    return settle(m, t, p, s, scratch);
}

// Angle between the chassis z axis and a plane normal.
double angle_to_normal(const RoverState& s, const Vec3& n) {
    const Vec3 z = R_site_rover(s) * Vec3::UnitZ();
    return std::acos(std::clamp(z.dot(n.normalized()), -1.0, 1.0));
}

// Forward kinematics written again in the test from the rover's pivot
// geometry, as a chain of rigid transforms (not sim's code): each rocker turns
// about the joint axis through its pivot, the right one by minus the left
// (the differential); each bogie turns, relative to its rocker, about the
// axis through its own pivot; the chassis is placed by yaw, then pitch
// (nose up = negative rotation about y), then roll (sim/types.hpp).
std::array<Vec3, kWheels> independent_wheel_centres(const RoverModel& m, const RoverState& s) {
    using Affine = Eigen::Affine3d;
    auto turn_about = [&](const Vec3& pivot, double angle) {
        return Affine(Eigen::Translation3d(pivot) * Eigen::AngleAxisd(angle, m.joint_axis) *
                      Eigen::Translation3d(-pivot));
    };
    const Affine chassis = Eigen::Translation3d(s.pose.x_m, s.pose.y_m, s.z_m) *
                           Eigen::AngleAxisd(s.pose.yaw_rad, Vec3::UnitZ()) *
                           Eigen::AngleAxisd(-s.pitch_rad, Vec3::UnitY()) * Eigen::AngleAxisd(s.roll_rad, Vec3::UnitX());
    const double rocker[2] = {s.rocker_rad, -s.rocker_rad};
    const double bogie[2] = {s.bogie_left_rad, s.bogie_right_rad};
    std::array<Vec3, kWheels> out;
    for (int i = 0; i < kWheels; ++i) {
        const WheelMount& w = m.wheels[i];
        const int side = int(w.side);
        Affine link = turn_about(m.rocker_pivot_m[side], rocker[side]);
        if (w.link == Link::Bogie) link = link * turn_about(m.bogie_pivot_m[side], bogie[side]);
        out[i] = chassis * (link * w.centre_rover_m);
    }
    return out;
}

}  // namespace

TEST(Settle, FlatGroundIsLevelWithAllWheelsDown) {
    const RoverModel m = builtin_mer();
    const Terrain t = build_or_die(tilted_plane(0.0, 0.0, 5.0, 0.25));
    for (double yaw_deg : {0.0, 37.0, 90.0, 200.0}) {
        RoverState s;
        // Start from a deliberately wrong guess to exercise the solver.
        SettleScratch scratch;
        s.pose = {0.3, -0.2, deg_to_rad(yaw_deg)};
        s.z_m = 0.5;
        s.roll_rad = 0.1;
        s.pitch_rad = -0.1;
        s.bogie_left_rad = 0.2;
        const SettleResult r = settle(m, t, s.pose, s, scratch);
        ASSERT_TRUE(r.converged) << yaw_deg;
        EXPECT_EQ(r.contacts, 6);
        EXPECT_NEAR(s.roll_rad, 0.0, 1e-6);
        EXPECT_NEAR(s.pitch_rad, 0.0, 1e-6);
        EXPECT_NEAR(s.rocker_rad, 0.0, 1e-6);
        EXPECT_NEAR(s.bogie_left_rad, 0.0, 1e-6);
        EXPECT_NEAR(s.bogie_right_rad, 0.0, 1e-6);
        // Rover origin is at the middle wheel centres: one radius above ground.
        EXPECT_NEAR(s.z_m, m.wheel_radius_m, 1e-6);
        for (const WheelContact& w : r.wheels) EXPECT_NEAR(w.centre_m.z(), m.wheel_radius_m, 1e-6);
        EXPECT_EQ(r.flags & (kFlagLiftOff | kFlagJointLimit | kFlagTiltLimit | kFlagUnstable), 0u);
    }
}

TEST(Settle, TiltedPlaneAttitudeEqualsThePlane) {
    const RoverModel m = builtin_mer();
    for (double slope_deg : {5.0, 15.0, 25.0}) {
        const double uphill = deg_to_rad(30.0);
        const Terrain t = build_or_die(tilted_plane(deg_to_rad(slope_deg), uphill, 6.0, 0.3));
        const Vec3 n(-std::tan(deg_to_rad(slope_deg)) * std::cos(uphill),
                     -std::tan(deg_to_rad(slope_deg)) * std::sin(uphill), 1.0);
        for (double yaw_deg : {0.0, 45.0, 90.0, 135.0, 180.0, 270.0, 333.0}) {
            RoverState s;
            const SettleResult r = settle_cold(m, t, {0.0, 0.0, deg_to_rad(yaw_deg)}, s);
            ASSERT_TRUE(r.converged) << slope_deg << " " << yaw_deg;
            EXPECT_EQ(r.contacts, 6);
            EXPECT_NEAR(angle_to_normal(s, n), 0.0, 1e-6) << slope_deg << " " << yaw_deg;
            EXPECT_NEAR(tilt_rad(s), deg_to_rad(slope_deg), 1e-6);
            EXPECT_NEAR(s.rocker_rad, 0.0, 1e-6);
            EXPECT_NEAR(s.bogie_left_rad, 0.0, 1e-6);
            EXPECT_NEAR(s.bogie_right_rad, 0.0, 1e-6);
            // Pitch follows the slope along the heading: uphill = nose up.
            const double along = std::tan(deg_to_rad(slope_deg)) * std::cos(deg_to_rad(yaw_deg) - uphill);
            EXPECT_NEAR(std::tan(s.pitch_rad), along, 1e-6);
        }
    }
}

TEST(Settle, MirroredTerrainMirrorsTheSuspension) {
    const RoverModel m = builtin_mer();
    // A bump left of the centre line, and its mirror image right of it (rover faces +x).
    auto bump = [](double cy) {
        return [cy](double x, double y) {
            const double r2 = (x - 0.66) * (x - 0.66) + (y - cy) * (y - cy);
            return 0.12 * std::exp(-r2 / (2 * 0.12 * 0.12));
        };
    };
    const Terrain left = build_or_die(grid_mesh(-3, -3, 240, 240, 0.025, bump(0.53)));
    const Terrain right = build_or_die(grid_mesh(-3, -3, 240, 240, 0.025, bump(-0.53)));
    RoverState sl, sr;
    ASSERT_TRUE(settle_cold(m, left, {0, 0, 0}, sl).converged);
    ASSERT_TRUE(settle_cold(m, right, {0, 0, 0}, sr).converged);
    EXPECT_NEAR(sl.roll_rad, -sr.roll_rad, 1e-6);
    EXPECT_NEAR(sl.pitch_rad, sr.pitch_rad, 1e-6);
    EXPECT_NEAR(sl.rocker_rad, -sr.rocker_rad, 1e-6);
    EXPECT_NEAR(sl.bogie_left_rad, sr.bogie_right_rad, 1e-6);
    EXPECT_NEAR(sl.bogie_right_rad, sr.bogie_left_rad, 1e-6);
    EXPECT_NEAR(sl.z_m, sr.z_m, 1e-6);
}

TEST(Settle, BumpUnderLeftFrontRaisesThatRockerAndTheDifferentialHolds) {
    const RoverModel m = builtin_mer();
    const double h = 0.10;
    // A flat-topped bump under the left front wheel only.
    const Terrain t = build_or_die(grid_mesh(-3, -3, 300, 300, 0.02, [&](double x, double y) {
        const double r = std::hypot(x - 0.66, y - 0.53);
        return r < 0.25 ? h : (r < 0.4 ? h * (0.4 - r) / 0.15 : 0.0);
    }));
    RoverState s;
    const SettleResult r = settle_cold(m, t, {0, 0, 0}, s);
    ASSERT_TRUE(r.converged);
    EXPECT_EQ(r.contacts, 6);
    // The left front wheel sits on the bump top.
    EXPECT_NEAR(r.wheels[0].centre_m.z(), h + m.wheel_radius_m, 1e-5);
    // The left rocker rotates front-up; through the differential the right one front-down.
    EXPECT_GT(s.rocker_rad, 0.01);
    // The left bogie rotates back (front down) relative to the rocker so its wheels stay down.
    EXPECT_LT(s.bogie_left_rad, 0.0);
    // Every other wheel is still on the flat ground.
    for (int i = 1; i < kWheels; ++i) EXPECT_NEAR(r.wheels[i].centre_m.z(), m.wheel_radius_m, 1e-5) << i;
    // The chassis splits the difference: the left side rises, so roll is right side down (positive).
    EXPECT_GT(s.roll_rad, 0.0);
    // Differential exact: the test's own kinematics, with the right rocker at
    // minus the left, puts the wheels of the solved state where the ground is:
    // left front on the bump top, the other five on the flat, one radius up.
    // (Six heights, six unknowns: this pins the whole state, and a right
    // rocker not at exactly -left would put the right wheels off the ground.)
    const auto mine = independent_wheel_centres(m, s);
    EXPECT_NEAR(mine[0].z(), h + m.wheel_radius_m, 1e-5);
    for (int i = 1; i < kWheels; ++i) EXPECT_NEAR(mine[i].z(), m.wheel_radius_m, 1e-5) << kWheelNames[i];
    for (int i = 0; i < kWheels; ++i) EXPECT_NEAR((mine[i] - r.wheels[i].centre_m).norm(), 0.0, 1e-9) << kWheelNames[i];
}

TEST(Settle, AnalyticJacobianMatchesFiniteDifferences) {
    // Two routes to d residual / d q: the solver's analytic Jacobian (through
    // contact_equations, the very evaluation settle() iterates on) and central
    // differences of its residuals. On a plane the distance is linear in the
    // wheel centre, so the comparison tests the kinematic derivatives; on the
    // bumps the closest points lie on faces, edges and vertices of the mesh.
    const RoverModel m = builtin_mer();
    const Terrain plane = build_or_die(tilted_plane(deg_to_rad(12.0), deg_to_rad(70.0), 5.0, 0.25));
    const Terrain bumps = build_or_die(grid_mesh(-4, -4, 160, 160, 0.05, [](double x, double y) {
        return 0.12 * std::sin(2.3 * x + 0.4) * std::cos(1.7 * y) + 0.05 * x;
    }));
    const char* names[6] = {"z", "roll", "pitch", "rocker", "bogie_left", "bogie_right"};
    auto coord = [](RoverState& s, int j) -> double& {
        double* q[6] = {&s.z_m, &s.roll_rad, &s.pitch_rad, &s.rocker_rad, &s.bogie_left_rad, &s.bogie_right_rad};
        return *q[j];
    };
    int compared = 0;
    for (const Terrain* t : {&plane, &bumps})
        for (double yaw : {0.0, 0.7, 2.9}) {
            // A settled pose, then moved off it (joints bent, chassis lifted and
            // rolled) so every wheel is a few millimetres to centimetres from the
            // ground: a generic point of the equations, inside the search range.
            RoverState s;
            settle_cold(m, *t, {0.3, -0.2, yaw}, s);
            s.z_m += 0.01;
            s.roll_rad += 0.03;
            s.pitch_rad -= 0.02;
            s.rocker_rad += 0.05;
            s.bogie_left_rad -= 0.04;
            s.bogie_right_rad += 0.06;
            const ContactEquations e = contact_equations(m, *t, s);
            for (int i = 0; i < kWheels; ++i) {
                ASSERT_TRUE(e.wheels[i].has_surface);
                ASSERT_LT(std::abs(e.residual_m[i]), 0.05) << "keep the wheel within the exact-distance range";
            }
            const double h = 1e-6;
            for (int j = 0; j < 6; ++j) {
                RoverState a = s, b = s;
                coord(a, j) += h;
                coord(b, j) -= h;
                const ContactEquations ea = contact_equations(m, *t, a), eb = contact_equations(m, *t, b);
                for (int i = 0; i < kWheels; ++i) {
                    const double fd = (ea.residual_m[i] - eb.residual_m[i]) / (2 * h);
                    EXPECT_NEAR(e.gradient[i][j], fd, 1e-6) << names[j] << " wheel " << kWheelNames[i] << " yaw " << yaw;
                    ++compared;
                }
            }
            // The comparison has teeth: every coordinate moves some wheel
            // (z, roll, pitch and the rocker all six; each bogie its two wheels).
            for (int j = 0; j < 6; ++j) {
                double largest = 0.0;
                for (int i = 0; i < kWheels; ++i) largest = std::max(largest, std::abs(e.gradient[i][j]));
                EXPECT_GT(largest, 0.1) << names[j];
            }
            for (int i : {0, 3}) EXPECT_EQ(e.gradient[i][4] + e.gradient[i][5], 0.0) << "front wheels ride the rocker";
            EXPECT_EQ(e.gradient[1][5], 0.0) << "the right bogie does not move a left wheel";
            EXPECT_EQ(e.gradient[4][4], 0.0) << "the left bogie does not move a right wheel";
        }
    EXPECT_EQ(compared, 2 * 3 * 6 * kWheels);
}

TEST(Settle, WheelSpacingOnEachLinkIsRigidAndTheRockerMovesTheSidesOppositely) {
    const RoverModel m = builtin_mer();
    RoverState s;
    s.pose = {1.0, 2.0, 0.7};
    s.z_m = 0.3;
    s.roll_rad = 0.1;
    s.pitch_rad = -0.2;
    s.rocker_rad = 0.15;
    s.bogie_left_rad = -0.1;
    s.bogie_right_rad = 0.25;
    RoverState up = s;
    up.rocker_rad += 1e-6;
    const auto a = wheel_centres(m, s), b = wheel_centres(m, up);
    const Vec3 z = R_site_rover(s) * Vec3::UnitZ();
    EXPECT_GT((b[0] - a[0]).dot(z), 0.0);  // left front up
    EXPECT_LT((b[3] - a[3]).dot(z), 0.0);  // right front down
    EXPECT_NEAR((a[1] - a[2]).norm(), (m.wheels[1].centre_rover_m - m.wheels[2].centre_rover_m).norm(), 1e-12);
    EXPECT_NEAR((a[4] - a[5]).norm(), (m.wheels[4].centre_rover_m - m.wheels[5].centre_rover_m).norm(), 1e-12);
    // Same state through the test's own kinematics.
    const auto mine = independent_wheel_centres(m, s);
    for (int i = 0; i < kWheels; ++i) EXPECT_NEAR((mine[i] - a[i]).norm(), 0.0, 1e-12) << kWheelNames[i];
}

TEST(Settle, WheelOverAHoleIsReportedNotDiverged) {
    const RoverModel m = builtin_mer();
    // A 0.6 m square hole under the left front wheel.
    const Terrain t = build_or_die(grid_mesh(-3, -3, 120, 120, 0.05, [](double, double) { return 0.0; },
                                             [](double x, double y) {
                                                 return !(std::abs(x - 0.66) < 0.3 && std::abs(y - 0.53) < 0.3);
                                             }));
    RoverState s;
    const SettleResult r = settle_cold(m, t, {0, 0, 0}, s);
    EXPECT_FALSE(r.wheels[0].has_surface);
    EXPECT_FALSE(r.wheels[0].in_contact);
    EXPECT_EQ(r.contacts, 5);
    EXPECT_TRUE(r.flags & kFlagLiftOff);
    EXPECT_TRUE(r.flags & kFlagOffTerrain);
    // The other five still stand on the ground, the chassis level and finite.
    for (int i = 1; i < kWheels; ++i) EXPECT_TRUE(r.wheels[i].in_contact) << i;
    EXPECT_NEAR(s.roll_rad, 0.0, 1e-6);
    EXPECT_TRUE(std::isfinite(s.z_m));
}

TEST(Settle, StepTooHighForTheBogieHitsTheLimitAndLiftsAWheel) {
    RoverModel m = builtin_mer();
    m.bogie_min_rad = deg_to_rad(-2);
    m.bogie_max_rad = deg_to_rad(2);
    m.rocker_min_rad = deg_to_rad(-2);
    m.rocker_max_rad = deg_to_rad(2);
    // A 0.25 m high block under the left middle wheel: the suspension cannot articulate that far.
    const Terrain t = build_or_die(grid_mesh(-3, -3, 300, 300, 0.02, [](double x, double y) {
        return (std::abs(x) < 0.15 && std::abs(y - 0.53) < 0.2) ? 0.25 : 0.0;
    }));
    RoverState s;
    const SettleResult r = settle_cold(m, t, {0, 0, 0}, s);
    EXPECT_TRUE(r.flags & kFlagJointLimit);
    EXPECT_TRUE(r.flags & kFlagLiftOff);
    EXPECT_LT(r.contacts, 6);
    EXPECT_TRUE(std::isfinite(s.z_m) && std::isfinite(s.roll_rad));
    // No wheel sinks into the terrain by more than the contact tolerance.
    for (const WheelContact& w : r.wheels)
        if (w.has_surface) { EXPECT_GT(w.gap_m, -2e-3); }
}

TEST(Settle, ScratchReusedOnAnotherTerrainGivesTheSameAnswerAsAFreshOne) {
    const RoverModel m = builtin_mer();
    const Terrain a = build_or_die(tilted_plane(deg_to_rad(10.0), 0.0, 5.0, 0.25));
    const Terrain b = build_or_die(tilted_plane(deg_to_rad(20.0), 1.0, 5.0, 0.5));
    SettleScratch shared;
    RoverState s = initial_guess(m, a, {0, 0, 0});
    settle(m, a, s.pose, s, shared);
    RoverState s1 = initial_guess(m, b, {0, 0, 0}), s2 = s1;
    SettleScratch fresh;
    settle(m, b, s1.pose, s1, shared);
    settle(m, b, s2.pose, s2, fresh);
    EXPECT_EQ(s1.z_m, s2.z_m);
    EXPECT_EQ(s1.roll_rad, s2.roll_rad);
    EXPECT_NEAR(tilt_rad(s1), deg_to_rad(20.0), 1e-6);
}

// The contact set gravity chooses. With the rockers and bogies locked
// (limits of +-0.001 degree) the rover is a rigid body on six wheels; with
// one wheel on a block (4, 10 or 20 cm; under lf, lm, lr or rf) it can rest
// on several triples of wheels. Gravity picks, among the triples that hold every other wheel out
// of the ground and have the centre of mass over their triangle, the one with
// the lowest centre of mass. The test finds it by brute force over all
// twenty triples with its own forward kinematics, then asks the settle.
namespace {

RoverModel locked_mer() {
    RoverModel m = builtin_mer();
    m.rocker_min_rad = m.bogie_min_rad = deg_to_rad(-0.001);
    m.rocker_max_rad = m.bogie_max_rad = deg_to_rad(0.001);
    return m;
}

struct Support {
    std::array<int, 3> w{};
    RoverState s;
    double com_z = 0;
};

// Gravity's answer for a rigid rover at a pose on ground made of flat
// patches (heights `ground`), by brute force over all twenty triples.
std::optional<Support> gravity_support(const RoverModel& m, const std::function<double(double, double)>& ground,
                                       Pose2 pose) {
    const double r = m.wheel_radius_m;
    std::optional<Support> best;
    for (int i = 0; i < kWheels; ++i)
        for (int j = i + 1; j < kWheels; ++j)
            for (int k = j + 1; k < kWheels; ++k) {
                // z, roll, pitch with those three centres one radius above their ground (Newton, numeric Jacobian).
                RoverState s;
                s.pose = pose;
                s.z_m = r;
                auto residual = [&](const RoverState& st) {
                    const auto c = independent_wheel_centres(m, st);
                    return Vec3(c[i].z() - ground(c[i].x(), c[i].y()) - r, c[j].z() - ground(c[j].x(), c[j].y()) - r,
                                c[k].z() - ground(c[k].x(), c[k].y()) - r);
                };
                bool solved = false;
                for (int it = 0; it < 30 && !solved; ++it) {
                    const Vec3 f = residual(s);
                    if (f.norm() < 1e-12) solved = true;
                    Eigen::Matrix3d J;
                    for (int q = 0; q < 3; ++q) {
                        RoverState d = s;
                        double* v = q == 0 ? &d.z_m : q == 1 ? &d.roll_rad : &d.pitch_rad;
                        *v += 1e-7;
                        J.col(q) = (residual(d) - f) / 1e-7;
                    }
                    if (std::abs(J.determinant()) < 1e-9) break;  // collinear wheels: no unique support
                    const Vec3 dq = J.lu().solve(-f);
                    s.z_m += dq[0];
                    s.roll_rad += dq[1];
                    s.pitch_rad += dq[2];
                }
                if (!solved) continue;
                const auto c = independent_wheel_centres(m, s);
                bool clear = true;  // no other wheel below its ground
                for (int w = 0; w < kWheels; ++w) clear &= c[w].z() - ground(c[w].x(), c[w].y()) - r > -1e-6;
                if (!clear) continue;
                const Vec3 com = Vec3(s.pose.x_m, s.pose.y_m, s.z_m) + R_site_rover(s) * m.centre_of_mass_m;
                // Over the triangle of the three contacts (straight below their centres on flat patches).
                auto side = [&](int a, int b) {
                    const Vec2 u = c[b].head<2>() - c[a].head<2>(), v = com.head<2>() - c[a].head<2>();
                    return u.x() * v.y() - u.y() * v.x();
                };
                const double s1 = side(i, j), s2 = side(j, k), s3 = side(k, i);
                if (!((s1 > 0 && s2 > 0 && s3 > 0) || (s1 < 0 && s2 < 0 && s3 < 0))) continue;
                if (!best || com.z() < best->com_z) best = Support{{i, j, k}, s, com.z()};
            }
    return best;
}

void expect_support(const Support& want, const RoverState& s, const SettleResult& res) {
    EXPECT_NEAR(s.z_m, want.s.z_m, 1e-4);
    EXPECT_NEAR(rad_to_deg(s.roll_rad), rad_to_deg(want.s.roll_rad), 0.01);
    EXPECT_NEAR(rad_to_deg(s.pitch_rad), rad_to_deg(want.s.pitch_rad), 0.01);
    for (int w : want.w) EXPECT_TRUE(res.wheels[w].in_contact) << kWheelNames[w] << " carries the rover";
    EXPECT_FALSE(res.flags & kFlagUnstable);
}

// A block of `h` under the wheel `under` of a rover at the origin.
std::function<double(double, double)> block_under(const RoverModel& m, int under, double h) {
    const Vec3 at = m.wheels[under].centre_rover_m;
    return [at, h](double x, double y) { return (std::abs(x - at.x()) < 0.25 && std::abs(y - at.y()) < 0.25) ? h : 0.0; };
}

}  // namespace

TEST(Settle, WithJointsLockedGravityChoosesTheStableSupportWithTheLowestCentreOfMass) {
    const RoverModel m = locked_mer();
    for (int under : {0, 1, 2, 4})
        for (double h : {0.04, 0.1, 0.2}) {
            SCOPED_TRACE(std::to_string(h) + " m under " + kWheelNames[under]);
            const auto ground = block_under(m, under, h);
            const Terrain t = build_or_die(grid_mesh(-3, -3, 300, 300, 0.02, ground));
            const auto want = gravity_support(m, ground, {0, 0, 0});
            ASSERT_TRUE(want) << "the scene has a stable support";
            RoverState s;
            expect_support(*want, s, settle_cold(m, t, {0, 0, 0}, s));
        }
}

// The same while driving: each pose settled warm from the last (as the
// rehearsal does) over and off a block, so a support that was right at one
// pose must give way to gravity's at the next.
TEST(Settle, DrivingOverABlockWithJointsLockedEveryPoseRestsWhereGravityPutsIt) {
    const RoverModel m = locked_mer();
    for (int under : {0, 1}) {
        const auto ground = block_under(m, under, 0.1);
        const Terrain t = build_or_die(grid_mesh(-4, -3, 400, 300, 0.02, ground));
        RoverState s = initial_guess(m, t, {-1.2, 0, 0});
        SettleScratch scratch;
        for (double x = -1.2; x <= 1.2 + 1e-9; x += 0.02) {
            SCOPED_TRACE("block under " + std::string(kWheelNames[under]) + ", rover at x = " + std::to_string(x));
            const Pose2 p{x, 0.0, 0.0};
            const SettleResult res = settle(m, t, p, s, scratch);
            // Poses with a wheel within reach of the block's edge (a wheel is
            // round: it meets the edge before its centre is over the block)
            // are not flat patches: skip them.
            bool on_rim = false;
            const double reach = m.wheel_radius_m + 0.03;
            for (const Vec3& c : independent_wheel_centres(m, s))
                for (double dx : {-reach, 0.0, reach})
                    for (double dy : {-reach, 0.0, reach}) on_rim |= ground(c.x() + dx, c.y() + dy) != ground(c.x(), c.y());
            if (on_rim) continue;
            const auto want = gravity_support(m, ground, p);
            ASSERT_TRUE(want);
            expect_support(*want, s, res);
        }
    }
}

// Undulating ground with stiff joints (bogies +-5 deg, rocker +-8): both
// bogies at their limits, the middle wheels lifted, the rover on four
// wheels. Moved a millimetre at a time, every settle must hold it on at
// least three wheels: a rigid body resting on a surface always has three
// supports. The settle once ran out of iterations here (where a middle wheel
// touches down and the rounds swap wheels) and returned a pose with no
// wheel on the ground (after 33 mm): a false "fewer than three wheels
// touch" stop. Each settle here costs 10-40 ms (up to 500 iterations, the
// wheels' terrain caches refilled again and again): slow, not yet fixed.
TEST(Settle, OnUndulatingGroundWithStiffJointsEveryMillimetreKeepsThreeWheelsDown) {
    const RoverModel m = test_scenes::stiff_mer(5.0, 8.0);
    const Terrain t = test_scenes::undulating_ground(-3, -3, 150);
    const double yaw = deg_to_rad(-94.33);
    Pose2 p{0.1327, -0.3901, yaw};
    RoverState s = initial_guess(m, t, p);
    SettleScratch scratch;
    settle(m, t, p, s, scratch);
    ASSERT_TRUE(settle(m, t, p, s, scratch).converged);
    int at_limits = 0;
    // (Under the sanitizers, tests/sanitizer_build.hpp, 36 mm: past the 33 where it failed.)
    const int steps = testing_build::kSanitizerBuild ? 36 : 45;
    for (int k = 1; k <= steps; ++k) {
        p.x_m += 0.001 * std::cos(yaw);
        p.y_m += 0.001 * std::sin(yaw);
        const SettleResult r = settle(m, t, p, s, scratch);
        ASSERT_TRUE(r.converged) << "after " << k << " mm";
        ASSERT_GE(r.contacts, 3) << "after " << k << " mm";
        at_limits += (r.flags & kFlagJointLimit) != 0;
    }
    EXPECT_EQ(at_limits, steps) << "the scene must hold joints at their limits";
}

// The line search measures a wheel that moved less than reuse_contact_m
// against the triangle it was on (sim/settle.hpp): every row of a drive over
// rocky ground stays within the accuracy of the drive that searches
// every time -- 1 mm in position, 0.05 degree in attitude and suspension --
// with the same verdicts, and every wheel it puts down touches the terrain
// (no point of it nearer the wheel's centre than a radius less 1 mm). Where
// a wheel rests on two features at once either is its contact, so the
// contact points themselves may differ. The ground: 0.1 m cells, rolling,
// with rocks 5-15 cm high and 10-30 cm across in the wheels' path; the drive
// crosses them straight and on a 6 m radius.
TEST(Settle, ReusedContactsKeepEveryRowWithinAMillimetreOfTheFullSearch) {
    std::vector<std::array<double, 4>> rocks;  // x, y, radius, height
    uint64_t seed = 99;
    auto uniform = [&] {
        seed = seed * 6364136223846793005ULL + 1442695040888963407ULL;
        return double(seed >> 11) / double(1ULL << 53);
    };
    for (int k = 0; k < 60; ++k) rocks.push_back({-6 + 18 * uniform(), -3 + 6 * uniform(), 0.05 + 0.1 * uniform(), 0.05 + 0.1 * uniform()});
    const Terrain t = build_or_die(grid_mesh(-8, -6, 220, 120, 0.1, [&](double x, double y) {
        double z = 0.2 * std::sin(0.3 * x) * std::cos(0.25 * y) + 0.03 * std::sin(1.1 * x + 0.3) * std::sin(0.9 * y);
        for (const auto& r : rocks) {
            const double q = ((x - r[0]) * (x - r[0]) + (y - r[1]) * (y - r[1])) / (r[2] * r[2]);
            if (q < 1) z += r[3] * std::sqrt(1 - q);
        }
        return z;
    }));
    const RoverModel m = builtin_mer();
    const std::vector<Command> cmds = {arc_command(8.0), arc_command(6.0, 6.0)};
    RehearsalOptions exact, reuse;
    exact.settle.reuse_contact_m = 0.0;
    ASSERT_GT(reuse.settle.reuse_contact_m, 0.0);
    const Rehearsal a = rehearse(m, t, cmds, {-6, 0, 0}, exact);
    const Rehearsal b = rehearse(m, t, cmds, {-6, 0, 0}, reuse);
    ASSERT_EQ(a.completed, b.completed);
    ASSERT_EQ(a.samples.size(), b.samples.size());
    ASSERT_GT(a.samples.size(), 1000u);
    ASSERT_EQ(a.events.size(), b.events.size());
    for (size_t i = 0; i < a.events.size(); ++i) EXPECT_EQ(a.events[i].code, b.events[i].code) << i;
    double worst_m = 0.0, worst_deg = 0.0, worst_sink_m = 0.0, worst_off_m = 0.0;
    for (size_t i = 0; i < a.samples.size(); ++i) {
        const RoverState& p = a.samples[i].state;
        const RoverState& q = b.samples[i].state;
        worst_m = std::max({worst_m, (p_site_rover(p) - p_site_rover(q)).norm()});
        const std::array<Vec3, kWheels> centres = wheel_centres(m, q);
        for (int w = 0; w < kWheels; ++w) {
            if (!(b.samples[i].contact_mask & (1u << w))) continue;
            const SurfacePoint nearest = t.closest_point(centres[w], 0.5);
            ASSERT_TRUE(nearest.found);
            worst_sink_m = std::max(worst_sink_m, m.wheel_radius_m - nearest.distance_m);
            worst_off_m = std::max(worst_off_m, std::abs((b.samples[i].contact_m[w] - centres[w]).norm() - m.wheel_radius_m));
        }
        for (const double d : {p.roll_rad - q.roll_rad, p.pitch_rad - q.pitch_rad, p.pose.yaw_rad - q.pose.yaw_rad,
                               p.rocker_rad - q.rocker_rad, p.bogie_left_rad - q.bogie_left_rad,
                               p.bogie_right_rad - q.bogie_right_rad})
            worst_deg = std::max(worst_deg, std::abs(rad_to_deg(d)));
    }
    std::printf("[ reuse ] worst row difference: %.3g mm, %.3g deg; a wheel sunk %.3g mm, a contact %.3g mm off its rim\n",
                1000 * worst_m, worst_deg, 1000 * worst_sink_m, 1000 * worst_off_m);
    EXPECT_LT(worst_m, 1e-3);
    EXPECT_LT(worst_sink_m, 1e-3);
    EXPECT_LT(worst_off_m, 1e-3);
    EXPECT_LT(worst_deg, 0.05);
}
