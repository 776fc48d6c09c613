// The editor session: everything a driver's editor holds -- scenario, rover,
// terrain, sequence, keep-out zones, effects model, telemetry, camera,
// selection, timeline cursor, the current rehearsal and the undo history --
// with no ImGui and no GL in it. It changes only through typed actions
// (apply()), so the window's panels, the headless script runner and the tests
// all go through one path, and undo/redo covers every action that changes
// the document.
//
// Undo: snapshots of the Document (the sequence, zones, model, slip switch,
// telemetry, and the terrain by shared pointer, so a snapshot costs the size
// of the editable data, not the terrain). The camera, the timeline cursor and
// the selection are views of the document, not edits, and are not undone.
//
// Rehearsal: on a worker thread (EditorRehearser), started after every edit
// from the first changed command (rehearse_from); each job carries the
// session's generation and a result from an older generation is dropped,
// never shown as current.
#pragma once

#include "app/editor/rehearser.hpp"
#include "assets/json_util.hpp"
#include "assets/model_io.hpp"
#include "assets/scenario_io.hpp"
#include "assets/telemetry_io.hpp"
#include "render/scene.hpp"
#include "sequence/parser.hpp"
#include "sim/diagnose.hpp"
#include "sim/effects.hpp"
#include "sim/fit.hpp"
#include "sim/motion.hpp"
#include "sim/rover_model.hpp"
#include "sim/terrain.hpp"
#include "sim/zones.hpp"

#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace traverse::editor {

// What undo and redo restore.
struct Document {
    std::shared_ptr<const Terrain> terrain;     // materials included
    std::shared_ptr<const RoverModel> rover;
    std::vector<Command> commands;
    // The .seq text the commands were last read or typed from, and what it
    // parsed to: its comments and spellings are written back with the
    // commands that are still there (to_seq_text_keeping).
    std::string seq_source;
    Sequence seq_parsed;
    // For each command, the index in seq_parsed of the command it is (moved
    // or edited, it is still that one and keeps its comments), or -1 for one
    // added since (which takes no comment).
    std::vector<int> origin;
    std::vector<Zone> keepout;
    std::vector<Zone> keepin;  // the scenario's keep-in corridors: drawn, not edited
    ModelSpec model;                            // the effects switched on
    std::map<std::string, EffectSpec> parked;   // effects switched off, by label, kept with their parameters
    bool slip = true;                           // show the drive with the model (when it has effects)
    std::shared_ptr<const Telemetry> telemetry; // null: none loaded
    // Where the terrain, materials and telemetry came from (what a saved scenario or session names).
    std::string terrain_path, materials_path, telemetry_path;
    std::string rover_spec;                     // a built-in name or a rover file
    // Where the sequence and the model go with no path typed: the file each
    // was last loaded from or saved to (the scenario's own at first; `load
    // sequence B.seq` makes it B.seq, `save sequence C.seq` C.seq), so a
    // default Save never writes one part's content over another's file.
    // Part of the document, so an undo past a load takes it back too.
    std::string sequence_file, model_file;
};

// The viewport's camera: a framed view, or an explicit eye and target (orbit, pan, zoom, `camera`).
struct CameraState {
    ViewKind view = ViewKind::Top;
    Vec3 eye_m{0, 0, 0}, target_m{0, 0, 0};  // site frame, ViewKind::Explicit
    double fov_deg = 40.0;
};

