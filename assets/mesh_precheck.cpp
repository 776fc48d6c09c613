// Pre-checks of the mesh formats whose assimp 5.2 readers trust their own
// headers (mesh_precheck.hpp). Plain text scans, no assimp.
#include "assets/mesh_precheck.hpp"

#include "assets/json_util.hpp"
#include "assets/terrain_detail.hpp"

#include <algorithm>
#include <cctype>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <optional>
#include <sstream>
#include <utility>
#include <vector>

namespace traverse {

namespace {

namespace fs = std::filesystem;
using terrain_detail::ends_with;
using terrain_detail::with_commas;

// Counts whitespace-separated tokens (or non-empty, non-comment lines) after
// offset, stopping once `needed` is reached.
uint64_t count_tokens(std::istream& in, uint64_t needed, bool lines, bool skip_hash_comments) {
    uint64_t n = 0;
    bool in_token = false, line_has_token = false, in_comment = false;
    char buf[1 << 16];
    while (n < needed && in) {
        in.read(buf, sizeof buf);
        const std::streamsize got = in.gcount();
        for (std::streamsize i = 0; i < got && n < needed; ++i) {
            const char ch = buf[i];
            if (ch == '\n' || ch == '\r') {
                in_comment = false;
                if (lines && line_has_token) ++n;
                line_has_token = in_token = false;
                continue;
            }
            if (in_comment) continue;
            if (skip_hash_comments && ch == '#' && !in_token) {
                in_comment = true;
                continue;
            }
            const bool space = std::isspace(static_cast<unsigned char>(ch)) != 0;
            if (!space && !in_token && !lines) ++n;
            if (!space) line_has_token = true;
            in_token = !space;
        }
    }
    if (lines && line_has_token && n < needed) ++n;
    return n;
}

int ply_type_size(const std::string& t) {
    static const std::pair<const char*, int> kTypes[] = {
        {"char", 1}, {"uchar", 1}, {"int8", 1}, {"uint8", 1}, {"short", 2}, {"ushort", 2},
        {"int16", 2}, {"uint16", 2}, {"int", 4}, {"uint", 4}, {"int32", 4}, {"uint32", 4},
        {"float", 4}, {"float32", 4}, {"double", 8}, {"float64", 8}};
    for (const auto& [name, size] : kTypes)
        if (t == name) return size;
    return 0;
}

std::string preflight_ply(std::ifstream& in, uintmax_t file_size) {
    in.seekg(0);
    std::string header;
    header.reserve(4096);
    constexpr size_t kMaxHeader = 1 << 16;
    std::string line;
    bool ended = false;
    while (header.size() < kMaxHeader && std::getline(in, line)) {
        if (!line.empty() && line.back() == '\r') line.pop_back();
        for (char ch : line) {
            const auto u = static_cast<unsigned char>(ch);
            if (u != '\t' && (u < 32 || u > 126)) return "PLY header contains binary bytes (corrupt file)";
        }
        header += line;
        header += '\n';
        if (line == "end_header") {
            ended = true;
            break;
        }
    }
    if (!ended) return "PLY header has no end_header line (truncated or corrupt file)";
    const std::streamoff data_start = in.tellg();

    struct Element {
        std::string name;
        uint64_t count = 0;
        uint64_t fixed_bytes = 0;   // scalar properties + list counts
        uint64_t tokens = 0;        // ascii: at least one token per property
        std::vector<std::string> scalars;
    };
    std::vector<Element> elements;
    std::string format;
    std::istringstream hs(header);
    int line_no = 0;
    while (std::getline(hs, line)) {
        ++line_no;
        std::istringstream ls(line);
        std::string word;
        ls >> word;
        const std::string where = "PLY header line " + std::to_string(line_no) + ": ";
        if (line_no == 1) {
            if (word != "ply") return where + "expected \"ply\"";
            continue;
        }
        if (word.empty() || word == "comment" || word == "obj_info" || word == "end_header") continue;
        if (word == "format") {
            std::string version;
            ls >> format >> version;
            if (format != "ascii" && format != "binary_little_endian" && format != "binary_big_endian")
                return where + "unknown format \"" + format + "\"";
        } else if (word == "element") {
            Element e;
            std::string count;
            ls >> e.name >> count;
            if (e.name.empty() || count.empty() || count.find_first_not_of("0123456789") != std::string::npos ||
                count.size() > 10)
                return where + "expected \"element <name> <count>\"";
            e.count = std::stoull(count);
            for (const Element& other : elements)
                if (other.name == e.name) return where + "element \"" + e.name + "\" is declared twice";
            elements.push_back(std::move(e));
        } else if (word == "property") {
            if (elements.empty()) return where + "property before any element";
            Element& e = elements.back();
            std::string type;
            ls >> type;
            if (type == "list") {
                std::string count_type, item_type, name;
                ls >> count_type >> item_type >> name;
                if (!ply_type_size(count_type) || !ply_type_size(item_type) || name.empty())
                    return where + "expected \"property list <count type> <item type> <name>\"";
                e.fixed_bytes += uint64_t(ply_type_size(count_type));
            } else {
                std::string name;
                ls >> name;
                if (!ply_type_size(type) || name.empty())
                    return where + "expected \"property <type> <name>\" with a known type";
                e.fixed_bytes += uint64_t(ply_type_size(type));
                e.scalars.push_back(name);
            }
            e.tokens += 1;
        }  // other lines (e.g. free-text notes some exporters write) are ignored, as assimp does

    }
    if (format.empty()) return "PLY header has no format line";
    uint64_t need_bytes = 0, need_tokens = 0;
    for (const Element& e : elements) {
        if (e.name == "vertex") {
            for (const char* axis : {"x", "y", "z"})
                if (std::find(e.scalars.begin(), e.scalars.end(), axis) == e.scalars.end())
                    return std::string("PLY vertex element has no \"") + axis + "\" property";
        }
        if (e.tokens == 0 && e.count > 0) return "PLY element \"" + e.name + "\" has no properties";
        need_bytes += e.count * e.fixed_bytes;
        need_tokens += e.count * e.tokens;
    }
    const uint64_t available = file_size > uintmax_t(data_start) ? uint64_t(file_size - uintmax_t(data_start)) : 0;
    if (format == "ascii") {
        if (need_tokens > available)
            return "PLY header promises more data than the file holds (truncated or corrupt file)";
        in.clear();
        in.seekg(data_start);
        if (count_tokens(in, need_tokens, false, false) < need_tokens)
            return "PLY header promises more values than the file holds (truncated or corrupt file)";
        // assimp 5.2.4 aborts (an internal assert) on ASCII faces whose
        // indices are not vertex numbers. Check them in the common layout:
        // scalar-only vertices, then faces holding just their index list.
        if (elements.size() == 2 && elements[0].name == "vertex" && elements[1].name == "face" &&
            elements[0].scalars.size() == elements[0].tokens && elements[1].tokens == 1 &&
            elements[1].scalars.empty()) {
            in.clear();
            in.seekg(data_start);
            std::string tok;
            for (uint64_t k = 0; k < elements[0].count * elements[0].tokens; ++k) in >> tok;
            const uint64_t nv = elements[0].count;
            auto as_index = [](const std::string& t, uint64_t& v) {
                if (t.empty() || t.size() > 12 || t.find_first_not_of("0123456789") != std::string::npos) return false;
                v = std::stoull(t);
                return true;
            };
            for (uint64_t f = 0; f < elements[1].count; ++f) {
                uint64_t n = 0, idx = 0;
                if (!(in >> tok) || !as_index(tok, n) || n < 1 || n > 1024)
                    return "PLY face " + std::to_string(f) + ": expected a vertex count, found \"" + tok.substr(0, 20) +
                           "\" (corrupt file)";
                for (uint64_t k = 0; k < n; ++k) {
                    if (!(in >> tok) || !as_index(tok, idx) || idx >= nv)
                        return "PLY face " + std::to_string(f) + ": \"" + tok.substr(0, 20) +
                               "\" is not a vertex number below " + std::to_string(nv) + " (corrupt file)";
                }
            }
        }
    } else if (need_bytes > available) {
        return "PLY header promises " + with_commas(need_bytes) + " bytes of data but the file holds " +
               with_commas(available) + " (truncated or corrupt file)";
    }
    return {};
}

std::string preflight_off(std::ifstream& in, const std::string& first_token, std::istringstream& rest_of_line) {
    // Counts follow the keyword, on its line or the next non-comment line.
    std::vector<std::string> counts;
    std::string tok;
    while (rest_of_line >> tok && tok[0] != '#') counts.push_back(tok);
    std::string line;
    while (counts.empty() && std::getline(in, line)) {
        std::istringstream ls(line);
        while (ls >> tok && tok[0] != '#') counts.push_back(tok);
    }
    if (counts.size() < 2) return first_token + " header: expected the vertex and face counts";
    uint64_t n[2] = {0, 0};
    for (int i = 0; i < 2; ++i) {
        if (counts[size_t(i)].find_first_not_of("0123456789") != std::string::npos || counts[size_t(i)].size() > 18)
            return first_token + " header: expected non-negative integer counts, got \"" + counts[size_t(i)] + "\"";
        n[i] = std::stoull(counts[size_t(i)]);
    }
    const uint64_t needed = n[0] + n[1];
    if (count_tokens(in, needed, true, true) < needed)
        return first_token + " header promises " + with_commas(n[0]) + " vertices and " + with_commas(n[1]) +
               " faces, more lines than the file holds (truncated or corrupt file)";
    return {};
}

// Collada: assimp 5.2 trusts <accessor count= stride=> and reads past a
// shorter <float_array> (invalid/box_nested_animation_4286.dae): out-of-bounds
// reads and garbage vertices. A plain text scan pairs each accessor with its
// array and checks count * stride <= the array's count.
std::string xml_attribute(const std::string& tag, const char* name) {
    const std::string key = std::string(" ") + name + "=\"";
    const size_t at = tag.find(key);
    if (at == std::string::npos) return {};
    const size_t start = at + key.size();
    const size_t end = tag.find('"', start);
    return end == std::string::npos ? std::string() : tag.substr(start, end - start);
}

std::string preflight_collada(const std::string& path, uintmax_t size) {
    if (size > (uintmax_t(512) << 20)) return {};  // too large to scan; left to assimp
    std::ifstream in(path, std::ios::binary);
    std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::vector<std::pair<std::string, uint64_t>> arrays;  // id, count
    auto to_count = [](const std::string& v) -> std::optional<uint64_t> {
        if (v.empty() || v.size() > 18 || v.find_first_not_of("0123456789") != std::string::npos) return std::nullopt;
        return std::stoull(v);
    };
    for (const char* kind : {"<float_array", "<int_array", "<Name_array", "<bool_array", "<IDREF_array"}) {
        for (size_t at = text.find(kind); at != std::string::npos; at = text.find(kind, at + 1)) {
            const size_t close = text.find('>', at);
            if (close == std::string::npos) break;
            const std::string tag = text.substr(at, close - at);
            if (const auto c = to_count(xml_attribute(tag, "count"))) arrays.emplace_back(xml_attribute(tag, "id"), *c);
        }
    }
    for (size_t at = text.find("<accessor"); at != std::string::npos; at = text.find("<accessor", at + 1)) {
        const size_t close = text.find('>', at);
        if (close == std::string::npos) break;
        const std::string tag = text.substr(at, close - at);
        std::string source = xml_attribute(tag, "source");
        if (!source.empty() && source[0] == '#') source.erase(0, 1);
        const auto count = to_count(xml_attribute(tag, "count"));
        const std::string stride_text = xml_attribute(tag, "stride");
        const auto stride = stride_text.empty() ? std::optional<uint64_t>(1) : to_count(stride_text);
        const std::string offset_text = xml_attribute(tag, "offset");
        const auto offset = offset_text.empty() ? std::optional<uint64_t>(0) : to_count(offset_text);
        if (!count || !stride || !offset) return "Collada <accessor source=\"#" + source + "\"> has a bad count, stride or offset";
        for (const auto& [id, n] : arrays) {
            if (id != source) continue;
            if (*count * *stride + *offset > n)
                return "Collada array \"" + id + "\" holds " + std::to_string(n) + " values but its accessor reads " +
                       std::to_string(*count) + " x " + std::to_string(*stride) + " (corrupt file)";
        }
    }
    return {};
}

// OBJ: a face line with fewer than three vertices ("f" alone) is malformed;
// assimp skips it with a warning, which would pass a broken file as a terrain.
std::string preflight_obj(std::ifstream& in) {
    std::string line;
    for (long n = 1; std::getline(in, line); ++n) {
        if (line.size() < 1 || line[0] != 'f' || (line.size() > 1 && line[1] != ' ' && line[1] != '\t' && line[1] != '\r'))
            continue;
        std::istringstream ls(line.substr(1));
        int count = 0;
        for (std::string tok; ls >> tok && tok[0] != '#';) ++count;
        if (count < 3)
            return "OBJ line " + std::to_string(n) + ": a face (\"f\") with " + std::to_string(count) +
                   " vertices; a face needs at least 3 (the file is malformed: re-export it)";
    }
    return {};
}

}  // namespace

std::string mesh_precheck(const std::string& path) {
    std::error_code ec;
    const uintmax_t size = fs::file_size(path, ec);
    if (ec) return {};
    std::ifstream in(path, std::ios::binary);
    if (!in) return {};
    if (ends_with(ascii_lower(path), ".dae")) return preflight_collada(path, size);
    if (ends_with(ascii_lower(path), ".obj")) return preflight_obj(in);
    char magic[4] = {0, 0, 0, 0};
    in.read(magic, 4);
    if (in.gcount() == 4 && std::string(magic, 3) == "ply" && (magic[3] == '\n' || magic[3] == '\r'))
        return preflight_ply(in, size);
    in.clear();
    in.seekg(0);
    std::string line;
    while (std::getline(in, line)) {
        std::istringstream ls(line);
        std::string first;
        if (!(ls >> first) || first[0] == '#') continue;
        const bool off = first.size() >= 3 && first.size() <= 6 && ends_with(first, "OFF");
        if (!off) return {};
        return preflight_off(in, first, ls);
    }
    return {};
}

}  // namespace traverse
