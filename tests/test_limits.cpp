// Resource limits and non-finite input: each is refused with a sentence that
// names the file and the place, before the reader does the expensive work.
#include "assets/dem_write.hpp"
#include "assets/model_io.hpp"
#include "assets/rover_io.hpp"
#include "assets/scenario_io.hpp"
#include "assets/telemetry_io.hpp"
#include "assets/terrain_io.hpp"
#include "sequence/parser.hpp"

#include <gtest/gtest.h>
#include <unistd.h>
#include <zlib.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;
using namespace traverse;

class Limits : public ::testing::Test {
protected:
    void SetUp() override {
        dir_ = fs::temp_directory_path() / ("traverse-limits-" + std::to_string(getpid()) + "-" +
                                            ::testing::UnitTest::GetInstance()->current_test_info()->name());
        fs::create_directories(dir_);
    }
    void TearDown() override {
        std::error_code ec;
        fs::remove_all(dir_, ec);
    }
    std::string write(const std::string& name, const std::string& bytes) const {
        const fs::path p = dir_ / name;
        std::ofstream(p, std::ios::binary) << bytes;
        return p.string();
    }
    fs::path dir_;
};

// Every error's text, one per line.
template <typename T>
std::string all_errors(const Loaded<T>& r) {
    std::string s;
    for (const Diagnostic& d : r.errors) s += format(d) + "\n";
    return s;
}

template <typename T>
bool refused_with(const Loaded<T>& r, const std::string& needle) {
    return !r.ok() && all_errors(r).find(needle) != std::string::npos;
}

// A PNG that declares width x height 16-bit grey pixels but carries no pixel
// data: only a decoder that trusts the header would allocate for it.
std::string png_header_only(uint32_t width, uint32_t height) {
    auto be32 = [](uint32_t v) {
        return std::string{char(v >> 24), char(v >> 16), char(v >> 8), char(v)};
    };
    auto chunk = [&](const std::string& type, const std::string& data) {
        const std::string td = type + data;
        const uint32_t crc = uint32_t(crc32(0, reinterpret_cast<const Bytef*>(td.data()), uInt(td.size())));
        return be32(uint32_t(data.size())) + td + be32(crc);
    };
    const std::string ihdr = be32(width) + be32(height) + std::string{char(16), char(0), char(0), char(0), char(0)};
    return std::string("\x89PNG\r\n\x1a\n", 8) + chunk("IHDR", ihdr) + chunk("IEND", "");
}

// ------------------------------------------------------------- terrain ----

TEST_F(Limits, DemWhoseSideIsAbsurdIsRefusedFromItsHeader) {
    write("huge.png", png_header_only(200'000, 200'000));
    const std::string dem = write("huge.dem.json", R"({"dem": "huge.png", "cell_m": 1, "origin": [0, 0], "z_range": [0, 1]})");
    const auto r = load_terrain_mesh(dem);
    EXPECT_TRUE(refused_with(r, "200000 x 200000")) << all_errors(r);
    EXPECT_TRUE(refused_with(r, "huge.dem.json")) << all_errors(r);
}

TEST_F(Limits, DemThatWouldNeedTooMuchMemoryIsRefusedBeforeDecoding) {
    // 6,000 x 6,000 cells: inside the side limit; as a height grid about
    // 24 bytes a cell (820 MiB), over a 256 MiB budget.
    write("big.png", png_header_only(6'000, 6'000));
    const std::string dem = write("big.dem.json", R"({"dem": "big.png", "cell_m": 1, "origin": [0, 0], "z_range": [0, 1]})");
    TerrainLimits tight;
    tight.max_memory_bytes = uint64_t(256) << 20;
    const auto r = load_terrain(dem, tight);
    EXPECT_TRUE(refused_with(r, "MiB to load and index")) << all_errors(r);
    EXPECT_GT(estimate_dem_bytes(6'000, 6'000), tight.max_memory_bytes);
    // An 8M-triangle DEM (2,000 x 2,000 cells) opens in under 200 MB.
    EXPECT_LT(estimate_dem_bytes(2'000, 2'000), uint64_t(200) << 20);
}

