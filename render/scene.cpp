#include "render/scene.hpp"

#include "sim/settle.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <atomic>
#include <cassert>
#include <cmath>
#include <cstdio>
#include <cstdlib>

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
            c = material_colour(t.materials.material_at(Vec2(o.x() + v[i].x(), o.y() + v[i].y())));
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
    lo.head<2>() -= Vec2::Constant(o.margin_m);
    hi.head<2>() += Vec2::Constant(o.margin_m);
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

Scene build_scene(const SceneInputs& in, const SceneOptions& o) {
    assert(in.terrain && in.rover && "build_scene needs a terrain and a rover model");
    const Terrain& t = *in.terrain;
    Scene sc;
    sc.origin_m = t.origin_m();
    sc.title = o.title;
    sc.meshes.push_back(terrain_mesh(t, o.colouring, o.slope_red_deg));
    const Vec3& O = sc.origin_m;
    const double cell = std::max(0.02, std::min(0.25, t.cell_size_m() * 0.5));
    const double lift = 0.02;  // lines ride 2 cm above the ground

    std::vector<Vec3> drive_points;
    const RoverState* last_state = nullptr;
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
        sc.polylines.push_back(std::move(lm));
        sc.polylines.push_back(std::move(rm));
        sc.polylines.push_back(std::move(centre));
        sc.legend.push_back({L.label + ": rover centre", L.centre_colour, true});
        sc.legend.push_back({L.label + ": middle-wheel tracks", L.track_colour, true});

        if (L.ghosts) {
            for (size_t c = 0; c < r.command_first_sample.size(); ++c) {
                const Sample& e = command_end_sample(r, c);
                const bool is_last = c + 1 == r.command_first_sample.size();
                if (!(is_last && L.rover)) {
                    SceneMesh g = rover_mesh(*in.rover, e.state, O, in.visual_meshes, 0.35f);
                    g.name = L.label + ": ghost " + std::to_string(c + 1);
                    sc.meshes.push_back(std::move(g));
                }
                if (o.labels) {
                    // Commands ending at the same place (an ARC then a TURN) share one tag: "1,2".
                    const Vec3f anchor = local(p_site_rover(e.state) + Vec3(0, 0, 1.6), O);
                    if (!sc.labels.empty() && (sc.labels.back().anchor - anchor).head<2>().norm() < 0.3f)
                        sc.labels.back().text += "," + std::to_string(c + 1);
                    else
                        sc.labels.push_back({std::to_string(c + 1), anchor, {0, 0, 0, 1}});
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
            const Rgba red{0.9f, 0.05f, 0.05f, 1.0f};
            for (int k = 0; k < 2; ++k) {
                const double sgn = k == 0 ? 1.0 : -1.0;
                ScenePolyline x;
                x.name = L.label + ": " + ev.code;
                x.points = {local(Vec3(ev.at_m.x() - arm, ev.at_m.y() - sgn * arm, z), O),
                            local(Vec3(ev.at_m.x() + arm, ev.at_m.y() + sgn * arm, z), O)};
                x.colour = red;
                x.width_px = 5.0f;
                x.on_top = true;
                sc.polylines.push_back(std::move(x));
            }
            if (o.labels) {
                const std::string what = ev.kind == Event::Kind::Stop ? "stop: " : "violation: ";
                sc.labels.push_back({what + ev.code, local(Vec3(ev.at_m.x(), ev.at_m.y(), z + 2.2), O), red});
            }
            marked = true;
        }
        if (marked) sc.legend.push_back({L.label + ": stop / violation", {0.9f, 0.05f, 0.05f, 1.0f}, true});
        if (L.rover) {
            SceneMesh rv = rover_mesh(*in.rover, r.samples.back().state, O, in.visual_meshes, 1.0f);
            rv.name = L.label + ": rover";
            sc.meshes.push_back(std::move(rv));
            if (!last_state) last_state = &r.samples.back().state;
        }
    }

    if (in.measured && !in.measured->points_m.empty()) {
        const MeasuredPath& mp = *in.measured;
        ScenePolyline line{mp.label, {}, palette::kMeasured, 3.5f};
        for (const Vec3& p : mp.points_m) {
            const double gz = t.height_at(p.x(), p.y()).value_or(p.z());
            line.points.push_back(local(Vec3(p.x(), p.y(), gz + lift), O));
            drive_points.push_back(p);
        }
        sc.polylines.push_back(std::move(line));
        sc.legend.push_back({mp.label, palette::kMeasured, true});
        // Error whiskers: measured point to the model at the same (command, progress).
        if (!in.drives.empty() && in.drives[0].rehearsal && !in.drives[0].rehearsal->samples.empty()) {
            const Rehearsal& r = *in.drives[0].rehearsal;
            const size_t stride = std::max<size_t>(1, mp.points_m.size() / 40);
            for (size_t i = 0; i < mp.points_m.size(); i += stride) {
                const int c = i < mp.command.size() ? mp.command[i] : 0;
                const double pr = i < mp.progress.size() ? mp.progress[i] : 0.0;
                const Sample* best = nullptr;
                double best_d = 1e300;
                for (const Sample& s : r.samples) {
                    const double dd = std::abs((s.command - c) * 10.0 + (s.progress - pr));
                    if (dd < best_d) { best_d = dd; best = &s; }
                }
                if (!best) continue;
                const Vec3 a = mp.points_m[i], b = p_site_rover(best->state);
                const double za = t.height_at(a.x(), a.y()).value_or(a.z()) + 2 * lift;
                const double zb = t.height_at(b.x(), b.y()).value_or(b.z()) + 2 * lift;
                sc.polylines.push_back({"whisker", {local(Vec3(a.x(), a.y(), za), O), local(Vec3(b.x(), b.y(), zb), O)},
                                        palette::kWhisker, 1.5f});
            }
            sc.legend.push_back({"model-to-measured error", palette::kWhisker, true});
        }
    }

    if (in.keepout && !in.keepout->empty()) {
        for (const Zone& z : *in.keepout)
            for (const PolygonPart& part : z.parts) {
                sc.polylines.push_back({"keep-out: " + z.name, drape(t, part.outer, true, cell, lift, O),
                                        palette::kKeepOut, 3.5f, true});
                for (const Ring& h : part.holes)
                    sc.polylines.push_back({"keep-out hole: " + z.name, drape(t, h, true, cell, lift, O),
                                            palette::kKeepOut, 2.0f, true});
            }
        sc.legend.push_back({"keep-out zone", palette::kKeepOut, true});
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
    sc.camera = fit_camera(drive_points, t, o, O, last_state);
    // Scale bar: about a fifth of the visible width at the target.
    {
        const float aspect = float(o.width_px) / float(std::max(1, o.height_px));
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
