// Pre-checks, before assimp reads a mesh file (every import goes through
// them: assets/mesh_import.cpp; internal to assets/).
//
// assimp 5.2's PLY and OFF readers trust the counts in the file header: a
// header promising more elements than the file holds, or two "vertex"
// elements, makes them write past their buffers (heap corruption, CVE
// JVN42386607), crash or spin for minutes (OutOfMemory.off). These files are
// checked here, by content (a PLY need not be named .ply), before assimp sees
// them. Collada: assimp trusts <accessor count= stride=> and reads past a
// shorter array. The child-process import contains whatever these miss.
#pragma once

#include <string>

namespace traverse {

// Empty when the file is fine or not one of these formats (PLY by content,
// OFF by its keyword, Collada by the .dae name); else what is wrong.
std::string mesh_precheck(const std::string& path);

}  // namespace traverse
