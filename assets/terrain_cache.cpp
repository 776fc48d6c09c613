// The mesh-terrain cache (terrain_cache.hpp). File layout, native byte order
// (the cache never leaves the machine; a foreign byte order fails the magic
// or the header checksum and is a miss):
//
//   Header (88 bytes): magic "TRVTCACH", format version, header size, the key
//   (content hash, content bytes, options), vertex, triangle and warning
//   counts, warning bytes, payload checksum, header checksum (of the bytes
//   before it).
//   Payload: each warning as u64 length + bytes; vertices as 3 doubles each;
//   triangles as 3 uint32 each.
#include "assets/terrain_cache.hpp"

#include <nlohmann/json.hpp>

#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>

namespace traverse {

namespace {

namespace fs = std::filesystem;

constexpr char kMagic[8] = {'T', 'R', 'V', 'T', 'C', 'A', 'C', 'H'};
constexpr uint32_t kFormatVersion = 1;
constexpr uint64_t kMaxWarnings = 64;
constexpr uint64_t kMaxWarningBytes = 1 << 20;
constexpr uintmax_t kDirectoryBudgetBytes = uintmax_t(2) << 30;  // oldest entries go beyond 2 GiB

struct Header {
    char magic[8];
    uint32_t version;
    uint32_t header_bytes;
    uint64_t content_hash;
    uint64_t content_bytes;
    uint64_t options;
    uint64_t vertices;
    uint64_t triangles;
    uint64_t warnings;
    uint64_t warning_bytes;
    uint64_t payload_hash;
    uint64_t header_hash;  // of every byte before it
};
static_assert(sizeof(Header) == 88, "the cache header is 88 bytes with no padding");

constexpr uint64_t kLane[4] = {0x9E3779B97F4A7C15ull, 0xD6E8FEB86659FD93ull, 0xA0761D6478BD642Full,
                               0xE7037ED1A0B428DBull};

uint64_t avalanche(uint64_t x) {
    x ^= x >> 32;
    x *= 0xD6E8FEB86659FD93ull;
    x ^= x >> 32;
    x *= 0xD6E8FEB86659FD93ull;
    x ^= x >> 32;
    return x;
}

uint64_t rotl(uint64_t x, int r) { return (x << r) | (x >> (64 - r)); }

uint64_t load64(const unsigned char* p) {
    uint64_t v;
    std::memcpy(&v, p, 8);
    return v;
}

uint64_t header_hash(const Header& h) { return hash_bytes(&h, offsetof(Header, header_hash), 0x7C0FFEE); }

// Checked a + b and a * b on byte counts.
bool add(uint64_t a, uint64_t b, uint64_t& out) { return !__builtin_add_overflow(a, b, &out); }
bool mul(uint64_t a, uint64_t b, uint64_t& out) { return !__builtin_mul_overflow(a, b, &out); }

// Under the budget: the oldest entries (by last use) are removed.
void prune(const fs::path& dir) {
    std::error_code ec;
    struct Entry {
        fs::path path;
        fs::file_time_type time;
        uintmax_t bytes;
    };
    std::vector<Entry> entries;
    uintmax_t total = 0;
    for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
        const std::string name = it->path().filename().string();
        if (name.rfind("terrain-", 0) != 0) continue;
        const uintmax_t bytes = it->file_size(ec);
        if (ec) continue;
        entries.push_back({it->path(), it->last_write_time(ec), bytes});
        total += bytes;
    }
    if (total <= kDirectoryBudgetBytes) return;
    std::sort(entries.begin(), entries.end(), [](const Entry& a, const Entry& b) { return a.time < b.time; });
    for (const Entry& e : entries) {
        if (total <= kDirectoryBudgetBytes) break;
        if (fs::remove(e.path, ec)) total -= e.bytes;
    }
}

}  // namespace

