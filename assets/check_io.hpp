// The files of `traverse check`: its JSON report (violations, the
// per-command table, the dispersion with every sample's result so shards can
// be merged exactly), reading a report's dispersion back (merge-dispersion,
// render --dispersion), the uncertainty a dispersion samples (from a model's
// "std" and "covariance" and the rules file), and the inputs' fingerprints.
// Formats: ../shared/spec/cli.md and docs/check.md.
#pragma once

#include "assets/diagnostics.hpp"
#include "assets/json_util.hpp"
#include "assets/model_io.hpp"
#include "assets/rules_io.hpp"
#include "assets/scenario_io.hpp"
#include "sim/check.hpp"
#include "sim/dispersion.hpp"

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace traverse {

// ---- inputs -----------------------------------------------------------------

struct InputFile {
    std::string role;    // scenario, terrain, dem, rover, urdf, rover_mesh, sequence, keepout, keepin, materials, model, rules
    std::string path;    // as the tool opened it
    std::string sha256;  // lowercase hex
    uint64_t bytes = 0;
};

// Every file a check of this scenario reads (the terrain's DEM image or glTF
// buffers, the rover's URDF and meshes included), without hashes.
std::vector<InputFile> scenario_inputs(const Scenario& scenario, const RoverModel& rover,
                                       const std::string& model_path, const std::string& rules_path);
// An output must never replace what the command reads: "" when `out` is
// none of `inputs` (by path, or by file where both exist: a link or another
// spelling of it), else the error sentence for `flag` naming the input.
std::string overwrites_input(const std::string& flag, const std::string& out, const std::vector<InputFile>& inputs);
// Fills sha256 and bytes; errors name each file that cannot be read.
std::vector<Diagnostic> hash_inputs(std::vector<InputFile>& files);
Json inputs_json(const std::vector<InputFile>& files);
// Why a check report's "inputs" are not the files `mine` (hashed) by
// content, role by role (files of role `skip_role` left out), or "" when they
// are: a render drawing a report's dispersion must draw the drive it was
// sampled about.
std::string inputs_mismatch(const Json& report_inputs, const std::vector<InputFile>& mine, const std::string& skip_role);

// ---- the uncertainty sampled -------------------------------------------------

// The dispersion's draws: every parameter with a "std" in the model file
// (normal, clipped to its catalogue range; correlated through the model's
// "covariance" when given), then the rules file's "dispersion.params"
// (replacing the model's for the same name), and its start uncertainty.
// Errors name the model or rules file and the JSON path (an unknown
// parameter name, a covariance that is not square, symmetric and positive
// semi-definite, a range outside the parameter's accepted values).
Loaded<DispersionSpec> make_dispersion_spec(const ModelFile* model_file, const std::string& model_path,
                                            const ModelSpec* model, const RulesFile& rules, int samples,
                                            uint64_t seed);

// ---- JSON --------------------------------------------------------------------

Json pose_json(const RoverState& s, FrameConvention frame);
// A violation: {"code", "command", "text", "line", "progress", "x", "y", "z", "yaw_deg", "message", ...}.
// `commands_text` / `lines`: the sequence's source text per command (may be empty).
Json violation_json(const RuleViolation& v, const std::vector<std::string>& commands_text, const std::vector<int>& lines,
                    const std::string& prediction, FrameConvention frame);
// The violation's sentence with its position in the user's frame.
std::string violation_text(const RuleViolation& v, FrameConvention frame);
// The per-command table: {"index", "text", "driven", "completed", "end", "change", "distance_m",
// "duration_s", "commanded_duration_s", "max_tilt_deg", "min_clearance_m", "events"}.
Json command_table_json(const std::vector<CommandRow>& rows, const std::vector<std::string>& commands_text,
                        const std::vector<double>& commanded_s, FrameConvention frame);

// What a dispersion file holds (the "dispersion" block of a check report).
struct DispersionFile {
    int samples = 0;
    uint64_t seed = 0;
    double max_probability = 0.05;
    std::vector<std::string> zones;  // keep-out zone names, in index order
    std::vector<std::string> codes;  // rule codes reported
    int shard_index = 0, shard_count = 0;  // 0: not a shard
    int first = 0, end = 0;          // sample indices held
    std::vector<SampleResult> results;
    Json config;                     // what must agree between shards: draws, zones, codes, inputs, rules
};

// What must agree between shards (the draws, seed, sample count, zones,
// rule codes and `fingerprint`: a hash of the inputs and rules).
Json dispersion_config(const DispersionSpec& spec, const std::vector<std::string>& zones,
                       const std::vector<std::string>& codes, const std::string& fingerprint);
// An ellipse axis's angle (degrees from the site x axis towards y) in the
// user's frame (MER: from x = north towards y = east).
inline double ellipse_angle_deg(double site_deg, FrameConvention f) {
    return f == FrameConvention::Mer ? 90.0 - site_deg : site_deg;
}
// The "dispersion" block. `summary` null: a shard (per-sample results only).
Json dispersion_json(const DispersionFile& d, const DispersionSummary* summary, FrameConvention frame);
// Reads a check report's "dispersion" block (`report` is the whole report).
Loaded<DispersionFile> dispersion_from_json(const Json& report, const std::string& file);

// Writes text to path through a temporary file renamed into place, so a
// failure leaves no half-written file; "" or an error sentence.
std::string write_file_atomic(const std::string& path, const std::string& text);

}  // namespace traverse
