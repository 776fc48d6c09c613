#include "sim/terrain.hpp"

#include <algorithm>
#include <bit>
#include <cstdio>
#include <cmath>
#include <limits>
#include <mutex>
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

// Margin of a closest-point certificate (ContactCache): more than the float
// rounding of the stored bounds, far less than any distance that matters.
constexpr double kCertificateSlackM = 1e-6;

// The triangles of grid cell (c, r), whose corners are the nodes nw = (c, r),
// ne = (c + 1, r), sw = (c, r + 1), se = (c + 1, r + 1): calls
// emit(k, n0, n1, n2) for its k-th triangle, nodes as {col, row}. Every grid
// triangle is made here, for the mesh and for the grid terrain alike.
template <typename Valid, typename Emit>
void cell_triangles(int c, int r, Valid&& valid, Emit&& emit) {
    using N = std::array<int, 2>;
    const N nw{c, r}, ne{c + 1, r}, sw{c, r + 1}, se{c + 1, r + 1};
    const bool vnw = valid(nw), vne = valid(ne), vsw = valid(sw), vse = valid(se);
    const int present = vnw + vne + vsw + vse;
    if (present == 4) {
        emit(0, sw, se, ne);
        emit(1, sw, ne, nw);
    } else if (present == 3) {
        if (!vnw) emit(0, sw, se, ne);
        else if (!vne) emit(0, sw, se, nw);
        else if (!vsw) emit(0, se, ne, nw);
        else emit(0, sw, ne, nw);
    }
}

}  // namespace

// The triangulation of a grid of cols x rows nodes (`valid(i)`, `z(i)` for
// node i = r * cols + c), one rule for the mesh a DEM becomes and the mesh a
// height grid draws: `vertex(x, y, z)` for each valid node in order, then
// `triangle(a, b, c)` with the vertices' indices.
template <typename Valid, typename Z, typename OnVertex, typename OnTriangle>
void triangulate_nodes(int cols, int rows, double x0, double y0, double dx, double dy, Valid&& valid_node, Z&& z,
                       OnVertex&& vertex, OnTriangle&& triangle) {
    if (cols < 2 || rows < 2) return;
    const size_t n = size_t(cols) * size_t(rows);
    std::vector<uint32_t> index(n, UINT32_MAX);
    uint32_t next = 0;
    for (int r = 0; r < rows; ++r) {
        const double y = y0 + r * dy;
        for (int c = 0; c < cols; ++c) {
            const size_t i = size_t(r) * size_t(cols) + size_t(c);
            if (!valid_node(i)) continue;
            index[i] = next++;
            vertex(x0 + c * dx, y, z(i));
        }
    }
    // Counter-clockwise seen from above when x grows with c and y falls with r;
    // otherwise swap two corners.
    const bool flip = (dx > 0) != (dy < 0);
    auto id = [&](const std::array<int, 2>& node) { return index[size_t(node[1]) * size_t(cols) + size_t(node[0])]; };
    auto valid = [&](const std::array<int, 2>& node) { return id(node) != UINT32_MAX; };
    for (int r = 0; r + 1 < rows; ++r)
        for (int c = 0; c + 1 < cols; ++c)
            cell_triangles(c, r, valid, [&](int, const auto& a, const auto& b, const auto& cc) {
                if (flip) triangle(id(a), id(cc), id(b));
                else triangle(id(a), id(b), id(cc));
            });
}

TerrainMesh triangulate(const HeightGrid& g) {
    TerrainMesh mesh;
    if (g.cols < 2 || g.rows < 2) return mesh;
    size_t valid_count = 0;
    for (uint8_t v : g.valid) valid_count += v ? 1 : 0;
    mesh.vertices_m.reserve(valid_count);
    mesh.triangles.reserve(2 * size_t(g.cols - 1) * size_t(g.rows - 1));
    triangulate_nodes(
        g.cols, g.rows, g.x0_m, g.y0_m, g.dx_m, g.dy_m, [&](size_t i) { return g.valid[i] != 0; },
        [&](size_t i) { return g.z_m[i]; }, [&](double x, double y, double z) { mesh.vertices_m.emplace_back(x, y, z); },
        [&](uint32_t a, uint32_t b, uint32_t c) { mesh.triangles.push_back({a, b, c}); });
    return mesh;
}

struct Terrain::GridTriangles {
    int count = 0;
    std::array<std::array<Vec3, 3>, 2> corner;  // local frame
    std::array<uint32_t, 2> id{};
};

struct Terrain::LazyMesh {
    std::once_flag once;
    std::vector<Eigen::Vector3f> vertices;
    std::vector<std::array<uint32_t, 3>> triangles;
};

