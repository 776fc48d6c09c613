// The verbs of `traverse`, each registered on the CLI by its own file.
#pragma once

#include <CLI/CLI.hpp>

#include <functional>

namespace traverse {

// A verb adds its subcommand and returns it with the function that runs it.
struct Verb {
    CLI::App* command = nullptr;
    std::function<int()> run;  // returns the exit code
};
Verb add_rehearse_verb(CLI::App& app);
Verb add_render_verb(CLI::App& app);

}  // namespace traverse
