#include "assets/trajectory_io.hpp"

#include <unistd.h>

#include <filesystem>

#include <algorithm>
#include <cmath>
#include <limits>
#include <cstdio>
#include <fstream>

namespace traverse {

namespace {

void append(std::string& out, const char* fmt, double v) {
    char buf[48];
    std::snprintf(buf, sizeof buf, fmt, v);
    out += buf;
}

const char* kind_name(Event::Kind k) {
    switch (k) {
        case Event::Kind::Info: return "info";
        case Event::Kind::Warning: return "warning";
        case Event::Kind::Violation: return "violation";
        case Event::Kind::Stop: return "stop";
    }
    return "info";
}

}  // namespace

std::string event_text(const Event& e, FrameConvention frame) {
    std::string text = e.message;
    const Vec3 p = to_convention(e.at_m, frame);
    char buf[96];
    std::snprintf(buf, sizeof buf, "(%.2f, %.2f)%s", p.x(), p.y(), frame == FrameConvention::Mer ? " (MER frame)" : "");
    for (size_t at; (at = text.find("{at}")) != std::string::npos;) text.replace(at, 4, buf);
    return text;
}

std::string trajectory_csv(const Rehearsal& r, FrameConvention frame) {
    std::string out;
    out.reserve(r.samples.size() * 360 + 512);
    out += "time_s,command,progress,x,y,z,roll_deg,pitch_deg,yaw_deg,rocker_deg,bogie_left_deg,bogie_right_deg";
    for (const char* w : kWheelNames) {
        out += ",contact_";
        out += w;
        out += "_x,contact_";
        out += w;
        out += "_y,contact_";
        out += w;
        out += "_z";
    }
    out += ",contact_mask,distance_m,clearance_m,flags\n";
    for (const Sample& s : r.samples) {
        const RoverState& st = s.state;
        const Vec3 p = to_convention(p_site_rover(st), frame);
        append(out, "%.4f", s.time_s);
        out += ',' + std::to_string(s.command);
        append(out, ",%.6f", s.progress);
        append(out, ",%.6f", p.x());
        append(out, ",%.6f", p.y());
        append(out, ",%.6f", p.z());
        append(out, ",%.5f", rad_to_deg(st.roll_rad));
        append(out, ",%.5f", rad_to_deg(st.pitch_rad));
        append(out, ",%.5f", yaw_to_convention_deg(st.pose.yaw_rad, frame));
        append(out, ",%.5f", rad_to_deg(st.rocker_rad));
        append(out, ",%.5f", rad_to_deg(st.bogie_left_rad));
        append(out, ",%.5f", rad_to_deg(st.bogie_right_rad));
        for (int w = 0; w < kWheels; ++w) {
            const Vec3 c = to_convention(s.contact_m[w], frame);
            append(out, ",%.5f", c.x());
            append(out, ",%.5f", c.y());
            append(out, ",%.5f", c.z());
        }
        out += ',';
        for (int w = 0; w < kWheels; ++w) out += (s.contact_mask >> w) & 1u ? '1' : '0';
        append(out, ",%.5f", s.distance_m);
        out += ',';
        if (std::isfinite(s.clearance_m)) append(out, "%.4f", s.clearance_m);  // empty: no terrain under the body
        out += ',';
        out += flag_names(s.flags);
        out += '\n';
    }
    return out;
}

std::string output_path_problem(const std::string& path, bool folder) {
    namespace fs = std::filesystem;
    std::error_code ec;
    const fs::path p = fs::absolute(path, ec);
    if (fs::is_directory(p, ec) && !folder) return path + ": is a folder; give a file name";
    if (fs::exists(p, ec) && !fs::is_directory(p, ec) && folder) return path + ": is a file; give a folder";
    // The nearest part of the path that exists must be a writable folder.
    fs::path q = fs::exists(p, ec) && folder ? p : p.parent_path();
    while (!q.empty() && !fs::exists(q, ec) && q != q.parent_path()) q = q.parent_path();
    if (q.empty()) return "";
    if (!fs::is_directory(q, ec)) return path + ": " + q.string() + " is a file, not a folder";
    if (::access(q.c_str(), W_OK) != 0) return path + ": the folder " + q.string() + " is not writable";
    return "";
}

std::string write_text_file(const std::string& path, const std::string& text) {
    std::ofstream f(path, std::ios::binary);
    if (!f) {
        const std::string why = output_path_problem(path);
        return !why.empty() ? why + " (cannot write it)" : path + ": cannot open for writing";
    }
    f << text;
    f.close();
    if (!f) return path + ": write failed (disk full?)";
    return "";
}

std::string write_trajectory_csv(const std::string& path, const Rehearsal& r, FrameConvention frame) {
    return write_text_file(path, trajectory_csv(r, frame));
}

Json summary_json(const Rehearsal& r, FrameConvention frame) {
    Json j;
    if (!r.samples.empty()) {
        const RoverState& e = r.samples.back().state;
        const Vec3 p = to_convention(p_site_rover(e), frame);
        j["end"] = {{"x", p.x()},
                    {"y", p.y()},
                    {"z", p.z()},
                    {"roll_deg", rad_to_deg(e.roll_rad)},
                    {"pitch_deg", rad_to_deg(e.pitch_rad)},
                    {"yaw_deg", yaw_to_convention_deg(e.pose.yaw_rad, frame)}};
    }
    double max_tilt = 0.0;
    for (const Sample& s : r.samples) max_tilt = std::max(max_tilt, tilt_rad(s.state));
    j["distance_m"] = r.samples.empty() ? 0.0 : r.samples.back().distance_m;
    j["wheel_distance_m"] = r.samples.empty() ? 0.0 : r.samples.back().wheel_distance_m;
    j["max_tilt_deg"] = rad_to_deg(max_tilt);
    double min_clearance = std::numeric_limits<double>::infinity();
    for (const Sample& s : r.samples) min_clearance = std::min(min_clearance, s.clearance_m);
    if (std::isfinite(min_clearance)) j["min_clearance_m"] = min_clearance;
    j["poses"] = r.samples.size();
    j["completed"] = r.completed;
    j["commands"] = r.commands;
    j["commands_done"] = r.completed ? r.commands : std::max(0, int(r.command_first_sample.size()) - 1);
    j["not_converged_poses"] = r.not_converged;
    j["frame"] = frame == FrameConvention::Mer ? "mer" : "site";
    Json violations = Json::array(), events = Json::array();
    for (const Event& e : r.events) {
        Json ev = {{"kind", kind_name(e.kind)}, {"code", e.code}, {"command", e.command},
                   {"sample", e.sample}, {"message", event_text(e, frame)}};
        const Vec3 p = to_convention(e.at_m, frame);
        ev["x"] = p.x();
        ev["y"] = p.y();
        if (e.sample < r.samples.size()) ev["time_s"] = r.samples[e.sample].time_s;
        if (e.kind == Event::Kind::Violation || e.kind == Event::Kind::Stop) violations.push_back(ev);
        events.push_back(ev);
    }
    j["violations"] = violations;
    j["events"] = events;
    j["wall_s"] = r.wall_s;
    return j;
}

}  // namespace traverse