std::optional<Terrain> Terrain::build(const HeightGrid& g, std::string* error) {
    auto fail = [&](std::string msg) -> std::optional<Terrain> {
        if (error) *error = std::move(msg);
        return std::nullopt;
    };
    if (g.cols < 2 || g.rows < 2)
        return fail("the grid is " + std::to_string(g.cols) + " x " + std::to_string(g.rows) +
                    " nodes; at least 2 x 2 are needed to make a surface");
    const size_t n = size_t(g.cols) * size_t(g.rows);
    if (g.z_m.size() != n || g.valid.size() != n) return fail("the grid's heights do not match its size");
    if (!std::isfinite(g.x0_m) || !std::isfinite(g.y0_m) || !std::isfinite(g.dx_m) || !std::isfinite(g.dy_m) ||
        g.dx_m == 0.0 || g.dy_m == 0.0)
        return fail("the grid's origin or spacing is not a finite, non-zero number");
    if (std::abs(g.dx_m) < 1e-6 || std::abs(g.dy_m) < 1e-6) {
        char b[200];
        std::snprintf(b, sizeof b, "the grid's cells are %.3g x %.3g m; under a micrometre they make no surface (are "
                                   "the units metres?)", std::abs(g.dx_m), std::abs(g.dy_m));
        return fail(b);
    }
    auto valid = [&](const std::array<int, 2>& node) { return g.valid[size_t(node[1]) * size_t(g.cols) + size_t(node[0])] != 0; };
    // Bounds and count over the corners of the triangles that exist.
    Vec3 lo = Vec3::Constant(std::numeric_limits<double>::infinity());
    Vec3 hi = -lo;
    size_t count = 0;
    for (int r = 0; r + 1 < g.rows; ++r)
        for (int c = 0; c + 1 < g.cols; ++c)
            cell_triangles(c, r, valid, [&](int, const auto& a, const auto& b, const auto& cc) {
                ++count;
                for (const auto& node : {a, b, cc}) {
                    const double z = g.z_m[size_t(node[1]) * size_t(g.cols) + size_t(node[0])];
                    const Vec3 v(g.x0_m + node[0] * g.dx_m, g.y0_m + node[1] * g.dy_m, z);
                    lo = lo.cwiseMin(v);
                    hi = hi.cwiseMax(v);
                }
            });
    if (count == 0) return fail("no triangles: no 2 x 2 block of neighbouring cells has heights");
    if (!lo.allFinite() || !hi.allFinite()) return fail("a height of the grid is not a finite number");
    if ((hi - lo).maxCoeff() > 1e7) return fail("terrain spans more than 10,000 km: are the units metres?");

    Terrain t;
    t.origin_ = 0.5 * (lo + hi);
    t.min_local_ = (lo - t.origin_).cast<float>();
    t.max_local_ = (hi - t.origin_).cast<float>();
    t.triangle_count_ = count;
    auto grid = std::make_shared<Grid>();
    grid->cols = g.cols;
    grid->rows = g.rows;
    grid->x0 = g.x0_m - t.origin_.x();
    grid->y0 = g.y0_m - t.origin_.y();
    grid->dx = g.dx_m;
    grid->dy = g.dy_m;
    grid->z.resize(n);
    for (size_t i = 0; i < n; ++i) {
        grid->z[i] = g.valid[i] ? float(g.z_m[i] - t.origin_.z()) : std::numeric_limits<float>::quiet_NaN();
        grid->has_gaps |= !g.valid[i];
    }
    constexpr float kInf = std::numeric_limits<float>::infinity();
    grid->zrange.assign(size_t(g.cols - 1) * size_t(g.rows - 1), {kInf, -kInf});
    for (int r = 0; r + 1 < g.rows; ++r)
        for (int c = 0; c + 1 < g.cols; ++c) {
            const size_t i = size_t(r) * size_t(g.cols) + size_t(c);
            const std::array<size_t, 4> corner = {i, i + 1, i + size_t(g.cols), i + size_t(g.cols) + 1};
            int present = 0;
            std::array<float, 2> zr = {kInf, -kInf};
            for (const size_t k : corner)
                if (g.valid[k]) {
                    ++present;
                    zr = {std::min(zr[0], grid->z[k]), std::max(zr[1], grid->z[k])};
                }
            if (present >= 3) grid->zrange[size_t(r) * size_t(g.cols - 1) + size_t(c)] = zr;
        }
    constexpr int B = Grid::kBlock;
    grid->bcols = (g.cols + B - 1) / B;
    grid->brows = (g.rows + B - 1) / B;
    grid->block_zmax.assign(size_t(grid->bcols) * size_t(grid->brows), -kInf);
    for (int r = 0; r < g.rows; ++r)
        for (int c = 0; c < g.cols; ++c) {
            const float z = grid->z[size_t(r) * size_t(g.cols) + size_t(c)];
            float& m = grid->block_zmax[size_t(r / B) * size_t(grid->bcols) + size_t(c / B)];
            if (!std::isnan(z)) m = std::max(m, z);
        }
    grid->block_plane.assign(size_t(grid->bcols) * size_t(grid->brows), {});
    for (int bj = 0; bj < grid->brows; ++bj)
        for (int bi = 0; bi < grid->bcols; ++bi) {
            // Least squares z = a + b u + c v over the block's nodes (u, v in nodes from its first).
            const int ca = bi * B, cb = std::min(g.cols, ca + B), ra = bj * B, rb = std::min(g.rows, ra + B);
            Eigen::Matrix3d AtA = Eigen::Matrix3d::Zero();
            Eigen::Vector3d Atz = Eigen::Vector3d::Zero();
            int n_valid = 0;
            for (int r = ra; r < rb; ++r)
                for (int c = ca; c < cb; ++c) {
                    const float z = grid->z[size_t(r) * size_t(g.cols) + size_t(c)];
                    if (std::isnan(z)) continue;
                    const Eigen::Vector3d a(1.0, c - ca, r - ra);
                    AtA += a * a.transpose();
                    Atz += a * double(z);
                    ++n_valid;
                }
            if (n_valid < 3) continue;
            // (Nodes in a line give some plane through them, as good a bound as any.)
            const Eigen::Vector3d abc = AtA.ldlt().solve(Atz);
            Grid::BlockPlane bp;
            bp.zc = float(abc[0]);
            bp.gx = float(abc[1] / g.dx_m);
            bp.gy = float(abc[2] / g.dy_m);
            if (!std::isfinite(bp.zc) || !std::isfinite(bp.gx) || !std::isfinite(bp.gy)) continue;  // the highest node alone
            // The largest miss upwards, of the plane as stored (in float).
            double above = 0.0;
            for (int r = ra; r < rb; ++r)
                for (int c = ca; c < cb; ++c) {
                    const float z = grid->z[size_t(r) * size_t(g.cols) + size_t(c)];
                    if (std::isnan(z)) continue;
                    const double plane = double(bp.zc) + double(bp.gx) * ((c - ca) * g.dx_m) + double(bp.gy) * ((r - ra) * g.dy_m);
                    above = std::max(above, double(z) - plane);
                }
            bp.above = std::nextafter(float(above), std::numeric_limits<float>::infinity());
            if (!std::isfinite(bp.above)) continue;
            grid->block_plane[size_t(bj) * size_t(grid->bcols) + size_t(bi)] = bp;
        }
    // The cell blocks' bands: the block plane's slope, through the middle of
    // the block's nodes (its own and the next block's first row and column,
    // which its last cells reach), half their spread about it.
    grid->cell_band.assign(size_t(grid->bcols) * size_t(grid->brows), {});
    for (int bj = 0; bj < grid->brows; ++bj)
        for (int bi = 0; bi < grid->bcols; ++bi) {
            const Grid::BlockPlane& bp = grid->block_plane[size_t(bj) * size_t(grid->bcols) + size_t(bi)];
            if (!std::isfinite(bp.above)) continue;
            const int ca = bi * B, cb = std::min(g.cols, ca + B + 1), ra = bj * B, rb = std::min(g.rows, ra + B + 1);
            auto misses = [&](double zc, double* lo, double* hi) {
                *lo = 0.0;
                *hi = 0.0;
                for (int r = ra; r < rb; ++r)
                    for (int c = ca; c < cb; ++c) {
                        const float z = grid->z[size_t(r) * size_t(g.cols) + size_t(c)];
                        if (std::isnan(z)) continue;
                        const double d = double(z) - (zc + double(bp.gx) * ((c - ca) * g.dx_m) + double(bp.gy) * ((r - ra) * g.dy_m));
                        *lo = std::min(*lo, d);
                        *hi = std::max(*hi, d);
                    }
            };
            double lo, hi;
            misses(double(bp.zc), &lo, &hi);
            Grid::CellBand band;
            band.zc = float(double(bp.zc) + 0.5 * (lo + hi));
            band.gx = bp.gx;
            band.gy = bp.gy;
            // The spread about the plane as stored (in float), rounded up.
            misses(double(band.zc), &lo, &hi);
            band.half = std::nextafter(float(std::max(-lo, hi)), std::numeric_limits<float>::infinity());
            if (!std::isfinite(band.zc) || !std::isfinite(band.half)) continue;
            grid->cell_band[size_t(bj) * size_t(grid->bcols) + size_t(bi)] = band;
        }
    t.cell_ = std::max(std::abs(g.dx_m), std::abs(g.dy_m));
    grid->gather_margin = std::clamp(0.4 * t.cell_ * t.cell_, 0.003, 0.03);
    t.grid_ = std::move(grid);
    t.lazy_ = std::make_shared<LazyMesh>();
    return t;
}

