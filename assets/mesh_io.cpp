#include "assets/mesh_io.hpp"

#include "assets/mesh_import.hpp"

namespace traverse {

Loaded<MeshData> load_mesh(const std::string& path) {
    MeshImportOptions opt;
    opt.normals = true;
    Loaded<ImportedMesh> im = import_mesh(path, opt);
    Loaded<MeshData> out;
    out.errors = std::move(im.errors);
    out.warnings = std::move(im.warnings);
    if (!im.ok()) return out;
    MeshData m;
    m.positions.reserve(im.value->vertices_m.size());
    for (const Vec3& p : im.value->vertices_m) m.positions.push_back(p.cast<float>());
    m.normals = std::move(im.value->normals);
    m.indices.reserve(3 * im.value->triangles.size());
    for (const auto& t : im.value->triangles) m.indices.insert(m.indices.end(), t.begin(), t.end());
    out.value = std::move(m);
    return out;
}

}  // namespace traverse
