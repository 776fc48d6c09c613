// Terrain readers: every third-party mesh either loads as a finite surface or
// is refused with a reason; DEMs (PNG16 descriptor, GeoTIFF) reproduce the
// analytic surface they were written from, with north up and holes kept.
#include "assets/dem_write.hpp"
#include "assets/json_util.hpp"
#include "assets/terrain_io.hpp"
#include "tests/scenes.hpp"

#include <gdal.h>
#include <ogr_srs_api.h>
#include <png.h>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <set>
#include <string>

namespace fs = std::filesystem;
using traverse::load_terrain;
using traverse::load_terrain_mesh;

namespace {

std::string all_errors(const traverse::Loaded<traverse::Terrain>& r) {
    std::string s;
    for (const auto& e : r.errors) s += traverse::format(e) + "\n";
    return s;
}
std::string all_errors(const traverse::Loaded<traverse::TerrainMesh>& r) {
    std::string s;
    for (const auto& e : r.errors) s += traverse::format(e) + "\n";
    return s;
}

// A fresh directory per test under the system temp dir.
fs::path scratch_dir(const std::string& name) {
    const fs::path dir = fs::temp_directory_path() / ("traverse_terrain_io_" + name);
    fs::remove_all(dir);
    fs::create_directories(dir);
    return dir;
}

void write_text(const fs::path& p, const std::string& text) {
    std::ofstream(p, std::ios::binary) << text;
}

bool is_mesh_file(const fs::path& p) {
    static const std::set<std::string> skip = {".mtl", ".jpg", ".jpeg", ".png", ".bin", ".txt", ".md", ".config"};
    const std::string name = traverse::ascii_lower(p.filename().string());
    if (name.rfind("license", 0) == 0 || name.rfind("readme", 0) == 0) return false;
    return !skip.count(traverse::ascii_lower(p.extension().string()));
}

// Files assimp (plus our pre-checks) must refuse, and a word the reason must contain.
struct Expected {
    const char* path;  // relative to meshes-assimp/
    const char* reason;
};
const Expected kRefused[] = {
    {"OBJ/point_cloud.obj", "no triangles"},
    {"OBJ/testpoints.obj", "no triangles"},
    {"OBJ/testline.obj", "no triangles"},
    {"PLY/points.ply", "no triangles"},
    {"PLY/payload_JVN42386607", "declared twice"},
    {"glTF2/BoxWithInfinites-glTF-Binary/BoxWithInfinites.glb", "non-finite"},
    {"glTF2/IndexOutOfRange/IndexOutOfRange.gltf", "out of range"},
    {"glTF2/IndexOutOfRange/AllIndicesOutOfRange.gltf", "no triangles"},
    {"glTF2/IncorrectVertexArrays/Cube.gltf", "dropped"},
    {"glTF2/MissingBin/BoxTextured.gltf", "BoxTextured0.bin"},
    {"glTF2/RecursiveNodes/RecursiveNodes.gltf", "recursive"},
    {"glTF2/wrongTypes/badArray.gltf", "array"},
    {"invalid/OutOfMemory.off", "more lines than the file holds"},
    {"invalid/crash-30d6d0f7c529b3b66b4131700b7a4580cd7082df.ply", "binary bytes"},
    {"invalid/box_nested_animation_4286.dae", "holds 3 values"},
    {"invalid/malformed.obj", "index"},
    {"invalid/empty.obj", "small"},
};

}  // namespace

// ------------------------------------------------------------ meshes ----

TEST(TerrainIoMesh, EveryThirdPartyFileLoadsOrIsRefusedWithAReason) {
    const fs::path root = traverse::test_scenes::kSharedData / "meshes-assimp";
    ASSERT_TRUE(fs::is_directory(root)) << root;
    int loaded = 0, refused = 0;
    for (const auto& entry : fs::recursive_directory_iterator(root)) {
        if (!entry.is_regular_file() || !is_mesh_file(entry.path())) continue;
        const std::string path = entry.path().string();
        SCOPED_TRACE(path);
        const auto r = load_terrain(path);
        if (r.ok()) {
            ++loaded;
            EXPECT_GT(r.value->triangle_count(), 0u);
            EXPECT_TRUE(r.value->min_m().allFinite() && r.value->max_m().allFinite());
        } else {
            ++refused;
            ASSERT_FALSE(r.errors.empty());
            EXPECT_FALSE(r.errors[0].message.empty());
            EXPECT_EQ(r.errors[0].file, path);
        }
        // Everything under invalid/ must be refused (malformed2.obj by its
        // empty face line: its missing material alone would not matter).
        const std::string rel = fs::relative(entry.path(), root).generic_string();
        if (rel.rfind("invalid/", 0) == 0) {
            EXPECT_FALSE(r.ok()) << rel;
        }
        if (rel == "invalid/malformed2.obj" && !r.ok()) {
            EXPECT_NE(r.errors[0].message.find("OBJ line 23: a face (\"f\") with 0 vertices"), std::string::npos)
                << r.errors[0].message;
        }
    }
    EXPECT_GT(loaded, 30);
    EXPECT_GT(refused, 20);
}

