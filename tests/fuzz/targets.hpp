// The fuzz entry points, one per input reader. Each takes raw bytes, hands
// them to the reader exactly as a user's file would arrive (text readers get
// the text, path-only readers get a temporary file) and checks the reader's
// contract: it returns either a value or a non-empty error list, never both
// missing. The libFuzzer mains (tests/fuzz/fuzz_*.cpp) and the regression
// test (tests/test_regressions.cpp) call the same functions.
#pragma once

#include "app/editor/script.hpp"
#include "assets/campaign_io.hpp"
#include "assets/history_io.hpp"
#include "assets/json_util.hpp"
#include "assets/model_io.hpp"
#include "assets/rover_io.hpp"
#include "assets/rules_io.hpp"
#include "assets/scenario_io.hpp"
#include "assets/telemetry_io.hpp"
#include "assets/urdf_io.hpp"
#include "assets/dem_write.hpp"
#include "assets/terrain_io.hpp"
#include "sequence/parser.hpp"
#include "sequence/record.hpp"

#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <ostream>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace traverse::fuzz {

// What one input did: `ok` = a value came back; `errors` = how many errors.
struct Outcome {
    bool ok = false;
    size_t errors = 0;
    // The reader's contract: a value, or at least one error saying why not.
    bool consistent() const { return ok || errors > 0; }
};

template <typename T>
Outcome outcome_of(const Loaded<T>& r) {
    return {r.ok(), r.errors.size()};
}

// A per-process scratch directory under $TMPDIR (or /tmp), removed at exit.
inline const std::filesystem::path& scratch_dir() {
    static const std::filesystem::path dir = [] {
        const char* base = std::getenv("TMPDIR");
        std::string tmpl = std::string(base && *base ? base : "/tmp") + "/traverse-fuzz-XXXXXX";
        std::vector<char> buf(tmpl.begin(), tmpl.end());
        buf.push_back('\0');
        if (!mkdtemp(buf.data())) {
            std::perror("traverse fuzz: mkdtemp");
            std::abort();
        }
        std::filesystem::path p(buf.data());
        static const std::filesystem::path keep = p;
        std::atexit([] {
            std::error_code ec;
            std::filesystem::remove_all(keep, ec);
        });
        return p;
    }();
    return dir;
}

inline std::string write_scratch(const std::string& name, const uint8_t* data, size_t size) {
    const std::filesystem::path p = scratch_dir() / name;
    std::ofstream out(p, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), std::streamsize(size));
    out.close();
    if (!out) {
        std::fprintf(stderr, "traverse fuzz: cannot write %s\n", p.c_str());
        std::abort();
    }
    return p.string();
}

inline std::string as_text(const uint8_t* data, size_t size) {
    return std::string(reinterpret_cast<const char*>(data), size);
}

// Fuzzing explores big-but-legal terrains too; a smaller memory budget keeps
// them inside libFuzzer's -rss_limit_mb while still testing the limit.
inline TerrainLimits fuzz_terrain_limits() {
    TerrainLimits l;
    l.max_memory_bytes = uint64_t(256) << 20;
    return l;
}

// ---------------------------------------------------------------- targets ----

inline Outcome sequence(const uint8_t* data, size_t size) {
    const auto r = parse_sequence(std::string_view(reinterpret_cast<const char*>(data), size), "fuzz.seq");
    if (r.ok()) {
        // Writing the commands back must give a sequence that parses again.
        const auto again = parse_sequence(to_seq_text(r.value->commands), "fuzz-roundtrip.seq");
        if (!again.ok() || again.value->commands.size() != r.value->commands.size()) {
            std::fprintf(stderr, "traverse fuzz: to_seq_text output does not parse back\n");
            std::abort();
        }
    }
    return outcome_of(r);
}

inline Outcome scenario(const uint8_t* data, size_t size) {
    // Files a scenario may name, so that valid scenarios get past "not found".
    static const bool files = [] {
        for (const char* name : {"terrain.obj", "drive.seq", "keepout.geojson", "materials.geojson", "model.json",
                                 "rover.json"})
            write_scratch(name, reinterpret_cast<const uint8_t*>(""), 0);
        return true;
    }();
    (void)files;
    const std::string path = write_scratch("scenario.json", data, size);
    const auto site = load_scenario(path, FrameConvention::Site);
    const auto mer = load_scenario(path, FrameConvention::Mer);
    if (site.ok() != mer.ok()) {
        std::fprintf(stderr, "traverse fuzz: the frame convention changed whether a scenario loads\n");
        std::abort();
    }
    return outcome_of(site);
}

