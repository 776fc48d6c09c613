// The render scene, without GL: the path and tracks follow the rehearsal, the
// keep-out outlines lie on the GeoJSON rings and on the ground, the camera
// frames the whole drive, and the drawn rover agrees with the kinematics.
#include "render_scenario.hpp"

#include "sim/settle.hpp"
#include "tests/scenes.hpp"

#include <gtest/gtest.h>

using namespace traverse;
using namespace traverse::render_test;

namespace {

const ScenePolyline* find_line(const Scene& s, const std::string& name) {
    for (const ScenePolyline& p : s.polylines)
        if (p.name == name) return &p;
    return nullptr;
}

double distance_to_ring(const Ring& r, const Vec2& p) {
    double best = 1e300;
    for (size_t i = 0; i < r.size(); ++i) {
        const Vec2 a = r[i], b = r[(i + 1) % r.size()];
        const double t = std::clamp((p - a).dot(b - a) / (b - a).squaredNorm(), 0.0, 1.0);
        best = std::min(best, (a + t * (b - a) - p).norm());
    }
    return best;
}

}  // namespace

TEST(RenderScene, CentrePathFollowsTheTrajectoryOnTheGround) {
    const Fixture& f = hills_fixture();
    ASSERT_TRUE(f.rehearsal.completed);
    const Scene s = f.scene({});
    const ScenePolyline* c = find_line(s, "no slip: rover centre path");
    ASSERT_NE(c, nullptr);
    EXPECT_NEAR(c->colour.b, 1.0f, 1e-6f);  // blue
    ASSERT_EQ(c->points.size(), f.rehearsal.samples.size());
    for (size_t i = 0; i < c->points.size(); ++i) {
        const Vec3 p = s.origin_m + c->points[i].cast<double>();
        const Vec3 q = p_site_rover(f.rehearsal.samples[i].state);
        ASSERT_NEAR(p.x(), q.x(), 1e-4) << i;
        ASSERT_NEAR(p.y(), q.y(), 1e-4) << i;
        ASSERT_NEAR(p.z(), *f.terrain.height_at(q.x(), q.y()) + 0.02, 1e-3) << i;  // draped, 2 cm up
    }
}

TEST(RenderScene, GreenTracksAreTheMiddleWheelContacts) {
    const Fixture& f = hills_fixture();
    const Scene s = f.scene({});
    const ScenePolyline* lm = find_line(s, "no slip: track lm");
    const ScenePolyline* rm = find_line(s, "no slip: track rm");
    ASSERT_TRUE(lm && rm);
    EXPECT_GT(lm->colour.g, 0.5f);
    ASSERT_EQ(lm->points.size(), f.rehearsal.samples.size());
    for (size_t i = 0; i < lm->points.size(); i += 7) {
        const Sample& smp = f.rehearsal.samples[i];
        EXPECT_LT((s.origin_m + lm->points[i].cast<double>() - smp.contact_m[1] - Vec3(0, 0, 0.02)).norm(), 1e-3);
        EXPECT_LT((s.origin_m + rm->points[i].cast<double>() - smp.contact_m[4] - Vec3(0, 0, 0.02)).norm(), 1e-3);
        // lm is on the rover's left, rm on its right.
        const Vec3 left(-std::sin(smp.state.pose.yaw_rad), std::cos(smp.state.pose.yaw_rad), 0);
        EXPECT_GT((smp.contact_m[1] - smp.contact_m[4]).dot(left), 0.8);
    }
}

TEST(RenderScene, KeepOutOutlineMatchesTheZoneAndIsDraped) {
    const Fixture& f = hills_fixture();
    const Scene s = f.scene({});
    const ScenePolyline* k = find_line(s, "keep-out: rock field");
    ASSERT_NE(k, nullptr);
    EXPECT_TRUE(k->closed);
    EXPECT_GT(k->colour.r, 0.9f);
    EXPECT_LT(k->colour.g, 0.1f);
    const Ring& ring = f.zones[0].parts[0].outer;
    for (const Vec3f& pf : k->points) {
        const Vec3 p = s.origin_m + pf.cast<double>();
        EXPECT_LT(distance_to_ring(ring, p.head<2>()), 1e-4);
        EXPECT_NEAR(p.z(), *f.terrain.height_at(p.x(), p.y()) + 0.02, 1e-3);
    }
    // Every corner of the GeoJSON ring is on the outline, and no gap is wider than a cell.
    for (const Vec2& corner : ring) {
        double best = 1e300;
        for (const Vec3f& pf : k->points)
            best = std::min(best, (Vec2((s.origin_m + pf.cast<double>()).head<2>()) - corner).norm());
        EXPECT_LT(best, 1e-4);
    }
    for (size_t i = 0; i < k->points.size(); ++i)
        EXPECT_LE((k->points[i] - k->points[(i + 1) % k->points.size()]).head<2>().norm(), f.terrain.cell_size_m());
}

