// traverse compare SCENARIO --telemetry T.csv [--model M.json | --no-slip] [--out DIR] [--frame site|mer]
#include "app/investigate.hpp"
#include "app/verbs.hpp"

#include "assets/telemetry_io.hpp"
#include "assets/trajectory_io.hpp"

#include <cstdio>
#include <filesystem>
#include <sstream>

namespace traverse {

namespace {

struct CompareArgs {
    DriveArgs drive;
    std::string model;
    bool no_slip = false;
    std::string out = "out/compare";
    std::string history;
    bool no_history = false;
    std::string label;
};

std::string cm(double m) {
    char b[32];
    std::snprintf(b, sizeof b, "%.1f cm", 100.0 * m);
    return b;
}

std::string deg(double rad) {
    char b[32];
    std::snprintf(b, sizeof b, "%.2f deg", rad_to_deg(rad));
    return b;
}

std::string report_md(const CompareArgs& a, const World& w, const Comparison& c, const Rehearsal& r,
                      const std::string& label, const std::vector<FeatureCorrelation>& corr, bool history_plot,
                      const std::vector<std::string>& pictures_failed) {
    std::ostringstream o;
    o << "# Model versus measurement: " << w.scenario.file << "\n\n";
    o << "- telemetry: `" << a.drive.telemetry << "`\n- model: " << label
      << (a.model.empty() ? "" : " (`" + a.model + "`)") << "\n- rows compared: " << c.overall.samples;
    if (!c.outliers.empty()) o << " (" << c.outliers.size() << " visual-odometry outliers left out)";
    if (!c.unmatched.empty()) o << "; " << c.unmatched.size() << " rows after the model stopped were not compared";
    o << "\n- measurement noise (estimated from the rows): " << cm(c.noise.position_m) << ", "
      << deg(c.noise.heading_rad) << "\n\n";
    o << "| error | RMS | final | max |\n|---|---|---|---|\n";
    auto row = [&](const char* n, const ChannelStats& s, bool angle) {
        o << "| " << n << " | " << (angle ? deg(s.rms) : cm(s.rms)) << " | "
          << (angle ? deg(s.final) : cm(s.final)) << " | " << (angle ? deg(s.max) : cm(s.max)) << " |\n";
    };
    row("position (horizontal)", c.overall.position_m, false);
    row("along-track", c.overall.along_m, false);
    row("cross-track", c.overall.cross_m, false);
    row("height", c.overall.height_m, false);
    row("heading", c.overall.heading_rad, true);
    row("roll", c.overall.roll_rad, true);
    row("pitch", c.overall.pitch_rad, true);
    o << "\n![map: measured (magenta) and modelled paths, error whiskers coloured by size](map.png)\n\n";
    o << "## Per command\n\n| # | command | rows | RMS position | final position | RMS heading |\n|---|---|---|---|---|---|\n";
    for (size_t k = 0; k < c.per_command.size(); ++k) {
        const ErrorStats& s = c.per_command[k];
        o << "| " << k + 1 << " | `" << (k < w.sequence.text.size() ? w.sequence.text[k] : "") << "` | " << s.samples;
        if (s.samples == 0)  // no row compared: no data, not a perfect match
            o << " | - | - | - |\n";
        else
            o << " | " << cm(s.position_m.rms) << " | " << cm(std::abs(s.position_m.final)) << " | "
              << deg(s.heading_rad.rms) << " |\n";
    }
    o << "\n![errors against the distance driven, command boundaries marked](errors.png)\n\n";
    o << "## Where the error grows\n\nGrowth rate of each error channel over ~1 m segments (the error a segment adds, "
         "each path in its own heading frame) against the terrain and motion variables. A strong correlation names "
         "the variable a missing effect depends on (`traverse diagnose` tries the catalogue and proposes custom "
         "formulas).\n\n| channel | variable | r | segments |\n|---|---|---|---|\n";
    std::string last;
    int shown = 0;
    for (const FeatureCorrelation& f : corr) {
        if (f.channel != last) {
            last = f.channel;
            shown = 0;
        }
        if (shown++ >= 3) continue;
        char b[160];
        std::snprintf(b, sizeof b, "| %s | %s | %+.2f | %d |\n", f.channel.c_str(), f.feature.c_str(), f.correlation,
                      f.segments);
        o << b;
    }
    o << "\n![growth rates against the best-correlated variables](growth.png)\n";
    if (history_plot) o << "\n## The investigation so far\n\n![error after each step](history.png)\n";
    if (!r.completed) o << "\n**The model stopped before the end of the sequence.**\n";
    for (const std::string& f : pictures_failed) o << "\n(picture not written: " << f << ")\n";
    return o.str();
}

int run_compare(const CompareArgs& a) {
    if (!a.drive.campaign.empty()) {
        std::fprintf(stderr, "error: compare takes one drive (SCENARIO --telemetry T.csv); fit and diagnose take "
                             "--campaign\n");
        return 2;
    }
    std::optional<Drives> d = load_drives(a.drive);
    if (!d) return 2;
    std::optional<ModelChoice> mc = choose_model(a.model, a.no_slip, *d, {});
    if (!mc) return 2;
    const World& w = *d->worlds.front();
    const FitDrive& drive = d->drives.front();
    const FrameConvention frame = a.drive.frame == "mer" ? FrameConvention::Mer : FrameConvention::Site;
    std::error_code ec;
    std::filesystem::create_directories(a.out, ec);
    if (ec) {
        const std::string why = output_path_problem(a.out, true);
        std::fprintf(stderr, "%s\n", !why.empty() ? why.c_str()
                                                  : (a.out + ": cannot create the output folder: " + ec.message()).c_str());
        return 2;
    }
    RehearsalOptions ro;
    ro.step_m = a.drive.step_m;
    Progress progress("rehearsing", a.drive.quiet);
    progress.update(0.0);
    Baseline b = rehearse_baseline(mc->spec, d->drives, ro, a.drive.threads);
    progress.done();
    const Comparison& c = b.comparisons.front();
    const Rehearsal& r = b.rehearsals.front();
    const std::string label = !a.label.empty() ? a.label : model_label(mc->spec);

    // Warnings a driver must see: outliers and what could not be compared.
    for (const AlignedRow& row : c.rows)
        if (row.outlier)
            std::fprintf(stderr,
                         "warning: %s:%d: visual-odometry outlier (its error departs %.3g m and %.3g deg from "
                         "the trend of its neighbours' errors; %.3g m from the model): left out of the statistics, "
                         "the map's framing and, by the robust loss, the fit\n",
                         a.drive.telemetry.c_str(), row.measured.line, row.departure_m, rad_to_deg(row.departure_rad),
                         row.position_m);
    print_jumps(c, a.drive.telemetry);
    if (!c.unmatched.empty()) {
        std::fprintf(stderr, "warning: the model stopped before the measurements end: %zu rows (from %s:%d) are not "
                             "compared\n",
                     c.unmatched.size(), a.drive.telemetry.c_str(), drive.measured[c.unmatched.front()].line);
        report_events(r, w, frame);
    }

    Json m = metrics_json(c, w, r, drive);
    m["scenario"] = w.scenario.file;
    m["telemetry"] = a.drive.telemetry;
    m["model"] = mc->path;
    m["label"] = label;
    m["effects"] = model_to_json(mc->spec)["effects"];
    std::vector<std::string> failed;
    auto check = [&](const std::string& what, const std::string& err) {
        if (!err.empty()) {
            std::fprintf(stderr, "warning: %s: %s\n", what.c_str(), err.c_str());
            failed.push_back(what + ": " + err);
        }
    };
    std::string err = write_text_file(a.out + "/metrics.json", m.dump(2) + "\n");
    if (err.empty())
        err = write_aligned_csv(a.out + "/aligned.csv", c, drive, frame, d->extra_columns.front(), d->extra_text.front());
    if (!err.empty()) {
        std::fprintf(stderr, "%s\n", err.c_str());
        return 2;
    }
    const std::string title = drive.name + ": " + label;
    check("map.png", write_map_png(a.out + "/map.png", w, r, c, title));
    check("errors.png", write_error_plot(a.out + "/errors.png", c, r, w, title));
    std::vector<std::string> materials;
    for (const Zone& z : w.terrain->materials.zones) materials.push_back(z.name);
    const FeatureSet fs = growth_features(materials);
    const std::vector<GrowthSegment> segs = growth_segments(c, b.steps.front(), drive.commands, fs);
    const std::vector<FeatureCorrelation> corr = correlate(segs, fs);
    check("growth.png", write_growth_plot(a.out + "/growth.png", segs, fs, corr, title));

    bool history_plot = false;
    if (!a.no_history) {
        const std::string hp = !a.history.empty() ? a.history : history_beside(a.out, true);
        record_history(hp, "compare", label, *d, mc->path, mc->spec, c.overall, a.drive.quiet);
        Loaded<History> h = load_history(hp);
        if (h.ok() && !h.value->entries.empty()) {
            const std::string e = write_history_plot(a.out + "/history.png", *h.value);
            check("history.png", e);
            history_plot = e.empty();
        }
    }
    err = write_text_file(a.out + "/report.md", report_md(a, w, c, r, label, corr, history_plot, failed));
    if (!err.empty()) {
        std::fprintf(stderr, "%s\n", err.c_str());
        return 2;
    }
    if (!a.drive.quiet) {
        std::printf("%s vs %s: %d rows, RMS position error %s (final %s, max %s), RMS heading %s; noise about %s\n",
                    label.c_str(), a.drive.telemetry.c_str(), c.overall.samples, cm(c.overall.position_m.rms).c_str(),
                    cm(std::abs(c.overall.position_m.final)).c_str(), cm(c.overall.position_m.max).c_str(),
                    deg(c.overall.heading_rad.rms).c_str(), cm(c.noise.position_m).c_str());
        int worst = -1;
        for (size_t k = 0; k < c.per_command.size(); ++k)
            if (c.per_command[k].samples > 0 &&
                (worst < 0 || c.per_command[k].position_m.rms > c.per_command[size_t(worst)].position_m.rms))
                worst = int(k);
        if (worst >= 0)
            std::printf("largest error in command %d (%s; command %d in the telemetry, which counts from 0): RMS %s\n",
                        worst + 1, w.sequence.text[size_t(worst)].c_str(), worst,
                        cm(c.per_command[size_t(worst)].position_m.rms).c_str());
        std::printf("wrote %s/{metrics.json,aligned.csv,map.png,errors.png,growth.png,report.md}\n", a.out.c_str());
    }
    return c.unmatched.empty() ? 0 : 1;
}

}  // namespace

Verb add_compare_verb(CLI::App& app) {
    auto a = std::make_shared<CompareArgs>();
    CLI::App* sub = app.add_subcommand(
        "compare", "compare the model's rehearsal with measured poses (visual odometry) at equal (command, progress): "
                   "errors along/cross-track, height and heading overall and per command, pictures of where the "
                   "model fails, a report; appends to the investigation's history");
    add_drive_options(sub, a->drive, false);
    auto* model = sub->add_option("--model", a->model, "effects model (slip) JSON; default: the scenario's model");
    sub->add_flag("--no-slip", a->no_slip, "rigid no-slip kinematics (ignore the scenario's model)")->excludes(model);
    sub->add_option("--out", a->out, "output folder (created)");
    auto* hist = sub->add_option("--history", a->history, "history file to append to (default: history.jsonl beside DIR)");
    sub->add_flag("--no-history", a->no_history, "do not append to the history")->excludes(hist);
    sub->add_option("--label", a->label, "this step's name in the history (default: the model's effects)");
    return {sub, [a] { return run_compare(*a); }};
}

}  // namespace traverse
