// traverse merge-dispersion A.json B.json ... [--json FILE]
// Combines the reports of `check --dispersion N --shard I/K` (one per shard)
// into the report one run would have written: the per-sample results are
// merged, and the summary computed from them, so the answer is bit for bit
// the single run's.
#include "app/check_run.hpp"
#include "app/verbs.hpp"

#include <cstdio>
#include <memory>

namespace traverse {

namespace {

struct MergeArgs {
    std::vector<std::string> files;
    std::string json;
    bool quiet = false;
};

int run_merge(const MergeArgs& a) {
    std::vector<DispersionFile> shards;
    Json first_report;
    std::vector<Diagnostic> errors;
    for (const std::string& f : a.files) {
        Loaded<Json> j = read_json_file(f, 1u << 30);
        if (!j.ok()) {
            errors.insert(errors.end(), j.errors.begin(), j.errors.end());
            continue;
        }
        Loaded<DispersionFile> d = dispersion_from_json(*j.value, f);
        if (!d.ok()) {
            errors.insert(errors.end(), d.errors.begin(), d.errors.end());
            continue;
        }
        if (d.value->shard_count == 0) {
            errors.push_back({f, 0, 0, "/dispersion", "not a shard: this report already holds the whole dispersion"});
            continue;
        }
        if (shards.empty()) first_report = *j.value;
        else if (d.value->config != shards.front().config)
            errors.push_back({f, 0, 0, "/dispersion/config",
                              "this shard comes from another check than " + a.files.front() +
                                  " (different inputs, rules, draws, seed or sample count): shards must come from the "
                                  "same `check --dispersion N` command line"});
        else if (d.value->shard_count != shards.front().shard_count)
            errors.push_back({f, 0, 0, "/dispersion/shard/count",
                              "shard of " + std::to_string(d.value->shard_count) + ", the others are of " +
                                  std::to_string(shards.front().shard_count)});
        shards.push_back(std::move(*d.value));
    }
    if (errors.empty()) {
        const int k = shards.front().shard_count;
        std::vector<const DispersionFile*> by_index(size_t(k) + 1, nullptr);
        for (size_t i = 0; i < shards.size(); ++i) {
            const DispersionFile& s = shards[i];
            const auto [first, end] = shard_range(s.samples, s.shard_index, s.shard_count);
            if (s.first != first || s.end != end)
                errors.push_back({a.files[i], 0, 0, "/dispersion/per_sample",
                                  "holds samples " + std::to_string(s.first) + ".." + std::to_string(s.end) +
                                      ", not shard " + std::to_string(s.shard_index) + "/" + std::to_string(k) + "'s"});
            else if (by_index[size_t(s.shard_index)])
                errors.push_back({a.files[i], 0, 0, "/dispersion/shard/index",
                                  "shard " + std::to_string(s.shard_index) + "/" + std::to_string(k) + " given twice"});
            else
                by_index[size_t(s.shard_index)] = &s;
        }
        std::string missing;
        for (int i = 1; i <= k; ++i)
            if (!by_index[size_t(i)]) missing += (missing.empty() ? "" : ", ") + std::to_string(i) + "/" + std::to_string(k);
        if (errors.empty() && !missing.empty())
            errors.push_back({"", 0, 0, "", "missing shard" + std::string(missing.find(',') == std::string::npos ? " " : "s ") +
                                                missing + ": every shard 1/K..K/K is needed"});
        if (errors.empty()) {
            DispersionFile merged = *by_index[1];
            merged.shard_index = merged.shard_count = 0;
            merged.first = 0;
            merged.end = merged.samples;
            merged.results.clear();
            for (int i = 1; i <= k; ++i)
                merged.results.insert(merged.results.end(), by_index[size_t(i)]->results.begin(),
                                      by_index[size_t(i)]->results.end());
            const DispersionSummary s = summarize(merged.results, merged.zones, merged.codes, merged.max_probability);
            const FrameConvention frame = first_report.value("frame", "site") == "mer" ? FrameConvention::Mer
                                                                                      : FrameConvention::Site;
            Json report = first_report;
            report["dispersion"] = dispersion_json(merged, &s, frame);
            const bool nominal_ok = report.contains("violations") && report["violations"].is_array() &&
                                    report["violations"].empty();
            report["passed"] = nominal_ok && s.failed.empty();
            if (!a.json.empty()) {
                if (const std::string err = write_file_atomic(a.json, report.dump(1) + "\n"); !err.empty()) {
                    std::fprintf(stderr, "%s\n", err.c_str());
                    return 2;
                }
            }
            if (!a.quiet) {
                std::printf("merged %d shards: %d samples (seed %llu), %d completed\n", k, s.samples,
                            (unsigned long long)merged.seed, s.completed);
                for (const auto& [name, p] : s.zones)
                    std::printf("  zone %-24s P(enter) = %.4f  95%% CI [%.4f, %.4f]  (%d)\n", ("'" + name + "'").c_str(),
                                p.probability, p.lo, p.hi, p.count);
                for (const auto& [code, p] : s.rules)
                    if (p.count > 0)
                        std::printf("  rule %-24s P(break) = %.4f  95%% CI [%.4f, %.4f]  (%d)\n", code.c_str(),
                                    p.probability, p.lo, p.hi, p.count);
                std::printf("%s%s\n", report["passed"].get<bool>() ? "PASSED" : "FAILED",
                            a.json.empty() ? "" : ("; wrote " + a.json).c_str());
            }
            return report["passed"].get<bool>() ? 0 : 1;
        }
    }
    print_diagnostics(errors);
    return 2;
}

}  // namespace

Verb add_merge_dispersion_verb(CLI::App& app) {
    auto args = std::make_shared<MergeArgs>();
    CLI::App* sub = app.add_subcommand(
        "merge-dispersion", "combine the reports of `check --dispersion N --shard I/K` (all K shards) into the report "
                            "one run writes, bit for bit");
    sub->add_option("shards", args->files, "the shards' check reports (--json files)")->required()->check(CLI::ExistingFile);
    sub->add_option("--json", args->json, "write the merged report here");
    sub->add_flag("--quiet,-q", args->quiet, "no summary");
    return {sub, [args] { return run_merge(*args); }};
}

}  // namespace traverse
