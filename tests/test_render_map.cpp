// What a driver needs to read a map, checked in the scene (no GL): a labelled
// site-frame grid at round spacing, contour lines at the right heights (also
// far from the origin, and at bounded cost on huge terrains), the start
// marked, keep-out zones named, a colour bar exactly when colour carries a
// value, the stop reason written out, and measured paths whose whiskers run
// measured -> model and whose visual-odometry outliers do not move the camera.
#include "render_scenario.hpp"

#include "assets/terrain_io.hpp"
#include "render/offscreen.hpp"
#include "sim/settle.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <cstdlib>

using namespace traverse;
using namespace traverse::render_test;
namespace fs = std::filesystem;

namespace {

const SceneLabel* find_label(const Scene& s, const std::string& kind) {
    for (const SceneLabel& l : s.labels)
        if (l.kind == kind) return &l;
    return nullptr;
}

int count_lines(const Scene& s, const std::string& name) {
    int n = 0;
    for (const ScenePolyline& p : s.polylines) n += p.name == name;
    return n;
}

bool inside(const Ring& r, const Vec2& p) {
    bool in = false;
    for (size_t i = 0, j = r.size() - 1; i < r.size(); j = i++)
        if ((r[i].y() > p.y()) != (r[j].y() > p.y()) &&
            p.x() < (r[j].x() - r[i].x()) * (p.y() - r[i].y()) / (r[j].y() - r[i].y()) + r[i].x())
            in = !in;
    return in;
}

// A measured path: the rehearsal's centre every 20 samples, shifted by a known error.
MeasuredPath measured_from(const Rehearsal& r, const Vec3& error_m) {
    MeasuredPath m;
    for (size_t i = 0; i < r.samples.size(); i += 20) {
        const Vec3 model = p_site_rover(r.samples[i].state);
        m.points_m.push_back(model + error_m * (double(i) / r.samples.size()));
        m.model_m.push_back(model);
        m.command.push_back(r.samples[i].command);
        m.progress.push_back(r.samples[i].progress);
    }
    return m;
}

Scene scene_with(const Fixture& f, const MeasuredPath* mp, SceneOptions so = {}) {
    SceneInputs in;
    in.terrain = &f.terrain;
    in.rover = &f.rover;
    in.keepout = &f.zones;
    in.drives.push_back({&f.rehearsal, "no slip"});
    in.measured = mp;
    return build_scene(in, so);
}

}  // namespace

TEST(RenderMap, NiceSpacings) {
    // Grid: the smallest 1-2-5 step giving at most 10 lines across.
    EXPECT_EQ(nice_grid_spacing_m(40.0), 5.0);
    EXPECT_EQ(nice_grid_spacing_m(12.0), 2.0);
    EXPECT_EQ(nice_grid_spacing_m(100.0), 10.0);
    EXPECT_NEAR(nice_grid_spacing_m(0.7), 0.1, 1e-12);
    // Contours: 10 to 20 lines over any relief.
    for (double relief : {0.3, 1.0, 1.7, 4.4, 13.0, 37.0, 120.0, 999.0}) {
        const double i = nice_contour_interval_m(relief);
        EXPECT_GE(relief / i, 10.0 - 1e-9) << relief;
        EXPECT_LE(relief / i, 20.0 + 1e-9) << relief;
    }
    EXPECT_EQ(nice_contour_interval_m(10.0), 0.5);
    EXPECT_EQ(nice_contour_interval_m(45.0), 2.5);
}

