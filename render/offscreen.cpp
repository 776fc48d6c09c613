#define GL_GLEXT_PROTOTYPES 1
#include "render/offscreen.hpp"

#include <GL/osmesa.h>
#include <GL/gl.h>
#include <GL/glext.h>
#include <stb_image_write.h>

#include <algorithm>

namespace traverse {

std::unique_ptr<OffscreenContext> OffscreenContext::create(int w, int h, std::string* error) {
    std::unique_ptr<OffscreenContext> c(new OffscreenContext());
    const int attribs[] = {OSMESA_FORMAT, OSMESA_RGBA, OSMESA_DEPTH_BITS, 24, OSMESA_STENCIL_BITS, 0,
                           OSMESA_ACCUM_BITS, 0, OSMESA_PROFILE, OSMESA_COMPAT_PROFILE,
                           OSMESA_CONTEXT_MAJOR_VERSION, 4, OSMESA_CONTEXT_MINOR_VERSION, 5, 0};
    OSMesaContext ctx = OSMesaCreateContextAttribs(attribs, nullptr);
    if (!ctx) {
        const int fallback[] = {OSMESA_FORMAT, OSMESA_RGBA, OSMESA_DEPTH_BITS, 24, OSMESA_PROFILE,
                                OSMESA_COMPAT_PROFILE, OSMESA_CONTEXT_MAJOR_VERSION, 3,
                                OSMESA_CONTEXT_MINOR_VERSION, 3, 0};
        ctx = OSMesaCreateContextAttribs(fallback, nullptr);
    }
    if (!ctx) {
        if (error) *error = "cannot create an OSMesa OpenGL 3.3+ compatibility context";
        return nullptr;
    }
    c->ctx_ = ctx;
    c->width_ = std::max(1, w);
    c->height_ = std::max(1, h);
    c->buffer_.assign(size_t(c->width_) * c->height_ * 4, 0);
    if (!c->make_current()) {
        if (error) *error = "OSMesaMakeCurrent failed";
        return nullptr;
    }
    return c;
}

OffscreenContext::~OffscreenContext() {
    if (ctx_) OSMesaDestroyContext(static_cast<OSMesaContext>(ctx_));
}

bool OffscreenContext::make_current() {
    return OSMesaMakeCurrent(static_cast<OSMesaContext>(ctx_), buffer_.data(), GL_UNSIGNED_BYTE, width_, height_);
}

std::string OffscreenContext::gl_version() const {
    const GLubyte* v = glGetString(GL_VERSION);
    return v ? reinterpret_cast<const char*>(v) : "";
}

namespace {

struct Fbo {
    GLuint fbo = 0, colour = 0, depth = 0;
    ~Fbo() {
        if (depth) glDeleteRenderbuffers(1, &depth);
        if (colour) glDeleteRenderbuffers(1, &colour);
        if (fbo) glDeleteFramebuffers(1, &fbo);
    }
    bool make(int w, int h, int samples, bool with_depth) {
        glGenFramebuffers(1, &fbo);
        glBindFramebuffer(GL_FRAMEBUFFER, fbo);
        glGenRenderbuffers(1, &colour);
        glBindRenderbuffer(GL_RENDERBUFFER, colour);
        glRenderbufferStorageMultisample(GL_RENDERBUFFER, samples, GL_RGBA8, w, h);
        glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, colour);
        if (with_depth) {
            glGenRenderbuffers(1, &depth);
            glBindRenderbuffer(GL_RENDERBUFFER, depth);
            glRenderbufferStorageMultisample(GL_RENDERBUFFER, samples, GL_DEPTH_COMPONENT24, w, h);
            glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, depth);
        }
        return glCheckFramebufferStatus(GL_FRAMEBUFFER) == GL_FRAMEBUFFER_COMPLETE;
    }
};

}  // namespace

