// Replays every input the fuzzers ever crashed on (tests/regressions/<target>/)
// and every seed of their corpora (tests/fuzz/corpus/<target>/) through the
// same entry points the fuzzers use (tests/fuzz/targets.hpp): each must come
// back as a value or a non-empty error list. Under the sanitizer build
// (tools/test) an out-of-bounds read or UB in a reader fails here too.
#include "tests/fuzz/targets.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <set>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;
using traverse::fuzz::Target;

const fs::path kSource = TRAVERSE_SOURCE_DIR;

std::vector<fs::path> files_under(const fs::path& dir) {
    std::vector<fs::path> out;
    std::error_code ec;
    if (!fs::is_directory(dir, ec)) return out;
    for (const auto& e : fs::directory_iterator(dir))
        if (e.is_regular_file() && e.path().filename() != "README.md") out.push_back(e.path());
    std::sort(out.begin(), out.end());
    return out;
}

std::vector<uint8_t> bytes_of(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

class Replay : public ::testing::TestWithParam<Target> {};

TEST_P(Replay, EveryRegressionAndSeedGivesAValueOrAnError) {
    const Target& t = GetParam();
    size_t replayed = 0;
    for (const fs::path& dir : {kSource / "tests/regressions" / t.name, kSource / "tests/fuzz/corpus" / t.name}) {
        for (const fs::path& f : files_under(dir)) {
            const std::vector<uint8_t> data = bytes_of(f);
            const traverse::fuzz::Outcome o = t.run(data.data(), data.size());
            EXPECT_TRUE(o.consistent()) << f << ": neither a value nor an error";
            ++replayed;
        }
    }
    EXPECT_GT(replayed, 0u) << "no seed corpus for target " << t.name;
}

INSTANTIATE_TEST_SUITE_P(Fuzz, Replay, ::testing::ValuesIn(traverse::fuzz::targets()),
                         [](const ::testing::TestParamInfo<Target>& i) { return std::string(i.param.name); });

TEST(Regressions, EveryFolderNamesAFuzzTarget) {
    std::set<std::string> names;
    for (const Target& t : traverse::fuzz::targets()) names.insert(t.name);
    std::error_code ec;
    for (const fs::path& dir : {kSource / "tests/regressions", kSource / "tests/fuzz/corpus"}) {
        if (!fs::is_directory(dir, ec)) continue;
        for (const auto& e : fs::directory_iterator(dir))
            if (e.is_directory()) { EXPECT_TRUE(names.count(e.path().filename().string())) << e.path(); }
    }
}

// Valid seeds must load: a reader that refused everything would pass the
// replay above trivially.
TEST(Regressions, ValidSeedsLoad) {
    auto run = [](const char* target, const char* file) {
        for (const Target& t : traverse::fuzz::targets()) {
            if (std::string(t.name) != target) continue;
            const std::vector<uint8_t> data = bytes_of(kSource / "tests/fuzz/corpus" / target / file);
            return t.run(data.data(), data.size()).ok;
        }
        return false;
    };
    EXPECT_TRUE(run("sequence", "basic.seq"));
    EXPECT_TRUE(run("editor_script", "every_action.txt"));
    EXPECT_TRUE(run("scenario", "full.json"));
    EXPECT_TRUE(run("rover", "msl-like.json"));
    EXPECT_TRUE(run("model", "custom.json"));
    EXPECT_TRUE(run("telemetry", "basic.csv"));
    EXPECT_TRUE(run("telemetry", "bom_crlf_mer.csv"));
    EXPECT_TRUE(run("telemetry", "quoted.csv"));
    EXPECT_TRUE(run("campaign", "full.json"));
    EXPECT_TRUE(run("history", "two.jsonl"));
    EXPECT_TRUE(run("history", "crlf_cut.jsonl"));
    EXPECT_TRUE(run("geojson", "zones.geojson"));
    EXPECT_TRUE(run("dem_descriptor", "full.dem.json"));
    EXPECT_TRUE(run("dem_png", "grey16_nodata.png"));
    EXPECT_TRUE(run("mesh", "quad.obj"));
    EXPECT_TRUE(run("mesh", "tri.ply"));
    EXPECT_TRUE(run("mesh", "tri.stl"));
    EXPECT_TRUE(run("rules", "full.json"));
    EXPECT_TRUE(run("rules", "minimal.json"));
    EXPECT_TRUE(run("record", "record.json"));
    EXPECT_TRUE(run("urdf", "tiny.urdf"));
    EXPECT_TRUE(run("urdf", "tiny-collision.urdf"));
    EXPECT_TRUE(run("geotiff", "small.tif"));
    EXPECT_TRUE(run("geotiff", "nodata.tif"));
    EXPECT_TRUE(run("rover_file", "collision.json"));
    EXPECT_TRUE(run("rover_file", "mer.json"));
}

}  // namespace