uint64_t hash_bytes(const void* data, size_t size, uint64_t seed) {
    const auto* p = static_cast<const unsigned char*>(data);
    uint64_t a[4];
    for (int i = 0; i < 4; ++i) a[i] = seed ^ kLane[i] ^ (uint64_t(i) << 56);
    size_t n = size;
    while (n >= 32) {
        for (int i = 0; i < 4; ++i) {
            a[i] = (a[i] ^ load64(p + 8 * i)) * kLane[(i + 1) & 3];
            a[i] ^= a[i] >> 31;
        }
        p += 32;
        n -= 32;
    }
    while (n >= 8) {
        a[0] = (a[0] ^ load64(p)) * kLane[1];
        a[0] ^= a[0] >> 31;
        p += 8;
        n -= 8;
    }
    if (n > 0) {
        unsigned char last[8] = {0, 0, 0, 0, 0, 0, 0, 0};
        std::memcpy(last, p, n);
        a[1] = (a[1] ^ load64(last) ^ (uint64_t(n) << 59)) * kLane[2];
        a[1] ^= a[1] >> 31;
    }
    const uint64_t h = avalanche(a[0]) ^ rotl(avalanche(a[1]), 17) ^ rotl(avalanche(a[2]), 31) ^
                       rotl(avalanche(a[3]), 47) ^ uint64_t(size);
    return avalanche(h + kLane[0]);
}

namespace {

// Chains the bytes of the file into h (and counts them); false when it cannot be read.
bool hash_file_into(const std::string& path, uint64_t& h, uint64_t& bytes, std::string* text = nullptr) {
    std::ifstream in(path, std::ios::binary);
    if (!in) return false;
    std::vector<char> buf(size_t(1) << 20);
    while (in) {
        in.read(buf.data(), std::streamsize(buf.size()));
        const std::streamsize got = in.gcount();
        if (got <= 0) break;
        h = hash_bytes(buf.data(), size_t(got), h);
        bytes += uint64_t(got);
        if (text) text->append(buf.data(), size_t(got));  // (only a .gltf's JSON, bounded by the reader's file limit)
    }
    return !in.bad();
}

// A URI of a glTF file as a path: %XX decoded.
std::string uri_path(const std::string& uri) {
    std::string out;
    for (size_t i = 0; i < uri.size(); ++i) {
        if (uri[i] == '%' && i + 2 < uri.size() && std::isxdigit((unsigned char)uri[i + 1]) && std::isxdigit((unsigned char)uri[i + 2])) {
            out += char(std::stoi(uri.substr(i + 1, 2), nullptr, 16));
            i += 2;
        } else {
            out += uri[i];
        }
    }
    return out;
}

}  // namespace

std::optional<TerrainCacheKey> terrain_cache_key(const std::string& source_path, uint64_t options) {
    TerrainCacheKey key;
    key.options = options;
    uint64_t h = 0x5EED;
    std::string ext = fs::path(source_path).extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    std::string text;
    if (!hash_file_into(source_path, h, key.content_bytes, ext == ".gltf" ? &text : nullptr)) return std::nullopt;
    // A glTF's geometry is in the buffers it names (file.bin beside it): an
    // edited buffer must miss as an edited file does.
    if (ext == ".gltf") {
        const nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
        if (!j.is_object()) return std::nullopt;  // not read here: no cache (the import says what is wrong)
        if (j.contains("buffers") && j["buffers"].is_array())
            for (const nlohmann::json& b : j["buffers"]) {
                if (!b.is_object() || !b.contains("uri") || !b["uri"].is_string()) continue;
                const std::string uri = b["uri"].get<std::string>();
                if (uri.rfind("data:", 0) == 0) continue;  // embedded: hashed with the file
                // As written (assimp opens it so), else %-decoded (as the glTF spec means it).
                fs::path dep = fs::path(source_path).parent_path() / uri;
                std::error_code ec;
                if (!fs::exists(dep, ec)) dep = fs::path(source_path).parent_path() / uri_path(uri);
                uint64_t dep_bytes = 0;
                if (!hash_file_into(dep.string(), h, dep_bytes)) return std::nullopt;  // no cache; the import says why
                h = hash_bytes(&dep_bytes, sizeof dep_bytes, h);
            }
    }
    key.content_hash = h;
    return key;
}