TEST_F(Limits, ADemAsAMeshCostsWhatAMeshCosts) {
    // 100 x 100 cells: 240 kB as a height grid, about 3.3 MB as 19,602
    // indexed triangles. A 1 MiB budget opens the grid and refuses the mesh.
    DemGrid d;
    d.width = d.height = 100;
    d.cell_m = 0.5;
    d.heights_m.assign(100 * 100, 0.0);
    for (size_t i = 0; i < d.heights_m.size(); ++i) d.heights_m[i] = 0.01 * double(i % 37);
    std::string err;
    ASSERT_TRUE(write_dem((dir_ / "small").string(), d, &err)) << err;
    TerrainLimits tight;
    tight.max_memory_bytes = uint64_t(1) << 20;
    const auto grid = load_terrain((dir_ / "small").string() + ".dem.json", tight);
    ASSERT_TRUE(grid.ok()) << all_errors(grid);
    EXPECT_EQ(grid.value->triangle_count(), 2u * 99 * 99);
    const auto mesh = load_terrain_mesh((dir_ / "small").string() + ".dem.json", tight);
    EXPECT_TRUE(refused_with(mesh, "as a mesh")) << all_errors(mesh);
}

TEST_F(Limits, MeshOverTheMemoryBudgetIsRefusedBeforeIndexing) {
    std::string obj;
    const int n = 40;
    for (int y = 0; y < n; ++y)
        for (int x = 0; x < n; ++x) obj += "v " + std::to_string(x) + " " + std::to_string(y) + " 0\n";
    for (int y = 0; y + 1 < n; ++y)
        for (int x = 0; x + 1 < n; ++x) {
            const int a = y * n + x + 1;
            obj += "f " + std::to_string(a) + " " + std::to_string(a + 1) + " " + std::to_string(a + n + 1) + "\n";
            obj += "f " + std::to_string(a) + " " + std::to_string(a + n + 1) + " " + std::to_string(a + n) + "\n";
        }
    const std::string path = write("grid.obj", obj);
    TerrainLimits tight;
    tight.max_memory_bytes = 64 << 10;  // 64 KiB: this 3,042-triangle mesh needs ~0.5 MiB
    const auto refused = load_terrain(path, tight);
    EXPECT_TRUE(refused_with(refused, "3,042 triangles")) << all_errors(refused);
    EXPECT_TRUE(load_terrain(path).ok());
}

// ----------------------------------------------------------- telemetry ----

const std::string kTelemetryHeader = "time_s,command,progress,x,y,z,roll_deg,pitch_deg,yaw_deg\n";

TEST_F(Limits, TelemetryWithTooManyRowsIsRefusedBeforeParsing) {
    std::string text = kTelemetryHeader;
    text.reserve(text.size() + 20 * (kMaxTelemetryRows + 1));
    for (size_t i = 0; i <= kMaxTelemetryRows; ++i) text += "0,0,0,0,0,0,0,0,0\n";
    text += "0,0,0,0,0,0,0,0,0";  // no final newline: one more row
    const auto r = parse_telemetry(text, "big.csv");
    EXPECT_TRUE(refused_with(r, "at most 1000000 rows")) << all_errors(r);
    EXPECT_TRUE(refused_with(r, "big.csv"));

    const std::string three = kTelemetryHeader + "0,0,0,0,0,0,0,0,0\n1,0,0,0,0,0,0,0,0\n2,0,0,0,0,0,0,0,0\n";
    EXPECT_TRUE(parse_telemetry(three, "t.csv", FrameConvention::Site, 3).ok());
    EXPECT_TRUE(refused_with(parse_telemetry(three + "3,0,0,0,0,0,0,0,0\n", "t.csv", FrameConvention::Site, 3),
                             "at most 3 rows"));
}

