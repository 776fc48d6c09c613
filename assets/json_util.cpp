#include "assets/json_util.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <unordered_map>
#include <sstream>

namespace traverse {

std::string ascii_lower(std::string s) {
    for (char& c : s) c = char(std::tolower(static_cast<unsigned char>(c)));
    return s;
}

size_t edit_distance(const std::string& a, const std::string& b) {
    std::vector<size_t> prev(b.size() + 1), cur(b.size() + 1);
    for (size_t j = 0; j <= b.size(); ++j) prev[j] = j;
    for (size_t i = 1; i <= a.size(); ++i) {
        cur[0] = i;
        for (size_t j = 1; j <= b.size(); ++j)
            cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (a[i - 1] == b[j - 1] ? 0 : 1)});
        std::swap(prev, cur);
    }
    return prev[b.size()];
}

void line_col(const std::string& text, size_t byte, int& line, int& col) {
    line = 1;
    col = 1;
    for (size_t i = 0; i < byte && i < text.size(); ++i) {
        if (text[i] == '\n') {
            ++line;
            col = 1;
        } else {
            ++col;
        }
    }
}

namespace {

// The place of a duplicate key: the `nth` (0-based) occurrence of "key"
// followed by a colon in the text. The key's escapes are not undone, so a
// key written with escapes may not be found (then no line is given).
size_t find_key_occurrence(const std::string& text, const std::string& key, int nth) {
    const std::string quoted = Json(key).dump();
    size_t at = 0;
    for (int seen = 0;; ++at) {
        at = text.find(quoted, at);
        if (at == std::string::npos) return at;
        size_t k = at + quoted.size();
        while (k < text.size() && std::isspace(static_cast<unsigned char>(text[k]))) ++k;
        if (k < text.size() && text[k] == ':' && seen++ == nth) return at;
    }
}

// How often "key" followed by a colon occurs in the text, in one pass.
int count_key_occurrences(const std::string& text, const std::string& key) {
    const std::string quoted = Json(key).dump();
    int n = 0;
    for (size_t at = text.find(quoted); at != std::string::npos; at = text.find(quoted, at + 1)) {
        size_t k = at + quoted.size();
        while (k < text.size() && std::isspace(static_cast<unsigned char>(text[k]))) ++k;
        n += k < text.size() && text[k] == ':';
    }
    return n;
}

// Tracks the keys of every open object while nlohmann parses: JSON keeps
// only the last of two equal keys, so a duplicate would silently drop the
// first value (a field set twice by hand, or by a tool that appends).
struct DuplicateKeys {
    struct Frame {
        bool object = false;
        std::unordered_map<std::string, int> keys;  // each key with its occurrence number in the text
        size_t index = 0;  // arrays: the next element's index
    };
    std::vector<Frame> frames;
    std::vector<std::string> path;  // one entry per open frame: the key or index it sits at
    std::optional<std::pair<std::string, std::string>> found;  // (path of the object, key)
    std::unordered_map<std::string, int> key_count;  // how often each key was seen so far (to find the place)
    int occurrence = 0, first_occurrence = 0;

    std::string object_path() const {
        std::string p;
        for (size_t i = 0; i + 1 < path.size(); ++i) p += "/" + path[i];  // the enclosing frames' places
        return p.empty() ? "/" : p;
    }
    void element_starts() {
        if (frames.empty() || frames.back().object) return;
        path.back() = std::to_string(frames.back().index++);
    }
    bool operator()(int, Json::parse_event_t event, Json& parsed) {
        using E = Json::parse_event_t;
        switch (event) {
        case E::object_start:
        case E::array_start:
            element_starts();
            frames.push_back({event == E::object_start, {}, 0});
            path.push_back("");
            break;
        case E::object_end:
        case E::array_end:
            if (!frames.empty()) {
                frames.pop_back();
                path.pop_back();
            }
            break;
        case E::key: {
            const std::string key = parsed.get<std::string>();
            const int before = key_count[key]++;
            if (!frames.empty()) {
                auto& keys = frames.back().keys;
                const auto same = keys.find(key);
                if (!found && same != keys.end()) {
                    found = {object_path(), key};
                    occurrence = before;
                    first_occurrence = same->second;
                }
                keys.emplace(key, before);
                path.back() = key;
            }
            break;
        }
        case E::value:
            element_starts();
            break;
        }
        return true;
    }
};

}  // namespace

