// Editor scripts (../shared/spec/editor-script.md): parsing with
// FILE:LINE:COL errors, every action of the spec parsed into the typed
// action it names, and run_script's exit codes and messages against a real
// session on a flat plane (where a drive's end is known without running it).
#include "app/editor/script.hpp"
#include "tests/scenes.hpp"

#include "assets/dem_write.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <unistd.h>
#include <vector>

namespace fs = std::filesystem;
using namespace traverse;
using namespace traverse::editor;
using K = Action::Kind;

namespace {

// Parse errors as "FILE:LINE:COL: message" lines.
std::string errors_of(const Loaded<std::vector<ScriptStep>>& r) {
    std::string s;
    for (const Diagnostic& d : r.errors) s += format(d) + "\n";
    return s;
}

// The one error of a one-line script (line 1), or a failure.
Diagnostic only_error(const std::string& line) {
    const Loaded<std::vector<ScriptStep>> r = parse_script(line + "\n", "t.script", "/base");
    EXPECT_FALSE(r.ok()) << line;
    EXPECT_EQ(r.errors.size(), 1u) << line << "\n" << errors_of(r);
    return r.errors.empty() ? Diagnostic{} : r.errors.front();
}

// The first character the error points at, in its line.
std::string at_column(const std::string& line, const Diagnostic& d) {
    if (d.column < 1 || size_t(d.column) > line.size() + 1) return "<column " + std::to_string(d.column) + ">";
    return line.substr(size_t(d.column - 1));
}

std::vector<ScriptStep> parse_ok(const std::string& text, const std::string& base = "/base") {
    Loaded<std::vector<ScriptStep>> r = parse_script(text, "t.script", base);
    EXPECT_TRUE(r.ok()) << errors_of(r);
    return r.ok() ? *r.value : std::vector<ScriptStep>{};
}

// A flat 16 m x 16 m plane around the origin with a scenario on it.
class ScriptSite {
public:
    ScriptSite() {
        dir_ = fs::temp_directory_path() / ("traverse_editor_script_" + std::to_string(::getpid()) + "_" +
                                            ::testing::UnitTest::GetInstance()->current_test_info()->name());
        fs::remove_all(dir_);
        fs::create_directories(dir_);
        DemGrid g;
        g.width = g.height = 81;
        g.cell_m = 0.2;
        g.origin_m = {-8.0, -8.0};
        g.heights_m.assign(size_t(g.width) * size_t(g.height), 0.0);
        std::string error;
        ok_ = write_dem((dir_ / "plane").string(), g, &error);
        EXPECT_TRUE(ok_) << error;
        write("drive.seq", "ARC length=1\n");
        write("scenario.json", R"({"terrain": "plane.dem.json", "rover": "mer", "sequence": "drive.seq",)"
                               R"( "start": {"x": 0, "y": 0, "yaw_deg": 0}})");
    }
    ~ScriptSite() { fs::remove_all(dir_); }
    std::string write(const std::string& name, const std::string& text) const {
        std::ofstream(dir_ / name, std::ios::binary) << text;
        return (dir_ / name).string();
    }
    std::string dir() const { return dir_.string(); }
    bool ok() const { return ok_; }

private:
    fs::path dir_;
    bool ok_ = false;
};

// Records what the script asks of the window; answers screenshots with `reply`.
class RecordingHost : public ScriptHost {
public:
    std::string screenshot(const Screenshot& shot) override {
        shots.push_back(shot);
        return reply;
    }
    void after_step() override { ++steps; }
    std::vector<Screenshot> shots;
    int steps = 0;
    std::string reply;
};

struct ScriptRun {
    int code = -1;
    std::string messages;
};

// Parses and runs a script (its folder: the site) on a session; messages captured.
ScriptRun run(Session& session, const std::string& text, ScriptHost* host, const std::string& base) {
    ScriptRun out;
    Loaded<std::vector<ScriptStep>> steps = parse_script(text, "drive.script", base);
    EXPECT_TRUE(steps.ok()) << errors_of(steps);
    if (!steps.ok()) return out;
    std::FILE* err = std::tmpfile();
    out.code = run_script(session, *steps.value, "drive.script", host, err);
    std::rewind(err);
    char buf[4096];
    size_t n;
    while ((n = std::fread(buf, 1, sizeof buf, err)) > 0) out.messages.append(buf, n);
    std::fclose(err);
    return out;
}

}  // namespace

