#include "render/scene.hpp"

#include "sim/settle.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <atomic>
#include <cassert>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <unordered_map>

namespace traverse {

namespace {

std::atomic<uint64_t> g_revision{1};
uint64_t next_revision() { return g_revision.fetch_add(1); }

Vec3f local(const Vec3& p_site, const Vec3& origin) { return (p_site - origin).cast<float>(); }

Rgba lerp(const Rgba& a, const Rgba& b, float t) {
    return {a.r + (b.r - a.r) * t, a.g + (b.g - a.g) * t, a.b + (b.b - a.b) * t, a.a + (b.a - a.a) * t};
}

// Slope ramp: green (flat) -> yellow -> orange -> red (at slope_red_deg).
Rgba slope_colour(double slope_deg, double red_deg) {
    const float t = float(std::clamp(slope_deg / red_deg, 0.0, 1.0));
    static const Rgba stops[4] = {{0.35f, 0.62f, 0.35f, 1}, {0.88f, 0.84f, 0.35f, 1},
                                  {0.92f, 0.55f, 0.22f, 1}, {0.80f, 0.18f, 0.15f, 1}};
    const float s = t * 3.0f;
    const int i = std::min(2, int(s));
    return lerp(stops[i], stops[i + 1], s - float(i));
}

Rgba material_colour(int index) {
    static const Rgba table[] = {{0.62f, 0.48f, 0.36f, 1}, {0.85f, 0.72f, 0.50f, 1}, {0.45f, 0.40f, 0.38f, 1},
                                 {0.72f, 0.56f, 0.60f, 1}, {0.50f, 0.58f, 0.66f, 1}, {0.70f, 0.66f, 0.45f, 1}};
    if (index < 0) return {0.70f, 0.52f, 0.38f, 1};
    return table[(index + 1) % 6];
}

// The colour of zone `index` of a material map: its name's, from the first
// zone with that name (two polygons of sand are one colour).
Rgba material_colour_of(const MaterialMap& m, int index) {
    if (index >= 0)
        for (int k = 0; k < index; ++k)
            if (m.zones[size_t(k)].name == m.zones[size_t(index)].name) return material_colour(k);
    return material_colour(index);
}

// Helpers that append geometry to a mesh, posed by an affine transform (site frame).
struct MeshBuilder {
    SceneMesh& m;
    Vec3 origin;

