// traverse check / export / merge-dispersion and the record replay as a user
// meets them: exit codes, the report's fields, the refusal and --force, the
// record reproducing bit for bit and refusing a changed input, shards merging
// to the single run's bits, and bad input (exit 2, nothing written).
#include "tests/cli_run.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

using traverse::testing_cli::CliRun;
using traverse::testing_cli::slurp;

using traverse::testing_cli::run_traverse;

class CheckCli : public ::testing::Test {
protected:
    void SetUp() override {
        dir_ = fs::temp_directory_path() / ("traverse_check_" + std::to_string(::getpid()) + "_" +
                                            ::testing::UnitTest::GetInstance()->current_test_info()->name());
        fs::remove_all(dir_);
        fs::create_directories(dir_);
        std::ofstream(dir_ / "flat.obj") << "v -10 -10 0\nv 10 -10 0\nv 10 10 0\nv -10 10 0\nf 1 2 3\nf 1 3 4\n";
        std::ofstream(dir_ / "zones.geojson")
            << R"({"type": "FeatureCollection", "features": [{"type": "Feature", "properties": {"name": "dune"},)"
            << R"( "geometry": {"type": "Polygon", "coordinates": [[[0, -1], [2, -1], [2, 1], [0, 1], [0, -1]]]}}]})";
        // Odometry scale 1 with a 5 % standard deviation (a fitted model's "std").
        std::ofstream(dir_ / "model.json")
            << R"({"effects": [{"effect": "odometry_scale", "params": {"scale": 1.0}, "std": {"scale": 0.05}}]})";
    }
    void TearDown() override { fs::remove_all(dir_); }

    // Starts at x = -5 heading east; the dune is x 0..2.
    std::string scenario(const std::string& seq, const std::string& extra = "") {
        std::ofstream(dir_ / "drive.seq") << seq;
        std::ofstream(dir_ / "scenario.json") << R"({"terrain": "flat.obj", "rover": "mer", "sequence": "drive.seq",)"
                                              << R"( "keepout": "zones.geojson",)" << extra
                                              << R"( "start": {"x": -5, "y": 0, "yaw_deg": 0}})";
        return (dir_ / "scenario.json").string();
    }
    std::string p(const char* name) const { return (dir_ / name).string(); }
    fs::path dir_;
};

}  // namespace

TEST_F(CheckCli, CleanSequencePassesWithItsCommandTable) {
    const std::string sc = scenario("ARC length=3\nTURN by=90\nARC length=1\n");
    const CliRun r = run_traverse("check " + sc + " --json " + p("c.json"));
    ASSERT_EQ(r.code, 0) << r.output;
    EXPECT_NE(r.output.find("PASSED"), std::string::npos);
    const json j = json::parse(slurp(dir_ / "c.json"));
    EXPECT_TRUE(j["passed"].get<bool>());
    EXPECT_TRUE(j["violations"].empty());
    ASSERT_EQ(j["commands"].size(), 3u);
    const json& c0 = j["commands"][0];
    EXPECT_EQ(c0["index"], 0);
    EXPECT_EQ(c0["text"], "ARC length=3");
    EXPECT_NEAR(c0["end"]["x"].get<double>(), -2.0, 1e-6);
    EXPECT_NEAR(c0["duration_s"].get<double>(), 80.0, 1e-6);  // 3 m at 0.0375 m/s
    for (const char* k : {"change", "max_tilt_deg", "min_clearance_m", "events", "distance_m"})
        EXPECT_TRUE(c0.contains(k)) << k;
    // rehearse's summary.json carries the same table.
    ASSERT_EQ(run_traverse("rehearse " + sc + " -q --out " + p("out")).code, 0);
    const json s = json::parse(slurp(dir_ / "out/summary.json"));
    ASSERT_EQ(s["command_table"].size(), 3u);
    EXPECT_EQ(s["command_table"][2]["text"], "ARC length=1");
}

