// The .seq command language: what the spec allows parses to the right
// commands; every kind of mistake gets file:line:col and what was expected.
#include "sequence/parser.hpp"
#include "sim/types.hpp"

#include <cmath>
#include <limits>

#include <gtest/gtest.h>

using namespace traverse;

namespace {

Loaded<Sequence> parse(const std::string& text) { return parse_sequence(text, "drive.seq"); }

// The single error of a bad one-command text.
Diagnostic only_error(const std::string& text) {
    const Loaded<Sequence> r = parse(text);
    EXPECT_FALSE(r.ok()) << text;
    EXPECT_EQ(r.errors.size(), 1u) << text;
    return r.errors.empty() ? Diagnostic{} : r.errors.front();
}

}  // namespace

TEST(Sequence, TheSpecExampleParses) {
    const auto r = parse(
        "ARC length=3.0                 # straight ahead 3 m\n"
        "ARC length=-3.0                # straight back 3 m\n"
        "ARC length=2.0 radius=5.0      # arc to the left\n"
        "ARC length=2.0 radius=-5.0     # arc to the right\n"
        "TURN heading=90                # absolute\n"
        "TURN by=-45                    # relative\n");
    ASSERT_TRUE(r.ok());
    const auto& c = r.value->commands;
    ASSERT_EQ(c.size(), 6u);
    EXPECT_EQ(c[0].kind, Command::Kind::Arc);
    EXPECT_DOUBLE_EQ(c[0].length_m, 3.0);
    EXPECT_FALSE(std::isfinite(c[0].radius_m));
    EXPECT_DOUBLE_EQ(c[1].length_m, -3.0);
    EXPECT_DOUBLE_EQ(c[2].radius_m, 5.0);
    EXPECT_DOUBLE_EQ(c[3].radius_m, -5.0);
    EXPECT_EQ(c[4].kind, Command::Kind::Turn);
    EXPECT_TRUE(c[4].turn_absolute);
    EXPECT_NEAR(c[4].turn_rad, kPi / 2, 1e-15);
    EXPECT_FALSE(c[5].turn_absolute);
    EXPECT_NEAR(c[5].turn_rad, -kPi / 4, 1e-15);
    EXPECT_EQ(r.value->locations[4].line, 5);
}

TEST(Sequence, KeywordsAreCaseInsensitiveAndSpacingIsFree) {
    const auto r = parse("\xEF\xBB\xBF  arc Length = 1.5   RADIUS=+2e1\r\n\n# only a comment\nTurn BY=10\n");
    ASSERT_TRUE(r.ok()) << (r.errors.empty() ? "" : format(r.errors[0]));
    ASSERT_EQ(r.value->commands.size(), 2u);
    EXPECT_DOUBLE_EQ(r.value->commands[0].length_m, 1.5);
    EXPECT_DOUBLE_EQ(r.value->commands[0].radius_m, 20.0);
    EXPECT_EQ(r.value->locations[1].line, 4);
    // Classic Mac OS line ends (CR alone) are lines too, not one long line.
    const auto mac = parse("ARC length=1\rTURN by=10\r\rARC length=2 radius=5\r");
    ASSERT_TRUE(mac.ok()) << (mac.errors.empty() ? "" : format(mac.errors[0]));
    ASSERT_EQ(mac.value->commands.size(), 3u);
    EXPECT_EQ(mac.value->locations[2].line, 4);
}

TEST(Sequence, RoundTripsThroughText) {
    // Every field of every command survives text -> commands -> text ->
    // commands bit for bit (radii both finite and absent, both TURN forms,
    // awkward decimals), and equals what the source text says.
    const std::string source =
        "ARC length=1.25 radius=-3\nTURN heading=-170\nTURN by=33.3\nARC length=-2\n"
        "ARC length=0.1 radius=7.3\nARC length=-4.4 radius=0.35\nTURN heading=90\nTURN by=-0.5\n";
    const auto a = parse(source);
    ASSERT_TRUE(a.ok());
    const auto& ca = a.value->commands;
    ASSERT_EQ(ca.size(), 8u);
    struct Expect {
        Command::Kind kind;
        double length_m, radius_m, turn_deg;
        bool absolute;
    };
    const double inf = std::numeric_limits<double>::infinity();
    const Expect expected[] = {
        {Command::Kind::Arc, 1.25, -3.0, 0, false},  {Command::Kind::Turn, 0, inf, -170, true},
        {Command::Kind::Turn, 0, inf, 33.3, false},  {Command::Kind::Arc, -2.0, inf, 0, false},
        {Command::Kind::Arc, 0.1, 7.3, 0, false},    {Command::Kind::Arc, -4.4, 0.35, 0, false},
        {Command::Kind::Turn, 0, inf, 90, true},     {Command::Kind::Turn, 0, inf, -0.5, false},
    };
    for (size_t i = 0; i < ca.size(); ++i) {
        const Expect& e = expected[i];
        EXPECT_EQ(ca[i].kind, e.kind) << i;
        if (e.kind == Command::Kind::Arc) {
            EXPECT_EQ(ca[i].length_m, e.length_m) << i;
            EXPECT_EQ(ca[i].radius_m, e.radius_m) << i;
        } else {
            EXPECT_EQ(ca[i].turn_absolute, e.absolute) << i;
            EXPECT_NEAR(ca[i].turn_rad, e.turn_deg * kPi / 180.0, 1e-15) << i;
        }
    }
    const std::string text = to_seq_text(ca);
    const auto b = parse(text);
    ASSERT_TRUE(b.ok()) << text;
    const auto& cb = b.value->commands;
    ASSERT_EQ(ca.size(), cb.size());
    for (size_t i = 0; i < ca.size(); ++i) {
        EXPECT_EQ(ca[i].kind, cb[i].kind) << i;
        EXPECT_EQ(ca[i].length_m, cb[i].length_m) << i;
        EXPECT_EQ(ca[i].radius_m, cb[i].radius_m) << i << ": " << text;
        EXPECT_EQ(ca[i].turn_rad, cb[i].turn_rad) << i;
        EXPECT_EQ(ca[i].turn_absolute, cb[i].turn_absolute) << i;
    }
    // The canonical text is a fixed point.
    EXPECT_EQ(to_seq_text(cb), text);
}

