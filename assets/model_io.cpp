#include "assets/model_io.hpp"

#include "assets/scenario_io.hpp"
#include "assets/trajectory_io.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

namespace traverse {

namespace {

const char* const kEffectKeys[] = {"effect", "name", "target", "formula", "params", "table", "std", "fixed"};

std::optional<ParamList> read_params(JsonReader& r, const Json& e, const std::string& path, const char* key) {
    const Json* p = r.member(e, path, key, false);
    if (!p) return ParamList{};
    if (!p->is_object()) {
        r.error(path + "/" + key, std::string("expected an object of named numbers, e.g. {\"alpha\": 0.23}, found ") +
                                      p->type_name());
        return std::nullopt;
    }
    ParamList out;
    bool ok = true;
    for (auto it = p->begin(); it != p->end(); ++it) {
        if (auto v = r.number(*p, path + "/" + key, it.key().c_str(), true)) out.push_back({it.key(), *v});
        else ok = false;
    }
    if (!ok) return std::nullopt;
    return out;
}

std::optional<std::vector<double>> number_list(JsonReader& r, const Json& t, const std::string& path, const char* key) {
    const Json* v = r.member(t, path, key, true);
    if (!v) return std::nullopt;
    if (!v->is_array() || v->empty()) {
        r.error(path + "/" + key, "expected a non-empty array of numbers");
        return std::nullopt;
    }
    std::vector<double> out;
    for (size_t i = 0; i < v->size(); ++i) {
        const Json& x = (*v)[i];
        if (!x.is_number() || !std::isfinite(x.get<double>())) {
            r.error(path + "/" + key + "/" + std::to_string(i), "expected a finite number");
            return std::nullopt;
        }
        out.push_back(x.get<double>());
    }
    return out;
}

// Byte offset in `text` of character `pos` of the k-th "formula" string value.
std::optional<size_t> formula_offset(const std::string& text, int k, int pos) {
    size_t at = 0;
    for (int seen = 0;; ++seen) {
        at = text.find("\"formula\"", at);
        if (at == std::string::npos) return std::nullopt;
        at += 9;
        size_t q = text.find_first_not_of(" \t\r\n", at);
        if (q == std::string::npos || text[q] != ':') continue;
        q = text.find_first_not_of(" \t\r\n", q + 1);
        if (q == std::string::npos || text[q] != '"') continue;
        if (seen < k) continue;
        size_t b = q + 1;  // walk the string, one decoded character at a time
        for (int c = 0; c < pos && b < text.size() && text[b] != '"'; ++c) b += text[b] == '\\' ? (text[b + 1] == 'u' ? 6 : 2) : 1;
        return b;
    }
}

}  // namespace

Loaded<ModelFile> model_from_json(const Json& j, const std::string& file) {
    Loaded<ModelFile> out;
    JsonReader r(file, out.errors);
    if (!j.is_object()) {
        r.error("", "a model file must be a JSON object with an \"effects\" list");
        return out;
    }
    ModelFile mf;
    const Json* effects = r.member(j, "", "effects", true);
    if (effects && !effects->is_array()) {
        r.error("/effects", std::string("expected an array of effects, found ") + effects->type_name());
        effects = nullptr;
    }
    for (auto it = j.begin(); it != j.end(); ++it)
        if (it.key() != "effects" && it.key() != "fit" && it.key() != "covariance")
            out.warnings.push_back({file, 0, 0, "/" + it.key(), "unknown field \"" + it.key() + "\" ignored"});
    if (const Json* fit = r.member(j, "", "fit", false)) mf.fit = *fit;
    if (const Json* cov = r.member(j, "", "covariance", false)) mf.covariance = *cov;
    if (effects) {
        for (size_t i = 0; i < effects->size(); ++i) {
            const Json& e = (*effects)[i];
            const std::string path = "/effects/" + std::to_string(i);
            if (!e.is_object()) {
                r.error(path, "expected an effect object, e.g. {\"effect\": \"wheel_slip\", \"params\": {\"alpha\": 0.23}}");
                continue;
            }
            EffectSpec s;
            if (auto v = r.string(e, path, "effect", true)) s.effect = *v;
            if (auto v = r.string(e, path, "name", s.effect == "custom")) s.name = *v;
            if (s.effect == "custom" && !s.name.empty()) {
                for (const EffectSpec& other : mf.spec.effects)
                    if (other.effect == "custom" && other.name == s.name)
                        r.error(path + "/name", "two custom effects are both named \"" + s.name +
                                                    "\"; their parameters (" + s.name + ".k ...) would clash");
            }
            if (auto v = r.string(e, path, "target", s.effect == "custom")) s.target = *v;
            if (auto v = r.string(e, path, "formula", s.effect == "custom")) s.formula = *v;
            if (auto p = read_params(r, e, path, "params")) s.params = *p;
            ParamList sd;
            if (auto p = read_params(r, e, path, "std")) sd = *p;
            for (const auto& [key, v] : sd)
                if (v < 0) r.error(path + "/std/" + key, "a standard deviation must not be negative, found " + Json(v).dump());
            if (s.effect != "custom")
                for (size_t k = 0; k < mf.spec.effects.size(); ++k)
                    if (mf.spec.effects[k].effect == s.effect) {
                        out.warnings.push_back({file, 0, 0, path + "/effect",
                                                s.effect + " is listed twice (effects " + std::to_string(k) + " and " +
                                                    std::to_string(i) + "): both apply, one after the other"});
                        break;
                    }
            if (const Json* f = r.member(e, path, "fixed", false)) {
                if (!f->is_array()) {
                    r.error(path + "/fixed", "expected a list of parameter names the fit keeps, e.g. [\"s_lf\"]");
                } else {
                    for (size_t k = 0; k < f->size(); ++k) {
                        if ((*f)[k].is_string()) s.fixed.push_back((*f)[k].get<std::string>());
                        else r.error(path + "/fixed/" + std::to_string(k), "expected a parameter name (a string)");
                    }
                }
            }
            if (const Json* t = r.member(e, path, "table", false)) {
                s.has_table = true;
                if (!t->is_object()) {
                    r.error(path + "/table", "expected {\"tilt_deg\": [...], \"slip\": [...]}");
                } else {
                    auto a = number_list(r, *t, path + "/table", "tilt_deg");
                    auto b = number_list(r, *t, path + "/table", "slip");
                    if (a && b) s.table = {*a, *b};
                }
            }
            for (auto it = e.begin(); it != e.end(); ++it) {
                bool known = false;
                for (const char* k : kEffectKeys) known |= it.key() == k;
                if (!known)
                    out.warnings.push_back({file, 0, 0, path + "/" + it.key(), "unknown field \"" + it.key() + "\" ignored"});
            }
            mf.spec.effects.push_back(std::move(s));
            mf.std.push_back(std::move(sd));
        }
    }
    if (out.errors.empty()) out.value = std::move(mf);
    return out;
}

std::shared_ptr<EffectsModel> build_model(const ModelFile& mf, const std::string& file, const std::string* text,
                                          std::vector<Diagnostic>& errors) {
    std::vector<EffectsError> errs;
    std::unique_ptr<EffectsModel> m = EffectsModel::build(mf.spec, &errs);
    for (const EffectsError& e : errs) {
        Diagnostic d;
        d.file = file;
        d.where = "/effects/" + std::to_string(e.effect) + "/" + e.field;
        d.message = e.message;
        if (e.field == "formula" && e.position >= 0 && e.effect >= 0) {
            d.message += " (at character " + std::to_string(e.position + 1) + " of the formula \"" +
                         mf.spec.effects[size_t(e.effect)].formula + "\")";
            if (text) {
                int k = 0;  // how many formulas come before this one in the file
                for (int i = 0; i < e.effect; ++i) k += !mf.spec.effects[size_t(i)].formula.empty();
                if (auto b = formula_offset(*text, k, e.position)) line_col(*text, *b, d.line, d.column);
            }
        }
        errors.push_back(d);
    }
    return std::shared_ptr<EffectsModel>(std::move(m));
}

Loaded<LoadedModel> load_model_text(const std::string& text, const std::string& file) {
    Loaded<LoadedModel> out;
    Loaded<Json> j = parse_json_text(text, file);
    if (!j.ok()) {
        out.errors = j.errors;
        return out;
    }
    Loaded<ModelFile> mf = model_from_json(*j.value, file);
    out.warnings = mf.warnings;
    if (!mf.ok()) {
        out.errors = mf.errors;
        return out;
    }
    LoadedModel lm;
    lm.model = build_model(*mf.value, file, &text, out.errors);
    lm.file = std::move(*mf.value);
    if (out.errors.empty() && lm.model) out.value = std::move(lm);
    return out;
}

Loaded<LoadedModel> load_model(const std::string& path) {
    Loaded<std::string> text = read_text_file(path);
    if (!text.ok()) {
        Loaded<LoadedModel> out;
        out.errors = text.errors;
        return out;
    }
    return load_model_text(*text.value, path);
}

Loaded<EffectSpec> effect_from_argument(const std::string& arg, const std::vector<std::string>& taken) {
    Loaded<EffectSpec> out;
    auto fail = [&](const std::string& msg) {
        out.errors.push_back({"--add", 0, 0, "", "'" + arg + "': " + msg});
        return out;
    };
    EffectSpec e;
    if (arg.rfind("custom:", 0) == 0) {
        std::string rest = arg.substr(7);
        const size_t eq = rest.find('=');
        if (eq == std::string::npos)
            return fail("a custom effect is written custom:TARGET=FORMULA, e.g. custom:yaw_rate=k*curvature");
        std::string head = rest.substr(0, eq);
        e.formula = rest.substr(eq + 1);
        const size_t colon = head.find(':');
        if (colon != std::string::npos) {
            e.name = head.substr(0, colon);
            head = head.substr(colon + 1);
        }
        auto trim = [](std::string t) {
            const size_t a = t.find_first_not_of(" \t"), b = t.find_last_not_of(" \t");
            return a == std::string::npos ? std::string() : t.substr(a, b - a + 1);
        };
        e.target = trim(head);
        e.name = trim(e.name);
        const auto& targets = custom_targets();
        if (std::find(targets.begin(), targets.end(), e.target) == targets.end())
            return fail("unknown target '" + e.target + "'; targets are: along_rate, lateral_rate, yaw_rate, turn_fraction");
        if (trim(e.formula).empty()) return fail("the formula is empty");
        std::string error;
        const std::vector<std::string> params = formula_parameters(e.formula, &error);
        if (!error.empty()) return fail("the formula does not parse: " + error);
        if (params.empty())
            return fail("the formula has no parameter to fit: write one, e.g. custom:" + e.target + "=k*curvature");
        // A misspelt variable would silently become a parameter: refuse a
        // parameter name a typing slip away from a variable.
        // Nor a part of one: 'slope' for slope_along or slope_across.
        for (const std::string& p : params) {
            std::vector<std::string> like;
            for (const std::string& v : step_variable_names()) {
                bool near = p.size() >= 4 && edit_distance(p, v) <= 2;
                near = near || (p.size() >= 3 && v.rfind(p, 0) == 0);
                for (size_t b = 0; !near && b < v.size();) {  // a word of v ('_' between words)
                    size_t e2 = v.find('_', b);
                    if (e2 == std::string::npos) e2 = v.size();
                    near = p.size() >= 3 && v.compare(b, e2 - b, p) == 0;
                    b = e2 + 1;
                }
                if (near && std::find(like.begin(), like.end(), v) == like.end()) like.push_back(v);
            }
            if (like.empty()) continue;
            std::string names;
            for (size_t k = 0; k < like.size() && k < 4; ++k)
                names += (k == 0 ? "'" : k + 1 == std::min<size_t>(like.size(), 4) ? "' or '" : "', '") + like[k];
            return fail("'" + p + "' is not a variable; did you mean " + names +
                        "'? (a parameter of a custom formula needs a name unlike the variables, e.g. k)");
        }
        for (const std::string& p : params) e.params.push_back({p, 0.0});
        e.effect = "custom";
        if (e.name.empty()) {
            e.name = e.target;
            for (int k = 2; std::find(taken.begin(), taken.end(), e.name) != taken.end(); ++k)
                e.name = e.target + "_" + std::to_string(k);
        } else if (std::find(taken.begin(), taken.end(), e.name) != taken.end()) {
            return fail("the model already has an effect named '" + e.name + "'");
        }
        out.value = e;
        return out;
    }
    const EffectInfo* info = nullptr;
    for (const EffectInfo& c : effect_catalogue())
        if (arg == c.name) info = &c;
    if (!info || arg == "custom")
        return fail("unknown effect; the catalogue is: " + catalogue_names() +
                    " (a custom one is written custom:TARGET=FORMULA)");
    if (std::find(taken.begin(), taken.end(), arg) != taken.end())
        return fail("the model already has " + arg + " (its parameters are fitted anyway)");
    e.effect = arg;
    for (const ParamInfo& p : info->params)
        if (p.primary) e.params.push_back({p.name, p.null_value});
    out.value = e;
    return out;
}

Json model_to_json(const ModelSpec& spec, const std::vector<ParamList>* std, const Json* fit) {
    Json effects = Json::array();
    for (size_t i = 0; i < spec.effects.size(); ++i) {
        const EffectSpec& s = spec.effects[i];
        Json e;
        e["effect"] = s.effect;
        if (!s.name.empty()) e["name"] = s.name;
        if (!s.target.empty()) e["target"] = s.target;
        if (!s.formula.empty()) e["formula"] = s.formula;
        Json p = Json::object();
        for (const auto& [k, v] : s.params) p[k] = v;
        e["params"] = p;
        if (s.has_table) e["table"] = {{"tilt_deg", s.table.tilt_deg}, {"slip", s.table.slip}};
        if (!s.fixed.empty()) e["fixed"] = s.fixed;
        if (std && i < std->size() && !(*std)[i].empty()) {
            Json sd = Json::object();
            for (const auto& [k, v] : (*std)[i]) sd[k] = v;
            e["std"] = sd;
        }
        effects.push_back(e);
    }
    Json j;
    j["effects"] = effects;
    if (fit && !fit->is_null()) j["fit"] = *fit;
    return j;
}

std::string write_model_file(const std::string& path, const ModelSpec& spec, const std::vector<ParamList>* std,
                             const Json* fit) {
    return write_text_file(path, model_to_json(spec, std, fit).dump(2) + "\n");
}

std::vector<Diagnostic> check_model_materials(const ModelSpec& spec, const MaterialMap& materials,
                                              const std::string& model_file) {
    std::vector<Diagnostic> out;
    std::vector<std::string> known;
    for (const Zone& z : materials.zones)
        if (std::find(known.begin(), known.end(), z.name) == known.end()) known.push_back(z.name);
    std::string listed;
    for (const std::string& k : known) listed += (listed.empty() ? "" : ", ") + k;
    // Outside every polygon (and everywhere without a map) the material is
    // "default" (formats.md): a loss for it always applies.
    for (size_t i = 0; i < spec.effects.size(); ++i) {
        const EffectSpec& e = spec.effects[i];
        if (e.effect != "material_slip") continue;
        const std::string where = "/effects/" + std::to_string(i);
        bool any_named = false;
        for (const auto& [material, value] : e.params) {
            (void)value;
            if (material == "default") continue;
            any_named = true;
            if (known.empty() || std::find(known.begin(), known.end(), material) != known.end()) continue;
            out.push_back({model_file, 0, 0, where + "/params/" + material,
                           "material_slip: no polygon of the materials map has material '" + material +
                               "' (it has " + listed + ", and 'default' outside them), so this loss does nothing"});
        }
        if (known.empty() && any_named)
            out.push_back({model_file, 0, 0, where,
                           "material_slip: the scenario has no materials map (\"materials\" in scenario.json), "
                           "so every point is 'default' and only a loss for 'default' applies"});
    }
    return out;
}

}  // namespace traverse
