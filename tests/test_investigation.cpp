// The user's loop on data with hidden effects: tools/make_truth (an
// independent rover and effects implementation) drives a sequence with
// effects the code under test never saw, plus visual-odometry noise; the
// test then does what a rover driver does with the traverse binary --
// compare, diagnose, fit the top candidate, compare again, repeated while
// diagnose finds something -- and checks the laws of a working investigation:
// the no-slip error is large, the true effect (or the right variable) comes
// first, the error falls at least five-fold to within twice the injected
// noise, and fitted parameters match the truth where the parameterisations
// agree. A case without an effect must find nothing.
#include "tests/cli_run.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>

namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

using ToolResult = traverse::testing_cli::CliRun;
using traverse::testing_cli::kMakeTruth;
using traverse::testing_cli::kTraverse;
using traverse::testing_cli::read_json;
using traverse::testing_cli::run_command;
const std::string kGale = std::string(TRAVERSE_SHARED_DIR) + "/data/terrains-real/gale-dem/gale_1m.tif";
constexpr double kNoiseM = 0.01;  // injected position noise (horizontal, as the generator adds it)

struct Case {
    const char* name;
    Json truth;  // the make_truth case
    // Effects that may come first in the first diagnosis (catalogue names, or
    // "custom:<target>:<variable>" for a custom candidate on that variable).
    std::set<std::string> first;
};

void PrintTo(const Case& c, std::ostream* os) { *os << c.name; }

Json truth_case(Json terrain, double x, double y, double yaw, std::vector<std::string> seq, Json effects) {
    return {{"terrain", std::move(terrain)},
            {"start", {{"x", x}, {"y", y}, {"yaw_deg", yaw}}},
            {"sequence", std::move(seq)},
            {"effects", std::move(effects)},
            {"noise", {{"position_m", kNoiseM}, {"heading_deg", 0.15}, {"seed", 11}}},
            {"row_spacing_m", 0.1},
            {"row_spacing_deg", 2}};
}

