// Cost of model versus measurement (issue 9 targets, this 2-core machine):
//  - BM_Diagnose30m:   diagnose of a 30 m drive, the whole catalogue as
//                      candidates plus the sparse-regression custom ones      <= 5 s
//  - BM_Fit2Params30m: fit of two parameters to one 30 m drive                 <= 1 s
//  - BM_CampaignFit20: one model fitted to 20 drives, on 1 and 2 threads (the speed-up)
// The measurements are made by rehearsing with hidden effects (a slide and a
// yaw drift on rolling 10-20 degree ground) plus 1 cm / 0.15 degree noise;
// each benchmark reports how many rehearsals it needed (counters), which is
// where the time goes. Results: tests/bench/README.md.
#include "assets/rover_io.hpp"
#include "sim/diagnose.hpp"
#include "sim/fit.hpp"
#include "sim/synthetic_terrain.hpp"

#include <benchmark/benchmark.h>

#include <cmath>
#include <random>

using namespace traverse;

namespace {

const RoverModel& rover() {
    static const RoverModel r = builtin_mer();
    return r;
}

// Rolling ground rising north at about 15 degrees, 60 m square, 0.2 m cells.
const Terrain& terrain() {
    static const Terrain t = build_or_die(grid_mesh(-30, -30, 300, 300, 0.2, [](double x, double y) {
        return 0.27 * y + 0.8 * std::sin(0.2 * x) * std::cos(0.15 * y) + 0.02 * std::sin(1.9 * x) * std::sin(1.4 * y);
    }));
    return t;
}

ModelSpec hidden() {
    ModelSpec s;
    EffectSpec a;
    a.effect = "downslope_slide";
    a.params = {{"beta", 0.5}};
    EffectSpec b;
    b.effect = "yaw_drift";
    b.params = {{"k", 0.06}};
    s.effects = {a, b};
    return s;
}

// A 30 m drive (arcs, a reverse, turns) starting at `start`, measured.
FitDrive measured_drive(Pose2 start, unsigned seed) {
    const std::vector<Command> cmds = {arc_command(8.0),       turn_command(60, false), arc_command(7.0, 12.0),
                                       turn_command(-90, false), arc_command(6.0),      arc_command(-3.0),
                                       turn_command(45, false), arc_command(6.0, -10.0)};
    std::unique_ptr<EffectsModel> truth = build_or_assert(hidden());
    RehearsalOptions o;
    o.effects = truth.get();
    const Rehearsal r = rehearse(rover(), terrain(), cmds, start, o);
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> n(0.0, 1.0);
    FitDrive d;
    d.name = "drive";
    d.rover = &rover();
    d.terrain = &terrain();
    d.commands = cmds;
    d.start = start;
    for (size_t i = 0; i < r.samples.size(); i += 10) {
        const Sample& s = r.samples[i];
        MeasuredPose m;
        m.command = s.command;
        m.progress = s.progress;
        m.time_s = s.time_s;
        m.p_m = p_site_rover(s.state) + Vec3(n(rng), n(rng), n(rng)) * (0.01 / std::sqrt(2.0));
        m.yaw_rad = s.state.pose.yaw_rad + deg_to_rad(0.15) * n(rng);
        d.measured.push_back(m);
    }
    return d;
}

void BM_Diagnose30m(benchmark::State& state) {
    const std::vector<FitDrive> drives = {measured_drive({-12, -10, 0}, 1)};
    DiagnoseOptions o;
    int rehearsals = 0;
    for (auto _ : state) {
        const Diagnosis d = diagnose(ModelSpec{}, drives, o);
        rehearsals = d.rehearsal_count;
        benchmark::DoNotOptimize(d.candidates.data());
    }
    state.counters["rehearsals"] = rehearsals;
}
BENCHMARK(BM_Diagnose30m)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1)->Repetitions(3);

void BM_Fit2Params30m(benchmark::State& state) {
    const std::vector<FitDrive> drives = {measured_drive({-12, -10, 0}, 2)};
    ModelSpec start = hidden();
    start.effects[0].params = {{"beta", 0.0}};
    start.effects[1].params = {{"k", 0.0}};
    FitOptions o;
    int rehearsals = 0;
    for (auto _ : state) {
        const FitResult f = fit_model(start, {"downslope_slide.beta", "yaw_drift.k"}, drives, o);
        rehearsals = f.rehearsals;
        benchmark::DoNotOptimize(f.params.data());
    }
    state.counters["rehearsals"] = rehearsals;
}
BENCHMARK(BM_Fit2Params30m)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1)->Repetitions(5);

void BM_CampaignFit20(benchmark::State& state) {
    static const std::vector<FitDrive> drives = [] {
        std::vector<FitDrive> d;
        for (int k = 0; k < 20; ++k)
            d.push_back(measured_drive({-14.0 + 1.2 * (k % 5), -14.0 + 6.0 * (k / 5), deg_to_rad(18.0 * k)}, 10 + k));
        return d;
    }();
    ModelSpec start = hidden();
    start.effects[0].params = {{"beta", 0.0}};
    start.effects[1].params = {{"k", 0.0}};
    FitOptions o;
    o.threads = int(state.range(0));
    int rehearsals = 0;
    for (auto _ : state) {
        const FitResult f = fit_model(start, {"downslope_slide.beta", "yaw_drift.k"}, drives, o);
        rehearsals = f.rehearsals;
        benchmark::DoNotOptimize(f.params.data());
    }
    state.counters["rehearsals"] = rehearsals;
}
BENCHMARK(BM_CampaignFit20)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1)->Repetitions(3);

}  // namespace

BENCHMARK_MAIN();
