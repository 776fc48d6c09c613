// How the cost of a DEM terrain grows with its size (issue 10): a 100 m
// square `make_dem --kind hills` at 125k, 500k, 2M and 8M triangles (sides
// 251, 501, 1001, 2001 nodes), made once with the make_dem tool into the
// temporary directory.
//  - BM_OpenDem/N: load_terrain of the file (PNG decode, the height grid);
//    counter peak_MB: the process's peak resident memory during the open
//    above what it held before (VmHWM, reset through /proc/self/clear_refs).
//  - BM_DriveDem/N: a 60 m drive (30 m straight, 30 m on a 20 m radius) at
//    1 cm steps; counter us_per_m. BM_DriveDemAsMesh/N: the same on the
//    DEM's triangles indexed as a mesh.
// Goals: per-metre cost within 1.5x from 125k to 8M; an 8M-triangle DEM
// opens in <= 1 s in <= 200 MB.
#include "assets/rover_io.hpp"
#include "assets/terrain_io.hpp"
#include "sim/rehearsal.hpp"

#include <benchmark/benchmark.h>

#include <malloc.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <string>

using namespace traverse;

namespace {

std::string dem_file(int side) {
    const auto dir = std::filesystem::temp_directory_path() / "traverse_bench_dem_scaling";
    std::filesystem::create_directories(dir);
    const std::string prefix = (dir / ("hills" + std::to_string(side))).string();
    if (!std::filesystem::exists(prefix + ".dem.json")) {
        const std::string cmd = std::string(TRAVERSE_MAKE_DEM) + " " + prefix + " --size " + std::to_string(side) +
                                " --cell " + std::to_string(100.0 / (side - 1)) + " --kind hills --seed 3 >/dev/null";
        if (std::system(cmd.c_str()) != 0) return {};
    }
    return prefix + ".dem.json";
}

// kB from a "Vm...:" line of /proc/self/status.
long status_kb(const std::string& key) {
    std::ifstream in("/proc/self/status");
    std::string line;
    while (std::getline(in, line))
        if (line.rfind(key + ":", 0) == 0) return std::strtol(line.c_str() + key.size() + 1, nullptr, 10);
    return -1;
}

// The DEM as its height grid, or (as_mesh) its triangles indexed as a mesh.
const Terrain* terrain(int side, bool as_mesh) {
    static std::map<std::pair<int, bool>, std::unique_ptr<Terrain>> cache;
    auto& slot = cache[{side, as_mesh}];
    if (!slot) {
        const std::string f = dem_file(side);
        if (f.empty()) return nullptr;
        if (as_mesh) {
            Loaded<TerrainMesh> m = load_terrain_mesh(f);
            if (!m.ok()) return nullptr;
            std::string error;
            auto t = Terrain::build(*m.value, &error);
            if (!t) return nullptr;
            slot = std::make_unique<Terrain>(std::move(*t));
        } else {
            Loaded<Terrain> t = load_terrain(f);
            if (!t.ok()) return nullptr;
            slot = std::make_unique<Terrain>(std::move(*t.value));
        }
    }
    return slot.get();
}

void BM_OpenDem(benchmark::State& state) {
    const int side = int(state.range(0));
    const std::string f = dem_file(side);
    if (f.empty()) {
        state.SkipWithError("make_dem failed");
        return;
    }
    size_t triangles = 0;
    double peak_mb = 0;
    for (auto _ : state) {
        state.PauseTiming();
        malloc_trim(0);  // hand freed heap back, so the open's pages are new ones
        std::ofstream("/proc/self/clear_refs") << "5";  // reset the peak to the current RSS
        const long before = status_kb("VmRSS");
        state.ResumeTiming();
        Loaded<Terrain> t = load_terrain(f);
        if (!t.ok()) {
            state.SkipWithError("load failed");
            break;
        }
        state.PauseTiming();
        peak_mb = std::max(peak_mb, double(status_kb("VmHWM") - before) / 1024.0);
        triangles = t.value->triangle_count();
        t = {};
        state.ResumeTiming();
    }
    state.counters["peak_MB"] = peak_mb;
    state.SetLabel(std::to_string(triangles) + " triangles");
}
BENCHMARK(BM_OpenDem)->Arg(251)->Arg(501)->Arg(1001)->Arg(2001)->Unit(benchmark::kMillisecond)->Repetitions(3)
    ->ReportAggregatesOnly(true);

void drive(benchmark::State& state, bool as_mesh) {
    const Terrain* t = terrain(int(state.range(0)), as_mesh);
    if (!t) {
        state.SkipWithError("no terrain");
        return;
    }
    const RoverModel m = builtin_mer();
    const std::vector<Command> cmds = {arc_command(30.0), arc_command(30.0, 20.0)};
    double metres = 0;
    for (auto _ : state) {
        Rehearsal r = rehearse(m, *t, cmds, {-30, -10, 0.3});
        metres = r.samples.empty() ? 0.0 : r.samples.back().distance_m;
        benchmark::DoNotOptimize(r);
    }
    state.counters["us_per_m"] =
        benchmark::Counter(metres * 1e-6 * double(state.iterations()), benchmark::Counter::kIsRate |
                                                                          benchmark::Counter::kInvert);
    state.SetLabel(std::to_string(t->triangle_count()) + " triangles, " + std::to_string(int(metres)) + " m");
}
void BM_DriveDem(benchmark::State& state) { drive(state, false); }
BENCHMARK(BM_DriveDem)->Arg(251)->Arg(501)->Arg(1001)->Arg(2001)->Unit(benchmark::kMillisecond)->Repetitions(5)
    ->ReportAggregatesOnly(true);

// The same drives on the DEM's triangles indexed as a mesh (what a DEM was
// before it was kept as a grid).
void BM_DriveDemAsMesh(benchmark::State& state) { drive(state, true); }
BENCHMARK(BM_DriveDemAsMesh)->Arg(251)->Arg(2001)->Unit(benchmark::kMillisecond)->Repetitions(5)
    ->ReportAggregatesOnly(true);

}  // namespace

BENCHMARK_MAIN();
