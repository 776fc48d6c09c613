#include "app/world.hpp"

#include "assets/terrain_io.hpp"
#include "assets/rover_io.hpp"

#include <cstdio>
#include <unistd.h>

namespace traverse {

void print_diagnostics(const std::vector<Diagnostic>& diags, const char* prefix) {
    const bool is_error = std::string(prefix) == "error";
    for (const Diagnostic& d : diags)
        std::fprintf(stderr, "%s%s\n", is_error ? "" : (std::string(prefix) + ": ").c_str(), format(d).c_str());
}

Progress::Progress(std::string label, bool quiet)
    : label_(std::move(label)), enabled_(!quiet && isatty(fileno(stderr))) {}

Progress::~Progress() { done(); }

void Progress::update(double f) {
    if (!enabled_) return;
    const int pct = int(f * 100.0);
    if (pct == last_percent_) return;
    last_percent_ = pct;
    std::fprintf(stderr, "\r%s %3d%%", label_.c_str(), pct);
    std::fflush(stderr);
}

void Progress::done() {
    if (enabled_ && last_percent_ >= 0) std::fprintf(stderr, "\r%s done\n", label_.c_str());
    enabled_ = false;
}

std::optional<World> load_world(const std::string& scenario_path, const WorldOptions& opt) {
    Loaded<Scenario> sc = load_scenario(scenario_path, opt.frame);
    if (!sc.ok()) {
        print_diagnostics(sc.errors);
        return std::nullopt;
    }
    World w;
    w.scenario = *sc.value;
    std::vector<Diagnostic> errors;

    Loaded<RoverModel> rover = load_rover(w.scenario.rover, "");
    if (rover.ok()) w.rover = *rover.value;
    errors.insert(errors.end(), rover.errors.begin(), rover.errors.end());
    print_diagnostics(rover.warnings, "warning");

    Loaded<std::string> text = read_text_file(w.scenario.sequence_path);
    if (text.ok()) {
        Loaded<Sequence> seq = parse_sequence(*text.value, w.scenario.sequence_path);
        if (seq.ok()) w.sequence = *seq.value;
        errors.insert(errors.end(), seq.errors.begin(), seq.errors.end());
    } else {
        errors.insert(errors.end(), text.errors.begin(), text.errors.end());
    }
    if (!w.scenario.keepout_path.empty()) {
        Loaded<std::vector<Zone>> z = load_zones(w.scenario.keepout_path, "name");
        if (z.ok()) w.keepout = *z.value;
        errors.insert(errors.end(), z.errors.begin(), z.errors.end());
    }
    MaterialMap materials;
    if (!w.scenario.materials_path.empty()) {
        Loaded<std::vector<Zone>> z = load_zones(w.scenario.materials_path, "material");
        if (z.ok()) materials.zones = *z.value;
        errors.insert(errors.end(), z.errors.begin(), z.errors.end());
    }
    if (!errors.empty()) {  // report cheap problems before the expensive terrain load
        print_diagnostics(errors);
        return std::nullopt;
    }
    {
        Progress p("loading terrain", opt.quiet);
        p.update(0.0);
        Loaded<Terrain> t = load_terrain(w.scenario.terrain_path);
        print_diagnostics(t.warnings, "warning");
        if (!t.ok()) {
            print_diagnostics(t.errors);
            return std::nullopt;
        }
        w.terrain = std::move(*t.value);
        w.terrain->materials = std::move(materials);
    }
    return w;
}

}  // namespace traverse
