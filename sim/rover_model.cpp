#include "sim/rover_model.hpp"

#include <cmath>
#include <string>

namespace traverse {

std::vector<std::string> validate(const RoverModel& m) {
    std::vector<std::string> problems;
    auto finite = [](const Vec3& v) { return v.allFinite(); };
    if (!(m.wheel_radius_m > 0.0 && m.wheel_radius_m < 10.0))
        problems.push_back("wheel_radius_m must be between 0 and 10 m");
    if (!(m.rocker_min_rad < m.rocker_max_rad)) problems.push_back("rocker limits must satisfy min < max");
    if (!(m.bogie_min_rad < m.bogie_max_rad)) problems.push_back("bogie limits must satisfy min < max");
    if (!(m.rocker_min_rad <= 0.0 && m.rocker_max_rad >= 0.0))
        problems.push_back("rocker limits must include the rest angle 0");
    if (!(m.bogie_min_rad <= 0.0 && m.bogie_max_rad >= 0.0))
        problems.push_back("bogie limits must include the rest angle 0");
    if (!(m.max_tilt_rad > 0.0 && m.max_tilt_rad < kPi / 2)) problems.push_back("max tilt must be between 0 and 90 degrees");
    if (!(m.drive_speed_mps > 0.0 && m.drive_speed_mps < 100.0)) problems.push_back("drive speed must be positive");
    if (!(m.turn_rate_radps > 0.0 && m.turn_rate_radps < 100.0)) problems.push_back("turn rate must be positive");
    if (!finite(m.joint_axis) || std::abs(m.joint_axis.norm() - 1.0) > 1e-6)
        problems.push_back("joint axis must be a unit vector");
    for (int s = 0; s < 2; ++s)
        if (!finite(m.rocker_pivot_m[s]) || !finite(m.bogie_pivot_m[s]))
            problems.push_back("pivot positions must be finite");
    int left = 0, right = 0, bogie_left = 0, bogie_right = 0;
    for (const WheelMount& w : m.wheels) {
        if (!finite(w.centre_rover_m)) problems.push_back("wheel positions must be finite");
        (w.side == Side::Left ? left : right)++;
        if (w.link == Link::Bogie) (w.side == Side::Left ? bogie_left : bogie_right)++;
    }
    if (left != 3 || right != 3) problems.push_back("a rocker-bogie has three wheels on each side");
    // The rover frame's y axis points left: a wheel on the wrong side would
    // put both of one side's contacts under the other's rocker.
    for (int i = 0; i < kWheels; ++i) {
        const WheelMount& w = m.wheels[i];
        const double y = w.centre_rover_m.y();
        if (std::isfinite(y) && (w.side == Side::Left ? !(y > 0.0) : !(y < 0.0)))
            problems.push_back(std::string("wheel ") + kWheelNames[i] + " is a " + (w.side == Side::Left ? "left" : "right") +
                               " wheel at y = " + std::to_string(y) + " m; the rover's y axis points left, so " +
                               (w.side == Side::Left ? "left wheels need y > 0" : "right wheels need y < 0"));
    }
    if (!(m.chassis_size_m.allFinite() && m.chassis_size_m.minCoeff() > 0.0))
        problems.push_back("chassis size must be positive in every extent (metres along the rover's x, y, z)");
    if (bogie_left == 0 || bogie_right == 0 || bogie_left == 3 || bogie_right == 3)
        problems.push_back("each side needs wheels on both the rocker and the bogie");
    return problems;
}

}  // namespace traverse
