// The one way a mesh file is read through assimp, for terrains and rover
// visuals alike: the file checks, the pre-checks of the formats whose assimp
// readers trust their headers (assets/mesh_precheck.hpp), the size limits,
// one lock around assimp's process-wide logger, and errors naming the file.
//
// assimp runs in a child process: an import server forked at the first
// import and kept for the next ones. It imports, walks the scene and writes
// the merged triangles back through a socket; the parent checks what comes
// back (counts, indices) and turns a crash, a signal, an early exit or a
// timeout of the child into an error ("assimp crashed (signal 6, Aborted)
// reading the mesh: ..."), so a malformed file the pre-checks do not know
// about cannot take Traverse down; the next import forks a new server.
// Imports are serialised (one server, one assimp logger). Costs are in
// tests/bench/README.md.
#pragma once

#include "assets/diagnostics.hpp"
#include "sim/types.hpp"

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace traverse {

struct MeshImportOptions {
    // Turn the y-up formats (glTF by specification, Collada) to z-up: terrains
    // (the site frame is z up). Visuals keep the file's own frame.
    bool y_up_to_z_up = false;
    // Per-vertex unit normals (visuals): the file's, or smooth ones made by
    // assimp where it has none.
    bool normals = false;
    // Refused before merging when the estimate (estimate_mesh_bytes in
    // terrain_io.hpp) passes this.
    uint64_t max_memory_bytes = uint64_t(8) << 30;
    // The child is killed after this long; 0 = by the file size (30 s plus
    // 0.5 s per MB, several times assimp's slowest text parse).
    double timeout_s = 0.0;
    // Only the crash-containment tests turn these off, to hand assimp a
    // file it crashes on.
    bool prechecks = true;
};

struct ImportedMesh {
    std::vector<Vec3> vertices_m;                    // every mesh of the scene, node transforms applied
    std::vector<Eigen::Vector3f> normals;            // one per vertex when asked, else empty
    std::vector<std::array<uint32_t, 3>> triangles;  // points and lines dropped
};

Loaded<ImportedMesh> import_mesh(const std::string& path, const MeshImportOptions& options = {});

// Where assimp runs. The child process is the default; in-process is for the
// libFuzzer targets (coverage and the sanitizers must see inside the import,
// tests/fuzz/README.md) and the regression replay of their inputs. If fork
// fails the import runs in-process, with a warning.
enum class MeshImportIsolation { ChildProcess, InProcess };
MeshImportIsolation mesh_import_isolation();
void set_mesh_import_isolation(MeshImportIsolation isolation);

// Sets the isolation for its lifetime (tests).
class ScopedMeshImportIsolation {
public:
    explicit ScopedMeshImportIsolation(MeshImportIsolation isolation) : saved_(mesh_import_isolation()) {
        set_mesh_import_isolation(isolation);
    }
    ~ScopedMeshImportIsolation() { set_mesh_import_isolation(saved_); }
    ScopedMeshImportIsolation(const ScopedMeshImportIsolation&) = delete;
    ScopedMeshImportIsolation& operator=(const ScopedMeshImportIsolation&) = delete;

private:
    MeshImportIsolation saved_;
};

}  // namespace traverse