// One typed user action. Scripts, panels and tests build these.
struct Action {
    enum class Kind {
        Open,          // path: scenario (replaces the session)
        Load,          // what: telemetry|model|keepout|materials|sequence|terrain|rover; path
        Append,        // command
        Insert,        // index (1-based), command
        Edit,          // index, params (key=value)
        Delete,        // index
        Move,          // index -> index2
        Text,          // text: the whole sequence as .seq text
        Goto,          // point: append the TURN + ARC that reach it
        KeepoutAdd,    // name, points
        KeepoutMove,   // name, index (vertex, 1-based), point
        KeepoutDelete, // name
        EffectOn,      // name (catalogue name or custom:[NAME:]TARGET=FORMULA), params
        EffectOff,     // name
        Param,         // name (LABEL.PARAM), value
        Slip,          // flag
        Undo,
        Redo,
        View,          // what: top|oblique|chase, or a saved view's name
        SaveView,      // name: remember the current camera
        Camera,        // eye, target, value (fov, degrees; 0 = keep)
        Orbit,         // value: degrees about the vertical, value2: degrees of elevation (about the target)
        Pan,           // value, value2: right / up, in view heights
        Zoom,          // value: distance factor (< 1 closer)
        Scrub,         // value: fraction of the drive
        Select,        // index: command (0 = none)
        Colour,        // what: shaded|slope|material
        Save,          // what: sequence|scenario|model|session; path
        Diagnose,      // rank the catalogue's effects against the telemetry (background)
        Fit,           // name: the effect to add ("downslope_slide", "custom:..."), "" = refit the model; background
    };
    Kind kind = Kind::Undo;
    std::string what, name, path, text;
    int index = 0, index2 = 0;
    Command command;
    std::vector<std::pair<std::string, std::string>> params;
    std::vector<Vec2> points;
    Vec2 point{0, 0};
    Vec3 eye_m{0, 0, 0}, target_m{0, 0, 0};
    double value = 0.0, value2 = 0.0;
    bool flag = false;
    // Actions with the same non-empty key in a row are one undo step (a slider being dragged).
    std::string merge_key;
};

struct ActionResult {
    bool ok = true;
    std::string message;  // why it failed, for the driver
};

// Model versus measurement: the last diagnosis, a fit under way, and the
// error after each step of the investigation (the chart of the error falling).
struct InvestigationStep {
    std::string label;             // "start", "+ downslope_slide (fit)", ...
    double rms_position_m = 0.0;
    double rms_heading_deg = 0.0;
};
struct Investigation {
    bool running = false;          // a diagnosis or a fit is under way
    std::string running_what;      // "diagnose", "fit downslope_slide"
    std::shared_ptr<const Diagnosis> diagnosis;  // the last one
    std::vector<InvestigationStep> history;
    std::string last_message;      // the last fit's or diagnosis's summary
};

// A line in the editor's message log.
struct LogLine {
    enum class Level { Info, Warning, Error };
    Level level = Level::Info;
    std::string text;
};

class Session {
public:
    Session();
    ~Session();
    Session(const Session&) = delete;
    Session& operator=(const Session&) = delete;

    ActionResult apply(const Action& action);

    // Installs a finished rehearsal if it is current; true when something changed.
    bool poll();
    // Blocks until the rehearsal of the current document is installed.
    void wait();
    bool busy() const;              // a rehearsal of the current document is still running
    double rehearsal_progress() const;

    // ---- What the views read ------------------------------------------------
    bool has_world() const { return doc_.terrain != nullptr; }
    const Document& document() const { return doc_; }
    const std::vector<Command>& commands() const { return doc_.commands; }
    const RoverModel& rover() const { return *doc_.rover; }
    const Pose2& start() const { return start_; }
    const std::string& scenario_path() const { return scenario_.file; }
    const Scenario& scenario() const { return scenario_; }
    // The rehearsal shown as current (with the model when slip is on and the
    // model has effects, else the rigid one), null before the first is done.
    std::shared_ptr<const RehearsalResult> result() const { return result_; }
    const Rehearsal* current() const;
    bool result_is_current() const;  // the installed result is of the document as it is now
    bool slip_shown() const;         // the current rehearsal includes the model
    std::string sequence_text() const;  // the sequence as .seq text (the text view)
    const CameraState& camera() const { return camera_; }
    const std::map<std::string, CameraState>& saved_views() const { return views_; }
    TerrainColouring colouring() const { return colouring_; }
    double scrub() const { return scrub_; }
    // The sample at the timeline cursor (null without a rehearsal).
    const Sample* scrub_sample() const;
    int selected() const { return selected_; }  // 1-based command, 0 = none
    const std::vector<LogLine>& log() const { return log_; }
    const Investigation& investigation() const { return investigation_; }
    size_t undo_depth() const { return undo_.size(); }
    size_t redo_depth() const { return redo_.size(); }
    uint64_t generation() const { return generation_; }  // changes with every document edit
    uint64_t view_revision() const { return view_revision_; }  // changes with every change a view shows
    // The label of each effect of the model, and its parameter names "<label>.<param>".
    std::vector<std::string> effect_labels() const;
    // The TURN and ARC that reach a site point from the end of the current drive.
    std::vector<Command> commands_to_reach(const Vec2& p_m, std::string* error) const;
    // The site point under a normalised viewport position (x, y in 0..1 from the
    // top left) for a camera and aspect, by ray casting the terrain.
    std::optional<Vec3> pick(const Camera& camera, float aspect, double x01, double y01) const;

