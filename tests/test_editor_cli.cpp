// traverse-editor as a user meets it: scripted sessions run headless (a drive
// built from nothing by clicks, edited, a keep-out vertex moved until the
// drive violates it), checked by the session's expects, by the files saved
// and by the screenshots' pixels; the exit codes and messages of the script
// spec; and the windowed editor under Xvfb running a script in its window.
#include "cli_run.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <stb_image.h>

#include <chrono>
#include <csignal>
#include <cmath>
#include <thread>

namespace fs = std::filesystem;
using traverse::testing_cli::CliRun;
using traverse::testing_cli::ScratchDir;
using traverse::testing_cli::slurp;

namespace {

CliRun editor(const std::string& args, const std::string& env = "") {
    return traverse::testing_cli::run_program(TRAVERSE_EDITOR_BINARY, args, env);
}

struct Picture {
    int w = 0, h = 0;
    std::vector<unsigned char> rgb;
    bool ok() const { return w > 0; }
    const unsigned char* at(int x, int y) const { return &rgb[(size_t(y) * w + x) * 3]; }
};

Picture load(const std::string& path) {
    Picture p;
    int ch = 0;
    unsigned char* d = stbi_load(path.c_str(), &p.w, &p.h, &ch, 3);
    if (!d) return {};
    p.rgb.assign(d, d + size_t(p.w) * p.h * 3);
    stbi_image_free(d);
    return p;
}

// Pixels of the centre path's blue (palette::kCentrePath 0.10, 0.35, 1.00) in a rectangle.
int blue_pixels(const Picture& p, int x0, int y0, int x1, int y1) {
    int n = 0;
    for (int y = std::max(0, y0); y < std::min(p.h, y1); ++y)
        for (int x = std::max(0, x0); x < std::min(p.w, x1); ++x) {
            const unsigned char* c = p.at(x, y);
            if (c[2] > 190 && c[0] < 90 && c[1] > 50 && c[1] < 140) ++n;
        }
    return n;
}

// Strong red (keep-out outlines, stop and violation marks and labels).
int red_pixels(const Picture& p) {
    int n = 0;
    for (int y = 0; y < p.h; ++y)
        for (int x = 0; x < p.w; ++x) {
            const unsigned char* c = p.at(x, y);
            if (c[0] > 190 && c[1] < 70 && c[2] < 70) ++n;
        }
    return n;
}

int distinct_colours(const Picture& p) {
    std::vector<char> seen(1 << 15, 0);
    int n = 0;
    for (size_t i = 0; i + 2 < p.rgb.size(); i += 3) {
        const int key = ((p.rgb[i] >> 3) << 10) | ((p.rgb[i + 1] >> 3) << 5) | (p.rgb[i + 2] >> 3);
        if (!seen[key]) seen[key] = 1, ++n;
    }
    return n;
}

class EditorCli : public ::testing::Test {
protected:
    EditorCli() : dir_("traverse_editor") {}
    void SetUp() override {
        // A flat 40 m square (two triangles), the MER model, a start at the origin heading east.
        dir_.write("flat.obj", "v -20 -20 0\nv 20 -20 0\nv 20 20 0\nv -20 20 0\nf 1 2 3\nf 1 3 4\n");
        dir_.write("drive.seq", "ARC length=1\n");
        dir_.write("scenario.json", R"({"terrain": "flat.obj", "rover": "mer", "start": {"x": 0, "y": 0, "yaw_deg": 0},
                                       "sequence": "drive.seq"})");
    }
    std::string p(const std::string& name) const { return dir_.p(name); }
    CliRun script(const std::string& text, const std::string& extra = "") {
        dir_.write("s.txt", text);
        return editor("--headless --script " + p("s.txt") + " " + p("scenario.json") + " " + extra);
    }
    ScratchDir dir_;
};