// ---- parsing -------------------------------------------------------------------

TEST(EditorScript, UnknownActionIsAnErrorWithLineAndColumn) {
    const std::string text = "open scenario.json\n\n# a comment\n   frobnicate 3 4\nwait\n";
    const Loaded<std::vector<ScriptStep>> r = parse_script(text, "t.script", "/base");
    ASSERT_FALSE(r.ok());
    ASSERT_EQ(r.errors.size(), 1u) << errors_of(r);
    EXPECT_EQ(r.errors[0].file, "t.script");
    EXPECT_EQ(r.errors[0].line, 4);
    EXPECT_EQ(r.errors[0].column, 4);
    EXPECT_NE(r.errors[0].message.find("frobnicate"), std::string::npos) << r.errors[0].message;
    EXPECT_EQ(format(r.errors[0]).rfind("t.script:4:4: ", 0), 0u) << format(r.errors[0]);
    // Nothing is returned to run: a typo on any line stops the script before it starts.
    EXPECT_FALSE(r.value.has_value());
}

// A CRLF line end copied into quoted .seq text ("\r\n") is dropped, not read
// as the letter r ("length=1r"); any other unknown escape is an error at it.
TEST(EditorScript, QuotedTextEscapes) {
    const std::vector<ScriptStep> steps = parse_ok("text \"ARC length=1\\r\\nTURN by=3\\t# \\\"x\\\" \\\\\"\n");
    ASSERT_EQ(steps.size(), 1u);
    EXPECT_EQ(steps[0].action.text, "ARC length=1\nTURN by=3\t# \"x\" \\");
    const std::string line = "text \"ARC length=1\\qTURN by=3\"";
    const Diagnostic d = only_error(line);
    EXPECT_EQ(at_column(line, d), "\\qTURN by=3\"");
    EXPECT_NE(d.message.find("unknown escape"), std::string::npos) << d.message;
}

TEST(EditorScript, BadNumbersPointAtTheBadWord) {
    struct Case {
        std::string line, bad;  // the word the column must point at
    };
    const std::vector<Case> cases = {
        {"goto 1 abc", "abc"},
        {"goto 1e400 2", "1e400"},
        {"keepout move rock 1 2 north", "north"},
        {"keepout move rock one 2 3", "one"},
        {"keepout add pit 0 0 1 0 1 x", "x"},
        {"delete 1.5", "1.5"},
        {"move 2 last", "last"},
        {"param wheel_slip.alpha lots", "lots"},
        {"expect yaw ninety", "ninety"},
        {"expect end 1 2 wide", "wide"},
        {"expect commands 2.5", "2.5"},
        {"scrub 1.5", "1.5"},
        {"camera 0 0 10 0 0 zero", "zero"},
        {"append ARC length=abc", "abc"},
        {"insert 2 TURN by=x", "x"},
        {"append ARC length=1 radius=0", "radius=0"},
        {"screenshot a.png 12x34x", "12x34x"},
    };
    for (const Case& c : cases) {
        const Diagnostic d = only_error(c.line);
        EXPECT_EQ(d.line, 1) << c.line;
        EXPECT_EQ(at_column(c.line, d).rfind(c.bad, 0), 0u)
            << c.line << ": column " << d.column << ": " << d.message;
        EXPECT_FALSE(d.message.empty());
    }
}

TEST(EditorScript, ACommandsColumnIsRightWhateverTheSpacing) {
    // The .seq parser's column is mapped back into the script line: with more
    // than one space between the words it must still point at the bad value.
    for (const std::string line : {"append ARC   length=abc", "append  ARC length=abc", "insert 1   ARC  length=abc"}) {
        const Diagnostic d = only_error(line);
        EXPECT_EQ(at_column(line, d).rfind("abc", 0), 0u) << line << ": column " << d.column << ": " << d.message;
    }
}