std::string terrain_cache_directory(const TerrainCacheOptions& options) {
    if (!options.enabled) return {};
    if (const char* env = std::getenv("TRAVERSE_CACHE")) {
        const std::string v = env;
        if (v == "off" || v == "0" || v == "no") return {};
    }
    fs::path dir;
    if (!options.directory.empty()) {
        dir = options.directory;
    } else if (const char* own = std::getenv("TRAVERSE_CACHE_DIR"); own && *own) {
        dir = own;
    } else if (const char* xdg = std::getenv("XDG_CACHE_HOME"); xdg && *xdg == '/') {
        dir = fs::path(xdg) / "traverse";
    } else if (const char* home = std::getenv("HOME"); home && *home == '/') {
        dir = fs::path(home) / ".cache" / "traverse";
    } else {
        return {};
    }
    std::error_code ec;
    fs::create_directories(dir, ec);
    if (!fs::is_directory(dir, ec) || ::access(dir.c_str(), W_OK | R_OK | X_OK) != 0) return {};
    return dir.string();
}

std::string terrain_cache_file(const std::string& directory, const TerrainCacheKey& key) {
    const uint64_t fields[3] = {key.content_hash, key.content_bytes, key.options};
    char name[64];
    std::snprintf(name, sizeof name, "terrain-%016llx-v%u.bin",
                  static_cast<unsigned long long>(hash_bytes(fields, sizeof fields)), kFormatVersion);
    return (fs::path(directory) / name).string();
}

std::optional<CachedTerrain> parse_terrain_cache(const uint8_t* data, size_t size, const TerrainCacheKey& key,
                                                 const TerrainLimits& limits, bool check_sums) {
    Header h;
    if (size < sizeof h) return std::nullopt;
    std::memcpy(&h, data, sizeof h);
    if (std::memcmp(h.magic, kMagic, sizeof kMagic) != 0 || h.version != kFormatVersion ||
        h.header_bytes != sizeof(Header))
        return std::nullopt;
    if (check_sums && h.header_hash != header_hash(h)) return std::nullopt;
    if (h.content_hash != key.content_hash || h.content_bytes != key.content_bytes || h.options != key.options)
        return std::nullopt;
    if (h.vertices == 0 || h.vertices >= UINT32_MAX || h.triangles == 0 || h.warnings > kMaxWarnings ||
        h.warning_bytes > kMaxWarningBytes)
        return std::nullopt;
    if (estimate_mesh_bytes(h.vertices, h.triangles) > limits.max_memory_bytes) return std::nullopt;
    uint64_t vertex_bytes = 0, triangle_bytes = 0, expected = 0;
    if (!mul(h.vertices, sizeof(Vec3), vertex_bytes) || !mul(h.triangles, 3 * sizeof(uint32_t), triangle_bytes) ||
        !add(sizeof(Header), h.warning_bytes, expected) || !add(expected, vertex_bytes, expected) ||
        !add(expected, triangle_bytes, expected) || expected != size)
        return std::nullopt;
    const uint8_t* payload = data + sizeof(Header);
    if (check_sums && hash_bytes(payload, size - sizeof(Header), 0xCAC4E) != h.payload_hash) return std::nullopt;

    CachedTerrain out;
    const uint8_t* p = payload;
    const uint8_t* const warnings_end = payload + h.warning_bytes;
    for (uint64_t i = 0; i < h.warnings; ++i) {
        uint64_t n = 0;
        if (warnings_end - p < 8) return std::nullopt;
        std::memcpy(&n, p, 8);
        p += 8;
        if (n > uint64_t(warnings_end - p)) return std::nullopt;
        out.warnings.emplace_back(reinterpret_cast<const char*>(p), size_t(n));
        p += n;
    }
    if (p != warnings_end) return std::nullopt;
    out.mesh.vertices_m.resize(size_t(h.vertices));
    std::memcpy(static_cast<void*>(out.mesh.vertices_m.data()), p, size_t(vertex_bytes));
    p += vertex_bytes;
    out.mesh.triangles.resize(size_t(h.triangles));
    std::memcpy(static_cast<void*>(out.mesh.triangles.data()), p, size_t(triangle_bytes));
    for (const Vec3& v : out.mesh.vertices_m)
        if (!v.allFinite()) return std::nullopt;
    for (const auto& t : out.mesh.triangles)
        if (t[0] >= h.vertices || t[1] >= h.vertices || t[2] >= h.vertices) return std::nullopt;
    return out;
}

