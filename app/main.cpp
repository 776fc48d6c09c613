// traverse: rehearse, render, check and compare rover drives. Thin: each verb
// lives in its own file and calls the modules below.
#include "app/verbs.hpp"

#include <cstdio>
#include <string>
#include <vector>

int main(int argc, char** argv) {
    CLI::App app{"traverse: rehearse planetary-rover drive sequences over real terrain"};
    app.require_subcommand(1);
    app.set_version_flag("--version", "traverse 0.1");
    const std::vector<traverse::Verb> verbs = {
        traverse::add_rehearse_verb(app),
        traverse::add_render_verb(app),
        traverse::add_compare_verb(app),
        traverse::add_diagnose_verb(app),
        traverse::add_fit_verb(app),
        traverse::add_history_verb(app),
        traverse::add_check_verb(app),
        traverse::add_export_verb(app),
        traverse::add_merge_dispersion_verb(app),
    };
    if (argc > 1 && argv[1][0] != '-') {
        const std::string verb = argv[1];
        bool known = false;
        std::string names;
        for (const traverse::Verb& v : verbs) {
            known = known || v.command->get_name() == verb;
            names += (names.empty() ? "" : ", ") + v.command->get_name();
        }
        if (!known) {
            std::fprintf(stderr, "traverse: unknown verb '%s'; available verbs: %s (traverse --help)\n", verb.c_str(),
                         names.c_str());
            return 2;
        }
    }
    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        const int code = app.exit(e);
        return code == 0 ? 0 : 2;  // bad usage
    }
    for (const traverse::Verb& v : verbs)
        if (v.command->parsed()) return v.run();
    return 2;
}
