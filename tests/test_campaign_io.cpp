// Campaign files (assets/campaign_io.hpp): paths resolve against the
// campaign's folder, defaults are what cli.md promises, and every bad input
// is refused naming the file, the JSON path and line:col.
#include "assets/campaign_io.hpp"
#include "tests/diagnostics_text.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

namespace {

namespace fs = std::filesystem;
using namespace traverse;
using testing_text::all;
using testing_text::has;

class CampaignIo : public ::testing::Test {
protected:
    void SetUp() override {
        dir_ = fs::temp_directory_path() / ("traverse-campaign-" + std::to_string(getpid()) + "-" +
                                            ::testing::UnitTest::GetInstance()->current_test_info()->name());
        fs::create_directories(dir_);
    }
    void TearDown() override {
        std::error_code ec;
        fs::remove_all(dir_, ec);
    }
    std::string write(const std::string& name, const std::string& bytes) const {
        const fs::path p = dir_ / name;
        fs::create_directories(p.parent_path());
        std::ofstream(p, std::ios::binary) << bytes;
        return p.string();
    }
    // Two drives' files under dir_/a and dir_/b.
    void make_drives() const {
        write("a/scenario.json", "{}");
        write("a/telemetry.csv", "");
        write("b/scenario.json", "{}");
        write("b/telemetry.csv", "");
        write("b/sol-2.csv", "");
    }
    fs::path dir_;
};

TEST_F(CampaignIo, PathsResolveAgainstTheCampaignFolderAndDefaultsApply) {
    make_drives();
    const std::string path = write("c/campaign.json", R"({"drives": [
        {"scenario": "../a/scenario.json", "telemetry": "../a/telemetry.csv"},
        {"scenario": "../b/scenario.json", "telemetry": "../b/telemetry.csv", "frame": "mer", "name": "sol 2"}
    ]})");
    const Loaded<Campaign> c = load_campaign(path);
    ASSERT_TRUE(c.ok()) << all(c.errors);
    EXPECT_TRUE(c.warnings.empty()) << all(c.warnings);
    EXPECT_EQ(c.value->name, "campaign");  // the file's stem
    ASSERT_EQ(c.value->drives.size(), 2u);
    const CampaignDrive& a = c.value->drives[0];
    EXPECT_TRUE(fs::equivalent(a.scenario_path, dir_ / "a/scenario.json"));
    EXPECT_TRUE(fs::equivalent(a.telemetry_path, dir_ / "a/telemetry.csv"));
    EXPECT_EQ(a.name, "a");  // the scenario's folder
    EXPECT_EQ(a.frame, FrameConvention::Site);
    EXPECT_FALSE(a.frame_from_file);
    const CampaignDrive& b = c.value->drives[1];
    EXPECT_EQ(b.name, "sol 2");
    EXPECT_EQ(b.frame, FrameConvention::Mer);
    EXPECT_TRUE(b.frame_from_file);
}

TEST_F(CampaignIo, AbsolutePathsAreKeptAndTwoSolsOnOneScenarioGetDistinctNames) {
    make_drives();
    const std::string abs = (dir_ / "b/scenario.json").string();
    const std::string path = write("campaign.json", R"({"name": "sols 1-2", "drives": [
        {"scenario": ")" + abs + R"(", "telemetry": "b/telemetry.csv"},
        {"scenario": "b/scenario.json", "telemetry": "b/sol-2.csv"}]})");
    const Loaded<Campaign> c = load_campaign(path);
    ASSERT_TRUE(c.ok()) << all(c.errors);
    EXPECT_EQ(c.value->name, "sols 1-2");
    EXPECT_EQ(c.value->drives[0].scenario_path, abs);
    EXPECT_EQ(c.value->drives[0].name, "b");
    EXPECT_EQ(c.value->drives[1].name, "b-2");
}

