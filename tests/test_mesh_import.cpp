// The one safe mesh import (assets/mesh_import.hpp) and the mesh-terrain
// cache (assets/terrain_cache.hpp): a crash or hang inside assimp is an
// error naming the file, the child-process and in-process imports give the
// same triangles, a rover visual goes through the same pre-checks as a
// terrain, and the cache returns exactly what the file gives, misses when
// the file changes and survives a corrupt, truncated or foreign cache file.
#include "assets/mesh_import.hpp"
#include "assets/mesh_io.hpp"
#include "assets/terrain_cache.hpp"
#include "assets/terrain_io.hpp"
#include "tests/diagnostics_text.hpp"
#include "tests/scenes.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <string>

namespace fs = std::filesystem;
using namespace traverse;
using testing_text::all;
using testing_text::has;

namespace {

const fs::path kSource = TRAVERSE_SOURCE_DIR;
const fs::path kBadPly = kSource / "tests/regressions/mesh/ply-face-not-an-index-assimp-abort.ply";

fs::path scratch(const std::string& name) {
    const fs::path dir = fs::temp_directory_path() / ("traverse_mesh_import_" + name);
    fs::remove_all(dir);
    fs::create_directories(dir);
    return dir;
}

void write_file(const fs::path& p, const std::string& bytes) { std::ofstream(p, std::ios::binary) << bytes; }

std::string read_file(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// A w x h grid of unit squares as OBJ text, heights from a fixed formula.
std::string grid_obj(int w, int h) {
    std::string s;
    char buf[96];
    for (int j = 0; j <= h; ++j)
        for (int i = 0; i <= w; ++i) {
            std::snprintf(buf, sizeof buf, "v %d %d %.4f\n", i, j, 0.1 * std::sin(0.7 * i) * std::cos(0.3 * j));
            s += buf;
        }
    for (int j = 0; j < h; ++j)
        for (int i = 0; i < w; ++i) {
            const int a = j * (w + 1) + i + 1, b = a + 1, c = a + w + 1, d = c + 1;
            std::snprintf(buf, sizeof buf, "f %d %d %d\nf %d %d %d\n", a, b, d, a, d, c);
            s += buf;
        }
    return s;
}

struct CliRun {
    int code = -1;
    std::string output;
};

// `traverse args`, run after `before` (e.g. "cd DIR &&") when given.
CliRun run_cli(const std::string& args, const std::string& before = "") {
    const std::string cmd = before + std::string(TRAVERSE_BINARY) + " " + args + " 2>&1";
    CliRun r;
    FILE* p = popen(cmd.c_str(), "r");
    char buf[4096];
    size_t n;
    while ((n = fread(buf, 1, sizeof buf, p)) > 0) r.output.append(buf, n);
    const int status = pclose(p);
    r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    return r;
}

// ------------------------------------------------------------ containment ----

// The regression PLY aborts assimp 5.2.4 (an internal assert) when the
// pre-checks let it through: in the child that is an error, not a crash.
TEST(MeshImport, AssimpCrashInTheChildIsAnErrorNamingTheFile) {
    MeshImportOptions opt;
    opt.prechecks = false;
    const Loaded<ImportedMesh> r = import_mesh(kBadPly.string(), opt);
    ASSERT_FALSE(r.ok());
    ASSERT_FALSE(r.errors.empty());
    EXPECT_EQ(r.errors[0].file, kBadPly.string());
    EXPECT_TRUE(has(r.errors, "assimp crashed (signal 6")) << all(r.errors);
    EXPECT_TRUE(has(r.errors, "malformed")) << all(r.errors);
    // The import server died with it; the next import forks a new one.
    const Loaded<ImportedMesh> next = import_mesh((test_scenes::kSharedData / "meshes-assimp/OBJ/box.obj").string());
    EXPECT_TRUE(next.ok()) << all(next.errors);
}

// With the pre-checks, the same file never reaches assimp: a precise reason.
TEST(MeshImport, PrecheckRefusesThePlyBeforeAssimp) {
    const Loaded<ImportedMesh> r = import_mesh(kBadPly.string());
    ASSERT_FALSE(r.ok());
    EXPECT_TRUE(has(r.errors, "PLY face 0")) << all(r.errors);
}

// OutOfMemory.off makes assimp spin (and allocate) for minutes when its
// header is trusted: the child is stopped at the timeout.
TEST(MeshImport, AHangingImportIsStoppedAtTheTimeout) {
    const fs::path off = test_scenes::kSharedData / "meshes-assimp/invalid/OutOfMemory.off";
    if (!fs::exists(off)) GTEST_SKIP() << off << " not found";
    MeshImportOptions opt;
    opt.prechecks = false;
    opt.timeout_s = 2.0;
    const auto t0 = std::chrono::steady_clock::now();
    const Loaded<ImportedMesh> r = import_mesh(off.string(), opt);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.errors[0].file, off.string());
    // Stopped at the timeout, or (under the sanitizers' allocator) dead of
    // the allocation first; either way an error and well before minutes.
    EXPECT_TRUE(has(r.errors, "did not finish reading the mesh within 2 s") || has(r.errors, "assimp") ||
                has(r.errors, "mesh import"))
        << all(r.errors);
    EXPECT_LT(s, 30.0);
    const Loaded<ImportedMesh> next = import_mesh((test_scenes::kSharedData / "meshes-assimp/OBJ/box.obj").string());
    EXPECT_TRUE(next.ok()) << all(next.errors);
}

TEST(MeshImport, ChildAndInProcessGiveTheSameTriangles) {
    for (const char* rel : {"OBJ/box.obj", "PLY/cube.ply", "glTF2/BoxTextured-glTF/BoxTextured.gltf", "STL/Spider_ascii.stl"}) {
        const fs::path p = test_scenes::kSharedData / "meshes-assimp" / rel;
        if (!fs::exists(p)) continue;
        SCOPED_TRACE(rel);
        MeshImportOptions opt;
        opt.normals = true;
        opt.y_up_to_z_up = true;
        const Loaded<ImportedMesh> child = import_mesh(p.string(), opt);
        Loaded<ImportedMesh> local;
        {
            ScopedMeshImportIsolation in_process(MeshImportIsolation::InProcess);
            local = import_mesh(p.string(), opt);
        }
        ASSERT_TRUE(child.ok()) << all(child.errors);
        ASSERT_TRUE(local.ok()) << all(local.errors);
        EXPECT_EQ(child.value->vertices_m, local.value->vertices_m);
        EXPECT_EQ(child.value->normals, local.value->normals);
        EXPECT_EQ(child.value->triangles, local.value->triangles);
        EXPECT_EQ(child.value->normals.size(), child.value->vertices_m.size());
        EXPECT_EQ(child.warnings.size(), local.warnings.size());
    }
}

// A rover visual and a terrain meet the same pre-checks and limits.
TEST(MeshImport, VisualsAndTerrainsShareThePrechecks) {
    const Loaded<MeshData> visual = load_mesh(kBadPly.string());
    const Loaded<Terrain> terrain = load_terrain(kBadPly.string(), {}, {false, ""});
    ASSERT_FALSE(visual.ok());
    ASSERT_FALSE(terrain.ok());
    EXPECT_EQ(visual.errors[0].message, terrain.errors[0].message);
    const Loaded<MeshData> dup = load_mesh((test_scenes::kSharedData / "meshes-assimp/PLY/payload_JVN42386607").string());
    EXPECT_TRUE(has(dup.errors, "declared twice")) << all(dup.errors);
}

// The issue's report: this PLY as a rover visual aborted `traverse render`
// (exit 134). Now: a warning naming it, the built-in rover, a picture.
TEST(MeshImport, BrokenRoverVisualIsAWarningAndThePictureIsDrawn) {
    const fs::path dir = scratch("visual");
    for (const auto& e : fs::directory_iterator(kSource / "assets/data/scenarios/default"))
        fs::copy_file(e.path(), dir / e.path().filename());
    fs::copy_file(kBadPly, dir / "bad.ply");
    std::string rover = read_file(kSource / "assets/data/rovers/mer.json");
    const size_t brace = rover.rfind('}');
    ASSERT_NE(brace, std::string::npos);
    rover = rover.substr(0, brace) + R"(, "visuals": [{"link": "chassis", "mesh": "bad.ply"}]})";
    write_file(dir / "rover.json", rover);
    std::string sc = read_file(dir / "scenario.json");
    const size_t at = sc.find("\"mer\"");
    ASSERT_NE(at, std::string::npos);
    sc.replace(at, 5, "\"rover.json\"");
    write_file(dir / "scenario.json", sc);
    const CliRun r = run_cli("render " + (dir / "scenario.json").string() + " --size 320x240 --samples 1 --out " +
                             (dir / "o.png").string());
    EXPECT_EQ(r.code, 0) << r.output;
    // The warning names the rover file and the mesh it tried.
    EXPECT_NE(r.output.find("warning: " + (dir / "rover.json").string()), std::string::npos) << r.output;
    EXPECT_NE(r.output.find((dir / "bad.ply").string()), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("built-in rover geometry"), std::string::npos) << r.output;
    ASSERT_TRUE(fs::exists(dir / "o.png"));
    EXPECT_GT(fs::file_size(dir / "o.png"), 1000u);
    // With a good wheel mesh beside the broken chassis, only the chassis is
    // left out (one broken visual had dropped them all).
    write_file(dir / "wheel.obj", "v 0 -0.1 -0.1\nv 0 0.1 -0.1\nv 0 0 0.1\nf 1 2 3\n");
    write_file(dir / "rover.json", rover.substr(0, rover.rfind(']')) + R"(, {"link": "wheel", "wheel": "lf", "mesh": "wheel.obj"}]})");
    const CliRun two = run_cli("render " + (dir / "scenario.json").string() + " --size 320x240 --samples 1 --out " +
                               (dir / "o2.png").string());
    EXPECT_EQ(two.code, 0) << two.output;
    EXPECT_NE(two.output.find((dir / "bad.ply").string()), std::string::npos) << two.output;
    EXPECT_NE(two.output.find("drawn without it"), std::string::npos) << two.output;
    EXPECT_EQ(two.output.find("built-in rover geometry"), std::string::npos) << two.output;
}

// A rover file in another folder than the scenario, both named by relative
// paths from the working directory, its visual mesh beside it: found (it was
// looked for at scenario/../rover/../scenario/../mesh, so the box was drawn).
TEST(MeshImport, ARoverVisualBesideTheRoverFileIsFoundFromARelativeScenario) {
    const fs::path dir = scratch("visual_rel");
    fs::create_directories(dir / "site");
    fs::create_directories(dir / "rovers" / "parts");
    for (const auto& e : fs::directory_iterator(kSource / "assets/data/scenarios/default"))
        fs::copy_file(e.path(), dir / "site" / e.path().filename());
    write_file(dir / "rovers" / "parts" / "box.obj",
               "v -0.4 -0.3 0\nv 0.4 -0.3 0\nv 0.4 0.3 0\nv -0.4 0.3 0\nv 0 0 0.3\nf 1 2 5\nf 2 3 5\nf 3 4 5\nf 4 1 5\nf 1 3 2\nf 1 4 3\n");
    std::string rover = read_file(kSource / "assets/data/rovers/mer.json");
    const size_t brace = rover.rfind('}');
    ASSERT_NE(brace, std::string::npos);
    rover = rover.substr(0, brace) + R"(, "visuals": [{"link": "chassis", "mesh": "parts/box.obj"}]})";
    write_file(dir / "rovers" / "mine.json", rover);
    std::string sc = read_file(dir / "site" / "scenario.json");
    const size_t at = sc.find("\"mer\"");
    ASSERT_NE(at, std::string::npos);
    sc.replace(at, 5, "\"../rovers/mine.json\"");
    write_file(dir / "site" / "scenario.json", sc);
    const CliRun r = run_cli("render site/scenario.json --size 320x240 --samples 1 --out o.png", "cd " + dir.string() + " && ");
    EXPECT_EQ(r.code, 0) << r.output;
    EXPECT_EQ(r.output.find("not found"), std::string::npos) << r.output;
    EXPECT_EQ(r.output.find("built-in rover geometry"), std::string::npos) << r.output;
}

// ----------------------------------------------------------------- cache ----

class TerrainCache : public ::testing::Test {
protected:
    void SetUp() override {
        dir_ = scratch(::testing::UnitTest::GetInstance()->current_test_info()->name());
        cache_.directory = (dir_ / "cache").string();
        obj_ = dir_ / "grid.obj";
        write_file(obj_, grid_obj(30, 20));
    }
    std::vector<fs::path> entries() const {
        std::vector<fs::path> out;
        for (const auto& e : fs::directory_iterator(cache_.directory))
            if (e.path().filename().string().rfind("terrain-", 0) == 0) out.push_back(e.path());
        return out;
    }
    static void expect_same(const TerrainMesh& a, const TerrainMesh& b) {
        EXPECT_EQ(a.vertices_m, b.vertices_m);
        EXPECT_EQ(a.triangles, b.triangles);
    }
    fs::path dir_, obj_;
    TerrainCacheOptions cache_;
};

TEST_F(TerrainCache, SecondOpenReadsTheCacheAndGivesTheSameMesh) {
    const Loaded<TerrainMesh> uncached = load_terrain_mesh(obj_.string(), {}, {false, ""});
    ASSERT_TRUE(uncached.ok()) << all(uncached.errors);
    EXPECT_EQ(uncached.value->triangles.size(), 30u * 20u * 2u);
    const Loaded<TerrainMesh> first = load_terrain_mesh(obj_.string(), {}, cache_);
    ASSERT_TRUE(first.ok());
    ASSERT_EQ(entries().size(), 1u);
    // The cache answers even with the source file made unreadable to assimp:
    // same bytes, same key (content, not the name): a copy under a name
    // assimp cannot read hits the same entry.
    const fs::path copy = dir_ / "copy.notamesh";
    fs::copy_file(obj_, copy);
    const Loaded<TerrainMesh> second = load_terrain_mesh(copy.string(), {}, cache_);
    ASSERT_TRUE(second.ok()) << all(second.errors);
    expect_same(*uncached.value, *first.value);
    expect_same(*uncached.value, *second.value);
    EXPECT_EQ(entries().size(), 1u);
}

// The cache is keyed by content, and assimp's warnings name the file it read
// (a missing material library beside it): a copy of the same bytes elsewhere
// must be told of its own path, not the first file's.
TEST_F(TerrainCache, ACachedWarningNamesTheFileOpenedNotTheOneCached) {
    const fs::path a = dir_ / "a" / "site.obj", b = dir_ / "b" / "other.obj";
    fs::create_directories(a.parent_path());
    fs::create_directories(b.parent_path());
    write_file(a, "mtllib site.mtl\nusemtl rock\n" + grid_obj(4, 4));
    fs::copy_file(a, b);
    const Loaded<TerrainMesh> first = load_terrain_mesh(a.string(), {}, cache_);
    ASSERT_TRUE(first.ok()) << all(first.errors);
    const Loaded<TerrainMesh> second = load_terrain_mesh(b.string(), {}, cache_);
    ASSERT_TRUE(second.ok()) << all(second.errors);
    ASSERT_EQ(second.warnings.size(), first.warnings.size());
    const std::string wa = all(first.warnings), wb = all(second.warnings);
    // (assimp names the fallback material library after the file's own path.)
    ASSERT_NE(wa.find((dir_ / "a" / "site").string()), std::string::npos) << wa;
    EXPECT_EQ(wb.find((dir_ / "a").string()), std::string::npos) << wb;
    EXPECT_NE(wb.find((dir_ / "b" / "other").string()), std::string::npos) << wb;
}

TEST_F(TerrainCache, AnEditedFileMissesAndWritesANewEntry) {
    ASSERT_TRUE(load_terrain_mesh(obj_.string(), {}, cache_).ok());
    write_file(obj_, grid_obj(10, 10));
    const Loaded<TerrainMesh> edited = load_terrain_mesh(obj_.string(), {}, cache_);
    ASSERT_TRUE(edited.ok());
    EXPECT_EQ(edited.value->triangles.size(), 200u);
    EXPECT_EQ(entries().size(), 2u);
}

// A glTF's vertices are in the buffer file it names (site.bin beside it):
// editing only that file must miss the cache as editing the .gltf does (the
// key was the .gltf's bytes alone, so the old terrain came back, exit 0).
TEST_F(TerrainCache, AGltfsExternalBufferIsPartOfTheKey) {
    auto write_gltf = [&] {
        write_file(dir_ / "site.gltf", R"({"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
            "nodes": [{"mesh": 0}], "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
            "buffers": [{"uri": "site-data.bin", "byteLength": 60}],
            "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 48}, {"buffer": 0, "byteOffset": 48, "byteLength": 12}],
            "accessors": [{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [-5, -100, -5], "max": [5, 100, 5]},
                          {"bufferView": 1, "componentType": 5123, "count": 6, "type": "SCALAR"}]})");
    };
    auto write_yup = [&](float height) {  // the file's y is the terrain's z
        std::string bin;
        const float v[12] = {-5, height, 5, 5, height, 5, 5, height, -5, -5, height, -5};
        const uint16_t idx[6] = {0, 1, 2, 0, 2, 3};
        bin.append(reinterpret_cast<const char*>(v), sizeof v);
        bin.append(reinterpret_cast<const char*>(idx), sizeof idx);
        write_file(dir_ / "site-data.bin", bin);
    };
    write_gltf();
    write_yup(2.0f);
    const Loaded<TerrainMesh> first = load_terrain_mesh((dir_ / "site.gltf").string(), {}, cache_);
    ASSERT_TRUE(first.ok()) << all(first.errors);
    ASSERT_FALSE(first.value->vertices_m.empty());
    EXPECT_NEAR(first.value->vertices_m[0].z(), 2.0, 1e-6);
    write_yup(12.0f);  // only the buffer changes
    const Loaded<TerrainMesh> second = load_terrain_mesh((dir_ / "site.gltf").string(), {}, cache_);
    ASSERT_TRUE(second.ok()) << all(second.errors);
    EXPECT_NEAR(second.value->vertices_m[0].z(), 12.0, 1e-6) << "the edited buffer is read, not the cached terrain";
    EXPECT_EQ(entries().size(), 2u);
}

