// The telemetry reader (assets/telemetry_io.hpp): files written by other
// tools load, and every class of bad input is refused (or warned about)
// naming the file, the line and the CSV column of the offending cell.
#include "assets/telemetry_io.hpp"
#include "tests/diagnostics_text.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

namespace {

using namespace traverse;
using testing_text::all;
using testing_text::has;

const std::string kHeader = "time_s,command,progress,x,y,z,roll_deg,pitch_deg,yaw_deg\n";

// A three-command drive east from (1, 2), heading east; `line` 2 is the first row.
const std::string kRows = "0,0,0,1,2,0,0,0,0\n"
                          "1,0,0.5,2,2,0,0,0,0\n"
                          "2,1,0.25,3,2,0,0,0,10\n"
                          "3,2,1,4,2.5,0,0,0,20\n";

Loaded<Telemetry> parse_csv(const std::string& text, const TelemetryExpectations& e = {},
                        FrameConvention f = FrameConvention::Site) {
    return parse_telemetry(text, "t.csv", f, e);
}

TelemetryExpectations drive_expectations() {
    TelemetryExpectations e;
    e.commands = 3;
    e.start = Pose2{1.0, 2.0, 0.0};
    return e;
}

// ------------------------------------------------------- other tools' files ----

TEST(TelemetryIo, AValidFileLoadsWithEveryRowsLine) {
    const auto t = parse_csv("# from the rover\n" + kHeader + kRows, drive_expectations());
    ASSERT_TRUE(t.ok()) << all(t.errors);
    EXPECT_TRUE(t.warnings.empty()) << all(t.warnings);
    ASSERT_EQ(t.value->size(), 4u);
    EXPECT_EQ(t.value->rows[0].line, 3);
    EXPECT_EQ(t.value->rows[3].line, 6);
    EXPECT_EQ(t.value->rows[3].command, 2);
    EXPECT_DOUBLE_EQ(t.value->rows[3].p_m.y(), 2.5);
}

TEST(TelemetryIo, AByteOrderMarkIsAccepted) {
    const auto t = parse_csv("\xEF\xBB\xBF" + kHeader + kRows);
    ASSERT_TRUE(t.ok()) << all(t.errors);
    EXPECT_EQ(t.value->size(), 4u);
}

TEST(TelemetryIo, CrlfAndCrOnlyLineEndsAreAccepted) {
    std::string crlf, cr;
    for (char c : kHeader + kRows) {
        crlf += c == '\n' ? std::string("\r\n") : std::string(1, c);
        cr += c == '\n' ? '\r' : c;
    }
    for (const std::string& text : {crlf, cr}) {
        const auto t = parse_csv(text, drive_expectations());
        ASSERT_TRUE(t.ok()) << all(t.errors);
        ASSERT_EQ(t.value->size(), 4u);
        EXPECT_EQ(t.value->rows[3].line, 5);
        EXPECT_DOUBLE_EQ(t.value->rows[3].yaw_deg, 20.0);  // the last cell is not "20\r"
    }
}

TEST(TelemetryIo, ColumnsInAnotherOrderQuotedCellsAndExtraColumnsLoad) {
    // As a spreadsheet or pandas writes it: an unnamed index column first, quotes, '+' signs, blanks.
    const std::string text = ",\"yaw_deg\",\"x\",y,z,roll_deg,pitch_deg,progress,command,time_s,\"vo, quality\",flags\n"
                             "0, 90 ,+1,2,0,0,0,0,0,0,0.9,\n"
                             "1,90,2,2,0,0,0,1,0,1.5,,\"lift, slip\"\n";
    const auto t = parse_csv(text);
    ASSERT_TRUE(t.ok()) << all(t.errors);
    ASSERT_EQ(t.value->size(), 2u);
    EXPECT_DOUBLE_EQ(t.value->rows[1].time_s, 1.5);
    EXPECT_DOUBLE_EQ(t.value->rows[1].p_m.x(), 2.0);
    EXPECT_DOUBLE_EQ(t.value->rows[0].yaw_deg, 90.0);
    ASSERT_EQ(t.value->extra_columns, (std::vector<std::string>{"", "vo, quality", "flags"}));
    EXPECT_DOUBLE_EQ(t.value->extra_values[0][1], 0.9);
    EXPECT_TRUE(std::isnan(t.value->extra_values[1][1]));  // empty: not reported
    EXPECT_TRUE(std::isnan(t.value->extra_values[1][2]));  // text: kept as not-a-number
}

TEST(TelemetryIo, MerFrameTelemetryLoadsWithFrameMer) {
    // The same drive as kRows in MER's convention: x north, y east, z down, heading clockwise from north.
    const std::string mer = kHeader + "0,0,0,2,1,0,0,0,90\n1,0,0.5,2,2,0,0,0,90\n2,1,0.3,2,3,-0.5,0,0,80\n";
    const auto t = parse_csv(mer, drive_expectations(), FrameConvention::Mer);
    ASSERT_TRUE(t.ok()) << all(t.errors);
    // Nothing about the frame or the start; only that the log ends in command 1 of 3.
    ASSERT_EQ(t.warnings.size(), 1u) << all(t.warnings);
    EXPECT_TRUE(has(t.warnings, "t.csv:4:2: the log ends in command 1 of the sequence's 3: command 2")) << all(t.warnings);
    EXPECT_DOUBLE_EQ(t.value->rows[2].p_m.x(), 3.0);  // east
    EXPECT_DOUBLE_EQ(t.value->rows[2].p_m.y(), 2.0);  // north
    EXPECT_DOUBLE_EQ(t.value->rows[2].p_m.z(), 0.5);  // up
    EXPECT_NEAR(t.value->rows[2].yaw_deg, 10.0, 1e-9);
    EXPECT_EQ(t.value->frame, FrameConvention::Mer);
}

// ------------------------------------------------------------------ header ----

TEST(TelemetryIo, EveryMissingColumnIsListedWithTheClosestName) {
    const auto t = parse_csv("time,command,progres,x,y,z,roll_deg,pitch_deg\n0,0,0,0,0,0,0,0\n");
    EXPECT_FALSE(t.ok());
    EXPECT_TRUE(has(t.errors, "t.csv:1:1: the header has no column \"time_s\"; column 1 is \"time\": did you mean"))
        << all(t.errors);
    EXPECT_TRUE(has(t.errors, "t.csv:1:3: the header has no column \"progress\"; column 3 is \"progres\""));
    EXPECT_TRUE(has(t.errors, "t.csv:1: the header has no column \"yaw_deg\"\n"));  // nothing close: no column
    EXPECT_TRUE(has(t.errors, "3 of the 9 required columns missing"));
}

TEST(TelemetryIo, ABytOrderMarkIsNotPartOfTheFirstColumnsName) {
    // The old reader said "no column time_s" here.
    const auto t = parse_csv("\xEF\xBB\xBFtime_s,command,progress,x,y,z,roll_deg,pitch_deg,yaw\n0,0,0,0,0,0,0,0,0\n");
    EXPECT_EQ(t.errors.size(), 2u) << all(t.errors);
    EXPECT_TRUE(has(t.errors, "t.csv:1:9: the header has no column \"yaw_deg\"; column 9 is \"yaw\"")) << all(t.errors);
}

TEST(TelemetryIo, ADuplicateColumnNamesBothPositions) {
    const auto t = parse_csv("time_s,command,progress,x,y,z,roll_deg,pitch_deg,yaw_deg,x\n" + std::string(9, '0'));
    EXPECT_TRUE(has(t.errors, "t.csv:1:10: column \"x\" appears twice (columns 4 and 10)")) << all(t.errors);
    const auto extra = parse_csv("time_s,command,progress,x,y,z,roll_deg,pitch_deg,yaw_deg,vo,vo\n"
                             "0,0,0,1,2,0,0,0,0,1,2\n1,0,1,2,2,0,0,0,0,1,2\n");
    ASSERT_TRUE(extra.ok()) << all(extra.errors);
    EXPECT_TRUE(has(extra.warnings, "t.csv:1:11: column \"vo\" appears twice (columns 10 and 11)")) << all(extra.warnings);
}

TEST(TelemetryIo, ManyRepeatedExtraColumnNamesAreWarnedOnceEachAndCapped) {
    std::string header = "time_s,command,progress,x,y,z,roll_deg,pitch_deg,yaw_deg", row = "0,0,0,1,2,0,0,0,0";
    for (int i = 0; i < 3000; ++i) {  // a header of 3,000 "a": linear, not one warning per pair
        header += ",a";
        row += ",1";
    }
    const auto t = parse_csv(header + "\n" + row + "\n" + "1" + row.substr(1) + "\n");
    ASSERT_TRUE(t.ok()) << all(t.errors);
    ASSERT_EQ(t.warnings.size(), kMaxTelemetryErrorsListed + 1);
    EXPECT_TRUE(has(t.warnings, "t.csv:1:11: column \"a\" appears twice (columns 10 and 11)")) << all(t.warnings);
    EXPECT_TRUE(has(t.warnings, "and 2979 more repeated column names"));
}

TEST(TelemetryIo, AnEmptyFileAndAHeaderOnlyAreRefused) {
    EXPECT_TRUE(has(parse_csv("").errors, "t.csv: the telemetry file is empty"));
    EXPECT_TRUE(has(parse_csv("\xEF\xBB\xBF\r\n").errors, "t.csv: the telemetry file is empty"));
    EXPECT_TRUE(has(parse_csv(kHeader).errors, "t.csv:1: the telemetry file has a header but no rows"));
}

// ------------------------------------------------------------------- cells ----

TEST(TelemetryIo, NonFiniteRequiredCellsAreErrors) {
    const auto t = parse_csv(kHeader + "0,0,0,1,2,0,0,0,0\n1,0,0.5,NaN,2,0,0,0,0\n2,0,1,3,2,0,-inf,0,0\n");
    EXPECT_TRUE(has(t.errors, "t.csv:3:4: column \"x\" holds a non-finite number \"NaN\"")) << all(t.errors);
    EXPECT_TRUE(has(t.errors, "t.csv:4:7: column \"roll_deg\" holds a non-finite number \"-inf\""));
}

TEST(TelemetryIo, EmptyAndTextCellsAreErrors) {
    const auto t = parse_csv(kHeader + "0,0,0,1,2,0,0,0,0\n1,0,0.5,2,,0,0,0,0\n2,0,1,3,2,0,0,0,north\n");
    EXPECT_TRUE(has(t.errors, "t.csv:3:5: column \"y\" is empty: every row needs all nine values")) << all(t.errors);
    EXPECT_TRUE(has(t.errors, "t.csv:4:9: column \"yaw_deg\" is not a number: \"north\""));
}

// A spreadsheet's export with ';' between columns (and ',' as the decimal
// point): one error naming the separator, not nine missing columns.
TEST(TelemetryIo, AnotherSeparatorIsNamedOnce) {
    const auto t = parse_csv("time_s;command;progress;x;y;z;roll_deg;pitch_deg;yaw_deg\n0;0;0;1,5;2;0;0;0;0\n");
    ASSERT_EQ(t.errors.size(), 1u) << all(t.errors);
    EXPECT_TRUE(has(t.errors, "t.csv:1: the header is one column separated by ';', not commas")) << all(t.errors);
    const auto tabs = parse_csv("time_s\tcommand\tprogress\tx\ty\tz\troll_deg\tpitch_deg\tyaw_deg\n");
    EXPECT_TRUE(has(tabs.errors, "t.csv:1: the header is one column separated by tabs")) << all(tabs.errors);
}

TEST(TelemetryIo, ARowWithTheWrongCellCountIsAnError) {
    const auto t = parse_csv(kHeader + "0,0,0,1,2,0,0,0,0\n1,0,0.5,2,2,0,0,0\n");
    EXPECT_TRUE(has(t.errors, "t.csv:3: expected 9 columns (as the header), found 8")) << all(t.errors);
    EXPECT_TRUE(has(parse_csv(kHeader + "0,0,0,\"1,2,0,0,0,0\n").errors, "t.csv:2:4: a quote opened in this row is not closed"))
        << all(parse_csv(kHeader + "0,0,0,\"1,2,0,0,0,0\n").errors);
}

// ------------------------------------------------------------------- order ----

TEST(TelemetryIo, BackwardTimesNameBothLines) {
    const auto t = parse_csv(kHeader + "0,0,0,1,2,0,0,0,0\n2,0,0.5,2,2,0,0,0,0\n1.5,0,0.7,2.5,2,0,0,0,0\n");
    EXPECT_TRUE(has(t.errors, "t.csv:4:1: time goes backwards: 1.5 s after 2 s (line 3)")) << all(t.errors);
}

// Two poses at one time and one place in the sequence contradict each other;
// further along the sequence at the same time they are timestamps rounded
// coarser than the rows come (whole seconds in a slow turn): rows align by
// command and progress (formats.md), so they are kept, with one warning.
TEST(TelemetryIo, TwoDifferentPosesAtOneTimeAndPlaceAreAnError) {
    const auto t = parse_csv(kHeader + "0,0,0,1,2,0,0,0,0\n1,0,0.5,2,2,0,0,0,0\n1,0,0.5,2.1,2,0,0,0,0\n");
    EXPECT_TRUE(has(t.errors, "t.csv:4:1: a second, different pose at time 1 s (line 3) at the same command and progress"))
        << all(t.errors);
    const auto coarse = parse_csv(kHeader + "0,0,0,1,2,0,0,0,0\n1,0,0.5,2,2,0,0,0,0\n1,0,0.6,2.1,2,0,0,0,0\n"
                                            "1,1,0.1,2.2,2,0,0,0,0\n2,1,0.5,2.3,2,0,0,0,0\n");
    ASSERT_TRUE(coarse.ok()) << all(coarse.errors);
    EXPECT_EQ(coarse.value->size(), 5u);
    ASSERT_EQ(coarse.warnings.size(), 1u) << all(coarse.warnings);
    EXPECT_TRUE(has(coarse.warnings, "t.csv:4:1: 2 rows have the time of the row before it at another pose further along"))
        << all(coarse.warnings);
}

// A repeated row (a logger echoing its last record) is harmless but would
// count twice in an RMS: dropped, with one warning. The same pose at the same
// time under the next command is a zero-length command, kept.
TEST(TelemetryIo, ARepeatedRowIsDroppedWithOneWarning) {
    const auto t = parse_csv(kHeader + "0,0,0,1,2,0,0,0,0\n0,0,0,1,2,0,0,0,0\n1,0,1,2,2,0,0,0,0\n1,0,1,2,2,0,0,0,0\n"
                                   "1,1,0,2,2,0,0,0,0\n");
    ASSERT_TRUE(t.ok()) << all(t.errors);
    EXPECT_EQ(t.value->size(), 3u);
    EXPECT_EQ(t.value->rows[2].command, 1);
    ASSERT_EQ(t.warnings.size(), 1u) << all(t.warnings);
    EXPECT_TRUE(has(t.warnings, "t.csv:3: 2 rows repeat the row before it exactly")) << all(t.warnings);
}

TEST(TelemetryIo, CommandsMustBeWholeNonNegativeAndInOrder) {
    const auto half = parse_csv(kHeader + "0,0,0,1,2,0,0,0,0\n1,0.5,0.5,2,2,0,0,0,0\n");
    EXPECT_TRUE(has(half.errors, "t.csv:3:2: the command index 0.5 is not a whole number")) << all(half.errors);
    const auto neg = parse_csv(kHeader + "0,-1,0,1,2,0,0,0,0\n1,0,0.5,2,2,0,0,0,0\n");
    EXPECT_TRUE(has(neg.errors, "t.csv:2:2: the command index -1 is negative")) << all(neg.errors);
    const auto back = parse_csv(kHeader + "0,0,0,1,2,0,0,0,0\n1,3,0.5,2,2,0,0,0,0\n2,2,0.6,2,2,0,0,0,0\n");
    EXPECT_TRUE(has(back.errors, "t.csv:4:2: command 2 after command 3 (line 3): commands run in order"))
        << all(back.errors);
    EXPECT_TRUE(parse_csv(kHeader + "0,0,0,1,2,0,0,0,0\n1,2.0,0.5,2,2,0,0,0,0\n").ok());  // 2.0 is 2; skipping 1 is fine
    // One mistyped index among rows of one command is that row's error, once,
    // not an error on every row after it.
    const auto typo = parse_csv(kHeader + "0,0,0,1,2,0,0,0,0\n1,0,0.2,2,2,0,0,0,0\n2,9,0.3,3,2,0,0,0,0\n"
                                          "3,0,0.4,4,2,0,0,0,0\n4,0,0.5,5,2,0,0,0,0\n5,0,0.6,6,2,0,0,0,0\n");
    ASSERT_EQ(typo.errors.size(), 1u) << all(typo.errors);
    EXPECT_TRUE(has(typo.errors, "t.csv:4:2: command 9 between command 0 (line 3) and command 0 (line 5): out of order"))
        << all(typo.errors);
}

TEST(TelemetryIo, ProgressMustStayIn0To1AndNotDecreaseWithinACommand) {
    const auto big = parse_csv(kHeader + "0,0,0,1,2,0,0,0,0\n1,0,1.5,2,2,0,0,0,0\n");
    EXPECT_TRUE(has(big.errors, "t.csv:3:3: progress 1.5 is outside 0..1")) << all(big.errors);
    const auto neg = parse_csv(kHeader + "0,0,-0.1,1,2,0,0,0,0\n1,0,0.5,2,2,0,0,0,0\n");
    EXPECT_TRUE(has(neg.errors, "t.csv:2:3: progress -0.1 is outside 0..1")) << all(neg.errors);
    const auto down = parse_csv(kHeader + "0,0,0,1,2,0,0,0,0\n1,0,0.6,2,2,0,0,0,0\n2,0,0.4,3,2,0,0,0,0\n");
    EXPECT_TRUE(has(down.errors, "t.csv:4:3: progress goes back from 0.6 (line 3) to 0.4 within command 0"))
        << all(down.errors);
    // A writer's rounding past 1 is 1; a new command starts again from 0.
    const auto ok = parse_csv(kHeader + "0,0,0,1,2,0,0,0,0\n1,0,1.0000000001,2,2,0,0,0,0\n2,1,0,2,2,0,0,0,0\n");
    ASSERT_TRUE(ok.ok()) << all(ok.errors);
    EXPECT_EQ(ok.value->rows[1].progress, 1.0);
}

TEST(TelemetryIo, OneRowIsTooFewToCompare) {
    const auto t = parse_csv(kHeader + "0,0,0,1,2,0,0,0,0\n");
    EXPECT_TRUE(has(t.errors, "t.csv:2: the telemetry file has 1 row; at least 2 are needed")) << all(t.errors);
}

TEST(TelemetryIo, ErrorsAreCappedWithACount) {
    std::string text = kHeader;
    for (int i = 0; i < 50; ++i) text += std::to_string(i) + ",0,0,x,2,0,0,0,0\n";
    const auto t = parse_csv(text);
    ASSERT_EQ(t.errors.size(), kMaxTelemetryErrorsListed + 1) << all(t.errors);
    EXPECT_EQ(t.errors.back().message, "and 30 more errors");
    EXPECT_EQ(t.errors.front().line, 2);
}

// ----------------------------------------------------- against a scenario ----

TEST(TelemetryIo, ACommandBeyondTheSequenceIsAnErrorOncePerIndex) {
    const auto t = parse_csv(kHeader + "0,0,0,1,2,0,0,0,0\n1,3,0.5,2,2,0,0,0,0\n2,7,0.5,3,2,0,0,0,0\n3,7,0.6,3.5,2,0,0,0,0\n",
                         drive_expectations());
    EXPECT_EQ(t.errors.size(), 2u) << all(t.errors);
    EXPECT_TRUE(has(t.errors, "t.csv:3:2: command 3 is beyond the sequence: the sequence has 3 commands (indices 0 to 2)"))
        << all(t.errors);
    EXPECT_TRUE(has(t.errors, "t.csv:4:2: command 7 is beyond the sequence: the sequence has 3 commands (indices 0 to 2) "
                              "(2 rows)"));
    // Without the sequence length nothing is known to be beyond it.
    EXPECT_TRUE(parse_csv(kHeader + "0,0,0,1,2,0,0,0,0\n1,7,0.5,2,2,0,0,0,0\n").ok());
}

TEST(TelemetryIo, SiteTelemetryReadAsMerSaysUseFrameSite) {
    const auto t = parse_csv(kHeader + kRows, drive_expectations(), FrameConvention::Mer);
    EXPECT_TRUE(has(t.errors, "t.csv:2:4: the first pose is")) << all(t.errors);
    EXPECT_TRUE(has(t.errors, "looks like site frame (x east, y north, z up, yaw counter-clockwise from east): use "
                              "--telemetry-frame site"));
}

TEST(TelemetryIo, MerTelemetryReadAsSiteSaysUseFrameMer) {
    // Written in MER's convention (x north = 2, y east = 1): read as site it starts at (2, 1), 1.41 m away.
    const auto t = parse_csv(kHeader + "0,0,0,2,1,0,0,0,90\n1,0,0.5,2,2,0,0,0,90\n", drive_expectations());
    EXPECT_TRUE(has(t.errors, "t.csv:2:4: the first pose is 1.41 m from the scenario start (1.00, 2.00) but 0.00 m "
                              "from it read in MER's convention: looks like MER frame (x north, y east, z down, "
                              "heading clockwise from north): use --telemetry-frame mer"))
        << all(t.errors);
}

TEST(TelemetryIo, OnTheDiagonalTheHeadingTellsTheFramesApart) {
    // Start (3, 3) facing east: MER writes x = y = 3 too, but heading 90.
    TelemetryExpectations e;
    e.start = Pose2{3.0, 3.0, 0.0};
    const auto t = parse_csv(kHeader + "0,0,0,3,3,0,0,0,90\n1,0,0.5,3,4,0,0,0,90\n", e);
    EXPECT_TRUE(has(t.errors, "t.csv:2:9: the first heading is 90 degrees from the scenario start's but 0 degrees read "
                              "in MER's convention: looks like MER frame"))
        << all(t.errors);
}

// A few metres off the start in both conventions: a start typed roughly,
// warned. Further than the log travels (3.1 m here) plus 10 m, or turned
// 45 degrees before moving: another drive's telemetry, refused (its RMS was
// the distance between two sites, exit 0).
TEST(TelemetryIo, FarFromTheStartInBothFramesIsAWarningThenAnError) {
    TelemetryExpectations e = drive_expectations();
    e.start = Pose2{5.0, -1.0, 0.0};
    auto t = parse_csv(kHeader + kRows, e);  // (1, 2) is hypot(4, 3) = 5 m away; (2, 1) is 3.61 m
    ASSERT_TRUE(t.ok()) << all(t.errors);
    EXPECT_TRUE(has(t.warnings, "t.csv:2:4: the telemetry does not start at the scenario start: the first pose is 5.00 m "
                                "from (5.00, -1.00)"))
        << all(t.warnings);
    e.start = Pose2{20.0, -5.0, 0.0};  // (1, 2) is hypot(19, 7) = 20.25 m away; (2, 1) is 18.97 m
    t = parse_csv(kHeader + kRows, e);
    EXPECT_TRUE(has(t.errors, "t.csv:2:4: the first pose is 20.25 m from the scenario start (20.00, -5.00) (18.97 m read "
                              "in the other frame convention), further than the whole telemetry travels (3.1 m)"))
        << all(t.errors);
    e.start = Pose2{1.0, 2.0, deg_to_rad(70.0)};  // at the first row, heading 0 (site) or 90 (MER read): 70 and 20 off
    EXPECT_TRUE(parse_csv(kHeader + kRows, e).ok());
    e.start = Pose2{1.0, 2.0, deg_to_rad(-70.0)};  // 70 and 160 degrees off
    t = parse_csv(kHeader + kRows, e);
    EXPECT_TRUE(has(t.errors, "t.csv:2:9: the first heading is 70 degrees from the scenario start's (160 degrees read"))
        << all(t.errors);
    // A few metres off in both conventions and turned 90 degrees in the
    // file's own (another drive's log paired with this scenario; only read
    // as MER's heading would it agree, but MER's positions are off too).
    e.start = Pose2{5.0, -1.0, deg_to_rad(90.0)};
    t = parse_csv(kHeader + kRows, e);
    EXPECT_TRUE(has(t.errors, "t.csv:2:9: the first heading is 90 degrees from the scenario start's (0 degrees read in "
                              "the other frame convention), before the rover has moved, and the first pose is 5.00 m"))
        << all(t.errors);
}

// Positions in one convention, the heading in the other (a compass heading,
// 90 - yaw, written in a site-frame log): at the start, before the rover has
// moved, the heading is 30 or more degrees off but matches read the other
// way. Every row's heading error would be wrong (and diagnose would fit
// physics to it): refused, naming the column and the conversion.
TEST(TelemetryIo, ACompassHeadingInASiteFrameLogIsRefusedAtTheStart) {
    TelemetryExpectations e = drive_expectations();
    e.start = Pose2{1.0, 2.0, deg_to_rad(20.0)};
    // Heading 70 = 90 - 20 written at the start.
    const auto t = parse_csv(kHeader + "0,0,0,1,2,0,0,0,70\n1,0,0.5,2,2.4,0,0,0,70\n", e);
    EXPECT_TRUE(has(t.errors, "t.csv:2:9: the first heading is 50 degrees from the scenario start's before the rover has "
                              "moved, but 0 degrees read as a compass heading"))
        << all(t.errors);
    EXPECT_TRUE(has(t.errors, "yaw_deg = 90 - heading")) << all(t.errors);
    // Written as the site frame's yaw, it is read.
    EXPECT_TRUE(parse_csv(kHeader + "0,0,0,1,2,0,0,0,20\n1,0,0.5,2,2.4,0,0,0,20\n", e).ok());
}

// Visual odometry starts from the start pose: a first row 0.4 m away (or
// turned) before the rover has moved is an offset carried through every
// row, warned; a centimetre is noise.
TEST(TelemetryIo, AnOffsetAtTheStartIsWarned) {
    TelemetryExpectations e = drive_expectations();
    e.start = Pose2{1.4, 2.0, 0.0};
    auto t = parse_csv(kHeader + kRows, e);
    ASSERT_TRUE(t.ok()) << all(t.errors);
    EXPECT_TRUE(has(t.warnings, "t.csv:2:4: the telemetry does not start at the scenario start: the first pose is 0.40 m"))
        << all(t.warnings);
    e.start = Pose2{1.01, 2.0, 0.0};
    t = parse_csv(kHeader + kRows, e);
    ASSERT_TRUE(t.ok()) << all(t.errors);
    EXPECT_TRUE(t.warnings.empty()) << all(t.warnings);
}

TEST(TelemetryIo, ALogThatBeginsInALaterCommandIsNotCheckedAgainstTheStart) {
    TelemetryExpectations e = drive_expectations();
    e.start = Pose2{20.0, -5.0, 0.0};  // far from every row, in both conventions
    const auto t = parse_csv(kHeader + "2,1,0.25,3,2,0,0,0,10\n3,2,1,4,2.5,0,0,0,20\n", e);
    ASSERT_TRUE(t.ok()) << all(t.errors);
    // Nothing about the start; only that command 0 has no rows.
    ASSERT_EQ(t.warnings.size(), 1u) << all(t.warnings);
    EXPECT_TRUE(has(t.warnings, "t.csv:2:2: the log begins in command 1: command 0")) << all(t.warnings);
    // Beginning in command 0, it is checked (a sparse log's first row may be a little way in).
    e.start = Pose2{5.0, -1.0, 0.0};  // 4.24 m from (2, 2): warned
    const auto u = parse_csv(kHeader + "1,0,0.5,2,2,0,0,0,0\n3,2,1,4,2.5,0,0,0,20\n", e);
    ASSERT_TRUE(u.ok()) << all(u.errors);
    EXPECT_FALSE(u.warnings.empty());
}

TEST(TelemetryIo, ValidateTelemetryChecksTelemetryAlreadyRead) {
    const auto t = parse_csv(kHeader + kRows);
    ASSERT_TRUE(t.ok());
    std::vector<Diagnostic> errors, warnings;
    TelemetryExpectations two;
    two.commands = 2;
    validate_telemetry(*t.value, two, errors, warnings);
    EXPECT_TRUE(has(errors, "t.csv:5:2: command 2 is beyond the sequence: the sequence has 2 commands")) << all(errors);
}

}  // namespace
