// A DEM kept as a height grid (sim/terrain.hpp) must be the same surface as
// its triangulation indexed as a mesh: the mesh index is a separate
// implementation (bucket grid, per-wheel candidate cache, float culling
// planes), so agreement on random queries over rough ground with holes checks
// the grid's cell walk, its culling and its implicit triangles. The drive
// test checks the whole rehearsal on both.
#include "assets/dem_write.hpp"
#include "assets/rover_io.hpp"
#include "assets/terrain_io.hpp"
#include "sim/rehearsal.hpp"
#include "sim/terrain.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <random>

using namespace traverse;

namespace {

// Rough ground (rocks of a few cells, a 30 cm step) with a few missing nodes.
HeightGrid rough_grid(int cols, int rows, double dx, double dy, unsigned seed, bool holes) {
    HeightGrid g;
    g.cols = cols;
    g.rows = rows;
    g.dx_m = dx;
    g.dy_m = dy;
    g.x0_m = 1000.0 - 0.5 * (cols - 1) * dx;  // off the origin, as a site frame is
    g.y0_m = -2000.0 - 0.5 * (rows - 1) * dy;
    g.z_m.resize(size_t(cols) * rows);
    g.valid.assign(size_t(cols) * rows, 1);
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> noise(-0.04, 0.04);
    for (int r = 0; r < rows; ++r)
        for (int c = 0; c < cols; ++c) {
            const double x = c * std::abs(dx), y = r * std::abs(dy);
            double z = -3900.0 + 0.3 * std::sin(0.7 * x) * std::cos(0.5 * y) + noise(rng);
            if (x > 0.5 * cols * std::abs(dx)) z += 0.3;  // a ledge
            g.z_m[size_t(r) * cols + c] = z;
        }
    if (holes) {
        std::uniform_int_distribution<int> pc(1, cols - 2), pr(1, rows - 2);
        for (int k = 0; k < cols * rows / 40; ++k) g.valid[size_t(pr(rng)) * cols + pc(rng)] = 0;
    }
    return g;
}

// Smooth ground: an 11-degree slope with 30 cm swells, at fine cells (where
// the wheel query culls cells by their distance from p's foot on each cell's
// plane: every cell under a wheel is nearly in one plane).
HeightGrid smooth_grid(int cols, int rows, double cell) {
    HeightGrid g;
    g.cols = cols;
    g.rows = rows;
    g.dx_m = cell;
    g.dy_m = -cell;
    g.x0_m = -0.5 * (cols - 1) * cell;
    g.y0_m = 0.5 * (rows - 1) * cell;
    g.z_m.resize(size_t(cols) * rows);
    g.valid.assign(size_t(cols) * rows, 1);
    for (int r = 0; r < rows; ++r)
        for (int c = 0; c < cols; ++c) {
            const double x = c * cell, y = r * cell;
            g.z_m[size_t(r) * cols + c] = 0.2 * x - 0.05 * y + 0.3 * std::sin(0.7 * x) * std::cos(0.5 * y);
        }
    return g;
}

struct Pair {
    Terrain grid;
    Terrain mesh;
};

Pair both(const HeightGrid& g) {
    std::string err;
    auto grid = Terrain::build(g, &err);
    EXPECT_TRUE(grid) << err;
    auto mesh = Terrain::build(triangulate(g), &err);
    EXPECT_TRUE(mesh) << err;
    return {std::move(*grid), std::move(*mesh)};
}

void expect_same_surface(const HeightGrid& g) {
    const Pair t = both(g);
    ASSERT_TRUE(t.grid.is_height_grid());
    ASSERT_FALSE(t.mesh.is_height_grid());
    EXPECT_EQ(t.grid.triangle_count(), t.mesh.triangle_count());
    EXPECT_NEAR((t.grid.min_m() - t.mesh.min_m()).norm(), 0.0, 1e-3);
    EXPECT_NEAR((t.grid.max_m() - t.mesh.max_m()).norm(), 0.0, 1e-3);
    // The rendering mesh is the triangulation.
    EXPECT_EQ(t.grid.triangles().size(), t.mesh.triangle_count());
    ASSERT_EQ(t.grid.local_vertices().size(), t.mesh.local_vertices().size());
    EXPECT_EQ(t.grid.triangles(), t.mesh.triangles());
    for (size_t i = 0; i < t.grid.local_vertices().size(); ++i) {
        const Vec3 a = t.grid.local_vertices()[i].cast<double>() + t.grid.origin_m();
        const Vec3 b = t.mesh.local_vertices()[i].cast<double>() + t.mesh.origin_m();
        ASSERT_LT((a - b).norm(), 1e-4) << "vertex " << i;
    }

    std::mt19937 rng(7);
    const Vec3 lo = t.mesh.min_m(), hi = t.mesh.max_m();
    std::uniform_real_distribution<double> ux(lo.x() - 0.3, hi.x() + 0.3), uy(lo.y() - 0.3, hi.y() + 0.3);
    std::uniform_real_distribution<double> uz(-0.2, 0.5);
    int heights = 0, contacts = 0;
    ContactCache gc, mc;  // warm, as a wheel's: consecutive queries nearby
    Vec3 walker(0.5 * (lo.x() + hi.x()), 0.5 * (lo.y() + hi.y()), 0);
    for (int i = 0; i < 4000; ++i) {
        const double x = ux(rng), y = uy(rng);
        Vec3 ng, nm;
        const auto hg = t.grid.height_at(x, y, &ng);
        const auto hm = t.mesh.height_at(x, y, &nm);
        ASSERT_EQ(hg.has_value(), hm.has_value()) << "at " << x << ", " << y;
        if (hg) {
            ++heights;
            EXPECT_NEAR(*hg, *hm, 1e-4) << "at " << x << ", " << y;
            EXPECT_GT(ng.dot(nm), 1 - 1e-6) << "at " << x << ", " << y;
        }
        // Cold queries anywhere, and a warm walk like a wheel's.
        const double base = hm.value_or(lo.z());
        const Vec3 p(x, y, base + uz(rng));
        walker += Vec3(std::cos(0.001 * i), std::sin(0.0013 * i), 0) * 0.02;
        walker.x() = std::clamp(walker.x(), lo.x(), hi.x());
        walker.y() = std::clamp(walker.y(), lo.y(), hi.y());
        walker.z() = t.mesh.height_at(walker.x(), walker.y()).value_or(lo.z()) + 0.13;
        for (const Vec3& q : {p, walker}) {
            const bool warm = &q == &walker;
            const SurfacePoint sg = warm ? t.grid.closest_point(q, 0.25, gc) : t.grid.closest_point(q, 0.25);
            const SurfacePoint sm = warm ? t.mesh.closest_point(q, 0.25, mc) : t.mesh.closest_point(q, 0.25);
            ASSERT_EQ(sg.found, sm.found) << "at " << q.transpose() << " d " << sm.distance_m << " " << sg.distance_m;
            if (!sg.found) continue;
            ++contacts;
            EXPECT_NEAR(sg.distance_m, sm.distance_m, 1e-4) << "at " << q.transpose();
            EXPECT_NEAR((sg.point_m - q).norm(), sg.distance_m, 1e-9);
            // Where two triangles tie (an edge or a vertex) either may be
            // named; the closest point itself is the same.
            EXPECT_LT((sg.point_m - sm.point_m).norm(), 2e-3) << "at " << q.transpose();
            if (sm.distance_m > 1e-3) {
                EXPECT_GT(sg.direction.dot(sm.direction), 0.999) << "at " << q.transpose();
            }
            EXPECT_GT(sg.face_normal.z(), 0.0);
            if ((sg.point_m - sm.point_m).norm() < 1e-6 && sg.face_normal.dot(sm.face_normal) > 1 - 1e-6) {
                EXPECT_EQ(sg.projects_inside, sm.projects_inside) << "at " << q.transpose();
            }
        }
    }
    EXPECT_GT(heights, 2000);
    EXPECT_GT(contacts, 3000);

    // Every triangle in a box, each once, and the same set as the mesh's.
    const double x0 = lo.x() + 1.0, y0 = lo.y() + 1.0, x1 = x0 + 1.5, y1 = y0 + 0.7;
    auto inside_count = [&](const Terrain& tt) {
        int n = 0;
        tt.for_each_triangle_in(x0, y0, x1, y1, [&](const Vec3& a, const Vec3& b, const Vec3& c) {
            const Vec3 m = (a + b + c) / 3.0;
            n += m.x() >= x0 && m.x() <= x1 && m.y() >= y0 && m.y() <= y1;
        });
        return n;
    };
    EXPECT_EQ(inside_count(t.grid), inside_count(t.mesh));
    EXPECT_GT(inside_count(t.grid), 100);

    // The highest node along a direction within a rotated footprint (the
    // body clearance's query, culled by block bounds) is the brute-force
    // maximum over every node in the box: chassis-like tilts up to 30
    // degrees, footprints up to 2 m, anywhere on the grid.
    std::uniform_real_distribution<double> tilt(-0.5, 0.5), yaw(-3.2, 3.2), side(0.2, 2.0);
    for (int i = 0; i < 300; ++i) {
        const Vec3 dir = Vec3(tilt(rng), tilt(rng), 1.0).normalized();
        const double cx = ux(rng), cy = uy(rng), a = yaw(rng), hx = side(rng), hy = side(rng);
        const double bx = std::abs(hx * std::cos(a)) + std::abs(hy * std::sin(a));
        const double by = std::abs(hx * std::sin(a)) + std::abs(hy * std::cos(a));
        auto inside = [&](const Vec3& v) {
            const double dx = v.x() - cx, dy = v.y() - cy;
            return std::abs(std::cos(a) * dx + std::sin(a) * dy) <= hx && std::abs(-std::sin(a) * dx + std::cos(a) * dy) <= hy;
        };
        double brute = -std::numeric_limits<double>::infinity();
        t.grid.for_each_vertex_in(cx - bx, cy - by, cx + bx, cy + by, [&](const Vec3& v) {
            if (inside(v)) brute = std::max(brute, dir.dot(v));
        });
        const auto got = t.grid.max_vertex_along(dir, cx - bx, cy - by, cx + bx, cy + by, inside);
        ASSERT_EQ(got.has_value(), std::isfinite(brute)) << "footprint " << i;
        if (got) {
            EXPECT_EQ(dir.dot(*got), brute) << "footprint " << i;
        }
    }
}

}  // namespace

