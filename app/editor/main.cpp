// traverse-editor [SCENARIO] [--headless] [--script FILE] [--stay] [--size WxH]
//
// The interactive editor, windowed (GLFW) or headless (OSMesa), driven by the
// mouse and keyboard or by a script (../shared/spec/editor-script.md).
//
// One GL context in both modes: an OSMesa 4.5 compatibility-profile context
// draws the whole window (the project's renderer for the 3-D views, ImGui's
// OpenGL2 backend for the panels) into a framebuffer object. Headless, the
// pixels go to PNG files; in a window, to the window through X11 (GLFW makes
// the window without a GL context of its own). Why: the window, the scripts
// and the tests then draw every pixel through the same code, and linking a
// GLX libGL next to libOSMesa would give two GL implementations whose entry
// points clash in one process. The cost: the window draws on the CPU
// (llvmpipe) even where a GPU exists, which is why the viewport uses level of
// detail (gui.hpp).
#include "app/editor/gui.hpp"
#include "app/editor/script.hpp"
#include "app/editor/session.hpp"
#include "assets/json_util.hpp"
#include "assets/trajectory_io.hpp"  // write_text_file_atomic
#include "render/offscreen.hpp"

#include <CLI/CLI.hpp>
#include <GLFW/glfw3.h>
#include <X11/Xlib.h>
#include <X11/Xutil.h>
// GLFW's X11 accessors (glfw3native.h would also want the Xrandr headers).
extern "C" Display* glfwGetX11Display(void);
extern "C" Window glfwGetX11Window(GLFWwindow* window);
#include <imgui.h>
#include <backends/imgui_impl_glfw.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

using namespace traverse;
using namespace traverse::editor;

