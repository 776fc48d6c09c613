#include "assets/history_io.hpp"

#include "assets/campaign_io.hpp"  // json_pointer_offset
#include "assets/scenario_io.hpp"  // read_text_file

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <ctime>

namespace traverse {

namespace {

constexpr size_t kMaxListedErrors = 20;

// The named metrics, in the order they are written.
struct MetricField {
    const char* key;
    std::optional<double> HistoryMetrics::*member;
};
constexpr MetricField kMetricFields[] = {
    {"rms_position_m", &HistoryMetrics::rms_position_m},   {"final_position_m", &HistoryMetrics::final_position_m},
    {"max_position_m", &HistoryMetrics::max_position_m},   {"rms_heading_deg", &HistoryMetrics::rms_heading_deg},
    {"rms_along_m", &HistoryMetrics::rms_along_m},         {"rms_cross_m", &HistoryMetrics::rms_cross_m},
    {"rms_height_m", &HistoryMetrics::rms_height_m},
};
const char* const kEntryKeys[] = {"format", "time_utc", "verb", "label", "inputs", "model", "effects", "metrics"};

bool digits(const std::string& s, size_t at, size_t n, int lo, int hi) {
    if (at + n > s.size()) return false;
    int v = 0;
    for (size_t i = at; i < at + n; ++i) {
        if (s[i] < '0' || s[i] > '9') return false;
        v = v * 10 + (s[i] - '0');
    }
    return v >= lo && v <= hi;
}

// ISO 8601 / RFC 3339 date-time: YYYY-MM-DD[(T| )hh:mm[:ss[.fff]]][Z|+hh[:mm]|-hh[:mm]].
bool is_iso8601(const std::string& s) {
    if (!digits(s, 0, 4, 0, 9999) || s.size() < 10 || s[4] != '-' || !digits(s, 5, 2, 1, 12) || s[7] != '-' ||
        !digits(s, 8, 2, 1, 31))
        return false;
    size_t i = 10;
    if (i == s.size()) return true;
    if ((s[i] != 'T' && s[i] != ' ') || !digits(s, i + 1, 2, 0, 23) || i + 3 >= s.size() || s[i + 3] != ':' ||
        !digits(s, i + 4, 2, 0, 59))
        return false;
    i += 6;
    if (i < s.size() && s[i] == ':') {
        if (!digits(s, i + 1, 2, 0, 60)) return false;  // 60: a leap second
        i += 3;
        if (i < s.size() && s[i] == '.') {
            const size_t j = i + 1;
            for (++i; i < s.size() && s[i] >= '0' && s[i] <= '9'; ++i) {}
            if (i == j) return false;
        }
    }
    if (i == s.size()) return true;
    if (s[i] == 'Z' || s[i] == 'z') return i + 1 == s.size();
    if (s[i] != '+' && s[i] != '-') return false;
    if (!digits(s, i + 1, 2, 0, 23)) return false;
    i += 3;
    if (i < s.size() && s[i] == ':') ++i;
    if (i == s.size()) return true;
    return digits(s, i, 2, 0, 59) && i + 2 == s.size();
}

}  // namespace

std::string iso8601_as_utc(const std::string& s) {
    if (!is_iso8601(s) || s.size() < 16) return s;  // a date alone has no time to convert
    size_t i = 16;  // after YYYY-MM-DDTHH:MM
    int sec = 0;
    if (i < s.size() && s[i] == ':') {
        sec = std::stoi(s.substr(i + 1, 2));
        i += 3;
        while (i < s.size() && (s[i] == '.' || (s[i] >= '0' && s[i] <= '9'))) ++i;  // fractions dropped
    }
    long offset_s = 0;
    if (i == s.size()) return s;  // no zone: local time of an unknown place, shown as written
    if (s[i] != 'Z' && s[i] != 'z') {
        const int sign = s[i] == '-' ? -1 : 1;
        const int hh = std::stoi(s.substr(i + 1, 2));
        size_t k = i + 3;
        if (k < s.size() && s[k] == ':') ++k;
        const int mm = k < s.size() ? std::stoi(s.substr(k, 2)) : 0;
        offset_s = sign * (hh * 3600L + mm * 60L);
    }
    std::tm tm{};
    tm.tm_year = std::stoi(s.substr(0, 4)) - 1900;
    tm.tm_mon = std::stoi(s.substr(5, 2)) - 1;
    tm.tm_mday = std::stoi(s.substr(8, 2));
    tm.tm_hour = std::stoi(s.substr(11, 2));
    tm.tm_min = std::stoi(s.substr(14, 2));
    tm.tm_sec = std::min(sec, 59);  // a leap second shown as :59
    const std::time_t t = timegm(&tm) - offset_s;
    std::tm out{};
    gmtime_r(&t, &out);
    char buf[32];
    std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &out);
    return buf;
}