TEST_F(CheckCli, ViolationsNameCommandProgressPoseAndSentence) {
    const std::string sc = scenario("ARC length=2\nARC length=4\n");
    std::ofstream(dir_ / "rules.json") << R"({"commands": {"max_arc_m": 3.5}})";
    const CliRun r = run_traverse("check " + sc + " --rules " + p("rules.json") + " --json " + p("c.json"));
    EXPECT_EQ(r.code, 1) << r.output;
    EXPECT_NE(r.output.find("command 2 of 2"), std::string::npos) << r.output;
    const json j = json::parse(slurp(dir_ / "c.json"));
    EXPECT_FALSE(j["passed"].get<bool>());
    bool keepout = false, arc = false;
    for (const json& v : j["violations"]) {
        for (const char* k : {"code", "command", "progress", "x", "y", "message", "text"}) EXPECT_TRUE(v.contains(k)) << k;
        if (v["code"] == "keepout") {
            keepout = true;
            EXPECT_EQ(v["command"], 1);
            EXPECT_EQ(v["text"], "ARC length=4");
            EXPECT_EQ(v["zone"], "dune");
            EXPECT_NEAR(v["progress"].get<double>(), 0.75, 0.01);  // x = -3 + 4 * 0.75 = 0
            EXPECT_GE(v["x"].get<double>(), 0.0);
        }
        if (v["code"] == "arc_length") arc = v["command"] == 1;
    }
    EXPECT_TRUE(keepout) << j["violations"].dump();
    EXPECT_TRUE(arc);
}