namespace {

struct Args {
    std::string scenario, script, size = "1280x720";
    bool headless = false, stay = false;
    int width = 1280, height = 720;
};

// The pictures a script asks for, drawn by the editor's own frame code.
class EditorHost : public ScriptHost {
public:
    EditorHost(EditorGui& gui, Session& s, int w, int h) : gui_(gui), s_(s), w_(w), h_(h) {}
    std::string screenshot(const Screenshot& shot) override {
        // Without a size: the window's size, or for the viewport its size on screen (gui.cpp's tiles).
        int w = shot.width_px ? shot.width_px : w_, h = shot.height_px ? shot.height_px : h_;
        if (shot.viewport_only && !shot.width_px) {
            w = int(w_ - std::round(w_ * 0.24f) - std::round(w_ * 0.22f));
            h = int(h_ - std::round(h_ * 0.24f));
        }
        Image img;
        std::string err;
        if (capture && !shot.viewport_only && !shot.width_px) {
            // In a window, the whole window as the screen shows it.
            img = capture();
            if (img.rgba.empty()) return "screenshot " + shot.path + ": the window could not be read back";
        } else if (shot.viewport_only) {
            img = gui_.viewport_image(s_, w, h, &err);
            if (img.rgba.empty()) return "screenshot " + shot.path + ": " + err;
        } else {
            // Two frames: the first lays the panels out at this size.
            gui_.frame(s_, w, h, 0.0, nullptr);
            gui_.frame(s_, w, h, 0.0, &img);
        }
        std::error_code ec;
        const std::filesystem::path parent = std::filesystem::path(shot.path).parent_path();
        if (!parent.empty()) std::filesystem::create_directories(parent, ec);
        // Written beside and renamed over: a failed screenshot leaves the old picture.
        const std::string png = png_data(img);
        const std::string e = png.empty() ? "nothing to write (empty image)" : write_text_file_atomic(shot.path, png);
        if (!e.empty()) return "screenshot " + shot.path + ": " + e;
        s_.info("saved " + shot.path);
        return "";
    }
    void after_step() override {
        if (present) present();
    }
    std::function<void()> present;  // the window draws after each step
    std::function<Image()> capture; // the window's pixels as shown

private:
    EditorGui& gui_;
    Session& s_;
    int w_, h_;
};

// Shows an RGBA frame in an X11 window.
class X11Presenter {
public:
    X11Presenter(Display* d, Window w) : dpy_(d), win_(w) {
        XWindowAttributes at;
        XGetWindowAttributes(dpy_, win_, &at);
        visual_ = at.visual;
        depth_ = at.depth;
        gc_ = XCreateGC(dpy_, win_, 0, nullptr);
    }
    ~X11Presenter() {
        if (image_) {
            image_->data = nullptr;  // ours (pixels_)
            XDestroyImage(image_);
        }
        XFreeGC(dpy_, gc_);
    }
    void show(const Image& img) {
        if (img.width <= 0 || img.height <= 0) return;
        if (!image_ || image_->width != img.width || image_->height != img.height) {
            if (image_) {
                image_->data = nullptr;
                XDestroyImage(image_);
            }
            pixels_.assign(size_t(img.width) * img.height * 4, 0);
            image_ = XCreateImage(dpy_, visual_, unsigned(depth_), ZPixmap, 0, reinterpret_cast<char*>(pixels_.data()),
                                  unsigned(img.width), unsigned(img.height), 32, 0);
        }
        if (!image_) return;
        const size_t n = size_t(img.width) * img.height;
        for (size_t i = 0; i < n; ++i) {  // RGBA -> the visual's 32-bit BGRX (TrueColor, little endian)
            pixels_[4 * i + 0] = img.rgba[4 * i + 2];
            pixels_[4 * i + 1] = img.rgba[4 * i + 1];
            pixels_[4 * i + 2] = img.rgba[4 * i + 0];
            pixels_[4 * i + 3] = 255;
        }
        XPutImage(dpy_, win_, gc_, image_, 0, 0, 0, 0, unsigned(img.width), unsigned(img.height));
        XFlush(dpy_);
    }
    // What the window shows, read back from the X server.
    Image grab(int w, int h) {
        Image out;
        XSync(dpy_, False);
        XImage* x = XGetImage(dpy_, win_, 0, 0, unsigned(w), unsigned(h), AllPlanes, ZPixmap);
        if (!x) return out;
        out.width = w;
        out.height = h;
        out.rgba.resize(size_t(w) * h * 4);
        for (int y = 0; y < h; ++y)
            for (int i = 0; i < w; ++i) {
                const unsigned long p = XGetPixel(x, i, y);
                uint8_t* o = &out.rgba[(size_t(y) * w + i) * 4];
                o[0] = uint8_t((p & x->red_mask) >> __builtin_ctzl(x->red_mask));
                o[1] = uint8_t((p & x->green_mask) >> __builtin_ctzl(x->green_mask));
                o[2] = uint8_t((p & x->blue_mask) >> __builtin_ctzl(x->blue_mask));
                o[3] = 255;
            }
        XDestroyImage(x);
        return out;
    }

private:
    Display* dpy_;
    Window win_;
    Visual* visual_ = nullptr;
    int depth_ = 24;
    GC gc_;
    XImage* image_ = nullptr;
    std::vector<uint8_t> pixels_;
};

std::vector<std::string> g_dropped;

// What a file dropped onto the window is, from its name and content
// (rovers: .urdf or .rover.json; JSON with "effects": a model; other JSON: a scenario or session).
Action action_for_file(const std::string& path) {
    Action a;
    a.kind = Action::Kind::Load;
    a.path = path;
    auto ends = [&](const char* e) { return path.size() >= std::strlen(e) && path.compare(path.size() - std::strlen(e), std::strlen(e), e) == 0; };
    if (ends(".seq")) a.what = "sequence";
    else if (ends(".urdf") || ends(".rover.json")) a.what = "rover";
    else if (ends(".csv")) a.what = "telemetry";
    else if (ends(".geojson")) {
        std::ifstream in(path);
        std::stringstream ss;
        ss << in.rdbuf();
        a.what = ss.str().find("\"material\"") != std::string::npos ? "materials" : "keepout";
    } else if (ends(".json") && !ends(".dem.json")) {
        Loaded<Json> j = read_json_file(path);
        if (j.ok() && j.value->is_object() && j.value->contains("effects")) a.what = "model";
        else a.kind = Action::Kind::Open;
    } else {
        a.what = "terrain";
    }
    return a;
}

int run(const Args& a) {
    // The script first: a typo stops it before anything opens (exit 2).
    std::vector<ScriptStep> steps;
    if (!a.script.empty()) {
        Loaded<std::string> text = read_text_file(a.script);
        if (!text.ok()) {
            for (const Diagnostic& d : text.errors) std::fprintf(stderr, "%s\n", format(d).c_str());
            return 2;
        }
        const std::string base = std::filesystem::path(a.script).parent_path().string();
        Loaded<std::vector<ScriptStep>> p = parse_script(*text.value, a.script, base);
        if (!p.ok()) {
            for (const Diagnostic& d : p.errors) std::fprintf(stderr, "%s\n", format(d).c_str());
            return 2;
        }
        steps = std::move(*p.value);
    } else if (a.headless) {
        std::fprintf(stderr, "traverse-editor: --headless needs --script FILE (the actions to run; see the README)\n");
        return 2;
    }

    GLFWwindow* window = nullptr;
    if (!a.headless) {
        if (!glfwInit()) {
            std::fprintf(stderr, "traverse-editor: cannot open a window (no display? DISPLAY=%s); run with --headless "
                                 "--script FILE, or under Xvfb\n",
                         std::getenv("DISPLAY") ? std::getenv("DISPLAY") : "");
            return 2;
        }
        glfwWindowHint(GLFW_CLIENT_API, GLFW_NO_API);
        window = glfwCreateWindow(a.width, a.height, "Traverse editor", nullptr, nullptr);
        if (!window) {
            std::fprintf(stderr, "traverse-editor: the window could not be created; try --headless\n");
            glfwTerminate();
            return 2;
        }
    }
    std::string err;
    std::unique_ptr<OffscreenContext> ctx = OffscreenContext::create(64, 64, &err);
    if (!ctx) {
        std::fprintf(stderr, "traverse-editor: no OpenGL context: %s\n", err.c_str());
        return 2;
    }
    int code = 0;
    {
        Session session;
        EditorGui gui;
        ImGui::CreateContext();
        if (window) ImGui_ImplGlfw_InitForOther(window, true);
        if (!gui.init(&err)) {
            std::fprintf(stderr, "traverse-editor: %s\n", err.c_str());
            return 2;
        }
        EditorHost host(gui, session, a.width, a.height);
        if (!a.scenario.empty()) {
            Action open;
            open.kind = Action::Kind::Open;
            open.path = a.scenario;
            const ActionResult r = session.apply(open);
            if (!r.ok) {
                std::fprintf(stderr, "%s\n", r.message.c_str());
                if (a.headless) code = 2;  // bad input: a script cannot run on a scenario that did not open
            } else {
                gui.remember_recent(a.scenario);
            }
        }
        std::unique_ptr<X11Presenter> presenter;
        Image frame_image;
        auto last = std::chrono::steady_clock::now();
        auto draw_window = [&] {
            const auto now = std::chrono::steady_clock::now();
            const double dt = std::chrono::duration<double>(now - last).count();
            last = now;
            int w = 0, h = 0;
            glfwGetWindowSize(window, &w, &h);
            if (w <= 0 || h <= 0) return;
            ImGui_ImplGlfw_NewFrame();
            gui.frame(session, w, h, dt, &frame_image);
            presenter->show(frame_image);
        };
        if (window) {
            presenter = std::make_unique<X11Presenter>(glfwGetX11Display(), glfwGetX11Window(window));
            glfwSetDropCallback(window, [](GLFWwindow*, int n, const char** paths) {
                for (int i = 0; i < n; ++i) g_dropped.push_back(paths[i]);
            });
            host.present = [&] {
                glfwPollEvents();
                draw_window();
            };
            host.capture = [&] {
                draw_window();
                int w = 0, h = 0;
                glfwGetWindowSize(window, &w, &h);
                return presenter->grab(w, h);
            };
        }
        if (code == 0 && !steps.empty()) {
            code = run_script(session, steps, a.script, &host, stderr);
        }
        if (window && (steps.empty() || a.stay)) {
            std::string title;
            for (;;) {
                GuiState& ui = gui.state();
                if (ui.close_confirmed) break;
                if (glfwWindowShouldClose(window)) {
                    if (!session.unsaved()) break;
                    // Edits not saved: asked first (Save / Discard / Cancel), the window stays.
                    glfwSetWindowShouldClose(window, GLFW_FALSE);
                    ui.close_requested = true;
                }
                if (const std::string t = window_title(session); t != title) glfwSetWindowTitle(window, (title = t).c_str());
                glfwWaitEventsTimeout(session.busy() || gui.state().playing ? 0.01 : 1.0 / 30.0);
                for (const std::string& p : g_dropped) gui.act(session, action_for_file(p));
                g_dropped.clear();
                draw_window();
            }
        }
        session.wait();
        gui.shutdown();
        if (window) ImGui_ImplGlfw_Shutdown();
        ImGui::DestroyContext();
    }
    ctx.reset();
    if (window) {
        glfwDestroyWindow(window);
        glfwTerminate();
    }
    return code;
}

}  // namespace

int main(int argc, char** argv) {
    CLI::App app{"traverse-editor: compose, rehearse and check a rover's drive interactively, or run an editor "
                 "script headless"};
    Args a;
    app.add_option("scenario", a.scenario, "scenario.json (or a saved editor session) to open");
    app.add_flag("--headless", a.headless, "no window: draw off-screen (OSMesa); needs --script");
    app.add_option("--script", a.script, "run this editor script (../shared/spec/editor-script.md)");
    app.add_flag("--stay", a.stay, "with --script in a window: keep the window open when the script ends");
    app.add_option("--size", a.size, "window size WxH (default 1280x720)");
    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        return app.exit(e) == 0 ? 0 : 2;
    }
    if (std::sscanf(a.size.c_str(), "%dx%d", &a.width, &a.height) != 2 || a.width < 320 || a.height < 240 ||
        a.width > 8192 || a.height > 8192) {
        std::fprintf(stderr, "--size %s: expected WxH between 320x240 and 8192x8192, e.g. 1280x720\n", a.size.c_str());
        return 2;
    }
    return run(a);
}
