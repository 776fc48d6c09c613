// The terrain surface and its spatial index: a triangle soup in site-frame
// metres with fast height, closest-point (wheel-to-surface) and ray queries.
//
// Index choice. Rover terrains are 2.5-D (DEMs, orbital/stereo meshes), so a
// uniform 2-D grid of triangle buckets over x-y beats a 3-D BVH here: a query
// touches a handful of cells with no tree descent, the build is two linear
// passes (counting sort), and memory is one index per triangle-cell overlap.
// Overhangs and walls still work (a cell lists every triangle whose x-y box
// overlaps it; queries test them in 3-D). Wheel distance queries are made
// cheap across the small steps of a drive by a per-wheel candidate cache (see
// ContactCache): the set of triangles within a radius is gathered once and
// reused exactly while the wheel stays inside it; each candidate is culled by
// a bounding sphere, then by its plane and edge planes, before an exact test.
//
// A DEM is kept as what it is (Terrain::build(const HeightGrid&)): one float
// height per node of its regular x-y grid, 4 bytes a node instead of about
// 170 bytes a triangle, the triangles implicit (the same two per cell as
// triangulate()). Its queries walk the grid cells near the query point,
// culled by each cell's box (x-y rectangle and height range) and by the plane
// fitted to its corners (the distance to it, and how far the query point's
// foot on it lies from the cell), so their cost follows the cells within one
// wheel radius, not the size of the DEM.
//
// Precision: vertices are stored as float relative to a local origin (the
// centre of the bounds, kept in double), so a DTM at z = -3,900 m or UTM-sized
// x-y keeps millimetre precision; all query arithmetic is double.
#pragma once

