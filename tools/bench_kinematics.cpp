// Benchmarks of the kinematic core (issue 2 targets, one thread):
//  - one warm-started settle on a 1M-triangle terrain       (target <= 5 us)
//  - a 100 m drive at 1 cm steps on a 1M-triangle terrain    (target <= 50 ms)
//  - building the spatial index of a 1M-triangle terrain     (part of the 3 s load target)
// tools/bench prints the medians with the command line; results go in tests/bench/README.md.
#include "assets/dem_write.hpp"
#include "assets/rover_io.hpp"
#include "assets/terrain_io.hpp"
#include "sim/rehearsal.hpp"
#include "sim/synthetic_terrain.hpp"

#include <benchmark/benchmark.h>

#include <cmath>
#include <filesystem>

using namespace traverse;

namespace {

// Rolling terrain with rocks: 708 x 708 cells x 2 = 1.0M triangles over 141 m.
TerrainMesh million_triangle_mesh() {
    const int n = 708;
    const double cell = 0.2;
    return grid_mesh(-n * cell / 2, -n * cell / 2, n, n, cell, [](double x, double y) {
        return 0.8 * std::sin(0.05 * x) * std::cos(0.04 * y) + 0.05 * std::sin(1.7 * x + 0.3) * std::sin(1.3 * y) +
               0.02 * std::sin(5.1 * x) * std::cos(4.3 * y + 1.0);
    });
}

const Terrain& million_triangle_terrain() {
    static const Terrain t = build_or_die(million_triangle_mesh());
    return t;
}

void BM_SettleWarm1M(benchmark::State& state) {
    const Terrain& t = million_triangle_terrain();
    const RoverModel m = builtin_mer();
    SettleScratch scratch;
    RoverState s = initial_guess(m, t, {0, 0, 0.3});
    settle(m, t, s.pose, s, scratch);
    double x = 0;
    for (auto _ : state) {
        // A 1 cm step forward each time: what a drive does.
        x += 0.01;
        if (x > 40) x = 0;
        Pose2 p{x * std::cos(0.3), x * std::sin(0.3), 0.3};
        SettleResult r = settle(m, t, p, s, scratch);
        benchmark::DoNotOptimize(r);
    }
    state.SetLabel(std::to_string(t.triangle_count()) + " triangles");
}
BENCHMARK(BM_SettleWarm1M)->Repetitions(5)->ReportAggregatesOnly(true);

void BM_Drive100m1M(benchmark::State& state) {
    const Terrain& t = million_triangle_terrain();
    const RoverModel m = builtin_mer();
    const std::vector<Command> cmds = {arc_command(50.0), arc_command(50.0, 40.0)};
    size_t poses = 0;
    for (auto _ : state) {
        Rehearsal r = rehearse(m, t, cmds, {-40, -20, 0.2});
        poses = r.samples.size();
        benchmark::DoNotOptimize(r);
    }
    state.SetLabel(std::to_string(poses) + " poses");
}
BENCHMARK(BM_Drive100m1M)->Unit(benchmark::kMillisecond)->Repetitions(5)->ReportAggregatesOnly(true);

void BM_BuildIndex1M(benchmark::State& state) {
    const TerrainMesh mesh = million_triangle_mesh();
    for (auto _ : state) {
        std::string err;
        auto t = Terrain::build(mesh, &err);
        benchmark::DoNotOptimize(t);
    }
}
BENCHMARK(BM_BuildIndex1M)->Unit(benchmark::kMillisecond)->Repetitions(3)->ReportAggregatesOnly(true);

// The whole load of a 1M-triangle terrain from disk: PNG16 DEM decode,
// triangulation and index build (target <= 3 s).
void BM_LoadDem1M(benchmark::State& state) {
    const std::string prefix = (std::filesystem::temp_directory_path() / "traverse_bench_dem1m").string();
    DemGrid g;
    g.width = g.height = 709;  // 708 x 708 quads = 1.0M triangles
    g.cell_m = 0.2;
    g.origin_m = {-70.8, -70.8};
    g.heights_m.resize(size_t(g.width) * g.height);
    for (int r = 0; r < g.height; ++r)
        for (int c = 0; c < g.width; ++c) {
            const double x = g.origin_m[0] + c * g.cell_m, y = g.origin_m[1] + (g.height - 1 - r) * g.cell_m;
            g.heights_m[size_t(r) * g.width + c] = 0.8 * std::sin(0.05 * x) * std::cos(0.04 * y) + 0.05 * std::sin(1.7 * x);
        }
    std::string err;
    if (!write_dem(prefix, g, &err)) {
        state.SkipWithError(err.c_str());
        return;
    }
    size_t triangles = 0;
    for (auto _ : state) {
        Loaded<Terrain> t = load_terrain(prefix + ".dem.json");
        if (!t.ok()) {
            state.SkipWithError("load failed");
            break;
        }
        triangles = t.value->triangle_count();
    }
    state.SetLabel(std::to_string(triangles) + " triangles");
    std::filesystem::remove(prefix + ".png");
    std::filesystem::remove(prefix + ".dem.json");
}
BENCHMARK(BM_LoadDem1M)->Unit(benchmark::kMillisecond)->Repetitions(3)->ReportAggregatesOnly(true);

}  // namespace

BENCHMARK_MAIN();
