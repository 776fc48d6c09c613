// Rover models: the built-in MER-class rocker-bogie, and the rover-model JSON
// format (documented in README.md, "Rover model files").
#pragma once

#include "assets/diagnostics.hpp"
#include "assets/json_util.hpp"
#include "sim/rover_model.hpp"

#include <string>

namespace traverse {

// The built-in Mars Exploration Rover (Spirit/Opportunity) class model.
RoverModel builtin_mer();

// `spec` is a built-in name ("mer") or a path to a rover-model JSON file,
// relative to base_dir.
Loaded<RoverModel> load_rover(const std::string& spec, const std::string& base_dir);
Loaded<RoverModel> rover_from_json(const Json& j, const std::string& file);
Json rover_to_json(const RoverModel& model);

}  // namespace traverse
