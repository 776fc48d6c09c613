#define GL_GLEXT_PROTOTYPES 1
#include "render/gl_renderer.hpp"

#include "render/label_layout.hpp"

#include <GL/gl.h>
#include <GL/glext.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <cmath>
#include <cstring>
#include <vector>

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-function"
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#include <stb_easy_font.h>
#pragma GCC diagnostic pop

namespace traverse {

namespace {

const char* kMeshVs = R"(#version 330 core
layout(location = 0) in vec3 a_pos;
layout(location = 1) in vec3 a_nrm;
layout(location = 2) in vec4 a_col;
uniform mat4 u_mvp;
out vec3 v_nrm;
out vec4 v_col;
void main() {
    gl_Position = u_mvp * vec4(a_pos, 1.0);
    v_nrm = a_nrm;
    v_col = a_col;
}
)";

const char* kMeshFs = R"(#version 330 core
in vec3 v_nrm;
in vec4 v_col;
uniform vec3 u_light;
uniform float u_alpha;
uniform int u_lit;
out vec4 o_col;
void main() {
    vec3 n = normalize(v_nrm);
    float shade = 1.0;
    if (u_lit != 0) {
        float d = max(dot(n, u_light), 0.0);
        shade = 0.22 + 0.10 * n.z + 0.85 * d;
    }
    o_col = vec4(v_col.rgb * shade, v_col.a * u_alpha);
}
)";

const char* kFlatVs = R"(#version 330 core
layout(location = 0) in vec4 a_pos;
layout(location = 1) in vec4 a_col;
out vec4 v_col;
void main() {
    gl_Position = a_pos;
    v_col = a_col;
}
)";

const char* kFlatFs = R"(#version 330 core
in vec4 v_col;
out vec4 o_col;
void main() { o_col = v_col; }
)";

struct MeshVertex {
    float p[3];
    float n[3];
    uint32_t rgba;
};

struct FlatVertex {
    float p[4];  // clip coordinates
    float c[4];
};

struct GpuMesh {
    GLuint vao = 0, vbo = 0, ibo = 0;
    GLsizei count = 0;
    uint64_t revision = 0;
};

GLuint compile(GLenum type, const char* src, std::string* error) {
    GLuint s = glCreateShader(type);
    glShaderSource(s, 1, &src, nullptr);
    glCompileShader(s);
    GLint ok = 0;
    glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
    if (!ok) {
        char log[2048];
        glGetShaderInfoLog(s, sizeof log, nullptr, log);
        if (error) *error = std::string("shader compile failed: ") + log;
        glDeleteShader(s);
        return 0;
    }
    return s;
}

GLuint link(const char* vs, const char* fs, std::string* error) {
    GLuint v = compile(GL_VERTEX_SHADER, vs, error);
    if (!v) return 0;
    GLuint f = compile(GL_FRAGMENT_SHADER, fs, error);
    if (!f) return 0;
    GLuint p = glCreateProgram();
    glAttachShader(p, v);
    glAttachShader(p, f);
    glLinkProgram(p);
    glDeleteShader(v);
    glDeleteShader(f);
    GLint ok = 0;
    glGetProgramiv(p, GL_LINK_STATUS, &ok);
    if (!ok) {
        char log[2048];
        glGetProgramInfoLog(p, sizeof log, nullptr, log);
        if (error) *error = std::string("shader link failed: ") + log;
        glDeleteProgram(p);
        return 0;
    }
    return p;
}

// Screen-space geometry collector: pixel coordinates (y down) or clip coordinates.
struct FlatBatch {
    std::vector<FlatVertex> v;
    int w = 1, h = 1;

