// Editor benchmarks (issue 12), headless (OSMesa/llvmpipe), 1280x720 frames
// on a 1M-triangle DEM (709 x 709 heights, 0.2 m cells, gentle hills) with a
// 30 m sequence of ten commands:
//  - open the scenario to its first frame            (target <= 2 s)
//  - edit command 5 of 10, re-rehearse from it, redraw the frame (target <= 50 ms)
//  - orbit the camera one step and redraw (no re-rehearsal; >= 20 frames/s = 50 ms)
// Counters: where the time goes (rehearsal, scene build, GL draw, the whole frame).
//   build/tools/bench_editor --benchmark_report_aggregates_only=true
#include "app/editor/gui.hpp"
#include "app/editor/session.hpp"
#include "assets/dem_write.hpp"

#include <benchmark/benchmark.h>

#include <cmath>
#include <filesystem>
#include <fstream>

using namespace traverse;
using namespace traverse::editor;

namespace {

struct World1M {
    std::string scenario;
    World1M() {
        const auto dir = std::filesystem::temp_directory_path() / "traverse_bench_editor";
        std::filesystem::create_directories(dir);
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
        if (!write_dem((dir / "site").string(), g, &err)) std::abort();
        // 30 m: five 6 m arcs with four turns between them.
        std::ofstream(dir / "drive.seq") << "ARC length=6\nTURN by=20\nARC length=6 radius=12\nTURN by=-30\nARC length=6\n"
                                            "TURN by=15\nARC length=6 radius=-15\nTURN by=10\nARC length=6\nTURN by=-5\n";
        std::ofstream(dir / "scenario.json") << R"({"terrain": "site.dem.json", "rover": "mer",
            "start": {"x": -10, "y": -5, "yaw_deg": 10}, "sequence": "drive.seq"})";
        scenario = (dir / "scenario.json").string();
    }
};

const World1M& world() {
    static const World1M w;
    return w;
}

struct Gl {
    std::unique_ptr<OffscreenContext> ctx;
    EditorGui gui;
    Gl() {
        std::string err;
        ctx = OffscreenContext::create(64, 64, &err);
        if (!ctx || !gui.init(&err)) std::abort();
    }
};

Gl& gl() {
    static Gl g;
    return g;
}

void report(benchmark::State& state, Session& s, EditorGui& gui) {
    state.counters["rehearsal_ms"] = s.result() ? 1000.0 * s.result()->wall_s : 0.0;
    state.counters["scene_ms"] = gui.state().last_scene_ms;
    state.counters["draw_ms"] = gui.state().last_draw_ms;
    state.counters["frame_ms"] = gui.state().last_frame_ms;
    state.counters["ui_ms"] = gui.state().last_ui_ms;
    state.counters["readback_ms"] = gui.state().last_readback_ms;
}

void BM_EditorOpenToFirstFrame(benchmark::State& state) {
    Gl& g = gl();
    const std::string path = world().scenario;
    Image img;
    for (auto _ : state) {
        Session s;
        Action a;
        a.kind = Action::Kind::Open;
        a.path = path;
        if (!s.apply(a).ok) {
            state.SkipWithError("open failed");
            break;
        }
        s.wait();
        g.gui.frame(s, 1280, 720, 0.0, &img);
        report(state, s, g.gui);
    }
}
BENCHMARK(BM_EditorOpenToFirstFrame)->Unit(benchmark::kMillisecond)->Repetitions(3)->Iterations(1)->UseRealTime();

Session& opened() {
    static Session s;
    static bool once = [] {
        Action a;
        a.kind = Action::Kind::Open;
        a.path = world().scenario;
        if (!s.apply(a).ok) std::abort();
        s.wait();
        Image img;
        gl().gui.frame(s, 1280, 720, 0.0, &img);  // the terrain and its LOD are built here
        return true;
    }();
    (void)once;
    return s;
}

void BM_EditorEditMidSequence(benchmark::State& state) {
    Session& s = opened();
    Gl& g = gl();
    Image img;
    int k = 0;
    for (auto _ : state) {
        Action a;
        a.kind = Action::Kind::Edit;
        a.index = 5;
        a.params = {{"length", (++k % 2) ? "6.1" : "6"}};
        s.apply(a);
        s.wait();
        g.gui.frame(s, 1280, 720, 0.0, &img);
        report(state, s, g.gui);
    }
    state.counters["rehearsed_from_command"] = s.result() ? s.result()->rigid_from + 1 : 0;
}
BENCHMARK(BM_EditorEditMidSequence)->Unit(benchmark::kMillisecond)->Repetitions(5)->UseRealTime();

void BM_EditorOrbitFrame(benchmark::State& state) {
    Session& s = opened();
    Gl& g = gl();
    Image img;
    double az = 0.0;
    for (auto _ : state) {
        az += 0.05;
        Action a;
        a.kind = Action::Kind::Camera;
        a.target_m = Vec3(0, 0, 0);
        a.eye_m = Vec3(30 * std::cos(az), 30 * std::sin(az), 20);
        a.value = 40;
        s.apply(a);
        g.gui.frame(s, 1280, 720, 0.0, &img);
        report(state, s, g.gui);
    }
}
BENCHMARK(BM_EditorOrbitFrame)->Unit(benchmark::kMillisecond)->Repetitions(5)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
