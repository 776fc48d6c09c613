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

#include <algorithm>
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

// A terrain unlike the one above: denser and rockier, as a stereo mesh of a
// rock field is. 708 x 708 cells of 0.1 m (1.0M triangles over 71 m) of
// gentle rolling ground with 400 rocks, 5-15 cm high and 10-30 cm across
// (smooth caps), scattered over the middle; the drive is 100 m with a
// 150-degree turn (40 m, 20 m on a 7.6 m radius, 40 m) across them.
TerrainMesh rocky_million_triangle_mesh() {
    struct Rock {
        double x, y, r, h;
    };
    std::vector<std::vector<Rock>> bins(71 * 71);  // 1 m bins over [-35.4, 35.6]
    auto bin = [](double v) { return std::clamp(int(std::floor(v + 35.4)), 0, 70); };
    uint64_t seed = 12345;
    auto uniform = [&] {  // a fixed LCG: the same rocks on every machine
        seed = seed * 6364136223846793005ULL + 1442695040888963407ULL;
        return double(seed >> 11) / double(1ULL << 53);
    };
    for (int k = 0; k < 400; ++k) {
        const Rock rock{-32 + 64 * uniform(), -28 + 56 * uniform(), 0.05 + 0.10 * uniform(), 0.05 + 0.10 * uniform()};
        bins[size_t(bin(rock.y)) * 71 + size_t(bin(rock.x))].push_back(rock);
    }
    const int n = 708;
    const double cell = 0.1;
    return grid_mesh(-n * cell / 2, -n * cell / 2, n, n, cell, [&](double x, double y) {
        double z = 0.3 * std::sin(0.09 * x) * std::cos(0.07 * y) + 0.03 * std::sin(1.1 * x + 0.3) * std::sin(0.9 * y);
        for (int j = bin(y) - 1; j <= bin(y) + 1; ++j)
            for (int i = bin(x) - 1; i <= bin(x) + 1; ++i) {
                if (i < 0 || j < 0 || i > 70 || j > 70) continue;
                for (const Rock& rock : bins[size_t(j) * 71 + size_t(i)]) {
                    const double q = ((x - rock.x) * (x - rock.x) + (y - rock.y) * (y - rock.y)) / (rock.r * rock.r);
                    if (q < 1.0) z += rock.h * (1.0 - q) * (1.0 - q);
                }
            }
        return z;
    });
}

void BM_DriveRocky100m1M(benchmark::State& state) {
    static const Terrain t = build_or_die(rocky_million_triangle_mesh());
    const RoverModel m = builtin_mer();
    const double turn_radius = 20.0 / (150.0 * kPi / 180.0);
    const std::vector<Command> cmds = {arc_command(40.0), arc_command(20.0, turn_radius), arc_command(40.0)};
    size_t poses = 0;
    bool completed = false;
    for (auto _ : state) {
        Rehearsal r = rehearse(m, t, cmds, {-30, -20, 0.0});
        poses = r.samples.size();
        completed = r.completed;
        benchmark::DoNotOptimize(r);
    }
    state.SetLabel(std::to_string(t.triangle_count()) + " triangles, " + std::to_string(poses) + " poses" +
                   (completed ? "" : ", NOT COMPLETED"));
}
BENCHMARK(BM_DriveRocky100m1M)->Unit(benchmark::kMillisecond)->Repetitions(5)->ReportAggregatesOnly(true);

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