Terrain::GridTriangles Terrain::grid_cell(int c, int r) const {
    const Grid& g = *grid_;
    GridTriangles out;
    auto z = [&](const std::array<int, 2>& node) { return g.z[size_t(node[1]) * size_t(g.cols) + size_t(node[0])]; };
    auto valid = [&](const std::array<int, 2>& node) { return !std::isnan(z(node)); };
    auto at = [&](const std::array<int, 2>& node) { return Vec3(g.x0 + node[0] * g.dx, g.y0 + node[1] * g.dy, double(z(node))); };
    const uint32_t base = 2 * (uint32_t(r) * uint32_t(g.cols - 1) + uint32_t(c));
    cell_triangles(c, r, valid, [&](int k, const auto& a, const auto& b, const auto& cc) {
        out.corner[out.count] = {at(a), at(b), at(cc)};
        out.id[out.count] = base + uint32_t(k);
        ++out.count;
    });
    return out;
}

bool Terrain::grid_triangle(uint32_t id, Vec3* a, Vec3* b, Vec3* c) const {
    const Grid& g = *grid_;
    const uint64_t cells = uint64_t(g.cols - 1) * uint64_t(g.rows - 1);
    if (uint64_t(id / 2) >= cells) return false;
    const int cc = int((id / 2) % uint32_t(g.cols - 1)), r = int((id / 2) / uint32_t(g.cols - 1));
    const GridTriangles tris = grid_cell(cc, r);
    for (int k = 0; k < tris.count; ++k)
        if (tris.id[k] == id) {
            *a = tris.corner[k][0];
            *b = tris.corner[k][1];
            *c = tris.corner[k][2];
            return true;
        }
    return false;
}

const std::vector<Eigen::Vector3f>& Terrain::local_vertices() const {
    if (!grid_) return vertices_;
    triangles();
    return lazy_->vertices;
}

const std::vector<std::array<uint32_t, 3>>& Terrain::triangles() const {
    if (!grid_) return indices_;
    std::call_once(lazy_->once, [&] {
        // Straight from the stored grid (no copy of it), by the rule the
        // DEM's mesh is made with.
        const Grid& g = *grid_;
        lazy_->triangles.reserve(triangle_count_);
        triangulate_nodes(
            g.cols, g.rows, g.x0, g.y0, g.dx, g.dy, [&](size_t i) { return !std::isnan(g.z[i]); },
            [&](size_t i) { return double(g.z[i]); },
            [&](double x, double y, double z) { lazy_->vertices.emplace_back(float(x), float(y), float(z)); },
            [&](uint32_t a, uint32_t b, uint32_t c) { lazy_->triangles.push_back({a, b, c}); });
    });
    return lazy_->triangles;
}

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
    t.triangle_count_ = n;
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

    // The vertices by cell (counting sort), each used vertex once.
    {
        std::vector<uint8_t> used(t.vertices_.size(), 0);
        for (const auto& tri : t.indices_) used[tri[0]] = used[tri[1]] = used[tri[2]] = 1;
        const size_t cells = size_t(t.nx_) * size_t(t.ny_);
        auto cell_of = [&](const Eigen::Vector3f& v) {
            const int i = std::clamp(int(std::floor((double(v.x()) - t.grid_x0_) / t.cell_)), 0, t.nx_ - 1);
            const int j = std::clamp(int(std::floor((double(v.y()) - t.grid_y0_) / t.cell_)), 0, t.ny_ - 1);
            return size_t(j) * size_t(t.nx_) + size_t(i);
        };
        t.vcell_start_.assign(cells + 1, 0);
        for (size_t v = 0; v < used.size(); ++v)
            if (used[v]) ++t.vcell_start_[cell_of(t.vertices_[v]) + 1];
        for (size_t c = 0; c < cells; ++c) t.vcell_start_[c + 1] += t.vcell_start_[c];
        t.vcell_vertices_.resize(t.vcell_start_.back());
        t.vcell_zmax_.assign(cells, -std::numeric_limits<float>::infinity());
        std::vector<uint32_t> fill(t.vcell_start_.begin(), t.vcell_start_.end() - 1);
        for (size_t v = 0; v < used.size(); ++v) {
            if (!used[v]) continue;
            const size_t c = cell_of(t.vertices_[v]);
            t.vcell_vertices_[fill[c]++] = t.vertices_[v];
            t.vcell_zmax_[c] = std::max(t.vcell_zmax_[c], t.vertices_[v].z());
        }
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
    if (grid_) {
        Vec3 a, b, c;
        if (!grid_triangle(t, &a, &b, &c)) return Vec3::UnitZ();
        const Vec3 nrm = (b - a).cross(c - a).normalized();
        return nrm.z() < 0 ? Vec3(-nrm) : nrm;
    }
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
    if (grid_) return grid_height_at(x, y, normal);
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
    if (grid_) {
        const Grid& g = *grid_;
        const double ua = (lx0 - g.x0) / g.dx, ub = (lx1 - g.x0) / g.dx;
        const double va = (ly0 - g.y0) / g.dy, vb = (ly1 - g.y0) / g.dy;
        const int c0 = std::clamp(int(std::floor(std::min(ua, ub))), 0, g.cols - 2);
        const int c1 = std::clamp(int(std::floor(std::max(ua, ub))), 0, g.cols - 2);
        const int r0 = std::clamp(int(std::floor(std::min(va, vb))), 0, g.rows - 2);
        const int r1 = std::clamp(int(std::floor(std::max(va, vb))), 0, g.rows - 2);
        for (int r = r0; r <= r1; ++r)
            for (int c = c0; c <= c1; ++c) {
                const GridTriangles tris = grid_cell(c, r);
                for (int k = 0; k < tris.count; ++k)
                    f(origin_ + tris.corner[k][0], origin_ + tris.corner[k][1], origin_ + tris.corner[k][2]);
            }
        return;
    }
    for_mesh_triangles_in(lx0, ly0, lx1, ly1, [&](uint32_t t) {
        const Corners& k = tri_[t];
        f(origin_ + k.a.cast<double>(), origin_ + k.b.cast<double>(), origin_ + k.c.cast<double>());
    });
}

