// Zones written as GeoJSON (zones_geojson_text, what the editor saves) read
// back by load_zones as the same zones: names, parts, holes, and so the same
// answer to "is this point inside?".
#include "app/world.hpp"
#include "assets/scenario_io.hpp"
#include "sim/zones.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include <unistd.h>

using namespace traverse;
namespace fs = std::filesystem;

namespace {

// A zones file of one Polygon feature with the given outer ring (GeoJSON text), read back.
Loaded<std::vector<Zone>> load_one_ring(const fs::path& path, const std::string& ring) {
    std::ofstream(path) << R"({"type": "FeatureCollection", "features": [{"type": "Feature", "properties": {},)"
                           R"( "geometry": {"type": "Polygon", "coordinates": [)" + ring + "]}}]}";
    return load_zones(path.string(), "name");
}

Ring square(double x0, double y0, double side) {
    return {{x0, y0}, {x0 + side, y0}, {x0 + side, y0 + side}, {x0, y0 + side}};
}

std::vector<Zone> round_trip(const std::vector<Zone>& zones, const char* property) {
    const fs::path path = fs::temp_directory_path() / ("traverse-zones-" + std::to_string(::getpid()) + ".geojson");
    std::ofstream(path) << zones_geojson_text(zones, property);
    Loaded<std::vector<Zone>> back = load_zones(path.string(), property);
    fs::remove(path);
    EXPECT_TRUE(back.ok());
    return back.ok() ? *back.value : std::vector<Zone>{};
}

}  // namespace

TEST(ZonesIo, WrittenZonesReadBackTheSame) {
    // A zone of two parts, the first with a hole; a second, single square.
    Zone a;
    a.name = "crater rim";
    a.parts.push_back({square(0, 0, 4), {square(1, 1, 2)}});
    a.parts.push_back({square(10, 0, 1), {}});
    Zone b;
    b.name = "rock";
    b.parts.push_back({{{-3, -3}, {-1, -3}, {-2, -1}}, {}});  // a triangle
    for (Zone* z : {&a, &b}) update_bounds(*z);
    const std::vector<Zone> zones{a, b};
    for (const char* property : {"name", "material"}) {
        SCOPED_TRACE(property);
        const std::vector<Zone> back = round_trip(zones, property);
        ASSERT_EQ(back.size(), 2u);
        for (size_t k = 0; k < 2; ++k) {
            EXPECT_EQ(back[k].name, zones[k].name);
            ASSERT_EQ(back[k].parts.size(), zones[k].parts.size());
            for (size_t p = 0; p < zones[k].parts.size(); ++p) {
                EXPECT_EQ(back[k].parts[p].outer, zones[k].parts[p].outer);  // the closing point is dropped again
                EXPECT_EQ(back[k].parts[p].holes, zones[k].parts[p].holes);
            }
        }
        // Inside the first part, in its hole, in the second part, in the triangle, outside all.
        for (const Vec2& q : {Vec2(0.5, 0.5), Vec2(2, 2), Vec2(10.5, 0.5), Vec2(-2, -2.5), Vec2(6, 6)})
            for (size_t k = 0; k < 2; ++k) EXPECT_EQ(contains(back[k], q), contains(zones[k], q)) << q.transpose();
        EXPECT_TRUE(contains(back[0], Vec2(0.5, 0.5)));
        EXPECT_FALSE(contains(back[0], Vec2(2, 2)));
    }
}

// A ring that crosses itself (a bow tie) has no clear inside: refused, naming
// the feature's ring and the two edges; a ring that only touches itself at a
// corner, and a concave one, are fine.
TEST(ZonesIo, ASelfCrossingRingIsRefusedWithTheEdgesThatCross) {
    const fs::path path = fs::temp_directory_path() / ("traverse-bowtie-" + std::to_string(::getpid()) + ".geojson");
    auto load = [&](const std::string& ring) { return load_one_ring(path, ring); };
    const auto bowtie = load("[[0, 0], [2, 2], [2, 0], [0, 2], [0, 0]]");
    ASSERT_FALSE(bowtie.ok());
    const std::string msg = bowtie.errors.front().where + " " + bowtie.errors.front().message;
    EXPECT_NE(msg.find("/features/0/geometry/coordinates/0"), std::string::npos) << msg;
    EXPECT_NE(msg.find("crosses itself"), std::string::npos) << msg;
    EXPECT_NE(msg.find("position 0 (0.000, 0.000)"), std::string::npos) << msg;  // edge 0-1 crosses edge 2-3
    EXPECT_NE(msg.find("position 2 (2.000, 0.000)"), std::string::npos) << msg;
    EXPECT_TRUE(load("[[0, 0], [4, 0], [4, 4], [2, 1], [0, 4], [0, 0]]").ok());  // concave
    // A long ring (a 20,000-gon) whose last edges cross its first: found too.
    std::string big = "[";
    const int n = 20000;
    for (int k = 0; k < n; ++k) {
        const double a = 2 * 3.14159265358979 * k / n;
        big += "[" + std::to_string(10 * std::cos(a)) + ", " + std::to_string(10 * std::sin(a)) + "], ";
    }
    EXPECT_TRUE(load(big + "[10, 0]]").ok());
    const auto crossed = load(big + "[5, -1], [12, 0.5], [10, 0]]");
    EXPECT_FALSE(crossed.ok());
    fs::remove(path);
}

