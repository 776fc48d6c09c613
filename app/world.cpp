#include "app/world.hpp"

#include "assets/terrain_io.hpp"
#include "assets/trajectory_io.hpp"
#include "assets/rover_io.hpp"

#include <cstdio>
#include <unistd.h>

namespace traverse {

void print_diagnostics(const std::vector<Diagnostic>& diags, const char* prefix) {
    const bool is_error = std::string(prefix) == "error";
    for (const Diagnostic& d : diags)
        std::fprintf(stderr, "%s%s\n", is_error ? "" : (std::string(prefix) + ": ").c_str(), format(d).c_str());
}

bool report_events(const Rehearsal& r, const World& w, FrameConvention frame) {
    bool problem = false;
    for (const Event& e : r.events) {
        // Of the notes, the summaries of violations that lasted: how bad, how long.
        const bool summary = e.code == "tilt_end" || e.code == "unstable_end" || e.code == "high_centre_end";
        if (e.kind == Event::Kind::Info && !summary) continue;
        const bool bad = e.kind == Event::Kind::Violation || e.kind == Event::Kind::Stop;
        problem = problem || bad;
        std::string where = "start";
        if (e.command >= 0 && e.command < int(w.sequence.commands.size())) {
            where = "command " + std::to_string(e.command + 1) + " of " + std::to_string(w.sequence.commands.size()) +
                    " (" + w.scenario.sequence_path + ":" + std::to_string(w.sequence.locations[e.command].line) +
                    ": " + w.sequence.text[e.command] + ")";
        }
        std::fprintf(stderr, "%s: %s: %s\n", bad ? "violation" : summary ? "note" : "warning", where.c_str(),
                     event_text(e, frame).c_str());
    }
    return problem;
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

Loaded<World> load_world_diagnosed(const std::string& scenario_path, const WorldOptions& opt) {
    Loaded<World> out;
    auto fail = [&](const std::vector<Diagnostic>& errors) {
        out.errors.insert(out.errors.end(), errors.begin(), errors.end());
        return std::move(out);
    };
    auto warn = [&](const std::vector<Diagnostic>& warnings) {
        out.warnings.insert(out.warnings.end(), warnings.begin(), warnings.end());
    };
    Loaded<Scenario> sc = load_scenario(scenario_path, opt.frame);
    warn(sc.warnings);
    if (!sc.ok()) return fail(sc.errors);
    World w;
    w.scenario = *sc.value;
    std::vector<Diagnostic> errors;

    Loaded<RoverModel> rover = load_rover(w.scenario.rover, "");
    if (rover.ok()) w.rover = *rover.value;
    // An unknown built-in name (no path): the scenario's "rover" is what is wrong.
    const bool rover_name = w.scenario.rover.find_first_of("/.") == std::string::npos;
    for (Diagnostic& d : rover.errors)
        if (rover_name) {
            d.file = scenario_path;
            d.where = "/rover";
        }
    errors.insert(errors.end(), rover.errors.begin(), rover.errors.end());
    warn(rover.warnings);

    Loaded<std::string> text = read_text_file(w.scenario.sequence_path);
    if (text.ok()) {
        Loaded<Sequence> seq = parse_sequence(*text.value, w.scenario.sequence_path);
        warn(seq.warnings);
        if (seq.ok()) w.sequence = *seq.value;
        // An absolute TURN heading is a pose: in MER's frame it is clockwise
        // from north. Relative turns and arc radii keep the spec's meaning
        // (positive = counter-clockwise seen from above) in either frame.
        // (Records made before replay only with this arithmetic, so it stays
        // in the site frame too; the editor keeps the commands as typed.)
        for (Command& c : w.sequence.commands)
            if (c.kind == Command::Kind::Turn && c.turn_absolute)
                c.turn_rad = yaw_from_convention_rad(rad_to_deg(c.turn_rad), opt.frame);
        errors.insert(errors.end(), seq.errors.begin(), seq.errors.end());
    } else {
        errors.insert(errors.end(), text.errors.begin(), text.errors.end());
    }
    if (!w.scenario.keepout_path.empty()) {
        Loaded<std::vector<Zone>> z = load_zones(w.scenario.keepout_path, "name");
        warn(z.warnings);
        if (z.ok()) w.keepout = *z.value;
        errors.insert(errors.end(), z.errors.begin(), z.errors.end());
    }
    if (!w.scenario.keepin_path.empty()) {
        Loaded<std::vector<Zone>> z = load_zones(w.scenario.keepin_path, "name");
        warn(z.warnings);
        if (z.ok()) w.keepin = *z.value;
        errors.insert(errors.end(), z.errors.begin(), z.errors.end());
        // Keep-in means "inside one of these corridors": a file with none
        // would make every pose a violation, or (read as no rule) none.
        if (z.ok() && z.value->empty())
            errors.push_back({w.scenario.keepin_path, 0, 0, "/features",
                              "no keep-in corridor in the file: add a Polygon feature, or remove \"keepin\" from the "
                              "scenario"});
    }
    MaterialMap materials;
    if (!w.scenario.materials_path.empty()) {
        Loaded<std::vector<Zone>> z = load_zones(w.scenario.materials_path, "material");
        warn(z.warnings);
        if (z.ok()) materials.zones = *z.value;
        errors.insert(errors.end(), z.errors.begin(), z.errors.end());
    }
    // GeoJSON coordinates are the site frame's whatever --frame says: say so
    // once, or a zone drawn in MER's axes is silently somewhere else.
    static bool zones_frame_said = false;  // once a run (a campaign loads many worlds)
    if (opt.frame == FrameConvention::Mer && !opt.quiet && !zones_frame_said)
        for (const std::string* zones : {&w.scenario.keepout_path, &w.scenario.keepin_path, &w.scenario.materials_path})
            if (!zones->empty()) {
                zones_frame_said = true;
                warn({{*zones, 0, 0, "",
                       "zones are read in the site frame (x east, y north), as GeoJSON is; --frame mer changes "
                       "only the poses (start, goal, telemetry, outputs)"}});
                break;
            }
    if (!errors.empty()) return fail(errors);  // report cheap problems before the expensive terrain load
    {
        Progress p("loading terrain", opt.quiet);
        p.update(0.0);
        Loaded<Terrain> t = load_terrain(w.scenario.terrain_path);
        warn(t.warnings);
        if (!t.ok()) return fail(t.errors);
        w.terrain = std::move(*t.value);
        w.terrain->materials = std::move(materials);
    }
    // Checks that need the terrain: the start must be on it; zones wholly off
    // it are probably in the wrong units or frame (longitude/latitude?).
    const Vec3 lo = w.terrain->min_m(), hi = w.terrain->max_m();
    char extent[160];
    std::snprintf(extent, sizeof extent, "x %.1f..%.1f, y %.1f..%.1f", lo.x(), hi.x(), lo.y(), hi.y());
    if (!w.terrain->height_at(w.scenario.start.x_m, w.scenario.start.y_m)) {
        const Vec3 p = to_convention(Vec3(w.scenario.start.x_m, w.scenario.start.y_m, 0), opt.frame);
        const double sx = w.scenario.start.x_m, sy = w.scenario.start.y_m;
        const bool inside = sx >= lo.x() && sx <= hi.x() && sy >= lo.y() && sy <= hi.y();
        char msg[320];
        if (inside)  // within the terrain's box, but no surface: a hole, a gap, or outside a ragged outline
            std::snprintf(msg, sizeof msg,
                          "there is no surface under the start (%.2f, %.2f): it is within the terrain's extent but "
                          "over a hole or gap in it (a DEM's nodata, missing cells) or outside its outline; move the "
                          "start onto the surface or check --frame",
                          p.x(), p.y());
        else
            std::snprintf(msg, sizeof msg,
                          "the start (%.2f, %.2f) is not on the terrain (it spans %s, site frame); "
                          "move the start or check --frame",
                          p.x(), p.y(), extent);
        std::string text = msg;
        // A mesh standing on its side: taller in z than it is deep in x or
        // y, by far (a Y-up OBJ: its heights went to y, its depth to z).
        const double dz = hi.z() - lo.z(), thin = std::min(hi.x() - lo.x(), hi.y() - lo.y());
        if (!w.terrain->is_height_grid() && dz > 1.0 && dz > 2.0 * thin) {
            char hint[300];
            std::snprintf(hint, sizeof hint,
                          ". The terrain stands on its side: %.1f m tall (z) but %.1f m across in %s. Meshes are read "
                          "z-up; if it was exported Y-up, export it again with Z up (or as glTF, whose y-up is "
                          "converted)",
                          dz, thin, hi.x() - lo.x() < hi.y() - lo.y() ? "x" : "y");
            text += hint;
        }
        return fail({{w.scenario.file, 0, 0, "/start", text}});
    }
    auto check_zones = [&](const std::vector<Zone>& zones, const std::string& file, const char* what) {
        for (const Zone& z : zones)
            if (z.max_m.x() < lo.x() || z.min_m.x() > hi.x() || z.max_m.y() < lo.y() || z.min_m.y() > hi.y())
                warn({{file, 0, 0, "", std::string(what) + " '" + z.name + "' lies wholly outside the terrain (" + extent +
                                           "): coordinates must be site-frame metres, not longitude/latitude"}});
    };
    check_zones(w.keepout, w.scenario.keepout_path, "keep-out zone");
    check_zones(w.keepin, w.scenario.keepin_path, "keep-in corridor");
    if (const auto& g = w.scenario.goal; g && !w.terrain->height_at(g->p_m.x(), g->p_m.y())) {
        const Vec3 p = to_convention(Vec3(g->p_m.x(), g->p_m.y(), 0), opt.frame);
        char msg[320];
        std::snprintf(msg, sizeof msg,
                      "the goal (%.2f, %.2f) is not on the terrain (it spans %s, site frame): no drive can end "
                      "there; check its coordinates or --frame",
                      p.x(), p.y(), extent);
        warn({{w.scenario.file, 0, 0, "/goal", msg}});
    }
    check_zones(w.terrain->materials.zones, w.scenario.materials_path, "material zone");
    out.value = std::move(w);
    return out;
}

std::optional<World> load_world(const std::string& scenario_path, const WorldOptions& opt) {
    Loaded<World> w = load_world_diagnosed(scenario_path, opt);
    if (!opt.draws)  // the URDF importer's words for a visual mesh it could not find
        std::erase_if(w.warnings, [](const Diagnostic& d) {
            return d.message.find("mesh not found (link ") == 0 || d.message.find("visual meshes was found") != std::string::npos;
        });
    print_diagnostics(w.warnings, "warning");
    if (!w.ok()) {
        print_diagnostics(w.errors);
        return std::nullopt;
    }
    const std::vector<std::string>& notes = w.value->rover.notes;
    if (!opt.quiet && opt.draws)  // what an importer assumed (a URDF's limits, rates, ...)
        for (const std::string& n : notes)
            std::fprintf(stderr, "note: %s: assumed: %s\n", w.value->scenario.rover.c_str(), n.c_str());
    else if (!opt.quiet && !notes.empty())
        std::fprintf(stderr, "note: %s: %zu value%s assumed where the file gives none (traverse rehearse lists them)\n",
                     w.value->scenario.rover.c_str(), notes.size(), notes.size() == 1 ? "" : "s");
    return std::move(*w.value);
}

}  // namespace traverse