TEST(RenderScene, CameraFramesTheWholeDriveInEveryFittedView) {
    const Fixture& f = hills_fixture();
    for (ViewKind v : {ViewKind::Top, ViewKind::Oblique}) {
        for (auto [w, h] : {std::pair{1920, 1080}, std::pair{600, 900}}) {
            SceneOptions o;
            o.view = v;
            o.width_px = w;
            o.height_px = h;
            const Scene s = f.scene(o);
            const float aspect = float(w) / float(h);
            double max_extent = 0.0;
            for (const Sample& smp : f.rehearsal.samples)
                for (const Vec3& q : {p_site_rover(smp.state), smp.contact_m[0], smp.contact_m[5]}) {
                    const auto n = project_ndc(s.camera, aspect, (q - s.origin_m).cast<float>());
                    ASSERT_TRUE(n.has_value());
                    EXPECT_LE(std::abs(n->x()), 1.0f);
                    EXPECT_LE(std::abs(n->y()), 1.0f);
                    EXPECT_GT(n->z(), -1.0f);
                    EXPECT_LT(n->z(), 1.0f);
                    max_extent = std::max({max_extent, double(std::abs(n->x())), double(std::abs(n->y()))});
                }
            // ... and the drive fills a good part of the picture (margins and the nearby zone aside).
            EXPECT_GT(max_extent, 0.4) << int(v) << " " << w << "x" << h;
        }
    }
}

// A long drive keeps a margin in proportion: with a fixed 1.5 m around
// 155 m, the start ring and its label sat on the frame's edge under the
// scale bar. Every drive point lies inside the middle 90 % of a top view.
TEST(RenderScene, ALongDriveIsFramedWithAMarginInProportion) {
    const Terrain t = build_or_die(tilted_plane(0.0, 0.0, 400, 2.0));
    const std::vector<Vec3> pts = {Vec3(-20, -75, 0), Vec3(0, 0, 0), Vec3(20, 75, 0)};
    SceneOptions o;
    o.view = ViewKind::Top;
    o.width_px = 800;
    o.height_px = 600;
    const Camera cam = fit_camera(pts, t, o, Vec3::Zero(), nullptr);
    for (const Vec3& p : pts) {
        const auto n = project_ndc(cam, 800.0f / 600.0f, p.cast<float>());
        ASSERT_TRUE(n.has_value());
        EXPECT_LE(std::abs(n->y()), 0.9f) << p.transpose();
        EXPECT_LE(std::abs(n->x()), 0.9f) << p.transpose();
    }
}

TEST(RenderScene, TopViewIsNorthUpOrthographic) {
    const Scene s = hills_fixture().scene({});
    EXPECT_EQ(s.camera.projection, Camera::Projection::Orthographic);
    const auto a = project_ndc(s.camera, 16.0f / 9.0f, Vec3f(0, 0, 0));
    const auto n = project_ndc(s.camera, 16.0f / 9.0f, Vec3f(0, 1, 0));
    const auto e = project_ndc(s.camera, 16.0f / 9.0f, Vec3f(1, 0, 0));
    EXPECT_GT(n->y(), a->y());
    EXPECT_NEAR(n->x(), a->x(), 1e-5);
    EXPECT_GT(e->x(), a->x());
}

