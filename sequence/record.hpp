// The validated sequence record `traverse export` writes (docs/check.md):
// the commands in canonical text, what they were checked against and with
// (every input file's SHA-256, the rules, the model and its parameters), the
// predicted end poses with and without slip, every check's result, the tool
// version and the time, and whether the export was forced past a failed
// check. `traverse rehearse RECORD.json` re-runs the recorded inputs, refuses
// when one has changed, and must reproduce the recorded end poses bit for bit
// (they are kept as exact doubles, site frame, radians).
//
// Parsed from text the app hands in; written back as JSON text. The parts a
// replay does not need to read (the checks, the rules, the model) are kept as
// JSON values and written as they came.
#pragma once

#include "assets/diagnostics.hpp"
#include "assets/json_util.hpp"
#include "sim/types.hpp"

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace traverse {

inline constexpr const char* kRecordFormat = "traverse-sequence-record";

struct RecordInput {
    std::string role;    // scenario, terrain, sequence, model, rules, ...
    std::string path;    // relative to the record's folder (or absolute)
    std::string sha256;  // lowercase hex, 64 characters
    uint64_t bytes = 0;
};

struct RecordPrediction {
    bool present = false;     // the slip prediction is absent when there is no model
    bool completed = false;
    RoverState end;           // exact, site frame
    double distance_m = 0.0;
};

struct SequenceRecord {
    int version = 1;
    std::string tool_version;  // git describe at build time
    std::string created_utc;   // ISO 8601
    bool forced = false;       // written with --force past a failed check
    bool passed = false;       // every check passed
    std::string frame = "site";  // the pose convention the inputs are in (site | mer)
    std::string scenario;      // path relative to the record's folder (or absolute)
    std::string model;         // "" when none
    std::string rules;         // "" when the defaults were used
    bool no_slip = false;
    double step_m = 0.01, step_deg = 0.5;
    std::vector<RecordInput> inputs;
    std::vector<std::string> commands;  // canonical text, one per command
    std::vector<std::string> source;    // each command as written in the .seq file
    RecordPrediction no_slip_prediction, slip_prediction;
    Json checks = Json::array();  // [{"code", "passed", "violations": [...]}, ...]
    Json rules_used = Json::object();
    Json model_used = nullptr;    // {"path", "effects", "params"}
    Json extra = Json::object();  // other top-level fields (geojson name, ...), written back as read
};

// The .seq text of the record: its canonical commands, one a line.
std::string record_seq_text(const SequenceRecord& r);

// True when a JSON document is a record (its "format").
bool is_record(const Json& j);

Loaded<SequenceRecord> parse_record(std::string_view text, const std::string& file);
Json record_to_json(const SequenceRecord& r);

}  // namespace traverse
