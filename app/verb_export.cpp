// traverse export SCENARIO [--model M.json | --no-slip] [--rules R.json] --out FILE.json [--force]
// Writes the validated sequence record (sequence/record.hpp) and, beside it,
// FILE.geojson with the predicted paths and the zones.
#include "app/check_run.hpp"
#include "app/verbs.hpp"

#include "assets/model_io.hpp"
#include "sequence/command_rules.hpp"
#include "sequence/parser.hpp"
#include "sequence/record.hpp"

#include <chrono>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <memory>

namespace traverse {

namespace {

namespace fs = std::filesystem;

struct ExportArgs {
    CheckArgs check;
    std::string out;
    bool force = false;
    std::string dispersion;  // samples, as check --dispersion
    uint64_t seed = 1;
    bool seed_given = false;
};

// A path as the record keeps it: relative to the record's folder when it can be.
std::string relative_to(const std::string& path, const fs::path& dir) {
    std::error_code ec;
    const fs::path abs = fs::absolute(path, ec).lexically_normal();
    const fs::path rel = abs.lexically_relative(fs::absolute(dir, ec).lexically_normal());
    return rel.empty() ? abs.string() : rel.string();
}

std::string utc_now() {
    const std::time_t t = std::time(nullptr);
    std::tm tm{};
    gmtime_r(&t, &tm);
    char buf[32];
    std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
    return buf;
}

Json ring_json(const Ring& r) {
    Json a = Json::array();
    for (const Vec2& p : r) a.push_back({p.x(), p.y()});
    if (!r.empty()) a.push_back({r.front().x(), r.front().y()});
    return a;
}

Json zone_feature(const Zone& z, const char* kind, double margin_m) {
    Json polys = Json::array();
    for (const PolygonPart& part : z.parts) {
        Json rings = Json::array();
        rings.push_back(ring_json(part.outer));
        for (const Ring& h : part.holes) rings.push_back(ring_json(h));
        polys.push_back(rings);
    }
    Json props = {{"kind", kind}, {"name", z.name}};
    if (margin_m >= 0) props["margin_m"] = margin_m;
    return {{"type", "Feature"}, {"properties", props},
            {"geometry", {{"type", "MultiPolygon"}, {"coordinates", polys}}}};
}

// Paths and zones in site-frame metres (as the scenario's own GeoJSON).
Json plan_geojson(const CheckRun& run) {
    Json features = Json::array();
    for (const CheckPrediction& p : run.predictions) {
        Json coords = Json::array();
        const std::vector<Sample>& s = p.rehearsal.samples;
        Vec3 last(1e300, 1e300, 1e300);
        for (size_t i = 0; i < s.size(); ++i) {
            const Vec3 q = p_site_rover(s[i].state);
            if (i + 1 < s.size() && (q - last).head<2>().norm() < 0.05) continue;  // every 5 cm
            coords.push_back({q.x(), q.y(), q.z()});
            last = q;
        }
        features.push_back({{"type", "Feature"},
                            {"properties", {{"kind", "path"}, {"prediction", p.name},
                                            {"name", p.name == "slip" ? "predicted path, with slip" : "predicted path, no slip"},
                                            {"completed", p.rehearsal.completed}}},
                            {"geometry", {{"type", "LineString"}, {"coordinates", coords}}}});
        const Vec3 e = p_site_rover(s.back().state);
        features.push_back({{"type", "Feature"},
                            {"properties", {{"kind", "end"}, {"prediction", p.name},
                                            {"yaw_deg", rad_to_deg(s.back().state.pose.yaw_rad)}}},
                            {"geometry", {{"type", "Point"}, {"coordinates", {e.x(), e.y(), e.z()}}}}});
    }
    const Pose2& st = run.world.scenario.start;
    features.push_back({{"type", "Feature"}, {"properties", {{"kind", "start"}, {"yaw_deg", rad_to_deg(st.yaw_rad)}}},
                        {"geometry", {{"type", "Point"}, {"coordinates", {st.x_m, st.y_m}}}}});
    for (const Zone& z : run.world.keepout) features.push_back(zone_feature(z, "keepout", zone_margin_m(run.rules.check, z.name)));
    for (const Zone& z : run.world.keepin) features.push_back(zone_feature(z, "keepin", run.rules.check.keepin_margin_m));
    if (run.world.scenario.goal) {
        const Goal& g = *run.world.scenario.goal;
        features.push_back({{"type", "Feature"}, {"properties", {{"kind", "goal"}, {"tolerance_m", g.tolerance_m}}},
                            {"geometry", {{"type", "Point"}, {"coordinates", {g.p_m.x(), g.p_m.y()}}}}});
    }
    return {{"type", "FeatureCollection"},
            {"name", "traverse plan (site frame, metres: x east, y north)"},
            {"features", features}};
}

int run_export(const ExportArgs& a) {
    if (a.out.size() < 6 || a.out.compare(a.out.size() - 5, 5, ".json") != 0) {
        std::fprintf(stderr, "--out %s: the record is a JSON file, FILE.json (the plan goes beside it as FILE.geojson)\n",
                     a.out.c_str());
        return 2;
    }
    CheckArgs check = a.check;
    if (!a.dispersion.empty()) {
        if (std::string e = parse_samples(a.dispersion, check.dispersion); !e.empty()) {
            std::fprintf(stderr, "%s\n", e.c_str());
            return 2;
        }
    }
    if (a.seed_given) check.seed = a.seed;
    for (const std::string& out : {a.out, a.out.substr(0, a.out.size() - 5) + ".geojson"})
        if (const std::string err = overwrites_input("--out", out, named_inputs(check)); !err.empty()) {
            std::fprintf(stderr, "error: %s\n", err.c_str());  // before the check's work
            return 2;
        }
    std::optional<CheckRun> run = run_check(check);
    if (!run) return 2;
    if (run->rules.dispersion.given && check.dispersion == 0) {
        // Its limits are rules: a record saying every check passed must have checked them.
        std::fprintf(stderr, "error: --rules %s sets dispersion limits (\"dispersion\"): give --dispersion N (e.g. 1000) "
                             "so that export checks them too, as check --dispersion N does; nothing written\n",
                     check.rules.c_str());
        return 2;
    }
    {
        const std::string geojson = a.out.substr(0, a.out.size() - 5) + ".geojson";
        std::string err = overwrites_input("--out", a.out, run->inputs);
        if (err.empty()) err = overwrites_input("--out (its plan, " + geojson + ")", geojson, run->inputs);
        if (!err.empty()) {
            std::fprintf(stderr, "error: %s\n", err.c_str());
            return 2;
        }
    }
    print_check(*run, true);
    if (!run->passed && !a.force) {
        std::fprintf(stderr, "export refused: the sequence fails its checks (above); nothing written. Fix it, or "
                             "export anyway with --force (the record then says so)\n");
        return 1;
    }
    const World& w = run->world;
    const fs::path dir = fs::path(a.out).parent_path().empty() ? fs::path(".") : fs::path(a.out).parent_path();
    const std::string geojson = a.out.substr(0, a.out.size() - 5) + ".geojson";

    SequenceRecord r;
    r.tool_version = tool_version();
    r.created_utc = utc_now();
    r.forced = !run->passed;  // --force took it past a failed check
    r.passed = run->passed;
    r.frame = a.check.frame;
    r.scenario = relative_to(w.scenario.file, dir);
    r.model = run->model_path.empty() ? std::string() : relative_to(run->model_path, dir);
    r.rules = a.check.rules.empty() ? std::string() : relative_to(a.check.rules, dir);
    r.no_slip = a.check.no_slip;
    r.step_m = a.check.step_m;
    r.step_deg = a.check.step_deg;
    for (const InputFile& f : run->inputs) r.inputs.push_back({f.role, relative_to(f.path, dir), f.sha256, f.bytes});
    // Canonical text in the file's own convention (--frame mer keeps MER headings).
    Loaded<std::string> seq_text = read_text_file(w.scenario.sequence_path);
    Loaded<Sequence> seq = seq_text.ok() ? parse_sequence(*seq_text.value, w.scenario.sequence_path) : Loaded<Sequence>{};
    if (!seq.ok()) {
        print_diagnostics(seq.errors);
        return 2;
    }
    for (const Command& c : seq.value->commands) r.commands.push_back(canonical_text(c));
    r.source = w.sequence.text;
    for (const CheckPrediction& p : run->predictions) {
        RecordPrediction& rp = p.name == "slip" ? r.slip_prediction : r.no_slip_prediction;
        rp.present = true;
        rp.completed = p.rehearsal.completed;
        rp.end = p.rehearsal.samples.back().state;
        rp.distance_m = p.rehearsal.samples.back().distance_m;
        r.extra["predicted_end"][p.name] = pose_json(rp.end, run->frame);
    }
    // Every check run, with its result.
    const Json report = check_report_json(*run);
    for (const std::string& code : rule_codes(run->rules.check, run->context(), command_rule_codes())) {
        Json vs = Json::array();
        for (const Json& v : report["violations"])
            if (v["code"] == code) vs.push_back(v);
        r.checks.push_back({{"code", code}, {"passed", vs.empty()}, {"violations", vs}});
    }
    r.rules_used = rules_to_json(run->rules);
    if (run->model) {
        Json params = Json::object();
        const EffectsModel& m = *run->model->model;
        for (size_t i = 0; i < m.param_names().size(); ++i) params[m.param_names()[i]] = m.params()[i];
        r.model_used = {{"path", run->model_path}, {"effects", model_to_json(m.spec())["effects"]}, {"params", params}};
    }
    r.extra["geojson"] = relative_to(geojson, dir);
    r.extra["commands_table"] = report["commands"];
    if (report.contains("dispersion")) {  // its summary (the samples themselves stay with check --json)
        Json d = report["dispersion"];
        if (d.is_object()) d.erase("per_sample");
        r.extra["dispersion"] = d;
    }

    std::string err = write_file_atomic(geojson, plan_geojson(*run).dump(1) + "\n");
    if (err.empty()) {
        err = write_file_atomic(a.out, record_to_json(r).dump(2) + "\n");
        if (!err.empty()) {
            std::error_code ec;
            fs::remove(geojson, ec);
        }
    }
    if (!err.empty()) {
        std::fprintf(stderr, "%s\n", err.c_str());
        return 2;
    }
    if (!a.check.quiet)
        std::printf("wrote %s (%zu command%s, %zu inputs hashed, %s%s) and %s\n", a.out.c_str(), r.commands.size(),
                    r.commands.size() == 1 ? "" : "s",
                    r.inputs.size(), run->passed ? "every check passed" : "FORCED past failed checks",
                    run->model ? ", with and without slip" : "", geojson.c_str());
    return 0;
}

}  // namespace

Verb add_export_verb(CLI::App& app) {
    auto args = std::make_shared<ExportArgs>();
    CLI::App* sub = app.add_subcommand(
        "export", "check the sequence and write a validated record (canonical commands, predicted end poses, every "
                  "check, rules, model, SHA-256 of every input, version, time) and FILE.geojson beside it; refuses "
                  "(exit 1) when a check fails unless --force");
    CheckArgs& c = args->check;
    sub->add_option("scenario", c.scenario, "scenario.json")->required()->check(CLI::ExistingFile);
    auto* model = sub->add_option("--model", c.model, "effects model (slip) JSON; default: the scenario's model");
    sub->add_flag("--no-slip", c.no_slip, "the rigid no-slip prediction only")->excludes(model);
    sub->add_option("--rules", c.rules, "flight-rules JSON (docs/check.md)");
    sub->add_option("--out", args->out, "the record, FILE.json")->required();
    sub->add_flag("--force", args->force, "write the record even when a check fails (recorded as \"forced\": true)");
    sub->add_option("--dispersion", args->dispersion,
                    "Monte Carlo samples over the model's and the start's uncertainty, checked against the rules' "
                    "dispersion limits (needed when --rules sets them)");
    sub->add_option("--seed", args->seed, "dispersion seed (default: the rules file's, else 1)")
        ->each([args](const std::string&) { args->seed_given = true; });
    sub->add_option("--threads", c.threads, "threads for the dispersion (default: all cores)")->check(CLI::Range(0, 1024));
    sub->add_option("--step-m", c.step_m, "drive step along the surface, metres")->check(kFiniteNumber)->check(CLI::Range(1e-4, 1.0));
    sub->add_option("--step-deg", c.step_deg, "turn step, degrees")->check(kFiniteNumber)->check(CLI::Range(0.01, 10.0));
    sub->add_option("--frame", c.frame, "pose convention in and out: site or mer")->check(CLI::IsMember({"site", "mer"}));
    sub->add_flag("--quiet,-q", c.quiet, "only the violations");
    return {sub, [args] { return run_export(*args); }};
}

}  // namespace traverse