// The one crossing rule the ring reader and check's keep-out distance share:
// a crossing strictly inside both segments; a touch, a T or an overlap along
// one line is not one (a ring may touch itself at a vertex).
TEST(Zones, SegmentsCrossOnlyStrictlyInsideBoth) {
    EXPECT_TRUE(segments_cross({0, 0}, {2, 2}, {0, 2}, {2, 0}));     // an X
    EXPECT_TRUE(segments_cross({0, 0}, {2, 2}, {2, 0}, {0, 2}));     // either order
    EXPECT_FALSE(segments_cross({0, 0}, {2, 0}, {1, 0}, {1, 3}));    // a T: an end on the other
    EXPECT_FALSE(segments_cross({0, 0}, {2, 0}, {2, 0}, {3, 1}));    // sharing an end
    EXPECT_FALSE(segments_cross({0, 0}, {2, 0}, {1, 0}, {3, 0}));    // collinear overlap
    EXPECT_FALSE(segments_cross({0, 0}, {2, 0}, {3, -1}, {3, 1}));   // the line crosses, the segment does not
    EXPECT_FALSE(segments_cross({0, 0}, {2, 0}, {0, 1}, {2, 1}));    // parallel
}

// A keep-in file with no corridor is refused: "inside one of these" over none
// would fail every pose, or (read as no rule) pass every one.
TEST(ZonesIo, AnEmptyKeepInFileIsRefusedNamingIt) {
    const std::string dir = TRAVERSE_SOURCE_DIR "/assets/data/scenarios/default";
    const fs::path tmp = fs::temp_directory_path() / ("traverse-keepin-" + std::to_string(::getpid()));
    fs::create_directories(tmp);
    std::ofstream(tmp / "none.geojson") << R"({"type": "FeatureCollection", "features": []})";
    std::ofstream(tmp / "scenario.json") << R"({"terrain": ")" << dir << R"(/site.dem.json", "rover": "mer",)"
                                         << R"( "sequence": ")" << dir << R"(/drive.seq", "keepin": "none.geojson",)"
                                         << R"( "start": {"x": -10.0, "y": -8.5, "yaw_deg": 0.0}})";
    WorldOptions o;
    o.quiet = true;
    const Loaded<World> w = load_world_diagnosed((tmp / "scenario.json").string(), o);
    ASSERT_FALSE(w.ok());
    const Diagnostic& d = w.errors.front();
    EXPECT_NE(d.file.find("none.geojson"), std::string::npos) << format(d);
    EXPECT_NE(d.message.find("no keep-in corridor"), std::string::npos) << format(d);
    fs::remove_all(tmp);
}

// GeoJSON rings repeat their first position at the end. One that does not
// is read as closed, with a warning naming the ring (a lost position would
// otherwise change the zone silently).
TEST(ZonesIo, AnUnclosedRingIsReadAsClosedWithAWarning) {
    const fs::path path = fs::temp_directory_path() / ("traverse-open-ring-" + std::to_string(::getpid()) + ".geojson");
    auto load = [&](const std::string& ring) { return load_one_ring(path, ring); };
    const auto closed = load("[[0, 0], [2, 0], [2, 2], [0, 2], [0, 0]]");
    ASSERT_TRUE(closed.ok());
    EXPECT_TRUE(closed.warnings.empty());
    const auto open = load("[[0, 0], [2, 0], [2, 2], [0, 2]]");
    ASSERT_TRUE(open.ok());
    ASSERT_EQ(open.warnings.size(), 1u);
    EXPECT_EQ(open.warnings.front().where, "/features/0/geometry/coordinates/0");
    EXPECT_NE(open.warnings.front().message.find("not closed"), std::string::npos) << format(open.warnings.front());
    EXPECT_EQ(open.value->front().parts.front().outer, closed.value->front().parts.front().outer);
    fs::remove(path);
}

