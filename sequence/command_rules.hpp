// Command limits of a team's flight rules, checked on the sequence itself
// (no rehearsal needed): the longest ARC, the tightest radius, the largest
// turn, the total wheel distance and the drive time at the rover's speeds.
// Violations use sim/check.hpp's RuleViolation (no pose: the caller places
// them at the command's start when it has a rehearsal). The limits
// themselves (CommandLimits) are plain data in sim/check.hpp.
#pragma once

#include "sim/check.hpp"
#include "sim/motion.hpp"
#include "sim/rover_model.hpp"

#include <limits>
#include <string>
#include <vector>

namespace traverse {

namespace rule {
inline constexpr const char* kArcLength = "arc_length";
inline constexpr const char* kArcRadius = "arc_radius";
inline constexpr const char* kTurnAngle = "turn_angle";
inline constexpr const char* kTotalDistance = "total_distance";
inline constexpr const char* kDriveTime = "drive_time";
}  // namespace rule

// The codes of the command-limit rules, in report order.
const std::vector<std::string>& command_rule_codes();

// Commanded duration of each command at the rover's speeds (no slip), with
// absolute turns measured from the heading the sequence reaches without slip.
std::vector<double> commanded_durations_s(const std::vector<Command>& commands, const RoverModel& rover,
                                          double start_yaw_rad);

std::vector<RuleViolation> check_command_limits(const std::vector<Command>& commands, const CommandLimits& limits,
                                                const RoverModel& rover, double start_yaw_rad);

}  // namespace traverse
