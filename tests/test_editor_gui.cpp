// The window's panels as a user's mouse and keys drive them: ImGui input
// (mouse position, buttons, keys) fed to EditorGui::frame in an OSMesa
// context, and the session checked afterwards -- a click with the Goto tool
// appends the TURN and ARC that reach the clicked point, Ctrl+Z undoes it,
// dragging a keep-out vertex moves it in one undo step, and a wheel turn
// zooms. The same frame code draws the window and the headless editor.
#include "app/editor/gui.hpp"
#include "app/editor/session.hpp"
#include "render/offscreen.hpp"

#include <gtest/gtest.h>
#include <imgui.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <unistd.h>

namespace fs = std::filesystem;
using namespace traverse;
using namespace traverse::editor;

namespace {

constexpr int kW = 1280, kH = 720;

// The tests never write the user's config (the editor keeps its recent files
// in $XDG_CONFIG_HOME/traverse): before any test runs, this process and the
// programs it starts get a config folder of their own, removed at exit.
struct OwnConfigHome {
    fs::path dir = fs::temp_directory_path() / ("traverse_tests_config_" + std::to_string(::getpid()));
    OwnConfigHome() {
        std::error_code ec;
        fs::create_directories(dir, ec);
        ::setenv("XDG_CONFIG_HOME", dir.c_str(), 1);
    }
    ~OwnConfigHome() {
        std::error_code ec;
        fs::remove_all(dir, ec);
    }
};
const OwnConfigHome kOwnConfigHome;

class EditorGuiInput : public ::testing::Test {
protected:
    void SetUp() override {
        dir_ = fs::temp_directory_path() / ("traverse_gui_" + std::to_string(::getpid()) + "_" +
                                            ::testing::UnitTest::GetInstance()->current_test_info()->name());
        fs::create_directories(dir_);
        std::ofstream(dir_ / "flat.obj") << "v -20 -20 0\nv 20 -20 0\nv 20 20 0\nv -20 20 0\nf 1 2 3\nf 1 3 4\n";
        std::ofstream(dir_ / "drive.seq") << "ARC length=2\n";
        std::ofstream(dir_ / "scenario.json") << R"({"terrain": "flat.obj", "rover": "mer",
            "start": {"x": 0, "y": 0, "yaw_deg": 0}, "sequence": "drive.seq"})";
        std::string err;
        ctx_ = OffscreenContext::create(64, 64, &err);
        ASSERT_TRUE(ctx_) << err;
        ImGui::CreateContext();
        ASSERT_TRUE(gui_.init(&err)) << err;
        Action open;
        open.kind = Action::Kind::Open;
        open.path = (dir_ / "scenario.json").string();
        ASSERT_TRUE(session_.apply(open).ok);
        // A fixed top-down camera: site (x, y) maps to a known viewport pixel.
        Action cam;
        cam.kind = Action::Kind::Camera;
        cam.eye_m = Vec3(2, -0.01, 20);
        cam.target_m = Vec3(2, 0, 0);
        cam.value = 40;
        ASSERT_TRUE(session_.apply(cam).ok);
        session_.wait();
        frame();
        frame();
    }
    void TearDown() override {
        session_.wait();
        gui_.shutdown();
        ImGui::DestroyContext();
        ctx_.reset();
        fs::remove_all(dir_);
    }
    void frame() {
        gui_.frame(session_, kW, kH, 1.0 / 30.0, nullptr);
        ImGuiIO& io = ImGui::GetIO();
        io.MouseWheel = 0.0f;
    }
    // The screen position of a site point on the ground, from the viewport's camera as last drawn.
    ImVec2 screen_of(const Vec2& p_m) {
        const GuiState& u = gui_.state();
        const Vec3 site(p_m.x(), p_m.y(), 0.0);
        const auto n = project_ndc(u.viewport_camera, u.viewport_w / u.viewport_h, (site - u.viewport_origin_m).cast<float>());
        EXPECT_TRUE(n.has_value());
        if (!n) return ImVec2(0, 0);
        return ImVec2(u.viewport_x + (n->x() * 0.5f + 0.5f) * u.viewport_w, u.viewport_y + (0.5f - n->y() * 0.5f) * u.viewport_h);
    }
    void click(ImVec2 at) {
        ImGuiIO& io = ImGui::GetIO();
        io.MousePos = at;
        frame();
        io.MouseDown[0] = true;
        frame();
        io.MouseDown[0] = false;
        frame();
    }
    fs::path dir_;
    std::unique_ptr<OffscreenContext> ctx_;
    EditorGui gui_;
    Session session_;
};

}  // namespace

