#include "assets/telemetry_io.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <sstream>

namespace traverse {

namespace {

std::vector<std::string> split_csv_line(const std::string& line) {
    std::vector<std::string> out;
    std::string cur;
    for (char ch : line) {
        if (ch == ',') {
            out.push_back(cur);
            cur.clear();
        } else if (ch != '\r') {
            cur.push_back(ch);
        }
    }
    out.push_back(cur);
    for (std::string& s : out) {
        const size_t a = s.find_first_not_of(" \t"), b = s.find_last_not_of(" \t");
        s = a == std::string::npos ? "" : s.substr(a, b - a + 1);
    }
    return out;
}

bool parse_double(const std::string& s, double& v) {
    if (s.empty()) return false;
    const char* end = s.data() + s.size();
    auto r = std::from_chars(s.data(), end, v);
    return r.ec == std::errc() && r.ptr == end && std::isfinite(v);
}

// "nan", "inf", "-infinity", ...: a number that is not finite.
bool is_non_finite_number(const std::string& s) {
    double v = 0.0;
    const char* end = s.data() + s.size();
    auto r = std::from_chars(s.data(), end, v);
    return !s.empty() && r.ec == std::errc() && r.ptr == end && !std::isfinite(v);
}

}  // namespace

Loaded<Telemetry> parse_telemetry(const std::string& text, const std::string& file, FrameConvention frame,
                                  size_t max_rows) {
    Loaded<Telemetry> out;
    // Refused before any parsing: lines bound the rows (header included).
    const size_t lines = size_t(std::count(text.begin(), text.end(), '\n')) +
                         (!text.empty() && text.back() != '\n' ? 1 : 0);
    if (lines > max_rows + 1) {
        out.errors.push_back({file, 0, 0, "",
                              "the telemetry file has " + std::to_string(lines) + " lines; at most " +
                                  std::to_string(max_rows) + " rows are accepted (split or decimate it)"});
        return out;
    }
    std::istringstream in(text);
    std::string line;
    int line_no = 0;
    std::vector<std::string> header;
    while (std::getline(in, line)) {
        ++line_no;
        if (line.find_first_not_of(" \t\r") == std::string::npos || line[0] == '#') continue;
        header = split_csv_line(line);
        break;
    }
    if (header.empty()) {
        out.errors.push_back({file, 0, 0, "", "the telemetry file is empty (a header row is required)"});
        return out;
    }
    const char* required[] = {"time_s", "command", "progress", "x", "y", "z", "roll_deg", "pitch_deg", "yaw_deg"};
    int col[9];
    for (int k = 0; k < 9; ++k) {
        col[k] = -1;
        for (size_t i = 0; i < header.size(); ++i)
            if (header[i] == required[k]) col[k] = int(i);
        if (col[k] < 0)
            out.errors.push_back({file, line_no, 0, "", std::string("the header has no column \"") + required[k] + "\""});
    }
    if (!out.errors.empty()) return out;
    Telemetry t;
    t.file = file;
    std::vector<int> extra;
    for (size_t i = 0; i < header.size(); ++i) {
        bool known = false;
        for (int k = 0; k < 9; ++k) known |= col[k] == int(i);
        if (!known) {
            extra.push_back(int(i));
            t.extra_columns.push_back(header[i]);
        }
    }
    while (std::getline(in, line)) {
        ++line_no;
        if (line.find_first_not_of(" \t\r") == std::string::npos || line[0] == '#') continue;
        const std::vector<std::string> f = split_csv_line(line);
        if (f.size() != header.size()) {
            out.errors.push_back({file, line_no, 0, "", "expected " + std::to_string(header.size()) + " columns, found " +
                                                          std::to_string(f.size())});
            if (out.errors.size() > 20) return out;
            continue;
        }
        double v[9];
        bool ok = true;
        for (int k = 0; k < 9; ++k) {
            if (!parse_double(f[col[k]], v[k])) {
                out.errors.push_back({file, line_no, col[k] + 1, "",
                                      std::string("column \"") + required[k] + "\" is not a number: \"" + f[col[k]] + "\""});
                ok = false;
            }
        }
        if (!ok) {
            if (out.errors.size() > 20) return out;
            continue;
        }
        TelemetryRow r;
        r.time_s = v[0];
        r.command = int(std::lround(v[1]));
        r.progress = v[2];
        r.p_m = from_convention(Vec3(v[3], v[4], v[5]), frame);
        r.roll_deg = v[6];
        r.pitch_deg = v[7];
        r.yaw_deg = rad_to_deg(yaw_from_convention_rad(v[8], frame));
        if (r.command < 0)
            out.errors.push_back({file, line_no, col[1] + 1, "", "the command index must be 0 or more"});
        t.rows.push_back(r);
        std::vector<double> ev;
        for (int i : extra) {
            double x = NAN;
            if (!parse_double(f[size_t(i)], x) && is_non_finite_number(f[size_t(i)])) {
                out.errors.push_back({file, line_no, i + 1, "",
                                      "column \"" + header[size_t(i)] + "\" holds a non-finite number \"" +
                                          f[size_t(i)] + "\" (leave the cell empty when not reported)"});
            }
            ev.push_back(parse_double(f[size_t(i)], x) ? x : NAN);
        }
        t.extra_values.push_back(std::move(ev));
    }
    if (out.errors.empty() && t.rows.empty())
        out.errors.push_back({file, line_no, 0, "", "the telemetry file has a header but no rows"});
    if (out.errors.empty()) out.value = std::move(t);
    return out;
}

Loaded<Telemetry> load_telemetry(const std::string& path, FrameConvention frame, size_t max_rows) {
    Loaded<std::string> text = read_text_file(path);
    if (!text.ok()) {
        Loaded<Telemetry> out;
        out.errors = text.errors;
        return out;
    }
    return parse_telemetry(*text.value, path, frame, max_rows);
}

}  // namespace traverse
