// The compare / diagnose / fit / history verbs as a user meets them: a
// campaign of drives fitted at once and used to predict a drive it never saw,
// and every kind of bad input answered with a clear error and the right exit
// code, nothing half-written.
#include "assets/history_io.hpp"
#include "tests/cli_run.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

using ToolResult = traverse::testing_cli::CliRun;
using traverse::testing_cli::kMakeTruth;
using traverse::testing_cli::kTraverse;
using traverse::testing_cli::read_json;
using traverse::testing_cli::run_command;

class InvestigateCli : public ::testing::Test {
protected:
    void SetUp() override {
        dir_ = fs::temp_directory_path() /
               ("traverse_investigate_cli_" + std::to_string(::getpid()) + "_" +
                ::testing::UnitTest::GetInstance()->current_test_info()->name());
        fs::remove_all(dir_);
        fs::create_directories(dir_);
    }
    void TearDown() override {
        if (!HasFailure()) fs::remove_all(dir_);
    }
    // Generates a drive with make_truth; returns its folder.
    fs::path drive(const std::string& name, Json terrain, double x, double y, double yaw, std::vector<std::string> seq,
                   Json effects, unsigned seed = 3) {
        const Json c = {{"terrain", terrain},
                        {"start", {{"x", x}, {"y", y}, {"yaw_deg", yaw}}},
                        {"sequence", seq},
                        {"effects", effects},
                        {"noise", {{"position_m", 0.01}, {"heading_deg", 0.15}, {"seed", seed}}}};
        std::ofstream(dir_ / (name + ".json")) << c.dump(2);
        const ToolResult r = run_command(kMakeTruth + " " + (dir_ / (name + ".json")).string() + " --out " +
                                 (dir_ / name).string() + " --quiet");
        EXPECT_EQ(r.code, 0) << r.output;
        return dir_ / name;
    }
    std::string args(const fs::path& d) const {
        return (d / "scenario.json").string() + " --telemetry " + (d / "telemetry.csv").string();
    }
    fs::path small_drive() {
        return drive("small", {{"kind", "ramp"}, {"slope_deg", 12}, {"uphill_deg", 90}}, 0, 0, 0,
                     {"ARC length=3", "TURN by=30", "ARC length=2"},
                     {{{"effect", "downslope_slide"}, {"params", {{"beta", 0.5}}}}});
    }
    fs::path dir_;
};

const Json kSlide = {{{"effect", "downslope_slide"}, {"params", {{"beta", 0.55}}}}};

// The seed paper's "prediction": slip parameters calibrated per surface on
// many drives, then used to predict another.
TEST_F(InvestigateCli, ACampaignFitPredictsADriveItNeverSaw) {
    const fs::path a = drive("a", {{"kind", "crater"}, {"radius_m", 12}, {"wall_deg", 16}}, -2, -12, 0,
                             {"ARC length=7", "ARC length=5 radius=9", "TURN by=-45", "ARC length=4"}, kSlide, 1);
    const fs::path b = drive("b", {{"kind", "ramp"}, {"slope_deg", 14}, {"uphill_deg", 45}}, 0, 0, 90,
                             {"ARC length=6", "TURN by=120", "ARC length=5", "ARC length=-2"}, kSlide, 2);
    const fs::path c = drive("c", {{"kind", "hills"}, {"seed", 2}}, 0, 0, 200,
                             {"ARC length=6 radius=-10", "ARC length=6", "TURN by=60", "ARC length=5"}, kSlide, 3);
    const fs::path unseen = drive("unseen", {{"kind", "ramp"}, {"slope_deg", 17}, {"uphill_deg", 200}}, 0, 0, 10,
                                  {"ARC length=8", "TURN by=-70", "ARC length=6 radius=12"}, kSlide, 4);
    Json campaign = {{"drives", Json::array()}};
    for (const char* n : {"a", "b", "c"})
        campaign["drives"].push_back({{"scenario", std::string(n) + "/scenario.json"},
                                      {"telemetry", std::string(n) + "/telemetry.csv"}});
    std::ofstream(dir_ / "campaign.json") << campaign.dump(2);

    ToolResult r = run_command(kTraverse + " diagnose --campaign " + (dir_ / "campaign.json").string() +
                       " --no-slip --quiet --json " + (dir_ / "d.json").string());
    ASSERT_EQ(r.code, 0) << r.output;
    const Json d = read_json(dir_ / "d.json");
    ASSERT_TRUE(d["significant"].get<bool>()) << d["finding"];
    EXPECT_EQ(d["candidates"][0]["effect"], "downslope_slide") << d["finding"];
    EXPECT_EQ(d["drives"].size(), 3u);
    // A held-out score is a number where it was computed (the significant
    // ones have one) and null where it was not -- never a 0 that was not measured.
    for (const Json& c : d["candidates"]) {
        if (c["significant"].get<bool>()) EXPECT_TRUE(c["heldout_improvement"].is_number()) << c.dump();
        EXPECT_TRUE(c["heldout_improvement"].is_number() || c["heldout_improvement"].is_null()) << c.dump();
        EXPECT_FALSE(c["heldout_improvement"].is_number() && c["heldout_improvement"].get<double>() == 0.0 &&
                     c["heldout_rms_m"].get<double>() == 0.0)
            << c.dump();
    }
    // The spec's channels in "features"; the TURNs' own channel beside them.
    ASSERT_FALSE(d["features"].empty());
    for (const Json& f : d["features"]) {
        const std::string ch = f["channel"];
        EXPECT_TRUE(ch == "along" || ch == "cross" || ch == "heading") << ch;
    }
    ASSERT_TRUE(d.contains("turn_features"));
    ASSERT_FALSE(d.at("turn_features").empty()) << "the drives turn 45, 120 and 60 degrees";
    for (const Json& f : d.at("turn_features")) EXPECT_EQ(f["channel"], "turn");

    r = run_command(kTraverse + " fit --campaign " + (dir_ / "campaign.json").string() +
            " --no-slip --add downslope_slide --quiet --out " + (dir_ / "model.json").string());
    ASSERT_EQ(r.code, 0) << r.output;
    const Json m = read_json(dir_ / "model.json");
    const double beta = m["effects"][0]["params"]["beta"], sd = m["effects"][0]["std"]["beta"];
    EXPECT_NEAR(beta, 0.55, 3 * sd + 0.02 * 0.55) << "+- " << sd;
    EXPECT_EQ(m["fit"]["drives"].size(), 3u);
    EXPECT_TRUE(fs::exists(dir_ / "history.jsonl")) << "fit appends to the history beside its output";
    {
        // The entry: what the fit started from (no model: --no-slip), what it
        // wrote, and the fitted model with its std (docs/history.md).
        std::ifstream in(dir_ / "history.jsonl");
        std::string line, last;
        while (std::getline(in, line))
            if (!line.empty()) last = line;
        const Json e = Json::parse(last);
        EXPECT_EQ(e["verb"], "fit");
        EXPECT_FALSE(e["inputs"].contains("model")) << e["inputs"].dump();
        EXPECT_EQ(e.value("output", ""), (dir_ / "model.json").string());
        ASSERT_TRUE(e["model"]["effects"][0].contains("std")) << e["model"].dump();
        EXPECT_EQ(e["model"]["effects"][0]["std"]["beta"].get<double>(), sd);
    }

    // The unseen drive: the no-slip prediction is off, the campaign's model is not.
    r = run_command(kTraverse + " compare " + args(unseen) + " --no-slip --quiet --no-history --out " + (dir_ / "u0").string());
    ASSERT_EQ(r.code, 0) << r.output;
    r = run_command(kTraverse + " compare " + args(unseen) + " --model " + (dir_ / "model.json").string() +
            " --quiet --no-history --out " + (dir_ / "u1").string());
    ASSERT_EQ(r.code, 0) << r.output;
    const double rms0 = read_json(dir_ / "u0" / "metrics.json")["rms_position_m"];
    const double rms1 = read_json(dir_ / "u1" / "metrics.json")["rms_position_m"];
    EXPECT_GT(rms0, 0.15);
    EXPECT_LT(rms1, 0.02) << "the fitted model predicts a drive it was not fitted to";
    for (const char* f : {"metrics.json", "aligned.csv", "map.png", "errors.png", "growth.png", "report.md"})
        EXPECT_TRUE(fs::exists(dir_ / "u1" / f)) << f;
}