TEST(TerrainIoMesh, BrokenFilesAreRefusedForTheRightReason) {
    for (const Expected& e : kRefused) {
        const std::string path = (traverse::test_scenes::kSharedData / "meshes-assimp" / e.path).string();
        SCOPED_TRACE(path);
        const auto r = load_terrain_mesh(path);
        ASSERT_FALSE(r.ok());
        ASSERT_FALSE(r.errors.empty());
        EXPECT_NE(r.errors[0].message.find(e.reason), std::string::npos) << all_errors(r);
    }
}

TEST(TerrainIoMesh, MissingAndEmptyInputs) {
    const auto missing = load_terrain("/nonexistent/terrain.obj");
    ASSERT_FALSE(missing.ok());
    EXPECT_NE(missing.errors[0].message.find("not found"), std::string::npos);
    const auto dir = load_terrain(traverse::test_scenes::kSharedData.string());
    ASSERT_FALSE(dir.ok());
    EXPECT_NE(dir.errors[0].message.find("directory"), std::string::npos);
    // A height image given as the terrain itself: the error says what to give instead.
    const fs::path png = scratch_dir("image_terrain") / "heights.PNG";
    std::string error;
    ASSERT_TRUE(traverse::write_png16_grey(png.string(), 3, 3, std::vector<uint16_t>(9, 1), &error));
    const auto t = load_terrain(png.string());
    const auto m = load_terrain_mesh(png.string());
    for (const std::vector<traverse::Diagnostic>* errors : {&t.errors, &m.errors}) {
        ASSERT_FALSE(errors->empty());
        EXPECT_NE(errors->front().message.find("needs a DEM descriptor (a *.dem.json naming it"), std::string::npos)
            << errors->front().message;
    }
}

TEST(TerrainIoMesh, ValidFilesKeepTheirGeometry) {
    const auto box = load_terrain_mesh((traverse::test_scenes::kSharedData / "meshes-assimp/OBJ/box.obj").string());
    ASSERT_TRUE(box.ok()) << all_errors(box);
    EXPECT_EQ(box.value->triangles.size(), 12u);
    EXPECT_EQ(box.value->vertices_m.size(), 8u);  // JoinIdenticalVertices
    // testmixed.obj: a box plus points and lines; the points and lines are dropped.
    const auto mixed = load_terrain_mesh((traverse::test_scenes::kSharedData / "meshes-assimp/OBJ/testmixed.obj").string());
    ASSERT_TRUE(mixed.ok()) << all_errors(mixed);
    EXPECT_EQ(mixed.value->triangles.size(), 12u);
}

// A mesh in map coordinates (UTM northings of 4,100 km) goes through
// assimp's single precision, which rounds them by 0.25 m: refused with how
// to fix it, not read reshaped. Coordinates of a few km (a ulp of a few mm)
// are warned; a DTM at -3,900 m (a quarter of a millimetre) is quiet.
TEST(TerrainIoMesh, AMeshTooFarFromTheOriginForSinglePrecisionIsRefused) {
    const fs::path dir = scratch_dir("far_mesh");
    auto square = [&](const char* name, double x0, double y0, double z0) {
        const fs::path f = dir / name;
        std::ofstream(f) << std::fixed << "v " << x0 << " " << y0 << " " << z0 << "\nv " << x0 + 4 << " " << y0 << " " << z0
                         << "\nv " << x0 + 4 << " " << y0 + 4 << " " << z0 << "\nv " << x0 << " " << y0 + 4 << " "
                         << z0 << "\nf 1 2 3\nf 1 3 4\n";
        return f.string();
    };
    const std::string utm = square("utm.obj", 500000, 4100000, -4000);
    const auto far = load_terrain_mesh(utm, {}, {});
    ASSERT_FALSE(far.ok());
    EXPECT_NE(far.errors[0].message.find("|y| = 4100004 m"), std::string::npos) << far.errors[0].message;
    EXPECT_NE(far.errors[0].message.find("rounds them to 0.25 m"), std::string::npos) << far.errors[0].message;
    EXPECT_NE(far.errors[0].message.find("local origin"), std::string::npos);
    const auto km = load_terrain_mesh(square("km.obj", 20000, 0, 0), {}, {});
    ASSERT_TRUE(km.ok()) << all_errors(km);
    ASSERT_EQ(km.warnings.size(), 1u);
    EXPECT_NE(km.warnings[0].message.find("rounds them to 0.00195 m"), std::string::npos) << km.warnings[0].message;
    const auto dtm = load_terrain_mesh(square("dtm.obj", -150, -150, -3900), {}, {});
    ASSERT_TRUE(dtm.ok()) << all_errors(dtm);
    EXPECT_TRUE(dtm.warnings.empty());
}

