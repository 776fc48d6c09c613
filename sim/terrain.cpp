#include "sim/terrain.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

namespace traverse {
namespace {

// Closest point on triangle abc to p (Ericson, Real-Time Collision Detection 5.1.5).
Vec3 closest_point_triangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
    const Vec3 ab = b - a, ac = c - a, ap = p - a;
    const double d1 = ab.dot(ap), d2 = ac.dot(ap);
    if (d1 <= 0 && d2 <= 0) return a;
    const Vec3 bp = p - b;
    const double d3 = ab.dot(bp), d4 = ac.dot(bp);
    if (d3 >= 0 && d4 <= d3) return b;
    const double vc = d1 * d4 - d3 * d2;
    if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + ab * (d1 / (d1 - d3));
    const Vec3 cp = p - c;
    const double d5 = ab.dot(cp), d6 = ac.dot(cp);
    if (d6 >= 0 && d5 <= d6) return c;
    const double vb = d5 * d2 - d1 * d6;
    if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + ac * (d2 / (d2 - d6));
    const double va = d3 * d6 - d5 * d4;
    if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0)
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    const double denom = 1.0 / (va + vb + vc);
    return a + ab * (vb * denom) + ac * (vc * denom);
}

constexpr size_t kMaxCellEntries = 200'000'000;

}  // namespace

