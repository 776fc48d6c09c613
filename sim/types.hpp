// Plain value types shared by every module: vectors, poses and the rover's
// kinematic state. Site frame: x east, y north, z up, metres. Rover frame:
// x forward, y left, z up. Attitude is intrinsic Z-Y-X (yaw, pitch, roll) with
// pitch nose-up positive and roll right-side-down positive.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>

namespace traverse {

using Vec2 = Eigen::Vector2d;
using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

constexpr double kPi = std::numbers::pi;
constexpr double deg_to_rad(double deg) { return deg * kPi / 180.0; }
constexpr double rad_to_deg(double rad) { return rad * 180.0 / kPi; }

// Wrap an angle to (-pi, pi].
inline double wrap_angle_rad(double a) {
    a = std::remainder(a, 2.0 * kPi);
    return a <= -kPi ? a + 2.0 * kPi : a;
}

// The independent coordinates a command drives: horizontal position and heading.
struct Pose2 {
    double x_m = 0.0;
    double y_m = 0.0;
    double yaw_rad = 0.0;  // heading of rover x projected on the horizontal, CCW from east
};

// The full configuration of a rocker-bogie rover (the paper's 10 states less
// the wheel spins): Pose2 plus the dependent coordinates settle() solves for.
struct RoverState {
    Pose2 pose;
    double z_m = 0.0;            // rover frame origin height, site frame
    double roll_rad = 0.0;       // right side down positive
    double pitch_rad = 0.0;      // nose up positive
    double rocker_rad = 0.0;     // left rocker, front end up positive; right = -left (differential)
    double bogie_left_rad = 0.0; // front end up positive, relative to its rocker
    double bogie_right_rad = 0.0;
};

// Rotation taking rover-frame vectors to the site frame.
inline Mat3 R_site_rover(double yaw_rad, double pitch_rad, double roll_rad) {
    return (Eigen::AngleAxisd(yaw_rad, Vec3::UnitZ()) *
            Eigen::AngleAxisd(-pitch_rad, Vec3::UnitY()) *
            Eigen::AngleAxisd(roll_rad, Vec3::UnitX()))
        .toRotationMatrix();
}

inline Mat3 R_site_rover(const RoverState& s) {
    return R_site_rover(s.pose.yaw_rad, s.pitch_rad, s.roll_rad);
}

inline Vec3 p_site_rover(const RoverState& s) { return {s.pose.x_m, s.pose.y_m, s.z_m}; }

// Tilt: angle between the chassis z axis and the vertical.
inline double tilt_rad(const RoverState& s) {
    const double c = std::cos(s.roll_rad) * std::cos(s.pitch_rad);
    return std::acos(std::clamp(c, -1.0, 1.0));
}

}  // namespace traverse
