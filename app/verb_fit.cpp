// traverse fit SCENARIO --telemetry T.csv [--model M.json] [--add EFFECT]... [--fix NAME]... [--out M2.json]
// traverse fit --campaign C.json [--model M.json] [--add EFFECT]... [--out M2.json]
#include "app/investigate.hpp"
#include "assets/check_io.hpp"
#include "app/verbs.hpp"

#include "assets/trajectory_io.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <unistd.h>

namespace traverse {

namespace {

struct FitArgs {
    DriveArgs drive;
    std::string model;
    bool no_slip = false;
    std::vector<std::string> add;
    std::vector<std::string> fix;
    std::string out;
    std::string history;
    bool no_history = false;
    std::string label;
    int max_iterations = 40;
};

int run_fit(const FitArgs& a) {
    std::optional<Drives> d = load_drives(a.drive);
    if (!d) return 2;
    std::optional<ModelChoice> mc = choose_model(a.model, a.no_slip, *d, a.add);
    if (!mc) return 2;
    if (!a.out.empty()) {  // before the fit's minutes, not after
        std::vector<InputFile> reads;
        for (const auto& w : d->worlds) {
            const std::vector<InputFile> mine = scenario_inputs(w->scenario, w->rover, mc->path, "");
            reads.insert(reads.end(), mine.begin(), mine.end());
        }
        for (const std::string& t : d->telemetry_paths) reads.push_back({"telemetry", t, "", 0});
        if (!d->campaign.empty()) reads.push_back({"campaign", d->campaign, "", 0});
        if (const std::string err = overwrites_input("--out", a.out, reads); !err.empty()) {
            std::fprintf(stderr, "error: %s\n", err.c_str());
            return 2;
        }
        if (const std::string err = output_path_problem(a.out); !err.empty()) {
            std::fprintf(stderr, "error: --out %s\n", err.c_str());
            return 2;
        }
    }
    if (mc->spec.effects.empty()) {
        std::fprintf(stderr, "error: there is nothing to fit: the model has no effects (name one with --add, e.g. "
                             "--add downslope_slide, or give --model M.json)\n");
        return 2;
    }
    std::vector<std::string> free = default_free_parameters(mc->spec);
    const std::vector<std::string> all = build_or_assert(mc->spec)->param_names();
    for (const std::string& f : a.fix) {
        if (std::find(all.begin(), all.end(), f) == all.end()) {
            std::string names;
            for (const std::string& n : all) names += (names.empty() ? "" : ", ") + n;
            std::fprintf(stderr, "error: --fix %s: the model has no such parameter; its parameters are: %s\n",
                         f.c_str(), names.c_str());
            return 2;
        }
        free.erase(std::remove(free.begin(), free.end(), f), free.end());
    }
    if (free.empty()) {
        std::fprintf(stderr, "error: every parameter is fixed; nothing to fit\n");
        return 2;
    }
    size_t rows = 0;
    for (const FitDrive& dr : d->drives) rows += dr.measured.size();
    if (rows < 3 * free.size() + 2) {
        std::fprintf(stderr, "error: %zu measured rows are too few to fit %zu parameters (at least %zu); give longer "
                             "telemetry or more drives\n",
                     rows, free.size(), 3 * free.size() + 2);
        return 2;
    }

    FitOptions o;
    o.rehearsal.step_m = a.drive.step_m;
    o.threads = a.drive.threads;
    o.max_iterations = a.max_iterations;
    // The residual weights: the measurement noise, estimated from the rows.
    Baseline b = rehearse_baseline(mc->spec, d->drives, o.rehearsal, o.threads);
    o.noise = b.noise;
    for (size_t k = 0; k < b.comparisons.size() && k < d->telemetry_paths.size(); ++k)
        print_jumps(b.comparisons[k], d->telemetry_paths[k]);
    const bool chatty = !a.drive.quiet && isatty(fileno(stderr));
    o.progress = [&](int it, double cost) {
        if (chatty) std::fprintf(stderr, "\rfitting: iteration %d, cost %.6g   ", it, cost);
    };
    FitResult f = fit_model(mc->spec, free, d->drives, o);
    if (chatty) std::fprintf(stderr, "\n");

    if (!a.drive.quiet) {
        // The rows the fit used (the model file's fit.rows_fitted): those the
        // starting model never reaches are left out (warned above).
        const size_t used = size_t(std::max(0, f.rows_fitted));
        std::printf("fitted %zu parameter%s to %zu rows of %zu drive%s%s (%d iterations, %d rehearsals, %.1f s): %s\n",
                    free.size(), free.size() == 1 ? "" : "s", used, d->drives.size(), d->drives.size() == 1 ? "" : "s",
                    used < rows ? (" (" + std::to_string(rows - used) + " left out)").c_str() : "", f.iterations,
                    f.rehearsals, f.seconds, f.converged ? "converged" : "NOT converged");
        std::printf("  %-32s %12s %12s %12s  %s\n", "parameter", "start", "fitted", "std", "");
        for (const ParamReport& p : f.params)
            std::printf("  %-32s %12.6g %12.6g %12.3g  %s\n", p.name.c_str(), p.initial, p.value, p.std, p.note.c_str());
        std::printf("RMS position error %.2f cm -> %.2f cm, heading %.2f -> %.2f deg (noise about %.2f cm)\n",
                    100 * f.before.overall.position_m.rms, 100 * f.after.overall.position_m.rms,
                    rad_to_deg(f.before.overall.heading_rad.rms), rad_to_deg(f.after.overall.heading_rad.rms),
                    100 * o.noise.position_m);
        auto reached = [](const ModelScore& m) {
            size_t n = 0;
            for (const std::vector<char>& r : m.reached) n += size_t(std::count(r.begin(), r.end(), 1));
            return n;
        };
        if (reached(f.after) != reached(f.before))
            std::printf("  (before: on the %zu rows the starting model reaches; after: on the %zu the fitted model "
                        "reaches, as compare counts them)\n",
                        reached(f.before), reached(f.after));
        if (d->drives.size() > 1)
            for (size_t k = 0; k < d->drives.size(); ++k)
                std::printf("  %-24s %.2f cm -> %.2f cm\n", d->drives[k].name.c_str(),
                            100 * f.before.per_drive[k].position_m.rms, 100 * f.after.per_drive[k].position_m.rms);
    }
    for (const std::string& w : f.warnings) std::fprintf(stderr, "warning: %s\n", w.c_str());
    if (!f.converged) {
        std::fprintf(stderr, "error: the fit did not converge (%s); no model written. Try fewer parameters (--fix), "
                             "a better start (--model), or more iterations (--max-iterations)\n",
                     f.termination.c_str());
        return 1;
    }
    const std::vector<ParamList> stds_of_fit = fitted_std(f);
    // The history's step: over several drives "final" is the worst drive's
    // final error (the overall statistics' final is the last drive's alone).
    auto step_stats = [](const ModelScore& m) {
        ErrorStats s = m.overall;
        if (m.per_drive.size() > 1) {
            s.position_m.final = 0.0;
            for (const ErrorStats& p : m.per_drive)
                if (p.samples > 0) s.position_m.final = std::max(s.position_m.final, std::abs(p.position_m.final));
        }
        return s;
    };
    // A history's first step is where it started: a history begun by a fit
    // gets the starting model's comparison first (its "before").
    auto record = [&](const std::string& hp, const std::vector<ParamList>* stds, const std::string& output) {
        std::error_code ec;
        if (!std::filesystem::exists(hp, ec) || std::filesystem::file_size(hp, ec) == 0)
            record_history(hp, "compare", model_label(mc->file.spec), *d, mc->path, mc->file.spec, step_stats(f.before),
                           true, nullptr);
        record_history(hp, "fit", !a.label.empty() ? a.label : model_label(f.spec), *d, mc->path, f.spec,
                       step_stats(f.after), a.drive.quiet, stds, output);
    };
    if (a.out.empty()) {
        // No model file, but a history named with --history still gets the
        // step (its entry holds the fitted model itself).
        const bool history = !a.no_history && !a.history.empty();
        if (!a.drive.quiet)
            std::printf("(no --out: the fitted model was not written%s)\n",
                        history || a.no_history ? "" : ", nor a history entry: give --history FILE for one");
        if (history) record(a.history, &stds_of_fit, "");
        return 0;
    }
    std::vector<std::string> scenarios;
    for (const auto& w : d->worlds) scenarios.push_back(w->scenario.file);
    const std::vector<ParamList>& stds = stds_of_fit;
    if (std::filesystem::path(a.out).has_parent_path()) {
        std::error_code ec;
        std::filesystem::create_directories(std::filesystem::path(a.out).parent_path(), ec);
    }
    const Json model = fitted_model_json(f, o, d->telemetry_paths, scenarios, d->campaign, &mc->file);
    const std::string err = write_text_file(a.out, model.dump(2) + "\n");
    if (!err.empty()) {
        std::fprintf(stderr, "%s\n", err.c_str());
        return 2;
    }
    if (!a.drive.quiet) std::printf("wrote %s\n", a.out.c_str());
    if (!a.no_history) {
        const std::string hp = !a.history.empty() ? a.history : history_beside(a.out, false);
        record(hp, &stds, a.out);
    }
    return 0;
}

}  // namespace

Verb add_fit_verb(CLI::App& app) {
    auto a = std::make_shared<FitArgs>();
    CLI::App* sub = app.add_subcommand(
        "fit", "least squares (Ceres) over the model's free parameters and the added effects, on one drive or a "
               "campaign of many: robust to visual-odometry outliers, bounded by physics, with standard deviations; "
               "writes a model file that rehearse, render and compare take");
    add_drive_options(sub, a->drive, true);
    auto* model = sub->add_option("--model", a->model, "the model to start from; default: the scenario's");
    sub->add_flag("--no-slip", a->no_slip, "start from no effects (use with --add)")->excludes(model);
    sub->add_option("--add", a->add,
                    "add an effect and fit it: a catalogue name (downslope_slide) or custom:TARGET=FORMULA "
                    "(custom:yaw_rate=k*curvature)");
    sub->add_option("--fix", a->fix, "keep a parameter at its value (name as printed, e.g. wheel_slip.alpha)");
    sub->add_option("--out", a->out, "the fitted model file to write (JSON)");
    auto* hist = sub->add_option("--history", a->history, "history file to append to (default: history.jsonl beside --out)");
    sub->add_flag("--no-history", a->no_history, "do not append to the history")->excludes(hist);
    sub->add_option("--label", a->label, "this step's name in the history");
    sub->add_option("--max-iterations", a->max_iterations, "solver iterations at most")->check(CLI::Range(1, 1000));
    return {sub, [a] { return run_fit(*a); }};
}

}  // namespace traverse