TEST(RenderMap, TopViewGridIsLabelledWithTheSiteCoordinatesAlongTheEdges) {
    const Fixture& f = hills_fixture();
    SceneOptions so;
    so.width_px = 1600;
    so.height_px = 900;
    const Scene s = f.scene(so);
    const float aspect = 1600.0f / 900.0f;
    // The visible extent, from the orthographic camera.
    const Vec3 c = s.origin_m + s.camera.target.cast<double>();
    const double hh = s.camera.ortho_half_height_m, hw = hh * aspect;
    const double spacing = nice_grid_spacing_m(2 * hw);
    EXPECT_EQ(s.grid_spacing_m, spacing);
    int expected_x = 0, expected_y = 0;
    for (int axis = 0; axis < 2; ++axis) {
        const double lo = axis == 0 ? c.x() - hw : c.y() - hh, hi = axis == 0 ? c.x() + hw : c.y() + hh;
        for (long k = long(std::ceil(lo / spacing)); k * spacing <= hi; ++k) {
            const double v = k * spacing;
            const auto n = project_ndc(s.camera, aspect, (Vec3(v, v, c.z()) - s.origin_m).cast<float>());
            const float along = axis == 0 ? n->x() : n->y();
            if (std::abs(along) >= 0.97f) continue;  // too close to a corner to label
            char text[32];
            std::snprintf(text, sizeof text, "%s %g", axis == 0 ? "x" : "y", v);
            bool found = false;
            for (const SceneScreenLabel& l : s.screen_labels)
                if (l.text == text) {
                    found = true;
                    // x numbers on the bottom edge under their line, y numbers on the left edge.
                    if (axis == 0) {
                        EXPECT_NEAR(l.ndc_x, along, 1e-4) << text;
                        EXPECT_EQ(l.ndc_y, -1.0f);
                    } else {
                        EXPECT_NEAR(l.ndc_y, along, 1e-4) << text;
                        EXPECT_EQ(l.ndc_x, -1.0f);
                    }
                }
            EXPECT_TRUE(found) << text;
            (axis == 0 ? expected_x : expected_y)++;
        }
    }
    EXPECT_GE(expected_x, 4);
    EXPECT_GE(expected_y, 2);
    EXPECT_EQ(int(s.screen_labels.size()), expected_x + expected_y);
    // The grid lines themselves: one per label at least, draped 1 cm above the ground.
    EXPECT_GE(count_lines(s, "grid x"), expected_x);
    for (const ScenePolyline& p : s.polylines)
        if (p.name == "grid x")
            for (const Vec3f& q : p.points) {
                const Vec3 w = s.origin_m + q.cast<double>();
                EXPECT_NEAR(std::fmod(std::abs(w.x()) + 1e-6, spacing), 0.0, 1e-4);
                EXPECT_NEAR(w.z(), *f.terrain.height_at(w.x(), w.y()) + 0.01, 1e-3);
            }
}

TEST(RenderMap, GridAndContoursCanBeTurnedOff) {
    SceneOptions so;
    so.grid = false;
    so.contours = false;
    const Scene s = hills_fixture().scene(so);
    EXPECT_EQ(s.grid_spacing_m, 0.0);
    EXPECT_EQ(s.contour_interval_m, 0.0);
    EXPECT_TRUE(s.screen_labels.empty());
    EXPECT_EQ(count_lines(s, "contour") + count_lines(s, "index contour") + count_lines(s, "grid x"), 0);
}

// Flat ground lying exactly on a contour level (z = 0, as most synthetic and
// many real floors do) has no crossings: every contour belongs to the rock
// on it. Rounding of the interpolated heights (+-1e-17) drew hundreds of
// little loops labelled 0.000 over the whole floor.
TEST(RenderMap, FlatGroundOnAContourLevelHasNoContours) {
    // As a user's tool writes it: an OBJ, 2 cm cells, "%.4f", a 45 cm block.
    const fs::path dir = fs::temp_directory_path() / ("traverse_flat_contours_" + std::to_string(::getpid()));
    fs::create_directories(dir);
    const int n = 151;  // 3 m square
    {
        std::ofstream o(dir / "rockmid.obj");
        char buf[96];
        for (int j = 0; j < n; ++j)
            for (int i = 0; i < n; ++i) {
                const double x = -1.5 + 0.02 * i, y = -1.5 + 0.02 * j;
                std::snprintf(buf, sizeof buf, "v %.4f %.4f %.4f\n", x, y, std::abs(x) < 0.2 && std::abs(y) < 0.2 ? 0.45 : 0.0);
                o << buf;
            }
        for (int j = 0; j + 1 < n; ++j)
            for (int i = 0; i + 1 < n; ++i) {
                const int a = j * n + i + 1, b = a + 1, c = a + n + 1, d = a + n;
                o << "f " << a << ' ' << b << ' ' << c << "\nf " << a << ' ' << c << ' ' << d << "\n";
            }
    }
    TerrainCacheOptions no_cache;
    no_cache.enabled = false;
    const Loaded<Terrain> t = load_terrain((dir / "rockmid.obj").string(), {}, no_cache);
    fs::remove_all(dir);
    ASSERT_TRUE(t.ok());
    const Contours c = terrain_contours(*t.value, Vec2(-1.5, -1.5), Vec2(1.5, 1.5), 400);
    ASSERT_GT(c.interval_m, 0.0);
    ASSERT_FALSE(c.lines.empty());
    for (const ContourLine& l : c.lines)
        for (const Vec3& p : l.points_m) {
            EXPECT_LT(std::abs(p.x()), 0.25) << "a contour at (" << p.x() << ", " << p.y() << ") off the block";
            EXPECT_LT(std::abs(p.y()), 0.25) << "a contour at (" << p.x() << ", " << p.y() << ") off the block";
        }
}

