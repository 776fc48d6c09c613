// Telemetry CSV (../shared/spec/formats.md, "Telemetry"): what the rover
// reported while executing a sequence, e.g. visual odometry. Header row
// required, columns in any order, extra columns kept by name.
//
// Files from other tools load: a UTF-8 byte-order mark, CRLF (or CR) line
// ends, quoted cells ("x"), blank and '#' comment lines, unnamed columns (a
// pandas index) are all accepted. What cannot be compared is refused with the
// file, line and column: see parse_telemetry.
#pragma once

#include "assets/diagnostics.hpp"
#include "assets/scenario_io.hpp"
#include "sim/types.hpp"

#include <map>
#include <optional>
#include <string>
#include <vector>

namespace traverse {

struct TelemetryRow {
    double time_s = 0.0;
    int command = 0;          // 0-based command index
    double progress = 0.0;    // 0..1 of that command's commanded motion
    Vec3 p_m{0, 0, 0};        // rover frame origin, site frame (converted from the file's convention)
    double roll_deg = 0.0, pitch_deg = 0.0, yaw_deg = 0.0;  // site convention
    int line = 0;             // 1-based line of the file this row came from (0 when built in memory)
};

struct Telemetry {
    std::string file;
    FrameConvention frame = FrameConvention::Site;   // the convention the file was read in
    std::vector<std::string> header;                 // every column name, in file order
    std::vector<TelemetryRow> rows;
    std::vector<std::string> extra_columns;          // names of the columns kept
    std::vector<std::vector<double>> extra_values;   // [row][extra column] (NaN where not a number)
    std::vector<std::vector<std::string>> extra_text;  // [row][extra column], the cells as written
    size_t size() const { return rows.size(); }
};

// What the telemetry is going to be compared with: the scenario it claims to
// be a drive of. Each check runs only when its field is set.
struct TelemetryExpectations {
    int commands = -1;           // the sequence's command count; -1 = unknown (indices not checked against it)
    std::optional<Pose2> start;  // the scenario's start, site frame; the first row must be near it
                                 // (when it is in command 0: a log that begins in a later one is elsewhere)
    double start_tolerance_m = 1.0;  // horizontal distance allowed between the first row and `start`
    // Per command of the sequence: the |length| an ARC commands (0 for a
    // TURN); empty = the measured path is not checked against it.
    std::vector<double> arc_length_m;
    // The terrain's horizontal extent (site frame, min and max corners);
    // unset = the poses are not checked against it.
    std::optional<std::pair<Vec2, Vec2>> terrain_xy_m;
};

// A file with more data rows than this is refused before it is parsed
// (a million rows is about 28 hours of telemetry at 10 Hz).
constexpr size_t kMaxTelemetryRows = 1'000'000;
// Fewer rows than this cannot be compared (a path needs two points); a fit
// may ask for more (Telemetry::size()).
constexpr size_t kMinTelemetryRows = 2;
// A position (x, y or z) beyond this, in metres, is refused (the terrain
// reader's bound: no site frame spans 10,000 km).
constexpr double kMaxTelemetryCoordinateM = 1e7;
// Errors beyond this many are counted in one last error, not listed.
constexpr size_t kMaxTelemetryErrorsListed = 20;

// Reads a telemetry CSV. Errors name the file, line and CSV column (1-based):
// - header: a required column missing (all are listed, each with the closest
//   header name when one looks like a misspelling), a required column twice
//   (both positions); an extra column twice is a warning;
// - cells of the nine columns: empty, not a number, NaN or infinity; x, y
//   or z beyond kMaxTelemetryCoordinateM; a
//   command index that is not a whole number or is negative; progress
//   outside 0..1. An extra column's NaN or infinity is refused too, while an
//   empty or text cell there (e.g. trajectory.csv's flags) is kept as NaN;
// - order: time going backwards; two different poses at the same time
//   (a row repeated exactly is dropped with one warning: a logger's echo;
//   equal times with an equal pose are kept, e.g. a zero-length command);
//   commands going backwards; progress decreasing within a command;
// - fewer than kMinTelemetryRows rows;
// - with expectations: see validate_telemetry.
Loaded<Telemetry> load_telemetry(const std::string& path, FrameConvention frame = FrameConvention::Site,
                                 size_t max_rows = kMaxTelemetryRows);
Loaded<Telemetry> load_telemetry(const std::string& path, FrameConvention frame, const TelemetryExpectations& expect,
                                 size_t max_rows = kMaxTelemetryRows);
Loaded<Telemetry> parse_telemetry(const std::string& text, const std::string& file,
                                  FrameConvention frame = FrameConvention::Site,
                                  size_t max_rows = kMaxTelemetryRows);
Loaded<Telemetry> parse_telemetry(const std::string& text, const std::string& file, FrameConvention frame,
                                  const TelemetryExpectations& expect, size_t max_rows = kMaxTelemetryRows);

// The checks against a scenario, for telemetry already read (parse_telemetry
// runs them when given expectations). Errors name each row's line:
// - a command index beyond the sequence (one error per index, with its first
//   line and how many rows carry it);
// - positions in another unit (before the other checks): the measured path
//   over the ARCs, segment by segment (~0.5 m commanded each), is a median
//   20 or more times the commanded one (centimetres, millimetres), or 0.03
//   or less while the rover clearly moves (far more than the rows' jitter:
//   kilometres) -- a rover that slips 90 % still travels a tenth, and one
//   stuck in place shows only noise; "divide x, y and z by 100" is said;
// - most rows (over half) far off the terrain's extent (max(5 m, 10 % of
//   its size) beyond it), once the start checks have passed;
// - the first row far from the start while, read in the other frame
//   convention, it would be near: "looks like MER frame ...: use --frame mer"
//   (or site); far in both conventions: a warning.
void validate_telemetry(const Telemetry& t, const TelemetryExpectations& expect, std::vector<Diagnostic>& errors,
                        std::vector<Diagnostic>& warnings);

}  // namespace traverse