TEST(Sequence, EveryMistakeIsLocatedAndExplained) {
    struct Case {
        std::string text;
        int line, column;
        std::string says;
    };
    const std::vector<Case> cases = {
        {"ARC length=1\nDRIVE length=2\n", 2, 1, "unknown command 'DRIVE'"},
        {"ARC radius=2\n", 1, 1, "ARC needs length"},
        {"ARC length=abc\n", 1, 12, "expected a number"},
        {"ARC length=1 radius=0\n", 1, 14, "radius must not be zero"},
        {"ARC length=nan\n", 1, 12, "must be finite"},
        {"ARC length=inf\n", 1, 12, "must be finite"},
        {"ARC length=1e999\n", 1, 12, "out of range"},
        {"ARC length=1 speed=3\n", 1, 14, "unknown parameter 'speed'"},
        {"ARC length=1 length=2\n", 1, 14, "given twice"},
        {"TURN\n", 1, 1, "TURN needs heading"},
        {"TURN heading=10 by=5\n", 1, 17, "not both"},
        {"ARC length=\n", 1, 12, "missing value"},
        {"ARC 3.0\n", 1, 5, "expected key=value"},
        {"ARC length=1e9\n", 1, 5, "limit of one command"},
        {"TURN by=1e6\n", 1, 6, "degree limit"},
    };
    for (const Case& c : cases) {
        const Diagnostic d = only_error(c.text);
        EXPECT_EQ(d.file, "drive.seq");
        EXPECT_EQ(d.line, c.line) << c.text;
        EXPECT_EQ(d.column, c.column) << c.text;
        EXPECT_NE(d.message.find(c.says), std::string::npos) << c.text << " -> " << d.message;
    }
}

TEST(Sequence, EmptyAndBinaryInputsAreRefused) {
    EXPECT_NE(only_error("# nothing here\n\n").message.find("no ARC or TURN"), std::string::npos);
    EXPECT_NE(only_error(std::string("ARC length=1\n\0\x01\x02", 17)).message.find("NUL"), std::string::npos);
}

TEST(Sequence, AMillionCommandsAreRefusedBeforeWork) {
    std::string text;
    for (int i = 0; i < 100'001; ++i) text += "TURN by=1\n";
    const auto r = parse(text);
    ASSERT_FALSE(r.ok());
    EXPECT_NE(r.errors.back().message.find("more than 100000 commands"), std::string::npos);
}

namespace {

std::vector<traverse::Command> commands_of(const std::string& text) {
    const traverse::Loaded<traverse::Sequence> s = traverse::parse_sequence(text, "t.seq");
    EXPECT_TRUE(s.ok());
    return s.ok() ? s.value->commands : std::vector<traverse::Command>{};
}

}  // namespace

// What the driver wrote is kept beside the commands still there: a command
// edited in place keeps the comment above it and its own; a deleted one's go
// with it; an inserted one is canonical. The text reads back to the commands.
TEST(SequenceText, KeepingTheDriversCommentsThroughEdits) {
    using namespace traverse;
    const std::string source = "# sol 12\nARC length=1\n# second leg\nARC length=1.5  # to the rock\nTURN by=10\n# end\n";
    const Loaded<Sequence> was = parse_sequence(source, "t.seq");
    ASSERT_TRUE(was.ok());
    // Unedited: the same text.
    EXPECT_EQ(to_seq_text_keeping(source, *was.value, was.value->commands), source);
    // The second ARC's length edited.
    std::vector<Command> now = was.value->commands;
    now[1].length_m = 2.0;
    const std::string edited = to_seq_text_keeping(source, *was.value, now);
    EXPECT_EQ(edited, "# sol 12\nARC length=1\n# second leg\nARC length=2  # to the rock\nTURN by=10\n# end\n");
    // Deleted: its comments go; a command inserted at the front is canonical.
    now = was.value->commands;
    now.erase(now.begin() + 1);
    now.insert(now.begin(), turn_command(-5, false));
    const std::string changed = to_seq_text_keeping(source, *was.value, now);
    EXPECT_EQ(changed, "# sol 12\nTURN by=-5\nARC length=1\nTURN by=10\n# end\n");
    for (const std::string& t : {edited, changed}) {
        const std::vector<Command> back = commands_of(t);
        ASSERT_EQ(back.size(), 3u) << t;
    }
}