TEST(TerrainIoMesh, GltfIsTurnedFromYUpToZUp) {
    // A glTF quad in the x-z plane at y = 2 (y-up: ground at height 2) must
    // come out in the x-y plane at z = 2 with glTF -z becoming site +y.
    const fs::path dir = scratch_dir("gltf");
    // Positions (float32 x4 vertices) + indices (uint16 x6), base64-free: external .bin.
    const float pos[] = {0, 2, 0, 1, 2, 0, 1, 2, -3, 0, 2, -3};
    const uint16_t idx[] = {0, 1, 2, 0, 2, 3};
    {
        std::ofstream bin(dir / "quad.bin", std::ios::binary);
        bin.write(reinterpret_cast<const char*>(pos), sizeof pos);
        bin.write(reinterpret_cast<const char*>(idx), sizeof idx);
    }
    write_text(dir / "quad.gltf", R"({
  "asset": {"version": "2.0"},
  "scene": 0, "scenes": [{"nodes": [0]}],
  "nodes": [{"mesh": 0, "translation": [10, 0, 0]}],
  "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
  "buffers": [{"uri": "quad.bin", "byteLength": 60}],
  "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 48},
                  {"buffer": 0, "byteOffset": 48, "byteLength": 12}],
  "accessors": [{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
                 "min": [0, 2, -3], "max": [1, 2, 0]},
                {"bufferView": 1, "componentType": 5123, "count": 6, "type": "SCALAR"}]
})");
    const auto r = load_terrain((dir / "quad.gltf").string());
    ASSERT_TRUE(r.ok()) << all_errors(r);
    EXPECT_NEAR(r.value->min_m().x(), 10.0, 1e-6);  // the node translation is applied
    EXPECT_NEAR(r.value->max_m().x(), 11.0, 1e-6);
    EXPECT_NEAR(r.value->min_m().y(), 0.0, 1e-6);
    EXPECT_NEAR(r.value->max_m().y(), 3.0, 1e-6);
    const auto h = r.value->height_at(10.5, 1.5);
    ASSERT_TRUE(h.has_value());
    EXPECT_NEAR(*h, 2.0, 1e-6);
}

TEST(TerrainIoMesh, RealTerrainsComeOutZUpWithSensibleExtents) {
    {
        const auto r = load_terrain((traverse::test_scenes::kSharedData / "terrains-real/curiosity-path/curiosity_path.gltf").string());
        ASSERT_TRUE(r.ok()) << all_errors(r);
        const traverse::Vec3 size = r.value->max_m() - r.value->min_m();
        EXPECT_NEAR(size.x(), 304.0, 10.0);
        EXPECT_NEAR(size.y(), 304.0, 10.0);
        EXPECT_NEAR(size.z(), 43.0, 3.0);  // relief: z is the small axis, so z is up
        EXPECT_TRUE(r.value->height_at(0.0, 0.0).has_value());
    }
    {
        // Vertices at z ~ -3,900 m; the node <matrix> lifts them by 3,928.959 m
        // and shifts x/y by (184.6, 64.4), so the site sits near the origin.
        const auto r = load_terrain(
            (traverse::test_scenes::kSharedData / "terrains-real/hirise-mountain/terrain_export_mountain_lowpoly.dae").string());
        ASSERT_TRUE(r.ok()) << all_errors(r);
        const traverse::Vec3 lo = r.value->min_m(), hi = r.value->max_m();
        EXPECT_NEAR(hi.x() - lo.x(), 300.0, 15.0);
        EXPECT_NEAR(hi.y() - lo.y(), 300.0, 15.0);
        EXPECT_GT(hi.z() - lo.z(), 20.0);
        EXPECT_LT(hi.z() - lo.z(), 120.0);
        EXPECT_GT(lo.z(), -100.0);  // node transform applied (else ~ -3,900)
        EXPECT_LT(hi.z(), 100.0);
        EXPECT_NEAR(lo.x(), -119.3, 2.0);
        EXPECT_NEAR(hi.x(), 184.3, 2.0);
        EXPECT_NEAR(lo.y(), -200.6, 2.0);
        EXPECT_NEAR(hi.y(), 95.8, 2.0);
    }
}