TEST(EditorScript, MissingArgumentsAndAnUnclosedQuoteHaveTheirLineAndColumn) {
    const std::string text =
        "open\n"                         // 1: no file
        "goto 1\n"                       // 2: no Y
        "load model\n"                   // 3: no file
        "keepout add pit 0 0 1 0\n"      // 4: two vertices
        "edit 2\n"                       // 5: no key=value
        "expect end 1\n"                 // 6: no Y
        "text \"ARC length=1\\nTURN by=3\n"  // 7: the quote is not closed
        "edit 1 length\n"                // 8: not key=value
        "load mesh a.obj\n"              // 9: not a kind
        "append\n";                      // 10: no command
    const Loaded<std::vector<ScriptStep>> r = parse_script(text, "t.script", "/base");
    ASSERT_FALSE(r.ok());
    // Every line's error is reported, in order, each on its own line.
    ASSERT_EQ(r.errors.size(), 10u) << errors_of(r);
    for (int i = 0; i < 10; ++i) EXPECT_EQ(r.errors[size_t(i)].line, i + 1) << errors_of(r);
    // A missing argument is reported just past the end of the line (where it would go).
    const int line_len[] = {4, 6, 10, 23, 6, 12};
    for (int i = 0; i < 6; ++i) {
        EXPECT_GE(r.errors[size_t(i)].column, line_len[i] + 1) << format(r.errors[size_t(i)]);
        EXPECT_LE(r.errors[size_t(i)].column, line_len[i] + 2) << format(r.errors[size_t(i)]);
        EXPECT_FALSE(r.errors[size_t(i)].message.empty());
    }
    EXPECT_EQ(r.errors[6].column, 6);  // the opening quote
    EXPECT_NE(r.errors[6].message.find("quote"), std::string::npos) << r.errors[6].message;
    EXPECT_EQ(r.errors[7].column, 8);  // 'length'
    EXPECT_EQ(r.errors[8].column, 6);  // 'mesh'
}

