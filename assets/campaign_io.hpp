// Campaign files (../shared/spec/cli.md, `--campaign C.json`): the drives one
// model is diagnosed or fitted against, each a scenario and the telemetry the
// rover reported on it. Paths are relative to the campaign file.
//
//   {"name": "sols 100-140",
//    "drives": [{"scenario": "a/scenario.json", "telemetry": "a/telemetry.csv",
//                "name": "sol 100", "frame": "mer"}, ...]}
//
// Only "drives" and, per drive, "scenario" and "telemetry" are required.
#pragma once

#include "assets/diagnostics.hpp"
#include "assets/json_util.hpp"
#include "assets/scenario_io.hpp"

#include <string>
#include <vector>

namespace traverse {

struct CampaignDrive {
    std::string name;            // "name"; default: the scenario's folder (or its file stem unless "scenario.json")
    std::string scenario_path;   // resolved against the campaign file's folder
    std::string telemetry_path;  // resolved against the campaign file's folder
    FrameConvention frame = FrameConvention::Site;  // "frame": how both files give poses
    bool frame_from_file = false;  // "frame" was given: a CLI --frame applies only where this is false
};

struct Campaign {
    std::string file;  // the campaign file ("" when parsed from text without one)
    std::string name;  // "name"; default: the campaign file's stem
    std::vector<CampaignDrive> drives;
};

// A campaign with more drives than this is refused (a fit re-runs every drive
// many times; ten thousand is already weeks of driving).
constexpr size_t kMaxCampaignDrives = 10'000;
// A campaign file larger than this is refused before it is parsed.
constexpr size_t kMaxCampaignBytes = size_t(16) << 20;

// Reads a campaign file. Errors carry the JSON path and file:line:col; every
// missing scenario or telemetry file is reported (the first 20, then a count);
// unknown keys and a drive listed twice are warnings. Zero drives is an error.
Loaded<Campaign> load_campaign(const std::string& path);
// As load_campaign, from text; relative paths resolve against `base_dir`
// ("" = the working directory), and the files they name must exist.
Loaded<Campaign> parse_campaign_text(const std::string& text, const std::string& file, const std::string& base_dir);

// The campaign as JSON, its paths written relative to `base_dir` (the folder
// the file will be written to) when they are inside it, absolute otherwise.
Json campaign_to_json(const Campaign& c, const std::string& base_dir);
// Writes campaign_to_json(c, folder of path); "" on success, else an error sentence.
std::string write_campaign(const std::string& path, const Campaign& c);

// Byte offset in well-formed JSON `text` of the value at JSON pointer
// `pointer` ("/drives/3/scenario"), or of its deepest ancestor present (for a
// missing key); npos when the text cannot be walked. Lets a reader turn a
// JSON-path diagnostic into file:line:col. (A json_util candidate.)
size_t json_pointer_offset(const std::string& text, const std::string& pointer);
// Fills line and column of every diagnostic that has a JSON path but no line.
void locate_json_paths(const std::string& text, std::vector<Diagnostic>& diagnostics);

}  // namespace traverse