std::optional<Terrain> Terrain::build(const TerrainMesh& mesh, std::string* error) {
    auto fail = [&](std::string msg) -> std::optional<Terrain> {
        if (error) *error = std::move(msg);
        return std::nullopt;
    };
    if (mesh.vertices_m.empty() || mesh.triangles.empty())
        return fail("no triangles: the file holds no surface to drive on");
    Vec3 lo = Vec3::Constant(std::numeric_limits<double>::infinity());
    Vec3 hi = -lo;
    for (size_t i = 0; i < mesh.vertices_m.size(); ++i) {
        const Vec3& v = mesh.vertices_m[i];
        if (!v.allFinite())
            return fail("vertex " + std::to_string(i) + " has a non-finite coordinate");
        lo = lo.cwiseMin(v);
        hi = hi.cwiseMax(v);
    }
    if ((hi - lo).maxCoeff() > 1e7)
        return fail("terrain spans more than 10,000 km: are the units metres?");

    Terrain t;
    t.origin_ = 0.5 * (lo + hi);
    t.vertices_.reserve(mesh.vertices_m.size());
    for (const Vec3& v : mesh.vertices_m) t.vertices_.push_back((v - t.origin_).cast<float>());

    // Keep non-degenerate triangles with valid indices.
    const auto nv = static_cast<uint32_t>(mesh.vertices_m.size());
    t.indices_.reserve(mesh.triangles.size());
    size_t bad_index = 0;
    for (const auto& tri : mesh.triangles) {
        if (tri[0] >= nv || tri[1] >= nv || tri[2] >= nv) {
            ++bad_index;
            continue;
        }
        const Eigen::Vector3f& a = t.vertices_[tri[0]];
        const Eigen::Vector3f& b = t.vertices_[tri[1]];
        const Eigen::Vector3f& c = t.vertices_[tri[2]];
        if ((b - a).cross(c - a).squaredNorm() <= 1e-20f) continue;
        t.indices_.push_back(tri);
    }
    if (bad_index > 0)
        return fail(std::to_string(bad_index) + " triangle(s) refer to vertices that do not exist");
    if (t.indices_.empty()) return fail("no triangles: every triangle is degenerate (zero area)");

    const size_t n = t.indices_.size();
    t.tri_.resize(n);
    t.sphere_.resize(n);
    t.planes_.resize(n);
    Eigen::Vector3f flo = Eigen::Vector3f::Constant(std::numeric_limits<float>::max());
    Eigen::Vector3f fhi = -flo;
    for (size_t i = 0; i < n; ++i) {
        const auto& idx = t.indices_[i];
        Corners& k = t.tri_[i];
        k = {t.vertices_[idx[0]], t.vertices_[idx[1]], t.vertices_[idx[2]]};
        const Eigen::Vector3f centre = (k.a + k.b + k.c) / 3.0f;
        const float r = std::sqrt(std::max({(k.a - centre).squaredNorm(), (k.b - centre).squaredNorm(),
                                            (k.c - centre).squaredNorm()}));
        t.sphere_[i] << centre, r * 1.0001f + 1e-6f;
        {
            const Vec3 a = k.a.cast<double>(), b = k.b.cast<double>(), c = k.c.cast<double>();
            const Vec3 nrm = (b - a).cross(c - a).normalized();
            Planes& pl = t.planes_[i];
            pl.face << nrm.cast<float>(), float(-nrm.dot(a));
            const std::array<std::pair<Vec3, Vec3>, 3> edges = {{{a, b}, {b, c}, {c, a}}};
            for (int e = 0; e < 3; ++e) {
                const auto& [u, v] = edges[e];
                const Vec3 m = (v - u).cross(nrm).normalized();  // outward for a CCW triangle about nrm
                pl.edge[e] << m.cast<float>(), float(-m.dot(u));
            }
        }
        flo = flo.cwiseMin(k.a).cwiseMin(k.b).cwiseMin(k.c);
        fhi = fhi.cwiseMax(k.a).cwiseMax(k.b).cwiseMax(k.c);
    }
    t.min_local_ = flo;
    t.max_local_ = fhi;

    // Grid: about two triangles per cell for an evenly meshed surface.
    const double ext_x = std::max(1e-3, double(fhi.x() - flo.x()));
    const double ext_y = std::max(1e-3, double(fhi.y() - flo.y()));
    double cell = std::sqrt(ext_x * ext_y / double(n)) * 1.5;
    cell = std::max(cell, 1e-3);
    for (int attempt = 0;; ++attempt) {
        t.cell_ = cell;
        t.grid_x0_ = flo.x();
        t.grid_y0_ = flo.y();
        t.nx_ = std::max(1, int(std::ceil(ext_x / cell)) + 1);
        t.ny_ = std::max(1, int(std::ceil(ext_y / cell)) + 1);
        if (double(t.nx_) * double(t.ny_) > 4.0 * double(n) + 64.0) {
            cell *= 1.5;
            continue;
        }
        // Count pass.
        std::vector<uint32_t> count(size_t(t.nx_) * t.ny_ + 1, 0);
        size_t entries = 0;
        bool too_many = false;
        for (size_t i = 0; i < n && !too_many; ++i) {
            const Corners& k = t.tri_[i];
            const float x0 = std::min({k.a.x(), k.b.x(), k.c.x()}), x1 = std::max({k.a.x(), k.b.x(), k.c.x()});
            const float y0 = std::min({k.a.y(), k.b.y(), k.c.y()}), y1 = std::max({k.a.y(), k.b.y(), k.c.y()});
            t.for_cells(x0, y0, x1, y1, [&](size_t c) {
                ++count[c];
                ++entries;
            });
            too_many = entries > kMaxCellEntries;
        }
        if (too_many || (entries > 16 * n + 1024 && attempt < 20)) {
            cell *= 2.0;
            continue;
        }
        t.cell_start_.assign(count.size(), 0);
        uint32_t run = 0;
        for (size_t c = 0; c + 1 < count.size(); ++c) {
            t.cell_start_[c] = run;
            run += count[c];
        }
        t.cell_start_.back() = run;
        t.cell_tris_.resize(run);
        std::vector<uint32_t> fill(t.cell_start_.begin(), t.cell_start_.end() - 1);
        for (size_t i = 0; i < n; ++i) {
            const Corners& k = t.tri_[i];
            const float x0 = std::min({k.a.x(), k.b.x(), k.c.x()}), x1 = std::max({k.a.x(), k.b.x(), k.c.x()});
            const float y0 = std::min({k.a.y(), k.b.y(), k.c.y()}), y1 = std::max({k.a.y(), k.b.y(), k.c.y()});
            t.for_cells(x0, y0, x1, y1, [&](size_t c) { t.cell_tris_[fill[c]++] = uint32_t(i); });
        }
        t.home_cell_.resize(n);
        for (size_t i = 0; i < n; ++i) {
            const Corners& k = t.tri_[i];
            t.home_cell_[i] = {
                std::clamp(int(std::floor((std::min({k.a.x(), k.b.x(), k.c.x()}) - t.grid_x0_) / t.cell_)), 0, t.nx_ - 1),
                std::clamp(int(std::floor((std::min({k.a.y(), k.b.y(), k.c.y()}) - t.grid_y0_) / t.cell_)), 0, t.ny_ - 1)};
        }
        break;
    }
    return t;
}

template <typename F>
void Terrain::for_cells(double x0, double y0, double x1, double y1, F&& f) const {
    const int i0 = std::clamp(int(std::floor((x0 - grid_x0_) / cell_)), 0, nx_ - 1);
    const int i1 = std::clamp(int(std::floor((x1 - grid_x0_) / cell_)), 0, nx_ - 1);
    const int j0 = std::clamp(int(std::floor((y0 - grid_y0_) / cell_)), 0, ny_ - 1);
    const int j1 = std::clamp(int(std::floor((y1 - grid_y0_) / cell_)), 0, ny_ - 1);
    for (int j = j0; j <= j1; ++j)
        for (int i = i0; i <= i1; ++i) f(size_t(j) * nx_ + i);
}

