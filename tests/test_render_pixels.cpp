// Pixels from the off-screen renderer (OSMesa, no display): on a top view of
// a known drive the path is blue where the trajectory projects, the keep-out
// outline is red, the terrain is shaded (not one flat colour), a thumbnail
// has those colours where the drive and the zone are and ground everywhere
// else, and renders repeat bit for bit.
#include "render_scenario.hpp"

#include "render/offscreen.hpp"

#include <gtest/gtest.h>

#include <cstdlib>

using namespace traverse;
using namespace traverse::render_test;

namespace {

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
    Rendered r{hills_fixture().scene(so), {}};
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
    const Fixture& f = hills_fixture();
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

// What a thumbnail must show, pixel by pixel, from the drive and the zone
// alone (no stored picture: a reference the program wrote itself only says
// the picture has not changed, not that it is right). Blue only on the
// centre path and all along it, red only on the zone's outline, and the
// ground elsewhere: away from every overlay and rover, no pixel is blue, red
// or track-green, and each is lit terrain.
TEST(RenderPixels, AThumbnailShowsThePathTheZoneAndTheGroundWhereTheyAre) {
    const Rendered r = render_top(160, 120);
    ASSERT_FALSE(r.image.rgba.empty());
    const Fixture& f = hills_fixture();
    using P2 = Eigen::Vector2d;
    auto px = [&](const Vec3& p) {
        const auto [x, y] = pixel_of(r, p);
        return P2(x + 0.5, y + 0.5);
    };
    auto seg_distance = [](const P2& p, const P2& a, const P2& b) {
        const P2 ab = b - a;
        const double t = ab.squaredNorm() > 0 ? std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0) : 0.0;
        return (a + t * ab - p).norm();
    };
    auto line_distance = [&](const P2& p, const std::vector<P2>& line, bool closed) {
        double d = 1e9;
        for (size_t i = 0; i + 1 < line.size(); ++i) d = std::min(d, seg_distance(p, line[i], line[i + 1]));
        if (closed && line.size() > 2) d = std::min(d, seg_distance(p, line.back(), line.front()));
        return d;
    };
    const auto& S = f.rehearsal.samples;
    std::vector<P2> path, track_l, track_r, zone, rovers;
    for (const Sample& s : S) {
        path.push_back(px(p_site_rover(s.state)));
        track_l.push_back(px(s.contact_m[1]));
        track_r.push_back(px(s.contact_m[4]));
    }
    for (const Vec2& v : f.zones[0].parts[0].outer) zone.push_back(px(Vec3(v.x(), v.y(), *f.terrain.height_at(v.x(), v.y()))));
    for (size_t c = 0; c < f.rehearsal.command_first_sample.size(); ++c) {
        const size_t e = c + 1 < f.rehearsal.command_first_sample.size() ? f.rehearsal.command_first_sample[c + 1]
                                                                        : S.size() - 1;
        rovers.push_back(px(p_site_rover(S[e].state)));
    }
    rovers.push_back(px(p_site_rover(S.front().state)));
    // The rover's half-diagonal (about 1 m) in pixels, from the image scale along the path.
    const double px_per_m = (path.back() - px(p_site_rover(S.back().state) + Vec3(1, 0, 0))).norm();
    ASSERT_GT(px_per_m, 3.0) << "the drive must be more than a few pixels across";
    const double rover_px = 1.1 * px_per_m + 2.0;
    auto near_rover = [&](const P2& p) {
        for (const P2& q : rovers)
            if ((p - q).norm() < rover_px) return true;
        return false;
    };
    auto green = [](Px p) { return p.g > 150 && p.g > p.r + 60 && p.g > p.b + 60; };
    int blue_px = 0, red_px = 0, ground_px = 0;
    for (int y = 0; y < r.image.height; ++y)
        for (int x = 0; x < r.image.width; ++x) {
            const P2 p(x + 0.5, y + 0.5);
            const Px c = at(r.image, x, y);
            const double d_path = line_distance(p, path, false);
            const double d_zone = line_distance(p, zone, true);
            const double d_track = std::min(line_distance(p, track_l, false), line_distance(p, track_r, false));
            const bool rover = near_rover(p);
            if (blue(c)) {
                ++blue_px;
                EXPECT_TRUE(d_path < 2.5 || rover) << "blue off the path at " << x << "," << y;
            }
            if (red(c)) {
                ++red_px;
                EXPECT_TRUE(d_zone < 2.5 || rover) << "red off the zone outline at " << x << "," << y;
            }
            if (d_path > 4 && d_zone > 4 && d_track > 4 && !rover) {
                ++ground_px;
                EXPECT_FALSE(blue(c) || red(c) || green(c)) << "overlay colour on bare ground at " << x << "," << y;
                const double lum = 0.3 * c.r + 0.59 * c.g + 0.11 * c.b;
                EXPECT_GT(lum, 30.0) << "unlit ground at " << x << "," << y;
                EXPECT_GE(c.r + 8, c.b) << "the ground is warm (tan), not the blue-black background, at " << x << "," << y;
            }
        }
    EXPECT_GT(ground_px, 160 * 120 / 2) << "most of a top view is ground";
    // Blue all along the path (away from the rovers drawn over it), red on every edge.
    int checked = 0, hits = 0;
    for (size_t i = 0; i < S.size(); i += 10) {
        if (near_rover(path[i])) continue;
        ++checked;
        hits += near(r.image, int(path[i].x()), int(path[i].y()), 1, blue);
    }
    ASSERT_GT(checked, 10);
    EXPECT_EQ(hits, checked);
    for (size_t i = 0; i < zone.size(); ++i) {
        const P2 m = 0.5 * (zone[i] + zone[(i + 1) % zone.size()]);
        EXPECT_TRUE(near(r.image, int(m.x()), int(m.y()), 1, red)) << "zone edge " << i;
    }
    EXPECT_GT(blue_px, checked);
    EXPECT_GT(red_px, 4);
}

TEST(RenderPixels, SizesFromThumbnailToLarge) {
    for (auto [w, h] : {std::pair{32, 24}, std::pair{1280, 720}}) {
        const Rendered r = render_top(w, h, 4);
        ASSERT_EQ(r.image.width, w);
        ASSERT_EQ(r.image.height, h);
        ASSERT_EQ(r.image.rgba.size(), size_t(w) * h * 4);
    }
}
