// The dispersion layer of a scene: where the Monte Carlo samples end, the
// 95 % ellipse round them and, for each keep-out zone, the probability of
// entering it with its interval.
#include "render/scene.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace traverse {
namespace {

constexpr Rgba kEndColour{0.95f, 0.20f, 0.75f, 0.9f};      // sampled ends: magenta-pink
constexpr Rgba kEllipseColour{1.00f, 0.85f, 0.05f, 1.0f};  // the 95 % ellipse: yellow
constexpr Rgba kEdge{0.05f, 0.05f, 0.05f, 0.8f};

Vec3f local(const Vec3& p, const Vec3& origin) { return (p - origin).cast<float>(); }

double ground_z(const Terrain& t, double x, double y) { return t.height_at(x, y).value_or(t.min_m().z()); }

}  // namespace

void add_dispersion_layer(Scene& sc, const DispersionLayer& L, const Terrain& t, const std::vector<Zone>* keepout,
                          std::vector<Vec3>& frame) {
    const Vec3& O = sc.origin_m;
    const double lift = 0.04;
    // The ellipse, draped: a dark edge under the yellow line.
    std::vector<Vec3f> ring;
    const double a = deg_to_rad(L.angle_deg), ca = std::cos(a), sa = std::sin(a);
    for (int k = 0; k < 96; ++k) {
        const double th = 2.0 * kPi * k / 96;
        const double u = L.semi_major_m * std::cos(th), v = L.semi_minor_m * std::sin(th);
        const double x = L.ellipse_centre_m.x() + ca * u - sa * v, y = L.ellipse_centre_m.y() + sa * u + ca * v;
        const Vec3 p(x, y, ground_z(t, x, y) + lift);
        ring.push_back(local(p, O));
        frame.push_back(p);
    }
    // Sampled ends: small diamonds, sized to the spread (a few centimetres).
    const double arm = std::clamp(0.06 * std::max(L.semi_major_m, 0.05), 0.01, 0.08);
    for (const Vec2& e : L.end_points_m) {
        const double z = ground_z(t, e.x(), e.y()) + lift;
        sc.polylines.push_back({"dispersion end",
                                {local(Vec3(e.x() + arm, e.y(), z), O), local(Vec3(e.x(), e.y() + arm, z), O),
                                 local(Vec3(e.x() - arm, e.y(), z), O), local(Vec3(e.x(), e.y() - arm, z), O)},
                                kEndColour, 2.0f, true, true});
    }
    if (L.semi_major_m > 0) {
        sc.polylines.push_back({"dispersion ellipse edge", ring, kEdge, 5.5f, true, true});
        sc.polylines.push_back({"dispersion ellipse 95%", ring, kEllipseColour, 3.0f, true, true});
    }
    char buf[160];
    std::snprintf(buf, sizeof buf, "dispersion: %d sampled end positions", L.samples);
    sc.legend.push_back({buf, kEndColour, false});
    sc.legend.push_back({"95 % end-position ellipse", kEllipseColour, true});
    // Each zone's probability, under its name.
    if (!keepout) return;
    for (const DispersionLayer::ZoneProbability& zp : L.zones) {
        const auto z = std::find_if(keepout->begin(), keepout->end(), [&](const Zone& k) { return k.name == zp.zone; });
        if (z == keepout->end() || z->parts.empty()) continue;
        const Vec2 c = 0.5 * (z->min_m + z->max_m);
        if (zp.probability == 0.0)
            std::snprintf(buf, sizeof buf, "P(enter) = 0 (< %.1f %%)", 100.0 * zp.hi);
        else
            std::snprintf(buf, sizeof buf, "P(enter) = %.1f %% (%.1f-%.1f)", 100.0 * zp.probability, 100.0 * zp.lo,
                          100.0 * zp.hi);
        SceneLabel l{buf, local(Vec3(c.x(), c.y(), ground_z(t, c.x(), c.y()) + 0.1), O), {0.55f, 0.0f, 0.35f, 1},
                     SceneLabel::Style::Tag, 0.9f, "zone probability"};
        l.offset_px = Eigen::Vector2f(0, 30);
        sc.labels.push_back(l);
    }
}

}  // namespace traverse
