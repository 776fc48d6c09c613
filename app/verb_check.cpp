// traverse check SCENARIO [--model M.json | --no-slip] [--rules R.json] [--json FILE]
//                [--dispersion N [--shard I/K] [--seed S] [--threads T]]
#include "app/check_run.hpp"
#include "app/verbs.hpp"

#include <cstdio>
#include <memory>

namespace traverse {

namespace {

struct CheckVerbArgs {
    CheckArgs check;
    std::string json;
    std::string dispersion;
    std::string shard;
    uint64_t seed = 0;
    bool seed_given = false;
};

int run_check_verb(CheckVerbArgs& a) {
    if (!a.dispersion.empty()) {
        if (std::string e = parse_samples(a.dispersion, a.check.dispersion); !e.empty()) {
            std::fprintf(stderr, "%s\n", e.c_str());
            return 2;
        }
    }
    if (!a.shard.empty()) {
        if (a.check.dispersion == 0) {
            std::fprintf(stderr, "--shard %s: needs --dispersion N (the samples to split)\n", a.shard.c_str());
            return 2;
        }
        if (std::string e = parse_shard(a.shard, a.check.shard_index, a.check.shard_count); !e.empty()) {
            std::fprintf(stderr, "%s\n", e.c_str());
            return 2;
        }
        if (a.json.empty()) {
            std::fprintf(stderr, "--shard %s: needs --json FILE (the shard's samples, for merge-dispersion)\n",
                         a.shard.c_str());
            return 2;
        }
    }
    if (a.seed_given) a.check.seed = a.seed;
    if (!a.json.empty())
        if (const std::string err = overwrites_input("--json", a.json, named_inputs(a.check)); !err.empty()) {
            std::fprintf(stderr, "error: %s\n", err.c_str());  // before the check's (and dispersion's) work
            return 2;
        }
    std::optional<CheckRun> run = run_check(a.check);
    if (!run) return 2;
    if (!a.json.empty()) {
        if (const std::string err = overwrites_input("--json", a.json, run->inputs); !err.empty()) {
            std::fprintf(stderr, "error: %s\n", err.c_str());
            return 2;
        }
        const std::string err = write_file_atomic(a.json, check_report_json(*run).dump(1) + "\n");
        if (!err.empty()) {
            std::fprintf(stderr, "%s\n", err.c_str());
            return 2;
        }
    }
    print_check(*run, a.check.quiet);
    if (!a.json.empty() && !a.check.quiet) std::printf("wrote %s\n", a.json.c_str());
    return run->passed ? 0 : 1;
}

}  // namespace

Verb add_check_verb(CLI::App& app) {
    auto args = std::make_shared<CheckVerbArgs>();
    CLI::App* sub = app.add_subcommand(
        "check", "check the scenario's sequence against flight rules (defaults from the rover model, or --rules), with "
                 "and without slip; optionally a Monte Carlo dispersion over the model's uncertainty. Exit 0 clean, "
                 "1 a rule fails, 2 bad input");
    CheckArgs& c = args->check;
    sub->add_option("scenario", c.scenario, "scenario.json")->required()->check(CLI::ExistingFile);
    auto* model = sub->add_option("--model", c.model, "effects model (slip) JSON; default: the scenario's model");
    sub->add_flag("--no-slip", c.no_slip, "check the rigid no-slip prediction only")->excludes(model);
    sub->add_option("--rules", c.rules, "flight-rules JSON (docs/check.md); default: the rover model's limits");
    sub->add_option("--json", args->json, "write the report (violations, per-command table, dispersion) here");
    sub->add_option("--dispersion", args->dispersion, "Monte Carlo samples over the model's and the start's uncertainty");
    sub->add_option("--shard", args->shard, "run only shard I of K of the samples (1 <= I <= K); merge with merge-dispersion");
    sub->add_option("--seed", args->seed, "dispersion seed (default: the rules file's, else 1)")
        ->each([args](const std::string&) { args->seed_given = true; });
    sub->add_option("--threads", c.threads, "threads for the dispersion (default: all cores)")->check(CLI::Range(0, 1024));
    sub->add_option("--step-m", c.step_m, "drive step along the surface, metres")->check(kFiniteNumber)->check(CLI::Range(1e-4, 1.0));
    sub->add_option("--step-deg", c.step_deg, "turn step, degrees")->check(kFiniteNumber)->check(CLI::Range(0.01, 10.0));
    sub->add_option("--frame", c.frame, "pose convention in and out: site or mer")->check(CLI::IsMember({"site", "mer"}));
    sub->add_flag("--quiet,-q", c.quiet, "only the violations");
    return {sub, [args] { return run_check_verb(*args); }};
}

}  // namespace traverse
