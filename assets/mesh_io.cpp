#include "assets/mesh_io.hpp"

#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <filesystem>

namespace traverse {

Loaded<MeshData> load_mesh(const std::string& path) {
    Loaded<MeshData> out;
    if (!std::filesystem::exists(path)) {
        out.errors.push_back({path, 0, 0, "", "the mesh file does not exist"});
        return out;
    }
    Assimp::Importer importer;
    const aiScene* sc = importer.ReadFile(path, aiProcess_Triangulate | aiProcess_JoinIdenticalVertices |
                                                    aiProcess_GenSmoothNormals | aiProcess_PreTransformVertices |
                                                    aiProcess_SortByPType);
    if (!sc || !sc->mRootNode) {
        out.errors.push_back({path, 0, 0, "", std::string("cannot read the mesh: ") + importer.GetErrorString()});
        return out;
    }
    MeshData m;
    for (unsigned i = 0; i < sc->mNumMeshes; ++i) {
        const aiMesh* am = sc->mMeshes[i];
        if (!(am->mPrimitiveTypes & aiPrimitiveType_TRIANGLE)) continue;
        const uint32_t base = uint32_t(m.positions.size());
        for (unsigned v = 0; v < am->mNumVertices; ++v) {
            const aiVector3D& p = am->mVertices[v];
            m.positions.emplace_back(p.x, p.y, p.z);
            if (am->mNormals) {
                const aiVector3D& n = am->mNormals[v];
                m.normals.emplace_back(n.x, n.y, n.z);
            } else {
                m.normals.emplace_back(0.0f, 0.0f, 1.0f);
            }
        }
        for (unsigned f = 0; f < am->mNumFaces; ++f) {
            const aiFace& face = am->mFaces[f];
            if (face.mNumIndices != 3) continue;
            for (int k = 0; k < 3; ++k) m.indices.push_back(base + face.mIndices[k]);
        }
    }
    if (m.indices.empty()) {
        out.errors.push_back({path, 0, 0, "", "the mesh file holds no triangles"});
        return out;
    }
    out.value = std::move(m);
    return out;
}

}  // namespace traverse