Vec3 Terrain::face_normal(uint32_t t) const {
    const Vec3 nrm = planes_[t].face.head<3>().cast<double>();
    return nrm.z() < 0 ? Vec3(-nrm) : nrm;
}

std::optional<double> Terrain::height_at(double x_m, double y_m) const {
    return height_at(x_m, y_m, nullptr);
}

std::optional<double> Terrain::height_at(double x_m, double y_m, Vec3* normal) const {
    const double x = x_m - origin_.x(), y = y_m - origin_.y();
    if (!(x >= min_local_.x() && x <= max_local_.x() && y >= min_local_.y() && y <= max_local_.y()))
        return std::nullopt;
    const int i = std::clamp(int(std::floor((x - grid_x0_) / cell_)), 0, nx_ - 1);
    const int j = std::clamp(int(std::floor((y - grid_y0_) / cell_)), 0, ny_ - 1);
    const size_t c = size_t(j) * nx_ + i;
    double best = -std::numeric_limits<double>::infinity();
    uint32_t best_t = UINT32_MAX;
    for (uint32_t e = cell_start_[c]; e < cell_start_[c + 1]; ++e) {
        const uint32_t t = cell_tris_[e];
        const Corners& k = tri_[t];
        const double ax = k.a.x(), ay = k.a.y(), bx = k.b.x(), by = k.b.y(), cx = k.c.x(), cy = k.c.y();
        const double det = (by - cy) * (ax - cx) + (cx - bx) * (ay - cy);
        if (std::abs(det) < 1e-14) continue;  // vertical triangle
        const double l0 = ((by - cy) * (x - cx) + (cx - bx) * (y - cy)) / det;
        const double l1 = ((cy - ay) * (x - cx) + (ax - cx) * (y - cy)) / det;
        const double l2 = 1.0 - l0 - l1;
        constexpr double eps = -1e-9;
        if (l0 < eps || l1 < eps || l2 < eps) continue;
        const double z = l0 * k.a.z() + l1 * k.b.z() + l2 * k.c.z();
        if (z > best) {
            best = z;
            best_t = t;
        }
    }
    if (best_t == UINT32_MAX) return std::nullopt;
    if (normal) *normal = face_normal(best_t);
    return best + origin_.z();
}

// Lower bound of the distance from p to triangle t: the plane distance combined
// with the largest outward in-plane edge distance (exact when p projects inside).
double Terrain::lower_bound(uint32_t t, const Eigen::Vector4f& ph) const {
    const Planes& pl = planes_[t];
    const float pd = pl.face.dot(ph);
    const float out = std::max({0.0f, pl.edge[0].dot(ph), pl.edge[1].dot(ph), pl.edge[2].dot(ph)});
    return double(std::sqrt(pd * pd + out * out));
}

double Terrain::closest_on_triangle(uint32_t t, const Vec3& p, Vec3* q) const {
    const Corners& k = tri_[t];
    *q = closest_point_triangle(p, k.a.cast<double>(), k.b.cast<double>(), k.c.cast<double>());
    return (p - *q).norm();
}

void Terrain::for_each_triangle_in(double x0, double y0, double x1, double y1,
                                   const std::function<void(const Vec3&, const Vec3&, const Vec3&)>& f) const {
    const double lx0 = x0 - origin_.x(), ly0 = y0 - origin_.y(), lx1 = x1 - origin_.x(), ly1 = y1 - origin_.y();
    if (lx1 < min_local_.x() || lx0 > max_local_.x() || ly1 < min_local_.y() || ly0 > max_local_.y()) return;
    const int qi0 = std::clamp(int(std::floor((lx0 - grid_x0_) / cell_)), 0, nx_ - 1);
    const int qj0 = std::clamp(int(std::floor((ly0 - grid_y0_) / cell_)), 0, ny_ - 1);
    for_cells(lx0, ly0, lx1, ly1, [&](size_t c) {
        const int ci = int(c % size_t(nx_)), cj = int(c / size_t(nx_));
        for (uint32_t e = cell_start_[c]; e < cell_start_[c + 1]; ++e) {
            const uint32_t t = cell_tris_[e];
            // Once per triangle: in the first visited cell it overlaps.
            const auto [ti, tj] = home_cell_[t];
            if (std::max(ti, qi0) != ci || std::max(tj, qj0) != cj) continue;
            const Corners& k = tri_[t];
            f(origin_ + k.a.cast<double>(), origin_ + k.b.cast<double>(), origin_ + k.c.cast<double>());
        }
    });
}

