// What the safe mesh import (assets/mesh_import.hpp) and the terrain cache
// (assets/terrain_cache.hpp) cost (issue 10): assimp in a forked child
// against in-process, on a 1M-triangle OBJ (35 MB of text) and on the M2020
// URDF's visual meshes; a mesh terrain's first open against a cached one.
// The OBJ is written once to $TMPDIR/traverse_bench_obj1m/ with a scenario
// that drives 100 m over it (for the end-to-end command in tests/bench/README.md).
#include "assets/mesh_import.hpp"
#include "assets/mesh_io.hpp"
#include "assets/terrain_io.hpp"
#include "assets/urdf_io.hpp"

#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

using namespace traverse;
namespace fs = std::filesystem;

namespace {

// 708 x 708 quads of 0.2 m (1,002,528 triangles), rolling ground with two
// scales of bumps, as bench_kinematics' 1M terrain; written once.
const fs::path& obj_dir() {
    static const fs::path dir = [] {
        const fs::path d = fs::temp_directory_path() / "traverse_bench_obj1m";
        fs::create_directories(d);
        const fs::path obj = d / "terrain.obj";
        if (!fs::exists(obj)) {
            std::FILE* f = std::fopen(obj.c_str(), "w");
            constexpr int n = 709;
            constexpr double cell = 0.2, x0 = -70.8;
            for (int r = 0; r < n; ++r)
                for (int c = 0; c < n; ++c) {
                    const double x = x0 + c * cell, y = x0 + r * cell;
                    const double z = 0.8 * std::sin(0.05 * x) * std::cos(0.04 * y) + 0.05 * std::sin(1.7 * x);
                    std::fprintf(f, "v %.4f %.4f %.5f\n", x, y, z);
                }
            for (int r = 0; r + 1 < n; ++r)
                for (int c = 0; c + 1 < n; ++c) {
                    const int a = r * n + c + 1, b = a + 1, d2 = a + n, e = d2 + 1;
                    std::fprintf(f, "f %d %d %d\nf %d %d %d\n", a, b, e, a, e, d2);
                }
            std::fclose(f);
            std::ofstream(d / "drive.seq") << "ARC length=50\nARC length=50 radius=40\n";
            std::ofstream(d / "scenario.json")
                << R"({"terrain": "terrain.obj", "rover": "mer", "start": {"x": -45, "y": -40, "yaw_deg": 45}, "sequence": "drive.seq"})"
                << "\n";
        }
        return d;
    }();
    return dir;
}

void import_obj(benchmark::State& state, MeshImportIsolation isolation) {
    const std::string obj = (obj_dir() / "terrain.obj").string();
    ScopedMeshImportIsolation scope(isolation);
    MeshImportOptions opt;
    opt.y_up_to_z_up = true;
    size_t tris = 0;
    for (auto _ : state) {
        Loaded<ImportedMesh> m = import_mesh(obj, opt);
        if (!m.ok()) {
            state.SkipWithError("import failed");
            break;
        }
        tris = m.value->triangles.size();
    }
    state.SetLabel(std::to_string(tris) + " triangles");
}

void BM_ImportObj1M_Child(benchmark::State& s) { import_obj(s, MeshImportIsolation::ChildProcess); }
void BM_ImportObj1M_InProcess(benchmark::State& s) { import_obj(s, MeshImportIsolation::InProcess); }
BENCHMARK(BM_ImportObj1M_Child)->Unit(benchmark::kMillisecond)->Iterations(1)->Repetitions(5)->ReportAggregatesOnly(true);
BENCHMARK(BM_ImportObj1M_InProcess)->Unit(benchmark::kMillisecond)->Iterations(1)->Repetitions(5)->ReportAggregatesOnly(true);

// load_terrain (import or cache, then the index) with the cache emptied
// before each open, and with it warm.
void load_obj(benchmark::State& state, bool warm) {
    const std::string obj = (obj_dir() / "terrain.obj").string();
    TerrainCacheOptions cache;
    cache.directory = (obj_dir() / "cache").string();
    if (warm) (void)load_terrain_mesh(obj, {}, cache);
    for (auto _ : state) {
        if (!warm) {
            state.PauseTiming();
            fs::remove_all(cache.directory);
            state.ResumeTiming();
        }
        Loaded<Terrain> t = load_terrain(obj, {}, cache);
        if (!t.ok()) {
            state.SkipWithError("load failed");
            break;
        }
    }
}
void BM_LoadObj1M_FirstOpen(benchmark::State& s) { load_obj(s, false); }
void BM_LoadObj1M_Cached(benchmark::State& s) { load_obj(s, true); }
BENCHMARK(BM_LoadObj1M_FirstOpen)->Unit(benchmark::kMillisecond)->Iterations(1)->Repetitions(5)->ReportAggregatesOnly(true);
BENCHMARK(BM_LoadObj1M_Cached)->Unit(benchmark::kMillisecond)->Iterations(1)->Repetitions(5)->ReportAggregatesOnly(true);

// The M2020 URDF's visual meshes (what render loads), one load_mesh each.
void m2020_meshes(benchmark::State& state, MeshImportIsolation isolation) {
    const std::string urdf = std::string(TRAVERSE_SHARED_DIR) + "/data/m2020-rsvp/m2020.urdf";
    const Loaded<RoverModel> r = load_urdf_rover(urdf);
    if (!r.ok()) {
        state.SkipWithError("no M2020 URDF");
        return;
    }
    ScopedMeshImportIsolation scope(isolation);
    size_t meshes = 0, tris = 0;
    for (auto _ : state) {
        meshes = tris = 0;
        for (const RoverVisual& v : r.value->visuals) {
            Loaded<MeshData> m = load_mesh(v.mesh_path);
            if (m.ok()) {
                ++meshes;
                tris += m.value->indices.size() / 3;
            }
        }
    }
    state.SetLabel(std::to_string(meshes) + " meshes, " + std::to_string(tris) + " triangles");
}
void BM_M2020Meshes_Child(benchmark::State& s) { m2020_meshes(s, MeshImportIsolation::ChildProcess); }
void BM_M2020Meshes_InProcess(benchmark::State& s) { m2020_meshes(s, MeshImportIsolation::InProcess); }
BENCHMARK(BM_M2020Meshes_Child)->Unit(benchmark::kMillisecond)->Repetitions(5)->ReportAggregatesOnly(true);
BENCHMARK(BM_M2020Meshes_InProcess)->Unit(benchmark::kMillisecond)->Repetitions(5)->ReportAggregatesOnly(true);

// The fixed cost of the child: a one-triangle OBJ.
void tiny(benchmark::State& state, MeshImportIsolation isolation) {
    const fs::path p = obj_dir() / "tri.obj";
    if (!fs::exists(p)) std::ofstream(p) << "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
    ScopedMeshImportIsolation scope(isolation);
    for (auto _ : state) benchmark::DoNotOptimize(import_mesh(p.string()));
}
void BM_TinyObj_Child(benchmark::State& s) { tiny(s, MeshImportIsolation::ChildProcess); }
void BM_TinyObj_InProcess(benchmark::State& s) { tiny(s, MeshImportIsolation::InProcess); }
BENCHMARK(BM_TinyObj_Child)->Unit(benchmark::kMicrosecond)->Repetitions(5)->ReportAggregatesOnly(true);
BENCHMARK(BM_TinyObj_InProcess)->Unit(benchmark::kMicrosecond)->Repetitions(5)->ReportAggregatesOnly(true);

}  // namespace

BENCHMARK_MAIN();