TEST_F(TerrainCache, CorruptTruncatedOrForeignCacheIsIgnoredAndRewritten) {
    const Loaded<TerrainMesh> reference = load_terrain_mesh(obj_.string(), {}, {false, ""});
    ASSERT_TRUE(load_terrain_mesh(obj_.string(), {}, cache_).ok());
    ASSERT_EQ(entries().size(), 1u);
    const fs::path entry = entries()[0];
    const std::string good = read_file(entry);
    std::mt19937 rng(7);
    std::vector<std::string> bad = {
        "",                                   // empty
        good.substr(0, 40),                   // header cut
        good.substr(0, good.size() / 2),      // payload cut
        good + "x",                           // trailing byte
        std::string(good.size(), '\0'),       // zeros
        "PK\x03\x04 not a cache at all",      // foreign
    };
    for (size_t at : {size_t(10), size_t(30), size_t(100), good.size() - 5}) {  // one flipped byte each
        std::string s = good;
        s[at] = char(s[at] ^ 0x40);
        bad.push_back(s);
    }
    for (size_t i = 0; i < bad.size(); ++i) {
        SCOPED_TRACE("bad cache " + std::to_string(i));
        write_file(entry, bad[i]);
        const Loaded<TerrainMesh> r = load_terrain_mesh(obj_.string(), {}, cache_);
        ASSERT_TRUE(r.ok()) << all(r.errors);
        expect_same(*reference.value, *r.value);
        EXPECT_EQ(read_file(entry), good) << "the bad entry is rewritten";
    }
}