// formats.md: "extra columns are kept". Another tool's columns (a number,
// a text with a comma in it) come back in aligned.csv beside the measured
// roll and pitch, cell for cell as written.
TEST_F(InvestigateCli, AlignedCsvKeepsTheTelemetrysExtraColumns) {
    const fs::path d = small_drive();
    std::ifstream in(d / "telemetry.csv");
    std::ofstream out(d / "extra.csv");
    std::string line;
    std::vector<std::string> rolls;
    for (int i = 0; std::getline(in, line); ++i) {
        if (line.empty() || line[0] == '#') continue;
        if (rolls.empty() && line.rfind("time_s", 0) == 0) {
            out << line << ",vo_quality,note\n";
            rolls.push_back("header");
            continue;
        }
        out << line << "," << 0.5 + 0.001 * i << ",\"frame " << i << ", ok\"\n";
    }
    out.close();
    const ToolResult r = run_command(kTraverse + " compare " + (d / "scenario.json").string() + " --telemetry " +
                                     (d / "extra.csv").string() + " --no-slip --quiet --no-history --out " +
                                     (dir_ / "x").string());
    ASSERT_EQ(r.code, 0) << r.output;
    std::ifstream a(dir_ / "x" / "aligned.csv");
    std::string header, first;
    ASSERT_TRUE(std::getline(a, header));
    ASSERT_TRUE(std::getline(a, first));
    // The old columns keep their places; the new ones and the telemetry's follow.
    EXPECT_EQ(header.rfind("line,time_s,command,progress,wheel_distance_m,x,y,z,yaw_deg,model_x,model_y,model_z,"
                           "model_yaw_deg,along_m,cross_m,height_m,heading_deg,position_m,outlier,",
                           0),
              0u)
        << header;
    const std::string tail = ",outlier,roll_deg,pitch_deg,model_roll_deg,model_pitch_deg,vo_quality,note";
    EXPECT_EQ(header.substr(header.size() - tail.size()), tail) << header;
    EXPECT_NE(first.find(",\"frame "), std::string::npos) << first;
    EXPECT_EQ(first.substr(first.size() - 5), ", ok\"") << first;
}

// A fit of two parameters writes their covariance (std_i std_k correlation),
// and check --dispersion with that model draws them together.
TEST_F(InvestigateCli, AFitsCovarianceIsWrittenAndTheDispersionDrawsFromIt) {
    const fs::path d = small_drive();
    ToolResult r = run_command(kTraverse + " fit " + args(d) + " --no-slip --add downslope_slide --add odometry_scale"
                               " --quiet --no-history --out " + (dir_ / "m.json").string());
    ASSERT_EQ(r.code, 0) << r.output;
    const Json m = read_json(dir_ / "m.json");
    ASSERT_TRUE(m.contains("covariance")) << m.dump(1);
    const Json& cov = m["covariance"];
    ASSERT_EQ(cov["params"].size(), 2u);
    const Json& fp = m["fit"]["params"];
    for (size_t i = 0; i < 2; ++i) {
        ASSERT_EQ(cov["params"][i], fp[i]["name"]);
        const double sd = fp[i]["std"];
        EXPECT_NEAR(cov["matrix"][i][i].get<double>(), sd * sd, 1e-12 * (1 + sd * sd));
        const double c = m["fit"]["correlation"][0][1];
        EXPECT_NEAR(cov["matrix"][0][1].get<double>(), double(fp[0]["std"]) * double(fp[1]["std"]) * c, 1e-15);
        EXPECT_EQ(cov["matrix"][0][1], cov["matrix"][1][0]);
    }
    r = run_command(kTraverse + " check " + (d / "scenario.json").string() + " --model " + (dir_ / "m.json").string() +
                    " --dispersion 10 --step-m 0.05 --quiet --json " + (dir_ / "c.json").string());
    ASSERT_LE(r.code, 1) << r.output;
    const Json c = read_json(dir_ / "c.json");
    EXPECT_EQ(c["dispersion"]["config"]["correlated"].size(), 2u) << c["dispersion"]["config"].dump();
}

