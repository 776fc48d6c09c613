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
// Precision: vertices are stored as float relative to a local origin (the
// centre of the bounds, kept in double), so a DTM at z = -3,900 m or UTM-sized
// x-y keeps millimetre precision; all query arithmetic is double.
#pragma once

#include "sim/types.hpp"
#include "sim/zones.hpp"

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace traverse {

// A raw surface as a reader produces it: double vertices, site frame.
struct TerrainMesh {
    std::vector<Vec3> vertices_m;
    std::vector<std::array<uint32_t, 3>> triangles;
};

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

    // Highest surface z at (x, y), or nullopt where there is no surface (hole, off the map).
    std::optional<double> height_at(double x_m, double y_m) const;
    // As height_at, with the upward normal of the triangle found.
    std::optional<double> height_at(double x_m, double y_m, Vec3* normal) const;

    // The closest surface point to p within max_distance_m; found = false if none.
    SurfacePoint closest_point(const Vec3& p_m, double max_distance_m) const;
    SurfacePoint closest_point(const Vec3& p_m, double max_distance_m, ContactCache& cache) const;

    Vec3 min_m() const { return origin_ + min_local_.cast<double>(); }
    Vec3 max_m() const { return origin_ + max_local_.cast<double>(); }
    Vec3 origin_m() const { return origin_; }
    size_t triangle_count() const { return tri_.size(); }
    double cell_size_m() const { return cell_; }

    // Calls f(a, b, c) with the site-frame corners of every triangle whose x-y
    // box overlaps [x0, x1] x [y0, y1] (each triangle once).
    void for_each_triangle_in(double x0, double y0, double x1, double y1,
                              const std::function<void(const Vec3&, const Vec3&, const Vec3&)>& f) const;

    // Render access: vertices relative to origin_m(), and triangle corners.
    const std::vector<Eigen::Vector3f>& local_vertices() const { return vertices_; }
    const std::vector<std::array<uint32_t, 3>>& triangles() const { return indices_; }
    Vec3 face_normal(uint32_t triangle) const;

    MaterialMap materials;

private:
    struct Corners {
        Eigen::Vector3f a, b, c;
    };
    void gather(const Vec3& p_local, double radius, ContactCache& cache) const;
    double closest_on_triangle(uint32_t t, const Vec3& p_local, Vec3* q_local) const;
    template <typename F>
    void for_cells(double x0, double y0, double x1, double y1, F&& f) const;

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
    double lower_bound(uint32_t t, const Eigen::Vector4f& p_local_h) const;
    // Grid over x-y in the local frame.
    double cell_ = 1.0;
    double grid_x0_ = 0.0, grid_y0_ = 0.0;
    int nx_ = 1, ny_ = 1;
    std::vector<uint32_t> cell_start_;  // nx*ny + 1
    std::vector<uint32_t> cell_tris_;
};

}  // namespace traverse