// --------------------------------------------------------------- DEM ----

namespace {

// Tilted plane z = a + b x + c y.
struct Plane {
    double a = 1.0, b = 0.1, c = -0.05;
    double z(double x, double y) const { return a + b * x + c * y; }
};

traverse::DemGrid plane_grid(const Plane& p, int w, int h, double cell, double x0, double y0) {
    traverse::DemGrid g;
    g.width = w;
    g.height = h;
    g.cell_m = cell;
    g.origin_m = {x0, y0};
    g.heights_m.resize(size_t(w) * size_t(h));
    for (int r = 0; r < h; ++r)
        for (int c = 0; c < w; ++c)
            g.heights_m[size_t(r) * size_t(w) + size_t(c)] = p.z(x0 + c * cell, y0 + (h - 1 - r) * cell);
    return g;
}

std::string descriptor(const std::string& png, const std::string& extra = "") {
    return "{\"dem\": \"" + png + "\", \"cell_m\": 0.5, \"origin\": [0, 0], \"z_range\": [0, 10]" + extra + "}";
}

}  // namespace

TEST(TerrainIoDem, TiltedPlaneMatchesAnalyticHeights) {
    const fs::path dir = scratch_dir("dem_plane");
    const Plane p;
    const double x0 = 500.0, y0 = -300.0, cell = 0.25;
    std::string error;
    ASSERT_TRUE(traverse::write_dem((dir / "plane").string(), plane_grid(p, 81, 61, cell, x0, y0), &error)) << error;
    const auto r = load_terrain((dir / "plane.dem.json").string());
    ASSERT_TRUE(r.ok()) << all_errors(r);
    EXPECT_EQ(r.value->triangle_count(), size_t(2 * 80 * 60));
    EXPECT_NEAR(r.value->min_m().x(), x0, 1e-6);
    EXPECT_NEAR(r.value->max_m().x(), x0 + 80 * cell, 1e-6);
    EXPECT_NEAR(r.value->min_m().y(), y0, 1e-6);
    EXPECT_NEAR(r.value->max_m().y(), y0 + 60 * cell, 1e-6);
    // Quantisation: 65535 steps over the z range (a few metres): < 0.1 mm.
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> ux(x0, x0 + 80 * cell), uy(y0, y0 + 60 * cell);
    for (int i = 0; i < 200; ++i) {
        const double x = ux(rng), y = uy(rng);
        const auto h = r.value->height_at(x, y);
        ASSERT_TRUE(h.has_value()) << x << ", " << y;
        EXPECT_NEAR(*h, p.z(x, y), 2e-4) << x << ", " << y;
    }
    EXPECT_FALSE(r.value->height_at(x0 - 1.0, y0).has_value());
}

// z_min = z_max describes a flat DEM: every value is that height (it was
// refused, "expected z_min < z_max").
TEST(TerrainIoDem, AnEqualZRangeIsAFlatDem) {
    const fs::path dir = scratch_dir("dem_flat");
    std::vector<uint16_t> v(12);
    for (size_t i = 0; i < v.size(); ++i) v[i] = uint16_t(i * 5000);
    std::string error;
    ASSERT_TRUE(traverse::write_png16_grey((dir / "h.png").string(), 4, 3, v, &error)) << error;
    write_text(dir / "t.dem.json", R"({"dem": "h.png", "cell_m": 0.5, "origin": [0, 0], "z_range": [1, 1]})");
    const auto r = load_terrain((dir / "t.dem.json").string());
    ASSERT_TRUE(r.ok()) << all_errors(r);
    for (const double x : {0.1, 0.7, 1.4})
        for (const double y : {0.1, 0.6, 0.9}) EXPECT_DOUBLE_EQ(*r.value->height_at(x, y), 1.0) << x << ", " << y;
}

