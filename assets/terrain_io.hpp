// Terrain readers: meshes through assimp (OBJ, PLY, STL, glTF/GLB, Collada,
// ...), the PNG16 DEM descriptor (*.dem.json) and GeoTIFF DEMs through GDAL.
// All return site-frame metres, z up.
#pragma once

#include "assets/diagnostics.hpp"
#include "sim/terrain.hpp"

#include <string>

namespace traverse {

// Picks the reader by the file name: *.dem.json -> DEM descriptor,
// *.tif/*.tiff -> GeoTIFF, anything else -> assimp.
Loaded<TerrainMesh> load_terrain_mesh(const std::string& path);
// load_terrain_mesh, then Terrain::build (the spatial index).
Loaded<Terrain> load_terrain(const std::string& path);

}  // namespace traverse