// A parameter held with --fix keeps the uncertainty the model file gave it
// (check --dispersion samples it), with its covariance among the kept ones;
// with the refitted one it is unknown and 0. It was dropped, so a later
// dispersion no longer varied it.
TEST_F(InvestigateCli, AFixedParameterKeepsTheStdItWasReadWith) {
    const fs::path d = small_drive();
    ToolResult r = run_command(kTraverse + " fit " + args(d) + " --no-slip --add downslope_slide --add odometry_scale"
                               " --quiet --no-history --out " + (dir_ / "m.json").string());
    ASSERT_EQ(r.code, 0) << r.output;
    const Json m = read_json(dir_ / "m.json");
    const double sd_scale = m["effects"][1]["std"]["scale"];
    r = run_command(kTraverse + " fit " + args(d) + " --model " + (dir_ / "m.json").string() +
                    " --fix odometry_scale.scale --quiet --no-history --out " + (dir_ / "m2.json").string());
    ASSERT_EQ(r.code, 0) << r.output;
    const Json m2 = read_json(dir_ / "m2.json");
    ASSERT_TRUE(m2["effects"][1]["std"].contains("scale")) << m2.dump(1);
    EXPECT_EQ(m2["effects"][1]["std"]["scale"].get<double>(), sd_scale);
    ASSERT_TRUE(m2.contains("covariance")) << m2.dump(1);
    const Json& cov = m2["covariance"];
    ASSERT_EQ(cov["params"].size(), 2u);
    EXPECT_EQ(cov["params"][1], "odometry_scale.scale");
    EXPECT_NEAR(cov["matrix"][1][1].get<double>(), m["covariance"]["matrix"][1][1].get<double>(), 1e-18);
    EXPECT_EQ(cov["matrix"][0][1].get<double>(), 0.0);
}

TEST_F(InvestigateCli, AddingAnEffectTheModelHasRefitsItWithANote) {
    const fs::path d = small_drive();
    std::ofstream(dir_ / "start.json") << R"({"effects": [{"effect": "downslope_slide", "params": {"beta": 0.1}}]})";
    const ToolResult r = run_command(kTraverse + " fit " + args(d) + " --model " + (dir_ / "start.json").string() +
                                     " --add downslope_slide --no-history --out " + (dir_ / "m2.json").string());
    ASSERT_EQ(r.code, 0) << r.output;
    EXPECT_NE(r.output.find("the model already has downslope_slide"), std::string::npos) << r.output;
    const Json m = read_json(dir_ / "m2.json");
    ASSERT_EQ(m["effects"].size(), 1u) << "added once, not twice";
    const double beta = m["effects"][0]["params"]["beta"], sd = m["effects"][0]["std"]["beta"];
    EXPECT_NEAR(beta, 0.5, 3 * sd + 0.05) << "the drive was made with beta 0.5; +- " << sd;
}

TEST_F(InvestigateCli, BadArgumentsAreClearErrorsAndWriteNothing) {
    const fs::path d = small_drive();
    const std::string out = (dir_ / "m.json").string();
    struct Bad {
        std::string args;
        std::string says;
    };
    const std::vector<Bad> bad = {
        {"fit " + args(d) + " --no-slip", "nothing to fit"},
        {"fit " + args(d) + " --no-slip --add slippage", "unknown effect"},
        {"fit " + args(d) + " --no-slip --add 'custom:yaw=k*curvature'", "unknown target 'yaw'"},
        {"fit " + args(d) + " --no-slip --add 'custom:yaw_rate=k*curvatur'", "did you mean 'curvature'"},
        {"fit " + args(d) + " --no-slip --add 'custom:yaw_rate=2*curvature'", "no parameter to fit"},
        {"fit " + args(d) + " --no-slip --add 'custom:yaw_rate=k*(curvature'", "does not parse"},
        {"fit " + args(d) + " --no-slip --add material_slip", "no materials map"},
        {"fit " + args(d) + " --no-slip --add downslope_slide --fix wheel_slip.alpha", "no such parameter"},
        {"fit " + (d / "scenario.json").string() + " --no-slip --add downslope_slide", "--telemetry"},
        {"compare --campaign x.json", "campaign"},
    };
    for (const Bad& b : bad) {
        const ToolResult r = run_command(kTraverse + " " + b.args + " --out " + out);
        EXPECT_EQ(r.code, 2) << b.args << "\n" << r.output;
        EXPECT_NE(r.output.find(b.says), std::string::npos) << b.args << "\n" << r.output;
        EXPECT_FALSE(fs::exists(out)) << b.args;
    }
    // An output under a file (a typo'd folder that is a file) is refused
    // before the work, naming the file.
    std::ofstream(dir_ / "afile") << "x";
    for (const std::string& cmd : {"fit " + args(d) + " --no-slip --add downslope_slide --no-history --out " + (dir_ / "afile/m.json").string(),
                                   "diagnose " + args(d) + " --out " + (dir_ / "afile/diag").string() + " --json " + (dir_ / "j.json").string(),
                                   "compare " + args(d) + " --no-history --out " + (dir_ / "afile/c").string()}) {
        const ToolResult r = run_command(kTraverse + " " + cmd);
        EXPECT_EQ(r.code, 2) << cmd << "\n" << r.output;
        EXPECT_NE(r.output.find("afile is a file, not a folder"), std::string::npos) << cmd << "\n" << r.output;
    }
}

TEST_F(InvestigateCli, TelemetryThatDoesNotBelongToTheScenarioIsRefused) {
    const fs::path d = small_drive();
    // The last row claims command 7 of a 3-command sequence.
    std::ifstream in(d / "telemetry.csv");
    std::vector<std::string> rows;
    for (std::string line; std::getline(in, line);) rows.push_back(line);
    std::string& last = rows.back();
    const size_t c0 = last.find(','), c1 = last.find(',', c0 + 1);
    last = last.substr(0, c0) + ",7" + last.substr(c1);
    std::string edited;
    for (const std::string& r : rows) edited += r + "\n";
    const std::string where = "bad.csv:" + std::to_string(rows.size()) + ":";
    std::ofstream(dir_ / "bad.csv") << edited;
    const ToolResult r = run_command(kTraverse + " compare " + (d / "scenario.json").string() + " --telemetry " +
                             (dir_ / "bad.csv").string() + " --quiet --out " + (dir_ / "c").string());
    EXPECT_EQ(r.code, 2) << r.output;
    EXPECT_NE(r.output.find(where), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("beyond the sequence"), std::string::npos) << r.output;
    EXPECT_FALSE(fs::exists(dir_ / "c" / "metrics.json"));
}