TEST(EditorScript, AWholeScriptWithEveryActionOfTheSpecParses) {
    const std::string text = R"(# every action of the editor-script spec
open scenario.json
load telemetry telemetry.csv
load model "my model.json"
load keepout zones/keepout.geojson
load materials /abs/materials.geojson
load sequence drive.seq
append ARC length=2 radius=-5
append TURN heading=90
append TURN by=-45
insert 1 ARC length=0.5
edit 2 length=3 radius=8
delete 3
move 3 1
text "ARC length=1\nTURN by=30\n"
goto 4.5 -2.25
keepout add "new pit" 1 1 2 1 2 2 1.5 2.5
keepout move "crater floor" 3 4.25 1.5
effect on wheel_slip alpha=0.3
effect off wheel_slip
param wheel_slip.alpha 0.25
slip on
slip off
undo
redo
view top
view oblique
view chase
camera 0 -10 8 1 2 0 35
scrub 0.5
wait
screenshot shots/a.png 320x240 viewport
screenshot b.png
save sequence out.seq
save scenario out.json
save model out.model.json
expect commands 4
expect end 1 2
expect end 1 2 0.5
expect yaw 90
expect yaw 90 2
expect violation keepout
expect clean
expect error
)";
    const std::vector<ScriptStep> steps = parse_ok(text, "/base");
    ASSERT_EQ(steps.size(), 43u);
    auto step = [&](int line) -> const ScriptStep& {
        for (const ScriptStep& s : steps)
            if (s.line == line) return s;
        ADD_FAILURE() << "no step on line " << line;
        return steps.front();
    };
    const fs::path base("/base");
    EXPECT_EQ(step(2).action.kind, K::Open);
    EXPECT_EQ(step(2).action.path, (base / "scenario.json").string());
    EXPECT_EQ(step(2).source, "open scenario.json");
    EXPECT_EQ(step(3).action.kind, K::Load);
    EXPECT_EQ(step(3).action.what, "telemetry");
    EXPECT_EQ(step(4).action.path, (base / "my model.json").string());  // quoted, with its space
    EXPECT_EQ(step(5).action.path, (base / "zones/keepout.geojson").string());
    EXPECT_EQ(step(6).action.path, "/abs/materials.geojson");  // absolute stays
    EXPECT_EQ(step(8).action.kind, K::Append);
    EXPECT_EQ(step(8).action.command.kind, Command::Kind::Arc);
    EXPECT_EQ(step(8).action.command.length_m, 2.0);
    EXPECT_EQ(step(8).action.command.radius_m, -5.0);
    EXPECT_TRUE(step(9).action.command.turn_absolute);
    EXPECT_NEAR(step(9).action.command.turn_rad, deg_to_rad(90.0), 1e-15);
    EXPECT_FALSE(step(10).action.command.turn_absolute);
    EXPECT_NEAR(step(10).action.command.turn_rad, deg_to_rad(-45.0), 1e-15);
    EXPECT_EQ(step(11).action.kind, K::Insert);
    EXPECT_EQ(step(11).action.index, 1);
    EXPECT_EQ(step(11).action.command.length_m, 0.5);
    EXPECT_EQ(step(12).action.kind, K::Edit);
    EXPECT_EQ(step(12).action.index, 2);
    ASSERT_EQ(step(12).action.params.size(), 2u);
    EXPECT_EQ(step(12).action.params[1], std::make_pair(std::string("radius"), std::string("8")));
    EXPECT_EQ(step(13).action.kind, K::Delete);
    EXPECT_EQ(step(13).action.index, 3);
    EXPECT_EQ(step(14).action.kind, K::Move);
    EXPECT_EQ(step(14).action.index, 3);
    EXPECT_EQ(step(14).action.index2, 1);
    EXPECT_EQ(step(15).action.kind, K::Text);
    EXPECT_EQ(step(15).action.text, "ARC length=1\nTURN by=30\n");  // \n is a new line
    EXPECT_EQ(step(16).action.kind, K::Goto);
    EXPECT_EQ(step(16).action.point, Vec2(4.5, -2.25));
    EXPECT_EQ(step(17).action.kind, K::KeepoutAdd);
    EXPECT_EQ(step(17).action.name, "new pit");
    ASSERT_EQ(step(17).action.points.size(), 4u);
    EXPECT_EQ(step(17).action.points[3], Vec2(1.5, 2.5));
    EXPECT_EQ(step(18).action.kind, K::KeepoutMove);
    EXPECT_EQ(step(18).action.name, "crater floor");
    EXPECT_EQ(step(18).action.index, 3);
    EXPECT_EQ(step(18).action.point, Vec2(4.25, 1.5));
    EXPECT_EQ(step(19).action.kind, K::EffectOn);
    EXPECT_EQ(step(19).action.name, "wheel_slip");
    ASSERT_EQ(step(19).action.params.size(), 1u);
    EXPECT_EQ(step(19).action.params[0].first, "alpha");
    EXPECT_EQ(step(20).action.kind, K::EffectOff);
    EXPECT_EQ(step(21).action.kind, K::Param);
    EXPECT_EQ(step(21).action.name, "wheel_slip.alpha");
    EXPECT_EQ(step(21).action.value, 0.25);
    EXPECT_EQ(step(22).action.kind, K::Slip);
    EXPECT_TRUE(step(22).action.flag);
    EXPECT_FALSE(step(23).action.flag);
    EXPECT_EQ(step(24).action.kind, K::Undo);
    EXPECT_EQ(step(25).action.kind, K::Redo);
    EXPECT_EQ(step(26).action.kind, K::View);
    EXPECT_EQ(step(28).action.what, "chase");
    EXPECT_EQ(step(29).action.kind, K::Camera);
    EXPECT_EQ(step(29).action.eye_m, Vec3(0, -10, 8));
    EXPECT_EQ(step(29).action.target_m, Vec3(1, 2, 0));
    EXPECT_EQ(step(29).action.value, 35.0);
    EXPECT_EQ(step(30).action.kind, K::Scrub);
    EXPECT_EQ(step(30).action.value, 0.5);
    EXPECT_EQ(step(31).type, ScriptStep::Type::Wait);
    EXPECT_EQ(step(32).type, ScriptStep::Type::Screenshot);
    EXPECT_EQ(step(32).shot.path, (base / "shots/a.png").string());
    EXPECT_EQ(step(32).shot.width_px, 320);
    EXPECT_EQ(step(32).shot.height_px, 240);
    EXPECT_TRUE(step(32).shot.viewport_only);
    EXPECT_EQ(step(33).shot.width_px, 0);  // the window's size
    EXPECT_FALSE(step(33).shot.viewport_only);  // the whole window by default
    EXPECT_EQ(step(34).action.kind, K::Save);
    EXPECT_EQ(step(34).action.what, "sequence");
    EXPECT_EQ(step(35).action.what, "scenario");
    EXPECT_EQ(step(36).action.what, "model");
    EXPECT_EQ(step(36).action.path, (base / "out.model.json").string());
    EXPECT_EQ(step(37).type, ScriptStep::Type::Expect);
    EXPECT_EQ(step(37).expect.kind, Expectation::Kind::Commands);
    EXPECT_EQ(step(37).expect.a, 4.0);
    EXPECT_EQ(step(38).expect.kind, Expectation::Kind::End);
    EXPECT_EQ(step(38).expect.tol, 0.05);  // the spec's default
    EXPECT_EQ(step(39).expect.tol, 0.5);
    EXPECT_EQ(step(40).expect.kind, Expectation::Kind::Yaw);
    EXPECT_EQ(step(40).expect.tol, 1.0);  // the spec's default
    EXPECT_EQ(step(41).expect.tol, 2.0);
    EXPECT_EQ(step(42).expect.kind, Expectation::Kind::Violation);
    EXPECT_EQ(step(42).expect.code, "keepout");
    EXPECT_EQ(step(43).expect.kind, Expectation::Kind::Clean);
    EXPECT_EQ(step(44).expect.kind, Expectation::Kind::Error);
    // Lines are numbered as written (comments and blank lines count).
    EXPECT_EQ(steps.front().line, 2);
    EXPECT_EQ(steps.back().line, 44);
}