TEST(RenderMap, ContoursOfATiltedPlaneAreStraightAtTheRightHeightsAndSpacing) {
    // z = 0.3 * (x cos a + y sin a) + 0.123, a plane rising 0.3 m per metre towards heading a.
    const double slope = 0.3, a = deg_to_rad(35.0), offset = 0.123;
    const Terrain t = build_or_die(grid_mesh(-10, -10, 40, 40, 0.5, [&](double x, double y) {
        return slope * (x * std::cos(a) + y * std::sin(a)) + offset;
    }));
    const Contours c = terrain_contours(t, Vec2(-8, -6), Vec2(8, 6), 200);
    ASSERT_GT(c.interval_m, 0.0);
    const double relief = c.max_m - c.min_m;
    EXPECT_NEAR(relief, slope * (16 * std::cos(a) + 12 * std::sin(a)), 0.02);
    EXPECT_EQ(c.interval_m, nice_contour_interval_m(relief));
    const Vec2 uphill(std::cos(a), std::sin(a));
    std::vector<double> heights;
    for (const ContourLine& l : c.lines) {
        ASSERT_GE(l.points_m.size(), 2u);
        EXPECT_NEAR(std::remainder(l.height_m, c.interval_m), 0.0, 1e-9);
        EXPECT_EQ(l.index, std::abs(std::remainder(l.height_m, 5 * c.interval_m)) < 1e-9);
        // Every point lies on the plane's level line: its distance along the
        // uphill direction is (height - offset) / slope, and it is at that height.
        for (const Vec3& p : l.points_m) {
            EXPECT_NEAR(p.z(), l.height_m, 1e-12);
            EXPECT_NEAR(p.head<2>().dot(uphill), (l.height_m - offset) / slope, 1e-6);
        }
        heights.push_back(l.height_m);
    }
    // One straight line per level, 10 to 20 levels, consecutive ones one interval
    // apart in height (so interval / slope apart on the ground).
    std::sort(heights.begin(), heights.end());
    EXPECT_GE(heights.size(), 10u);
    EXPECT_LE(heights.size(), 21u);
    for (size_t i = 1; i < heights.size(); ++i) EXPECT_NEAR(heights[i] - heights[i - 1], c.interval_m, 1e-9);
}

TEST(RenderMap, ContoursFarFromTheOriginLabelTheRealHeights) {
    // A Gale-crater-like DEM patch: UTM-sized x-y, heights about -4,400 m.
    const double x0 = 8142400.0, y0 = -276800.0;
    const Terrain t = build_or_die(grid_mesh(x0, y0, 60, 60, 0.5, [&](double x, double y) {
        return -4400.0 + 0.08 * (x - x0) + 1.5 * std::sin(0.2 * (y - y0));
    }));
    SceneInputs in;
    in.terrain = &t;
    RoverModel rover = builtin_mer();
    in.rover = &rover;
    const Rehearsal r = rehearse(rover, t, drive(), {x0 + 10, y0 + 12, 0.3});
    in.drives.push_back({&r, "no slip"});
    const Scene s = build_scene(in, {});
    ASSERT_GT(s.contour_interval_m, 0.0);
    int labels = 0;
    for (const SceneLabel& l : s.labels) {
        if (l.kind != "contour") continue;
        ++labels;
        const double h = std::atof(l.text.c_str());
        EXPECT_GT(h, -4420.0) << l.text;
        EXPECT_LT(h, -4390.0) << l.text;
        EXPECT_NEAR(std::remainder(h, 5 * s.contour_interval_m), 0.0, 1e-6) << l.text;
        // The label sits on the ground at that height.
        const Vec3 p = s.origin_m + l.anchor.cast<double>();
        EXPECT_NEAR(*t.height_at(p.x(), p.y()), h, 0.05) << l.text;
    }
    EXPECT_GE(labels, 1);
}