    void clip(float x, float y, float z, const Rgba& c) { v.push_back({{x, y, z, 1.0f}, {c.r, c.g, c.b, c.a}}); }
    void px(float x, float y, const Rgba& c) { clip(2.0f * x / w - 1.0f, 1.0f - 2.0f * y / h, -1.0f, c); }
    void rect(float x0, float y0, float x1, float y1, const Rgba& c) {
        px(x0, y0, c); px(x1, y0, c); px(x1, y1, c);
        px(x0, y0, c); px(x1, y1, c); px(x0, y1, c);
    }
    void frame(float x0, float y0, float x1, float y1, float t, const Rgba& c) {
        rect(x0, y0, x1, y0 + t, c);
        rect(x0, y1 - t, x1, y1, c);
        rect(x0, y0, x0 + t, y1, c);
        rect(x1 - t, y0, x1, y1, c);
    }
    void seg(float x0, float y0, float x1, float y1, float half, const Rgba& c) {
        float dx = x1 - x0, dy = y1 - y0;
        const float l = std::sqrt(dx * dx + dy * dy);
        if (l < 1e-4f) return;
        const float nx = -dy / l * half, ny = dx / l * half;
        px(x0 + nx, y0 + ny, c); px(x1 + nx, y1 + ny, c); px(x1 - nx, y1 - ny, c);
        px(x0 + nx, y0 + ny, c); px(x1 - nx, y1 - ny, c); px(x0 - nx, y0 - ny, c);
    }
    // A rectangle whose colour runs from `left` to `right`.
    void hgrad(float x0, float y0, float x1, float y1, const Rgba& left, const Rgba& right) {
        px(x0, y0, left); px(x1, y0, right); px(x1, y1, right);
        px(x0, y0, left); px(x1, y1, right); px(x0, y1, left);
    }
    // Text with a light outline (drawn at eight offsets first), readable on any ground.
    void halo_text(const std::string& s, float x, float y, float scale, const Rgba& c, const Rgba& halo) {
        const float o = std::max(1.0f, 0.6f * scale);
        for (int k = 0; k < 8; ++k) {
            static const float dx[8] = {-1, 0, 1, -1, 1, -1, 0, 1}, dy[8] = {-1, -1, -1, 0, 0, 1, 1, 1};
            text(s, x + dx[k] * o, y + dy[k] * o, scale, halo);
        }
        text(s, x, y, scale, c);
    }
    // stb_easy_font text, top-left at (x, y), `scale` pixels per font unit.
    void text(const std::string& s, float x, float y, float scale, const Rgba& c) {
        static thread_local std::vector<char> buf;
        buf.resize(std::max<size_t>(4096, s.size() * 300));
        std::vector<char> str(s.begin(), s.end());
        str.push_back('\0');
        unsigned char col[4] = {255, 255, 255, 255};
        const int quads = stb_easy_font_print(0, 0, str.data(), col, buf.data(), int(buf.size()));
        const float* f = reinterpret_cast<const float*>(buf.data());
        for (int q = 0; q < quads; ++q) {
            const float* qv = f + q * 16;  // 4 vertices x (x, y, z, rgba)
            auto P = [&](int k, float& ox, float& oy) { ox = x + qv[4 * k] * scale; oy = y + qv[4 * k + 1] * scale; };
            float ax, ay, bx, by, cx, cy, dx, dy;
            P(0, ax, ay); P(1, bx, by); P(2, cx, cy); P(3, dx, dy);
            px(ax, ay, c); px(bx, by, c); px(cx, cy, c);
            px(ax, ay, c); px(cx, cy, c); px(dx, dy, c);
        }
    }
};

float text_width(const std::string& s) {
    std::vector<char> str(s.begin(), s.end());
    str.push_back('\0');
    return float(stb_easy_font_width(str.data()));
}

}  // namespace

struct GlRenderer::Impl {
    GLuint mesh_prog = 0, flat_prog = 0;
    GLint u_mvp = -1, u_light = -1, u_alpha = -1, u_lit = -1;
    GLuint flat_vao = 0, flat_vbo = 0;
    std::vector<GpuMesh> meshes;