    void tri(uint32_t a, uint32_t b, uint32_t c) { m.indices.insert(m.indices.end(), {a, b, c}); }
    uint32_t vertex(const Vec3& p_site, const Vec3& n_site, uint32_t rgba) {
        m.positions.push_back(local(p_site, origin));
        m.normals.push_back(n_site.normalized().cast<float>());
        m.colours.push_back(rgba);
        return uint32_t(m.positions.size() - 1);
    }
    // Box with centre c and half extents along the columns of axes (in `T`'s frame).
    void box(const Eigen::Affine3d& T, const Vec3& c, const Mat3& axes, const Vec3& half, const Rgba& col) {
        const uint32_t rgba = pack_rgba(col);
        for (int f = 0; f < 6; ++f) {
            const int k = f / 2;
            const double sgn = (f % 2) ? -1.0 : 1.0;
            const int u = (k + 1) % 3, v = (k + 2) % 3;
            const Vec3 n = axes.col(k) * sgn;
            const Vec3 fc = c + n * half[k];
            const Vec3 du = axes.col(u) * half[u], dv = axes.col(v) * half[v] * sgn;
            const Vec3 nw = T.linear() * n;
            const uint32_t i0 = vertex(T * (fc - du - dv), nw, rgba);
            vertex(T * (fc + du - dv), nw, rgba);
            vertex(T * (fc + du + dv), nw, rgba);
            vertex(T * (fc - du + dv), nw, rgba);
            tri(i0, i0 + 1, i0 + 2);
            tri(i0, i0 + 2, i0 + 3);
        }
    }
    // A bar from a to b, of width w (along `side`) and height h.
    void bar(const Eigen::Affine3d& T, const Vec3& a, const Vec3& b, const Vec3& side, double w, double h,
             const Rgba& col) {
        const Vec3 d = b - a;
        const double len = d.norm();
        if (len < 1e-6) return;
        Mat3 axes;
        axes.col(0) = d / len;
        axes.col(1) = (side - side.dot(axes.col(0)) * axes.col(0)).normalized();
        axes.col(2) = axes.col(0).cross(axes.col(1));
        box(T, 0.5 * (a + b), axes, Vec3(0.5 * len + 0.5 * w, 0.5 * w, 0.5 * h), col);
    }
    // A cylinder (wheel) with centre c, axis (unit), radius and width.
    void cylinder(const Eigen::Affine3d& T, const Vec3& c, const Vec3& axis, double r, double width,
                  const Rgba& tread, const Rgba& hub, int segments = 20) {
        Vec3 e1 = axis.unitOrthogonal(), e2 = axis.cross(e1);
        const uint32_t ct = pack_rgba(tread), ch = pack_rgba(hub);
        const Vec3 half = axis * (0.5 * width);
        for (int i = 0; i < segments; ++i) {
            const double a0 = 2 * kPi * i / segments, a1 = 2 * kPi * (i + 1) / segments;
            const Vec3 r0 = std::cos(a0) * e1 + std::sin(a0) * e2, r1 = std::cos(a1) * e1 + std::sin(a1) * e2;
            const uint32_t q = vertex(T * (c + r * r0 - half), T.linear() * r0, ct);
            vertex(T * (c + r * r1 - half), T.linear() * r1, ct);
            vertex(T * (c + r * r1 + half), T.linear() * r1, ct);
            vertex(T * (c + r * r0 + half), T.linear() * r0, ct);
            tri(q, q + 1, q + 2);
            tri(q, q + 2, q + 3);
            for (int s = 0; s < 2; ++s) {  // caps
                const Vec3 n = (s ? 1.0 : -1.0) * axis;
                const Vec3 off = s ? half : Vec3(-half);
                const uint32_t a = vertex(T * (c + off), T.linear() * n, ch);
                const uint32_t b = vertex(T * (c + off + r * r0), T.linear() * n, ch);
                const uint32_t d = vertex(T * (c + off + r * r1), T.linear() * n, ch);
                if (s) tri(a, b, d); else tri(a, d, b);
            }
        }
    }
};

Mat3 rot(const Vec3& axis, double a) { return Eigen::AngleAxisd(a, axis).toRotationMatrix(); }

Eigen::Affine3d T_site_rover(const RoverState& s) {
    Eigen::Affine3d T = Eigen::Affine3d::Identity();
    T.linear() = R_site_rover(s);
    T.translation() = p_site_rover(s);
    return T;
}

const Sample& command_end_sample(const Rehearsal& r, size_t c) {
    const size_t next = c + 1 < r.command_first_sample.size() ? r.command_first_sample[c + 1] : r.samples.size() - 1;
    return r.samples[std::min(next, r.samples.size() - 1)];
}

}  // namespace

uint32_t pack_rgba(const Rgba& c) {
    auto b = [](float v) { return uint32_t(std::lround(std::clamp(v, 0.0f, 1.0f) * 255.0f)); };
    return b(c.r) | (b(c.g) << 8) | (b(c.b) << 16) | (b(c.a) << 24);
}

Mat4f view_matrix(const Camera& c) {
    const Vec3f f = (c.target - c.eye).normalized();
    Vec3f up = c.up;
    if (std::abs(f.dot(up.normalized())) > 0.999f) up = Vec3f(0, 1, 0);
    const Vec3f s = f.cross(up).normalized();
    const Vec3f u = s.cross(f);
    Mat4f m = Mat4f::Identity();
    m.block<1, 3>(0, 0) = s.transpose();
    m.block<1, 3>(1, 0) = u.transpose();
    m.block<1, 3>(2, 0) = -f.transpose();
    m(0, 3) = -s.dot(c.eye);
    m(1, 3) = -u.dot(c.eye);
    m(2, 3) = f.dot(c.eye);
    return m;
}

Mat4f projection_matrix(const Camera& c, float aspect) {
    Mat4f p = Mat4f::Zero();
    const float n = c.near_m, f = c.far_m;
    if (c.projection == Camera::Projection::Orthographic) {
        const float h = c.ortho_half_height_m, w = h * aspect;
        p(0, 0) = 1.0f / w;
        p(1, 1) = 1.0f / h;
        p(2, 2) = -2.0f / (f - n);
        p(2, 3) = -(f + n) / (f - n);
        p(3, 3) = 1.0f;
    } else {
        const float t = 1.0f / std::tan(float(deg_to_rad(c.fov_y_deg)) * 0.5f);
        p(0, 0) = t / aspect;
        p(1, 1) = t;
        p(2, 2) = -(f + n) / (f - n);
        p(2, 3) = -2.0f * f * n / (f - n);
        p(3, 2) = -1.0f;
    }
    return p;
}

std::optional<Vec3f> project_ndc(const Camera& c, float aspect, const Vec3f& p) {
    const Eigen::Vector4f q = projection_matrix(c, aspect) * view_matrix(c) * p.homogeneous();
    if (q.w() <= 1e-6f) return std::nullopt;
    return q.head<3>() / q.w();
}

double nice_scale_bar_m(double visible_width_m) {
    const double target = std::max(visible_width_m / 5.0, 1e-3);
    const double p = std::pow(10.0, std::floor(std::log10(target)));
    double best = p;
    for (double k : {1.0, 2.0, 5.0, 10.0})
        if (k * p <= target) best = k * p;
    return best;
}

double nice_grid_spacing_m(double visible_width_m) {
    // The smallest 1, 2, 5 x 10^k at or above a tenth of the width: 5 to 10 lines across.
    const double target = std::max(visible_width_m / 10.0, 1e-3);
    const double p = std::pow(10.0, std::floor(std::log10(target)));
    for (double k : {1.0, 2.0, 5.0, 10.0})
        if (k * p >= target * (1.0 - 1e-9)) return k * p;
    return 10.0 * p;
}

double nice_contour_interval_m(double relief_m) {
    // The smallest 1, 2, 2.5, 5 x 10^k at or above a twentieth of the relief.
    // Consecutive steps differ by at most 2x, so 10 to 20 lines.
    const double target = std::max(relief_m / 20.0, 0.01);
    const double p = std::pow(10.0, std::floor(std::log10(target)));
    for (double k : {1.0, 2.0, 2.5, 5.0, 10.0})
        if (k * p >= target * (1.0 - 1e-9)) return k * p;
    return 10.0 * p;
}

Contours terrain_contours(const Terrain& t, const Vec2& lo_in, const Vec2& hi_in, int max_samples) {
    Contours out;
    const Vec2 lo = lo_in.cwiseMax(t.min_m().head<2>()), hi = hi_in.cwiseMin(t.max_m().head<2>());
    if (!(hi.x() > lo.x()) || !(hi.y() > lo.y())) return out;
    // A regular grid of height samples, at most max_samples along the longer side.
    const double longer = std::max(hi.x() - lo.x(), hi.y() - lo.y());
    const double step = longer / std::max(2, max_samples - 1);
    const int nx = std::max(2, int(std::ceil((hi.x() - lo.x()) / step)) + 1);
    const int ny = std::max(2, int(std::ceil((hi.y() - lo.y()) / step)) + 1);
    const double dx = (hi.x() - lo.x()) / (nx - 1), dy = (hi.y() - lo.y()) / (ny - 1);
    out.samples_x = nx;
    out.samples_y = ny;
    const double nan = std::numeric_limits<double>::quiet_NaN();
    std::vector<double> h(size_t(nx) * ny, nan);
    double zmin = std::numeric_limits<double>::infinity(), zmax = -zmin;
    for (int j = 0; j < ny; ++j)
        for (int i = 0; i < nx; ++i)
            if (const auto z = t.height_at(lo.x() + i * dx, lo.y() + j * dy)) {
                h[size_t(j) * nx + i] = *z;
                zmin = std::min(zmin, *z);
                zmax = std::max(zmax, *z);
            }
    if (!(zmax > zmin)) return out;
    out.min_m = zmin;
    out.max_m = zmax;
    const double interval = nice_contour_interval_m(zmax - zmin);
    out.interval_m = interval;
    auto H = [&](int i, int j) { return h[size_t(j) * nx + i]; };
    auto P = [&](int i, int j) { return Vec2(lo.x() + i * dx, lo.y() + j * dy); };

    // Marching squares, one level at a time. A crossing lives on a grid edge:
    // edge id 2*(j*nx+i) runs from (i,j) to (i+1,j), 2*(j*nx+i)+1 from (i,j) to (i,j+1).
    // The two segments sharing an edge are chained into one polyline.
    const long k0 = long(std::ceil(zmin / interval)), k1 = long(std::floor(zmax / interval));
    struct Segment {
        uint32_t edge[2];
        Vec2 p[2];
    };
    std::vector<Segment> segs;
    std::unordered_map<uint32_t, std::array<int32_t, 2>> by_edge;
    for (long k = k0; k <= k1; ++k) {
        const double level = double(k) * interval;
        segs.clear();
        by_edge.clear();
        auto crossing = [&](int ia, int ja, int ib, int jb) {
            const double a = H(ia, ja), b = H(ib, jb);
            const double f = std::clamp((level - a) / (b - a), 0.0, 1.0);
            return Vec2(P(ia, ja) + f * (P(ib, jb) - P(ia, ja)));
        };
        for (int j = 0; j + 1 < ny; ++j)
            for (int i = 0; i + 1 < nx; ++i) {
                const double c0 = H(i, j), c1 = H(i + 1, j), c2 = H(i + 1, j + 1), c3 = H(i, j + 1);
                if (std::isnan(c0) || std::isnan(c1) || std::isnan(c2) || std::isnan(c3)) continue;
                // Ground at the level itself counts as above it, within a
                // micrometre per metre of interval: a flat floor at z = 0
                // interpolates to +-1e-17 and drew hundreds of tiny loops.
                const double at = level - 1e-6 * interval;
                const int code = (c0 >= at) | (c1 >= at) << 1 | (c2 >= at) << 2 | (c3 >= at) << 3;
                if (code == 0 || code == 15) continue;
                // Edges of the cell: 0 bottom (c0-c1), 1 right (c1-c2), 2 top (c3-c2), 3 left (c0-c3).
                const uint32_t id[4] = {uint32_t(2 * (j * nx + i)), uint32_t(2 * (j * nx + i + 1) + 1),
                                        uint32_t(2 * ((j + 1) * nx + i)), uint32_t(2 * (j * nx + i) + 1)};
                auto point = [&](int e) {
                    switch (e) {
                        case 0: return crossing(i, j, i + 1, j);
                        case 1: return crossing(i + 1, j, i + 1, j + 1);
                        case 2: return crossing(i, j + 1, i + 1, j + 1);
                        default: return crossing(i, j, i, j + 1);
                    }
                };
                auto add = [&](int ea, int eb) {
                    const int32_t n = int32_t(segs.size());
                    segs.push_back({{id[ea], id[eb]}, {point(ea), point(eb)}});
                    for (uint32_t e : {id[ea], id[eb]}) {
                        auto [it, fresh] = by_edge.try_emplace(e, std::array<int32_t, 2>{n, -1});
                        if (!fresh) it->second[1] = n;
                    }
                };
                // The edges a level crosses, by corner pattern; the saddles (5, 10) are
                // resolved by the cell's mean height.
                const bool centre_above = 0.25 * (c0 + c1 + c2 + c3) >= at;
                switch (code) {
                    case 1: case 14: add(3, 0); break;
                    case 2: case 13: add(0, 1); break;
                    case 3: case 12: add(3, 1); break;
                    case 4: case 11: add(1, 2); break;
                    case 6: case 9: add(0, 2); break;
                    case 7: case 8: add(3, 2); break;
                    case 5:
                        if (centre_above) { add(0, 1); add(2, 3); } else { add(3, 0); add(1, 2); }
                        break;
                    case 10:
                        if (centre_above) { add(3, 0); add(1, 2); } else { add(0, 1); add(2, 3); }
                        break;
                    default: break;
                }
            }
        // Chain: from each unused segment walk forwards, then backwards, through shared edges.
        std::vector<uint8_t> used(segs.size(), 0);
        auto other = [&](int32_t seg, uint32_t edge) {
            const auto it = by_edge.find(edge);
            if (it == by_edge.end()) return int32_t(-1);
            const int32_t o = it->second[0] == seg ? it->second[1] : it->second[0];
            return (o >= 0 && !used[size_t(o)]) ? o : int32_t(-1);
        };
        for (size_t s0 = 0; s0 < segs.size(); ++s0) {
            if (used[s0]) continue;
            used[s0] = 1;
            std::vector<Vec2> fwd{segs[s0].p[0], segs[s0].p[1]}, back;
            bool closed = false;
            for (int dir = 0; dir < 2; ++dir) {
                std::vector<Vec2>& chain = dir == 0 ? fwd : back;
                uint32_t edge = segs[s0].edge[dir == 0 ? 1 : 0];
                int32_t cur = int32_t(s0);
                for (;;) {
                    const int32_t nxt = other(cur, edge);
                    if (nxt < 0) {
                        // Back at the start edge: a closed ring.
                        if (dir == 0 && edge == segs[s0].edge[0] && chain.size() > 2) closed = true;
                        break;
                    }
                    used[size_t(nxt)] = 1;
                    const Segment& sg = segs[size_t(nxt)];
                    const int enter = sg.edge[0] == edge ? 0 : 1;
                    edge = sg.edge[1 - enter];
                    chain.push_back(sg.p[1 - enter]);
                    cur = nxt;
                }
                if (closed) break;
            }
            ContourLine line;
            line.height_m = level;
            line.index = k % 5 == 0;
            line.closed = closed;
            line.points_m.reserve(back.size() + fwd.size());
            for (auto it = back.rbegin(); it != back.rend(); ++it) line.points_m.emplace_back(it->x(), it->y(), level);
            for (const Vec2& q : fwd) line.points_m.emplace_back(q.x(), q.y(), level);
            if (closed) line.points_m.pop_back();  // the ring's last point repeats its first
            out.lines.push_back(std::move(line));
        }
    }
    return out;
}

GroundRect visible_ground(const Camera& cam, float aspect, const Terrain& t, const Vec3& origin) {
    GroundRect g;
    const Vec2 tlo = t.min_m().head<2>(), thi = t.max_m().head<2>();
    const Vec3 target = origin + cam.target.cast<double>();
    if (cam.projection == Camera::Projection::Orthographic) {
        const double hh = cam.ortho_half_height_m, hw = hh * aspect;
        g.lo = Vec2(target.x() - hw, target.y() - hh);
        g.hi = Vec2(target.x() + hw, target.y() + hh);
    } else {
        // Where rays through a grid of image points meet the ground plane at the
        // target's height, no further than a few target distances.
        const Mat4f inv = (projection_matrix(cam, aspect) * view_matrix(cam)).inverse();
        const Vec3 eye = origin + cam.eye.cast<double>();
        const double reach = 2.5 * (cam.target - cam.eye).norm();
        g.lo = Vec2::Constant(std::numeric_limits<double>::infinity());
        g.hi = -g.lo;
        for (int j = 0; j <= 8; ++j)
            for (int i = 0; i <= 8; ++i) {
                const Eigen::Vector4f f = inv * Eigen::Vector4f(-1.0f + i / 4.0f, -1.0f + j / 4.0f, 1.0f, 1.0f);
                const Vec3 far_pt = origin + (f.head<3>() / f.w()).cast<double>();
                Vec3 d = (far_pt - eye).normalized();
                double s = reach;
                if (d.z() < -1e-6) s = std::min(reach, (target.z() - eye.z()) / d.z());
                const Vec2 q = (eye + s * d).head<2>();
                g.lo = g.lo.cwiseMin(q);
                g.hi = g.hi.cwiseMax(q);
            }
    }
    g.lo = g.lo.cwiseMax(tlo);
    g.hi = g.hi.cwiseMin(thi);
    return g;
}

SceneMesh terrain_mesh(const Terrain& t, TerrainColouring colouring, double slope_red_deg) {
    SceneMesh m;
    m.name = "terrain";
    m.revision = next_revision();
    const auto& v = t.local_vertices();
    const auto& tris = t.triangles();
    m.positions = v;
    m.normals.assign(v.size(), Vec3f::Zero());
    // Area-weighted vertex normals (the cross product's length is twice the area).
    for (const auto& tr : tris) {
        const Vec3f n = (v[tr[1]] - v[tr[0]]).cross(v[tr[2]] - v[tr[0]]);
        const Vec3f nu = n.z() < 0 ? Vec3f(-n) : n;
        for (uint32_t k : tr) m.normals[k] += nu;
    }
    for (Vec3f& n : m.normals) {
        const float l = n.norm();
        n = l > 0 ? Vec3f(n / l) : Vec3f(0, 0, 1);
    }
    m.indices.resize(tris.size() * 3);
    for (size_t i = 0; i < tris.size(); ++i)
        for (int k = 0; k < 3; ++k) m.indices[3 * i + k] = tris[i][k];
    m.colours.resize(v.size());
    const Rgba mars{0.74f, 0.55f, 0.40f, 1};
    const Vec3 o = t.origin_m();
    for (size_t i = 0; i < v.size(); ++i) {
        const double slope_deg = rad_to_deg(std::acos(std::clamp(double(m.normals[i].z()), -1.0, 1.0)));
        Rgba c = mars;
        if (colouring == TerrainColouring::Slope) {
            c = slope_colour(slope_deg, slope_red_deg);
        } else if (colouring == TerrainColouring::Material) {
            c = material_colour_of(t.materials, t.materials.material_at(Vec2(o.x() + v[i].x(), o.y() + v[i].y())));
        } else {
            // Steeper ground a little darker and redder, so slopes read even in flat light.
            const float s = float(std::clamp(slope_deg / slope_red_deg, 0.0, 1.0));
            c = lerp(mars, Rgba{0.58f, 0.36f, 0.26f, 1}, s);
        }
        m.colours[i] = pack_rgba(c);
    }
    return m;
}

std::array<Eigen::Affine3d, 4> link_transforms(const RoverModel& m, const RoverState& s) {
    // Same chain as sim's rover_frame_kinematics: the rockers turn by +/-rocker
    // (the differential) about their pivots; each bogie turns by rocker + bogie
    // about its pivot, which the rocker carries.
    const Vec3& a = m.joint_axis;
    std::array<Eigen::Affine3d, 4> T;
    const double rocker[2] = {s.rocker_rad, -s.rocker_rad};
    const double bogie[2] = {s.bogie_left_rad, s.bogie_right_rad};
    for (int side = 0; side < 2; ++side) {
        Eigen::Affine3d Tr = Eigen::Affine3d::Identity();
        Tr.linear() = rot(a, rocker[side]);
        Tr.translation() = m.rocker_pivot_m[side] - Tr.linear() * m.rocker_pivot_m[side];
        const Vec3 bogie_pivot = Tr * m.bogie_pivot_m[side];
        Eigen::Affine3d Tb = Eigen::Affine3d::Identity();
        Tb.linear() = rot(a, rocker[side] + bogie[side]);
        Tb.translation() = bogie_pivot - Tb.linear() * m.bogie_pivot_m[side];
        T[side] = Tr;
        T[2 + side] = Tb;
    }
    return T;
}

SceneMesh rover_mesh(const RoverModel& m, const RoverState& s, const Vec3& origin,
                     const std::vector<VisualMesh>* visual_meshes, float alpha) {
    SceneMesh mesh;
    mesh.name = "rover";
    mesh.revision = next_revision();
    mesh.alpha = alpha;
    MeshBuilder b{mesh, origin};
    const Eigen::Affine3d Tsr = T_site_rover(s);
    const auto links = link_transforms(m, s);
    auto wheel_T = [&](int i) {
        const WheelMount& w = m.wheels[i];
        const int side = int(w.side);
        return Tsr * (w.link == Link::Rocker ? links[side] : links[2 + side]);
    };

    if (visual_meshes && !visual_meshes->empty()) {
        for (const VisualMesh& vm : *visual_meshes) {
            Eigen::Affine3d T = Tsr;
            switch (vm.visual.link) {
                case VisualLink::Chassis: break;
                case VisualLink::RockerLeft: T = Tsr * links[0]; break;
                case VisualLink::RockerRight: T = Tsr * links[1]; break;
                case VisualLink::BogieLeft: T = Tsr * links[2]; break;
                case VisualLink::BogieRight: T = Tsr * links[3]; break;
                case VisualLink::Wheel: T = vm.visual.wheel >= 0 && vm.visual.wheel < kWheels ? wheel_T(vm.visual.wheel) : Tsr; break;
            }
            const Eigen::Affine3d Tm = T * Eigen::Affine3d(vm.visual.T_link_mesh);
            const uint32_t base = uint32_t(mesh.positions.size());
            const uint32_t rgba = pack_rgba(vm.colour);
            for (size_t i = 0; i < vm.positions.size(); ++i) {
                const Vec3 n = i < vm.normals.size() ? Vec3(vm.normals[i].cast<double>()) : Vec3::UnitZ();
                b.vertex(Tm * vm.positions[i].cast<double>(), Tm.linear() * n, rgba);
            }
            for (uint32_t idx : vm.indices) mesh.indices.push_back(base + idx);
        }
        return mesh;
    }

    // Built-in MER-like geometry.
    const Rgba body{0.82f, 0.80f, 0.74f, 1}, deck{0.16f, 0.22f, 0.42f, 1}, link{0.55f, 0.55f, 0.58f, 1},
        tread{0.25f, 0.25f, 0.27f, 1}, hub{0.78f, 0.70f, 0.40f, 1};
    const Vec3 half = 0.5 * m.chassis_size_m;
    b.box(Tsr, m.chassis_centre_m, Mat3::Identity(), half, body);
    // Solar deck: a thin panel a little larger than the body, on top of it.
    const Vec3 deck_c = m.chassis_centre_m + Vec3(-0.05 * m.chassis_size_m.x(), 0, half.z() + 0.02);
    b.box(Tsr, deck_c, Mat3::Identity(), Vec3(half.x() * 1.25, half.y() * 1.45, 0.015), deck);
    // Mast and camera head, front left of the deck (MER's pancam mast).
    const Vec3 mast_base = m.chassis_centre_m + Vec3(0.75 * half.x(), 0.45 * half.y(), half.z());
    const double mast_h = 0.9 * m.chassis_size_m.x();
    b.bar(Tsr, mast_base, mast_base + Vec3(0, 0, mast_h), Vec3::UnitY(), 0.05, 0.05, link);
    b.box(Tsr, mast_base + Vec3(0.03, -0.05 * half.y(), mast_h), Mat3::Identity(), Vec3(0.06, 0.14, 0.045), body);
    const double bar_w = std::max(0.03, 0.25 * m.wheel_width_m), bar_h = std::max(0.035, 0.3 * m.wheel_radius_m);
    const Vec3 side_axis = Vec3::UnitY();
    for (int side = 0; side < 2; ++side) {
        const Eigen::Affine3d Tr = Tsr * links[side], Tb = Tsr * links[2 + side];
        const Vec3& rp = m.rocker_pivot_m[side];
        const Vec3& bp = m.bogie_pivot_m[side];
        b.bar(Tr, rp, bp, side_axis, bar_w, bar_h, link);  // rocker rear arm to the bogie pivot
        for (int i = 0; i < kWheels; ++i) {
            const WheelMount& w = m.wheels[i];
            if (int(w.side) != side) continue;
            // Arm to the axle top, and a short vertical strut down to the axle.
            const Vec3 axle = w.centre_rover_m;
            const Vec3 above = axle + Vec3(0, 0, 1.1 * m.wheel_radius_m);
            if (w.link == Link::Rocker) {
                b.bar(Tr, rp, above, side_axis, bar_w, bar_h, link);
                b.bar(Tr, above, axle, side_axis, bar_w, bar_w, link);
            } else {
                b.bar(Tb, bp, above, side_axis, bar_w, bar_h, link);
                b.bar(Tb, above, axle, side_axis, bar_w, bar_w, link);
            }
        }
        // The differential's pivot hub.
        b.cylinder(Tsr * links[side], rp, Vec3::UnitY(), 0.05, 0.06, link, link, 12);
    }
    for (int i = 0; i < kWheels; ++i) {
        const Vec3 c = m.wheels[i].centre_rover_m;
        b.cylinder(wheel_T(i), c, Vec3::UnitY(), m.wheel_radius_m, m.wheel_width_m, tread,
                   hub);
    }
    return mesh;
}

std::vector<Vec3f> drape(const Terrain& t, const Ring& ring, bool closed, double step_m, double lift_m,
                         const Vec3& origin) {
    std::vector<Vec3f> out;
    if (ring.empty()) return out;
    const size_t n = ring.size();
    const size_t edges = closed ? n : n - 1;
    const double fallback = t.min_m().z();
    double last_z = fallback;
    auto push = [&](const Vec2& p) {
        const auto h = t.height_at(p.x(), p.y());
        if (h) last_z = *h;
        out.push_back(local(Vec3(p.x(), p.y(), last_z + lift_m), origin));
    };
    for (size_t e = 0; e < edges; ++e) {
        const Vec2& a = ring[e];
        const Vec2& b = ring[(e + 1) % n];
        const int k = std::max(1, int(std::ceil((b - a).norm() / step_m)));
        for (int i = 0; i < k; ++i) push(a + (b - a) * (double(i) / k));
    }
    if (!closed) push(ring.back());
    return out;
}

Camera fit_camera(const std::vector<Vec3>& pts, const Terrain& t, const SceneOptions& o, const Vec3& origin,
                  const RoverState* last) {
    Camera cam;
    const float aspect = float(o.width_px) / float(std::max(1, o.height_px));
    Vec3 lo = pts.empty() ? t.min_m() : pts.front(), hi = lo;
    for (const Vec3& p : pts) {
        lo = lo.cwiseMin(p);
        hi = hi.cwiseMax(p);
    }
    if (pts.empty()) { lo = t.min_m(); hi = t.max_m(); }
    // The margin grows with the drive (8 % of its longer side): a fixed
    // 1.5 m around 155 m put the start ring and its label under the frame's
    // edge and the scale bar.
    const double margin = pts.empty() ? o.margin_m
                                      : std::max(o.margin_m, 0.08 * std::max(hi.x() - lo.x(), hi.y() - lo.y()));
    lo.head<2>() -= Vec2::Constant(margin);
    hi.head<2>() += Vec2::Constant(margin);
    const Vec3 centre = 0.5 * (lo + hi);
    const double zspan = std::max(1.0, t.max_m().z() - t.min_m().z());
    const double terrain_diag = (t.max_m() - t.min_m()).norm() + 10.0;
    switch (o.view) {
        case ViewKind::Top: {
            cam.projection = Camera::Projection::Orthographic;
            const double half_h = std::max(0.5 * (hi.y() - lo.y()), 0.5 * (hi.x() - lo.x()) / aspect);
            cam.ortho_half_height_m = float(half_h);
            const Vec3 eye(centre.x(), centre.y(), t.max_m().z() + 10.0);
            cam.eye = local(eye, origin);
            cam.target = local(Vec3(centre.x(), centre.y(), centre.z()), origin);
            cam.up = Vec3f(0, 1, 0);
            cam.near_m = 0.5f;
            cam.far_m = float(eye.z() - t.min_m().z() + 10.0 + zspan);
            break;
        }
        case ViewKind::Oblique: {
            cam.projection = Camera::Projection::Perspective;
            cam.fov_y_deg = float(o.fov_deg);
            const double r = 0.5 * (hi - lo).norm();
            const double half_fov = deg_to_rad(o.fov_deg) * 0.5;
            const double half_fov_min = std::min(half_fov, std::atan(std::tan(half_fov) * aspect));
            const double dist = r / std::sin(half_fov_min);
            // From the south-south-west, 40 degrees above the horizon.
            const double el = deg_to_rad(40.0), az = deg_to_rad(-110.0);
            const Vec3 dir(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
            cam.eye = local(centre + dist * dir, origin);
            cam.target = local(centre, origin);
            cam.near_m = float(std::max(0.05, dist - r - zspan) * 0.5);
            cam.far_m = float(dist + terrain_diag);
            // The sphere is loose: pull in until the box (drive + margin) fills about 95 % of the frame.
            double d = dist;
            for (int it = 0; it < 12; ++it) {
                double extent = 0.0;
                for (int k = 0; k < 8; ++k) {
                    const Vec3 c((k & 1) ? hi.x() : lo.x(), (k & 2) ? hi.y() : lo.y(), (k & 4) ? hi.z() : lo.z());
                    const auto n = project_ndc(cam, aspect, local(c, origin));
                    extent = n ? std::max({extent, double(std::abs(n->x())), double(std::abs(n->y()))}) : 2.0;
                }
                if (extent <= 0.0) break;
                const double nd = std::clamp(d * extent / 0.95, 0.3 * d, 3.0 * d);
                if (std::abs(nd - d) < 1e-3 * d) break;
                d = nd;
                cam.eye = local(centre + d * dir, origin);
            }
            cam.near_m = float(std::max(0.05, d - r - zspan) * 0.5);
            break;
        }
        case ViewKind::Chase: {
            cam.projection = Camera::Projection::Perspective;
            cam.fov_y_deg = float(o.fov_deg);
            const RoverState s = last ? *last : RoverState{};
            const Vec3 p = p_site_rover(s);
            const Vec3 fwd(std::cos(s.pose.yaw_rad), std::sin(s.pose.yaw_rad), 0);
            cam.eye = local(p - 5.0 * fwd + Vec3(0, 0, 2.8), origin);
            cam.target = local(p + 2.0 * fwd, origin);
            cam.near_m = 0.1f;
            cam.far_m = float(terrain_diag + 10.0);
            break;
        }
        case ViewKind::Explicit: {
            cam.projection = Camera::Projection::Perspective;
            cam.fov_y_deg = float(o.fov_deg);
            cam.eye = local(o.eye_m, origin);
            cam.target = local(o.target_m, origin);
            cam.near_m = 0.05f;
            cam.far_m = float((o.eye_m - o.target_m).norm() + terrain_diag);
            break;
        }
    }
    return cam;
}

namespace {

// Slope ramp samples for the colour bar, and the error ramp of the whiskers
// (pale yellow = small, dark purple-red = large: reads on the tan terrain).
Rgba error_colour(double t) {
    static const Rgba stops[4] = {{1.00f, 0.93f, 0.45f, 1}, {0.98f, 0.58f, 0.20f, 1},
                                  {0.86f, 0.18f, 0.20f, 1}, {0.45f, 0.04f, 0.38f, 1}};
    const float s = float(std::clamp(t, 0.0, 1.0)) * 3.0f;
    const int i = std::min(2, int(s));
    return lerp(stops[i], stops[i + 1], s - float(i));
}

// The smallest 1, 2, 5 x 10^k at or above x.
double nice_ceil_125(double x) {
    x = std::max(x, 1e-9);
    const double p = std::pow(10.0, std::floor(std::log10(x)));
    for (double k : {1.0, 2.0, 5.0, 10.0})
        if (k * p >= x * (1.0 - 1e-9)) return k * p;
    return 10.0 * p;
}

// A value on an axis with ticks `step` apart: no more decimals than the step needs.
std::string number_text(double v, double step) {
    int decimals = 0;  // as many as the step itself has: 5 -> 0, 2.5 -> 1, 0.25 -> 2
    while (decimals < 6 && std::abs(step * std::pow(10.0, decimals) - std::round(step * std::pow(10.0, decimals))) >
                               1e-6 * std::max(1.0, step * std::pow(10.0, decimals)))
        ++decimals;
    char buf[48];
    std::snprintf(buf, sizeof buf, "%.*f", decimals, std::abs(v) < 0.5 * step * 1e-6 ? 0.0 : v);
    return buf;
}

// A short form of an event's message for a map label: up to where the
// details start (" at {at}", ':', ';', " ("), without a leading "the ".
std::string short_reason(const Event& ev) {
    std::string m = ev.message.empty() ? ev.code : ev.message;
    size_t cut = m.size();
    for (const char* stop : {" at {at}", " at the start", ":", ";", " ("}) cut = std::min(cut, m.find(stop));
    m = m.substr(0, cut);
    if (m.rfind("the ", 0) == 0) m = m.substr(4);
    if (const size_t at = m.find(" is blocked by "); at != std::string::npos) m.erase(at, 3);  // "wheel lf blocked by"
    if (m.size() > 64) {
        m.resize(61);
        m.append("...");
    }
    return m.empty() ? ev.code : m;
}

bool inside_ring(const Ring& r, const Vec2& p) {
    bool in = false;
    for (size_t i = 0, j = r.size() - 1; i < r.size(); j = i++)
        if ((r[i].y() > p.y()) != (r[j].y() > p.y()) &&
            p.x() < (r[j].x() - r[i].x()) * (p.y() - r[i].y()) / (r[j].y() - r[i].y()) + r[i].x())
            in = !in;
    return in;
}

// Sutherland-Hodgman: the ring clipped to an axis-aligned rectangle.
Ring clip_ring(const Ring& ring, const Vec2& lo, const Vec2& hi) {
    Ring cur = ring;
    for (int side = 0; side < 4 && !cur.empty(); ++side) {
        const int axis = side / 2;
        const bool keep_above = side % 2 == 0;
        const double edge = keep_above ? lo[axis] : hi[axis];
        auto inside = [&](const Vec2& p) { return keep_above ? p[axis] >= edge : p[axis] <= edge; };
        Ring next;
        for (size_t i = 0; i < cur.size(); ++i) {
            const Vec2& a = cur[i];
            const Vec2& b = cur[(i + 1) % cur.size()];
            if (inside(a)) next.push_back(a);
            if (inside(a) != inside(b)) next.push_back(a + (b - a) * ((edge - a[axis]) / (b[axis] - a[axis])));
        }
        cur = std::move(next);
    }
    return cur;
}

// Where to write a zone's name: its area centroid when that is inside it
// (convex and most simple shapes), else the vertex mean, else a vertex.
Vec2 label_point(const Ring& r) {
    double a = 0;
    Vec2 c(0, 0), mean(0, 0);
    for (size_t i = 0; i < r.size(); ++i) {
        const Vec2& p = r[i];
        const Vec2& q = r[(i + 1) % r.size()];
        const double w = p.x() * q.y() - q.x() * p.y();
        a += w;
        c += w * (p + q);
        mean += p;
    }
    mean /= double(r.size());
    if (std::abs(a) > 1e-12) {
        c /= 3.0 * a;
        if (inside_ring(r, c)) return c;
    }
    return inside_ring(r, mean) ? mean : r.front();
}

bool in_view(const Camera& cam, float aspect, const Vec3f& p_local, float margin = 1.0f) {
    const auto n = project_ndc(cam, aspect, p_local);
    return n && std::abs(n->x()) <= margin && std::abs(n->y()) <= margin && n->z() > -1.0f && n->z() < 1.0f;
}

// A straight line from a to b draped on the terrain at about `samples` points.
std::vector<Vec3f> drape_segment(const Terrain& t, const Vec2& a, const Vec2& b, int samples, double lift,
                                 const Vec3& origin) {
    std::vector<Vec3f> out;
    out.reserve(size_t(samples) + 1);
    for (int i = 0; i <= samples; ++i) {
        const Vec2 p = a + (b - a) * (double(i) / samples);
        if (const auto z = t.height_at(p.x(), p.y())) out.push_back(local(Vec3(p.x(), p.y(), *z + lift), origin));
    }
    return out;
}

const Rgba kGridColour{1.0f, 1.0f, 1.0f, 0.45f};
const Rgba kGridLegend{0.55f, 0.55f, 0.58f, 1.0f};
const Rgba kContourColour{0.28f, 0.16f, 0.08f, 0.42f};
const Rgba kIndexContourColour{0.24f, 0.12f, 0.05f, 0.75f};
const Rgba kContourText{0.26f, 0.13f, 0.05f, 1.0f};
const Rgba kStartColour{0.00f, 0.80f, 0.90f, 1.0f};
const Rgba kOutlierColour{0.45f, 0.00f, 0.45f, 1.0f};
const Rgba kStopRed{0.9f, 0.05f, 0.05f, 1.0f};

// The coordinate grid over the visible ground: lines every `spacing` metres,
// draped; numbers along the bottom and left edges in the top view, at the
// near end of each line in perspective views.
void add_grid(Scene& sc, std::vector<ScenePolyline>& lines, std::vector<SceneLabel>& labels, const Terrain& t,
              const GroundRect& g, float aspect, bool top_view) {
    const Vec3& O = sc.origin_m;
    const double w = g.hi.x() - g.lo.x(), h = g.hi.y() - g.lo.y();
    if (!(w > 0) || !(h > 0)) return;
    const double visible_w = top_view ? 2.0 * sc.camera.ortho_half_height_m * aspect : std::max(w, h);
    const double spacing = nice_grid_spacing_m(visible_w);
    sc.grid_spacing_m = spacing;
    const int samples = int(std::clamp(std::max(w, h) / std::max(0.05, 0.5 * t.cell_size_m()), 8.0, 400.0));
    for (int axis = 0; axis < 2; ++axis) {  // 0: lines of constant x, 1: of constant y
        const double lo = axis == 0 ? g.lo.x() : g.lo.y(), hi = axis == 0 ? g.hi.x() : g.hi.y();
        for (long k = long(std::ceil(lo / spacing)); double(k) * spacing <= hi; ++k) {
            const double v = double(k) * spacing;
            const Vec2 a = axis == 0 ? Vec2(v, g.lo.y()) : Vec2(g.lo.x(), v);
            const Vec2 b = axis == 0 ? Vec2(v, g.hi.y()) : Vec2(g.hi.x(), v);
            ScenePolyline pl{axis == 0 ? "grid x" : "grid y", drape_segment(t, a, b, samples, 0.01, O), kGridColour,
                             1.3f};
            const std::string text = (axis == 0 ? "x " : "y ") + number_text(v, spacing);
            if (top_view) {
                const auto n = project_ndc(sc.camera, aspect, local(Vec3(a.x(), a.y(), t.min_m().z()), O));
                if (n) {
                    SceneScreenLabel sl;
                    sl.text = text;
                    sl.kind = axis == 0 ? "grid x" : "grid y";
                    if (axis == 0) { sl.ndc_x = n->x(); sl.ndc_y = -1.0f; sl.align_x = 0.5f; sl.align_y = 0.0f; }
                    else { sl.ndc_x = -1.0f; sl.ndc_y = n->y(); sl.align_x = 0.0f; sl.align_y = 0.5f; }
                    if (std::abs(axis == 0 ? sl.ndc_x : sl.ndc_y) < 0.97f) sc.screen_labels.push_back(sl);
                }
            } else {
                // The first point from the near (south / west) end that is well inside the image.
                for (const Vec3f& p : pl.points)
                    if (in_view(sc.camera, aspect, p, 0.9f)) {
                        labels.push_back({text, p, {0.05f, 0.05f, 0.07f, 1}, SceneLabel::Style::Halo, 0.8f, "grid"});
                        break;
                    }
            }
            if (pl.points.size() >= 2) lines.push_back(std::move(pl));
        }
    }
    sc.legend.push_back({"grid: " + number_text(spacing, spacing) + " m, site frame", kGridLegend, true});
}

// Contours of the visible ground; index lines labelled with their height.
void add_contours(Scene& sc, std::vector<ScenePolyline>& lines, std::vector<SceneLabel>& labels, const Terrain& t,
                  const GroundRect& g, float aspect, int max_samples) {
    const Contours c = terrain_contours(t, g.lo, g.hi, max_samples);
    if (c.interval_m <= 0.0) return;
    sc.contour_interval_m = c.interval_m;
    const Vec3& O = sc.origin_m;
    std::vector<Vec2> placed;  // label positions (NDC), to keep labels apart
    for (const ContourLine& cl : c.lines) {
        if (cl.points_m.size() < 2) continue;
        ScenePolyline pl;
        pl.name = cl.index ? "index contour" : "contour";
        pl.colour = cl.index ? kIndexContourColour : kContourColour;
        pl.width_px = cl.index ? 2.2f : 1.1f;
        pl.closed = cl.closed;
        pl.points.reserve(cl.points_m.size());
        for (const Vec3& p : cl.points_m)
            pl.points.push_back(local(Vec3(p.x(), p.y(), t.height_at(p.x(), p.y()).value_or(p.z()) + 0.015), O));
        if (cl.index && cl.points_m.size() >= 12 && labels.size() < 400) {
            const std::string text = number_text(cl.height_m, 5.0 * c.interval_m);
            const size_t n = pl.points.size();
            for (double f : (n > 150 ? std::vector<double>{0.2, 0.5, 0.8} : std::vector<double>{0.5})) {
                const Vec3f& p = pl.points[std::min(n - 1, size_t(f * double(n)))];
                const auto ndc = project_ndc(sc.camera, aspect, p);
                if (!ndc || std::abs(ndc->x()) > 0.93f || std::abs(ndc->y()) > 0.9f) continue;
                const Vec2 q(ndc->x() * aspect, ndc->y());
                bool crowded = false;
                for (const Vec2& o : placed) crowded = crowded || (o - q).norm() < 0.18;
                if (crowded) continue;
                placed.push_back(q);
                labels.push_back({text, p, kContourText, SceneLabel::Style::Halo, 0.75f, "contour"});
            }
        }
        lines.push_back(std::move(pl));
    }
    sc.legend.push_back({"contours: every " + number_text(c.interval_m, c.interval_m) + " m, labelled every " +
                             number_text(5.0 * c.interval_m, c.interval_m) + " m",
                         kIndexContourColour, true});
}

}  // namespace

Scene build_scene(const SceneInputs& in, const SceneOptions& o) {
    assert(in.terrain && in.rover && "build_scene needs a terrain and a rover model");
    const Terrain& t = *in.terrain;
    Scene sc;
    sc.origin_m = t.origin_m();
    sc.title = o.title;
    if (in.terrain_mesh) sc.meshes.push_back(terrain_mesh(t, o.colouring, o.slope_red_deg));
    const Vec3& O = sc.origin_m;
    const double cell = std::max(0.02, std::min(0.25, t.cell_size_m() * 0.5));
    const double lift = 0.02;  // lines ride 2 cm above the ground
    const float aspect = float(o.width_px) / float(std::max(1, o.height_px));
    const bool top_view = o.view == ViewKind::Top;
    const double rover_size = std::max({1.0, in.rover->chassis_size_m.x(), in.rover->chassis_size_m.y()});

    std::vector<Vec3> drive_points;
    const RoverState* last_state = nullptr;
    bool start_marked = false;
    size_t first_drive = in.drives.size();
    for (size_t d = in.drives.size(); d-- > 0;)
        if (in.drives[d].rehearsal && !in.drives[d].rehearsal->samples.empty()) first_drive = d;
    struct { double x, y, z, yaw_rad, radius_m; } start_tag{0, 0, 0, 0, -1.0};
    for (size_t d = 0; d < in.drives.size(); ++d) {
        const DriveLayer& L = in.drives[d];
        if (!L.rehearsal || L.rehearsal->samples.empty()) continue;
        const Rehearsal& r = *L.rehearsal;
        ScenePolyline centre{L.label + ": rover centre path", {}, L.centre_colour, 4.0f};
        ScenePolyline lm{L.label + ": track lm", {}, L.track_colour, 2.5f};
        ScenePolyline rm{L.label + ": track rm", {}, L.track_colour, 2.5f};
        for (const Sample& s : r.samples) {
            const Vec3 p = p_site_rover(s.state);
            drive_points.push_back(p);
            const double gz = t.height_at(p.x(), p.y()).value_or(p.z() - in.rover->wheel_radius_m);
            centre.points.push_back(local(Vec3(p.x(), p.y(), gz + lift), O));
            lm.points.push_back(local(s.contact_m[1] + Vec3(0, 0, lift), O));
            rm.points.push_back(local(s.contact_m[4] + Vec3(0, 0, lift), O));
            for (const Vec3& c : s.contact_m) drive_points.push_back(c);
        }
        // The start: a cyan ring round the first pose (the path leaving it
        // shows the heading), and a "start" tag behind it. Drawn before the drive's lines,
        // so the path stays visible where it leaves the ring.
        if (!start_marked) {
            start_marked = true;
            const RoverState& s0 = r.samples.front().state;
            const Vec3 p0 = p_site_rover(s0);
            const double radius = 0.55 * rover_size;
            Ring circle;
            for (int k = 0; k < 32; ++k)
                circle.push_back(p0.head<2>() + radius * Vec2(std::cos(2 * kPi * k / 32), std::sin(2 * kPi * k / 32)));
            const std::vector<Vec3f> ring = drape(t, circle, true, 10.0, 0.03, O);
            const Rgba dark{0.05f, 0.05f, 0.08f, 1.0f};
            sc.polylines.push_back({"start outline", ring, dark, 6.5f, true});
            sc.polylines.push_back({"start", ring, kStartColour, 3.5f, true});
            // The tag goes behind the start (where the drive is not), placed in
            // screen space once the camera is known.
            const double tz = t.height_at(p0.x(), p0.y()).value_or(p0.z());
            start_tag = {p0.x(), p0.y(), tz + 0.05, s0.pose.yaw_rad, radius};
            if (o.labels)
                sc.labels.push_back({"start", local(Vec3(p0.x(), p0.y(), tz + 0.05), O), {0, 0.35f, 0.42f, 1},
                                     SceneLabel::Style::Tag, 1.0f, "start"});
        }

        sc.polylines.push_back(std::move(lm));
        sc.polylines.push_back(std::move(rm));
        sc.polylines.push_back(std::move(centre));
        sc.legend.push_back({L.label + ": rover centre", L.centre_colour, true});
        sc.legend.push_back({L.label + ": middle-wheel tracks", L.track_colour, true});
        if (d == first_drive) sc.legend.push_back({"start", kStartColour, true});

        if (L.ghosts) {
            // At most kMaxGhosts ghosts and tags (every stride-th command, and
            // the last): a 10,000-command sequence drew 10,000 rovers (48 s, 2.8
            // GB) and an unreadable strip of numbers.
            constexpr size_t kMaxGhosts = 60;
            const size_t commands = r.command_first_sample.size();
            const size_t stride = std::max<size_t>(1, (commands + kMaxGhosts - 1) / kMaxGhosts);
            for (size_t c = 0; c < commands; ++c) {
                const bool is_last = c + 1 == commands;
                if (c % stride != 0 && !is_last) continue;
                const Sample& e = command_end_sample(r, c);
                if (!(is_last && L.rover)) {
                    SceneMesh g = rover_mesh(*in.rover, e.state, O, in.visual_meshes, 0.35f);
                    g.name = L.label + ": ghost " + std::to_string(c + 1);
                    sc.meshes.push_back(std::move(g));
                }
                if (o.labels) {
                    // Commands ending at the same place (an ARC then a TURN) share one tag: "1,2".
                    const Vec3f anchor = local(p_site_rover(e.state) + Vec3(0, 0, 1.6), O);
                    SceneLabel* prev = nullptr;
                    for (auto it = sc.labels.rbegin(); it != sc.labels.rend() && !prev; ++it)
                        if (it->kind == "command") prev = &*it;
                    if (prev && (prev->anchor - anchor).head<2>().norm() < 0.3f) {
                        // "1,2,3", then a range "1-7" (a run of turns in place).
                        // (A range only when every command between is shown: stride 1.)
                        const std::string first = prev->text.substr(0, prev->text.find_first_of(",-"));
                        const bool few = std::count(prev->text.begin(), prev->text.end(), ',') < 2 &&
                                         prev->text.find('-') == std::string::npos;
                        if (few)
                            prev->text += "," + std::to_string(c + 1);
                        else if (stride > 1)
                            prev->text = first + ",...," + std::to_string(c + 1);
                        else
                            prev->text = first + "-" + std::to_string(c + 1);
                    } else
                        sc.labels.push_back({std::to_string(c + 1), anchor, {0, 0, 0, 1}, SceneLabel::Style::Tag,
                                             1.0f, "command"});
                }
            }
        }
        // Where the drive stopped or broke a rule: a red cross on top of
        // everything, with what happened, so a stopped plan shows why.
        bool marked = false;
        for (const Event& ev : r.events) {
            if (ev.kind != Event::Kind::Stop && ev.kind != Event::Kind::Violation) continue;
            const double arm = 0.6 * std::max(1.0, in.rover->chassis_size_m.x());
            const double z = in.terrain->height_at(ev.at_m.x(), ev.at_m.y()).value_or(ev.at_m.z()) + 0.05;
            for (int k = 0; k < 2; ++k) {
                const double sgn = k == 0 ? 1.0 : -1.0;
                ScenePolyline x;
                x.name = L.label + ": " + ev.code;
                x.points = {local(Vec3(ev.at_m.x() - arm, ev.at_m.y() - sgn * arm, z), O),
                            local(Vec3(ev.at_m.x() + arm, ev.at_m.y() + sgn * arm, z), O)};
                x.colour = kStopRed;
                x.width_px = 5.0f;
                x.on_top = true;
                sc.polylines.push_back(std::move(x));
            }
            if (o.labels) {
                // Above the cross: north of it in the top view, over it in the others.
                const std::string what = ev.kind == Event::Kind::Stop ? "stopped: " : "violation: ";
                const Vec3 at = top_view ? Vec3(ev.at_m.x(), ev.at_m.y() + arm + 0.35 * rover_size, z + 0.5)
                                         : Vec3(ev.at_m.x(), ev.at_m.y(), z + 2.2);
                sc.labels.push_back({what + short_reason(ev), local(at, O), kStopRed, SceneLabel::Style::Tag, 1.0f,
                                     "stop"});
            }
            marked = true;
        }
        if (marked) sc.legend.push_back({L.label + ": stop / violation", kStopRed, true});
        if (L.rover) {
            // Top view: the last rover is drawn translucent. Translucent meshes
            // write no depth, so the path, tracks and markers draw over it and
            // the end of the drive stays readable; in the perspective views the
            // rover stays solid (it is the 3-D cue there, and the camera looks
            // past it at the path's end).
            SceneMesh rv = rover_mesh(*in.rover, r.samples.back().state, O, in.visual_meshes, top_view ? 0.6f : 1.0f);
            rv.name = L.label + ": rover";
            sc.meshes.push_back(std::move(rv));
            if (!last_state) last_state = &r.samples.back().state;
        }
    }

    // Measured path: the line skips visual-odometry outliers, which are also
    // kept out of the framing (one bad pose a kilometre away must not zoom
    // the map out); they are marked later, where the camera sees them.
    const MeasuredPath* mp = in.measured && !in.measured->points_m.empty() ? in.measured : nullptr;
    auto is_outlier = [&](size_t i) { return mp && i < mp->outlier.size() && mp->outlier[i] != 0; };
    double max_error_m = 0.0;
    std::vector<std::pair<size_t, double>> coloured_whiskers;  // polyline index, error
    if (mp) {
        ScenePolyline line{mp->label, {}, palette::kMeasured, 3.5f};
        for (size_t i = 0; i < mp->points_m.size(); ++i) {
            const Vec3& p = mp->points_m[i];
            if (is_outlier(i) || !p.allFinite()) continue;
            const double gz = t.height_at(p.x(), p.y()).value_or(p.z());
            line.points.push_back(local(Vec3(p.x(), p.y(), gz + lift), O));
            drive_points.push_back(p);
        }
        sc.polylines.push_back(std::move(line));
        sc.legend.push_back({mp->label, palette::kMeasured, true});
        auto whisker = [&](const Vec3& a, const Vec3& b, const Rgba& colour, float width) {
            const double za = t.height_at(a.x(), a.y()).value_or(a.z()) + 2 * lift;
            const double zb = t.height_at(b.x(), b.y()).value_or(b.z()) + 2 * lift;
            sc.polylines.push_back(
                {"whisker", {local(Vec3(a.x(), a.y(), za), O), local(Vec3(b.x(), b.y(), zb), O)}, colour, width});
        };
        const bool aligned = mp->model_m.size() == mp->points_m.size();
        if (aligned) {
            // Measured -> model at the same (command, progress), coloured by the horizontal error.
            const size_t stride = std::max<size_t>(1, mp->points_m.size() / 60);
            for (size_t i = 0; i < mp->points_m.size(); i += stride) {
                const Vec3 &a = mp->points_m[i], &b = mp->model_m[i];
                if (is_outlier(i) || !a.allFinite() || !b.allFinite()) continue;
                const double e = (a - b).head<2>().norm();
                max_error_m = std::max(max_error_m, e);
                coloured_whiskers.push_back({sc.polylines.size(), e});
                whisker(a, b, palette::kWhisker, 2.5f);
            }
        } else if (!in.drives.empty() && in.drives[0].rehearsal && !in.drives[0].rehearsal->samples.empty()) {
            // No aligned model positions: the nearest sample at equal (command, progress).
            const Rehearsal& r = *in.drives[0].rehearsal;
            const size_t stride = std::max<size_t>(1, mp->points_m.size() / 40);
            for (size_t i = 0; i < mp->points_m.size(); i += stride) {
                if (is_outlier(i)) continue;
                const int c = i < mp->command.size() ? mp->command[i] : 0;
                const double pr = i < mp->progress.size() ? mp->progress[i] : 0.0;
                const Sample* best = nullptr;
                double best_d = 1e300;
                for (const Sample& s : r.samples) {
                    const double dd = std::abs((s.command - c) * 10.0 + (s.progress - pr));
                    if (dd < best_d) { best_d = dd; best = &s; }
                }
                if (best) whisker(mp->points_m[i], p_site_rover(best->state), palette::kWhisker, 1.5f);
            }
        }
        if (!coloured_whiskers.empty()) {
            // The colour scale: 0 to a round value at or above the largest error.
            const double step = nice_ceil_125(std::max(max_error_m, 1e-3) / 4.0);
            const double top = std::max(step, std::ceil(max_error_m / step - 1e-9) * step);
            SceneColourBar bar;
            bar.title = "position error, m";
            bar.value_max = top;
            for (int k = 0; k <= 16; ++k) bar.colours.push_back(error_colour(k / 16.0));
            for (double v = 0.0; v <= top * (1 + 1e-9); v += step) bar.ticks.push_back(v);
            for (const auto& [index, e] : coloured_whiskers) sc.polylines[index].colour = error_colour(e / top);
            sc.colour_bars.push_back(std::move(bar));
            sc.legend.push_back({"model-to-measured error (colour: size)", error_colour(0.7), true});
        } else if (!in.drives.empty() && in.drives[0].rehearsal && !in.drives[0].rehearsal->samples.empty()) {
            sc.legend.push_back({"model-to-measured error", palette::kWhisker, true});
        }
    }

    // Zone outlines, draped: keep-out zones, and keep-in corridors (the drive
    // must stay inside one: traverse check).
    auto outline_zones = [&](const std::vector<Zone>* zones, const std::string& kind, const char* legend,
                             const Rgba& colour, float width_px) {
        if (!zones || zones->empty()) return;
        for (const Zone& z : *zones)
            for (const PolygonPart& part : z.parts) {
                sc.polylines.push_back({kind + ": " + z.name, drape(t, part.outer, true, cell, lift, O), colour,
                                        width_px, true});
                for (const Ring& h : part.holes)
                    sc.polylines.push_back({kind + " hole: " + z.name, drape(t, h, true, cell, lift, O), colour, 2.0f,
                                            true});
            }
        sc.legend.push_back({legend, colour, true});
    };
    outline_zones(in.keepout, "keep-out", "keep-out zone", palette::kKeepOut, 3.5f);
    outline_zones(in.keepin, "keep-in", "keep-in corridor", palette::kKeepIn, 3.0f);
    // Materials (colouring by material): each polygon outlined in its colour
    // and named in the legend, so that a patch shows where the mesh's
    // vertices are too far apart to colour it.
    if (o.colouring == TerrainColouring::Material) {
        std::vector<std::string> named;
        for (size_t k = 0; k < t.materials.zones.size(); ++k) {
            const Zone& z = t.materials.zones[k];
            const Rgba fill = material_colour_of(t.materials, int(k));
            for (const PolygonPart& part : z.parts) {
                sc.polylines.push_back({"material: " + z.name, drape(t, part.outer, true, cell, lift, O), fill, 3.0f, true});
                for (const Ring& h : part.holes)
                    sc.polylines.push_back({"material hole: " + z.name, drape(t, h, true, cell, lift, O), fill, 2.0f, true});
            }
            if (std::find(named.begin(), named.end(), z.name) == named.end()) {
                named.push_back(z.name);
                sc.legend.push_back({"material: " + z.name, fill, false});
            }
        }
        if (!named.empty()) sc.legend.push_back({"material: default", material_colour(-1), false});
    }
    // The goal: its tolerance circle (and the heading it asks for), framed with the drive.
    if (in.goal) {
        const Goal& g = *in.goal;
        const double r = std::max(g.tolerance_m, 0.05);
        Ring circle;
        for (int k = 0; k < 64; ++k) {
            const double a = 2.0 * kPi * k / 64;
            circle.push_back(g.p_m + r * Vec2(std::cos(a), std::sin(a)));
        }
        sc.polylines.push_back({"goal", drape(t, circle, true, cell, lift, O), palette::kGoal, 3.0f, true});
        if (g.yaw_rad) {
            const Ring arrow{g.p_m, g.p_m + r * Vec2(std::cos(*g.yaw_rad), std::sin(*g.yaw_rad))};
            sc.polylines.push_back({"goal heading", drape(t, arrow, false, cell, lift, O), palette::kGoal, 3.0f, false});
        }
        char label[96];
        std::snprintf(label, sizeof label, "goal (within %.2f m)", g.tolerance_m);
        sc.legend.push_back({label, palette::kGoal, true});
        for (const Vec2& q : circle)
            drive_points.emplace_back(q.x(), q.y(), t.height_at(q.x(), q.y()).value_or(t.min_m().z()));
    }

    // Keep-out zones near the drive are part of what the driver must see: frame them too.
    if (in.keepout && !drive_points.empty()) {
        Vec3 lo = drive_points.front(), hi = lo;
        for (const Vec3& p : drive_points) { lo = lo.cwiseMin(p); hi = hi.cwiseMax(p); }
        const double near_m = 3.0;
        std::vector<Vec3> extra;
        for (const Zone& z : *in.keepout) {
            if (z.min_m.x() > hi.x() + near_m || z.max_m.x() < lo.x() - near_m || z.min_m.y() > hi.y() + near_m ||
                z.max_m.y() < lo.y() - near_m)
                continue;
            for (const PolygonPart& part : z.parts)
                for (const Vec2& v : part.outer)
                    extra.emplace_back(v.x(), v.y(), t.height_at(v.x(), v.y()).value_or(lo.z()));
        }
        drive_points.insert(drive_points.end(), extra.begin(), extra.end());
    }
    if (in.dispersion) add_dispersion_layer(sc, *in.dispersion, t, in.keepout, drive_points);
    sc.camera = fit_camera(drive_points, t, o, O, last_state);
    const GroundRect ground = visible_ground(sc.camera, aspect, t, O);

    // Each zone's name inside the part of its (largest) outline that is in view.
    if (o.labels && in.keepout)
        for (const Zone& z : *in.keepout) {
            if (z.name.empty() || z.parts.empty()) continue;
            const PolygonPart* big = &z.parts.front();
            for (const PolygonPart& part : z.parts)
                if (part.outer.size() > big->outer.size()) big = &part;
            const Ring seen = clip_ring(big->outer, ground.lo, ground.hi);
            if (seen.size() < 3) continue;
            const Vec2 c = label_point(seen);
            const double zc = t.height_at(c.x(), c.y()).value_or(t.min_m().z());
            sc.labels.push_back({z.name, local(Vec3(c.x(), c.y(), zc + 0.1), O), {0.75f, 0.02f, 0.02f, 1},
                                 SceneLabel::Style::Halo, 1.0f, "zone"});
        }

    // The start tag: just outside the ring, on the side away from the heading.
    if (start_tag.radius_m > 0)
        for (SceneLabel& l : sc.labels) {
            if (l.kind != "start") continue;
            const Vec3 p0(start_tag.x, start_tag.y, start_tag.z);
            const Vec3 ahead = p0 + start_tag.radius_m * Vec3(std::cos(start_tag.yaw_rad), std::sin(start_tag.yaw_rad), 0);
            const auto a = project_ndc(sc.camera, aspect, local(p0, O)), b = project_ndc(sc.camera, aspect, local(ahead, O));
            if (!a || !b) break;
            // In 1080-line pixels, y down (the renderer's label units).
            const float to_px = 0.5f * 1080.0f;
            Eigen::Vector2f d((b->x() - a->x()) * to_px * aspect, -(b->y() - a->y()) * to_px);
            const float ring_px = d.norm();
            if (ring_px < 1e-3f) break;
            d /= ring_px;
            const float half_w = 0.5f * (5 * 6 + 6) * 2.2f, half_h = 0.5f * 11 * 2.2f;  // "start" in its tag
            l.offset_px = -d * (ring_px + std::abs(d.x()) * half_w + std::abs(d.y()) * half_h + 6.0f);
            break;
        }

    // Outliers the camera sees: a small cross each, on top.
    if (mp) {
        const double visible = top_view ? 2.0 * sc.camera.ortho_half_height_m
                                        : (sc.camera.target - sc.camera.eye).norm() * 0.7;
        const double arm = std::max(0.02, visible / 110.0);
        bool any = false;
        for (size_t i = 0; i < mp->points_m.size(); ++i) {
            if (!is_outlier(i)) continue;
            any = true;
            const Vec3& p = mp->points_m[i];
            if (!p.allFinite()) continue;
            const double gz = t.height_at(p.x(), p.y()).value_or(p.z()) + 2 * lift;
            if (!in_view(sc.camera, aspect, local(Vec3(p.x(), p.y(), gz), O))) continue;
            for (int pass = 0; pass < 2; ++pass)  // a white edge, then the purple cross
                for (int k = 0; k < 2; ++k) {
                    const double sgn = k == 0 ? 1.0 : -1.0;
                    sc.polylines.push_back({pass == 0 ? "VO outlier edge" : "VO outlier",
                                            {local(Vec3(p.x() - arm, p.y() - sgn * arm, gz), O),
                                             local(Vec3(p.x() + arm, p.y() + sgn * arm, gz), O)},
                                            pass == 0 ? Rgba{1, 1, 1, 0.9f} : kOutlierColour, pass == 0 ? 6.0f : 3.0f,
                                            false, true});
                }
        }
        if (any) sc.legend.push_back({"VO outlier (excluded)", kOutlierColour, false});
    }

    // Grid and contours over what the camera sees, drawn under everything else.
    {
        std::vector<ScenePolyline> under;
        std::vector<SceneLabel> under_labels;
        // Perspective views see ground far beyond the drive, where contours
        // would crowd into bands; contour the ground around the target.
        GroundRect focus = ground;
        if (!top_view) {
            const double dist = (sc.camera.target - sc.camera.eye).norm();
            const double half = dist * std::tan(deg_to_rad(sc.camera.fov_y_deg) * 0.5) * aspect;
            const Vec2 c = (O + sc.camera.target.cast<double>()).head<2>();
            focus.lo = ground.lo.cwiseMax(c - Vec2::Constant(half));
            focus.hi = ground.hi.cwiseMin(c + Vec2::Constant(half));
        }
        if (o.contours) add_contours(sc, under, under_labels, t, focus, aspect, o.contour_samples);
        if (o.grid) add_grid(sc, under, under_labels, t, ground, aspect, top_view);
        sc.polylines.insert(sc.polylines.begin(), std::make_move_iterator(under.begin()),
                            std::make_move_iterator(under.end()));
        sc.labels.insert(sc.labels.begin(), std::make_move_iterator(under_labels.begin()),
                         std::make_move_iterator(under_labels.end()));
    }
    if (o.colouring == TerrainColouring::Slope) {
        SceneColourBar bar;
        bar.title = "slope, degrees";
        bar.value_max = o.slope_red_deg;
        bar.open_top = true;
        for (int k = 0; k <= 16; ++k) bar.colours.push_back(slope_colour(o.slope_red_deg * k / 16.0, o.slope_red_deg));
        const double step = nice_ceil_125(o.slope_red_deg / 4.0);
        for (double v = 0.0; v <= o.slope_red_deg * (1 + 1e-9); v += step) bar.ticks.push_back(v);
        sc.colour_bars.insert(sc.colour_bars.begin(), std::move(bar));
    }
    // Scale bar: about a fifth of the visible width at the target.
    {
        double visible_w;
        if (sc.camera.projection == Camera::Projection::Orthographic) {
            visible_w = 2.0 * sc.camera.ortho_half_height_m * aspect;
        } else {
            const double dist = (sc.camera.target - sc.camera.eye).norm();
            visible_w = 2.0 * dist * std::tan(deg_to_rad(sc.camera.fov_y_deg) * 0.5) * aspect;
        }
        sc.scale_bar_m = nice_scale_bar_m(visible_w);
    }
    return sc;
}

}  // namespace traverse
