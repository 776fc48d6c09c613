// The traverse command line as a user meets it: exit codes (0 ok, 1 problem
// found, 2 bad input), file:line:col errors, the output files of rehearse.
#include "tests/cli_run.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cstdio>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace fs = std::filesystem;

namespace {

using traverse::testing_cli::CliRun;
using traverse::testing_cli::slurp;

using traverse::testing_cli::run_traverse;

class Cli : public ::testing::Test {
protected:
    void SetUp() override {
        dir_ = fs::temp_directory_path() / ("traverse_cli_" + std::to_string(::getpid()) + "_" +
                                            ::testing::UnitTest::GetInstance()->current_test_info()->name());
        fs::remove_all(dir_);
        fs::create_directories(dir_);
        // A 20 x 20 m flat OBJ terrain.
        std::ofstream(dir_ / "flat.obj") << "v -10 -10 0\nv 10 -10 0\nv 10 10 0\nv -10 10 0\nf 1 2 3\nf 1 3 4\n";
    }
    void TearDown() override { fs::remove_all(dir_); }

    std::string scenario(const std::string& seq, const std::string& extra = "") {
        std::ofstream(dir_ / "drive.seq") << seq;
        std::ofstream(dir_ / "scenario.json") << R"({"terrain": "flat.obj", "rover": "mer", "sequence": "drive.seq",)"
                                              << extra << R"( "start": {"x": -5, "y": 1, "yaw_deg": 0}})";
        return (dir_ / "scenario.json").string();
    }
    fs::path dir_;
};

}  // namespace

TEST_F(Cli, RehearseWritesTrajectoryAndSummary) {
    const std::string sc = scenario("ARC length=2\nTURN by=90\nARC length=1\n");
    const CliRun r = run_traverse("rehearse " + sc + " --out " + (dir_ / "out").string());
    ASSERT_EQ(r.code, 0) << r.output;
    const std::string csv = slurp(dir_ / "out/trajectory.csv");
    for (const char* col : {"time_s", "command", "progress", "x", "y", "z", "roll_deg", "pitch_deg", "yaw_deg",
                            "rocker_deg", "bogie_left_deg", "bogie_right_deg", "contact_lf_x", "contact_rr_z", "flags"})
        EXPECT_NE(csv.find(col), std::string::npos) << col;
    const auto s = nlohmann::json::parse(slurp(dir_ / "out/summary.json"));
    EXPECT_NEAR(s["end"]["x"].get<double>(), -3.0, 1e-6);
    EXPECT_NEAR(s["end"]["y"].get<double>(), 2.0, 1e-6);
    EXPECT_NEAR(s["end"]["yaw_deg"].get<double>(), 90.0, 1e-9);
    EXPECT_NEAR(s["distance_m"].get<double>(), 3.0, 1e-6);
    EXPECT_NEAR(s["max_tilt_deg"].get<double>(), 0.0, 1e-6);
    EXPECT_TRUE(s["violations"].empty());
    EXPECT_EQ(s["poses"].get<int>(), 1 + 200 + 180 + 100);
    EXPECT_TRUE(s.contains("wall_s"));
}

TEST_F(Cli, MerFrameSwapsAxesAndHeading) {
    const std::string sc = scenario("ARC length=2\n");
    ASSERT_EQ(run_traverse("rehearse " + sc + " --out " + (dir_ / "site").string()).code, 0);
    // The same start given in MER's frame: x north, y east, heading clockwise from north.
    std::ofstream(dir_ / "mer.json") << R"({"terrain": "flat.obj", "rover": "mer", "sequence": "drive.seq",)"
                                     << R"( "start": {"x": 1, "y": -5, "yaw_deg": 90}})";
    const CliRun r = run_traverse("rehearse " + (dir_ / "mer.json").string() + " --frame mer --out " + (dir_ / "mer").string());
    ASSERT_EQ(r.code, 0) << r.output;
    const auto a = nlohmann::json::parse(slurp(dir_ / "site/summary.json"))["end"];
    const auto b = nlohmann::json::parse(slurp(dir_ / "mer/summary.json"))["end"];
    EXPECT_NEAR(b["x"].get<double>(), a["y"].get<double>(), 1e-9);
    EXPECT_NEAR(b["y"].get<double>(), a["x"].get<double>(), 1e-9);
    EXPECT_NEAR(b["z"].get<double>(), -a["z"].get<double>(), 1e-9);
    EXPECT_NEAR(b["yaw_deg"].get<double>(), 90.0 - a["yaw_deg"].get<double>(), 1e-9);
    EXPECT_EQ(r.output.find("zones are read in the site frame"), std::string::npos) << "no zones, no note";
    // Zones stay in the site frame (GeoJSON's): said once, not silently.
    std::ofstream(dir_ / "ko.geojson")
        << R"({"type": "FeatureCollection", "features": [{"type": "Feature", "properties": {"name": "far"},)"
        << R"( "geometry": {"type": "Polygon", "coordinates": [[[40, 40], [41, 40], [41, 41], [40, 41], [40, 40]]]}}]})";
    std::ofstream(dir_ / "merz.json") << R"({"terrain": "flat.obj", "rover": "mer", "sequence": "drive.seq",)"
                                      << R"( "keepout": "ko.geojson", "start": {"x": 1, "y": -5, "yaw_deg": 90}})";
    const CliRun z = run_traverse("rehearse " + (dir_ / "merz.json").string() + " --frame mer --out " + (dir_ / "merz").string());
    ASSERT_EQ(z.code, 0) << z.output;
    EXPECT_NE(z.output.find("ko.geojson: zones are read in the site frame"), std::string::npos) << z.output;
}

