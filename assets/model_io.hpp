// Effects (slip) model files, model.json (../shared/spec/formats.md): a list
// of effects with parameters, read with JSON-path errors and built into an
// EffectsModel; written back in the same format, optionally with each
// effect's parameter standard deviations ("std") and a "fit" block.
#pragma once

#include "assets/diagnostics.hpp"
#include "assets/json_util.hpp"
#include "sim/effects.hpp"

#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace traverse {

struct ModelFile {
    ModelSpec spec;
    std::vector<ParamList> std;  // per effect (empty list when absent); same size as spec.effects
    Json fit;                    // the "fit" block as read (null when absent)
    // The "covariance" block as read (null when absent): {"params": [names],
    // "matrix": [[...], ...]}, read by check --dispersion (assets/check_io.hpp).
    Json covariance;
};

struct LoadedModel {
    ModelFile file;
    std::shared_ptr<EffectsModel> model;  // built and validated
};

// Parses a model document. `text` (the file's text, optional) lets formula
// errors point at file:line:col; without it they carry the JSON path only.
Loaded<ModelFile> model_from_json(const Json& j, const std::string& file);
// Builds the effects model of a parsed file; errors carry JSON paths (and
// line:col into `text` for formula errors when text is given).
std::shared_ptr<EffectsModel> build_model(const ModelFile& mf, const std::string& file, const std::string* text,
                                          std::vector<Diagnostic>& errors);
// Reads, parses and builds a model file.
Loaded<LoadedModel> load_model(const std::string& path);
// As load_model, from text (tests, the editor).
Loaded<LoadedModel> load_model_text(const std::string& text, const std::string& file);

// An effect named on the command line (`fit --add`, cli.md): a catalogue
// name ("downslope_slide": its primary parameters start where the effect
// does nothing, so a fit starts from the current model) or an inline custom
// effect "custom:TARGET=FORMULA" (e.g. "custom:yaw_rate=k*curvature"; every
// name in the formula that is not a variable is a parameter starting at 0;
// "custom:NAME:TARGET=FORMULA" names it). material_slip comes without
// parameters: the caller lists the materials of its drives. `taken` are the
// labels already in the model (a custom effect's default name avoids them).
Loaded<EffectSpec> effect_from_argument(const std::string& argument, const std::vector<std::string>& taken);

// Where the world and the model meet: a warning for each material_slip
// material that no polygon of `materials` has, or one for the whole effect
// when there is no materials map at all (either way that loss does nothing).
// `model_file` names the model in the warnings; empty when all is well.
std::vector<Diagnostic> check_model_materials(const ModelSpec& spec, const MaterialMap& materials,
                                              const std::string& model_file);

// The model as JSON (formats.md). `std` and `fit` are written when given.
Json model_to_json(const ModelSpec& spec, const std::vector<ParamList>* std = nullptr, const Json* fit = nullptr);
// Writes model_to_json to a file; "" on success, else an error sentence.
std::string write_model_file(const std::string& path, const ModelSpec& spec,
                             const std::vector<ParamList>* std = nullptr, const Json* fit = nullptr);

}  // namespace traverse
