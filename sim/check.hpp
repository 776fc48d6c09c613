// Checking a rehearsed drive against flight rules: keep-out zones (with
// per-zone margins, for the rover centre or its footprint), keep-in
// corridors, tilt, stability, suspension joints at their limits, wheels off
// the ground, the contact solver, leaving the terrain, chassis clearance and
// the goal. Every violation carries the command, the progress within it, the
// pose and a sentence for the driver. The command limits (longest ARC, ...)
// need no rehearsal and live in sequence/command_rules.hpp.
//
// Plain structs in and out: the rules come from assets/rules_io.hpp (defaults
// from the rover model), the rehearsal from sim/rehearsal.hpp. The same
// evaluation serves the nominal check and every Monte Carlo sample of
// sim/dispersion.hpp, which is why it is cheap (one pass over the poses,
// bounding-box rejects before any polygon test).
//
// The rehearsal a check reads runs without the rehearsal's own keep-out stop
// (RehearsalOptions::keepout = null): the check finds every zone the
// commanded drive would enter, with margins, and says where the rover would
// halt, and the dispersion can count each zone separately.
#pragma once

#include "sim/rehearsal.hpp"
#include "sim/rover_model.hpp"
#include "sim/zones.hpp"

#include <limits>
#include <optional>
#include <string>
#include <vector>

namespace traverse {

// Stable rule identifiers (check JSON "code", the rules file's keys).
namespace rule {
inline constexpr const char* kKeepout = "keepout";
inline constexpr const char* kKeepin = "keepin";
inline constexpr const char* kTilt = "tilt";
inline constexpr const char* kStability = "stability";
inline constexpr const char* kJointLimit = "joint_limit";
inline constexpr const char* kLiftOff = "lift_off";
inline constexpr const char* kSettle = "settle";
inline constexpr const char* kTerrain = "terrain";
inline constexpr const char* kStopped = "stopped";
inline constexpr const char* kClearance = "clearance";
inline constexpr const char* kGoal = "goal";
}  // namespace rule

// Which part of the rover a zone test looks at.
enum class ZoneReference {
    Centre,     // the rover reference point (the seed paper: the drive halts if the centre enters)
    Footprint,  // the rectangle round the six wheels' outer edges
};

struct ZoneMargin {
    std::string zone;  // keep-out zone name
    double margin_m = 0.0;
};

// The rules a rehearsal is checked against. Defaults: default_rules().
struct CheckRules {
    // Keep-out: entering a zone grown by its margin is a violation.
    bool keepout = true;
    ZoneReference keepout_reference = ZoneReference::Centre;
    double keepout_margin_m = 0.0;           // every zone, unless listed in zone_margins
    std::vector<ZoneMargin> zone_margins;    // per-zone margins
    // Keep-in: the reference must stay inside a corridor, at least margin from its edge.
    bool keepin = true;
    ZoneReference keepin_reference = ZoneReference::Centre;
    double keepin_margin_m = 0.0;
    bool tilt = true;
    double max_tilt_deg = 30.0;              // default: the rover model's limit
    bool stability = true;                   // centre of mass inside the support polygon
    bool joint_limit = true;
    double joint_limit_max_m = 0.0;          // longest stretch (rover path, m) a joint may sit at a limit
    bool lift_off = true;
    double lift_off_max_m = 0.5;             // longest distance one wheel may travel off the ground
    bool settle = true;                      // every pose's wheel contacts solved
    bool clearance = true;
    double min_clearance_m = 0.0;            // body-terrain clearance below this is a violation
    bool goal = true;                        // end pose within the scenario goal's tolerance
};

// Command limits (checked by sequence/command_rules.hpp on the sequence
// itself). +inf (0 for min_radius_m) means no limit; the defaults are none
// beyond what the command language refuses (sequence/parser.hpp).
struct CommandLimits {
    double max_arc_m = std::numeric_limits<double>::infinity();             // one ARC's |length|
    double min_radius_m = 0.0;                                              // |radius| of a curved ARC
    double max_turn_deg = std::numeric_limits<double>::infinity();          // one TURN's angle (absolute: the change)
    double max_total_distance_m = std::numeric_limits<double>::infinity();  // sum of |ARC length|
    double max_drive_time_s = std::numeric_limits<double>::infinity();      // at the rover's drive speed and turn rate
};

// Defaults from the rover model: its tilt limit; the rest as documented (docs/check.md).
CheckRules default_rules(const RoverModel& rover);

// An optional end-pose goal (the scenario's "goal").
struct Goal {
    Vec2 p_m{0, 0};
    double tolerance_m = 0.5;
    std::optional<double> yaw_rad;           // when set, the heading must also match
    double yaw_tolerance_rad = 0.0;
};

// What a check needs besides the rehearsal.
struct CheckContext {
    const RoverModel* rover = nullptr;
    const std::vector<Zone>* keepout = nullptr;  // may be null
    const std::vector<Zone>* keepin = nullptr;   // corridors; null or empty: no keep-in rule
    std::optional<Goal> goal;
};

struct RuleViolation {
    std::string code;       // rule::k...
    std::string zone;       // keepout / keepin: the zone's name
    int command = -1;       // 0-based; -1: the start pose or the whole drive
    double progress = 0.0;  // fraction of that command done
    size_t sample = 0;      // index into Rehearsal::samples
    RoverState state;       // the pose there
    double value = std::numeric_limits<double>::quiet_NaN();  // what was measured, in the rule's unit
    double limit = std::numeric_limits<double>::quiet_NaN();  // the limit it broke
    // For a rover driver; "{at}" stands for the position (state), written in
    // the user's frame by the caller (assets' event_text()).
    std::string message;
};

// Every rule broken by the rehearsal, in drive order. `zone_entered`, when
// given, receives one flag per keep-out zone (context.keepout order): the
// zone (grown by its margin) was entered.
std::vector<RuleViolation> check_rehearsal(const Rehearsal& r, const CheckContext& context, const CheckRules& rules,
                                           std::vector<char>* zone_entered = nullptr);

// The margin that applies to a keep-out zone.
double zone_margin_m(const CheckRules& rules, const std::string& zone);

// One row of the per-command table (check JSON "commands", summary.json).
struct CommandRow {
    int index = 0;
    bool driven = false;        // the rehearsal reached this command
    bool completed = false;     // ... and finished it
    RoverState start, end;
    double distance_m = 0.0;    // rover path length in this command
    double duration_s = 0.0;    // at the rover's drive speed and turn rate (slip makes turns longer)
    double max_tilt_deg = 0.0;
    double min_clearance_m = std::numeric_limits<double>::quiet_NaN();  // NaN when the rehearsal has no clearance
    std::vector<std::string> events;  // codes of the rehearsal's events and stops in this command
};
std::vector<CommandRow> command_table(const Rehearsal& r);

// The body clearance of a sample when the rehearsal measures it (issue 10),
// else NaN.
double sample_clearance_m(const Sample& s);

// Geometry used by the zone rules, exposed for tests.
// Distance from p to the zone's area: 0 inside, else to the nearest edge.
double distance_to_zone_m(const Zone& zone, Vec2 p_m);
// Signed depth of p inside the zone: > 0 inside (distance to the nearest
// edge), < 0 outside (minus the distance to the zone).
double depth_in_zone_m(const Zone& zone, Vec2 p_m);
// The rover footprint at a pose: the rectangle round the wheels' outer
// edges (rover frame at rest, turned by the heading), counter-clockwise.
std::array<Vec2, 4> footprint(const RoverModel& rover, const Pose2& pose);

}  // namespace traverse
