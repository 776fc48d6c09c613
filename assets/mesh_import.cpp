// The safe mesh import (mesh_import.hpp): file checks and pre-checks here,
// assimp and the scene walk in read_scene(), run in a forked import server
// whose results come back through a socket in a small binary record.
//
// Why fork and not a helper executable: the library is used by the CLI, the
// tests and the benchmarks alike, none of which need to know where a helper
// binary lives, and a fork shares the loaded assimp. Why one server for the
// process rather than a child per file: a fresh child pays a page fault for
// every page assimp touches (its buffers are new to it; in-process they are
// reused from the heap), which on this VM was ~0.3 s for a one-triangle OBJ
// (assimp fills a 16 MB read buffer); the server pays that once. A server
// that crashed, hung or was killed is reaped and the next import forks a new
// one. The child serves only imports and _exit()s, so it flushes no stdio of
// the parent's and runs no atexit handlers.
#include "assets/mesh_import.hpp"

#include "assets/json_util.hpp"
#include "assets/mesh_precheck.hpp"
#include "assets/terrain_detail.hpp"
#include "assets/terrain_io.hpp"

#include <assimp/DefaultLogger.hpp>
#include <assimp/Importer.hpp>
#include <assimp/LogStream.hpp>
#include <assimp/config.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <mutex>
#include <new>
#include <optional>

