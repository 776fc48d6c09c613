// Pixels from the off-screen renderer (OSMesa, no display): on a top view of
// a known drive the path is blue where the trajectory projects, the keep-out
// outline is red, the terrain is shaded (not one flat colour), the picture
// matches a small stored reference within a tolerance, and renders repeat
// bit for bit.
//
// Refresh the reference after an intended change of look:
//   TRAVERSE_UPDATE_REFERENCE=1 build/tests/traverse_tests --gtest_filter='RenderPixels.*'
#include "render_scenario.hpp"

#include "render/offscreen.hpp"

#include <gtest/gtest.h>
#include <stb_image.h>

#include <cstdlib>
#include <filesystem>

using namespace traverse;
using namespace traverse::render_test;

namespace {

const std::string kReference =
    (std::filesystem::path(__FILE__).parent_path() / "data" / "render_top_160x120.png").string();

const Fixture& fixture() {
    static const Fixture f(hills());
    return f;
}

struct Rendered {
    Scene scene;
    Image image;
};

Rendered render_top(int w, int h, int samples = 4) {
    unsetenv("DISPLAY");  // must not need one
    SceneOptions so;
    so.view = ViewKind::Top;
    so.width_px = w;
    so.height_px = h;
    so.labels = false;  // keep the path visible for the pixel checks
    so.grid = false;    // overlays off: this test looks at the map itself
    so.contours = false;
    Rendered r{fixture().scene(so), {}};
    r.scene.legend.clear();  // overlays off: this test looks at the map itself
    r.scene.title.clear();
    r.scene.scale_bar_m = 0;
    r.scene.north_arrow = false;
    std::string err;
    auto ctx = OffscreenContext::create(w, h, &err);
    EXPECT_TRUE(ctx) << err;
    if (!ctx) return r;
    GlRenderer gl;
    EXPECT_TRUE(gl.init(&err)) << err;
    RenderOptions ro{w, h, samples};
    r.image = render_image(gl, r.scene, ro, &err);
    EXPECT_FALSE(r.image.rgba.empty()) << err;
    gl.release();
    return r;
}

struct Px {
    int r, g, b;
};
Px at(const Image& im, int x, int y) {
    const uint8_t* p = &im.rgba[(size_t(y) * im.width + x) * 4];
    return {p[0], p[1], p[2]};
}

// Pixel of a site point in the image (top row first).
std::pair<int, int> pixel_of(const Rendered& r, const Vec3& p_site) {
    const float aspect = float(r.image.width) / float(r.image.height);
    const auto n = project_ndc(r.scene.camera, aspect, (p_site - r.scene.origin_m).cast<float>());
    return {int((n->x() * 0.5f + 0.5f) * r.image.width), int((0.5f - n->y() * 0.5f) * r.image.height)};
}

// Is there a pixel matching `pred` within `radius` pixels of (x, y)?
template <typename P>
bool near(const Image& im, int x, int y, int radius, P pred) {
    for (int dy = -radius; dy <= radius; ++dy)
        for (int dx = -radius; dx <= radius; ++dx) {
            const int xx = x + dx, yy = y + dy;
            if (xx >= 0 && yy >= 0 && xx < im.width && yy < im.height && pred(at(im, xx, yy))) return true;
        }
    return false;
}

bool blue(Px p) { return p.b > 150 && p.b > p.r + 60 && p.b > p.g + 40; }
bool red(Px p) { return p.r > 150 && p.g < 90 && p.b < 90; }

}  // namespace

TEST(RenderPixels, ContextIsCompatibilityProfileWithoutDisplay) {
    unsetenv("DISPLAY");
    std::string err;
    auto ctx = OffscreenContext::create(64, 64, &err);
    ASSERT_TRUE(ctx) << err;
    const std::string v = ctx->gl_version();
    EXPECT_NE(v.find("Compatibility"), std::string::npos) << v;
}

