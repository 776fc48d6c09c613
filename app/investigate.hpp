// Wiring shared by the model-versus-measurement verbs (compare, diagnose,
// fit, history): loading drives (one scenario + telemetry, or a campaign),
// the model with any added effects, and writing what they produce (metrics,
// aligned rows, pictures, the report, the history entry). The physics is in
// sim/compare, sim/fit and sim/diagnose.
#pragma once

#include "app/world.hpp"
#include "assets/history_io.hpp"
#include "assets/model_io.hpp"
#include "sim/compare.hpp"
#include "sim/diagnose.hpp"
#include "sim/fit.hpp"

#include <CLI/CLI.hpp>

#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace traverse {

// What every investigation verb takes.
struct DriveArgs {
    std::string scenario;
    std::string telemetry;
    std::string campaign;
    std::string frame = "site";
    std::string telemetry_frame;  // "" = as --frame
    double step_m = 0.01;
    int threads = 0;
    bool quiet = false;
};
// Adds SCENARIO, --telemetry, --campaign (hidden from the help when not allowed), --frame, --step-m, --threads, --quiet.
void add_drive_options(CLI::App* sub, DriveArgs& a, bool campaign);

// The drives, with the worlds that own their terrains and rovers.
struct Drives {
    std::vector<std::unique_ptr<World>> worlds;
    std::vector<FitDrive> drives;
    std::vector<std::string> telemetry_paths;
    // Per drive: the telemetry's own extra columns and their cells, per
    // measured row (formats.md: extra columns are kept -- aligned.csv).
    std::vector<std::vector<std::string>> extra_columns;
    std::vector<std::vector<std::vector<std::string>>> extra_text;
    std::string campaign;  // the campaign file, when one was given
    // The model the first scenario names (its "model"), "" when none.
    std::string scenario_model;
};
// Loads them; prints every problem and returns nullopt on bad input.
std::optional<Drives> load_drives(const DriveArgs& a);

// The model: --model, else the scenario's, else none (no slip); then each
// --add. nullopt (errors printed) on a bad file or argument.
struct ModelChoice {
    std::string path;   // the file read, "" when none
    ModelFile file;     // as read (std and fit blocks kept)
    ModelSpec spec;     // with the added effects
    std::vector<std::string> added_labels;  // labels of the added effects (their params are fitted)
};
std::optional<ModelChoice> choose_model(const std::string& model_path, bool no_slip, const Drives& d,
                                        const std::vector<std::string>& add);

// An effect's label as EffectsModel numbers them (its parameters are "label.key").
std::string effect_label(const ModelSpec& spec, size_t i);

// Each effect's fitted standard deviations (the finite ones), as a model
// file's "std" lists them: per effect of f.spec, by parameter name.
std::vector<ParamList> fitted_std(const FitResult& f);

// The label of a model in the history and the pictures: "no slip" or
// "wheel_slip + downslope_slide".
std::string model_label(const ModelSpec& spec);

// Metrics of a comparison as JSON (cli.md's compare metrics.json).
Json error_stats_json(const ErrorStats& s);
Json metrics_json(const Comparison& c, const World& w, const Rehearsal& r, const FitDrive& d);

// Writes DIR/aligned.csv (every measured row with the model at the same
// (command, progress) and the errors, then the telemetry's own extra columns
// as written: extra_text[measured row][column]); "" or an error sentence.
std::string write_aligned_csv(const std::string& path, const Comparison& c, const FitDrive& d,
                              FrameConvention frame, const std::vector<std::string>& extra_columns = {},
                              const std::vector<std::vector<std::string>>& extra_text = {});

// Pictures. Each returns "" or an error sentence.
std::string write_map_png(const std::string& path, const World& w, const Rehearsal& model, const Comparison& c,
                          const std::string& title);
std::string write_error_plot(const std::string& path, const Comparison& c, const Rehearsal& model,
                             const World& w, const std::string& title);
std::string write_growth_plot(const std::string& path, const std::vector<GrowthSegment>& segments,
                              const FeatureSet& features, const std::vector<FeatureCorrelation>& correlations,
                              const std::string& title);
std::string write_history_plot(const std::string& path, const History& h);

// A fitted model file's JSON: the fitted values with their std, the "fit"
// block (the drives, errors before and after, the noise, each parameter's
// report, the correlation) and the "covariance" of two or more identifiable
// parameters. One writer for traverse fit and the editor's fit. With
// `start` (the model file the fit began from), a parameter that was not
// fitted and still has the value it was read with keeps the std it was read
// with, and its covariance with the others so kept; with the refitted ones
// its correlation is unknown and taken as 0.
Json fitted_model_json(const FitResult& f, const FitOptions& o, const std::vector<std::string>& telemetry,
                       const std::vector<std::string>& scenarios, const std::string& campaign, const ModelFile* start = nullptr);

// The history file beside an output (the output's folder): DIR/../history.jsonl
// for compare --out DIR, FOLDER/history.jsonl for fit --out FOLDER/M2.json.
std::string history_beside(const std::string& output, bool output_is_folder);
// Appends an entry; prints a warning (not an error) when it cannot.
// model_path: the model the step started from (the --model file, or the
// scenario's), as docs/history.md's inputs.model; a fit gives its fitted
// parameters' std (kept in the entry's model) and the file it wrote (the
// entry's "output").
void record_history(const std::string& history_path, const std::string& verb, const std::string& label,
                    const Drives& d, const std::string& model_path, const ModelSpec& spec, const ErrorStats& s,
                    bool quiet, const std::vector<ParamList>* stds = nullptr, const std::string& output = "");

// Telemetry rows as measured poses.
std::vector<MeasuredPose> measured_poses(const struct Telemetry& t);

// Warns of each step in the error that stays (Comparison::jumps), at its
// line of `telemetry`, and of a first row whose roll or pitch disagrees with
// the settled start (start_attitude_problems).
void print_jumps(const Comparison& c, const std::string& telemetry);

}  // namespace traverse
