// The validated sequence record (sequence/record) and canonical command text:
// the .seq text regenerated from a record parses to the same commands bit for
// bit, a record reads back to itself, and edited or broken records are refused.
#include "sequence/parser.hpp"
#include "sequence/record.hpp"

#include <gtest/gtest.h>

#include <cstring>

using namespace traverse;

namespace {

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

SequenceRecord sample_record() {
    SequenceRecord r;
    r.tool_version = "v0.1-12-gabcdef0";
    r.created_utc = "2026-12-14T10:00:00Z";
    r.passed = true;
    r.scenario = "scenario.json";
    r.inputs = {{"scenario", "scenario.json", std::string(64, 'a'), 120},
                {"terrain", "flat.obj", std::string(64, 'b'), 80}};
    r.commands = {"ARC length=2.5", "TURN by=-30", "ARC length=1 radius=-4"};
    r.source = {"ARC length=2.50", "turn by = -30", "ARC length=1.0 radius=-4"};
    r.no_slip_prediction.present = true;
    r.no_slip_prediction.completed = true;
    r.no_slip_prediction.end.pose = {1.0 / 3.0, -2.0 / 7.0, 0.1234567890123456789};
    r.no_slip_prediction.end.z_m = 1e-17;
    r.checks = Json::array({{{"code", "tilt"}, {"passed", true}, {"violations", Json::array()}}});
    return r;
}

}  // namespace

TEST(CanonicalText, ParsesBackBitForBit) {
    const std::string text =
        "ARC length=0.1\nARC length=1.25 radius=-3.3333333\nTURN heading=-170\nTURN by=33.3\nTURN by=0.1\n"
        "arc length=+7e-1 radius=1e3\nTURN by=-359.99\nTURN heading=90\nARC length=-2\nTURN by=1e-3\n";
    const auto a = parse_sequence(text, "a.seq");
    ASSERT_TRUE(a.ok());
    const std::string canon = to_seq_text(a.value->commands);
    const auto b = parse_sequence(canon, "b.seq");
    ASSERT_TRUE(b.ok()) << canon;
    ASSERT_EQ(a.value->commands.size(), b.value->commands.size());
    for (size_t i = 0; i < a.value->commands.size(); ++i) {
        const Command &x = a.value->commands[i], &y = b.value->commands[i];
        EXPECT_TRUE(same_bits(x.length_m, y.length_m)) << i;
        EXPECT_TRUE(same_bits(x.radius_m, y.radius_m)) << i;
        EXPECT_TRUE(same_bits(x.turn_rad, y.turn_rad)) << i << " " << canon;
        EXPECT_EQ(x.turn_absolute, y.turn_absolute);
        EXPECT_EQ(canonical_text(y), canonical_text(x));  // canonical text is a fixed point
    }
    // Short where the input was short.
    EXPECT_EQ(canonical_text(a.value->commands[0]), "ARC length=0.1");
    EXPECT_EQ(canonical_text(a.value->commands[3]), "TURN by=33.3");
    EXPECT_EQ(canonical_text(a.value->commands[5]), "ARC length=0.7 radius=1000");
}

TEST(Record, RoundTripsAndRegeneratesTheSeqText) {
    const SequenceRecord r = sample_record();
    const std::string text = record_to_json(r).dump(2);
    const auto back = parse_record(text, "rec.json");
    ASSERT_TRUE(back.ok()) << format(back.errors[0]);
    EXPECT_EQ(record_to_json(*back.value), record_to_json(r));
    EXPECT_EQ(record_seq_text(*back.value), "ARC length=2.5\nTURN by=-30\nARC length=1 radius=-4\n");
    const RoverState& e = back.value->no_slip_prediction.end;
    EXPECT_TRUE(same_bits(e.pose.x_m, 1.0 / 3.0));
    EXPECT_TRUE(same_bits(e.pose.yaw_rad, 0.1234567890123456789));
    EXPECT_TRUE(same_bits(e.z_m, 1e-17));
    EXPECT_FALSE(back.value->slip_prediction.present);
}

TEST(Record, EditedOrBrokenRecordsAreRefused) {
    const Json good = record_to_json(sample_record());
    struct Case {
        std::function<void(Json&)> edit;
        std::string where;
    };
    const std::vector<Case> cases = {
        {[](Json& j) { j["format"] = "something-else"; }, "/format"},
        {[](Json& j) { j["commands"][1]["text"] = "TURN by=-30.0"; }, "/commands/1/text"},
        {[](Json& j) { j["commands"][0]["text"] = "ARC lenght=2"; }, "/commands/0/text"},
        {[](Json& j) { j["seq_text"] = "ARC length=3\n"; }, "/seq_text"},
        {[](Json& j) { j["inputs"][1]["sha256"] = "xyz"; }, "/inputs/1/sha256"},
        {[](Json& j) { j["inputs"] = Json::array(); }, "/inputs"},
        {[](Json& j) { j.erase("predictions"); }, "/predictions"},
        {[](Json& j) { j["predictions"]["no_slip"]["end_exact"]["x_m"] = "one"; },
         "/predictions/no_slip/end_exact/x_m"},
        {[](Json& j) { j["step_m"] = 0.0; }, "/step_m"},
        {[](Json& j) { j["frame"] = "enu"; }, "/frame"},
    };
    for (const Case& c : cases) {
        Json j = good;
        c.edit(j);
        const auto r = parse_record(j.dump(), "rec.json");
        ASSERT_FALSE(r.ok()) << c.where;
        EXPECT_EQ(r.errors[0].where, c.where) << format(r.errors[0]);
        EXPECT_EQ(r.errors[0].file, "rec.json");
    }
    const auto not_json = parse_record("{\"format\": ", "rec.json");
    ASSERT_FALSE(not_json.ok());
    EXPECT_GT(not_json.errors[0].line, 0);
}
