// The investigation's record (docs/history.md): every `traverse compare` and
// `traverse fit` appends one entry to a history file, and `traverse history`
// reads them back to plot the error after each step. JSON Lines: one JSON
// object per line, so an entry is appended without rewriting the file and a
// crash mid-append damages only the last line.
#pragma once

#include "assets/diagnostics.hpp"
#include "assets/json_util.hpp"

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace traverse {

constexpr const char* kHistoryFormat = "traverse-history/1";
// A history file larger than this, or with more entries, is refused (and not
// appended to): a million-entry investigation is not one investigation.
constexpr size_t kMaxHistoryBytes = size_t(256) << 20;
constexpr size_t kMaxHistoryEntries = 100'000;
// One entry (one line) at most this long: an entry holds one model file.
constexpr size_t kMaxHistoryLineBytes = size_t(4) << 20;

// What the entry was computed from; paths as the user gave them.
struct HistoryInputs {
    std::string scenario;                // "" for a campaign
    std::string campaign;                // "" for a single drive
    std::vector<std::string> telemetry;  // one per drive (empty for a campaign when not listed)
    std::string model;                   // the --model file, "" = none given
};

// The errors of the model against the measurement (cli.md, compare's
// metrics.json). Absent = not computed; present values are finite.
struct HistoryMetrics {
    std::optional<double> rms_position_m, final_position_m, max_position_m;
    std::optional<double> rms_heading_deg;
    std::optional<double> rms_along_m, rms_cross_m, rms_height_m;
    std::optional<int64_t> samples;  // compared (command, progress) points
    Json extra = Json::object();     // every other metric, kept as read (numbers, or e.g. per-command lists)
};

struct HistoryEntry {
    std::string time_utc;   // ISO 8601, e.g. "2025-03-01T14:02:11Z"; append_history fills it when empty
    std::string verb;       // "compare" or "fit" (another verb is read with a warning)
    std::string label;      // e.g. "no slip", "+ downslope_slide"
    HistoryInputs inputs;
    Json model = Json::object();       // the model's JSON (model_to_json: effects, params, std); {} = no slip
    std::vector<std::string> effects;  // the model's effect labels, in order (empty = no slip)
    HistoryMetrics metrics;
    Json extra = Json::object();  // unknown top-level fields, kept as read
    int line = 0;                 // 1-based line in the file it was read from; 0 when built in memory
};

struct History {
    std::string file;
    std::vector<HistoryEntry> entries;  // in file order: the order of the investigation's steps
};

// The current UTC time as ISO 8601 with seconds, "2025-03-01T14:02:11Z".
std::string now_utc_iso8601();
// An ISO 8601 time with a zone (Z or +-HH:MM) as UTC, "YYYY-MM-DDTHH:MM:SSZ"
// (fractions of a second dropped); a date alone, a time without a zone or
// anything else is returned as it is.
std::string iso8601_as_utc(const std::string& time);

// One entry as its JSON object (the line append_history writes, without '\n').
// Non-finite metrics are left out (nlohmann would write null); check_history_entry refuses them first.
Json history_entry_to_json(const HistoryEntry& e);
// "" when `e` can be written, else why not (no verb, a non-finite metric or model number, ...).
std::string check_history_entry(const HistoryEntry& e);

// Appends `e` (time_utc filled with now when empty) as one line; creates the
// file. One write() of the whole line on an O_APPEND descriptor, so
// concurrent appends do not interleave. If the file's last line was cut short
// by a crash, the new entry starts on a line of its own. "" on success, else
// an error sentence naming the file.
std::string append_history(const std::string& path, const HistoryEntry& e);

// Reads a history file. A malformed line, an entry of another format version
// or a wrong field is an error naming the line (and the field's JSON path);
// an entry cut short (an append interrupted by a crash) is a warning and
// skipped. Unknown fields are kept (HistoryEntry::extra, metrics.extra).
Loaded<History> load_history(const std::string& path);
// As load_history, from text.
Loaded<History> parse_history_text(const std::string& text, const std::string& file);

}  // namespace traverse
