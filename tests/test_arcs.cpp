// ARCs on a slope: the radius is in the rover's plane (the seed paper's
// heading rate from the wheel velocities projected on the terrain, eq 6-7).
// On a plane the rover's origin then runs on a circle of radius R in a plane
// parallel to the ground, which has a closed form to check against.
#include "assets/rover_io.hpp"
#include "sim/rehearsal.hpp"
#include "sim/synthetic_terrain.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace traverse {
namespace {

// Start heading east along the contour of a plane rising north at alpha;
// after an in-plane turn phi = L / R to the left the heading (projected) and
// the horizontal position are those of the circle's point.
TEST(Arcs, OnATwentyDegreeSlopeAnArcIsACircleInTheSlopesPlane) {
    const double alpha = deg_to_rad(20.0), R = 4.0;
    const Terrain t = build_or_die(tilted_plane(alpha, deg_to_rad(90.0), 14.0, 0.25));
    const RoverModel m = builtin_mer();
    for (double L : {1.0, 3.0, 6.0, 2 * kPi * R * 0.75}) {
        const Rehearsal r = rehearse(m, t, {arc_command(L, R)}, {0, 0, 0});
        ASSERT_TRUE(r.completed) << L;
        const double phi = L / R;
        const double yaw = std::atan2(std::sin(phi) * std::cos(alpha), std::cos(phi));
        const RoverState& e = r.samples.back().state;
        EXPECT_NEAR(rad_to_deg(wrap_angle_rad(e.pose.yaw_rad - yaw)), 0.0, 0.1) << "L = " << L;
        EXPECT_NEAR(e.pose.x_m, R * std::sin(phi), 0.01) << "L = " << L;
        EXPECT_NEAR(e.pose.y_m, R * (1 - std::cos(phi)) * std::cos(alpha), 0.01) << "L = " << L;
    }
    // A full circle comes back to where it started, facing the same way.
    const Rehearsal full = rehearse(m, t, {arc_command(2 * kPi * R, R)}, {0, 0, 0});
    EXPECT_NEAR(full.samples.back().state.pose.x_m, 0.0, 0.01);
    EXPECT_NEAR(full.samples.back().state.pose.y_m, 0.0, 0.01);
    EXPECT_NEAR(rad_to_deg(wrap_angle_rad(full.samples.back().state.pose.yaw_rad)), 0.0, 0.1);
}

// On a crater wall -- a cone sloping alpha, rising outwards -- the contour
// at radius rho is a horizontal circle whose curvature within the wall (its
// geodesic curvature) is cos(alpha) / rho: the ARC of radius rho / cos(alpha)
// in the rover's plane follows it. (Turning ds / R about the vertical would
// need R = rho; the plane formula cos(roll) / cos(pitch) would drift up the
// wall: the normal turns with the rover here, which the pitch rate carries.)
TEST(Arcs, OnACraterWallTheArcOfTheWallsGeodesicRadiusFollowsTheContour) {
    const double alpha = deg_to_rad(20.0), rho = 10.0;
    const Terrain t = build_or_die(grid_mesh(-14, -14, 280, 280, 0.1, [&](double x, double y) {
        return std::tan(alpha) * (std::hypot(x, y) - rho);
    }));
    // Facing north at (rho, 0): counter-clockwise, the crater centre on the left.
    const Rehearsal r = rehearse(builtin_mer(), t, {arc_command(6.0, rho / std::cos(alpha))}, {rho, 0, kPi / 2});
    ASSERT_TRUE(r.completed);
    for (const Sample& s : r.samples)
        ASSERT_NEAR(std::hypot(s.state.pose.x_m, s.state.pose.y_m), rho, 0.02) << "at " << s.distance_m << " m";
    const RoverState& e = r.samples.back().state;
    const double around = std::atan2(e.pose.y_m, e.pose.x_m);  // the angle travelled round the centre
    EXPECT_NEAR(rad_to_deg(wrap_angle_rad(e.pose.yaw_rad - (around + kPi / 2))), 0.0, 0.1) << "tangent to the contour";
}

TEST(Arcs, OnLevelGroundTheHeadingTurnsByLengthOverRadius) {
    const Terrain t = build_or_die(tilted_plane(0.0, 0.0, 10.0, 0.25));
    const Rehearsal r = rehearse(builtin_mer(), t, {arc_command(3.0, -5.0)}, {0, 0, 0.4});
    EXPECT_NEAR(r.samples.back().state.pose.yaw_rad, 0.4 - 3.0 / 5.0, 1e-6);
}

}  // namespace
}  // namespace traverse
