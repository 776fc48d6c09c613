// Mesh files (OBJ, STL, PLY, glTF, COLLADA, ... through assimp) read into a
// plain triangle list: the rover's visual meshes for rendering. Read through
// the same safe import as terrains (assets/mesh_import.hpp: pre-checks,
// limits, assimp in a child process), so a broken mesh is an error, never a
// crash.
#pragma once

#include "assets/diagnostics.hpp"

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

namespace traverse {

struct MeshData {
    std::vector<Eigen::Vector3f> positions;  // the file's own frame and units
    std::vector<Eigen::Vector3f> normals;    // unit, per vertex
    std::vector<uint32_t> indices;           // 3 per triangle
};

// Reads every mesh of the file, node transforms applied, triangulated.
Loaded<MeshData> load_mesh(const std::string& path);

}  // namespace traverse
