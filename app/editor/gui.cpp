#include "app/editor/gui.hpp"

#include "assets/trajectory_io.hpp"  // write_text_file_atomic
#include "app/editor/editor_scene.hpp"

#define GL_GLEXT_PROTOTYPES 1
#include <GL/gl.h>
#include <GL/glext.h>
#include <imgui.h>
#include <imgui_stdlib.h>
#include <backends/imgui_impl_opengl2.h>
#include <meshoptimizer.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>

namespace traverse::editor {

namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

// A colour texture with a depth buffer to draw into.
struct TargetFbo {
    GLuint fbo = 0, colour = 0, depth = 0;
    int width = 0, height = 0;
    void release() {
        if (fbo) glDeleteFramebuffers(1, &fbo);
        if (colour) glDeleteTextures(1, &colour);
        if (depth) glDeleteRenderbuffers(1, &depth);
        fbo = colour = depth = 0;
        width = height = 0;
    }
    bool ensure(int w, int h) {
        if (fbo && w == width && h == height) return true;
        release();
        width = w;
        height = h;
        glGenTextures(1, &colour);
        glBindTexture(GL_TEXTURE_2D, colour);
        glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA8, w, h, 0, GL_RGBA, GL_UNSIGNED_BYTE, nullptr);
        glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
        glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
        glBindTexture(GL_TEXTURE_2D, 0);
        glGenRenderbuffers(1, &depth);
        glBindRenderbuffer(GL_RENDERBUFFER, depth);
        glRenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH24_STENCIL8, w, h);
        glGenFramebuffers(1, &fbo);
        glBindFramebuffer(GL_FRAMEBUFFER, fbo);
        glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, colour, 0);
        glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_STENCIL_ATTACHMENT, GL_RENDERBUFFER, depth);
        const bool ok = glCheckFramebufferStatus(GL_FRAMEBUFFER) == GL_FRAMEBUFFER_COMPLETE;
        glBindFramebuffer(GL_FRAMEBUFFER, 0);
        return ok;
    }
};

struct TerrainMeshCache {
    const Terrain* terrain = nullptr;
    TerrainColouring colouring = TerrainColouring::Shaded;
    SceneMesh full, lod;  // lod.indices empty: the full mesh is small enough
    double lod_build_ms = 0.0;
};

}  // namespace

struct EditorGui::Impl {
    GlRenderer renderer;
    TargetFbo window, views[2];
    TerrainMeshCache terrain;
    struct ViewCache {
        uint64_t key_revision = ~0ull;
        int w = 0, h = 0;
        size_t overlay_hash = 0;
        Scene scene;  // without the terrain mesh
        bool drawn = false;
    } view_cache[2];
    bool imgui_ready = false;

    void ensure_terrain(const Session& s) {
        const Terrain* t = s.document().terrain.get();
        if (t == terrain.terrain && s.colouring() == terrain.colouring) return;
        terrain.terrain = t;
        terrain.colouring = s.colouring();
        terrain.full = t ? terrain_mesh(*t, s.colouring(), 30.0) : SceneMesh{};
        terrain.lod = SceneMesh{};
        if (t && t->triangle_count() > kLodTriangles) {
            const auto t0 = Clock::now();
            SceneMesh& f = terrain.full;
            std::vector<uint32_t> idx(f.indices.size());
            const size_t n = meshopt_simplify(idx.data(), f.indices.data(), f.indices.size(), &f.positions[0].x(),
                                              f.positions.size(), sizeof(Vec3f), kLodTriangles * 3, 0.02f, 0, nullptr);
            idx.resize(n);
            // A compact copy: only the vertices the simplified triangles use (the GPU
            // then transforms only those, not the full mesh's).
            std::vector<uint32_t> remap(f.positions.size());
            const size_t used = meshopt_optimizeVertexFetchRemap(remap.data(), idx.data(), idx.size(), f.positions.size());
            SceneMesh& l = terrain.lod;
            l.name = f.name;
            l.lit = f.lit;
            l.alpha = f.alpha;
            l.positions.resize(used);
            l.normals.resize(used);
            l.colours.resize(used);
            for (size_t v = 0; v < f.positions.size(); ++v)
                if (remap[v] != ~0u) {
                    l.positions[remap[v]] = f.positions[v];
                    l.normals[remap[v]] = f.normals[v];
                    l.colours[remap[v]] = f.colours[v];
                }
            for (uint32_t& i : idx) i = remap[i];
            terrain.lod.indices = std::move(idx);
            terrain.lod.revision = f.revision + 0x100000000ull;
            terrain.lod_build_ms = ms_since(t0);
        }
    }
    SceneMesh& terrain_for(bool lod) { return lod && !terrain.lod.indices.empty() ? terrain.lod : terrain.full; }

