// Rehearsal: drive a command sequence over a terrain, settling the rover at
// every step (configuration kinematics), optionally with physical effects
// (slip) that change how far and which way each step really goes.
//
// Built to be re-run: the models are const and shared, a run is a pure
// function of (models, commands, start, options), and every command's start
// state is kept so that rehearse_from() re-runs only from an edited command.
#pragma once

#include "sim/motion.hpp"
#include "sim/settle.hpp"
#include "sim/zones.hpp"

#include <functional>
#include <limits>
#include <string>
#include <vector>

namespace traverse {

// What one step asks of the effects: the nominal (no-slip) motion and the
// local situation. Effects change `motion` in place.
struct StepMotion {
    double along_m = 0.0;  // horizontal displacement along the heading
    double left_m = 0.0;   // horizontal displacement to the left of the heading
    double dyaw_rad = 0.0; // heading change
};

struct StepContext {
    const Command* command = nullptr;
    int command_index = 0;
    double wheel_step_m = 0.0;    // commanded wheel distance this step (signed); 0 for TURN
    double turn_step_rad = 0.0;   // commanded heading change this step (TURN)
    double curvature_1pm = 0.0;   // 1/radius for ARC, 0 straight
    double speed_mps = 0.0;       // nominal drive speed
    double command_distance_m = 0.0;  // wheel distance done so far in this command
    double command_progress = 0.0;    // fraction of the command's commanded motion done at the step's start
    double total_distance_m = 0.0;    // wheel distance done so far in the drive
    const RoverState* state = nullptr;  // settled state at the start of the step
    const SettleResult* contacts = nullptr;
    const Terrain* terrain = nullptr;
    const RoverModel* rover = nullptr;
};

// The interface the effects model implements (sim/effects.hpp).
class MotionEffects {
public:
    virtual ~MotionEffects() = default;
    virtual void apply(const StepContext& ctx, StepMotion& motion) const = 0;
};

struct RehearsalOptions {
    double step_m = 0.01;
    double step_rad = 0.5 * kPi / 180.0;
    SettleOptions settle;
    const MotionEffects* effects = nullptr;      // null: rigid no-slip kinematics
    const std::vector<Zone>* keepout = nullptr;  // null: none
    // Called now and then with the fraction of the commanded motion done.
    std::function<void(double)> progress;
};

struct Sample {
    double time_s = 0.0;
    int command = 0;
    double progress = 0.0;     // fraction of the command's commanded motion done
    double distance_m = 0.0;   // path length of the rover origin since the start
    double wheel_distance_m = 0.0;  // commanded wheel distance driven since the start
    RoverState state;
    std::array<Vec3, kWheels> contact_m{};  // contact point (or wheel centre minus radius when airborne)
    uint8_t contact_mask = 0;               // bit i: wheel i touches
    uint32_t flags = 0;                     // PoseFlag bits
    double clearance_m = std::numeric_limits<double>::infinity();  // body to terrain (sim/clearance.hpp); < 0: inside
};

struct Event {
    enum class Kind { Info, Warning, Violation, Stop };
    Kind kind = Kind::Info;
    int command = -1;     // -1: the start pose, before the first command
    size_t sample = 0;
    // Stable id: off_terrain, hole, keepout, blocked, drop, no_support, nan, effects, turn_not_converged
    // (stops); rock (a warning: the rover rocked onto another set of wheels within a substep); tilt, unstable, high_centre, not_converged, joint_limit, lift_off (conditions, reported when
    // they start; "<code>_end", an Info event, when they have been absent for kConditionGapS seconds).
    std::string code;
    std::string message;  // for a rover driver; "{at}" stands for at_m in the user's frame
    Vec3 at_m{0, 0, 0};   // where it happened, site frame
    bool at_drive_end = false;  // a condition's "_end" summary made because the drive ended while it was on
};

// The codes of the events that stop a drive or are violations (Event::Kind
// Stop and Violation), as an editor script's `expect violation CODE` names them.
inline const std::vector<std::string>& violation_codes() {
    static const std::vector<std::string> codes = {"off_terrain", "hole", "keepout", "blocked", "drop", "no_support",
                                                   "nan", "effects", "turn_not_converged", "tilt", "unstable",
                                                   "high_centre"};
    return codes;
}

// The kinematic climbing limit: a wheel rolls onto an edge or face whose
// contact lies less than this from straight below its axle; pushed into a
// steeper one it is blocked. A wheel alone then climbs a vertical step of up
// to r (1 - cos 85 deg) = 0.91 r (11.9 cm for MER's 13 cm wheels); the whole
// rover may stop lower, where its suspension jams (docs/kinematics.md). MER
// climbs rocks of about a wheel diameter, but by wheel traction pushing the
// wheel up the face; configuration kinematics has no forces, so it is
// conservative. Down, a wheel rolls off any ledge up to its radius; off a
// higher one it leaves the edge for ground more than a radius below (its
// contact falls that far within a sub-step): a drop.
constexpr double kMaxClimbAngleRad = 85.0 * 3.14159265358979323846 / 180.0;
// A wall that is not quite vertical -- a ditch in a DEM, whose wall spans one
// cell (84 degrees at 2 cm cells, 76 at 5 cm) -- is slid down, and the
// contact never reaches the axle's level. Off a ledge of height h, vertical
// or steeper than this, the wheel's centre comes down h - r (1 - cos) of it
// while its contact is steeper than this angle; more than r cos(angle) is a
// ledge higher than the radius: a drop. Faces leaning back further are
// rolled down.
constexpr double kSteepFaceRad = 70.0 * 3.14159265358979323846 / 180.0;

// A condition (tilt, lift-off, ...) counts as ended once it has been absent
// this long (rehearsal time, so the same at every step size; 2.5 s is about
// 10 cm at MER's drive speed): a wheel that flickers on and off the ground is
// one episode.
constexpr double kConditionGapS = 2.5;

struct Rehearsal {
    std::vector<Sample> samples;
    std::vector<Event> events;
    std::vector<size_t> command_first_sample;  // index of the sample each command starts from
    std::vector<RoverState> command_start;     // state at each command's start
    std::vector<SettleResult> command_start_contacts;  // and its contacts (what rehearse_from resumes from)
    SettleResult end_contacts;                 // the last pose's contacts (rehearse_from appends from them)
    // Per wheel, where a descent beside a steep face began, then where a
    // climb beside one began (NaN: none), at each command's start and at the
    // end: the drop and climb rules' memory, resumed with them.
    std::vector<std::array<double, 2 * kWheels>> command_start_steep;
    std::array<double, 2 * kWheels> end_steep = [] {
        std::array<double, 2 * kWheels> a{};
        a.fill(std::numeric_limits<double>::quiet_NaN());
        return a;
    }();
    bool completed = false;  // all commands done
    int commands = 0;
    double wall_s = 0.0;
    int not_converged = 0;   // poses whose contacts could not be solved
};

// Rehearses commands from a start pose; the first sample is the settled start.
Rehearsal rehearse(const RoverModel& rover, const Terrain& terrain, const std::vector<Command>& commands,
                   Pose2 start, const RehearsalOptions& options = {});

// Re-runs from command `first_changed` on, reusing `previous` before it. The
// result equals a full rehearse() of the same inputs. first_changed equal to
// previous's command count (commands appended to a completed drive) continues
// from its last pose.
Rehearsal rehearse_from(const RoverModel& rover, const Terrain& terrain,
                        const std::vector<Command>& commands, const Rehearsal& previous,
                        int first_changed, Pose2 start, const RehearsalOptions& options = {});

// Short names of the flags set in `flags`, joined with '|', e.g. "lift-off|joint-limit".
std::string flag_names(uint32_t flags);

}  // namespace traverse