// ---- running -------------------------------------------------------------------

TEST(EditorScript, AllExpectationsHoldingExitsZero) {
    ScriptSite site;
    ASSERT_TRUE(site.ok());
    Session s;
    RecordingHost host;
    // On flat ground a goto ends at its point; a TURN then an ARC of 1 m
    // north from (2, 1) ends at (2, 2) facing north.
    const std::string script = R"(open scenario.json
expect commands 1
expect end 1 0
expect yaw 0
goto 2 1
expect commands 3
expect end 2 1
append TURN heading=90
append ARC length=1
expect end 2 2
expect yaw 90
expect clean
keepout add rock 1.5 2.5 2.5 2.5 2.5 3.5 1.5 3.5
expect clean
edit 5 length=2
expect violation keepout
undo
expect clean
expect end 2 2
screenshot pic.png 64x48 viewport
)";
    const ScriptRun r = run(s, script, &host, site.dir());
    EXPECT_EQ(r.code, 0) << r.messages;
    EXPECT_EQ(r.messages, "");
    ASSERT_EQ(host.shots.size(), 1u);
    EXPECT_EQ(host.shots[0].path, (fs::path(site.dir()) / "pic.png").string());
    EXPECT_EQ(host.shots[0].width_px, 64);
    EXPECT_EQ(host.shots[0].height_px, 48);
    EXPECT_TRUE(host.shots[0].viewport_only);
    EXPECT_EQ(host.steps, 20);  // the window draws after every line
    // The script ends with the last action's rehearsal installed.
    EXPECT_TRUE(s.result_is_current());
    EXPECT_EQ(s.commands().size(), 5u);
}

