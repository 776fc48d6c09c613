#include "assets/check_io.hpp"

#include "assets/sha256.hpp"
#include "assets/trajectory_io.hpp"
#include "sim/fit.hpp"  // parameter_bounds, build_or_assert

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <unistd.h>

namespace traverse {
namespace {

std::string lower_ext(const std::string& path) {
    std::string e = std::filesystem::path(path).extension().string();
    for (char& c : e) c = char(std::tolower(static_cast<unsigned char>(c)));
    return e;
}

bool ends_with(const std::string& s, const std::string& t) {
    return s.size() >= t.size() && s.compare(s.size() - t.size(), t.size(), t) == 0;
}

// A URI's %XX escapes decoded (a glTF names "my mesh.bin" as "my%20mesh.bin").
std::string percent_decoded(const std::string& uri) {
    std::string out;
    for (size_t i = 0; i < uri.size(); ++i) {
        if (uri[i] == '%' && i + 2 < uri.size() && std::isxdigit(static_cast<unsigned char>(uri[i + 1])) &&
            std::isxdigit(static_cast<unsigned char>(uri[i + 2]))) {
            out += char(std::stoi(uri.substr(i + 1, 2), nullptr, 16));
            i += 2;
        } else {
            out += uri[i];
        }
    }
    return out;
}

// A glTF's external buffers (its geometry: a change to one changes the mesh),
// under `role`, each once.
void gltf_buffers(const std::string& gltf, const char* role, std::vector<InputFile>& out) {
    if (lower_ext(gltf) != ".gltf") return;
    Loaded<Json> j = read_json_file(gltf);
    if (!j.ok() || !j.value->is_object()) return;
    const std::string dir = directory_of(gltf);
    if (j.value->contains("buffers") && (*j.value)["buffers"].is_array())
        for (const Json& b : (*j.value)["buffers"])
            if (b.is_object() && b.contains("uri") && b["uri"].is_string()) {
                const std::string uri = b["uri"].get<std::string>();
                if (uri.rfind("data:", 0) == 0) continue;
                const std::string path = resolve_path(dir, percent_decoded(uri));
                if (std::none_of(out.begin(), out.end(), [&](const InputFile& f) { return f.path == path; }))
                    out.push_back({role, path, "", 0});
            }
}

// Files a terrain file names: a DEM descriptor's image, a glTF's external buffers.
void terrain_parts(const std::string& terrain, std::vector<InputFile>& out) {
    std::string name = terrain;
    for (char& c : name) c = char(std::tolower(static_cast<unsigned char>(c)));
    if (ends_with(name, ".dem.json")) {
        Loaded<Json> j = read_json_file(terrain);
        if (j.ok() && j.value->is_object() && j.value->contains("dem") && (*j.value)["dem"].is_string())
            out.push_back({"dem", resolve_path(directory_of(terrain), (*j.value)["dem"].get<std::string>()), "", 0});
        return;
    }
    gltf_buffers(terrain, "terrain_buffer", out);
}

Json proportion_json(const Proportion& p) {
    return {{"probability", p.probability}, {"ci95", {p.lo, p.hi}}, {"count", p.count}};
}

const char* law_name(ParamDraw::Law l) { return l == ParamDraw::Law::Normal ? "normal" : "uniform"; }

}  // namespace

// ---- inputs -----------------------------------------------------------------

std::vector<InputFile> scenario_inputs(const Scenario& sc, const RoverModel& rover, const std::string& model_path,
                                       const std::string& rules_path) {
    std::vector<InputFile> out;
    auto add = [&](const char* role, const std::string& path) {
        if (!path.empty()) out.push_back({role, path, "", 0});
    };
    add("scenario", sc.file);
    add("terrain", sc.terrain_path);
    terrain_parts(sc.terrain_path, out);
    if (sc.rover.find('/') != std::string::npos || sc.rover.find('.') != std::string::npos) {
        add("rover", sc.rover);
        if (lower_ext(sc.rover) == ".json") {
            Loaded<Json> j = read_json_file(sc.rover);
            if (j.ok() && j.value->is_object() && j.value->contains("urdf") && (*j.value)["urdf"].is_string())
                add("urdf", resolve_path(directory_of(sc.rover), (*j.value)["urdf"].get<std::string>()));
        }
        for (const RoverVisual& v : rover.visuals) {
            std::filesystem::path p(v.mesh_path);
            if (p.is_relative()) p = std::filesystem::path(directory_of(sc.rover)) / p;
            const std::string s = p.lexically_normal().string();
            if (std::none_of(out.begin(), out.end(), [&](const InputFile& f) { return f.path == s; })) {
                add("rover_mesh", s);
                gltf_buffers(s, "rover_mesh_buffer", out);
            }
        }
    }
    add("sequence", sc.sequence_path);
    add("keepout", sc.keepout_path);
    add("keepin", sc.keepin_path);
    add("materials", sc.materials_path);
    add("model", model_path);
    add("rules", rules_path);
    return out;
}

std::string overwrites_input(const std::string& flag, const std::string& out, const std::vector<InputFile>& inputs) {
    namespace fs = std::filesystem;
    std::error_code ec;
    const fs::path o = fs::weakly_canonical(fs::absolute(out, ec), ec);
    const bool out_exists = fs::exists(out, ec);
    if (o.empty()) return "";  // not resolvable: nothing to compare (writing it will say what is wrong)
    for (const InputFile& f : inputs) {
        if (f.path.empty()) continue;
        const fs::path in = fs::weakly_canonical(fs::absolute(f.path, ec), ec);
        bool same = !in.empty() && in == o;
        if (!same && out_exists && fs::exists(f.path, ec)) same = fs::equivalent(out, f.path, ec) && !ec;
        if (same)
            return flag + " " + out + " is the " + f.role + " file this command reads (" + f.path +
                   "): writing it would replace it; choose another file";
    }
    return "";
}

std::vector<Diagnostic> hash_inputs(std::vector<InputFile>& files) {
    std::vector<Diagnostic> errors;
    for (InputFile& f : files) {
        std::string err;
        std::optional<std::string> h = sha256_file(f.path, &err);
        if (!h) {
            errors.push_back({f.path, 0, 0, "", "input (" + f.role + ") " + err});
            continue;
        }
        f.sha256 = *h;
        std::error_code ec;
        f.bytes = uint64_t(std::filesystem::file_size(f.path, ec));
    }
    return errors;
}

Json inputs_json(const std::vector<InputFile>& files) {
    Json a = Json::array();
    for (const InputFile& f : files) a.push_back({{"role", f.role}, {"path", f.path}, {"sha256", f.sha256}, {"bytes", f.bytes}});
    return a;
}

std::string inputs_mismatch(const Json& report_inputs, const std::vector<InputFile>& mine, const std::string& skip_role) {
    // Each role's contents, in the order the files were read.
    std::map<std::string, std::vector<std::string>> theirs_by_role, mine_by_role;
    std::map<std::string, std::string> their_path;
    if (!report_inputs.is_array()) return "it lists no inputs (not a check report of this tool?)";
    for (const Json& f : report_inputs) {
        if (!f.is_object() || !f.contains("role") || !f["role"].is_string() || !f.contains("sha256") || !f["sha256"].is_string())
            return "its inputs list is not {role, path, sha256} entries";
        const std::string role = f["role"].get<std::string>();
        if (role == skip_role) continue;
        theirs_by_role[role].push_back(f["sha256"].get<std::string>());
        if (f.contains("path") && f["path"].is_string() && !their_path.count(role)) their_path[role] = f["path"].get<std::string>();
    }
    for (const InputFile& f : mine)
        if (f.role != skip_role) mine_by_role[f.role].push_back(f.sha256);
    std::set<std::string> roles;
    for (const auto& [r, _] : theirs_by_role) roles.insert(r);
    for (const auto& [r, _] : mine_by_role) roles.insert(r);
    for (const std::string& r : roles) {
        const auto t = theirs_by_role.find(r);
        const auto m = mine_by_role.find(r);
        if (t == theirs_by_role.end()) return "its check read no " + r + " file, this one does";
        if (m == mine_by_role.end()) return "its check read a " + r + " file (" + their_path[r] + "), this one reads none";
        if (t->second != m->second) return "its " + r + " file (" + their_path[r] + ") has other contents than this one's";
    }
    return "";
}

// ---- the uncertainty sampled -------------------------------------------------

Loaded<DispersionSpec> make_dispersion_spec(const ModelFile* mf, const std::string& model_path, const ModelSpec* model,
                                            const RulesFile& rules, int samples, uint64_t seed) {
    Loaded<DispersionSpec> out;
    DispersionSpec spec;
    spec.samples = samples;
    spec.seed = seed;
    const DispersionRules& dr = rules.dispersion;
    spec.max_probability = dr.max_probability;
    spec.start_x_std_m = dr.start_x_std_m;
    spec.start_y_std_m = dr.start_y_std_m;
    spec.start_yaw_std_rad = deg_to_rad(dr.start_yaw_std_deg);
    const std::string rules_file = rules.file.empty() ? std::string("rules") : rules.file;

    std::vector<std::string> names;
    std::vector<double> values;
    std::vector<std::string> labels;
    if (model) {
        std::unique_ptr<EffectsModel> m = build_or_assert(*model);
        names = m->param_names();
        values.assign(m->params().begin(), m->params().end());
        labels = m->labels();
    }
    auto index_of = [&](const std::string& n) {
        const auto it = std::find(names.begin(), names.end(), n);
        return it == names.end() ? -1 : int(it - names.begin());
    };
    std::string known;
    for (const std::string& n : names) known += (known.empty() ? "" : ", ") + n;
    auto draw_for = [&](const std::string& name) -> ParamDraw* {
        for (ParamDraw& d : spec.params)
            if (d.name == name) return &d;
        return nullptr;
    };
    auto base_draw = [&](const std::string& name, int idx) {
        ParamDraw d;
        d.name = name;
        d.index = idx;
        d.mean = values[size_t(idx)];
        const ParamBounds b = parameter_bounds(*model, name);
        d.lower = b.lower;
        d.upper = b.upper;
        return d;
    };

    // 1. The model's standard deviations.
    if (mf && model && dr.use_model_std) {
        for (size_t e = 0; e < mf->std.size() && e < labels.size(); ++e) {
            for (const auto& [key, sd] : mf->std[e]) {
                const std::string name = labels[e] + "." + key;
                const int idx = index_of(name);
                const std::string where = "/effects/" + std::to_string(e) + "/std/" + key;
                if (idx < 0) {
                    out.errors.push_back({model_path, 0, 0, where, "\"std\" names '" + key +
                                                                       "', which is not a parameter of this effect"});
                    continue;
                }
                if (sd < 0) {
                    out.errors.push_back({model_path, 0, 0, where, "a standard deviation must not be negative"});
                    continue;
                }
                if (sd == 0) continue;
                ParamDraw d = base_draw(name, idx);
                d.std = sd;
                d.source = "model std";
                spec.params.push_back(d);
            }
        }
        // The covariance, when given: those parameters are drawn together.
        const Json& cov = mf->covariance;
        if (!cov.is_null()) {
            std::vector<int> members;
            Eigen::MatrixXd C;
            bool ok = true;
            auto err = [&](const std::string& where, const std::string& msg) {
                out.errors.push_back({model_path, 0, 0, where, msg});
                ok = false;
            };
            if (!cov.is_object() || !cov.contains("params") || !cov["params"].is_array() || !cov.contains("matrix") ||
                !cov["matrix"].is_array()) {
                err("/covariance", "expected {\"params\": [names], \"matrix\": [[...], ...]}");
            } else {
                const Json& ps = cov["params"];
                const Json& mx = cov["matrix"];
                const size_t n = ps.size();
                for (size_t i = 0; i < n && ok; ++i) {
                    if (!ps[i].is_string()) {
                        err("/covariance/params/" + std::to_string(i), "expected a parameter name");
                        break;
                    }
                    const std::string name = ps[i].get<std::string>();
                    const int idx = index_of(name);
                    if (idx < 0)
                        err("/covariance/params/" + std::to_string(i),
                            "unknown parameter '" + name + "' (the model's parameters: " + known + ")");
                    else if (std::find(members.begin(), members.end(), idx) != members.end())
                        err("/covariance/params/" + std::to_string(i), "'" + name + "' is listed twice");
                    else
                        members.push_back(idx);
                }
                if (ok && mx.size() != n) err("/covariance/matrix", "expected " + std::to_string(n) + " rows, one per parameter");
                C.resize(Eigen::Index(n), Eigen::Index(n));
                for (size_t i = 0; i < n && ok; ++i) {
                    if (!mx[i].is_array() || mx[i].size() != n) {
                        err("/covariance/matrix/" + std::to_string(i), "expected a row of " + std::to_string(n) + " numbers");
                        break;
                    }
                    for (size_t k = 0; k < n && ok; ++k) {
                        if (!mx[i][k].is_number() || !std::isfinite(mx[i][k].get<double>())) {
                            err("/covariance/matrix/" + std::to_string(i) + "/" + std::to_string(k), "expected a finite number");
                            break;
                        }
                        C(Eigen::Index(i), Eigen::Index(k)) = mx[i][k].get<double>();
                    }
                }
                if (ok && n > 0) {
                    const double scale = C.cwiseAbs().maxCoeff();
                    if ((C - C.transpose()).cwiseAbs().maxCoeff() > 1e-9 * std::max(scale, 1e-300))
                        err("/covariance/matrix", "a covariance matrix must be symmetric");
                }
            }
            if (ok && !members.empty()) {
                // Rules-file entries take a parameter out of the group.
                std::vector<int> keep;
                for (size_t i = 0; i < members.size(); ++i) {
                    const std::string& name = names[size_t(members[i])];
                    const bool overridden = std::any_of(dr.params.begin(), dr.params.end(),
                                                        [&](const ParamUncertainty& u) { return u.name == name; });
                    if (!overridden) keep.push_back(int(i));
                }
                Eigen::MatrixXd S(Eigen::Index(keep.size()), Eigen::Index(keep.size()));
                for (size_t a = 0; a < keep.size(); ++a)
                    for (size_t b = 0; b < keep.size(); ++b)
                        S(Eigen::Index(a), Eigen::Index(b)) = C(keep[a], keep[b]);
                if (!keep.empty()) {
                    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(S);
                    const Eigen::VectorXd lambda = es.eigenvalues();
                    const double tol = 1e-10 * std::max(1e-300, lambda.cwiseAbs().maxCoeff());
                    if (lambda.minCoeff() < -tol) {
                        err("/covariance/matrix", "the covariance is not positive semi-definite (an eigenvalue is " +
                                                      Json(lambda.minCoeff()).dump() + ")");
                    } else {
                        spec.factor = es.eigenvectors() * lambda.cwiseMax(0.0).cwiseSqrt().asDiagonal();
                        for (size_t a = 0; a < keep.size(); ++a) {
                            const int idx = members[size_t(keep[a])];
                            const std::string& name = names[size_t(idx)];
                            ParamDraw* d = draw_for(name);
                            if (!d) {
                                spec.params.push_back(base_draw(name, idx));
                                d = &spec.params.back();
                            }
                            d->std = std::sqrt(std::max(0.0, S(Eigen::Index(a), Eigen::Index(a))));
                            d->source = "model covariance";
                        }
                        for (size_t a = 0; a < keep.size(); ++a) {
                            const std::string& name = names[size_t(members[size_t(keep[a])])];
                            for (size_t k = 0; k < spec.params.size(); ++k)
                                if (spec.params[k].name == name) spec.correlated.push_back(int(k));
                        }
                    }
                }
            }
        }
    }
    // 2. The rules file's uncertainties replace the model's.
    for (const ParamUncertainty& u : dr.params) {
        const int idx = index_of(u.name);
        if (!model) {
            out.errors.push_back({rules_file, 0, 0, u.where,
                                  "'" + u.name + "': this check has no effects model (--no-slip, or neither --model "
                                  "nor the scenario names one), so no parameter can vary"});
            continue;
        }
        if (idx < 0) {
            out.errors.push_back({rules_file, 0, 0, u.where,
                                  "unknown parameter '" + u.name + "' (the model's parameters: " + known + ")"});
            continue;
        }
        ParamDraw d = base_draw(u.name, idx);
        if (u.range) {
            if (u.min < d.lower || u.max > d.upper) {
                char buf[160];
                std::snprintf(buf, sizeof buf, "the range [%g, %g] goes outside the values '%s' accepts, [%g, %g]",
                              u.min, u.max, u.name.c_str(), d.lower, d.upper);
                out.errors.push_back({rules_file, 0, 0, u.where, buf});
                continue;
            }
            d.law = ParamDraw::Law::Uniform;
            d.lower = u.min;
            d.upper = u.max;
            d.source = "rules range";
        } else {
            d.std = u.std;
            d.source = "rules std";
        }
        if (ParamDraw* old = draw_for(u.name)) *old = d;
        else spec.params.push_back(d);
    }
    // (Only when nothing was refused: a refused std or range is not "nothing uncertain".)
    if (out.errors.empty() && spec.params.empty() && spec.start_x_std_m == 0 && spec.start_y_std_m == 0 &&
        spec.start_yaw_std_rad == 0)
        out.warnings.push_back({rules.file.empty() ? model_path : rules.file, 0, 0, "",
                                "nothing is uncertain (no \"std\" in the model, no dispersion.params or "
                                "dispersion.start in the rules): every sample is the nominal drive"});
    if (out.errors.empty()) out.value = std::move(spec);
    return out;
}

// ---- JSON --------------------------------------------------------------------

Json pose_json(const RoverState& s, FrameConvention frame) {
    const Vec3 p = to_convention(p_site_rover(s), frame);
    return {{"x", p.x()},
            {"y", p.y()},
            {"z", p.z()},
            {"roll_deg", rad_to_deg(s.roll_rad)},
            {"pitch_deg", rad_to_deg(s.pitch_rad)},
            {"yaw_deg", yaw_to_convention_deg(s.pose.yaw_rad, frame)}};
}

std::string violation_text(const RuleViolation& v, FrameConvention frame) {
    Event e;
    e.message = v.message;
    e.at_m = p_site_rover(v.state);
    return event_text(e, frame);
}

Json violation_json(const RuleViolation& v, const std::vector<std::string>& text, const std::vector<int>& lines,
                    const std::string& prediction, FrameConvention frame) {
    const Vec3 p = to_convention(p_site_rover(v.state), frame);
    Json j = {{"code", v.code},
              {"command", v.command},
              {"text", v.command >= 0 && v.command < int(text.size()) ? Json(text[size_t(v.command)]) : Json(nullptr)},
              {"progress", v.progress},
              {"x", p.x()},
              {"y", p.y()},
              {"z", p.z()},
              {"yaw_deg", yaw_to_convention_deg(v.state.pose.yaw_rad, frame)},
              {"message", violation_text(v, frame)},
              {"prediction", prediction}};
    if (v.command >= 0 && v.command < int(lines.size())) j["line"] = lines[size_t(v.command)];
    if (!v.zone.empty()) j[v.code == "keepout" || v.code == "keepin" ? "zone" : "stop"] = v.zone;
    if (std::isfinite(v.value)) j["value"] = v.value;
    if (std::isfinite(v.limit)) j["limit"] = v.limit;
    return j;
}

Json command_table_json(const std::vector<CommandRow>& rows, const std::vector<std::string>& text,
                        const std::vector<double>& commanded_s, FrameConvention frame) {
    Json a = Json::array();
    for (const CommandRow& r : rows) {
        Json j = {{"index", r.index},
                  {"text", r.index < int(text.size()) ? Json(text[size_t(r.index)]) : Json(nullptr)},
                  {"driven", r.driven},
                  {"completed", r.completed}};
        if (r.index < int(commanded_s.size())) j["commanded_duration_s"] = commanded_s[size_t(r.index)];
        if (r.driven) {
            const Vec3 a0 = to_convention(p_site_rover(r.start), frame), a1 = to_convention(p_site_rover(r.end), frame);
            j["start"] = pose_json(r.start, frame);
            j["end"] = pose_json(r.end, frame);
            const double dyaw = rad_to_deg(wrap_angle_rad(r.end.pose.yaw_rad - r.start.pose.yaw_rad));
            j["change"] = {{"dx", a1.x() - a0.x()},
                           {"dy", a1.y() - a0.y()},
                           {"dz", a1.z() - a0.z()},
                           {"dyaw_deg", frame == FrameConvention::Mer ? -dyaw : dyaw}};
            j["distance_m"] = r.distance_m;
            j["duration_s"] = r.duration_s;
            j["max_tilt_deg"] = r.max_tilt_deg;
            j["min_clearance_m"] = std::isfinite(r.min_clearance_m) ? Json(r.min_clearance_m) : Json(nullptr);
            j["events"] = r.events;
        }
        a.push_back(j);
    }
    return a;
}

Json dispersion_config(const DispersionSpec& spec, const std::vector<std::string>& zones,
                       const std::vector<std::string>& codes, const std::string& fingerprint) {
    Json params = Json::array();
    for (const ParamDraw& p : spec.params) {
        Json j = {{"name", p.name}, {"law", law_name(p.law)}, {"source", p.source}};
        if (p.law == ParamDraw::Law::Normal) {
            j["mean"] = p.mean;
            j["std"] = p.std;
        }
        j["lower"] = std::isfinite(p.lower) ? Json(p.lower) : Json(nullptr);
        j["upper"] = std::isfinite(p.upper) ? Json(p.upper) : Json(nullptr);
        params.push_back(j);
    }
    Json corr = Json::array();
    for (int k : spec.correlated) corr.push_back(spec.params[size_t(k)].name);
    Json factor = Json::array();
    for (Eigen::Index i = 0; i < spec.factor.rows(); ++i) {
        Json row = Json::array();
        for (Eigen::Index k = 0; k < spec.factor.cols(); ++k) row.push_back(spec.factor(i, k));
        factor.push_back(row);
    }
    return {{"samples", spec.samples},
            {"seed", spec.seed},
            {"max_probability", spec.max_probability},
            {"params", params},
            {"correlated", corr},
            {"factor", factor},
            {"start_std", {{"x_m", spec.start_x_std_m}, {"y_m", spec.start_y_std_m},
                           {"yaw_deg", rad_to_deg(spec.start_yaw_std_rad)}}},
            {"zones", zones},
            {"codes", codes},
            {"fingerprint", fingerprint}};
}

Json dispersion_json(const DispersionFile& d, const DispersionSummary* s, FrameConvention frame) {
    Json j = {{"samples", d.samples}, {"seed", d.seed}, {"max_probability", d.max_probability}, {"config", d.config}};
    if (d.shard_count > 0)
        j["shard"] = {{"index", d.shard_index}, {"count", d.shard_count}, {"first", d.first}, {"end", d.end}};
    if (s) {
        Json zones = Json::array(), rules = Json::array();
        for (const auto& [name, p] : s->zones) {
            Json z = proportion_json(p);
            z["name"] = name;
            zones.push_back(z);
        }
        for (const auto& [code, p] : s->rules) {
            Json r = proportion_json(p);
            r["code"] = code;
            rules.push_back(r);
        }
        j["zones"] = zones;
        j["rules"] = rules;
        const Vec3 c = to_convention(Vec3(s->ellipse.x_m, s->ellipse.y_m, 0.0), frame);
        j["end_ellipse_95"] = {{"x", c.x()},
                               {"y", c.y()},
                               {"semi_major_m", s->ellipse.semi_major_m},
                               {"semi_minor_m", s->ellipse.semi_minor_m},
                               {"angle_deg", ellipse_angle_deg(s->ellipse.angle_deg, frame)}};
        j["completed"] = s->completed;
        j["failed"] = s->failed;
        j["passed"] = s->failed.empty();
    }
    Json results = Json::array();
    for (const SampleResult& r : d.results) {
        results.push_back({{"i", r.index},
                           {"start", {r.start.x_m, r.start.y_m, r.start.yaw_rad}},
                           {"params", r.params},
                           {"end", {r.end.x_m, r.end.y_m, r.end.yaw_rad}},
                           {"completed", r.completed},
                           {"zones", r.zones},
                           {"rules", r.rules}});
    }
    j["per_sample"] = {{"frame", "site"}, {"first", d.first}, {"end", d.end}, {"results", results}};
    return j;
}

Loaded<DispersionFile> dispersion_from_json(const Json& report, const std::string& file) {
    Loaded<DispersionFile> out;
    JsonReader r(file, out.errors);
    const Json* d = r.member(report, "", "dispersion", true);
    if (!d) return out;
    if (!d->is_object()) {
        r.error("/dispersion", "expected the dispersion block of a `traverse check --dispersion N` report");
        return out;
    }
    DispersionFile f;
    auto whole = [&](const Json& o, const std::string& path, const char* key, int lo, int hi, int& dst) {
        auto v = r.number(o, path, key, true);
        if (!v) return false;
        if (*v != std::floor(*v) || *v < lo || *v > hi) {
            r.error(path + "/" + key, "expected a whole number from " + std::to_string(lo) + " to " + std::to_string(hi));
            return false;
        }
        dst = int(*v);
        return true;
    };
    whole(*d, "/dispersion", "samples", 1, 1'000'000, f.samples);
    if (const Json* s = r.member(*d, "/dispersion", "seed", true)) {
        if (!s->is_number_unsigned() && !(s->is_number_integer() && s->get<int64_t>() >= 0)) r.error("/dispersion/seed", "expected a whole number");
        else f.seed = s->get<uint64_t>();
    }
    if (auto p = r.number(*d, "/dispersion", "max_probability", true)) f.max_probability = *p;
    if (const Json* c = r.member(*d, "/dispersion", "config", true)) {
        f.config = *c;
        auto names = [&](const char* key, std::vector<std::string>& dst) {
            const Json* a = c->is_object() ? r.member(*c, "/dispersion/config", key, true) : nullptr;
            if (!a) return;
            if (!a->is_array()) return r.error(std::string("/dispersion/config/") + key, "expected an array of names");
            for (const Json& x : *a) {
                if (!x.is_string()) return r.error(std::string("/dispersion/config/") + key, "expected names (strings)");
                dst.push_back(x.get<std::string>());
            }
        };
        if (!c->is_object()) r.error("/dispersion/config", "expected an object");
        names("zones", f.zones);
        names("codes", f.codes);
    }
    if (const Json* s = r.member(*d, "/dispersion", "shard", false)) {
        whole(*s, "/dispersion/shard", "index", 1, 1'000'000, f.shard_index);
        whole(*s, "/dispersion/shard", "count", 1, 1'000'000, f.shard_count);
    }
    const Json* ps = r.member(*d, "/dispersion", "per_sample", true);
    if (ps && out.errors.empty()) {
        whole(*ps, "/dispersion/per_sample", "first", 0, f.samples, f.first);
        whole(*ps, "/dispersion/per_sample", "end", 0, f.samples, f.end);
        const Json* rs = r.member(*ps, "/dispersion/per_sample", "results", true);
        if (rs && !rs->is_array()) r.error("/dispersion/per_sample/results", "expected an array of sample results");
        if (rs && rs->is_array() && out.errors.empty()) {
            if (f.end < f.first || rs->size() != size_t(f.end - f.first))
                r.error("/dispersion/per_sample/results", "expected " + std::to_string(f.end - f.first) +
                                                              " results (samples first..end)");
            for (size_t i = 0; i < rs->size() && out.errors.empty(); ++i) {
                const Json& x = (*rs)[i];
                const std::string p = "/dispersion/per_sample/results/" + std::to_string(i);
                SampleResult s;
                auto triple = [&](const char* key, Pose2& dst) {
                    const Json* v = r.member(x, p, key, true);
                    if (!v) return;
                    if (!v->is_array() || v->size() != 3 || !(*v)[0].is_number() || !(*v)[1].is_number() ||
                        !(*v)[2].is_number())
                        return r.error(p + "/" + key, "expected [x, y, yaw_rad]");
                    dst = {(*v)[0].get<double>(), (*v)[1].get<double>(), (*v)[2].get<double>()};
                };
                if (!whole(x, p, "i", 0, f.samples - 1, s.index)) break;
                if (s.index != f.first + int(i)) {
                    r.error(p + "/i", "expected sample " + std::to_string(f.first + int(i)) + " here");
                    break;
                }
                triple("start", s.start);
                triple("end", s.end);
                if (const Json* v = r.member(x, p, "params", true)) {
                    if (!v->is_array()) r.error(p + "/params", "expected an array of numbers");
                    else
                        for (const Json& n : *v) {
                            if (!n.is_number()) {
                                r.error(p + "/params", "expected numbers");
                                break;
                            }
                            s.params.push_back(n.get<double>());
                        }
                }
                if (const Json* v = r.member(x, p, "completed", true)) {
                    if (!v->is_boolean()) r.error(p + "/completed", "expected true or false");
                    else s.completed = v->get<bool>();
                }
                if (const Json* v = r.member(x, p, "zones", true)) {
                    if (!v->is_array()) r.error(p + "/zones", "expected an array of zone indices");
                    else
                        for (const Json& n : *v) {
                            if (!n.is_number_integer() || n.get<int64_t>() < 0 || n.get<int64_t>() >= int64_t(f.zones.size())) {
                                r.error(p + "/zones", "expected indices of the config's zones");
                                break;
                            }
                            s.zones.push_back(n.get<int>());
                        }
                }
                if (const Json* v = r.member(x, p, "rules", true)) {
                    if (!v->is_array()) r.error(p + "/rules", "expected an array of rule codes");
                    else
                        for (const Json& n : *v) {
                            if (!n.is_string()) {
                                r.error(p + "/rules", "expected rule codes (strings)");
                                break;
                            }
                            s.rules.push_back(n.get<std::string>());
                        }
                }
                f.results.push_back(std::move(s));
            }
        }
    }
    if (out.errors.empty()) out.value = std::move(f);
    return out;
}

std::string write_file_atomic(const std::string& path, const std::string& text) {
    const std::filesystem::path p(path);
    std::error_code ec;
    if (p.has_parent_path()) std::filesystem::create_directories(p.parent_path(), ec);
    const std::string tmp = path + ".tmp." + std::to_string(::getpid());
    {
        std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
        out << text;
        out.close();
        if (!out) {
            std::filesystem::remove(tmp, ec);
            return path + ": cannot write the file (check the folder exists and is writable)";
        }
    }
    std::filesystem::rename(tmp, path, ec);
    if (ec) {
        const std::string why = std::filesystem::is_directory(p) ? std::string("a folder of that name is in the way")
                                                                 : ec.message();
        std::error_code ignored;
        std::filesystem::remove(tmp, ignored);
        return path + ": cannot write the file: " + why;
    }
    return "";
}

}  // namespace traverse
