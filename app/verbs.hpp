// The verbs of `traverse`, each registered on the CLI by its own file.
#pragma once

#include <CLI/CLI.hpp>

#include <cmath>
#include <functional>
#include <string>

namespace traverse {

// A verb adds its subcommand and returns it with the function that runs it.
struct Verb {
    CLI::App* command = nullptr;
    std::function<int()> run;  // returns the exit code
};
Verb add_rehearse_verb(CLI::App& app);

// CLI::Range lets NaN through (every comparison with NaN is false).
inline const CLI::Validator kFiniteNumber(
    [](std::string& text) {
        try {
            size_t used = 0;
            const double v = std::stod(text, &used);
            if (used != text.size()) return std::string("not a number: " + text);
            return std::isfinite(v) ? std::string() : std::string("must be a finite number, got " + text);
        } catch (...) {
            return std::string("not a number: " + text);
        }
    },
    "FINITE");
Verb add_render_verb(CLI::App& app);
Verb add_compare_verb(CLI::App& app);
Verb add_diagnose_verb(CLI::App& app);
Verb add_fit_verb(CLI::App& app);
Verb add_history_verb(CLI::App& app);
Verb add_check_verb(CLI::App& app);
Verb add_export_verb(CLI::App& app);
Verb add_merge_dispersion_verb(CLI::App& app);

}  // namespace traverse