inline Outcome rover(const uint8_t* data, size_t size) {
    const auto j = parse_json_text(as_text(data, size), "fuzz.rover.json");
    if (!j.ok()) return outcome_of(j);
    return outcome_of(rover_from_json(*j.value, "fuzz.rover.json"));
}

inline Outcome model(const uint8_t* data, size_t size) {
    return outcome_of(load_model_text(as_text(data, size), "fuzz.model.json"));
}

inline Outcome telemetry(const uint8_t* data, size_t size) {
    const std::string text = as_text(data, size);
    const auto site = parse_telemetry(text, "fuzz.csv", FrameConvention::Site);
    const auto mer = parse_telemetry(text, "fuzz.csv", FrameConvention::Mer);
    if (site.ok() != mer.ok()) {
        std::fprintf(stderr, "traverse fuzz: the frame convention changed whether telemetry loads\n");
        std::abort();
    }
    // Against a scenario (TelemetryExpectations). A file refused without
    // expectations is refused before they are checked, so only a file that
    // loads is read again.
    if (!site.ok() || !mer.ok()) return outcome_of(site);
    const TelemetryRow& first = site.value->rows.front();
    const TelemetryRow& first_mer = mer.value->rows.front();
    // 1. A sequence length from the input's size and a start at the first row:
    //    expectations only add errors, and the start is never objected to.
    TelemetryExpectations expect;
    expect.commands = int(size % 11) - 1;  // -1 (unknown) .. 9
    expect.start = Pose2{first.p_m.x(), first.p_m.y(), deg_to_rad(first.yaw_deg)};
    const auto checked = parse_telemetry(text, "fuzz.csv", FrameConvention::Site, expect);
    if (!outcome_of(checked).consistent() || (checked.ok() && checked.value->size() != site.value->size()) ||
        (expect.commands < 0 && !checked.ok())) {
        std::fprintf(stderr, "traverse fuzz: expectations removed an error, changed the rows or refused the start\n");
        std::abort();
    }
    // 2. A start where the first row is when read as MER: the site reading
    //    must say "use --telemetry-frame mer" whenever the two readings are
    //    apart and the file begins in the drive's first command.
    TelemetryExpectations as_mer;
    as_mer.start = Pose2{first_mer.p_m.x(), first_mer.p_m.y(), deg_to_rad(first_mer.yaw_deg)};
    const auto wrong = parse_telemetry(text, "fuzz.csv", FrameConvention::Site, as_mer);
    const bool at_start = first.command == 0;
    const bool apart = at_start && std::hypot(first.p_m.x() - first_mer.p_m.x(), first.p_m.y() - first_mer.p_m.y()) >
                                       as_mer.start_tolerance_m;
    bool says_mer = false;
    for (const Diagnostic& d : wrong.errors) says_mer |= d.message.find("use --telemetry-frame mer") != std::string::npos;
    if (!outcome_of(wrong).consistent() || (apart && !says_mer)) {
        std::fprintf(stderr, "traverse fuzz: MER telemetry read as site was not recognised as MER\n");
        std::abort();
    }
    return outcome_of(site);
}

// A campaign file in the scratch folder, next to the files a campaign may
// name, so that valid campaigns get past "not found". A campaign that loads
// must write back (write_campaign) and load again with the same drives.
inline Outcome campaign(const uint8_t* data, size_t size) {
    static const bool files = [] {
        std::filesystem::create_directories(scratch_dir() / "a");
        for (const char* name : {"scenario.json", "telemetry.csv", "a/scenario.json", "a/telemetry.csv", "a/t2.csv"})
            write_scratch(name, reinterpret_cast<const uint8_t*>(""), 0);
        return true;
    }();
    (void)files;
    const std::string path = write_scratch("campaign.json", data, size);
    const auto c = load_campaign(path);
    if (c.ok()) {
        const std::string again_path = (scratch_dir() / "campaign-again.json").string();
        const std::string err = write_campaign(again_path, *c.value);
        const auto again = err.empty() ? load_campaign(again_path) : Loaded<Campaign>{};
        bool same = again.ok() && again.value->drives.size() == c.value->drives.size() &&
                    again.value->name == c.value->name;
        for (size_t i = 0; same && i < c.value->drives.size(); ++i) {
            const CampaignDrive &a = c.value->drives[i], &b = again.value->drives[i];
            std::error_code ec;
            same = a.name == b.name && a.frame == b.frame && a.frame_from_file == b.frame_from_file &&
                   std::filesystem::equivalent(a.scenario_path, b.scenario_path, ec) &&
                   std::filesystem::equivalent(a.telemetry_path, b.telemetry_path, ec);
        }
        if (!same) {
            std::fprintf(stderr, "traverse fuzz: a campaign does not load back the same after write_campaign (%s)\n",
                         err.c_str());
            std::abort();
        }
    }
    return outcome_of(c);
}