TEST_F(TerrainCache, AnUnwritableCacheNeverFailsTheLoad) {
    write_file(dir_ / "file", "x");
    TerrainCacheOptions blocked;
    blocked.directory = (dir_ / "file" / "below").string();  // a directory under a file: cannot exist
    EXPECT_EQ(terrain_cache_directory(blocked), "");
    const Loaded<TerrainMesh> r = load_terrain_mesh(obj_.string(), {}, blocked);
    ASSERT_TRUE(r.ok()) << all(r.errors);
}

TEST_F(TerrainCache, TheMemoryLimitStillAppliesToACachedMesh) {
    ASSERT_TRUE(load_terrain_mesh(obj_.string(), {}, cache_).ok());
    TerrainLimits tight;
    tight.max_memory_bytes = 1000;
    const Loaded<TerrainMesh> r = load_terrain_mesh(obj_.string(), tight, cache_);
    EXPECT_FALSE(r.ok());
    EXPECT_TRUE(has(r.errors, "MiB")) << all(r.errors);
}

TEST(TerrainCacheFormat, RandomBytesNeverParse) {
    const TerrainCacheKey key{1, 2, 3};
    std::mt19937 rng(11);
    for (int n = 0; n < 2000; ++n) {
        std::vector<uint8_t> b(size_t(rng() % 300));
        for (uint8_t& x : b) x = uint8_t(rng());
        EXPECT_FALSE(parse_terrain_cache(b.data(), b.size(), key, {}, false).has_value());
    }
}

