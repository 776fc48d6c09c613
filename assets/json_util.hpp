// Reading JSON input files with errors that point at the place: a parse error
// gives file:line:col, a wrong field gives its JSON path and what was expected.
#pragma once

#include "assets/diagnostics.hpp"
#include "sim/types.hpp"

#include <nlohmann/json.hpp>

#include <optional>
#include <string>

namespace traverse {

using Json = nlohmann::json;

// Levenshtein distance, for "did you mean" suggestions.
size_t edit_distance(const std::string& a, const std::string& b);
// s in ASCII lower case (names and extensions compared without case).
std::string ascii_lower(std::string s);

// 1-based line and column of a byte offset in text.
void line_col(const std::string& text, size_t byte, int& line, int& col);

// Reads and parses a JSON file (at most max_bytes).
Loaded<Json> read_json_file(const std::string& path, size_t max_bytes = 64u << 20);
// Parses JSON text; `file` names it in diagnostics.
Loaded<Json> parse_json_text(const std::string& text, const std::string& file);

// Typed field access that records what was wrong, with the JSON path.
class JsonReader {
public:
    JsonReader(std::string file, std::vector<Diagnostic>& errors) : file_(std::move(file)), errors_(errors) {}

    void error(const std::string& path, const std::string& message);
    const Json* member(const Json& obj, const std::string& path, const char* key, bool required);
    std::optional<double> number(const Json& obj, const std::string& path, const char* key, bool required);
    std::optional<std::string> string(const Json& obj, const std::string& path, const char* key, bool required);
    std::optional<Vec3> vec3(const Json& obj, const std::string& path, const char* key, bool required);
    std::optional<Vec2> vec2(const Json& obj, const std::string& path, const char* key, bool required);
    const std::string& file() const { return file_; }

private:
    std::string file_;
    std::vector<Diagnostic>& errors_;
};

// Other tools may add fields (formats.md), so an unknown key is a warning,
// naming the nearest known key when it looks like a typo.
void warn_unknown_keys(const Json& obj, const std::string& path, std::initializer_list<const char*> known,
                       const std::string& file, std::vector<Diagnostic>& warnings);

// Directory of a file path (for resolving relative paths), with trailing '/', or "".
std::string directory_of(const std::string& path);
// `rel` resolved against `dir` unless absolute.
std::string resolve_path(const std::string& dir, const std::string& rel);

}  // namespace traverse