TEST_F(CheckCli, ExportRefusesThenForceIsRecorded) {
    const std::string sc = scenario("ARC length=6\n");
    CliRun r = run_traverse("export " + sc + " --out " + p("rec.json"));
    EXPECT_EQ(r.code, 1) << r.output;
    EXPECT_NE(r.output.find("export refused"), std::string::npos) << r.output;
    EXPECT_FALSE(fs::exists(dir_ / "rec.json"));
    EXPECT_FALSE(fs::exists(dir_ / "rec.geojson"));
    r = run_traverse("export " + sc + " --force --out " + p("rec.json"));
    ASSERT_EQ(r.code, 0) << r.output;
    const json j = json::parse(slurp(dir_ / "rec.json"));
    EXPECT_TRUE(j["forced"].get<bool>());
    EXPECT_FALSE(j["passed"].get<bool>());
    bool failed_keepout = false;
    for (const json& c : j["checks"]) failed_keepout |= c["code"] == "keepout" && !c["passed"].get<bool>();
    EXPECT_TRUE(failed_keepout);
    EXPECT_TRUE(fs::exists(dir_ / "rec.geojson"));
    // Replayed, it reproduces -- and says the drive it reproduces breaks the keep-out rule.
    r = run_traverse("rehearse " + p("rec.json") + " --out " + p("replay"));
    ASSERT_EQ(r.code, 0) << r.output;
    EXPECT_NE(r.output.find("forced past a failed check"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("keepout"), std::string::npos) << r.output;
    const json s = json::parse(slurp(dir_ / "replay/summary.json"));
    EXPECT_TRUE(s["record"]["forced"].get<bool>());
    bool keepout = false;
    for (const json& v : s["check_violations"]) keepout |= v["code"] == "keepout";
    EXPECT_TRUE(keepout) << s["check_violations"].dump();
}

TEST_F(CheckCli, RecordRoundTripReproducesAndRefusesAChangedTerrain) {
    const std::string sc = scenario("ARC length=2.5\nTURN by=-30\nARC length=1.5 radius=4\n", R"( "model": "model.json",)");
    // Clear of the dune (it is ahead at x 0..2): drive south of it.
    std::ofstream(dir_ / "scenario.json") << R"({"terrain": "flat.obj", "rover": "mer", "sequence": "drive.seq",)"
                                          << R"( "keepout": "zones.geojson", "model": "model.json",)"
                                          << R"( "start": {"x": -5, "y": -4, "yaw_deg": 0}})";
    CliRun r = run_traverse("export " + sc + " --out " + p("rec/rec.json"));
    ASSERT_EQ(r.code, 0) << r.output;
    const json j = json::parse(slurp(dir_ / "rec/rec.json"));
    EXPECT_FALSE(j["forced"].get<bool>());
    EXPECT_EQ(j["seq_text"], "ARC length=2.5\nTURN by=-30\nARC length=1.5 radius=4\n");
    EXPECT_EQ(j["format"], "traverse-sequence-record");
    for (const char* k : {"inputs", "checks", "rules_used", "model_used", "predictions", "tool", "created_utc"})
        EXPECT_TRUE(j.contains(k)) << k;
    EXPECT_TRUE(j["predictions"]["slip"].is_object());
    EXPECT_EQ(j["inputs"][0]["sha256"].get<std::string>().size(), 64u);
    // Re-running the record reproduces it.
    r = run_traverse("rehearse " + p("rec/rec.json") + " --out " + p("replay"));
    ASSERT_EQ(r.code, 0) << r.output;
    EXPECT_NE(r.output.find("reproduced bit for bit"), std::string::npos) << r.output;
    const json s = json::parse(slurp(dir_ / "replay/summary.json"));
    EXPECT_TRUE(s["record"]["reproduced"].get<bool>());
    // A record whose end differs from the replay's (here, its z edited by
    // 10 m): the message names what differs, largest first, not x, y and yaw
    // alone (a stale terrain 10 m off showed as a nanometre of x).
    {
        json t = j;
        t["predictions"]["no_slip"]["end_exact"]["z_m"] = t["predictions"]["no_slip"]["end_exact"]["z_m"].get<double>() + 10.0;
        std::ofstream(dir_ / "rec/tampered.json") << t.dump(1);
        const CliRun v = run_traverse("rehearse " + p("rec/tampered.json") + " --out " + p("replay_t"));
        EXPECT_EQ(v.code, 1) << v.output;
        EXPECT_NE(v.output.find("the no_slip end pose does not reproduce: z "), std::string::npos) << v.output;
        EXPECT_NE(v.output.find("(-10 m)"), std::string::npos) << v.output;
    }
    // Options the record fixes are refused, not silently ignored.
    for (const char* o : {"--no-slip", "--step-m 0.02", "--frame mer", "--model " "x.json"}) {
        r = run_traverse("rehearse " + p("rec/rec.json") + " " + o + " --out " + p("replay_opt"));
        EXPECT_EQ(r.code, 2) << o << ": " << r.output;
        EXPECT_NE(r.output.find("record's scenario"), std::string::npos) << r.output;
    }
    EXPECT_FALSE(fs::exists(dir_ / "replay_opt/summary.json"));
    // One byte of the terrain changed (a '0' becomes a '1'): the record refuses.
    std::string obj = slurp(dir_ / "flat.obj");
    obj[obj.find('0')] = '1';
    std::ofstream(dir_ / "flat.obj", std::ios::binary) << obj;
    r = run_traverse("rehearse " + p("rec/rec.json") + " --out " + p("replay2"));
    EXPECT_EQ(r.code, 2) << r.output;
    EXPECT_NE(r.output.find("terrain"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("changed since the record was made"), std::string::npos) << r.output;
    EXPECT_FALSE(fs::exists(dir_ / "replay2/summary.json"));
    // A missing input.
    fs::remove(dir_ / "model.json");
    r = run_traverse("rehearse " + p("rec/rec.json") + " --out " + p("replay3"));
    EXPECT_EQ(r.code, 2) << r.output;
    EXPECT_NE(r.output.find("missing"), std::string::npos) << r.output;
}

// A rover visual's glTF keeps its geometry in an external buffer: the record
// hashes the buffer too, so changing it is refused like a changed terrain.
// (Only the .gltf was hashed: a stretched wheel mesh replayed as "verified".)
TEST_F(CheckCli, ARecordRefusesAChangedBufferOfARoverMesh) {
    // One triangle in "wheel part.bin" (the URI escapes the space).
    std::string bin(36 + 6, '\0');
    const float v[9] = {0, 0, 0, 0.1f, 0, 0, 0, 0.1f, 0};
    std::memcpy(bin.data(), v, sizeof v);
    const uint16_t idx[3] = {0, 1, 2};
    std::memcpy(bin.data() + 36, idx, sizeof idx);
    std::ofstream(dir_ / "wheel part.bin", std::ios::binary) << bin;
    std::ofstream(dir_ / "wheel.gltf")
        << R"({"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],)"
        << R"( "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],)"
        << R"( "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [0.1, 0.1, 0]},)"
        << R"( {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"}],)"
        << R"( "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 36}, {"buffer": 0, "byteOffset": 36, "byteLength": 6}],)"
        << R"( "buffers": [{"uri": "wheel%20part.bin", "byteLength": 42}]})";
    // The bundled MER model with one wheel drawn from the glTF.
    json rover = json::parse(slurp(std::string(TRAVERSE_SOURCE_DIR) + "/assets/data/rovers/mer.json"));
    rover["visuals"] = json::array({{{"link", "wheel"}, {"wheel", "lf"}, {"mesh", "wheel.gltf"}}});
    std::ofstream(dir_ / "rover.json") << rover.dump();
    std::ofstream(dir_ / "drive.seq") << "ARC length=1\n";
    std::ofstream(dir_ / "scenario.json") << R"({"terrain": "flat.obj", "rover": "rover.json", "sequence": "drive.seq",)"
                                          << R"( "start": {"x": -5, "y": 0, "yaw_deg": 0}})";
    CliRun r = run_traverse("export " + p("scenario.json") + " --no-slip --out " + p("rec.json"));
    ASSERT_EQ(r.code, 0) << r.output;
    const json j = json::parse(slurp(p("rec.json")));
    bool listed = false;
    for (const json& in : j["inputs"]) listed |= in["path"].get<std::string>() == "wheel part.bin";
    EXPECT_TRUE(listed) << j["inputs"].dump();
    r = run_traverse("rehearse " + p("rec.json") + " --out " + p("replay"));
    EXPECT_EQ(r.code, 0) << r.output;
    bin[4] = 0x3f;  // a vertex moved
    std::ofstream(dir_ / "wheel part.bin", std::ios::binary) << bin;
    r = run_traverse("rehearse " + p("rec.json") + " --out " + p("replay2"));
    EXPECT_NE(r.code, 0) << r.output;
    EXPECT_NE(r.output.find("changed since the record was made"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("wheel part.bin"), std::string::npos) << r.output;
}