TEST_F(InvestigateCli, AFitThatDoesNotConvergeSaysSoAndWritesNoModel) {
    const fs::path d = small_drive();
    const ToolResult r = run_command(kTraverse + " fit " + args(d) +
                             " --no-slip --add downslope_slide --add yaw_drift --max-iterations 1 --out " +
                             (dir_ / "m.json").string());
    EXPECT_EQ(r.code, 1) << r.output;
    EXPECT_NE(r.output.find("did not converge"), std::string::npos) << r.output;
    EXPECT_FALSE(fs::exists(dir_ / "m.json"));
}

TEST_F(InvestigateCli, AVisualOdometryOutlierIsReportedAndKeptOutOfTheFit) {
    const Json c = {{"terrain", {{"kind", "ramp"}, {"slope_deg", 12}, {"uphill_deg", 90}}},
                    {"start", {{"x", 0}, {"y", 0}, {"yaw_deg", 0}}},
                    {"sequence", {"ARC length=6", "TURN by=30", "ARC length=4"}},
                    {"effects", kSlide},
                    {"noise", {{"position_m", 0.01}, {"heading_deg", 0.15}, {"seed", 5}}},
                    {"outliers", {{{"row", 30}, {"offset_m", {1000, 0, 0}}}}}};
    std::ofstream(dir_ / "o.json") << c.dump(2);
    ToolResult r = run_command(kMakeTruth + " " + (dir_ / "o.json").string() + " --out " + (dir_ / "o").string() + " --quiet");
    ASSERT_EQ(r.code, 0) << r.output;
    r = run_command(kTraverse + " compare " + args(dir_ / "o") + " --no-slip --no-history --out " + (dir_ / "c").string());
    ASSERT_EQ(r.code, 0) << r.output;
    EXPECT_NE(r.output.find("visual-odometry outlier"), std::string::npos) << r.output;
    const Json m = read_json(dir_ / "c" / "metrics.json");
    ASSERT_EQ(m["outliers"].size(), 1u);
    EXPECT_LT(m["max_position_m"].get<double>(), 5.0) << "the outlier is not in the statistics";
    r = run_command(kTraverse + " fit " + args(dir_ / "o") + " --no-slip --add downslope_slide --quiet --no-history --out " +
            (dir_ / "m.json").string());
    ASSERT_EQ(r.code, 0) << r.output;
    const Json f = read_json(dir_ / "m.json");
    EXPECT_NEAR(f["effects"][0]["params"]["beta"].get<double>(), 0.55, 0.03);
    EXPECT_LT(f["fit"]["rms_position_m_after"].get<double>(), 0.02);
    // Without --out no model is written, but a history named with --history
    // still gets the step, with the fitted model in it.
    r = run_command(kTraverse + " fit " + args(dir_ / "o") + " --no-slip --add downslope_slide --history " +
                    (dir_ / "h2.jsonl").string());
    ASSERT_EQ(r.code, 0) << r.output;
    const Loaded<History> h = load_history((dir_ / "h2.jsonl").string());
    ASSERT_TRUE(h.ok());
    // A history begun by a fit starts where the fit started: the starting
    // model's comparison (no slip, its "before"), then the fit.
    ASSERT_EQ(h.value->entries.size(), 2u);
    EXPECT_EQ(h.value->entries[0].verb, "compare");
    EXPECT_EQ(h.value->entries[0].label, "no slip");
    ASSERT_TRUE(h.value->entries[0].metrics.rms_position_m);
    EXPECT_GT(*h.value->entries[0].metrics.rms_position_m, 0.05);
    EXPECT_EQ(h.value->entries[1].verb, "fit");
    EXPECT_NEAR(h.value->entries[1].model["effects"][0]["params"]["beta"].get<double>(), 0.55, 0.03);
    ASSERT_TRUE(h.value->entries[1].metrics.rms_position_m);
    EXPECT_LT(*h.value->entries[1].metrics.rms_position_m, 0.02);
    // The next fit adds one step (the history has its start already).
    r = run_command(kTraverse + " fit " + args(dir_ / "o") + " --no-slip --add downslope_slide --quiet --history " +
                    (dir_ / "h2.jsonl").string());
    ASSERT_EQ(r.code, 0) << r.output;
    EXPECT_EQ(load_history((dir_ / "h2.jsonl").string()).value->entries.size(), 3u);
}

// The table shows every entry's time in UTC (one written with an offset
// converted), a metric an entry lacks as "-", and an empty history is a
// history with nothing to draw.
TEST_F(InvestigateCli, HistoryTableIsInUtcWithMissingMetricsShownAsADash) {
    std::ofstream(dir_ / "h.jsonl")
        << R"({"format": "traverse-history/1", "verb": "compare", "label": "no slip", "time_utc": "2025-03-01T16:02:11+02:00", "metrics": {"rms_position_m": 0.5}})"
        << "\n";
    ToolResult r = run_command(kTraverse + " history " + (dir_ / "h.jsonl").string() + " --out " + (dir_ / "h.png").string());
    ASSERT_EQ(r.code, 0) << r.output;
    EXPECT_NE(r.output.find("2025-03-01T14:02:11Z"), std::string::npos) << r.output;
    EXPECT_EQ(r.output.find("nan"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("50.00          -"), std::string::npos) << r.output;
    std::ofstream(dir_ / "empty.jsonl") << "";
    r = run_command(kTraverse + " history " + (dir_ / "empty.jsonl").string() + " --out " + (dir_ / "e.png").string());
    EXPECT_EQ(r.code, 0) << r.output;
    EXPECT_NE(r.output.find("no entries yet"), std::string::npos) << r.output;
    EXPECT_FALSE(fs::exists(dir_ / "e.png"));
}

// compare is of one drive: its help does not offer --campaign, which it
// refuses with a pointer to the verbs that take one.
TEST_F(InvestigateCli, CompareOffersNoCampaign) {
    ToolResult r = run_command(kTraverse + " compare --help");
    ASSERT_EQ(r.code, 0) << r.output;
    EXPECT_EQ(r.output.find("--campaign"), std::string::npos) << r.output;
    std::ofstream(dir_ / "c.json") << "{}";
    r = run_command(kTraverse + " compare --campaign " + (dir_ / "c.json").string());
    EXPECT_EQ(r.code, 2) << r.output;
    EXPECT_NE(r.output.find("fit and diagnose take --campaign"), std::string::npos) << r.output;
}

TEST_F(InvestigateCli, HistoryOfABrokenFileIsAClearError) {
    std::ofstream(dir_ / "h.jsonl") << "{\"format\": \"traverse-history/1\", \"verb\": \"compare\"\n{not json}\n";
    const ToolResult r = run_command(kTraverse + " history " + (dir_ / "h.jsonl").string());
    EXPECT_EQ(r.code, 2) << r.output;
    EXPECT_NE(r.output.find("h.jsonl:"), std::string::npos) << r.output;
    EXPECT_FALSE(fs::exists(dir_ / "history.png"));
}

}  // namespace