#include "sim/types.hpp"
#include "sim/zones.hpp"

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace traverse {

// A raw surface as a reader produces it: double vertices, site frame.
struct TerrainMesh {
    std::vector<Vec3> vertices_m;
    std::vector<std::array<uint32_t, 3>> triangles;
};

// A raster of heights with node coordinates x(c) = x0_m + c * dx_m,
// y(r) = y0_m + r * dy_m (row 0 first in memory), as the DEM readers make it.
struct HeightGrid {
    int cols = 0;
    int rows = 0;
    double x0_m = 0.0, y0_m = 0.0;
    double dx_m = 1.0, dy_m = -1.0;
    std::vector<double> z_m;     // cols * rows, row-major
    std::vector<uint8_t> valid;  // 1 = height present, 0 = missing
};

// The grid's triangles as a mesh: a node is a vertex; a cell with four valid
// corners gives two triangles (split along its south-west to north-east
// diagonal), three give one, fewer none (holes stay holes). Counter-clockwise
// seen from above. The one rule the grid terrain's implicit triangles follow.
TerrainMesh triangulate(const HeightGrid& g);

// Per-wheel scratch that makes repeated nearby closest-point queries cheap.
// Holds every triangle whose distance from gather_centre is at most
// gather_radius, with a lower bound of that distance.
struct ContactCache {
    Vec3 gather_centre_local{0, 0, 0};
    double gather_radius_m = -1.0;  // < 0: empty
    std::vector<uint32_t> triangles;
    std::vector<float> lower_bound_m;  // distance lower bound from gather_centre
    uint32_t last_triangle = UINT32_MAX;
    const void* owner = nullptr;  // the Terrain it was gathered on (ids are per terrain)
    // The last full query's answer as a certificate (meshes): from
    // certified_at_local every triangle but certified_triangle lies at least
    // certified_bound_m away. A query within delta of that point whose
    // distance to certified_triangle is below certified_bound_m - delta has
    // it as its closest triangle: the full search would find the same.
    Vec3 certified_at_local{0, 0, 0};
    uint32_t certified_triangle = UINT32_MAX;
    double certified_bound_m = -1.0;
};

struct SurfacePoint {
    bool found = false;
    double distance_m = 0.0;      // from the query point to the surface
    Vec3 point_m{0, 0, 0};        // closest surface point, site frame
    Vec3 direction{0, 0, 1};      // unit, from surface point towards the query point
    Vec3 face_normal{0, 0, 1};    // unit normal of the triangle hit (upward-facing)
    uint32_t triangle = UINT32_MAX;
    bool projects_inside = false;  // the query point projects onto the triangle (surface right below)
};

class Terrain {
public:
    // Builds the index. Fails (returns nullopt, fills error) when no usable
    // triangle remains or a coordinate is not finite.
    static std::optional<Terrain> build(const TerrainMesh& mesh, std::string* error);
    // The same surface as build(triangulate(grid)), stored as the grid.
    static std::optional<Terrain> build(const HeightGrid& grid, std::string* error);
    bool is_height_grid() const { return grid_ != nullptr; }

    // Highest surface z at (x, y), or nullopt where there is no surface (hole, off the map).
    std::optional<double> height_at(double x_m, double y_m) const;
    // As height_at, with the upward normal of the triangle found.
    std::optional<double> height_at(double x_m, double y_m, Vec3* normal) const;
    // Where the x-y segment from a to b first has no surface under it, with
    // the last point before it that has one (a itself when a has none), or
    // nullopt. A height grid with missing cells is checked at every half
    // cell (one without: nullopt at no cost); a mesh exactly, from the parts
    // of the segment over each triangle near it (a hole, or the mesh's edge).
    struct Gap {
        Vec2 before_m;
        Vec2 at_m;
    };
    // `hint` (meshes; may be null): a triangle found under b by the last call
    // for this wheel, kept up to date; a segment over it alone is answered
    // from it (a triangle is convex), without the search.
    std::optional<Gap> gap_along(const Vec2& a_m, const Vec2& b_m, uint32_t* hint = nullptr) const;

    // Calls f(v) with the site-frame vertices of the surface over
    // [x0, x1] x [y0, y1] (a superset; a mesh vertex may come more than once).
    void for_each_vertex_in(double x0, double y0, double x1, double y1,
                            const std::function<void(const Vec3&)>& f) const;
    // Of the vertices v over [x0, x1] x [y0, y1] with inside(v), the one that
    // maximises dir . v (dir.z() > 0: the highest along dir), or nullopt. By
    // branch and bound: a height grid over blocks of cells (their highest
    // corner, their plane), a mesh over its index cells (their highest
    // vertex), so a body's footprint costs a few blocks or cells, each vertex
    // once, not every triangle corner.
    // Optionally, slabs |a . v - b| <= half (site frame) that every v with
    // inside(v) lies in: a height grid tests them first, cheaply, and asks
    // inside only of the vertices within them (the answer is the same).
    struct Slab {
        Vec3 a{0, 0, 0};
        double b = 0.0, half = 0.0;
    };
    std::optional<Vec3> max_vertex_along(const Vec3& dir, double x0, double y0, double x1, double y1,
                                         const std::function<bool(const Vec3&)>& inside,
                                         std::span<const Slab> slabs = {}) const;

    // The closest point to p on one triangle (an id a query returned), as a
    // query would report it were that triangle the closest; projects_inside
    // is not set. found = false for an id this terrain does not have.
    SurfacePoint closest_on(uint32_t triangle, const Vec3& p_m) const;

    // The closest surface point to p within max_distance_m; found = false if none.
    SurfacePoint closest_point(const Vec3& p_m, double max_distance_m) const;
    SurfacePoint closest_point(const Vec3& p_m, double max_distance_m, ContactCache& cache) const;

    Vec3 min_m() const { return origin_ + min_local_.cast<double>(); }
    Vec3 max_m() const { return origin_ + max_local_.cast<double>(); }
    Vec3 origin_m() const { return origin_; }
    size_t triangle_count() const { return triangle_count_; }
    double cell_size_m() const { return cell_; }

    // Calls f(a, b, c) with the site-frame corners of every triangle whose x-y
    // box overlaps [x0, x1] x [y0, y1] (each triangle once).
    void for_each_triangle_in(double x0, double y0, double x1, double y1,
                              const std::function<void(const Vec3&, const Vec3&, const Vec3&)>& f) const;

    // Render access: vertices relative to origin_m(), and triangle corners. A
    // height grid makes them on the first call (thread-safe; the copies of a
    // terrain share them).
    const std::vector<Eigen::Vector3f>& local_vertices() const;
    const std::vector<std::array<uint32_t, 3>>& triangles() const;
    // Upward unit normal of a triangle (an id from SurfacePoint::triangle).
    Vec3 face_normal(uint32_t triangle) const;

    MaterialMap materials;

private:
    struct Corners {
        Eigen::Vector3f a, b, c;
    };
    void gather(const Vec3& p_local, double radius, ContactCache& cache) const;
    std::optional<Gap> mesh_gap_along(const Vec2& a_m, const Vec2& b_m, uint32_t* hint) const;
    double closest_on_triangle(uint32_t t, const Vec3& p_local, Vec3* q_local) const;
    template <typename F>
    void for_cells(double x0, double y0, double x1, double y1, F&& f) const;
    // f(triangle) once for each mesh triangle listed in a bucket over the local box.
    template <typename F>
    void for_mesh_triangles_in(double lx0, double ly0, double lx1, double ly1, F&& f) const;

    Vec3 origin_{0, 0, 0};
    Eigen::Vector3f min_local_{0, 0, 0}, max_local_{0, 0, 0};
    std::vector<Eigen::Vector3f> vertices_;
    std::vector<std::array<uint32_t, 3>> indices_;
    std::vector<Corners> tri_;
    std::vector<Eigen::Vector4f> sphere_;  // bounding sphere (centre, radius), local frame
    // For a tight, cheap lower bound on point-triangle distance: the unit
    // plane (n, -n.a) and the three in-plane outward edge planes (m, -m.v).
    struct Planes {
        Eigen::Vector4f face;
        std::array<Eigen::Vector4f, 3> edge;
    };
    std::vector<Planes> planes_;
    std::vector<std::array<int32_t, 2>> home_cell_;  // grid cell of each triangle's x-y box minimum
    // A mesh's vertices by the x-y cell they lie in (each vertex of a usable
    // triangle once, local frame; cell c's are vcell_vertices_[vcell_start_[c]
    // .. vcell_start_[c + 1])), and each cell's highest z (-inf: none): the
    // body clearance's branch and bound visits a few cells' vertices, each once.
    std::vector<uint32_t> vcell_start_;
    std::vector<Eigen::Vector3f> vcell_vertices_;
    std::vector<float> vcell_zmax_;
    double lower_bound(uint32_t t, const Eigen::Vector4f& p_local_h) const;
    // Grid over x-y in the local frame.
    double cell_ = 1.0;
    double grid_x0_ = 0.0, grid_y0_ = 0.0;
    int nx_ = 1, ny_ = 1;
    std::vector<uint32_t> cell_start_;  // nx*ny + 1
    std::vector<uint32_t> cell_tris_;

    // A height grid (null for a mesh): nodes in the local frame, NaN where a
    // height is missing. Triangle id = 2 * (r * (cols - 1) + c) + k for the
    // k-th triangle of cell (c, r).
    struct Grid {
        int cols = 0, rows = 0;
        double x0 = 0, y0 = 0, dx = 1, dy = -1;
        std::vector<float> z;
        bool has_gaps = false;  // a node is missing: some cell has fewer than two triangles
        // Per cell (c, r) at r * (cols - 1) + c: the lowest and highest corner
        // height, {+inf, -inf} for a cell without a triangle.
        std::vector<std::array<float, 2>> zrange;
        // Per block of kBlock x kBlock nodes (block (i, j) at j * bcols + i):
        // the highest node, -inf for a block without one.
        static constexpr int kBlock = 8;
        int bcols = 0, brows = 0;
        std::vector<float> block_zmax;
        // And a plane under which every node of the block lies: z <= zc +
        // gx (x - xc) + gy (y - yc) + above, (xc, yc) the block's first node
        // (a least-squares fit, `above` its largest miss upwards).
        struct BlockPlane {
            float zc = 0, gx = 0, gy = 0, above = std::numeric_limits<float>::infinity();
        };
        std::vector<BlockPlane> block_plane;
        // Per block of kBlock x kBlock cells (cells i * kBlock .. + kBlock - 1,
        // so nodes to i * kBlock + kBlock; block (i, j) at j * bcols + i): a
        // band every point of its triangles lies in, |z - (zc + gx (x - xc) +
        // gy (y - yc))| <= half, (xc, yc) its first node; half = inf without
        // one. The wheel query's scan skips the cells of a block whose band is
        // out of reach and visits only those near p's foot on it.
        struct CellBand {
            float zc = 0, gx = 0, gy = 0, half = std::numeric_limits<float>::infinity();
        };
        std::vector<CellBand> cell_band;
        // The wheel query's gather margin (grid_closest_point), in metres.
        // The cells a gather takes lie in a band about sqrt(2 wheel radius
        // margin) wide round the contact, so a margin that grows with the
        // cell's area keeps about as many cells in it at any resolution. (A
        // wider margin spares gathers, but each later query bounds all the
        // gathered cells: fine cells make a wide band dear.) At least 3 mm,
        // so the millimetre moves of a wheel through the solver's iterations
        // stay within one gather; at most 3 cm.
        double gather_margin = 0.015;
    };
    struct GridTriangles;  // the triangles of one cell (terrain.cpp)
    struct LazyMesh;       // a grid's vertices and triangles, made for rendering
    std::shared_ptr<const Grid> grid_;
    std::shared_ptr<LazyMesh> lazy_;
    size_t triangle_count_ = 0;
    GridTriangles grid_cell(int c, int r) const;
    bool grid_triangle(uint32_t id, Vec3* a, Vec3* b, Vec3* c) const;
    std::optional<double> grid_height_at(double x_local, double y_local, Vec3* normal) const;
    SurfacePoint grid_closest_point(const Vec3& p_local, double max_distance_m, ContactCache& cache) const;
    // A lower bound on the distance from p to cell (c, r)'s triangles (exact enough
    // to cull; above `reach` it may stop at the first bound that exceeds it).
    double grid_cell_lower_bound(int c, int r, const Vec3& p_local, double reach) const;
};

}  // namespace traverse