namespace traverse {

namespace {

using terrain_detail::ends_with;
using terrain_detail::with_commas;

constexpr uint64_t kMaxMeshTriangles = 50'000'000;
constexpr int kMaxNodeDepth = 1'000;
constexpr uint64_t kMaxNodeVisits = 1'000'000;

Diagnostic diag(const std::string& file, std::string message) { return terrain_detail::diag(file, std::move(message)); }

Loaded<ImportedMesh> failure(const std::string& file, std::string message) {
    return terrain_detail::failure<ImportedMesh>(file, std::move(message));
}

std::atomic<MeshImportIsolation> g_isolation{MeshImportIsolation::ChildProcess};

// The scene's y-up (glTF by specification, Collada by assimp's convention) or z-up.
bool is_y_up_format(const std::string& lower_path) {
    return ends_with(lower_path, ".gltf") || ends_with(lower_path, ".glb") || ends_with(lower_path, ".dae");
}

using Mat4 = Eigen::Matrix4d;

Mat4 to_eigen(const aiMatrix4x4& m) {
    Mat4 out;
    out << m.a1, m.a2, m.a3, m.a4, m.b1, m.b2, m.b3, m.b4, m.c1, m.c2, m.c3, m.c4, m.d1, m.d2, m.d3, m.d4;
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
// only there), so nothing reaches stdout. In-process imports are serialised
// by a mutex because of that singleton; a fork happens under the same mutex,
// so no child starts with another thread's half-installed logger.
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

// assimp's import and the walk of its scene: every mesh instance placed by
// the node hierarchy (transforms accumulated in double so a DTM at z =
// -3,900 m keeps its precision), merged into one list. The caller holds the
// assimp mutex (in-process) or is the child.
Loaded<ImportedMesh> read_scene(const std::string& path, const MeshImportOptions& opt) {
    ScopedAssimpLog log;
    Assimp::Importer importer;
    importer.SetPropertyInteger(AI_CONFIG_PP_SBP_REMOVE, aiPrimitiveType_POINT | aiPrimitiveType_LINE);
    // Collada's <up_axis>: assimp 5.2 rotates Z_UP scenes into y-up unless told
    // not to; keep the file's own axes (y_up_to_z_up decides what they mean).
    importer.SetPropertyBool(AI_CONFIG_IMPORT_COLLADA_IGNORE_UP_DIRECTION, false);
    unsigned flags = aiProcess_Triangulate | aiProcess_JoinIdenticalVertices | aiProcess_SortByPType |
                     aiProcess_ValidateDataStructure;
    if (opt.normals) flags |= aiProcess_GenSmoothNormals;

    const aiScene* scene = nullptr;
    try {
        scene = importer.ReadFile(path, flags);
    } catch (const std::bad_alloc&) {
        return failure(path, "out of memory while importing (is the file corrupt?)");
    } catch (const std::exception& e) {
        return failure(path, std::string("import failed: ") + e.what());
    } catch (...) {
        return failure(path, "import failed with an unknown error");
    }
    if (!scene) {
        std::string why = importer.GetErrorString();
        while (!why.empty() && std::isspace(static_cast<unsigned char>(why.back()))) why.pop_back();
        if (why.empty()) why = "unknown error";
        // SortByPType removing every point/line mesh leaves nothing to validate.
        const std::string lw = ascii_lower(why);
        if (lw.find("no meshes") != std::string::npos || lw.find("mnummeshes") != std::string::npos ||
            lw.find("no faces") != std::string::npos)
            return failure(path, "no triangles: nothing but points, lines or empty meshes (assimp: " + why + ")");
        return failure(path, "cannot read the mesh: " + why);
    }
    if (!scene->mRootNode || scene->mNumMeshes == 0 || !scene->mMeshes)
        return failure(path, "no triangles: the file holds no surface (only points, lines or nothing)");

    // Pass 1: walk the node tree (instances), count triangles, check the meshes.
    struct Instance {
        unsigned mesh;
        Mat4 T_out_mesh;
    };
    std::vector<Instance> instances;
    uint64_t total_tris = 0, total_verts = 0;
    struct Frame {
        const aiNode* node;
        Mat4 T;
        int depth;
    };
    const Mat4 y_up_to_z_up = (Mat4() << 1, 0, 0, 0, 0, 0, -1, 0, 0, 1, 0, 0, 0, 0, 0, 1).finished();
    const Mat4 root = opt.y_up_to_z_up && is_y_up_format(ascii_lower(path)) ? y_up_to_z_up : Mat4::Identity();
    std::vector<Frame> stack{{scene->mRootNode, root, 0}};
    uint64_t visits = 0;
    while (!stack.empty()) {
        Frame f = stack.back();
        stack.pop_back();
        if (++visits > kMaxNodeVisits || f.depth > kMaxNodeDepth)
            return failure(path, "the scene's node tree is too deep or too large (recursive nodes?)");
        const Mat4 T = f.T * to_eigen(f.node->mTransformation);
        for (unsigned k = 0; k < f.node->mNumMeshes; ++k) {
            const unsigned m = f.node->mMeshes[k];
            if (m >= scene->mNumMeshes || !scene->mMeshes[m])
                return failure(path, "a node refers to mesh " + std::to_string(m) + " which does not exist");
            const aiMesh* mesh = scene->mMeshes[m];
            uint64_t tris = 0;
            for (unsigned t = 0; t < mesh->mNumFaces; ++t) tris += mesh->mFaces[t].mNumIndices == 3 ? 1 : 0;
            if (tris == 0) continue;
            total_tris += tris;
            total_verts += mesh->mNumVertices;
            if (total_tris > kMaxMeshTriangles)
                return failure(path, "the scene has more than " + with_commas(kMaxMeshTriangles) +
                                         " triangles; decimate or tile the mesh");
            instances.push_back({m, T});
        }
        for (unsigned k = f.node->mNumChildren; k-- > 0;) {
            if (f.node->mChildren[k]) stack.push_back({f.node->mChildren[k], T, f.depth + 1});
        }
    }
    if (instances.empty()) return failure(path, "no triangles: the file holds only points or lines");
    if (total_verts >= UINT32_MAX) return failure(path, "too many vertices for 32-bit indices");
    {
        TerrainLimits limits;
        limits.max_memory_bytes = opt.max_memory_bytes;
        if (const std::string problem = terrain_detail::check_memory(
                estimate_mesh_bytes(total_verts, total_tris), limits,
                "the mesh (" + with_commas(total_tris) + " triangles)");
            !problem.empty())
            return failure(path, problem);
    }

    // Pass 2: transform and merge.
    Loaded<ImportedMesh> out;
    ImportedMesh merged;
    try {
        merged.vertices_m.reserve(size_t(total_verts));
        if (opt.normals) merged.normals.reserve(size_t(total_verts));
        merged.triangles.reserve(size_t(total_tris));
    } catch (const std::bad_alloc&) {
        return failure(path, "out of memory for " + with_commas(total_tris) + " triangles");
    }
    for (const Instance& inst : instances) {
        const aiMesh* mesh = scene->mMeshes[inst.mesh];
        if (!mesh->mVertices) return failure(path, mesh_name(mesh, inst.mesh) + " has faces but no vertex positions");
        const auto base = uint32_t(merged.vertices_m.size());
        const Eigen::Matrix3d N = inst.T_out_mesh.topLeftCorner<3, 3>().inverse().transpose();
        for (unsigned v = 0; v < mesh->mNumVertices; ++v) {
            const aiVector3D& p = mesh->mVertices[v];
            const Eigen::Vector4d q = inst.T_out_mesh * Eigen::Vector4d(p.x, p.y, p.z, 1.0);
            if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z) || !q.allFinite())
                return failure(path, mesh_name(mesh, inst.mesh) + ": vertex " + std::to_string(v) +
                                         " has a non-finite coordinate (NaN or infinity)");
            const double w = q.w() != 0.0 ? q.w() : 1.0;
            merged.vertices_m.emplace_back(q.x() / w, q.y() / w, q.z() / w);
            if (opt.normals) {
                Eigen::Vector3f n(0.0f, 0.0f, 1.0f);
                if (mesh->mNormals) {
                    const aiVector3D& a = mesh->mNormals[v];
                    const Eigen::Vector3d t = N * Eigen::Vector3d(a.x, a.y, a.z);
                    if (t.allFinite() && t.norm() > 1e-12) n = t.normalized().cast<float>();
                }
                merged.normals.push_back(n);
            }
        }
        for (unsigned t = 0; t < mesh->mNumFaces; ++t) {
            const aiFace& face = mesh->mFaces[t];
            if (face.mNumIndices != 3) continue;
            for (int k = 0; k < 3; ++k) {
                if (face.mIndices[k] >= mesh->mNumVertices)
                    return failure(path, mesh_name(mesh, inst.mesh) + ": face " + std::to_string(t) +
                                             " has vertex index " + std::to_string(face.mIndices[k]) +
                                             " out of range (the mesh has " + std::to_string(mesh->mNumVertices) +
                                             " vertices)");
            }
            merged.triangles.push_back({base + face.mIndices[0], base + face.mIndices[1], base + face.mIndices[2]});
        }
    }
    // assimp drops broken faces or vertices with only a log line (glTF indices
    // out of range, accessor counts that do not fit the primitive mode): that
    // surface would have holes nobody asked for, so it is refused. Other log
    // lines (a missing material, ...) do not touch geometry: warnings.
    for (const auto* lines : {&log.errors(), &log.warnings()}) {
        for (const std::string& raw : *lines) {
            const std::string m = strip_assimp_prefix(raw);
            const std::string lm = ascii_lower(m);
            if (lm.find("out-of-range") != std::string::npos || lm.find("out of range") != std::string::npos)
                return failure(path, "indices out of range: " + m);
            if (lm.find("were dropped") != std::string::npos) return failure(path, "broken geometry: " + m);
            if (out.warnings.size() < 10) out.warnings.push_back(diag(path, "assimp: " + m));
        }
    }
    if (scene->mFlags & AI_SCENE_FLAGS_INCOMPLETE)
        out.warnings.push_back(diag(path, "assimp marked the scene incomplete; some parts may be missing"));
    out.value = std::move(merged);
    return out;
}

// ------------------------------------------------------------ the child ----
//
// A request (parent to server): the path's length and bytes, the flags
// (bit 0 y_up_to_z_up, bit 1 normals) and max_memory_bytes, as u64s.
// The record the server writes back: "TVMI", the diagnostics (errors then
// warnings: counts, then per diagnostic line, column and three strings), a
// has-value byte, then vertex, normal and triangle counts and the arrays as
// they are in memory (same machine, same build).

constexpr char kMagic[4] = {'T', 'V', 'M', 'I'};

class RecordWriter {
public:
    explicit RecordWriter(int fd) : fd_(fd) {}
    bool ok() const { return ok_; }
    void bytes(const void* p, size_t n) {
        const char* c = static_cast<const char*>(p);
        while (ok_ && n > 0) {
            const ssize_t w = ::write(fd_, c, n);
            if (w < 0 && errno == EINTR) continue;
            if (w <= 0) {
                ok_ = false;
                return;
            }
            c += w;
            n -= size_t(w);
        }
    }
    void u64(uint64_t v) { bytes(&v, sizeof v); }
    void str(const std::string& s) {
        u64(s.size());
        bytes(s.data(), s.size());
    }

private:
    int fd_;
    bool ok_ = true;
};

void write_record(int fd, const Loaded<ImportedMesh>& r) {
    RecordWriter w(fd);
    w.bytes(kMagic, 4);
    for (const auto* list : {&r.errors, &r.warnings}) {
        w.u64(list->size());
        for (const Diagnostic& d : *list) {
            w.u64(uint64_t(int64_t(d.line)));
            w.u64(uint64_t(int64_t(d.column)));
            w.str(d.file);
            w.str(d.where);
            w.str(d.message);
        }
    }
    const uint8_t has = r.value ? 1 : 0;
    w.bytes(&has, 1);
    if (!r.value) return;
    const ImportedMesh& m = *r.value;
    w.u64(m.vertices_m.size());
    w.u64(m.normals.size());
    w.u64(m.triangles.size());
    w.bytes(m.vertices_m.data(), m.vertices_m.size() * sizeof(Vec3));
    w.bytes(m.normals.data(), m.normals.size() * sizeof(Eigen::Vector3f));
    w.bytes(m.triangles.data(), m.triangles.size() * sizeof(std::array<uint32_t, 3>));
}

// Reads the child's record from the pipe, waiting at most until `deadline`.
class RecordReader {
public:
    using Clock = std::chrono::steady_clock;
    RecordReader(int fd, Clock::time_point deadline) : fd_(fd), deadline_(deadline) {}
    bool timed_out() const { return timed_out_; }
    bool ok() const { return ok_; }
    bool bytes(void* p, size_t n) {
        char* c = static_cast<char*>(p);
        while (ok_ && n > 0) {
            const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline_ - Clock::now()).count();
            if (left <= 0) {
                timed_out_ = true;
                ok_ = false;
                break;
            }
            pollfd pfd{fd_, POLLIN, 0};
            const int pr = ::poll(&pfd, 1, int(std::min<long long>(left, 1000)));
            if (pr < 0 && errno == EINTR) continue;
            if (pr < 0) {
                ok_ = false;
                break;
            }
            if (pr == 0) continue;
            const ssize_t got = ::read(fd_, c, n);
            if (got < 0 && (errno == EINTR || errno == EAGAIN)) continue;
            if (got <= 0) {  // end of file before the record ended: the child died
                ok_ = false;
                break;
            }
            c += got;
            n -= size_t(got);
        }
        return ok_;
    }
    bool u64(uint64_t& v) { return bytes(&v, sizeof v); }
    bool str(std::string& s, uint64_t max_bytes) {
        uint64_t n = 0;
        if (!u64(n) || n > max_bytes) return ok_ = false;
        s.resize(size_t(n));
        return bytes(s.data(), s.size());
    }

private:
    int fd_;
    Clock::time_point deadline_;
    bool ok_ = true;
    bool timed_out_ = false;
};