TEST_F(EditorGuiInput, AClickWithTheGotoToolDrivesThereAndCtrlZUndoesIt) {
    gui_.state().tool = GuiState::Tool::Goto;
    ImGuiIO& io = ImGui::GetIO();
    // Find the pixel over site (5, 3) by hovering, then click it.
    const ImVec2 at = screen_of(Vec2(5, 3));
    io.MousePos = at;
    frame();
    ASSERT_TRUE(gui_.state().hover_m.has_value());
    const Vec2 clicked = gui_.state().hover_m->head<2>();
    click(at);
    session_.wait();
    ASSERT_EQ(session_.commands().size(), 3u) << "the TURN and the ARC were appended";
    const Sample& end = session_.current()->samples.back();
    EXPECT_NEAR(end.state.pose.x_m, clicked.x(), 0.05);
    EXPECT_NEAR(end.state.pose.y_m, clicked.y(), 0.05);
    // Ctrl+Z: back to the one command.
    io.KeyCtrl = true;
    io.KeysDown[int('Z')] = true;
    frame();
    io.KeysDown[int('Z')] = false;
    io.KeyCtrl = false;
    frame();
    session_.wait();
    EXPECT_EQ(session_.commands().size(), 1u);
}

TEST_F(EditorGuiInput, DraggingAKeepOutVertexMovesItInOneUndoStep) {
    Action add;
    add.kind = Action::Kind::KeepoutAdd;
    add.name = "rock";
    add.points = {Vec2(4, 2), Vec2(5, 2), Vec2(5, 3), Vec2(4, 3)};
    ASSERT_TRUE(session_.apply(add).ok);
    frame();
    const size_t undo_before = session_.undo_depth();
    gui_.state().tool = GuiState::Tool::KeepOut;
    frame();  // the tool's own toolbar row moves the view down a line
    const ImVec2 from = screen_of(Vec2(4, 2)), to = screen_of(Vec2(4.5, 0.5));
    ImGuiIO& io = ImGui::GetIO();
    io.MousePos = from;
    frame();
    io.MouseDown[0] = true;
    frame();
    for (int k = 1; k <= 8; ++k) {  // the drag, in steps
        io.MousePos = ImVec2(from.x + (to.x - from.x) * k / 8, from.y + (to.y - from.y) * k / 8);
        frame();
    }
    io.MouseDown[0] = false;
    frame();
    const Zone& z = session_.document().keepout.front();
    EXPECT_NEAR(z.parts[0].outer[0].x(), 4.5, 0.15);
    EXPECT_NEAR(z.parts[0].outer[0].y(), 0.5, 0.15);
    EXPECT_EQ(z.parts[0].outer[1], Vec2(5, 2)) << "only the dragged vertex moved";
    EXPECT_EQ(session_.undo_depth(), undo_before + 1) << "the whole drag is one undo step";
}

TEST_F(EditorGuiInput, TheWheelZoomsTowardsTheTarget) {
    const CameraState before = session_.camera();
    ImGuiIO& io = ImGui::GetIO();
    io.MousePos = ImVec2(kW / 2.0f, kH / 3.0f);
    frame();
    io.MouseWheel = 2.0f;
    frame();
    const CameraState after = session_.camera();
    EXPECT_LT((after.eye_m - after.target_m).norm(), 0.8 * (before.eye_m - before.target_m).norm());
}

