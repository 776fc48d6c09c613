#include "app/editor/session.hpp"

#include "app/editor/editor_scene.hpp"

#include "app/investigate.hpp"  // measured_poses
#include "app/world.hpp"
#include "assets/json_util.hpp"
#include "assets/sha256.hpp"
#include "assets/model_io.hpp"
#include "assets/rover_io.hpp"
#include "assets/scenario_io.hpp"  // ring_self_crossing
#include "assets/terrain_io.hpp"
#include "assets/trajectory_io.hpp"
#include "sequence/parser.hpp"
#include "sequence/record.hpp"

#include <algorithm>
#include <atomic>
#include <thread>
#include <cmath>
#include <cstring>
#include <limits>
#include <filesystem>
#include <sstream>

namespace traverse::editor {

namespace fs = std::filesystem;

namespace {

// Why a zone outline cannot be saved as the zone reader would read it back:
// its edges cross (a self-crossing outline has no clear inside), or "".
std::string crossing_problem(const Ring& ring) {
    const auto x = ring_self_crossing(ring);
    if (!x) return "";
    const auto [i, k] = *x;
    return "the outline would cross itself (its edge from vertex " + std::to_string(i + 1) + " crosses the edge from vertex " +
           std::to_string(k + 1) + "); a self-crossing outline has no clear inside -- order the vertices round the zone";
}

// Each command is the one of the text it was read from at its own place (Document::origin).
std::vector<int> each_its_own(size_t n) {
    std::vector<int> o(n);
    for (size_t i = 0; i < n; ++i) o[i] = int(i);
    return o;
}

std::string number(double v) {
    std::ostringstream s;
    s.precision(10);
    s << v;
    return s.str();
}

// Labels of a spec's effects as EffectsModel names them (name, else effect; repeats get "#2").
std::vector<std::string> labels_of(const ModelSpec& spec) {
    std::vector<std::string> out;
    std::map<std::string, int> seen;
    for (const EffectSpec& e : spec.effects) {
        const std::string base = e.name.empty() ? e.effect : e.name;
        const int n = ++seen[base];
        out.push_back(n == 1 ? base : base + "#" + std::to_string(n));
    }
    return out;
}

const EffectInfo* catalogue_entry(const std::string& name) {
    for (const EffectInfo& e : effect_catalogue())
        if (name == e.name) return &e;
    return nullptr;
}

// Builds the model to validate it; "" or the first problem, for the driver.
std::string model_problem(const ModelSpec& spec) {
    std::vector<EffectsError> errors;
    if (EffectsModel::build(spec, &errors)) return "";
    if (errors.empty()) return "the model does not build";
    const EffectsError& e = errors.front();
    const std::vector<std::string> labels = labels_of(spec);
    std::string who = e.effect >= 0 && size_t(e.effect) < labels.size() ? labels[e.effect] : "model";
    return who + (e.field.empty() ? "" : "." + e.field) + ": " + e.message;
}

std::optional<double> parse_number(const std::string& s) {
    if (s.empty()) return std::nullopt;
    char* end = nullptr;
    const double v = std::strtod(s.c_str(), &end);
    if (end != s.c_str() + s.size() || !std::isfinite(v)) return std::nullopt;
    return v;
}

// A path as the saved file should name it: relative to the file's folder when it can be.
std::string relative_to(const std::string& path, const fs::path& folder) {
    std::error_code ec;
    const fs::path abs = fs::absolute(path, ec);
    const fs::path rel = fs::relative(abs, fs::absolute(folder, ec), ec);
    return ec || rel.empty() ? abs.string() : rel.string();
}

Json camera_json(const CameraState& c) {
    static const char* kViews[] = {"top", "oblique", "chase", "explicit"};
    return {{"view", kViews[int(c.view)]},
            {"eye", {c.eye_m.x(), c.eye_m.y(), c.eye_m.z()}},
            {"target", {c.target_m.x(), c.target_m.y(), c.target_m.z()}},
            {"fov_deg", c.fov_deg}};
}

std::optional<CameraState> camera_from_json(const Json& j) {
    if (!j.is_object()) return std::nullopt;
    CameraState c;
    const std::string v = j.value("view", "top");
    c.view = v == "oblique" ? ViewKind::Oblique : v == "chase" ? ViewKind::Chase : v == "explicit" ? ViewKind::Explicit
                                                                                                    : ViewKind::Top;
    auto vec = [](const Json& a, Vec3& out) {
        if (a.is_array() && a.size() == 3 && a[0].is_number() && a[1].is_number() && a[2].is_number())
            out = Vec3(a[0].get<double>(), a[1].get<double>(), a[2].get<double>());
    };
    if (j.contains("eye")) vec(j["eye"], c.eye_m);
    if (j.contains("target")) vec(j["target"], c.target_m);
    if (j.contains("fov_deg") && j["fov_deg"].is_number()) c.fov_deg = std::clamp(j["fov_deg"].get<double>(), 5.0, 120.0);
    return c;
}

}  // namespace

std::string command_label(const Command& c) { return canonical_text(c); }

// An edit's radius words for "drive straight" (no radius): the window's
// radius field sends "inf"; "none" and "straight" as main always took them.
static bool straight_radius(const std::string& v) { return v == "inf" || v == "none" || v == "straight"; }

std::string edit_params_problem(const std::vector<std::pair<std::string, std::string>>& params, size_t* which) {
    size_t at = 0;
    auto bad = [&](size_t i, const std::string& why) {
        at = i;
        if (which) *which = at;
        return why;
    };
    bool arc = false, turn = false;
    for (size_t i = 0; i < params.size(); ++i) {
        std::string key = params[i].first;
        for (char& ch : key) ch = char(std::tolower(static_cast<unsigned char>(ch)));
        const std::string& v = params[i].second;
        for (size_t j = 0; j < i; ++j) {
            std::string other = params[j].first;
            for (char& ch : other) ch = char(std::tolower(static_cast<unsigned char>(ch)));
            if (other == key) return bad(i, "'" + key + "' given twice");
            if ((key == "heading" && other == "by") || (key == "by" && other == "heading"))
                return bad(i, "a TURN takes heading= or by=, not both");
        }
        std::string probe;  // the key alone in a command of its kind: the reader's rules and words
        if (key == "length") probe = "ARC length=" + v;
        else if (key == "radius") probe = straight_radius(v) ? "" : "ARC length=1 radius=" + v;
        else if (key == "heading" || key == "by") probe = "TURN " + key + "=" + v;
        else return bad(i, "unknown parameter '" + params[i].first + "' (an ARC has length and radius, a TURN heading or by)");
        (key == "length" || key == "radius" ? arc : turn) = true;
        if (arc && turn)
            return bad(i, "'" + key + "' is " + (key == "length" || key == "radius" ? "an ARC's" : "a TURN's") +
                              ", and the other keys are the other kind's: a command is an ARC or a TURN");
        if (probe.empty()) continue;
        const Loaded<Sequence> s = parse_sequence(probe, "edit");
        if (!s.ok()) return bad(i, s.errors.empty() ? "not a value" : s.errors.front().message);
    }
    return "";
}

// A diagnosis or a fit, on its own thread (seconds of rehearsals), with what
// it was started from.
struct Session::Job {
    std::thread thread;
    std::atomic<bool> done{false};
    bool is_fit = false;
    std::string what;                 // "diagnose", "fit downslope_slide"
    uint64_t generation = 0;          // of the document it started from
    ModelSpec start_model;
    std::vector<FitDrive> drives;     // pointers into `terrain` and `rover`
    std::shared_ptr<const Terrain> terrain;
    std::shared_ptr<const RoverModel> rover;
    std::optional<Diagnosis> diagnosis;
    std::optional<FitResult> fit;
    FitOptions fit_options;           // as the fit ran (its noise estimate)
    std::string error;
    ~Job() {
        if (thread.joinable()) thread.join();
    }
};

Session::Session() : rehearser_(std::make_unique<Rehearser>()) {}
Session::~Session() = default;

ActionResult Session::start_investigation(const Action& a) {
    if (!doc_.telemetry) return fail(std::string(a.kind == Action::Kind::Fit ? "fit" : "diagnose") +
                                     ": load telemetry first (load telemetry FILE)");
    if (job_ && !job_->done) return fail(job_->what + " is still running; wait for it");
    if (job_) job_.reset();
    auto job = std::make_unique<Job>();
    job->is_fit = a.kind == Action::Kind::Fit;
    job->generation = generation_;
    job->terrain = doc_.terrain;
    job->rover = doc_.rover;
    job->start_model = doc_.model;
    FitDrive d;
    d.name = scenario_.file;
    d.rover = job->rover.get();
    d.terrain = job->terrain.get();
    d.commands = doc_.commands;
    d.start = start_;
    d.measured = measured_ ? *measured_ : measured_poses(*doc_.telemetry);
    job->drives.push_back(std::move(d));
    if (job->is_fit) {
        ModelSpec spec = doc_.model;
        if (!a.name.empty()) {
            Loaded<EffectSpec> e = effect_from_argument(a.name, labels_of(spec));
            if (!e.ok()) return fail("fit " + a.name + ": " + (e.errors.empty() ? "not an effect" : e.errors.front().message));
            spec.effects.push_back(*e.value);
        }
        if (spec.effects.empty()) return fail("fit: the model has no effects; name one to add (fit downslope_slide)");
        if (std::string p = model_problem(spec); !p.empty()) return fail("fit " + a.name + ": " + p);
        job->start_model = spec;
        job->what = a.name.empty() ? "fit" : "fit " + a.name;
    } else {
        job->what = "diagnose";
    }
    Job* j = job.get();
    j->thread = std::thread([j] {
        try {
            if (j->is_fit) {
                // As traverse fit: the residuals weighted by the measurement
                // noise estimated from the rows (the defaults gave other
                // values and a fifth smaller std than the CLI's).
                FitOptions& fo = j->fit_options;
                fo.noise = rehearse_baseline(j->start_model, j->drives, fo.rehearsal, fo.threads).noise;
                j->fit = fit_model(j->start_model, default_free_parameters(j->start_model), j->drives, fo);
            } else {
                DiagnoseOptions o;
                j->diagnosis = diagnose(j->start_model, j->drives, o);
            }
        } catch (const std::exception& e) {
            j->error = e.what();
        }
        j->done = true;
    });
    investigation_.running = true;
    investigation_.running_what = job->what;
    log_.push_back({LogLine::Level::Info, job->what + ": started"});
    job_ = std::move(job);
    return {};
}

bool Session::finish_investigation() {
    if (!job_ || !job_->done || !investigation_.running) return false;
    if (job_->thread.joinable()) job_->thread.join();
    investigation_.running = false;
    Job& j = *job_;
    char buf[400];
    if (!j.error.empty()) {
        log_.push_back({LogLine::Level::Error, j.what + ": " + j.error});
    } else if (j.diagnosis) {
        investigation_.diagnosis = std::make_shared<const Diagnosis>(std::move(*j.diagnosis));
        investigation_.last_message = investigation_.diagnosis->finding;
        // The finding is worded for the CLI ("fit --add 'X'"); in the editor that is `fit X` or add+fit.
        for (size_t at; (at = investigation_.last_message.find("fit --add '")) != std::string::npos;) {
            const size_t end = investigation_.last_message.find('\'', at + 11);
            if (end == std::string::npos) break;
            investigation_.last_message.replace(at, end - at + 1,
                                                "fit " + investigation_.last_message.substr(at + 11, end - at - 11) +
                                                    " (or its add+fit button)");
        }
        log_.push_back({LogLine::Level::Info, "diagnose: " + investigation_.last_message});
    } else if (j.fit) {
        const FitResult& f = *j.fit;
        std::snprintf(buf, sizeof buf, "%s: RMS position error %.3f m -> %.3f m (%d rehearsals, %.1f s)%s", j.what.c_str(),
                      f.before.overall.position_m.rms, f.after.overall.position_m.rms, f.rehearsals, f.seconds,
                      f.converged ? "" : "; the solver did not converge");
        investigation_.last_message = buf;
        for (const std::string& w : f.warnings) log_.push_back({LogLine::Level::Warning, j.what + ": " + w});
        if (j.generation != generation_) {
            log_.push_back({LogLine::Level::Warning, std::string(buf) + " -- not applied: the sequence or model changed "
                                                                        "while it ran; fit again"});
        } else {
            log_.push_back({LogLine::Level::Info, buf});
            investigation_.history.push_back({j.what, f.after.overall.position_m.rms,
                                              rad_to_deg(f.after.overall.heading_rad.rms)});
            Document d = doc_;
            d.model = f.spec;
            // The fitted model as traverse fit writes it: std, fit block, covariance.
            const Json file = fitted_model_json(f, j.fit_options, {doc_.telemetry_path}, {scenario_.file}, "");
            model_read_ = {f.spec, fitted_std(f), file.value("fit", Json()),
                           file.contains("covariance") ? file["covariance"] : Json()};
            commit(std::move(d), "");
        }
    }
    ++view_revision_;
    return true;
}

// The model file: the edited effects, with the std, fit block and
// covariance of the file they came from while they still describe them (the
// same effects and parameters; the fit block only while no value changed).
std::string Session::model_text() {
    // What was read with the model (each parameter's std, the fit block, the
    // covariance) describes the values it was read with: a parameter still at
    // its read value keeps its std; one set by hand since has none (its
    // uncertainty is not known); the covariance is kept over the parameters
    // that all still have theirs, and the fit block only when nothing changed.
    // Effects are matched by what they are, so turning one off or adding one
    // leaves the others' uncertainty in place.
    const ModelFile& r = model_read_;
    const ModelSpec& m = doc_.model;
    auto same_effect = [](const EffectSpec& a, const EffectSpec& b) {
        return a.effect == b.effect && a.name == b.name && a.target == b.target && a.formula == b.formula;
    };
    const std::vector<std::string> old_labels = labels_of(r.spec), new_labels = labels_of(m);
    std::vector<ParamList> stds(m.effects.size());
    // Read name (label.param) -> name now, of every parameter still at its
    // read value (a covariance may name parameters that have no std).
    std::map<std::string, std::string> kept;
    std::vector<bool> used(r.spec.effects.size(), false);
    bool dropped = false;
    for (size_t i = 0; i < m.effects.size(); ++i) {
        size_t j = 0;
        while (j < r.spec.effects.size() && (used[j] || !same_effect(r.spec.effects[j], m.effects[i]))) ++j;
        if (j == r.spec.effects.size()) continue;
        used[j] = true;
        for (const auto& [name, value] : m.effects[i].params) {
            const auto was = std::find_if(r.spec.effects[j].params.begin(), r.spec.effects[j].params.end(),
                                          [&](const auto& p) { return p.first == name; });
            const bool same_value = was != r.spec.effects[j].params.end() && was->second == value;
            if (same_value) kept[old_labels[j] + "." + name] = new_labels[i] + "." + name;
            if (j >= r.std.size()) continue;
            const auto sd = std::find_if(r.std[j].begin(), r.std[j].end(), [&](const auto& p) { return p.first == name; });
            if (sd == r.std[j].end()) continue;
            if (same_value) stds[i].push_back(*sd);
            else dropped = true;
        }
    }
    const bool unchanged = model_to_json(r.spec) == model_to_json(m);
    Json j = model_to_json(m, &stds, unchanged ? &r.fit : nullptr);
    if (!unchanged && !r.fit.is_null())
        log_.push_back({LogLine::Level::Info, "save model: the fit block is left out (the model changed since the fit)"});
    if (dropped)
        log_.push_back({LogLine::Level::Info, "save model: parameters set by hand since they were read are saved "
                                              "without a standard deviation (their uncertainty is not known)"});
    // The covariance over the parameters still at their read values (renamed with their effect's label now).
    const Json& cov = r.covariance;
    if (cov.is_object() && cov.contains("params") && cov["params"].is_array() && cov.contains("matrix") &&
        cov["matrix"].is_array() && cov["matrix"].size() == cov["params"].size()) {
        std::vector<size_t> keep;
        Json names = Json::array();
        for (size_t k = 0; k < cov["params"].size(); ++k)
            if (cov["params"][k].is_string())
                if (auto it = kept.find(cov["params"][k].get<std::string>()); it != kept.end()) {
                    keep.push_back(k);
                    names.push_back(it->second);
                }
        if (keep.size() >= 2 || (keep.size() == 1 && cov["params"].size() == 1)) {
            Json matrix = Json::array();
            bool ok = true;
            for (size_t a : keep) {
                Json row = Json::array();
                ok = ok && cov["matrix"][a].is_array() && cov["matrix"][a].size() == cov["params"].size();
                for (size_t b : keep) row.push_back(ok ? cov["matrix"][a][b] : Json(nullptr));
                matrix.push_back(row);
            }
            if (ok) j["covariance"] = {{"params", names}, {"matrix", matrix}};
        }
        if (keep.size() < cov["params"].size())
            log_.push_back({LogLine::Level::Info, "save model: the covariance is kept only over the parameters that still "
                                                  "have the values it was read with"});
    }
    return j.dump(2) + "\n";
}

Session::SavedParts Session::parts_now() const {
    return {sequence_text(), zones_geojson_text(doc_.keepout, "name"), model_to_json(doc_.model).dump(),
            doc_.terrain_path + "\n" + doc_.materials_path + "\n" + doc_.rover_spec};
}

void Session::mark_saved(const std::string& what) {
    const SavedParts now = parts_now();
    if (what == "sequence") saved_.sequence = now.sequence;
    else if (what == "model") saved_.model = now.model;
    else saved_ = now;
    unsaved_generation_ = ~0ull;
}

std::vector<std::string> Session::unsaved_parts() const {
    if (!has_world()) return {};
    if (unsaved_generation_ != generation_) {
        const SavedParts now = parts_now();
        unsaved_.clear();
        if (now.sequence != saved_.sequence) unsaved_.push_back("sequence");
        if (now.keepout != saved_.keepout) unsaved_.push_back("keep-out zones");
        if (now.model != saved_.model) unsaved_.push_back("model");
        if (now.inputs != saved_.inputs) unsaved_.push_back("terrain, rover or materials");
        unsaved_generation_ = generation_;
    }
    return unsaved_;
}

std::string Session::default_save_path(const std::string& what) const {
    if (what == "sequence") return doc_.sequence_file;
    if (what == "scenario") return scenario_.file;
    if (what == "model") return doc_.model_file;
    if (what == "session") return session_path_;
    return "";
}

ActionResult Session::fail(const std::string& message) {
    log_.push_back({LogLine::Level::Error, message});
    return {false, message};
}

const Rehearsal* Session::current() const { return result_ ? result_->shown() : nullptr; }

bool Session::result_is_current() const { return result_ && result_->generation == generation_; }

bool Session::slip_shown() const { return result_ && result_->slip != nullptr; }

std::string Session::sequence_text() const {
    return to_seq_text_keeping(doc_.seq_source, doc_.seq_parsed, doc_.commands, doc_.origin);
}

bool Session::busy() const {
    return has_world() && (!rehearser_->idle() || !result_is_current() || investigation_.running);
}

double Session::rehearsal_progress() const { return result_is_current() ? 1.0 : rehearser_->progress(); }

const Sample* Session::scrub_sample() const {
    const Rehearsal* r = current();
    if (!r || r->samples.empty()) return nullptr;
    const double t_end = r->samples.back().time_s, t = scrub_ * t_end;
    auto it = std::lower_bound(r->samples.begin(), r->samples.end(), t,
                               [](const Sample& s, double v) { return s.time_s < v; });
    if (it == r->samples.end()) --it;
    return &*it;
}

std::vector<std::string> Session::effect_labels() const { return labels_of(doc_.model); }

bool Session::poll() {
    const bool finished = finish_investigation();
    std::shared_ptr<const RehearsalResult> r = rehearser_->latest();
    if (!r || r == result_) return finished;
    if (r->generation != generation_) return finished;  // stale: of a document that is no longer current
    result_ = std::move(r);
    if (!result_->model_error.empty()) log_.push_back({LogLine::Level::Error, "model: " + result_->model_error});
    if (history_pending_ && result_->comparison) {
        history_pending_ = false;
        investigation_.history.push_back({"start: " + std::to_string(doc_.model.effects.size()) + " effects",
                                          result_->comparison->overall.position_m.rms,
                                          rad_to_deg(result_->comparison->overall.heading_rad.rms)});
    }
    ++view_revision_;
    return true;
}

void Session::wait() {
    if (!has_world()) return;
    if (job_ && investigation_.running) {
        if (job_->thread.joinable()) job_->thread.join();
        finish_investigation();
    }
    rehearser_->wait_for(generation_);
    poll();
}

void Session::restart_rehearsal() {
    ++generation_;
    ++view_revision_;
    if (!has_world()) return;
    RehearsalJob job;
    job.generation = generation_;
    job.terrain = doc_.terrain;
    job.rover = doc_.rover;
    job.start = start_;
    job.commands = doc_.commands;
    job.keepout = doc_.keepout;
    job.model = doc_.model;
    job.slip = doc_.slip;
    job.keepin = doc_.keepin;
    job.goal = scenario_.goal;
    if (doc_.telemetry != measured_source_) {
        measured_source_ = doc_.telemetry;
        measured_ = doc_.telemetry ? std::make_shared<const std::vector<MeasuredPose>>(measured_poses(*doc_.telemetry))
                                   : nullptr;
    }
    job.measured = measured_;
    rehearser_->submit(std::move(job));
}

void Session::commit(Document d, const std::string& merge_key) {
    if (merge_key.empty() || merge_key != last_merge_key_ || undo_.empty()) undo_.push_back(std::move(doc_));
    last_merge_key_ = merge_key;
    redo_.clear();
    doc_ = std::move(d);
    selected_ = std::min<int>(selected_, int(doc_.commands.size()));
    restart_rehearsal();
}

ActionResult Session::open(const std::string& path) {
    std::error_code ec;
    if (fs::is_directory(path, ec)) return fail(path + ": is a folder; open a scenario.json (or an editor session file)");
    // A validated record (traverse export) names the scenario it checked:
    // that is opened, with the model it was checked with, and what has
    // changed since the record was made is said.
    if (Loaded<Json> j = read_json_file(path); j.ok() && is_record(*j.value)) {
        Loaded<std::string> text = read_text_file(path, 256u << 20);
        Loaded<SequenceRecord> rec = text.ok() ? parse_record(*text.value, path) : Loaded<SequenceRecord>{};
        if (!rec.ok()) {
            std::string msg;
            for (const Diagnostic& d : rec.errors) msg += (msg.empty() ? "" : "\n") + format(d);
            return fail(msg.empty() ? path + ": cannot read the record" : msg);
        }
        const SequenceRecord& r = *rec.value;
        if (r.frame != "site")
            return fail(path + ": the record's inputs are in the " + r.frame + " frame convention; the editor works in "
                        "the site frame (open a site-frame scenario)");
        const std::string dir = directory_of(path);
        if (Loaded<Json> inner = read_json_file(resolve_path(dir, r.scenario)); inner.ok() && is_record(*inner.value))
            return fail(path + ": the record's scenario " + r.scenario + " is itself a record; a record names the scenario "
                        "it checked");
        ActionResult o = open(resolve_path(dir, r.scenario));
        if (!o.ok) return fail(path + ": the record's scenario: " + o.message);
        if (!r.model.empty() && !r.no_slip) {
            ActionResult m = load("model", resolve_path(dir, r.model));
            if (!m.ok) return fail(path + ": the record's model: " + m.message);
            undo_.clear();
            mark_saved("all");  // the model is the record's, not an edit
        }
        std::vector<std::string> changed;
        for (const RecordInput& in : r.inputs) {
            const std::optional<std::string> h = sha256_file(resolve_path(dir, in.path));
            if (!h || *h != in.sha256) changed.push_back(in.role + " " + in.path + (h ? " (changed)" : " (missing)"));
        }
        std::string list;
        for (const std::string& c : changed) list += (list.empty() ? "" : ", ") + c;
        log_.push_back({changed.empty() ? LogLine::Level::Info : LogLine::Level::Warning,
                        "opened the scenario of record " + path + " (exported " + r.created_utc + ", " +
                            (r.passed ? "its checks passed" : "FORCED past failed checks") + ")" +
                            (changed.empty() ? std::string("; its inputs are as recorded")
                                             : "; since it was made: " + list + ": the record no longer describes them")});
        return {};
    }
    // An editor session file names its scenario and what else was open.
    if (Loaded<Json> j = read_json_file(path); j.ok() && j.value->is_object() && j.value->contains("traverse_editor_session")) {
        const Json& s = *j.value;
        if (!s.contains("scenario") || !s["scenario"].is_string())
            return fail(path + ": /scenario: an editor session names its scenario (a path)");
        const fs::path folder = fs::path(path).parent_path();
        const std::string scen = (folder / s["scenario"].get<std::string>()).string();
        ActionResult r = open(scen);
        if (!r.ok) return fail(path + ": " + r.message);
        if (s.contains("telemetry") && s["telemetry"].is_string()) {
            ActionResult t = load("telemetry", (folder / s["telemetry"].get<std::string>()).string());
            if (!t.ok) return t;
            undo_.clear();
        }
        if (s.contains("camera"))
            if (auto c = camera_from_json(s["camera"])) camera_ = *c;
        if (s.contains("views") && s["views"].is_object())
            for (auto it = s["views"].begin(); it != s["views"].end(); ++it)
                if (auto c = camera_from_json(it.value())) views_[it.key()] = *c;
        if (s.contains("colouring") && s["colouring"].is_string()) {
            const std::string c = s["colouring"].get<std::string>();
            colouring_ = c == "slope" ? TerrainColouring::Slope : c == "material" ? TerrainColouring::Material
                                                                                   : TerrainColouring::Shaded;
        }
        if (s.contains("scrub") && s["scrub"].is_number()) scrub_ = std::clamp(s["scrub"].get<double>(), 0.0, 1.0);
        layout_ = s.contains("layout") && s["layout"].is_object() ? s["layout"] : Json::object();
        ++layout_serial_;
        session_path_ = path;
        mark_saved("all");  // as the session file has it
        ++view_revision_;
        return {};
    }
    WorldOptions wo;
    wo.quiet = true;
    Loaded<World> w = load_world_diagnosed(path, wo);
    for (const Diagnostic& d : w.warnings) log_.push_back({LogLine::Level::Warning, format(d)});
    if (!w.ok()) {
        std::string msg;
        for (const Diagnostic& d : w.errors) msg += (msg.empty() ? "" : "\n") + format(d);
        return fail(msg.empty() ? path + ": cannot open" : msg);
    }
    World& world = *w.value;
    // What the scenario names for the model is loaded too; a model that does not load is an error, the world stays.
    Document d;
    std::string model_message;
    if (!world.scenario.model_path.empty()) {
        Loaded<LoadedModel> lm = load_model(world.scenario.model_path);
        for (const Diagnostic& g : lm.warnings) log_.push_back({LogLine::Level::Warning, format(g)});
        if (lm.ok()) {
            d.model = lm.value->file.spec;
            model_read_ = lm.value->file;
        } else {
            model_read_ = {};
            model_message = lm.errors.empty() ? world.scenario.model_path + ": cannot read" : format(lm.errors.front());
        }
    } else {
        model_read_ = {};
    }
    job_.reset();  // a diagnosis or fit of the old scenario finishes first (its result is dropped)
    investigation_ = Investigation{};
    history_pending_ = false;
    written_.clear();  // another scenario: what the last one saved is not its own
    scenario_ = world.scenario;
    d.sequence_file = scenario_.sequence_path;
    d.model_file = scenario_.model_path;
    opened_keepout_text_ = zones_geojson_text(world.keepout, "name");
    opened_model_text_ = model_to_json(d.model).dump();
    d.rover = std::make_shared<const RoverModel>(world.rover);
    d.rover_spec = world.scenario.rover;
    start_ = world.scenario.start;
    d.materials_path = world.scenario.materials_path;
    d.terrain_path = world.scenario.terrain_path;
    d.terrain = std::make_shared<const Terrain>(std::move(*world.terrain));
    d.commands = world.sequence.commands;
    d.origin.assign(d.commands.size(), -1);
    if (Loaded<std::string> text = read_text_file(world.scenario.sequence_path); text.ok())
        if (Loaded<Sequence> seq = parse_sequence(*text.value, world.scenario.sequence_path); seq.ok()) {
            // The commands as typed: the world's absolute headings are
            // wrapped through degrees (270.25 is -89.75 there), which the
            // editor would write back.
            d.seq_source = *text.value;
            d.seq_parsed = *seq.value;
            d.commands = seq.value->commands;
            d.origin = each_its_own(d.commands.size());
        }
    d.keepout = world.keepout;
    d.keepin = world.keepin;
    doc_ = std::move(d);
    undo_.clear();
    redo_.clear();
    last_merge_key_.clear();
    result_.reset();
    camera_ = CameraState{};
    views_.clear();
    scrub_ = 1.0;
    selected_ = 0;
    session_path_.clear();
    log_.push_back({LogLine::Level::Info, "opened " + fs::path(path).lexically_normal().string() + " (" + std::to_string(doc_.terrain->triangle_count()) +
                                              " triangles, " + std::to_string(doc_.commands.size()) + " command" +
                                              (doc_.commands.size() == 1 ? "" : "s") + ")"});
    restart_rehearsal();
    mark_saved("all");
    if (!model_message.empty()) return fail(model_message + " (the scenario is open without its model)");
    return {};
}

ActionResult Session::load(const std::string& what, const std::string& path) {
    if (what != "telemetry" && what != "model" && what != "keepout" && what != "materials" && what != "sequence" &&
        what != "terrain" && what != "rover")
        return fail("load " + what + ": expected telemetry, model, keepout, materials, sequence, terrain or rover");
    if (!has_world() && what != "sequence") return fail("load " + what + ": open a scenario first");
    Document d = doc_;
    auto errors_text = [&](const std::vector<Diagnostic>& errs) {
        std::string msg;
        for (size_t i = 0; i < errs.size() && i < 5; ++i) msg += (msg.empty() ? "" : "\n") + format(errs[i]);
        if (errs.size() > 5) msg += "\n(" + std::to_string(errs.size() - 5) + " more)";
        return msg.empty() ? path + ": cannot read" : msg;
    };
    if (what == "sequence") {
        Loaded<std::string> text = read_text_file(path);
        if (!text.ok()) return fail(errors_text(text.errors));
        Loaded<Sequence> seq = parse_sequence(*text.value, path);
        if (!seq.ok()) return fail(errors_text(seq.errors));
        d.commands = seq.value->commands;
        d.origin = each_its_own(d.commands.size());
        d.seq_source = *text.value;
        d.seq_parsed = *seq.value;
    } else if (what == "keepout") {
        Loaded<std::vector<Zone>> z = load_zones(path, "name");
        for (const Diagnostic& g : z.warnings) log_.push_back({LogLine::Level::Warning, format(g)});
        if (!z.ok()) return fail(errors_text(z.errors));
        d.keepout = *z.value;
    } else if (what == "materials") {
        Loaded<std::vector<Zone>> z = load_zones(path, "material");
        for (const Diagnostic& g : z.warnings) log_.push_back({LogLine::Level::Warning, format(g)});
        if (!z.ok()) return fail(errors_text(z.errors));
        auto t = std::make_shared<Terrain>(*doc_.terrain);
        t->materials.zones = *z.value;
        d.terrain = std::move(t);
        d.materials_path = path;
    } else if (what == "terrain") {
        Loaded<Terrain> t = load_terrain(path);
        if (!t.ok()) return fail(errors_text(t.errors));
        if (!t.value->height_at(start_.x_m, start_.y_m))
            return fail(path + ": the start (" + number(start_.x_m) + ", " + number(start_.y_m) +
                        ") is not on this terrain; the old terrain stays");
        t.value->materials = doc_.terrain->materials;
        d.terrain = std::make_shared<const Terrain>(std::move(*t.value));
        d.terrain_path = path;
    } else if (what == "rover") {
        // A rover file (JSON or URDF), or a built-in name such as "mer".
        Loaded<RoverModel> r = load_rover(path, "");
        for (const Diagnostic& g : r.warnings) log_.push_back({LogLine::Level::Warning, format(g)});
        if (!r.ok()) return fail(errors_text(r.errors));
        for (const std::string& n : r.value->notes) log_.push_back({LogLine::Level::Info, path + ": assumed: " + n});
        d.rover = std::make_shared<const RoverModel>(std::move(*r.value));
        d.rover_spec = path;
    } else if (what == "model") {
        Loaded<LoadedModel> lm = load_model(path);
        for (const Diagnostic& g : lm.warnings) log_.push_back({LogLine::Level::Warning, format(g)});
        if (!lm.ok()) return fail(errors_text(lm.errors));
        d.model = lm.value->file.spec;
        model_read_ = lm.value->file;
        d.parked.clear();
        for (const Diagnostic& g : check_model_materials(d.model, doc_.terrain->materials, path))
            log_.push_back({LogLine::Level::Warning, format(g)});
    } else {  // telemetry
        TelemetryExpectations ex;
        ex.commands = int(doc_.commands.size());
        ex.start = start_;
        Loaded<Telemetry> t = load_telemetry(path, FrameConvention::Site, ex);
        for (const Diagnostic& g : t.warnings) log_.push_back({LogLine::Level::Warning, format(g)});
        if (!t.ok()) return fail(errors_text(t.errors));
        d.telemetry = std::make_shared<const Telemetry>(std::move(*t.value));
        d.telemetry_path = path;
        investigation_ = Investigation{};
        history_pending_ = true;
    }
    log_.push_back({LogLine::Level::Info, "loaded " + what + " " + fs::path(path).lexically_normal().string()});
    commit(std::move(d), "");
    // The part is now that file's: saved as it is, and saved back to it by default.
    if (what == "sequence") doc_.sequence_file = path, mark_saved("sequence");
    if (what == "model") doc_.model_file = path, mark_saved("model");
    return {};
}

ActionResult Session::save(const std::string& what, const std::string& path) {
    if (!has_world()) return fail("save " + what + ": nothing is open");
    // A fit still running would change the model being saved: refused (the
    // window must not freeze for the fit's minutes); a script waits for it
    // before a save (script.cpp), as its order says.
    if (job_ && job_->is_fit && investigation_.running && !job_->done)
        return fail("save " + what + ": " + job_->what + " is still running; save when it has finished (the model "
                    "saved now would be the one from before the fit)");
    if (job_ && job_->is_fit && investigation_.running) finish_investigation();
    std::string err;
    {
        std::error_code ec;  // a missing folder is made, as for screenshots, and said (a typo'd folder shows)
        const fs::path parent = fs::path(path).parent_path();
        if (!parent.empty() && !fs::exists(parent, ec) && fs::create_directories(parent, ec))
            log_.push_back({LogLine::Level::Info, "save " + what + ": made the folder " + parent.string()});
    }
    if ((what == "scenario" || what == "session") && !doc_.slip && !doc_.model.effects.empty())
        log_.push_back({LogLine::Level::Warning,
                        "save " + what + ": slip is off in the editor, but the model is saved with the scenario: "
                        "traverse rehearse uses it unless given --no-slip"});
    std::vector<std::string> wrote;  // the files this save writes
    // Every file is written to a temporary beside it and renamed over its
    // target only when all are written: a failed save leaves the files as
    // they were (assets/trajectory_io.hpp).
    StagedWrite files;
    auto stage = [&](const std::string& f, const std::string& text) {
        if (err.empty() && !files.add(f, text)) err = "save " + what + ": " + files.error();
        wrote.push_back(f);
    };
    // A file named by the save that this session had not written is replaced
    // as asked (the spec's `save ... FILE`), and said -- once it has been.
    std::vector<std::string> replaced;
    std::vector<std::string> outside;  // files outside a scenario's folder that it wrote in place: said once written
    // The files the sequence and the model are saved to: theirs from now on, as after an editor's "Save As".
    std::string saved_sequence_file, saved_model_file;
    std::vector<std::string> loaded_over;  // a scenario's own file given a part loaded from another: said once written
    auto note_replaced = [&] {
        std::error_code ec;
        const std::string c = fs::weakly_canonical(fs::absolute(path, ec), ec).string();
        bool own = std::find(written_.begin(), written_.end(), c) != written_.end();
        for (const std::string* f : {&scenario_.sequence_path, &scenario_.model_path, &doc_.sequence_file, &doc_.model_file})
            own = own || (!f->empty() && fs::weakly_canonical(fs::absolute(*f, ec), ec).string() == c);
        if (fs::exists(path, ec) && !own) replaced.push_back(path);
    };
    if (what == "sequence") {
        if (doc_.commands.empty())
            log_.push_back({LogLine::Level::Warning, "save sequence: the sequence holds no command; traverse rehearse "
                                                     "and check refuse an empty one"});
        note_replaced();
        stage(path, sequence_text());
        saved_sequence_file = path;
    } else if (what == "model") {
        note_replaced();
        stage(path, model_text());
        saved_model_file = path;
    } else if (what == "scenario" || what == "session") {
        // A scenario with its own copies of what the session edited (sequence,
        // keep-out, model) beside it, and the rest named where it is.
        // Names: X.json (or X.scenario.json / X.session.json) -> X.scenario.json, X.seq, X.keepout.geojson, X.model.json.
        const fs::path given = path;
        std::string base = given.filename().string();
        for (const char* ext : {".session.json", ".scenario.json", ".json"})
            if (base.size() > std::strlen(ext) && base.compare(base.size() - std::strlen(ext), std::strlen(ext), ext) == 0) {
                base.resize(base.size() - std::strlen(ext));
                break;
            }
        const fs::path folder = given.parent_path().empty() ? fs::path(".") : given.parent_path();
        const fs::path file = what == "session" ? folder / (base + ".scenario.json") : given;
        const std::string stem = base;
        std::error_code cec;
        auto canon = [&](const std::string& f) { return fs::weakly_canonical(fs::absolute(f, cec), cec).string(); };
        // Where the sequence, keep-out zones and model go: X.seq, ... beside
        // the scenario; but saved over the scenario it was opened from, to
        // that scenario's own files (its references stay as they were, and
        // nothing is left behind unreferenced).
        const bool in_place = !scenario_.file.empty() && canon(file.string()) == canon(scenario_.file);
        auto companion = [&](const std::string& own_path, const char* ext) {
            return in_place && !own_path.empty() ? fs::path(own_path) : folder / (stem + ext);
        };
        const fs::path seq_file = companion(scenario_.sequence_path, ".seq");
        const fs::path ko_file = companion(scenario_.keepout_path, ".keepout.geojson");
        const fs::path mo_file = companion(scenario_.model_path, ".model.json");
        // The files saved beside X are the session's: one that exists and is
        // neither what this session was opened from, nor what it saved before,
        // nor what the scenario file being replaced names (an earlier save of
        // X, by this editor or a script run before) is someone else's (a
        // hand-written X.seq): refused, not replaced.
        {
            std::vector<std::string> own = written_;
            for (const std::string* f : {&scenario_.file, &scenario_.sequence_path, &scenario_.keepout_path,
                                         &scenario_.model_path, &session_path_})
                if (!f->empty()) own.push_back(canon(*f));
            auto own_refs = [&](const fs::path& json_file, std::initializer_list<const char*> keys) {
                if (!fs::is_regular_file(json_file, cec)) return;
                const Loaded<std::string> text = read_text_file(json_file.string(), 4u << 20);
                if (!text.ok()) return;
                const Json j = Json::parse(*text.value, nullptr, false);
                if (!j.is_object()) return;
                for (const char* k : keys)
                    if (j.contains(k) && j[k].is_string()) own.push_back(canon((json_file.parent_path() / j[k].get<std::string>()).string()));
            };
            own_refs(file, {"sequence", "keepout", "model"});
            if (what == "session") {
                own_refs(given, {"scenario"});
                if (fs::exists(given, cec) && std::find(own.begin(), own.end(), canon(file.string())) != own.end())
                    own.push_back(canon(given.string()));
            }
            std::vector<std::pair<fs::path, const char*>> derived = {{seq_file, "sequence"}};
            if (what == "session") derived.push_back({file, "scenario"});
            if (!doc_.keepout.empty()) derived.push_back({ko_file, "keep-out zones"});
            if (!doc_.model.effects.empty()) derived.push_back({mo_file, "model"});
            for (const auto& [f, role] : derived)
                if (fs::exists(f, cec) && std::find(own.begin(), own.end(), canon(f.string())) == own.end())
                    return fail("save " + what + " " + path + ": " + f.string() + " exists and is not this session's; the " +
                                role + " saved with it would replace it. Save under another name, or remove that file");
            // The file named is replaced as asked; say so when it was not this session's.
            if (fs::exists(given, cec) && std::find(own.begin(), own.end(), canon(given.string())) == own.end())
                replaced.push_back(given.string());
        }
        // A path the opened scenario wrote absolute stays absolute (a shared
        // terrain named from anywhere); the others are relative to the new file.
        Json opened = Json::object();
        if (!scenario_.file.empty())
            if (Loaded<std::string> text = read_text_file(scenario_.file, 4u << 20); text.ok())
                if (Json j = Json::parse(*text.value, nullptr, false); j.is_object()) opened = j;
        auto named = [&](const char* key, const std::string& resolved) {
            if (opened.contains(key) && opened[key].is_string()) {
                const fs::path was = opened[key].get<std::string>();
                if (was.is_absolute() && canon(was.string()) == canon(resolved)) return was.string();
            }
            return relative_to(resolved, folder);
        };
        Json s;
        s["terrain"] = named("terrain", doc_.terrain_path);
        std::error_code ec;
        s["rover"] = fs::exists(doc_.rover_spec, ec) ? named("rover", doc_.rover_spec) : doc_.rover_spec;
        // The heading as it was typed: 60 degrees read and written back is
        // 59.99999999999999 through radians; nine decimals are a nanodegree.
        s["start"] = {{"x", start_.x_m}, {"y", start_.y_m}, {"yaw_deg", std::round(rad_to_deg(start_.yaw_rad) * 1e9) / 1e9}};
        s["sequence"] = relative_to(seq_file.string(), folder);
        stage(seq_file.string(), sequence_text());
        saved_sequence_file = seq_file.string();
        if (!doc_.model.effects.empty()) saved_model_file = mo_file.string();
        // The scenario's own file gets the sequence (or model) loaded from
        // elsewhere: said once written, never silent.
        auto same_file = [&](const std::string& a, const std::string& b) { return canon(a) == canon(b); };
        if (in_place && !doc_.sequence_file.empty() && !same_file(doc_.sequence_file, seq_file.string()))
            loaded_over.push_back("wrote the sequence loaded from " + doc_.sequence_file + " to the scenario's " + seq_file.string());
        if (in_place && !doc_.model.effects.empty() && !doc_.model_file.empty() && !same_file(doc_.model_file, mo_file.string()))
            loaded_over.push_back("wrote the model loaded from " + doc_.model_file + " to the scenario's " + mo_file.string());
        // In place, the scenario's own keep-out and model files are written
        // only when they changed (a hand-made GeoJSON keeps its properties);
        // one outside the scenario's folder (shared?) is said when written.
        auto shared_note = [&](const fs::path& f) {
            const fs::path rel = fs::path(relative_to(f.string(), folder));
            if (in_place && !rel.empty() && *rel.begin() == "..") outside.push_back(f.string());
        };
        if (err.empty() && !doc_.keepout.empty()) {
            s["keepout"] = relative_to(ko_file.string(), folder);
            const std::string text = zones_geojson_text(doc_.keepout, "name");
            if (!(in_place && !scenario_.keepout_path.empty() && text == opened_keepout_text_)) {
                stage(ko_file.string(), text);
                shared_note(ko_file);
            } else {
                wrote.push_back(ko_file.string());
            }
        }
        if (err.empty() && !doc_.model.effects.empty()) {
            s["model"] = relative_to(mo_file.string(), folder);
            if (!(in_place && !scenario_.model_path.empty() && model_to_json(doc_.model).dump() == opened_model_text_)) {
                stage(mo_file.string(), model_text());
                shared_note(mo_file);
            } else {
                wrote.push_back(mo_file.string());
            }
        }
        if (!doc_.materials_path.empty()) s["materials"] = named("materials", doc_.materials_path);
        if (!scenario_.keepin_path.empty()) s["keepin"] = named("keepin", scenario_.keepin_path);
        if (scenario_.goal) {
            const Goal& g = *scenario_.goal;
            s["goal"] = {{"x", g.p_m.x()}, {"y", g.p_m.y()}, {"tolerance_m", g.tolerance_m}};
            if (g.yaw_rad) {
                s["goal"]["yaw_deg"] = rad_to_deg(*g.yaw_rad);
                s["goal"]["yaw_tolerance_deg"] = rad_to_deg(g.yaw_tolerance_rad);
            }
        }
        stage(file.string(), s.dump(2) + "\n");
        if (err.empty() && what == "session") {
            Json j;
            j["traverse_editor_session"] = 1;
            j["scenario"] = file.filename().string();
            if (doc_.telemetry) j["telemetry"] = relative_to(doc_.telemetry_path, folder);
            j["camera"] = camera_json(camera_);
            Json views = Json::object();
            for (const auto& [name, c] : views_) views[name] = camera_json(c);
            j["views"] = views;
            j["colouring"] = colouring_ == TerrainColouring::Slope      ? "slope"
                             : colouring_ == TerrainColouring::Material ? "material"
                                                                        : "shaded";
            j["scrub"] = scrub_;
            j["layout"] = layout_;
            stage(path, j.dump(2) + "\n");
        }

    } else {
        return fail("save " + what + ": expected sequence, scenario, model or session");
    }
    if (err.empty() && !files.commit()) err = "save " + what + ": " + files.error();
    if (!err.empty()) return fail(err);
    {
        std::error_code ec;  // where it went, when the path given does not say (a relative one)
        const std::string abs = fs::absolute(path, ec).lexically_normal().string();
        log_.push_back({LogLine::Level::Info, "saved " + what + " " + path + (ec || abs == path ? "" : " (" + abs + ")")});
    }
    mark_saved(what == "sequence" || what == "model" ? what : "all");
    if (!saved_sequence_file.empty()) doc_.sequence_file = saved_sequence_file;
    if (!saved_model_file.empty()) doc_.model_file = saved_model_file;
    for (const std::string& f : replaced)
        log_.push_back({LogLine::Level::Warning, "save " + what + ": replaced " + f + ", which this session had not written"});
    for (const std::string& m : loaded_over) log_.push_back({LogLine::Level::Warning, "save " + what + ": " + m});
    for (const std::string& f : outside)
        log_.push_back({LogLine::Level::Warning, "save " + what + ": wrote " + f +
                                                     ", outside the scenario's folder: other scenarios naming it see the change"});
    {
        // What this save wrote (and only that) may be replaced by the next one.
        std::error_code ec;
        for (const std::string& f : wrote) written_.push_back(fs::weakly_canonical(fs::absolute(f, ec), ec).string());
    }
    return {};
}

std::vector<Command> Session::commands_to_reach(const Vec2& p_m, std::string* error) const {
    const Rehearsal* r = current();
    Pose2 from = start_;
    if (r && !r->samples.empty()) from = r->samples.back().state.pose;
    const Terrain& t = *doc_.terrain;
    if (!t.height_at(p_m.x(), p_m.y())) {
        *error = "goto " + number(p_m.x()) + " " + number(p_m.y()) + ": that point is not on the terrain";
        return {};
    }
    const Vec2 d = p_m - Vec2(from.x_m, from.y_m);
    const double dist = d.norm();
    if (dist < 0.01) {
        *error = "goto " + number(p_m.x()) + " " + number(p_m.y()) + ": the rover is already there";
        return {};
    }
    // The ARC's length is wheel distance along the ground: the terrain's profile
    // along the straight line, sampled every 5 cm (horizontal where there is no surface).
    const int n = std::max(1, int(std::ceil(dist / 0.05)));
    double length = 0.0;
    std::optional<double> z0 = t.height_at(from.x_m, from.y_m);
    for (int i = 1; i <= n; ++i) {
        const Vec2 q = Vec2(from.x_m, from.y_m) + d * (double(i) / n);
        const std::optional<double> z1 = t.height_at(q.x(), q.y());
        const double h = dist / n;
        length += z0 && z1 ? std::hypot(h, *z1 - *z0) : h;
        z0 = z1;
    }
    const double heading_deg = rad_to_deg(std::atan2(d.y(), d.x()));
    // Rounded to 0.001 degree and 1 mm: short to read, and still on the point
    // at the end of a long leg (0.1 degree, a typed value, missed it by 11 cm
    // after 135 m; 0.001 degree misses a kilometre's end by 2 cm).
    Command turn = turn_command(std::round(heading_deg * 1000.0) / 1000.0, true);
    Command arc = arc_command(std::round(length * 1000.0) / 1000.0);
    // Then corrected by rehearsing them as the session would (the chassis on
    // the ground, the model when it is shown): the profile under the centre
    // line is not what the wheels roll, and slip falls short. The TURN's
    // heading is aimed from where the turn leaves the rover, the ARC's length
    // moved by the miss along it; a few rounds bring it within a millimetre.
    if (r && r->completed && r->command_start.size() == doc_.commands.size()) {
        std::unique_ptr<EffectsModel> model;
        RehearsalOptions opt;
        if (slip_shown()) {
            std::vector<EffectsError> errors;
            model = EffectsModel::build(doc_.model, &errors);
            if (model) {
                model->bind(t.materials);
                opt.effects = model.get();
            }
        }
        std::vector<Command> cmds = doc_.commands;
        cmds.push_back(turn);
        cmds.push_back(arc);
        double best_miss = std::numeric_limits<double>::infinity();
        for (int round = 0; round < 5; ++round) {
            const Rehearsal g = rehearse_from(*doc_.rover, t, cmds, *r, int(doc_.commands.size()), start_, opt);
            if (!g.completed || g.samples.empty() || g.command_start.size() != cmds.size()) break;
            const Pose2 turned = g.command_start.back().pose, end = g.samples.back().state.pose;
            const Vec2 miss = p_m - Vec2(end.x_m, end.y_m);
            if (miss.norm() < best_miss) {  // the best tried is kept
                best_miss = miss.norm();
                turn = cmds[cmds.size() - 2];
                arc = cmds.back();
            }
            if (miss.norm() < 0.001) break;
            const Vec2 aim = p_m - Vec2(turned.x_m, turned.y_m);
            const Vec2 dir = Vec2(end.x_m - turned.x_m, end.y_m - turned.y_m).normalized();
            if (!dir.allFinite() || aim.norm() < 0.01) break;
            const double h = rad_to_deg(std::atan2(aim.y(), aim.x()));
            const double len = cmds.back().length_m + miss.dot(dir) * cmds.back().length_m /
                                                          std::max(0.01, Vec2(end.x_m - turned.x_m, end.y_m - turned.y_m).norm());
            if (!(len > 0.0)) break;
            cmds[cmds.size() - 2] = turn_command(std::round(h * 1000.0) / 1000.0, true);
            cmds.back() = arc_command(std::round(len * 1000.0) / 1000.0);
        }
    }
    return {turn, arc};
}

std::optional<Vec3> Session::pick(const Camera& camera, float aspect, double x01, double y01) const {
    if (!has_world()) return std::nullopt;
    const Terrain& t = *doc_.terrain;
    const Mat4f inv = (projection_matrix(camera, aspect) * view_matrix(camera)).inverse();
    const float nx = float(2.0 * x01 - 1.0), ny = float(1.0 - 2.0 * y01);
    const Eigen::Vector4f a = inv * Eigen::Vector4f(nx, ny, -1, 1), b = inv * Eigen::Vector4f(nx, ny, 1, 1);
    const Vec3 o = t.origin_m();
    const Vec3 p0 = o + (a.head<3>() / a.w()).cast<double>(), p1 = o + (b.head<3>() / b.w()).cast<double>();
    const Vec3 dir = (p1 - p0).normalized();
    // March the ray through the terrain's box; bisect the first crossing below the surface.
    const Vec3 lo = t.min_m(), hi = t.max_m();
    double s0 = 0.0, s1 = (p1 - p0).norm();
    for (int k = 0; k < 3; ++k) {  // clip to the box (slab method)
        if (std::abs(dir[k]) < 1e-12) {
            if (p0[k] < lo[k] - 1 || p0[k] > hi[k] + 1) return std::nullopt;
            continue;
        }
        double ta = (lo[k] - 1 - p0[k]) / dir[k], tb = (hi[k] + 1 - p0[k]) / dir[k];
        if (ta > tb) std::swap(ta, tb);
        s0 = std::max(s0, ta);
        s1 = std::min(s1, tb);
    }
    if (s0 > s1) return std::nullopt;
    const double step = std::max(0.01, t.cell_size_m() * 0.5);
    auto below = [&](double s) {
        const Vec3 p = p0 + s * dir;
        const std::optional<double> z = t.height_at(p.x(), p.y());
        return z && p.z() <= *z;
    };
    double prev = s0;
    for (double s = s0; s <= s1 + step; s += step) {
        const double sc = std::min(s, s1);
        if (below(sc)) {
            double lo_s = prev, hi_s = sc;
            for (int i = 0; i < 40; ++i) {
                const double mid = 0.5 * (lo_s + hi_s);
                (below(mid) ? hi_s : lo_s) = mid;
            }
            const Vec3 p = p0 + hi_s * dir;
            const std::optional<double> z = t.height_at(p.x(), p.y());
            return Vec3(p.x(), p.y(), z ? *z : p.z());
        }
        prev = sc;
        if (sc >= s1) break;
    }
    return std::nullopt;
}

ActionResult Session::edit_document(const Action& a, Document& d) {
    const int n = int(d.commands.size());
    if (d.origin.size() != d.commands.size()) d.origin.assign(d.commands.size(), -1);  // never indexed past
    auto check_index = [&](int i, int hi, const char* what) -> std::string {
        if (i < 1 || i > hi)
            return std::string(what) + " " + std::to_string(i) + ": the sequence has " + std::to_string(n) +
                   " command" + (n == 1 ? "" : "s") + " (numbered from 1)";
        return "";
    };
    switch (a.kind) {
    case Action::Kind::Append:
        d.commands.push_back(a.command);
        d.origin.push_back(-1);  // a new command: no comment of another's
        return {};
    case Action::Kind::Insert:
        if (std::string e = check_index(a.index, n + 1, "insert"); !e.empty()) return {false, e};
        d.commands.insert(d.commands.begin() + (a.index - 1), a.command);
        d.origin.insert(d.origin.begin() + (a.index - 1), -1);
        return {};
    case Action::Kind::Delete:
        if (std::string e = check_index(a.index, n, "delete"); !e.empty()) return {false, e};
        d.commands.erase(d.commands.begin() + (a.index - 1));
        d.origin.erase(d.origin.begin() + (a.index - 1));  // its comments go with it
        return {};
    case Action::Kind::Move: {
        if (std::string e = check_index(a.index, n, "move"); !e.empty()) return {false, e};
        if (std::string e = check_index(a.index2, n, "move to"); !e.empty()) return {false, e};
        const Command c = d.commands[a.index - 1];
        d.commands.erase(d.commands.begin() + (a.index - 1));
        d.commands.insert(d.commands.begin() + (a.index2 - 1), c);
        const int o = d.origin[a.index - 1];  // its comments move with it
        d.origin.erase(d.origin.begin() + (a.index - 1));
        d.origin.insert(d.origin.begin() + (a.index2 - 1), o);
        return {};
    }
    case Action::Kind::Edit: {
        if (std::string e = check_index(a.index, n, "edit"); !e.empty()) return {false, e};
        if (std::string e = edit_params_problem(a.params, nullptr); !e.empty())
            return {false, "edit " + std::to_string(a.index) + ": " + e};
        // The command's canonical text with the edited keys replaced, parsed
        // again: the same rules and messages as a typed sequence.
        const Command& c = d.commands[a.index - 1];
        // Keys of the other kind would be dropped or refused by the reader
        // with a puzzling message (a TURN's radius=straight changed nothing):
        // said here, as the command's kind.
        for (const auto& [k, v] : a.params) {
            std::string key = k;
            for (char& ch : key) ch = char(std::tolower(static_cast<unsigned char>(ch)));
            const bool arc_key = key == "length" || key == "radius";
            if (c.kind == Command::Kind::Turn && arc_key)
                return {false, "edit " + std::to_string(a.index) + ": command " + std::to_string(a.index) +
                                   " is a TURN, which takes heading= or by=; '" + key + "' is an ARC's"};
            if (c.kind != Command::Kind::Turn && !arc_key)
                return {false, "edit " + std::to_string(a.index) + ": command " + std::to_string(a.index) +
                                   " is an ARC, which takes length= and radius=; '" + key + "' is a TURN's"};
        }
        std::vector<std::pair<std::string, std::string>> kv;
        std::istringstream in(canonical_text(c));
        std::string keyword, tok;
        in >> keyword;
        while (in >> tok) {
            const size_t eq = tok.find('=');
            kv.emplace_back(tok.substr(0, eq), tok.substr(eq + 1));
        }
        for (const auto& [k, v] : a.params) {
            std::string key = k;
            for (char& ch : key) ch = char(std::tolower(static_cast<unsigned char>(ch)));
            if (c.kind == Command::Kind::Turn && (key == "heading" || key == "by"))
                kv.clear();  // a TURN is either absolute or relative
            bool found = false;
            for (auto& [kk, vv] : kv)
                if (kk == key) vv = v, found = true;
            if (!found) kv.emplace_back(key, v);
        }
        std::string text = keyword;
        for (const auto& [k, v] : kv)
            if (!(k == "radius" && straight_radius(v))) text += " " + k + "=" + v;
        Loaded<Sequence> s = parse_sequence(text, "edit " + std::to_string(a.index));
        if (!s.ok() || s.value->commands.size() != 1) {
            std::string msg = s.errors.empty() ? "not one command" : s.errors.front().message;
            return {false, "edit " + std::to_string(a.index) + ": " + text + ": " + msg};
        }
        d.commands[a.index - 1] = s.value->commands.front();
        return {};
    }
    case Action::Kind::Text: {
        // No command at all (blank, or only comments) is an empty sequence: where a drive is built from nothing.
        bool blank = true;
        std::istringstream lines(a.text);
        for (std::string l; std::getline(lines, l);) {
            const size_t b = l.find_first_not_of(" \t\r");
            if (b != std::string::npos && l[b] != '#') blank = false;
        }
        if (blank) {
            d.commands.clear();
            d.origin.clear();
            d.seq_source = a.text;
            d.seq_parsed = {};
            return {};
        }
        Loaded<Sequence> s = parse_sequence(a.text, "sequence text");
        if (!s.ok()) {
            std::string msg;
            for (size_t i = 0; i < s.errors.size() && i < 3; ++i) msg += (msg.empty() ? "" : "\n") + format(s.errors[i]);
            return {false, msg};
        }
        d.commands = s.value->commands;
        d.origin = each_its_own(d.commands.size());
        d.seq_source = a.text;
        d.seq_parsed = *s.value;
        return {};
    }
    case Action::Kind::Goto: {
        std::string error;
        std::vector<Command> add = commands_to_reach(a.point, &error);
        if (add.empty()) return {false, error};
        // The TURN and ARC start where the drive as shown ends; when it halts
        // (a keep-out zone, an obstacle) they come after the command it stops
        // in, and a rover driving the sequence never gets to them.
        if (const Rehearsal* r = current(); r && !r->completed && !r->samples.empty()) {
            const Event* stop = nullptr;
            for (const Event& e : r->events)
                if (e.kind == Event::Kind::Stop) stop = &e;
            const Pose2 end = r->samples.back().state.pose;
            const int in = stop && stop->command >= 0 ? stop->command + 1 : int(r->command_start.size());
            log_.push_back({LogLine::Level::Warning,
                            "goto " + number(a.point.x()) + " " + number(a.point.y()) + ": the drive stops in command " +
                                std::to_string(in) + " at (" + number(std::round(end.x_m * 1000) / 1000) + ", " +
                                number(std::round(end.y_m * 1000) / 1000) + ")" + (stop ? " (" + stop->code + ")" : "") +
                                ", before the end of the sequence: the TURN and ARC appended after command " +
                                std::to_string(d.commands.size()) + " are never reached -- edit or delete the commands "
                                "from " + std::to_string(in) + " on first"});
        }
        d.commands.insert(d.commands.end(), add.begin(), add.end());
        d.origin.resize(d.commands.size(), -1);
        return {};
    }
    case Action::Kind::KeepoutAdd: {
        if (a.name.empty()) return {false, "keepout add: name the zone"};
        for (const Zone& z : d.keepout)
            if (z.name == a.name) return {false, "keepout add " + a.name + ": a zone of that name exists"};
        if (a.points.size() < 3) return {false, "keepout add " + a.name + ": a zone needs at least 3 vertices"};
        if (std::string e = crossing_problem(a.points); !e.empty()) return {false, "keepout add " + a.name + ": " + e};
        double area2 = 0.0;  // twice the signed area (shoelace)
        for (size_t i = 0; i < a.points.size(); ++i) {
            const Vec2 &p = a.points[i], &q = a.points[(i + 1) % a.points.size()];
            area2 += p.x() * q.y() - q.x() * p.y();
        }
        if (std::abs(area2) < 2e-4)
            return {false, "keepout add " + a.name + ": the vertices enclose no area (on one line?); give a polygon"};
        Zone z;
        z.name = a.name;
        z.parts.push_back({a.points, {}});
        update_bounds(z);
        d.keepout.push_back(std::move(z));
        return {};
    }
    case Action::Kind::KeepoutMove:
    case Action::Kind::KeepoutDelete: {
        auto it = std::find_if(d.keepout.begin(), d.keepout.end(), [&](const Zone& z) { return z.name == a.name; });
        if (it == d.keepout.end()) {
            std::string names;
            for (const Zone& z : d.keepout) names += (names.empty() ? "" : ", ") + z.name;
            return {false, std::string(a.kind == Action::Kind::KeepoutDelete ? "keepout delete " : "keepout move ") + a.name +
                               ": no such zone (zones: " + (names.empty() ? "none" : names) + ")"};
        }
        if (a.kind == Action::Kind::KeepoutDelete) {
            d.keepout.erase(it);
            return {};
        }
        int k = a.index;
        for (PolygonPart& p : it->parts) {
            if (k >= 1 && k <= int(p.outer.size())) {
                Ring moved = p.outer;
                moved[k - 1] = a.point;
                if (std::string e = crossing_problem(moved); !e.empty())
                    return {false, "keepout move " + a.name + " " + std::to_string(a.index) + ": " + e};
                p.outer = std::move(moved);
                update_bounds(*it);
                return {};
            }
            k -= int(p.outer.size());
        }
        size_t count = 0;
        for (const PolygonPart& p : it->parts) count += p.outer.size();
        return {false, "keepout move " + a.name + " " + std::to_string(a.index) + ": the zone has " +
                           std::to_string(count) + " vertices (numbered from 1)"};
    }
    case Action::Kind::EffectOn: {
        std::vector<std::string> labels = labels_of(d.model);
        EffectSpec e;
        int existing = -1;
        if (a.name.rfind("custom:", 0) == 0) {
            Loaded<EffectSpec> le = effect_from_argument(a.name, labels);
            if (!le.ok()) return {false, "effect on " + a.name + ": " + (le.errors.empty() ? "bad effect" : le.errors.front().message)};
            e = *le.value;
        } else {
            for (size_t i = 0; i < labels.size(); ++i)
                if (labels[i] == a.name) existing = int(i);
            if (existing >= 0) {
                e = d.model.effects[existing];
            } else if (auto p = d.parked.find(a.name); p != d.parked.end()) {
                e = p->second;
            } else {
                const EffectInfo* info = catalogue_entry(a.name);
                if (!info) return {false, "effect on " + a.name + ": not a catalogue effect (" + catalogue_names() +
                                              ", or custom:TARGET=FORMULA)"};
                e.effect = info->name;
                for (const ParamInfo& p : info->params)
                    if (p.primary) e.params.emplace_back(p.name, p.default_value);
            }
        }
        for (const auto& [k, v] : a.params) {
            const std::optional<double> x = parse_number(v);
            if (!x) return {false, "effect on " + a.name + ": " + k + "=" + v + ": expected a number"};
            bool found = false;
            for (auto& [pk, pv] : e.params)
                if (pk == k) pv = *x, found = true;
            if (!found) e.params.emplace_back(k, *x);
        }
        if (existing >= 0) d.model.effects[existing] = e;
        else d.model.effects.push_back(e);
        d.parked.erase(a.name);
        if (std::string p = model_problem(d.model); !p.empty()) return {false, "effect on " + a.name + ": " + p};
        if (e.effect == "custom") {  // what the formula's names became: a typo shows here as a parameter
            std::string names;
            for (const auto& [k, v] : e.params) names += (names.empty() ? "" : ", ") + k + "=" + number(v);
            log_.push_back({LogLine::Level::Info, "effect on " + a.name + ": parameters " +
                                                      (names.empty() ? std::string("none") : names) +
                                                      " (names that are not variables; set them with param or fit)"});
        }
        ModelSpec one;
        one.effects.push_back(e);
        for (const Diagnostic& g : check_model_materials(one, d.terrain->materials, "effect on " + a.name))
            log_.push_back({LogLine::Level::Warning, format(g)});
        return {};
    }
    case Action::Kind::EffectOff: {
        std::vector<std::string> labels = labels_of(d.model);
        for (size_t i = 0; i < labels.size(); ++i)
            if (labels[i] == a.name) {
                d.parked[a.name] = d.model.effects[i];
                d.model.effects.erase(d.model.effects.begin() + long(i));
                return {};
            }
        std::string on;
        for (const std::string& l : labels) on += (on.empty() ? "" : ", ") + l;
        return {false, "effect off " + a.name + ": not on (on: " + (on.empty() ? "none" : on) + ")"};
    }
    case Action::Kind::Param: {
        const size_t dot = a.name.rfind('.');
        const std::vector<std::string> labels = labels_of(d.model);
        std::string names;
        for (size_t i = 0; i < labels.size(); ++i)
            for (const auto& [k, v] : d.model.effects[i].params) names += (names.empty() ? "" : ", ") + labels[i] + "." + k;
        const std::string bad = "param " + a.name + ": no such parameter (the model has: " +
                                (names.empty() ? "none; turn an effect on first" : names) + ")";
        if (dot == std::string::npos) return {false, bad};
        const std::string label = a.name.substr(0, dot), param = a.name.substr(dot + 1);
        for (size_t i = 0; i < labels.size(); ++i) {
            if (labels[i] != label) continue;
            for (auto& [k, v] : d.model.effects[i].params)
                if (k == param) {
                    v = a.value;
                    if (std::string p = model_problem(d.model); !p.empty()) return {false, "param " + a.name + ": " + p};
                    return {};
                }
            // A catalogue parameter the effect does not list yet (per-wheel slip, ...) is added.
            if (const EffectInfo* info = catalogue_entry(d.model.effects[i].effect))
                for (const ParamInfo& pi : info->params)
                    if (param == pi.name) {
                        d.model.effects[i].params.emplace_back(param, a.value);
                        if (std::string p = model_problem(d.model); !p.empty()) return {false, "param " + a.name + ": " + p};
                        return {};
                    }
        }
        return {false, bad};
    }
    case Action::Kind::Slip:
        d.slip = a.flag;
        return {};
    default:
        return {false, "not an edit"};
    }
}

ActionResult Session::apply(const Action& a) {
    using K = Action::Kind;
    switch (a.kind) {
    case K::Open:
        return open(a.path);
    case K::Load:
        return load(a.what, a.path);
    case K::Save:
        return save(a.what, a.path);
    case K::Diagnose:
    case K::Fit:
        if (!has_world()) return fail("open a scenario first");
        return start_investigation(a);
    case K::Undo:
        if (undo_.empty()) return fail("undo: nothing to undo");
        redo_.push_back(std::move(doc_));
        doc_ = std::move(undo_.back());
        undo_.pop_back();
        last_merge_key_.clear();
        selected_ = std::min<int>(selected_, int(doc_.commands.size()));
        restart_rehearsal();
        return {};
    case K::Redo:
        if (redo_.empty()) return fail("redo: nothing to redo");
        undo_.push_back(std::move(doc_));
        doc_ = std::move(redo_.back());
        redo_.pop_back();
        last_merge_key_.clear();
        selected_ = std::min<int>(selected_, int(doc_.commands.size()));
        restart_rehearsal();
        return {};
    case K::View:
        if (a.what == "top" || a.what == "oblique" || a.what == "chase") {
            camera_.view = a.what == "top" ? ViewKind::Top : a.what == "oblique" ? ViewKind::Oblique : ViewKind::Chase;
        } else if (auto it = views_.find(a.what); it != views_.end()) {
            camera_ = it->second;
        } else {
            std::string names;
            for (const auto& [n, c] : views_) names += ", " + n;
            return fail("view " + a.what + ": expected top, oblique, chase" + names + " (a saved view)");
        }
        ++view_revision_;
        return {};
    case K::SaveView:
        if (a.name.empty() || a.name == "top" || a.name == "oblique" || a.name == "chase")
            return fail("view save: give the view a name other than top, oblique or chase");
        views_[a.name] = camera_;
        return {};
    case K::Camera:
        if (!a.eye_m.allFinite() || !a.target_m.allFinite() || (a.eye_m - a.target_m).norm() < 1e-6)
            return fail("camera: the eye and the target must be two different points");
        camera_.view = ViewKind::Explicit;
        camera_.eye_m = a.eye_m;
        camera_.target_m = a.target_m;
        if (a.value > 0) {
            if (a.value >= 170) return fail("camera: the field of view must be below 170 degrees");
            camera_.fov_deg = a.value;
        }
        ++view_revision_;
        return {};
    case K::Orbit:
    case K::Pan:
    case K::Zoom: {
        if (!has_world()) return fail("open a scenario first");
        if (!std::isfinite(a.value) || !std::isfinite(a.value2)) return fail("camera: expected numbers");
        // From the camera as shown (a framed view is made explicit first).
        CameraState c = camera_;
        if (c.view != ViewKind::Explicit) {
            EditorSceneOptions o;
            o.terrain_mesh = false;
            o.handles = o.contours = o.grid = o.labels = false;
            const Scene sc = editor_scene(*this, o);
            c = explicit_camera(sc.camera, sc.origin_m);
        }
        const Vec3 off = c.eye_m - c.target_m;
        const double r = off.norm();
        if (a.kind == K::Orbit) {
            const double az = std::atan2(off.y(), off.x()) + deg_to_rad(a.value);
            const double el = std::clamp(std::asin(std::clamp(off.z() / r, -1.0, 1.0)) + deg_to_rad(a.value2),
                                         deg_to_rad(3.0), deg_to_rad(89.0));
            c.eye_m = c.target_m + r * Vec3(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
        } else if (a.kind == K::Pan) {
            const Vec3 fwd = -off / r;
            Vec3 right = fwd.cross(Vec3::UnitZ());
            right = right.norm() < 1e-9 ? Vec3::UnitX() : Vec3(right.normalized());
            const Vec3 up = right.cross(fwd);
            const double half_h = r * std::tan(deg_to_rad(c.fov_deg) * 0.5);
            const Vec3 shift = 2.0 * half_h * (a.value * right + a.value2 * up);
            c.eye_m += shift;
            c.target_m += shift;
        } else {
            if (a.value <= 0) return fail("zoom: the factor must be positive (below 1 moves closer)");
            c.eye_m = c.target_m + off * a.value;
        }
        camera_ = c;
        ++view_revision_;
        return {};
    }
    case K::Scrub:
        if (!std::isfinite(a.value) || a.value < 0 || a.value > 1) return fail("scrub: expected a fraction 0..1");
        scrub_ = a.value;
        ++view_revision_;
        return {};
    case K::Select:
        if (a.index < 0 || a.index > int(doc_.commands.size()))
            return fail("select " + std::to_string(a.index) + ": no such command");
        selected_ = a.index;
        ++view_revision_;
        return {};
    case K::Colour:
        if (a.what == "shaded") colouring_ = TerrainColouring::Shaded;
        else if (a.what == "slope") colouring_ = TerrainColouring::Slope;
        else if (a.what == "material") colouring_ = TerrainColouring::Material;
        else return fail("colour " + a.what + ": expected shaded, slope or material");
        ++view_revision_;
        return {};
    default:
        break;
    }
    if (!has_world()) return fail("open a scenario first");
    if (a.kind == K::Goto) wait();  // the TURN and ARC start where the drive now ends
    Document d = doc_;
    ActionResult r = edit_document(a, d);
    if (!r.ok) return fail(r.message);
    // What the sequence's reader warns of, said here too (a typed sequence gets it from the parser).
    if (a.kind == K::Append || a.kind == K::Insert || a.kind == K::Edit || (a.kind == K::Text && a.merge_key != "typing")) {
        int zero = 0;
        for (const Command& c : d.commands) zero += c.kind == Command::Kind::Arc && c.length_m == 0.0;
        int before = 0;
        for (const Command& c : doc_.commands) before += c.kind == Command::Kind::Arc && c.length_m == 0.0;
        if (zero > before)
            log_.push_back({LogLine::Level::Warning, "ARC length=0 drives nowhere; remove the command or give its length"});
    }
    commit(std::move(d), a.merge_key);
    return r;
}

}  // namespace traverse::editor
