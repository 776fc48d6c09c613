// Terrain readers. Three sources end in the same TerrainMesh (double
// vertices, site frame, z up):
//
// - meshes through assimp: every mesh of the scene, placed by the node
//   hierarchy (transforms accumulated in double so a DTM at z = -3,900 m keeps
//   its precision), points and lines dropped, glTF's y-up turned to z-up;
// - the PNG16 DEM descriptor (*.dem.json, nlohmann::json + stb_image);
// - GeoTIFF DEMs through the GDAL C API.
//
// Both raster sources go through one grid triangulation (HeightGrid ->
// triangulate_grid): a cell is a vertex at the cell centre, a quad of four
// valid cells gives two triangles, three valid cells give one, and a missing
// cell (nodata) touches no triangle, so holes stay holes.
#include "assets/terrain_io.hpp"

#include "assets/json_util.hpp"

#include <assimp/DefaultLogger.hpp>
#include <assimp/Importer.hpp>
#include <assimp/LogStream.hpp>
#include <assimp/config.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <cpl_error.h>
#include <gdal.h>
#include <ogr_srs_api.h>

#include <nlohmann/json.hpp>
#include <stb_image.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <memory>
#include <mutex>
#include <new>
#include <sstream>
#include <utility>

namespace traverse {

namespace {

namespace fs = std::filesystem;

constexpr uintmax_t kMaxFileBytes = uintmax_t(2) << 30;    // 2 GiB
constexpr uint64_t kMaxMeshTriangles = 50'000'000;
constexpr int kMaxDemSide = 30'000;                         // pixels per side
constexpr uint64_t kMaxDemTriangles = 100'000'000;
constexpr int kMaxNodeDepth = 1'000;
constexpr uint64_t kMaxNodeVisits = 1'000'000;

Diagnostic diag(const std::string& file, std::string message) {
    Diagnostic d;
    d.file = file;
    d.message = std::move(message);
    return d;
}

template <typename T>
Loaded<T> failure(const std::string& file, std::string message) {
    Loaded<T> out;
    out.errors.push_back(diag(file, std::move(message)));
    return out;
}

std::string lower(std::string s) {
    for (char& c : s) c = char(std::tolower(static_cast<unsigned char>(c)));
    return s;
}

bool ends_with(const std::string& s, const std::string& suffix) {
    return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

std::string with_commas(uint64_t n) {
    const std::string digits = std::to_string(n);
    std::string s;
    for (size_t i = 0; i < digits.size(); ++i) {
        if (i > 0 && (digits.size() - i) % 3 == 0) s += ',';
        s += digits[i];
    }
    return s;
}

// Existence, kind and size of an input file; empty when fine.
std::string check_input_file(const std::string& path) {
    std::error_code ec;
    const fs::file_status st = fs::status(path, ec);
    if (ec || !fs::exists(st)) return "file not found";
    if (fs::is_directory(st)) return "is a directory, not a terrain file";
    const uintmax_t size = fs::file_size(path, ec);
    if (ec) return "cannot read the file size: " + ec.message();
    if (size > kMaxFileBytes)
        return "file is " + with_commas(size) +
               " bytes; terrain files over 2 GiB are refused (decimate or tile the terrain)";
    return {};
}

// ---------------------------------------------------------------- grids ----

// A raster of heights with cell-centre coordinates
// x(c) = x0_m + c * dx_m, y(r) = y0_m + r * dy_m (row 0 first in memory).
struct HeightGrid {
    int cols = 0;
    int rows = 0;
    double x0_m = 0.0, y0_m = 0.0;
    double dx_m = 1.0, dy_m = -1.0;
    std::vector<double> z_m;       // cols * rows, row-major
    std::vector<uint8_t> valid;    // 1 = height present, 0 = missing
};

// Refuses grids whose triangle count would pass the limit; empty when fine.
std::string check_grid_size(uint64_t cols, uint64_t rows) {
    if (cols > uint64_t(kMaxDemSide) || rows > uint64_t(kMaxDemSide))
        return "raster is " + std::to_string(cols) + " x " + std::to_string(rows) +
               " cells; at most " + std::to_string(kMaxDemSide) + " x " + std::to_string(kMaxDemSide) +
               " is accepted (resample or crop the DEM)";
    if (cols < 2 || rows < 2)
        return "raster is " + std::to_string(cols) + " x " + std::to_string(rows) +
               " cells; at least 2 x 2 are needed to make a surface";
    const uint64_t tris = 2 * (cols - 1) * (rows - 1);
    if (tris > kMaxDemTriangles)
        return "raster would make " + with_commas(tris) + " triangles; at most " +
               with_commas(kMaxDemTriangles) + " are accepted (resample or crop the DEM)";
    return {};
}

// Refuses a terrain whose estimated footprint passes the budget; empty when fine.
std::string check_memory(uint64_t bytes, const TerrainLimits& limits, const std::string& what) {
    if (bytes <= limits.max_memory_bytes) return {};
    return what + " would need about " + with_commas(bytes >> 20) + " MiB to load and index; the limit is " +
           with_commas(limits.max_memory_bytes >> 20) + " MiB (resample, crop, decimate or tile the terrain)";
}

TerrainMesh triangulate_grid(const HeightGrid& g) {
    TerrainMesh mesh;
    const size_t n = size_t(g.cols) * size_t(g.rows);
    std::vector<uint32_t> index(n, UINT32_MAX);
    size_t valid_count = 0;
    for (size_t i = 0; i < n; ++i) valid_count += g.valid[i] ? 1 : 0;
    mesh.vertices_m.reserve(valid_count);
    for (int r = 0; r < g.rows; ++r) {
        const double y = g.y0_m + r * g.dy_m;
        for (int c = 0; c < g.cols; ++c) {
            const size_t i = size_t(r) * size_t(g.cols) + size_t(c);
            if (!g.valid[i]) continue;
            index[i] = uint32_t(mesh.vertices_m.size());
            mesh.vertices_m.emplace_back(g.x0_m + c * g.dx_m, y, g.z_m[i]);
        }
    }
    // Counter-clockwise seen from above when x grows with c and y falls with r;
    // otherwise swap two corners.
    const bool flip = (g.dx_m > 0) != (g.dy_m < 0);
    auto emit = [&](uint32_t a, uint32_t b, uint32_t c) {
        if (flip) std::swap(b, c);
        mesh.triangles.push_back({a, b, c});
    };
    mesh.triangles.reserve(2 * size_t(g.cols - 1) * size_t(g.rows - 1));
    for (int r = 0; r + 1 < g.rows; ++r) {
        for (int c = 0; c + 1 < g.cols; ++c) {
            const size_t i = size_t(r) * size_t(g.cols) + size_t(c);
            // nw, ne (row r, the northern one for dy < 0); sw, se (row r + 1).
            const uint32_t nw = index[i], ne = index[i + 1];
            const uint32_t sw = index[i + size_t(g.cols)], se = index[i + size_t(g.cols) + 1];
            const int present = (nw != UINT32_MAX) + (ne != UINT32_MAX) + (sw != UINT32_MAX) +
                                (se != UINT32_MAX);
            if (present == 4) {
                emit(sw, se, ne);
                emit(sw, ne, nw);
            } else if (present == 3) {
                if (nw == UINT32_MAX) emit(sw, se, ne);
                else if (ne == UINT32_MAX) emit(sw, se, nw);
                else if (sw == UINT32_MAX) emit(se, ne, nw);
                else emit(sw, ne, nw);
            }
        }
    }
    return mesh;
}

// --------------------------------------------------------- preflight ----
//
// assimp 5.2's PLY and OFF readers trust the counts in the file header: a
// header promising more elements than the file holds, or two "vertex"
// elements, makes them write past their buffers (heap corruption, CVE
// JVN42386607), crash or spin for minutes (OutOfMemory.off). These files are
// checked here, by content (a PLY need not be named .ply), before assimp sees
// them. Empty string = fine or not one of these formats.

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

std::string preflight(const std::string& path) {
    std::error_code ec;
    const uintmax_t size = fs::file_size(path, ec);
    if (ec) return {};
    std::ifstream in(path, std::ios::binary);
    if (!in) return {};
    if (ends_with(lower(path), ".dae")) return preflight_collada(path, size);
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

// ----------------------------------------------------------------- mesh ----

// The scene's y-up (glTF by specification) or z-up.
bool is_y_up_format(const std::string& lower_path) {
    return ends_with(lower_path, ".gltf") || ends_with(lower_path, ".glb") || ends_with(lower_path, ".dae");
}

using Mat4 = Eigen::Matrix4d;

Mat4 to_eigen(const aiMatrix4x4& m) {
    Mat4 out;
    out << m.a1, m.a2, m.a3, m.a4, m.b1, m.b2, m.b3, m.b4, m.c1, m.c2, m.c3, m.c4, m.d1, m.d2, m.d3,
        m.d4;
    return out;
}

std::string mesh_name(const aiMesh* mesh, unsigned index) {
    std::string name = "mesh " + std::to_string(index);
    if (mesh->mName.length > 0) name += " \"" + std::string(mesh->mName.C_Str()) + "\"";
    return name;
}

// assimp's logger is a process-wide singleton. During an import we install
// one with no output of its own and a stream that only records errors and
// warnings (assimp reports some broken input, e.g. glTF indices out of range,
// only there), so nothing reaches stdout. Imports are serialised by a mutex
// because of that singleton.
class CaptureStream : public Assimp::LogStream {
public:
    void write(const char* message) override {
        if (!message) return;
        std::string m = message;
        while (!m.empty() && std::isspace(static_cast<unsigned char>(m.back()))) m.pop_back();
        if (lines.size() < 64) lines.push_back(std::move(m));
    }
    std::vector<std::string> lines;
};

class ScopedAssimpLog {
public:
    ScopedAssimpLog() {
        Assimp::DefaultLogger::kill();
        Assimp::DefaultLogger::create("", Assimp::Logger::NORMAL, 0);  // no default streams
        errors_ = new CaptureStream;
        warnings_ = new CaptureStream;
        Assimp::DefaultLogger::get()->attachStream(errors_, Assimp::Logger::Err);
        Assimp::DefaultLogger::get()->attachStream(warnings_, Assimp::Logger::Warn);
    }
    ~ScopedAssimpLog() {
        Assimp::DefaultLogger::get()->detachStream(errors_, Assimp::Logger::Err);
        Assimp::DefaultLogger::get()->detachStream(warnings_, Assimp::Logger::Warn);
        Assimp::DefaultLogger::kill();  // back to the silent NullLogger
        delete errors_;
        delete warnings_;
    }
    ScopedAssimpLog(const ScopedAssimpLog&) = delete;
    ScopedAssimpLog& operator=(const ScopedAssimpLog&) = delete;
    const std::vector<std::string>& errors() const { return errors_->lines; }
    const std::vector<std::string>& warnings() const { return warnings_->lines; }

private:
    CaptureStream* errors_ = nullptr;
    CaptureStream* warnings_ = nullptr;
};

// "Error, T0: OBJ: ..." -> "OBJ: ..."
std::string strip_assimp_prefix(const std::string& line) {
    const size_t t = line.find("T0: ");
    if (t != std::string::npos && t < 16) return line.substr(t + 4);
    return line;
}

std::mutex& assimp_mutex() {
    static std::mutex m;
    return m;
}

Loaded<TerrainMesh> load_assimp(const std::string& path, const TerrainLimits& limits) {
    std::lock_guard<std::mutex> lock(assimp_mutex());
    ScopedAssimpLog log;

    Assimp::Importer importer;
    importer.SetPropertyInteger(AI_CONFIG_PP_SBP_REMOVE, aiPrimitiveType_POINT | aiPrimitiveType_LINE);
    // Collada's <up_axis>: assimp 5.2 rotates Z_UP scenes into y-up unless told
    // not to; the site frame is z up, so keep the file's own axes.
    importer.SetPropertyBool(AI_CONFIG_IMPORT_COLLADA_IGNORE_UP_DIRECTION, false);
    const unsigned flags = aiProcess_Triangulate | aiProcess_JoinIdenticalVertices |
                           aiProcess_SortByPType | aiProcess_ValidateDataStructure;

    if (const std::string problem = preflight(path); !problem.empty())
        return failure<TerrainMesh>(path, "cannot read the mesh: " + problem);

    const aiScene* scene = nullptr;
    try {
        scene = importer.ReadFile(path, flags);
    } catch (const std::bad_alloc&) {
        return failure<TerrainMesh>(path, "out of memory while importing (is the file corrupt?)");
    } catch (const std::exception& e) {
        return failure<TerrainMesh>(path, std::string("import failed: ") + e.what());
    } catch (...) {
        return failure<TerrainMesh>(path, "import failed with an unknown error");
    }
    if (!scene) {
        std::string why = importer.GetErrorString();
        while (!why.empty() && std::isspace(static_cast<unsigned char>(why.back()))) why.pop_back();
        if (why.empty()) why = "unknown error";
        // SortByPType removing every point/line mesh leaves nothing to validate.
        const std::string lw = lower(why);
        if (lw.find("no meshes") != std::string::npos || lw.find("mnummeshes") != std::string::npos ||
            lw.find("no faces") != std::string::npos)
            return failure<TerrainMesh>(path, "no triangles: nothing but points, lines or empty meshes (assimp: " + why + ")");
        return failure<TerrainMesh>(path, "cannot read the mesh: " + why);
    }
    if (!scene->mRootNode || scene->mNumMeshes == 0 || !scene->mMeshes)
        return failure<TerrainMesh>(path, "no triangles: the file holds no surface (only points, lines or nothing)");

    // Pass 1: walk the node tree (instances), count triangles, check the meshes.
    struct Instance {
        unsigned mesh;
        Mat4 T_site_mesh;
    };
    std::vector<Instance> instances;
    uint64_t total_tris = 0, total_verts = 0;
    struct Frame {
        const aiNode* node;
        Mat4 T;
        int depth;
    };
    const Mat4 y_up_to_z_up = (Mat4() << 1, 0, 0, 0, 0, 0, -1, 0, 0, 1, 0, 0, 0, 0, 0, 1).finished();
    const Mat4 root = is_y_up_format(lower(path)) ? y_up_to_z_up : Mat4::Identity();
    std::vector<Frame> stack{{scene->mRootNode, root, 0}};
    uint64_t visits = 0;
    while (!stack.empty()) {
        Frame f = stack.back();
        stack.pop_back();
        if (++visits > kMaxNodeVisits || f.depth > kMaxNodeDepth)
            return failure<TerrainMesh>(path, "the scene's node tree is too deep or too large (recursive nodes?)");
        const Mat4 T = f.T * to_eigen(f.node->mTransformation);
        for (unsigned k = 0; k < f.node->mNumMeshes; ++k) {
            const unsigned m = f.node->mMeshes[k];
            if (m >= scene->mNumMeshes || !scene->mMeshes[m])
                return failure<TerrainMesh>(path, "a node refers to mesh " + std::to_string(m) + " which does not exist");
            const aiMesh* mesh = scene->mMeshes[m];
            uint64_t tris = 0;
            for (unsigned t = 0; t < mesh->mNumFaces; ++t) tris += mesh->mFaces[t].mNumIndices == 3 ? 1 : 0;
            if (tris == 0) continue;
            total_tris += tris;
            total_verts += mesh->mNumVertices;
            if (total_tris > kMaxMeshTriangles)
                return failure<TerrainMesh>(path, "the scene has more than " + with_commas(kMaxMeshTriangles) +
                                                      " triangles; decimate or tile the terrain");
            instances.push_back({m, T});
        }
        for (unsigned k = f.node->mNumChildren; k-- > 0;) {
            if (f.node->mChildren[k]) stack.push_back({f.node->mChildren[k], T, f.depth + 1});
        }
    }
    if (instances.empty())
        return failure<TerrainMesh>(path, "no triangles: the file holds only points or lines");
    if (total_verts >= UINT32_MAX)
        return failure<TerrainMesh>(path, "too many vertices for 32-bit indices");
    if (const std::string problem = check_memory(estimate_mesh_bytes(total_verts, total_tris), limits,
                                                 "the mesh (" + with_commas(total_tris) + " triangles)");
        !problem.empty())
        return failure<TerrainMesh>(path, problem);

    // Pass 2: transform and merge.
    Loaded<TerrainMesh> out;
    TerrainMesh merged;
    try {
        merged.vertices_m.reserve(size_t(total_verts));
        merged.triangles.reserve(size_t(total_tris));
    } catch (const std::bad_alloc&) {
        return failure<TerrainMesh>(path, "out of memory for " + with_commas(total_tris) + " triangles");
    }
    for (const Instance& inst : instances) {
        const aiMesh* mesh = scene->mMeshes[inst.mesh];
        if (!mesh->mVertices)
            return failure<TerrainMesh>(path, mesh_name(mesh, inst.mesh) + " has faces but no vertex positions");
        const auto base = uint32_t(merged.vertices_m.size());
        for (unsigned v = 0; v < mesh->mNumVertices; ++v) {
            const aiVector3D& p = mesh->mVertices[v];
            const Eigen::Vector4d q = inst.T_site_mesh * Eigen::Vector4d(p.x, p.y, p.z, 1.0);
            if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z) || !q.allFinite())
                return failure<TerrainMesh>(path, mesh_name(mesh, inst.mesh) + ": vertex " + std::to_string(v) +
                                                      " has a non-finite coordinate (NaN or infinity)");
            merged.vertices_m.emplace_back(q.x() / (q.w() != 0.0 ? q.w() : 1.0),
                                           q.y() / (q.w() != 0.0 ? q.w() : 1.0),
                                           q.z() / (q.w() != 0.0 ? q.w() : 1.0));
        }
        for (unsigned t = 0; t < mesh->mNumFaces; ++t) {
            const aiFace& face = mesh->mFaces[t];
            if (face.mNumIndices != 3) continue;
            for (int k = 0; k < 3; ++k) {
                if (face.mIndices[k] >= mesh->mNumVertices)
                    return failure<TerrainMesh>(path, mesh_name(mesh, inst.mesh) + ": face " + std::to_string(t) +
                                                          " has vertex index " + std::to_string(face.mIndices[k]) +
                                                          " out of range (the mesh has " +
                                                          std::to_string(mesh->mNumVertices) + " vertices)");
            }
            merged.triangles.push_back(
                {base + face.mIndices[0], base + face.mIndices[1], base + face.mIndices[2]});
        }
    }
    // assimp drops broken faces or vertices with only a log line (glTF indices
    // out of range, accessor counts that do not fit the primitive mode): that
    // surface would have holes nobody asked for, so it is refused. Other log
    // lines (a missing material, ...) do not touch geometry: warnings.
    for (const auto* lines : {&log.errors(), &log.warnings()}) {
        for (const std::string& raw : *lines) {
            const std::string m = strip_assimp_prefix(raw);
            const std::string lm = lower(m);
            if (lm.find("out-of-range") != std::string::npos || lm.find("out of range") != std::string::npos)
                return failure<TerrainMesh>(path, "indices out of range: " + m);
            if (lm.find("were dropped") != std::string::npos)
                return failure<TerrainMesh>(path, "broken geometry: " + m);
            if (out.warnings.size() < 10) out.warnings.push_back(diag(path, "assimp: " + m));
        }
    }
    if (scene->mFlags & AI_SCENE_FLAGS_INCOMPLETE)
        out.warnings.push_back(diag(path, "assimp marked the scene incomplete; some parts may be missing"));
    out.value = std::move(merged);
    return out;
}

// ------------------------------------------------------ DEM descriptor ----

// 1-based line and column of a 1-based byte position in text.
std::pair<int, int> line_column(const std::string& text, size_t byte) {
    int line = 1, column = 1;
    const size_t end = std::min(byte > 0 ? byte - 1 : 0, text.size());
    for (size_t i = 0; i < end; ++i) {
        if (text[i] == '\n') {
            ++line;
            column = 1;
        } else {
            ++column;
        }
    }
    return {line, column};
}

// nlohmann's what() without its "[json.exception...] parse error at ...: " prefix.
std::string clean_parse_message(const std::string& what) {
    std::string s = what;
    if (!s.empty() && s[0] == '[') {
        const size_t close = s.find("] ");
        if (close != std::string::npos) s = s.substr(close + 2);
    }
    if (s.rfind("parse error", 0) == 0) {
        const size_t colon = s.find(": ");
        if (colon != std::string::npos) s = s.substr(colon + 2);
    }
    return s;
}

Loaded<TerrainMesh> load_dem_descriptor(const std::string& path, const TerrainLimits& limits) {
    std::ifstream in(path, std::ios::binary);
    if (!in) return failure<TerrainMesh>(path, "cannot open the file");
    std::ostringstream buffer;
    buffer << in.rdbuf();
    const std::string text = buffer.str();

    nlohmann::json doc;
    try {
        doc = nlohmann::json::parse(text);
    } catch (const nlohmann::json::out_of_range&) {
        Loaded<Json> parsed = parse_json_text(text, path);  // locates the overflowing number
        Loaded<TerrainMesh> out;
        out.errors = std::move(parsed.errors);
        return out;
    } catch (const nlohmann::json::parse_error& e) {
        Loaded<TerrainMesh> out;
        Diagnostic d = diag(path, "malformed JSON: " + clean_parse_message(e.what()));
        std::tie(d.line, d.column) = line_column(text, e.byte);
        out.errors.push_back(std::move(d));
        return out;
    }

    Loaded<TerrainMesh> out;
    auto error_at = [&](const std::string& where, std::string message) {
        Diagnostic d = diag(path, std::move(message));
        d.where = where;
        out.errors.push_back(std::move(d));
    };
    if (!doc.is_object()) {
        error_at("/", "expected a JSON object {\"dem\": ..., \"cell_m\": ..., \"origin\": ..., \"z_range\": ...}");
        return out;
    }
    static const char* const kKnown[] = {"dem", "cell_m", "origin", "z_range", "nodata"};
    for (const auto& item : doc.items()) {
        if (std::find(std::begin(kKnown), std::end(kKnown), item.key()) == std::end(kKnown)) {
            Diagnostic d = diag(path, "unknown key ignored");
            d.where = "/" + item.key();
            out.warnings.push_back(std::move(d));
        }
    }
    auto finite_number = [](const nlohmann::json& j) {
        return j.is_number() && std::isfinite(j.get<double>());
    };

    std::string dem_name;
    if (!doc.contains("dem")) error_at("/dem", "missing: expected the name of the 16-bit PNG, e.g. \"dem\": \"heights.png\"");
    else if (!doc["dem"].is_string() || doc["dem"].get<std::string>().empty())
        error_at("/dem", "expected a non-empty string naming the 16-bit PNG");
    else dem_name = doc["dem"].get<std::string>();

    double cell_m = 0.0;
    if (!doc.contains("cell_m")) error_at("/cell_m", "missing: expected the cell size in metres (a positive number)");
    else if (!finite_number(doc["cell_m"]) || doc["cell_m"].get<double>() <= 0.0)
        error_at("/cell_m", "expected a positive number (cell size in metres), got " + doc["cell_m"].dump());
    else cell_m = doc["cell_m"].get<double>();

    auto pair_of_numbers = [&](const char* key, const char* what, std::array<double, 2>* v) {
        const std::string where = std::string("/") + key;
        if (!doc.contains(key)) {
            error_at(where, std::string("missing: expected ") + what);
            return false;
        }
        const nlohmann::json& j = doc[key];
        if (!j.is_array() || j.size() != 2) {
            error_at(where, std::string("expected a 2-element array ") + what + ", got " + j.dump());
            return false;
        }
        bool ok = true;
        for (int i = 0; i < 2; ++i) {
            if (!finite_number(j[size_t(i)])) {
                error_at(where + "/" + std::to_string(i), "expected a finite number, got " + j[size_t(i)].dump());
                ok = false;
            } else {
                (*v)[size_t(i)] = j[size_t(i)].get<double>();
            }
        }
        return ok;
    };
    std::array<double, 2> origin{0, 0}, z_range{0, 0};
    pair_of_numbers("origin", "[x, y] of the south-west cell centre in metres", &origin);
    if (pair_of_numbers("z_range", "[z_min, z_max] in metres", &z_range) && !(z_range[0] < z_range[1]))
        error_at("/z_range", "expected z_min < z_max, got " + doc["z_range"].dump());

    std::optional<uint16_t> nodata;
    if (doc.contains("nodata")) {
        const nlohmann::json& j = doc["nodata"];
        if (!j.is_number_integer() && !(j.is_number() && finite_number(j) && std::floor(j.get<double>()) == j.get<double>()))
            error_at("/nodata", "expected an integer raw PNG value 0..65535, got " + j.dump());
        else if (j.get<double>() < 0 || j.get<double>() > 65535)
            error_at("/nodata", "expected a raw PNG value 0..65535, got " + j.dump());
        else nodata = uint16_t(j.get<double>());
    }
    if (!out.errors.empty()) return out;

    const fs::path png_path = fs::path(path).parent_path() / fs::path(dem_name);
    const std::string png = png_path.string();
    auto png_error = [&](std::string message) {
        error_at("/dem", std::move(message));
        return out;
    };
    std::error_code ec;
    if (!fs::exists(png_path, ec)) return png_error("the DEM image \"" + png + "\" was not found");
    if (const std::string problem = check_input_file(png); !problem.empty())
        return png_error("the DEM image \"" + png + "\" " + problem);

    // The size from the PNG header first: stb refuses images over 2^30
    // pixels with no reason a user can act on.
    {
        std::ifstream header(png, std::ios::binary);
        unsigned char b[24] = {};
        header.read(reinterpret_cast<char*>(b), sizeof b);
        if (header.gcount() == 24 && std::memcmp(b, "\x89PNG\r\n\x1a\n", 8) == 0 && std::memcmp(b + 12, "IHDR", 4) == 0) {
            auto be32 = [](const unsigned char* p) {
                return uint64_t(p[0]) << 24 | uint64_t(p[1]) << 16 | uint64_t(p[2]) << 8 | uint64_t(p[3]);
            };
            const uint64_t pw = be32(b + 16), ph = be32(b + 20);
            if (const std::string problem = check_grid_size(pw, ph); !problem.empty())
                return png_error("the DEM image \"" + png + "\": " + problem);
            if (const std::string problem = check_memory(estimate_dem_bytes(pw, ph), limits,
                                                         "a " + std::to_string(pw) + " x " + std::to_string(ph) + " DEM");
                !problem.empty())
                return png_error("the DEM image \"" + png + "\": " + problem);
        }
    }
    int w = 0, h = 0, channels = 0;
    if (!stbi_info(png.c_str(), &w, &h, &channels))
        return png_error("cannot read the DEM image \"" + png + "\": " +
                         std::string(stbi_failure_reason() ? stbi_failure_reason() : "unknown format"));
    if (!stbi_is_16_bit(png.c_str()))
        return png_error("the DEM image \"" + png + "\" is 8-bit; heights need a 16-bit greyscale PNG "
                         "(re-export it with 16 bits per channel, or write it with tools/make_dem)");
    if (channels != 1)
        return png_error("the DEM image \"" + png + "\" has " + std::to_string(channels) +
                         " channels; heights need a single grey channel (16-bit greyscale PNG, no alpha)");
    if (const std::string problem = check_grid_size(uint64_t(w), uint64_t(h)); !problem.empty())
        return png_error("the DEM image \"" + png + "\": " + problem);
    if (const std::string problem = check_memory(estimate_dem_bytes(uint64_t(w), uint64_t(h)), limits,
                                                 "a " + std::to_string(w) + " x " + std::to_string(h) + " DEM");
        !problem.empty())
        return png_error("the DEM image \"" + png + "\": " + problem);

    int rw = 0, rh = 0, rc = 0;
    std::unique_ptr<stbi_us, void (*)(void*)> pixels(stbi_load_16(png.c_str(), &rw, &rh, &rc, 1), stbi_image_free);
    if (!pixels || rw != w || rh != h)
        return png_error("cannot decode the DEM image \"" + png + "\": " +
                         std::string(stbi_failure_reason() ? stbi_failure_reason() : "unknown error"));

    HeightGrid g;
    g.cols = w;
    g.rows = h;
    g.dx_m = cell_m;
    g.dy_m = -cell_m;
    g.x0_m = origin[0];
    g.y0_m = origin[1] + double(h - 1) * cell_m;  // row 0 is the north edge
    const size_t n = size_t(w) * size_t(h);
    try {
        g.z_m.resize(n);
        g.valid.resize(n);
    } catch (const std::bad_alloc&) {
        return png_error("out of memory for a " + std::to_string(w) + " x " + std::to_string(h) + " DEM");
    }
    const double scale = (z_range[1] - z_range[0]) / 65535.0;
    size_t valid = 0;
    for (size_t i = 0; i < n; ++i) {
        const uint16_t v = pixels.get()[i];
        g.valid[i] = !(nodata && v == *nodata);
        g.z_m[i] = z_range[0] + double(v) * scale;
        valid += g.valid[i];
    }
    pixels.reset();
    if (valid == 0) return png_error("every cell of the DEM image is nodata");
    try {
        out.value = triangulate_grid(g);
    } catch (const std::bad_alloc&) {
        return png_error("out of memory while triangulating the DEM");
    }
    if (out.value->triangles.empty()) {
        out.value.reset();
        return png_error("no triangles: no 2 x 2 block of neighbouring cells has heights (too many nodata cells)");
    }
    return out;
}

// ------------------------------------------------------------- GeoTIFF ----

struct GdalErrors {
    std::string last;
};

void CPL_STDCALL capture_gdal_error(CPLErr level, CPLErrorNum, const char* message) {
    if (level < CE_Failure) return;  // warnings and debug stay quiet
    auto* errors = static_cast<GdalErrors*>(CPLGetErrorHandlerUserData());
    if (errors && message) errors->last = message;
}

// Installs the quiet, capturing handler for the lifetime of the object
// (GDAL's handler stack is per thread, so this does not disturb other users).
class ScopedGdalErrors {
public:
    ScopedGdalErrors() { CPLPushErrorHandlerEx(capture_gdal_error, &errors_); }
    ~ScopedGdalErrors() { CPLPopErrorHandler(); }
    ScopedGdalErrors(const ScopedGdalErrors&) = delete;
    ScopedGdalErrors& operator=(const ScopedGdalErrors&) = delete;
    std::string last() const { return errors_.last.empty() ? std::string("unknown GDAL error") : errors_.last; }

private:
    GdalErrors errors_;
};

Loaded<TerrainMesh> load_geotiff(const std::string& path, const TerrainLimits& limits) {
    static std::once_flag registered;
    std::call_once(registered, [] { GDALAllRegister(); });
    ScopedGdalErrors errors;

    const char* const drivers[] = {"GTiff", nullptr};
    std::unique_ptr<void, void (*)(void*)> ds(
        GDALOpenEx(path.c_str(), GDAL_OF_RASTER | GDAL_OF_READONLY, drivers, nullptr, nullptr),
        [](void* h) {
            if (h) GDALClose(h);
        });
    if (!ds) return failure<TerrainMesh>(path, "cannot open as a GeoTIFF: " + errors.last());
    if (GDALGetRasterCount(ds.get()) < 1) return failure<TerrainMesh>(path, "the GeoTIFF has no raster band");

    double gt[6] = {0, 1, 0, 0, 0, 1};
    if (GDALGetGeoTransform(ds.get(), gt) != CE_None)
        return failure<TerrainMesh>(path, "the GeoTIFF has no geotransform, so its cell size and position are unknown");
    if (gt[2] != 0.0 || gt[4] != 0.0)
        return failure<TerrainMesh>(path, "the GeoTIFF's geotransform is rotated or sheared; warp it to a north-up "
                                          "grid first (e.g. gdalwarp)");
    if (!std::isfinite(gt[1]) || !std::isfinite(gt[5]) || gt[1] == 0.0 || gt[5] == 0.0)
        return failure<TerrainMesh>(path, "the GeoTIFF's geotransform has a zero or non-finite cell size");

    Loaded<TerrainMesh> out;
    if (OGRSpatialReferenceH srs = GDALGetSpatialRef(ds.get())) {
        if (OSRIsGeographic(srs))
            return failure<TerrainMesh>(path, "the GeoTIFF is in a geographic (latitude/longitude) CRS; a projected "
                                              "CRS in metres is needed (reproject it, e.g. gdalwarp -t_srs to UTM)");
        if (OSRIsProjected(srs)) {
            char* unit_name = nullptr;
            const double to_metres = OSRGetLinearUnits(srs, &unit_name);
            if (std::abs(to_metres - 1.0) > 1e-9)
                return failure<TerrainMesh>(path, std::string("the GeoTIFF's projected CRS is in ") +
                                                      (unit_name ? unit_name : "unknown units") +
                                                      "; a projected CRS in metres is needed");
        }
    } else {
        out.warnings.push_back(diag(path, "the GeoTIFF has no CRS; its coordinates are taken as site-frame metres"));
    }

    const int cols = GDALGetRasterXSize(ds.get());
    const int rows = GDALGetRasterYSize(ds.get());
    if (const std::string problem = check_grid_size(uint64_t(std::max(cols, 0)), uint64_t(std::max(rows, 0)));
        !problem.empty())
        return failure<TerrainMesh>(path, problem);
    if (const std::string problem = check_memory(estimate_dem_bytes(uint64_t(cols), uint64_t(rows)), limits,
                                                 "a " + std::to_string(cols) + " x " + std::to_string(rows) + " DEM");
        !problem.empty())
        return failure<TerrainMesh>(path, problem);

    GDALRasterBandH band = GDALGetRasterBand(ds.get(), 1);
    HeightGrid g;
    g.cols = cols;
    g.rows = rows;
    g.dx_m = gt[1];
    g.dy_m = gt[5];
    g.x0_m = gt[0] + 0.5 * gt[1];  // cell centres
    g.y0_m = gt[3] + 0.5 * gt[5];
    const size_t n = size_t(cols) * size_t(rows);
    try {
        g.z_m.resize(n);
        g.valid.resize(n);
    } catch (const std::bad_alloc&) {
        return failure<TerrainMesh>(path, "out of memory for a " + std::to_string(cols) + " x " +
                                              std::to_string(rows) + " DEM");
    }
    if (GDALRasterIO(band, GF_Read, 0, 0, cols, rows, g.z_m.data(), cols, rows, GDT_Float64, 0, 0) != CE_None)
        return failure<TerrainMesh>(path, "cannot read band 1: " + errors.last());
    int has_nodata = 0;
    const double nodata = GDALGetRasterNoDataValue(band, &has_nodata);
    size_t valid = 0;
    for (size_t i = 0; i < n; ++i) {
        const double z = g.z_m[i];
        const bool missing = !std::isfinite(z) || (has_nodata && (z == nodata || (std::isnan(nodata) && std::isnan(z))));
        g.valid[i] = !missing;
        valid += g.valid[i];
    }
    if (valid == 0) return failure<TerrainMesh>(path, "every cell of the GeoTIFF is nodata");
    try {
        out.value = triangulate_grid(g);
    } catch (const std::bad_alloc&) {
        return failure<TerrainMesh>(path, "out of memory while triangulating the DEM");
    }
    if (out.value->triangles.empty()) {
        out.value.reset();
        return failure<TerrainMesh>(path, "no triangles: no 2 x 2 block of neighbouring cells has heights");
    }
    return out;
}

}  // namespace

uint64_t estimate_dem_bytes(uint64_t cols, uint64_t rows) {
    // Per cell: decoded pixel 2, height 8, valid flag 1, vertex index 4,
    // double vertex 24, float vertex 12; two triangles of estimate_mesh_bytes.
    constexpr uint64_t kPerCell = 2 + 8 + 1 + 4 + 24 + 12;
    const uint64_t cells = cols * rows;
    return cells * kPerCell + estimate_mesh_bytes(0, 2 * cells);
}

uint64_t estimate_mesh_bytes(uint64_t vertices, uint64_t triangles) {
    // Per vertex: double + float copies. Per triangle: TerrainMesh indices 12,
    // Terrain indices 12, corners 36, bounding sphere 16, planes 64, about
    // three grid entries 12, and the importer's own face copy ~16.
    constexpr uint64_t kPerVertex = 24 + 12;
    constexpr uint64_t kPerTriangle = 12 + 12 + 36 + 16 + 64 + 12 + 16;
    return vertices * kPerVertex + triangles * kPerTriangle;
}

Loaded<TerrainMesh> load_terrain_mesh(const std::string& path, const TerrainLimits& limits) {
    if (const std::string problem = check_input_file(path); !problem.empty())
        return failure<TerrainMesh>(path, problem);
    const std::string lp = lower(path);
    try {
        if (ends_with(lp, ".dem.json")) return load_dem_descriptor(path, limits);
        if (ends_with(lp, ".tif") || ends_with(lp, ".tiff")) return load_geotiff(path, limits);
        return load_assimp(path, limits);
    } catch (const std::bad_alloc&) {
        return failure<TerrainMesh>(path, "out of memory while reading the terrain");
    } catch (const std::exception& e) {
        return failure<TerrainMesh>(path, std::string("cannot read the terrain: ") + e.what());
    }
}

Loaded<Terrain> load_terrain(const std::string& path, const TerrainLimits& limits) {
    Loaded<TerrainMesh> mesh = load_terrain_mesh(path, limits);
    Loaded<Terrain> out;
    out.errors = std::move(mesh.errors);
    out.warnings = std::move(mesh.warnings);
    if (!out.errors.empty() || !mesh.value) {
        if (out.errors.empty()) out.errors.push_back(diag(path, "no terrain was read"));
        return out;
    }
    std::string error;
    std::optional<Terrain> terrain = Terrain::build(*mesh.value, &error);
    mesh.value.reset();
    if (!terrain) {
        out.errors.push_back(diag(path, error.empty() ? std::string("cannot build the terrain index") : error));
        return out;
    }
    out.value = std::move(*terrain);
    return out;
}

}  // namespace traverse
