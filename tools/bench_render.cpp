// Benchmarks of the off-screen renderer (issue 4 targets, llvmpipe, 2 cores):
//  - a complete 1920x1080 snapshot of a 1M-triangle terrain with rover, ghosts,
//    tracks, keep-out zones, labels, legend and 4x MSAA, terrain already
//    loaded: scene build + upload + draw + read back                (target <= 0.5 s)
//  - the same with the terrain already on the GPU (an editor redraw)
//  - the PNG encode of that image
// `traverse render` end to end is timed by tools/bench-render (a shell loop).
// Results and command lines: tests/bench/README.md, "Rendering".
#include "../tests/render_scenario.hpp"

#include "render/offscreen.hpp"

#include <benchmark/benchmark.h>

#include <cmath>
#include <filesystem>

using namespace traverse;
using namespace traverse::render_test;

namespace {

// The same 1M-triangle rolling terrain as bench_kinematics: 708 x 708 cells x 2 over 141 m.
const Fixture& million() {
    static const Fixture f([] {
        const int n = 708;
        const double cell = 0.2;
        return build_or_die(grid_mesh(-n * cell / 2, -n * cell / 2, n, n, cell, [](double x, double y) {
            return 0.8 * std::sin(0.05 * x) * std::cos(0.04 * y) + 0.05 * std::sin(1.7 * x + 0.3) * std::sin(1.3 * y) +
                   0.02 * std::sin(5.1 * x) * std::cos(4.3 * y + 1.0);
        }));
    }());
    return f;
}

struct Gl {
    std::unique_ptr<OffscreenContext> ctx;
    GlRenderer renderer;
    Gl() {
        std::string err;
        ctx = OffscreenContext::create(1920, 1080, &err);
        if (!ctx || !renderer.init(&err)) std::fprintf(stderr, "bench_render: %s\n", err.c_str());
    }
};

SceneOptions oblique_1080p() {
    SceneOptions so;
    so.view = ViewKind::Oblique;
    so.width_px = 1920;
    so.height_px = 1080;
    so.title = "bench: 1M triangles";
    return so;
}

void BM_Snapshot1M_1080p(benchmark::State& state) {
    const Fixture& f = million();
    Gl gl;
    const RenderOptions ro{1920, 1080, 4};
    std::string err;
    for (auto _ : state) {
        // A fresh scene each time: new revisions, so the terrain is rebuilt and re-uploaded.
        const Scene sc = f.scene(oblique_1080p());
        Image img = render_image(gl.renderer, sc, ro, &err);
        benchmark::DoNotOptimize(img.rgba.data());
    }
    state.counters["triangles"] = double(f.terrain.triangle_count());
}
BENCHMARK(BM_Snapshot1M_1080p)->Unit(benchmark::kMillisecond)->Iterations(5)->Repetitions(3)
    ->ReportAggregatesOnly(true);

void BM_Redraw1M_1080p(benchmark::State& state) {
    const Fixture& f = million();
    Gl gl;
    const Scene sc = f.scene(oblique_1080p());
    const RenderOptions ro{1920, 1080, 4};
    std::string err;
    render_image(gl.renderer, sc, ro, &err);  // upload once
    for (auto _ : state) {
        Image img = render_image(gl.renderer, sc, ro, &err);
        benchmark::DoNotOptimize(img.rgba.data());
    }
}
BENCHMARK(BM_Redraw1M_1080p)->Unit(benchmark::kMillisecond)->Iterations(5)->Repetitions(3)
    ->ReportAggregatesOnly(true);

void BM_PngWrite_1080p(benchmark::State& state) {
    const Fixture& f = million();
    Gl gl;
    std::string err;
    const Image img = render_image(gl.renderer, f.scene(oblique_1080p()), {1920, 1080, 4}, &err);
    const std::string path = (std::filesystem::temp_directory_path() / "bench_render.png").string();
    for (auto _ : state) benchmark::DoNotOptimize(write_png(path, img));
}
BENCHMARK(BM_PngWrite_1080p)->Unit(benchmark::kMillisecond)->Iterations(3)->Repetitions(3)
    ->ReportAggregatesOnly(true);

}  // namespace

BENCHMARK_MAIN();