TEST(RenderScene, DrawnLinksAgreeWithTheKinematics) {
    // The wheel axles of the drawn links must be where sim puts the wheels.
    const RoverModel m = builtin_mer();
    RoverState st;
    st.pose = {1.0, 2.0, 0.6};
    st.z_m = 0.3;
    st.roll_rad = 0.1;
    st.pitch_rad = -0.15;
    st.rocker_rad = 0.2;
    st.bogie_left_rad = -0.3;
    st.bogie_right_rad = 0.25;
    const auto centres = wheel_centres(m, st);
    const auto T = link_transforms(m, st);
    const Mat3 R = R_site_rover(st);
    for (int i = 0; i < kWheels; ++i) {
        const WheelMount& w = m.wheels[i];
        const int side = int(w.side);
        const Vec3 c = p_site_rover(st) + R * (T[w.link == Link::Rocker ? side : 2 + side] * w.centre_rover_m);
        EXPECT_LT((c - centres[i]).norm(), 1e-12) << kWheelNames[i];
    }
}

TEST(RenderScene, GhostsLabelsLegendAndScaleBar) {
    const Fixture& f = hills_fixture();
    const Scene s = f.scene({});
    int ghosts = 0, rovers = 0;
    for (const SceneMesh& m : s.meshes) {
        ghosts += m.name.find("ghost") != std::string::npos;
        rovers += m.name == "no slip: rover";
        ASSERT_EQ(m.positions.size(), m.normals.size());
        ASSERT_EQ(m.positions.size(), m.colours.size());
        ASSERT_EQ(m.indices.size() % 3, 0u);
        for (uint32_t i : m.indices) ASSERT_LT(i, m.positions.size());
    }
    EXPECT_EQ(ghosts, 2);  // three commands: ghosts at the ends of the first two, the rover at the last
    EXPECT_EQ(rovers, 1);
    std::vector<std::string> tags;  // command numbers (the scene also labels the start, zones, grid, contours)
    for (const SceneLabel& l : s.labels)
        if (l.kind == "command") tags.push_back(l.text);
    ASSERT_EQ(tags.size(), 2u);  // the ARC and the TURN in place end at one spot: one tag
    EXPECT_EQ(tags[0], "1,2");
    EXPECT_EQ(tags[1], "3");
    EXPECT_GE(s.legend.size(), 3u);
    EXPECT_GT(s.scale_bar_m, 0.0);
    EXPECT_EQ(nice_scale_bar_m(12.0), 2.0);
    EXPECT_EQ(nice_scale_bar_m(30.0), 5.0);
    EXPECT_EQ(nice_scale_bar_m(0.7), 0.1);
}

// A sequence of hundreds of turns in place (or of many short legs): at most
// 60 ghosts and tags, and the tags of commands ending at one place read as a
// range. Every command's ghost drew 10,000 rovers (48 s, 2.8 GB) and a strip
// of numbers no one could read.
TEST(RenderScene, AThousandCommandsDrawAtMostSixtyGhostsAndShortTags) {
    const Fixture& f = hills_fixture();
    std::vector<Command> cmds;
    for (int k = 0; k < 1000; ++k) cmds.push_back(turn_command(k % 2 ? 3.0 : -3.0, false));
    const Rehearsal r = rehearse(f.rover, f.terrain, cmds, start());
    ASSERT_EQ(r.command_first_sample.size(), 1000u);
    SceneInputs in;
    in.terrain = &f.terrain;
    in.rover = &f.rover;
    in.drives.push_back({&r, "no slip"});
    const Scene s = build_scene(in, {});
    int ghosts = 0;
    for (const SceneMesh& m : s.meshes) ghosts += m.name.find("ghost") != std::string::npos;
    EXPECT_LE(ghosts, 60);
    EXPECT_GE(ghosts, 30);
    std::vector<std::string> tags;
    for (const SceneLabel& l : s.labels)
        if (l.kind == "command") tags.push_back(l.text);
    ASSERT_EQ(tags.size(), 1u) << "every command ends where the rover turns";
    EXPECT_EQ(tags[0], "1,...,1000") << "every 17th command is shown: not a range";
}

