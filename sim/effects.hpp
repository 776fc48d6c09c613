// The effects model: physical terms (slip, slide, drift, ...) applied on top
// of rigid no-slip kinematics at every rehearsal step, each with named
// parameters. Implements the seed paper's slip model (equations 6-8) as the
// `wheel_slip` and `downslope_slide` effects, plus a catalogue of others and
// user formulas (`custom`, compiled with muparser). Catalogue: docs/effects.md.
//
// Built for re-running: build() validates and precomputes everything once
// (effect dispatch lists, slip tables, compiled formulas); all parameters live
// in one flat array that set_params() overwrites without rebuilding, so a fit
// can re-run thousands of rehearsals with other values.
//
// Thread safety: apply() is const but a `custom` formula evaluates through
// per-model variable slots, so one EffectsModel must not be applied from two
// threads at once. Build one per thread (it is cheap).
#pragma once

#include "sim/rehearsal.hpp"

#include <array>
#include <memory>
#include <span>
#include <string>
#include <utility>
#include <vector>

namespace traverse {

// A slip table: slip fraction (0.15 = 15 %) at knots of tilt (degrees,
// ascending, within 0..90), linearly interpolated, clamped outside the knots.
struct SlipTable {
    std::vector<double> tilt_deg;
    std::vector<double> slip;
    double at(double deg) const;
    // The default table, from the paper: "about 1 % slip (of the total driving
    // distance) per degree on a slope ranging 10-20 degrees sandy surface",
    // flattening below 10 deg (level ground is nearly slip-free) and steepening
    // beyond 20 deg towards the 30 deg operating limit.
    static SlipTable paper_default();
};

using ParamList = std::vector<std::pair<std::string, double>>;

// One effect as written in a model file (plain data, no validation yet).
struct EffectSpec {
    std::string effect;   // catalogue name: wheel_slip, downslope_slide, ..., custom
    std::string name;     // optional label (custom: required, names its params)
    std::string target;   // custom only: along_rate | lateral_rate | yaw_rate | turn_fraction
    std::string formula;  // custom only
    ParamList params;  // in file order
    std::vector<std::string> fixed;  // parameters a fit must not change (names as in params)
    bool has_table = false;  // wheel_slip, downslope_slide: `table` given
    SlipTable table;
};

struct ModelSpec {
    std::vector<EffectSpec> effects;
};

// A problem building a model: which effect, which field, what was wrong.
struct EffectsError {
    int effect = -1;        // index into ModelSpec::effects
    std::string field;      // "effect", "params/alpha", "target", "formula", "table", ...
    int position = -1;      // formula: 0-based character position, when known
    std::string message;
};

// The built-in catalogue, for documentation and error messages.
struct ParamInfo {
    const char* name;
    double default_value;
    double min_value, max_value;  // accepted range (inclusive)
    const char* unit;
    const char* meaning;
    // A fit adjusts this parameter unless the model file fixes it; secondary
    // ones (per-wheel slip, per-degree terms) only when the file names them.
    bool primary = true;
    double null_value = 0.0;  // the value at which the term does nothing
};
struct EffectInfo {
    const char* name;
    const char* mechanism;
    std::vector<ParamInfo> params;  // material_slip: any material name (see docs)
};
const std::vector<EffectInfo>& effect_catalogue();
std::string catalogue_names();  // "wheel_slip, downslope_slide, ..."
// Targets and variables of `custom` formulas.
const std::vector<std::string>& custom_targets();
const std::vector<std::string>& custom_variables();

// The variables a custom formula reads at one step, in step_variable_names()
// order (custom_variables() without the mat_<name> indicators; `material` is
// 0 on the default material, -1 elsewhere: diagnosis reads materials by name).
// Diagnosis records them to correlate the model's errors with.
constexpr int kStepVariables = 22;
using StepVariables = std::array<double, kStepVariables>;
const std::vector<std::string>& step_variable_names();
StepVariables step_variables(const StepContext& ctx);

// The names in a custom formula that are neither variables nor material
// indicators: its parameters, in order of appearance. Empty with `error` set
// when the formula does not parse.
std::vector<std::string> formula_parameters(const std::string& formula, std::string* error);

class EffectsModel final : public MotionEffects {
public:
    // Validates and compiles; nullptr (and errors) when something is wrong.
    static std::unique_ptr<EffectsModel> build(const ModelSpec& spec, std::vector<EffectsError>* errors);
    ~EffectsModel() override;

    void apply(const StepContext& ctx, StepMotion& motion) const override;

    // Flat parameter vector: names are "<label>.<param>", label = the effect's
    // `name` if given, else its effect name (a repeated label gets "#2", "#3").
    const std::vector<std::string>& param_names() const { return param_names_; }
    std::span<const double> params() const { return params_; }
    // Overwrites all parameters (size must match); no recompilation.
    void set_params(std::span<const double> values);
    void set_param(size_t index, double value);
    // Index of a parameter by name, or -1.
    int param_index(const std::string& name) const;

    // Precomputes the material lookups (material_slip, custom `mat_*`) for one
    // terrain's materials. Optional: unbound models look materials up by name.
    void bind(const MaterialMap& materials);

    // The spec with the current parameter values (for writing back).
    ModelSpec spec() const;
    bool empty() const { return effects_.empty(); }
    // Effect labels in order, e.g. {"wheel_slip", "downslope_slide", "scrub"}.
    std::vector<std::string> labels() const;

    struct Compiled;  // per-effect precomputation (effects.cpp)

private:
    EffectsModel() = default;
    std::vector<std::unique_ptr<Compiled>> effects_;
    std::vector<const Compiled*> scale_stage_, add_stage_;
    std::vector<std::string> param_names_;
    mutable std::vector<double> params_;  // custom formulas read these through pointers
    ModelSpec spec_;
    bool needs_geometry_ = false;
    const MaterialMap* bound_ = nullptr;
    std::vector<int> zone_to_material_;  // bound_: zone index -> index in material_names_
    std::vector<std::string> material_names_;  // distinct material names, "default" first
};

}  // namespace traverse
