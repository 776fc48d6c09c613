// Zones written as GeoJSON (zones_geojson_text, what the editor saves) read
// back by load_zones as the same zones: names, parts, holes, and so the same
// answer to "is this point inside?".
#include "assets/scenario_io.hpp"
#include "sim/zones.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include <unistd.h>

using namespace traverse;
namespace fs = std::filesystem;

namespace {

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
        for (const Vec2 q : {Vec2(0.5, 0.5), Vec2(2, 2), Vec2(10.5, 0.5), Vec2(-2, -2.5), Vec2(6, 6)})
            for (size_t k = 0; k < 2; ++k) EXPECT_EQ(contains(back[k], q), contains(zones[k], q)) << q.transpose();
        EXPECT_TRUE(contains(back[0], Vec2(0.5, 0.5)));
        EXPECT_FALSE(contains(back[0], Vec2(2, 2)));
    }
}
