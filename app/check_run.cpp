#include "app/check_run.hpp"

#include "assets/sha256.hpp"
#include "assets/trajectory_io.hpp"
#include "sequence/command_rules.hpp"
#include "sequence/record.hpp"
#include "sim/parallel.hpp"

#include <chrono>
#include <limits>
#include <cmath>
#include <cstdio>
#include <filesystem>

#ifndef TRAVERSE_GIT_DESCRIBE
#define TRAVERSE_GIT_DESCRIBE "unknown"
#endif

namespace traverse {

const char* tool_version() { return TRAVERSE_GIT_DESCRIBE; }

namespace {

std::vector<int> command_lines(const Sequence& s) {
    std::vector<int> out;
    for (const SourceLocation& l : s.locations) out.push_back(l.line);
    return out;
}

// Zones named in the rules must exist (a misspelt zone name would get no margin).
std::vector<Diagnostic> check_zone_names(const RulesFile& rules, const std::vector<Zone>& zones,
                                         const std::string& keepout_file) {
    std::vector<Diagnostic> out;
    std::string names;
    for (const Zone& z : zones) names += (names.empty() ? "'" : ", '") + z.name + "'";
    for (const ZoneMargin& m : rules.check.zone_margins) {
        if (std::any_of(zones.begin(), zones.end(), [&](const Zone& z) { return z.name == m.zone; })) continue;
        std::string best;
        size_t best_d = 4;
        for (const Zone& z : zones)
            if (const size_t d = edit_distance(m.zone, z.name); d < best_d) {
                best_d = d;
                best = z.name;
            }
        out.push_back({rules.file, 0, 0, "/keepout/zones/" + m.zone,
                       "no keep-out zone is named '" + m.zone + "'" +
                           (best.empty() ? "" : "; did you mean '" + best + "'?") +
                           (zones.empty() ? " (the scenario has no keep-out zones)"
                                          : " (zones of " + keepout_file + ": " + names + ")")});
    }
    return out;
}

Json prediction_json(const CheckPrediction& p, const CheckRun& run) {
    const Rehearsal& r = p.rehearsal;
    const std::vector<CommandRow> rows = command_table(r);
    double max_tilt = 0.0;
    for (const Sample& s : r.samples) max_tilt = std::max(max_tilt, rad_to_deg(tilt_rad(s.state)));
    Json j = {{"name", p.name},
              {"completed", r.completed},
              {"poses", r.samples.size()},
              {"distance_m", r.samples.empty() ? 0.0 : r.samples.back().distance_m},
              {"max_tilt_deg", max_tilt},
              {"violations", p.violations.size()}};
    if (!r.samples.empty()) j["end"] = pose_json(r.samples.back().state, run.frame);
    j["commands"] = command_table_json(
        rows, run.world.sequence.text,
        commanded_durations_s(run.world.sequence.commands, run.world.rover, run.world.scenario.start.yaw_rad), run.frame);
    return j;
}

std::string where_text(const RuleViolation& v, const World& w) {
    if (v.command < 0 || v.command >= int(w.sequence.commands.size())) return "start";
    return "command " + std::to_string(v.command + 1) + " of " + std::to_string(w.sequence.commands.size()) + " (" +
           w.scenario.sequence_path + ":" + std::to_string(w.sequence.locations[size_t(v.command)].line) + ": " +
           w.sequence.text[size_t(v.command)] + ")";
}

}  // namespace

std::string parse_samples(const std::string& text, int& samples) {
    constexpr long long kMax = 1'000'000;
    size_t used = 0;
    long long n = -1;
    try {
        const double v = std::stod(text, &used);
        if (used != text.size() || !std::isfinite(v) || v != std::floor(v)) n = -1;
        else n = v > double(kMax) ? kMax + 1 : (long long)v;
    } catch (...) {
        n = -1;
    }
    if (n < 1 || n > kMax)
        return "--dispersion " + text + ": the number of Monte Carlo samples must be a whole number from 1 to " +
               "1000000 (about 20 ms of rehearsal each on one core; use --shard to spread a large run over machines)";
    samples = int(n);
    return "";
}

std::string parse_shard(const std::string& text, int& index, int& count) {
    const size_t slash = text.find('/');
    try {
        size_t a = 0, b = 0;
        if (slash == std::string::npos) throw 0;
        const std::string is = text.substr(0, slash), ks = text.substr(slash + 1);
        const long i = std::stol(is, &a), k = std::stol(ks, &b);
        if (a != is.size() || b != ks.size() || k < 1 || k > 100000 || i < 1 || i > k) throw 0;
        index = int(i);
        count = int(k);
        return "";
    } catch (...) {
        return "--shard " + text + ": expected I/K with 1 <= I <= K (shard I of K, counting from 1), e.g. 2/8";
    }
}

std::string check_fingerprint(const CheckRun& run) {
    Json f = {{"inputs", inputs_json(run.inputs)}, {"rules", rules_to_json(run.rules)},
              {"slip", run.model.has_value()}, {"frame", run.frame == FrameConvention::Mer ? "mer" : "site"}};
    // Paths may differ between machines (a cluster's scratch folders): only the contents count.
    for (Json& in : f["inputs"]) in.erase("path");
    return sha256_hex(f.dump());
}

std::vector<InputFile> named_inputs(const CheckArgs& a) {
    std::vector<InputFile> out = {{"scenario", a.scenario, "", 0}};
    if (!a.model.empty()) out.push_back({"model", a.model, "", 0});
    if (!a.rules.empty()) out.push_back({"rules", a.rules, "", 0});
    return out;
}

std::optional<CheckRun> run_check(const CheckArgs& a) {
    CheckRun run;
    run.frame = a.frame == "mer" ? FrameConvention::Mer : FrameConvention::Site;
    WorldOptions wo;
    wo.frame = run.frame;
    wo.quiet = a.quiet;
    wo.draws = false;
    std::optional<World> w = load_world(a.scenario, wo);
    if (!w) return std::nullopt;
    run.world = std::move(*w);
    World& world = run.world;

    run.model_path = a.no_slip ? std::string() : !a.model.empty() ? a.model : world.scenario.model_path;
    if (!run.model_path.empty()) {
        Loaded<LoadedModel> lm = load_model(run.model_path);
        print_diagnostics(lm.warnings, "warning");
        if (!lm.ok()) {
            print_diagnostics(lm.errors);
            return std::nullopt;
        }
        if (lm.value->model && !lm.value->model->empty()) {
            run.model = std::move(*lm.value);
            run.model->model->bind(world.terrain->materials);
        }
    }
    if (!a.rules.empty()) {
        Loaded<RulesFile> rf = load_rules(a.rules, world.rover);
        print_diagnostics(rf.warnings, "warning");
        if (!rf.ok()) {
            print_diagnostics(rf.errors);
            return std::nullopt;
        }
        run.rules = *rf.value;
        const std::vector<Diagnostic> zone_errors =
            check_zone_names(run.rules, world.keepout, world.scenario.keepout_path);
        if (!zone_errors.empty()) {
            print_diagnostics(zone_errors);
            return std::nullopt;
        }
    } else {
        run.rules = default_rules_file(world.rover);
    }
    run.inputs = scenario_inputs(world.scenario, world.rover, run.model_path, a.rules);
    if (std::vector<Diagnostic> e = hash_inputs(run.inputs); !e.empty()) {
        print_diagnostics(e);
        return std::nullopt;
    }

    RehearsalOptions opt;
    opt.step_m = a.step_m;
    opt.step_rad = deg_to_rad(a.step_deg);
    opt.keepout = nullptr;  // the check finds every zone itself (sim/check.hpp)
    {
        Progress progress("rehearsing", a.quiet);
        CheckPrediction p;
        p.name = "no_slip";
        p.rehearsal = rehearse(world.rover, *world.terrain, world.sequence.commands, world.scenario.start, opt);
        run.predictions.push_back(std::move(p));
        if (run.model) {
            RehearsalOptions so = opt;
            so.effects = run.model->model.get();
            CheckPrediction q;
            q.name = "slip";
            q.rehearsal = rehearse(world.rover, *world.terrain, world.sequence.commands, world.scenario.start, so);
            run.predictions.push_back(std::move(q));
        }
        progress.done();
    }
    for (CheckPrediction& p : run.predictions) p.violations = check_rehearsal(p.rehearsal, run.context(), run.rules.check);
    run.command_violations = check_command_limits(world.sequence.commands, run.rules.commands, world.rover,
                                                  world.scenario.start.yaw_rad);
    // Command limits sit at the start of their command (of the primary prediction).
    const Rehearsal& pr = run.primary().rehearsal;
    for (RuleViolation& v : run.command_violations) {
        if (v.command >= 0 && v.command < int(pr.command_start.size())) {
            v.state = pr.command_start[size_t(v.command)];
            v.sample = pr.command_first_sample[size_t(v.command)];
        } else {
            v.state.pose = world.scenario.start;
        }
    }
    bool passed = run.command_violations.empty();
    for (const CheckPrediction& p : run.predictions) passed = passed && p.violations.empty();

    if (a.dispersion > 0) {
        const uint64_t seed = a.seed ? *a.seed : run.rules.dispersion.seed.value_or(1);
        // With no model file and no rules file, what is dispersed is the scenario's drive.
        Loaded<DispersionSpec> spec =
            make_dispersion_spec(run.model ? &run.model->file : nullptr,
                                 run.model_path.empty() ? world.scenario.file : run.model_path,
                                 run.model ? &run.model->file.spec : nullptr, run.rules, a.dispersion, seed);
        print_diagnostics(spec.warnings, "warning");
        if (!spec.ok()) {
            print_diagnostics(spec.errors);
            return std::nullopt;
        }
        run.spec = *spec.value;
        DispersionInputs in;
        in.rover = &world.rover;
        in.terrain = &*world.terrain;
        in.commands = &world.sequence.commands;
        in.start = world.scenario.start;
        in.rehearsal = opt;
        ModelSpec model_spec;
        if (run.model) {
            model_spec = run.model->file.spec;
            in.model = &model_spec;
        }
        in.context = run.context();
        in.rules = run.rules.check;
        for (const RuleViolation& v : run.command_violations)
            if (std::find(in.static_codes.begin(), in.static_codes.end(), v.code) == in.static_codes.end())
                in.static_codes.push_back(v.code);
        std::vector<std::string> zones;
        for (const Zone& z : world.keepout) zones.push_back(z.name);
        const std::vector<std::string> codes = rule_codes(run.rules.check, run.context(), command_rule_codes());
        DispersionFile& d = run.dispersion;
        d.samples = a.dispersion;
        d.seed = seed;
        d.max_probability = run.spec->max_probability;
        d.zones = zones;
        d.codes = codes;
        d.config = dispersion_config(*run.spec, zones, codes, check_fingerprint(run));
        d.first = 0;
        d.end = a.dispersion;
        if (a.shard_count > 0) {
            d.shard_index = a.shard_index;
            d.shard_count = a.shard_count;
            std::tie(d.first, d.end) = shard_range(a.dispersion, a.shard_index, a.shard_count);
        }
        const auto t0 = std::chrono::steady_clock::now();
        Progress progress("dispersion", a.quiet);
        d.results = run_dispersion(in, *run.spec, d.first, d.end, a.threads, [&](double f) { progress.update(f); });
        progress.done();
        run.dispersion_wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        if (a.shard_count == 0) {
            run.summary = summarize(d.results, zones, codes, d.max_probability);
            passed = passed && run.summary->failed.empty();
        }
    }
    run.passed = passed;
    return run;
}

Json check_report_json(const CheckRun& run) {
    const World& w = run.world;
    const std::vector<int> lines = command_lines(w.sequence);
    Json violations = Json::array();
    for (const RuleViolation& v : run.command_violations)
        violations.push_back(violation_json(v, w.sequence.text, lines, "sequence", run.frame));
    for (const CheckPrediction& p : run.predictions)
        for (const RuleViolation& v : p.violations)
            violations.push_back(violation_json(v, w.sequence.text, lines, p.name, run.frame));
    Json preds = Json::array();
    for (const CheckPrediction& p : run.predictions) preds.push_back(prediction_json(p, run));
    Json j = {{"scenario", w.scenario.file},
              {"frame", run.frame == FrameConvention::Mer ? "mer" : "site"},
              {"rover", w.rover.name},
              {"slip", run.model.has_value()},
              {"model", run.model_path.empty() ? Json(nullptr) : Json(run.model_path)},
              {"rules_file", run.rules.file.empty() ? Json(nullptr) : Json(run.rules.file)},
              {"rules", rules_to_json(run.rules)},
              {"inputs", inputs_json(run.inputs)},
              {"passed", run.passed},
              {"violations", violations},
              {"commands", preds.back()["commands"]},
              {"predictions", preds}};
    if (run.spec) j["dispersion"] = dispersion_json(run.dispersion, run.summary ? &*run.summary : nullptr, run.frame);
    return j;
}

void print_check(const CheckRun& run, bool quiet) {
    const World& w = run.world;
    size_t count = 0;
    auto show = [&](const RuleViolation& v, const std::string& pred) {
        ++count;
        std::fprintf(stderr, "violation: %s [%s]: %s (%s)\n", where_text(v, w).c_str(), pred.c_str(),
                     violation_text(v, run.frame).c_str(), v.code.c_str());
    };
    for (const RuleViolation& v : run.command_violations) show(v, "sequence");
    for (const CheckPrediction& p : run.predictions)
        for (const RuleViolation& v : p.violations) show(v, p.name == "slip" ? "with slip" : "no slip");
    if (run.summary) {
        const DispersionSummary& s = *run.summary;
        for (const std::string& f : s.failed) {
            const bool zone = f.rfind("keepout:", 0) == 0;
            for (const auto& [name, p] : zone ? s.zones : s.rules)
                if ((zone ? "keepout:" + name : name) == f)
                    std::fprintf(stderr,
                                 "violation: dispersion: %s in %d of %d samples (P = %.3f, 95%% CI %.3f-%.3f), above "
                                 "the %.3g allowed\n",
                                 zone ? ("keep-out zone '" + name + "' entered").c_str() : ("rule " + name + " broken").c_str(),
                                 p.count, p.samples, p.probability, p.lo, p.hi, run.dispersion.max_probability);
        }
    }
    if (quiet) return;
    if (run.summary) {
        const DispersionSummary& s = *run.summary;
        std::printf("dispersion: %d samples (seed %llu) in %.2f s, %d completed\n", s.samples,
                    (unsigned long long)run.dispersion.seed, run.dispersion_wall_s, s.completed);
        for (const auto& [name, p] : s.zones)
            std::printf("  zone %-24s P(enter) = %.4f  95%% CI [%.4f, %.4f]  (%d)\n", ("'" + name + "'").c_str(),
                        p.probability, p.lo, p.hi, p.count);
        for (const auto& [code, p] : s.rules)
            if (p.count > 0)
                std::printf("  rule %-24s P(break) = %.4f  95%% CI [%.4f, %.4f]  (%d)\n", code.c_str(), p.probability,
                            p.lo, p.hi, p.count);
        const Vec3 c = to_convention(Vec3(s.ellipse.x_m, s.ellipse.y_m, 0), run.frame);
        std::printf("  end 95%% ellipse: centre (%.3f, %.3f), semi-axes %.3f x %.3f m, major axis at %.1f deg\n", c.x(),
                    c.y(), s.ellipse.semi_major_m, s.ellipse.semi_minor_m, ellipse_angle_deg(s.ellipse.angle_deg, run.frame));
    } else if (run.spec && run.dispersion.end > run.dispersion.first) {
        std::printf("dispersion shard %d/%d: samples %d..%d of %d in %.2f s (merge the shards with "
                    "traverse merge-dispersion)\n",
                    run.dispersion.shard_index, run.dispersion.shard_count, run.dispersion.first,
                    run.dispersion.end - 1, run.dispersion.samples, run.dispersion_wall_s);
    } else if (run.spec) {
        std::printf("dispersion shard %d/%d: no samples (%d samples split %d ways leave this shard empty; "
                    "merge-dispersion takes it as it is)\n",
                    run.dispersion.shard_index, run.dispersion.shard_count, run.dispersion.samples,
                    run.dispersion.shard_count);
    }
    // The nominal drive's violations and, apart, the dispersion's limits exceeded.
    const size_t over = run.summary ? run.summary->failed.size() : 0;
    std::string tally = std::to_string(count) + " violation" + (count == 1 ? "" : "s") + (over ? " of the nominal drive" : "");
    if (over) tally += ", " + std::to_string(over) + " dispersion limit" + (over == 1 ? "" : "s") + " exceeded";
    if (run.spec && !run.summary && run.passed) {
        // A shard's samples are judged only when merged: its own verdict is the nominal drive's.
        std::printf("check %s: the nominal drive PASSED (%s); the dispersion limits are judged when the shards are "
                    "merged (traverse merge-dispersion)\n",
                    w.scenario.file.c_str(), tally.c_str());
        return;
    }
    std::printf("check %s: %s (%s)\n", w.scenario.file.c_str(), run.passed ? "PASSED" : "FAILED", tally.c_str());
}

// ---- replaying a record ------------------------------------------------------

int replay_record(const std::string& record_path, const std::string& out_dir, bool quiet) {
    Loaded<std::string> text = read_text_file(record_path, 256u << 20);
    if (!text.ok()) {
        print_diagnostics(text.errors);
        return 2;
    }
    Loaded<SequenceRecord> rec = parse_record(*text.value, record_path);
    if (!rec.ok()) {
        print_diagnostics(rec.errors);
        return 2;
    }
    const SequenceRecord& r = *rec.value;
    const std::string dir = directory_of(record_path);
    // Every input must be there with the recorded contents.
    std::vector<Diagnostic> changed;
    for (size_t i = 0; i < r.inputs.size(); ++i) {
        const RecordInput& in = r.inputs[i];
        const std::string path = resolve_path(dir, in.path);
        std::string err;
        std::optional<std::string> h = sha256_file(path, &err);
        const std::string where = "/inputs/" + std::to_string(i);
        if (!h)
            changed.push_back({record_path, 0, 0, where,
                               "input " + in.role + " " + path + " is missing (" + err +
                                   "): the record cannot be reproduced"});
        else if (*h != in.sha256)
            changed.push_back({record_path, 0, 0, where,
                               "input " + in.role + " " + path + " has changed since the record was made (sha256 " +
                                   in.sha256.substr(0, 12) + "... recorded, " + h->substr(0, 12) +
                                   "... now): the record no longer describes these inputs"});
    }
    if (!changed.empty()) {
        print_diagnostics(changed);
        return 2;
    }
    CheckArgs a;
    a.scenario = resolve_path(dir, r.scenario);
    a.model = r.model.empty() ? std::string() : resolve_path(dir, r.model);
    a.no_slip = r.no_slip || r.model.empty();
    a.rules = r.rules.empty() ? std::string() : resolve_path(dir, r.rules);
    a.step_m = r.step_m;
    a.step_deg = r.step_deg;
    a.frame = r.frame;
    a.quiet = true;
    std::optional<CheckRun> run = run_check(a);
    if (!run) return 2;
    // The inputs the run read must be the recorded ones (no file added or dropped).
    if (run->inputs.size() != r.inputs.size()) {
        print_diagnostics({{record_path, 0, 0, "/inputs",
                            "the scenario now reads " + std::to_string(run->inputs.size()) + " input files, the record lists " +
                                std::to_string(r.inputs.size())}});
        return 2;
    }
    // The .seq text regenerated from the record is the sequence's canonical text.
    Loaded<std::string> seq_text = read_text_file(run->world.scenario.sequence_path);
    Loaded<Sequence> seq = seq_text.ok() ? parse_sequence(*seq_text.value, run->world.scenario.sequence_path)
                                         : Loaded<Sequence>{};
    if (!seq.ok() || to_seq_text(seq.value->commands) != record_seq_text(r)) {
        print_diagnostics({{record_path, 0, 0, "/commands", "the recorded commands are not the sequence's"}});
        return 2;
    }
    auto same = [](const RoverState& x, const RoverState& y) {
        return x.pose.x_m == y.pose.x_m && x.pose.y_m == y.pose.y_m && x.pose.yaw_rad == y.pose.yaw_rad &&
               x.z_m == y.z_m && x.roll_rad == y.roll_rad && x.pitch_rad == y.pitch_rad &&
               x.rocker_rad == y.rocker_rad && x.bogie_left_rad == y.bogie_left_rad &&
               x.bogie_right_rad == y.bogie_right_rad;
    };
    bool ok = true;
    for (const CheckPrediction& p : run->predictions) {
        const RecordPrediction& want = p.name == "slip" ? r.slip_prediction : r.no_slip_prediction;
        const Sample& end = p.rehearsal.samples.back();
        if (!want.present) {
            std::fprintf(stderr, "%s: the record has no %s prediction but this run makes one\n", record_path.c_str(),
                         p.name.c_str());
            ok = false;
        } else if (!same(end.state, want.end) || p.rehearsal.completed != want.completed) {
            // Every coordinate that differs, largest first: a terrain read
            // 10 m higher differs most in z, not in x by a nanometre.
            struct Diff {
                const char* name;
                double was, now;
                bool angle;  // radians (compared as metres at 1 m, shown in degrees)
            };
            const RoverState& a = want.end;
            const RoverState& b = end.state;
            std::vector<Diff> d = {{"x", a.pose.x_m, b.pose.x_m, false},
                                   {"y", a.pose.y_m, b.pose.y_m, false},
                                   {"z", a.z_m, b.z_m, false},
                                   {"yaw", a.pose.yaw_rad, b.pose.yaw_rad, true},
                                   {"roll", a.roll_rad, b.roll_rad, true},
                                   {"pitch", a.pitch_rad, b.pitch_rad, true},
                                   {"rocker", a.rocker_rad, b.rocker_rad, true},
                                   {"left bogie", a.bogie_left_rad, b.bogie_left_rad, true},
                                   {"right bogie", a.bogie_right_rad, b.bogie_right_rad, true}};
            std::erase_if(d, [](const Diff& q) { return q.was == q.now; });
            auto size_of = [](const Diff& q) {  // NaN first (a strict order for the sort)
                const double v = std::abs(q.now - q.was);
                return std::isnan(v) ? std::numeric_limits<double>::infinity() : v;
            };
            std::stable_sort(d.begin(), d.end(), [&](const Diff& l, const Diff& r) { return size_of(l) > size_of(r); });
            std::string what;
            for (size_t k = 0; k < d.size() && k < 4; ++k) {
                const bool angle = d[k].angle;
                char b2[200];
                std::snprintf(b2, sizeof b2, "%s%s %.17g recorded, %.17g now (%s%.3g %s)", what.empty() ? "" : "; ",
                              d[k].name, d[k].was, d[k].now, d[k].now > d[k].was ? "+" : "",
                              angle ? (d[k].now - d[k].was) * 180.0 / M_PI : d[k].now - d[k].was, angle ? "deg" : "m");
                what += b2;
            }
            if (p.rehearsal.completed != want.completed)
                what += std::string(what.empty() ? "" : "; ") + (want.completed ? "it completed, now it stops" : "it stopped, now it completes");
            std::fprintf(stderr, "%s: the %s end pose does not reproduce: %s\n", record_path.c_str(), p.name.c_str(),
                         what.c_str());
            ok = false;
        }
    }
    if (r.slip_prediction.present && run->predictions.size() < 2) {
        std::fprintf(stderr, "%s: the record has a slip prediction but this run has no model\n", record_path.c_str());
        ok = false;
    }
    // The rehearse outputs, for the primary prediction.
    std::error_code ec;
    std::filesystem::create_directories(out_dir, ec);
    const Rehearsal& pr = run->primary().rehearsal;
    Json s = summary_json(pr, run->frame);
    s["scenario"] = run->world.scenario.file;
    s["record"] = {{"path", record_path}, {"reproduced", ok}, {"inputs_verified", r.inputs.size()}};
    s["slip"] = run->model.has_value();
    const Json report = check_report_json(*run);
    s["command_table"] = report["commands"];
    // The check's verdicts too: a record forced past a failed check replays
    // a drive that breaks a rule, and the replay must say so, not only that
    // it reproduces.
    s["record"]["forced"] = r.forced;
    s["check_violations"] = report["violations"];
    std::string err = write_trajectory_csv(out_dir + "/trajectory.csv", pr, run->frame);
    if (err.empty()) err = write_file_atomic(out_dir + "/summary.json", s.dump(2) + "\n");
    if (!err.empty()) {
        std::fprintf(stderr, "%s\n", err.c_str());
        return 2;
    }
    if (!report["violations"].empty()) {
        std::fprintf(stderr, "%s: %s; the check finds %zu violation%s:\n", record_path.c_str(),
                     r.forced ? "this record was forced past a failed check (export --force)"
                              : "the record's drive breaks a rule",
                     report["violations"].size(), report["violations"].size() == 1 ? "" : "s");
        for (const Json& v : report["violations"])
            std::fprintf(stderr, "  %s: %s\n", v.value("code", "").c_str(), v.value("message", "").c_str());
    }
    // The dispersion check is not re-run on a replay (its samples are the
    // export's work); a record forced past it says which rules it failed.
    const auto disp = r.extra.find("dispersion");
    if (disp != r.extra.end() && disp->is_object() && disp->contains("failed") && (*disp)["failed"].is_array() &&
        !(*disp)["failed"].empty()) {
        std::string failed;
        for (const Json& f : (*disp)["failed"])
            if (f.is_string()) failed += (failed.empty() ? "" : ", ") + f.get<std::string>();
        const auto mp = disp->find("max_probability");
        const double max_p = mp != disp->end() && mp->is_number() ? mp->get<double>() : std::numeric_limits<double>::quiet_NaN();
        std::fprintf(stderr,
                     "%s: %s; its dispersion check (not re-run here) failed for %s (a probability "
                     "over the %.3g allowed; the record's \"dispersion\" block has each rule's)\n",
                     record_path.c_str(),
                     r.forced ? "this record was forced past a failed check (export --force)"
                              : "the record's drive fails its dispersion check",
                     failed.c_str(), max_p);
    }
    if (!quiet)
        std::printf("%s: %zu inputs verified (sha256); end pose%s %s bit for bit; wrote %s/trajectory.csv and "
                    "%s/summary.json\n",
                    record_path.c_str(), r.inputs.size(), run->predictions.size() > 1 ? "s" : "",
                    ok ? "reproduced" : "NOT reproduced", out_dir.c_str(), out_dir.c_str());
    return ok ? 0 : 1;
}

}  // namespace traverse