// The record, checked as untrusted input (a child that went wrong may have
// written anything): counts against the limits, indices against the vertices.
// Empty optional = a malformed record.
std::optional<Loaded<ImportedMesh>> read_record(RecordReader& in) {
    Loaded<ImportedMesh> r;
    char magic[4];
    if (!in.bytes(magic, 4) || std::memcmp(magic, kMagic, 4) != 0) return std::nullopt;
    for (auto* list : {&r.errors, &r.warnings}) {
        uint64_t n = 0;
        if (!in.u64(n) || n > 10'000) return std::nullopt;
        for (uint64_t i = 0; i < n; ++i) {
            Diagnostic d;
            uint64_t line = 0, column = 0;
            if (!in.u64(line) || !in.u64(column) || !in.str(d.file, 1 << 16) || !in.str(d.where, 1 << 16) ||
                !in.str(d.message, 1 << 20))
                return std::nullopt;
            d.line = int(int64_t(line));
            d.column = int(int64_t(column));
            list->push_back(std::move(d));
        }
    }
    uint8_t has = 0;
    if (!in.bytes(&has, 1) || has > 1) return std::nullopt;
    if (has) {
        uint64_t nv = 0, nn = 0, nt = 0;
        if (!in.u64(nv) || !in.u64(nn) || !in.u64(nt)) return std::nullopt;
        if (nv >= UINT32_MAX || nt > kMaxMeshTriangles || (nn != 0 && nn != nv)) return std::nullopt;
        ImportedMesh m;
        m.vertices_m.resize(size_t(nv));
        m.normals.resize(size_t(nn));
        m.triangles.resize(size_t(nt));
        if (!in.bytes(static_cast<void*>(m.vertices_m.data()), m.vertices_m.size() * sizeof(Vec3)) ||
            !in.bytes(static_cast<void*>(m.normals.data()), m.normals.size() * sizeof(Eigen::Vector3f)) ||
            !in.bytes(static_cast<void*>(m.triangles.data()), m.triangles.size() * sizeof(std::array<uint32_t, 3>)))
            return std::nullopt;
        for (const auto& t : m.triangles)
            if (t[0] >= nv || t[1] >= nv || t[2] >= nv) return std::nullopt;
        r.value = std::move(m);
    }
    if (!r.value && r.errors.empty()) return std::nullopt;
    return r;
}

std::string signal_text(int sig) {
    const char* name = strsignal(sig);
    return "signal " + std::to_string(sig) + (name ? std::string(", ") + name : std::string());
}

std::string format_seconds(double s) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.0f", s);
    return buf;
}

