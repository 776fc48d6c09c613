// tools/make_truth, the synthetic-truth generator that compare / diagnose /
// fit are proven on. Three things are checked:
//  1. kinematic agreement: with no effects and no noise, its independent rover
//     model and Traverse's `rehearse` agree on every terrain kind and on the
//     Gale GeoTIFF (the numbers are printed: docs/truth-generator.md quotes them);
//  2. every effect moves the truth as its law says, with the expected values
//     worked out here from the formula and the geometry, not read from output;
//  3. bad case files are refused with exit 2, naming the file and the field.
#include "tests/cli_run.hpp"

#include "assets/telemetry_io.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <numbers>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;
using Json = nlohmann::json;

namespace {

double rad(double deg) { return deg * std::numbers::pi / 180.0; }

// The docs/effects.md default slip table at the tilts these tests use.
constexpr double kS10 = 0.10, kS15 = 0.15;
// MER (assets/data/rovers/mer.json): mean wheel-centre distance from the
// rover origin, wheels at x = 0.66, 0, -0.6 and y = +-0.53.
const double kMeanWheelRadiusM = (std::hypot(0.66, 0.53) + 0.53 + std::hypot(0.6, 0.53)) / 3.0;

using ToolRun = traverse::testing_cli::CliRun;
using traverse::testing_cli::kMakeTruth;
using traverse::testing_cli::run_command;
using traverse::testing_cli::slurp;

// A CSV with a header, as name -> column of numbers (text cells read as NaN).
struct Csv {
    std::vector<std::string> names;
    std::vector<std::vector<double>> rows;
    double at(size_t row, const std::string& name) const {
        for (size_t i = 0; i < names.size(); ++i)
            if (names[i] == name) return rows[row][i];
        ADD_FAILURE() << "no column " << name;
        return NAN;
    }
};

Csv read_csv(const fs::path& p) {
    Csv c;
    std::ifstream f(p);
    std::string line;
    auto split = [](const std::string& s) {
        std::vector<std::string> out;
        std::stringstream ss(s);
        for (std::string cell; std::getline(ss, cell, ',');) out.push_back(cell);
        return out;
    };
    if (std::getline(f, line)) c.names = split(line);
    while (std::getline(f, line)) {
        std::vector<double> row;
        for (const std::string& cell : split(line)) {
            char* end = nullptr;
            const double v = std::strtod(cell.c_str(), &end);
            row.push_back(end != cell.c_str() ? v : NAN);
        }
        c.rows.push_back(row);
    }
    return c;
}

double wrap_deg(double d) { return std::remainder(d, 360.0); }

class TruthGenerator : public ::testing::Test {
protected:
    void SetUp() override {
        dir_ = fs::temp_directory_path() / ("traverse_truth_" + std::to_string(::getpid()) + "_" +
                                            ::testing::UnitTest::GetInstance()->current_test_info()->name());
        fs::remove_all(dir_);
        fs::create_directories(dir_);
        ASSERT_TRUE(fs::exists(kMakeTruth)) << kMakeTruth << " is not built";
    }
    void TearDown() override {
        if (!HasFailure()) fs::remove_all(dir_);
    }

    // Writes the case and generates it into dir_/name; returns the output folder.
    fs::path generate(const std::string& name, const Json& c, const std::string& extra_args = "") {
        const fs::path case_path = dir_ / (name + ".json");
        std::ofstream(case_path) << c.dump(2);
        const fs::path out = dir_ / name;
        const ToolRun r = run_command(kMakeTruth + " " + case_path.string() + " --out " + out.string() +
                          " --quiet " + extra_args);
        EXPECT_EQ(r.code, 0) << r.output;
        return out;
    }

    // The generator's noise-free end pose (truth.json).
    Json final_pose(const fs::path& out) { return Json::parse(slurp(out / "truth.json"))["final_pose"]; }

