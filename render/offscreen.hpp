// Off-screen rendering without a display or GPU: an OSMesa (llvmpipe) GL 4.5
// compatibility-profile context, an anti-aliased render of a Scene into an
// image, and PNG output.
//
// Context choice: compatibility, not core, so the editor's headless mode can
// draw its ImGui panels with the OpenGL2 backend in this same context
// (platform-notes.md: ImGui's OpenGL3 backend cannot load GL under OSMesa).
// Anti-aliasing: a multisampled FBO resolved by a blit; if the driver offers
// no multisampling, 2x2 supersampling averaged on the CPU.
#pragma once

#include "render/gl_renderer.hpp"
#include "render/scene.hpp"

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace traverse {

struct Image {
    int width = 0, height = 0;
    std::vector<uint8_t> rgba;  // width * height * 4, top row first
};

class OffscreenContext {
public:
    // Creates and makes current a context; nullptr with a reason on failure.
    static std::unique_ptr<OffscreenContext> create(int width_px, int height_px, std::string* error);
    ~OffscreenContext();
    bool make_current();
    // The context's GL version string ("4.5 (Compatibility Profile) Mesa ...").
    std::string gl_version() const;

private:
    OffscreenContext() = default;
    void* ctx_ = nullptr;
    std::vector<uint8_t> buffer_;
    int width_ = 0, height_ = 0;
};

struct RenderOptions {
    int width_px = 1920, height_px = 1080;
    int samples = 4;  // MSAA samples; 1 = no anti-aliasing
};

// Draws the scene with `renderer` (initialised in the current context) into an
// image. Returns an empty image and a reason on failure.
Image render_image(GlRenderer& renderer, const Scene& scene, const RenderOptions& options, std::string* error);

// Writes an RGB PNG; returns "" or an error sentence.
std::string write_png(const std::string& path, const Image& image);
// The PNG file's bytes (as write_png writes them), "" for an empty image:
// for a writer that must not leave a half-written file (the editor's saves).
std::string png_data(const Image& image);

}  // namespace traverse
