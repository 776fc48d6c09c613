// URDF rover models (ROS's robot description format), read with urdfdom: a
// rocker-bogie is recognised from the kinematic tree, its pivots, wheel
// centres and joint axis are taken from the joint origins, converted into our
// rover frame, and what the URDF cannot say (joint limits, speeds, tilt limit)
// comes from an optional sidecar JSON. Documented in docs/urdf.md.
#pragma once

#include "assets/diagnostics.hpp"
#include "assets/json_util.hpp"
#include "sim/rover_model.hpp"

#include <string>

namespace traverse {

// Reads `urdf_path`. The sidecar is `sidecar_path` if given, else
// `<stem>.rover.json` next to the URDF when it exists, else none (documented
// defaults). What was assumed is in RoverModel::notes and, with missing
// meshes and textures, in the warnings.
Loaded<RoverModel> load_urdf_rover(const std::string& urdf_path, const std::string& sidecar_path = "");

// The same from URDF text. `urdf_path` names it in messages and is where
// relative mesh paths are resolved from (it need not exist). `sidecar` may be
// null; `sidecar_file` names it in messages and resolves its paths.
Loaded<RoverModel> urdf_rover_from_string(const std::string& xml, const std::string& urdf_path,
                                          const Json* sidecar = nullptr, const std::string& sidecar_file = "");

// A rover file that is a sidecar naming its URDF ({"urdf": "path", ...}).
bool is_urdf_sidecar(const Json& j);
Loaded<RoverModel> load_urdf_sidecar(const Json& j, const std::string& sidecar_file);

}  // namespace traverse