TEST(TerrainIoDem, RowZeroIsNorth) {
    // Raw PNG: row 0 bright (z_max), the other rows dark (z_min): the high
    // edge must be at the largest y.
    const fs::path dir = scratch_dir("dem_north");
    const int w = 4, h = 3;
    std::vector<uint16_t> v(size_t(w * h), 0);
    for (int c = 0; c < w; ++c) v[size_t(c)] = 65535;
    std::string error;
    ASSERT_TRUE(traverse::write_png16_grey((dir / "h.png").string(), w, h, v, &error)) << error;
    write_text(dir / "t.dem.json", descriptor("h.png"));
    const auto r = load_terrain((dir / "t.dem.json").string());
    ASSERT_TRUE(r.ok()) << all_errors(r);
    // Origin (0, 0) is the south-west cell centre: rows at y = 1.0 (north), 0.5, 0.
    EXPECT_NEAR(*r.value->height_at(0.7, 1.0), 10.0, 1e-9);
    EXPECT_NEAR(*r.value->height_at(0.7, 0.25), 0.0, 1e-9);
    EXPECT_NEAR(*r.value->height_at(0.7, 0.75), 5.0, 1e-9);
    EXPECT_NEAR(r.value->max_m().y(), 1.0, 1e-9);
    EXPECT_NEAR(r.value->max_m().x(), 1.5, 1e-9);
}

TEST(TerrainIoDem, NodataCellsAreHoles) {
    const fs::path dir = scratch_dir("dem_holes");
    const int w = 9, h = 9;
    std::vector<uint16_t> v(size_t(w * h), 30000);
    v[size_t(4 * w + 4)] = 0;  // centre cell missing: x = 2.0, y = 2.0
    std::string error;
    ASSERT_TRUE(traverse::write_png16_grey((dir / "h.png").string(), w, h, v, &error)) << error;
    write_text(dir / "t.dem.json", descriptor("h.png", ", \"nodata\": 0"));
    const auto r = load_terrain((dir / "t.dem.json").string());
    ASSERT_TRUE(r.ok()) << all_errors(r);
    EXPECT_FALSE(r.value->height_at(2.0, 2.0).has_value());
    const double z = 30000.0 / 65535.0 * 10.0;
    for (const auto& [x, y] : {std::pair{1.5, 2.0}, {2.5, 2.0}, {2.0, 1.5}, {2.0, 2.5}, {1.0, 1.0}, {3.0, 3.0}}) {
        const auto hh = r.value->height_at(x, y);
        ASSERT_TRUE(hh.has_value()) << x << ", " << y;
        EXPECT_NEAR(*hh, z, 1e-9);
    }
    // No triangle touches the missing cell: 2 * 8 * 8 quads' worth minus the 4
    // quads around it, which keep one triangle each (their other three corners).
    EXPECT_EQ(r.value->triangle_count(), size_t(2 * 8 * 8 - 4));
}