TEST_F(CheckCli, ShardsMergeToTheSingleRunBitForBit) {
    // Drives 4.5 m towards the dune's west edge at x = 0 from x = -5: the
    // rover enters when 4.5 s >= 5, P = 1 - Phi((5/4.5 - 1)/0.05) ~ 0.013.
    const std::string sc = scenario("ARC length=4.5\n", R"( "model": "model.json",)");
    const std::string common = "check " + sc + " --dispersion 12 --seed 5 -q --step-m 0.05";
    CliRun one = run_traverse(common + " --threads 1 --json " + p("one.json"));
    ASSERT_LE(one.code, 1) << one.output;
    CliRun two = run_traverse(common + " --threads 2 --json " + p("two.json"));
    ASSERT_LE(two.code, 1) << two.output;
    for (int i = 1; i <= 3; ++i) {
        const CliRun s = run_traverse(common + " --shard " + std::to_string(i) + "/3 --json " + p(("s" + std::to_string(i) + ".json").c_str()));
        ASSERT_LE(s.code, 1) << s.output;
    }
    const CliRun m = run_traverse("merge-dispersion " + p("s3.json") + " " + p("s1.json") + " " + p("s2.json") + " --json " + p("merged.json"));
    ASSERT_LE(m.code, 1) << m.output;
    const json a = json::parse(slurp(dir_ / "one.json")), b = json::parse(slurp(dir_ / "two.json")),
               c = json::parse(slurp(dir_ / "merged.json"));
    EXPECT_EQ(a["dispersion"].dump(), b["dispersion"].dump());
    EXPECT_EQ(a["dispersion"].dump(), c["dispersion"].dump());
    EXPECT_EQ(a["passed"], c["passed"]);
    const json& d = a["dispersion"];
    EXPECT_EQ(d["samples"], 12);
    for (const char* k : {"zones", "rules", "end_ellipse_95", "seed"}) EXPECT_TRUE(d.contains(k)) << k;
    EXPECT_EQ(d["zones"][0]["name"], "dune");
    EXPECT_EQ(d["zones"][0]["ci95"].size(), 2u);
    EXPECT_GT(d["end_ellipse_95"]["semi_major_m"].get<double>(), 0.0);
    // A missing shard, and a shard of another run, are refused.
    CliRun bad = run_traverse("merge-dispersion " + p("s1.json") + " " + p("s2.json"));
    EXPECT_EQ(bad.code, 2) << bad.output;
    EXPECT_NE(bad.output.find("missing shard 3/3"), std::string::npos) << bad.output;
    ASSERT_LE(run_traverse("check " + sc + " --dispersion 12 --seed 6 -q --step-m 0.05 --shard 3/3 --json " + p("other.json")).code, 1);
    bad = run_traverse("merge-dispersion " + p("s1.json") + " " + p("s2.json") + " " + p("other.json"));
    EXPECT_EQ(bad.code, 2) << bad.output;
    EXPECT_NE(bad.output.find("/dispersion/config"), std::string::npos) << bad.output;
}