TEST(RenderPixels, TopViewShowsBluePathRedKeepOutAndShadedTerrain) {
    const Rendered r = render_top(480, 360);
    ASSERT_FALSE(r.image.rgba.empty());
    const Fixture& f = fixture();
    // Blue where the trajectory projects, away from the rover bodies at the command ends.
    int checked = 0, hits = 0;
    for (size_t i = 0; i < f.rehearsal.samples.size(); i += 10) {
        const Vec3 p = p_site_rover(f.rehearsal.samples[i].state);
        bool near_rover = false;
        for (size_t c = 0; c < f.rehearsal.command_first_sample.size(); ++c) {
            const size_t e = c + 1 < f.rehearsal.command_first_sample.size() ? f.rehearsal.command_first_sample[c + 1]
                                                                            : f.rehearsal.samples.size() - 1;
            near_rover |= (p_site_rover(f.rehearsal.samples[e].state) - p).head<2>().norm() < 1.3;
        }
        if (near_rover) continue;
        const auto [x, y] = pixel_of(r, p);
        ++checked;
        hits += near(r.image, x, y, 1, blue);
    }
    ASSERT_GT(checked, 20);
    EXPECT_EQ(hits, checked);
    // Red on the keep-out outline, at the middle of every edge.
    const Ring& ring = f.zones[0].parts[0].outer;
    for (size_t i = 0; i < ring.size(); ++i) {
        const Vec2 m = 0.5 * (ring[i] + ring[(i + 1) % ring.size()]);
        const auto [x, y] = pixel_of(r, Vec3(m.x(), m.y(), *f.terrain.height_at(m.x(), m.y())));
        EXPECT_TRUE(near(r.image, x, y, 1, red)) << "edge " << i;
    }
    // ... and not red in the middle of the zone (an outline, not a fill).
    const auto [cx, cy] = pixel_of(r, Vec3(-0.75, 1.5, *f.terrain.height_at(-0.75, 1.5)));
    EXPECT_FALSE(red(at(r.image, cx, cy)));
    // Shaded terrain: luminance varies over an empty patch of ground.
    double sum = 0, sum2 = 0;
    int n = 0;
    for (int y = 5; y < 60; ++y)
        for (int x = r.image.width - 90; x < r.image.width - 5; ++x) {
            const Px p = at(r.image, x, y);
            const double l = 0.3 * p.r + 0.59 * p.g + 0.11 * p.b;
            sum += l;
            sum2 += l * l;
            ++n;
        }
    const double mean = sum / n, sd = std::sqrt(std::max(0.0, sum2 / n - mean * mean));
    EXPECT_GT(mean, 40.0);  // lit, not black
    EXPECT_GT(sd, 4.0);     // not flat-coloured
}

TEST(RenderPixels, RendersAreDeterministic) {
    const Rendered a = render_top(200, 150);
    const Rendered b = render_top(200, 150);
    ASSERT_FALSE(a.image.rgba.empty());
    EXPECT_TRUE(a.image.rgba == b.image.rgba);
}

TEST(RenderPixels, MatchesTheStoredReferenceImage) {
    const Rendered r = render_top(160, 120);
    ASSERT_FALSE(r.image.rgba.empty());
    if (std::getenv("TRAVERSE_UPDATE_REFERENCE")) {
        ASSERT_EQ(write_png(kReference, r.image), "");
        GTEST_SKIP() << "reference written: " << kReference;
    }
    int w = 0, h = 0, ch = 0;
    unsigned char* ref = stbi_load(kReference.c_str(), &w, &h, &ch, 3);
    ASSERT_NE(ref, nullptr) << kReference << " missing (see this file's header to create it)";
    ASSERT_EQ(w, 160);
    ASSERT_EQ(h, 120);
    double total = 0;
    int far_off = 0;
    for (int i = 0; i < w * h; ++i) {
        int d = 0;
        for (int c = 0; c < 3; ++c) d = std::max(d, std::abs(int(ref[i * 3 + c]) - int(r.image.rgba[i * 4 + c])));
        total += d;
        far_off += d > 48;
    }
    stbi_image_free(ref);
    EXPECT_LT(total / (w * h), 3.0);     // mean max-channel difference
    EXPECT_LT(far_off, w * h / 100);     // under 1 % of pixels clearly different
}

TEST(RenderPixels, SizesFromThumbnailToLarge) {
    for (auto [w, h] : {std::pair{32, 24}, std::pair{1280, 720}}) {
        const Rendered r = render_top(w, h, 4);
        ASSERT_EQ(r.image.width, w);
        ASSERT_EQ(r.image.height, h);
        ASSERT_EQ(r.image.rgba.size(), size_t(w) * h * 4);
    }
}
