// traverse history FILE [--out PNG]: the error after each step of an investigation.
#include "app/investigate.hpp"
#include "app/verbs.hpp"
#include "assets/history_io.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>

namespace traverse {

namespace {

struct HistoryArgs {
    std::string file;
    std::string out;
    bool quiet = false;
};

int run_history(const HistoryArgs& a) {
    Loaded<History> h = load_history(a.file);
    print_diagnostics(h.warnings, "warning");
    if (!h.ok()) {
        print_diagnostics(h.errors);
        return 2;
    }
    if (h.value->entries.empty()) {  // an empty history is a history (docs/history.md), with nothing to draw
        if (!a.quiet)
            std::printf("%s: the history has no entries yet (compare and fit append to it); no chart written\n",
                        a.file.c_str());
        return 0;
    }
    if (!a.quiet) {
        std::printf("%-4s %-20s %-8s %-48s %10s %10s %10s %8s\n", "step", "time (UTC)", "verb", "model", "RMS (cm)",
                    "final (cm)", "max (cm)", "hdg (deg)");
        // A metric an entry does not have is "-".
        auto v = [](const std::optional<double>& x, double k, int width) {
            char b[32];
            if (x && std::isfinite(*x)) std::snprintf(b, sizeof b, "%*.2f", width, *x * k);
            else std::snprintf(b, sizeof b, "%*s", width, "-");
            return std::string(b);
        };
        for (size_t i = 0; i < h.value->entries.size(); ++i) {
            const HistoryEntry& e = h.value->entries[i];
            std::string label = e.label.size() > 48 ? e.label.substr(0, 45) + "..." : e.label;
            std::printf("%-4zu %-20s %-8s %-48s %s %s %s %s\n", i + 1, iso8601_as_utc(e.time_utc).c_str(), e.verb.c_str(),
                        label.c_str(), v(e.metrics.rms_position_m, 100, 10).c_str(),
                        v(e.metrics.final_position_m, 100, 10).c_str(), v(e.metrics.max_position_m, 100, 10).c_str(),
                        v(e.metrics.rms_heading_deg, 1, 8).c_str());
        }
    }
    const std::string out =
        !a.out.empty() ? a.out : (std::filesystem::path(a.file).parent_path() / "history.png").string();
    {
        std::string ext = std::filesystem::path(out).extension().string();
        for (char& ch : ext) ch = char(std::tolower(static_cast<unsigned char>(ch)));
        if (ext != ".png") {
            std::fprintf(stderr, "error: --out %s: the chart is a PNG image; name it FILE.png\n", out.c_str());
            return 2;
        }
    }
    const std::string err = write_history_plot(out, *h.value);
    if (!err.empty()) {
        std::fprintf(stderr, "error: %s\n", err.c_str());
        return 2;
    }
    if (!a.quiet) std::printf("wrote %s\n", out.c_str());
    return 0;
}

}  // namespace

Verb add_history_verb(CLI::App& app) {
    auto a = std::make_shared<HistoryArgs>();
    CLI::App* sub = app.add_subcommand(
        "history", "the error after each step of an investigation (every compare and fit appends to history.jsonl): "
                   "a table and a bar chart");
    sub->add_option("file", a->file, "history.jsonl")->required()->check(CLI::ExistingFile);
    sub->add_option("--out", a->out, "the chart to write (PNG; default: history.png beside FILE)");
    sub->add_flag("--quiet,-q", a->quiet, "no table");
    return {sub, [a] { return run_history(*a); }};
}

}  // namespace traverse
