// Cost of traverse check (issue 11 targets, on this 2-core machine): a check of
// a 30 m sequence without dispersion <= 0.2 s; with 1,000 Monte Carlo samples
// <= 10 s; and the speed-up of the dispersion from 1 to 2 threads.
//  - BM_Check30m:          rehearse with and without slip, check both, command limits
//  - BM_Dispersion/N/T:    N samples on T threads (paper-mer slip with 10 % std on alpha and beta,
//                          5 cm / 1 degree start uncertainty)
// Terrain: rolling 40 x 40 m ground (80k triangles, 15-degree-class slopes), two keep-out zones.
// tools/bench prints the medians with the command line; results go in tests/bench/README.md.
#include "assets/rover_io.hpp"
#include "sequence/command_rules.hpp"
#include "sim/check.hpp"
#include "sim/dispersion.hpp"
#include "sim/fit.hpp"
#include "sim/synthetic_terrain.hpp"

#include <benchmark/benchmark.h>

#include <cmath>

using namespace traverse;

namespace {

const Terrain& terrain() {
    static const Terrain t = [] {
        const int n = 200;
        const double cell = 0.2;
        return build_or_die(grid_mesh(-n * cell / 2, -n * cell / 2, n, n, cell, [](double x, double y) {
            return 0.15 * y + 1.0 * std::sin(0.15 * x) * std::cos(0.1 * y) + 0.03 * std::sin(1.7 * x) * std::sin(1.3 * y);
        }));
    }();
    return t;
}

Zone box(const std::string& name, double x0, double y0, double x1, double y1) {
    Zone z;
    z.name = name;
    z.parts.push_back({{Vec2(x0, y0), Vec2(x1, y0), Vec2(x1, y1), Vec2(x0, y1)}, {}});
    update_bounds(z);
    return z;
}

// 30 m of ARCs and two turns.
const std::vector<Command>& drive() {
    static const std::vector<Command> c = {arc_command(10.0), arc_command(8.0, 9.0), turn_command(-45, false),
                                           arc_command(7.0), turn_command(90, true), arc_command(5.0)};
    return c;
}

struct Setup {
    RoverModel rover = builtin_mer();
    std::vector<Zone> zones = {box("rocks", -2, 3, 2, 5), box("dune", 8, -6, 11, -3)};
    ModelSpec model;
    CheckRules rules = default_rules(builtin_mer());
    Pose2 start{-12.0, -8.0, 0.0};
    Setup() {
        EffectSpec a, b;
        a.effect = "wheel_slip";
        a.params = {{"alpha", 0.23}};
        b.effect = "downslope_slide";
        b.params = {{"beta", 0.81}};
        model.effects = {a, b};
    }
    CheckContext context() const { return {&rover, &zones, nullptr, std::nullopt}; }
};

const Setup& setup() {
    static const Setup s;
    return s;
}

void BM_Check30m(benchmark::State& state) {
    const Setup& s = setup();
    const Terrain& t = terrain();
    std::unique_ptr<EffectsModel> m = build_or_assert(s.model);
    size_t violations = 0;
    for (auto _ : state) {
        RehearsalOptions o;
        const Rehearsal rigid = rehearse(s.rover, t, drive(), s.start, o);
        o.effects = m.get();
        const Rehearsal slip = rehearse(s.rover, t, drive(), s.start, o);
        violations = check_rehearsal(rigid, s.context(), s.rules).size() +
                     check_rehearsal(slip, s.context(), s.rules).size() +
                     check_command_limits(drive(), CommandLimits{}, s.rover, s.start.yaw_rad).size();
        benchmark::DoNotOptimize(violations);
    }
    state.counters["violations"] = double(violations);
}
BENCHMARK(BM_Check30m)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_Dispersion(benchmark::State& state) {
    const Setup& s = setup();
    const int n = int(state.range(0)), threads = int(state.range(1));
    DispersionSpec spec;
    spec.samples = n;
    spec.seed = 1;
    for (const char* name : {"wheel_slip.alpha", "downslope_slide.beta"}) {
        ParamDraw d;
        d.name = name;
        d.index = d.name == "wheel_slip.alpha" ? 0 : 1;
        d.mean = d.index == 0 ? 0.23 : 0.81;
        d.std = 0.1 * d.mean;
        d.lower = 0.0;
        d.upper = 1.0;
        spec.params.push_back(d);
    }
    spec.start_x_std_m = spec.start_y_std_m = 0.05;
    spec.start_yaw_std_rad = deg_to_rad(1.0);
    DispersionInputs in;
    in.rover = &s.rover;
    in.terrain = &terrain();
    in.commands = &drive();
    in.start = s.start;
    in.model = &s.model;
    in.context = s.context();
    in.rules = s.rules;
    double p = 0;
    for (auto _ : state) {
        const auto r = run_dispersion(in, spec, 0, n, threads);
        const DispersionSummary sum = summarize(r, {"rocks", "dune"}, rule_codes(s.rules, in.context, {}), 0.05);
        p = sum.zones[0].second.probability;
        benchmark::DoNotOptimize(p);
    }
    state.counters["P_rocks"] = p;
}
BENCHMARK(BM_Dispersion)->Args({1000, 2})->Args({100, 1})->Args({100, 2})->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1)->Repetitions(3);

}  // namespace

BENCHMARK_MAIN();