// A campaign that lists one drive twice counts its rows twice (the std come
// out sqrt(2) too small): warned, naming both entries; the fit's row count is
// the rows it used (the model file's fit.samples).
TEST_F(InvestigateCli, ACampaignListingADriveTwiceIsWarned) {
    const fs::path d = small_drive();
    Json campaign = {{"drives", Json::array()}};
    // The second time through a link to its folder: the same files, other paths.
    fs::create_directory_symlink(d, dir_ / "alias");
    campaign["drives"].push_back({{"scenario", "small/scenario.json"}, {"telemetry", "small/telemetry.csv"}});
    campaign["drives"].push_back({{"scenario", "alias/scenario.json"}, {"telemetry", "alias/telemetry.csv"}});
    std::ofstream(dir_ / "twice.json") << campaign.dump(2);
    const ToolResult r = run_command(kTraverse + " fit --campaign " + (dir_ / "twice.json").string() +
                                     " --no-slip --add downslope_slide --no-history --out " + (dir_ / "m.json").string());
    ASSERT_EQ(r.code, 0) << r.output;
    EXPECT_NE(r.output.find("is drive 1 again"), std::string::npos) << r.output;
    const Json m = read_json(dir_ / "m.json");
    EXPECT_NE(r.output.find("to " + std::to_string(m["fit"]["samples"].get<int>()) + " rows of 2 drives"),
              std::string::npos)
        << r.output;
}

// ---- Telemetry broken as real logs are --------------------------------------
// compare / diagnose / fit against telemetry cut short or with a command
// missing, in the wrong unit, with an absurd cell, with rows missing
// mid-drive; a model naming a material the map does not have; and fit's
// "after" scored as compare scores the model it wrote. The bundled
// crater-wall investigation is the drive, edited here.

namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;
using traverse::testing_cli::kMakeTruth;
using traverse::testing_cli::kTraverse;
using traverse::testing_cli::read_json;
using traverse::testing_cli::run_command;
using traverse::testing_cli::ScratchDir;
using traverse::testing_cli::slurp;

const fs::path kCraterWallDir = fs::path(TRAVERSE_SOURCE_DIR) / "assets/data/investigations/crater-wall";

// The crater-wall telemetry as rows of cells, to edit.
struct TelemetryTable {
    std::vector<std::string> header;
    std::vector<std::vector<std::string>> rows;
    int col(const std::string& name) const {
        for (size_t i = 0; i < header.size(); ++i)
            if (header[i] == name) return int(i);
        ADD_FAILURE() << "no column " << name;
        return 0;
    }
    double at(size_t r, const std::string& name) const { return std::stod(rows[r][size_t(col(name))]); }
    void set(size_t r, const std::string& name, double v) {
        std::ostringstream o;
        o.precision(17);
        o << v;
        rows[r][size_t(col(name))] = o.str();
    }
    std::string text() const {
        std::string s;
        auto line = [&](const std::vector<std::string>& cells) {
            for (size_t i = 0; i < cells.size(); ++i) s += (i ? "," : "") + cells[i];
            s += "\n";
        };
        line(header);
        for (const auto& r : rows) line(r);
        return s;
    }
};

std::vector<std::string> split_cells(const std::string& line) {
    std::vector<std::string> out;
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) out.push_back(cell);
    return out;
}

TelemetryTable crater_wall_table() {
    TelemetryTable c;
    std::ifstream f(kCraterWallDir / "telemetry.csv");
    std::string line;
    std::getline(f, line);
    c.header = split_cells(line);
    while (std::getline(f, line))
        if (!line.empty()) c.rows.push_back(split_cells(line));
    return c;
}

class CompareCli : public ::testing::Test {
protected:
    CompareCli() : dir_("traverse_compare_cli") {
        for (const char* f : {"scenario.json", "drive.seq", "terrain.dem.json", "heights.png"})
            fs::copy_file(kCraterWallDir / f, dir_.path() / f);
    }
    std::string scenario() const { return dir_.p("scenario.json"); }
    // Writes the telemetry as NAME and runs `traverse VERB scenario --telemetry NAME EXTRA`.
    ToolResult run(const std::string& verb, const TelemetryTable& csv, const std::string& name, const std::string& extra = "") {
        dir_.write(name, csv.text());
        return run_command(kTraverse + " " + verb + " " + scenario() + " --telemetry " + dir_.p(name) + " " + extra);
    }
    ScratchDir dir_;
};

size_t count_of(const std::string& s, const std::string& what) {
    size_t n = 0;
    for (size_t at = s.find(what); at != std::string::npos; at = s.find(what, at + 1)) ++n;
    return n;
}

// The report's row of command k (1-based, as the report numbers them).
std::string report_row_of(const std::string& report, int k) {
    const std::string key = "\n| " + std::to_string(k) + " | `";
    const size_t at = report.find(key);
    if (at == std::string::npos) return "";
    return report.substr(at + 1, report.find('\n', at + 1) - at - 1);
}

// ---- 1. Commands the log does not reach have no data, not a perfect match --