Loaded<ImportedMesh> read_in_process(const std::string& path, const MeshImportOptions& opt) {
    std::lock_guard<std::mutex> lock(assimp_mutex());
    return read_scene(path, opt);
}

// Blocking reads of the request, in the server.
bool read_exact(int fd, void* p, size_t n) {
    char* c = static_cast<char*>(p);
    while (n > 0) {
        const ssize_t got = ::read(fd, c, n);
        if (got < 0 && errno == EINTR) continue;
        if (got <= 0) return false;
        c += got;
        n -= size_t(got);
    }
    return true;
}

// The server's loop: one request, one record, until the parent closes its end.
[[noreturn]] void serve(int fd) {
    for (;;) {
        uint64_t n = 0, flags = 0, max_bytes = 0;
        if (!read_exact(fd, &n, 8) || n > (1 << 20)) ::_exit(0);
        std::string path(size_t(n), '\0');
        if (!read_exact(fd, path.data(), path.size()) || !read_exact(fd, &flags, 8) || !read_exact(fd, &max_bytes, 8))
            ::_exit(0);
        MeshImportOptions opt;
        opt.y_up_to_z_up = (flags & 1) != 0;
        opt.normals = (flags & 2) != 0;
        opt.max_memory_bytes = max_bytes;
        try {
            write_record(fd, read_scene(path, opt));
        } catch (...) {
            ::_exit(3);
        }
    }
}