// A keep-out file given as the materials map (its features have a name, no
// material) is refused saying so; a materials file given as the keep-out
// zones is taken (a zone needs no name) with a warning that says what it
// looks like.
TEST(ZonesIo, AKeepOutFileAsMaterialsOrMaterialsAsKeepOutIsCalledOut) {
    const fs::path path = fs::temp_directory_path() / ("traverse-swapped-" + std::to_string(::getpid()) + ".geojson");
    auto write = [&](const char* props) {
        std::ofstream(path) << R"({"type": "FeatureCollection", "features": [{"type": "Feature", "properties": )" << props
                            << R"(, "geometry": {"type": "Polygon", "coordinates": [[[0, 0], [2, 0], [2, 2], [0, 0]]]}}]})";
    };
    write(R"({"name": "crater floor"})");
    const auto as_materials = load_zones(path.string(), "material");
    ASSERT_FALSE(as_materials.ok());
    EXPECT_NE(as_materials.errors.front().message.find("keep-out file"), std::string::npos) << format(as_materials.errors.front());
    EXPECT_EQ(as_materials.errors.front().where, "/features/0/properties/material");
    EXPECT_TRUE(load_zones(path.string(), "name").warnings.empty());
    write(R"({"material": "sand"})");
    const auto as_keepout = load_zones(path.string(), "name");
    ASSERT_TRUE(as_keepout.ok());
    ASSERT_EQ(as_keepout.warnings.size(), 1u);
    EXPECT_NE(as_keepout.warnings.front().message.find("materials file"), std::string::npos) << format(as_keepout.warnings.front());
    EXPECT_TRUE(load_zones(path.string(), "material").ok());
    EXPECT_TRUE(load_zones(path.string(), "material").warnings.empty());
    fs::remove(path);
}

// A goal or a keep-in corridor the terrain does not reach is almost always a
// typo or the wrong frame: a warning names it with the terrain's extent (the
// check still runs).
TEST(ZonesIo, AGoalOrAKeepInCorridorOffTheTerrainIsAWarning) {
    const std::string dir = TRAVERSE_SOURCE_DIR "/assets/data/scenarios/default";
    const fs::path tmp = fs::temp_directory_path() / ("traverse-goal-" + std::to_string(::getpid()));
    fs::create_directories(tmp);
    auto load = [&](double gx) {
        std::ofstream(tmp / "scenario.json") << R"({"terrain": ")" << dir << R"(/site.dem.json", "rover": "mer",)"
                                             << R"( "sequence": ")" << dir << R"(/drive.seq", "goal": {"x": )" << gx
                                             << R"(, "y": -8.5}, "start": {"x": -10.0, "y": -8.5, "yaw_deg": 0.0}})";
        WorldOptions o;
        o.quiet = true;
        return load_world_diagnosed((tmp / "scenario.json").string(), o);
    };
    auto goal_warnings = [](const Loaded<World>& w) {
        int n = 0;
        for (const Diagnostic& d : w.warnings) n += d.where == "/goal";
        return n;
    };
    const Loaded<World> on = load(-5.0);
    ASSERT_TRUE(on.ok());
    EXPECT_EQ(goal_warnings(on), 0);
    const Loaded<World> off = load(5000.0);
    ASSERT_TRUE(off.ok());
    ASSERT_EQ(goal_warnings(off), 1);
    for (const Diagnostic& d : off.warnings)
        if (d.where == "/goal") { EXPECT_NE(d.message.find("not on the terrain"), std::string::npos) << format(d); }

    // A corridor in longitude/latitude-like numbers, far off the terrain.
    std::ofstream(tmp / "lane.geojson")
        << R"({"type": "FeatureCollection", "features": [{"type": "Feature", "properties": {"name": "lane"},)"
           R"( "geometry": {"type": "Polygon", "coordinates": [[[137.4, -4.6], [137.5, -4.6], [137.5, -4.5], [137.4, -4.6]]]}}]})";
    std::ofstream(tmp / "scenario.json") << R"({"terrain": ")" << dir << R"(/site.dem.json", "rover": "mer",)"
                                         << R"( "sequence": ")" << dir << R"(/drive.seq", "keepin": "lane.geojson",)"
                                         << R"( "start": {"x": -10.0, "y": -8.5, "yaw_deg": 0.0}})";
    WorldOptions o;
    o.quiet = true;
    const Loaded<World> lane = load_world_diagnosed((tmp / "scenario.json").string(), o);
    ASSERT_TRUE(lane.ok());
    int outside = 0;
    for (const Diagnostic& d : lane.warnings)
        outside += d.file.find("lane.geojson") != std::string::npos &&
                   d.message.find("keep-in corridor 'lane' lies wholly outside the terrain") != std::string::npos;
    EXPECT_EQ(outside, 1);
    fs::remove_all(tmp);
}
