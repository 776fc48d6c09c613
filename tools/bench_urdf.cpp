// Benchmarks of the URDF import and of rehearsing with the imported rover (issue 6):
//  - importing the M2020 URDF with all its visual meshes read         (target <= 1 s)
//  - rehearsing 50 m with M2020 on curiosity_path, against MER on a terrain of
//    the same size (extent, vertex count, relief)                      (target: no slower)
// Results go in tests/bench/README.md ("URDF").
#include "assets/mesh_io.hpp"
#include "assets/rover_io.hpp"
#include "assets/terrain_io.hpp"
#include "assets/urdf_io.hpp"
#include "sim/rehearsal.hpp"
#include "sim/synthetic_terrain.hpp"

#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>

using namespace traverse;

namespace {

const std::string kShared = TRAVERSE_SHARED_DIR "/data";

void die(const std::vector<Diagnostic>& errors) {
    for (const Diagnostic& d : errors) std::fprintf(stderr, "%s\n", format(d).c_str());
    std::exit(1);
}

const RoverModel& m2020() {
    static const RoverModel m = [] {
        auto r = load_urdf_rover(kShared + "/m2020-rsvp/m2020.urdf");
        if (!r.ok()) die(r.errors);
        return *r.value;
    }();
    return m;
}

const Terrain& curiosity_path() {
    static const Terrain t = [] {
        auto r = load_terrain(kShared + "/terrains-real/curiosity-path/curiosity_path.gltf");
        if (!r.ok()) die(r.errors);
        return std::move(*r.value);
    }();
    return t;
}

// The same size as curiosity_path: 304 m square, 139 x 139 cells x 2 =
// 38,642 triangles (the real mesh has 38,850), rolling ground with ~40 m of relief.
const Terrain& same_size_synthetic() {
    static const Terrain t = build_or_die(grid_mesh(-152.0, -152.0, 139, 139, 304.0 / 139, [](double x, double y) {
        return 20.0 * std::sin(0.012 * x) * std::cos(0.01 * y) + 0.4 * std::sin(0.35 * x + 0.3) * std::sin(0.28 * y);
    }));
    return t;
}

// 50 m: the bundled real-terrain scenarios' drive.
std::vector<Command> drive_50m() {
    return {arc_command(20.0), arc_command(15.0, 25.0), turn_command(-40.0, false), arc_command(15.0, -30.0)};
}
const Pose2 kStart{-20.0, -10.0, deg_to_rad(30.0)};

void BM_ImportM2020WithMeshes(benchmark::State& state) {
    size_t triangles = 0;
    for (auto _ : state) {
        auto r = load_urdf_rover(kShared + "/m2020-rsvp/m2020.urdf");
        if (!r.ok()) die(r.errors);
        triangles = 0;
        for (const RoverVisual& v : r.value->visuals) {
            auto m = load_mesh(v.mesh_path);
            if (!m.ok()) die(m.errors);
            triangles += m.value->indices.size() / 3;
        }
        benchmark::DoNotOptimize(triangles);
    }
    state.SetLabel(std::to_string(m2020().visuals.size()) + " meshes, " + std::to_string(triangles) + " triangles");
}
BENCHMARK(BM_ImportM2020WithMeshes)->Unit(benchmark::kMillisecond)->Repetitions(5)->ReportAggregatesOnly(true);

void BM_ImportM2020ModelOnly(benchmark::State& state) {
    for (auto _ : state) {
        auto r = load_urdf_rover(kShared + "/m2020-rsvp/m2020.urdf");
        benchmark::DoNotOptimize(r);
    }
}
BENCHMARK(BM_ImportM2020ModelOnly)->Unit(benchmark::kMillisecond)->Repetitions(5)->ReportAggregatesOnly(true);

void rehearse_bench(benchmark::State& state, const RoverModel& m, const Terrain& t) {
    size_t poses = 0;
    bool completed = false;
    for (auto _ : state) {
        Rehearsal r = rehearse(m, t, drive_50m(), kStart);
        poses = r.samples.size();
        completed = r.completed;
        benchmark::DoNotOptimize(r);
    }
    state.SetLabel(std::to_string(poses) + " poses, " + std::to_string(t.triangle_count()) + " triangles" +
                   (completed ? "" : ", NOT COMPLETED"));
}

void BM_Rehearse50mM2020CuriosityPath(benchmark::State& state) { rehearse_bench(state, m2020(), curiosity_path()); }
BENCHMARK(BM_Rehearse50mM2020CuriosityPath)->Unit(benchmark::kMillisecond)->Repetitions(5)->ReportAggregatesOnly(true);

void BM_Rehearse50mMerSameSizeSynthetic(benchmark::State& state) {
    static const RoverModel mer = builtin_mer();
    rehearse_bench(state, mer, same_size_synthetic());
}
BENCHMARK(BM_Rehearse50mMerSameSizeSynthetic)->Unit(benchmark::kMillisecond)->Repetitions(5)->ReportAggregatesOnly(true);

// For reference: MER over the very same real terrain.
void BM_Rehearse50mMerCuriosityPath(benchmark::State& state) {
    static const RoverModel mer = builtin_mer();
    rehearse_bench(state, mer, curiosity_path());
}
BENCHMARK(BM_Rehearse50mMerCuriosityPath)->Unit(benchmark::kMillisecond)->Repetitions(5)->ReportAggregatesOnly(true);

}  // namespace

BENCHMARK_MAIN();