    // Edits not saved yet: the parts of the document that differ from what
    // was opened or last saved ("sequence", "keep-out zones", "model",
    // "terrain, rover or materials"); empty when everything is saved. An edit
    // undone back to the saved state is saved again. The window's title shows
    // it and closing asks first; scripts are not affected.
    std::vector<std::string> unsaved_parts() const;
    bool unsaved() const { return !unsaved_parts().empty(); }
    // Where a save with no path typed goes: for the sequence and the model,
    // the file it was last loaded from or saved to (at first the scenario's);
    // the scenario, the session file; or "" when there is none.
    std::string default_save_path(const std::string& what) const;

    const Json& layout() const { return layout_; }
    void set_layout(Json layout) { layout_ = std::move(layout); }
    uint64_t layout_serial() const { return layout_serial_; }  // changes when a session file brings a layout
    void info(const std::string& text) { log_.push_back({LogLine::Level::Info, text}); }

private:
    ActionResult open(const std::string& path);
    ActionResult load(const std::string& what, const std::string& path);
    ActionResult save(const std::string& what, const std::string& path);
    ActionResult edit_document(const Action& a, Document& d);
    void commit(Document d, const std::string& merge_key);
    ActionResult start_investigation(const Action& a);
    bool finish_investigation();
    void restart_rehearsal();
    ActionResult fail(const std::string& message);
    std::string model_text();  // the model file save writes
    // What unsaved_parts() compares: the document's parts as last opened or saved.
    struct SavedParts {
        std::string sequence, keepout, model, inputs;
    };
    SavedParts parts_now() const;
    void mark_saved(const std::string& what);  // "sequence", "model", or "all"

    Scenario scenario_;
    // The model as last read or fitted, with what the editor does not edit
    // (its std, fit block, covariance), written back by save (model_text()).
    ModelFile model_read_;
    std::string session_path_;
    // The keep-out zones and model as the opened scenario's files gave them:
    // saved over that scenario, a file whose content did not change is left
    // as it was written (its own properties and layout kept).
    std::string opened_keepout_text_, opened_model_text_;
    SavedParts saved_;
    mutable uint64_t unsaved_generation_ = ~0ull;  // the generation unsaved_ was worked out for
    mutable std::vector<std::string> unsaved_;
    std::vector<std::string> written_;  // files this session saved (canonical): a save may replace them
    Json layout_ = Json::object();                 // the window's layout, kept in session files
    uint64_t layout_serial_ = 0;
    std::shared_ptr<const Telemetry> measured_source_;
    std::shared_ptr<const std::vector<MeasuredPose>> measured_;
    Pose2 start_;
    Document doc_;
    std::vector<Document> undo_, redo_;
    std::string last_merge_key_;
    CameraState camera_;
    std::map<std::string, CameraState> views_;
    TerrainColouring colouring_ = TerrainColouring::Shaded;
    double scrub_ = 1.0;
    int selected_ = 0;
    std::vector<LogLine> log_;
    uint64_t generation_ = 0, view_revision_ = 0;
    std::shared_ptr<const RehearsalResult> result_;
    Investigation investigation_;
    struct Job;                    // a diagnosis or fit on its own thread
    std::unique_ptr<Job> job_;
    bool history_pending_ = false; // record the next comparison as the investigation's start
    std::unique_ptr<Rehearser> rehearser_;
};

// Why an `edit N key=value...` list is not one a command takes, or "": the
// keys of an ARC (length, radius) or of a TURN (heading or by, not both),
// each once, each value as `append` and the .seq reader take it
// (radius=straight, the editor's own word, drives the ARC straight).
// *which: the index of the pair at fault. A script checks its edits with
// this before it runs; the session again when it applies one.
std::string edit_params_problem(const std::vector<std::pair<std::string, std::string>>& params, size_t* which);

// Short text of a command for lists ("ARC length=3 radius=5").
std::string command_label(const Command& c);

}  // namespace traverse::editor
