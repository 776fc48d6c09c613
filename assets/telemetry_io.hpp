// Telemetry CSV (../shared/spec/formats.md, "Telemetry"): what the rover
// reported while executing a sequence, e.g. visual odometry. Header row
// required, columns in any order, extra columns kept by name.
#pragma once

#include "assets/diagnostics.hpp"
#include "assets/scenario_io.hpp"
#include "sim/types.hpp"

#include <map>
#include <string>
#include <vector>

namespace traverse {

struct TelemetryRow {
    double time_s = 0.0;
    int command = 0;          // 0-based command index
    double progress = 0.0;    // 0..1 of that command's commanded motion
    Vec3 p_m{0, 0, 0};        // rover frame origin, site frame (converted from the file's convention)
    double roll_deg = 0.0, pitch_deg = 0.0, yaw_deg = 0.0;  // site convention
};

struct Telemetry {
    std::string file;
    std::vector<TelemetryRow> rows;
    std::vector<std::string> extra_columns;          // names of the columns kept
    std::vector<std::vector<double>> extra_values;   // [row][extra column]
};

// A file with more data rows than this is refused before it is parsed
// (a million rows is about 28 hours of telemetry at 10 Hz).
constexpr size_t kMaxTelemetryRows = 1'000'000;

// Reads a telemetry CSV; errors name the file, line and column. The nine
// columns must hold finite numbers; an extra column's NaN or infinity is
// refused too, while an empty or text cell there (e.g. trajectory.csv's
// flags) is kept as NaN, meaning "not a number".
Loaded<Telemetry> load_telemetry(const std::string& path, FrameConvention frame = FrameConvention::Site,
                                 size_t max_rows = kMaxTelemetryRows);
Loaded<Telemetry> parse_telemetry(const std::string& text, const std::string& file,
                                  FrameConvention frame = FrameConvention::Site,
                                  size_t max_rows = kMaxTelemetryRows);

}  // namespace traverse