Loaded<Json> parse_json_text(const std::string& text, const std::string& file) {
    Loaded<Json> out;
    try {
        DuplicateKeys dup;
        out.value = Json::parse(text, [&dup](int depth, Json::parse_event_t event, Json& parsed) {
            return dup(depth, event, parsed);
        });
        if (dup.found) {
            Diagnostic d;
            d.file = file;
            // Lines only where the text spells the key as often as the parser
            // read it (a key written with \u escapes is not found as typed).
            const int spelled = count_key_occurrences(text, dup.found->second);
            const bool placeable = spelled == dup.key_count[dup.found->second];
            const size_t at = placeable ? find_key_occurrence(text, dup.found->second, dup.occurrence) : std::string::npos;
            if (at != std::string::npos) line_col(text, at, d.line, d.column);
            d.where = dup.found->first;
            const size_t first =
                placeable ? find_key_occurrence(text, dup.found->second, dup.first_occurrence) : std::string::npos;
            int first_line = 0, first_col = 0;
            if (first != std::string::npos) line_col(text, first, first_line, first_col);
            d.message = "the key \"" + dup.found->second + "\" appears twice in this object" +
                        (first_line > 0 ? " (first at line " + std::to_string(first_line) + ")" : std::string()) +
                        "; JSON keeps only the last value, so the first would be lost: remove one of them";
            out.errors.push_back(d);
            out.value = Json();
        }
    } catch (const Json::parse_error& e) {
        Diagnostic d;
        d.file = file;
        line_col(text, e.byte > 0 ? e.byte - 1 : 0, d.line, d.column);
        std::string what = e.what();
        const size_t p = what.find("syntax error");
        d.message = "invalid JSON: " + (p == std::string::npos ? what : what.substr(p));
        out.errors.push_back(d);
    } catch (const Json::out_of_range& e) {
        // A number too large for a double (1e999): nlohmann names the token,
        // not its place, so find the token to point at it.
        Diagnostic d;
        d.file = file;
        const std::string what = e.what();
        const size_t a = what.find("parsing '"), b = what.rfind('\'');
        std::string token;
        if (a != std::string::npos && b != std::string::npos && b > a + 9) token = what.substr(a + 9, b - a - 9);
        const size_t at = token.empty() ? std::string::npos : text.find(token);
        if (at != std::string::npos) line_col(text, at, d.line, d.column);
        d.message = "number overflow: " + (token.empty() ? std::string("a number") : token) +
                    " is too large for a double; a finite number is expected";
        out.errors.push_back(d);
    } catch (const std::exception& e) {
        out.errors.push_back({file, 0, 0, "", std::string("invalid JSON: ") + e.what()});
    }
    return out;
}

Loaded<Json> read_json_file(const std::string& path, size_t max_bytes) {
    Loaded<Json> out;
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec)) {
        out.errors.push_back({path, 0, 0, "", "file not found (or not a regular file)"});
        return out;
    }
    const auto size = std::filesystem::file_size(path, ec);
    if (ec) {
        out.errors.push_back({path, 0, 0, "", "cannot read the file's size: " + ec.message()});
        return out;
    }
    if (size > max_bytes) {
        out.errors.push_back({path, 0, 0, "",
                              "file is too large for a JSON input (" + std::to_string(size) + " bytes, limit " +
                                  std::to_string(max_bytes) + ")"});
        return out;
    }
    std::ifstream in(path, std::ios::binary);
    std::stringstream ss;
    if (size > 0) ss << in.rdbuf();
    if (!in) {
        out.errors.push_back({path, 0, 0, "", "cannot be read (check its permissions)"});
        return out;
    }
    return parse_json_text(ss.str(), path);
}

void JsonReader::error(const std::string& path, const std::string& message) {
    errors_.push_back({file_, 0, 0, path.empty() ? "/" : path, message});
}