TEST(HeightGrid, IsTheSameSurfaceAsItsTriangulation) {
    expect_same_surface(rough_grid(60, 45, 0.1, -0.1, 1, false));
}

TEST(HeightGrid, IsTheSameSurfaceWithHolesAndEitherAxisDirection) {
    expect_same_surface(rough_grid(50, 40, 0.1, -0.1, 2, true));
    expect_same_surface(rough_grid(40, 50, -0.08, 0.12, 3, true));  // x falls with c, y grows with r
}

TEST(HeightGrid, IsTheSameSurfaceOnSmoothGroundAtFineCells) {
    expect_same_surface(smooth_grid(150, 120, 0.03));
}

// A wheel's cache answers from the cells gathered near an earlier query
// while the wheel stays close to it. Its answers must be the cold query's,
// bit for bit: a wheel walking in millimetre steps (as the solver's
// iterations move it), rising and sinking, with now and then a jump away (as
// the contact-set search tries a far pose), on rough ground with holes and
// on smooth ground at fine cells.
namespace {
void expect_warm_answers_are_cold(const HeightGrid& hg, unsigned seed, bool as_mesh = false) {
    const Pair both_forms = both(hg);
    const Terrain& t = as_mesh ? both_forms.mesh : both_forms.grid;
    const Vec3 lo = t.min_m(), hi = t.max_m();
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> step(-0.004, 0.004), u01(0.0, 1.0);
    ContactCache warm;
    Vec3 p(0.5 * (lo.x() + hi.x()), 0.5 * (lo.y() + hi.y()), 0.0);
    double above = 0.13;
    int reused = 0, found = 0, certified = 0;
    for (int i = 0; i < 6000; ++i) {
        if (u01(rng) < 0.02) {  // a jump, now and then off the grid's edge
            p.x() = lo.x() - 0.4 + u01(rng) * (hi.x() - lo.x() + 0.8);
            p.y() = lo.y() - 0.4 + u01(rng) * (hi.y() - lo.y() + 0.8);
        } else {
            p.x() = std::clamp(p.x() + step(rng), lo.x() - 0.4, hi.x() + 0.4);
            p.y() = std::clamp(p.y() + step(rng), lo.y() - 0.4, hi.y() + 0.4);
        }
        above = std::clamp(above + step(rng), 0.05, 0.3);
        p.z() = t.height_at(p.x(), p.y()).value_or(lo.z()) + above;
        const double reach = 0.2 + 0.1 * u01(rng);  // the search distance changes too
        const Vec3 gathered_at = warm.gather_centre_local;
        const Vec3 certified_at = warm.certified_at_local;
        const uint32_t certified_triangle = warm.certified_triangle;
        const SurfacePoint w = t.closest_point(p, reach, warm);
        reused += warm.gather_centre_local == gathered_at;
        // A mesh answers from its last full query's certificate where that
        // holds (the certificate is then left as it was).
        certified += w.found && certified_triangle != UINT32_MAX && warm.certified_at_local == certified_at;
        const SurfacePoint c = t.closest_point(p, reach);
        ASSERT_EQ(w.found, c.found) << "query " << i << " at " << p.transpose();
        if (!c.found) continue;
        ++found;
        ASSERT_EQ(w.distance_m, c.distance_m) << "query " << i << " at " << p.transpose();
        ASSERT_EQ(w.triangle, c.triangle) << "query " << i << " at " << p.transpose();
        ASSERT_EQ(w.point_m, c.point_m) << "query " << i;
    }
    EXPECT_GT(found, 3500);
    // The cache is used (most steps stay within its margin) and refilled
    // (after every jump, and as the wheel walks on).
    EXPECT_GT(reused, 3000);
    EXPECT_LT(reused, 5900);
    if (as_mesh) {  // a few of these 4 mm steps keep their triangle certified (the path runs), most not
        EXPECT_GT(certified, 5);
        EXPECT_LT(certified, 3000);
    }
}
}  // namespace