TEST_F(CheckCli, BadInputIsExit2AndWritesNothing) {
    const std::string sc = scenario("ARC length=1\n");
    struct Case {
        std::string args, words;
    };
    std::ofstream(dir_ / "typo.json") << R"({"tilt": {"max_dg": 20}})";
    std::ofstream(dir_ / "negative.json") << R"({"lift_off": {"max_distance_m": -0.5}})";
    std::ofstream(dir_ / "nan.json") << R"({"tilt": {"max_deg": NaN}})";
    std::ofstream(dir_ / "zone.json") << R"({"keepout": {"zones": {"dunes": {"margin_m": 1}}}})";
    std::ofstream(dir_ / "param.json") << R"({"dispersion": {"params": {"odometry_scale.scael": {"std": 0.1}}}})";
    const std::vector<Case> cases = {
        {"--rules " + p("typo.json"), "typo.json: at /tilt/max_dg: unknown key \"max_dg\"; did you mean \"max_deg\"?"},
        {"--rules " + p("negative.json"), "/lift_off/max_distance_m: must not be negative"},
        {"--rules " + p("nan.json"), "nan.json:1:"},
        {"--rules " + p("zone.json"), "did you mean 'dune'?"},
        {"--rules " + p("param.json") + " --model " + p("model.json") + " --dispersion 4",
         "unknown parameter 'odometry_scale.scael'"},
        {"--dispersion 0", "--dispersion 0: the number of Monte Carlo samples must be a whole number"},
        {"--dispersion 1e9", "--dispersion 1e9"},
        {"--dispersion 2.5", "--dispersion 2.5"},
        {"--dispersion 4 --shard 4/3", "--shard 4/3"},
        {"--shard 1/2", "needs --dispersion"},
    };
    for (const Case& c : cases) {
        const CliRun r = run_traverse("check " + sc + " " + c.args + " --json " + p("out.json"));
        EXPECT_EQ(r.code, 2) << c.args << "\n" << r.output;
        EXPECT_NE(r.output.find(c.words), std::string::npos) << c.args << "\n" << r.output;
        EXPECT_FALSE(fs::exists(dir_ / "out.json")) << c.args;
    }
    // A record whose inputs are missing; a file that is not a record.
    std::ofstream(dir_ / "notrec.json") << R"({"format": "traverse-sequence-record", "version": 1})";
    const CliRun r = run_traverse("rehearse " + p("notrec.json") + " --out " + p("o"));
    EXPECT_EQ(r.code, 2) << r.output;
    EXPECT_NE(r.output.find("notrec.json: at /tool: missing"), std::string::npos) << r.output;
}