namespace {

// The JSON path of the first non-finite number in `j` (nlohmann holds NaN
// and writes it as null), or nullopt.
std::optional<std::string> non_finite_at(const Json& j, const std::string& path) {
    std::vector<std::pair<const Json*, std::string>> todo{{&j, path}};  // no recursion: depth is the caller's
    while (!todo.empty()) {
        auto [v, p] = todo.back();
        todo.pop_back();
        if (v->is_number_float() && !std::isfinite(v->get<double>())) return p.empty() ? "/" : p;
        if (v->is_object())
            for (auto it = v->begin(); it != v->end(); ++it) todo.push_back({&*it, p + "/" + it.key()});
        if (v->is_array())
            for (size_t i = 0; i < v->size(); ++i) todo.push_back({&(*v)[i], p + "/" + std::to_string(i)});
    }
    return std::nullopt;
}

// Where a line was cut short: nlohmann reports the end of the input as the
// place of the error (an unterminated object, string, number or literal).
bool cut_short(const std::string& line, const Diagnostic& parse_error) {
    const size_t last = line.find_last_not_of(" \t");
    return last != std::string::npos && line[line.find_first_not_of(" \t")] == '{' &&
           parse_error.line == 1 && size_t(parse_error.column) >= last + 1;
}

// Reads one parsed entry; errors and warnings get `line` and a column.
HistoryEntry entry_from_json(const Json& j, const std::string& file, int line_no, std::vector<Diagnostic>& errors,
                             std::vector<Diagnostic>& warnings) {
    HistoryEntry e;
    e.line = line_no;
    JsonReader r(file, errors);
    if (auto f = r.string(j, "", "format", true); f && *f != kHistoryFormat) {
        if (f->rfind("traverse-history/", 0) == 0)
            r.error("/format", "history format \"" + *f + "\" is not one this Traverse reads (it reads \"" +
                                   kHistoryFormat + "\"); was it written by a newer version?");
        else
            r.error("/format", "\"" + *f + "\" is not a Traverse history entry (expected \"" + kHistoryFormat + "\")");
    }
    if (auto t = r.string(j, "", "time_utc", true)) {
        if (!is_iso8601(*t))
            r.error("/time_utc", "expected an ISO 8601 time such as \"2025-03-01T14:02:11Z\", found \"" + *t + "\"");
        e.time_utc = *t;
    }
    if (auto v = r.string(j, "", "verb", true)) {
        if (v->empty()) r.error("/verb", "expected the verb that wrote the entry (\"compare\" or \"fit\"), found \"\"");
        else if (*v != "compare" && *v != "fit")
            warnings.push_back({file, 0, 0, "/verb", "verb \"" + *v + "\" is neither \"compare\" nor \"fit\"; entry kept"});
        e.verb = *v;
    }
    if (auto v = r.string(j, "", "label", false)) e.label = *v;
    if (const Json* in = r.member(j, "", "inputs", false)) {
        if (!in->is_object()) {
            r.error("/inputs", std::string("expected an object {\"scenario\", \"telemetry\", ...}, found ") +
                                   in->type_name());
        } else {
            if (auto v = r.string(*in, "/inputs", "scenario", false)) e.inputs.scenario = *v;
            if (auto v = r.string(*in, "/inputs", "campaign", false)) e.inputs.campaign = *v;
            if (auto v = r.string(*in, "/inputs", "model", false)) e.inputs.model = *v;
            if (const Json* t = r.member(*in, "/inputs", "telemetry", false)) {
                if (t->is_string()) {
                    e.inputs.telemetry.push_back(t->get<std::string>());
                } else if (t->is_array()) {
                    for (size_t i = 0; i < t->size(); ++i) {
                        if ((*t)[i].is_string()) e.inputs.telemetry.push_back((*t)[i].get<std::string>());
                        else r.error("/inputs/telemetry/" + std::to_string(i), "expected a path (a string)");
                    }
                } else {
                    r.error("/inputs/telemetry", std::string("expected a path or a list of paths, found ") +
                                                     t->type_name());
                }
            }
        }
    }
    if (const Json* m = r.member(j, "", "model", false)) {
        if (m->is_object()) e.model = *m;
        else if (!m->is_null()) r.error("/model", std::string("expected a model object {\"effects\": [...]}, found ") +
                                                      m->type_name());
    }
    if (const Json* ef = r.member(j, "", "effects", false)) {
        if (!ef->is_array()) {
            r.error("/effects", std::string("expected a list of effect labels, found ") + ef->type_name());
        } else {
            for (size_t i = 0; i < ef->size(); ++i) {
                if ((*ef)[i].is_string()) e.effects.push_back((*ef)[i].get<std::string>());
                else r.error("/effects/" + std::to_string(i), "expected an effect label (a string)");
            }
        }
    }
    if (const Json* m = r.member(j, "", "metrics", true)) {
        if (!m->is_object()) {
            r.error("/metrics", std::string("expected an object of metrics {\"rms_position_m\": ...}, found ") +
                                    m->type_name());
        } else {
            for (const MetricField& f : kMetricFields) {
                if (auto v = r.number(*m, "/metrics", f.key, false)) {
                    if (*v < 0) r.error(std::string("/metrics/") + f.key, "an error size cannot be negative");
                    else e.metrics.*f.member = *v;
                }
            }
            if (auto v = r.number(*m, "/metrics", "samples", false)) {
                if (*v < 0 || *v != std::floor(*v) || *v > 1e15)
                    r.error("/metrics/samples", "expected a whole number of samples, 0 or more");
                else e.metrics.samples = int64_t(*v);
            }
            for (auto it = m->begin(); it != m->end(); ++it) {
                const bool named = it.key() == "samples" ||
                                   std::any_of(std::begin(kMetricFields), std::end(kMetricFields),
                                               [&](const MetricField& f) { return it.key() == f.key; });
                if (!named) e.metrics.extra[it.key()] = *it;
            }
        }
    }
    if (j.is_object())
        for (auto it = j.begin(); it != j.end(); ++it)
            if (std::none_of(std::begin(kEntryKeys), std::end(kEntryKeys), [&](const char* k) { return it.key() == k; }))
                e.extra[it.key()] = *it;
    return e;
}

}  // namespace

