// The editor's window contents: Dear ImGui panels that draw the Session and
// emit its actions (one file per panel: panel_*.cpp), and the 3-D viewport,
// which is the project's GlRenderer drawing the session's scene into a
// texture. The same code draws into the headless editor's OSMesa framebuffer
// and into the window (the window shows the frame the OSMesa context drew:
// see main.cpp for why one context serves both).
//
// GL: one OSMesa 4.5 compatibility-profile context holds the renderer
// (GL 3.3 shaders) and ImGui's OpenGL2 backend (platform-notes.md: the
// OpenGL3 backend cannot load GL under OSMesa).
//
// Level of detail: a terrain of more than kLodTriangles triangles is drawn in
// the interactive viewport as a meshoptimizer simplification (built once per
// terrain and colouring); snapshots (`screenshot ... viewport`) draw the full
// mesh.
#pragma once

#include "app/editor/session.hpp"
#include "render/gl_renderer.hpp"
#include "render/offscreen.hpp"

#include <array>
#include <deque>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace traverse::editor {

constexpr size_t kLodTriangles = 80'000;

// UI state that is not the document: text being typed, tool modes, play.
struct GuiState {
    enum class Tool { Navigate, Goto, Measure, KeepOut };
    Tool tool = Tool::Navigate;
    std::string seq_buffer;             // the text view's content
    uint64_t seq_buffer_generation = ~0ull;
    bool seq_typing = false;            // the text view has the keyboard
    std::string seq_error;              // parse error of the text view, shown under it
    std::string custom_formula = "custom:yaw_rate=k*curvature";
    std::string custom_error;
    std::array<std::string, 8> paths;   // typed paths: scenario, terrain, rover, sequence, keepout, materials, model, telemetry
    std::string save_path;              // empty: each Save goes to the file the session opened for it
    std::string snapshot_path = "snapshot.png";
    int snapshot_w = 1920, snapshot_h = 1080;
    bool snapshot_viewport = true;
    bool snapshot_requested = false;    // the Snapshot button: drawn after the frame
    std::deque<std::string> recent;     // recently opened files, newest first
    bool playing = false;
    float play_speed = 4.0f;            // drive seconds per wall second
    bool second_viewport = false;
    int second_view = 2;                // 0 top, 1 oblique, 2 chase
    bool show_help = false;
    // Closing with unsaved edits: the window asked to close (the Save /
    // Discard / Cancel dialog is up), and the driver's answer to close.
    bool close_requested = false;
    bool close_confirmed = false;
    bool contours = true;
    // The main viewport as last drawn: its camera, scene origin and place on screen (pixels).
    Camera viewport_camera;
    Vec3 viewport_origin_m{0, 0, 0};
    float viewport_x = 0, viewport_y = 0, viewport_w = 0, viewport_h = 0;
    // Mouse over the viewport: the site point under it.
    std::optional<Vec3> hover_m;
    std::vector<Vec3> measure_m;        // the measure tool's two points
    // Dragging a keep-out vertex.
    std::string drag_zone;
    int drag_vertex = 0;
    int drag_serial = 0;
    std::string status;                 // last action's failure, shown in the log
    std::string view_name;              // the name a camera view is saved under
    std::string zone_name = "zone";     // a new keep-out zone's name
    std::vector<Vec2> zone_points;      // its vertices so far (site frame)
    uint64_t layout_serial = 0;         // the session layout last taken (Session::layout_serial)
    // Where a frame's time went: the whole frame, the scene build, the 3-D draw,
    // ImGui's panels, reading the pixels back.
    double last_frame_ms = 0.0, last_scene_ms = 0.0, last_draw_ms = 0.0, last_ui_ms = 0.0, last_readback_ms = 0.0;
};

class EditorGui {
public:
    EditorGui();
    ~EditorGui();
    // Creates the ImGui context and the GL objects in the current context.
    bool init(std::string* error);
    void shutdown();

    // One frame of the whole window (width x height pixels) into the current
    // GL context; the pixels end up in `out` (top row first). `dt_s` advances
    // the timeline when playing. The platform layer (GLFW) has called its
    // NewFrame before, or nothing (headless).
    void frame(Session& session, int width_px, int height_px, double dt_s, Image* out);
    // The 3-D view alone at full resolution (no level of detail), for snapshots.
    Image viewport_image(Session& session, int width_px, int height_px, std::string* error);

    GuiState& state() { return ui_; }
    void remember_recent(const std::string& path);
    // Actions the panels emitted are applied through here (failures go to the log).
    void act(Session& session, const Action& a);

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
    GuiState ui_;
};

// Panels (panel_*.cpp): each draws part of the session and emits actions.
void draw_files_panel(EditorGui& gui, Session& s);
void draw_sequence_panel(EditorGui& gui, Session& s);
void draw_effects_panel(EditorGui& gui, Session& s);
void draw_validation_panel(EditorGui& gui, Session& s);
void draw_measurement_panel(EditorGui& gui, Session& s);
void draw_timeline_panel(EditorGui& gui, Session& s, double dt_s);
void draw_help_window(EditorGui& gui);
// The dialog shown when the window is closed with unsaved edits (GuiState::close_requested).
void draw_close_dialog(EditorGui& gui, Session& s);
// What a Save button with no path typed does: saves `what` to the file the
// session opened for it, or says that there is none; the log says where.
void save_to_default(EditorGui& gui, Session& s, const std::string& what);
// The window title: the scenario, and a star while edits are unsaved.
std::string window_title(const Session& s);

// Keyboard shortcuts, listed in the help window.
struct Shortcut {
    const char* keys;
    const char* what;
};
const std::vector<Shortcut>& shortcuts();

}  // namespace traverse::editor