TEST(RenderMap, ContourCostIsBoundedOnAHugeTerrain) {
    // 1000 x 500 cells = 1M triangles: the samples stay at the requested bound.
    const Terrain t = build_or_die(grid_mesh(-500, -250, 1000, 500, 1.0, [](double x, double y) {
        return 3.0 * std::sin(0.05 * x) * std::cos(0.07 * y);
    }));
    ASSERT_EQ(t.triangle_count(), 1000000u);
    const auto t0 = std::chrono::steady_clock::now();
    const Contours c = terrain_contours(t, Vec2(-400, -200), Vec2(400, 200), 320);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    EXPECT_LE(c.samples_x, 320);
    EXPECT_LE(c.samples_y, 320);
    EXPECT_GT(c.lines.size(), 10u);
    RecordProperty("contour_seconds", std::to_string(s));  // a cost record, not a pass/fail
}

TEST(RenderMap, TheStartIsMarkedAndLabelled) {
    const Fixture& f = hills_fixture();
    const Scene s = f.scene({});
    const ScenePolyline* ring = nullptr;
    for (const ScenePolyline& p : s.polylines)
        if (p.name == "start") ring = &p;
    ASSERT_NE(ring, nullptr);
    EXPECT_TRUE(ring->closed);
    // A ring round the start pose.
    const Vec2 start(f.rehearsal.samples.front().state.pose.x_m, f.rehearsal.samples.front().state.pose.y_m);
    Vec2 mean(0, 0);
    for (const Vec3f& q : ring->points) mean += (s.origin_m + q.cast<double>()).head<2>();
    mean /= double(ring->points.size());
    EXPECT_LT((mean - start).norm(), 0.02);
    const SceneLabel* l = find_label(s, "start");
    ASSERT_NE(l, nullptr);
    EXPECT_EQ(l->text, "start");
    // The tag is pushed off the ring, away from the direction of travel (+x here, yaw 0).
    EXPECT_LT(l->offset_px.x(), -20.0f);
    bool in_legend = false;
    for (const LegendEntry& e : s.legend) in_legend = in_legend || e.text == "start";
    EXPECT_TRUE(in_legend);
}

TEST(RenderMap, KeepOutZonesAreNamedInsideTheirOutline) {
    const Fixture& f = hills_fixture();
    const Scene s = f.scene({});
    const SceneLabel* l = find_label(s, "zone");
    ASSERT_NE(l, nullptr);
    EXPECT_EQ(l->text, "rock field");
    EXPECT_EQ(l->style, SceneLabel::Style::Halo);
    EXPECT_TRUE(inside(f.zones[0].parts[0].outer, (s.origin_m + l->anchor.cast<double>()).head<2>()));
    SceneOptions so;
    so.labels = false;
    EXPECT_EQ(find_label(f.scene(so), "zone"), nullptr);
}

TEST(RenderMap, AColourBarExactlyWhenColourCarriesAValue) {
    const Fixture& f = hills_fixture();
    EXPECT_TRUE(f.scene({}).colour_bars.empty());  // shaded: colour is light, not a value
    SceneOptions so;
    so.colouring = TerrainColouring::Material;
    EXPECT_TRUE(f.scene(so).colour_bars.empty());  // categories have a legend, not a scale
    so.colouring = TerrainColouring::Slope;
    const Scene slope = f.scene(so);
    ASSERT_EQ(slope.colour_bars.size(), 1u);
    const SceneColourBar& b = slope.colour_bars[0];
    EXPECT_EQ(b.title, "slope, degrees");
    EXPECT_EQ(b.value_min, 0.0);
    EXPECT_EQ(b.value_max, so.slope_red_deg);
    EXPECT_TRUE(b.open_top);
    ASSERT_GE(b.ticks.size(), 3u);
    EXPECT_EQ(b.ticks.front(), 0.0);
    EXPECT_NEAR(b.ticks.back(), so.slope_red_deg, 1e-9);
    // The bar's colours are the terrain's: the end colour is the colour of a slope at the limit.
    const Terrain steep = build_or_die(tilted_plane(deg_to_rad(so.slope_red_deg + 5), 0.3, 3.0, 0.5));
    const uint32_t c = terrain_mesh(steep, TerrainColouring::Slope, so.slope_red_deg).colours[0];
    EXPECT_EQ(pack_rgba(b.colours.back()), c);

    // Measured with aligned model positions: whiskers coloured by the error, with their scale.
    const MeasuredPath aligned = measured_from(f.rehearsal, Vec3(0.6, -0.3, 0));
    const Scene ws = scene_with(f, &aligned);
    ASSERT_EQ(ws.colour_bars.size(), 1u);
    EXPECT_EQ(ws.colour_bars[0].title, "position error, m");
    EXPECT_GE(ws.colour_bars[0].value_max, 0.6 * std::hypot(0.6, 0.3));
    // Without them (the nearest-sample fallback) the whiskers are one colour: no bar.
    MeasuredPath plain = aligned;
    plain.model_m.clear();
    EXPECT_TRUE(scene_with(f, &plain).colour_bars.empty());
    // Slope colouring and whiskers: two bars.
    EXPECT_EQ(scene_with(f, &aligned, so).colour_bars.size(), 2u);
}