std::string now_utc_iso8601() {
    const std::time_t t = std::time(nullptr);
    std::tm tm{};
    gmtime_r(&t, &tm);
    char buf[32];
    std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
    return buf;
}

Json history_entry_to_json(const HistoryEntry& e) {
    Json j = e.extra.is_object() ? e.extra : Json::object();
    j["format"] = kHistoryFormat;
    j["time_utc"] = e.time_utc;
    j["verb"] = e.verb;
    j["label"] = e.label;
    Json in = Json::object();
    if (!e.inputs.scenario.empty()) in["scenario"] = e.inputs.scenario;
    if (!e.inputs.campaign.empty()) in["campaign"] = e.inputs.campaign;
    if (!e.inputs.telemetry.empty()) in["telemetry"] = e.inputs.telemetry;
    if (!e.inputs.model.empty()) in["model"] = e.inputs.model;
    j["inputs"] = in;
    j["model"] = e.model.is_object() ? e.model : Json::object();
    j["effects"] = e.effects;
    Json m = e.metrics.extra.is_object() ? e.metrics.extra : Json::object();
    for (const MetricField& f : kMetricFields)
        if (const auto& v = e.metrics.*f.member; v && std::isfinite(*v)) m[f.key] = *v;
    if (e.metrics.samples) m["samples"] = *e.metrics.samples;
    j["metrics"] = m;
    return j;
}

