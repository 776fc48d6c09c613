// traverse render SCENARIO [--model M.json] [--telemetry T.csv] [--compare-slip]
//                 [--view top|oblique|chase] [--camera ex,ey,ez,tx,ty,tz,fov] [--size WxH] --out FILE.png
#include "app/investigate.hpp"  // measured_poses
#include "app/verbs.hpp"
#include "app/world.hpp"

#include "assets/trajectory_io.hpp"
#include "assets/check_io.hpp"  // render --dispersion (issue 11)
#include "assets/mesh_io.hpp"
#if __has_include("assets/model_io.hpp")
#include "assets/model_io.hpp"  // effects model files (issue 3)
#define TRAVERSE_RENDER_HAS_MODELS 1
#endif
#include "assets/telemetry_io.hpp"
#include "render/offscreen.hpp"
#include "render/scene.hpp"
#include "sim/compare.hpp"
#include "sim/rehearsal.hpp"

#include <cctype>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <memory>
#include <sstream>

namespace traverse {

namespace {

struct RenderArgs {
    std::string scenario;
    std::string model;
    std::string telemetry;
    bool compare_slip = false;
    std::string view = "top";
    std::string camera;
    std::string size = "1920x1080";
    std::string colour = "shaded";
    int samples = 4;
    std::string out;
    std::string frame = "site";
    std::string telemetry_frame;  // "" = as --frame
    std::string dispersion;       // a check report with a dispersion, drawn over the drive
    bool no_labels = false;
    bool quiet = false;
};

// The effects model for the with-slip drive (assets/model_io.hpp); null when
// no model is named or it has no effects. `ok` is false on a bad model file.
struct EffectsHandle {
    std::shared_ptr<MotionEffects> effects;
    bool ok = true;
};

EffectsHandle load_effects(const std::string& path, const MaterialMap& materials) {
    EffectsHandle h;
    if (path.empty()) return h;
#ifdef TRAVERSE_RENDER_HAS_MODELS
    Loaded<LoadedModel> lm = load_model(path);
    print_diagnostics(lm.warnings, "warning");
    if (!lm.ok()) {
        print_diagnostics(lm.errors);
        h.ok = false;
        return h;
    }
    print_diagnostics(check_model_materials(lm.value->file.spec, materials, path), "warning");
    if (lm.value->model && !lm.value->model->empty()) {
        lm.value->model->bind(materials);
        h.effects = lm.value->model;
    }
#else
    (void)materials;
    std::fprintf(stderr, "warning: %s: this build cannot read effects models; drawing the no-slip rehearsal\n",
                 path.c_str());
#endif
    return h;
}

bool parse_size(const std::string& s, int& w, int& h) {
    char x = 0;
    std::istringstream in(s);
    if (!(in >> w >> x >> h) || (x != 'x' && x != 'X') || !in.eof()) return false;
    return w >= 16 && h >= 16 && w <= 8192 && h <= 8192;
}

bool parse_camera(const std::string& s, Vec3& eye, Vec3& target, double& fov) {
    std::vector<double> v;
    std::stringstream in(s);
    std::string item;
    while (std::getline(in, item, ',')) {
        try {
            size_t used = 0;
            v.push_back(std::stod(item, &used));
            if (used != item.size()) return false;
        } catch (...) {
            return false;
        }
    }
    if (v.size() != 7) return false;
    eye = Vec3(v[0], v[1], v[2]);
    target = Vec3(v[3], v[4], v[5]);
    fov = v[6];
    return fov > 1.0 && fov < 170.0 && (eye - target).norm() > 1e-6;
}

// The rover's visual meshes, read through the safe import
// (assets/mesh_import.hpp), so a malformed mesh is a warning here, never a
// crash. One that is missing or broken is left out, with a warning naming
// the rover file and the path tried, and the rover is drawn without it; when
// none can be read, empty (the built-in box geometry).
std::vector<VisualMesh> load_visuals(const RoverModel& rover, const std::string& rover_file) {
    static const char* const kLinks[] = {"chassis", "rocker_left", "rocker_right", "bogie_left", "bogie_right", "wheel"};
    const std::string base_dir = std::filesystem::path(rover_file).parent_path().string();
    std::vector<VisualMesh> out;
    for (const RoverVisual& v : rover.visuals) {
        // The readers resolve a mesh against the rover file's folder already
        // (a path usable from here); joined again, a relative scenario path
        // named r/x/../r/x/../mesh.glb. Only a path that is not there is
        // tried against base_dir.
        std::filesystem::path p(v.mesh_path);
        std::error_code ec;
        if (p.is_relative() && !base_dir.empty() && !std::filesystem::exists(p, ec) &&
            std::filesystem::exists(std::filesystem::path(base_dir) / p, ec))
            p = std::filesystem::path(base_dir) / p;
        Loaded<MeshData> m = load_mesh(p.string());
        if (!m.ok()) {
            const std::string why = m.errors.empty() ? std::string("unreadable") : m.errors.front().message;
            std::string part = kLinks[int(v.link)];
            if (v.link == VisualLink::Wheel && v.wheel >= 0 && v.wheel < kWheels) part += std::string(" ") + kWheelNames[v.wheel];
            std::fprintf(stderr, "warning: %s: the %s's visual mesh %s (%s): %s; the rover is drawn without it\n",
                         rover_file.c_str(), part.c_str(), v.mesh_path.c_str(),
                         std::filesystem::absolute(p, ec).lexically_normal().string().c_str(), why.c_str());
            continue;
        }
        VisualMesh vm;
        vm.visual = v;
        vm.positions = std::move(m.value->positions);
        vm.normals = std::move(m.value->normals);
        vm.indices = std::move(m.value->indices);
        out.push_back(std::move(vm));
    }
    if (out.empty() && !rover.visuals.empty())
        std::fprintf(stderr, "warning: %s: none of the rover's %zu visual meshes could be read: drawing the built-in "
                             "rover geometry instead\n",
                     rover_file.c_str(), rover.visuals.size());
    return out;
}

int run_render(const RenderArgs& a) {
    const auto t0 = std::chrono::steady_clock::now();
    // The picture is a PNG whatever the name says: refuse a name that says otherwise.
    {
        std::string ext = std::filesystem::path(a.out).extension().string();
        for (char& ch : ext) ch = char(std::tolower(static_cast<unsigned char>(ch)));
        if (ext != ".png") {
            std::fprintf(stderr, "--out %s: render writes PNG images only; name the output FILE.png\n",
                         a.out.c_str());
            return 2;
        }
        if (const std::string err = output_path_problem(a.out); !err.empty()) {
            std::fprintf(stderr, "--out %s\n", err.c_str());
            return 2;
        }
    }
    int width = 0, height = 0;
    if (!parse_size(a.size, width, height)) {
        std::fprintf(stderr, "--size %s: expected WIDTHxHEIGHT, e.g. 1920x1080 (16 to 8192 pixels each)\n",
                     a.size.c_str());
        return 2;
    }
    SceneOptions so;
    so.width_px = width;
    so.height_px = height;
    so.labels = !a.no_labels;
    so.view = a.view == "oblique" ? ViewKind::Oblique : a.view == "chase" ? ViewKind::Chase : ViewKind::Top;
    if (!a.camera.empty()) {
        if (!parse_camera(a.camera, so.eye_m, so.target_m, so.fov_deg)) {
            std::fprintf(stderr, "--camera %s: expected seven numbers ex,ey,ez,tx,ty,tz,fov_deg (site frame, "
                                 "metres; eye and target apart; fov between 1 and 170 degrees)\n",
                         a.camera.c_str());
            return 2;
        }
        so.view = ViewKind::Explicit;
    }
    so.colouring = a.colour == "slope" ? TerrainColouring::Slope
                   : a.colour == "material" ? TerrainColouring::Material : TerrainColouring::Shaded;

    WorldOptions wo;
    wo.frame = a.frame == "mer" ? FrameConvention::Mer : FrameConvention::Site;
    wo.quiet = a.quiet;
    std::optional<World> w = load_world(a.scenario, wo);
    if (!w) return 2;
    {
        // A PNG16 DEM is a .png too: the picture must not replace the terrain.
        std::vector<InputFile> reads =
            scenario_inputs(w->scenario, w->rover, !a.model.empty() ? a.model : w->scenario.model_path, "");
        if (!a.telemetry.empty()) reads.push_back({"telemetry", a.telemetry, "", 0});
        if (!a.dispersion.empty()) reads.push_back({"dispersion report", a.dispersion, "", 0});
        if (const std::string err = overwrites_input("--out", a.out, reads); !err.empty()) {
            std::fprintf(stderr, "error: %s\n", err.c_str());
            return 2;
        }
    }

    std::optional<Telemetry> telemetry;
    if (!a.telemetry.empty()) {
        TelemetryExpectations expect;  // the drive it claims to be: sequence length, start pose
        expect.commands = int(w->sequence.commands.size());
        expect.start = w->scenario.start;
        const FrameConvention tf = a.telemetry_frame.empty() ? wo.frame
                                   : a.telemetry_frame == "mer" ? FrameConvention::Mer
                                                                : FrameConvention::Site;
        Loaded<Telemetry> t = load_telemetry(a.telemetry, tf, expect);
        print_diagnostics(t.warnings, "warning");
        if (!t.ok()) {
            print_diagnostics(t.errors);
            return 2;
        }
        telemetry = std::move(*t.value);
    }

    RehearsalOptions opt;
    opt.keepout = &w->keepout;
    Rehearsal no_slip = rehearse(w->rover, *w->terrain, w->sequence.commands, w->scenario.start, opt);
    const std::string model_path = !a.model.empty() ? a.model : w->scenario.model_path;
    EffectsHandle effects = load_effects(model_path, w->terrain->materials);
    if (!effects.ok) return 2;
    std::optional<Rehearsal> with_slip;
    if (effects.effects) {
        RehearsalOptions so2 = opt;
        so2.effects = effects.effects.get();
        with_slip = rehearse(w->rover, *w->terrain, w->sequence.commands, w->scenario.start, so2);
    } else if (a.compare_slip) {
        std::fprintf(stderr, "warning: --compare-slip needs an effects model (--model or the scenario's \"model\"); "
                             "drawing the no-slip rehearsal only\n");
    }

    SceneInputs in;
    in.terrain = &*w->terrain;
    in.rover = &w->rover;
    in.keepout = &w->keepout;
    in.keepin = &w->keepin;
    in.goal = w->scenario.goal ? &*w->scenario.goal : nullptr;
    const std::vector<VisualMesh> visuals =
        load_visuals(w->rover, w->scenario.rover);
    in.visual_meshes = &visuals;
    if (with_slip && a.compare_slip) {
        in.drives.push_back({&no_slip, "no slip", palette::kCentrePath, palette::kWheelTrack, false, false});
        in.drives.push_back({&*with_slip, "with slip", palette::kSlipPath, palette::kSlipTrack, true, true});
    } else if (with_slip) {
        in.drives.push_back({&*with_slip, "with slip"});
    } else {
        in.drives.push_back({&no_slip, "no slip"});
    }
    const Rehearsal& shown = with_slip ? *with_slip : no_slip;
    MeasuredPath measured;
    if (telemetry) {
        // Aligned with the drawn model (sim/compare): whiskers measured -> model
        // at equal (command, progress), and the visual-odometry outliers flagged
        // so they neither drag the camera out nor bend the measured line.
        const Comparison c = compare(shown, int(w->sequence.commands.size()), measured_poses(*telemetry));
        const double nan = std::numeric_limits<double>::quiet_NaN();
        for (const TelemetryRow& r : telemetry->rows) {
            measured.points_m.push_back(r.p_m);
            measured.command.push_back(r.command);
            measured.progress.push_back(r.progress);
        }
        measured.model_m.assign(measured.points_m.size(), Vec3::Constant(nan));  // none after the model stopped
        measured.outlier.assign(measured.points_m.size(), 0);
        for (const AlignedRow& row : c.rows)
            if (row.row < measured.points_m.size()) {
                measured.model_m[row.row] = row.model.p_m;
                measured.outlier[row.row] = row.outlier ? 1 : 0;
            }
        for (size_t i : c.outliers)
            if (i < measured.outlier.size()) measured.outlier[i] = 1;
        in.measured = &measured;
    }
    DispersionLayer dispersion;
    if (!a.dispersion.empty()) {  // the report of traverse check --dispersion N (or merge-dispersion)
        Loaded<Json> j = read_json_file(a.dispersion, 1u << 30);
        Loaded<DispersionFile> d = j.ok() ? dispersion_from_json(*j.value, a.dispersion) : Loaded<DispersionFile>{};
        if (!j.ok() || !d.ok() || d.value->shard_count > 0) {
            print_diagnostics(j.ok() ? d.errors : j.errors);
            if (j.ok() && d.ok())
                std::fprintf(stderr, "%s: a shard holds only some samples: merge the shards first (merge-dispersion)\n",
                             a.dispersion.c_str());
            return 2;
        }
        // The samples must be of this drive: the check's inputs (but its
        // rules, which a render does not read) must be this render's.
        // (A no-slip check read no model: its samples are of the no-slip
        // drive, which every render draws.)
        const Json& report = *j.value;  // (an object: dispersion_from_json read it)
        const bool report_slip =
            !(report.contains("slip") && report["slip"].is_boolean() && !report["slip"].get<bool>());
        std::vector<InputFile> mine = scenario_inputs(w->scenario, w->rover, report_slip ? model_path : "", "");
        if (std::vector<Diagnostic> e = hash_inputs(mine); !e.empty()) {
            print_diagnostics(e);
            return 2;
        }
        if (const std::string why = inputs_mismatch(report.contains("inputs") ? report["inputs"] : Json(), mine, "rules");
            !why.empty()) {
            std::fprintf(stderr,
                         "%s: this dispersion is not of the drive rendered: %s. Render the scenario and model the "
                         "check ran on, or run `traverse check %s --dispersion N` again for this one\n",
                         a.dispersion.c_str(), why.c_str(), a.scenario.c_str());
            return 2;
        }
        const DispersionSummary s = summarize(d.value->results, d.value->zones, d.value->codes, d.value->max_probability);
        for (const SampleResult& r : d.value->results) dispersion.end_points_m.push_back(Vec2(r.end.x_m, r.end.y_m));
        dispersion.ellipse_centre_m = Vec2(s.ellipse.x_m, s.ellipse.y_m);
        dispersion.semi_major_m = s.ellipse.semi_major_m;
        dispersion.semi_minor_m = s.ellipse.semi_minor_m;
        dispersion.angle_deg = s.ellipse.angle_deg;
        dispersion.samples = s.samples;
        for (const auto& [name, p] : s.zones) dispersion.zones.push_back({name, p.probability, p.lo, p.hi});
        in.dispersion = &dispersion;
    }
    {
        char title[256];
        const double dist = shown.samples.empty() ? 0.0 : shown.samples.back().distance_m;
        // Name the drive after its folder (scenarios live one a folder), else its file.
        const std::filesystem::path sp = std::filesystem::absolute(a.scenario).lexically_normal();
        std::string name = sp.stem() == "scenario" ? sp.parent_path().filename().string() : sp.stem().string();
        for (char& ch : name)
            if (static_cast<unsigned char>(ch) < 32 || static_cast<unsigned char>(ch) > 126) ch = '?';
        const int n = int(w->sequence.commands.size());
        std::snprintf(title, sizeof title, "%s: %d command%s, %.2f m%s", name.c_str(), n, n == 1 ? "" : "s", dist,
                      shown.completed ? "" : " (STOPPED)");
        so.title = title;
    }
    Scene scene = build_scene(in, so);

    std::string err;
    auto ctx = OffscreenContext::create(width, height, &err);
    if (!ctx) {
        std::fprintf(stderr, "error: %s\n", err.c_str());
        return 2;
    }
    GlRenderer renderer;
    if (!renderer.init(&err)) {
        std::fprintf(stderr, "error: %s\n", err.c_str());
        return 2;
    }
    RenderOptions ro;
    ro.width_px = width;
    ro.height_px = height;
    ro.samples = a.samples;
    Image img = render_image(renderer, scene, ro, &err);
    renderer.release();
    if (img.rgba.empty()) {
        std::fprintf(stderr, "error: %s\n", err.c_str());
        return 2;
    }
    const std::filesystem::path out(a.out);
    if (out.has_parent_path()) {
        std::error_code ec;
        std::filesystem::create_directories(out.parent_path(), ec);
    }
    err = write_png(a.out, img);
    if (!err.empty()) {
        std::fprintf(stderr, "error: %s\n", err.c_str());
        return 2;
    }
    const bool problem = report_events(shown, *w, wo.frame);
    if (!a.quiet) {
        const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        std::printf("wrote %s (%dx%d, %s view) in %.2f s\n", a.out.c_str(), width, height,
                    so.view == ViewKind::Explicit ? "camera" : a.view.c_str(), s);
    }
    return problem ? 1 : 0;  // the picture is written either way
}

}  // namespace

Verb add_render_verb(CLI::App& app) {
    auto args = std::make_shared<RenderArgs>();
    CLI::App* sub = app.add_subcommand(
        "render", "rehearse the scenario and draw a planning snapshot off-screen (no display needed): terrain, rover, "
                  "centre path (blue), middle-wheel tracks (green), keep-out zones (red), ghost rovers and command "
                  "numbers, legend, scale bar and north arrow; writes a PNG");
    sub->add_option("scenario", args->scenario, "scenario.json")->required()->check(CLI::ExistingFile);
    sub->add_option("--model", args->model, "effects model (slip) JSON; default: the scenario's model");
    sub->add_option("--telemetry", args->telemetry, "telemetry CSV: draw the measured path and error whiskers")
        ->check(CLI::ExistingFile);
    sub->add_flag("--compare-slip", args->compare_slip, "draw the no-slip and the with-slip predictions together");
    sub->add_option("--view", args->view, "top (orthographic, north up), oblique or chase")
        ->check(CLI::IsMember({"top", "oblique", "chase"}));
    sub->add_option("--camera", args->camera, "explicit camera ex,ey,ez,tx,ty,tz,fov_deg (site frame); overrides --view");
    sub->add_option("--size", args->size, "image size WIDTHxHEIGHT");
    sub->add_option("--colour,--color", args->colour, "terrain colouring: shaded, slope or material")
        ->check(CLI::IsMember({"shaded", "slope", "material"}));
    sub->add_option("--samples", args->samples, "anti-aliasing samples per pixel (1 = none)")->check(CLI::Range(1, 16));
    sub->add_flag("--no-labels", args->no_labels, "leave out the command numbers");
    sub->add_option("--dispersion", args->dispersion,
                    "a check report with a dispersion (check --dispersion N --json FILE): draw the sampled end "
                    "poses, the 95 % ellipse and each zone's probability")
        ->check(CLI::ExistingFile);
    sub->add_option("--telemetry-frame", args->telemetry_frame,
                    "pose convention of the telemetry when it differs from the scenario's (default: --frame)")
        ->check(CLI::IsMember({"site", "mer"}));
    sub->add_option("--frame", args->frame, "pose convention of the inputs: site or mer")
        ->check(CLI::IsMember({"site", "mer"}));
    sub->add_option("--out", args->out, "the PNG to write")->required();
    sub->add_flag("--quiet,-q", args->quiet, "no progress or summary line");
    return {sub, [args] { return run_render(*args); }};
}

}  // namespace traverse
