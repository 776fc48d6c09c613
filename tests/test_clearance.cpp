// Chassis clearance (sim/clearance.hpp) and how persistent conditions are
// reported: once when they start, once when they end, the start pose's as
// the start's. Expected values come from the rover's geometry, not from runs.
#include "assets/rover_io.hpp"
#include "assets/urdf_io.hpp"
#include "sim/clearance.hpp"
#include "sim/rehearsal.hpp"
#include "sim/settle.hpp"
#include "sim/synthetic_terrain.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

namespace traverse {
namespace {

// MER on level ground: the rover origin is one wheel radius up (the middle
// wheel centres), the chassis box's bottom is centre.z - size.z / 2 above it.
double level_clearance(const RoverModel& m) {
    return m.wheel_radius_m + m.chassis_centre_m.z() - 0.5 * m.chassis_size_m.z();
}

RoverState settled(const RoverModel& m, const Terrain& t, Pose2 p) {
    RoverState s = initial_guess(m, t, p);
    SettleScratch scratch;
    settle(m, t, p, s, scratch);
    settle(m, t, p, s, scratch);
    return s;
}

int count_code(const Rehearsal& r, const std::string& code) {
    int n = 0;
    for (const Event& e : r.events) n += e.code == code;
    return n;
}

TEST(Clearance, OnLevelGroundItIsTheChassisHeightAboveTheWheelContacts) {
    const RoverModel m = builtin_mer();
    const Terrain t = build_or_die(tilted_plane(0.0, 0.0, 5.0, 0.2));
    const BodyClearance c = body_clearance(m, t, settled(m, t, {0, 0, 0.3}));
    EXPECT_NEAR(c.min_m, level_clearance(m), 1e-6);
    EXPECT_NEAR(c.min_m, 0.30, 0.02) << "MER's published ground clearance is about 30 cm";
}

TEST(Clearance, OnATiltedPlaneItIsTheSameDistanceAlongTheChassisAxis) {
    const RoverModel m = builtin_mer();
    for (double slope : {10.0, 20.0})
        for (double yaw : {0.0, 0.7, 2.0}) {
            const Terrain t = build_or_die(tilted_plane(deg_to_rad(slope), deg_to_rad(40.0), 6.0, 0.2));
            EXPECT_NEAR(body_clearance(m, t, settled(m, t, {0, 0, yaw})).min_m, level_clearance(m), 2e-3)
                << slope << " deg, yaw " << yaw;
        }
}

// The rover JSON's "collision" boxes replace the chassis box: the
// clearance is the lowest box bottom above the ground (origin one wheel
// radius up on level ground), and they survive a save and reload.
TEST(Clearance, TheRoverFilesCollisionBoxesAreWhatClears) {
    Json j = rover_to_json(builtin_mer());
    j["collision"] = Json::array({Json{{"centre_m", {0.0, 0.0, 0.25}}, {"size_m", {0.8, 0.6, 0.2}}},
                                  Json{{"centre_m", {0.3, 0.0, 0.10}}, {"size_m", {0.2, 0.2, 0.1}}}});  // a low mast foot
    const Loaded<RoverModel> r = rover_from_json(j, "rover.json");
    ASSERT_TRUE(r.value) << (r.errors.empty() ? "" : r.errors.front().message);
    ASSERT_EQ(r.value->body_boxes.size(), 2u);
    const RoverModel& m = *r.value;
    const Terrain t = build_or_die(tilted_plane(0.0, 0.0, 5.0, 0.2));
    const BodyClearance c = body_clearance(m, t, settled(m, t, {0, 0, 0.3}));
    EXPECT_NEAR(c.min_m, m.wheel_radius_m + 0.10 - 0.05, 1e-6) << "the lower box decides";
    EXPECT_EQ(c.box, 1);
    const Loaded<RoverModel> again = rover_from_json(rover_to_json(m), "again.json");
    ASSERT_TRUE(again.value);
    EXPECT_EQ(again.value->body_boxes.size(), 2u);
    // A box with a zero or negative extent is an error naming the field.
    j["collision"][1]["size_m"] = {0.2, -0.2, 0.1};
    const Loaded<RoverModel> bad = rover_from_json(j, "rover.json");
    EXPECT_FALSE(bad.value);
    ASSERT_FALSE(bad.errors.empty());
    EXPECT_NE(format(bad.errors.front()).find("/collision/1/size_m"), std::string::npos) << format(bad.errors.front());
}

// A URDF's <collision> box on the chassis link becomes the body's collision
// geometry: M2020's Body_Chassis is RSVP's navigation frame (origin on the
// ground, z down), so a box centred 0.9 m up with 0.4 m of height clears
// level ground by 0.9 - 0.2 = 0.7 m whatever our frame's origin is.
TEST(Clearance, AUrdfsChassisCollisionBoxIsWhatClears) {
    const std::filesystem::path src = TRAVERSE_SHARED_DIR "/data/m2020-rsvp/m2020.urdf";
    std::ifstream in(src);
    ASSERT_TRUE(in) << src;
    std::stringstream ss;
    ss << in.rdbuf();
    std::string xml = ss.str();
    const std::string chassis = "<link name=\"Body_Chassis\">";
    const size_t at = xml.find(chassis);
    ASSERT_NE(at, std::string::npos);
    xml.insert(at + chassis.size(),
               "<collision><origin xyz=\"0.1 0 -0.9\" rpy=\"0 0 0\"/><geometry><box size=\"1.0 0.8 0.4\"/></geometry></collision>");
    const std::filesystem::path dir = std::filesystem::temp_directory_path() / "traverse_urdf_collision";
    std::filesystem::create_directories(dir);
    const std::filesystem::path file = dir / "m2020_collision.urdf";
    std::ofstream(file) << xml;
    const Loaded<RoverModel> r = load_urdf_rover(file.string());
    ASSERT_TRUE(r.value) << (r.errors.empty() ? "" : r.errors.front().message);
    ASSERT_EQ(r.value->body_boxes.size(), 1u);
    const RoverModel& m = *r.value;
    EXPECT_NEAR(r.value->body_boxes[0].size_m.z(), 0.4, 1e-9);
    const Terrain t = build_or_die(tilted_plane(0.0, 0.0, 8.0, 0.2));
    EXPECT_NEAR(body_clearance(m, t, settled(m, t, {0, 0, 0.0})).min_m, 0.7, 1e-3);
    std::filesystem::remove_all(dir);
}

// A ridge 20 cm wide under the middle of the rover, between its wheels,
// along the drive: the wheels roll on level ground on either side of it.
Terrain ridge(double height_m) {
    return build_or_die(grid_mesh(-3, -3, 240, 120, 0.05, [height_m](double x, double y) {
        return (std::abs(y) < 0.1 && x > 0.5 && x < 2.5) ? height_m : 0.0;
    }));
}

TEST(Clearance, ARidgeBetweenTheWheelsHighCentresTheRoverAndSaysHowDeep) {
    const RoverModel m = builtin_mer();
    const double limit = level_clearance(m);
    const Terrain t = ridge(0.45);
    const Rehearsal r = rehearse(m, t, {arc_command(2.0), arc_command(2.0), arc_command(2.0)}, {-1.5, 0, 0});
    ASSERT_EQ(count_code(r, "high_centre"), 1) << "one episode across three commands, reported once";
    EXPECT_EQ(count_code(r, "high_centre_end"), 1) << "and once when the body clears the ridge";
    double deepest = 0.0;
    for (const Sample& s : r.samples) deepest = std::min(deepest, s.clearance_m);
    EXPECT_NEAR(-deepest, 0.45 - limit, 0.01) << "the ridge is 45 cm, the body 30 cm up";
    for (const Event& e : r.events)
        if (e.code == "high_centre") {
            EXPECT_EQ(e.kind, Event::Kind::Violation);
            EXPECT_NEAR(e.at_m.y(), 0.0, 0.1) << "where: on the ridge";
            EXPECT_NE(e.message.find("cm inside the chassis"), std::string::npos) << e.message;
        }
}

// A drive that ends with the body still on the ridge closes the episode with
// how deep and how far: its start gave only the first touch (0.3 cm where
// the body was 15 cm in). Continued from there, the drive reports the
// episode once, as the full drive does.
TEST(Clearance, AnEpisodeStillOnAtTheDrivesEndIsSummedUpThere) {
    const RoverModel m = builtin_mer();
    const double limit = level_clearance(m);
    const Terrain t = ridge(0.45);
    std::vector<Command> cmds = {arc_command(2.0), arc_command(1.0)};  // ends on the ridge (x 0.5 to 2.5)
    const Rehearsal r = rehearse(m, t, cmds, {-1.0, 0, 0});
    ASSERT_TRUE(r.completed);
    ASSERT_EQ(count_code(r, "high_centre"), 1);
    ASSERT_EQ(count_code(r, "high_centre_end"), 1);
    const Event& end = r.events.back();
    ASSERT_EQ(end.code, "high_centre_end");
    EXPECT_TRUE(end.at_drive_end);
    EXPECT_EQ(end.sample, r.samples.size() - 1);
    EXPECT_NE(end.message.find("still in the terrain at the drive's end"), std::string::npos) << end.message;
    char depth[32];
    std::snprintf(depth, sizeof depth, "up to %.1f cm inside", 100.0 * (0.45 - limit));
    EXPECT_NE(end.message.find(depth), std::string::npos) << end.message << " (expected " << depth << ")";
    // Continued past the ridge: one start, one end where the body clears it.
    cmds.push_back(arc_command(3.0));
    const Rehearsal full = rehearse(m, t, cmds, {-1.0, 0, 0});
    const Rehearsal part = rehearse_from(m, t, cmds, r, 2, {-1.0, 0, 0});
    for (const Rehearsal* d : {&full, &part}) {
        EXPECT_EQ(count_code(*d, "high_centre"), 1);
        ASSERT_EQ(count_code(*d, "high_centre_end"), 1);
        for (const Event& e : d->events)
            if (e.code == "high_centre_end") {
                EXPECT_FALSE(e.at_drive_end);
                EXPECT_NE(e.message.find("clears the terrain again"), std::string::npos) << e.message;
            }
    }
    ASSERT_EQ(full.events.size(), part.events.size());
    for (size_t i = 0; i < full.events.size(); ++i) EXPECT_EQ(full.events[i].message, part.events[i].message);
}

TEST(Clearance, JustBelowTheClearanceIsFineJustAboveIsAViolation) {
    const RoverModel m = builtin_mer();
    const double limit = level_clearance(m);
    const Rehearsal below = rehearse(m, ridge(limit - 0.01), {arc_command(5.0)}, {-1.5, 0, 0});
    const Rehearsal above = rehearse(m, ridge(limit + 0.01), {arc_command(5.0)}, {-1.5, 0, 0});
    EXPECT_EQ(count_code(below, "high_centre"), 0);
    EXPECT_EQ(count_code(above, "high_centre"), 1);
    double min_below = 1e9;
    for (const Sample& s : below.samples) min_below = std::min(min_below, s.clearance_m);
    EXPECT_NEAR(min_below, 0.01, 0.005);
}

// An irregular mesh: jittered nodes with bumps, part of it with every other
// row's triangles left out, a few large triangles across it, and an unused
// vertex high above that no triangle refers to.
TerrainMesh irregular_mesh(std::mt19937& rng) {
    std::uniform_real_distribution<double> jitter(-0.04, 0.04), bump(-0.15, 0.15);
    TerrainMesh mesh;
    const int n = 60;
    const double h = 0.1;
    for (int r = 0; r < n; ++r)
        for (int c = 0; c < n; ++c)
            mesh.vertices_m.emplace_back(c * h + jitter(rng), r * h + jitter(rng),
                                         0.3 * std::sin(0.7 * c * h) * std::cos(0.5 * r * h) + bump(rng));
    for (int r = 0; r + 1 < n; ++r)
        for (int c = 0; c + 1 < n; ++c) {
            const uint32_t a = uint32_t(r * n + c), b = a + 1, d = a + uint32_t(n), e = d + 1;
            if (c < n / 2 || r % 2) mesh.triangles.push_back({a, b, e});
            mesh.triangles.push_back({a, e, d});
        }
    const uint32_t big = uint32_t(mesh.vertices_m.size());
    mesh.vertices_m.emplace_back(1.0, 1.0, 0.6);
    mesh.vertices_m.emplace_back(4.0, 1.5, 0.7);
    mesh.vertices_m.emplace_back(2.0, 4.5, 0.5);
    mesh.triangles.push_back({big, big + 1, big + 2});
    mesh.vertices_m.emplace_back(3.0, 3.0, 50.0);  // in no triangle
    return mesh;
}

// A mesh's highest vertex along a direction within a rotated footprint (the
// clearance's query, by branch and bound over the index cells) is the brute
// force maximum over the terrain's triangle corners: chassis-like tilts,
// footprints anywhere on an irregular mesh.
TEST(Clearance, AMeshsHighestVertexUnderAFootprintIsTheBruteForceOne) {
    std::mt19937 rng(11);
    const TerrainMesh mesh = irregular_mesh(rng);
    const Terrain t = build_or_die(mesh);

    std::uniform_real_distribution<double> tilt(-0.5, 0.5), yaw(-3.2, 3.2), side(0.1, 1.5), pos(-0.5, 6.5);
    int found = 0;
    for (int i = 0; i < 400; ++i) {
        const Vec3 dir = Vec3(tilt(rng), tilt(rng), i % 10 == 0 ? -1.0 : 1.0).normalized();
        const double cx = pos(rng), cy = pos(rng), a = yaw(rng), hx = side(rng), hy = side(rng);
        const double bx = std::abs(hx * std::cos(a)) + std::abs(hy * std::sin(a));
        const double by = std::abs(hx * std::sin(a)) + std::abs(hy * std::cos(a));
        auto inside = [&](const Vec3& v) {
            const double dx = v.x() - cx, dy = v.y() - cy;
            return std::abs(std::cos(a) * dx + std::sin(a) * dy) <= hx &&
                   std::abs(-std::sin(a) * dx + std::cos(a) * dy) <= hy;
        };
        // Brute force over every triangle's corners as the terrain stores them.
        double brute = -std::numeric_limits<double>::infinity();
        for (const auto& tri : t.triangles())
            for (uint32_t k : tri) {
                const Vec3 v = t.origin_m() + t.local_vertices()[k].cast<double>();
                if (v.x() >= cx - bx && v.x() <= cx + bx && v.y() >= cy - by && v.y() <= cy + by && inside(v))
                    brute = std::max(brute, dir.dot(v));
            }
        const auto got = t.max_vertex_along(dir, cx - bx, cy - by, cx + bx, cy + by, inside);
        ASSERT_EQ(got.has_value(), std::isfinite(brute)) << "footprint " << i;
        if (got) {
            EXPECT_EQ(dir.dot(*got), brute) << "footprint " << i;
            EXPECT_TRUE(inside(*got)) << "footprint " << i;
            ++found;
        }
    }
    EXPECT_GT(found, 300) << "most footprints lie over the mesh";

    // The vertices over a box are visited (about 11 x 6 nodes), none from far away.
    int visited = 0, far = 0;
    t.for_each_vertex_in(2.0, 2.0, 3.0, 2.5, [&](const Vec3& v) {
        ++visited;
        far += v.x() < 1.5 || v.x() > 3.5 || v.y() < 1.5 || v.y() > 3.0 || v.z() > 10.0;
    });
    EXPECT_GE(visited, 40);  // about 11 x 6 nodes in the box
    EXPECT_EQ(far, 0);
}

// A wheel's query on a mesh, warm (its cache gathered a few cm back and kept
// while the wheel rolls on) or cold, finds the closest point of all the
// terrain's triangles (brute force, each tested exactly): wheel centres
// along random paths over an irregular mesh, at and above the surface.
TEST(Terrain, AWarmWheelQueryOnAMeshIsTheBruteForceClosestPoint) {
    std::mt19937 rng(5);
    const TerrainMesh mesh = irregular_mesh(rng);
    const Terrain t = build_or_die(mesh);
    std::uniform_real_distribution<double> pos(0.3, 5.6), heading(-3.2, 3.2), lift(0.0, 0.2);
    const double reach = 0.18;
    int found = 0;
    for (int path = 0; path < 20; ++path) {
        ContactCache cache;
        const double x0 = pos(rng), y0 = pos(rng), a = heading(rng), up = lift(rng);
        for (int k = 0; k < 60; ++k) {
            const double x = x0 + 0.01 * k * std::cos(a), y = y0 + 0.01 * k * std::sin(a);
            const Vec3 p(x, y, t.height_at(x, y).value_or(0.0) + 0.13 * std::cos(0.1 * k) + up);
            double brute = std::numeric_limits<double>::infinity();
            for (const auto& tri : t.triangles()) {
                const Vec3 va = t.origin_m() + t.local_vertices()[tri[0]].cast<double>();
                const Vec3 vb = t.origin_m() + t.local_vertices()[tri[1]].cast<double>();
                const Vec3 vc = t.origin_m() + t.local_vertices()[tri[2]].cast<double>();
                // Closest point on the triangle by its plane, or else its edges.
                const Vec3 nrm = (vb - va).cross(vc - va).normalized();
                const Vec3 f = p - nrm * nrm.dot(p - va);
                const bool in = (vb - va).cross(f - va).dot(nrm) >= 0 && (vc - vb).cross(f - vb).dot(nrm) >= 0 &&
                                (va - vc).cross(f - vc).dot(nrm) >= 0;
                double d = in ? (p - f).norm() : std::numeric_limits<double>::infinity();
                for (const auto& [u, v] : {std::pair{va, vb}, std::pair{vb, vc}, std::pair{vc, va}}) {
                    const double s = std::clamp((p - u).dot(v - u) / (v - u).squaredNorm(), 0.0, 1.0);
                    d = std::min(d, (p - (u + s * (v - u))).norm());
                }
                brute = std::min(brute, d);
            }
            const SurfacePoint warm = t.closest_point(p, reach, cache);
            const SurfacePoint cold = t.closest_point(p, reach);
            ASSERT_EQ(warm.found, brute <= reach) << "path " << path << " step " << k;
            ASSERT_EQ(cold.found, warm.found);
            if (!warm.found) continue;
            ++found;
            EXPECT_NEAR(warm.distance_m, brute, 1e-9) << "path " << path << " step " << k;
            EXPECT_EQ(warm.distance_m, cold.distance_m);
        }
    }
    EXPECT_GT(found, 600) << "most wheel centres are within reach of the surface";
}

TEST(Events, ATiltBeyondTheLimitFromTheStartIsTheStartsAndReportedOnce) {
    const RoverModel m = builtin_mer();
    const double over = rad_to_deg(m.max_tilt_rad) + 2.0;
    const Terrain t = build_or_die(tilted_plane(deg_to_rad(over), deg_to_rad(90.0), 8.0, 0.25));
    const Rehearsal r = rehearse(m, t, {arc_command(1.0), turn_command(20, false), arc_command(1.0)}, {0, 0, 0});
    ASSERT_EQ(count_code(r, "tilt"), 1) << "a condition that persists is reported when it starts";
    for (const Event& e : r.events)
        if (e.code == "tilt") { EXPECT_EQ(e.command, -1) << "it started at the start pose, not in command 1"; }
}

TEST(Events, ATiltJustInsideTheLimitIsNoViolation) {
    const RoverModel m = builtin_mer();
    const double under = rad_to_deg(m.max_tilt_rad) - 0.5, over = rad_to_deg(m.max_tilt_rad) + 0.5;
    const Terrain a = build_or_die(tilted_plane(deg_to_rad(under), deg_to_rad(90.0), 8.0, 0.25));
    const Terrain b = build_or_die(tilted_plane(deg_to_rad(over), deg_to_rad(90.0), 8.0, 0.25));
    EXPECT_EQ(count_code(rehearse(m, a, {arc_command(1.0)}, {0, 0, 0}), "tilt"), 0);
    EXPECT_EQ(count_code(rehearse(m, b, {arc_command(1.0)}, {0, 0, 0}), "tilt"), 1);
}

}  // namespace
}  // namespace traverse