std::string check_history_entry(const HistoryEntry& e) {
    if (e.verb.empty()) return "the history entry has no verb (\"compare\" or \"fit\")";
    if (!e.time_utc.empty() && !is_iso8601(e.time_utc))
        return "the history entry's time \"" + e.time_utc + "\" is not ISO 8601 (e.g. 2025-03-01T14:02:11Z)";
    for (const MetricField& f : kMetricFields)
        if (const auto& v = e.metrics.*f.member; v && !std::isfinite(*v))
            return std::string("metric ") + f.key + " is not finite (" + std::to_string(*v) +
                   "); the entry is not recorded";
    if (e.metrics.samples && *e.metrics.samples < 0) return "metric samples is negative";
    if (auto at = non_finite_at(e.metrics.extra, "/metrics")) return "a metric is not finite at " + *at;
    if (auto at = non_finite_at(e.model, "/model")) return "the model holds a number that is not finite at " + *at;
    if (auto at = non_finite_at(e.extra, "")) return "the entry holds a number that is not finite at " + *at;
    return "";
}

std::string append_history(const std::string& path, const HistoryEntry& entry) {
    HistoryEntry e = entry;
    if (e.time_utc.empty()) e.time_utc = now_utc_iso8601();
    if (std::string why = check_history_entry(e); !why.empty()) return path + ": " + why;
    // "format" first, so that `head` shows what the file is; invalid UTF-8 in
    // a label or path is replaced rather than refused.
    Json j = history_entry_to_json(e);
    j.erase("format");
    const std::string body = j.dump(-1, ' ', false, Json::error_handler_t::replace);
    std::string line = std::string("{\"format\":\"") + kHistoryFormat + "\"" + (body.size() > 2 ? "," : "") +
                       body.substr(1) + "\n";
    if (line.size() > kMaxHistoryLineBytes)
        return path + ": the history entry is " + std::to_string(line.size()) + " bytes; at most " +
               std::to_string(kMaxHistoryLineBytes) + " are accepted";
    const int fd = ::open(path.c_str(), O_RDWR | O_APPEND | O_CREAT | O_CLOEXEC, 0644);
    if (fd < 0) return path + ": cannot open the history file for appending: " + std::strerror(errno);
    struct stat st {};
    if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
        ::close(fd);
        return path + ": not a regular file";
    }
    if (size_t(st.st_size) + line.size() > kMaxHistoryBytes) {
        ::close(fd);
        return path + ": the history file would exceed " + std::to_string(kMaxHistoryBytes >> 20) +
               " MiB; start a new one";
    }
    char last = '\n';
    if (st.st_size > 0 && ::pread(fd, &last, 1, st.st_size - 1) != 1) last = '\n';
    if (last != '\n') line.insert(0, "\n");  // the previous append was cut short: keep this entry whole
    size_t done = 0;
    while (done < line.size()) {
        const ssize_t n = ::write(fd, line.data() + done, line.size() - done);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) {
            const std::string why = std::strerror(errno);
            ::close(fd);
            return path + ": appending to the history failed: " + why;
        }
        done += size_t(n);
    }
    if (::close(fd) != 0) return path + ": appending to the history failed: " + std::strerror(errno);
    return "";
}

