// Plots through PLplot (render/plot.hpp): a PNG of the requested size, ink
// where a line was drawn and paper where none was, every awkward input (NaN,
// empty, constant, single point, huge ranges, non-ASCII and '#' labels) gives
// a picture or a clear error, and PLplot's global state survives errors,
// repeated calls and threads, silently, without a display or HOME.
#include "render/plot.hpp"

#include <gtest/gtest.h>
#include <stb_image.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <thread>
#include <unistd.h>

using namespace traverse;

namespace {

std::string tmp_png(const std::string& name) {
    const auto dir = std::filesystem::temp_directory_path() / ("traverse_plot_test_" + std::to_string(getpid()));
    std::filesystem::create_directories(dir);
    return (dir / (name + ".png")).string();
}

struct Picture {
    int w = 0, h = 0;
    std::vector<unsigned char> rgb;
    bool ink(int x, int y) const {  // clearly not white paper
        const unsigned char* p = &rgb[(size_t(y) * w + x) * 3];
        return std::min({p[0], p[1], p[2]}) < 200;
    }
    bool reddish(int x, int y) const {
        const unsigned char* p = &rgb[(size_t(y) * w + x) * 3];
        return p[0] > 150 && p[1] < 110 && p[2] < 110;
    }
    // Any pixel matching `pred` in the rectangle?
    template <typename P>
    int count(int x0, int y0, int x1, int y1, P pred) const {
        int n = 0;
        for (int y = std::max(0, y0); y < std::min(h, y1); ++y)
            for (int x = std::max(0, x0); x < std::min(w, x1); ++x) n += pred(x, y);
        return n;
    }
};

Picture load(const std::string& path) {
    Picture p;
    int ch = 0;
    unsigned char* d = stbi_load(path.c_str(), &p.w, &p.h, &ch, 3);
    if (!d) return p;
    p.rgb.assign(d, d + size_t(p.w) * p.h * 3);
    stbi_image_free(d);
    return p;
}

bool is_png(const std::string& path) {
    std::ifstream f(path, std::ios::binary);
    char sig[8] = {};
    f.read(sig, 8);
    return f.gcount() == 8 && std::string(sig, 8) == std::string("\x89PNG\r\n\x1a\n", 8);
}

const Rgba kRed{0.9f, 0.1f, 0.1f, 1.0f};

PlotSeries line(std::vector<double> x, std::vector<double> y, Rgba c = kRed) {
    PlotSeries s;
    s.label = "series";
    s.x = std::move(x);
    s.y = std::move(y);
    s.colour = c;
    s.width = 2.0;
    return s;
}

// A panel with y in [0, 1] and a horizontal red line at y = 0.8 over x in [0, 10].
PlotPanel panel_with_line() {
    PlotPanel p;
    p.title = "position error";
    p.x_label = "time, s";
    p.y_label = "error, m";
    p.series.push_back(line({0, 5, 10}, {0.8, 0.8, 0.8}));
    p.y_min = 0.0;
    p.y_max = 1.0;
    p.grid = false;
    p.legend = false;
    return p;
}

}  // namespace

TEST(Plot, WritesAPngOfTheRequestedSizeWithInkOnlyWhereTheLineIs) {
    PlotPage page;
    page.title = "run 12";
    page.width_px = 900;
    page.height_px = 600;
    page.panels.push_back(panel_with_line());
    const std::string path = tmp_png("line");
    ASSERT_EQ(write_plot_png(path, page), "");
    ASSERT_TRUE(is_png(path));
    const Picture pic = load(path);
    ASSERT_EQ(pic.w, 900);
    ASSERT_EQ(pic.h, 600);
    const auto area = plot_area_px(page, 0);
    ASSERT_TRUE(area);
    const int row = int(std::lround(area->y0 + 0.2 * (area->y1 - area->y0)));  // y = 0.8
    // Red along the line's row, at every tenth of the width ...
    for (int k = 1; k < 10; ++k) {
        const int x = area->x0 + (area->x1 - area->x0) * k / 10;
        EXPECT_GT(pic.count(x - 1, row - 3, x + 2, row + 4, [&](int a, int b) { return pic.reddish(a, b); }), 0)
            << "x " << x;
    }
    // ... and white paper in the lower half of the plot area, where nothing was drawn.
    const int inset = 12;
    EXPECT_EQ(pic.count(area->x0 + inset, area->y0 + (area->y1 - area->y0) / 2, area->x1 - inset, area->y1 - inset,
                        [&](int a, int b) { return pic.ink(a, b); }),
              0);
    // Axes and labels are drawn (ink outside the plot area).
    EXPECT_GT(pic.count(0, area->y1, pic.w, pic.h, [&](int a, int b) { return pic.ink(a, b); }), 200);
    EXPECT_GT(pic.count(0, 0, pic.w, area->y0, [&](int a, int b) { return pic.ink(a, b); }), 100);  // titles
}