TEST_F(Limits, NonFiniteTelemetryIsRefusedWithLineAndColumn) {
    const auto r = parse_telemetry(kTelemetryHeader + "0,0,0,1,nan,0,0,0,0\n", "t.csv");
    EXPECT_TRUE(refused_with(r, "t.csv:2:5:")) << all_errors(r);
    const auto inf = parse_telemetry("time_s,command,progress,x,y,z,roll_deg,pitch_deg,yaw_deg,vo\n"
                                     "0,0,0,1,1,0,0,0,0,-inf\n",
                                     "t.csv");
    EXPECT_TRUE(refused_with(inf, "t.csv:2:10:")) << all_errors(inf);
    // Text in an extra column (trajectory.csv's flags) is not a number, not an error.
    EXPECT_TRUE(parse_telemetry("time_s,command,progress,x,y,z,roll_deg,pitch_deg,yaw_deg,flags\n"
                                "0,0,0,1,1,0,0,0,0,lift\n1,0,1,2,1,0,0,0,0,\n",
                                "t.csv")
                    .ok());
}

// ------------------------------------------------------------ sequence ----

TEST(SequenceLimits, AMillionCommandsAreRefused) {
    std::string text;
    text.reserve(11 * 1'000'000);
    for (int i = 0; i < 1'000'000; ++i) text += "TURN by=1\n";
    const auto r = parse_sequence(text, "million.seq");
    EXPECT_TRUE(refused_with(r, "more than 100000 commands")) << all_errors(r);
    EXPECT_TRUE(refused_with(r, "million.seq:100001:"));
}

TEST(SequenceLimits, AnArcOfABillionMetresIsRefused) {
    const auto r = parse_sequence("TURN by=10\nARC length=1e9\n", "far.seq");
    EXPECT_TRUE(refused_with(r, "far.seq:2:")) << all_errors(r);
    EXPECT_TRUE(refused_with(r, "1000 m limit")) << all_errors(r);
}

TEST(SequenceLimits, NonFiniteNumbersAreRefused) {
    for (const char* text : {"ARC length=nan", "ARC length=1 radius=inf", "TURN by=-inf", "TURN heading=NaN",
                             "ARC length=1e999"}) {
        const auto r = parse_sequence(text, "n.seq");
        EXPECT_TRUE(refused_with(r, "n.seq:1:")) << text << ": " << all_errors(r);
    }
}

// ------------------------------------------------------ JSON documents ----
//
// JSON has no NaN literal; a NaN reaches a reader as an overflowing number
// (1e999 parses to infinity) or as the bare word NaN, which is invalid JSON.

TEST_F(Limits, NonFiniteScenarioStartIsRefusedWithItsPath) {
    write("t.obj", "");
    write("d.seq", "");
    for (const char* start : {R"({"x": 1e999, "y": 0})", R"({"x": 0, "y": -1e999})", R"({"x": 0, "y": 0, "yaw_deg": 1e400})"}) {
        const std::string path = write("s.json", std::string(R"({"terrain": "t.obj", "rover": "mer", "sequence": "d.seq",
 "start": )") +
                                                     start + "}");
        const auto r = load_scenario(path);
        EXPECT_TRUE(refused_with(r, "s.json")) << start;
        EXPECT_TRUE(refused_with(r, "s.json:2:") || refused_with(r, "/start/")) << start << ": " << all_errors(r);
    }
    const std::string bare = write("nan.json", R"({"terrain": "t.obj", "rover": "mer", "sequence": "d.seq",
 "start": {"x": NaN, "y": 0}})");
    const auto r = load_scenario(bare);
    EXPECT_TRUE(refused_with(r, "nan.json:2:")) << all_errors(r);
}