// The top-down camera these tests use: 25 m above the origin, 40 degrees, so
// site (x, y) is at pixel (W/2 + x * s, H/2 - y * s) with s = H / (2 * 25 tan 20deg).
constexpr const char* kCamera = "camera 0 -0.01 25 0 0 0 40\n";
int px(double x_m, int W, int H) { return int(std::lround(W / 2.0 + x_m * H / (2 * 25 * std::tan(20 * M_PI / 180)))); }
int py(double y_m, int /*W*/, int H) { return int(std::lround(H / 2.0 - y_m * H / (2 * 25 * std::tan(20 * M_PI / 180)))); }

}  // namespace

TEST_F(EditorCli, ADriveBuiltByClicksEndsWhereClickedAndThePictureFollowsAnEdit) {
    const CliRun r = script(std::string("text \"\"\nexpect commands 0\n") +
                            "goto 4 0\n"      // east 4 m: TURN heading=0 + ARC 4
                            "goto 4 5\n"      // then north 5 m
                            "expect commands 4\n"
                            "expect end 4 5 0.05\n"
                            "expect yaw 90 1\n" +
                            kCamera + "screenshot a.png 640x360 viewport\n"
                            "edit 4 length=2\n"
                            "expect end 4 2 0.05\n"
                            "screenshot b.png 640x360 viewport\n"
                            "screenshot w.png 960x540\n"
                            "save sequence out.seq\n");
    ASSERT_EQ(r.code, 0) << r.output;
    const Picture a = load(p("a.png")), b = load(p("b.png")), w = load(p("w.png"));
    ASSERT_TRUE(a.ok() && b.ok() && w.ok());
    EXPECT_EQ(w.w, 960);
    EXPECT_EQ(w.h, 540);
    // The northward leg along x = 4: from y = 0.5 to 5 in the first picture (the rover covers its
    // last metre), to 2 in the second.
    const int x0 = px(4, 640, 360) - 6, x1 = px(4, 640, 360) + 7;
    const int top_a = blue_pixels(a, x0, py(4.0, 640, 360), x1, py(3.0, 640, 360));
    const int top_b = blue_pixels(b, x0, py(4.0, 640, 360), x1, py(3.0, 640, 360));
    const int low_b = blue_pixels(b, x0, py(1.8, 640, 360), x1, py(0.6, 640, 360));
    EXPECT_GE(top_a, 12) << "the path's second leg is drawn where it was driven";
    EXPECT_LT(top_b, top_a / 5) << "after the edit the leg stops at y = 2";
    EXPECT_GE(low_b, 12);
    // The window: panels around the 3-D view, many colours (not a blank frame).
    EXPECT_GT(distinct_colours(w), 60);
    // What the list holds is what was saved.
    EXPECT_EQ(slurp(p("out.seq")).find("ARC length=2") != std::string::npos, true) << slurp(p("out.seq"));
}

TEST_F(EditorCli, MovingAKeepOutVertexOntoThePathIsAViolationDrawnRed) {
    const CliRun r = script(std::string("text \"ARC length=6\"\n") +
                            "keepout add rock 3 2 4 2 4 3 3 3\n"  // a square beside the path (y = 0)
                            "expect clean\n" +
                            kCamera + "screenshot clean.png 640x360 viewport\n"
                            "keepout move rock 1 3 -0.5\n"        // drag a corner across the path
                            "keepout move rock 2 4 -0.5\n"
                            "expect violation keepout\n"
                            "screenshot bad.png 640x360 viewport\n"
                            "undo\nundo\n"
                            "expect clean\n"
                            "redo\nredo\n"
                            "expect violation keepout\n");
    ASSERT_EQ(r.code, 0) << r.output;
    const Picture clean = load(p("clean.png")), bad = load(p("bad.png"));
    ASSERT_TRUE(clean.ok() && bad.ok());
    // The zone's outline is red in both; the stop mark and its tag add red in the second.
    EXPECT_GT(red_pixels(clean), 50);
    EXPECT_GT(red_pixels(bad), red_pixels(clean) + 100);
    // The drive stops at the zone: no path east of it.
    const int east = blue_pixels(bad, px(4.6, 640, 360), py(0.4, 640, 360), px(5.8, 640, 360), py(-0.4, 640, 360));
    EXPECT_EQ(east, 0);
}