// render --dispersion draws a check's samples, ellipse and zone
// probabilities over the map: the picture changes where they are drawn, and
// a file that is not a check report with a dispersion is a clear error.
TEST_F(CheckCli, RenderDrawsTheDispersionAndRefusesAReportWithoutOne) {
    const std::string sc = scenario("ARC length=4.5\n", R"( "model": "model.json",)");
    ASSERT_LE(run_traverse("check " + sc + " --dispersion 30 --seed 3 -q --step-m 0.05 --json " + p("d.json")).code, 1);
    ASSERT_LE(run_traverse("check " + sc + " -q --step-m 0.05 --json " + p("plain.json")).code, 1);
    const CliRun with = run_traverse("render " + sc + " --dispersion " + p("d.json") + " --view top --size 640x360 --out " + p("with.png"));
    ASSERT_EQ(with.code, 0) << with.output;
    const CliRun without = run_traverse("render " + sc + " --view top --size 640x360 --out " + p("without.png"));
    ASSERT_EQ(without.code, 0) << without.output;
    EXPECT_NE(slurp(dir_ / "with.png"), slurp(dir_ / "without.png")) << "the dispersion layer drew nothing";
    const CliRun bad = run_traverse("render " + sc + " --dispersion " + p("plain.json") + " --view top --size 640x360 --out " + p("bad.png"));
    EXPECT_EQ(bad.code, 2) << bad.output;
    EXPECT_NE(bad.output.find("plain.json"), std::string::npos) << bad.output;
    EXPECT_FALSE(fs::exists(dir_ / "bad.png"));
    // The samples are of one drive: a render of another model, or of an
    // edited sequence, must not draw them as its own.
    std::ofstream(dir_ / "other_model.json") << R"({"effects": [{"effect": "odometry_scale", "params": {"scale": 1.1}}]})";
    const CliRun other_model = run_traverse("render " + sc + " --model " + p("other_model.json") + " --dispersion " +
                                            p("d.json") + " --view top --size 640x360 --out " + p("om.png"));
    EXPECT_EQ(other_model.code, 2) << other_model.output;
    EXPECT_NE(other_model.output.find("model file"), std::string::npos) << other_model.output;
    EXPECT_FALSE(fs::exists(dir_ / "om.png"));
    // A no-slip check's samples are of the no-slip drive, which the render
    // draws too: that report is the scenario's, model or not.
    std::ofstream(dir_ / "start_std.json") << R"({"dispersion": {"start": {"x_std_m": 0.05, "y_std_m": 0.05}}})";
    ASSERT_LE(run_traverse("check " + sc + " --no-slip --rules " + p("start_std.json") +
                           " --dispersion 10 -q --step-m 0.05 --json " + p("ns.json")).code, 1);
    const CliRun no_slip = run_traverse("render " + sc + " --dispersion " + p("ns.json") + " --view top --size 320x180 --out " + p("ns.png"));
    EXPECT_EQ(no_slip.code, 0) << no_slip.output;
    // A report edited by hand into odd types is an answer, never a crash.
    json odd = json::parse(slurp(dir_ / "d.json"));
    odd["slip"] = "yes";
    odd["inputs"] = 3;
    std::ofstream(dir_ / "odd.json") << odd.dump();
    const CliRun odd_run = run_traverse("render " + sc + " --dispersion " + p("odd.json") + " --view top --size 320x180 --out " + p("odd.png"));
    EXPECT_EQ(odd_run.code, 2) << odd_run.output;
    EXPECT_NE(odd_run.output.find("lists no inputs"), std::string::npos) << odd_run.output;
    scenario("ARC length=3\n", R"( "model": "model.json",)");
    const CliRun other_seq = run_traverse("render " + sc + " --dispersion " + p("d.json") + " --view top --size 640x360 --out " + p("os.png"));
    EXPECT_EQ(other_seq.code, 2) << other_seq.output;
    EXPECT_NE(other_seq.output.find("sequence file"), std::string::npos) << other_seq.output;
    EXPECT_FALSE(fs::exists(dir_ / "os.png"));
}