    fs::path dir_;
};

// A case: terrain, start and sequence, with no effects and no noise.
Json plain_case(const Json& terrain, double x, double y, double yaw_deg, const std::vector<std::string>& seq) {
    return {{"terrain", terrain}, {"start", {{"x", x}, {"y", y}, {"yaw_deg", yaw_deg}}}, {"sequence", seq}};
}

// ------------------------------------------------- kinematic agreement ----

struct AgreementCase {
    const char* name;
    Json c;
};

std::vector<AgreementCase> agreement_cases() {
    const std::string gale = std::string(TRAVERSE_SHARED_DIR) + "/data/terrains-real/gale-dem/gale_1m.tif";
    return {
        {"flat", plain_case({{"kind", "flat"}}, 0, 0, 0,
                            {"ARC length=6", "TURN by=90", "ARC length=5 radius=4", "TURN heading=-45",
                             "ARC length=6 radius=-6", "ARC length=-3"})},
        {"ramp", plain_case({{"kind", "ramp"}, {"slope_deg", 15}, {"uphill_deg", 0}}, 0, 0, 30,
                            {"ARC length=6", "TURN by=60", "ARC length=6 radius=-10", "TURN heading=180",
                             "ARC length=5", "TURN by=-90", "ARC length=4 radius=5", "ARC length=-3"})},
        // Along the 20-degree wall at mid radius, then up and down it, then
        // across the transitions to the floor and the rim.
        {"crater", [] {
             Json c = plain_case({{"kind", "crater"}, {"radius_m", 10}, {"wall_deg", 20}, {"wall_width_m", 6}, {"taper_m", 2}},
                                 10, 0, 90,
                                 {"ARC length=8 radius=10", "TURN by=-90", "ARC length=2", "ARC length=-4",
                                  "TURN heading=45", "ARC length=6 radius=-8", "TURN by=120", "ARC length=5"});
             // Materials with no effect: the scenario must still load them.
             c["materials"] = {{{"material", "sand"}, {"polygon", {{8, -2}, {12, -2}, {12, 4}, {8, 4}}}}};
             return c;
         }()},
        {"plains", plain_case({{"kind", "plains"}, {"slope_deg", 5}, {"seed", 3}}, 0, 0, 0,
                              {"ARC length=8", "ARC length=6 radius=6", "TURN by=-120", "ARC length=7 radius=-12",
                               "TURN heading=0", "ARC length=4", "ARC length=-3"})},
        {"hills", plain_case({{"kind", "hills"}, {"seed", 5}}, 0, 0, 45,
                             {"ARC length=7", "ARC length=6 radius=-7", "TURN by=75", "ARC length=8 radius=20",
                              "TURN heading=270", "ARC length=5", "ARC length=-2"})},
        {"gale", plain_case({{"geotiff", gale}}, 8142575, -276622, 0,
                            {"ARC length=7", "ARC length=6 radius=-8", "TURN by=90", "ARC length=6 radius=15",
                             "TURN heading=200", "ARC length=4", "ARC length=-2"})},
    };
}

TEST_F(TruthGenerator, KinematicsAgreeWithRehearseOnEveryTerrain) {
    for (const AgreementCase& ac : agreement_cases()) {
        SCOPED_TRACE(ac.name);
        if (ac.c["terrain"].contains("geotiff") && !fs::exists(ac.c["terrain"]["geotiff"].get<std::string>())) {
            ADD_FAILURE() << "missing " << ac.c["terrain"]["geotiff"];
            continue;
        }
        const fs::path out = generate(ac.name, ac.c);
        const ToolRun r = run_command(std::string(TRAVERSE_BINARY) + " rehearse " + (out / "scenario.json").string() +
                          " --no-slip --quiet --out " + (out / "rehearsal").string());
        ASSERT_EQ(r.code, 0) << r.output;
        const Csv truth = read_csv(out / "truth.csv");
        const Csv model = read_csv(out / "rehearsal" / "trajectory.csv");
        // The rehearsal's rows by command, to look up equal progress.
        std::map<int, std::vector<size_t>> by_command;
        for (size_t i = 0; i < model.rows.size(); ++i) by_command[int(model.at(i, "command"))].push_back(i);

        const size_t commands = ac.c["sequence"].size();
        std::vector<bool> end_matched(commands, false);
        double wheel_m = 0, prev_progress = 0, worst_xy_per_10m = 0, worst_xy = 0, worst_yaw = 0, worst_z = 0,
               worst_att = 0;
        int prev_command = 0, matched = 0;
        for (size_t i = 1; i < truth.rows.size(); ++i) {
            const int k = int(truth.at(i, "command"));
            const double p = truth.at(i, "progress");
            // Wheel distance so far, from the sequence: what the tolerance scales with.
            const std::string cmd = ac.c["sequence"][size_t(k)].get<std::string>();
            if (k != prev_command) prev_progress = 0;
            if (cmd.rfind("ARC", 0) == 0) wheel_m += std::abs(std::stod(cmd.substr(cmd.find('=') + 1))) * (p - prev_progress);
            prev_command = k;
            prev_progress = p;
            for (size_t j : by_command[k]) {
                if (std::abs(model.at(j, "progress") - p) > 1e-7) continue;
                ++matched;
                if (p == 1.0) end_matched[size_t(k)] = true;
                const double dxy = std::hypot(model.at(j, "x") - truth.at(i, "x"), model.at(j, "y") - truth.at(i, "y"));
                const double dyaw = std::abs(wrap_deg(model.at(j, "yaw_deg") - truth.at(i, "yaw_deg")));
                worst_xy = std::max(worst_xy, dxy);
                worst_xy_per_10m = std::max(worst_xy_per_10m, dxy / std::max(wheel_m, 1.0) * 10.0);
                worst_yaw = std::max(worst_yaw, dyaw);
                worst_z = std::max(worst_z, std::abs(model.at(j, "z") - truth.at(i, "z")));
                worst_att = std::max({worst_att, std::abs(model.at(j, "roll_deg") - truth.at(i, "roll_deg")),
                                      std::abs(model.at(j, "pitch_deg") - truth.at(i, "pitch_deg"))});
                // A few millimetres per 10 m driven, about 0.1 degree of heading.
                EXPECT_LE(dxy, 0.001 + 0.0003 * wheel_m) << "command " << k << " progress " << p;
                EXPECT_LE(dyaw, 0.1) << "command " << k << " progress " << p;
                break;
            }
        }
        for (size_t k = 0; k < commands; ++k) EXPECT_TRUE(end_matched[k]) << "no rehearsal row at the end of command " << k;
        EXPECT_GT(matched, 100);
        std::printf("[ agreement ] %-7s %5.1f m wheel travel, %d rows: max horizontal %.2f mm (%.2f mm per 10 m), "
                    "heading %.4f deg, z %.2f mm, roll/pitch %.3f deg\n",
                    ac.name, wheel_m, matched, worst_xy * 1000, worst_xy_per_10m * 1000, worst_yaw, worst_z * 1000,
                    worst_att);
        EXPECT_GE(wheel_m, 19.99);  // drives of 20-30 m
    }
}

// ------------------------------------------------------- effect laws ----

Json ramp(double slope_deg, double uphill_deg) {
    return {{"kind", "ramp"}, {"slope_deg", slope_deg}, {"uphill_deg", uphill_deg}};
}

TEST_F(TruthGenerator, DownslopeSlideAcrossARampSlidesDownBetaTimesTheTable) {
    // 15-degree ramp rising to the east; drive 10 m north, across it.
    const double beta = 0.5;
    Json c = plain_case(ramp(15, 0), 0, 0, 90, {"ARC length=10"});
    c["effects"] = {{{"effect", "downslope_slide"}, {"params", {{"beta", beta}}}}};
    const Json end = final_pose(generate("slide", c));
    // beta * S(15) per metre of wheel travel in the surface plane, down the fall line (-x).
    EXPECT_NEAR(end["x"].get<double>(), -beta * kS15 * 10.0 * std::cos(rad(15)), 1e-3);
    EXPECT_NEAR(end["y"].get<double>(), 10.0, 1e-3);  // across the slope: no pitch, the full 10 m
    EXPECT_NEAR(end["yaw_deg"].get<double>(), 90.0, 1e-9);

    // A turn in place slides too: wheel travel = angle x the wheels' (horizontal) distance from the origin.
    Json t = plain_case(ramp(15, 0), 0, 0, 90, {"TURN by=90"});
    t["effects"] = c["effects"];
    const Json tend = final_pose(generate("slide_turn", t));
    const double nominal = beta * kS15 * (std::numbers::pi / 2) * kMeanWheelRadiusM * std::cos(rad(15));
    EXPECT_LT(tend["x"].get<double>(), -nominal * std::cos(rad(15)));  // horizontal distances: at most cos(15) shorter
    EXPECT_GT(tend["x"].get<double>(), -nominal);
    EXPECT_NEAR(tend["y"].get<double>(), 0.0, 1e-5);  // the quantised DEM's gradient is east within 1e-5
    EXPECT_NEAR(wrap_deg(tend["yaw_deg"].get<double>() - 180.0), 0.0, 1e-9);
}

TEST_F(TruthGenerator, WheelSlipLosesUphillAndGainsDownhill) {
    const double alpha = 0.4;
    const Json fx = {{{"effect", "wheel_slip"}, {"params", {{"alpha", alpha}}}}};
    // 10-degree ramp rising east: 5 m up (yaw 0) and 5 m down (yaw 180).
    Json up = plain_case(ramp(10, 0), 0, 0, 0, {"ARC length=5"});
    up["effects"] = fx;
    Json down = plain_case(ramp(10, 0), 0, 0, 180, {"ARC length=5"});
    down["effects"] = fx;
    const double h = 5.0 * std::cos(rad(10));  // horizontal advance with no slip
    EXPECT_NEAR(final_pose(generate("up", up))["x"].get<double>(), h * (1 - alpha * kS10), 1e-4);
    EXPECT_NEAR(final_pose(generate("down", down))["x"].get<double>(), -h * (1 + alpha * kS10), 1e-4);
    // Reversing uphill (tail first, yaw 180, ARC -5) loses like driving uphill.
    Json back = plain_case(ramp(10, 0), 0, 0, 180, {"ARC length=-5"});
    back["effects"] = fx;
    EXPECT_NEAR(final_pose(generate("back", back))["x"].get<double>(), h * (1 - alpha * kS10), 1e-4);
    // Level ground: S(0) = 0, no slip.
    Json flat = plain_case({{"kind", "flat"}}, 0, 0, 0, {"ARC length=5"});
    flat["effects"] = fx;
    EXPECT_NEAR(final_pose(generate("flat", flat))["x"].get<double>(), 5.0, 1e-9);
}

TEST_F(TruthGenerator, YawDriftSwingsTheLeadingEndDownhill) {
    // 10-degree ramp rising east; facing north, down-slope (west) is on the left: side_deg = +10.
    const double k = 0.05;
    const Json fx = {{{"effect", "yaw_drift"}, {"params", {{"k", k}}}}};
    Json fwd = plain_case(ramp(10, 0), 0, 0, 90, {"ARC length=4"});
    fwd["effects"] = fx;
    Json rev = plain_case(ramp(10, 0), 0, 0, 90, {"ARC length=-4"});
    rev["effects"] = fx;
    // k * side_deg * distance degrees: forwards the nose turns left (downhill);
    // reversing the tail swings downhill, so the heading turns right. (The side
    // slope falls as cos of the 2-degree swing: 0.06 % of the drift.)
    EXPECT_NEAR(final_pose(generate("fwd", fwd))["yaw_deg"].get<double>(), 90.0 + k * 10.0 * 4.0, 0.005);
    EXPECT_NEAR(final_pose(generate("rev", rev))["yaw_deg"].get<double>(), 90.0 - k * 10.0 * 4.0, 0.005);
}

TEST_F(TruthGenerator, TurnSlipUnderRotatesRelativeTurnsAbsoluteTurnsEndOnTheirHeading) {
    const Json fx = {{{"effect", "turn_slip"}, {"params", {{"fraction", 0.1}}}}};
    Json c = plain_case({{"kind", "flat"}}, 0, 0, 0, {"TURN by=90", "TURN heading=-30"});
    c["effects"] = fx;
    const fs::path out = generate("turns", c);
    const Json ends = Json::parse(slurp(out / "truth.json"))["command_ends"];
    EXPECT_NEAR(ends[0]["yaw_deg"].get<double>(), 81.0, 1e-9);   // 90 x (1 - 0.1)
    EXPECT_NEAR(ends[1]["yaw_deg"].get<double>(), -30.0, 1e-9);  // closed on the heading
    // Turning 111 degrees while achieving 90 % of each command takes 1/0.9 of the time at 2.1 deg/s.
    const Csv rows = read_csv(out / "truth.csv");
    EXPECT_NEAR(rows.at(rows.rows.size() - 1, "time_s"), (90.0 + 111.0 / 0.9) / 2.1, 1e-3);
}

TEST_F(TruthGenerator, MaterialSlipActsOnlyInsideItsPolygon) {
    // Sand between x = 2 and x = 4 on flat ground, losing 25 %.
    Json c = plain_case({{"kind", "flat"}}, 0, 0, 0, {"ARC length=6"});
    c["materials"] = {{{"material", "sand"}, {"polygon", {{2, -5}, {4, -5}, {4, 5}, {2, 5}}}}};
    c["effects"] = {{{"effect", "material_slip"}, {"params", {{"sand", 0.25}}}}};
    const fs::path out = generate("sand", c);
    // 2 m of sand take 2 / 0.75 m of wheel travel; the rest is nominal.
    EXPECT_NEAR(final_pose(out)["x"].get<double>(), 6.0 - 2.0 / 0.75 + 2.0, 0.005);
    const Csv rows = read_csv(out / "truth.csv");
    for (size_t i = 0; i < rows.rows.size(); ++i) {
        const double wheel_m = 6.0 * rows.at(i, "progress");
        if (wheel_m <= 2.0) {
            EXPECT_NEAR(rows.at(i, "x"), wheel_m, 1e-6);  // before the sand: no loss
        }
        EXPECT_NEAR(rows.at(i, "y"), 0.0, 1e-12);
    }
    EXPECT_TRUE(fs::exists(out / "materials.geojson"));
    EXPECT_EQ(Json::parse(slurp(out / "scenario.json"))["materials"], "materials.geojson");
}

TEST_F(TruthGenerator, OdometryScaleShortensArcsOnTheirCircle) {
    Json c = plain_case({{"kind", "flat"}}, 0, 0, 0, {"ARC length=5 radius=4"});
    c["effects"] = {{{"effect", "odometry_scale"}, {"params", {{"scale", 0.9}}}}};
    const Json end = final_pose(generate("scale", c));
    const double a = 0.9 * 5.0 / 4.0;  // the angle swept on the circle of radius 4 centred at (0, 4)
    EXPECT_NEAR(end["x"].get<double>(), 4.0 * std::sin(a), 1e-6);
    EXPECT_NEAR(end["y"].get<double>(), 4.0 - 4.0 * std::cos(a), 1e-6);
    EXPECT_NEAR(end["yaw_deg"].get<double>(), a * 180.0 / std::numbers::pi, 1e-9);
}

TEST_F(TruthGenerator, RateEffectsAddTheirTermsPerMetreOfWheelTravel) {
    // Yaw rate k * curvature: an arc of radius 4 under-steers to radius 4 / (1 + 4k * 1/4)... i.e. it
    // turns (1 + k) / R per metre: over 4 m, (1 - 0.2) rad.
    Json y = plain_case({{"kind", "flat"}}, 0, 0, 0, {"ARC length=4 radius=4"});
    y["effects"] = {{{"effect", "rate"}, {"target", "yaw"}, {"variable", "curvature"}, {"k", -0.2}}};
    const Json ye = final_pose(generate("yaw", y));
    const double a = 4.0 * (1 - 0.2) / 4.0, r = 4.0 / a;  // heading swept, the radius that gives it
    EXPECT_NEAR(ye["yaw_deg"].get<double>(), a * 180.0 / std::numbers::pi, 1e-9);
    EXPECT_NEAR(ye["x"].get<double>(), r * std::sin(a), 1e-6);
    EXPECT_NEAR(ye["y"].get<double>(), r - r * std::cos(a), 1e-6);
    // Lateral 0.02 m/m to the left and along -0.1 m/m in the direction of travel, reversing.
    Json l = plain_case({{"kind", "flat"}}, 0, 0, 90, {"ARC length=-5"});
    l["effects"] = {{{"effect", "rate"}, {"target", "lateral"}, {"variable", "const"}, {"k", 0.02}},
                    {{"effect", "rate"}, {"target", "along"}, {"variable", "const"}, {"k", -0.1}}};
    const Json le = final_pose(generate("lat", l));
    EXPECT_NEAR(le["x"].get<double>(), -0.02 * 5.0, 1e-9);      // the rover's left, facing north, is west
    EXPECT_NEAR(le["y"].get<double>(), -5.0 * (1 - 0.1), 1e-9);  // 10 % short, backwards
    // Turn rate: each step x (1 + k * const).
    Json t = plain_case({{"kind", "flat"}}, 0, 0, 0, {"TURN by=-60"});
    t["effects"] = {{{"effect", "rate"}, {"target", "turn"}, {"variable", "const"}, {"k", 0.05}}};
    EXPECT_NEAR(final_pose(generate("turn", t))["yaw_deg"].get<double>(), -63.0, 1e-9);
}

TEST_F(TruthGenerator, ScaleFactorsComeFirstAdditiveTermsFollowTheCommandedTravel) {
    // Half the odometry and a slide across the 15-degree ramp: the advance
    // halves, the slide (per metre of commanded wheel travel) does not.
    Json c = plain_case(ramp(15, 0), 0, 0, 90, {"ARC length=10"});
    c["effects"] = {{{"effect", "downslope_slide"}, {"params", {{"beta", 0.5}}}},
                    {{"effect", "odometry_scale"}, {"params", {{"scale", 0.5}}}}};
    const Json end = final_pose(generate("order", c));
    EXPECT_NEAR(end["y"].get<double>(), 5.0, 1e-3);
    EXPECT_NEAR(end["x"].get<double>(), -0.5 * kS15 * 10.0 * std::cos(rad(15)), 1e-3);
}

TEST_F(TruthGenerator, EffectsOnTheWallOfACrater) {
    // Along the 20-degree wall at its mid radius (facing CCW, the crater
    // centre on the left = down-slope): the slide pulls the rover inwards.
    // The ARC's radius is in the rover's plane: the contour (a horizontal
    // circle of radius 10 on a wall sloping 20 degrees) has geodesic
    // curvature cos(20) / 10, so the arc that follows it has R = 10 / cos 20.
    const Json crater = {{"kind", "crater"}, {"radius_m", 10}, {"wall_deg", 20}, {"wall_width_m", 6}};
    char arc[80];
    std::snprintf(arc, sizeof arc, "ARC length=3 radius=%.4f", 10.0 / std::cos(rad(20)));
    Json base = plain_case(crater, 10, 0, 90, {arc});
    const Json b = final_pose(generate("base", base));
    Json c = base;
    c["effects"] = {{{"effect", "downslope_slide"}, {"params", {{"beta", 0.6}}}}};
    const Json e = final_pose(generate("slide", c));
    const double rb = std::hypot(b["x"].get<double>(), b["y"].get<double>());
    const double re = std::hypot(e["x"].get<double>(), e["y"].get<double>());
    EXPECT_NEAR(rb, 10.0, 0.01);  // the no-effect arc stays on the contour
    EXPECT_NEAR(rb - re, 0.6 * 0.20 * 3.0 * std::cos(rad(20)), 0.01);  // S(20) = 0.20
}

// Where the two parameterisations agree (ARCs on a plane: every wheel sees
// the same slope), a Traverse model with the same parameters must reproduce
// the truth: that is what lets a fitted value be compared with the injected
// one. (They differ on purpose in turns: docs/truth-generator.md.)
TEST_F(TruthGenerator, ArcEffectsAgreeWithTraverseModelsOfTheSameParameters) {
    const Json base = plain_case(ramp(12, 20), 0, 0, 30,
                                 {"ARC length=6", "ARC length=5 radius=-8", "ARC length=-3", "ARC length=4 radius=6"});
    struct Pair {
        const char* name;
        Json truth_effect, traverse_effect;
        Json drive = nullptr;  // another case than `base`
    };

    // An under-steer on a steep side slope: a whole radian of arc whose pitch
    // changes with its heading, so the heading's relation to the body's turn
    // (sin(roll) dpitch) must count the pitch change the effect makes too.
    const Json steep = plain_case(ramp(15, 90), 0, 0, 0, {"ARC length=6 radius=6"});
    const std::vector<Pair> pairs = {
        {"downslope_slide", {{"effect", "downslope_slide"}, {"params", {{"beta", 0.6}}}}, {}},
        {"wheel_slip", {{"effect", "wheel_slip"}, {"params", {{"alpha", 0.5}}}}, {}},
        {"yaw_drift", {{"effect", "yaw_drift"}, {"params", {{"k", 0.1}}}}, {}},
        {"odometry_scale", {{"effect", "odometry_scale"}, {"params", {{"scale", 0.93}}}}, {}},
        {"rate_yaw_curvature",
         {{"effect", "rate"}, {"target", "yaw"}, {"variable", "curvature"}, {"k", -0.15}},
         {{"effect", "custom"}, {"name", "understeer"}, {"target", "yaw_rate"}, {"formula", "k * curvature"},
          {"params", {{"k", -0.15}}}}},
        {"rate_yaw_curvature_steep",
         {{"effect", "rate"}, {"target", "yaw"}, {"variable", "curvature"}, {"k", -0.2}},
         {{"effect", "custom"}, {"name", "understeer"}, {"target", "yaw_rate"}, {"formula", "k * curvature"},
          {"params", {{"k", -0.2}}}},
         steep},
        {"rate_lateral_slope",
         {{"effect", "rate"}, {"target", "lateral"}, {"variable", "slope_across"}, {"k", -0.003}},
         {{"effect", "custom"}, {"name", "creep"}, {"target", "lateral_rate"}, {"formula", "k * slope_across"},
          {"params", {{"k", -0.003}}}}},
    };
    for (const Pair& pr : pairs) {
        SCOPED_TRACE(pr.name);
        const Json& drive = pr.drive.is_null() ? base : pr.drive;
        Json c = drive;
        c["effects"] = {pr.truth_effect};
        const fs::path out = generate(pr.name, c);
        const Json model = {{"effects", {pr.traverse_effect.is_null() ? pr.truth_effect : pr.traverse_effect}}};
        std::ofstream(out / "model.json") << model.dump(2);
        const ToolRun r = run_command(std::string(TRAVERSE_BINARY) + " rehearse " + (out / "scenario.json").string() +
                              " --model " + (out / "model.json").string() + " --quiet --out " + (out / "rehearsal").string());
        ASSERT_EQ(r.code, 0) << r.output;
        const Json te = final_pose(out);
        const Json me = Json::parse(slurp(out / "rehearsal" / "summary.json"))["end"];
        // How far the effect moved the truth, against how far the two disagree.
        const Json nominal = final_pose(generate(std::string(pr.name) + "_none", drive));
        const double moved = std::hypot(te["x"].get<double>() - nominal["x"].get<double>(),
                                        te["y"].get<double>() - nominal["y"].get<double>());
        const double dxy = std::hypot(me["x"].get<double>() - te["x"].get<double>(), me["y"].get<double>() - te["y"].get<double>());
        const double dyaw = std::abs(wrap_deg(me["yaw_deg"].get<double>() - te["yaw_deg"].get<double>()));
        std::printf("[ effects   ] %-20s moved the end %.3f m; truth vs traverse %.2f mm, %.4f deg\n", pr.name, moved,
                    dxy * 1000, dyaw);
        EXPECT_GT(moved, 0.05);
        // docs/truth-generator.md: within 1.5 mm and 0.002 degree (wheel_slip's
        // per-wheel slopes are the largest difference).
        EXPECT_LE(dxy, 0.002);
        EXPECT_LE(dyaw, 0.005);
    }
}

// Hills twist under the rover: the patches under the left and right wheels
// differ by degrees, their contact plane is one. wheel_slip read each
// wheel's patch, and the unequal slip steered the rover: a rehearsal with
// the hidden alpha was 13 cm RMS off this noise-free truth, worse than no
// slip (9 cm), so no fit could find it. Both now read the contact plane;
// compared row by row, what is left is the terrain's triangles against the
// truth's bilinear surface.
TEST_F(TruthGenerator, WheelSlipOnTwistedGroundAgreesRowByRow) {
    Json c = plain_case({{"kind", "hills"}, {"slope_deg", 12}, {"seed", 1}}, 0, 0, 70,
                        {"ARC length=8", "ARC length=6 radius=7", "ARC length=6 radius=-9", "ARC length=5"});
    c["effects"] = {{{"effect", "wheel_slip"}, {"params", {{"alpha", 0.35}}}}};
    c["noise"] = {{"position_m", 0}, {"heading_deg", 0}};
    const fs::path out = generate("hills_wheel_slip", c);
    std::ofstream(out / "model.json") << Json{{"effects", c["effects"]}}.dump(2);
    auto rms = [&](const std::string& model, const std::string& dir) {
        const ToolRun r = run_command(std::string(TRAVERSE_BINARY) + " compare " + (out / "scenario.json").string() +
                                      " --telemetry " + (out / "telemetry.csv").string() + " " + model +
                                      " --quiet --out " + (out / dir).string());
        EXPECT_EQ(r.code, 0) << r.output;
        return Json::parse(slurp(out / dir / "metrics.json"))["rms_position_m"].get<double>();
    };
    const double none = rms("--no-slip", "none"), same = rms("--model " + (out / "model.json").string(), "same");
    std::printf("[ hills     ] wheel_slip 0.35: RMS %.2f cm without it, %.2f cm with it\n", 100 * none, 100 * same);
    EXPECT_GT(none, 0.05);   // the effect matters here
    EXPECT_LT(same, 0.005);  // and the model of it reproduces it
}

// --------------------------------------------------- telemetry and noise ----

TEST_F(TruthGenerator, TelemetryRowsAreTheDocumentedFormat) {
    Json c = plain_case({{"kind", "flat"}}, 1, 2, 0, {"ARC length=1.05", "TURN by=-5", "ARC length=-0.3"});
    const fs::path out = generate("rows", c);
    const Csv t = read_csv(out / "telemetry.csv");
    ASSERT_EQ(t.names, (std::vector<std::string>{"time_s", "command", "progress", "x", "y", "z", "roll_deg",
                                                 "pitch_deg", "yaw_deg"}));
    // The start, every 0.1 m (11 rows, the last at 1.05) and 2 degrees (3), then 3 rows.
    ASSERT_EQ(t.rows.size(), 1u + 11u + 3u + 3u);
    EXPECT_EQ(t.at(0, "command"), 0);
    EXPECT_EQ(t.at(0, "progress"), 0);
    EXPECT_EQ(t.at(11, "progress"), 1);
    EXPECT_NEAR(t.at(1, "progress"), 0.1 / 1.05, 1e-9);
    EXPECT_NEAR(t.at(11, "time_s"), 1.05 / 0.0375, 1e-3);      // MER's drive speed
    EXPECT_NEAR(t.at(14, "time_s") - t.at(11, "time_s"), 5.0 / 2.1, 1e-3);  // and turn rate
    EXPECT_NEAR(t.at(17, "x"), 1 + 1.05 - 0.3 * std::cos(rad(5)), 1e-6);
    for (size_t i = 1; i < t.rows.size(); ++i) EXPECT_GE(t.at(i, "time_s"), t.at(i - 1, "time_s"));
    // The project's reader takes it.
    const auto loaded = traverse::load_telemetry((out / "telemetry.csv").string());
    ASSERT_TRUE(loaded.ok());
    EXPECT_EQ(loaded.value->rows.size(), t.rows.size());
    // No noise asked: the measurement is the truth.
    EXPECT_EQ(slurp(out / "telemetry.csv"), slurp(out / "truth.csv"));
}

TEST_F(TruthGenerator, NoiseIsGaussianWithTheGivenSpreadAndRepeatsForASeed) {
    Json c = plain_case({{"kind", "flat"}}, 0, 0, 0, {"ARC length=30"});
    c["noise"] = {{"position_m", 0.01}, {"heading_deg", 0.2}, {"seed", 7}};
    c["row_spacing_m"] = 0.02;
    const fs::path a = generate("a", c), b = generate("b", c), s = generate("s", c, "--seed 8");
    EXPECT_EQ(slurp(a / "telemetry.csv"), slurp(b / "telemetry.csv"));
    EXPECT_NE(slurp(a / "telemetry.csv"), slurp(s / "telemetry.csv"));
    EXPECT_EQ(Json::parse(slurp(s / "truth.json"))["noise"]["seed"], 8);
    const Csv m = read_csv(a / "telemetry.csv"), t = read_csv(a / "truth.csv");
    ASSERT_EQ(m.rows.size(), 1501u);
    EXPECT_EQ(m.at(0, "x"), t.at(0, "x"));  // the start is where odometry was initialised
    for (const char* col : {"x", "y", "z", "yaw_deg"}) {
        double sum = 0, sq = 0;
        const size_t n = m.rows.size() - 1;
        for (size_t i = 1; i < m.rows.size(); ++i) {
            const double d = m.at(i, col) - t.at(i, col);
            sum += d;
            sq += d * d;
        }
        const double sd = std::string(col) == "yaw_deg" ? 0.2 : 0.01;
        const double mean = sum / n, rms = std::sqrt(sq / n);
        EXPECT_NEAR(mean, 0.0, 4 * sd / std::sqrt(double(n))) << col;  // 4 standard errors
        EXPECT_NEAR(rms, sd, 0.1 * sd) << col;                          // ~2.7 % standard error on 1,500 rows
    }
}

TEST_F(TruthGenerator, OutliersOffsetTheirRowExactly) {
    Json c = plain_case({{"kind", "flat"}}, 0, 0, 0, {"ARC length=3"});
    c["outliers"] = {{{"row", 12}, {"offset_m", {1000, 0, -2}}, {"offset_deg", 30}}};
    const fs::path out = generate("outlier", c);
    const Csv m = read_csv(out / "telemetry.csv"), t = read_csv(out / "truth.csv");
    for (size_t i = 0; i < m.rows.size(); ++i) {
        EXPECT_NEAR(m.at(i, "x") - t.at(i, "x"), i == 12 ? 1000.0 : 0.0, 1e-5);
        EXPECT_NEAR(m.at(i, "z") - t.at(i, "z"), i == 12 ? -2.0 : 0.0, 1e-5);
        EXPECT_NEAR(m.at(i, "yaw_deg") - t.at(i, "yaw_deg"), i == 12 ? 30.0 : 0.0, 1e-4);
    }
}

// ---------------------------------------------------------- bad cases ----

TEST_F(TruthGenerator, BadCaseFilesNameTheFileAndTheField) {
    const Json good = plain_case({{"kind", "flat"}}, 0, 0, 0, {"ARC length=2"});
    struct Bad {
        std::string text;
        std::string expect;  // in the message
    };
    auto with = [&](const std::string& pointer, const Json& v) {
        Json c = good;
        c[Json::json_pointer(pointer)] = v;
        return c.dump();
    };
    const std::vector<Bad> bad = {
        {"{\"terrain\": {\"kind\": \"flat\"},\n \"start\": [1, 2}", ":2:"},  // malformed JSON: line 2
        {with("/effects", {{{"effect", "downslope_slid"}, {"params", {{"beta", 0.5}}}}}), "at /effects/0/effect: unknown effect 'downslope_slid'"},
        {with("/effects", {{{"effect", "downslope_slide"}, {"params", {{"beta", 1.5}}}}}), "at /effects/0/params/beta: beta must be in 0..1"},
        {with("/effects", {{{"effect", "wheel_slip"}, {"params", {{"aplha", 0.2}}}}}), "at /effects/0/params/aplha: unknown parameter"},
        {with("/effects", {{{"effect", "rate"}, {"target", "yaw"}, {"variable", "curvatur"}, {"k", 1}}}), "at /effects/0/variable"},
        {with("/start/x", "0"), "at /start/x: expected a number (metres), found a string"},
        {with("/sequence", {"ARC lenght=3"}), "at /sequence/0: unknown parameter 'lenght' for ARC"},
        {with("/sequence", {"TURN by=10 heading=3"}), "at /sequence/0: TURN needs exactly one of"},
        {with("/terrain", {{"kind", "volcano"}}), "at /terrain/kind: unknown terrain kind 'volcano'"},
        {with("/terrain", {{"kind", "ramp"}, {"slope_deg", 60}}), "at /terrain/slope_deg"},
        {with("/terrain", {{"geotiff", "no-such.tif"}}), "at /terrain/geotiff: the GeoTIFF"},
        {with("/outliers", {{{"row", 500}, {"offset_m", {1, 0, 0}}}}), "at /outliers/0/row"},
        {with("/noise", {{"position_m", -1}}), "at /noise/position_m"},
        {with("/materials", {{{"material", "sand"}, {"polygon", {{0, 0}, {1, 0}}}}}), "at /materials/0/polygon"},
        {with("/efects", Json::array()), "at /efects: unknown key 'efects'"},
        {[&] { Json c = good; c.erase("start"); return c.dump(); }(), "at /start: missing"},
        // A drive off a DEM: the GeoTIFF covers a few hundred metres only.
        {plain_case({{"geotiff", std::string(TRAVERSE_SHARED_DIR) + "/data/terrains-real/gale-dem/gale_1m.tif"}},
                    8142575, -276622, 0, {"ARC length=500"}).dump(),
         "at /sequence/0: a wheel leaves the terrain"},
    };
    for (size_t i = 0; i < bad.size(); ++i) {
        const fs::path p = dir_ / ("bad" + std::to_string(i) + ".json");
        std::ofstream(p) << bad[i].text;
        const ToolRun r = run_command(kMakeTruth + " " + p.string() + " --out " + (dir_ / "out").string());
        EXPECT_EQ(r.code, 2) << bad[i].text << "\n" << r.output;
        EXPECT_NE(r.output.find(p.string()), std::string::npos) << r.output;
        EXPECT_NE(r.output.find(bad[i].expect), std::string::npos) << "expected '" << bad[i].expect << "' in: " << r.output;
    }
    EXPECT_EQ(run_command(kMakeTruth + " " + (dir_ / "missing.json").string() + " --out x").code, 2);
    EXPECT_EQ(run_command(kMakeTruth).code, 2);
}

}  // namespace
