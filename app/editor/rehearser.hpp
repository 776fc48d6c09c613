// The editor's rehearsal worker: one background thread that rehearses the
// document the session hands it, the rigid (no-slip) drive and, when the
// model has effects, the drive with the model, each from the first command
// that changed since the last finished result (rehearse_from), compares
// the drive with the telemetry when there is some, and judges its keep-in
// corridors and goal (editor_rule_violations). Jobs carry the session's
// generation; only the newest pending job runs, and the session drops a
// result whose generation is not its own.
#pragma once

#include "sim/check.hpp"
#include "sim/compare.hpp"
#include "sim/effects.hpp"
#include "sim/motion.hpp"
#include "sim/rehearsal.hpp"
#include "sim/rover_model.hpp"
#include "sim/terrain.hpp"
#include "sim/zones.hpp"

#include <atomic>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

namespace traverse::editor {

struct RehearsalJob {
    uint64_t generation = 0;
    std::shared_ptr<const Terrain> terrain;
    std::shared_ptr<const RoverModel> rover;
    Pose2 start;
    std::vector<Command> commands;
    std::vector<Zone> keepout;
    ModelSpec model;   // effects (empty: rigid only)
    bool slip = true;  // rehearse with the model too
    std::shared_ptr<const std::vector<MeasuredPose>> measured;  // null: no telemetry
    std::vector<Zone> keepin;   // the scenario's keep-in corridors (flight rules)
    std::optional<Goal> goal;   // the scenario's goal (flight rules)
};

struct RehearsalResult {
    uint64_t generation = 0;
    RehearsalJob job;                        // what this is a rehearsal of
    std::shared_ptr<const Rehearsal> rigid;  // no slip
    std::shared_ptr<const Rehearsal> slip;   // with the model; null when the model is off or empty
    std::optional<Comparison> comparison;    // of the shown drive with the telemetry
    // The flight rules the rehearsal's own events do not judge (check's
    // keep-in corridors and goal, sim/check.hpp, with the rover's default
    // rules), on the shown drive: editor_rule_violations.
    std::vector<RuleViolation> rule_violations;
    std::string model_error;                 // the model could not be built (shown, rigid drive only)
    double wall_s = 0.0;
    int rigid_from = 0, slip_from = 0;       // first command re-rehearsed (0 = all)
    const Rehearsal* shown() const { return slip ? slip.get() : rigid.get(); }
};

// The flight rules the editor judges besides the rehearsal's own events:
// the drive leaving a keep-in corridor and its end missing the goal (check's
// rules with the rover's defaults, sim/check.hpp; `traverse check` with a
// rules file judges more). On the drive as given: the editor's halts at a
// keep-out zone, check's does not. Empty corridors and no goal: nothing to judge.
// The rule codes editor_rule_violations gives: the rules the events do not judge.
inline constexpr const char* kEditorRuleCodes[] = {rule::kKeepin, rule::kGoal};
std::vector<RuleViolation> editor_rule_violations(const Rehearsal& r, const RoverModel& rover,
                                                  const std::vector<Zone>& keepin, const std::optional<Goal>& goal);

class Rehearser {
public:
    Rehearser();
    ~Rehearser();
    void submit(RehearsalJob job);
    // The newest finished result (null until the first), and whether a job is queued or running.
    std::shared_ptr<const RehearsalResult> latest() const;
    bool idle() const;
    // Blocks until the result of `generation` (or a newer one) is finished.
    void wait_for(uint64_t generation);
    double progress() const { return progress_.load(); }

private:
    void run();
    mutable std::mutex mutex_;
    std::condition_variable wake_, done_;
    std::optional<RehearsalJob> pending_;
    bool running_ = false, quit_ = false;
    std::shared_ptr<const RehearsalResult> latest_;
    std::atomic<double> progress_{1.0};
    std::thread thread_;
};

// The first command whose rehearsal can differ between two jobs (0: all of
// them, commands.size(): none), for the rigid drive or the one with the model.
int first_changed(const RehearsalJob& before, const RehearsalJob& after, bool with_model);

}  // namespace traverse::editor
