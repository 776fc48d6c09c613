// Flight-rules files for `traverse check` (docs/check.md): the limits a
// team checks a sequence against, overriding the defaults the rover model
// gives (sim/check.hpp default_rules), per-zone keep-out margins, command
// limits, and the uncertainty a dispersion samples.
//
// Unlike the interchange formats, an unknown key here is an error (with the
// nearest known key suggested): a misspelt rule would otherwise silently go
// unchecked. Negative limits, non-finite numbers and impossible ranges are
// errors naming the file and the JSON path.
#pragma once

#include "assets/diagnostics.hpp"
#include "assets/json_util.hpp"
#include "sim/check.hpp"
#include "sim/rover_model.hpp"

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace traverse {

// The uncertainty of one effect parameter, as the rules file gives it.
struct ParamUncertainty {
    std::string name;          // "downslope_slide.beta" (EffectsModel::param_names())
    bool range = false;        // true: uniform in [min, max]; false: normal with `std` about the model's value
    double min = 0.0, max = 0.0;
    double std = 0.0;
    std::string where;         // JSON path, for errors found against the model
};

struct DispersionRules {
    std::optional<uint64_t> seed;     // default 1 (or --seed)
    double max_probability = 0.05;    // a rule fails when broken in more than this fraction of samples
    std::vector<ParamUncertainty> params;
    double start_x_std_m = 0.0, start_y_std_m = 0.0, start_yaw_std_deg = 0.0;
    bool use_model_std = true;        // sample the model's "std" (and "covariance") too
    bool given = false;               // the rules file has a "dispersion" block (its limits are rules)
};

struct RulesFile {
    std::string file;                 // "" when the defaults are used
    CheckRules check;
    CommandLimits commands;
    DispersionRules dispersion;
};

// The defaults (no file).
RulesFile default_rules_file(const RoverModel& rover);

Loaded<RulesFile> rules_from_json(const Json& j, const std::string& file, const RoverModel& rover);
Loaded<RulesFile> load_rules(const std::string& path, const RoverModel& rover);
Loaded<RulesFile> load_rules_text(const std::string& text, const std::string& file, const RoverModel& rover);

// The rules in force, in the file's own format (every key written), so a
// record or a check report says exactly what was checked.
Json rules_to_json(const RulesFile& rules);

}  // namespace traverse
