#include "app/editor/rehearser.hpp"

#include "assets/model_io.hpp"

#include <algorithm>
#include <chrono>
#include <iterator>

namespace traverse::editor {

namespace {

bool same_command(const Command& a, const Command& b) {
    return a.kind == b.kind && a.turn_absolute == b.turn_absolute && a.turn_rad == b.turn_rad &&
           a.length_m == b.length_m && a.radius_m == b.radius_m;
}

bool same_zones(const std::vector<Zone>& a, const std::vector<Zone>& b) {
    if (a.size() != b.size()) return false;
    for (size_t i = 0; i < a.size(); ++i) {
        if (a[i].name != b[i].name || a[i].parts.size() != b[i].parts.size()) return false;
        for (size_t p = 0; p < a[i].parts.size(); ++p) {
            const PolygonPart &x = a[i].parts[p], &y = b[i].parts[p];
            if (x.outer != y.outer || x.holes != y.holes) return false;
        }
    }
    return true;
}

}  // namespace

int first_changed(const RehearsalJob& before, const RehearsalJob& after, bool with_model) {
    if (before.terrain != after.terrain || before.rover != after.rover || before.start.x_m != after.start.x_m ||
        before.start.y_m != after.start.y_m || before.start.yaw_rad != after.start.yaw_rad ||
        !same_zones(before.keepout, after.keepout))
        return 0;
    if (with_model && model_to_json(before.model) != model_to_json(after.model)) return 0;
    const size_t n = std::min(before.commands.size(), after.commands.size());
    size_t i = 0;
    while (i < n && same_command(before.commands[i], after.commands[i])) ++i;
    if (i == n && before.commands.size() == after.commands.size()) return int(n);
    return int(i);
}

std::vector<RuleViolation> editor_rule_violations(const Rehearsal& r, const RoverModel& rover,
                                                  const std::vector<Zone>& keepin, const std::optional<Goal>& goal) {
    if (keepin.empty() && !goal) return {};
    CheckContext ctx;
    ctx.rover = &rover;
    ctx.keepin = keepin.empty() ? nullptr : &keepin;
    ctx.goal = goal;
    // Only the rules the events do not already give (those are the rehearsal's
    // own verdicts): the erase below decides (the drive's stops always come back
    // as terrain or stopped entries); switching the others off saves their work.
    CheckRules rules = default_rules(rover);
    rules.keepout = rules.tilt = rules.stability = rules.joint_limit = rules.lift_off = rules.settle = false;
    rules.clearance = false;
    std::vector<RuleViolation> v = check_rehearsal(r, ctx, rules);
    std::erase_if(v, [](const RuleViolation& x) {
        return std::find(std::begin(kEditorRuleCodes), std::end(kEditorRuleCodes), x.code) == std::end(kEditorRuleCodes);
    });
    return v;
}

Rehearser::Rehearser() : thread_([this] { run(); }) {}

Rehearser::~Rehearser() {
    {
        std::lock_guard<std::mutex> lock(mutex_);
        quit_ = true;
    }
    wake_.notify_all();
    thread_.join();
}

void Rehearser::submit(RehearsalJob job) {
    {
        std::lock_guard<std::mutex> lock(mutex_);
        pending_ = std::move(job);  // an older pending job is dropped: only the newest matters
    }
    wake_.notify_all();
}

std::shared_ptr<const RehearsalResult> Rehearser::latest() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return latest_;
}

bool Rehearser::idle() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return !running_ && !pending_;
}

void Rehearser::wait_for(uint64_t generation) {
    std::unique_lock<std::mutex> lock(mutex_);
    done_.wait(lock, [&] { return (latest_ && latest_->generation >= generation) || (!running_ && !pending_); });
}

void Rehearser::run() {
    std::unique_lock<std::mutex> lock(mutex_);
    for (;;) {
        wake_.wait(lock, [&] { return quit_ || pending_.has_value(); });
        if (quit_) return;
        RehearsalJob job = std::move(*pending_);
        pending_.reset();
        running_ = true;
        std::shared_ptr<const RehearsalResult> previous = latest_;
        lock.unlock();

        const auto t0 = std::chrono::steady_clock::now();
        auto out = std::make_shared<RehearsalResult>();
        out->generation = job.generation;
        RehearsalOptions opt;
        opt.keepout = &job.keepout;
        progress_ = 0.0;
        // The model: built once per job; a model that does not build is reported, and the rigid drive shown.
        std::unique_ptr<EffectsModel> model;
        if (job.slip && !job.model.effects.empty()) {
            std::vector<EffectsError> errors;
            model = EffectsModel::build(job.model, &errors);
            if (!model) {
                out->model_error = errors.empty() ? "the model does not build" : errors.front().message;
            } else {
                model->bind(job.terrain->materials);
            }
        }
        const bool with_model = model && !model->empty();
        const double share = with_model ? 0.5 : 1.0;
        opt.progress = [&](double f) { progress_ = share * f; };
        auto run_one = [&](const std::shared_ptr<const Rehearsal>& prev, bool modelled, int* from) {
            if (prev) {
                const int first = first_changed(previous->job, job, modelled);
                *from = first;
                if (size_t(first) == job.commands.size() && previous->job.commands.size() == job.commands.size())
                    return prev;  // nothing this drive depends on changed (e.g. only the telemetry)
                // rehearse_from resumes at a command start, or after the last
                // command of a completed drive (an appended command)
                if (first > 0 && (size_t(first) < prev->command_start.size() ||
                                  (size_t(first) == prev->command_start.size() && prev->completed)))
                    return std::make_shared<const Rehearsal>(rehearse_from(*job.rover, *job.terrain, job.commands, *prev,
                                                                           first, job.start, opt));
            }
            *from = 0;
            return std::make_shared<const Rehearsal>(rehearse(*job.rover, *job.terrain, job.commands, job.start, opt));
        };
        out->rigid = run_one(previous ? previous->rigid : nullptr, false, &out->rigid_from);
        if (with_model) {
            opt.effects = model.get();
            opt.progress = [&](double f) { progress_ = 0.5 + 0.5 * f; };
            out->slip = run_one(previous ? previous->slip : nullptr, true, &out->slip_from);
        }
        if (job.measured && !job.measured->empty())
            out->comparison = compare(*out->shown(), int(job.commands.size()), *job.measured);
        out->rule_violations = editor_rule_violations(*out->shown(), *job.rover, job.keepin, job.goal);
        out->wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        out->job = std::move(job);
        progress_ = 1.0;

        lock.lock();
        latest_ = std::move(out);
        running_ = false;
        done_.notify_all();
    }
}

}  // namespace traverse::editor
