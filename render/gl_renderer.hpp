// Draws any Scene into the current OpenGL context and framebuffer (MuJoCo's
// mjr_ layer): the off-screen OSMesa context of `traverse render` and the
// editor's window use this same class.
//
// Needs GL 3.3 (core or compatibility). We create a 4.5 *compatibility*
// context off-screen so that the editor's ImGui OpenGL2 backend can share it
// (platform-notes.md); this renderer only uses 3.3 core calls, shaders and
// VAOs, so it also runs in a core-profile window.
//
// Wide lines are expanded to triangles on the CPU in screen space (core
// profiles do not have glLineWidth > 1), overlays (labels, legend, scale bar,
// north arrow) are screen-space triangles, text is stb_easy_font's quads.
#pragma once

#include "render/scene.hpp"

#include <cstdint>
#include <memory>
#include <string>

namespace traverse {

class GlRenderer {
public:
    GlRenderer();
    ~GlRenderer();
    GlRenderer(const GlRenderer&) = delete;
    GlRenderer& operator=(const GlRenderer&) = delete;

    // Compiles the shaders in the current context. Returns false with a reason.
    bool init(std::string* error);
    // Draws the scene into the bound framebuffer, viewport (0, 0, width, height).
    // Meshes are uploaded once and kept while their revision does not change.
    void draw(const Scene& scene, int width_px, int height_px);
    // Frees the GPU objects (call with the context current).
    void release();

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace traverse