bool send_all(int fd, const void* p, size_t n) {
    const char* c = static_cast<const char*>(p);
    while (n > 0) {
        const ssize_t w = ::send(fd, c, n, MSG_NOSIGNAL);
        if (w < 0 && errno == EINTR) continue;
        if (w <= 0) return false;
        c += w;
        n -= size_t(w);
    }
    return true;
}

// The import server of this process; guarded by assimp_mutex().
struct ImportServer {
    pid_t pid = -1;
    int fd = -1;         // the parent's end of the socket pair
    pid_t owner = -1;    // the process that forked it (a forked copy of the parent must not share it)
};
ImportServer g_server;

// Reaps the server (killed first when `kill_first`); returns its wait status.
int stop_server(bool kill_first) {
    int status = 0;
    if (g_server.owner == ::getpid() && g_server.pid > 0) {
        if (kill_first) ::kill(g_server.pid, SIGKILL);
        ::close(g_server.fd);
        while (::waitpid(g_server.pid, &status, 0) < 0 && errno == EINTR) {
        }
    }
    g_server = ImportServer{};
    return status;
}

// A live server, forked if there is none (or it has exited); 0 or errno.
int ensure_server() {
    if (g_server.owner == ::getpid() && g_server.pid > 0) {
        int status = 0;
        if (::waitpid(g_server.pid, &status, WNOHANG) == 0) return 0;  // still running
        ::close(g_server.fd);
        g_server = ImportServer{};
    }
    g_server = ImportServer{};  // none, or a copy inherited from a parent process: not ours
    int sv[2];
    if (::socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, sv) != 0) return errno;
    const pid_t pid = ::fork();
    if (pid == 0) {
        // The server: no other thread exists here, and the mutex copied
        // locked is never taken again. It dies with the parent, and a parent
        // that stopped reading must not leave it blocked on SIGPIPE.
        ::prctl(PR_SET_PDEATHSIG, SIGKILL);
        ::signal(SIGPIPE, SIG_IGN);
        ::close(sv[0]);
        serve(sv[1]);
    }
    const int err = errno;
    ::close(sv[1]);
    if (pid < 0) {
        ::close(sv[0]);
        return err;
    }
    g_server = {pid, sv[0], ::getpid()};
    return 0;
}

