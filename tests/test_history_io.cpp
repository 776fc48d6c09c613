// History files (assets/history_io.hpp, docs/history.md): entries appended
// one line at a time read back equal, a crash mid-append costs only that
// entry, and every bad line is refused naming its line and field.
#include "assets/history_io.hpp"
#include "tests/diagnostics_text.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

namespace {

namespace fs = std::filesystem;
using namespace traverse;
using testing_text::all;
using testing_text::has;

class HistoryIo : public ::testing::Test {
protected:
    void SetUp() override {
        dir_ = fs::temp_directory_path() / ("traverse-history-" + std::to_string(getpid()) + "-" +
                                            ::testing::UnitTest::GetInstance()->current_test_info()->name());
        fs::create_directories(dir_);
        path_ = (dir_ / "history.jsonl").string();
    }
    void TearDown() override {
        std::error_code ec;
        fs::remove_all(dir_, ec);
    }
    std::string read() const {
        std::ifstream in(path_, std::ios::binary);
        return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
    }
    void write(const std::string& text) const { std::ofstream(path_, std::ios::binary) << text; }
    fs::path dir_;
    std::string path_;
};

HistoryEntry compare_entry() {
    HistoryEntry e;
    e.verb = "compare";
    e.label = "no slip";
    e.inputs.scenario = "a/scenario.json";
    e.inputs.telemetry = {"a/telemetry.csv"};
    e.metrics.rms_position_m = 0.61;
    e.metrics.final_position_m = 1.5;
    e.metrics.max_position_m = 1.75;
    e.metrics.rms_heading_deg = 2.25;
    e.metrics.rms_along_m = 0.5;
    e.metrics.rms_cross_m = 0.25;
    e.metrics.rms_height_m = 0.125;
    e.metrics.samples = 412;
    e.metrics.extra["p95_position_m"] = 1.25;
    return e;
}

HistoryEntry fit_entry() {
    HistoryEntry e;
    e.time_utc = "2025-03-01T14:02:11Z";
    e.verb = "fit";
    e.label = "+ downslope_slide";
    e.inputs.campaign = "sols.json";
    e.inputs.model = "m.json";
    e.model = Json::parse(R"({"effects": [{"effect": "downslope_slide", "params": {"beta": 0.55}, "std": {"beta": 0.03}}]})");
    e.effects = {"downslope_slide"};
    e.metrics.rms_position_m = 0.012;
    return e;
}

// A valid entry line with one field replaced (or added).
std::string line_with(const std::string& key, const std::string& value_json) {
    Json j = history_entry_to_json(fit_entry());
    if (value_json.empty()) j.erase(key);
    else j[key] = Json::parse(value_json);
    return j.dump();
}

TEST_F(HistoryIo, AppendedEntriesReadBackEqual) {
    ASSERT_EQ(append_history(path_, compare_entry()), "");
    ASSERT_EQ(append_history(path_, fit_entry()), "");
    const std::string text = read();
    EXPECT_EQ(std::count(text.begin(), text.end(), '\n'), 2);
    EXPECT_EQ(text.rfind("{\"format\":\"traverse-history/1\",", 0), 0u) << text;

    const Loaded<History> h = load_history(path_);
    ASSERT_TRUE(h.ok()) << all(h.errors);
    EXPECT_TRUE(h.warnings.empty()) << all(h.warnings);
    ASSERT_EQ(h.value->entries.size(), 2u);
    const HistoryEntry& a = h.value->entries[0];
    const HistoryEntry want = compare_entry();
    EXPECT_EQ(a.line, 1);
    EXPECT_EQ(a.verb, "compare");
    EXPECT_EQ(a.label, "no slip");
    EXPECT_EQ(a.time_utc.size(), 20u) << a.time_utc;  // filled with now: YYYY-MM-DDThh:mm:ssZ
    EXPECT_EQ(a.inputs.scenario, want.inputs.scenario);
    EXPECT_EQ(a.inputs.telemetry, want.inputs.telemetry);
    EXPECT_EQ(a.model, Json::object());
    EXPECT_TRUE(a.effects.empty());
    EXPECT_EQ(a.metrics.rms_position_m, want.metrics.rms_position_m);
    EXPECT_EQ(a.metrics.final_position_m, want.metrics.final_position_m);
    EXPECT_EQ(a.metrics.max_position_m, want.metrics.max_position_m);
    EXPECT_EQ(a.metrics.rms_heading_deg, want.metrics.rms_heading_deg);
    EXPECT_EQ(a.metrics.rms_along_m, want.metrics.rms_along_m);
    EXPECT_EQ(a.metrics.rms_cross_m, want.metrics.rms_cross_m);
    EXPECT_EQ(a.metrics.rms_height_m, want.metrics.rms_height_m);
    EXPECT_EQ(a.metrics.samples, want.metrics.samples);
    EXPECT_EQ(a.metrics.extra, want.metrics.extra);

    const HistoryEntry& b = h.value->entries[1];
    const HistoryEntry fit = fit_entry();
    EXPECT_EQ(b.line, 2);
    EXPECT_EQ(b.time_utc, fit.time_utc);
    EXPECT_EQ(b.inputs.campaign, "sols.json");
    EXPECT_EQ(b.inputs.model, "m.json");
    EXPECT_EQ(b.model, fit.model);
    EXPECT_EQ(b.effects, fit.effects);
    EXPECT_EQ(b.metrics.rms_position_m, 0.012);
    EXPECT_FALSE(b.metrics.rms_heading_deg.has_value());
    EXPECT_FALSE(b.metrics.samples.has_value());
}

TEST_F(HistoryIo, UnknownFieldsAreKept) {
    write(line_with("operator", "\"ana\"") + "\n");
    const Loaded<History> h = load_history(path_);
    ASSERT_TRUE(h.ok()) << all(h.errors);
    EXPECT_EQ(h.value->entries[0].extra["operator"], "ana");
    // ... and written back.
    ASSERT_EQ(append_history(path_, h.value->entries[0]), "");
    const Loaded<History> again = load_history(path_);
    ASSERT_TRUE(again.ok()) << all(again.errors);
    EXPECT_EQ(again.value->entries[1].extra["operator"], "ana");
}

TEST_F(HistoryIo, ACrashMidAppendCostsOnlyThatEntry) {
    ASSERT_EQ(append_history(path_, compare_entry()), "");
    const std::string whole = history_entry_to_json(fit_entry()).dump();
    // Cut at every kind of place: inside a key, a string, a number, a literal, between fields.
    for (size_t cut : {size_t(1), size_t(9), whole.find("0.55") + 2, whole.size() / 2, whole.size() - 1}) {
        write(read().substr(0, read().find('\n') + 1) + whole.substr(0, cut));
        const Loaded<History> h = load_history(path_);
        ASSERT_TRUE(h.ok()) << "cut at " << cut << ": " << all(h.errors);
        EXPECT_EQ(h.value->entries.size(), 1u);
        EXPECT_TRUE(has(h.warnings, "history.jsonl:2: entry cut short")) << "cut at " << cut << ": " << all(h.warnings);
    }
    // The next append starts on a line of its own, and the damaged line stays a warning.
    ASSERT_EQ(append_history(path_, fit_entry()), "");
    const Loaded<History> h = load_history(path_);
    ASSERT_TRUE(h.ok()) << all(h.errors);
    ASSERT_EQ(h.value->entries.size(), 2u);
    EXPECT_EQ(h.value->entries[1].line, 3);
    EXPECT_TRUE(has(h.warnings, "history.jsonl:2: entry cut short")) << all(h.warnings);
}

TEST_F(HistoryIo, AMalformedLineIsAnErrorNamingTheLine) {
    write(line_with("label", "\"a\"") + "\n" + "{\"format\": \"traverse-history/1\",, }\n" + line_with("label", "\"b\"") + "\n");
    const Loaded<History> h = load_history(path_);
    EXPECT_FALSE(h.ok());
    EXPECT_TRUE(has(h.errors, "history.jsonl:2:33: invalid JSON")) << all(h.errors);
}

TEST_F(HistoryIo, ALineThatIsNotAnObjectIsAnError) {
    write("[1, 2]\n");
    EXPECT_TRUE(has(load_history(path_).errors, "history.jsonl:1:1: at /: expected a history entry")) << all(load_history(path_).errors);
}

// A model file (one JSON document over many lines) given as the history is
// named as such, not reported as entries cut short line after line.
TEST_F(HistoryIo, AModelFileIsNotAHistoryAndIsNamedSo) {
    write("{\n  \"effects\": [\n    {\"effect\": \"downslope_slide\", \"params\": {\"beta\": 0.5}}\n  ]\n}\n");
    const Loaded<History> h = load_history(path_);
    EXPECT_FALSE(h.ok());
    EXPECT_TRUE(has(h.errors, "not a history (it looks like a model file)")) << all(h.errors);
    EXPECT_TRUE(h.warnings.empty());
}

TEST_F(HistoryIo, FormatVersionsAreChecked) {
    write("\n" + line_with("format", "\"traverse-history/2\"") + "\n");
    const auto v2 = load_history(path_);
    EXPECT_TRUE(has(v2.errors, "history.jsonl:2:")) << all(v2.errors);
    EXPECT_TRUE(has(v2.errors, "at /format: history format \"traverse-history/2\" is not one this Traverse reads"));
    write(line_with("format", "\"geojson\""));
    EXPECT_TRUE(has(load_history(path_).errors, "\"geojson\" is not a Traverse history entry"));
    write(line_with("format", ""));
    EXPECT_TRUE(has(load_history(path_).errors, "history.jsonl:1:1: at /format: missing required field \"format\""))
        << all(load_history(path_).errors);
}

TEST_F(HistoryIo, WrongFieldsNameTheLineAndField) {
    struct Case {
        std::string key, value, message;
    };
    for (const Case& c : std::vector<Case>{
             {"time_utc", "\"yesterday\"", "at /time_utc: expected an ISO 8601 time"},
             {"time_utc", "", "at /time_utc: missing required field"},
             {"verb", "3", "at /verb: expected a string, found number"},
             {"metrics", "[]", "at /metrics: expected an object of metrics"},
             {"metrics", "{\"rms_position_m\": \"big\"}", "at /metrics/rms_position_m: expected a number, found string"},
             {"metrics", "{\"rms_position_m\": -1}", "at /metrics/rms_position_m: an error size cannot be negative"},
             {"metrics", "{\"samples\": 2.5}", "at /metrics/samples: expected a whole number"},
             {"model", "[]", "at /model: expected a model object"},
             {"effects", "[\"a\", 1]", "at /effects/1: expected an effect label"},
             {"inputs", "{\"telemetry\": [\"t.csv\", {}]}", "at /inputs/telemetry/1: expected a path"},
         }) {
        write(line_with("label", "\"fine\"") + "\n" + line_with(c.key, c.value) + "\n");
        const auto h = load_history(path_);
        EXPECT_FALSE(h.ok());
        EXPECT_TRUE(has(h.errors, "history.jsonl:2:")) << c.key << ": " << all(h.errors);
        EXPECT_TRUE(has(h.errors, c.message)) << c.key << ": " << all(h.errors);
    }
}

TEST_F(HistoryIo, TheErrorColumnPointsAtTheField) {
    write(R"({"format": "traverse-history/1", "time_utc": "2025-03-01T14:02:11Z", "verb": "fit", "metrics": {"samples": -3}})");
    EXPECT_TRUE(has(load_history(path_).errors, "history.jsonl:1:108: at /metrics/samples")) << all(load_history(path_).errors);
}

TEST_F(HistoryIo, ANumberTooLargeForADoubleIsRefused) {
    write(R"({"format": "traverse-history/1", "time_utc": "2025-03-01", "verb": "fit", "metrics": {"rms_position_m": 1e999}})");
    EXPECT_TRUE(has(load_history(path_).errors, "history.jsonl:1:")) << all(load_history(path_).errors);
    EXPECT_TRUE(has(load_history(path_).errors, "number overflow"));
}

TEST_F(HistoryIo, AnUnknownVerbIsAWarning) {
    write(line_with("verb", "\"diagnose\""));
    const auto h = load_history(path_);
    ASSERT_TRUE(h.ok()) << all(h.errors);
    EXPECT_TRUE(has(h.warnings, "history.jsonl:1:")) << all(h.warnings);
    EXPECT_TRUE(has(h.warnings, "at /verb: verb \"diagnose\" is neither"));
}

TEST_F(HistoryIo, ByteOrderMarkCrlfAndBlankLinesAreAccepted) {
    write("\xEF\xBB\xBF" + line_with("label", "\"a\"") + "\r\n\r\n" + line_with("label", "\"b\"") + "\r\n");
    const auto h = load_history(path_);
    ASSERT_TRUE(h.ok()) << all(h.errors);
    ASSERT_EQ(h.value->entries.size(), 2u);
    EXPECT_EQ(h.value->entries[1].label, "b");
    EXPECT_EQ(h.value->entries[1].line, 3);
}

TEST_F(HistoryIo, TheWriterRefusesWhatTheReaderWould) {
    HistoryEntry e = compare_entry();
    e.metrics.rms_position_m = NAN;
    EXPECT_NE(append_history(path_, e).find("rms_position_m is not finite"), std::string::npos);
    e = compare_entry();
    e.verb.clear();
    EXPECT_NE(append_history(path_, e).find("no verb"), std::string::npos);
    e = compare_entry();
    e.model = Json::parse(R"({"effects": [{"params": {"beta": 0}}]})");
    e.model["effects"][0]["params"]["beta"] = INFINITY;
    EXPECT_NE(append_history(path_, e).find("at /model/effects/0/params/beta"), std::string::npos)
        << append_history(path_, e);
    EXPECT_FALSE(fs::exists(path_));  // nothing was written
    EXPECT_NE(append_history((dir_ / "no/such/folder/h.jsonl").string(), compare_entry()).find("cannot open"),
              std::string::npos);
}

TEST_F(HistoryIo, ErrorsAreCapped) {
    std::string text;
    for (int i = 0; i < 30; ++i) text += "{\"format\": 1}\n";
    write(text);
    const auto h = load_history(path_);
    ASSERT_EQ(h.errors.size(), 21u) << all(h.errors);
    EXPECT_TRUE(has(h.errors, "more errors"));
}

TEST_F(HistoryIo, AnEmptyFileIsAnEmptyHistory) {
    write("");
    const auto h = load_history(path_);
    ASSERT_TRUE(h.ok()) << all(h.errors);
    EXPECT_TRUE(h.value->entries.empty());
    EXPECT_TRUE(has(load_history((dir_ / "none.jsonl").string()).errors, "none.jsonl: file not found"));
}

TEST(HistoryTime, AnOffsetTimeIsShownInUtcAndOthersAsWritten) {
    EXPECT_EQ(iso8601_as_utc("2025-03-01T16:02:11+02:00"), "2025-03-01T14:02:11Z");
    EXPECT_EQ(iso8601_as_utc("2025-03-01T00:30:00-0130"), "2025-03-01T02:00:00Z");
    EXPECT_EQ(iso8601_as_utc("2025-03-01T23:30:00.25-01:00"), "2025-03-02T00:30:00Z");  // across midnight
    EXPECT_EQ(iso8601_as_utc("2024-12-31T23:59:59Z"), "2024-12-31T23:59:59Z");
    EXPECT_EQ(iso8601_as_utc("2025-03-01"), "2025-03-01");                 // a date alone
    EXPECT_EQ(iso8601_as_utc("2025-03-01T10:00:00"), "2025-03-01T10:00:00");  // no zone: as written
    EXPECT_EQ(iso8601_as_utc("not a time"), "not a time");
}

// The example in docs/history.md is a history this reader accepts.
TEST(HistoryDoc, TheDocumentedExampleLoads) {
    std::ifstream in(std::string(TRAVERSE_SOURCE_DIR) + "/docs/history.md");
    std::string line, text;
    while (std::getline(in, line))
        if (line.rfind("{\"format\"", 0) == 0) text += line + "\n";
    const auto h = parse_history_text(text, "history.md");
    ASSERT_TRUE(h.ok()) << all(h.errors);
    ASSERT_EQ(h.value->entries.size(), 2u);
    EXPECT_EQ(h.value->entries[1].model["effects"][0]["params"]["beta"], 0.55);
    EXPECT_EQ(h.value->entries[0].metrics.samples, 412);
}

}  // namespace