TEST(RenderScene, AMaterialPatchSmallerThanTheMeshCellsIsOutlinedAndNamed) {
    // 5 m triangles, a 1 m patch of sand inside one: no vertex is in it, so only the outline shows it.
    Terrain t = build_or_die(tilted_plane(0.0, 0.0, 5.0, 5.0));
    t.materials.zones.push_back(test_scenes::box("sand", 1.0, 1.0, 2.0, 2.0));
    const RoverModel rover = builtin_mer();
    SceneInputs in;
    in.terrain = &t;
    in.rover = &rover;
    SceneOptions o;
    o.colouring = TerrainColouring::Material;
    const Scene s = build_scene(in, o);
    const ScenePolyline* line = find_line(s, "material: sand");
    ASSERT_NE(line, nullptr);
    for (const Vec3f& pf : line->points) {
        const Vec3 p = s.origin_m + pf.cast<double>();
        EXPECT_LT(distance_to_ring(t.materials.zones[0].parts[0].outer, p.head<2>()), 1e-4);
    }
    const SceneMesh m = terrain_mesh(t, TerrainColouring::Material, 30.0);
    for (uint32_t c : m.colours) EXPECT_EQ(c, m.colours[0]) << "every vertex is outside the patch";
    EXPECT_NE(pack_rgba(line->colour), m.colours[0]) << "the outline is not the default ground's colour";
    bool legend = false;
    for (const LegendEntry& e : s.legend) legend |= e.text == "material: sand";
    EXPECT_TRUE(legend);
    // A second polygon of sand is sand's colour, and named once.
    t.materials.zones.push_back(test_scenes::box("gravel", -4.0, -4.0, -3.0, -3.0));
    t.materials.zones.push_back(test_scenes::box("sand", 3.0, 3.0, 4.0, 4.0));
    const Scene s2 = build_scene(in, o);
    std::vector<uint32_t> sand;
    for (const ScenePolyline& p : s2.polylines)
        if (p.name == "material: sand") sand.push_back(pack_rgba(p.colour));
    ASSERT_EQ(sand.size(), 2u);
    EXPECT_EQ(sand[0], sand[1]);
    int named = 0;
    for (const LegendEntry& e : s2.legend) named += e.text == "material: sand";
    EXPECT_EQ(named, 1);
    // Coloured otherwise, no material outlines.
    o.colouring = TerrainColouring::Shaded;
    EXPECT_EQ(find_line(build_scene(in, o), "material: sand"), nullptr);
}

TEST(RenderScene, SlopeColouringFollowsTheSlope) {
    // A 20-degree plane coloured by slope is one colour, redder than a flat plane's.
    const Terrain flat = build_or_die(tilted_plane(0.0, 0.0, 3.0, 0.5));
    const Terrain steep = build_or_die(tilted_plane(deg_to_rad(20.0), 0.3, 3.0, 0.5));
    const SceneMesh a = terrain_mesh(flat, TerrainColouring::Slope, 30.0);
    const SceneMesh b = terrain_mesh(steep, TerrainColouring::Slope, 30.0);
    auto red = [](uint32_t c) { return int(c & 0xff); };
    auto green = [](uint32_t c) { return int((c >> 8) & 0xff); };
    EXPECT_GT(red(b.colours[0]) - green(b.colours[0]), red(a.colours[0]) - green(a.colours[0]) + 40);
    for (const Vec3f& n : b.normals) EXPECT_NEAR(std::acos(n.z()), deg_to_rad(20.0), 1e-3);
}

TEST(RenderScene, AStoppedDriveIsMarkedWhereItStopped) {
    Fixture f(hills());
    // A zone across the first leg: the drive halts on entering it.
    Zone z;
    z.name = "dune";
    z.parts.push_back({{Vec2(-0.5, -3.0), Vec2(0.5, -3.0), Vec2(0.5, -1.0), Vec2(-0.5, -1.0)}, {}});
    update_bounds(z);
    f.zones = {z};
    RehearsalOptions o;
    o.keepout = &f.zones;
    f.rehearsal = rehearse(f.rover, f.terrain, drive(), start(), o);
    ASSERT_FALSE(f.rehearsal.completed);
    const Scene sc = f.scene({});
    const Vec3 stop = f.rehearsal.events.back().at_m;
    int crosses = 0;
    for (const ScenePolyline& p : sc.polylines) {
        if (p.name.find("keepout") == std::string::npos) continue;
        ++crosses;
        EXPECT_TRUE(p.on_top);
        // Each stroke of the cross passes through the stop point.
        const Vec3 mid = sc.origin_m + (0.5f * (p.points.front() + p.points.back())).cast<double>();
        EXPECT_NEAR((mid - stop).head<2>().norm(), 0.0, 1e-3);
    }
    EXPECT_EQ(crosses, 2);
    bool labelled = false;
    // What happened, in words (the event's message, shortened), not the event code.
    for (const SceneLabel& l : sc.labels)
        labelled = labelled || l.text == "violation: rover centre entered keep-out zone 'dune'";
    EXPECT_TRUE(labelled);
}