std::vector<Case> cases() {
    std::vector<Case> c;
    // A crater wall driven along and across: gravity slides the rover down it.
    c.push_back({"crater_wall_slide",
                 truth_case({{"kind", "crater"}, {"radius_m", 12}, {"wall_deg", 18}}, -2, -12, 0,
                            {"ARC length=8", "ARC length=6 radius=10", "TURN by=-60", "ARC length=5", "ARC length=-3"},
                            {{{"effect", "downslope_slide"}, {"params", {{"beta", 0.6}}}}}),
                 {"downslope_slide"}});
    // Plains with a sand patch across the path: progress is lost only in it.
    {
        Json t = truth_case({{"kind", "plains"}, {"slope_deg", 3}, {"seed", 4}, {"margin_m", 8}}, -10, 0, 0,
                            {"ARC length=8", "ARC length=7", "TURN by=90", "ARC length=4", "TURN by=-90", "ARC length=6"},
                            {{{"effect", "material_slip"}, {"params", {{"sand", 0.3}}}}});
        t["materials"] = {{{"material", "sand"}, {"polygon", {{-4, -3}, {3, -3}, {3, 6}, {-4, 6}}}}};
        c.push_back({"plains_sand_patch", t, {"material_slip"}});
    }
    // Flat ground, a pair: wheels that cover 5 % less than commanded and turns
    // that under-rotate by 8 %.
    c.push_back({"flat_odometry_and_turns",
                 truth_case({{"kind", "flat"}}, 0, 0, 0,
                            {"ARC length=6", "TURN by=90", "ARC length=5", "TURN by=-135", "ARC length=6 radius=8",
                             "TURN by=60", "ARC length=4"},
                            {{{"effect", "odometry_scale"}, {"params", {{"scale", 0.95}}}},
                             {{"effect", "turn_slip"}, {"params", {{"fraction", 0.08}}}}}),
                 {"odometry_scale", "turn_slip"}});
    // A 15-degree ramp driven across, a pair: the rover slides down it and yaws.
    c.push_back({"ramp_slide_and_yaw",
                 truth_case({{"kind", "ramp"}, {"slope_deg", 15}, {"uphill_deg", 90}}, -8, 0, 0,
                            {"ARC length=8", "TURN by=180", "ARC length=7", "TURN by=-90", "ARC length=3",
                             "TURN by=-90", "ARC length=6"},
                            {{{"effect", "downslope_slide"}, {"params", {{"beta", 0.5}}}},
                             {{"effect", "yaw_drift"}, {"params", {{"k", 0.08}}}}}),
                 {"downslope_slide", "yaw_drift"}});
    // Many turns on level ground with an effect outside the catalogue: arcs
    // under-steer, the heading rate falls short by 25 % of the curvature.
    c.push_back({"many_turns_understeer",
                 truth_case({{"kind", "flat"}}, 0, 0, 0,
                            {"ARC length=5 radius=4", "ARC length=4 radius=-3", "TURN by=45", "ARC length=3",
                             "ARC length=5 radius=6", "ARC length=4 radius=-5", "TURN by=-30", "ARC length=4 radius=3"},
                            {{{"effect", "rate"}, {"target", "yaw"}, {"variable", "curvature"}, {"k", -0.25}}}),
                 {"custom:yaw_rate:curvature"}});
    // Hills, 52 m, a pair whose parameters couple: wheels that cover 5 % less
    // and a slide down the slopes. Once the odometry scale is fitted alone
    // (it takes a share of the slide's along-track error), the slide must be
    // fitted with it, not against it held fixed: held, the slide came out at
    // half its value and a custom lateral rate ranked first.
    c.push_back({"hills_odometry_and_slide",
                 truth_case({{"kind", "hills"}, {"slope_deg", 12}, {"seed", 2}}, 0, 0, 20,
                            {"ARC length=12", "ARC length=10 radius=15", "ARC length=12", "ARC length=10 radius=-12",
                             "ARC length=8"},
                            {{{"effect", "downslope_slide"}, {"params", {{"beta", 0.5}}}},
                             {{"effect", "odometry_scale"}, {"params", {{"scale", 0.95}}}}}),
                 {"odometry_scale", "downslope_slide"}});
    // Real ground: the Gale crater DEM (1 m cells), a slide on its slopes.
    c.push_back({"gale_dem_slide",
                 truth_case({{"geotiff", kGale}}, 8142575, -276622, 0,
                            {"ARC length=7", "ARC length=6 radius=-8", "TURN by=90", "ARC length=6 radius=15",
                             "ARC length=4"},
                            {{{"effect", "downslope_slide"}, {"params", {{"beta", 0.8}}}}}),
                 {"downslope_slide"}});
    return c;
}

class Investigation : public ::testing::TestWithParam<Case> {
protected:
    void SetUp() override {
        dir_ = fs::temp_directory_path() / ("traverse_investigation_" + std::to_string(::getpid()) + "_" +
                                            GetParam().name);
        fs::remove_all(dir_);
        fs::create_directories(dir_);
    }
    void TearDown() override {
        if (!HasFailure()) fs::remove_all(dir_);
    }
    fs::path generate(const Json& c) {
        std::ofstream(dir_ / "case.json") << c.dump(2);
        const ToolResult r = run_command(kMakeTruth + " " + (dir_ / "case.json").string() + " --out " + (dir_ / "drive").string() +
                          " --quiet");
        EXPECT_EQ(r.code, 0) << r.output;
        return dir_ / "drive";
    }
    std::string drive_args() const {
        return (dir_ / "drive" / "scenario.json").string() + " --telemetry " + (dir_ / "drive" / "telemetry.csv").string();
    }
    fs::path dir_;
};

