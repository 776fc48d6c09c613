#include "sequence/command_rules.hpp"

#include <cmath>
#include <cstdio>

namespace traverse {
namespace {

std::string num(double v) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%g", v);
    return buf;
}

RuleViolation violation(const char* code, int command, double value, double limit, std::string message) {
    RuleViolation v;
    v.code = code;
    v.command = command;
    v.value = value;
    v.limit = limit;
    v.message = std::move(message);
    return v;
}

// The heading change each command asks for, without slip.
std::vector<double> turn_angles_rad(const std::vector<Command>& commands, double yaw) {
    std::vector<double> out;
    for (const Command& c : commands) {
        if (c.kind == Command::Kind::Arc) {
            out.push_back(0.0);
            if (std::isfinite(c.radius_m)) yaw = wrap_angle_rad(yaw + c.length_m / c.radius_m);
        } else if (c.turn_absolute) {
            const double d = wrap_angle_rad(c.turn_rad - yaw);
            out.push_back(std::abs(d) < 1e-7 ? 0.0 : d);
            yaw = c.turn_rad;
        } else {
            out.push_back(c.turn_rad);
            yaw = wrap_angle_rad(yaw + c.turn_rad);
        }
    }
    return out;
}

}  // namespace

const std::vector<std::string>& command_rule_codes() {
    static const std::vector<std::string> codes = {rule::kArcLength, rule::kArcRadius, rule::kTurnAngle,
                                                   rule::kTotalDistance, rule::kDriveTime};
    return codes;
}

std::vector<double> commanded_durations_s(const std::vector<Command>& commands, const RoverModel& rover,
                                          double start_yaw_rad) {
    const std::vector<double> turns = turn_angles_rad(commands, start_yaw_rad);
    std::vector<double> out;
    for (size_t i = 0; i < commands.size(); ++i)
        out.push_back(commands[i].kind == Command::Kind::Arc ? std::abs(commands[i].length_m) / rover.drive_speed_mps
                                                             : std::abs(turns[i]) / rover.turn_rate_radps);
    return out;
}

std::vector<RuleViolation> check_command_limits(const std::vector<Command>& commands, const CommandLimits& l,
                                                const RoverModel& rover, double start_yaw_rad) {
    std::vector<RuleViolation> out;
    const std::vector<double> turns = turn_angles_rad(commands, start_yaw_rad);
    double total_m = 0.0, total_s = 0.0;
    bool distance_reported = false, time_reported = false;
    const std::vector<double> dt = commanded_durations_s(commands, rover, start_yaw_rad);
    for (size_t i = 0; i < commands.size(); ++i) {
        const Command& c = commands[i];
        const int k = int(i);
        if (c.kind == Command::Kind::Arc) {
            const double L = std::abs(c.length_m);
            if (L > l.max_arc_m)
                out.push_back(violation(rule::kArcLength, k, L, l.max_arc_m,
                                        "ARC of " + num(L) + " m is longer than the " + num(l.max_arc_m) +
                                            " m allowed in one command; split it"));
            if (std::isfinite(c.radius_m) && std::abs(c.radius_m) < l.min_radius_m)
                out.push_back(violation(rule::kArcRadius, k, std::abs(c.radius_m), l.min_radius_m,
                                        "ARC radius " + num(std::abs(c.radius_m)) + " m is tighter than the " +
                                            num(l.min_radius_m) + " m minimum; use a wider arc or TURN in place"));
            total_m += L;
        } else {
            const double deg = std::abs(rad_to_deg(turns[i]));
            if (deg > l.max_turn_deg)
                out.push_back(violation(rule::kTurnAngle, k, deg, l.max_turn_deg,
                                        "TURN of " + num(deg) + " deg is larger than the " + num(l.max_turn_deg) +
                                            " deg allowed in one command; split it"));
        }
        total_s += dt[i];
        if (total_m > l.max_total_distance_m && !distance_reported) {
            distance_reported = true;
            out.push_back(violation(rule::kTotalDistance, k, total_m, l.max_total_distance_m,
                                    "the drive reaches " + num(total_m) + " m of ARCs in this command, beyond the " +
                                        num(l.max_total_distance_m) + " m allowed for the sequence"));
        }
        if (total_s > l.max_drive_time_s && !time_reported) {
            time_reported = true;
            out.push_back(violation(rule::kDriveTime, k, total_s, l.max_drive_time_s,
                                    "the drive takes " + num(std::round(total_s)) + " s by the end of this command " +
                                        "at the rover's speeds, beyond the " + num(l.max_drive_time_s) + " s allowed"));
        }
    }
    return out;
}

}  // namespace traverse