Loaded<History> parse_history_text(const std::string& text, const std::string& file) {
    Loaded<History> out;
    if (text.size() > kMaxHistoryBytes) {
        out.errors.push_back({file, 0, 0, "",
                              "the history file has " + std::to_string(text.size()) + " bytes; at most " +
                                  std::to_string(kMaxHistoryBytes) + " are accepted (start a new one)"});
        return out;
    }
    if (size_t(std::count(text.begin(), text.end(), '\n')) > kMaxHistoryEntries + 1000) {
        out.errors.push_back({file, 0, 0, "",
                              "the history file has more than " + std::to_string(kMaxHistoryEntries) +
                                  " lines; at most that many entries are accepted (start a new one)"});
        return out;
    }
    History h;
    h.file = file;
    size_t more = 0;  // errors not listed
    auto add_errors = [&](std::vector<Diagnostic>& errs) {
        for (Diagnostic& d : errs) {
            if (out.errors.size() < kMaxListedErrors) out.errors.push_back(std::move(d));
            else ++more;
        }
    };
    const size_t start = text.compare(0, 3, "\xEF\xBB\xBF") == 0 ? 3 : 0;
    // A whole JSON document over several lines is another kind of file (a
    // model, a scenario), not a history cut short at every line.
    const size_t b0 = text.find_first_not_of(" \t\r\n", start);
    if (const size_t nl = b0 == std::string::npos ? b0 : text.find('\n', b0);
        nl != std::string::npos && text.find_first_not_of(" \t\r\n", nl) != std::string::npos) {
        const Json whole = Json::parse(text.substr(start), nullptr, false);
        const Json first = Json::parse(text.substr(b0, nl - b0), nullptr, false);
        if (whole.is_object() && first.is_discarded() && !(whole.contains("format") && whole["format"] == kHistoryFormat)) {
            const char* kind = whole.contains("effects")    ? " (it looks like a model file)"
                               : whole.contains("terrain")  ? " (it looks like a scenario)"
                               : whole.contains("drives")   ? " (it looks like a campaign)"
                                                            : "";
            out.errors.push_back({file, 0, 0, "",
                                  std::string("this is one JSON document, not a history") + kind +
                                      ": a history is JSON Lines, one traverse-history/1 entry a line, as compare and "
                                      "fit write it (history.jsonl beside their output)"});
            return out;
        }
    }
    int line_no = 0;
    for (size_t at = start; at < text.size();) {
        const size_t nl = text.find('\n', at);
        const size_t end = nl == std::string::npos ? text.size() : nl;
        std::string line = text.substr(at, end - at);
        at = nl == std::string::npos ? text.size() : nl + 1;
        ++line_no;
        if (!line.empty() && line.back() == '\r') line.pop_back();
        if (line.find_first_not_of(" \t") == std::string::npos) continue;
        if (line.size() > kMaxHistoryLineBytes) {
            std::vector<Diagnostic> e{{file, line_no, 0, "",
                                       "the entry is " + std::to_string(line.size()) + " bytes; at most " +
                                           std::to_string(kMaxHistoryLineBytes) + " are accepted"}};
            add_errors(e);
            continue;
        }
        if (h.entries.size() >= kMaxHistoryEntries) {
            out.errors.push_back({file, line_no, 0, "",
                                  "more than " + std::to_string(kMaxHistoryEntries) +
                                      " entries; start a new history file"});
            break;
        }
        Loaded<Json> j = parse_json_text(line, file);
        if (!j.ok()) {
            Diagnostic d = j.errors.front();
            const bool last = text.find_first_not_of(" \t\r\n", at) == std::string::npos;
            if (cut_short(line, d)) {
                out.warnings.push_back({file, line_no, 0, "",
                                        std::string("entry cut short (an append interrupted by a crash?); skipped") +
                                            (last ? "" : " (later entries were appended after it)")});
                continue;
            }
            d.line = line_no;  // the error's column is within this line
            d.message += " (each line of a history file is one JSON object)";
            std::vector<Diagnostic> e{d};
            add_errors(e);
            continue;
        }
        std::vector<Diagnostic> errs, warns;
        if (!j.value->is_object()) {
            errs.push_back({file, 0, 0, "/", std::string("expected a history entry (a JSON object), found ") +
                                                 j.value->type_name()});
        } else {
            HistoryEntry e = entry_from_json(*j.value, file, line_no, errs, warns);
            if (errs.empty()) h.entries.push_back(std::move(e));
        }
        for (auto* v : {&errs, &warns}) {
            locate_json_paths(line, *v);
            for (Diagnostic& d : *v) d.line = line_no;
        }
        add_errors(errs);
        for (Diagnostic& d : warns) out.warnings.push_back(std::move(d));
    }
    if (more > 0) out.errors.push_back({file, 0, 0, "", "and " + std::to_string(more) + " more errors"});
    if (out.warnings.size() > kMaxListedErrors) {
        const size_t extra = out.warnings.size() - kMaxListedErrors;
        out.warnings.resize(kMaxListedErrors);
        out.warnings.push_back({file, 0, 0, "", "and " + std::to_string(extra) + " more warnings"});
    }
    if (out.errors.empty()) out.value = std::move(h);
    return out;
}

Loaded<History> load_history(const std::string& path) {
    Loaded<std::string> text = read_text_file(path, kMaxHistoryBytes);
    if (!text.ok()) {
        Loaded<History> out;
        out.errors = text.errors;
        return out;
    }
    return parse_history_text(*text.value, path);
}

}  // namespace traverse