TEST(HeightGrid, AWarmWheelQueryAnswersExactlyAsAColdOne) {
    expect_warm_answers_are_cold(rough_grid(50, 40, 0.1, -0.1, 2, true), 11);
    expect_warm_answers_are_cold(smooth_grid(150, 120, 0.03), 12);
}

TEST(TerrainMesh, AWarmWheelQueryAnswersExactlyAsAColdOne) {
    expect_warm_answers_are_cold(rough_grid(50, 40, 0.1, -0.1, 2, true), 13, true);
    expect_warm_answers_are_cold(smooth_grid(150, 120, 0.03), 14, true);
}

TEST(HeightGrid, RefusesAGridWithoutATriangle) {
    HeightGrid g = rough_grid(4, 4, 1, -1, 4, false);
    for (size_t i = 0; i < g.valid.size(); i += 2) g.valid[i] = 0;  // no 2 x 2 block keeps three
    std::string err;
    EXPECT_FALSE(Terrain::build(g, &err));
    EXPECT_NE(err.find("no triangles"), std::string::npos) << err;
}

TEST(HeightGrid, RefusesCellsSmallerThanAMicrometre) {
    HeightGrid g = rough_grid(4, 4, 1e-9, -1e-9, 5, false);  // nanometre cells: a unit mistake
    std::string err;
    EXPECT_FALSE(Terrain::build(g, &err));
    EXPECT_NE(err.find("micrometre"), std::string::npos) << err;
    EXPECT_NE(err.find("cells are 1e-09 x 1e-09 m"), std::string::npos) << err;  // their size, not 0.000000
}