template <typename F>
void Terrain::for_mesh_triangles_in(double lx0, double ly0, double lx1, double ly1, F&& f) const {
    const int qi0 = std::clamp(int(std::floor((lx0 - grid_x0_) / cell_)), 0, nx_ - 1);
    const int qj0 = std::clamp(int(std::floor((ly0 - grid_y0_) / cell_)), 0, ny_ - 1);
    for_cells(lx0, ly0, lx1, ly1, [&](size_t c) {
        const int ci = int(c % size_t(nx_)), cj = int(c / size_t(nx_));
        for (uint32_t e = cell_start_[c]; e < cell_start_[c + 1]; ++e) {
            const uint32_t t = cell_tris_[e];
            // Once per triangle: in the first visited cell it overlaps.
            const auto [ti, tj] = home_cell_[t];
            if (std::max(ti, qi0) != ci || std::max(tj, qj0) != cj) continue;
            f(t);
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
    const Eigen::Vector4f ph(float(p.x()), float(p.y()), float(p.z()), 1.0f);
    const double slack = 1e-4 * (1.0 + p.norm() / 100.0);  // the float planes' rounding (closest_point)
    for_cells(x0, y0, p.x() + radius, p.y() + radius, [&](size_t c) {
        const int ci = int(c % size_t(nx_)), cj = int(c / size_t(nx_));
        for (uint32_t e = cell_start_[c]; e < cell_start_[c + 1]; ++e) {
            const uint32_t t = cell_tris_[e];
            // A triangle listed in several cells is taken once: from the first
            // cell where its box and the query box overlap.
            const auto [ti, tj] = home_cell_[t];
            if (std::max(ti, qi0) != ci || std::max(tj, qj0) != cj) continue;
            const Eigen::Vector4f& s = sphere_[t];
            const double lb = (p - s.head<3>().cast<double>()).norm() - s.w();
            if (lb <= radius) {
                // Kept with the tighter of the sphere's bound and the planes'
                // (a query nearby culls most candidates by it alone).
                cache.triangles.push_back(t);
                cache.lower_bound_m.push_back(float(std::max({lb, lower_bound(t, ph) - slack, 0.0})));
            }
        }
    });
}

std::optional<Terrain::Gap> Terrain::gap_along(const Vec2& a, const Vec2& b, uint32_t* hint) const {
    if (!grid_) return mesh_gap_along(a, b, hint);
    if (!grid_->has_gaps) return std::nullopt;
    const double spacing = 0.5 * std::min(std::abs(grid_->dx), std::abs(grid_->dy));
    const int n = std::clamp(int(std::ceil((b - a).norm() / spacing)), 1, 100000);
    Vec2 before = a;
    for (int k = 0; k <= n; ++k) {
        const Vec2 p = a + (b - a) * (double(k) / n);
        if (!height_at(p.x(), p.y())) return Gap{before, p};
        before = p;
    }
    return std::nullopt;
}

// A mesh: the parts of the segment over each triangle's x-y projection (the
// same barycentric test as height_at), swept in order; the first stretch
// over none is a gap. A crack narrower than kMinMeshGapM between triangles
// (an unwelded seam, a T-junction, float rounding far from the origin) is no
// hole for a wheel, and a stretch height_at finds surface in is not one either.
constexpr double kMinMeshGapM = 1e-3;
std::optional<Terrain::Gap> Terrain::mesh_gap_along(const Vec2& a_m, const Vec2& b_m, uint32_t* hint) const {
    const Vec2 a = a_m - origin_.head<2>(), b = b_m - origin_.head<2>();
    const double len = (b - a).norm();
    constexpr double eps = -1e-9;  // height_at's barycentric tolerance
    // Triangle t's barycentric coordinates of p (none for a vertical one).
    auto bary = [&](uint32_t t, const Vec2& p) -> std::optional<std::array<double, 3>> {
        const Corners& k = tri_[t];
        const double ax = k.a.x(), ay = k.a.y(), bx = k.b.x(), by = k.b.y(), cx = k.c.x(), cy = k.c.y();
        const double det = (by - cy) * (ax - cx) + (cx - bx) * (ay - cy);
        if (std::abs(det) < 1e-14) return std::nullopt;  // vertical: covers nothing (height_at skips it too)
        const double l0 = ((by - cy) * (p.x() - cx) + (cx - bx) * (p.y() - cy)) / det;
        const double l1 = ((cy - ay) * (p.x() - cx) + (ax - cx) * (p.y() - cy)) / det;
        return std::array<double, 3>{l0, l1, 1.0 - l0 - l1};
    };
    auto inside = [&](const std::array<double, 3>& l) { return l[0] >= eps && l[1] >= eps && l[2] >= eps; };
    if (hint && *hint < tri_.size()) {
        const auto la = bary(*hint, a), lb = bary(*hint, b);
        if (la && lb && inside(*la) && inside(*lb)) return std::nullopt;
    }
    auto at = [&](double t) { return Vec2(a_m + (b_m - a_m) * t); };
    // Shorter than the narrowest gap that counts: what is under its end.
    if (!(len > kMinMeshGapM)) {
        if (height_at(b_m.x(), b_m.y())) return std::nullopt;
        return Gap{a_m, b_m};
    }
    struct Part {
        double lo, hi;
        uint32_t triangle;
    };
    std::array<Part, 48> fixed;
    std::vector<Part> more;
    size_t n = 0;
    auto add = [&](Part p) {
        if (n < fixed.size()) fixed[n] = p;
        else more.push_back(p);
        ++n;
    };
    const double pad = 1e-6;
    for_mesh_triangles_in(std::min(a.x(), b.x()) - pad, std::min(a.y(), b.y()) - pad, std::max(a.x(), b.x()) + pad,
                          std::max(a.y(), b.y()) + pad, [&](uint32_t t) {
        const auto oa = bary(t, a), ob = bary(t, b);
        if (!oa || !ob) return;
        const std::array<double, 3>& la = *oa;
        const std::array<double, 3>& lb = *ob;
        double lo = 0.0, hi = 1.0;
        for (int j = 0; j < 3 && lo <= hi; ++j) {
            const double d = lb[j] - la[j];
            if (d == 0.0) {
                if (la[j] < eps) hi = -1.0;
            } else if (d > 0) {
                lo = std::max(lo, (eps - la[j]) / d);
            } else {
                hi = std::min(hi, (eps - la[j]) / d);
            }
        }
        if (lo <= hi) add({lo, hi, t});
    });
    if (n > fixed.size()) more.insert(more.begin(), fixed.begin(), fixed.end());
    const std::span<Part> parts = n > fixed.size() ? std::span<Part>(more) : std::span<Part>(fixed.data(), n);
    std::sort(parts.begin(), parts.end(), [](const Part& x, const Part& y) { return x.lo < y.lo; });
    // The next call's hint: a triangle under b.
    if (hint)
        for (const Part& p : parts)
            if (p.hi >= 1.0) *hint = p.triangle;
    // Swept in order; the gap starts where the parts so far end (a itself
    // when none covers it). A stretch height_at finds surface in is no gap.
    const double slack = kMinMeshGapM / len;
    double covered = 0.0;
    auto gap_in = [&](double from, double to) -> std::optional<Gap> {
        const Vec2 mid = at(0.5 * (from + to));
        if (height_at(mid.x(), mid.y())) return std::nullopt;
        return Gap{at(from), mid};
    };
    for (const Part& p : parts) {
        if (p.lo > covered + slack)
            if (auto g = gap_in(covered, p.lo)) return g;
        covered = std::max(covered, p.hi);
        if (covered >= 1.0) return std::nullopt;
    }
    if (covered < 1.0 - slack) return gap_in(covered, 1.0);
    return std::nullopt;
}

namespace {
// What a query reports for triangle t's point q closest to p (both relative
// to the terrain's origin), at distance d.
SurfacePoint surface_point(const Terrain& terrain, uint32_t t, const Vec3& p, const Vec3& q, double d) {
    SurfacePoint r;
    r.found = true;
    r.distance_m = d;
    r.point_m = q + terrain.origin_m();
    r.face_normal = terrain.face_normal(t);
    r.direction = d > 1e-12 ? Vec3((p - q) / d) : r.face_normal;
    r.triangle = t;
    return r;
}
}  // namespace

SurfacePoint Terrain::closest_on(uint32_t t, const Vec3& p_m) const {
    SurfacePoint r;
    const Vec3 p = p_m - origin_;
    Vec3 q;
    if (grid_) {
        Vec3 a, b, c;
        if (!grid_triangle(t, &a, &b, &c)) return r;
        q = closest_point_triangle(p, a, b, c);
    } else {
        if (t >= tri_.size()) return r;
        closest_on_triangle(t, p, &q);
    }
    return surface_point(*this, t, p, q, (p - q).norm());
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
        cache.certified_triangle = UINT32_MAX;
    }
    if (grid_) return grid_closest_point(p, max_distance_m, cache);
    Vec3 q;
    uint32_t best_t = UINT32_MAX;
    double best = 0.0;
    Vec3 best_q(0, 0, 0);
    // The certificate of the last full query: every other triangle is
    // farther than certified_bound_m - delta from p, so a certified triangle
    // nearer than that is the answer the search below would give (bit for
    // bit: the same triangle, the same arithmetic). It holds over the small
    // moves of the solver's line search, not over a whole step.
    if (cache.certified_triangle < tri_.size()) {
        const double delta = (p - cache.certified_at_local).norm();
        const double d = closest_on_triangle(cache.certified_triangle, p, &q);
        if (d <= max_distance_m && d + delta + kCertificateSlackM < cache.certified_bound_m) {
            best_t = cache.certified_triangle;
            best = d;
            best_q = q;
        }
    }
    // The full search over the cached candidates; it leaves its answer as
    // the next query's certificate. False when nothing is within reach.
    auto search = [&] {
        const double shift =
            cache.gather_radius_m < 0 ? 1e300 : (p - cache.gather_centre_local).norm();
        // The cache holds every triangle within gather_radius of the gather centre,
        // so it holds every triangle within (gather_radius - shift) of p.
        if (shift + max_distance_m > cache.gather_radius_m) {
            gather(p, max_distance_m + std::max(0.05, 0.5 * max_distance_m), cache);
        }
        const double reach = cache.gather_radius_m - (p - cache.gather_centre_local).norm();
        best = std::min(max_distance_m, reach);
        // A lower bound of the distance from p to every triangle but best_t:
        // those outside the cache lie beyond reach; each candidate passed over
        // gives the bound that ruled it out, each one tested its distance.
        double others = reach;
        if (cache.last_triangle != UINT32_MAX && cache.last_triangle < tri_.size()) {
            const double d = closest_on_triangle(cache.last_triangle, p, &q);
            if (d <= best) {
                best = d;
                best_q = q;
                best_t = cache.last_triangle;
            } else {
                others = std::min(others, d);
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
            const double lb_cache = double(cache.lower_bound_m[i]) - shift_now;
            if (lb_cache > best) {
                others = std::min(others, lb_cache);
                continue;
            }
            const uint32_t t = cache.triangles[i];
            if (t == best_t) continue;
            const Eigen::Vector4f& s = sphere_[t];
            const double lb_sphere = double((ph.head<3>() - s.head<3>()).norm() - s.w()) - slack;
            if (lb_sphere > best) {
                others = std::min(others, lb_sphere);
                continue;
            }
            const double lb_planes = lower_bound(t, ph) - slack;
            if (lb_planes > best) {
                others = std::min(others, lb_planes);
                continue;
            }
            const double d = closest_on_triangle(t, p, &q);
            if (d < best || (d == best && t < best_t)) {
                if (best_t != UINT32_MAX) others = std::min(others, best);
                best = d;
                best_q = q;
                best_t = t;
            } else {
                others = std::min(others, d);
            }
        }
        if (best_t == UINT32_MAX) return false;
        cache.certified_at_local = p;
        cache.certified_triangle = best_t;
        cache.certified_bound_m = others;
        return true;
    };
    if (best_t == UINT32_MAX && !search()) return SurfacePoint{};
    cache.last_triangle = best_t;
    SurfacePoint r = surface_point(*this, best_t, p, best_q, best);
    // Does p project onto the triangle's interior (so there is surface right under it)?
    const Planes& pl = planes_[best_t];
    const Eigen::Vector4d pd(p.x(), p.y(), p.z(), 1.0);
    r.projects_inside = pl.edge[0].cast<double>().dot(pd) <= 0 && pl.edge[1].cast<double>().dot(pd) <= 0 &&
                        pl.edge[2].cast<double>().dot(pd) <= 0 && std::abs(pl.face.z()) > 0.2f;
    return r;
}

std::optional<double> Terrain::grid_height_at(double x, double y, Vec3* normal) const {
    const Grid& g = *grid_;
    // The cell under (x, y), and its neighbours when the point is on a cell
    // edge (a hole on one side must not hide the surface on the other).
    constexpr double kEdge = 1e-9;
    const double u = (x - g.x0) / g.dx, v = (y - g.y0) / g.dy;
    const int c0 = std::clamp(int(std::floor(u - kEdge)), 0, g.cols - 2), c1 = std::clamp(int(std::floor(u + kEdge)), 0, g.cols - 2);
    const int r0 = std::clamp(int(std::floor(v - kEdge)), 0, g.rows - 2), r1 = std::clamp(int(std::floor(v + kEdge)), 0, g.rows - 2);
    double best = -std::numeric_limits<double>::infinity();
    Vec3 best_n = Vec3::UnitZ();
    bool found = false;
    for (int r = r0; r <= r1; ++r)
        for (int c = c0; c <= c1; ++c) {
            const GridTriangles tris = grid_cell(c, r);
            for (int k = 0; k < tris.count; ++k) {
                const Vec3& a = tris.corner[k][0];
                const Vec3& b = tris.corner[k][1];
                const Vec3& cc = tris.corner[k][2];
                const double det = (b.y() - cc.y()) * (a.x() - cc.x()) + (cc.x() - b.x()) * (a.y() - cc.y());
                const double l0 = ((b.y() - cc.y()) * (x - cc.x()) + (cc.x() - b.x()) * (y - cc.y())) / det;
                const double l1 = ((cc.y() - a.y()) * (x - cc.x()) + (a.x() - cc.x()) * (y - cc.y())) / det;
                const double l2 = 1.0 - l0 - l1;
                constexpr double eps = -1e-9;
                if (l0 < eps || l1 < eps || l2 < eps) continue;
                const double z = l0 * a.z() + l1 * b.z() + l2 * cc.z();
                if (z > best) {
                    best = z;
                    const Vec3 nrm = (b - a).cross(cc - a).normalized();
                    best_n = nrm.z() < 0 ? Vec3(-nrm) : nrm;
                    found = true;
                }
            }
        }
    if (!found) return std::nullopt;
    if (normal) *normal = best_n;
    return best + origin_.z();
}

// The closest point of a grid: every cell whose x-y rectangle comes within
// the best distance so far of p, each culled by a lower bound on the distance
// from p to its triangles (cell_lower_bound: its box, and two bounds from the
// plane fitted to its corners) before its triangles are tested exactly.
// The last triangle found for this wheel (cache.last_triangle) starts the
// search, so the rectangle is about one wheel radius wide.
//
// A wheel is queried many times within a few centimetres (every solver
// iteration, every step), so a scan also gathers, into the cache, every cell
// whose bound comes within a margin (Grid::gather_margin) of the best: a
// later query within shift of the scan's point is answered from those cells
// alone when its best is within (best + margin - shift), because every other
// cell was further than best + margin from the scan's point, so further than
// best + margin - shift from this one. The answer is the full scan's.
namespace {

// How far x lies outside [lo, hi] (0 inside): std::max({0.0, lo - x, x - hi}),
// without the initializer list's loop.
inline double outside(double x, double lo, double hi) { return std::max(0.0, std::max(lo - x, x - hi)); }

// int(std::floor(x)) for x in int's range, without the libm call.
inline int floor_int(double x) {
    const int i = int(x);
    return double(i) > x ? i - 1 : i;
}

// std::max(0.0f, std::nextafter(f, 0.0f)), without the libm call: a
// positive f one step down, anything else (0, negative, NaN) 0.
inline float below_nonnegative(float f) {
    return f > 0.0f ? std::bit_cast<float>(std::bit_cast<uint32_t>(f) - 1u) : 0.0f;
}
}

double Terrain::grid_cell_lower_bound(int c, int r, const Vec3& p, double reach) const {
    const Grid& g = *grid_;
    const double xa = g.x0 + c * g.dx, xb = xa + g.dx;
    const double ya = g.y0 + r * g.dy, yb = ya + g.dy;
    const double xlo = std::min(xa, xb), xhi = std::max(xa, xb), ylo = std::min(ya, yb), yhi = std::max(ya, yb);
    const double ex = outside(p.x(), xlo, xhi);
    const double ey = outside(p.y(), ylo, yhi);
    // The cell's box: its rectangle and the height range of its corners.
    const std::array<float, 2>& zr = g.zrange[size_t(r) * size_t(g.cols - 1) + size_t(c)];
    const double ez = outside(p.z(), double(zr[0]), double(zr[1]));
    const double box2 = ex * ex + ey * ey + ez * ez;
    if (box2 > reach * reach) return std::sqrt(box2);
    double bound = std::sqrt(box2);
    // With its four corners: the plane z = zc + A (s - 1/2) + B (t - 1/2)
    // fitted through them (s, t the cell's coordinates) misses each corner by
    // e = |z00 - z10 - z01 + z11| / 4, so every point of its two triangles
    // (convex combinations of the corners) by at most e vertically, e / N
    // along the plane's normal. Their distance from p is at least
    // (|p.z - plane| - e) / N: on a smooth slope this culls the cells a box
    // cannot (the box of a cell uphill reaches up towards the wheel).
    const float* z0 = g.z.data() + size_t(r) * size_t(g.cols) + c;
    const float* z1 = z0 + g.cols;
    const double z00 = z0[0], z10 = z0[1], z01 = z1[0], z11 = z1[1];
    if (std::isnan(z00 + z10 + z01 + z11)) return bound;
    const double A = 0.5 * ((z10 + z11) - (z00 + z01)), B = 0.5 * ((z01 + z11) - (z00 + z10));
    const double zc = 0.25 * (z00 + z10 + z01 + z11), e = 0.25 * std::abs(z00 - z10 - z01 + z11);
    const double s = (p.x() - xa) / g.dx - 0.5, t = (p.y() - ya) / g.dy - 0.5;
    const double gx = A / g.dx, gy = B / g.dy;
    const double n2 = 1.0 + gx * gx + gy * gy;
    const double h = p.z() - (zc + A * s + B * t);  // p above the plane, vertically
    bound = std::max(bound, (std::abs(h) - e) / std::sqrt(n2));
    // And sideways: p's foot f on the plane, at distance d0 = |h| / N, lies a
    // horizontal distance hd from the cell's rectangle. A triangle point q is
    // within e vertically of the plane point q0 over it, and q0 is in the
    // plane with q0's x-y in the rectangle, so
    // |p - q| >= |p - q0| - e >= sqrt(d0^2 + hd^2) - e. On smooth ground that
    // leaves the few cells round the contact, however fine the grid (the box
    // and the bound above keep every cell of a plane the wheel rests on
    // within its radius).
    const double fx = p.x() + gx * h / n2, fy = p.y() + gy * h / n2;
    const double hx = outside(fx, xlo, xhi);
    const double hy = outside(fy, ylo, yhi);
    return std::max(bound, std::sqrt(h * h / n2 + hx * hx + hy * hy) - e);
}

SurfacePoint Terrain::grid_closest_point(const Vec3& p, double max_distance_m, ContactCache& cache) const {
    const Grid& g = *grid_;
    double best = max_distance_m;
    uint32_t best_t = UINT32_MAX;
    Vec3 best_q(0, 0, 0);
    std::array<Vec3, 3> best_tri;
    Vec3 q;
    if (cache.last_triangle != UINT32_MAX) {
        Vec3 a, b, c;
        if (grid_triangle(cache.last_triangle, &a, &b, &c)) {
            q = closest_point_triangle(p, a, b, c);
            const double d = (p - q).norm();
            if (d <= best) {
                best = d;
                best_q = q;
                best_t = cache.last_triangle;
                best_tri = {a, b, c};
            }
        }
    }
    const double slack = 1e-9;
    auto test_cell = [&](int c, int r) {
        const GridTriangles tris = grid_cell(c, r);
        for (int k = 0; k < tris.count; ++k) {
            const uint32_t t = tris.id[k];
            if (t == best_t) continue;
            q = closest_point_triangle(p, tris.corner[k][0], tris.corner[k][1], tris.corner[k][2]);
            const double d = (p - q).norm();
            if (d < best || (d == best && t < best_t)) {
                best = d;
                best_q = q;
                best_t = t;
                best_tri = tris.corner[k];
            }
        }
    };
    const uint32_t row_cells = uint32_t(g.cols - 1);
    const double shift = cache.gather_radius_m < 0 ? 1e300 : (p - cache.gather_centre_local).norm();
    if (best + shift <= cache.gather_radius_m) {
        // Every cell that can hold a point within best of p was gathered.
        const uint64_t cells = uint64_t(row_cells) * uint64_t(g.rows - 1);
        for (size_t i = 0; i < cache.triangles.size(); ++i) {
            if (double(cache.lower_bound_m[i]) - shift > best + slack) continue;
            const uint32_t cell = cache.triangles[i];
            if (cell >= cells) continue;  // a cache from another terrain at this one's address
            const int c = int(cell % row_cells), r = int(cell / row_cells);
            if (grid_cell_lower_bound(c, r, p, best + slack) > best + slack) continue;
            test_cell(c, r);
        }
    } else {
        cache.triangles.clear();
        cache.lower_bound_m.clear();
        const double r0m = best + g.gather_margin + slack;
        const double ua = (p.x() - r0m - g.x0) / g.dx, ub = (p.x() + r0m - g.x0) / g.dx;
        const double va = (p.y() - r0m - g.y0) / g.dy, vb = (p.y() + r0m - g.y0) / g.dy;
        const double umin = std::min(ua, ub), umax = std::max(ua, ub), vmin = std::min(va, vb), vmax = std::max(va, vb);
        if (umax >= 0 && vmax >= 0 && umin <= g.cols - 1 && vmin <= g.rows - 1) {
            const int c0 = std::clamp(int(std::floor(umin)), 0, g.cols - 2), c1 = std::clamp(int(std::floor(umax)), 0, g.cols - 2);
            const int r0 = std::clamp(int(std::floor(vmin)), 0, g.rows - 2), r1 = std::clamp(int(std::floor(vmax)), 0, g.rows - 2);
            // The cells of a row within a horizontal distance `radius` of (x, y).
            auto row_span = [&](double ya, double yb, double x, double y, double radius, int* ca, int* cb) {
                const double ey = outside(y, std::min(ya, yb), std::max(ya, yb));
                if (ey > radius) return false;
                const double half = std::sqrt(std::max(0.0, radius * radius - ey * ey));
                const double ra = (x - half - g.x0) / g.dx, rb = (x + half - g.x0) / g.dx;
                *ca = std::max(*ca, floor_int(std::min(ra, rb)));
                *cb = std::min(*cb, floor_int(std::max(ra, rb)));
                return *ca <= *cb;
            };
            constexpr int B = Grid::kBlock;
            for (int bj = r0 / B; bj <= r1 / B; ++bj)
                for (int bi = c0 / B; bi <= c1 / B; ++bi) {
                    // Cells within best + margin are gathered (best shrinking as
                    // the scan goes, so the gathered set covers the final one's).
                    const double reach = best + g.gather_margin + slack;
                    // The block's band: a point q of it is within half
                    // vertically of the plane point q0 over it, and
                    // |p - q0| >= sqrt(d0^2 + hd^2) (d0 p's distance from the
                    // plane, hd q0's horizontal distance from p's foot f on
                    // it), so only cells within sqrt((reach + half)^2 - d0^2)
                    // of f horizontally can come within reach.
                    const Grid::CellBand& band = g.cell_band[size_t(bj) * size_t(g.bcols) + size_t(bi)];
                    double fx = p.x(), fy = p.y(), foot_radius = -1.0;
                    if (std::isfinite(band.half)) {
                        const double gx = band.gx, gy = band.gy;
                        const double h = p.z() - (double(band.zc) + gx * (p.x() - (g.x0 + bi * B * g.dx)) +
                                                  gy * (p.y() - (g.y0 + bj * B * g.dy)));
                        const double n2 = 1.0 + gx * gx + gy * gy;
                        const double R = reach + double(band.half) + 1e-9;
                        const double d0sq = h * h / n2;
                        if (d0sq > R * R) continue;
                        foot_radius = std::sqrt(R * R - d0sq) + 1e-9;
                        fx = p.x() + gx * h / n2;
                        fy = p.y() + gy * h / n2;
                    }
                    const int cb0 = std::max(c0, bi * B), cb1 = std::min(c1, bi * B + B - 1);
                    const int rb0 = std::max(r0, bj * B), rb1 = std::min(r1, bj * B + B - 1);
                    for (int r = rb0; r <= rb1; ++r) {
                        const double ya = g.y0 + r * g.dy, yb = ya + g.dy;
                        // The cells of this row within the disk of radius reach
                        // about p, and within the foot's disk.
                        int rc0 = cb0, rc1 = cb1;
                        if (!row_span(ya, yb, p.x(), p.y(), reach, &rc0, &rc1)) continue;
                        if (foot_radius >= 0 && !row_span(ya, yb, fx, fy, foot_radius, &rc0, &rc1)) continue;
                        for (int c = rc0; c <= rc1; ++c) {
                            const double lb = grid_cell_lower_bound(c, r, p, best + g.gather_margin + slack);
                            if (lb > best + g.gather_margin + slack) continue;
                            cache.triangles.push_back(uint32_t(r) * row_cells + uint32_t(c));
                            // Rounded down, so the stored bound stays a bound.
                            cache.lower_bound_m.push_back(below_nonnegative(float(lb)));
                            if (lb <= best + slack) test_cell(c, r);
                        }
                    }
                }
        }
        cache.gather_centre_local = p;
        cache.gather_radius_m = best + g.gather_margin;
    }
    SurfacePoint out;
    if (best_t == UINT32_MAX) return out;
    cache.last_triangle = best_t;
    const Vec3 nrm = (best_tri[1] - best_tri[0]).cross(best_tri[2] - best_tri[0]).normalized();
    out.found = true;
    out.distance_m = best;
    out.point_m = best_q + origin_;
    out.face_normal = nrm.z() < 0 ? Vec3(-nrm) : nrm;
    out.direction = best > 1e-12 ? Vec3((p - best_q) / best) : out.face_normal;
    out.triangle = best_t;
    // Does p project onto the triangle (surface right under it)? Inside every
    // edge plane of the triangle, taken counter-clockwise about its normal.
    bool inside = std::abs(nrm.z()) > 0.2;
    for (int e = 0; e < 3 && inside; ++e) {
        const Vec3& u = best_tri[e];
        const Vec3& v = best_tri[(e + 1) % 3];
        inside = (v - u).cross(nrm).dot(p - u) <= 0;
    }
    out.projects_inside = inside;
    return out;
}

void Terrain::for_each_vertex_in(double x0, double y0, double x1, double y1,
                                 const std::function<void(const Vec3&)>& f) const {
    const double lx0 = x0 - origin_.x(), ly0 = y0 - origin_.y(), lx1 = x1 - origin_.x(), ly1 = y1 - origin_.y();
    if (!grid_) {
        if (lx1 < min_local_.x() || lx0 > max_local_.x() || ly1 < min_local_.y() || ly0 > max_local_.y()) return;
        for_cells(lx0, ly0, lx1, ly1, [&](size_t c) {
            for (uint32_t e = vcell_start_[c]; e < vcell_start_[c + 1]; ++e) f(origin_ + vcell_vertices_[e].cast<double>());
        });
        return;
    }
    const Grid& g = *grid_;
    const double ua = (lx0 - g.x0) / g.dx, ub = (lx1 - g.x0) / g.dx;
    const double va = (ly0 - g.y0) / g.dy, vb = (ly1 - g.y0) / g.dy;
    if (std::max(ua, ub) < 0 || std::max(va, vb) < 0 || std::min(ua, ub) > g.cols - 1 || std::min(va, vb) > g.rows - 1)
        return;
    const int c0 = std::clamp(int(std::ceil(std::min(ua, ub))), 0, g.cols - 1);
    const int c1 = std::clamp(int(std::floor(std::max(ua, ub))), 0, g.cols - 1);
    const int r0 = std::clamp(int(std::ceil(std::min(va, vb))), 0, g.rows - 1);
    const int r1 = std::clamp(int(std::floor(std::max(va, vb))), 0, g.rows - 1);
    for (int r = r0; r <= r1; ++r) {
        const float* row = g.z.data() + size_t(r) * size_t(g.cols);
        const double y = origin_.y() + g.y0 + r * g.dy;
        for (int c = c0; c <= c1; ++c)
            if (!std::isnan(row[c])) f(Vec3(origin_.x() + g.x0 + c * g.dx, y, origin_.z() + double(row[c])));
    }
}

std::optional<Vec3> Terrain::max_vertex_along(const Vec3& dir, double x0, double y0, double x1, double y1,
                                              const std::function<bool(const Vec3&)>& inside,
                                              std::span<const Slab> slabs) const {
    std::optional<Vec3> best;
    double best_v = -std::numeric_limits<double>::infinity();
    auto consider = [&](const Vec3& v) {
        const double value = dir.dot(v);
        if (value > best_v && inside(v)) {
            best_v = value;
            best = v;
        }
    };
    const double lx0 = x0 - origin_.x(), ly0 = y0 - origin_.y(), lx1 = x1 - origin_.x(), ly1 = y1 - origin_.y();
    if (!grid_) {
        if (lx1 < min_local_.x() || lx0 > max_local_.x() || ly1 < min_local_.y() || ly0 > max_local_.y()) return best;
        // Each cell's bound on dir . v: the x-y part at the best corner of
        // the cell, + dir.z * its highest vertex (dir.z >= 0); a cell whose
        // bound cannot beat the best so far is skipped. (Raster order: on
        // ground about parallel to the body most cells' bounds are within a
        // few cm of the best, so ordering them by bound costs more than it
        // saves.) Going down (dir.z < 0) every cell is scanned.
        const double dir_origin = dir.dot(origin_) + 1e-6;  // + rounding slack
        for_cells(lx0, ly0, lx1, ly1, [&](size_t c) {
            if (vcell_start_[c] == vcell_start_[c + 1]) return;
            if (dir.z() >= 0) {
                const int i = int(c % size_t(nx_)), j = int(c / size_t(nx_));
                const double xa = grid_x0_ + i * cell_, ya = grid_y0_ + j * cell_;
                const double bound = std::max(dir.x() * xa, dir.x() * (xa + cell_)) +
                                     std::max(dir.y() * ya, dir.y() * (ya + cell_)) + dir.z() * double(vcell_zmax_[c]) +
                                     dir_origin;
                if (bound <= best_v) return;
            }
            for (uint32_t e = vcell_start_[c]; e < vcell_start_[c + 1]; ++e) {
                const Vec3 v = origin_ + vcell_vertices_[e].cast<double>();
                if (v.x() >= x0 && v.x() <= x1 && v.y() >= y0 && v.y() <= y1) consider(v);
            }
        });
        return best;
    }
    const Grid& g = *grid_;
    const double ua = (lx0 - g.x0) / g.dx, ub = (lx1 - g.x0) / g.dx;
    const double va = (ly0 - g.y0) / g.dy, vb = (ly1 - g.y0) / g.dy;
    if (std::max(ua, ub) < 0 || std::max(va, vb) < 0 || std::min(ua, ub) > g.cols - 1 || std::min(va, vb) > g.rows - 1)
        return best;
    const int c0 = std::clamp(int(std::ceil(std::min(ua, ub))), 0, g.cols - 1);
    const int c1 = std::clamp(int(std::floor(std::max(ua, ub))), 0, g.cols - 1);
    const int r0 = std::clamp(int(std::ceil(std::min(va, vb))), 0, g.rows - 1);
    const int r1 = std::clamp(int(std::floor(std::max(va, vb))), 0, g.rows - 1);
    if (c0 > c1 || r0 > r1) return best;
    // Each block's bound on dir . v (dir.z >= 0: the x-y part at the best
    // corner of the block's node range within the query, + dir.z * its
    // highest node; and, tighter on a slope where the chassis leans with the
    // ground, dir . v with z the block's plane plus its miss above it, a
    // linear function of x-y whose largest value is at a corner). Going
    // down (dir.z < 0) every block is scanned.
    constexpr int B = Grid::kBlock;
    struct Block {
        double bound;
        int ca, cb, ra, rb;
    };
    std::vector<Block> blocks;
    blocks.reserve(size_t(r1 / B - r0 / B + 1) * size_t(c1 / B - c0 / B + 1));
    for (int bj = r0 / B; bj <= r1 / B; ++bj)
        for (int bi = c0 / B; bi <= c1 / B; ++bi) {
            const size_t k = size_t(bj) * size_t(g.bcols) + size_t(bi);
            const float zmax = g.block_zmax[k];
            if (zmax == -std::numeric_limits<float>::infinity()) continue;
            Block b{0, std::max(c0, bi * B), std::min(c1, bi * B + B - 1), std::max(r0, bj * B), std::min(r1, bj * B + B - 1)};
            const double xa = g.x0 + b.ca * g.dx, xb = g.x0 + b.cb * g.dx;
            const double ya = g.y0 + b.ra * g.dy, yb = g.y0 + b.rb * g.dy;
            if (dir.z() < 0) {
                b.bound = std::numeric_limits<double>::infinity();
            } else {
                b.bound = std::max(dir.x() * xa, dir.x() * xb) + std::max(dir.y() * ya, dir.y() * yb) + dir.z() * zmax;
                const Grid::BlockPlane& bp = g.block_plane[k];
                if (std::isfinite(bp.above)) {
                    const double xc = g.x0 + bi * B * g.dx, yc = g.y0 + bj * B * g.dy;
                    const double kx = dir.x() + dir.z() * bp.gx, ky = dir.y() + dir.z() * bp.gy;
                    const double plane = std::max(kx * (xa - xc), kx * (xb - xc)) + std::max(ky * (ya - yc), ky * (yb - yc)) +
                                         dir.x() * xc + dir.y() * yc + dir.z() * (double(bp.zc) + double(bp.above));
                    b.bound = std::min(b.bound, plane);
                }
                // Rounding (the bounds are sums of products of local
                // coordinates, the plane's with float parameters): a
                // micrometre of slack keeps them bounds.
                b.bound += dir.dot(origin_) + 1e-6;
            }
            blocks.push_back(b);
        }
    std::sort(blocks.begin(), blocks.end(), [](const Block& a, const Block& b) { return a.bound > b.bound; });
    // A node's dir . v in local coordinates (the row's part hoisted) is a
    // cheap filter: only a node whose local value is above best_v - dir .
    // origin, less a rounding slack, can beat the best, and only such a node
    // is made and considered as before (dir . v in the site frame), so the
    // answer is the same node.
    const double dir_origin = dir.dot(origin_);
    const double slack = 1e-6 + 1e-13 * (origin_.cwiseAbs().sum() + (max_local_ - min_local_).cast<double>().cwiseAbs().sum() +
                                         std::abs(g.x0) + std::abs(g.y0));
    const double ddx = dir.x() * g.dx, kx0 = dir.x() * g.x0, dz = dir.z();
    double threshold = best_v - dir_origin - slack;
    // The slabs in local coordinates, |a . v_local + offset| <= limit, their
    // limits grown by the same slack (a node outside one is not inside).
    struct LocalSlab {
        Vec3 a;
        double offset, limit;
    };
    std::array<LocalSlab, 4> local_slabs;
    const size_t n_slabs = std::min(slabs.size(), local_slabs.size());
    for (size_t k = 0; k < n_slabs; ++k) {
        const Slab& sl = slabs[k];
        const double scale = 1.0 + sl.a.cwiseAbs().maxCoeff();
        local_slabs[k] = {sl.a, sl.a.dot(origin_) - sl.b, sl.half + scale * slack + 1e-13 * std::abs(sl.b)};
    }
    for (const Block& b : blocks) {
        if (b.bound <= best_v) break;  // no node of this or any later block beats the best
        for (int r = b.ra; r <= b.rb; ++r) {
            const float* row = g.z.data() + size_t(r) * size_t(g.cols);
            const double row_part = kx0 + dir.y() * (g.y0 + r * g.dy);
            for (int c = b.ca; c <= b.cb; ++c) {
                const double local = row_part + c * ddx + dz * double(row[c]);
                if (!(local > threshold)) continue;  // (a missing node: NaN, never above)
                const double xl = g.x0 + c * g.dx, yl = g.y0 + r * g.dy, zl = double(row[c]);
                bool out = false;
                for (size_t k = 0; k < n_slabs && !out; ++k) {
                    const LocalSlab& sl = local_slabs[k];
                    out = std::abs(sl.a.x() * xl + sl.a.y() * yl + sl.a.z() * zl + sl.offset) > sl.limit;
                }
                if (out) continue;
                const double y = origin_.y() + g.y0 + r * g.dy;
                consider(Vec3(origin_.x() + g.x0 + c * g.dx, y, origin_.z() + double(row[c])));
                threshold = best_v - dir_origin - slack;
            }
        }
    }
    return best;
}

}  // namespace traverse