TEST(EditorScript, AFailedExpectExitsOneWithFileLineExpectedFound) {
    ScriptSite site;
    ASSERT_TRUE(site.ok());
    Session s;
    RecordingHost host;
    ScriptRun r = run(s, "open scenario.json\n\nexpect commands 5\nappend ARC length=1\n", &host, site.dir());
    EXPECT_EQ(r.code, 1);
    EXPECT_EQ(r.messages.rfind("drive.script:3: expected ", 0), 0u) << r.messages;
    EXPECT_NE(r.messages.find("5"), std::string::npos) << r.messages;
    EXPECT_NE(r.messages.find(", found 1"), std::string::npos) << r.messages;
    EXPECT_EQ(s.commands().size(), 1u);  // the script stopped at the failed expect

    Session s2;
    r = run(s2, "open scenario.json\nexpect end 3 0\n", &host, site.dir());
    EXPECT_EQ(r.code, 1);
    EXPECT_EQ(r.messages.rfind("drive.script:2: expected ", 0), 0u) << r.messages;
    EXPECT_NE(r.messages.find(", found (1.000, 0.000)"), std::string::npos) << r.messages;  // ARC length=1 from the origin

    Session s3;
    r = run(s3, "open scenario.json\nexpect yaw 45 5\n", &host, site.dir());
    EXPECT_EQ(r.code, 1);
    EXPECT_EQ(r.messages.rfind("drive.script:2: expected ", 0), 0u) << r.messages;
    EXPECT_NE(r.messages.find("found 0.00"), std::string::npos) << r.messages;

    Session s4;
    r = run(s4, "open scenario.json\nkeepout add rock 0.5 -1 1.5 -1 1.5 1 0.5 1\nexpect clean\n", &host, site.dir());
    EXPECT_EQ(r.code, 1);
    EXPECT_EQ(r.messages.rfind("drive.script:3: expected a clean drive, found ", 0), 0u) << r.messages;
    EXPECT_NE(r.messages.find("keepout"), std::string::npos) << r.messages;

    Session s5;
    r = run(s5, "open scenario.json\nexpect violation keepout\n", &host, site.dir());
    EXPECT_EQ(r.code, 1);
    EXPECT_EQ(r.messages.rfind("drive.script:2: expected ", 0), 0u) << r.messages;
    EXPECT_NE(r.messages.find("found none"), std::string::npos) << r.messages;
}

TEST(EditorScript, AFailedActionExitsOneUnlessExpectErrorFollows) {
    ScriptSite site;
    ASSERT_TRUE(site.ok());
    RecordingHost host;
    {  // Not followed by `expect error`: the message, exit 1, and nothing after it runs.
        Session s;
        const ScriptRun r = run(s, "open scenario.json\nload sequence nowhere.seq\nappend ARC length=1\n", &host, site.dir());
        EXPECT_EQ(r.code, 1);
        EXPECT_EQ(r.messages.rfind("drive.script:2: ", 0), 0u) << r.messages;
        EXPECT_NE(r.messages.find("nowhere.seq"), std::string::npos) << r.messages;
        EXPECT_EQ(s.commands().size(), 1u);
    }
    {  // Followed by it: the session goes on, with what it had.
        Session s;
        site.write("broken.seq", "ARC length=1\nARC radius=2\n");
        const ScriptRun r = run(s,
                          "open scenario.json\n"
                          "load sequence broken.seq\n"
                          "expect error\n"
                          "delete 7\n"
                          "expect error\n"
                          "undo\n"
                          "expect error\n"
                          "append ARC length=1\n"
                          "expect commands 2\n"
                          "expect end 2 0\n",
                          &host, site.dir());
        EXPECT_EQ(r.code, 0) << r.messages;
        EXPECT_NE(r.messages.find("broken.seq:2:"), std::string::npos) << r.messages;  // still printed
        EXPECT_EQ(s.commands().size(), 2u);
    }
    {  // A failed open of a first scenario: nothing is open, and the next action says so.
        Session s;
        const ScriptRun r = run(s, "open missing.json\nexpect error\nappend ARC length=1\n", &host, site.dir());
        EXPECT_EQ(r.code, 1);
        EXPECT_NE(r.messages.find("missing.json"), std::string::npos) << r.messages;
        EXPECT_NE(r.messages.find("drive.script:3: "), std::string::npos) << r.messages;
    }
}

TEST(EditorScript, ExpectErrorAfterAnActionThatSucceededExitsOne) {
    ScriptSite site;
    ASSERT_TRUE(site.ok());
    RecordingHost host;
    Session s;
    ScriptRun r = run(s, "open scenario.json\nappend ARC length=1\nexpect error\nappend ARC length=1\n", &host, site.dir());
    EXPECT_EQ(r.code, 1);
    EXPECT_EQ(r.messages.rfind("drive.script:3: expected an error", 0), 0u) << r.messages;
    EXPECT_EQ(s.commands().size(), 2u);  // stopped there
    // As the first line there is no action to have failed.
    Session s2;
    r = run(s2, "expect error\n", &host, site.dir());
    EXPECT_EQ(r.code, 1);
    EXPECT_EQ(r.messages.rfind("drive.script:1: expected an error", 0), 0u) << r.messages;
}