TEST(RenderMap, WhiskersRunFromMeasuredToModelColouredByTheError) {
    const Fixture& f = hills_fixture();
    const MeasuredPath mp = measured_from(f.rehearsal, Vec3(0.8, 0.4, 0));
    const Scene s = scene_with(f, &mp);
    std::vector<const ScenePolyline*> w;
    for (const ScenePolyline& p : s.polylines)
        if (p.name == "whisker") w.push_back(&p);
    ASSERT_GE(w.size(), 10u);
    const SceneColourBar& bar = s.colour_bars.at(0);
    float first_r = -1, last_r = -1;
    for (const ScenePolyline* p : w) {
        ASSERT_EQ(p->points.size(), 2u);
        const Vec2 a = (s.origin_m + p->points[0].cast<double>()).head<2>();
        const Vec2 b = (s.origin_m + p->points[1].cast<double>()).head<2>();
        // Some measured point and its own model position.
        bool matched = false;
        for (size_t i = 0; i < mp.points_m.size() && !matched; ++i)
            matched = (mp.points_m[i].head<2>() - a).norm() < 1e-4 && (mp.model_m[i].head<2>() - b).norm() < 1e-4;
        EXPECT_TRUE(matched);
        // Its colour is the bar's colour at its length.
        const double e = (a - b).norm();
        const double f01 = e / bar.value_max;
        const size_t k = std::min(bar.colours.size() - 1, size_t(std::lround(f01 * (bar.colours.size() - 1))));
        EXPECT_NEAR(p->colour.r, bar.colours[k].r, 0.08);
        EXPECT_NEAR(p->colour.g, bar.colours[k].g, 0.08);
        if (first_r < 0) first_r = p->colour.g;
        last_r = p->colour.g;
    }
    EXPECT_GT(first_r, last_r + 0.2);  // the error grows along the drive: colours change
}

TEST(RenderMap, VisualOdometryOutliersDoNotMoveTheCamera) {
    const Fixture& f = hills_fixture();
    MeasuredPath mp = measured_from(f.rehearsal, Vec3(0.3, 0.1, 0));
    for (ViewKind v : {ViewKind::Top, ViewKind::Oblique}) {
        SceneOptions so;
        so.view = v;
        const Scene clean = scene_with(f, &mp, so);
        MeasuredPath bad = mp;
        bad.outlier.assign(bad.points_m.size(), 0);
        const size_t k = bad.points_m.size() / 2;
        bad.points_m[k] += Vec3(1000.0, 0, 0);  // one pose a kilometre away
        bad.outlier[k] = 1;
        const Scene with_outlier = scene_with(f, &bad, so);
        EXPECT_EQ(with_outlier.camera.eye, clean.camera.eye);
        EXPECT_EQ(with_outlier.camera.target, clean.camera.target);
        EXPECT_EQ(with_outlier.camera.ortho_half_height_m, clean.camera.ortho_half_height_m);
        // The measured line skips it; it is out of the frame, so no marker, but the legend says so.
        for (const ScenePolyline& p : with_outlier.polylines)
            if (p.name == mp.label) { EXPECT_EQ(p.points.size(), mp.points_m.size() - 1); }
        EXPECT_EQ(count_lines(with_outlier, "VO outlier"), 0);
        bool legend = false;
        for (const LegendEntry& e : with_outlier.legend) legend = legend || e.text == "VO outlier (excluded)";
        EXPECT_TRUE(legend);
        // Unflagged, the same pose would drag the camera out (the test can tell).
        bad.outlier[k] = 0;
        const Scene dragged = scene_with(f, &bad, so);
        EXPECT_TRUE(dragged.camera.ortho_half_height_m > 5 * clean.camera.ortho_half_height_m ||
                    (dragged.camera.eye - clean.camera.eye).norm() > 10.0f);
    }
    // An outlier inside the frame is drawn as a small cross (two strokes), on top.
    MeasuredPath near = mp;
    near.outlier.assign(near.points_m.size(), 0);
    near.points_m[3] += Vec3(0.5, 0.5, 0);
    near.outlier[3] = 1;
    const Scene s = scene_with(f, &near);
    EXPECT_EQ(count_lines(s, "VO outlier"), 2);
}

