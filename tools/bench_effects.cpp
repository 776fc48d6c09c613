// Cost of the effects model (issue 3 target: a rehearsal with every catalogue
// effect on costs at most 30 % more than the rigid no-slip rehearsal).
// Same drive, same terrain (rolling, 15-degree-class slopes, a sand patch):
//  - BM_RehearseRigid:      no effects
//  - BM_RehearseAllEffects: assets/data/models/all-effects.json (every catalogue effect + a custom formula)
//  - BM_ApplyAllEffects:    one apply() call alone
// tools/bench prints the medians with the command line; results go in tests/bench/README.md.
#include "assets/model_io.hpp"
#include "assets/rover_io.hpp"
#include "sim/effects.hpp"
#include "sim/synthetic_terrain.hpp"

#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>

using namespace traverse;

namespace {

const Terrain& terrain() {
    static const Terrain t = [] {
        const int n = 200;
        const double cell = 0.2;
        Terrain t = build_or_die(grid_mesh(-n * cell / 2, -n * cell / 2, n, n, cell, [](double x, double y) {
            return 0.25 * y + 1.2 * std::sin(0.15 * x) * std::cos(0.1 * y) + 0.03 * std::sin(1.7 * x) * std::sin(1.3 * y);
        }));
        Zone sand;
        sand.name = "sand";
        sand.parts.push_back({{Vec2(-5, -8), Vec2(5, -8), Vec2(5, 8), Vec2(-5, 8)}, {}});
        update_bounds(sand);
        t.materials.zones.push_back(sand);
        return t;
    }();
    return t;
}

std::vector<Command> drive() {
    Command a;
    a.kind = Command::Kind::Arc;
    a.length_m = 8.0;
    Command b = a;
    b.radius_m = 6.0;
    Command t;
    t.kind = Command::Kind::Turn;
    t.turn_rad = deg_to_rad(60);
    Command c = a;
    c.length_m = -4.0;
    return {a, b, t, c, a};
}

const EffectsModel& all_effects() {
    static std::shared_ptr<EffectsModel> m = [] {
        Loaded<LoadedModel> lm = load_model(std::string(TRAVERSE_ASSETS_DIR) + "/models/all-effects.json");
        if (!lm.ok()) {
            std::fprintf(stderr, "%s\n", format(lm.errors.at(0)).c_str());
            std::exit(2);
        }
        lm.value->model->bind(terrain().materials);
        return lm.value->model;
    }();
    return *m;
}

void run(benchmark::State& state, const EffectsModel* fx) {
    const Terrain& t = terrain();
    const RoverModel m = builtin_mer();
    const std::vector<Command> cmds = drive();
    RehearsalOptions o;
    o.effects = fx;
    size_t poses = 0;
    for (auto _ : state) {
        Rehearsal r = rehearse(m, t, cmds, {-12, -3, 0.1}, o);
        poses = r.samples.size();
        benchmark::DoNotOptimize(r);
    }
    state.SetLabel(std::to_string(poses) + " poses");
}

void BM_RehearseRigid(benchmark::State& state) { run(state, nullptr); }
BENCHMARK(BM_RehearseRigid)->Unit(benchmark::kMillisecond)->Repetitions(7)->ReportAggregatesOnly(true);

void BM_RehearseAllEffects(benchmark::State& state) { run(state, &all_effects()); }
BENCHMARK(BM_RehearseAllEffects)->Unit(benchmark::kMillisecond)->Repetitions(7)->ReportAggregatesOnly(true);

void BM_ApplyAllEffects(benchmark::State& state) {
    const Terrain& t = terrain();
    const RoverModel m = builtin_mer();
    const EffectsModel& fx = all_effects();
    SettleScratch scratch;
    RoverState s = initial_guess(m, t, {0, 0, 0.3});
    const SettleResult contacts = settle(m, t, s.pose, s, scratch);
    Command a;
    a.length_m = 5.0;
    a.radius_m = 6.0;
    StepContext ctx;
    ctx.command = &a;
    ctx.wheel_step_m = 0.01;
    ctx.curvature_1pm = 1.0 / 6.0;
    ctx.speed_mps = m.drive_speed_mps;
    ctx.state = &s;
    ctx.contacts = &contacts;
    ctx.terrain = &t;
    ctx.rover = &m;
    for (auto _ : state) {
        StepMotion mo{0.01, 0.0, 0.01 / 6.0};
        fx.apply(ctx, mo);
        benchmark::DoNotOptimize(mo);
    }
}
BENCHMARK(BM_ApplyAllEffects)->Repetitions(7)->ReportAggregatesOnly(true);

}  // namespace

BENCHMARK_MAIN();