    // Draws a scene with the cached terrain mesh put in first (no copy of the mesh).
    void draw_with_terrain(Scene& scene, SceneMesh& mesh, int w, int h) {
        const bool has = !mesh.indices.empty();
        if (has) scene.meshes.insert(scene.meshes.begin(), std::move(mesh));
        renderer.draw(scene, w, h);
        if (has) {
            mesh = std::move(scene.meshes.front());
            scene.meshes.erase(scene.meshes.begin());
        }
    }
};

EditorGui::EditorGui() : impl_(std::make_unique<Impl>()) {
    // Recent files: kept between runs in the user's config folder.
    const char* xdg = std::getenv("XDG_CONFIG_HOME");
    const char* home = std::getenv("HOME");
    const std::string dir = xdg && *xdg ? std::string(xdg) : home ? std::string(home) + "/.config" : std::string();
    if (!dir.empty()) {
        std::ifstream in(dir + "/traverse/editor-recent.txt");
        std::string line;
        while (std::getline(in, line) && ui_.recent.size() < 10)
            if (!line.empty()) ui_.recent.push_back(line);
    }
}

EditorGui::~EditorGui() { shutdown(); }

bool EditorGui::init(std::string* error) {
    if (!impl_->renderer.init(error)) return false;
    IMGUI_CHECKVERSION();
    if (!ImGui::GetCurrentContext()) ImGui::CreateContext();
    ImGuiIO& io = ImGui::GetIO();
    io.IniFilename = nullptr;  // the layout is the editor's (tiled), saved with the session
    ImGui::StyleColorsDark();
    ImGui::GetStyle().WindowRounding = 0.0f;
    if (!ImGui_ImplOpenGL2_Init()) {
        *error = "ImGui's OpenGL2 backend did not initialise";
        return false;
    }
    impl_->imgui_ready = true;
    return true;
}

void EditorGui::shutdown() {
    if (!impl_ || !impl_->imgui_ready) return;
    ImGui_ImplOpenGL2_Shutdown();
    impl_->renderer.release();
    impl_->window.release();
    for (TargetFbo& v : impl_->views) v.release();
    impl_->imgui_ready = false;
}

void EditorGui::remember_recent(const std::string& path) {
    std::error_code ec;
    const std::string abs = std::filesystem::absolute(path, ec).string();
    std::erase(ui_.recent, abs);
    ui_.recent.push_front(abs);
    while (ui_.recent.size() > 10) ui_.recent.pop_back();
    const char* xdg = std::getenv("XDG_CONFIG_HOME");
    const char* home = std::getenv("HOME");
    const std::string dir = xdg && *xdg ? std::string(xdg) : home ? std::string(home) + "/.config" : std::string();
    if (dir.empty()) return;
    std::filesystem::create_directories(dir + "/traverse", ec);
    std::ofstream out(dir + "/traverse/editor-recent.txt");
    for (const std::string& r : ui_.recent) out << r << "\n";
}

void EditorGui::act(Session& s, const Action& a) {
    const ActionResult r = s.apply(a);
    ui_.status = r.ok ? std::string() : r.message;
    if (r.ok && (a.kind == Action::Kind::Open || a.kind == Action::Kind::Load)) remember_recent(a.path);
}