TEST(RenderMap, TheStopReasonIsWrittenAtTheStopMarker) {
    Fixture f(hills());
    // A wall across the first leg: the drive stops, blocked.
    f.terrain = build_or_die(grid_mesh(-8, -8, 128, 128, 0.125, [](double x, double) { return x > 0.0 ? 0.6 : 0.0; }));
    f.zones.clear();
    f.rehearsal = rehearse(f.rover, f.terrain, drive(), start());
    ASSERT_FALSE(f.rehearsal.completed);
    const Scene s = f.scene({});
    const SceneLabel* l = nullptr;  // (a tilt violation may come first, labelled "violation: ...")
    for (const SceneLabel& x : s.labels)
        if (x.kind == "stop" && x.text.rfind("stopped: ", 0) == 0) l = &x;
    ASSERT_NE(l, nullptr);
    const Event& ev = f.rehearsal.events.back();
    ASSERT_EQ(ev.kind, Event::Kind::Stop);
    EXPECT_EQ(l->text.rfind("stopped: ", 0), 0u) << l->text;
    EXPECT_EQ(l->text.find("{at}"), std::string::npos) << l->text;
    EXPECT_LE(l->text.size(), 75u) << l->text;
    if (ev.code == "blocked") { EXPECT_NE(l->text.find("blocked"), std::string::npos) << l->text; }
    EXPECT_NE(l->text, "stopped: " + ev.code) << "a sentence, not the event code";
}

TEST(RenderMap, TheLastRoverDoesNotHideTheEndOfThePathInTheTopView) {
    const Fixture& f = hills_fixture();
    for (const SceneMesh& m : f.scene({}).meshes)
        if (m.name == "no slip: rover") { EXPECT_LT(m.alpha, 1.0f); }  // translucent: lines draw over it
    SceneOptions so;
    so.view = ViewKind::Oblique;
    for (const SceneMesh& m : f.scene(so).meshes)
        if (m.name == "no slip: rover") { EXPECT_EQ(m.alpha, 1.0f); }
}

// ---- Pixels (OSMesa, no display) --------------------------------------------

namespace {

Image draw(const Scene& s, int w, int h) {
    std::string err;
    auto ctx = OffscreenContext::create(w, h, &err);
    EXPECT_TRUE(ctx) << err;
    if (!ctx) return {};
    GlRenderer gl;
    EXPECT_TRUE(gl.init(&err)) << err;
    Image im = render_image(gl, s, {w, h, 4}, &err);
    EXPECT_FALSE(im.rgba.empty()) << err;
    gl.release();
    return im;
}

std::array<int, 3> pixel(const Image& im, int x, int y) {
    const uint8_t* p = &im.rgba[(size_t(y) * im.width + x) * 4];
    return {p[0], p[1], p[2]};
}

int luminance(const Image& im, int x, int y) {
    const auto p = pixel(im, x, y);
    return (3 * p[0] + 6 * p[1] + p[2]) / 10;
}

}  // namespace