TEST(EditorScript, ScreenshotsGoToTheHostAndTheirFailureIsAFailedAction) {
    ScriptSite site;
    ASSERT_TRUE(site.ok());
    RecordingHost host;
    host.reply = "cannot write pic.png: no space left";
    Session s;
    ScriptRun r = run(s, "open scenario.json\nscreenshot pic.png\nexpect error\nscreenshot pic.png window\n", &host, site.dir());
    EXPECT_EQ(r.code, 1);
    ASSERT_EQ(host.shots.size(), 2u);
    EXPECT_FALSE(host.shots[1].viewport_only);
    EXPECT_NE(r.messages.find("drive.script:4: cannot write pic.png"), std::string::npos) << r.messages;
    // Without a renderer a screenshot fails, saying so.
    Session s2;
    r = run(s2, "open scenario.json\nscreenshot pic.png\n", nullptr, site.dir());
    EXPECT_EQ(r.code, 1);
    EXPECT_NE(r.messages.find("drive.script:2: "), std::string::npos) << r.messages;
}

TEST(EditorScript, CheckExpectationReadsTheCurrentRehearsal) {
    ScriptSite site;
    ASSERT_TRUE(site.ok());
    Session s;
    Expectation e;
    e.kind = Expectation::Kind::End;
    e.a = 1.0;
    e.tol = 0.05;
    // No scenario open: a sentence, not a crash.
    EXPECT_NE(check_expectation(s, e), "");
    Action open;
    open.kind = K::Open;
    open.path = site.dir() + "/scenario.json";
    ASSERT_TRUE(s.apply(open).ok);
    s.wait();
    EXPECT_EQ(check_expectation(s, e), "");
    e.a = 1.1;  // 10 cm off, twice the tolerance
    const std::string m = check_expectation(s, e);
    EXPECT_EQ(m.rfind("expected ", 0), 0u) << m;
    EXPECT_NE(m.find(", found "), std::string::npos) << m;
    e.tol = 0.11;
    EXPECT_EQ(check_expectation(s, e), "");
    Expectation yaw;
    yaw.kind = Expectation::Kind::Yaw;
    yaw.a = 359.5;  // the same heading as 0 within 1 degree, written the other way round
    yaw.tol = 1.0;
    EXPECT_EQ(check_expectation(s, yaw), "");
}

// The editor judges the scenario's keep-in corridor and goal as check does
// (the validation panel lists them; `expect violation keepin|goal` reads
// them); `expect clean` stays about the rehearsal's events (the spec).
// Geometry: the lane is |y| <= 1 from x = -1 to 5, the goal (2, 0) within
// 0.5 m. ARC length=2 ends at (2, 0): inside and on the goal. A further
// ARC length=3 radius=2 turns 86 deg left about (2, 2): it crosses y = 1
// where it has turned 60 deg (after 2.09 m, at x = 2 + 2 sin 60 = 3.73) and
// ends at (2 + 2 sin 1.5, 2 - 2 cos 1.5) = (3.99, 1.86), 2.73 m from the goal.
TEST(EditorScript, TheKeepInCorridorAndTheGoalAreJudgedAsCheckJudgesThem) {
    ScriptSite site;
    ASSERT_TRUE(site.ok());
    site.write("lane.geojson", test_scenes::kLaneGeojson);
    site.write("drive.seq", "ARC length=2\n");
    site.write("goal.json", R"({"terrain": "plane.dem.json", "rover": "mer", "sequence": "drive.seq",)"
                            R"( "keepin": "lane.geojson", "goal": {"x": 2.0, "y": 0.0, "tolerance_m": 0.5},)"
                            R"( "start": {"x": 0, "y": 0, "yaw_deg": 0}})");
    Session s;
    ScriptRun r = run(s, "open goal.json\nexpect clean\n", nullptr, site.dir());
    ASSERT_EQ(r.code, 0) << r.messages;
    EXPECT_TRUE(s.result()->rule_violations.empty());
    r = run(s, "expect violation goal\n", nullptr, site.dir());
    EXPECT_EQ(r.code, 1);
    EXPECT_NE(r.messages.find("found none"), std::string::npos) << r.messages;

    r = run(s, "append ARC length=3 radius=2\nexpect violation keepin\nexpect violation goal\nexpect clean\n", nullptr,
            site.dir());
    EXPECT_EQ(r.code, 0) << r.messages;
    std::vector<std::string> codes;
    for (const RuleViolation& v : s.result()->rule_violations) codes.push_back(v.code);
    EXPECT_EQ(codes, (std::vector<std::string>{"keepin", "goal"}));
    const RuleViolation& out = s.result()->rule_violations.front();
    EXPECT_EQ(out.command, 1) << "the second command leaves the lane";
    EXPECT_NEAR(out.state.pose.y_m, 1.0, 0.02) << "where the centre crosses the lane's edge";
    EXPECT_NEAR(out.state.pose.x_m, 2.0 + 2.0 * std::sin(kPi / 3.0), 0.02);
    EXPECT_NEAR(s.result()->rule_violations.back().value, std::hypot(2.0 * std::sin(1.5), 2.0 - 2.0 * std::cos(1.5)), 0.02)
        << "the end's distance to the goal";
}