    void upload(GpuMesh& g, const SceneMesh& m) {
        if (!g.vao) {
            glGenVertexArrays(1, &g.vao);
            glGenBuffers(1, &g.vbo);
            glGenBuffers(1, &g.ibo);
        }
        std::vector<MeshVertex> vs(m.positions.size());
        for (size_t i = 0; i < vs.size(); ++i) {
            std::memcpy(vs[i].p, m.positions[i].data(), sizeof vs[i].p);
            const Vec3f n = i < m.normals.size() ? m.normals[i] : Vec3f(0, 0, 1);
            std::memcpy(vs[i].n, n.data(), sizeof vs[i].n);
            vs[i].rgba = i < m.colours.size() ? m.colours[i] : 0xffffffffu;
        }
        glBindVertexArray(g.vao);
        glBindBuffer(GL_ARRAY_BUFFER, g.vbo);
        glBufferData(GL_ARRAY_BUFFER, GLsizeiptr(vs.size() * sizeof(MeshVertex)), vs.data(), GL_STATIC_DRAW);
        glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, g.ibo);
        glBufferData(GL_ELEMENT_ARRAY_BUFFER, GLsizeiptr(m.indices.size() * sizeof(uint32_t)), m.indices.data(),
                     GL_STATIC_DRAW);
        glEnableVertexAttribArray(0);
        glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, sizeof(MeshVertex), (void*)offsetof(MeshVertex, p));
        glEnableVertexAttribArray(1);
        glVertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, sizeof(MeshVertex), (void*)offsetof(MeshVertex, n));
        glEnableVertexAttribArray(2);
        glVertexAttribPointer(2, 4, GL_UNSIGNED_BYTE, GL_TRUE, sizeof(MeshVertex), (void*)offsetof(MeshVertex, rgba));
        glBindVertexArray(0);
        g.count = GLsizei(m.indices.size());
        g.revision = m.revision;
    }

    void draw_flat(const std::vector<FlatVertex>& v) {
        if (v.empty()) return;
        glUseProgram(flat_prog);
        glBindVertexArray(flat_vao);
        glBindBuffer(GL_ARRAY_BUFFER, flat_vbo);
        glBufferData(GL_ARRAY_BUFFER, GLsizeiptr(v.size() * sizeof(FlatVertex)), v.data(), GL_STREAM_DRAW);
        glDrawArrays(GL_TRIANGLES, 0, GLsizei(v.size()));
        glBindVertexArray(0);
    }

    // A polyline as screen-space bands with round-ish joins, depth from its points.
    void polyline(FlatBatch& b, const ScenePolyline& pl, const Mat4f& vp, float scale) {
        const float half = 0.5f * pl.width_px * scale;
        const float bias = pl.on_top ? 0.0f : 2e-4f;
        struct P { float x, y, z; bool ok; };
        std::vector<P> pts;
        pts.reserve(pl.points.size() + 1);
        auto proj = [&](const Vec3f& p) {
            const Eigen::Vector4f q = vp * p.homogeneous();
            if (q.w() <= 1e-5f) return P{0, 0, 0, false};
            const Vec3f n = q.head<3>() / q.w();
            return P{(n.x() * 0.5f + 0.5f) * b.w, (0.5f - n.y() * 0.5f) * b.h, pl.on_top ? -1.0f : n.z() - bias, true};
        };
        for (const Vec3f& p : pl.points) {
            const P q = proj(p);
            // Drop points that add less than a pixel (dense rehearsal samples).
            if (!pts.empty() && q.ok && pts.back().ok && std::abs(q.x - pts.back().x) + std::abs(q.y - pts.back().y) < 1.0f &&
                &p != &pl.points.back())
                continue;
            pts.push_back(q);
        }
        if (pl.closed && !pl.points.empty()) pts.push_back(proj(pl.points.front()));
        const Rgba& c = pl.colour;
        auto vtx = [&](float x, float y, float z) { b.clip(2.0f * x / b.w - 1.0f, 1.0f - 2.0f * y / b.h, z, c); };
        float dash_acc = 0.0f;
        const float dash_len = 10.0f * scale;
        for (size_t i = 0; i + 1 < pts.size(); ++i) {
            const P& a = pts[i];
            const P& e = pts[i + 1];
            if (!a.ok || !e.ok) continue;
            const float dx = e.x - a.x, dy = e.y - a.y;
            const float l = std::sqrt(dx * dx + dy * dy);
            if (l < 1e-4f) continue;
            const bool on = !pl.dashed || int(dash_acc / dash_len) % 2 == 0;
            dash_acc += l;
            if (!on) continue;
            const float nx = -dy / l * half, ny = dx / l * half;
            vtx(a.x + nx, a.y + ny, a.z); vtx(e.x + nx, e.y + ny, e.z); vtx(e.x - nx, e.y - ny, e.z);
            vtx(a.x + nx, a.y + ny, a.z); vtx(e.x - nx, e.y - ny, e.z); vtx(a.x - nx, a.y - ny, a.z);
            if (i + 2 < pts.size() && !pl.dashed) {  // join: an octagon at the shared vertex
                for (int k = 0; k < 8; ++k) {
                    const float a0 = float(k) * 0.7853982f, a1 = float(k + 1) * 0.7853982f;
                    vtx(e.x, e.y, e.z);
                    vtx(e.x + half * std::cos(a0), e.y + half * std::sin(a0), e.z);
                    vtx(e.x + half * std::cos(a1), e.y + half * std::sin(a1), e.z);
                }
            }
        }
    }

    void overlays(FlatBatch& b, const Scene& sc, float aspect, float scale) {
        const float ts = std::max(1.0f, 2.2f * scale);  // text pixels per font unit
        const float line_h = 11.0f * ts;
        const Rgba ink{0.05f, 0.05f, 0.07f, 1}, paper{1, 1, 1, 0.82f}, edge{0.1f, 0.1f, 0.1f, 0.9f};
        const Rgba halo{1.0f, 0.97f, 0.92f, 0.75f};

        // Boxes of the fixed overlays, so edge labels can keep clear of them.
        std::vector<PixelRect> boxes;

        // Legend, top left.
        if (!sc.legend.empty() || !sc.title.empty()) {
            float w = text_width(sc.title) * ts;
            for (const LegendEntry& e : sc.legend) w = std::max(w, text_width(e.text) * ts + 34.0f * scale);
            const float pad = 10.0f * scale;
            const float rows = float(sc.legend.size()) + (sc.title.empty() ? 0.0f : 1.3f);
            const float x0 = 14.0f * scale, y0 = 14.0f * scale;
            boxes.push_back({x0, y0, x0 + w + 2 * pad, y0 + rows * line_h + 2 * pad});
            b.rect(x0, y0, x0 + w + 2 * pad, y0 + rows * line_h + 2 * pad, paper);
            b.frame(x0, y0, x0 + w + 2 * pad, y0 + rows * line_h + 2 * pad, std::max(1.0f, scale), edge);
            float y = y0 + pad;
            if (!sc.title.empty()) {
                b.text(sc.title, x0 + pad, y + 2.0f * ts, ts, ink);
                b.text(sc.title, x0 + pad + 0.6f * ts, y + 2.0f * ts, ts, ink);  // bold
                y += 1.3f * line_h;
            }
            for (const LegendEntry& e : sc.legend) {
                const float cy = y + 0.45f * line_h;
                if (e.swatch_is_line) b.seg(x0 + pad, cy, x0 + pad + 24.0f * scale, cy, 2.0f * std::max(0.6f, scale), e.colour);
                else b.rect(x0 + pad, cy - 6 * scale, x0 + pad + 24 * scale, cy + 6 * scale, e.colour);
                b.text(e.text, x0 + pad + 34.0f * scale, y + 2.0f * ts, ts, ink);
                y += line_h;
            }
        }

        // Scale bar, bottom left: measured at the camera target along the screen's horizontal.
        if (sc.scale_bar_m > 0) {
            const Mat4f V = view_matrix(sc.camera);
            Vec3f right(V(0, 0), V(0, 1), 0.0f);
            if (right.norm() > 1e-4f) {
                right.normalize();
                const Vec3f a = sc.camera.target, e = a + right * float(sc.scale_bar_m);
                const auto na = project_ndc(sc.camera, aspect, a), ne = project_ndc(sc.camera, aspect, e);
                if (na && ne) {
                    const float len_px = std::abs(ne->x() - na->x()) * 0.5f * b.w;
                    if (len_px > 4.0f && len_px < b.w * 0.8f) {
                        const float x0 = 24.0f * scale, y1 = b.h - 22.0f * scale, hbar = 8.0f * scale;
                        boxes.push_back({x0 - 8 * scale, y1 - hbar - line_h - 12 * scale, x0 + len_px + 8 * scale, y1 + 8 * scale});
                        b.rect(x0 - 8 * scale, y1 - hbar - line_h - 12 * scale, x0 + len_px + 8 * scale, y1 + 8 * scale, paper);
                        for (int k = 0; k < 4; ++k)
                            b.rect(x0 + len_px * k / 4, y1 - hbar, x0 + len_px * (k + 1) / 4, y1,
                                   k % 2 ? Rgba{1, 1, 1, 1} : ink);
                        b.frame(x0, y1 - hbar, x0 + len_px, y1, std::max(1.0f, scale), ink);
                        char txt[32];
                        if (sc.scale_bar_m >= 1.0) std::snprintf(txt, sizeof txt, "%g m", sc.scale_bar_m);
                        else std::snprintf(txt, sizeof txt, "%g cm", sc.scale_bar_m * 100.0);
                        b.text(txt, x0, y1 - hbar - line_h - 2 * scale + 2.0f * ts, ts, ink);
                    }
                }
            }
        }

        // North arrow, top right: the projected +y direction at the target.
        if (sc.north_arrow) {
            const Vec3f a = sc.camera.target;
            const float k = (sc.camera.target - sc.camera.eye).norm() * 0.05f + 0.1f;
            const auto na = project_ndc(sc.camera, aspect, a), nn = project_ndc(sc.camera, aspect, a + Vec3f(0, k, 0));
            if (na && nn) {
                float dx = (nn->x() - na->x()) * b.w, dy = -(nn->y() - na->y()) * b.h;
                const float l = std::sqrt(dx * dx + dy * dy);
                if (l > 1e-3f) {
                    dx /= l;
                    dy /= l;
                    const float r = 26.0f * scale, cx = b.w - 46.0f * scale, cy = 50.0f * scale;
                    boxes.push_back({cx - r - 8 * scale, cy - r - 8 * scale, cx + r + 8 * scale, cy + r + 8 * scale + line_h});
                    b.rect(cx - r - 8 * scale, cy - r - 8 * scale, cx + r + 8 * scale, cy + r + 8 * scale + line_h, paper);
                    const float tx = cx + dx * r, ty = cy + dy * r;   // tip
                    const float bx = cx - dx * r, by = cy - dy * r;   // tail
                    const float px = -dy * r * 0.45f, py = dx * r * 0.45f;
                    b.px(tx, ty, ink); b.px(bx + px, by + py, ink); b.px(cx - dx * r * 0.4f, cy - dy * r * 0.4f, ink);
                    b.px(tx, ty, Rgba{0.55f, 0.55f, 0.58f, 1}); b.px(cx - dx * r * 0.4f, cy - dy * r * 0.4f, Rgba{0.55f, 0.55f, 0.58f, 1});
                    b.px(bx - px, by - py, Rgba{0.55f, 0.55f, 0.58f, 1});
                    b.text("N", cx - text_width("N") * ts * 0.5f, cy + r + 2.0f * ts, ts, ink);
                }
            }
        }

        // Colour bars, bottom right, stacked upwards: title, the ramp, ticks under it.
        {
            const float bar_w = 300.0f * scale, bar_h = 14.0f * scale, pad = 10.0f * scale;
            float bottom = b.h - 14.0f * scale;
            for (const SceneColourBar& cb : sc.colour_bars) {
                if (cb.colours.size() < 2 || !(cb.value_max > cb.value_min)) continue;
                const float box_h = pad + line_h + 4 * scale + bar_h + 4 * scale + line_h + pad;
                const float x0 = b.w - 14.0f * scale - bar_w - 2 * pad, y0 = bottom - box_h;
                boxes.push_back({x0, y0, x0 + bar_w + 2 * pad, bottom});
                b.rect(x0, y0, x0 + bar_w + 2 * pad, bottom, paper);
                b.frame(x0, y0, x0 + bar_w + 2 * pad, bottom, std::max(1.0f, scale), edge);
                b.text(cb.title, x0 + pad, y0 + pad + 2.0f * ts, ts, ink);
                const float bx = x0 + pad, by = y0 + pad + line_h + 4 * scale;
                const size_t n = cb.colours.size() - 1;
                for (size_t k = 0; k < n; ++k)
                    b.hgrad(bx + bar_w * k / n, by, bx + bar_w * (k + 1) / n, by + bar_h, cb.colours[k], cb.colours[k + 1]);
                b.frame(bx, by, bx + bar_w, by + bar_h, std::max(1.0f, scale), ink);
                for (double v : cb.ticks) {
                    const float f = float((v - cb.value_min) / (cb.value_max - cb.value_min));
                    if (f < -1e-4f || f > 1.0001f) continue;
                    const float tx = bx + bar_w * std::clamp(f, 0.0f, 1.0f);
                    b.rect(tx - 0.5f * std::max(1.0f, scale), by + bar_h, tx + 0.5f * std::max(1.0f, scale),
                           by + bar_h + 4 * scale, ink);
                    char txt[32];
                    std::snprintf(txt, sizeof txt, "%g%s", v, (cb.open_top && f > 0.999f) ? "+" : "");
                    const float tw = text_width(txt) * ts;
                    const float lx = std::clamp(tx - 0.5f * tw, bx - pad * 0.5f, bx + bar_w + pad * 0.5f - tw);
                    b.text(txt, lx, by + bar_h + 5 * scale + 2.0f * ts, ts, ink);
                }
                bottom = y0 - 8.0f * scale;
            }
        }

        // World-anchored labels: tags (command numbers, start, stop) in
        // small boxes above their anchors; halo text (grid, contours, zone
        // names) on them. Drawn after the fixed overlays and kept clear of
        // them: a tag or a zone name under the legend moves just past it, with
        // a leader line to its anchor; a grid or contour number there is left out.
        const std::vector<PixelRect>& fixed = boxes;
        const float clear_margin = 3.0f * scale;
        for (const SceneLabel& l : sc.labels) {
            const auto n = project_ndc(sc.camera, aspect, l.anchor);
            if (!n || std::abs(n->x()) > 1.2f || std::abs(n->y()) > 1.2f || n->z() > 1.0f) continue;
            const float x = (n->x() * 0.5f + 0.5f) * b.w + l.offset_px.x() * scale;
            const float y = (0.5f - n->y() * 0.5f) * b.h + l.offset_px.y() * scale;
            const float ax = (n->x() * 0.5f + 0.5f) * b.w, ay = (0.5f - n->y() * 0.5f) * b.h;  // the anchor
            const float s = ts * l.size;
            const float tw = text_width(l.text) * s;
            const bool movable = l.style == SceneLabel::Style::Tag || l.kind == "zone";
            // Moved: a line back to the anchor, unless the anchor itself is under an overlay.
            auto leader = [&](const PixelRect& from, const PixelRect& to) {
                if (from.x0 == to.x0 && from.y0 == to.y0) return;
                for (const PixelRect& f : fixed)
                    if (ax >= f.x0 && ax <= f.x1 && ay >= f.y0 && ay <= f.y1) return;
                const float cx = std::clamp(ax, to.x0, to.x1), cy = std::clamp(ay, to.y0, to.y1);
                b.seg(cx, cy, ax, ay, 0.75f * std::max(1.0f, scale), l.colour);
            };
            if (l.style == SceneLabel::Style::Halo) {  // kept inside the image (a zone seen only at an edge)
                const float m = 4.0f * scale;
                const PixelRect want{std::clamp(x - tw * 0.5f, m, std::max(m, b.w - m - tw)),
                                     std::clamp(y - 4.5f * s, m, std::max(m, b.h - m - 9.0f * s)), 0, 0};
                const PixelRect r{want.x0, want.y0, want.x0 + tw, want.y0 + 9.0f * s};
                std::optional<PixelRect> placed = clear_of_boxes(r, fixed, b.w, b.h, clear_margin);
                if (!movable && placed && (placed->x0 != r.x0 || placed->y0 != r.y0)) placed.reset();
                if (!placed) continue;
                leader(r, *placed);
                b.halo_text(l.text, placed->x0, placed->y0, s, l.colour, halo);
                continue;
            }
            const float pad = 3.0f * s, lh = 11.0f * s;
            const PixelRect r{x - tw * 0.5f - pad, y - lh * 0.5f - pad * 0.5f, x + tw * 0.5f + pad,
                              y + lh * 0.5f - pad * 0.5f};
            const PixelRect p = clear_of_boxes(r, fixed, b.w, b.h, clear_margin).value_or(r);
            leader(r, p);
            b.rect(p.x0, p.y0, p.x1, p.y1, paper);
            b.frame(p.x0, p.y0, p.x1, p.y1, std::max(1.0f, scale), edge);
            b.text(l.text, p.x0 + pad, p.y0 + 2.0f * s, s, l.colour);
        }

        // Edge labels (grid numbers), where they do not run into the boxes above.
        {
            const float es = ts * 0.85f, margin = 5.0f * scale;
            for (const SceneScreenLabel& l : sc.screen_labels) {
                const float tw = text_width(l.text) * es, th = 9.0f * es;
                const float ax = (l.ndc_x * 0.5f + 0.5f) * b.w, ay = (0.5f - l.ndc_y * 0.5f) * b.h;
                float x0 = ax - l.align_x * tw, y0 = ay - (1.0f - l.align_y) * th;
                x0 = std::clamp(x0, margin, b.w - margin - tw);
                y0 = std::clamp(y0, margin, b.h - margin - th);
                const PixelRect r{x0, y0, x0 + tw, y0 + th};
                if (std::any_of(boxes.begin(), boxes.end(), [&](const PixelRect& bx) { return r.overlaps(bx, margin); }))
                    continue;
                b.halo_text(l.text, x0, y0, es, l.colour, halo);
            }
        }
    }
};