// The dispersion's words agree with its numbers: the printed ellipse angle is
// in the frame asked for (the JSON's), and a rules file whose draws are
// refused gets that error alone, not first a warning that nothing is uncertain.
TEST_F(CheckCli, DispersionTextMatchesItsFrameAndARefusedDrawIsTheOnlyComplaint) {
    // Diagonal drive: the end ellipse's major axis is along it, not along an axis.
    const std::string sc = scenario("TURN by=30\nARC length=4\n", R"( "model": "model.json",)");
    for (const char* frame : {"site", "mer"}) {
        const std::string report = (dir_ / (std::string(frame) + ".json")).string();
        const CliRun r = run_traverse("check " + sc + " --dispersion 40 --seed 2 --step-m 0.05 --frame " + frame +
                                      " --json " + report);
        ASSERT_LE(r.code, 1) << r.output;
        const json j = json::parse(slurp(report));
        char want[64];
        std::snprintf(want, sizeof want, "major axis at %.1f deg", j["dispersion"]["end_ellipse_95"]["angle_deg"].get<double>());
        EXPECT_NE(r.output.find(want), std::string::npos) << frame << ": " << r.output;
    }
    std::ofstream(dir_ / "plain_model.json") << R"({"effects": [{"effect": "odometry_scale", "params": {"scale": 1.0}}]})";
    std::ofstream(dir_ / "rules.json") << R"({"dispersion": {"params": {"no_such_effect.k": {"std": 0.1}}}})";
    const CliRun bad = run_traverse("check " + sc + " --model " + p("plain_model.json") + " --rules " + p("rules.json") +
                                    " --dispersion 10 --step-m 0.05");
    EXPECT_EQ(bad.code, 2) << bad.output;
    EXPECT_NE(bad.output.find("no_such_effect"), std::string::npos) << bad.output;
    EXPECT_EQ(bad.output.find("nothing is uncertain"), std::string::npos) << bad.output;
}

// An output that names one of the command's inputs is refused before
// anything is written (a record written over the model it names, a picture
// over the terrain, a report over the rules): exit 2, the input unchanged.
TEST_F(CheckCli, AnOutputThatIsAnInputIsRefusedAndTheInputKept) {
    const std::string sc = scenario("ARC length=3\n");
    const std::string model_before = slurp(dir_ / "model.json");
    CliRun r = run_traverse("export " + sc + " --model " + p("model.json") + " --out " + p("model.json"));
    EXPECT_EQ(r.code, 2) << r.output;
    EXPECT_NE(r.output.find("is the model file this command reads"), std::string::npos) << r.output;
    EXPECT_EQ(slurp(dir_ / "model.json"), model_before);
    // Another spelling of the same file.
    r = run_traverse("check " + sc + " --json " + (dir_ / "." / "scenario.json").string());
    EXPECT_EQ(r.code, 2) << r.output;
    EXPECT_NE(r.output.find("is the scenario file this command reads"), std::string::npos) << r.output;
    EXPECT_NE(slurp(dir_ / "scenario.json").find("flat.obj"), std::string::npos);
    // The export's plan beside the record (FILE.geojson) is guarded too.
    r = run_traverse("export " + sc + " --out " + p("zones.json"));
    EXPECT_EQ(r.code, 2) << r.output;
    EXPECT_NE(r.output.find("is the keepout file"), std::string::npos) << r.output;
    EXPECT_FALSE(fs::exists(dir_ / "zones.json"));
    // fit --out over the telemetry it reads.
    std::ofstream(dir_ / "tm.csv") << "time_s,command,progress,x,y,z,roll_deg,pitch_deg,yaw_deg\n"
                                      "0,0,0,-5,0,0,0,0,0\n1,0,1,-2,0,0,0,0,0\n";
    const std::string tm_before = slurp(dir_ / "tm.csv");
    r = run_traverse("fit " + sc + " --telemetry " + p("tm.csv") + " --add odometry_scale --out " + p("tm.csv"));
    EXPECT_EQ(r.code, 2) << r.output;
    EXPECT_NE(r.output.find("is the telemetry file"), std::string::npos) << r.output;
    EXPECT_EQ(slurp(dir_ / "tm.csv"), tm_before);
}