// A bad `edit` value (a bad number, a key twice, two kinds' keys) is a
// failed action when its line runs, with append's clear message, and
// `expect error` catches it (the spec's "a bad value"); only the line's
// structure (N, key=value pairs) is checked before the script runs.
TEST(EditorScript, ABadEditValueIsAFailedActionThatExpectErrorCatches) {
    for (const std::string line : {"edit 3 heading=10 by=5", "edit 1 length=2 length=3", "edit 2 radius=0",
                                   "edit 2 length=abc", "edit 2 length=1e9", "edit 2 length=2 heading=5", "edit 2 speed=2"}) {
        const Loaded<std::vector<ScriptStep>> r = parse_script(line + "\n", "t.script", "/base");
        EXPECT_TRUE(r.ok()) << line << "\n" << errors_of(r);
    }
    for (const std::string line : {"edit", "edit x length=2", "edit 1", "edit 1 length"}) {
        const Loaded<std::vector<ScriptStep>> r = parse_script(line + "\n", "t.script", "/base");
        EXPECT_FALSE(r.ok()) << line << ": the line's structure is still checked up front";
    }
    ScriptSite site;
    ASSERT_TRUE(site.ok());
    RecordingHost host;
    {
        Session s;
        const ScriptRun r = run(s,
                                "open scenario.json\n"
                                "edit 1 length=abc\nexpect error\n"
                                "edit 1 length=2 length=3\nexpect error\n"
                                "edit 1 length=2 by=5\nexpect error\n"
                                "edit 1 length=3\n"
                                "expect end 3 0\n",
                                &host, site.dir());
        EXPECT_EQ(r.code, 0) << r.messages;
        EXPECT_NE(r.messages.find("drive.script:2: "), std::string::npos) << r.messages;
        EXPECT_NE(r.messages.find("given twice"), std::string::npos) << r.messages;
    }
    {  // Not caught: exit 1 at the line, nothing after it runs.
        Session s;
        const ScriptRun r = run(s, "open scenario.json\nedit 1 length=abc\nappend ARC length=1\n", &host, site.dir());
        EXPECT_EQ(r.code, 1);
        EXPECT_EQ(r.messages.rfind("drive.script:2: ", 0), 0u) << r.messages;
        EXPECT_EQ(s.commands().size(), 1u);
    }
    // What append takes, edit takes; radius=inf|none|straight drive the ARC straight.
    for (const std::string line : {"edit 2 length=3 radius=-8", "edit 1 by=-30", "edit 1 HEADING=90", "edit 2 radius=straight",
                                   "edit 2 radius=inf", "edit 2 radius=none"}) {
        const Loaded<std::vector<ScriptStep>> r = parse_script(line + "\n", "t.script", "/base");
        EXPECT_TRUE(r.ok()) << line << "\n" << errors_of(r);
    }
}