TEST_F(CampaignIo, RoundTripThroughTheWriter) {
    make_drives();
    Campaign c;
    c.name = "two drives";
    c.drives.push_back({"first", (dir_ / "a/scenario.json").string(), (dir_ / "a/telemetry.csv").string(),
                        FrameConvention::Site, false});
    c.drives.push_back({"second", (dir_ / "b/scenario.json").string(), (dir_ / "b/sol-2.csv").string(),
                        FrameConvention::Mer, true});
    const std::string path = (dir_ / "c/out.json").string();
    fs::create_directories(dir_ / "c");
    ASSERT_EQ(write_campaign(path, c), "");
    // Written relative to the campaign's folder, so the folder tree can move.
    std::ifstream in(path);
    const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    EXPECT_NE(text.find("\"../a/scenario.json\""), std::string::npos) << text;
    const Loaded<Campaign> back = load_campaign(path);
    ASSERT_TRUE(back.ok()) << all(back.errors);
    ASSERT_EQ(back.value->drives.size(), 2u);
    EXPECT_EQ(back.value->name, "two drives");
    for (size_t i = 0; i < 2; ++i) {
        EXPECT_EQ(back.value->drives[i].name, c.drives[i].name);
        EXPECT_TRUE(fs::equivalent(back.value->drives[i].scenario_path, c.drives[i].scenario_path));
        EXPECT_TRUE(fs::equivalent(back.value->drives[i].telemetry_path, c.drives[i].telemetry_path));
        EXPECT_EQ(back.value->drives[i].frame, c.drives[i].frame);
        EXPECT_EQ(back.value->drives[i].frame_from_file, c.drives[i].frame_from_file);
    }
}

TEST_F(CampaignIo, EveryMissingFileIsReportedWithItsPlace) {
    write("a/scenario.json", "{}");
    const std::string text = "{\"drives\": [\n"
                             "  {\"scenario\": \"a/scenario.json\", \"telemetry\": \"a/nope.csv\"},\n"
                             "  {\"scenario\": \"x/scenario.json\", \"telemetry\": \"x/t.csv\"}\n"
                             "]}\n";
    const Loaded<Campaign> c = parse_campaign_text(text, "C.json", dir_.string());
    EXPECT_FALSE(c.ok());
    EXPECT_EQ(c.errors.size(), 3u) << all(c.errors);
    EXPECT_TRUE(has(c.errors, "C.json:2:48: at /drives/0/telemetry: telemetry file not found: \"a/nope.csv\""))
        << all(c.errors);
    EXPECT_TRUE(has(c.errors, "C.json:3:16: at /drives/1/scenario: scenario file not found")) << all(c.errors);
    EXPECT_TRUE(has(c.errors, "C.json:3:48: at /drives/1/telemetry:")) << all(c.errors);
}

TEST_F(CampaignIo, ManyMissingFilesAreCountedAfterTheFirstTwenty) {
    std::string text = "{\"drives\": [";
    for (int i = 0; i < 30; ++i)
        text += std::string(i ? "," : "") + "{\"scenario\": \"s" + std::to_string(i) + ".json\", \"telemetry\": \"t.csv\"}";
    text += "]}";
    const Loaded<Campaign> c = parse_campaign_text(text, "C.json", dir_.string());
    EXPECT_EQ(c.errors.size(), 21u);
    EXPECT_TRUE(has(c.errors, "and 40 more files not found")) << all(c.errors);
}

TEST_F(CampaignIo, ZeroDrivesAndWrongShapesAreRefusedWithThePath) {
    auto errors = [&](const std::string& text) { return all(parse_campaign_text(text, "C.json", dir_.string()).errors); };
    EXPECT_NE(errors(R"({"drives": []})").find("C.json:1:12: at /drives: the campaign has no drives"), std::string::npos)
        << errors(R"({"drives": []})");
    EXPECT_NE(errors("{}").find("at /drives: missing required field \"drives\""), std::string::npos);
    EXPECT_NE(errors(R"({"drives": {}})").find("at /drives: expected an array"), std::string::npos);
    EXPECT_NE(errors("[1]").find("C.json:1:1: at /: a campaign must be a JSON object"), std::string::npos)
        << errors("[1]");
    EXPECT_NE(errors("{\"drives\": [\n 7]}").find("C.json:2:2: at /drives/0: expected a drive"), std::string::npos)
        << errors("{\"drives\": [\n 7]}");
    EXPECT_NE(errors(R"({"drives": [{"telemetry": ""}]})").find("at /drives/0/scenario: missing required field"),
              std::string::npos);
    EXPECT_NE(errors(R"({"drives": [{"scenario": 3, "telemetry": ""}]})").find("C.json:1:26: at /drives/0/scenario: "
                                                                               "expected a string, found number"),
              std::string::npos)
        << errors(R"({"drives": [{"scenario": 3, "telemetry": ""}]})");
    EXPECT_NE(errors(R"({"drives": [{"scenario": 3, "telemetry": ""}]})")
                  .find("at /drives/0/telemetry: expected the path of a telemetry file"),
              std::string::npos);
    EXPECT_NE(errors("{\"drives\": [\n").find("C.json:2:1: invalid JSON"), std::string::npos) << errors("{\"drives\": [\n");
}