TEST(RenderMap, PixelsTheColourBarIsDrawnBottomRight) {
    const Fixture& f = hills_fixture();
    SceneOptions so;
    so.colouring = TerrainColouring::Slope;
    so.width_px = 640;
    so.height_px = 360;
    Scene with = f.scene(so);
    ASSERT_EQ(with.colour_bars.size(), 1u);
    Scene without = with;
    without.colour_bars.clear();
    const Image a = draw(with, 640, 360), b = draw(without, 640, 360);
    ASSERT_FALSE(a.rgba.empty());
    ASSERT_FALSE(b.rgba.empty());
    // Every changed pixel is in the bottom-right corner, and there the bar shows both ends of the ramp.
    int changed = 0, outside = 0;
    bool low_end = false, high_end = false;
    const Rgba lo = with.colour_bars[0].colours.front(), hi = with.colour_bars[0].colours.back();
    auto close = [](const std::array<int, 3>& p, const Rgba& c) {
        return std::abs(p[0] - int(c.r * 255)) < 12 && std::abs(p[1] - int(c.g * 255)) < 12 &&
               std::abs(p[2] - int(c.b * 255)) < 12;
    };
    for (int y = 0; y < 360; ++y)
        for (int x = 0; x < 640; ++x) {
            if (pixel(a, x, y) == pixel(b, x, y)) continue;
            ++changed;
            outside += !(x > 640 / 2 && y > 360 * 3 / 4);
            low_end = low_end || close(pixel(a, x, y), lo);
            high_end = high_end || close(pixel(a, x, y), hi);
        }
    EXPECT_GT(changed, 2000);
    EXPECT_EQ(outside, 0);
    EXPECT_TRUE(low_end);
    EXPECT_TRUE(high_end);
}

TEST(RenderMap, PixelsContoursAreDrawnWhereTheSceneSaysAndNowhereElse) {
    Fixture f(build_or_die(grid_mesh(-8, -8, 64, 64, 0.25, [](double x, double y) { return 0.12 * x + 0.05 * y; })));
    SceneOptions so;
    so.width_px = 640;
    so.height_px = 360;
    so.grid = false;
    so.labels = false;
    Scene with = f.scene(so);
    so.contours = false;
    Scene without = f.scene(so);
    ASSERT_GT(with.contour_interval_m, 0.0);
    // Same camera either way: only the lines differ.
    ASSERT_EQ(with.camera.eye, without.camera.eye);
    // Keep only the contours (no drive lines or meshes but the terrain) so nothing else covers them.
    auto strip = [](Scene& s) {
        std::vector<ScenePolyline> keep;
        for (ScenePolyline& p : s.polylines)
            if (p.name == "contour" || p.name == "index contour") keep.push_back(p);
        s.polylines = keep;
        s.meshes.resize(1);
        s.labels.clear();
        s.legend.clear();
        s.title.clear();
        s.scale_bar_m = 0;
        s.north_arrow = false;
    };
    strip(with);
    strip(without);
    const Image a = draw(with, 640, 360), b = draw(without, 640, 360);
    ASSERT_FALSE(a.rgba.empty());
    const float aspect = 640.0f / 360.0f;
    int on = 0, darker = 0;
    for (const ScenePolyline& p : with.polylines) {
        if (p.name != "index contour") continue;
        for (size_t i = 0; i < p.points.size(); i += 7) {
            const auto n = project_ndc(with.camera, aspect, p.points[i]);
            const int x = int((n->x() * 0.5f + 0.5f) * 640), y = int((0.5f - n->y() * 0.5f) * 360);
            if (x < 2 || y < 2 || x > 637 || y > 357) continue;
            ++on;
            darker += luminance(a, x, y) < luminance(b, x, y) - 10;
        }
    }
    ASSERT_GT(on, 20);
    EXPECT_GE(darker, on * 9 / 10);
    // Halfway between two lines the ground is untouched: on a plane z = 0.12 x + 0.05 y,
    // the point (x, 0) with 0.12 x = (k + 0.5) * interval lies between levels k and k + 1.
    int between = 0, same = 0;
    for (int k = -6; k <= 6; ++k) {
        const double x = (k + 0.5) * with.contour_interval_m / 0.12;
        if (std::abs(x) > 6) continue;
        const auto n = project_ndc(with.camera, aspect, (Vec3(x, 0, 0.12 * x) - with.origin_m).cast<float>());
        const int px = int((n->x() * 0.5f + 0.5f) * 640), py = int((0.5f - n->y() * 0.5f) * 360);
        if (px < 0 || py < 0 || px >= 640 || py >= 360) continue;
        ++between;
        same += std::abs(luminance(a, px, py) - luminance(b, px, py)) <= 2;
    }
    ASSERT_GT(between, 3);
    EXPECT_EQ(same, between);
}