void Terrain::gather(const Vec3& p, double radius, ContactCache& cache) const {
    cache.triangles.clear();
    cache.lower_bound_m.clear();
    cache.gather_centre_local = p;
    cache.gather_radius_m = radius;
    const double x0 = p.x() - radius, y0 = p.y() - radius;
    const int qi0 = std::clamp(int(std::floor((x0 - grid_x0_) / cell_)), 0, nx_ - 1);
    const int qj0 = std::clamp(int(std::floor((y0 - grid_y0_) / cell_)), 0, ny_ - 1);
    for_cells(x0, y0, p.x() + radius, p.y() + radius, [&](size_t c) {
        const int ci = int(c % size_t(nx_)), cj = int(c / size_t(nx_));
        for (uint32_t e = cell_start_[c]; e < cell_start_[c + 1]; ++e) {
            const uint32_t t = cell_tris_[e];
            // A triangle listed in several cells is taken once: from the first
            // cell where its box and the query box overlap.
            const auto [ti, tj] = home_cell_[t];
            if (std::max(ti, qi0) != ci || std::max(tj, qj0) != cj) continue;
            const Eigen::Vector4f& s = sphere_[t];
            const float lb = float((p - s.head<3>().cast<double>()).norm() - s.w());
            if (lb <= radius) {
                cache.triangles.push_back(t);
                cache.lower_bound_m.push_back(std::max(lb, 0.0f));
            }
        }
    });
}

SurfacePoint Terrain::closest_point(const Vec3& p_m, double max_distance_m) const {
    ContactCache cache;
    return closest_point(p_m, max_distance_m, cache);
}

SurfacePoint Terrain::closest_point(const Vec3& p_m, double max_distance_m, ContactCache& cache) const {
    const Vec3 p = p_m - origin_;
    if (cache.owner != this) {  // triangle ids from another terrain mean nothing here
        cache.owner = this;
        cache.gather_radius_m = -1.0;
        cache.last_triangle = UINT32_MAX;
    }
    const double shift =
        cache.gather_radius_m < 0 ? 1e300 : (p - cache.gather_centre_local).norm();
    // The cache holds every triangle within gather_radius of the gather centre,
    // so it holds every triangle within (gather_radius - shift) of p.
    if (shift + max_distance_m > cache.gather_radius_m) {
        gather(p, max_distance_m + std::max(0.05, 0.5 * max_distance_m), cache);
    }
    const double reach = cache.gather_radius_m - (p - cache.gather_centre_local).norm();
    double best = std::min(max_distance_m, reach);
    Vec3 best_q(0, 0, 0);
    uint32_t best_t = UINT32_MAX;
    Vec3 q;
    if (cache.last_triangle != UINT32_MAX && cache.last_triangle < tri_.size()) {
        const double d = closest_on_triangle(cache.last_triangle, p, &q);
        if (d <= best) {
            best = d;
            best_q = q;
            best_t = cache.last_triangle;
        }
    }
    const double shift_now = (p - cache.gather_centre_local).norm();
    // Float culling (planes and spheres are stored in float): allow for its
    // rounding so the bounds stay bounds.
    const Eigen::Vector4f ph(float(p.x()), float(p.y()), float(p.z()), 1.0f);
    const double slack = 1e-4 * (1.0 + p.norm() / 100.0);
    const size_t m = cache.triangles.size();
    for (size_t i = 0; i < m; ++i) {
        // distance(p, tri) >= distance(g, tri) - |p - g| >= lower_bound - shift
        if (double(cache.lower_bound_m[i]) - shift_now > best) continue;
        const uint32_t t = cache.triangles[i];
        if (t == best_t) continue;
        const Eigen::Vector4f& s = sphere_[t];
        if (double((ph.head<3>() - s.head<3>()).norm() - s.w()) - slack > best) continue;
        if (lower_bound(t, ph) - slack > best) continue;
        const double d = closest_on_triangle(t, p, &q);
        if (d < best || (d == best && t < best_t)) {
            best = d;
            best_q = q;
            best_t = t;
        }
    }
    SurfacePoint r;
    if (best_t == UINT32_MAX) return r;
    cache.last_triangle = best_t;
    r.found = true;
    r.distance_m = best;
    r.point_m = best_q + origin_;
    r.face_normal = face_normal(best_t);
    r.direction = best > 1e-12 ? Vec3((p - best_q) / best) : r.face_normal;
    r.triangle = best_t;
    // Does p project onto the triangle's interior (so there is surface right under it)?
    const Planes& pl = planes_[best_t];
    const Eigen::Vector4d pd(p.x(), p.y(), p.z(), 1.0);
    r.projects_inside = pl.edge[0].cast<double>().dot(pd) <= 0 && pl.edge[1].cast<double>().dot(pd) <= 0 &&
                        pl.edge[2].cast<double>().dot(pd) <= 0 && std::abs(pl.face.z()) > 0.2f;
    return r;
}

}  // namespace traverse