TEST_F(CampaignIo, AnUnknownFrameIsAnError) {
    make_drives();
    const auto c = parse_campaign_text(
        R"({"drives": [{"scenario": "a/scenario.json", "telemetry": "a/telemetry.csv", "frame": "enu"}]})", "C.json",
        dir_.string());
    EXPECT_TRUE(has(c.errors, "C.json:1:86: at /drives/0/frame: expected \"site\"")) << all(c.errors);
}

TEST_F(CampaignIo, UnknownKeysAreWarnedWithASuggestion) {
    make_drives();
    const auto c = parse_campaign_text("{\"drives\": [{\"scenario\": \"a/scenario.json\", \"telemetry\": "
                                       "\"a/telemetry.csv\",\n \"telemetri\": 1}], \"nmae\": \"x\"}",
                                       "C.json", dir_.string());
    ASSERT_TRUE(c.ok()) << all(c.errors);
    EXPECT_TRUE(has(c.warnings, "C.json:2:15: at /drives/0/telemetri: unknown key ignored; did you mean \"telemetry\"?"))
        << all(c.warnings);
    EXPECT_TRUE(has(c.warnings, "at /nmae: unknown key ignored; did you mean \"name\"?")) << all(c.warnings);
}

TEST_F(CampaignIo, WarningsAreCapped) {
    make_drives();
    std::string text = "{\"drives\": [";
    for (int i = 0; i < 30; ++i)
        text += std::string(i ? "," : "") + "{\"scenario\": \"a/scenario.json\", \"telemetry\": \"b/sol-2.csv\", \"name\": \"d" +
                std::to_string(i) + "\", \"x\": 1}";
    text += "]}";
    const auto c = parse_campaign_text(text, "C.json", dir_.string());
    ASSERT_TRUE(c.ok()) << all(c.errors);
    ASSERT_EQ(c.warnings.size(), 21u);  // 30 unknown keys + 29 drives listed twice, 20 listed
    EXPECT_TRUE(has(c.warnings, "and 39 more warnings")) << all(c.warnings);
}

TEST_F(CampaignIo, ADriveListedTwiceIsAWarning) {
    make_drives();
    const auto c = parse_campaign_text(R"({"drives": [
        {"scenario": "a/scenario.json", "telemetry": "a/telemetry.csv"},
        {"scenario": "a/../a/scenario.json", "telemetry": "./a/telemetry.csv", "name": "again"}]})",
                                       "C.json", dir_.string());
    ASSERT_TRUE(c.ok()) << all(c.errors);
    EXPECT_TRUE(has(c.warnings, "C.json:3:9: at /drives/1: the same scenario and telemetry as drive 0")) << all(c.warnings);
    EXPECT_EQ(c.value->drives.size(), 2u);  // kept: the user may mean to weight it
}

TEST_F(CampaignIo, AbsurdlyManyDrivesAreRefusedBeforeTheFilesAreChecked) {
    std::string text = "{\"drives\": [";
    for (size_t i = 0; i <= kMaxCampaignDrives; ++i) text += std::string(i ? "," : "") + "{}";
    text += "]}";
    const auto c = parse_campaign_text(text, "C.json", dir_.string());
    ASSERT_EQ(c.errors.size(), 1u) << all(c.errors);
    EXPECT_TRUE(has(c.errors, "the campaign has 10001 drives; at most 10000")) << all(c.errors);
}

TEST_F(CampaignIo, AMissingCampaignFileIsNamed) {
    const auto c = load_campaign((dir_ / "none.json").string());
    EXPECT_TRUE(has(c.errors, "none.json: file not found")) << all(c.errors);
}

TEST(JsonPointerOffset, FindsValuesAndTheDeepestParent) {
    const std::string t = "{\"a\": [1, {\"b~/c\": \"x\\\"y\"}], \"d\": {\"e\": true}}";
    EXPECT_EQ(json_pointer_offset(t, ""), 0u);
    EXPECT_EQ(t.substr(json_pointer_offset(t, "/a"), 2), "[1");
    EXPECT_EQ(t.substr(json_pointer_offset(t, "/a/1/b~0~1c"), 3), "\"x\\");
    EXPECT_EQ(t.substr(json_pointer_offset(t, "/d/e"), 4), "true");
    EXPECT_EQ(t.substr(json_pointer_offset(t, "/d/missing"), 6), "{\"e\": ");  // the parent
    EXPECT_EQ(t.substr(json_pointer_offset(t, "/a/7"), 2), "[1");
}

}  // namespace