// History text; a history that loads must append back entry by entry
// (append_history) and load again equal.
inline Outcome history(const uint8_t* data, size_t size) {
    const auto h = parse_history_text(as_text(data, size), "fuzz.jsonl");
    if (h.ok()) {
        const std::string path = (scratch_dir() / "again.jsonl").string();
        std::error_code ec;
        std::filesystem::remove(path, ec);
        for (const HistoryEntry& e : h.value->entries) {
            if (const std::string err = append_history(path, e); !err.empty()) {
                std::fprintf(stderr, "traverse fuzz: an entry the reader accepted is refused by append_history: %s\n",
                             err.c_str());
                std::abort();
            }
        }
        const auto again = h.value->entries.empty() ? h : load_history(path);
        bool same = again.ok() && again.value->entries.size() == h.value->entries.size();
        for (size_t i = 0; same && i < h.value->entries.size(); ++i) {
            const HistoryEntry &a = h.value->entries[i], &b = again.value->entries[i];
            same = a.time_utc == b.time_utc && a.verb == b.verb && a.label == b.label && a.effects == b.effects &&
                   a.model == b.model && a.extra == b.extra && a.metrics.rms_position_m == b.metrics.rms_position_m &&
                   a.metrics.samples == b.metrics.samples && a.metrics.extra == b.metrics.extra &&
                   a.inputs.telemetry == b.inputs.telemetry && a.inputs.scenario == b.inputs.scenario;
        }
        if (!same) {
            std::fprintf(stderr, "traverse fuzz: a history does not load back the same after append_history\n");
            std::abort();
        }
    }
    return outcome_of(h);
}

inline Outcome geojson(const uint8_t* data, size_t size) {
    const std::string path = write_scratch("zones.geojson", data, size);
    const auto keepout = load_zones(path, "name");
    const auto materials = load_zones(path, "material");
    return keepout.ok() ? outcome_of(keepout) : outcome_of(materials);
}

// The descriptor's bytes next to a fixed, valid 4 x 3 heights PNG ("dem.png").
inline Outcome dem_descriptor(const uint8_t* data, size_t size) {
    static const bool png_written = [] {
        std::string error;
        const std::vector<uint16_t> v = {0, 100, 200, 300, 400, 500, 600, 700, 800, 900, 1000, 65535};
        return write_png16_grey((scratch_dir() / "dem.png").string(), 4, 3, v, &error);
    }();
    if (!png_written) std::abort();
    const std::string path = write_scratch("fuzz.dem.json", data, size);
    return outcome_of(load_terrain(path, fuzz_terrain_limits()));
}

// The PNG's bytes under a fixed descriptor with a nodata value.
inline Outcome dem_png(const uint8_t* data, size_t size) {
    static const std::string descriptor = [] {
        const std::string text =
            R"({"dem": "heights.png", "cell_m": 0.5, "origin": [10, -4], "z_range": [-2, 3], "nodata": 0})";
        return write_scratch("png.dem.json", reinterpret_cast<const uint8_t*>(text.data()), text.size());
    }();
    write_scratch("heights.png", data, size);
    return outcome_of(load_terrain(descriptor, fuzz_terrain_limits()));
}

// The file extension assimp chooses its reader by, sniffed from the content
// as a user's file would be named. Formats assimp cannot be guarded against
// are not offered (tests/fuzz/README.md).
inline const char* mesh_extension(const uint8_t* data, size_t size) {
    const std::string_view head(reinterpret_cast<const char*>(data), std::min<size_t>(size, 512));
    auto starts = [&](std::string_view p) { return head.substr(0, p.size()) == p; };
    if (starts("ply")) return ".ply";
    if (starts("glTF")) return ".glb";
    if (starts("solid") || (size >= 84 && head.find("solid") == std::string_view::npos &&
                            head.find("v ") == std::string_view::npos &&
                            head.find("f ") == std::string_view::npos))
        return ".stl";
    if (head.find("\"asset\"") != std::string_view::npos) return ".gltf";
    if (head.find("OFF") != std::string_view::npos && head.find("OFF") < 8) return ".off";
    return ".obj";
}