TEST(TerrainCacheFormat, BytesRoundTripAndTheKeyMustMatch) {
    CachedTerrain c;
    c.mesh.vertices_m = {Vec3(0, 0, 0), Vec3(1, 0, 0.5), Vec3(0, 1, -3900.25)};
    c.mesh.triangles = {{0, 1, 2}};
    c.warnings = {"assimp: a warning"};
    const TerrainCacheKey key{0xABCDEF, 123, 0x101};
    const std::vector<uint8_t> b = terrain_cache_bytes(key, c);
    const auto back = parse_terrain_cache(b.data(), b.size(), key, {});
    ASSERT_TRUE(back.has_value());
    EXPECT_EQ(back->mesh.vertices_m, c.mesh.vertices_m);
    EXPECT_EQ(back->mesh.triangles, c.mesh.triangles);
    EXPECT_EQ(back->warnings, c.warnings);
    for (TerrainCacheKey other : {TerrainCacheKey{0xABCDEE, 123, 0x101}, TerrainCacheKey{0xABCDEF, 124, 0x101},
                                  TerrainCacheKey{0xABCDEF, 123, 0x102}})
        EXPECT_FALSE(parse_terrain_cache(b.data(), b.size(), other, {}).has_value());
}

TEST(TerrainCacheFormat, HashSeesEveryByte) {
    std::string s(1000, 'a');
    const uint64_t h = hash_bytes(s.data(), s.size());
    for (size_t i : {size_t(0), size_t(7), size_t(31), size_t(32), size_t(500), size_t(999)}) {
        std::string t = s;
        t[i] = 'b';
        EXPECT_NE(hash_bytes(t.data(), t.size()), h) << i;
    }
    EXPECT_NE(hash_bytes(s.data(), 999), hash_bytes(s.data(), 1000));
}

}  // namespace
