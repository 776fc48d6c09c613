// Wiring shared by `check`, `export`, `merge-dispersion` and the record
// replay of `rehearse RECORD.json`: load the world, the model and the rules,
// rehearse with and without slip, check both (sim/check, sequence/
// command_rules), optionally run the dispersion (sim/dispersion), and build
// the check report (assets/check_io). The physics is in sim/.
#pragma once

#include "app/world.hpp"
#include "assets/check_io.hpp"
#include "assets/model_io.hpp"
#include "assets/rules_io.hpp"
#include "sim/check.hpp"
#include "sim/dispersion.hpp"

#include <optional>
#include <string>
#include <vector>

namespace traverse {

struct CheckArgs {
    std::string scenario;
    std::string model;
    bool no_slip = false;
    std::string rules;
    double step_m = 0.01;
    double step_deg = 0.5;
    std::string frame = "site";
    bool quiet = false;
    int threads = 0;
    int dispersion = 0;          // samples; 0: none
    int shard_index = 0, shard_count = 0;  // 0: the whole dispersion
    std::optional<uint64_t> seed;
};

// The inputs named on the command line (scenario, --model, --rules): what an
// output may be checked against before any work (the scenario's own files
// are known only once it is read: CheckRun::inputs).
std::vector<InputFile> named_inputs(const CheckArgs& a);

// One prediction (no slip, or with the model) and what the check found.
struct CheckPrediction {
    std::string name;            // "no_slip" | "slip"
    Rehearsal rehearsal;
    std::vector<RuleViolation> violations;
};

struct CheckRun {
    World world;
    FrameConvention frame = FrameConvention::Site;
    std::string model_path;      // "" when none (or --no-slip)
    std::optional<LoadedModel> model;  // with effects
    RulesFile rules;
    std::vector<InputFile> inputs;
    // What the rules read (pointers into `world`: made on demand, so moving a CheckRun is safe).
    CheckContext context() const { return {&world.rover, &world.keepout, &world.keepin, world.scenario.goal}; }
    std::vector<RuleViolation> command_violations;  // command limits (no rehearsal needed)
    std::vector<CheckPrediction> predictions;            // no_slip first, then slip when there is a model
    bool passed = false;                            // no violation anywhere (and the dispersion passed)
    // Dispersion (when asked).
    std::optional<DispersionSpec> spec;
    DispersionFile dispersion;
    std::optional<DispersionSummary> summary;       // absent for a shard
    double dispersion_wall_s = 0.0;
    const CheckPrediction& primary() const { return predictions.back(); }
};

// Loads and runs; prints every problem and returns nullopt on bad input.
std::optional<CheckRun> run_check(const CheckArgs& args);

// The check report (cli.md's check JSON). Deterministic: no times in it.
Json check_report_json(const CheckRun& run);

// Prints the violations for a driver, as rehearse does, and a verdict line.
void print_check(const CheckRun& run, bool quiet);

// Parses "--dispersion N" and "--shard I/K"; an empty string is an error
// sentence naming the option.
std::string parse_samples(const std::string& text, int& samples);
std::string parse_shard(const std::string& text, int& index, int& count);

// The one-line fingerprint of what a dispersion depends on (inputs and rules).
std::string check_fingerprint(const CheckRun& run);

// `traverse rehearse RECORD.json`: re-runs a record's inputs, verifies their
// hashes and the end poses bit for bit. Exit 0 reproduced, 1 differs, 2 bad
// or changed input. Writes DIR/summary.json and DIR/trajectory.csv.
int replay_record(const std::string& record_path, const std::string& out_dir, bool quiet);

// The version baked in at configure time (git describe), "unknown" outside git.
const char* tool_version();

}  // namespace traverse
