// traverse: rehearse, render, check and compare rover drives. Thin: each verb
// lives in its own file and calls the modules below.
#include "app/verbs.hpp"

#include <cstdio>
#include <vector>

int main(int argc, char** argv) {
    CLI::App app{"traverse: rehearse planetary-rover drive sequences over real terrain"};
    app.require_subcommand(1);
    app.set_version_flag("--version", "traverse 0.1");
    const std::vector<traverse::Verb> verbs = {
        traverse::add_rehearse_verb(app),
        traverse::add_render_verb(app),
    };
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