bool matches(const Json& candidate, const std::set<std::string>& allowed) {
    const std::string effect = candidate["effect"];
    if (allowed.count(effect)) return true;
    if (!candidate.value("custom", false)) return false;
    for (const std::string& a : allowed) {
        if (a.rfind("custom:", 0) != 0) continue;
        const std::string target = a.substr(7, a.find(':', 7) - 7), variable = a.substr(a.find(':', 7) + 1);
        if (candidate["target"] == target && candidate["formula"].get<std::string>().find(variable) != std::string::npos)
            return true;
    }
    return false;
}

TEST_P(Investigation, TheUsersLoopFindsTheHiddenEffectAndTheErrorFalls) {
    const Case& cs = GetParam();
    const fs::path drive = generate(cs.truth);
    const std::string inv = (dir_ / "inv").string();

    ToolResult r = run_command(kTraverse + " compare " + drive_args() + " --no-slip --quiet --out " + inv + "/c0");
    ASSERT_EQ(r.code, 0) << r.output;
    const double rms0 = read_json(inv + "/c0/metrics.json")["rms_position_m"];
    EXPECT_GT(rms0, 10 * kNoiseM) << "the hidden effect must matter without slip";

    std::string model;  // the current model file, "" = no slip
    std::vector<std::string> found;
    for (int step = 0; step < 4; ++step) {
        const std::string dj = inv + "/d" + std::to_string(step) + ".json";
        r = run_command(kTraverse + " diagnose " + drive_args() + (model.empty() ? " --no-slip" : " --model " + model) +
                " --quiet --json " + dj);
        ASSERT_EQ(r.code, 0) << r.output;
        const Json d = read_json(dj);
        if (!d["significant"].get<bool>()) {
            EXPECT_GT(step, 0) << "the first diagnosis must find the effect: " << d["finding"];
            break;
        }
        const Json& top = d["candidates"][0];
        if (step == 0) {
            bool right_variable = false;
            if (!matches(top, cs.first) && std::string(cs.name) == "many_turns_understeer") {
                // Or the correlation table's top variable is the right one.
                for (const Json& f : d["features"])
                    if (f["channel"] == "heading") {
                        right_variable = f["feature"] == "curvature";
                        break;
                    }
            }
            EXPECT_TRUE(matches(top, cs.first) || right_variable)
                << "ranked first: " << top["effect"] << "; finding: " << d["finding"];
        }
        const std::string next = inv + "/m" + std::to_string(step + 1) + ".json";
        r = run_command(kTraverse + " fit " + drive_args() + (model.empty() ? " --no-slip" : " --model " + model) + " --add '" +
                top["add"].get<std::string>() + "' --quiet --out " + next);
        ASSERT_EQ(r.code, 0) << r.output;
        model = next;
        found.push_back(top["effect"]);
    }
    ASSERT_FALSE(model.empty());
    r = run_command(kTraverse + " compare " + drive_args() + " --model " + model + " --quiet --out " + inv + "/final");
    ASSERT_EQ(r.code, 0) << r.output;
    const double rms1 = read_json(inv + "/final/metrics.json")["rms_position_m"];
    EXPECT_LE(rms1, rms0 / 5.0) << "the error must fall at least five-fold";
    EXPECT_LE(rms1, 2.0 * kNoiseM) << "and end within twice the measurement noise";

    // Fitted parameters against the truth, where the parameterisations agree
    // (catalogue effects of the same name and parameter).
    const Json fitted = read_json(model);
    for (const Json& te : cs.truth["effects"]) {
        if (!te.contains("params")) continue;
        for (const Json& fe : fitted["effects"]) {
            if (fe["effect"] != te["effect"]) continue;
            for (auto it = te["params"].begin(); it != te["params"].end(); ++it) {
                ASSERT_TRUE(fe["params"].contains(it.key())) << fe.dump();
                const double v = fe["params"][it.key()], truth = it.value();
                const double sd = fe.contains("std") && fe["std"].contains(it.key()) ? fe["std"][it.key()].get<double>() : 0.0;
                EXPECT_GT(sd, 0.0) << te["effect"] << "." << it.key() << " has no reported uncertainty";
                // Three standard deviations, plus 2 % for what differs between an
                // independent rover model and ours (the plane vs the rocker-bogie).
                EXPECT_NEAR(v, truth, 3.0 * sd + 0.02 * std::abs(truth))
                    << te["effect"] << "." << it.key() << " fitted " << v << " +- " << sd;
            }
        }
    }
    // The history shows every step, the error falling.
    r = run_command(kTraverse + " history " + inv + "/history.jsonl --quiet");
    EXPECT_EQ(r.code, 0) << r.output;
    EXPECT_TRUE(fs::exists(inv + "/history.png"));
    std::printf("[ investigation ] %s: RMS %.1f cm -> %.2f cm after %zu step(s):", cs.name, 100 * rms0, 100 * rms1,
                found.size());
    for (const std::string& f : found) std::printf(" + %s", f.c_str());
    std::printf("\n");
}