Loaded<ImportedMesh> read_in_child(const std::string& path, const MeshImportOptions& opt, uintmax_t file_bytes) {
    const double timeout_s = opt.timeout_s > 0 ? opt.timeout_s : 30.0 + 0.5 * double(file_bytes) / 1e6;
    std::unique_lock<std::mutex> lock(assimp_mutex());
    // A server that died between requests (killed, or its forking thread
    // exited) is replaced once.
    bool sent = false;
    int err = 0;
    for (int attempt = 0; attempt < 2 && !sent; ++attempt) {
        if ((err = ensure_server()) != 0) break;
        const uint64_t n = path.size(), flags = (opt.y_up_to_z_up ? 1u : 0u) | (opt.normals ? 2u : 0u),
                       max_bytes = opt.max_memory_bytes;
        sent = send_all(g_server.fd, &n, 8) && send_all(g_server.fd, path.data(), path.size()) &&
               send_all(g_server.fd, &flags, 8) && send_all(g_server.fd, &max_bytes, 8);
        if (!sent) stop_server(true);
    }
    if (!sent) {
        lock.unlock();
        Loaded<ImportedMesh> r = read_in_process(path, opt);
        r.warnings.push_back(diag(path, std::string("cannot start a child process for the import (") +
                                            std::strerror(err ? err : EPIPE) + "); read in-process, uncontained"));
        return r;
    }
    RecordReader reader(g_server.fd, RecordReader::Clock::now() +
                                         std::chrono::milliseconds(int64_t(std::min(timeout_s, 1e6) * 1000.0)));
    std::optional<Loaded<ImportedMesh>> record;
    try {
        record = read_record(reader);
    } catch (const std::bad_alloc&) {
        record.reset();
    }
    if (record) return std::move(*record);  // the server stays for the next import
    const bool timed_out = reader.timed_out();
    const int status = stop_server(true);
    if (timed_out)
        return failure(path, "assimp did not finish reading the mesh within " + format_seconds(timeout_s) +
                                 " s and was stopped: the file is malformed (or far too large)");
    if (WIFSIGNALED(status) && WTERMSIG(status) != SIGKILL)
        return failure(path, "assimp crashed (" + signal_text(WTERMSIG(status)) +
                                 ") reading the mesh: the file is malformed; repair or re-export it");
    if (WIFSIGNALED(status))
        return failure(path, "the mesh import was killed (" + signal_text(WTERMSIG(status)) +
                                 "): out of memory? the file is malformed or far too large");
    return failure(path, "the mesh import stopped (exit status " +
                             std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : -1) +
                             ") without a result: the file is malformed");
}

}  // namespace

MeshImportIsolation mesh_import_isolation() { return g_isolation.load(); }
void set_mesh_import_isolation(MeshImportIsolation isolation) { g_isolation.store(isolation); }

Loaded<ImportedMesh> import_mesh(const std::string& path, const MeshImportOptions& opt) {
    if (const std::string problem = terrain_detail::check_input_file(path); !problem.empty())
        return failure(path, problem);
    if (opt.prechecks)
        if (const std::string problem = mesh_precheck(path); !problem.empty())
            return failure(path, "cannot read the mesh: " + problem);
    std::error_code ec;
    const uintmax_t bytes = std::filesystem::file_size(path, ec);
    try {
        if (mesh_import_isolation() == MeshImportIsolation::InProcess) return read_in_process(path, opt);
        return read_in_child(path, opt, ec ? 0 : bytes);
    } catch (const std::bad_alloc&) {
        return failure(path, "out of memory while reading the mesh");
    }
}

}  // namespace traverse
