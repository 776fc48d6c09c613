#include "assets/trajectory_io.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>

#include <algorithm>
#include <cmath>
#include <limits>
#include <cerrno>
#include <cstdio>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>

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

StagedWrite::~StagedWrite() {
    for (const File& f : files_)
        if (!f.temp.empty()) ::unlink(f.temp.c_str());
}

namespace {

// Errors for which a rename over the target (or a temporary beside it) is
// impossible where writing the target itself works: a folder one may not
// write, a sticky folder's file of another user, a file bind-mounted alone.
bool in_place_would_work(int error) {
    return error == EACCES || error == EPERM || error == EBUSY || error == EXDEV || error == EROFS;
}

// A temporary beside `target`, made with open(O_CREAT|O_EXCL, 0666) so the
// umask applies to it as to any new file; -1 with errno set when it cannot be.
int make_temp(const std::filesystem::path& folder, const std::string& name, std::string* temp) {
    static const char digits[] = "0123456789abcdefghijklmnopqrstuvwxyz";
    static unsigned long long counter = 0;
    for (int attempt = 0; attempt < 100; ++attempt) {
        unsigned long long v = (static_cast<unsigned long long>(::getpid()) << 32) ^
                               static_cast<unsigned long long>(std::chrono::steady_clock::now().time_since_epoch().count()) ^
                               (++counter * 0x9e3779b97f4a7c15ull);
        std::string suffix;
        for (int i = 0; i < 8; ++i, v /= 36) suffix += digits[v % 36];
        *temp = (folder / ("." + name + ".saving-" + suffix)).string();
        const int fd = ::open(temp->c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
        if (fd >= 0 || errno != EEXIST) return fd;
    }
    errno = EEXIST;
    return -1;
}

}  // namespace

bool StagedWrite::add(const std::string& path, const std::string& text) {
    namespace fs = std::filesystem;
    std::error_code ec;
    fs::path target = path;
    // The link stays; the file it names is written, even one that does not
    // exist yet (a dangling link): followed link by link, as open() would.
    for (int hops = 0; hops < 40 && fs::is_symlink(target, ec); ++hops) {
        const fs::path to = fs::read_symlink(target, ec);
        if (ec) break;
        target = to.is_absolute() ? to : target.parent_path() / to;
    }
    if (fs::is_symlink(target, ec)) {  // a loop, or more links than open() follows
        error_ = path + ": a symbolic link that leads round in a loop (or through more than 40 links); nothing "
                        "was written";
        return false;
    }
    if (fs::is_directory(target, ec)) {
        error_ = path + ": is a folder; give a file name (nothing was written)";
        return false;
    }
    const bool exists = fs::exists(target, ec);
    if (exists && !fs::is_regular_file(target, ec)) {
        // A device or a pipe (/dev/stdout) has no content to lose: written directly.
        const std::string err = write_text_file(target.string(), text);
        if (!err.empty()) error_ = err;
        return err.empty();
    }
    if (exists && ::access(target.c_str(), W_OK) != 0) {  // renaming over it would replace what may not be written
        error_ = path + ": the file is read-only; make it writable or save under another name (nothing was written)";
        return false;
    }
    const fs::path folder = target.parent_path().empty() ? fs::path(".") : target.parent_path();
    std::string temp;
    const int fd = make_temp(folder, target.filename().string(), &temp);
    if (fd < 0) {
        const int why_errno = errno;
        // No temporary in a folder one may not write, but the file itself may
        // be: written in place when committed (what a plain write does).
        if (exists && in_place_would_work(why_errno)) {
            files_.push_back({target.string(), "", text});
            return true;
        }
        const std::string why = output_path_problem(path);
        error_ = (why.empty() ? path + ": cannot make a temporary file in " + folder.string() + " (" + std::strerror(why_errno) + ")"
                              : why) + "; the file was left as it was";
        return false;
    }
    files_.push_back({target.string(), temp, text});
    // An existing target's permissions are kept; a new file has 0666 less the umask, from open().
    struct stat st {};
    const bool keep_mode = exists && ::stat(target.c_str(), &st) == 0;
    const char* p = text.data();
    size_t left = text.size();
    bool ok = true;
    int error = 0;
    while (ok && left > 0) {
        const ssize_t n = ::write(fd, p, left);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) {
            ok = false;
            error = n < 0 ? errno : EIO;
            break;
        }
        p += n;
        left -= size_t(n);
    }
    if (ok && keep_mode && ::fchmod(fd, st.st_mode & 07777) != 0) ok = false, error = errno;
    if (ok && ::fsync(fd) != 0) ok = false, error = errno;
    if (::close(fd) != 0 && ok) ok = false, error = errno;
    if (!ok) {
        error_ = path + ": write failed (" + std::string(std::strerror(error)) +
                 (error == ENOSPC || error == EFBIG || error == EDQUOT ? ": the disk or the file-size limit is full" : "") +
                 "); the file was left as it was";
        return false;
    }
    return true;
}

bool StagedWrite::commit() {
    if (!error_.empty()) return false;
    std::string replaced;
    for (size_t i = 0; i < files_.size(); ++i) {
        File& f = files_[i];
        std::string err;
        if (f.temp.empty() || std::rename(f.temp.c_str(), f.target.c_str()) != 0) {
            const int why = f.temp.empty() ? EACCES : errno;
            if (in_place_would_work(why)) {
                // Renaming over it is not allowed here, writing it is: written
                // in place, as a plain write would. Should that write fail
                // part-way, the old content is written back; only if that
                // fails too is the file damaged, and the new content is then
                // kept in the temporary, which the error names.
                std::string old_text;
                {
                    std::ifstream in(f.target, std::ios::binary);
                    old_text.assign(std::istreambuf_iterator<char>(in), {});
                }
                err = write_text_file(f.target, f.text);
                if (!err.empty()) {
                    if (write_text_file(f.target, old_text).empty()) {
                        err += "; the file was left as it was";
                    } else {
                        err += "; the file may be damaged" +
                               (f.temp.empty() ? std::string() : ": the new content is kept in " + f.temp);
                        if (!f.temp.empty()) f.temp.clear();  // kept, not removed
                    }
                }
                if (!f.temp.empty()) ::unlink(f.temp.c_str());
                f.temp.clear();
            } else {
                err = f.target + ": cannot replace it (" + std::strerror(why) + "); it was left as it was";
            }
        }
        if (!err.empty()) {
            error_ = err + (replaced.empty() ? std::string() : ", but " + replaced + " had been replaced already");
            files_.erase(files_.begin(), files_.begin() + long(i));  // the rest are removed
            return false;
        }
        replaced += (replaced.empty() ? "" : ", ") + f.target;
        f.temp.clear();
    }
    files_.clear();
    return true;
}

std::string write_text_file_atomic(const std::string& path, const std::string& text) {
    StagedWrite w;
    if (!w.add(path, text) || !w.commit()) return w.error();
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