// A DEM file opens as a height grid, and a drive over it is the drive over
// its triangles indexed as a mesh (to well under a millimetre at the end).
TEST(HeightGrid, ADemDriveMatchesTheDriveOnItsMesh) {
    const auto dir = std::filesystem::temp_directory_path() / "traverse_test_height_grid";
    std::filesystem::create_directories(dir);
    DemGrid d;
    d.width = 220;
    d.height = 160;
    d.cell_m = 0.1;
    d.origin_m = {-11.0, -8.0};
    d.heights_m.resize(size_t(d.width) * d.height);
    std::mt19937 rng(11);
    std::uniform_real_distribution<double> noise(0.0, 0.05);
    for (int r = 0; r < d.height; ++r)
        for (int c = 0; c < d.width; ++c) {
            const double x = d.origin_m[0] + c * d.cell_m;
            d.heights_m[size_t(r) * d.width + c] = 0.2 * std::sin(0.9 * x) + noise(rng) + (x > 2.0 ? 0.08 : 0.0);
        }
    const std::string prefix = (dir / "rough").string();
    std::string err;
    ASSERT_TRUE(write_dem(prefix, d, &err)) << err;
    const auto grid = load_terrain(prefix + ".dem.json");
    ASSERT_TRUE(grid.ok());
    EXPECT_TRUE(grid.value->is_height_grid());
    const auto mesh_file = load_terrain_mesh(prefix + ".dem.json");
    ASSERT_TRUE(mesh_file.ok());
    auto mesh = Terrain::build(*mesh_file.value, &err);
    ASSERT_TRUE(mesh) << err;
    EXPECT_EQ(grid.value->triangle_count(), mesh->triangle_count());

    const RoverModel m = builtin_mer();
    const std::vector<Command> cmds = {arc_command(14.0), arc_command(3.0, 4.0)};
    const Rehearsal rg = rehearse(m, *grid.value, cmds, {-8, 0, 0.1});
    const Rehearsal rm = rehearse(m, *mesh, cmds, {-8, 0, 0.1});
    ASSERT_EQ(rg.samples.size(), rm.samples.size());
    ASSERT_GT(rg.samples.size(), 1000u);
    double worst_z = 0, worst_angle = 0, worst_clearance = 0;
    for (size_t i = 0; i < rg.samples.size(); ++i) {
        const RoverState& g = rg.samples[i].state;
        const RoverState& k = rm.samples[i].state;
        worst_z = std::max(worst_z, std::abs(g.z_m - k.z_m));
        // The body's clearance: the grid's branch and bound over blocks
        // against every mesh vertex under the body.
        worst_clearance = std::max(worst_clearance, std::abs(rg.samples[i].clearance_m - rm.samples[i].clearance_m));
        worst_angle = std::max({worst_angle, std::abs(g.roll_rad - k.roll_rad), std::abs(g.pitch_rad - k.pitch_rad),
                                std::abs(g.rocker_rad - k.rocker_rad), std::abs(g.bogie_left_rad - k.bogie_left_rad),
                                std::abs(g.bogie_right_rad - k.bogie_right_rad)});
    }
    EXPECT_LT(worst_z, 1e-3);
    EXPECT_LT(worst_clearance, 1e-3);
    EXPECT_LT(worst_angle, 0.05 * M_PI / 180);
    EXPECT_EQ(rg.events.size(), rm.events.size());
    std::filesystem::remove_all(dir);
}