const Json* JsonReader::member(const Json& obj, const std::string& path, const char* key, bool required) {
    if (!obj.is_object()) {
        error(path, "expected a JSON object");
        return nullptr;
    }
    auto it = obj.find(key);
    if (it == obj.end()) {
        if (required) error(path + "/" + key, std::string("missing required field \"") + key + "\"");
        return nullptr;
    }
    return &*it;
}

std::optional<double> JsonReader::number(const Json& obj, const std::string& path, const char* key, bool required) {
    const Json* v = member(obj, path, key, required);
    if (!v) return std::nullopt;
    if (!v->is_number()) {
        error(path + "/" + key, "expected a number, found " + std::string(v->type_name()));
        return std::nullopt;
    }
    const double d = v->get<double>();
    if (!std::isfinite(d)) {
        error(path + "/" + key, "expected a finite number");
        return std::nullopt;
    }
    return d;
}

std::optional<std::string> JsonReader::string(const Json& obj, const std::string& path, const char* key,
                                              bool required) {
    const Json* v = member(obj, path, key, required);
    if (!v) return std::nullopt;
    if (!v->is_string()) {
        error(path + "/" + key, "expected a string, found " + std::string(v->type_name()));
        return std::nullopt;
    }
    return v->get<std::string>();
}

std::optional<Vec3> JsonReader::vec3(const Json& obj, const std::string& path, const char* key, bool required) {
    const Json* v = member(obj, path, key, required);
    if (!v) return std::nullopt;
    if (!v->is_array() || v->size() != 3 || !(*v)[0].is_number() || !(*v)[1].is_number() || !(*v)[2].is_number()) {
        error(path + "/" + key, "expected an array of three numbers [x, y, z]");
        return std::nullopt;
    }
    Vec3 out((*v)[0].get<double>(), (*v)[1].get<double>(), (*v)[2].get<double>());
    if (!out.allFinite()) {
        error(path + "/" + key, "expected finite numbers");
        return std::nullopt;
    }
    return out;
}

std::optional<Vec2> JsonReader::vec2(const Json& obj, const std::string& path, const char* key, bool required) {
    const Json* v = member(obj, path, key, required);
    if (!v) return std::nullopt;
    if (!v->is_array() || v->size() != 2 || !(*v)[0].is_number() || !(*v)[1].is_number()) {
        error(path + "/" + key, "expected an array of two numbers");
        return std::nullopt;
    }
    Vec2 out((*v)[0].get<double>(), (*v)[1].get<double>());
    if (!out.allFinite()) {
        error(path + "/" + key, "expected finite numbers");
        return std::nullopt;
    }
    return out;
}

std::string directory_of(const std::string& path) {
    const std::filesystem::path p(path);
    const auto parent = p.parent_path();
    return parent.empty() ? std::string() : parent.string() + "/";
}

std::string resolve_path(const std::string& dir, const std::string& rel) {
    if (rel.empty() || std::filesystem::path(rel).is_absolute()) return rel;
    return dir + rel;
}

// Other tools may add fields (formats.md), so an unknown key is a warning, with
// the nearest known key when it looks like a typo.
void warn_unknown_keys(const Json& obj, const std::string& path, std::initializer_list<const char*> known,
                       const std::string& file, std::vector<Diagnostic>& warnings) {
    for (auto it = obj.begin(); it != obj.end(); ++it) {
        const std::string& key = it.key();
        if (std::any_of(known.begin(), known.end(), [&](const char* k) { return key == k; })) continue;
        std::string best;
        size_t best_d = 3;
        for (const char* k : known) {
            const size_t d = edit_distance(key, k);
            if (d < best_d || (std::string(k).find(key.substr(0, 4)) == 0 && best.empty() && key.size() >= 4)) {
                best_d = std::min(d, best_d);
                best = k;
            }
        }
        warnings.push_back({file, 0, 0, path + "/" + key,
                            "unknown key ignored" + (best.empty() ? std::string() : "; did you mean \"" + best + "\"?")});
    }
}

}  // namespace traverse
