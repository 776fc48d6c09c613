#include "assets/campaign_io.hpp"

#include "assets/trajectory_io.hpp"

#include <filesystem>
#include <map>
#include <utility>

namespace traverse {

namespace fs = std::filesystem;

// ------------------------------------------------------ JSON path -> place ----

namespace {

constexpr size_t npos = std::string::npos;

size_t skip_ws(const std::string& t, size_t i) {
    while (i < t.size() && (t[i] == ' ' || t[i] == '\t' || t[i] == '\n' || t[i] == '\r')) ++i;
    return i;
}

// `i` at an opening quote: the index after the closing one, the decoded
// string in `out` (a \u escape beyond ASCII decodes to '?': good enough to
// match keys, which only needs to find the place). npos when unterminated.
size_t scan_string(const std::string& t, size_t i, std::string* out) {
    for (++i; i < t.size(); ++i) {
        const char c = t[i];
        if (c == '"') return i + 1;
        if (c != '\\') {
            if (out) out->push_back(c);
            continue;
        }
        if (++i >= t.size()) return npos;
        char d = t[i];
        switch (d) {
            case 'b': d = '\b'; break;
            case 'f': d = '\f'; break;
            case 'n': d = '\n'; break;
            case 'r': d = '\r'; break;
            case 't': d = '\t'; break;
            case 'u': {
                if (i + 4 >= t.size()) return npos;
                const unsigned long cp = std::strtoul(t.substr(i + 1, 4).c_str(), nullptr, 16);
                d = cp < 0x80 ? char(cp) : '?';
                i += 4;
                break;
            }
            default: break;  // \" \\ \/
        }
        if (out) out->push_back(d);
    }
    return npos;
}

// `i` at the start of a value: the index after it (nesting walked without
// recursion, so deep input cannot overflow the stack). npos when malformed.
size_t skip_value(const std::string& t, size_t i) {
    if (i >= t.size()) return npos;
    if (t[i] == '"') return scan_string(t, i, nullptr);
    if (t[i] == '{' || t[i] == '[') {
        size_t depth = 0;
        while (i < t.size()) {
            const char c = t[i];
            if (c == '"') {
                i = scan_string(t, i, nullptr);
                if (i == npos) return npos;
                continue;
            }
            if (c == '{' || c == '[') ++depth;
            if ((c == '}' || c == ']') && --depth == 0) return i + 1;
            ++i;
        }
        return npos;
    }
    while (i < t.size() && std::string_view(",]} \t\r\n").find(t[i]) == std::string_view::npos) ++i;
    return i;
}

std::vector<std::string> pointer_tokens(const std::string& pointer) {
    std::vector<std::string> out;
    size_t i = 0;
    while (i < pointer.size()) {
        if (pointer[i] != '/') break;
        const size_t j = pointer.find('/', i + 1);
        std::string tok = pointer.substr(i + 1, j == npos ? npos : j - i - 1);
        for (size_t k = 0; (k = tok.find('~', k)) != npos; ++k)  // RFC 6901: ~1 is '/', ~0 is '~'
            if (k + 1 < tok.size()) tok.replace(k, 2, tok[k + 1] == '1' ? "/" : "~");
        out.push_back(std::move(tok));
        i = j == npos ? pointer.size() : j;
    }
    return out;
}

}  // namespace

size_t json_pointer_offset(const std::string& text, const std::string& pointer) {
    size_t i = skip_ws(text, text.compare(0, 3, "\xEF\xBB\xBF") == 0 ? 3 : 0);
    if (i >= text.size()) return npos;
    for (const std::string& tok : pointer_tokens(pointer)) {
        const size_t here = i;
        size_t found = npos;
        if (text[i] == '{') {
            i = skip_ws(text, i + 1);
            while (i < text.size() && text[i] == '"') {
                std::string key;
                i = scan_string(text, i, &key);
                if (i == npos) return here;
                i = skip_ws(text, i);
                if (i >= text.size() || text[i] != ':') return here;
                i = skip_ws(text, i + 1);
                if (key == tok) {
                    found = i;
                    break;
                }
                i = skip_value(text, i);
                if (i == npos) return here;
                i = skip_ws(text, i);
                if (i >= text.size() || text[i] != ',') break;
                i = skip_ws(text, i + 1);
            }
        } else if (text[i] == '[') {
            if (tok.empty() || tok.size() > 9 || tok.find_first_not_of("0123456789") != npos) return here;
            const long want = std::stol(tok);
            i = skip_ws(text, i + 1);
            for (long k = 0; i < text.size() && text[i] != ']'; ++k) {
                if (k == want) {
                    found = i;
                    break;
                }
                i = skip_value(text, i);
                if (i == npos) return here;
                i = skip_ws(text, i);
                if (i >= text.size() || text[i] != ',') break;
                i = skip_ws(text, i + 1);
            }
        }
        if (found == npos || found >= text.size()) return here;
        i = found;
    }
    return i;
}

void locate_json_paths(const std::string& text, std::vector<Diagnostic>& diagnostics) {
    for (Diagnostic& d : diagnostics) {
        if (d.where.empty() || d.line > 0) continue;
        const size_t at = json_pointer_offset(text, d.where == "/" ? "" : d.where);
        if (at != npos) line_col(text, at, d.line, d.column);
    }
}

// ---------------------------------------------------------------- reading ----

namespace {

// Errors of one class beyond this many are counted, not listed.
constexpr size_t kMaxListed = 20;

std::string normal_key(const std::string& path) {
    std::error_code ec;
    const fs::path abs = fs::absolute(path, ec);
    return (ec ? fs::path(path) : abs).lexically_normal().string();
}

// A drive's default name: scenarios live one a folder, so the folder's name,
// unless the file has a name of its own ("sol-100.json" -> "sol-100").
std::string default_drive_name(const std::string& scenario_path) {
    const fs::path p = fs::path(normal_key(scenario_path));
    if (p.stem() != "scenario") return p.stem().string();
    const std::string folder = p.parent_path().filename().string();
    return folder.empty() ? p.stem().string() : folder;
}

}  // namespace

Loaded<Campaign> parse_campaign_text(const std::string& text, const std::string& file, const std::string& base_dir) {
    Loaded<Campaign> out;
    if (text.size() > kMaxCampaignBytes) {
        out.errors.push_back({file, 0, 0, "",
                              "the campaign file has " + std::to_string(text.size()) + " bytes; at most " +
                                  std::to_string(kMaxCampaignBytes) + " are accepted"});
        return out;
    }
    Loaded<Json> j = parse_json_text(text, file);
    if (!j.ok()) {
        out.errors = j.errors;
        return out;
    }
    const Json& root = *j.value;
    JsonReader r(file, out.errors);
    Campaign c;
    c.file = file;
    c.name = file.empty() ? std::string("campaign") : fs::path(file).stem().string();
    if (!root.is_object()) {
        r.error("", std::string("a campaign must be a JSON object {\"drives\": [...]}, found ") + root.type_name());
        locate_json_paths(text, out.errors);
        return out;
    }
    warn_unknown_keys(root, "", {"drives", "name", "description"}, file, out.warnings);
    if (auto v = r.string(root, "", "name", false)) c.name = *v;
    const Json* drives = r.member(root, "", "drives", true);
    if (drives && !drives->is_array()) {
        r.error("/drives", std::string("expected an array of drives [{\"scenario\": ..., \"telemetry\": ...}], found ") +
                               drives->type_name());
        drives = nullptr;
    } else if (drives && drives->empty()) {
        r.error("/drives", "the campaign has no drives (at least one {\"scenario\", \"telemetry\"} is needed)");
        drives = nullptr;
    } else if (drives && drives->size() > kMaxCampaignDrives) {
        r.error("/drives", "the campaign has " + std::to_string(drives->size()) + " drives; at most " +
                               std::to_string(kMaxCampaignDrives) + " are accepted (split it)");
        drives = nullptr;
    }
    const std::string dir = base_dir.empty() || base_dir.back() == '/' ? base_dir : base_dir + "/";
    size_t missing = 0;
    std::map<std::pair<std::string, std::string>, size_t> seen;  // (scenario, telemetry) -> first drive
    std::map<std::string, size_t> names;                          // name -> drives using it
    for (size_t i = 0; drives && i < drives->size(); ++i) {
        const Json& d = (*drives)[i];
        const std::string path = "/drives/" + std::to_string(i);
        if (!d.is_object()) {
            r.error(path, std::string("expected a drive {\"scenario\": ..., \"telemetry\": ...}, found ") +
                              d.type_name());
            continue;
        }
        warn_unknown_keys(d, path, {"scenario", "telemetry", "name", "frame"}, file, out.warnings);
        CampaignDrive cd;
        bool ok = true;
        for (const char* key : {"scenario", "telemetry"}) {
            std::optional<std::string> rel = r.string(d, path, key, true);
            if (rel && rel->empty()) {
                r.error(path + "/" + key, std::string("expected the path of a ") + key + " file, found \"\"");
                rel.reset();
            }
            if (!rel) {
                ok = false;
                continue;
            }
            const std::string resolved = resolve_path(dir, *rel);
            std::error_code ec;
            if (!fs::is_regular_file(resolved, ec)) {
                ok = false;
                if (++missing <= kMaxListed)
                    r.error(path + "/" + key, std::string(key) + " file not found: \"" + *rel + "\"" +
                                                  (resolved != *rel ? " (looked for " + resolved + ")" : ""));
            }
            (std::string(key) == "scenario" ? cd.scenario_path : cd.telemetry_path) = resolved;
        }
        if (auto f = r.string(d, path, "frame", false)) {
            if (*f == "site" || *f == "mer") {
                cd.frame = *f == "mer" ? FrameConvention::Mer : FrameConvention::Site;
                cd.frame_from_file = true;
            } else {
                r.error(path + "/frame", "expected \"site\" (x east, y north, z up) or \"mer\" (x north, y east, "
                                         "z down), found \"" + *f + "\"");
                ok = false;
            }
        }
        const std::optional<std::string> given = r.string(d, path, "name", false);
        if (!ok || cd.scenario_path.empty() || cd.telemetry_path.empty()) continue;
        const auto key = std::make_pair(normal_key(cd.scenario_path), normal_key(cd.telemetry_path));
        if (auto it = seen.find(key); it != seen.end()) {
            out.warnings.push_back({file, 0, 0, path,
                                    "the same scenario and telemetry as drive " + std::to_string(it->second) +
                                        " (/drives/" + std::to_string(it->second) +
                                        "): it will count twice in a fit"});
        } else {
            seen.emplace(key, i);
        }
        if (given) {
            cd.name = *given;
            if (names[cd.name]++ > 0)
                out.warnings.push_back({file, 0, 0, path + "/name",
                                        "another drive is also named \"" + cd.name + "\"; reports will not tell them apart"});
        } else {
            // Two drives over one scenario (two sols' telemetry) get distinct default names.
            const std::string base = default_drive_name(cd.scenario_path);
            cd.name = base;
            for (int k = 2; names.count(cd.name); ++k) cd.name = base + "-" + std::to_string(k);
            ++names[cd.name];
        }
        c.drives.push_back(std::move(cd));
    }
    if (missing > kMaxListed)
        out.errors.push_back({file, 0, 0, "",
                              "and " + std::to_string(missing - kMaxListed) + " more files not found"});
    if (out.warnings.size() > kMaxListed) {  // one per drive can be thousands
        const size_t more = out.warnings.size() - kMaxListed;
        out.warnings.resize(kMaxListed);
        out.warnings.push_back({file, 0, 0, "", "and " + std::to_string(more) + " more warnings"});
    }
    locate_json_paths(text, out.errors);
    locate_json_paths(text, out.warnings);
    if (out.errors.empty()) out.value = std::move(c);
    return out;
}

Loaded<Campaign> load_campaign(const std::string& path) {
    Loaded<std::string> text = read_text_file(path, kMaxCampaignBytes);
    if (!text.ok()) {
        Loaded<Campaign> out;
        out.errors = text.errors;
        return out;
    }
    return parse_campaign_text(*text.value, path, directory_of(path));
}

// ---------------------------------------------------------------- writing ----

Json campaign_to_json(const Campaign& c, const std::string& base_dir) {
    std::error_code ec;
    const fs::path base = fs::path(normal_key(base_dir.empty() ? std::string(".") : base_dir));
    auto relative = [&](const std::string& p) {
        const fs::path abs = fs::path(normal_key(p));
        const fs::path rel = abs.lexically_relative(base);
        return rel.empty() ? abs.string() : rel.string();
    };
    Json drives = Json::array();
    for (const CampaignDrive& d : c.drives) {
        Json j;
        j["name"] = d.name;
        j["scenario"] = relative(d.scenario_path);
        j["telemetry"] = relative(d.telemetry_path);
        if (d.frame_from_file) j["frame"] = d.frame == FrameConvention::Mer ? "mer" : "site";
        drives.push_back(std::move(j));
    }
    Json j;
    if (!c.name.empty()) j["name"] = c.name;
    j["drives"] = std::move(drives);
    return j;
}

std::string write_campaign(const std::string& path, const Campaign& c) {
    // A name or path built in memory may not be UTF-8: replaced, not thrown.
    const Json j = campaign_to_json(c, directory_of(path));
    return write_text_file(path, j.dump(2, ' ', false, Json::error_handler_t::replace) + "\n");
}

}  // namespace traverse