TEST_F(EditorCli, BrokenFilesAreMessagesAndTheSessionGoesOn) {
    dir_.write("bad_model.json", R"({"effects": [{"effect": "no_such_effect"}]})");
    dir_.write("bad.csv", "time_s,command,progress,x,y,z\n0,0,0,0,0,0\nthis,is,not,a,row,\n");
    const CliRun r = script("load model missing.json\nexpect error\n"
                            "load model bad_model.json\nexpect error\n"
                            "load telemetry bad.csv\nexpect error\n"
                            "load sequence nowhere.seq\nexpect error\n"
                            "edit 9 length=2\nexpect error\n"
                            "append ARC length=2\n"
                            "expect commands 2\n"
                            "expect end 3 0 0.05\n");
    ASSERT_EQ(r.code, 0) << r.output;
    // Each failure was printed with the file it came from.
    EXPECT_NE(r.output.find("missing.json"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("bad_model.json"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("bad.csv"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("nowhere.seq"), std::string::npos) << r.output;
}

TEST_F(EditorCli, ExitCodesAndMessagesFollowTheScriptSpec) {
    // Bad syntax: exit 2 with FILE:LINE:COL, before anything runs (no picture).
    CliRun r = script("append ARC length=1\nscreenshot early.png 64x64\n   bogus 1 2\n");
    EXPECT_EQ(r.code, 2) << r.output;
    EXPECT_NE(r.output.find("s.txt:3:4:"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("bogus"), std::string::npos);
    EXPECT_FALSE(fs::exists(p("early.png")));
    r = script("goto 1 x\n");
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.output.find("s.txt:1:8:"), std::string::npos) << r.output;
    r = script("text \"ARC length=1\n");
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.output.find("s.txt:1:6:"), std::string::npos) << r.output;
    // Impossible expectations are bad syntax, found before anything runs.
    for (const char* bad : {"expect end 0 0 -1\n", "expect commands -1\n", "expect yaw 0 -2\n", "expect rms -0.1\n"}) {
        r = script(bad);
        EXPECT_EQ(r.code, 2) << bad << r.output;
        EXPECT_NE(r.output.find("cannot be negative"), std::string::npos) << r.output;
    }
    // A violation code no event or rule has: the failure names the slip.
    r = script("expect violation keepoot\n");
    EXPECT_EQ(r.code, 1) << r.output;
    EXPECT_NE(r.output.find("did you mean 'keepout'?"), std::string::npos) << r.output;
    // traverse check's rule codes read the events they judge: off the map's
    // edge is a "terrain" violation and a stop; a clean drive has neither.
    r = script("text \"ARC length=500\"\nexpect violation terrain\nexpect violation stopped\n");
    EXPECT_EQ(r.code, 0) << r.output;
    r = script("text \"ARC length=1\"\nexpect violation stopped\n");
    EXPECT_EQ(r.code, 1) << r.output;
    EXPECT_EQ(r.output.find("is no event's or rule's code"), std::string::npos) << r.output;
    // A failed expect: exit 1, "FILE:LINE: expected ..., found ...".
    r = script("append ARC length=1\nexpect commands 5\n");
    EXPECT_EQ(r.code, 1);
    EXPECT_NE(r.output.find("s.txt:2: expected 5 commands, found 2"), std::string::npos) << r.output;
    // A failed action without `expect error` stops the script with exit 1.
    r = script("load telemetry missing.csv\nexpect commands 1\n");
    EXPECT_EQ(r.code, 1);
    EXPECT_NE(r.output.find("s.txt:1:"), std::string::npos) << r.output;
    // A SCENARIO argument that does not open is bad input (exit 2), as for traverse's verbs.
    dir_.write("s2.txt", "append ARC length=1\n");
    r = editor("--headless --script " + p("s2.txt") + " " + p("nope.json"));
    EXPECT_EQ(r.code, 2) << r.output;
    EXPECT_NE(r.output.find("nope.json"), std::string::npos) << r.output;
    // `expect error` after an action that worked is a failed expect.
    r = script("append ARC length=1\nexpect error\n");
    EXPECT_EQ(r.code, 1);
    EXPECT_NE(r.output.find("s.txt:2:"), std::string::npos) << r.output;
    // --headless without a script says what it needs.
    r = editor("--headless " + p("scenario.json"));
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.output.find("--script"), std::string::npos) << r.output;
}

TEST_F(EditorCli, ASavedSessionReopensWithItsSequenceZonesModelAndViews) {
    CliRun r = script("text \"ARC length=3\\nTURN by=45\\nARC length=2\"\n"
                      "keepout add pit 8 8 9 8 9 9\n"
                      "effect on odometry_scale scale=0.9\n"
                      "camera 2 -6 4 2 0 0 35\nview save behind\nview top\n"
                      "save session my.session.json\n");
    ASSERT_EQ(r.code, 0) << r.output;
    ASSERT_TRUE(fs::exists(p("my.session.json")));
    ASSERT_TRUE(fs::exists(p("my.scenario.json")));
    ASSERT_TRUE(fs::exists(p("my.seq")));
    // The end pose with the model, from the first session.
    dir_.write("s2.txt", "expect commands 3\n");
    r = editor("--headless --script " + p("s2.txt") + " " + p("my.session.json"));
    EXPECT_EQ(r.code, 0) << r.output;
    // The model came back: with odometry_scale 0.9 the first ARC covers 0.9 of 3 m.
    dir_.write("s3.txt", "text \"ARC length=3\"\nexpect end 2.7 0 0.02\nslip off\nexpect end 3 0 0.02\nview behind\n"
                         "keepout move pit 1 8.5 8\n");
    r = editor("--headless --script " + p("s3.txt") + " " + p("my.session.json"));
    EXPECT_EQ(r.code, 0) << r.output;
}

TEST_F(EditorCli, TheWindowedEditorRunsAScriptUnderXvfbAndClosesCleanly) {
    const std::string xvfb = "/usr/bin/Xvfb";
    ASSERT_TRUE(fs::exists(xvfb)) << "tools/install-deps installs xvfb";
    const int display = 90 + int(::getpid() % 500);
    const pid_t server = fork();
    if (server == 0) {
        const std::string d = ":" + std::to_string(display);
        execl(xvfb.c_str(), "Xvfb", d.c_str(), "-screen", "0", "1280x800x24", "-nolisten", "tcp", (char*)nullptr);
        _exit(127);
    }
    ASSERT_GT(server, 0);
    // Wait for the server's socket.
    const fs::path sock = "/tmp/.X11-unix/X" + std::to_string(display);
    for (int i = 0; i < 100 && !fs::exists(sock); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
    dir_.write("w.txt", std::string("text \"\"\ngoto 3 0\ngoto 3 3\nexpect end 3 3 0.05\n") + kCamera +
                            "screenshot win.png\n");
    const CliRun r = editor("--script " + p("w.txt") + " --size 1024x640 " + p("scenario.json"),
                            "DISPLAY=:" + std::to_string(display));
    kill(server, SIGTERM);
    waitpid(server, nullptr, 0);
    ASSERT_EQ(r.code, 0) << r.output;
    // The screenshot is the window as the X server shows it.
    const Picture w = load(p("win.png"));
    ASSERT_TRUE(w.ok());
    EXPECT_EQ(w.w, 1024);
    EXPECT_EQ(w.h, 640);
    EXPECT_GT(distinct_colours(w), 60);
}

// The model-versus-measurement panel's path on the bundled investigation
// (a crater wall with a hidden downslope slide, README): the diagnosis ranks
// downslope_slide first, and adding and fitting it lowers the RMS position
// error from about a metre to well under a third of it (the hidden effect
// explains most of it; an out-of-catalogue under-steer is left).
// Thousands of rehearsals: run in the Release suite only (tools/test).
TEST_F(EditorCli, DiagnoseRanksTheHiddenEffectAndAddAndFitLowersTheError) {
    const std::string inv = std::string(TRAVERSE_SOURCE_DIR) + "/assets/data/investigations/crater-wall/";
    dir_.write("inv.txt", "load telemetry " + inv + "telemetry.csv\n"
                          "expect rms 2\n"
                          "diagnose\n"
                          "expect candidate downslope_slide\n"
                          "fit downslope_slide\n"
                          "save model fitted.json\n"  // straight after the fit: saves its result
                          "expect rms 0.3\n"
                          "undo\n"
                          "effect off downslope_slide\n"
                          "expect error\n");  // the undo took the fitted effect away again
    const CliRun r = editor("--headless --script " + p("inv.txt") + " " + inv + "scenario.json");
    ASSERT_EQ(r.code, 0) << r.output;
    std::ifstream in(p("fitted.json"));
    const nlohmann::json saved = nlohmann::json::parse(in, nullptr, false);
    ASSERT_TRUE(saved.is_object() && saved.contains("effects") && saved["effects"].is_array());
    ASSERT_EQ(saved["effects"].size(), 1u) << saved.dump();
    EXPECT_EQ(saved["effects"][0].value("effect", ""), "downslope_slide");
    // Fitted: not the catalogue's starting value (0.71, sim/effects.cpp).
    ASSERT_TRUE(saved["effects"][0]["params"].contains("beta"));
    EXPECT_NE(saved["effects"][0]["params"]["beta"].get<double>(), 0.71);
    // The same fit as traverse fit's (one fitting path: the same noise
    // weights), saved as it saves one: the value, its std, the fit block.
    const CliRun cli = traverse::testing_cli::run_traverse("fit " + inv + "scenario.json --telemetry " + inv +
                                                           "telemetry.csv --add downslope_slide --quiet --no-history --out " +
                                                           p("cli.json"));
    ASSERT_EQ(cli.code, 0) << cli.output;
    std::ifstream cin(p("cli.json"));
    const nlohmann::json by_cli = nlohmann::json::parse(cin, nullptr, false);
    ASSERT_TRUE(by_cli.is_object());
    const double beta_e = saved["effects"][0]["params"]["beta"], beta_c = by_cli["effects"][0]["params"]["beta"];
    const double sd_e = saved["effects"][0]["std"]["beta"], sd_c = by_cli["effects"][0]["std"]["beta"];
    EXPECT_NEAR(beta_e, beta_c, 1e-3 * sd_c) << "editor " << beta_e << ", traverse fit " << beta_c;
    EXPECT_NEAR(sd_e, sd_c, 0.01 * sd_c);
    ASSERT_TRUE(saved.contains("fit")) << saved.dump();
    EXPECT_EQ(saved["fit"]["samples"], by_cli["fit"]["samples"]);
}

// What a new user tried: the chase view follows the rover along the
// timeline, zoom brings the path closer, print reports the drive, and the
// inputs that used to pass silently are refused.
TEST_F(EditorCli, ChaseFollowsTheCursorZoomEnlargesAndPrintReports) {
    const CliRun r = script(std::string("text \"ARC length=8\\nTURN by=90\\nARC length=6\"\n") +
                            "view chase\nscrub 0\nscreenshot c0.png 320x200 viewport\n"
                            "scrub 1\nscreenshot c1.png 320x200 viewport\n" + kCamera +
                            "screenshot far.png 320x200 viewport\nzoom 0.5\nscreenshot near.png 320x200 viewport\n"
                            "orbit 30 -10\npan 0.1 0\nprint\n"
                            "keepout add line 0 0 1 1 2 2\nexpect error\n"
                            "effect on wheel_slip\nparam wheel_slip.s_lf 0.3\n");
    ASSERT_EQ(r.code, 0) << r.output;
    const Picture c0 = load(p("c0.png")), c1 = load(p("c1.png")), far = load(p("far.png")), near = load(p("near.png"));
    ASSERT_TRUE(c0.ok() && c1.ok() && far.ok() && near.ok());
    // Behind the rover at the start (heading east) and at the end (heading north): different pictures.
    long diff = 0;
    for (size_t i = 0; i < c0.rgb.size(); ++i) diff += std::abs(int(c0.rgb[i]) - int(c1.rgb[i]));
    EXPECT_GT(double(diff) / c0.rgb.size(), 2.0) << "the chase camera moved with the cursor";
    // Half the distance: the first 3 m of the path cover twice the pixels
    // (12.5 m instead of 25 m above the origin: twice the scale).
    const double s_far = 200 / (2 * 25 * std::tan(20 * M_PI / 180)), s_near = 2 * s_far;
    const int far_px = blue_pixels(far, 160 + int(0.5 * s_far), 100 - 4, 160 + int(3 * s_far), 100 + 5);
    const int near_px = blue_pixels(near, 160 + int(0.5 * s_near), 100 - 4, 160 + int(3 * s_near), 100 + 5);
    EXPECT_GT(far_px, 5);
    EXPECT_GT(near_px, far_px * 3 / 2) << far_px << " blue pixels far, " << near_px << " near";
    // print: the end of the drive, the count, clean.
    EXPECT_NE(r.output.find("3 commands, end x 8.000 y 6.000"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("clean"), std::string::npos);
    // A screenshot that is not a PNG is refused before anything runs.
    EXPECT_EQ(script("screenshot x.jpg\n").code, 2);
}

// Another rover loaded into the session stands at its own height on the same
// ground; undo brings the first back; the saved scenario names the new one.
TEST_F(EditorCli, LoadingARoverReRehearsesWithItAndUndoRestoresTheFirst) {
    const std::string rover = std::string(TRAVERSE_SOURCE_DIR) + "/assets/data/rovers/m2020.rover.json";
    const CliRun r = script("print\nload rover " + rover + "\nprint\nsave scenario m2020.json\nundo\nprint\n"
                            "load rover nowhere.rover.json\nexpect error\n");
    ASSERT_EQ(r.code, 0) << r.output;
    auto z_at = [&](const std::string& line_tag) {
        const size_t at = r.output.find(line_tag);
        if (at == std::string::npos) return std::nan("");
        const size_t z = r.output.find(" z ", at);
        return std::stod(r.output.substr(z + 3));
    };
    const double z_mer = z_at("s.txt:1:"), z_m2020 = z_at("s.txt:3:"), z_back = z_at("s.txt:6:");
    ASSERT_TRUE(std::isfinite(z_mer) && std::isfinite(z_m2020) && std::isfinite(z_back)) << r.output;
    EXPECT_GT(std::abs(z_m2020 - z_mer), 0.05) << "a larger rover stands higher on flat ground";
    EXPECT_EQ(z_back, z_mer);
    EXPECT_NE(slurp(p("m2020.json")).find("m2020.rover.json"), std::string::npos) << slurp(p("m2020.json"));
}

// A record made by traverse export opens in the editor as the scenario it
// checked (the CLI's rehearse takes it too); once an input has changed since,
// the editor still opens it and says which.
TEST_F(EditorCli, AnExportedRecordOpensItsScenarioAndSaysWhatChangedSince) {
    dir_.write("drive.seq", "ARC length=2\nTURN by=30\n");
    const CliRun ex = traverse::testing_cli::run_traverse("export " + p("scenario.json") + " --out " + p("rec.json"));
    ASSERT_EQ(ex.code, 0) << ex.output;
    dir_.write("s.txt", "open rec.json\nexpect commands 2\nexpect end 2 0 0.02\n");
    CliRun r = editor("--headless --script " + p("s.txt"));
    EXPECT_EQ(r.code, 0) << r.output;
    EXPECT_EQ(r.output.find("missing required field"), std::string::npos) << r.output;
    dir_.write("drive.seq", "ARC length=2\nTURN by=35\n");
    r = editor("--headless --script " + p("s.txt"));
    EXPECT_EQ(r.code, 0) << r.output;
    EXPECT_NE(r.output.find("sequence"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("the record no longer describes them"), std::string::npos) << r.output;
}