// A start height another tool wrote is read but not used: said at its path.
TEST_F(Limits, AStartHeightIsWarnedAsUnused) {
    write("t.obj", "");
    write("d.seq", "");
    const std::string path = write("z.json", R"({"terrain": "t.obj", "rover": "mer", "sequence": "d.seq",
 "start": {"x": 0, "y": 0, "z": 5, "yaw_deg": 0}})");
    const auto r = load_scenario(path);
    ASSERT_TRUE(r.ok()) << all_errors(r);
    bool warned = false;
    for (const auto& w : r.warnings) warned |= w.where == "/start/z" && w.message.find("not used") != std::string::npos;
    EXPECT_TRUE(warned);
}

TEST_F(Limits, NonFiniteRoverModelIsRefusedWithItsPath) {
    Json j = rover_to_json(builtin_mer());
    const std::string text = j.dump();
    for (const char* key : {"wheel_radius_m", "drive_speed_mps", "max_tilt_deg"}) {
        Json bad = j;
        bad[key] = std::numeric_limits<double>::infinity();  // what 1e999 parses to
        const auto r = rover_from_json(bad, "r.json");
        EXPECT_TRUE(refused_with(r, std::string("/") + key)) << key << ": " << all_errors(r);
    }
    Json axis = j;
    axis["joint_axis"] = {0.0, std::numeric_limits<double>::quiet_NaN(), 1.0};
    EXPECT_TRUE(refused_with(rover_from_json(axis, "r.json"), "/joint_axis"));
    const std::string path = write("r.json", R"({"name": "x", "wheel_radius_m": 1e999})");
    const auto loaded = load_rover(path, "");
    EXPECT_TRUE(refused_with(loaded, "r.json")) << all_errors(loaded);
    EXPECT_TRUE(refused_with(loaded, "r.json:1:33: number overflow: 1e999 is too large")) << all_errors(loaded);
}

TEST_F(Limits, NonFiniteModelParametersAreRefusedWithTheirPath) {
    const auto r = load_model_text(R"({"effects": [{"effect": "wheel_slip", "params": {"alpha": 0.2}},
                                                   {"effect": "downslope_slide", "params": {"beta": -1e999}}]})",
                                   "m.json");
    EXPECT_TRUE(refused_with(r, "m.json")) << all_errors(r);
    EXPECT_TRUE(refused_with(r, "m.json:2:")) << all_errors(r);
    ModelSpec spec;
    spec.effects.resize(1);
    spec.effects[0].effect = "downslope_slide";
    spec.effects[0].params = {{"beta", std::numeric_limits<double>::quiet_NaN()}};
    std::vector<Diagnostic> errors;
    ModelFile mf;
    mf.spec = spec;
    mf.std.resize(1);
    EXPECT_FALSE(build_model(mf, "m.json", nullptr, errors));
    Loaded<int> as_loaded;
    as_loaded.errors = errors;
    EXPECT_TRUE(refused_with(as_loaded, "m.json: at /effects/0/params/beta")) << all_errors(as_loaded);
}

TEST_F(Limits, NonFiniteDemDescriptorIsRefusedWithItsPath) {
    write("ok.png", png_header_only(4, 4));
    for (const char* field : {R"("cell_m": 1e999, "origin": [0, 0], "z_range": [0, 1])",
                              R"("cell_m": 1, "origin": [0, -1e999], "z_range": [0, 1])",
                              R"("cell_m": 1, "origin": [0, 0], "z_range": [0, 1e999])"}) {
        const std::string path = write("d.dem.json", std::string(R"({"dem": "ok.png", )") + field + "}");
        const auto r = load_terrain_mesh(path);
        EXPECT_TRUE(refused_with(r, "d.dem.json")) << field;
        EXPECT_TRUE(refused_with(r, "d.dem.json:1:")) << field << ": " << all_errors(r);
        EXPECT_TRUE(refused_with(r, "finite number is expected")) << field << ": " << all_errors(r);
    }
}

}  // namespace