std::optional<CachedTerrain> read_terrain_cache(const std::string& cache_file, const TerrainCacheKey& key,
                                                const TerrainLimits& limits) {
    std::ifstream in(cache_file, std::ios::binary);
    if (!in) return std::nullopt;
    Header h;
    if (!in.read(reinterpret_cast<char*>(&h), sizeof h)) return std::nullopt;
    // The size the header claims, before allocating for it.
    if (h.header_hash != header_hash(h) || h.content_hash != key.content_hash ||
        estimate_mesh_bytes(h.vertices, h.triangles) > limits.max_memory_bytes)
        return std::nullopt;
    std::error_code ec;
    const uintmax_t size = fs::file_size(cache_file, ec);
    if (ec || size < sizeof h || size > (uintmax_t(16) << 30)) return std::nullopt;
    std::vector<uint8_t> bytes;
    try {
        bytes.resize(size_t(size));
    } catch (const std::bad_alloc&) {
        return std::nullopt;
    }
    std::memcpy(bytes.data(), &h, sizeof h);
    if (!in.read(reinterpret_cast<char*>(bytes.data() + sizeof h), std::streamsize(size - sizeof h)))
        return std::nullopt;
    std::optional<CachedTerrain> r = parse_terrain_cache(bytes.data(), bytes.size(), key, limits, true);
    if (r) fs::last_write_time(cache_file, fs::file_time_type::clock::now(), ec);  // last use, for pruning
    return r;
}

std::vector<uint8_t> terrain_cache_bytes(const TerrainCacheKey& key, const CachedTerrain& entry) {
    Header h{};
    std::memcpy(h.magic, kMagic, sizeof kMagic);
    h.version = kFormatVersion;
    h.header_bytes = sizeof(Header);
    h.content_hash = key.content_hash;
    h.content_bytes = key.content_bytes;
    h.options = key.options;
    h.vertices = entry.mesh.vertices_m.size();
    h.triangles = entry.mesh.triangles.size();
    const size_t nw = std::min<size_t>(entry.warnings.size(), kMaxWarnings);
    h.warnings = nw;
    for (size_t i = 0; i < nw; ++i) h.warning_bytes += 8 + std::min<size_t>(entry.warnings[i].size(), 4096);
    const size_t vertex_bytes = entry.mesh.vertices_m.size() * sizeof(Vec3);
    const size_t triangle_bytes = entry.mesh.triangles.size() * 3 * sizeof(uint32_t);
    std::vector<uint8_t> out(sizeof(Header) + size_t(h.warning_bytes) + vertex_bytes + triangle_bytes);
    uint8_t* p = out.data() + sizeof(Header);
    for (size_t i = 0; i < nw; ++i) {
        const uint64_t n = std::min<size_t>(entry.warnings[i].size(), 4096);
        std::memcpy(p, &n, 8);
        std::memcpy(p + 8, entry.warnings[i].data(), size_t(n));
        p += 8 + n;
    }
    std::memcpy(p, entry.mesh.vertices_m.data(), vertex_bytes);
    p += vertex_bytes;
    std::memcpy(p, entry.mesh.triangles.data(), triangle_bytes);
    h.payload_hash = hash_bytes(out.data() + sizeof(Header), out.size() - sizeof(Header), 0xCAC4E);
    h.header_hash = header_hash(h);
    std::memcpy(out.data(), &h, sizeof h);
    return out;
}

bool write_terrain_cache(const std::string& cache_file, const TerrainCacheKey& key, const CachedTerrain& entry) {
    std::error_code ec;
    const fs::path target(cache_file);
    std::random_device rd;
    const fs::path tmp = target.parent_path() / (".tmp-" + std::to_string(::getpid()) + "-" + std::to_string(rd()) +
                                                 "-" + target.filename().string());
    bool ok = false;
    try {
        const std::vector<uint8_t> bytes = terrain_cache_bytes(key, entry);
        std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
        out.write(reinterpret_cast<const char*>(bytes.data()), std::streamsize(bytes.size()));
        out.close();
        ok = bool(out);
    } catch (const std::exception&) {
        ok = false;
    }
    if (ok) {
        fs::rename(tmp, target, ec);
        ok = !ec;
    }
    if (!ok) {
        fs::remove(tmp, ec);
        return false;
    }
    prune(target.parent_path());
    return true;
}

}  // namespace traverse