inline Outcome mesh(const uint8_t* data, size_t size) {
    const std::string path = write_scratch(std::string("mesh") + mesh_extension(data, size), data, size);
    const auto r = load_terrain(path, fuzz_terrain_limits());
    std::error_code ec;
    std::filesystem::remove(path, ec);  // the next input may sniff as another format
    return outcome_of(r);
}

// A flight-rules file (traverse check --rules). One that loads must write
// back (rules_to_json) and load again to the same rules.
inline Outcome rules(const uint8_t* data, size_t size) {
    static const RoverModel mer = builtin_mer();
    const auto r = load_rules_text(as_text(data, size), "fuzz.rules.json", mer);
    if (r.ok()) {
        const Json j = rules_to_json(*r.value);
        const auto again = rules_from_json(j, "fuzz-again.rules.json", mer);
        if (!again.ok() || rules_to_json(*again.value) != j) {
            std::fprintf(stderr, "traverse fuzz: rules_to_json output does not load back the same\n");
            std::abort();
        }
    }
    return outcome_of(r);
}

// A sequence record (traverse export). One that loads must write back
// (record_to_json) and load again to the same record, and its .seq text
// must parse to as many commands as it lists.
inline Outcome record(const uint8_t* data, size_t size) {
    const auto r = parse_record(as_text(data, size), "fuzz.record.json");
    if (r.ok()) {
        const Json j = record_to_json(*r.value);
        const auto again = parse_record(j.dump(), "fuzz-again.record.json");
        const auto seq = parse_sequence(record_seq_text(*r.value), "fuzz-record.seq");
        if (!again.ok() || record_to_json(*again.value) != j || !seq.ok() ||
            seq.value->commands.size() != r.value->commands.size()) {
            std::fprintf(stderr, "traverse fuzz: a record does not write back the same, or its .seq text is wrong\n");
            std::abort();
        }
    }
    return outcome_of(r);
}

// Name -> entry point, for the regression replay.
// A URDF's text, with a fixed sidecar giving the wheel size (meshes it names
// are missing: the importer warns and draws boxes).
inline Outcome urdf(const uint8_t* data, size_t size) {
    static const Json sidecar = {{"wheel_diameter_m", 0.2}};
    const std::string dir = scratch_dir().string();
    return outcome_of(urdf_rover_from_string(as_text(data, size), dir + "/fuzz.urdf", &sidecar, dir + "/fuzz.rover.json"));
}

// The bytes as a GeoTIFF DEM file (GDAL reads it).
inline Outcome geotiff(const uint8_t* data, size_t size) {
    const std::string path = write_scratch("fuzz.tif", data, size);
    return outcome_of(load_terrain(path, fuzz_terrain_limits()));
}

// load_rover as a whole: a rover file read from disk (its visuals' meshes
// resolved beside it), not only the JSON reader.
inline Outcome rover_file(const uint8_t* data, size_t size) {
    const std::string path = write_scratch("fuzz-file.rover.json", data, size);
    return outcome_of(load_rover(path, scratch_dir().string()));
}

// The editor's script reader: steps or errors, and every error at a line of
// the text and a column of at least 1 (else reported as inconsistent).
inline Outcome editor_script(const uint8_t* data, size_t size) {
    const std::string text = as_text(data, size);
    const auto r = traverse::editor::parse_script(text, "fuzz.txt", scratch_dir().string());
    int lines = 1;
    for (char c : text) lines += c == '\n';
    for (const auto& e : r.errors)
        if (e.line < 1 || e.line > lines || e.column < 1) return Outcome{};
    return outcome_of(r);
}

struct Target {
    const char* name;
    Outcome (*run)(const uint8_t*, size_t);
};
// GoogleTest prints a parameter with this.
inline void PrintTo(const Target& t, std::ostream* os) { *os << t.name; }

inline const std::vector<Target>& targets() {
    static const std::vector<Target> all = {
        {"sequence", sequence},   {"scenario", scenario},     {"rover", rover},
        {"model", model},         {"telemetry", telemetry},   {"geojson", geojson},
        {"dem_descriptor", dem_descriptor}, {"dem_png", dem_png}, {"mesh", mesh},
        {"campaign", campaign},   {"history", history},       {"rules", rules},
        {"record", record},       {"urdf", urdf},             {"geotiff", geotiff},
        {"rover_file", rover_file}, {"editor_script", editor_script},
    };
    return all;
}

}  // namespace traverse::fuzz
