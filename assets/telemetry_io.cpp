#include "assets/telemetry_io.hpp"

#include "assets/json_util.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <string_view>

namespace traverse {

namespace {

constexpr int kRequired = 9;
const char* const kRequiredNames[kRequired] = {"time_s", "command",  "progress",  "x",      "y",
                                               "z",      "roll_deg", "pitch_deg", "yaw_deg"};
enum Col { kTime, kCommand, kProgress, kX, kY, kZ, kRoll, kPitch, kYaw };

// Names other tools use for our columns, for "did you mean" in a header.
const std::pair<const char*, const char*> kAliases[] = {
    {"t", "time_s"},          {"time", "time_s"},         {"timestamp", "time_s"},   {"sec", "time_s"},
    {"seconds", "time_s"},    {"cmd", "command"},         {"command_index", "command"}, {"index", "command"},
    {"frac", "progress"},     {"fraction", "progress"},   {"roll", "roll_deg"},      {"pitch", "pitch_deg"},
    {"yaw", "yaw_deg"},       {"heading", "yaw_deg"},     {"heading_deg", "yaw_deg"},
};

// Errors, listed up to kMaxTelemetryErrorsListed and counted beyond.
class Errors {
public:
    explicit Errors(std::vector<Diagnostic>& out) : out_(out) {}
    void add(Diagnostic d) {
        if (out_.size() < kMaxTelemetryErrorsListed) out_.push_back(std::move(d));
        else ++more_;
    }
    bool any() const { return !out_.empty(); }
    void finish(const std::string& file) {
        if (more_ > 0) out_.push_back({file, 0, 0, "", "and " + std::to_string(more_) + " more errors"});
        more_ = 0;
    }

private:
    std::vector<Diagnostic>& out_;
    size_t more_ = 0;
};

std::string trim(std::string_view s) {
    const size_t a = s.find_first_not_of(" \t\r"), b = s.find_last_not_of(" \t\r");
    return a == std::string_view::npos ? std::string() : std::string(s.substr(a, b - a + 1));
}

// One CSV record: cells split at commas outside double quotes ("a,b" is one
// cell, "" inside quotes is a quote), each trimmed of blanks. `bad_quote` is
// set when a quote is left open (a cell spanning lines is not supported).
std::vector<std::string> split_csv_line(std::string_view line, bool& bad_quote) {
    std::vector<std::string> out;
    std::string cur;
    bool quoted = false, was_quoted = false;
    bad_quote = false;
    for (size_t i = 0; i < line.size(); ++i) {
        const char ch = line[i];
        if (quoted) {
            if (ch == '"' && i + 1 < line.size() && line[i + 1] == '"') {
                cur.push_back('"');
                ++i;
            } else if (ch == '"') {
                quoted = false;
            } else {
                cur.push_back(ch);
            }
        } else if (ch == '"' && trim(cur).empty()) {
            quoted = was_quoted = true;
            cur.clear();
        } else if (ch == ',') {
            out.push_back(was_quoted ? cur : trim(cur));
            cur.clear();
            was_quoted = false;
        } else if (!(was_quoted && (ch == ' ' || ch == '\t' || ch == '\r'))) {
            cur.push_back(ch);
        }
    }
    bad_quote = quoted;
    out.push_back(was_quoted ? cur : trim(cur));
    return out;
}

bool parse_double(const std::string& s, double& v) {
    if (s.empty()) return false;
    const char* begin = s.data() + (s[0] == '+' ? 1 : 0);  // from_chars refuses a leading '+'; other tools write it
    const char* end = s.data() + s.size();
    auto r = std::from_chars(begin, end, v);
    return r.ec == std::errc() && r.ptr == end && std::isfinite(v);
}

// "nan", "inf", "-infinity", ...: a number that is not finite.
bool is_non_finite_number(const std::string& s) {
    double v = 0.0;
    const char* begin = s.data() + (!s.empty() && s[0] == '+' ? 1 : 0);
    const char* end = s.data() + s.size();
    auto r = std::from_chars(begin, end, v);
    return !s.empty() && r.ec == std::errc() && r.ptr == end && !std::isfinite(v);
}

// The header column (index) that looks like a misspelling of `want`, or -1.
int closest_column(const std::vector<std::string>& header, const std::vector<bool>& used, const std::string& want) {
    int best = -1;
    size_t best_d = want.size() <= 2 ? 1 : 3;  // "y" must not suggest "z"
    for (size_t i = 0; i < header.size(); ++i) {
        if (used[i] || header[i].empty()) continue;
        const std::string h = ascii_lower(header[i]);
        size_t d = best_d;
        for (const auto& [alias, name] : kAliases)
            if (want == name && h == alias) d = 0;
        // The distance is at least the length difference: skip what cannot win.
        const size_t len_gap = h.size() > want.size() ? h.size() - want.size() : want.size() - h.size();
        if (d > 0 && len_gap < best_d) d = edit_distance(h, want);
        if (d < best_d) {
            best_d = d;
            best = int(i);
        }
    }
    return best;
}

std::string fmt(double v, const char* f = "%.3f") {
    char buf[48];
    std::snprintf(buf, sizeof buf, f, v);
    return buf;
}

// The text's lines: '\n' ends a line ('\r' before it is stripped with the
// cell blanks); a file with '\r' and no '\n' at all is split at '\r'.
char line_separator(const std::string& text) {
    return text.find('\n') == std::string::npos && text.find('\r') != std::string::npos ? '\r' : '\n';
}

bool blank_or_comment(std::string_view line) {
    const size_t a = line.find_first_not_of(" \t\r");
    return a == std::string_view::npos || line[a] == '#';
}

int column_of(const Telemetry& t, const char* name) {
    for (size_t i = 0; i < t.header.size(); ++i)
        if (t.header[i] == name) return int(i) + 1;
    return 0;
}

}  // namespace

namespace {

// A first row at the start of command 0 (progress at most kUnturnedProgress)
// further from the start than this plus the log's whole travel is not this
// drive's; a first heading this far off there neither. (A log that begins
// partway into command 0 is only warned: the rover has moved.)
constexpr double kOtherDriveM = 10.0;
constexpr double kOtherHeadingDeg = 45.0;
constexpr double kUnturnedProgress = 0.01;
constexpr double kStartOffsetM = 0.1;  // a first pose this far from the start, unmoved, is said

double telemetry_travel_m(const Telemetry& t) {
    double s = 0.0;
    for (size_t i = 1; i < t.rows.size(); ++i) s += (t.rows[i].p_m - t.rows[i - 1].p_m).head<2>().norm();
    return s;
}

// Positions in another unit than metres: the measured path against the
// commanded one, over segments of the ARCs of about kUnitSegmentM commanded
// travel each (noise and curvature matter little there), their ratios'
// median (a few outliers do not move it). Returns the error, or "".
constexpr double kUnitSegmentM = 0.5;
constexpr double kUnitRatioLarge = 20.0;   // measured / commanded at or above: not metres (cm: 100, mm: 1000)
constexpr double kUnitRatioSmall = 0.03;   // at or below, with real motion: not metres (km: 0.001)

double median_of(std::vector<double> v) {
    if (v.empty()) return 0.0;
    const size_t m = v.size() / 2;
    std::nth_element(v.begin(), v.begin() + long(m), v.end());
    return v[m];
}

std::string unit_problem(const Telemetry& t, const std::vector<double>& arc_length_m, int& line, int& col) {
    std::vector<double> ratios, measured;
    double commanded_total = 0.0;
    int first_line = 0;
    for (size_t i = 0; i < t.rows.size();) {
        const int c = t.rows[i].command;
        size_t e = i;
        while (e < t.rows.size() && t.rows[e].command == c) ++e;
        const double len = c >= 0 && size_t(c) < arc_length_m.size() ? arc_length_m[size_t(c)] : 0.0;
        if (len > 0) {
            size_t a = i;
            for (size_t b = i + 1; b < e; ++b) {
                const double cmd = len * (t.rows[b].progress - t.rows[a].progress);
                if (cmd < kUnitSegmentM) continue;
                const double m = (t.rows[b].p_m - t.rows[a].p_m).head<2>().norm();
                ratios.push_back(m / cmd);
                measured.push_back(m);
                commanded_total += cmd;
                if (first_line == 0) first_line = t.rows[a].line;
                a = b;
            }
        }
        i = e;
    }
    if (ratios.size() < 3 || commanded_total < 1.5) return "";  // too little driving to tell
    const double ratio = median_of(ratios);
    line = first_line;
    col = column_of(t, "x");
    char what[320];
    std::snprintf(what, sizeof what,
                  "over the ARCs the measured path is %.3g times the commanded one (median of %zu segments of "
                  "about %.1f m commanded, %.3g m commanded in all)",
                  ratio, ratios.size(), kUnitSegmentM, commanded_total);
    const std::string metres = " (positions are metres, formats.md \"Telemetry\")";
    if (ratio >= kUnitRatioLarge) {
        const std::string unit = ratio < 316.0 ? "centimetres" + metres + ": divide x, y and z by 100"
                                 : ratio < 5000.0 ? "millimetres" + metres + ": divide x, y and z by 1000"
                                                  : "another unit than metres" + metres + ": convert x, y and z";
        return std::string(what) + ", which no slip does: the positions look like " + unit;
    }
    // The rows' jitter: the robust spread of the positions' second
    // differences. A rover stuck in place shows segments of that size;
    // positions in kilometres show real motion, a thousand times too small.
    std::vector<double> d2;
    for (size_t i = 1; i + 1 < t.rows.size(); ++i)
        d2.push_back((t.rows[i + 1].p_m - 2.0 * t.rows[i].p_m + t.rows[i - 1].p_m).head<2>().norm());
    const double jitter = median_of(d2);
    if (ratio <= kUnitRatioSmall && median_of(measured) > 10.0 * jitter) {
        const std::string unit = ratio > 0.0032 ? "a unit of 100 m" + metres + ": multiply x, y and z by 100"
                                 : ratio > 0.0002 ? "kilometres" + metres + ": multiply x, y and z by 1000"
                                                  : "another unit than metres" + metres + ": convert x, y and z";
        return std::string(what) + ", while the rover clearly moves (far more than the rows' jitter; a stuck "
                                   "rover shows only noise, a slipping one still covers a good part): the positions "
                                   "look like " + unit;
    }
    return "";
}

// "command 4 (...) has" or "commands 4-5 (...) have" (0-based, as the telemetry counts them).
std::string commands_have(int a, int b) {
    const std::string note = " (0-based, as the command column counts)";
    return a == b ? "command " + std::to_string(a) + note + " has"
                  : "commands " + std::to_string(a) + "-" + std::to_string(b) + note + " have";
}

// Commands of the sequence that no row reaches: the log begins late, ends
// early or skips one. They have nothing to compare (compare reports them as
// having no data), and the driver should know which.
void warn_commands_without_rows(const Telemetry& t, int commands, std::vector<Diagnostic>& warnings) {
    if (t.rows.empty() || commands <= 0) return;
    const int col = column_of(t, "command");
    const TelemetryRow& first = t.rows.front();
    const TelemetryRow& last = t.rows.back();
    if (first.command > 0)
        warnings.push_back({t.file, first.line, col, "",
                            "the log begins in command " + std::to_string(first.command) + ": " +
                                commands_have(0, first.command - 1) + " no rows, so no data to compare"});
    for (size_t i = 1; i < t.rows.size(); ++i) {
        const TelemetryRow& a = t.rows[i - 1];
        const TelemetryRow& b = t.rows[i];
        if (b.command <= a.command + 1) continue;
        warnings.push_back({t.file, b.line, col, "",
                            "the log skips from command " + std::to_string(a.command) + " (line " +
                                std::to_string(a.line) + ") to command " + std::to_string(b.command) + ": " +
                                commands_have(a.command + 1, b.command - 1) + " no rows, so no data to compare"});
    }
    if (last.command < commands - 1)
        warnings.push_back({t.file, last.line, col, "",
                            "the log ends in command " + std::to_string(last.command) + " of the sequence's " +
                                std::to_string(commands) + ": " + commands_have(last.command + 1, commands - 1) +
                                " no rows, so no data to compare"});
}

}  // namespace

void validate_telemetry(const Telemetry& t, const TelemetryExpectations& expect, std::vector<Diagnostic>& errors,
                        std::vector<Diagnostic>& warnings) {
    Errors err(errors);
    // The unit first: a log in centimetres is also far from the start and
    // off the terrain, and the unit is what to fix.
    if (!expect.arc_length_m.empty()) {
        int line = 0, col = 0;
        const std::string why = unit_problem(t, expect.arc_length_m, line, col);
        if (!why.empty()) {
            err.add({t.file, line, col, "", why});
            err.finish(t.file);
            return;
        }
    }
    if (expect.commands >= 0) {
        // One error per index beyond the sequence: its first line and how many rows carry it.
        std::map<int, std::pair<int, size_t>> beyond;  // index -> (first line, rows)
        for (const TelemetryRow& r : t.rows) {
            if (r.command < expect.commands) continue;
            auto [it, fresh] = beyond.try_emplace(r.command, r.line, 0);
            ++it->second.second;
        }
        for (const auto& [index, at] : beyond) {
            const std::string seq = expect.commands == 0 ? std::string("the sequence has no commands")
                                    : expect.commands == 1
                                        ? std::string("the sequence has 1 command (index 0)")
                                        : "the sequence has " + std::to_string(expect.commands) +
                                              " commands (indices 0 to " + std::to_string(expect.commands - 1) + ")";
            err.add({t.file, at.first, column_of(t, "command"), "",
                     "command " + std::to_string(index) + " is beyond the sequence: " + seq +
                         (at.second > 1 ? " (" + std::to_string(at.second) + " rows)" : "") +
                         "; is this the telemetry of another sequence?"});
        }
        if (beyond.empty()) warn_commands_without_rows(t, expect.commands, warnings);
    }
    // Only telemetry that starts in the drive's first command can be checked
    // against the start: one that begins later (a log cut at command 2) is
    // elsewhere.
    if (expect.start && !t.rows.empty() && t.rows.front().command == 0) {
        const TelemetryRow& first = t.rows.front();
        const Pose2& s = *expect.start;
        const FrameConvention other = t.frame == FrameConvention::Mer ? FrameConvention::Site : FrameConvention::Mer;
        // The first row as the file wrote it, then read in the other convention.
        const Vec3 raw = to_convention(first.p_m, t.frame);
        const Vec3 alt = from_convention(raw, other);
        const double raw_yaw_deg = yaw_to_convention_deg(deg_to_rad(first.yaw_deg), t.frame);
        const double alt_yaw_deg = rad_to_deg(yaw_from_convention_rad(raw_yaw_deg, other));
        const double d = std::hypot(first.p_m.x() - s.x_m, first.p_m.y() - s.y_m);
        const double d_alt = std::hypot(alt.x() - s.x_m, alt.y() - s.y_m);
        auto yaw_off = [&](double yaw_deg) {
            return std::abs(rad_to_deg(wrap_angle_rad(deg_to_rad(yaw_deg) - s.yaw_rad)));
        };
        const double tol = expect.start_tolerance_m;
        // Near the diagonal x = y both conventions put the start in the same
        // place; the heading then tells them apart (east vs north differ by 90 degrees).
        const bool position_says_other = d > tol && d_alt <= tol;
        const bool heading_says_other = d <= tol && d_alt <= tol && yaw_off(first.yaw_deg) > 30.0 &&
                                        yaw_off(alt_yaw_deg) < 10.0;
        const int col = column_of(t, position_says_other ? "x" : "yaw_deg");
        const std::string start = "(" + fmt(s.x_m, "%.2f") + ", " + fmt(s.y_m, "%.2f") + ")";
        if (position_says_other || heading_says_other) {
            const std::string what = position_says_other
                                         ? "the first pose is " + fmt(d, "%.2f") + " m from the scenario start " +
                                               start + " but " + fmt(d_alt, "%.2f") + " m from it read"
                                         : "the first heading is " + fmt(yaw_off(first.yaw_deg), "%.0f") +
                                               " degrees from the scenario start's but " +
                                               fmt(yaw_off(alt_yaw_deg), "%.0f") + " degrees read";
            err.add({t.file, first.line, col, "",
                     other == FrameConvention::Mer
                         ? what + " in MER's convention: looks like MER frame (x north, y east, z down, heading "
                                  "clockwise from north): use --telemetry-frame mer"
                         : what + " in the site convention: looks like site frame (x east, y north, z up, yaw "
                                  "counter-clockwise from east): use --telemetry-frame site"});
        } else if (const double travel = telemetry_travel_m(t);
                   first.progress <= kUnturnedProgress && d > kOtherDriveM + travel && d_alt > kOtherDriveM + travel) {
            // Further from the start than the whole log travels, in either
            // convention: not this drive's start (the comparison would be
            // all offset, its RMS the distance between two sites).
            err.add({t.file, first.line, column_of(t, "x"), "",
                     "the first pose is " + fmt(d, "%.2f") + " m from the scenario start " + start + " (" +
                         fmt(d_alt, "%.2f") + " m read in the other frame convention), further than the whole " +
                         "telemetry travels (" + fmt(travel, "%.1f") + " m): is this the telemetry of another drive, " +
                         "or in another site frame? Use this drive's telemetry, or set the scenario's start"});
        } else if (first.progress <= kUnturnedProgress && yaw_off(first.yaw_deg) > kOtherHeadingDeg &&
                   (yaw_off(alt_yaw_deg) > kOtherHeadingDeg || (d > tol && d_alt > tol))) {
            // Turned before moving, in both conventions (or in the file's,
            // with the start in neither's place): not this drive's start.
            // At the start of the first command the rover has not turned yet.
            err.add({t.file, first.line, column_of(t, "yaw_deg"), "",
                     "the first heading is " + fmt(yaw_off(first.yaw_deg), "%.0f") + " degrees from the scenario " +
                         "start's (" + fmt(yaw_off(alt_yaw_deg), "%.0f") + " degrees read in the other frame " +
                         "convention), before the rover has moved" +
                         (d > tol ? ", and the first pose is " + fmt(d, "%.2f") + " m from the start " + start : "") +
                         ": is this the telemetry of another drive? Use this drive's telemetry, or set the scenario's "
                         "start (x, y, yaw_deg)"});
        } else if (d <= tol && first.progress <= kUnturnedProgress && yaw_off(first.yaw_deg) > kOtherHeadingDeg &&
                   yaw_off(alt_yaw_deg) < 10.0) {
            // The positions are this convention's, the heading the other's (a
            // compass heading in a site-frame log, or the other way round).
            err.add({t.file, first.line, column_of(t, "yaw_deg"), "",
                     "the first heading is " + fmt(yaw_off(first.yaw_deg), "%.0f") + " degrees from the scenario " +
                         "start's before the rover has moved, but " + fmt(yaw_off(alt_yaw_deg), "%.0f") +
                         " degrees read " +
                         (other == FrameConvention::Mer
                              ? "as a compass heading (clockwise from north), while x and y read as the site frame's: "
                                "the yaw column looks like a compass heading; the site frame's yaw_deg is "
                                "counter-clockwise from east (yaw_deg = 90 - heading)"
                              : "counter-clockwise from east, while x and y read as MER's frame: the yaw column looks "
                                "like the site frame's yaw; MER's heading is clockwise from north (heading = 90 - "
                                "yaw_deg)") +
                         ". Convert the column, so that the positions and the heading are in one convention"});
        } else if (d > tol ||
                   (first.progress <= kUnturnedProgress && (d > kStartOffsetM || yaw_off(first.yaw_deg) > 5.0))) {
            // Visual odometry starts from the start pose: an offset there is
            // carried through every row's error.
            std::string heading;
            if (yaw_off(first.yaw_deg) > 5.0)
                heading = ", and its heading " + fmt(yaw_off(first.yaw_deg), "%.0f") + " degrees from the start's";
            warnings.push_back({t.file, first.line, column_of(t, "x"), "",
                                "the telemetry does not start at the scenario start: the first pose is " +
                                    fmt(d, "%.2f") + " m from " + start + " (and " + fmt(d_alt, "%.2f") +
                                    " m read in the other frame convention)" + heading +
                                    "; the comparison will carry that offset (is the log relative to another "
                                    "origin, or the scenario's start not where the drive began?)"});
        }
    }
    // Poses far off the terrain, most of them (a few VO glitches may be):
    // another unit or frame, which the start checks above did not explain.
    if (expect.terrain_xy_m && !err.any() && !t.rows.empty()) {
        const Vec2 lo = expect.terrain_xy_m->first, hi = expect.terrain_xy_m->second;
        const double margin = std::max(5.0, 0.1 * (hi - lo).maxCoeff());
        auto off = [&](const Vec3& p) {
            return p.x() < lo.x() - margin || p.x() > hi.x() + margin || p.y() < lo.y() - margin ||
                   p.y() > hi.y() + margin;
        };
        size_t n_off = 0;
        const TelemetryRow* first_off = nullptr;
        for (const TelemetryRow& r : t.rows)
            if (off(r.p_m)) {
                ++n_off;
                if (!first_off) first_off = &r;
            }
        if (2 * n_off > t.rows.size()) {
            std::string hint;
            for (const auto& [factor, unit] : {std::pair{100.0, "centimetres"}, {1000.0, "millimetres"}}) {
                size_t off_scaled = 0;
                for (const TelemetryRow& r : t.rows) off_scaled += off(r.p_m / factor);
                if (2 * off_scaled <= t.rows.size()) {
                    hint = std::string(" Divided by ") + fmt(factor, "%g") + " they would be on it: are they " +
                           unit + "?";
                    break;
                }
            }
            err.add({t.file, first_off->line, column_of(t, "x"), "",
                     std::to_string(n_off) + " of the " + std::to_string(t.rows.size()) +
                         " rows lie far off the terrain (x " + fmt(lo.x(), "%g") + " to " + fmt(hi.x(), "%g") +
                         ", y " + fmt(lo.y(), "%g") + " to " + fmt(hi.y(), "%g") + " m), the first here at (" +
                         fmt(first_off->p_m.x(), "%g") + ", " + fmt(first_off->p_m.y(), "%g") +
                         "): positions in another unit or site frame? They must be site-frame metres (formats.md "
                         "\"Telemetry\")." + hint});
        }
    }
    err.finish(t.file);
}

Loaded<Telemetry> parse_telemetry(const std::string& text_in, const std::string& file, FrameConvention frame,
                                  const TelemetryExpectations& expect, size_t max_rows) {
    Loaded<Telemetry> out;
    Errors err(out.errors);
    // Other tools' UTF-8 files may start with a byte-order mark.
    const std::string_view text = std::string_view(text_in).substr(text_in.compare(0, 3, "\xEF\xBB\xBF") == 0 ? 3 : 0);
    const char sep = line_separator(text_in);
    // Refused before any parsing: lines bound the rows (header included).
    const size_t lines = size_t(std::count(text.begin(), text.end(), sep)) +
                         (!text.empty() && text.back() != sep ? 1 : 0);
    if (lines > max_rows + 1) {
        out.errors.push_back({file, 0, 0, "",
                              "the telemetry file has " + std::to_string(lines) + " lines; at most " +
                                  std::to_string(max_rows) + " rows are accepted (split or decimate it)"});
        return out;
    }
    size_t at = 0;
    int line_no = 0;
    auto next_line = [&](std::string_view& line) {
        if (at >= text.size()) return false;
        const size_t e = text.find(sep, at);
        line = text.substr(at, e == std::string_view::npos ? std::string_view::npos : e - at);
        at = e == std::string_view::npos ? text.size() : e + 1;
        ++line_no;
        return true;
    };
    std::string_view line;
    std::vector<std::string> header;
    bool bad_quote = false;
    while (next_line(line)) {
        if (blank_or_comment(line)) continue;
        header = split_csv_line(line, bad_quote);
        break;
    }
    if (header.empty()) {
        out.errors.push_back({file, 0, 0, "", "the telemetry file is empty (a header row is required)"});
        return out;
    }
    const int header_line = line_no;
    if (bad_quote) err.add({file, header_line, int(header.size()), "", "a quote opened in the header is not closed"});
    // One column holding the whole header: another separator (a spreadsheet's
    // ';' or a tab), said once rather than as nine missing columns.
    if (header.size() == 1)
        for (const char* sep : {";", "\t", "|"}) {
            if (header[0].find(sep) == std::string::npos) continue;
            const std::string name = std::string(sep) == "\t" ? "tabs" : std::string("'") + sep + "'";
            out.errors.push_back({file, header_line, 0, "",
                                  "the header is one column separated by " + name +
                                      ", not commas: telemetry is comma-separated (formats.md \"Telemetry\"); "
                                      "write it with ',' between columns and '.' as the decimal point"});
            return out;
        }
    // Each required column exactly once; an extra column twice is only a warning.
    int col[kRequired];
    std::vector<bool> used(header.size(), false);
    for (int k = 0; k < kRequired; ++k) {
        col[k] = -1;
        for (size_t i = 0; i < header.size(); ++i) {
            if (header[i] != kRequiredNames[k]) continue;
            if (col[k] >= 0) {
                err.add({file, header_line, int(i) + 1, "",
                         std::string("column \"") + kRequiredNames[k] + "\" appears twice (columns " +
                             std::to_string(col[k] + 1) + " and " + std::to_string(i + 1) +
                             "): which one holds the measurement?"});
            } else {
                col[k] = int(i);
            }
            used[i] = true;
        }
    }
    for (int k = 0; k < kRequired; ++k) {
        if (col[k] >= 0) continue;
        const int near = closest_column(header, used, kRequiredNames[k]);
        err.add({file, header_line, near + 1, "",
                 std::string("the header has no column \"") + kRequiredNames[k] + "\"" +
                     (near >= 0 ? "; column " + std::to_string(near + 1) + " is \"" + header[size_t(near)] +
                                      "\": did you mean \"" + kRequiredNames[k] + "\"?"
                                : std::string())});
    }
    if (err.any()) {
        int missing = 0;
        for (int k = 0; k < kRequired; ++k) missing += col[k] < 0;
        if (missing > 0)
            err.add({file, header_line, 0, "",
                     std::to_string(missing) + " of the 9 required columns missing (time_s, command, progress, x, y, "
                                               "z, roll_deg, pitch_deg, yaw_deg; formats.md \"Telemetry\")"});
        err.finish(file);
        return out;
    }
    Telemetry t;
    t.file = file;
    t.frame = frame;
    t.header = header;
    std::vector<int> extra;
    std::map<std::string, size_t> first_of;  // extra column name -> its first position
    size_t repeated_names = 0;
    for (size_t i = 0; i < header.size(); ++i) {
        if (used[i]) continue;
        const auto [it, fresh] = first_of.try_emplace(header[i], i);
        if (!fresh && !header[i].empty() && repeated_names++ < kMaxTelemetryErrorsListed)
            out.warnings.push_back({file, header_line, int(i) + 1, "",
                                    "column \"" + header[i] + "\" appears twice (columns " +
                                        std::to_string(it->second + 1) + " and " + std::to_string(i + 1) +
                                        "); looked up by name, the first is used"});
        extra.push_back(int(i));
        t.extra_columns.push_back(header[i]);
    }
    if (repeated_names > kMaxTelemetryErrorsListed)
        out.warnings.push_back({file, header_line, 0, "",
                                "and " + std::to_string(repeated_names - kMaxTelemetryErrorsListed) +
                                    " more repeated column names"});

    double prev[kRequired] = {};  // the last accepted row's nine values, as written
    int prev_line = 0;
    double before_prev[kRequired] = {};  // and the one accepted before it
    int before_prev_line = 0;
    size_t repeats = 0, shared_times = 0;
    int first_repeat_line = 0, first_shared_time_line = 0;
    while (next_line(line)) {
        if (blank_or_comment(line)) continue;
        const std::vector<std::string> f = split_csv_line(line, bad_quote);
        if (bad_quote) {
            err.add({file, line_no, int(f.size()), "", "a quote opened in this row is not closed"});
            continue;
        }
        if (f.size() != header.size()) {
            err.add({file, line_no, 0, "",
                     "expected " + std::to_string(header.size()) + " columns (as the header), found " +
                         std::to_string(f.size())});
            continue;
        }
        double v[kRequired];
        bool ok = true;
        for (int k = 0; k < kRequired; ++k) {
            const std::string& cell = f[size_t(col[k])];
            const std::string name = std::string("column \"") + kRequiredNames[k] + "\"";
            if (parse_double(cell, v[k])) continue;
            ok = false;
            err.add({file, line_no, col[k] + 1, "",
                     cell.empty()               ? name + " is empty: every row needs all nine values"
                     : is_non_finite_number(cell) ? name + " holds a non-finite number \"" + cell + "\""
                                                  : name + " is not a number: \"" + cell + "\""});
        }
        // Absurd positions are refused here, before any work: a VO glitch
        // is metres off, not beyond the 10,000 km a terrain may span (the
        // terrain reader's bound) -- such a number is a broken cell.
        for (int k = kX; ok && k <= kZ; ++k)
            if (std::abs(v[k]) > kMaxTelemetryCoordinateM) {
                err.add({file, line_no, col[k] + 1, "",
                         std::string("column \"") + kRequiredNames[k] + "\" holds " + fmt(v[k], "%g") +
                             " m, beyond the " + fmt(kMaxTelemetryCoordinateM, "%g") +
                             " m any site frame spans: a broken cell? (positions are metres, formats.md "
                             "\"Telemetry\")"});
                ok = false;
            }
        if (ok && (v[kCommand] != std::floor(v[kCommand]) || std::abs(v[kCommand]) > 1e9)) {
            err.add({file, line_no, col[kCommand] + 1, "",
                     "the command index " + f[size_t(col[kCommand])] + " is not a whole number (0-based index)"});
            ok = false;
        } else if (ok && v[kCommand] < 0) {
            err.add({file, line_no, col[kCommand] + 1, "",
                     "the command index " + f[size_t(col[kCommand])] + " is negative (the first command is 0)"});
            ok = false;
        }
        // Writers print progress rounded: 1.0000000001 is 1.
        constexpr double kProgressSlack = 1e-9;
        if (ok && (v[kProgress] < -kProgressSlack || v[kProgress] > 1 + kProgressSlack)) {
            err.add({file, line_no, col[kProgress] + 1, "",
                     "progress " + f[size_t(col[kProgress])] +
                         " is outside 0..1 (the fraction of the command's motion done)"});
            ok = false;
        }
        if (!ok) continue;
        if (prev_line > 0) {
            std::string where = " (line " + std::to_string(prev_line) + ")";
            if (v[kTime] < prev[kTime]) {
                err.add({file, line_no, col[kTime] + 1, "",
                         "time goes backwards: " + f[size_t(col[kTime])] + " s after " + fmt(prev[kTime], "%g") +
                             " s" + where + "; rows must be in time order"});
                continue;
            }
            if (v[kTime] == prev[kTime]) {
                bool same_pose = true, same_row = true;
                for (int k = kX; k <= kYaw; ++k) same_pose &= std::abs(v[k] - prev[k]) <= 1e-9;
                for (int k = 0; k < kRequired; ++k) same_row &= v[k] == prev[k];
                if (same_row) {  // a logger's echo: drop it, say so once
                    if (repeats++ == 0) first_repeat_line = line_no;
                    continue;
                }
                // Further along the sequence at the same time: timestamps
                // rounded coarser than the rows come (whole seconds in a
                // turn). Rows align by command and progress, so the row is
                // kept; said once. At the same place in the sequence it is a
                // second pose for one moment.
                const bool later = v[kCommand] > prev[kCommand] ||
                                   (v[kCommand] == prev[kCommand] && v[kProgress] > prev[kProgress]);
                const bool same_place = v[kCommand] == prev[kCommand] && v[kProgress] == prev[kProgress];
                if (!same_pose && later) {
                    if (shared_times++ == 0) first_shared_time_line = line_no;
                } else if (!same_pose && same_place) {
                    err.add({file, line_no, col[kTime] + 1, "",
                             "a second, different pose at time " + f[size_t(col[kTime])] + " s" + where +
                                 " at the same command and progress: the rover is at one place at a time "
                                 "(duplicated rows?)"});
                    continue;
                }
            }
            if (v[kCommand] < prev[kCommand]) {
                // One row whose index jumps ahead of two neighbours in one
                // command (0, 9, 0) is the odd one, not every row after it: say
                // so at its line, drop it and go on from the row before it.
                const bool lone_jump = before_prev_line > 0 && v[kCommand] == before_prev[kCommand] &&
                                       !t.rows.empty() && t.rows.back().line == prev_line;
                if (!lone_jump) {
                    err.add({file, line_no, col[kCommand] + 1, "",
                             "command " + fmt(v[kCommand], "%.0f") + " after command " + fmt(prev[kCommand], "%.0f") +
                                 where + ": commands run in order"});
                    continue;
                }
                err.add({file, prev_line, col[kCommand] + 1, "",
                         "command " + fmt(prev[kCommand], "%.0f") + " between command " +
                             fmt(before_prev[kCommand], "%.0f") + " (line " + std::to_string(before_prev_line) +
                             ") and command " + fmt(v[kCommand], "%.0f") + " (line " + std::to_string(line_no) +
                             "): out of order (a mistyped index?); commands run in order"});
                t.rows.pop_back();
                t.extra_values.pop_back();
                t.extra_text.pop_back();
                std::copy(before_prev, before_prev + kRequired, prev);
                prev_line = before_prev_line;
                before_prev_line = 0;
                where = " (line " + std::to_string(prev_line) + ")";
            }
            if (v[kCommand] == prev[kCommand] && v[kProgress] < prev[kProgress] - kProgressSlack) {
                err.add({file, line_no, col[kProgress] + 1, "",
                         "progress goes back from " + fmt(prev[kProgress], "%g") + where + " to " +
                             f[size_t(col[kProgress])] + " within command " + fmt(v[kCommand], "%.0f")});
                continue;
            }
        }
        std::copy(prev, prev + kRequired, before_prev);
        before_prev_line = prev_line;
        std::copy(v, v + kRequired, prev);
        prev_line = line_no;
        TelemetryRow r;
        r.time_s = v[kTime];
        r.command = int(v[kCommand]);
        r.progress = std::clamp(v[kProgress], 0.0, 1.0);
        r.p_m = from_convention(Vec3(v[kX], v[kY], v[kZ]), frame);
        r.roll_deg = v[kRoll];
        r.pitch_deg = v[kPitch];
        r.yaw_deg = rad_to_deg(yaw_from_convention_rad(v[kYaw], frame));
        r.line = line_no;
        std::vector<double> ev;
        std::vector<std::string> et;
        ev.reserve(extra.size());
        et.reserve(extra.size());
        for (int i : extra) {
            const std::string& cell = f[size_t(i)];
            et.push_back(cell);
            double x = NAN;
            if (!parse_double(cell, x)) {
                x = NAN;
                if (is_non_finite_number(cell))
                    err.add({file, line_no, i + 1, "",
                             "column \"" + header[size_t(i)] + "\" holds a non-finite number \"" + cell +
                                 "\" (leave the cell empty when not reported)"});
            }
            ev.push_back(x);
        }
        t.rows.push_back(r);
        t.extra_values.push_back(std::move(ev));
        t.extra_text.push_back(std::move(et));
    }
    if (shared_times > 0)
        out.warnings.push_back({file, first_shared_time_line, col[kTime] + 1, "",
                                std::to_string(shared_times) + (shared_times == 1 ? " row has" : " rows have") +
                                    " the time of the row before it at another pose further along the sequence "
                                    "(timestamps rounded coarser than the rows come?); kept: rows are aligned by "
                                    "command and progress, and times that do not advance say nothing of speed"});
    if (repeats > 0)
        out.warnings.push_back({file, first_repeat_line, 0, "",
                                std::to_string(repeats) + (repeats == 1 ? " row repeats" : " rows repeat") +
                                    " the row before it exactly (the first at this line); dropped"});
    if (!err.any() && t.rows.size() < kMinTelemetryRows)
        err.add({file, line_no, 0, "",
                 t.rows.empty() ? std::string("the telemetry file has a header but no rows")
                                : "the telemetry file has " + std::to_string(t.rows.size()) + " row; at least " +
                                      std::to_string(kMinTelemetryRows) + " are needed to compare a path"});
    err.finish(file);
    if (!out.errors.empty()) return out;
    validate_telemetry(t, expect, out.errors, out.warnings);
    if (out.errors.empty()) out.value = std::move(t);
    return out;
}

Loaded<Telemetry> parse_telemetry(const std::string& text, const std::string& file, FrameConvention frame,
                                  size_t max_rows) {
    return parse_telemetry(text, file, frame, TelemetryExpectations{}, max_rows);
}

Loaded<Telemetry> load_telemetry(const std::string& path, FrameConvention frame, const TelemetryExpectations& expect,
                                 size_t max_rows) {
    Loaded<std::string> text = read_text_file(path);
    if (!text.ok()) {
        Loaded<Telemetry> out;
        out.errors = text.errors;
        return out;
    }
    return parse_telemetry(*text.value, path, frame, expect, max_rows);
}

Loaded<Telemetry> load_telemetry(const std::string& path, FrameConvention frame, size_t max_rows) {
    return load_telemetry(path, frame, TelemetryExpectations{}, max_rows);
}

}  // namespace traverse