Image render_image(GlRenderer& renderer, const Scene& scene, const RenderOptions& o, std::string* error) {
    Image img;
    const int w = std::max(1, o.width_px), h = std::max(1, o.height_px);
    GLint max_samples = 0, max_size = 0;
    glGetIntegerv(GL_MAX_SAMPLES, &max_samples);
    glGetIntegerv(GL_MAX_RENDERBUFFER_SIZE, &max_size);
    if (w > max_size || h > max_size) {
        if (error) *error = "image size " + std::to_string(w) + "x" + std::to_string(h) + " is larger than the "
                            "renderer's limit of " + std::to_string(max_size) + " pixels";
        return img;
    }
    const int samples = std::min<int>(std::max(1, o.samples), std::max(1, int(max_samples)));
    // Without multisampling, supersample 2x2 when it fits.
    const int ss = (samples < 2 && o.samples > 1 && 2 * w <= max_size && 2 * h <= max_size) ? 2 : 1;
    const int rw = w * ss, rh = h * ss;

    Fbo draw_fbo, resolve_fbo;
    if (!draw_fbo.make(rw, rh, samples > 1 ? samples : 0, true)) {
        if (error) *error = "cannot create the off-screen framebuffer";
        return img;
    }
    renderer.draw(scene, rw, rh);
    GLuint read_fbo = draw_fbo.fbo;
    if (samples > 1) {
        if (!resolve_fbo.make(rw, rh, 0, false)) {
            if (error) *error = "cannot create the resolve framebuffer";
            return img;
        }
        glBindFramebuffer(GL_READ_FRAMEBUFFER, draw_fbo.fbo);
        glBindFramebuffer(GL_DRAW_FRAMEBUFFER, resolve_fbo.fbo);
        glBlitFramebuffer(0, 0, rw, rh, 0, 0, rw, rh, GL_COLOR_BUFFER_BIT, GL_NEAREST);
        read_fbo = resolve_fbo.fbo;
    }
    std::vector<uint8_t> raw(size_t(rw) * rh * 4);
    glBindFramebuffer(GL_READ_FRAMEBUFFER, read_fbo);
    glPixelStorei(GL_PACK_ALIGNMENT, 1);
    glReadPixels(0, 0, rw, rh, GL_RGBA, GL_UNSIGNED_BYTE, raw.data());
    glBindFramebuffer(GL_FRAMEBUFFER, 0);

    // GL rows are bottom-up; the image is top row first.
    img.width = w;
    img.height = h;
    img.rgba.resize(size_t(w) * h * 4);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x)
            for (int c = 0; c < 4; ++c) {
                int sum = 0;
                for (int dy = 0; dy < ss; ++dy)
                    for (int dx = 0; dx < ss; ++dx)
                        sum += raw[(size_t(rh - 1 - (y * ss + dy)) * rw + (x * ss + dx)) * 4 + c];
                img.rgba[(size_t(y) * w + x) * 4 + c] = uint8_t((sum + ss * ss / 2) / (ss * ss));
            }
    return img;
}

std::string png_data(const Image& img) {
    std::string out;
    if (img.width <= 0 || img.height <= 0) return out;
    std::vector<uint8_t> rgb(size_t(img.width) * img.height * 3);
    for (size_t i = 0, n = size_t(img.width) * img.height; i < n; ++i)
        for (int c = 0; c < 3; ++c) rgb[i * 3 + c] = img.rgba[i * 4 + c];
    stbi_flip_vertically_on_write(0);
    stbi_write_png_compression_level = 2;  // as write_png
    stbi_write_png_to_func([](void* context, void* data, int size) {
        static_cast<std::string*>(context)->append(static_cast<const char*>(data), size_t(size));
    }, &out, img.width, img.height, 3, rgb.data(), img.width * 3);
    return out;
}

std::string write_png(const std::string& path, const Image& img) {
    if (img.width <= 0 || img.height <= 0) return path + ": nothing to write (empty image)";
    std::vector<uint8_t> rgb(size_t(img.width) * img.height * 3);
    for (size_t i = 0, n = size_t(img.width) * img.height; i < n; ++i)
        for (int c = 0; c < 3; ++c) rgb[i * 3 + c] = img.rgba[i * 4 + c];
    // Our rows are already top-first, so no stbi_flip_vertically_on_write here.
    stbi_flip_vertically_on_write(0);
    stbi_write_png_compression_level = 2;  // 1080p at level 8 costs ~0.5 s; level 2 is ~4x faster, ~20 % larger
    if (!stbi_write_png(path.c_str(), img.width, img.height, 3, rgb.data(), img.width * 3))
        return path + ": cannot write the PNG file (does the folder exist and is it writable?)";
    return "";
}

}  // namespace traverse