// What traverse check judges is drawn too: keep-in corridors on their rings,
// on the ground, and the goal's tolerance circle (with the heading it asks
// for), which the camera frames even when the drive ends far from it.
TEST(RenderScene, KeepInCorridorAndGoalAreDrawnWhereTheScenarioPutsThem) {
    const Fixture& f = hills_fixture();
    Zone corridor;
    corridor.name = "lane";
    const Vec3 a = p_site_rover(f.rehearsal.samples.front().state), b = p_site_rover(f.rehearsal.samples.back().state);
    corridor.parts.push_back({{{a.x() - 1, a.y() - 1}, {b.x() + 1, a.y() - 1}, {b.x() + 1, b.y() + 1}, {a.x() - 1, b.y() + 1}}, {}});
    update_bounds(corridor);
    const std::vector<Zone> keepin{corridor};
    Goal goal;
    goal.p_m = b.head<2>() + Vec2(6.0, 4.0);  // well past the drive's end
    goal.tolerance_m = 0.75;
    goal.yaw_rad = deg_to_rad(90);
    SceneInputs in;
    in.terrain = &f.terrain;
    in.rover = &f.rover;
    in.keepout = &f.zones;
    in.keepin = &keepin;
    in.goal = &goal;
    in.drives.push_back({&f.rehearsal, "no slip"});
    SceneOptions so;
    const Scene s = build_scene(in, so);

    const ScenePolyline* k = find_line(s, "keep-in: lane");
    ASSERT_NE(k, nullptr);
    EXPECT_TRUE(k->closed);
    for (const Vec3f& pf : k->points) {
        const Vec3 p = s.origin_m + pf.cast<double>();
        EXPECT_LT(distance_to_ring(corridor.parts[0].outer, p.head<2>()), 1e-4);
        EXPECT_NEAR(p.z(), *f.terrain.height_at(p.x(), p.y()) + 0.02, 1e-3);
    }
    const ScenePolyline* g = find_line(s, "goal");
    ASSERT_NE(g, nullptr);
    EXPECT_TRUE(g->closed);
    for (const Vec3f& pf : g->points) {
        const Vec3 p = s.origin_m + pf.cast<double>();
        // On the circle (or on a chord of it between two of its 64 corners).
        const double d = (p.head<2>() - goal.p_m).norm();
        EXPECT_LE(d, goal.tolerance_m + 1e-4);
        EXPECT_GE(d, goal.tolerance_m * std::cos(kPi / 64) - 1e-4);
    }
    const ScenePolyline* h = find_line(s, "goal heading");
    ASSERT_NE(h, nullptr);
    const Vec3 tip = s.origin_m + h->points.back().cast<double>();
    EXPECT_NEAR(tip.x(), goal.p_m.x(), 1e-3);  // north
    EXPECT_NEAR(tip.y(), goal.p_m.y() + goal.tolerance_m, 1e-3);
    bool legend_goal = false, legend_keepin = false;
    for (const LegendEntry& e : s.legend) {
        legend_goal |= e.text.find("goal") != std::string::npos;
        legend_keepin |= e.text == "keep-in corridor";
    }
    EXPECT_TRUE(legend_goal && legend_keepin);
    // The whole goal circle is in view.
    const float aspect = float(so.width_px) / float(so.height_px);
    for (const Vec3f& pf : g->points) {
        const auto ndc = project_ndc(s.camera, aspect, pf);
        ASSERT_TRUE(ndc.has_value());
        EXPECT_LE(std::abs(ndc->x()), 1.0f);
        EXPECT_LE(std::abs(ndc->y()), 1.0f);
    }
    // Without them, none of it is drawn.
    const Scene plain = f.scene({});
    EXPECT_EQ(find_line(plain, "goal"), nullptr);
    EXPECT_EQ(find_line(plain, "keep-in: lane"), nullptr);
}