INSTANTIATE_TEST_SUITE_P(HiddenEffects, Investigation, ::testing::ValuesIn(cases()),
                         [](const ::testing::TestParamInfo<Case>& i) { return std::string(i.param.name); });

// No effect in the data: nothing significant, and a fit of an effect anyway
// does not invent one.
class InvestigationQuick : public ::testing::Test {};

TEST_F(InvestigationQuick, NoEffectFindsNothingAndTheFitInventsNothing) {
    const fs::path dir = fs::temp_directory_path() / ("traverse_investigation_none_" + std::to_string(::getpid()));
    fs::remove_all(dir);
    fs::create_directories(dir);
    Json c = truth_case({{"kind", "hills"}, {"seed", 5}}, 0, 0, 45,
                        {"ARC length=7", "ARC length=6 radius=-7", "TURN by=75", "ARC length=8 radius=20", "ARC length=-2"},
                        Json::array());
    std::ofstream(dir / "case.json") << c.dump(2);
    ToolResult r = run_command(kMakeTruth + " " + (dir / "case.json").string() + " --out " + (dir / "drive").string() + " --quiet");
    ASSERT_EQ(r.code, 0) << r.output;
    const std::string args = (dir / "drive" / "scenario.json").string() + " --telemetry " +
                             (dir / "drive" / "telemetry.csv").string();
    r = run_command(kTraverse + " diagnose " + args + " --no-slip --quiet --json " + (dir / "d.json").string());
    ASSERT_EQ(r.code, 0) << r.output;
    const Json d = read_json(dir / "d.json");
    EXPECT_FALSE(d["significant"].get<bool>()) << d["finding"];
    for (const Json& k : d["candidates"]) EXPECT_FALSE(k["significant"].get<bool>()) << k["effect"] << ": " << k["verdict"];
    EXPECT_NE(d["finding"].get<std::string>().find("No significant candidate"), std::string::npos) << d["finding"];
    EXPECT_LE(d["baseline"]["rms_position_m"].get<double>(), 2.0 * kNoiseM);

    // Fitting a slide to slide-free data: beta stays at zero within its uncertainty.
    r = run_command(kTraverse + " fit " + args + " --no-slip --add downslope_slide --quiet --no-history --out " +
            (dir / "m.json").string());
    ASSERT_EQ(r.code, 0) << r.output;
    const Json m = read_json(dir / "m.json");
    const double beta = m["effects"][0]["params"]["beta"];
    const double sd = m["effects"][0].contains("std") ? m["effects"][0]["std"].value("beta", 0.0) : 0.0;
    EXPECT_LE(beta, std::max(3.0 * sd, 0.02)) << "a slide invented from noise: beta " << beta << " +- " << sd;
    const double before = m["fit"]["rms_position_m_before"], after = m["fit"]["rms_position_m_after"];
    EXPECT_GT(after, 0.9 * before) << "the fit must not explain noise away";
    fs::remove_all(dir);
}

}  // namespace