TEST(Plot, PanelsFillTheGridRowByRow) {
    PlotPage page;
    page.columns = 2;
    page.rows = 2;
    page.width_px = 1000;
    page.height_px = 700;
    for (int i = 0; i < 4; ++i) {
        PlotPanel p = panel_with_line();
        if (i != 2) p.series.clear();  // only the bottom-left panel has a line
        page.panels.push_back(p);
    }
    const std::string path = tmp_png("grid");
    ASSERT_EQ(write_plot_png(path, page), "");
    const Picture pic = load(path);
    ASSERT_EQ(pic.w, 1000);
    for (int i = 0; i < 4; ++i) {
        const auto a = plot_area_px(page, i);
        ASSERT_TRUE(a);
        EXPECT_EQ(a->x0 < 500, i % 2 == 0) << i;
        EXPECT_EQ(a->y0 < 350, i < 2) << i;
        const int reds = pic.count(a->x0, a->y0, a->x1, a->y1, [&](int x, int y) { return pic.reddish(x, y); });
        if (i == 2) EXPECT_GT(reds, 100);
        else EXPECT_EQ(reds, 0) << i;
    }
}

TEST(Plot, AwkwardDataGivesAPictureNeverACrash) {
    const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
    std::vector<PlotPanel> cases;
    PlotPanel p;
    p.title = "empty series";
    p.series.push_back(line({}, {}));
    cases.push_back(p);
    p = {};
    p.title = "all NaN";
    p.series.push_back(line({nan, nan}, {nan, nan}));
    cases.push_back(p);
    p = {};
    p.title = "NaN gaps and infinities";
    p.series.push_back(line({0, 1, 2, 3, 4, 5}, {1, nan, 3, inf, 2, -inf}));
    cases.push_back(p);
    p = {};
    p.title = "a single point";
    p.series.push_back(line({3}, {7}));
    cases.push_back(p);
    p = {};
    p.title = "constant";
    p.series.push_back(line({0, 1, 2}, {-4400, -4400, -4400}));
    p.series.push_back(line({0, 0, 0}, {1, 2, 3}));  // constant x
    cases.push_back(p);
    p = {};
    p.title = "huge range";
    p.series.push_back(line({0, 1, 2, 3}, {-1e250, 1e-9, 1e250, 1e305}));
    cases.push_back(p);
    p = {};
    p.title = "mismatched sizes";
    p.series.push_back(line({0, 1, 2, 3}, {1, 2}));
    cases.push_back(p);
    p = {};
    p.title = "Δ yaw (°) #1 ## µm — naïve \x01 bad\xff utf8";
    p.x_label = "#";
    p.series.push_back(line({0, 1}, {0, 1}));
    p.series.back().label = "σ # measured";
    p.series.back().style = PlotSeries::Style::LinePoints;
    p.vlines = {{0.5, "cmd #2 → TURN"}, {nan, "nan"}, {99.0, "outside"}};
    cases.push_back(p);
    for (size_t i = 0; i < cases.size(); ++i) {
        PlotPage page;
        page.width_px = 640;
        page.height_px = 400;
        page.panels = {cases[i]};
        const std::string path = tmp_png("awkward" + std::to_string(i));
        EXPECT_EQ(write_plot_png(path, page), "") << cases[i].title;
        const Picture pic = load(path);
        EXPECT_EQ(pic.w, 640) << cases[i].title;
        EXPECT_EQ(pic.h, 400) << cases[i].title;
    }
    // The single point is visible (a marker, though the style is a line).
    PlotPage page;
    page.width_px = 640;
    page.height_px = 400;
    page.panels = {cases[3]};
    const std::string path = tmp_png("single");
    ASSERT_EQ(write_plot_png(path, page), "");
    const Picture pic = load(path);
    const auto a = plot_area_px(page, 0);
    EXPECT_GT(pic.count(a->x0, a->y0, a->x1, a->y1, [&](int x, int y) { return pic.reddish(x, y); }), 4);
}

