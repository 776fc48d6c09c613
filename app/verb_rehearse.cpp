// traverse rehearse SCENARIO [--model M.json | --no-slip] [--step-m 0.01] [--out DIR]
#include "app/check_run.hpp"  // record replay, command table (issue 11)
#include "app/verbs.hpp"
#include "app/world.hpp"

#include "assets/model_io.hpp"
#include "assets/trajectory_io.hpp"
#include "sequence/command_rules.hpp"
#include "sequence/record.hpp"
#include "sim/check.hpp"
#include "sim/rehearsal.hpp"

#include <cstdio>
#include <filesystem>
#include <memory>

namespace traverse {

namespace {

struct RehearseArgs {
    std::string scenario;
    std::string model;
    bool no_slip = false;
    double step_m = 0.01;
    double step_deg = 0.5;
    std::string out = "out";
    std::string frame = "site";
    bool quiet = false;
    std::vector<std::string> given;  // the options given on the command line (of those a record fixes)
};

int run_rehearse(const RehearseArgs& a) {
    // A validated sequence record (traverse export) re-runs its recorded inputs.
    if (Loaded<Json> j = read_json_file(a.scenario); j.ok() && is_record(*j.value)) {
        if (!a.given.empty()) {
            std::string names;
            for (const std::string& g : a.given) names += (names.empty() ? "" : ", ") + g;
            std::fprintf(stderr,
                         "%s: a sequence record (traverse export) re-runs with the model, steps and frame it was "
                         "validated with, so %s cannot change them: rehearse the record's scenario instead\n",
                         a.scenario.c_str(), names.c_str());
            return 2;
        }
        return replay_record(a.scenario, a.out, a.quiet);
    }
    WorldOptions wo;
    wo.frame = a.frame == "mer" ? FrameConvention::Mer : FrameConvention::Site;
    wo.quiet = a.quiet;
    std::optional<World> w = load_world(a.scenario, wo);
    if (!w) return 2;
    std::error_code ec;
    std::filesystem::create_directories(a.out, ec);
    if (ec) {
        const std::string why = output_path_problem(a.out, true);
        std::fprintf(stderr, "%s\n", !why.empty() ? why.c_str()
                                                  : (a.out + ": cannot create the output folder: " + ec.message()).c_str());
        return 2;
    }
    // The effects model: --model, else the scenario's "model", unless --no-slip.
    std::optional<LoadedModel> model;
    const std::string model_path = a.no_slip ? std::string() : !a.model.empty() ? a.model : w->scenario.model_path;
    if (!model_path.empty()) {
        Loaded<LoadedModel> lm = load_model(model_path);
        print_diagnostics(lm.warnings, "warning");
        if (!lm.ok()) {
            print_diagnostics(lm.errors);
            return 2;
        }
        model = std::move(*lm.value);
        model->model->bind(w->terrain->materials);
        print_diagnostics(check_model_materials(model->file.spec, w->terrain->materials, model_path), "warning");
    }
    const bool slip = model && !model->model->empty();

    RehearsalOptions opt;
    if (slip) opt.effects = model->model.get();
    opt.step_m = a.step_m;
    opt.step_rad = deg_to_rad(a.step_deg);
    opt.keepout = &w->keepout;
    Progress progress("rehearsing", a.quiet);
    opt.progress = [&](double f) { progress.update(f); };
    Rehearsal r = rehearse(w->rover, *w->terrain, w->sequence.commands, w->scenario.start, opt);
    progress.done();

    const std::string traj = a.out + "/trajectory.csv";
    const std::string summ = a.out + "/summary.json";
    std::string err = write_trajectory_csv(traj, r, wo.frame);
    Json s = summary_json(r, wo.frame);
    s["scenario"] = a.scenario;
    s["rover"] = w->rover.name;
    s["terrain_triangles"] = w->terrain->triangle_count();
    s["step_m"] = a.step_m;
    s["slip"] = slip;
    s["model"] = slip ? model_path : std::string();
    s["effects"] = slip ? model_to_json(model->model->spec())["effects"] : Json::array();
    s["command_table"] = command_table_json(  // per command, as check's "commands" ("commands" here is the count)
        command_table(r), w->sequence.text,
        commanded_durations_s(w->sequence.commands, w->rover, w->scenario.start.yaw_rad), wo.frame);
    if (err.empty()) err = write_text_file(summ, s.dump(2) + "\n");
    if (!err.empty()) {
        std::fprintf(stderr, "%s\n", err.c_str());
        return 2;
    }
    const bool problem = report_events(r, *w, wo.frame);
    if (!a.quiet) {
        const auto& end = s["end"];
        std::printf("%s: %zu poses, %.2f m, end (%.3f, %.3f, %.3f) yaw %.1f deg, max tilt %.1f deg, %s in %.3f s\n",
                    a.scenario.c_str(), r.samples.size(), s["distance_m"].get<double>(), end["x"].get<double>(),
                    end["y"].get<double>(), end["z"].get<double>(), end["yaw_deg"].get<double>(),
                    s["max_tilt_deg"].get<double>(), r.completed ? "completed" : "STOPPED", r.wall_s);
        std::printf("wrote %s and %s\n", traj.c_str(), summ.c_str());
    }
    return problem ? 1 : 0;
}

}  // namespace

Verb add_rehearse_verb(CLI::App& app) {
    auto args = std::make_shared<RehearseArgs>();
    CLI::App* sub = app.add_subcommand("rehearse", "drive the scenario's sequence over its terrain; "
                                                   "writes DIR/trajectory.csv and DIR/summary.json. Given a "
                                                   "record of traverse export, re-runs its inputs and verifies them");
    sub->add_option("scenario", args->scenario, "scenario.json (or a record written by traverse export)")->required()->check(CLI::ExistingFile);
    auto* model = sub->add_option("--model", args->model, "effects model (slip) JSON");
    sub->add_flag("--no-slip", args->no_slip, "rigid no-slip kinematics (ignore the scenario's model)")->excludes(model);
    sub->add_option("--step-m", args->step_m, "drive step along the surface, metres")->check(kFiniteNumber)->check(CLI::Range(1e-4, 1.0));
    sub->add_option("--step-deg", args->step_deg, "turn step, degrees")->check(kFiniteNumber)->check(CLI::Range(0.01, 10.0));
    sub->add_option("--out", args->out, "output folder (created)");
    sub->add_option("--frame", args->frame, "pose convention in and out: site (x east, y north, z up) or mer "
                                            "(x north, y east, z down, heading clockwise from north)")
        ->check(CLI::IsMember({"site", "mer"}));
    sub->add_flag("--quiet,-q", args->quiet, "no progress or summary line");
    return {sub, [args, sub] {
                for (const char* o : {"--model", "--no-slip", "--step-m", "--step-deg", "--frame"})
                    if (sub->count(o) > 0) args->given.push_back(o);
                return run_rehearse(*args);
            }};
}

}  // namespace traverse