TEST_F(Cli, AnUnknownBuiltInRoverIsTheScenariosError) {
    scenario("ARC length=1\n");  // writes drive.seq
    std::ofstream(dir_ / "cur.json") << R"({"terrain": "flat.obj", "rover": "curiosity", "sequence": "drive.seq",)"
                                     << R"( "start": {"x": 0, "y": 0, "yaw_deg": 0}})";
    const CliRun r = run_traverse("rehearse " + (dir_ / "cur.json").string() + " --out " + (dir_ / "cur").string());
    EXPECT_EQ(r.code, 2) << r.output;
    EXPECT_NE(r.output.find("cur.json: at /rover: no built-in rover is called \"curiosity\""), std::string::npos)
        << r.output;
}

TEST_F(Cli, BadSequenceIsExit2WithFileLineColumn) {
    const std::string sc = scenario("ARC length=1\nARC lenght=2\n");
    const CliRun r = run_traverse("rehearse " + sc + " --out " + (dir_ / "out").string());
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.output.find("drive.seq:2:5: unknown parameter 'lenght'"), std::string::npos) << r.output;
}

TEST_F(Cli, BadScenarioNamesTheField) {
    std::ofstream(dir_ / "s.json") << R"({"terrain": "flat.obj", "rover": "mer", "sequence": "missing.seq", "start": {"x": "a", "y": 0}})";
    const CliRun r = run_traverse("rehearse " + (dir_ / "s.json").string());
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.output.find("/sequence"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("/start/x"), std::string::npos) << r.output;
}