namespace {

void write_png8(const fs::path& p, int w, int h) {
    std::FILE* f = std::fopen(p.string().c_str(), "wb");
    ASSERT_NE(f, nullptr);
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
    png_infop info = png_create_info_struct(png);
    if (setjmp(png_jmpbuf(png))) {
        png_destroy_write_struct(&png, &info);
        std::fclose(f);
        FAIL() << "libpng error";
    }
    png_init_io(png, f);
    png_set_IHDR(png, info, png_uint_32(w), png_uint_32(h), 8, PNG_COLOR_TYPE_GRAY, PNG_INTERLACE_NONE,
                 PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_write_info(png, info);
    std::vector<png_byte> row(size_t(w), 128);
    for (int r = 0; r < h; ++r) png_write_row(png, row.data());
    png_write_end(png, nullptr);
    png_destroy_write_struct(&png, &info);
    std::fclose(f);
}

}  // namespace

TEST(TerrainIoDem, BadDescriptorsSayWhatAndWhere) {
    const fs::path dir = scratch_dir("dem_bad");
    std::string error;
    ASSERT_TRUE(traverse::write_png16_grey((dir / "ok.png").string(), 3, 3, std::vector<uint16_t>(9, 1), &error));
    write_png8(dir / "grey8.png", 3, 3);
    // A 16-bit binary PGM (heights 1000): stb reads it, with its bytes swapped.
    {
        std::string pgm = "P5\n3 3\n65535\n";
        for (int i = 0; i < 9; ++i) pgm += std::string{char(0x03), char(0xE8)};
        write_text(dir / "heights.pgm", pgm);
    }

    struct Case {
        const char* name;
        std::string json;
        const char* where;    // expected JSON path ("" = none)
        int line;             // expected line (0 = none)
        const char* message;  // expected part of the message
    };
    const Case cases[] = {
        {"missing_dem", R"({"cell_m": 0.5, "origin": [0, 0], "z_range": [0, 1]})", "/dem", 0, "missing"},
        {"negative_cell", R"({"dem": "ok.png", "cell_m": -0.5, "origin": [0, 0], "z_range": [0, 1]})", "/cell_m", 0,
         "positive number"},
        {"origin_3", R"({"dem": "ok.png", "cell_m": 0.5, "origin": [0, 0, 0], "z_range": [0, 1]})", "/origin", 0,
         "2-element array"},
        {"z_range_order", R"({"dem": "ok.png", "cell_m": 0.5, "origin": [0, 0], "z_range": [2, 1]})", "/z_range", 0,
         "z_min <= z_max"},
        {"eight_bit", R"({"dem": "grey8.png", "cell_m": 0.5, "origin": [0, 0], "z_range": [0, 1]})", "/dem", 0,
         "16-bit"},
        {"pgm16", R"({"dem": "heights.pgm", "cell_m": 0.5, "origin": [0, 0], "z_range": [0, 1]})", "/dem", 0,
         "not a PNG file"},
        {"missing_png", R"({"dem": "nope.png", "cell_m": 0.5, "origin": [0, 0], "z_range": [0, 1]})", "/dem", 0,
         "not found"},
        {"malformed", "{\"dem\": \"ok.png\",\n  \"cell_m\": 0.5,\n  \"origin\": [0, 0]\n  \"z_range\": [0, 1]}", "", 4,
         "invalid JSON"},
    };
    for (const Case& c : cases) {
        SCOPED_TRACE(c.name);
        const fs::path p = dir / (std::string(c.name) + ".dem.json");
        write_text(p, c.json);
        const auto r = load_terrain_mesh(p.string());
        ASSERT_FALSE(r.ok());
        ASSERT_FALSE(r.errors.empty());
        const auto& e = r.errors[0];
        EXPECT_EQ(e.file, p.string());
        EXPECT_EQ(e.where, c.where) << traverse::format(e);
        EXPECT_EQ(e.line, c.line) << traverse::format(e);
        if (c.line > 0) {
            EXPECT_GT(e.column, 0);
        }
        EXPECT_NE(e.message.find(c.message), std::string::npos) << traverse::format(e);
    }
}

// ----------------------------------------------------------- GeoTIFF ----

namespace {

// A w x h Float64 GeoTIFF, north-up, top-left corner (x0, y_top), square
// cells, EPSG code epsg, holes where the value equals nodata.
void write_geotiff(const fs::path& p, int epsg, int w, int h, double x0, double y_top, double cell,
                   const std::vector<double>& z, double nodata) {
    GDALAllRegister();
    GDALDriverH drv = GDALGetDriverByName("GTiff");
    ASSERT_NE(drv, nullptr);
    GDALDatasetH ds = GDALCreate(drv, p.string().c_str(), w, h, 1, GDT_Float64, nullptr);
    ASSERT_NE(ds, nullptr);
    double gt[6] = {x0, cell, 0, y_top, 0, -cell};
    GDALSetGeoTransform(ds, gt);
    OGRSpatialReferenceH srs = OSRNewSpatialReference(nullptr);
    ASSERT_EQ(OSRImportFromEPSG(srs, epsg), OGRERR_NONE);
    GDALSetSpatialRef(ds, srs);
    OSRDestroySpatialReference(srs);
    GDALRasterBandH band = GDALGetRasterBand(ds, 1);
    GDALSetRasterNoDataValue(band, nodata);
    ASSERT_EQ(GDALRasterIO(band, GF_Write, 0, 0, w, h, const_cast<double*>(z.data()), w, h, GDT_Float64, 0, 0),
              CE_None);
    GDALClose(ds);
}

}  // namespace

TEST(TerrainIoGeoTiff, ProjectedDemHeightsAndHoles) {
    const fs::path dir = scratch_dir("geotiff");
    const int w = 20, h = 15;
    const double cell = 2.0, x0 = 500000.0, y_top = 4200000.0;  // UTM-sized coordinates
    const Plane p{-3900.0, 0.02, 0.03};
    std::vector<double> z(size_t(w * h));
    for (int r = 0; r < h; ++r)
        for (int c = 0; c < w; ++c)
            z[size_t(r * w + c)] = p.z(x0 + (c + 0.5) * cell, y_top - (r + 0.5) * cell);
    z[size_t(7 * w + 10)] = -9999.0;  // hole at the centre of cell (row 7, col 10)
    write_geotiff(dir / "dem.tif", 32610, w, h, x0, y_top, cell, z, -9999.0);

    const auto r = load_terrain((dir / "dem.tif").string());
    ASSERT_TRUE(r.ok()) << all_errors(r);
    // Vertices at cell centres.
    EXPECT_NEAR(r.value->min_m().x(), x0 + 0.5 * cell, 1e-6);
    EXPECT_NEAR(r.value->max_m().y(), y_top - 0.5 * cell, 1e-6);
    const double hx = x0 + 10.5 * cell, hy = y_top - 7.5 * cell;
    EXPECT_FALSE(r.value->height_at(hx, hy).has_value());
    const auto beside = r.value->height_at(hx + cell, hy);
    ASSERT_TRUE(beside.has_value());
    EXPECT_NEAR(*beside, p.z(hx + cell, hy), 1e-3);
    const double px = x0 + 3.3 * cell, py = y_top - 12.2 * cell;
    ASSERT_TRUE(r.value->height_at(px, py).has_value());
    EXPECT_NEAR(*r.value->height_at(px, py), p.z(px, py), 1e-3);
}

// A GeoTIFF is known by its magic number, not its name (a DEM saved as
// .gtiff or .dem was "cannot read the mesh: No suitable reader found"); a
// raster DEM in another format (an ISIS3 cube, a PDS3 image) is named, with
// the conversion to a GeoTIFF.
TEST(TerrainIoGeoTiff, AGeoTiffIsKnownByItsBytesAndOtherRasterDemsAreNamed) {
    const fs::path dir = scratch_dir("geotiff_named");
    write_geotiff(dir / "dem.gtiff", 32610, 6, 5, 500000.0, 4200000.0, 1.0, std::vector<double>(30, 12.5), -9999.0);
    const auto r = load_terrain((dir / "dem.gtiff").string());
    ASSERT_TRUE(r.ok()) << all_errors(r);
    EXPECT_NEAR(*r.value->height_at(500002.0, 4199998.0), 12.5, 1e-9);
    std::ofstream(dir / "dtm.cub") << "Object = IsisCube\n  Object = Core\n";
    std::ofstream(dir / "DTEEC.IMG") << "PDS_VERSION_ID = PDS3\nRECORD_TYPE = FIXED_LENGTH\n";
    for (const char* name : {"dtm.cub", "DTEEC.IMG"}) {
        const auto bad = load_terrain((dir / name).string());
        ASSERT_FALSE(bad.ok()) << name;
        const std::string e = all_errors(bad);
        EXPECT_NE(e.find(name), std::string::npos) << e;
        EXPECT_NE(e.find("gdal_translate -of GTiff"), std::string::npos) << e;
        EXPECT_NE(e.find(std::string(name) == "dtm.cub" ? "ISIS3 cube" : "PDS3"), std::string::npos) << e;
    }
}

// A .tif that is no TIFF, or a cut one, says what is wrong with it (GDAL had
// "unknown GDAL error" for an empty file or a PNG renamed).
TEST(TerrainIoGeoTiff, ABrokenTifSaysWhatItIs) {
    const fs::path dir = scratch_dir("geotiff_broken");
    write_text(dir / "empty.tif", "");
    std::string error;
    ASSERT_TRUE(traverse::write_png16_grey((dir / "png_as.tif").string(), 3, 3, std::vector<uint16_t>(9, 1), &error));
    write_geotiff(dir / "whole.tif", 32610, 200, 200, 500000.0, 4200000.0, 1.0, std::vector<double>(40000, 3.0), -9999.0);
    {
        std::ifstream in(dir / "whole.tif", std::ios::binary);
        const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
        std::ofstream(dir / "cut.tif", std::ios::binary) << bytes.substr(0, bytes.size() / 2);
    }
    const std::pair<const char*, const char*> cases[] = {
        {"empty.tif", "the file is empty"}, {"png_as.tif", "is a PNG image"}, {"cut.tif", "truncated or corrupt"}};
    for (const auto& [name, says] : cases) {
        const auto r = load_terrain((dir / name).string());
        ASSERT_FALSE(r.ok()) << name;
        EXPECT_NE(all_errors(r).find(says), std::string::npos) << name << ": " << all_errors(r);
        EXPECT_EQ(all_errors(r).find("unknown GDAL error"), std::string::npos) << all_errors(r);
    }
}

// Other tools write heights as integers with a scale (an Int16 band in
// centimetres: scale 0.01) or in feet: the band's scale, offset and unit make
// them metres (they were read as the raw numbers: 100x too high, or 3.28x),
// and a unit this reader does not know is refused.
TEST(TerrainIoGeoTiff, TheBandsScaleOffsetAndUnitMakeMetres) {
    const fs::path dir = scratch_dir("geotiff_scale");
    const int w = 12, h = 10;
    const double cell = 1.0, x0 = 500000.0, y_top = 4200000.0;
    const Plane p{120.0, 0.05, -0.02};  // metres
    auto write = [&](const std::string& name, double scale, double offset, const char* unit) {
        std::vector<double> raw(size_t(w * h));
        for (int r = 0; r < h; ++r)
            for (int c = 0; c < w; ++c)
                raw[size_t(r * w + c)] = (p.z(x0 + (c + 0.5) * cell, y_top - (r + 0.5) * cell) - offset) / scale;
        write_geotiff(dir / name, 32610, w, h, x0, y_top, cell, raw, -9999.0);
        GDALDatasetH ds = GDALOpen((dir / name).string().c_str(), GA_Update);
        ASSERT_NE(ds, nullptr);
        GDALRasterBandH band = GDALGetRasterBand(ds, 1);
        GDALSetRasterScale(band, scale);
        GDALSetRasterOffset(band, offset);
        GDALSetRasterUnitType(band, unit);
        GDALClose(ds);
    };
    const double qx = x0 + 4.3 * cell, qy = y_top - 6.6 * cell;
    write("cm.tif", 0.01, 0.0, "m");  // raw values in cm, declared by the scale
    write("ft.tif", 1.0, 0.0, "ft");  // written in feet: raw = metres / 1 -> read them as feet
    write("off.tif", 0.5, 100.0, "");
    for (const char* name : {"cm.tif", "off.tif"}) {
        SCOPED_TRACE(name);
        const auto r = load_terrain((dir / name).string());
        ASSERT_TRUE(r.ok()) << all_errors(r);
        ASSERT_TRUE(r.value->height_at(qx, qy).has_value());
        EXPECT_NEAR(*r.value->height_at(qx, qy), p.z(qx, qy), 1e-6);
        EXPECT_FALSE(r.warnings.empty()) << "the conversion is said";
    }
    const auto ft = load_terrain((dir / "ft.tif").string());
    ASSERT_TRUE(ft.ok()) << all_errors(ft);
    EXPECT_NEAR(*ft.value->height_at(qx, qy), p.z(qx, qy) * 0.3048, 1e-6) << "the numbers are feet";
    // A unit written out ("metres above sea level") is metres; one not known
    // is read as metres, and said.
    write("asl.tif", 1.0, 0.0, "metres above sea level");
    const auto asl = load_terrain((dir / "asl.tif").string());
    ASSERT_TRUE(asl.ok()) << all_errors(asl);
    EXPECT_NEAR(*asl.value->height_at(qx, qy), p.z(qx, qy), 1e-6);
    EXPECT_TRUE(asl.warnings.empty());
    write("furlong.tif", 1.0, 0.0, "furlong");
    const auto odd = load_terrain((dir / "furlong.tif").string());
    ASSERT_TRUE(odd.ok()) << all_errors(odd);
    ASSERT_FALSE(odd.warnings.empty());
    EXPECT_NE(odd.warnings.front().message.find("'furlong' is not one this reader knows"), std::string::npos);
}

TEST(TerrainIoGeoTiff, GeographicCrsIsRefused) {
    const fs::path dir = scratch_dir("geotiff_geo");
    write_geotiff(dir / "ll.tif", 4326, 4, 4, -122.0, 38.0, 0.001, std::vector<double>(16, 5.0), -9999.0);
    const auto r = load_terrain_mesh((dir / "ll.tif").string());
    ASSERT_FALSE(r.ok());
    EXPECT_NE(r.errors[0].message.find("projected CRS in metres"), std::string::npos) << all_errors(r);
}
