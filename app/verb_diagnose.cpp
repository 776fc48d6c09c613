// traverse diagnose SCENARIO --telemetry T.csv [--model M.json] [--json FILE] [--out DIR]
// traverse diagnose --campaign C.json [--model M.json] [--json FILE]
#include "app/investigate.hpp"
#include "app/verbs.hpp"

#include "assets/trajectory_io.hpp"

#include <cstdio>
#include <filesystem>
#include <tuple>
#include <unistd.h>

namespace traverse {

namespace {

struct DiagnoseArgs {
    DriveArgs drive;
    std::string model;
    bool no_slip = false;
    std::string json;
    std::string out;
};

Json candidate_json(const Candidate& c) {
    Json j;
    j["effect"] = c.effect;
    j["add"] = c.add;
    j["custom"] = c.custom;
    Json p = Json::object(), sd = Json::object();
    for (const ParamReport& r : c.params) {
        const std::string key = r.name.substr(r.name.rfind('.') + 1);
        p[key] = r.value;
        sd[key] = std::isfinite(r.std) ? Json(r.std) : Json(nullptr);
    }
    j["params"] = p;
    j["std"] = sd;
    if (c.custom) {
        j["target"] = c.spec.target;
        j["formula"] = c.spec.formula;
    }
    j["rms_position_m"] = c.rms_position_m;
    j["rms_heading_deg"] = rad_to_deg(c.rms_heading_rad);
    j["improvement"] = c.improvement;
    j["bic"] = c.bic;
    j["bic_delta"] = c.bic_delta;
    // Held-out scores exist only for candidates that passed the other tests:
    // null for the rest (never computed, not zero).
    j["heldout_rms_m"] = c.heldout_checked ? Json(c.heldout_rms_m) : Json(nullptr);
    j["heldout_improvement"] = c.heldout_checked ? Json(c.heldout_improvement) : Json(nullptr);
    j["significant"] = c.significant;
    j["verdict"] = c.verdict;
    return j;
}

int run_diagnose(const DiagnoseArgs& a) {
    // Before the candidates' minutes, not after.
    for (const auto& [flag, path, folder] : {std::tuple{"--out", a.out, true}, std::tuple{"--json", a.json, false}})
        if (!path.empty())
            if (const std::string err = output_path_problem(path, folder); !err.empty()) {
                std::fprintf(stderr, "error: %s %s\n", flag, err.c_str());
                return 2;
            }
    std::optional<Drives> d = load_drives(a.drive);
    if (!d) return 2;
    std::optional<ModelChoice> mc = choose_model(a.model, a.no_slip, *d, {});
    if (!mc) return 2;
    DiagnoseOptions o;
    o.fit.rehearsal.step_m = a.drive.step_m;
    o.fit.threads = a.drive.threads;
    const bool chatty = !a.drive.quiet && isatty(fileno(stderr));
    o.progress = [&](const std::string& s) {
        if (chatty) std::fprintf(stderr, "diagnose: %s\n", s.c_str());
    };
    const Diagnosis g = diagnose(mc->spec, d->drives, o);

    if (!a.drive.quiet) {
        std::printf("current model: %s; RMS position error %.1f cm over %d rows (noise about %.1f cm, %.2f deg)\n",
                    model_label(mc->spec).c_str(), 100 * g.baseline.position_m.rms, g.baseline.samples,
                    100 * g.noise.position_m, rad_to_deg(g.noise.heading_rad));
        if (g.refit_rms_m > 0 && g.refit_rms_m < 0.99 * g.baseline.position_m.rms)
            std::printf("its own parameters refitted to these drives: RMS %.1f cm (the reference for the candidates, "
                        "each fitted with them)\n",
                        100 * g.refit_rms_m);
        std::printf("\n%-4s %-44s %10s %8s %9s %10s  %s\n", "rank", "candidate", "RMS (cm)", "better", "BIC delta",
                    "held-out", "verdict");
        int rank = 0;
        for (const Candidate& c : g.candidates) {
            std::string params;
            for (const ParamReport& p : c.params) {
                char b[96];
                std::snprintf(b, sizeof b, "%s%s=%.4g", params.empty() ? "" : ", ",
                              p.name.substr(p.name.rfind('.') + 1).c_str(), p.value);
                params += b;
            }
            const std::string name = c.effect + " (" + params + ")";
            char held[32] = "-";  // not run: the candidate failed the other tests
            if (c.heldout_checked) std::snprintf(held, sizeof held, "%.0f%%", 100 * c.heldout_improvement);
            std::printf("%-4d %-44s %10.2f %7.0f%% %9.1f %10s  %s\n", ++rank, name.c_str(), 100 * c.rms_position_m,
                        100 * c.improvement, c.bic_delta, held, c.significant ? "significant" : "-");
        }
        for (const auto& [e, why] : g.skipped) std::printf("     %-44s not tried: %s\n", e.c_str(), why.c_str());
        std::printf("\nerror growth correlations (per metre driven; per degree turned for turn):\n");
        std::string last;
        int shown = 0;
        for (const FeatureCorrelation& f : g.features) {
            if (f.channel != last) {
                last = f.channel;
                shown = 0;
            }
            if (shown++ < 3)
                std::printf("  %-8s %-20s r = %+.2f  (%d segments; custom target %s)\n", f.channel.c_str(),
                            f.feature.c_str(), f.correlation, f.segments, f.target.c_str());
        }
        std::printf("\n%s\n", g.finding.c_str());
        std::printf("(%d rehearsals in %.1f s)\n", g.rehearsal_count, g.seconds);
    }
    if (!a.json.empty() || !a.out.empty()) {
        Json j;
        j["baseline"] = error_stats_json(g.baseline);
        j["baseline"]["bic"] = g.baseline_bic;
        j["baseline"]["heldout_rms_m"] = g.baseline_heldout_rms_m;
        if (g.refit_rms_m > 0) j["baseline"]["refit_rms_position_m"] = g.refit_rms_m;
        // The candidates' reference (bic, heldout_rms_m above are its): the
        // current model, or it refitted.
        j["reference"] = error_stats_json(g.reference);
        j["noise"] = {{"position_m", g.noise.position_m}, {"heading_deg", rad_to_deg(g.noise.heading_rad)}};
        j["model"] = mc->path;
        j["effects"] = model_to_json(mc->spec)["effects"];
        Json cs = Json::array();
        for (const Candidate& c : g.candidates) cs.push_back(candidate_json(c));
        j["candidates"] = cs;
        Json sk = Json::array();
        for (const auto& [e, why] : g.skipped) sk.push_back({{"effect", e}, {"reason", why}});
        j["skipped"] = sk;
        // "features" holds the spec's channels (along, cross, heading); the
        // heading error per degree of TURN goes in "turn_features" beside it.
        Json fs = Json::array(), turn = Json::array();
        for (const FeatureCorrelation& f : g.features)
            (f.channel == "turn" ? turn : fs)
                .push_back({{"channel", f.channel}, {"target", f.target}, {"feature", f.feature},
                            {"correlation", f.correlation}, {"slope", f.slope}, {"segments", f.segments}});
        j["features"] = fs;
        j["turn_features"] = turn;
        j["significant"] = g.significant;
        j["finding"] = g.finding;
        j["rehearsals"] = g.rehearsal_count;
        j["wall_s"] = g.seconds;
        Json drives = Json::array();
        for (size_t k = 0; k < d->drives.size(); ++k)
            drives.push_back({{"name", d->drives[k].name}, {"scenario", d->worlds[k]->scenario.file},
                              {"telemetry", d->telemetry_paths[k]}});
        j["drives"] = drives;
        const std::string path = !a.json.empty() ? a.json : a.out + "/diagnosis.json";
        if (!a.out.empty()) {
            std::error_code ec;
            std::filesystem::create_directories(a.out, ec);
        }
        const std::string err = write_text_file(path, j.dump(2) + "\n");
        if (!err.empty()) {
            std::fprintf(stderr, "%s\n", err.c_str());
            return 2;
        }
        if (!a.out.empty()) {
            const std::string e = write_growth_plot(a.out + "/growth.png", g.segments, g.feature_set, g.features,
                                                    "error growth under " + model_label(mc->spec));
            if (!e.empty()) std::fprintf(stderr, "warning: growth.png: %s\n", e.c_str());
        }
        if (!a.drive.quiet) std::printf("wrote %s\n", path.c_str());
    }
    return 0;
}

}  // namespace

Verb add_diagnose_verb(CLI::App& app) {
    auto a = std::make_shared<DiagnoseArgs>();
    CLI::App* sub = app.add_subcommand(
        "diagnose", "which physical effect is missing? Tries every catalogue effect the model lacks (fitted, scored "
                    "by RMS, BIC and on held-out pieces), correlates each error's growth with the terrain and motion "
                    "variables, proposes custom formulas by sparse regression, and ranks them all");
    add_drive_options(sub, a->drive, true);
    auto* model = sub->add_option("--model", a->model, "the current effects model; default: the scenario's");
    sub->add_flag("--no-slip", a->no_slip, "start from rigid no-slip kinematics")->excludes(model);
    sub->add_option("--json", a->json, "write the diagnosis as JSON");
    sub->add_option("--out", a->out, "folder for diagnosis.json and growth.png");
    return {sub, [a] { return run_diagnose(*a); }};
}

}  // namespace traverse