Image EditorGui::viewport_image(Session& s, int w, int h, std::string* error) {
    s.wait();
    impl_->ensure_terrain(s);
    EditorSceneOptions o;
    o.width_px = w;
    o.height_px = h;
    o.terrain_mesh = false;
    o.handles = false;
    o.contours = ui_.contours;
    Scene scene = editor_scene(s, o);
    SceneMesh& mesh = impl_->terrain_for(false);
    const bool has = !mesh.indices.empty();
    if (has) scene.meshes.insert(scene.meshes.begin(), std::move(mesh));
    RenderOptions ro;
    ro.width_px = w;
    ro.height_px = h;
    Image img = render_image(impl_->renderer, scene, ro, error);
    if (has) mesh = std::move(scene.meshes.front());
    return img;
}

namespace {

// Camera helpers: what the viewport's mouse does to the camera it shows.
Action camera_action(const Vec3& eye, const Vec3& target, double fov) {
    Action a;
    a.kind = Action::Kind::Camera;
    a.eye_m = eye;
    a.target_m = target;
    a.value = fov;
    return a;
}

}  // namespace

void EditorGui::frame(Session& s, int W, int H, double dt_s, Image* out) {
    const auto t_frame = Clock::now();
    s.poll();
    ImGuiIO& io = ImGui::GetIO();
    io.DisplaySize = ImVec2(float(W), float(H));
    io.DeltaTime = dt_s > 0 ? float(dt_s) : 1.0f / 60.0f;
    ImGui_ImplOpenGL2_NewFrame();
    ImGui::NewFrame();

    // Shortcuts (not while typing).
    if (!io.WantTextInput) {
        const bool ctrl = io.KeyCtrl, shift = io.KeyShift;
        auto simple = [&](Action::Kind k) {
            Action a;
            a.kind = k;
            act(s, a);
        };
        if (ctrl && ImGui::IsKeyPressed('Z', false)) simple(shift ? Action::Kind::Redo : Action::Kind::Undo);
        if (ctrl && ImGui::IsKeyPressed('Y', false)) simple(Action::Kind::Redo);
        if (!ctrl) {
            if (ImGui::IsKeyPressed('G', false)) ui_.tool = GuiState::Tool::Goto;
            if (ImGui::IsKeyPressed('M', false)) ui_.tool = GuiState::Tool::Measure;
            if (ImGui::IsKeyPressed('K', false)) ui_.tool = GuiState::Tool::KeepOut;
            if (ImGui::IsKeyPressed(ImGui::GetKeyIndex(ImGuiKey_Escape), false)) ui_.tool = GuiState::Tool::Navigate;
            if (ImGui::IsKeyPressed(ImGui::GetKeyIndex(ImGuiKey_Space), false)) ui_.playing = !ui_.playing;
            const char* views[] = {"top", "oblique", "chase"};
            for (int k = 0; k < 3; ++k)
                if (ImGui::IsKeyPressed('1' + k, false)) {
                    Action a;
                    a.kind = Action::Kind::View;
                    a.what = views[k];
                    act(s, a);
                }
            if (ImGui::IsKeyPressed(290 /* F1 */, false) || ImGui::IsKeyPressed('H', false)) ui_.show_help = !ui_.show_help;
            if (ImGui::IsKeyPressed(ImGui::GetKeyIndex(ImGuiKey_Delete), false) && s.selected() > 0) {
                Action a;
                a.kind = Action::Kind::Delete;
                a.index = s.selected();
                act(s, a);
            }
        }
    }

    // Tiled layout: files + sequence on the left, the viewport(s) in the
    // middle, effects / validation / measurement on the right, the timeline
    // and the log along the bottom.
    const float left = std::round(W * 0.24f), right = std::round(W * 0.22f), bottom = std::round(H * 0.24f);
    const ImGuiWindowFlags tile = ImGuiWindowFlags_NoMove | ImGuiWindowFlags_NoResize | ImGuiWindowFlags_NoCollapse |
                                  ImGuiWindowFlags_NoSavedSettings;
    auto place = [&](float x, float y, float w, float h) {
        ImGui::SetNextWindowPos(ImVec2(x, y), ImGuiCond_Always);
        ImGui::SetNextWindowSize(ImVec2(std::max(w, 10.0f), std::max(h, 10.0f)), ImGuiCond_Always);
    };
    place(0, 0, left, H - bottom);
    ImGui::Begin("Sequence", nullptr, tile);
    draw_files_panel(*this, s);
    draw_sequence_panel(*this, s);
    ImGui::End();

    place(W - right, 0, right, H - bottom);
    ImGui::Begin("Model and checks", nullptr, tile);
    draw_effects_panel(*this, s);
    draw_validation_panel(*this, s);
    draw_measurement_panel(*this, s);
    ImGui::End();

    place(0, H - bottom, float(W), bottom);
    ImGui::Begin("Timeline", nullptr, tile);
    draw_timeline_panel(*this, s, dt_s);
    ImGui::End();

    // The viewport(s).
    impl_->ensure_terrain(s);
    const float vx = left, vw = W - left - right, vh = H - bottom;
    const int nviews = ui_.second_viewport ? 2 : 1;
    for (int v = 0; v < nviews; ++v) {
        const float w_each = vw / nviews;
        place(vx + v * w_each, 0, w_each, vh);
        ImGui::PushStyleVar(ImGuiStyleVar_WindowPadding, ImVec2(2, 2));
        ImGui::Begin(v == 0 ? "Viewport" : "Second view", nullptr, tile | ImGuiWindowFlags_NoScrollbar);
        ImGui::PopStyleVar();
        if (v == 0) {
            const char* tools[] = {"Navigate", "Goto (G)", "Measure (M)", "Keep-out (K)"};
            for (int k = 0; k < 4; ++k) {
                if (k) ImGui::SameLine();
                if (ImGui::RadioButton(tools[k], int(ui_.tool) == k)) ui_.tool = GuiState::Tool(k);
            }
            ImGui::SameLine();
            const char* views[] = {"top", "oblique", "chase"};
            for (const char* name : views) {
                ImGui::SameLine();
                if (ImGui::SmallButton(name)) {
                    Action a;
                    a.kind = Action::Kind::View;
                    a.what = name;
                    act(s, a);
                }
            }
            // Saved camera views: recall one, or save the current camera under a name.
            for (const auto& [name, cam] : s.saved_views()) {
                ImGui::SameLine();
                if (ImGui::SmallButton(name.c_str())) {
                    Action a;
                    a.kind = Action::Kind::View;
                    a.what = name;
                    act(s, a);
                }
            }
            ImGui::SameLine();
            ImGui::SetNextItemWidth(70);
            ImGui::InputTextWithHint("##viewname", "view name", &ui_.view_name);
            ImGui::SameLine();
            if (ImGui::SmallButton("save view") && !ui_.view_name.empty()) {
                Action a;
                a.kind = Action::Kind::SaveView;
                a.name = ui_.view_name;
                act(s, a);
            }
            if (ui_.tool == GuiState::Tool::KeepOut) {
                // A new zone: clicks on the terrain add vertices, Finish makes the zone (one undo step).
                ImGui::TextUnformatted("drag a vertex, or click to add vertices of a new zone:");
                ImGui::SameLine();
                ImGui::SetNextItemWidth(90);
                ImGui::InputTextWithHint("##zonename", "zone name", &ui_.zone_name);
                ImGui::SameLine();
                ImGui::BeginDisabled(ui_.zone_points.size() < 3 || ui_.zone_name.empty());
                if (ImGui::SmallButton("Finish zone")) {
                    Action a;
                    a.kind = Action::Kind::KeepoutAdd;
                    a.name = ui_.zone_name;
                    a.points = ui_.zone_points;
                    act(s, a);
                    if (ui_.status.empty()) ui_.zone_points.clear();
                }
                ImGui::EndDisabled();
                ImGui::SameLine();
                if (ImGui::SmallButton("Clear")) ui_.zone_points.clear();
                ImGui::SameLine();
                ImGui::Text("%zu vertices", ui_.zone_points.size());
            }
        } else {
            ImGui::Combo("view", &ui_.second_view, "top\0oblique\0chase\0");
        }
        const ImVec2 avail = ImGui::GetContentRegionAvail();
        const int iw = std::max(16, int(avail.x)), ih = std::max(16, int(avail.y));
        TargetFbo& fbo = impl_->views[v];
        if (!s.has_world()) {
            ImGui::TextWrapped("No scenario is open. Type a scenario path in Files (left) and press Open, or drop a "
                               "scenario.json onto the window.");
            ImGui::End();
            continue;
        }
        // The scene: rebuilt when what it shows changed; drawn when the scene or the size did.
        Impl::ViewCache& vc = impl_->view_cache[v];
        size_t overlay = std::hash<int>()(int(ui_.measure_m.size())) ^ std::hash<int>()(ui_.second_view << 4) ^
                         std::hash<bool>()(ui_.contours);
        for (const Vec3& p : ui_.measure_m) overlay ^= std::hash<double>()(p.x() * 31 + p.y());
        for (const Vec2& p : ui_.zone_points) overlay ^= std::hash<double>()(p.x() * 17 - p.y() * 3);
        overlay ^= std::hash<size_t>()(ui_.zone_points.size() * 7919);
        if (vc.key_revision != s.view_revision() || vc.w != iw || vc.h != ih || vc.overlay_hash != overlay) {
            const auto t0 = Clock::now();
            EditorSceneOptions o;
            o.width_px = iw;
            o.height_px = ih;
            o.terrain_mesh = false;
            o.contours = ui_.contours;
            o.contour_samples = 200;  // interactive: about 40k height queries; snapshots use the full 320
            CameraState second;
            if (v == 1) {  // one of the framed views, whatever the first shows
                second.view = ui_.second_view == 0 ? ViewKind::Top : ui_.second_view == 1 ? ViewKind::Oblique : ViewKind::Chase;
                o.camera = &second;
            }
            vc.scene = editor_scene(s, o);
            // The measure tool's points and line.
            if (!ui_.measure_m.empty()) {
                ScenePolyline pl;
                pl.name = "measure";
                pl.colour = Rgba{1, 1, 1, 1};
                pl.width_px = 3.0f;
                pl.on_top = true;
                for (const Vec3& p : ui_.measure_m) pl.points.push_back((p + Vec3(0, 0, 0.05) - vc.scene.origin_m).cast<float>());
                if (pl.points.size() == 1) pl.points.push_back(pl.points.front() + Vec3f(0, 0, 0.5f));
                vc.scene.polylines.push_back(std::move(pl));
            }
            if (!ui_.zone_points.empty()) {  // the zone being drawn
                ScenePolyline pl;
                pl.name = "new keep-out zone";
                pl.colour = Rgba{1.0f, 0.6f, 0.6f, 1};
                pl.width_px = 3.0f;
                pl.on_top = true;
                pl.dashed = true;
                pl.closed = ui_.zone_points.size() >= 3;
                for (const Vec2& q : ui_.zone_points) {
                    const double z = s.document().terrain->height_at(q.x(), q.y()).value_or(0.0) + 0.05;
                    pl.points.push_back((Vec3(q.x(), q.y(), z) - vc.scene.origin_m).cast<float>());
                }
                if (pl.points.size() == 1) pl.points.push_back(pl.points.front() + Vec3f(0, 0, 0.5f));
                vc.scene.polylines.push_back(std::move(pl));
            }
            vc.key_revision = s.view_revision();
            vc.w = iw;
            vc.h = ih;
            vc.overlay_hash = overlay;
            vc.drawn = false;
            ui_.last_scene_ms = ms_since(t0);
        }
        if (!vc.drawn) {
            const auto t0 = Clock::now();
            fbo.ensure(iw, ih);
            glBindFramebuffer(GL_FRAMEBUFFER, fbo.fbo);
            impl_->draw_with_terrain(vc.scene, impl_->terrain_for(true), iw, ih);
            glBindFramebuffer(GL_FRAMEBUFFER, 0);
            vc.drawn = true;
            ui_.last_draw_ms = ms_since(t0);
        }
        const ImVec2 p0 = ImGui::GetCursorScreenPos();
        ImGui::Image((ImTextureID)(intptr_t)fbo.colour, ImVec2(float(iw), float(ih)), ImVec2(0, 1), ImVec2(1, 0));
        // The image's own input button: it owns presses on the view, so a drag
        // keeps reaching the tools while the button is held.
        ImGui::SetCursorScreenPos(p0);
        ImGui::InvisibleButton(v == 0 ? "##view0" : "##view1", ImVec2(float(iw), float(ih)),
                               ImGuiButtonFlags_MouseButtonLeft | ImGuiButtonFlags_MouseButtonRight |
                                   ImGuiButtonFlags_MouseButtonMiddle);
        if (v == 0) {
            ui_.viewport_camera = vc.scene.camera;
            ui_.viewport_origin_m = vc.scene.origin_m;
            ui_.viewport_x = p0.x, ui_.viewport_y = p0.y, ui_.viewport_w = float(iw), ui_.viewport_h = float(ih);
            // Mouse: the readout under it, and what the tool does.
            const bool hovered = ImGui::IsItemHovered() || ImGui::IsItemActive();
            const float aspect = float(iw) / float(ih);
            const Camera& cam = vc.scene.camera;
            const double x01 = (io.MousePos.x - p0.x) / iw, y01 = (io.MousePos.y - p0.y) / ih;
            ui_.hover_m = hovered ? s.pick(cam, aspect, x01, y01) : std::nullopt;
            if (hovered) {
                const CameraState seen = explicit_camera(cam, vc.scene.origin_m);
                const Vec3 eye = seen.eye_m, target = seen.target_m;
                const double fov = seen.fov_deg;
                if (io.MouseWheel != 0.0f) {
                    const double f = std::pow(0.85, io.MouseWheel);
                    act(s, camera_action(target + (eye - target) * f, target, fov));
                }
                const bool drag_l = ImGui::IsMouseDragging(ImGuiMouseButton_Left, 2.0f);
                const bool drag_r = ImGui::IsMouseDragging(ImGuiMouseButton_Right, 2.0f) ||
                                    ImGui::IsMouseDragging(ImGuiMouseButton_Middle, 2.0f);
                const ImVec2 d = io.MouseDelta;
                if (drag_r && (d.x != 0 || d.y != 0)) {
                    const Vec3 fwd = (target - eye).normalized();
                    Vec3 rightv = fwd.cross(Vec3::UnitZ());
                    if (rightv.norm() < 1e-6) rightv = Vec3::UnitX();
                    rightv.normalize();
                    const Vec3 upv = rightv.cross(fwd);
                    const double scale = 2.0 * (eye - target).norm() * std::tan(deg_to_rad(fov) * 0.5) / ih;
                    const Vec3 shift = (-d.x * rightv + d.y * upv) * scale;
                    act(s, camera_action(eye + shift, target + shift, fov));
                }
                if (ui_.tool == GuiState::Tool::Navigate && drag_l && (d.x != 0 || d.y != 0)) {
                    const Vec3 off = eye - target;
                    const double r = off.norm();
                    double az = std::atan2(off.y(), off.x()) - deg_to_rad(d.x * 0.4);
                    double el = std::asin(std::clamp(off.z() / r, -1.0, 1.0)) + deg_to_rad(d.y * 0.3);
                    el = std::clamp(el, deg_to_rad(3.0), deg_to_rad(89.0));
                    const Vec3 e = target + r * Vec3(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
                    act(s, camera_action(e, target, fov));
                }
                const bool click = ImGui::IsMouseReleased(ImGuiMouseButton_Left) &&
                                   io.MouseDragMaxDistanceSqr[ImGuiMouseButton_Left] < 9.0f;
                if (click && ui_.hover_m && ui_.tool == GuiState::Tool::Goto) {
                    Action a;
                    a.kind = Action::Kind::Goto;
                    a.point = ui_.hover_m->head<2>();
                    act(s, a);
                }
                if (click && ui_.hover_m && ui_.tool == GuiState::Tool::Measure) {
                    if (ui_.measure_m.size() >= 2) ui_.measure_m.clear();
                    ui_.measure_m.push_back(*ui_.hover_m);
                }
                if (ui_.tool == GuiState::Tool::KeepOut) {
                    // Press near a vertex (12 px) to drag it; the whole drag is one undo step.
                    if (ImGui::IsMouseClicked(ImGuiMouseButton_Left)) {
                        double best = 12.0;
                        ui_.drag_zone.clear();
                        for (const Zone& z : s.document().keepout) {
                            int k = 0;
                            for (const PolygonPart& p : z.parts)
                                for (const Vec2& q : p.outer) {
                                    ++k;
                                    const double zq = s.document().terrain->height_at(q.x(), q.y()).value_or(0.0);
                                    const auto n = project_ndc(cam, aspect, (Vec3(q.x(), q.y(), zq) - vc.scene.origin_m).cast<float>());
                                    if (!n) continue;
                                    const double px = p0.x + (n->x() * 0.5 + 0.5) * iw, py = p0.y + (0.5 - n->y() * 0.5) * ih;
                                    const double dist = std::hypot(px - io.MousePos.x, py - io.MousePos.y);
                                    if (dist < best) {
                                        best = dist;
                                        ui_.drag_zone = z.name;
                                        ui_.drag_vertex = k;
                                    }
                                }
                        }
                        ++ui_.drag_serial;
                    }
                    if (!ui_.drag_zone.empty() && ImGui::IsMouseDown(ImGuiMouseButton_Left) && ui_.hover_m &&
                        (d.x != 0 || d.y != 0)) {
                        Action a;
                        a.kind = Action::Kind::KeepoutMove;
                        a.name = ui_.drag_zone;
                        a.index = ui_.drag_vertex;
                        a.point = ui_.hover_m->head<2>();
                        a.merge_key = "drag " + std::to_string(ui_.drag_serial);
                        act(s, a);
                    }
                    if (click && ui_.drag_zone.empty() && ui_.hover_m) ui_.zone_points.push_back(ui_.hover_m->head<2>());
                    if (ImGui::IsMouseReleased(ImGuiMouseButton_Left)) ui_.drag_zone.clear();
                }
            }
            // The readout of the point under the mouse, in the viewport's corner.
            ImDrawList* dl = ImGui::GetWindowDrawList();
            char buf[200];
            if (ui_.hover_m) {
                Vec3 n;
                const auto z = s.document().terrain->height_at(ui_.hover_m->x(), ui_.hover_m->y(), &n);
                const double slope = z ? rad_to_deg(std::acos(std::clamp(std::abs(n.z()), 0.0, 1.0))) : 0.0;
                std::snprintf(buf, sizeof buf, "x %.2f  y %.2f  z %.2f m  slope %.1f deg", ui_.hover_m->x(),
                              ui_.hover_m->y(), ui_.hover_m->z(), slope);
                dl->AddRectFilled(ImVec2(p0.x + 4, p0.y + ih - 22), ImVec2(p0.x + 330, p0.y + ih - 4), IM_COL32(0, 0, 0, 170));
                dl->AddText(ImVec2(p0.x + 8, p0.y + ih - 20), IM_COL32(255, 255, 255, 255), buf);
            }
            if (ui_.measure_m.size() == 2) {
                const Vec3 a = ui_.measure_m[0], b = ui_.measure_m[1];
                const double horiz = (b - a).head<2>().norm(), dz = b.z() - a.z();
                std::snprintf(buf, sizeof buf, "measure: %.2f m (horizontal %.2f m), height %+.2f m, slope %.1f deg",
                              (b - a).norm(), horiz, dz, rad_to_deg(std::atan2(std::abs(dz), horiz)));
                dl->AddRectFilled(ImVec2(p0.x + 4, p0.y + 4), ImVec2(p0.x + 470, p0.y + 22), IM_COL32(0, 0, 0, 170));
                dl->AddText(ImVec2(p0.x + 8, p0.y + 6), IM_COL32(255, 255, 255, 255), buf);
            }
            if (s.busy()) {
                std::snprintf(buf, sizeof buf, "rehearsing %.0f%%", 100.0 * s.rehearsal_progress());
                dl->AddText(ImVec2(p0.x + iw - 130, p0.y + 6), IM_COL32(255, 220, 90, 255), buf);
            }
        }
        ImGui::End();
    }
    if (ui_.show_help) draw_help_window(*this);
    if (ui_.close_requested) draw_close_dialog(*this, s);
    // The window's layout travels with a saved session: taken from one just
    // opened, else the window's own is what a save will write.
    if (s.layout_serial() != ui_.layout_serial) {
        ui_.layout_serial = s.layout_serial();
        const Json& l = s.layout();
        if (l.is_object()) {
            ui_.second_viewport = l.value("second_viewport", ui_.second_viewport);
            ui_.second_view = std::clamp(l.value("second_view", ui_.second_view), 0, 2);
            ui_.contours = l.value("contours", ui_.contours);
            ui_.play_speed = std::clamp(float(l.value("play_speed", double(ui_.play_speed))), 0.5f, 50.0f);
        }
    }
    const Json layout = {{"second_viewport", ui_.second_viewport}, {"second_view", ui_.second_view},
                         {"contours", ui_.contours}, {"play_speed", ui_.play_speed}};
    if (s.layout() != layout) s.set_layout(layout);

    const auto t_ui = Clock::now();
    ImGui::Render();
    impl_->window.ensure(W, H);
    glBindFramebuffer(GL_FRAMEBUFFER, impl_->window.fbo);
    glViewport(0, 0, W, H);
    glClearColor(0.10f, 0.10f, 0.12f, 1.0f);
    glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
    glBindVertexArray(0);
    glUseProgram(0);
    glBindBuffer(GL_ARRAY_BUFFER, 0);
    glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, 0);
    ImGui_ImplOpenGL2_RenderDrawData(ImGui::GetDrawData());
    ui_.last_ui_ms = ms_since(t_ui);
    const auto t_read = Clock::now();
    if (out) {
        out->width = W;
        out->height = H;
        out->rgba.resize(size_t(W) * H * 4);
        glPixelStorei(GL_PACK_ALIGNMENT, 1);
        std::vector<uint8_t> rows(out->rgba.size());
        glReadPixels(0, 0, W, H, GL_RGBA, GL_UNSIGNED_BYTE, rows.data());
        for (int y = 0; y < H; ++y)
            std::memcpy(&out->rgba[size_t(y) * W * 4], &rows[size_t(H - 1 - y) * W * 4], size_t(W) * 4);
    }
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
    ui_.last_readback_ms = ms_since(t_read);
    ui_.last_frame_ms = ms_since(t_frame);
    // A snapshot asked for in the panels: drawn after this frame, at its own size.
    if (ui_.snapshot_requested) {
        ui_.snapshot_requested = false;
        const int w = std::clamp(ui_.snapshot_w, 16, 8192), h = std::clamp(ui_.snapshot_h, 16, 8192);
        Image img;
        std::string err;
        if (ui_.snapshot_viewport) {
            img = viewport_image(s, w, h, &err);
        } else {
            frame(s, w, h, 0.0, nullptr);
            frame(s, w, h, 0.0, &img);
        }
        if (err.empty()) {  // written beside and renamed over: a failed snapshot leaves the old picture
            const std::string png = png_data(img);
            err = png.empty() ? "nothing to write (empty image)" : write_text_file_atomic(ui_.snapshot_path, png);
        }
        if (err.empty()) s.info("saved " + ui_.snapshot_path);
        else ui_.status = "snapshot " + ui_.snapshot_path + ": " + err, s.info(ui_.status);
    }
}

}  // namespace traverse::editor