GlRenderer::GlRenderer() : impl_(std::make_unique<Impl>()) {}
GlRenderer::~GlRenderer() = default;

bool GlRenderer::init(std::string* error) {
    Impl& I = *impl_;
    I.mesh_prog = link(kMeshVs, kMeshFs, error);
    if (!I.mesh_prog) return false;
    I.flat_prog = link(kFlatVs, kFlatFs, error);
    if (!I.flat_prog) return false;
    I.u_mvp = glGetUniformLocation(I.mesh_prog, "u_mvp");
    I.u_light = glGetUniformLocation(I.mesh_prog, "u_light");
    I.u_alpha = glGetUniformLocation(I.mesh_prog, "u_alpha");
    I.u_lit = glGetUniformLocation(I.mesh_prog, "u_lit");
    glGenVertexArrays(1, &I.flat_vao);
    glGenBuffers(1, &I.flat_vbo);
    glBindVertexArray(I.flat_vao);
    glBindBuffer(GL_ARRAY_BUFFER, I.flat_vbo);
    glEnableVertexAttribArray(0);
    glVertexAttribPointer(0, 4, GL_FLOAT, GL_FALSE, sizeof(FlatVertex), (void*)offsetof(FlatVertex, p));
    glEnableVertexAttribArray(1);
    glVertexAttribPointer(1, 4, GL_FLOAT, GL_FALSE, sizeof(FlatVertex), (void*)offsetof(FlatVertex, c));
    glBindVertexArray(0);
    return true;
}