TEST_F(CompareCli, CommandsTheLogEndsBeforeHaveNoDataAndAreNamed) {
    TelemetryTable csv = crater_wall_table();
    TelemetryTable cut = csv;
    cut.rows.clear();
    for (size_t r = 0; r < csv.rows.size(); ++r)
        if (csv.at(r, "command") <= 2) cut.rows.push_back(csv.rows[r]);
    const ToolResult r = run("compare", cut, "cut.csv", "--no-history --quiet --out " + dir_.p("out"));
    ASSERT_EQ(r.code, 0) << r.output;
    EXPECT_NE(r.output.find("the log ends in command 2"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("commands 3-5"), std::string::npos) << r.output;
    const Json m = read_json(dir_.path() / "out/metrics.json");
    ASSERT_EQ(m["commands"].size(), 6u);
    for (int k = 0; k < 6; ++k) {
        const Json& c = m["commands"][size_t(k)];
        if (k <= 2) {
            EXPECT_GT(c["samples"].get<int>(), 0);
            EXPECT_TRUE(c["rms_position_m"].is_number()) << c.dump();
        } else {
            EXPECT_EQ(c["samples"].get<int>(), 0);
            EXPECT_TRUE(c["rms_position_m"].is_null()) << c.dump();
            EXPECT_TRUE(c["rms_heading_deg"].is_null()) << c.dump();
            EXPECT_TRUE(c["final_position_m"].is_null()) << c.dump();
        }
    }
    const std::string report = slurp(dir_.path() / "out/report.md");
    for (int k = 4; k <= 6; ++k) {
        const std::string row = report_row_of(report, k);
        EXPECT_NE(row.find("| 0 | - | - | - |"), std::string::npos) << row;
        EXPECT_EQ(row.find("0.0 cm"), std::string::npos) << row;
    }
    EXPECT_EQ(report_row_of(report, 1).find(" - "), std::string::npos) << report_row_of(report, 1);
}

TEST_F(CompareCli, ACommandTheLogSkipsHasNoDataAndIsNamed) {
    TelemetryTable csv = crater_wall_table();
    TelemetryTable skip = csv;
    skip.rows.clear();
    for (size_t r = 0; r < csv.rows.size(); ++r)
        if (csv.at(r, "command") != 3) skip.rows.push_back(csv.rows[r]);
    const ToolResult r = run("compare", skip, "skip.csv", "--no-history --quiet --out " + dir_.p("out"));
    ASSERT_EQ(r.code, 0) << r.output;
    EXPECT_NE(r.output.find("the log skips from command 2"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("to command 4: command 3 "), std::string::npos) << r.output;
    const Json m = read_json(dir_.path() / "out/metrics.json");
    EXPECT_EQ(m["commands"][3]["samples"].get<int>(), 0);
    EXPECT_TRUE(m["commands"][3]["rms_position_m"].is_null());
    EXPECT_TRUE(m["commands"][4]["rms_position_m"].is_number());
    EXPECT_NE(report_row_of(slurp(dir_.path() / "out/report.md"), 4).find("| 0 | - | - | - |"), std::string::npos);
}

// ---- 2. Positions in another unit are refused before any work -------------

// Every position scaled about the site's origin (a log written in another unit).
TelemetryTable scaled_table(double factor) {
    TelemetryTable c = crater_wall_table();
    for (size_t r = 0; r < c.rows.size(); ++r)
        for (const char* k : {"x", "y", "z"}) c.set(r, k, c.at(r, k) * factor);
    return c;
}

TEST_F(CompareCli, PositionsInCentimetresOrMillimetresAreRefusedWithTheConversion) {
    for (const auto& [factor, unit, fix] : {std::tuple{100.0, "centimetres", "divide x, y and z by 100"},
                                           std::tuple{1000.0, "millimetres", "divide x, y and z by 1000"},
                                           std::tuple{0.001, "kilometres", "multiply x, y and z by 1000"}}) {
        const std::string name = std::string(unit) + ".csv";
        for (const char* verb : {"compare", "diagnose", "fit"}) {
            const std::string extra = std::string(verb) == "fit" ? "--no-slip --add downslope_slide --quiet"
                                      : std::string(verb) == "compare" ? "--no-history --quiet --out " + dir_.p("o")
                                                                       : "--quiet";
            const ToolResult r = run(verb, scaled_table(factor), name, extra);
            EXPECT_EQ(r.code, 2) << verb << " " << unit << "\n" << r.output;
            EXPECT_NE(r.output.find(dir_.p(name) + ":"), std::string::npos) << r.output;
            EXPECT_NE(r.output.find(unit), std::string::npos) << r.output;
            EXPECT_NE(r.output.find(fix), std::string::npos) << r.output;
        }
        EXPECT_FALSE(fs::exists(dir_.path() / "o/metrics.json")) << unit;
    }
}

// A rover slipping hard travels much less than commanded, but not a
// hundredth: its log, a few VO glitches in it, and a rover stuck in place
// are all compared.
TEST_F(CompareCli, StrongSlipOutliersAndAStuckRoverAreNotTakenForAnotherUnit) {
    const TelemetryTable csv = crater_wall_table();
    const double x0 = csv.at(0, "x"), y0 = csv.at(0, "y");
    for (double kept : {0.5, 0.25, 0.1}) {  // 50, 75 and 90 % slip: the path shrunk towards the start
        TelemetryTable slip = csv;
        for (size_t r = 0; r < slip.rows.size(); ++r) {
            slip.set(r, "x", x0 + kept * (csv.at(r, "x") - x0));
            slip.set(r, "y", y0 + kept * (csv.at(r, "y") - y0));
        }
        const ToolResult r = run("compare", slip, "slip.csv", "--no-history --quiet --out " + dir_.p("o"));
        EXPECT_NE(r.code, 2) << kept << "\n" << r.output;
        EXPECT_TRUE(fs::exists(dir_.path() / "o/metrics.json"));
        fs::remove_all(dir_.path() / "o");
    }
    TelemetryTable glitches = csv;
    for (size_t r : {40u, 120u, 200u}) glitches.set(r, "x", csv.at(r, "x") + 6.0);
    ToolResult r = run("compare", glitches, "glitches.csv", "--no-history --quiet --out " + dir_.p("o"));
    EXPECT_NE(r.code, 2) << r.output;
    EXPECT_GE(count_of(r.output, "visual-odometry outlier"), 3u) << r.output;
    // Stuck: the start pose with centimetre noise (deterministic), every row.
    TelemetryTable stuck = csv;
    for (size_t r2 = 0; r2 < stuck.rows.size(); ++r2) {
        stuck.set(r2, "x", x0 + 0.01 * std::sin(1.7 * double(r2)));
        stuck.set(r2, "y", y0 + 0.01 * std::cos(2.3 * double(r2)));
    }
    r = run("compare", stuck, "stuck.csv", "--no-history --quiet --out " + dir_.p("o2"));
    EXPECT_NE(r.code, 2) << r.output;
    EXPECT_EQ(r.output.find("kilometres"), std::string::npos) << r.output;
}

// A log that starts in a later command (so not checked against the start)
// with every pose a kilometre away is refused: it is not on this terrain.
TEST_F(CompareCli, PosesFarOffTheTerrainAreRefused) {
    TelemetryTable csv = crater_wall_table();
    TelemetryTable off;
    off.header = csv.header;
    for (size_t r = 0; r < csv.rows.size(); ++r)
        if (csv.at(r, "command") >= 1) off.rows.push_back(csv.rows[r]);
    for (size_t r = 0; r < off.rows.size(); ++r) off.set(r, "x", off.at(r, "x") + 1000.0);
    const ToolResult r = run("compare", off, "off.csv", "--no-history --quiet --out " + dir_.p("o"));
    EXPECT_EQ(r.code, 2) << r.output;
    EXPECT_NE(r.output.find("off.csv:2:"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("far off the terrain"), std::string::npos) << r.output;
    EXPECT_FALSE(fs::exists(dir_.path() / "o/metrics.json"));
}

// ---- 4. An absurd coordinate is refused where it is, and printed short -----

TEST_F(CompareCli, AnAbsurdCoordinateIsRefusedAtItsLineAndColumn) {
    TelemetryTable csv = crater_wall_table();
    csv.rows[50][size_t(csv.col("x"))] = "1e300";
    const ToolResult r = run("compare", csv, "huge.csv", "--no-history --quiet --out " + dir_.p("o"));
    EXPECT_EQ(r.code, 2) << r.output;
    // Row 50 is line 52 (the header is line 1); x is column 4.
    EXPECT_NE(r.output.find("huge.csv:52:4: "), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("1e+300"), std::string::npos) << r.output;
    EXPECT_EQ(r.output.find("0000000000"), std::string::npos) << "a number printed in full:\n" << r.output;
    EXPECT_EQ(r.output.find("outlier"), std::string::npos) << r.output;
    // Within the bound it is read, as a VO outlier, and said in few digits.
    TelemetryTable far = crater_wall_table();
    far.rows[50][size_t(far.col("x"))] = "5e6";
    const ToolResult ok = run("compare", far, "far.csv", "--no-history --quiet --out " + dir_.p("o2"));
    EXPECT_NE(ok.code, 2) << ok.output;
    EXPECT_NE(ok.output.find("far.csv:52: visual-odometry outlier (its error departs 5e+06 m"), std::string::npos)
        << ok.output;
    EXPECT_EQ(ok.output.find("0000000"), std::string::npos) << "a number printed in full:\n" << ok.output;
}

// ---- 6. Rows missing mid-drive are a gap, not an outlier or a jump ---------

TEST_F(CompareCli, AGapInTheLogIsNeitherAnOutlierNorAJump) {
    TelemetryTable csv = crater_wall_table();
    TelemetryTable gap;
    gap.header = csv.header;
    for (size_t r = 0; r < csv.rows.size(); ++r)
        if (r < 100 || r >= 180) gap.rows.push_back(csv.rows[r]);
    const ToolResult r = run("compare", gap, "gap.csv", "--no-history --quiet --out " + dir_.p("o"));
    ASSERT_EQ(r.code, 0) << r.output;
    EXPECT_EQ(r.output.find("outlier"), std::string::npos) << r.output;
    EXPECT_EQ(r.output.find("jump"), std::string::npos) << r.output;
    const Json m = read_json(dir_.path() / "o/metrics.json");
    EXPECT_TRUE(m["outliers"].empty()) << m["outliers"].dump();
    EXPECT_TRUE(m["jumps"].empty()) << m["jumps"].dump();
    // A re-localisation in the same gap larger than the error's growth over
    // it could be still is one: every row after it a metre off to the east.
    TelemetryTable jumped = gap;
    for (size_t k = 100; k < jumped.rows.size(); ++k) jumped.set(k, "x", jumped.at(k, "x") + 1.0);
    const ToolResult j = run("compare", jumped, "jumped.csv", "--no-history --quiet --out " + dir_.p("o2"));
    EXPECT_NE(j.output.find("jumped.csv:" + std::to_string(102) + ": the measured poses jump"), std::string::npos)
        << j.output;
}

// ---- 7. Roll and pitch are compared, and a flipped or radian column said ---

TEST_F(CompareCli, RollAndPitchErrorsAreReportedAndABadColumnAtTheStartIsWarned) {
    const TelemetryTable csv = crater_wall_table();
    ToolResult r = run("compare", csv, "t.csv", "--no-history --quiet --out " + dir_.p("o"));
    ASSERT_EQ(r.code, 0) << r.output;
    EXPECT_EQ(r.output.find("roll_deg"), std::string::npos) << r.output;
    EXPECT_EQ(r.output.find("pitch_deg"), std::string::npos) << r.output;
    const Json good = read_json(dir_.path() / "o/metrics.json");
    ASSERT_TRUE(good["rms_roll_deg"].is_number() && good["rms_pitch_deg"].is_number()) << good.dump();
    ASSERT_TRUE(good["commands"][0]["rms_roll_deg"].is_number());
    const std::string report = slurp(dir_.path() / "o/report.md");
    EXPECT_NE(report.find("\n| roll | "), std::string::npos);
    EXPECT_NE(report.find("\n| pitch | "), std::string::npos);
    // On the 18-degree wall the rover starts rolled about 18 degrees: that
    // roll with the other sign, and the pitch in radians, are said at line 2
    // and show in the errors.
    TelemetryTable bad = csv;
    for (size_t k = 0; k < bad.rows.size(); ++k) {
        bad.set(k, "roll_deg", -csv.at(k, "roll_deg"));
        bad.set(k, "pitch_deg", csv.at(k, "pitch_deg") * M_PI / 180.0);
    }
    ASSERT_GT(std::abs(csv.at(0, "roll_deg")), 10.0);
    ASSERT_GT(std::abs(csv.at(0, "pitch_deg")), 3.0);
    r = run("compare", bad, "bad.csv", "--no-history --quiet --out " + dir_.p("o2"));
    EXPECT_NE(r.output.find("bad.csv:2: the first row's roll_deg"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("the other sign"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("bad.csv:2: the first row's pitch_deg"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("looks like radians"), std::string::npos) << r.output;
    const Json m = read_json(dir_.path() / "o2/metrics.json");
    // Flipped, the roll error is about twice the roll: far above the true log's.
    EXPECT_GT(m["rms_roll_deg"].get<double>(), 10.0 * good["rms_roll_deg"].get<double>() + 10.0);
    EXPECT_GT(m["rms_pitch_deg"].get<double>(), good["rms_pitch_deg"].get<double>() + 2.0);
}

// ---- 5 and 3: a drive over sand, made with make_truth ---------------------

class SandDrive : public ::testing::Test {
protected:
    SandDrive() : dir_("traverse_sand_drive") {
        const Json c = {{"terrain", {{"kind", "plains"}, {"slope_deg", 5}}},
                        {"start", {{"x", 0}, {"y", 0}, {"yaw_deg", 0}}},
                        {"sequence", {"ARC length=10", "ARC length=8 radius=10", "TURN by=-90", "ARC length=10"}},
                        {"materials", {{{"material", "sand"}, {"polygon", {{3, -5}, {8, -5}, {8, 20}, {3, 20}}}}}},
                        {"effects", {{{"effect", "material_slip"}, {"params", {{"sand", 0.25}}}},
                                     {{"effect", "odometry_scale"}, {"params", {{"scale", 0.97}}}}}},
                        {"noise", {{"position_m", 0.01}, {"heading_deg", 0.1}, {"seed", 11}}}};
        dir_.write("case.json", c.dump(2));
        const ToolResult r = run_command(kMakeTruth + " " + dir_.p("case.json") + " --out " + dir_.p("d") + " --quiet");
        EXPECT_EQ(r.code, 0) << r.output;
    }
    std::string drive() const { return dir_.p("d/scenario.json") + " --telemetry " + dir_.p("d/telemetry.csv"); }
    ScratchDir dir_;
};

// A model whose material is "Sand" where the map says "sand": every verb of
// the investigation says that loss does nothing, as rehearse does.
TEST_F(SandDrive, AMaterialTheMapDoesNotHaveIsWarnedByEveryVerb) {
    dir_.write("Sand.json", R"({"effects":[{"effect":"material_slip","params":{"Sand":0.25}}]})");
    const std::string model = " --model " + dir_.p("Sand.json");
    const std::string warning = "no polygon of the materials map has material 'Sand'";
    for (const std::string& cmd :
         {"rehearse " + dir_.p("d/scenario.json") + model + " --out " + dir_.p("reh"),
          "compare " + drive() + model + " --no-history --quiet --out " + dir_.p("c"),
          "diagnose " + drive() + model + " --quiet",
          "fit " + drive() + model + " --quiet --no-history"}) {
        const ToolResult r = run_command(kTraverse + " " + cmd);
        EXPECT_NE(r.output.find(warning), std::string::npos) << cmd << "\n" << r.output;
        EXPECT_EQ(count_of(r.output, warning), 1u) << cmd << "\n" << r.output;
    }
    // The right name: no warning.
    dir_.write("sand.json", R"({"effects":[{"effect":"material_slip","params":{"sand":0.25}}]})");
    const ToolResult ok = run_command(kTraverse + " compare " + drive() + " --model " + dir_.p("sand.json") +
                                  " --no-history --quiet --out " + dir_.p("c2"));
    EXPECT_EQ(ok.output.find("no polygon"), std::string::npos) << ok.output;
}

// The no-slip model runs off the terrain before the log ends; the fitted
// one goes further. fit's "after" (printed, in the model file and in the
// history) is what compare finds with the model it wrote: the same rows,
// the same errors.
TEST_F(SandDrive, FitsAfterIsWhatCompareFindsWithTheWrittenModel) {
    ToolResult r = run_command(kTraverse + " fit " + drive() + " --no-slip --add material_slip --out " + dir_.p("m1.json") +
                           " --history " + dir_.p("h.jsonl"));
    ASSERT_EQ(r.code, 0) << r.output;
    const std::string fit_out = r.output;
    ASSERT_NE(r.output.find("beyond where the starting model stops"), std::string::npos)
        << "the test needs rows the starting model does not reach:\n" << r.output;
    const Json fit = read_json(dir_.path() / "m1.json")["fit"];
    r = run_command(kTraverse + " compare " + drive() + " --model " + dir_.p("m1.json") +
                    " --no-history --quiet --out " + dir_.p("c"));
    ASSERT_EQ(r.code, 0) << "the fitted model reaches every row:\n" << r.output;
    const Json m = read_json(dir_.path() / "c/metrics.json");
    EXPECT_EQ(fit["samples"].get<int>(), m["samples"].get<int>());
    EXPECT_NEAR(fit["rms_position_m_after"].get<double>(), m["rms_position_m"].get<double>(),
                1e-9 * m["rms_position_m"].get<double>());
    EXPECT_NEAR(fit["rms_heading_deg_after"].get<double>(), m["rms_heading_deg"].get<double>(),
                1e-9 * m["rms_heading_deg"].get<double>());
    // The history's fit entry: the same numbers.
    std::ifstream h(dir_.p("h.jsonl"));
    std::string line, last;
    while (std::getline(h, line))
        if (!line.empty()) last = line;
    const Json e = Json::parse(last);
    ASSERT_EQ(e["verb"], "fit");
    EXPECT_EQ(e["metrics"]["samples"].get<int>(), m["samples"].get<int>());
    EXPECT_NEAR(e["metrics"]["rms_position_m"].get<double>(), m["rms_position_m"].get<double>(),
                1e-9 * m["rms_position_m"].get<double>());
    EXPECT_NEAR(e["metrics"]["final_position_m"].get<double>(), m["final_position_m"].get<double>(),
                1e-9 * m["final_position_m"].get<double>());
    // Printed: "RMS position error A cm -> B cm", B as compare's.
    char want[64];
    std::snprintf(want, sizeof want, "-> %.2f cm", 100 * m["rms_position_m"].get<double>());
    EXPECT_NE(fit_out.find(want), std::string::npos) << want << "\n" << fit_out;
}

}  // namespace
