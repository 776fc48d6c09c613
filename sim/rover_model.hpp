// The rocker-bogie rover as a constant model: pivots, wheels, joint limits and
// drive rates. Geometry is given in the rover frame with the suspension at
// rest (all joint angles zero). Plain data: assets/ fills it from the built-in
// MER definition, a rover-model JSON file or a URDF.
#pragma once

#include "sim/types.hpp"

#include <array>
#include <string>
#include <vector>

namespace traverse {

enum class Side { Left = 0, Right = 1 };
enum class Link { Rocker = 0, Bogie = 1 };

// Wheel order everywhere (arrays, CSV columns): lf, lm, lr, rf, rm, rr.
constexpr int kWheels = 6;
constexpr std::array<const char*, kWheels> kWheelNames = {"lf", "lm", "lr", "rf", "rm", "rr"};

struct WheelMount {
    Side side = Side::Left;
    Link link = Link::Rocker;   // the link that carries the wheel axle
    Vec3 centre_rover_m{0, 0, 0};  // wheel centre at rest, rover frame
};

// A visual part for rendering: a mesh file posed with one link of the rover.
enum class VisualLink { Chassis, RockerLeft, RockerRight, BogieLeft, BogieRight, Wheel };
struct RoverVisual {
    VisualLink link = VisualLink::Chassis;
    int wheel = -1;                       // 0..5 when link == Wheel
    std::string mesh_path;                // absolute or relative to the model file
    Eigen::Matrix4d T_link_mesh = Eigen::Matrix4d::Identity();  // mesh frame in the link frame (rover frame at rest)
};

struct RoverModel {
    std::string name = "mer";
    double wheel_radius_m = 0.13;
    double wheel_width_m = 0.16;

    // Pivots at rest, rover frame. The rocker pivots sit on the differential axis.
    std::array<Vec3, 2> rocker_pivot_m{Vec3{0, 0, 0}, Vec3{0, 0, 0}};  // [left, right]
    std::array<Vec3, 2> bogie_pivot_m{Vec3{0, 0, 0}, Vec3{0, 0, 0}};   // [left, right]
    // Joint axes, rover frame, unit. A positive angle raises the link's front end
    // when the axis is -y (the default).
    Vec3 joint_axis{0.0, -1.0, 0.0};
    std::array<WheelMount, kWheels> wheels{};

    double rocker_min_rad = -0.5, rocker_max_rad = 0.5;
    double bogie_min_rad = -0.8, bogie_max_rad = 0.8;
    double max_tilt_rad = 30.0 * kPi / 180.0;
    double drive_speed_mps = 0.0375;
    double turn_rate_radps = 2.0 * kPi / 180.0;

    // Rendering: the chassis body as a box (used when no meshes are given).
    Vec3 chassis_centre_m{0, 0, 0.25};
    Vec3 chassis_size_m{1.0, 0.9, 0.25};
    // Collision geometry of the body (chassis and what it carries; not the
    // suspension or the wheels): boxes fixed to the chassis, rover frame.
    // Empty: the chassis box above. The rehearsal reports the clearance
    // between them and the terrain at every pose (sim/clearance.hpp).
    struct BodyBox {
        Vec3 centre_m{0, 0, 0};
        Vec3 size_m{0, 0, 0};  // full extents along the rover axes
    };
    std::vector<BodyBox> body_boxes;
    // The centre of mass, rover frame, for the static-stability check.
    Vec3 centre_of_mass_m{0, 0, 0.2};
    std::vector<RoverVisual> visuals;
    std::vector<std::string> notes;  // what an importer assumed, for the user
};

// Checks the model is a usable rocker-bogie: finite numbers, limits ordered,
// a positive wheel radius, wheels on both sides. Returns a list of problems.
std::vector<std::string> validate(const RoverModel& model);

}  // namespace traverse