TEST(Plot, BarChartOfTheErrorAfterEachStep) {
    PlotPanel p;
    p.title = "error after each step";
    p.y_label = "RMS position error, m";
    p.bars.labels = {"no slip", "+ downslope_slide", "+ custom yaw_rate", "+ wheel_slip #2"};
    p.bars.values = {1.20, 0.45, 0.12, std::numeric_limits<double>::quiet_NaN()};
    p.bars.colour = kRed;
    PlotPage page;
    page.width_px = 800;
    page.height_px = 500;
    page.panels = {p};
    const std::string path = tmp_png("bars");
    ASSERT_EQ(write_plot_png(path, page), "");
    const Picture pic = load(path);
    const auto a = plot_area_px(page, 0);
    ASSERT_TRUE(a);
    // Bar i is centred at x = i over [-0.6, n - 0.4]; each finite bar is red halfway up its height.
    const double x_lo = -0.6, x_hi = 3.6;
    for (int i = 0; i < 4; ++i) {
        const int x = int(a->x0 + (i - x_lo) / (x_hi - x_lo) * (a->x1 - a->x0));
        const int just_above_axis = a->y1 - 4;
        const bool red = pic.count(x - 2, just_above_axis - 2, x + 3, just_above_axis,
                                   [&](int xx, int yy) { return pic.reddish(xx, yy); }) > 0;
        EXPECT_EQ(red, i < 3) << "bar " << i;
    }
}

TEST(Plot, BadPagesAreErrorsAndTheNextPlotStillWorks) {
    PlotPage page;
    page.panels = {panel_with_line(), panel_with_line()};  // two panels on a 1x1 page
    EXPECT_NE(write_plot_png(tmp_png("bad1"), page).find("do not fit"), std::string::npos);
    page.panels = {panel_with_line()};
    page.panels[0].y_min = 2.0;
    EXPECT_NE(write_plot_png(tmp_png("bad2"), page).find("y_min"), std::string::npos);
    page.panels[0].y_min = 0.0;
    page.width_px = 10;
    EXPECT_NE(write_plot_png(tmp_png("bad3"), page).find("size"), std::string::npos);
    page.width_px = 800;
    const std::string unwritable = write_plot_png("/nonexistent-dir/x/plot.png", page);
    EXPECT_NE(unwritable.find("/nonexistent-dir/x/plot.png"), std::string::npos);
    EXPECT_NE(unwritable.find("cannot write"), std::string::npos);
    EXPECT_FALSE(write_plot_png("", page).empty());
    // PLplot's state is intact after the errors.
    const std::string path = tmp_png("after-errors");
    EXPECT_EQ(write_plot_png(path, page), "");
    EXPECT_EQ(load(path).w, 800);
}

TEST(Plot, SilentWithoutDisplayOrHomeRepeatedAndFromThreads) {
    const char* home = std::getenv("HOME");
    const std::string saved_home = home ? home : "";
    unsetenv("HOME");
    unsetenv("DISPLAY");
    // Capture what PLplot, cairo or fontconfig print on the process's stdout and stderr.
    const std::string log = tmp_png("stdio") + ".txt";
    std::fflush(stdout);
    std::fflush(stderr);
    const int out = dup(1), err = dup(2);
    std::FILE* sink = std::fopen(log.c_str(), "w");
    ASSERT_NE(sink, nullptr);
    dup2(fileno(sink), 1);
    dup2(fileno(sink), 2);
    PlotPage page;
    page.width_px = 500;
    page.height_px = 300;
    page.panels = {panel_with_line()};
    page.panels[0].legend = true;
    page.panels[0].grid = true;
    // Bars that are all zero (a model with no error at all): no "invalid window" warning either.
    PlotPanel zero;
    zero.bars.labels = {"no slip", "+ wheel_slip"};
    zero.bars.values = {0.0, 0.0};
    page.panels.push_back(zero);
    page.columns = 2;
    std::vector<std::string> results;
    for (int i = 0; i < 12; ++i) results.push_back(write_plot_png(tmp_png("repeat" + std::to_string(i)), page));
    std::vector<std::string> threaded(4);
    std::vector<std::thread> threads;
    for (int t = 0; t < 4; ++t)
        threads.emplace_back([&, t] { threaded[t] = write_plot_png(tmp_png("thread" + std::to_string(t)), page); });
    for (std::thread& th : threads) th.join();
    std::fflush(stdout);
    std::fflush(stderr);
    dup2(out, 1);
    dup2(err, 2);
    close(out);
    close(err);
    std::fclose(sink);
    if (!saved_home.empty()) setenv("HOME", saved_home.c_str(), 1);
    for (const std::string& r : results) EXPECT_EQ(r, "");
    for (const std::string& r : threaded) EXPECT_EQ(r, "");
    for (int t = 0; t < 4; ++t) EXPECT_EQ(load(tmp_png("thread" + std::to_string(t))).w, 500);
    std::ifstream f(log);
    const std::string printed((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    EXPECT_EQ(printed, "");
}