// A scenario written on Windows names its files with backslashes: the
// missing file's error says to write '/'.
TEST_F(Cli, AWindowsPathIsMissingWithAHintAtTheSeparator) {
    fs::create_directories(dir_ / "sub");
    std::ofstream(dir_ / "sub" / "drive.seq") << "ARC length=1\n";
    std::ofstream(dir_ / "w.json") << R"({"terrain": "flat.obj", "rover": "mer", "sequence": "sub\\drive.seq", "start": {"x": 0, "y": 0}})";
    const CliRun r = run_traverse("rehearse " + (dir_ / "w.json").string());
    EXPECT_EQ(r.code, 2) << r.output;
    EXPECT_NE(r.output.find("/sequence"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("write folders with '/'"), std::string::npos) << r.output;
}

// Python tools write an absent optional file as None, so null: it is absent
// (it was refused as "expected a string"); the required ones stay required.
TEST_F(Cli, AnOptionalFileWrittenAsNullIsAbsent) {
    std::ofstream(dir_ / "drive.seq") << "ARC length=1\n";
    std::ofstream(dir_ / "n.json") << R"({"terrain": "flat.obj", "rover": "mer", "sequence": "drive.seq", "keepout": null,)"
                                   << R"( "materials": null, "model": null, "keepin": null, "start": {"x": 0, "y": 0, "yaw_deg": 0}})";
    CliRun r = run_traverse("rehearse " + (dir_ / "n.json").string() + " --out " + (dir_ / "o").string());
    EXPECT_EQ(r.code, 0) << r.output;
    std::ofstream(dir_ / "m.json") << R"({"terrain": "flat.obj", "rover": "mer", "sequence": null, "start": {"x": 0, "y": 0, "yaw_deg": 0}})";
    r = run_traverse("rehearse " + (dir_ / "m.json").string() + " --out " + (dir_ / "o2").string());
    EXPECT_EQ(r.code, 2) << r.output;
    EXPECT_NE(r.output.find("/sequence"), std::string::npos) << r.output;
}

TEST_F(Cli, KeepOutViolationIsExit1AndKeepsThePath) {
    std::ofstream(dir_ / "zones.geojson")
        << R"({"type": "FeatureCollection", "features": [{"type": "Feature", "properties": {"name": "dune"},)"
        << R"( "geometry": {"type": "Polygon", "coordinates": [[[-2, 0], [0, 0], [0, 2], [-2, 2], [-2, 0]]]}}]})";
    const std::string sc = scenario("ARC length=6\n", R"( "keepout": "zones.geojson",)");
    const CliRun r = run_traverse("rehearse " + sc + " --out " + (dir_ / "out").string());
    EXPECT_EQ(r.code, 1) << r.output;
    EXPECT_NE(r.output.find("keep-out zone 'dune'"), std::string::npos) << r.output;
    const auto s = nlohmann::json::parse(slurp(dir_ / "out/summary.json"));
    ASSERT_EQ(s["violations"].size(), 1u);
    EXPECT_EQ(s["violations"][0]["code"], "keepout");
    EXPECT_NEAR(s["end"]["x"].get<double>(), -2.0, 0.011);
    EXPECT_FALSE(s["completed"].get<bool>());
}

TEST_F(Cli, MissingFileAndBadUsageAreExit2) {
    EXPECT_EQ(run_traverse("rehearse " + (dir_ / "nope.json").string()).code, 2);
    EXPECT_EQ(run_traverse("rehearse").code, 2);
    EXPECT_EQ(run_traverse("fly").code, 2);
    EXPECT_EQ(run_traverse("rehearse --help").code, 0);
}

TEST_F(Cli, TheDefaultScenarioRehearsesCleanly) {
    const std::string sc = std::string(TRAVERSE_ASSETS_DIR) + "/scenarios/default/scenario.json";
    const CliRun r = run_traverse("rehearse " + sc + " --quiet --out " + (dir_ / "out").string());
    EXPECT_EQ(r.code, 0) << r.output;
    const auto s = nlohmann::json::parse(slurp(dir_ / "out/summary.json"));
    EXPECT_TRUE(s["completed"].get<bool>());
    EXPECT_GT(s["distance_m"].get<double>(), 20.0);
}

TEST_F(Cli, AStartOffTheTerrainIsBadInputNamingTheExtent) {
    std::ofstream(dir_ / "drive.seq") << "ARC length=1\n";
    std::ofstream(dir_ / "s.json") << R"({"terrain": "flat.obj", "rover": "mer", "sequence": "drive.seq",)"
                                   << R"( "start": {"x": 100, "y": 0, "yaw_deg": 0}})";
    const CliRun r = run_traverse("rehearse " + (dir_ / "s.json").string() + " --out " + (dir_ / "out").string());
    EXPECT_EQ(r.code, 2) << r.output;
    EXPECT_NE(r.output.find("at /start: the start (100.00, 0.00) is not on the terrain (it spans x -10.0..10.0"),
              std::string::npos)
        << r.output;
    // Within the terrain's extent but over a gap in it: a hole, not "off the terrain".
    std::ofstream(dir_ / "gap.obj") << "v -10 -10 0\nv -1 -10 0\nv -1 10 0\nv -10 10 0\nv 1 -10 0\nv 10 -10 0\nv 10 10 0\n"
                                       "v 1 10 0\nf 1 2 3\nf 1 3 4\nf 5 6 7\nf 5 7 8\n";
    std::ofstream(dir_ / "g.json") << R"({"terrain": "gap.obj", "rover": "mer", "sequence": "drive.seq",)"
                                   << R"( "start": {"x": 0, "y": 0, "yaw_deg": 0}})";
    const CliRun hole = run_traverse("rehearse " + (dir_ / "g.json").string() + " --out " + (dir_ / "out").string());
    EXPECT_EQ(hole.code, 2) << hole.output;
    EXPECT_NE(hole.output.find("at /start: there is no surface under the start (0.00, 0.00): it is within the terrain's extent but over a hole or gap"), std::string::npos)
        << hole.output;
    EXPECT_EQ(hole.output.find("stands on its side"), std::string::npos) << hole.output;
    // A Y-up OBJ read z-up stands on its side: a 20 x 20 m field with 2 m of
    // relief becomes 20 m tall in z and 2 m deep in y; that is said.
    {
        std::ofstream yup(dir_ / "yup.obj");
        for (int j = 0; j <= 10; ++j)
            for (int i = 0; i <= 10; ++i) yup << "v " << 2 * i - 10 << " " << std::sin(0.7 * i) * std::cos(0.5 * j) << " " << 2 * j - 10 << "\n";
        for (int j = 0; j < 10; ++j)
            for (int i = 0; i < 10; ++i) {
                const int a = j * 11 + i + 1;
                yup << "f " << a << " " << a + 1 << " " << a + 12 << "\nf " << a << " " << a + 12 << " " << a + 11 << "\n";
            }
    }
    std::ofstream(dir_ / "yup.json") << R"({"terrain": "yup.obj", "rover": "mer", "sequence": "drive.seq",)"
                                     << R"( "start": {"x": 0, "y": 0.5, "yaw_deg": 0}})";
    const CliRun side = run_traverse("rehearse " + (dir_ / "yup.json").string() + " --out " + (dir_ / "out").string());
    EXPECT_EQ(side.code, 2) << side.output;
    EXPECT_NE(side.output.find("The terrain stands on its side: 20.0 m tall (z)"), std::string::npos) << side.output;
    EXPECT_NE(side.output.find("exported Y-up"), std::string::npos) << side.output;
    // A heading past 100 turns is refused where it is written.
    std::ofstream(dir_ / "y.json") << R"({"terrain": "flat.obj", "rover": "mer", "sequence": "drive.seq",)"
                                   << R"( "start": {"x": 0, "y": 0, "yaw_deg": 1e17}})";
    const CliRun yaw = run_traverse("rehearse " + (dir_ / "y.json").string() + " --out " + (dir_ / "out").string());
    EXPECT_EQ(yaw.code, 2) << yaw.output;
    EXPECT_NE(yaw.output.find("at /start/yaw_deg: a heading of"), std::string::npos) << yaw.output;
}

TEST_F(Cli, AMisspeltScenarioKeyIsWarnedWithASuggestion) {
    const std::string sc = scenario("ARC length=1\n", R"( "keep_out": "zones.geojson",)");
    const CliRun r = run_traverse("rehearse " + sc + " --out " + (dir_ / "out").string());
    EXPECT_EQ(r.code, 0) << r.output;
    EXPECT_NE(r.output.find("warning: " + sc + ": at /keep_out: unknown key ignored; did you mean \"keepout\"?"),
              std::string::npos)
        << r.output;
}

TEST_F(Cli, NonFiniteStepsAreRefused) {
    const std::string sc = scenario("ARC length=1\n");
    EXPECT_EQ(run_traverse("rehearse " + sc + " --step-m nan").code, 2);
    EXPECT_EQ(run_traverse("rehearse " + sc + " --step-deg inf").code, 2);
}

TEST_F(Cli, MessagesNumberCommandsFromOneAndQuoteTheLine) {
    std::ofstream(dir_ / "zones.geojson")
        << R"({"type": "FeatureCollection", "features": [{"type": "Feature", "properties": {"name": "dune"},)"
        << R"( "geometry": {"type": "Polygon", "coordinates": [[[-2, 0], [0, 0], [0, 2], [-2, 2], [-2, 0]]]}}]})";
    const std::string sc = scenario("# approach\nTURN by=0\nARC length=6\n", R"( "keepout": "zones.geojson",)");
    const CliRun r = run_traverse("rehearse " + sc + " --out " + (dir_ / "out").string());
    EXPECT_EQ(r.code, 1);
    EXPECT_NE(r.output.find("violation: command 2 of 2 (" + (dir_ / "drive.seq").string() + ":3: ARC length=6)"),
              std::string::npos)
        << r.output;
}

TEST_F(Cli, MerFrameHeadingsAreClockwiseFromNorth) {
    std::ofstream(dir_ / "drive.seq") << "TURN heading=90\n";  // east, in MER's convention
    std::ofstream(dir_ / "mer.json") << R"({"terrain": "flat.obj", "rover": "mer", "sequence": "drive.seq",)"
                                     << R"( "start": {"x": 0, "y": 0, "yaw_deg": 0}})";  // facing north
    const CliRun r = run_traverse("rehearse " + (dir_ / "mer.json").string() + " --frame mer --out " + (dir_ / "mer").string());
    ASSERT_EQ(r.code, 0) << r.output;
    const auto s = nlohmann::json::parse(slurp(dir_ / "mer/summary.json"));
    EXPECT_NEAR(s["end"]["yaw_deg"].get<double>(), 90.0, 1e-9);
    // It turned the short way, clockwise through 90 degrees: 180 steps of 0.5.
    EXPECT_EQ(s["poses"].get<int>(), 1 + 180);
}
