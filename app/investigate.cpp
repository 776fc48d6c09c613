#include "app/investigate.hpp"

#include "app/verbs.hpp"
#include "assets/campaign_io.hpp"
#include "assets/telemetry_io.hpp"
#include "assets/trajectory_io.hpp"
#include "render/offscreen.hpp"
#include "render/plot.hpp"
#include "render/scene.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>

namespace traverse {

namespace fs = std::filesystem;

void add_drive_options(CLI::App* sub, DriveArgs& a, bool campaign) {
    sub->add_option("scenario", a.scenario, "scenario.json")->check(CLI::ExistingFile);
    sub->add_option("--telemetry", a.telemetry, "telemetry CSV (visual odometry) of the drive")->check(CLI::ExistingFile);
    // A verb of one drive (compare) takes --campaign only to say it does not:
    // the option is hidden from its help.
    CLI::Option* c = sub->add_option("--campaign", a.campaign, "campaign JSON: many scenario + telemetry pairs, one model for all");
    if (campaign) c->check(CLI::ExistingFile);
    else c->group("");
    sub->add_option("--frame", a.frame, "pose convention of the inputs: site or mer")
        ->check(CLI::IsMember({"site", "mer"}));
    sub->add_option("--telemetry-frame", a.telemetry_frame,
                    "pose convention of the telemetry when it differs from the scenario's (default: --frame)")
        ->check(CLI::IsMember({"site", "mer"}));
    sub->add_option("--step-m", a.step_m, "rehearsal step along the surface, metres")
        ->check(kFiniteNumber)
        ->check(CLI::Range(1e-3, 0.2));
    sub->add_option("--threads", a.threads, "threads for the rehearsals (0 = every core)")->check(CLI::Range(0, 256));
    sub->add_flag("--quiet,-q", a.quiet, "no progress or summary lines");
}

std::vector<MeasuredPose> measured_poses(const Telemetry& t) {
    std::vector<MeasuredPose> out;
    out.reserve(t.rows.size());
    for (const TelemetryRow& r : t.rows) {
        MeasuredPose m;
        m.time_s = r.time_s;
        m.command = r.command;
        m.progress = r.progress;
        m.p_m = r.p_m;
        m.roll_rad = deg_to_rad(r.roll_deg);
        m.pitch_rad = deg_to_rad(r.pitch_deg);
        m.yaw_rad = deg_to_rad(r.yaw_deg);
        m.line = r.line;
        out.push_back(m);
    }
    return out;
}

std::optional<Drives> load_drives(const DriveArgs& a) {
    struct Pair {
        std::string name, scenario, telemetry;
        FrameConvention frame, telemetry_frame;
    };
    std::vector<Pair> pairs;
    const FrameConvention frame = a.frame == "mer" ? FrameConvention::Mer : FrameConvention::Site;
    const FrameConvention tframe = a.telemetry_frame.empty() ? frame
                                   : a.telemetry_frame == "mer" ? FrameConvention::Mer
                                                                : FrameConvention::Site;
    Drives out;
    if (!a.campaign.empty()) {
        if (!a.scenario.empty() || !a.telemetry.empty()) {
            std::fprintf(stderr, "error: give either SCENARIO --telemetry T.csv or --campaign C.json, not both\n");
            return std::nullopt;
        }
        Loaded<Campaign> c = load_campaign(a.campaign);
        print_diagnostics(c.warnings, "warning");
        if (!c.ok()) {
            print_diagnostics(c.errors);
            return std::nullopt;
        }
        for (const CampaignDrive& d : c.value->drives)
            pairs.push_back({d.name, d.scenario_path, d.telemetry_path, d.frame_from_file ? d.frame : frame,
                             d.frame_from_file ? d.frame : tframe});
        out.campaign = a.campaign;
    } else {
        if (a.scenario.empty() || a.telemetry.empty()) {
            std::fprintf(stderr, "error: give SCENARIO and --telemetry T.csv (the drive and what the rover measured)%s\n",
                         a.scenario.empty() ? ", or --campaign C.json" : "");
            return std::nullopt;
        }
        const fs::path sp = fs::absolute(a.scenario).lexically_normal();
        pairs.push_back({sp.stem() == "scenario" ? sp.parent_path().filename().string() : sp.stem().string(),
                         a.scenario, a.telemetry, frame, tframe});
    }
    // A drive listed twice counts its rows twice: the fit's std come out too
    // small by sqrt(2). Said, not refused (the user may mean to weight it).
    // The campaign reader warns of the same paths; this catches the same
    // files under other spellings (./a/x.json, a link).
    for (size_t i = 0; i < pairs.size(); ++i)
        for (size_t k = 0; k < i; ++k) {
            std::error_code ec;
            auto lexical = [&](const std::string& x) { return fs::absolute(x, ec).lexically_normal(); };
            if (lexical(pairs[i].scenario) == lexical(pairs[k].scenario) &&
                lexical(pairs[i].telemetry) == lexical(pairs[k].telemetry))
                continue;  // the campaign reader has said so
            auto same = [&](const std::string& x, const std::string& y) {
                return fs::weakly_canonical(fs::absolute(x, ec), ec) == fs::weakly_canonical(fs::absolute(y, ec), ec);
            };
            if (same(pairs[i].scenario, pairs[k].scenario) && same(pairs[i].telemetry, pairs[k].telemetry)) {
                std::fprintf(stderr, "warning: %s: drive %zu (%s) is drive %zu again (the same scenario and telemetry): "
                                     "its rows count twice, so the fit's standard deviations come out too small\n",
                             a.campaign.c_str(), i + 1, pairs[i].name.c_str(), k + 1);
                break;
            }
        }
    bool ok = true;
    for (const Pair& p : pairs) {
        WorldOptions wo;
        wo.frame = p.frame;
        wo.quiet = a.quiet || pairs.size() > 1;
        std::optional<World> w = load_world(p.scenario, wo);
        if (!w) {
            ok = false;
            continue;
        }
        TelemetryExpectations ex;
        ex.commands = int(w->sequence.commands.size());
        ex.start = w->scenario.start;
        for (const Command& c : w->sequence.commands)
            ex.arc_length_m.push_back(c.kind == Command::Kind::Arc ? std::abs(c.length_m) : 0.0);
        ex.terrain_xy_m = std::pair<Vec2, Vec2>(w->terrain->min_m().head<2>(), w->terrain->max_m().head<2>());
        Loaded<Telemetry> t = load_telemetry(p.telemetry, p.telemetry_frame, ex);
        print_diagnostics(t.warnings, "warning");
        if (!t.ok()) {
            print_diagnostics(t.errors);
            ok = false;
            continue;
        }
        if (out.scenario_model.empty()) out.scenario_model = w->scenario.model_path;
        auto world = std::make_unique<World>(std::move(*w));
        FitDrive d;
        d.name = p.name;
        d.rover = &world->rover;
        d.terrain = &*world->terrain;
        d.commands = world->sequence.commands;
        d.start = world->scenario.start;
        d.measured = measured_poses(*t.value);
        out.extra_columns.push_back(t.value->extra_columns);
        out.extra_text.push_back(t.value->extra_text);
        out.drives.push_back(std::move(d));
        out.worlds.push_back(std::move(world));
        out.telemetry_paths.push_back(p.telemetry);
    }
    if (!ok) return std::nullopt;
    return out;
}

std::string effect_label(const ModelSpec& spec, size_t i) {
    int count = 0;
    const auto label = [&](size_t k) { return !spec.effects[k].name.empty() ? spec.effects[k].name : spec.effects[k].effect; };
    for (size_t k = 0; k <= i; ++k) count += label(k) == label(i);
    return count > 1 ? label(i) + "#" + std::to_string(count) : label(i);
}

std::vector<ParamList> fitted_std(const FitResult& f) {
    std::vector<ParamList> stds(f.spec.effects.size());
    for (const ParamReport& p : f.params) {
        if (!std::isfinite(p.std)) continue;
        for (size_t i = 0; i < f.spec.effects.size(); ++i) {
            const std::string prefix = effect_label(f.spec, i) + ".";
            if (p.name.rfind(prefix, 0) == 0) stds[i].push_back({p.name.substr(prefix.size()), p.std});
        }
    }
    return stds;
}

std::optional<ModelChoice> choose_model(const std::string& model_path, bool no_slip, const Drives& d,
                                        const std::vector<std::string>& add) {
    ModelChoice mc;
    mc.path = no_slip ? std::string() : !model_path.empty() ? model_path : d.scenario_model;
    if (!mc.path.empty()) {
        Loaded<LoadedModel> lm = load_model(mc.path);
        print_diagnostics(lm.warnings, "warning");
        if (!lm.ok()) {
            print_diagnostics(lm.errors);
            return std::nullopt;
        }
        mc.file = lm.value->file;
        mc.spec = mc.file.spec;
    }
    std::vector<std::string> materials;
    for (const FitDrive& dr : d.drives)
        for (const Zone& z : dr.terrain->materials.zones)
            if (std::find(materials.begin(), materials.end(), z.name) == materials.end()) materials.push_back(z.name);
    // A material_slip loss for a material no drive's map has does nothing
    // (a fit then finds it "not identifiable"): warned as rehearse warns it,
    // against the materials of all the drives (a campaign's maps together).
    if (!mc.path.empty()) {
        MaterialMap all;
        for (const FitDrive& dr : d.drives)
            all.zones.insert(all.zones.end(), dr.terrain->materials.zones.begin(), dr.terrain->materials.zones.end());
        print_diagnostics(check_model_materials(mc.file.spec, all, mc.path), "warning");
    }
    for (const std::string& a : add) {
        std::vector<std::string> taken;
        for (size_t i = 0; i < mc.spec.effects.size(); ++i) taken.push_back(effect_label(mc.spec, i));
        // Asked to add what the model has: its parameters are fitted anyway, so go on.
        const bool has = std::any_of(mc.spec.effects.begin(), mc.spec.effects.end(),
                                     [&](const EffectSpec& e) { return e.effect == a && e.effect != "custom"; });
        if (has) {
            std::fprintf(stderr, "note: --add %s: the model already has %s; its free parameters are fitted as they are\n",
                         a.c_str(), a.c_str());
            continue;
        }
        Loaded<EffectSpec> e = effect_from_argument(a, taken);
        if (!e.ok()) {
            print_diagnostics(e.errors);
            return std::nullopt;
        }
        if (e.value->effect == "material_slip") {
            if (materials.empty()) {
                std::fprintf(stderr, "error: --add material_slip: the scenario%s no materials map (\"materials\" in "
                                     "scenario.json), so there is no material to fit a loss for\n",
                             d.drives.size() > 1 ? "s have" : " has");
                return std::nullopt;
            }
            for (const std::string& m : materials) e.value->params.push_back({m, 0.0});
        }
        mc.spec.effects.push_back(*e.value);
        mc.added_labels.push_back(effect_label(mc.spec, mc.spec.effects.size() - 1));
    }
    std::vector<EffectsError> errs;
    if (!EffectsModel::build(mc.spec, &errs)) {
        for (const EffectsError& e : errs) {
            const bool added = e.effect >= int(mc.file.spec.effects.size());
            std::fprintf(stderr, "%s: effect %d (%s): %s\n", added ? "--add" : mc.path.c_str(), e.effect + 1,
                         e.field.c_str(), e.message.c_str());
        }
        return std::nullopt;
    }
    return mc;
}

std::string model_label(const ModelSpec& spec) {
    if (spec.effects.empty()) return "no slip";
    std::string s;
    for (size_t i = 0; i < spec.effects.size(); ++i) {
        const EffectSpec& e = spec.effects[i];
        s += (i ? " + " : "") + (e.effect == "custom" ? e.target + "=" + e.formula : e.effect);
    }
    return s;
}

Json error_stats_json(const ErrorStats& s) {
    Json j;
    j["samples"] = s.samples;
    j["rms_position_m"] = s.position_m.rms;
    j["final_position_m"] = std::abs(s.position_m.final);
    j["max_position_m"] = s.position_m.max;
    j["rms_heading_deg"] = rad_to_deg(s.heading_rad.rms);
    j["final_heading_deg"] = rad_to_deg(s.heading_rad.final);
    j["max_heading_deg"] = rad_to_deg(s.heading_rad.max);
    for (const auto& [name, c] : {std::pair<const char*, const ChannelStats*>{"roll", &s.roll_rad},
                                  {"pitch", &s.pitch_rad}}) {
        j[std::string("rms_") + name + "_deg"] = rad_to_deg(c->rms);
        j[std::string("final_") + name + "_deg"] = rad_to_deg(c->final);
        j[std::string("max_") + name + "_deg"] = rad_to_deg(c->max);
    }
    for (const auto& [name, c] : {std::pair<const char*, const ChannelStats*>{"along", &s.along_m},
                                  {"cross", &s.cross_m}, {"height", &s.height_m}}) {
        j[std::string("rms_") + name + "_m"] = c->rms;
        j[std::string("final_") + name + "_m"] = c->final;
        j[std::string("max_") + name + "_m"] = c->max;
    }
    return j;
}

Json metrics_json(const Comparison& c, const World& w, const Rehearsal& r, const FitDrive& d) {
    Json j = error_stats_json(c.overall);
    const double dist = r.samples.empty() ? 0.0 : r.samples.back().wheel_distance_m;
    j["distance_m"] = dist;
    j["final_position_percent_of_distance"] = dist > 0 ? 100.0 * std::abs(c.overall.position_m.final) / dist : 0.0;
    j["noise"] = {{"position_m", c.noise.position_m}, {"heading_deg", rad_to_deg(c.noise.heading_rad)}};
    j["rows"] = d.measured.size();
    Json cmds = Json::array();
    for (size_t k = 0; k < c.per_command.size(); ++k) {
        Json e = error_stats_json(c.per_command[k]);
        // A command without a compared row (the log ends before it or skips
        // it, or the model stopped before it) has no errors: null, not a
        // perfect 0.
        if (c.per_command[k].samples == 0)
            for (auto& item : e.items())
                if (item.key() != "samples") item.value() = nullptr;
        e["index"] = k;
        if (k < w.sequence.text.size()) e["text"] = w.sequence.text[k];
        cmds.push_back(e);
    }
    j["commands"] = cmds;
    Json outliers = Json::array();
    for (const AlignedRow& a : c.rows)
        if (a.outlier)
            outliers.push_back({{"row", a.row}, {"line", a.measured.line}, {"command", a.command},
                                {"progress", a.progress}, {"error_m", a.position_m}});
    j["outliers"] = outliers;
    Json jumps = Json::array();
    for (const TelemetryJump& t : c.jumps)
        jumps.push_back({{"row", c.rows[t.row].row}, {"line", c.rows[t.row].measured.line},
                         {"command", c.rows[t.row].command}, {"jump_m", {t.jump_m.x(), t.jump_m.y()}},
                         {"error_before_m", t.before_m}, {"error_after_m", t.after_m}});
    j["jumps"] = jumps;
    Json clustered = Json::array();
    for (size_t k : c.clustered) clustered.push_back(c.rows[k].measured.line);
    j["clustered_lines"] = clustered;
    Json unmatched = Json::array();
    for (size_t i : c.unmatched) unmatched.push_back(d.measured[i].line);
    j["unmatched_lines"] = unmatched;
    j["model_completed"] = r.completed;
    return j;
}

namespace {

// A CSV cell as written: quoted when it holds a separator, a quote or a line end.
std::string csv_cell(const std::string& s) {
    if (s.find_first_of(",\"\r\n") == std::string::npos) return s;
    std::string q = "\"";
    for (char ch : s) q += ch == '"' ? std::string("\"\"") : std::string(1, ch);
    return q + "\"";
}

}  // namespace

std::string write_aligned_csv(const std::string& path, const Comparison& c, const FitDrive& d, FrameConvention f,
                              const std::vector<std::string>& extra_columns,
                              const std::vector<std::vector<std::string>>& extra_text) {
    std::ostringstream o;
    o.precision(10);
    // The columns it always had, in their places; then the ones added since
    // (fields may be added, never moved); then the telemetry's own extra
    // columns, a name that is already taken prefixed with "telemetry_".
    static const std::vector<std::string> ours = {
        "line", "time_s", "command", "progress", "wheel_distance_m", "x", "y", "z", "yaw_deg", "model_x",
        "model_y", "model_z", "model_yaw_deg", "along_m", "cross_m", "height_m", "heading_deg", "position_m",
        "outlier", "roll_deg", "pitch_deg", "model_roll_deg", "model_pitch_deg"};
    std::vector<std::string> names = ours;
    for (const std::string& e : extra_columns) {
        std::string n = e;
        while (std::find(names.begin(), names.end(), n) != names.end()) n = "telemetry_" + n;
        names.push_back(n);
    }
    for (size_t i = 0; i < names.size(); ++i) o << (i ? "," : "") << csv_cell(names[i]);
    o << '\n';
    (void)d;
    for (const AlignedRow& a : c.rows) {
        const Vec3 pm = to_convention(a.measured.p_m, f), px = to_convention(a.model.p_m, f);
        // Roll and pitch are the body's, written as trajectory.csv writes them in either convention.
        o << a.measured.line << ',' << a.measured.time_s << ',' << a.command << ',' << a.progress << ','
          << a.model.wheel_distance_m << ',' << pm.x() << ',' << pm.y() << ',' << pm.z() << ','
          << yaw_to_convention_deg(a.measured.yaw_rad, f) << ',' << px.x() << ',' << px.y() << ',' << px.z() << ','
          << yaw_to_convention_deg(a.model.yaw_rad, f) << ',' << a.along_m << ',' << a.cross_m << ',' << a.height_m
          << ',' << rad_to_deg(a.heading_rad) << ',' << a.position_m << ',' << (a.outlier ? 1 : 0) << ','
          << rad_to_deg(a.measured.roll_rad) << ',' << rad_to_deg(a.measured.pitch_rad) << ','
          << rad_to_deg(a.model.roll_rad) << ',' << rad_to_deg(a.model.pitch_rad);
        for (size_t k = 0; k < extra_columns.size(); ++k)
            o << ',' << (a.row < extra_text.size() && k < extra_text[a.row].size() ? csv_cell(extra_text[a.row][k]) : "");
        o << '\n';
    }
    return write_text_file(path, o.str());
}

std::string write_map_png(const std::string& path, const World& w, const Rehearsal& model, const Comparison& c,
                          const std::string& title) {
    SceneInputs in;
    in.terrain = &*w.terrain;
    in.rover = &w.rover;
    in.keepout = &w.keepout;
    in.drives.push_back({&model, "model"});
    MeasuredPath mp;
    for (const AlignedRow& a : c.rows) {
        mp.points_m.push_back(a.measured.p_m);
        mp.command.push_back(a.command);
        mp.progress.push_back(a.progress);
        mp.model_m.push_back(a.model.p_m);
        mp.outlier.push_back(a.outlier ? 1 : 0);
    }
    in.measured = &mp;
    SceneOptions so;
    so.view = ViewKind::Top;
    so.width_px = 1600;
    so.height_px = 1200;
    so.title = title;
    const Scene scene = build_scene(in, so);
    std::string err;
    auto ctx = OffscreenContext::create(so.width_px, so.height_px, &err);
    if (!ctx) return err;
    GlRenderer renderer;
    if (!renderer.init(&err)) return err;
    RenderOptions ro;
    ro.width_px = so.width_px;
    ro.height_px = so.height_px;
    Image img = render_image(renderer, scene, ro, &err);
    renderer.release();
    if (img.rgba.empty()) return err;
    return write_png(path, img);
}

namespace {

Rgba rgb(float r, float g, float b) { return {r, g, b, 1.0f}; }

}  // namespace

std::string write_error_plot(const std::string& path, const Comparison& c, const Rehearsal& model, const World& w,
                             const std::string& title) {
    PlotPage page;
    page.title = title;
    page.columns = 2;
    page.rows = 3;
    page.width_px = 1600;
    page.height_px = 1350;
    // The x axis: drive progress in metres of wheel travel, a turn in place
    // counting its wheels' travel, so turns do not collapse to a point.
    double r_mean = 0.0;
    for (const WheelMount& wm : w.rover.wheels) r_mean += wm.centre_rover_m.head<2>().norm() / kWheels;
    std::vector<double> start_x(w.sequence.commands.size() + 1, 0.0);
    for (size_t k = 0; k < w.sequence.commands.size(); ++k) {
        const Command& cmd = w.sequence.commands[k];
        double amount = std::abs(cmd.length_m);
        if (cmd.kind == Command::Kind::Turn) {
            double turn = cmd.turn_rad;
            if (cmd.turn_absolute)
                turn = k < model.command_start.size() ? wrap_angle_rad(cmd.turn_rad - model.command_start[k].pose.yaw_rad)
                                                      : 0.0;
            amount = std::abs(turn) * r_mean;
        }
        start_x[k + 1] = start_x[k] + amount;
    }
    auto x_of = [&](const AlignedRow& a) {
        const size_t k = size_t(std::clamp(a.command, 0, int(start_x.size()) - 2));
        return start_x[k] + (start_x[k + 1] - start_x[k]) * a.progress;
    };
    std::vector<PlotMarker> marks;
    for (size_t k = 0; k + 1 < start_x.size(); ++k) marks.push_back({start_x[k], std::to_string(k + 1)});
    struct Channel {
        const char* title;
        const char* unit;
        double scale;
        double AlignedRow::*field;
    };
    const Channel channels[] = {{"position error (horizontal)", "cm", 100.0, &AlignedRow::position_m},
                                {"heading error (measured - model)", "deg", 180.0 / kPi, &AlignedRow::heading_rad},
                                {"along-track error (+ ahead of the model)", "cm", 100.0, &AlignedRow::along_m},
                                {"cross-track error (+ left of the model)", "cm", 100.0, &AlignedRow::cross_m},
                                {"height error (+ above the model)", "cm", 100.0, &AlignedRow::height_m}};
    for (const Channel& ch : channels) {
        PlotPanel p;
        p.title = ch.title;
        p.x_label = "drive progress (m of wheel travel; a turn counts its wheels' travel)";
        p.y_label = ch.unit;
        p.vlines = marks;
        PlotSeries s;
        s.label = "measured - model";
        s.colour = rgb(0.80f, 0.15f, 0.15f);
        s.style = PlotSeries::Style::LinePoints;
        PlotSeries o;
        o.label = "VO outlier (excluded)";
        o.colour = rgb(0.5f, 0.5f, 0.5f);
        o.style = PlotSeries::Style::Points;
        for (const AlignedRow& a : c.rows) {
            (a.outlier ? o : s).x.push_back(x_of(a));
            (a.outlier ? o : s).y.push_back(a.*(ch.field) * ch.scale);
        }
        p.series.push_back(s);
        if (!o.x.empty()) {
            // An outlier a kilometre away would flatten the curve: mark it at the panel's edge instead.
            double lo = 0, hi = 0;
            for (double v : s.y) {
                lo = std::min(lo, v);
                hi = std::max(hi, v);
            }
            for (double& v : o.y) v = std::clamp(v, lo, hi);
            p.series.push_back(o);
        }
        page.panels.push_back(p);
    }
    // The noise level for scale: +-1 sigma band on the position panel.
    {
        PlotSeries n;
        n.label = "measurement noise (1 sigma)";
        n.colour = rgb(0.2f, 0.6f, 0.2f);
        n.dashed = true;
        if (!c.rows.empty()) {
            n.x = {x_of(c.rows.front()), x_of(c.rows.back())};
            n.y = {100.0 * c.noise.position_m, 100.0 * c.noise.position_m};
        }
        page.panels[0].series.push_back(n);
    }
    return write_plot_png(path, page);
}

std::string write_growth_plot(const std::string& path, const std::vector<GrowthSegment>& segments,
                              const FeatureSet& features, const std::vector<FeatureCorrelation>& correlations,
                              const std::string& title) {
    PlotPage page;
    page.title = title;
    for (GrowthChannel ch : kGrowthChannels) {
        int shown = 0;
        for (const FeatureCorrelation& f : correlations) {
            if (f.channel != channel_name(ch) || shown >= 2) continue;
            if (f.feature == "x" || f.feature == "y" || f.feature == "heading") continue;
            const size_t fi = size_t(std::find(features.names.begin(), features.names.end(), f.feature) -
                                     features.names.begin());
            if (fi >= features.names.size()) continue;
            ++shown;
            PlotPanel p;
            const bool turn = ch == GrowthChannel::Turn;
            const bool heading = ch == GrowthChannel::Heading;
            char t[160];
            std::snprintf(t, sizeof t, "%s growth vs %s (r = %.2f)", channel_name(ch), f.feature.c_str(), f.correlation);
            p.title = t;
            p.x_label = f.feature;
            p.y_label = turn ? "turn error, % of the turn" : heading ? "deg per m driven" : "cm per m driven";
            const double scale = turn ? 100.0 : heading ? 180.0 / kPi : 100.0;
            PlotSeries s;
            s.label = "segments";
            s.style = PlotSeries::Style::Points;
            s.colour = rgb(0.15f, 0.35f, 0.8f);
            double xmin = 1e300, xmax = -1e300;
            for (const GrowthSegment& g : segments) {
                if (g.is_turn != turn) continue;
                s.x.push_back(g.features[fi]);
                s.y.push_back(g.rates[size_t(ch)] * scale);
                xmin = std::min(xmin, g.features[fi]);
                xmax = std::max(xmax, g.features[fi]);
            }
            p.series.push_back(s);
            if (xmax > xmin) {
                double my = 0, mx = 0;
                for (size_t i = 0; i < s.x.size(); ++i) {
                    my += s.y[i];
                    mx += s.x[i];
                }
                my /= double(s.x.size());
                mx /= double(s.x.size());
                PlotSeries line;
                line.label = "least squares";
                line.colour = rgb(0.85f, 0.2f, 0.1f);
                line.x = {xmin, xmax};
                line.y = {my + f.slope * scale * (xmin - mx), my + f.slope * scale * (xmax - mx)};
                p.series.push_back(line);
            }
            page.panels.push_back(p);
        }
    }
    if (page.panels.empty()) {
        PlotPanel p;
        p.title = "not enough segments to show the error growth";
        page.panels.push_back(p);
    }
    page.columns = page.panels.size() > 1 ? 2 : 1;
    page.rows = int((page.panels.size() + size_t(page.columns) - 1) / size_t(page.columns));
    page.width_px = 1600;
    page.height_px = 450 * page.rows + 100;
    return write_plot_png(path, page);
}

std::string write_history_plot(const std::string& path, const History& h) {
    PlotPage page;
    page.title = "error after each step of the investigation";
    page.columns = 1;
    page.rows = 2;
    page.width_px = 1600;
    page.height_px = 1100;
    PlotPanel pos, head;
    pos.title = "RMS position error";
    pos.y_label = "cm";
    head.title = "RMS heading error";
    head.y_label = "deg";
    for (size_t i = 0; i < h.entries.size(); ++i) {
        const HistoryEntry& e = h.entries[i];
        // Bars stand side by side: a short label (the table of `traverse
        // history` and the report carry the full one).
        std::string what = e.label.size() > 26 ? e.label.substr(0, 24) + "..." : e.label;
        const std::string label = std::to_string(i + 1) + " " + e.verb + ": " + what;
        pos.bars.labels.push_back(label);
        head.bars.labels.push_back(label);
        pos.bars.values.push_back(e.metrics.rms_position_m ? *e.metrics.rms_position_m * 100.0 : NAN);
        head.bars.values.push_back(e.metrics.rms_heading_deg ? *e.metrics.rms_heading_deg : NAN);
    }
    head.bars.colour = rgb(0.85f, 0.55f, 0.2f);
    page.panels = {pos, head};
    return write_plot_png(path, page);
}

Json fitted_model_json(const FitResult& f, const FitOptions& o, const std::vector<std::string>& telemetry,
                       const std::vector<std::string>& scenarios, const std::string& campaign, const ModelFile* start) {
    std::vector<ParamList> stds = fitted_std(f);
    // What was not fitted keeps the uncertainty it was read with.
    struct Kept {
        std::string name;  // label.key
        double std;
    };
    std::vector<Kept> kept;
    if (start)
        for (size_t i = 0; i < f.spec.effects.size(); ++i) {
            const std::string label = effect_label(f.spec, i);
            for (size_t k = 0; k < start->spec.effects.size() && k < start->std.size(); ++k) {
                if (effect_label(start->spec, k) != label || start->spec.effects[k].effect != f.spec.effects[i].effect) continue;
                for (const auto& [key, sd] : start->std[k]) {
                    const std::string name = label + "." + key;
                    bool fitted = false;
                    for (const ParamReport& p : f.params) fitted = fitted || p.name == name;
                    double was = NAN, now = NAN;
                    for (const auto& [kk, v] : start->spec.effects[k].params)
                        if (kk == key) was = v;
                    for (const auto& [kk, v] : f.spec.effects[i].params)
                        if (kk == key) now = v;
                    if (fitted || !(was == now) || !std::isfinite(sd)) continue;
                    stds[i].push_back({key, sd});
                    kept.push_back({name, sd});
                }
            }
        }
    Json fit;
    fit["drives"] = telemetry;
    fit["scenarios"] = scenarios;
    if (!campaign.empty()) fit["campaign"] = campaign;
    fit["rms_position_m_before"] = f.before.overall.position_m.rms;
    fit["rms_position_m_after"] = f.after.overall.position_m.rms;
    fit["rms_heading_deg_before"] = rad_to_deg(f.before.overall.heading_rad.rms);
    fit["rms_heading_deg_after"] = rad_to_deg(f.after.overall.heading_rad.rms);
    fit["samples"] = f.after.overall.samples;  // the rows "after" is over (compare's, with this model)
    fit["rows_fitted"] = f.rows_fitted;
    fit["noise"] = {{"position_m", o.noise.position_m}, {"heading_deg", rad_to_deg(o.noise.heading_rad)}};
    fit["converged"] = f.converged;
    fit["termination"] = f.termination;
    fit["iterations"] = f.iterations;
    fit["rehearsals"] = f.rehearsals;
    fit["wall_s"] = f.seconds;
    fit["time_utc"] = now_utc_iso8601();
    Json ps = Json::array();
    for (const ParamReport& p : f.params)
        ps.push_back({{"name", p.name}, {"initial", p.initial}, {"value", p.value},
                      {"std", std::isfinite(p.std) ? Json(p.std) : Json(nullptr)}, {"identifiable", p.identifiable},
                      {"at_bound", p.at_bound}, {"note", p.note}});
    fit["params"] = ps;
    fit["warnings"] = f.warnings;
    Json corr = Json::array();
    for (const auto& row : f.correlation) {
        Json r = Json::array();
        for (double v : row) r.push_back(std::isfinite(v) ? Json(v) : Json(nullptr));
        corr.push_back(r);
    }
    fit["correlation"] = corr;
    // The fitted parameters' covariance (std_i std_k correlation_ik) over
    // those with a std and a correlation, so that check --dispersion draws
    // them together as the fit found them (docs/check.md).
    Json model = model_to_json(f.spec, &stds, &fit);
    std::vector<size_t> known;
    for (size_t i = 0; i < f.params.size(); ++i)
        if (std::isfinite(f.params[i].std) && f.params[i].std > 0 && f.params[i].identifiable && i < f.correlation.size())
            known.push_back(i);
    bool finite = !known.empty();
    for (size_t i : known)
        for (size_t k : known) finite = finite && k < f.correlation[i].size() && std::isfinite(f.correlation[i][k]);
    if (!finite) known.clear();
    // The kept parameters' covariance among themselves, as read (else their variance alone).
    auto read_cov = [&](const std::string& a, const std::string& b, double fallback) {
        if (!start || !start->covariance.is_object() || !start->covariance.contains("params")) return fallback;
        const Json& names = start->covariance["params"];
        const Json& m = start->covariance["matrix"];
        int ia = -1, ib = -1;
        for (size_t q = 0; names.is_array() && q < names.size(); ++q) {
            if (names[q] == a) ia = int(q);
            if (names[q] == b) ib = int(q);
        }
        if (ia < 0 || ib < 0 || !m.is_array() || size_t(ia) >= m.size() || !m[size_t(ia)].is_array() ||
            size_t(ib) >= m[size_t(ia)].size() || !m[size_t(ia)][size_t(ib)].is_number())
            return fallback;
        return m[size_t(ia)][size_t(ib)].get<double>();
    };
    if (known.size() + kept.size() >= 2) {
        Json names = Json::array(), matrix = Json::array();
        for (size_t i : known) names.push_back(f.params[i].name);
        for (const Kept& k : kept) names.push_back(k.name);
        for (size_t i : known) {
            Json row = Json::array();
            for (size_t k : known) row.push_back(f.params[i].std * f.params[k].std * f.correlation[i][k]);
            for (size_t k = 0; k < kept.size(); ++k) row.push_back(0.0);
            matrix.push_back(row);
        }
        for (size_t a = 0; a < kept.size(); ++a) {
            Json row = Json::array();
            for (size_t k = 0; k < known.size(); ++k) row.push_back(0.0);
            for (size_t b = 0; b < kept.size(); ++b)
                row.push_back(read_cov(kept[a].name, kept[b].name, a == b ? kept[a].std * kept[a].std : 0.0));
            matrix.push_back(row);
        }
        model["covariance"] = {{"params", names}, {"matrix", matrix}};
    }
    return model;
}

std::string history_beside(const std::string& output, bool output_is_folder) {
    fs::path p = fs::absolute(output).lexically_normal();
    if (output_is_folder && p.filename().empty()) p = p.parent_path();
    return (p.parent_path() / "history.jsonl").string();
}

void record_history(const std::string& history_path, const std::string& verb, const std::string& label,
                    const Drives& d, const std::string& model_path, const ModelSpec& spec, const ErrorStats& s,
                    bool quiet, const std::vector<ParamList>* stds, const std::string& output) {
    HistoryEntry e;
    e.verb = verb;
    e.label = label;
    if (d.campaign.empty() && !d.worlds.empty()) e.inputs.scenario = d.worlds.front()->scenario.file;
    e.inputs.campaign = d.campaign;
    e.inputs.telemetry = d.telemetry_paths;
    e.inputs.model = model_path;
    e.model = spec.effects.empty() ? Json::object() : model_to_json(spec, stds);
    if (!output.empty()) e.extra["output"] = output;
    for (size_t i = 0; i < spec.effects.size(); ++i) e.effects.push_back(effect_label(spec, i));
    e.metrics.rms_position_m = s.position_m.rms;
    e.metrics.final_position_m = std::abs(s.position_m.final);
    e.metrics.max_position_m = s.position_m.max;
    e.metrics.rms_heading_deg = rad_to_deg(s.heading_rad.rms);
    e.metrics.rms_along_m = s.along_m.rms;
    e.metrics.rms_cross_m = s.cross_m.rms;
    e.metrics.rms_height_m = s.height_m.rms;
    e.metrics.samples = s.samples;
    const std::string err = append_history(history_path, e);
    if (!err.empty()) std::fprintf(stderr, "warning: the history was not updated: %s\n", err.c_str());
    else if (!quiet) std::printf("history: %s\n", history_path.c_str());
}

void print_jumps(const Comparison& c, const std::string& telemetry) {
    for (const std::string& w : start_attitude_problems(c))
        std::fprintf(stderr, "warning: %s:%d: %s\n", telemetry.c_str(), c.rows.front().measured.line, w.c_str());
    if (!c.clustered.empty()) {
        // Runs of lines, "401-403, 405-407".
        std::string lines;
        for (size_t k = 0; k < c.clustered.size();) {
            size_t e = k;
            while (e + 1 < c.clustered.size() && c.clustered[e + 1] == c.clustered[e] + 1) ++e;
            const int a = c.rows[c.clustered[k]].measured.line, b = c.rows[c.clustered[e]].measured.line;
            lines += (lines.empty() ? "" : ", ") + std::to_string(a) + (e > k ? "-" + std::to_string(b) : "");
            k = e + 1;
        }
        std::fprintf(stderr,
                     "warning: %s: %zu rows depart from their neighbours' errors as outliers would, but together "
                     "(lines %s): the error changes fast there (a time lag between the log and the drive, in a "
                     "turn? an effect at a command's start?); they are kept in the statistics and the fit\n",
                     telemetry.c_str(), c.clustered.size(), lines.c_str());
    }
    for (const TelemetryJump& j : c.jumps)
        std::fprintf(stderr,
                     "warning: %s:%d: the measured poses jump %.3g m here and stay (the error is %.3g m just before "
                     "and %.3g m after): a visual-odometry re-localisation, or two logs joined? Every row after it "
                     "carries the jump, and a fit bends the model towards it: cut the log here, or correct it\n",
                     telemetry.c_str(), c.rows[j.row].measured.line, j.jump_m.norm(), j.before_m, j.after_m);
}

}  // namespace traverse
