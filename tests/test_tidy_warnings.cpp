// What used to pass silently now says so (issue 10's tidy list): a render
// output not named .png is refused; --quiet silences an importer's notes;
// ARC length=0 is a warning at file:line:col; a material_slip material that
// no polygon has, or no materials map at all, is a warning naming the model.
#include "assets/model_io.hpp"
#include "sequence/parser.hpp"

#include "tests/cli_run.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

namespace fs = std::filesystem;
using namespace traverse;

namespace {

const fs::path kSource = TRAVERSE_SOURCE_DIR;

using traverse::testing_cli::CliRun;

CliRun run_cli(const std::string& args) { return traverse::testing_cli::run_program(TRAVERSE_BINARY, args); }

fs::path scratch(const std::string& name) {
    const fs::path dir = fs::temp_directory_path() / ("traverse_tidy_" + name);
    fs::remove_all(dir);
    fs::create_directories(dir);
    return dir;
}

const std::string kDefault = (kSource / "assets/data/scenarios/default/scenario.json").string();

TEST(Tidy, RenderRefusesAnOutputThatIsNotPng) {
    const fs::path dir = scratch("jpg");
    for (const char* name : {"x.jpg", "x.PNG.tmp", "x"}) {
        SCOPED_TRACE(name);
        const CliRun r = run_cli("render " + kDefault + " --size 64x64 --out " + (dir / name).string());
        EXPECT_EQ(r.code, 2) << r.output;
        EXPECT_NE(r.output.find("PNG images only"), std::string::npos) << r.output;
        EXPECT_FALSE(fs::exists(dir / name));
    }
    const CliRun ok = run_cli("render " + kDefault + " --size 64x64 --samples 1 -q --out " + (dir / "x.PNG").string());
    EXPECT_EQ(ok.code, 0) << ok.output;  // the extension's case does not matter
}

TEST(Tidy, QuietSilencesTheUrdfImportersNotes) {
    const std::string m2020 = (kSource / "assets/data/scenarios/curiosity-path-m2020/scenario.json").string();
    if (!fs::exists(kSource / "../shared/data/m2020-rsvp/m2020.urdf")) GTEST_SKIP() << "no M2020 URDF";
    const fs::path dir = scratch("quiet");
    const CliRun loud = run_cli("rehearse " + m2020 + " --out " + (dir / "a").string());
    const CliRun quiet = run_cli("rehearse " + m2020 + " -q --out " + (dir / "b").string());
    EXPECT_NE(loud.output.find("note: "), std::string::npos) << loud.output;
    EXPECT_NE(loud.output.find("assumed"), std::string::npos) << loud.output;
    EXPECT_EQ(quiet.output.find("assumed"), std::string::npos) << quiet.output;
    EXPECT_EQ(quiet.output.find("note: "), std::string::npos) << quiet.output;
    EXPECT_EQ(loud.code, quiet.code);
}

TEST(Tidy, ZeroLengthArcIsAWarningAtItsPlace) {
    const Loaded<Sequence> s = parse_sequence("TURN by=10\n  ARC length=0 radius=4\nARC length=1\n", "d.seq");
    ASSERT_TRUE(s.ok());
    EXPECT_EQ(s.value->commands.size(), 3u);  // legal: kept
    ASSERT_EQ(s.warnings.size(), 1u);
    EXPECT_EQ(format(s.warnings[0]).substr(0, 10), "d.seq:2:7:") << format(s.warnings[0]);
    EXPECT_NE(s.warnings[0].message.find("length=0"), std::string::npos);
    EXPECT_TRUE(parse_sequence("ARC length=0.001\nARC length=-0.5\n", "d.seq").warnings.empty());
}

TEST(Tidy, ZeroLengthArcWarningReachesTheCli) {
    const fs::path dir = scratch("arc0");
    for (const auto& e : fs::directory_iterator(kSource / "assets/data/scenarios/default"))
        fs::copy_file(e.path(), dir / e.path().filename());
    std::ofstream(dir / "drive.seq") << "ARC length=2\nARC length=0\n";
    const CliRun r = run_cli("rehearse " + (dir / "scenario.json").string() + " -q --out " + (dir / "out").string());
    EXPECT_NE(r.output.find("warning: " + (dir / "drive.seq").string() + ":2:5: ARC length=0"), std::string::npos)
        << r.output;
}

ModelSpec material_model(std::initializer_list<const char*> materials) {
    ModelSpec spec;
    EffectSpec e;
    e.effect = "material_slip";
    for (const char* m : materials) e.params.push_back({m, 0.2});
    spec.effects.push_back(e);
    return spec;
}

MaterialMap map_of(std::initializer_list<const char*> names) {
    MaterialMap m;
    for (const char* n : names) {
        Zone z;
        z.name = n;
        m.zones.push_back(z);
    }
    return m;
}

TEST(Tidy, MaterialSlipNamingAnAbsentMaterialIsAWarning) {
    const auto ok = check_model_materials(material_model({"sand"}), map_of({"sand", "bedrock"}), "m.json");
    EXPECT_TRUE(ok.empty());
    const auto missing = check_model_materials(material_model({"sand", "gravel"}), map_of({"sand", "bedrock"}), "m.json");
    ASSERT_EQ(missing.size(), 1u);
    EXPECT_EQ(missing[0].file, "m.json");
    EXPECT_EQ(missing[0].where, "/effects/0/params/gravel");
    EXPECT_NE(missing[0].message.find("'gravel'"), std::string::npos);
    EXPECT_NE(missing[0].message.find("sand, bedrock"), std::string::npos);
    const auto no_map = check_model_materials(material_model({"sand"}), MaterialMap{}, "m.json");
    ASSERT_EQ(no_map.size(), 1u);
    EXPECT_NE(no_map[0].message.find("no materials map"), std::string::npos);
    // Outside every polygon, and everywhere without a map, the material is
    // 'default': a loss for it always does something.
    EXPECT_TRUE(check_model_materials(material_model({"default"}), map_of({"sand"}), "m.json").empty());
    EXPECT_TRUE(check_model_materials(material_model({"default"}), MaterialMap{}, "m.json").empty());
    ModelSpec other;
    other.effects.push_back(EffectSpec{});
    other.effects[0].effect = "wheel_slip";
    EXPECT_TRUE(check_model_materials(other, MaterialMap{}, "m.json").empty());
}

TEST(Tidy, MaterialSlipWarningReachesRehearseAndRender) {
    const fs::path dir = scratch("material");
    std::ofstream(dir / "model.json") << R"({"effects": [{"effect": "material_slip", "params": {"gravel": 0.3}}]})";
    const std::string model = (dir / "model.json").string();
    const CliRun r = run_cli("rehearse " + kDefault + " -q --model " + model + " --out " + (dir / "out").string());
    EXPECT_NE(r.output.find("warning: " + model), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("'gravel'"), std::string::npos) << r.output;
    const CliRun p = run_cli("render " + kDefault + " -q --size 64x64 --samples 1 --model " + model + " --out " +
                             (dir / "o.png").string());
    EXPECT_NE(p.output.find("'gravel'"), std::string::npos) << p.output;
}

}  // namespace

// check and export draw nothing: a URDF's missing visual meshes are not
// theirs to report, and what the importer assumed is one line, so the
// violations are not buried under twenty lines of notes.
TEST(Tidy, CheckDoesNotReportTheRoversMeshesAndSumsUpItsAssumptions) {
    const std::string m2020 = (kSource / "assets/data/scenarios/curiosity-path-m2020/scenario.json").string();
    if (!fs::exists(kSource / "../shared/data/m2020-rsvp/m2020.urdf")) GTEST_SKIP() << "no M2020 URDF";
    const CliRun r = run_cli("check " + m2020);
    EXPECT_EQ(r.output.find("mesh not found"), std::string::npos) << r.output;
    EXPECT_EQ(r.output.find("assumed:"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("values assumed where the file gives none"), std::string::npos) << r.output;
}