// Rules with dispersion limits are rules export must check: without
// --dispersion N it refuses (exit 2, nothing written) rather than record
// "every check passed"; with it, a limit broken refuses the export (exit 1)
// as a broken rule does, and a clean one is recorded with its summary.
TEST_F(CheckCli, ExportChecksTheRulesDispersionLimits) {
    const std::string sc = scenario("ARC length=3\n");  // ends at x = -2, the dune starts at x = 0
    std::ofstream(dir_ / "wide.json") << R"({"dispersion": {"max_probability": 0.05, "start": {"x_std_m": 2.0}}})";
    std::ofstream(dir_ / "tight.json") << R"({"dispersion": {"max_probability": 0.05, "start": {"x_std_m": 0.1}}})";
    CliRun r = run_traverse("export " + sc + " --rules " + p("wide.json") + " --out " + p("rec.json"));
    EXPECT_EQ(r.code, 2) << r.output;
    EXPECT_NE(r.output.find("give --dispersion N"), std::string::npos) << r.output;
    EXPECT_FALSE(fs::exists(dir_ / "rec.json"));
    // 2 m of start uncertainty puts the end past x = 0 in about 16 % of samples.
    r = run_traverse("export " + sc + " --rules " + p("wide.json") + " --dispersion 200 --out " + p("rec.json"));
    EXPECT_EQ(r.code, 1) << r.output;
    EXPECT_FALSE(fs::exists(dir_ / "rec.json"));
    // Forced past it, the record's replay says which dispersion limit it broke
    // (the nominal drive breaks none, so nothing else would).
    r = run_traverse("export " + sc + " --rules " + p("wide.json") + " --dispersion 200 --force --out " + p("forced.json"));
    ASSERT_EQ(r.code, 0) << r.output;
    r = run_traverse("rehearse " + p("forced.json") + " --out " + p("forced_replay"));
    EXPECT_EQ(r.code, 0) << r.output;
    EXPECT_NE(r.output.find("its dispersion check (not re-run here) failed for keepout"), std::string::npos) << r.output;
    // One shard of such a run is not "PASSED": its samples are judged when merged.
    r = run_traverse("check " + sc + " --rules " + p("wide.json") + " --dispersion 20 --shard 1/2 --json " + p("shard.json"));
    EXPECT_EQ(r.output.find(": PASSED ("), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("judged when the shards are merged"), std::string::npos) << r.output;
    // 10 cm: never near it.
    r = run_traverse("export " + sc + " --rules " + p("tight.json") + " --dispersion 50 --out " + p("rec.json"));
    ASSERT_EQ(r.code, 0) << r.output;
    const json rec = json::parse(slurp(dir_ / "rec.json"));
    ASSERT_TRUE(rec.contains("dispersion")) << rec.dump();
    EXPECT_EQ(rec["dispersion"]["samples"], 50);
    EXPECT_FALSE(rec["dispersion"].contains("per_sample"));
}