TEST_F(EditorGuiInput, ALeftDragInNavigateOrbitsAboutTheTargetAtTheSameDistance) {
    const CameraState before = session_.camera();
    ImGuiIO& io = ImGui::GetIO();
    const ImVec2 at = screen_of(Vec2(2, 0));
    io.MousePos = at;
    frame();
    io.MouseDown[0] = true;
    frame();
    for (int k = 1; k <= 10; ++k) {
        io.MousePos = ImVec2(at.x + 12.0f * k, at.y - 6.0f * k);  // right and up: round, and lower
        frame();
    }
    io.MouseDown[0] = false;
    frame();
    const CameraState after = session_.camera();
    ASSERT_EQ(after.view, ViewKind::Explicit);
    EXPECT_NEAR((after.target_m - before.target_m).norm(), 0.0, 1e-9) << "an orbit keeps the target";
    EXPECT_NEAR((after.eye_m - after.target_m).norm(), (before.eye_m - before.target_m).norm(), 1e-3);  // float camera
    EXPECT_GT((after.eye_m - before.eye_m).norm(), 1.0) << "the eye moved round the target";
}

// The tests' recent-files list goes to a config folder of their own, never
// the user's ~/.config (XDG_CONFIG_HOME points elsewhere for every test).
TEST(EditorGuiConfig, TheTestsWriteTheirRecentFilesOutsideTheUsersConfig) {
    const char* xdg = std::getenv("XDG_CONFIG_HOME");
    ASSERT_NE(xdg, nullptr) << "the tests would use $HOME/.config";
    const fs::path config = xdg;
    if (const char* home = std::getenv("HOME")) {
        EXPECT_NE(fs::weakly_canonical(config), fs::weakly_canonical(fs::path(home) / ".config"));
    }
    EXPECT_EQ(config.string().rfind(fs::temp_directory_path().string(), 0), 0u) << config;
    EditorGui gui;
    const std::string opened = (fs::temp_directory_path() / "traverse_recent_probe.json").string();
    gui.remember_recent(opened);
    std::ifstream in(config / "traverse" / "editor-recent.txt");
    std::string first;
    ASSERT_TRUE(std::getline(in, first)) << "written under XDG_CONFIG_HOME";
    EXPECT_EQ(first, opened);
}

// A Save button with no path typed saves to the file the session opened for
// it (the scenario's sequence), says where in the log, and writes nothing in
// the working directory; a kind the session opened no file for asks for a path.
TEST_F(EditorGuiInput, SaveWithNoPathTypedWritesTheOpenedFileNotTheWorkingDirectory) {
    EXPECT_TRUE(gui_.state().save_path.empty()) << "no made-up name in the working directory";
    const bool edited_was_there = fs::exists("edited.seq");
    Action add;
    add.kind = Action::Kind::Append;
    add.command = arc_command(3.0);
    ASSERT_TRUE(session_.apply(add).ok);
    EXPECT_TRUE(session_.unsaved());
    save_to_default(gui_, session_, "sequence");
    std::ifstream in(dir_ / "drive.seq");
    std::stringstream text;
    text << in.rdbuf();
    EXPECT_EQ(text.str(), "ARC length=2\nARC length=3\n");
    EXPECT_FALSE(session_.unsaved());
    ASSERT_FALSE(session_.log().empty());
    EXPECT_NE(session_.log().back().text.find("saved sequence "), std::string::npos) << session_.log().back().text;
    EXPECT_NE(session_.log().back().text.find("drive.seq"), std::string::npos) << session_.log().back().text;
    EXPECT_EQ(fs::exists("edited.seq"), edited_was_there);
    save_to_default(gui_, session_, "model");
    EXPECT_NE(gui_.state().status.find("type a path"), std::string::npos) << gui_.state().status;
    EXPECT_FALSE(fs::exists("edited.model.json") && !edited_was_there);
    EXPECT_NE(window_title(session_).find("scenario.json"), std::string::npos);
    EXPECT_EQ(window_title(session_).find('*'), std::string::npos);
    session_.apply(add);
    EXPECT_NE(window_title(session_).find(" *"), std::string::npos) << "unsaved edits show in the title";
}