void GlRenderer::release() {
    Impl& I = *impl_;
    for (GpuMesh& g : I.meshes) {
        glDeleteVertexArrays(1, &g.vao);
        glDeleteBuffers(1, &g.vbo);
        glDeleteBuffers(1, &g.ibo);
    }
    I.meshes.clear();
    if (I.flat_vao) glDeleteVertexArrays(1, &I.flat_vao);
    if (I.flat_vbo) glDeleteBuffers(1, &I.flat_vbo);
    if (I.mesh_prog) glDeleteProgram(I.mesh_prog);
    if (I.flat_prog) glDeleteProgram(I.flat_prog);
    I = Impl{};
}

void GlRenderer::draw(const Scene& sc, int w, int h) {
    Impl& I = *impl_;
    const float aspect = float(w) / float(std::max(1, h));
    const float scale = std::max(0.4f, float(h) / 1080.0f);
    const Mat4f vp = projection_matrix(sc.camera, aspect) * view_matrix(sc.camera);

    glViewport(0, 0, w, h);
    glClearColor(sc.background.r, sc.background.g, sc.background.b, sc.background.a);
    glClearDepth(1.0);
    glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
    glEnable(GL_DEPTH_TEST);
    glDepthFunc(GL_LEQUAL);
    glDisable(GL_CULL_FACE);
    glEnable(GL_BLEND);
    glBlendFuncSeparate(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA, GL_ONE, GL_ONE_MINUS_SRC_ALPHA);

    if (I.meshes.size() < sc.meshes.size()) I.meshes.resize(sc.meshes.size());
    for (size_t i = 0; i < sc.meshes.size(); ++i)
        if (I.meshes[i].revision != sc.meshes[i].revision || !I.meshes[i].vao) I.upload(I.meshes[i], sc.meshes[i]);

    glUseProgram(I.mesh_prog);
    glUniformMatrix4fv(I.u_mvp, 1, GL_FALSE, vp.data());
    const Vec3f light = sc.light_dir.normalized();
    glUniform3f(I.u_light, light.x(), light.y(), light.z());
    // Opaque meshes, then the translucent ones (ghost rovers) without depth writes.
    for (int pass = 0; pass < 2; ++pass) {
        glDepthMask(pass == 0 ? GL_TRUE : GL_FALSE);
        for (size_t i = 0; i < sc.meshes.size(); ++i) {
            const SceneMesh& m = sc.meshes[i];
            if ((m.alpha < 1.0f) != (pass == 1) || I.meshes[i].count == 0) continue;
            glUniform1f(I.u_alpha, m.alpha);
            glUniform1i(I.u_lit, m.lit ? 1 : 0);
            glBindVertexArray(I.meshes[i].vao);
            glDrawElements(GL_TRIANGLES, I.meshes[i].count, GL_UNSIGNED_INT, nullptr);
        }
    }
    glBindVertexArray(0);
    glDepthMask(GL_TRUE);

    // Lines: depth-tested ones first, then those drawn on top.
    FlatBatch lines{{}, w, h};
    FlatBatch top{{}, w, h};
    for (const ScenePolyline& pl : sc.polylines) I.polyline(pl.on_top ? top : lines, pl, vp, scale);
    glDepthMask(GL_FALSE);
    I.draw_flat(lines.v);
    glDisable(GL_DEPTH_TEST);
    I.draw_flat(top.v);

    FlatBatch ov{{}, w, h};
    I.overlays(ov, sc, aspect, scale);
    I.draw_flat(ov.v);
    glDepthMask(GL_TRUE);
    glEnable(GL_DEPTH_TEST);
    glUseProgram(0);
}

}  // namespace traverse
