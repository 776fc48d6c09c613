// The editor's session (app/editor/session.hpp) as the window and the
// scripts drive it: typed actions, undo/redo of every edit, the text view
// and the command list being one sequence, keep-out editing seen by the
// rehearsal, broken files refused without losing the session, slip on/off,
// no stale rehearsal ever shown as current, rehearse_from reuse exact, and
// save/open round trips. The expected values come from driving laws (a goto
// on flat ground ends at the point; uphill slip loses distance by the slip
// table) or from an independent full rehearsal, never from a run of the
// session itself.
#include "app/editor/editor_scene.hpp"
#include "tests/scenes.hpp"
#include "app/editor/session.hpp"

#include "assets/dem_write.hpp"
#include "assets/model_io.hpp"
#include "assets/scenario_io.hpp"
#include "assets/trajectory_io.hpp"
#include "sequence/parser.hpp"
#include "sim/effects.hpp"
#include "sim/rehearsal.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <sys/resource.h>
#include <unistd.h>
#include <vector>

namespace fs = std::filesystem;
using namespace traverse;
using traverse::editor::Action;
using traverse::editor::ActionResult;
using traverse::editor::Session;
using K = traverse::editor::Action::Kind;

namespace {

const std::string kDefaultScenario = TRAVERSE_SOURCE_DIR "/assets/data/scenarios/default/scenario.json";
const std::string kDefaultDir = TRAVERSE_SOURCE_DIR "/assets/data/scenarios/default";

// A scratch folder with a plane DEM z = slope * x (16 m x 16 m, 0.2 m cells,
// centred on the origin) and scenarios written on it.
class Site {
public:
    explicit Site(double slope = 0.0) {
        dir_ = fs::temp_directory_path() /
               ("traverse_editor_session_" + std::to_string(::getpid()) + "_" +
                ::testing::UnitTest::GetInstance()->current_test_info()->name());
        fs::remove_all(dir_);
        fs::create_directories(dir_);
        ok_ = dem("plane", slope);
    }
    // Writes PREFIX.png and PREFIX.dem.json: the plane z = slope * x.
    bool dem(const std::string& prefix, double slope) const {
        DemGrid g;
        g.width = g.height = 81;
        g.cell_m = 0.2;
        g.origin_m = {-8.0, -8.0};
        g.heights_m.resize(size_t(g.width) * size_t(g.height));
        for (int r = 0; r < g.height; ++r)
            for (int c = 0; c < g.width; ++c)
                g.heights_m[size_t(r) * size_t(g.width) + size_t(c)] = slope * (g.origin_m[0] + c * g.cell_m);
        std::string error;
        const bool ok = write_dem((dir_ / prefix).string(), g, &error);
        EXPECT_TRUE(ok) << error;
        return ok;
    }
    ~Site() { fs::remove_all(dir_); }
    Site(const Site&) = delete;
    Site& operator=(const Site&) = delete;

    std::string write(const std::string& name, const std::string& text) const {
        std::ofstream(dir_ / name, std::ios::binary) << text;
        return (dir_ / name).string();
    }
    std::string path(const std::string& name) const { return (dir_ / name).string(); }

    // A scenario on the plane: start (x, y, yaw), the sequence, optional extra JSON fields.
    std::string scenario(const std::string& seq, double x = 0, double y = 0, double yaw_deg = 0,
                         const std::string& extra = "", const std::string& name = "scenario") const {
        write(name + ".seq", seq);
        std::ostringstream s;
        s << R"({"terrain": "plane.dem.json", "rover": "mer", "sequence": ")" << name << R"(.seq", )" << extra
          << R"("start": {"x": )" << x << R"(, "y": )" << y << R"(, "yaw_deg": )" << yaw_deg << "}}";
        return write(name + ".json", s.str());
    }
    // One square keep-out zone "rock", x 1..2, y 1..2: off a drive east along y = 0.
    std::string rock_zone() const {
        return write("keepout.geojson",
                     R"({"type": "FeatureCollection", "features": [{"type": "Feature", "properties": {"name": "rock"},)"
                     R"( "geometry": {"type": "Polygon", "coordinates": [[[1, 1], [2, 1], [2, 2], [1, 2], [1, 1]]]}}]})");
    }
    bool ok() const { return ok_; }
    const fs::path& dir() const { return dir_; }

private:
    fs::path dir_;
    bool ok_ = false;
};

// ---- Actions, as the panels build them --------------------------------------

Action make(K kind) {
    Action a;
    a.kind = kind;
    return a;
}
Action open_action(const std::string& path) {
    Action a = make(K::Open);
    a.path = path;
    return a;
}
Action load_action(const std::string& what, const std::string& path) {
    Action a = make(K::Load);
    a.what = what;
    a.path = path;
    return a;
}
Action save_action(const std::string& what, const std::string& path) {
    Action a = make(K::Save);
    a.what = what;
    a.path = path;
    return a;
}
Action append_action(const Command& c) {
    Action a = make(K::Append);
    a.command = c;
    return a;
}
Action edit_action(int index, std::vector<std::pair<std::string, std::string>> params) {
    Action a = make(K::Edit);
    a.index = index;
    a.params = std::move(params);
    return a;
}
Action delete_action(int index) {
    Action a = make(K::Delete);
    a.index = index;
    return a;
}
Action move_action(int from, int to) {
    Action a = make(K::Move);
    a.index = from;
    a.index2 = to;
    return a;
}
Action text_action(const std::string& text) {
    Action a = make(K::Text);
    a.text = text;
    return a;
}
Action goto_action(double x, double y) {
    Action a = make(K::Goto);
    a.point = Vec2(x, y);
    return a;
}
Action keepout_add(const std::string& name, std::vector<Vec2> points) {
    Action a = make(K::KeepoutAdd);
    a.name = name;
    a.points = std::move(points);
    return a;
}
Action keepout_move(const std::string& name, int vertex, double x, double y) {
    Action a = make(K::KeepoutMove);
    a.name = name;
    a.index = vertex;
    a.point = Vec2(x, y);
    return a;
}
Action effect_on(const std::string& name, std::vector<std::pair<std::string, std::string>> params = {}) {
    Action a = make(K::EffectOn);
    a.name = name;
    a.params = std::move(params);
    return a;
}
Action effect_off(const std::string& name) {
    Action a = make(K::EffectOff);
    a.name = name;
    return a;
}
Action param_action(const std::string& name, double value, const std::string& merge_key = "") {
    Action a = make(K::Param);
    a.name = name;
    a.value = value;
    a.merge_key = merge_key;
    return a;
}
Action slip_action(bool on) {
    Action a = make(K::Slip);
    a.flag = on;
    return a;
}

// ---- What a document holds, as comparable text ------------------------------

std::string num(double v) {
    char b[40];
    std::snprintf(b, sizeof b, "%.17g", v);
    return b;
}

std::string zones_text(const std::vector<Zone>& zones) {
    std::string s;
    for (const Zone& z : zones) {
        s += z.name + ":";
        for (const PolygonPart& p : z.parts) {
            for (const Vec2& q : p.outer) s += " " + num(q.x()) + "," + num(q.y());
            for (const Ring& h : p.holes) {
                s += " hole";
                for (const Vec2& q : h) s += " " + num(q.x()) + "," + num(q.y());
            }
        }
        s += "\n";
    }
    return s;
}

std::string commands_text(const std::vector<Command>& cs) {
    std::string s;
    for (const Command& c : cs) s += canonical_text(c) + "\n";
    return s;
}

struct State {
    std::string sequence, zones, model;
    bool slip = true;
    bool operator==(const State&) const = default;
};

State state_of(const Session& s) {
    return {s.sequence_text(), zones_text(s.document().keepout), model_to_json(s.document().model).dump(),
            s.document().slip};
}

std::ostream& operator<<(std::ostream& o, const State& s) {
    return o << "{sequence:\n" << s.sequence << "zones:\n" << s.zones << "model: " << s.model << ", slip " << s.slip << "}";
}

const Pose2& end_pose(const Rehearsal& r) { return r.samples.back().state.pose; }

bool has_event(const Rehearsal& r, const std::string& code) {
    for (const Event& e : r.events)
        if (e.code == code) return true;
    return false;
}

// A full rehearsal of the session's document now, independent of the
// session's worker and of rehearse_from.
Rehearsal fresh_rehearsal(const Session& s, bool with_model) {
    RehearsalOptions o;
    o.keepout = &s.document().keepout;
    std::unique_ptr<EffectsModel> model;
    if (with_model && !s.document().model.effects.empty()) {
        std::vector<EffectsError> errors;
        model = EffectsModel::build(s.document().model, &errors);
        EXPECT_TRUE(model) << (errors.empty() ? "" : errors.front().message);
        if (model) {
            model->bind(s.document().terrain->materials);
            o.effects = model.get();
        }
    }
    return rehearse(s.rover(), *s.document().terrain, s.commands(), s.start(), o);
}

// Every sample's configuration equal bit for bit.
void expect_same_samples(const Rehearsal& a, const Rehearsal& b) {
    ASSERT_EQ(a.samples.size(), b.samples.size());
    EXPECT_EQ(a.completed, b.completed);
    for (size_t i = 0; i < a.samples.size(); ++i) {
        const RoverState &x = a.samples[i].state, &y = b.samples[i].state;
        ASSERT_TRUE(x.pose.x_m == y.pose.x_m && x.pose.y_m == y.pose.y_m && x.pose.yaw_rad == y.pose.yaw_rad &&
                    x.z_m == y.z_m && x.roll_rad == y.roll_rad && x.pitch_rad == y.pitch_rad &&
                    x.rocker_rad == y.rocker_rad && x.bogie_left_rad == y.bogie_left_rad &&
                    x.bogie_right_rad == y.bogie_right_rad)
            << "sample " << i << " of " << a.samples.size();
    }
    ASSERT_EQ(a.events.size(), b.events.size());
    for (size_t i = 0; i < a.events.size(); ++i) EXPECT_EQ(a.events[i].code, b.events[i].code);
}

double wrap_deg(double d) { return rad_to_deg(wrap_angle_rad(deg_to_rad(d))); }

// Opens and waits; fails the test when the open fails.
void open_and_wait(Session& s, const std::string& path) {
    const ActionResult r = s.apply(open_action(path));
    ASSERT_TRUE(r.ok) << r.message;
    s.wait();
    ASSERT_TRUE(s.result_is_current());
    ASSERT_NE(s.current(), nullptr);
}

}  // namespace

// ---- goto: building a sequence from clicks ----------------------------------

TEST(EditorSession, GotoOnFlatGroundReachesThePointFacingAwayFromThePreviousEnd) {
    Site site;
    ASSERT_TRUE(site.ok());
    Session s;
    // A scenario's sequence cannot be empty; delete its one command to start from nothing.
    open_and_wait(s, site.scenario("ARC length=0.5\n", 0, 0, 0));
    ASSERT_TRUE(s.apply(delete_action(1)).ok);
    ASSERT_TRUE(s.commands().empty());
    s.wait();

    const Vec2 p1(2.0, 1.5), p2(2.0, -1.0);
    ActionResult r = s.apply(goto_action(p1.x(), p1.y()));
    ASSERT_TRUE(r.ok) << r.message;
    ASSERT_EQ(s.commands().size(), 2u);
    EXPECT_EQ(s.commands()[0].kind, Command::Kind::Turn);
    EXPECT_EQ(s.commands()[1].kind, Command::Kind::Arc);
    s.wait();
    ASSERT_TRUE(s.result_is_current());
    const Pose2 e1 = end_pose(*s.current());
    // On flat ground the drive ends at the clicked point, facing from the start to it.
    EXPECT_NEAR(std::hypot(e1.x_m - p1.x(), e1.y_m - p1.y()), 0.0, 0.03);
    EXPECT_NEAR(wrap_deg(rad_to_deg(e1.yaw_rad) - rad_to_deg(std::atan2(p1.y(), p1.x()))), 0.0, 0.2);

    r = s.apply(goto_action(p2.x(), p2.y()));
    ASSERT_TRUE(r.ok) << r.message;
    ASSERT_EQ(s.commands().size(), 4u);
    EXPECT_EQ(s.commands()[2].kind, Command::Kind::Turn);
    EXPECT_EQ(s.commands()[3].kind, Command::Kind::Arc);
    s.wait();
    const Pose2 e2 = end_pose(*s.current());
    EXPECT_NEAR(std::hypot(e2.x_m - p2.x(), e2.y_m - p2.y()), 0.0, 0.03);
    // The second leg's heading points from the first leg's end to the new point (due south here).
    const double want = rad_to_deg(std::atan2(p2.y() - e1.y_m, p2.x() - e1.x_m));
    EXPECT_NEAR(wrap_deg(want - (-90.0)), 0.0, 1.0);
    EXPECT_NEAR(wrap_deg(rad_to_deg(e2.yaw_rad) - want), 0.0, 0.2);
    EXPECT_TRUE(s.current()->completed);

    // A click off the terrain is refused and adds nothing.
    r = s.apply(goto_action(100.0, 100.0));
    EXPECT_FALSE(r.ok);
    EXPECT_FALSE(r.message.empty());
    EXPECT_EQ(s.commands().size(), 4u);
}

// A leg across the whole site, to a point whose bearing is not a round
// number (42.18 deg): the commands keep enough digits that the drive ends on
// the point (rounded to 0.1 deg and 1 cm, as they were, they missed it by
// about 2 cm here and by 11 cm after 135 m).
TEST(EditorSession, AGotoAcrossTheSiteEndsOnThePoint) {
    Site site;
    ASSERT_TRUE(site.ok());
    Session s;
    open_and_wait(s, site.scenario("TURN by=0\n", -6.5, -6.5, 0));
    const Vec2 p(6.3, 5.1);
    ASSERT_TRUE(s.apply(goto_action(p.x(), p.y())).ok);
    s.wait();
    ASSERT_TRUE(s.result_is_current());
    const Pose2 e = end_pose(*s.current());
    EXPECT_NEAR(std::hypot(e.x_m - p.x(), e.y_m - p.y()), 0.0, 0.003);
    EXPECT_NEAR(wrap_deg(rad_to_deg(e.yaw_rad) - rad_to_deg(std::atan2(p.y() + 6.5, p.x() + 6.5))), 0.0, 0.002);
}

TEST(EditorSession, GotoOnASlopeDrivesTheSurfaceLengthAndStillReachesThePoint) {
    // A 10 degree ramp up +x. The ARC's length is wheel distance along the
    // surface: 4 m horizontal is 4 / cos 10 deg = 4.06 m of surface; a goto
    // that used the horizontal distance would stop 6 cm short.
    Site site(std::tan(deg_to_rad(10.0)));
    ASSERT_TRUE(site.ok());
    Session s;
    open_and_wait(s, site.scenario("TURN by=0\n", -2, 0, 0));
    ASSERT_TRUE(s.apply(goto_action(2.0, 0.0)).ok);
    ASSERT_EQ(s.commands().size(), 3u);
    EXPECT_NEAR(s.commands()[2].length_m, 4.0 / std::cos(deg_to_rad(10.0)), 0.02);
    s.wait();
    const Pose2 e = end_pose(*s.current());
    EXPECT_NEAR(e.x_m, 2.0, 0.02);
    EXPECT_NEAR(e.y_m, 0.0, 0.02);
}

// With the model shown, the goto is what the shown drive needs: odometry that
// reads 10 % long drives 0.9 of every ARC, so reaching a point 4.06 m of
// surface away takes an ARC of 4.06 / 0.9 = 4.51 m. The legs are rehearsed
// and corrected, so the drive ends on the point (within a millimetre or two).
TEST(EditorSession, GotoWithTheModelShownEndsOnThePoint) {
    Site site(std::tan(deg_to_rad(10.0)));
    ASSERT_TRUE(site.ok());
    Session s;
    open_and_wait(s, site.scenario("TURN by=0\n", -2, 0, 0));
    ASSERT_TRUE(s.apply(effect_on("odometry_scale", {{"scale", "0.9"}})).ok);
    s.wait();
    ASSERT_TRUE(s.slip_shown());
    const Vec2 p(2.0, 0.7);
    ASSERT_TRUE(s.apply(goto_action(p.x(), p.y())).ok);
    ASSERT_EQ(s.commands().size(), 3u);
    const double surface = std::hypot(4.0 / std::cos(deg_to_rad(10.0)), 0.7);  // about: the ramp rises along x only
    EXPECT_NEAR(s.commands()[2].length_m, surface / 0.9, 0.03);
    s.wait();
    const Pose2 e = end_pose(*s.current());
    EXPECT_NEAR(std::hypot(e.x_m - p.x(), e.y_m - p.y()), 0.0, 0.002);
}

// ---- undo / redo ---------------------------------------------------------------

TEST(EditorSession, UndoAllTheWayRestoresTheOriginalAndRedoTheEdited) {
    Site site;
    ASSERT_TRUE(site.ok());
    site.rock_zone();
    Session s;
    open_and_wait(s, site.scenario("ARC length=1\nTURN by=45\nARC length=1\n", 0, 0, 0, R"("keepout": "keepout.geojson", )"));
    const State original = state_of(s);
    const Pose2 original_end = end_pose(*s.current());
    ASSERT_EQ(s.undo_depth(), 0u);

    const std::vector<Action> chain = {
        append_action(arc_command(0.5, 2.0)),
        edit_action(1, {{"length", "1.5"}}),
        delete_action(2),
        move_action(3, 1),
        text_action("ARC length=2\nTURN heading=90\nARC length=1\nARC length=-0.5\n"),
        keepout_add("pit", {Vec2(-2, -2), Vec2(-1, -2), Vec2(-1, -1)}),
        keepout_move("rock", 2, 3.5, 1.0),
        effect_on("wheel_slip"),
        param_action("wheel_slip.alpha", 0.5),
        slip_action(false),
        effect_off("wheel_slip"),
    };
    std::vector<State> states = {original};
    for (size_t i = 0; i < chain.size(); ++i) {
        const ActionResult r = s.apply(chain[i]);
        ASSERT_TRUE(r.ok) << "action " << i << ": " << r.message;
        states.push_back(state_of(s));
        // Every action of the chain changes the document, or undoing it would prove nothing.
        EXPECT_FALSE(states[i + 1] == states[i]) << "action " << i;
        EXPECT_EQ(s.undo_depth(), i + 1);
    }
    const State edited = states.back();

    for (size_t k = chain.size(); k-- > 0;) {
        const ActionResult r = s.apply(make(K::Undo));
        ASSERT_TRUE(r.ok) << r.message;
        EXPECT_EQ(state_of(s), states[k]) << "after undoing action " << k;
    }
    EXPECT_EQ(state_of(s), original);
    EXPECT_EQ(s.sequence_text(), original.sequence);  // the exact text
    EXPECT_EQ(s.undo_depth(), 0u);
    // Undoing the edits gives the drive of the original document, bit for bit.
    s.wait();
    ASSERT_TRUE(s.result_is_current());
    EXPECT_EQ(end_pose(*s.current()).x_m, original_end.x_m);
    EXPECT_EQ(end_pose(*s.current()).y_m, original_end.y_m);
    EXPECT_EQ(end_pose(*s.current()).yaw_rad, original_end.yaw_rad);

    // Nothing more to undo: a failure with a message, and nothing changes.
    const ActionResult none = s.apply(make(K::Undo));
    EXPECT_FALSE(none.ok);
    EXPECT_FALSE(none.message.empty());
    EXPECT_EQ(state_of(s), original);

    for (size_t k = 1; k <= chain.size(); ++k) {
        const ActionResult r = s.apply(make(K::Redo));
        ASSERT_TRUE(r.ok) << r.message;
        EXPECT_EQ(state_of(s), states[k]) << "after redoing action " << k - 1;
    }
    EXPECT_EQ(state_of(s), edited);
    EXPECT_FALSE(s.apply(make(K::Redo)).ok);
    s.wait();
    EXPECT_TRUE(s.result_is_current());
}

TEST(EditorSession, UndoWithNothingToUndoFailsAndANewEditClearsRedo) {
    Site site;
    ASSERT_TRUE(site.ok());
    Session s;
    open_and_wait(s, site.scenario("ARC length=1\n"));
    const State original = state_of(s);
    ActionResult r = s.apply(make(K::Undo));
    EXPECT_FALSE(r.ok);
    EXPECT_NE(r.message.find("undo"), std::string::npos) << r.message;
    EXPECT_EQ(state_of(s), original);
    r = s.apply(make(K::Redo));
    EXPECT_FALSE(r.ok);
    EXPECT_NE(r.message.find("redo"), std::string::npos) << r.message;

    ASSERT_TRUE(s.apply(append_action(arc_command(0.5))).ok);
    ASSERT_TRUE(s.apply(append_action(arc_command(0.25))).ok);
    ASSERT_TRUE(s.apply(make(K::Undo)).ok);
    EXPECT_EQ(s.redo_depth(), 1u);
    EXPECT_EQ(s.commands().size(), 2u);
    // A new edit after an undo starts a new branch: the undone edit cannot be redone.
    ASSERT_TRUE(s.apply(append_action(turn_command(30, false))).ok);
    EXPECT_EQ(s.redo_depth(), 0u);
    r = s.apply(make(K::Redo));
    EXPECT_FALSE(r.ok);
    ASSERT_EQ(s.commands().size(), 3u);
    EXPECT_EQ(s.commands()[2].kind, Command::Kind::Turn);
    // A failed edit is not an undo step.
    const size_t depth = s.undo_depth();
    EXPECT_FALSE(s.apply(delete_action(9)).ok);
    EXPECT_EQ(s.undo_depth(), depth);
}

TEST(EditorSession, MergeKeyMakesASliderDragOneUndoStep) {
    Site site;
    ASSERT_TRUE(site.ok());
    Session s;
    open_and_wait(s, site.scenario("ARC length=1\n"));
    ASSERT_TRUE(s.apply(effect_on("wheel_slip", {{"alpha", "0.2"}})).ok);
    const State before_drag = state_of(s);
    const size_t depth = s.undo_depth();
    auto alpha = [&] {
        for (const auto& [k, v] : s.document().model.effects.at(0).params)
            if (k == "alpha") return v;
        return -1.0;
    };
    for (double v : {0.3, 0.4, 0.5, 0.6})
        ASSERT_TRUE(s.apply(param_action("wheel_slip.alpha", v, "slider:wheel_slip.alpha")).ok);
    EXPECT_EQ(alpha(), 0.6);
    EXPECT_EQ(s.undo_depth(), depth + 1);
    ASSERT_TRUE(s.apply(make(K::Undo)).ok);
    EXPECT_EQ(alpha(), 0.2);  // the value before the drag, not 0.5
    EXPECT_EQ(state_of(s), before_drag);
    ASSERT_TRUE(s.apply(make(K::Redo)).ok);
    EXPECT_EQ(alpha(), 0.6);

    // Without a key every change is its own step; another action ends a drag.
    ASSERT_TRUE(s.apply(param_action("wheel_slip.alpha", 0.7)).ok);
    ASSERT_TRUE(s.apply(param_action("wheel_slip.alpha", 0.8)).ok);
    EXPECT_EQ(s.undo_depth(), depth + 3);
    ASSERT_TRUE(s.apply(param_action("wheel_slip.alpha", 0.1, "k")).ok);
    ASSERT_TRUE(s.apply(append_action(arc_command(0.1))).ok);
    ASSERT_TRUE(s.apply(param_action("wheel_slip.alpha", 0.15, "k")).ok);
    EXPECT_EQ(s.undo_depth(), depth + 6);
    // A value outside the parameter's range is refused and changes nothing.
    const State now = state_of(s);
    EXPECT_FALSE(s.apply(param_action("wheel_slip.alpha", 5.0, "k")).ok);
    EXPECT_FALSE(s.apply(param_action("wheel_slip.nope", 0.5)).ok);
    EXPECT_EQ(state_of(s), now);
}

// ---- the text view and the command list --------------------------------------

TEST(EditorSession, TextViewAndCommandListAreOneSequence) {
    Site site;
    ASSERT_TRUE(site.ok());
    Session s;
    open_and_wait(s, site.scenario("ARC length=1\n"));
    ASSERT_TRUE(s.apply(text_action("ARC length=1.25\n# a comment\nTURN by=-30\nARC length=0.5 radius=2\n"
                                    "TURN heading=135\n"))
                    .ok);
    const std::vector<Command>& c = s.commands();
    ASSERT_EQ(c.size(), 4u);
    EXPECT_EQ(c[0].kind, Command::Kind::Arc);
    EXPECT_EQ(c[0].length_m, 1.25);
    EXPECT_TRUE(std::isinf(c[0].radius_m));
    EXPECT_EQ(c[1].kind, Command::Kind::Turn);
    EXPECT_FALSE(c[1].turn_absolute);
    EXPECT_NEAR(rad_to_deg(c[1].turn_rad), -30.0, 1e-12);
    EXPECT_EQ(c[2].radius_m, 2.0);
    EXPECT_TRUE(c[3].turn_absolute);

    // The text view shows what the list holds: it parses back to the same commands, bit for bit.
    Loaded<Sequence> back = parse_sequence(s.sequence_text(), "view");
    ASSERT_TRUE(back.ok());
    ASSERT_EQ(back.value->commands.size(), c.size());
    for (size_t i = 0; i < c.size(); ++i) {
        EXPECT_EQ(back.value->commands[i].kind, c[i].kind);
        EXPECT_EQ(back.value->commands[i].length_m, c[i].length_m);
        EXPECT_EQ(back.value->commands[i].radius_m, c[i].radius_m);
        EXPECT_EQ(back.value->commands[i].turn_absolute, c[i].turn_absolute);
        EXPECT_EQ(back.value->commands[i].turn_rad, c[i].turn_rad);
    }
    // An edit in the list shows in the text.
    ASSERT_TRUE(s.apply(edit_action(3, {{"radius", "-4"}})).ok);
    EXPECT_NE(s.sequence_text().find("radius=-4"), std::string::npos) << s.sequence_text();
    EXPECT_EQ(s.commands()[2].radius_m, -4.0);
    EXPECT_EQ(s.commands()[2].length_m, 0.5);  // the other key is kept

    // A bad text names line and column and leaves the sequence as it was.
    const State before = state_of(s);
    const size_t depth = s.undo_depth();
    const ActionResult r = s.apply(text_action("ARC length=1\nARC lenth=2\n"));
    EXPECT_FALSE(r.ok);
    EXPECT_NE(r.message.find(":2:5:"), std::string::npos) << r.message;  // 'lenth' starts at column 5 of line 2
    EXPECT_EQ(state_of(s), before);
    EXPECT_EQ(s.undo_depth(), depth);
    const ActionResult r2 = s.apply(text_action("TURN by=10\nTURN by=20\nARC length=x\n"));
    EXPECT_FALSE(r2.ok);
    EXPECT_NE(r2.message.find(":3:12:"), std::string::npos) << r2.message;  // the value 'x'
    EXPECT_EQ(state_of(s), before);
}

// ---- keep-out ------------------------------------------------------------------

TEST(EditorSession, MovingAKeepOutVertexOntoThePathIsAViolationAndBackIsClean) {
    Site site;
    ASSERT_TRUE(site.ok());
    site.rock_zone();
    Session s;
    open_and_wait(s, site.scenario("ARC length=3\n", 0, 0, 0, R"("keepout": "keepout.geojson", )"));
    ASSERT_TRUE(s.current()->completed);
    EXPECT_FALSE(has_event(*s.current(), "keepout"));

    // Vertex 1 (1, 1) to (1, -0.5): the zone now covers y = 0 for x in 1 .. 1.33.
    ActionResult r = s.apply(keepout_move("rock", 1, 1.0, -0.5));
    ASSERT_TRUE(r.ok) << r.message;
    s.wait();
    ASSERT_TRUE(s.result_is_current());
    const Rehearsal& hit = *s.current();
    ASSERT_TRUE(has_event(hit, "keepout"));
    for (const Event& e : hit.events)
        if (e.code == "keepout") {
            EXPECT_EQ(e.kind, Event::Kind::Violation);
            EXPECT_EQ(e.command, 0);
            EXPECT_NE(e.message.find("rock"), std::string::npos) << e.message;
        }
    // The rover halts where it enters the zone, at its west edge x = 1.
    EXPECT_FALSE(hit.completed);
    EXPECT_NEAR(end_pose(hit).x_m, 1.0, 0.02);

    ASSERT_TRUE(s.apply(keepout_move("rock", 1, 1.0, 1.0)).ok);
    s.wait();
    EXPECT_FALSE(has_event(*s.current(), "keepout"));
    EXPECT_TRUE(s.current()->completed);
    EXPECT_NEAR(end_pose(*s.current()).x_m, 3.0, 0.01);

    // A zone or vertex that does not exist is refused, naming the zone.
    r = s.apply(keepout_move("boulders", 1, 0, 0));
    EXPECT_FALSE(r.ok);
    EXPECT_NE(r.message.find("boulders"), std::string::npos) << r.message;
    EXPECT_NE(r.message.find("rock"), std::string::npos) << r.message;  // and the zones there are
    r = s.apply(keepout_move("rock", 5, 0, 0));
    EXPECT_FALSE(r.ok);
    EXPECT_NE(r.message.find("rock"), std::string::npos) << r.message;
    r = s.apply(keepout_move("rock", 0, 0, 0));
    EXPECT_FALSE(r.ok);
    EXPECT_NE(r.message.find("rock"), std::string::npos) << r.message;
}

// A zone the editor makes must be one the zone reader takes back: an outline
// whose edges cross (a bow tie) is refused when added or made by a moved
// vertex, the zone stays as it was, and the saved scenario opens again.
TEST(EditorSession, AKeepOutOutlineThatWouldCrossItselfIsRefused) {
    Site site;
    ASSERT_TRUE(site.ok());
    site.rock_zone();
    Session s;
    open_and_wait(s, site.scenario("ARC length=3\n", 0, 0, -60, R"("keepout": "keepout.geojson", )"));
    // A symmetric bow tie encloses no net area, but the reason is its crossing.
    ActionResult r = s.apply(keepout_add("bow", {{5, 5}, {6, 6}, {6, 5}, {5, 6}}));
    EXPECT_FALSE(r.ok);
    EXPECT_NE(r.message.find("cross itself"), std::string::npos) << r.message;
    EXPECT_EQ(r.message.find("no area"), std::string::npos) << r.message;
    // Vertex 3 of the square x 1..2, y 1..2 moved from (2, 2) to (2, 0): the
    // edge to vertex 4 (1, 2) now crosses the edge from (1, 1) to (2, 1).
    r = s.apply(keepout_move("rock", 3, 2.0, 0.0));
    EXPECT_FALSE(r.ok);
    EXPECT_NE(r.message.find("cross itself"), std::string::npos) << r.message;
    ASSERT_EQ(s.document().keepout.size(), 1u);
    ASSERT_EQ(s.document().keepout[0].parts.size(), 1u);
    EXPECT_EQ(s.document().keepout[0].parts[0].outer[2], Vec2(2, 2));
    // A move that keeps the outline simple is still taken.
    ASSERT_TRUE(s.apply(keepout_move("rock", 3, 2.5, 2.5)).ok);
    ASSERT_TRUE(s.apply(save_action("scenario", site.path("saved/s.json"))).ok);
    Loaded<std::vector<Zone>> back = load_zones(site.path("saved/s.keepout.geojson"), "name");
    EXPECT_TRUE(back.ok()) << (back.errors.empty() ? "" : back.errors.front().message);
    // And the start heading is saved as it was written, not through radians.
    Loaded<Scenario> sc = load_scenario(site.path("saved/s.json"));
    ASSERT_TRUE(sc.ok());
    std::ifstream in(site.path("saved/s.json"));
    const nlohmann::json j = nlohmann::json::parse(in);
    EXPECT_EQ(j["start"]["yaw_deg"].get<double>(), -60.0) << j["start"].dump();
}

TEST(EditorSession, KeepOutOnTheDefaultSiteFollowsTheMovedVertex) {
    // The bundled site: the first ARC drives east along y = -8.5 from x = -10.
    // Moving the boulder field's first vertex (-12, 6) to (-8, -10) stretches
    // the zone across that leg (it covers x -8.3 .. -7.9 at y = -8.5).
    Session s;
    open_and_wait(s, kDefaultScenario);
    ASSERT_EQ(s.document().keepout.size(), 2u);
    EXPECT_FALSE(has_event(*s.current(), "keepout"));
    const Pose2 clean_end = end_pose(*s.current());
    ASSERT_TRUE(s.apply(keepout_move("boulder field", 1, -8.0, -10.0)).ok);
    s.wait();
    ASSERT_TRUE(has_event(*s.current(), "keepout"));
    for (const Event& e : s.current()->events)
        if (e.code == "keepout") { EXPECT_EQ(e.command, 0) << e.message; }
    EXPECT_NEAR(end_pose(*s.current()).x_m, -8.3, 0.1);
    ASSERT_TRUE(s.apply(keepout_move("boulder field", 1, -12.0, 6.0)).ok);
    s.wait();
    EXPECT_FALSE(has_event(*s.current(), "keepout"));
    EXPECT_EQ(end_pose(*s.current()).x_m, clean_end.x_m);
    EXPECT_EQ(end_pose(*s.current()).y_m, clean_end.y_m);
}

// ---- broken files ----------------------------------------------------------------

TEST(EditorSession, BrokenFilesAreRefusedNamingTheFileAndTheSessionGoesOn) {
    Site site;
    ASSERT_TRUE(site.ok());
    site.rock_zone();
    Session s;
    open_and_wait(s, site.scenario("ARC length=1\nTURN by=20\n", 0, 0, 0, R"("keepout": "keepout.geojson", )"));
    ASSERT_TRUE(s.apply(effect_on("wheel_slip")).ok);
    s.wait();
    const State before = state_of(s);
    const size_t depth = s.undo_depth();
    const std::string scenario_file = s.scenario_path();

    struct Case {
        Action action;
        std::string file;  // the message names it
    };
    const std::vector<Case> cases = {
        {load_action("sequence", site.path("missing.seq")), "missing.seq"},
        {load_action("sequence", site.write("bad.seq", "ARC length=1\nARC length=abc\n")), "bad.seq:2:"},
        {load_action("model", site.write("bad_model.json", "{\"effects\": [{\"effect\": \"wheel_slip\", ")),
         "bad_model.json"},
        {load_action("model", site.write("wrong_model.json", R"({"effects": [{"effect": "warp_drive"}]})")),
         "wrong_model.json"},
        {load_action("telemetry",
                     site.write("bad.csv", "time_s,command,progress,x,y,z,roll_deg,pitch_deg,yaw_deg\n"
                                           "0,0,0,0,0,0,0,0,0\n"
                                           "1,0,abc,0.5,0,0,0,0,0\n"
                                           "2,0,1,1,0,0,0,0,0\n")),
         "bad.csv:3:"},
        {load_action("keepout", site.write("bad.geojson", "{\"type\": \"FeatureCollection\", \"features\": [")),
         "bad.geojson"},
        {load_action("model", site.path("no_model.json")), "no_model.json"},
        {open_action(site.path("no_scenario.json")), "no_scenario.json"},
        {open_action(site.write("bad_scenario.json", "{\"terrain\": \"plane.dem.json\", \"rover\": ")),
         "bad_scenario.json"},
    };
    for (const Case& c : cases) {
        const ActionResult r = s.apply(c.action);
        EXPECT_FALSE(r.ok) << c.file;
        EXPECT_NE(r.message.find(c.file), std::string::npos) << "message: " << r.message;
        // The session keeps everything it had.
        EXPECT_EQ(state_of(s), before) << c.file;
        EXPECT_EQ(s.undo_depth(), depth) << c.file;
        EXPECT_EQ(s.scenario_path(), scenario_file) << c.file;
        EXPECT_TRUE(s.has_world());
        EXPECT_TRUE(s.document().telemetry == nullptr) << c.file;
        // The driver sees the message in the log.
        ASSERT_FALSE(s.log().empty());
        EXPECT_EQ(s.log().back().level, editor::LogLine::Level::Error);
    }
    // And keeps working: an edit goes through and is rehearsed.
    ASSERT_TRUE(s.apply(append_action(arc_command(0.5))).ok);
    EXPECT_EQ(s.commands().size(), 3u);
    s.wait();
    ASSERT_TRUE(s.result_is_current());
    EXPECT_EQ(s.current()->samples.size(), fresh_rehearsal(s, true).samples.size());
    ASSERT_TRUE(s.apply(make(K::Undo)).ok);
    EXPECT_EQ(state_of(s), before);
}

// ---- slip on / off -----------------------------------------------------------------

TEST(EditorSession, UphillSlipFallsShortDownhillSkidsAheadAndSlipOffShowsTheRigidDrive) {
    // A 10 degree ramp rising to +x. wheel_slip's default table gives 10 %
    // slip at 10 deg (SlipTable::paper_default, the paper's ~1 %/deg), times
    // alpha (0.29 by default): driving straight uphill each wheel makes
    // 1 - 0.029 of its nominal progress, downhill 1 + 0.029; no side slope, so
    // no lateral drift and no heading change.
    const double slope_deg = 10.0, L = 3.0, alpha = 0.29, table = 0.10;
    Site site(std::tan(deg_to_rad(slope_deg)));
    ASSERT_TRUE(site.ok());
    for (const double yaw_deg : {0.0, 180.0}) {  // uphill, then downhill
        SCOPED_TRACE(yaw_deg == 0.0 ? "uphill" : "downhill");
        const double x0 = yaw_deg == 0.0 ? -2.0 : 2.0;
        Session s;
        open_and_wait(s, site.scenario("ARC length=" + num(L) + "\n", x0, 0, yaw_deg));
        EXPECT_FALSE(s.slip_shown());
        const Pose2 rigid = end_pose(*s.current());
        const Vec2 dir(std::cos(deg_to_rad(yaw_deg)), std::sin(deg_to_rad(yaw_deg)));
        const double rigid_along = (Vec2(rigid.x_m, rigid.y_m) - Vec2(x0, 0)).dot(dir);
        // The rigid drive covers L along the surface: L cos(slope) horizontally.
        EXPECT_NEAR(rigid_along, L * std::cos(deg_to_rad(slope_deg)), 0.01);

        ASSERT_TRUE(s.apply(effect_on("wheel_slip")).ok);
        s.wait();
        ASSERT_TRUE(s.result_is_current());
        ASSERT_TRUE(s.slip_shown());
        ASSERT_NE(s.result()->slip, nullptr);
        ASSERT_NE(s.result()->rigid, nullptr);
        const Pose2 slip = end_pose(*s.current());
        EXPECT_EQ(s.current(), s.result()->slip.get());
        const double slip_along = (Vec2(slip.x_m, slip.y_m) - Vec2(x0, 0)).dot(dir);
        const double ratio = slip_along / rigid_along;
        if (yaw_deg == 0.0) EXPECT_LT(slip_along, rigid_along - 0.05);  // slip loses distance
        else EXPECT_GT(slip_along, rigid_along + 0.05);                  // downhill skid gains it
        EXPECT_NEAR(ratio, yaw_deg == 0.0 ? 1.0 - alpha * table : 1.0 + alpha * table, 0.004);
        EXPECT_NEAR(slip.y_m, 0.0, 0.005);
        EXPECT_NEAR(wrap_deg(rad_to_deg(slip.yaw_rad) - yaw_deg), 0.0, 0.1);
        // The rigid drive beside it is the slip-off drive.
        const Pose2 rigid_beside = end_pose(*s.result()->rigid);
        EXPECT_EQ(rigid_beside.x_m, rigid.x_m);
        EXPECT_EQ(rigid_beside.y_m, rigid.y_m);

        ASSERT_TRUE(s.apply(slip_action(false)).ok);
        s.wait();
        EXPECT_FALSE(s.slip_shown());
        EXPECT_EQ(end_pose(*s.current()).x_m, rigid.x_m);
        EXPECT_EQ(end_pose(*s.current()).y_m, rigid.y_m);
        // And the model's drive equals a full rehearsal with it.
        ASSERT_TRUE(s.apply(slip_action(true)).ok);
        s.wait();
        ASSERT_TRUE(s.slip_shown());
        expect_same_samples(*s.current(), fresh_rehearsal(s, true));
    }
}

TEST(EditorSession, PerWheelSlipOnFlatGroundShortensTheDriveByItsFraction) {
    // wheel_slip's s_i: each wheel's extra slip (1 + s_i of its progress). All
    // six at -0.2 on level ground (where the table gives 0): every wheel makes
    // 80 % of its progress, so the rover does.
    Site site;
    ASSERT_TRUE(site.ok());
    Session s;
    open_and_wait(s, site.scenario("ARC length=2\n", 0, 0, 0));
    const Pose2 rigid = end_pose(*s.current());
    EXPECT_NEAR(rigid.x_m, 2.0, 1e-3);
    std::vector<std::pair<std::string, std::string>> p;
    for (const char* w : {"s_lf", "s_lm", "s_lr", "s_rf", "s_rm", "s_rr"}) p.emplace_back(w, "-0.2");
    ASSERT_TRUE(s.apply(effect_on("wheel_slip", p)).ok);
    s.wait();
    ASSERT_TRUE(s.slip_shown());
    EXPECT_NEAR(end_pose(*s.current()).x_m, 0.8 * 2.0, 0.005);
    EXPECT_NEAR(end_pose(*s.current()).y_m, 0.0, 1e-6);
    EXPECT_EQ(end_pose(*s.result()->rigid).x_m, rigid.x_m);
    ASSERT_TRUE(s.apply(slip_action(false)).ok);
    s.wait();
    EXPECT_EQ(end_pose(*s.current()).x_m, rigid.x_m);
}

// ---- no stale result shown ----------------------------------------------------------

TEST(EditorSession, ManyRapidEditsEndWithTheRehearsalOfTheFinalDocument) {
    Site site;
    ASSERT_TRUE(site.ok());
    site.rock_zone();
    Session s;
    open_and_wait(s, site.scenario("ARC length=1\n", 0, 0, 0, R"("keepout": "keepout.geojson", )"));
    for (int i = 0; i < 40; ++i) {
        const uint64_t g = s.generation();
        ActionResult r;
        switch (i % 4) {
        case 0: r = s.apply(append_action(arc_command(0.3, i % 8 == 0 ? 2.0 : -3.0))); break;
        case 1: r = s.apply(edit_action(int(s.commands().size()), {{"length", num(0.1 + 0.01 * i)}})); break;
        case 2: r = s.apply(append_action(turn_command(10.0 + i, false))); break;
        default: r = s.apply(keepout_move("rock", 1, 1.0 + 0.01 * i, 1.0)); break;
        }
        ASSERT_TRUE(r.ok) << i << ": " << r.message;
        EXPECT_GT(s.generation(), g);
        // Right after an edit nothing rehearsed yet can be of the new document.
        EXPECT_FALSE(s.result_is_current()) << i;
        // Now and then let the worker finish a job that the next edit makes
        // stale, so that stale results do arrive.
        if (i % 3 == 0) std::this_thread::sleep_for(std::chrono::milliseconds(2));
        // Whatever poll() installs is of the document as it is now, never an older one.
        const auto before = s.result();
        s.poll();
        if (s.result() != before) {
            EXPECT_TRUE(s.result_is_current()) << i;
            EXPECT_EQ(commands_text(s.result()->job.commands), commands_text(s.commands())) << i;
        }
    }
    s.wait();
    ASSERT_TRUE(s.result_is_current());
    EXPECT_FALSE(s.busy());
    EXPECT_EQ(s.result()->generation, s.generation());
    EXPECT_EQ(commands_text(s.result()->job.commands), commands_text(s.commands()));
    EXPECT_EQ(zones_text(s.result()->job.keepout), zones_text(s.document().keepout));
    expect_same_samples(*s.current(), fresh_rehearsal(s, false));
}

// ---- rehearse_from reuse -------------------------------------------------------------

TEST(EditorSession, EditingTheLastCommandReusesTheDriveAndMatchesAFreshSessionBitForBit) {
    // The bundled site's seven commands over real relief; the last is ARC length=-1.
    Site site;
    Session s;
    open_and_wait(s, kDefaultScenario);
    ASSERT_EQ(s.commands().size(), 7u);
    const Pose2 before = end_pose(*s.current());
    ASSERT_TRUE(s.apply(edit_action(7, {{"length", "-0.5"}})).ok);
    s.wait();
    ASSERT_TRUE(s.result_is_current());
    EXPECT_EQ(s.result()->rigid_from, 6);  // only the last command was rehearsed again
    const Pose2 after = end_pose(*s.current());
    // Backing off half a metre less while facing north ends about 0.5 m further north.
    EXPECT_NEAR(after.y_m - before.y_m, 0.5, 0.03);
    expect_same_samples(*s.current(), fresh_rehearsal(s, false));

    // A session opened on the edited scenario from nothing gives the same drive.
    const std::string edited_seq = site.write("edited.seq", s.sequence_text());
    const std::string scen = site.write(
        "edited.json", R"({"terrain": ")" + kDefaultDir + R"(/site.dem.json", "rover": "mer", "sequence": "edited.seq",)"
                           R"( "keepout": ")" + kDefaultDir + R"(/keepout.geojson", "materials": ")" + kDefaultDir +
                           R"(/materials.geojson", "start": {"x": -10.0, "y": -8.5, "yaw_deg": 0.0}})");
    Session fresh;
    open_and_wait(fresh, scen);
    EXPECT_EQ(fresh.result()->rigid_from, 0);
    EXPECT_EQ(after.x_m, end_pose(*fresh.current()).x_m);
    EXPECT_EQ(after.y_m, end_pose(*fresh.current()).y_m);
    EXPECT_EQ(after.yaw_rad, end_pose(*fresh.current()).yaw_rad);
    expect_same_samples(*s.current(), *fresh.current());
}

// A command appended to a completed drive is rehearsed alone: the drive
// before it is kept (a driver composing a 100 m sequence command by command
// waits for the new command only), and the result is a fresh session's.
TEST(EditorSession, AppendingACommandRehearsesOnlyTheNewCommand) {
    Session s;
    open_and_wait(s, kDefaultScenario);
    ASSERT_EQ(s.commands().size(), 7u);
    ASSERT_TRUE(s.current()->completed);
    ASSERT_TRUE(s.apply(append_action(arc_command(0.5, 2.0))).ok);
    s.wait();
    ASSERT_TRUE(s.result_is_current());
    EXPECT_EQ(s.result()->rigid_from, 7);  // only the appended command was rehearsed
    expect_same_samples(*s.current(), fresh_rehearsal(s, false));
}

TEST(EditorSession, EditingTheLastCommandWithTheModelOnReusesBothDrivesExactly) {
    Session s;
    open_and_wait(s, kDefaultScenario);
    ASSERT_TRUE(s.apply(effect_on("wheel_slip")).ok);
    s.wait();
    ASSERT_TRUE(s.slip_shown());
    ASSERT_TRUE(s.apply(edit_action(7, {{"length", "-0.5"}})).ok);
    s.wait();
    ASSERT_TRUE(s.result_is_current());
    EXPECT_EQ(s.result()->rigid_from, 6);
    EXPECT_EQ(s.result()->slip_from, 6);
    expect_same_samples(*s.result()->slip, fresh_rehearsal(s, true));
    expect_same_samples(*s.result()->rigid, fresh_rehearsal(s, false));
    // A changed model re-runs the modelled drive from the start, the rigid one not at all.
    ASSERT_TRUE(s.apply(param_action("wheel_slip.alpha", 0.5)).ok);
    s.wait();
    EXPECT_EQ(s.result()->slip_from, 0);
    expect_same_samples(*s.result()->slip, fresh_rehearsal(s, true));
    expect_same_samples(*s.result()->rigid, fresh_rehearsal(s, false));
}

// ---- save and open -----------------------------------------------------------------

// The editor draws what traverse check judges, as render does: the
// scenario's keep-in corridor and goal (the same scene code, sim's zones).
TEST(EditorSession, TheSceneShowsTheScenariosKeepInCorridorAndGoal) {
    Site site;
    ASSERT_TRUE(site.ok());
    site.write("lane.geojson", test_scenes::kLaneGeojson);
    const std::string scen = site.scenario("ARC length=2\n", 0, 0, 0,
                                           R"("keepin": "lane.geojson", "goal": {"x": 2.0, "y": 0.0, "tolerance_m": 0.5}, )");
    Session s;
    open_and_wait(s, scen);
    ASSERT_TRUE(s.has_world());
    ASSERT_EQ(s.document().keepin.size(), 1u);
    traverse::editor::EditorSceneOptions o;
    const Scene sc = editor_scene(s, o);
    bool goal = false, lane = false;
    for (const ScenePolyline& p : sc.polylines) {
        goal |= p.name == "goal";
        lane |= p.name == "keep-in: lane";
    }
    EXPECT_TRUE(goal);
    EXPECT_TRUE(lane);
}

TEST(EditorSession, SavedSequenceScenarioModelAndSessionReopenTheSame) {
    Site site;
    ASSERT_TRUE(site.ok());
    site.rock_zone();
    Session s;
    open_and_wait(s, site.scenario("ARC length=1\n", 0.5, -0.25, 30, R"("keepout": "keepout.geojson", )"));
    ASSERT_TRUE(s.apply(text_action("ARC length=1.5 radius=4\nTURN by=-15.5\nARC length=0.75\n")).ok);
    ASSERT_TRUE(s.apply(keepout_add("pit", {Vec2(-2, -2), Vec2(-1, -2.5), Vec2(-1, -1), Vec2(-2.25, -1.125)})).ok);
    ASSERT_TRUE(s.apply(keepout_move("rock", 3, 2.5, 2.25)).ok);
    ASSERT_TRUE(s.apply(effect_on("wheel_slip", {{"alpha", "0.45"}})).ok);
    Action view = make(K::View);
    view.what = "oblique";
    ASSERT_TRUE(s.apply(view).ok);
    Action scrub = make(K::Scrub);
    scrub.value = 0.25;
    ASSERT_TRUE(s.apply(scrub).ok);
    s.wait();
    const State saved = state_of(s);
    const Pose2 end = end_pose(*s.current());

    fs::create_directories(site.dir() / "out");
    const ActionResult r = s.apply(save_action("sequence", site.path("out/saved.seq")));
    ASSERT_TRUE(r.ok) << r.message;
    ASSERT_TRUE(s.apply(save_action("scenario", site.path("out/saved.json"))).ok);
    ASSERT_TRUE(s.apply(save_action("model", site.path("out/saved_model.json"))).ok);
    ASSERT_TRUE(s.apply(save_action("session", site.path("out/edit.session.json"))).ok);
    EXPECT_EQ(state_of(s), saved);  // saving is not an edit

    {  // The sequence file parses to the same commands.
        Session t;
        open_and_wait(t, site.scenario("TURN by=1\n", 0, 0, 0, "", "other"));
        ASSERT_TRUE(t.apply(load_action("sequence", site.path("out/saved.seq"))).ok);
        EXPECT_EQ(t.sequence_text(), saved.sequence);
        ASSERT_TRUE(t.apply(load_action("model", site.path("out/saved_model.json"))).ok);
        EXPECT_EQ(model_to_json(t.document().model).dump(), saved.model);
    }
    for (const char* file : {"out/saved.json", "out/edit.session.json"}) {
        SCOPED_TRACE(file);
        Session t;
        open_and_wait(t, site.path(file));
        EXPECT_EQ(state_of(t), saved);
        EXPECT_NEAR(t.start().x_m, 0.5, 1e-12);
        EXPECT_NEAR(t.start().y_m, -0.25, 1e-12);
        EXPECT_NEAR(rad_to_deg(t.start().yaw_rad), 30.0, 1e-9);
        EXPECT_EQ(t.undo_depth(), 0u);
        // The same inputs give the same drive.
        EXPECT_EQ(end_pose(*t.current()).x_m, end.x_m);
        EXPECT_EQ(end_pose(*t.current()).y_m, end.y_m);
        if (std::string(file).find("session") != std::string::npos) {
            EXPECT_EQ(t.camera().view, ViewKind::Oblique);
            EXPECT_EQ(t.scrub(), 0.25);
        }
    }
}

// ---- what the bugs hunt found -------------------------------------------------------

TEST(EditorSession, NothingOpenIsNotBusy) {
    // busy(): "a rehearsal of the current document is still running". With no
    // scenario open nothing runs; a window showing "rehearsing..." forever is wrong.
    Session s;
    EXPECT_FALSE(s.has_world());
    s.wait();  // returns at once
    EXPECT_FALSE(s.busy());
    EXPECT_FALSE(s.apply(open_action("/nonexistent/scenario.json")).ok);
    EXPECT_FALSE(s.busy());
}

TEST(EditorSession, RedoKeepsTheSelectionWithinTheSequence) {
    Site site;
    ASSERT_TRUE(site.ok());
    Session s;
    open_and_wait(s, site.scenario("ARC length=1\nTURN by=10\nARC length=1\n"));
    ASSERT_TRUE(s.apply(delete_action(3)).ok);
    ASSERT_TRUE(s.apply(make(K::Undo)).ok);
    Action select = make(K::Select);
    select.index = 3;
    ASSERT_TRUE(s.apply(select).ok);
    ASSERT_EQ(s.selected(), 3);
    ASSERT_TRUE(s.apply(make(K::Redo)).ok);  // back to two commands
    ASSERT_EQ(s.commands().size(), 2u);
    // Undo clamps the selection to the sequence; redo must too (the panels index commands()[selected() - 1]).
    EXPECT_LE(s.selected(), int(s.commands().size()));
}

namespace {
std::string text_of(const std::string& path) {
    std::ifstream in(path);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}
}  // namespace

// save session X writes X.seq (and X.scenario.json, ...) beside it: a file
// of that name that is not the session's own (a hand-written X.seq) is
// refused, not replaced; the session's own files are saved over freely.
TEST(EditorSession, SavingASessionNeverReplacesAFileThatIsNotItsOwn) {
    Site site;
    ASSERT_TRUE(site.ok());
    const std::string mine = site.write("x.seq", "# my hand-written sequence\nARC length=9\n");
    Session s;
    open_and_wait(s, site.scenario("ARC length=1\n"));
    const ActionResult r = s.apply(save_action("session", site.path("x.session.json")));
    EXPECT_FALSE(r.ok);
    EXPECT_NE(r.message.find("x.seq exists and is not this session's"), std::string::npos) << r.message;
    EXPECT_EQ(text_of(mine), "# my hand-written sequence\nARC length=9\n");
    EXPECT_FALSE(fs::exists(site.path("x.session.json")));
    // Its own: saved, then saved again after an edit.
    ASSERT_TRUE(s.apply(save_action("session", site.path("y.session.json"))).ok);
    ASSERT_TRUE(s.apply(append_action(arc_command(2.0))).ok);
    const ActionResult again = s.apply(save_action("session", site.path("y.session.json")));
    EXPECT_TRUE(again.ok) << again.message;
    EXPECT_NE(text_of(site.path("y.seq")).find("ARC length=2"), std::string::npos);
}

// What a model was read with (std, fit, covariance) describes the values it
// was read with: saved back unchanged it is all kept; a parameter set by hand
// loses its std (its uncertainty is unknown; a fitted +-0.001 would make a
// dispersion far too narrow) and the covariance over it; another effect
// turned on or off leaves the others' std in place.
TEST(EditorSession, ASavedModelKeepsTheUncertaintyOfTheValuesItWasReadWith) {
    Site site;
    ASSERT_TRUE(site.ok());
    const std::string model = site.write(
        "fitted.json",
        R"({"effects": [{"effect": "downslope_slide", "params": {"beta": 0.5}, "std": {"beta": 0.03}},)"
        R"( {"effect": "odometry_scale", "params": {"scale": 0.98}, "std": {"scale": 0.01}}],)"
        R"( "fit": {"rms_position_m_before": 0.6, "rms_position_m_after": 0.01},)"
        R"( "covariance": {"params": ["downslope_slide.beta", "odometry_scale.scale"],)"
        R"( "matrix": [[0.0009, 0.0001], [0.0001, 0.0001]]}})");
    Session s;
    open_and_wait(s, site.scenario("ARC length=1\n", 0, 0, 0, R"("model": "fitted.json", )"));
    ASSERT_TRUE(s.apply(save_action("model", site.path("same.json"))).ok);
    const Json same = Json::parse(std::ifstream(site.path("same.json")));
    EXPECT_EQ(same["effects"][0]["std"]["beta"], 0.03);
    EXPECT_EQ(same["fit"]["rms_position_m_after"], 0.01);
    EXPECT_EQ(same["covariance"]["matrix"][0][1], 0.0001);
    // One value set by hand: it has no std, the other keeps its; no fit; no
    // covariance (one parameter is left, whose std says it all).
    ASSERT_TRUE(s.apply(param_action("downslope_slide.beta", 0.3)).ok);
    ASSERT_TRUE(s.apply(save_action("model", site.path("edited.json"))).ok);
    const Json edited = Json::parse(std::ifstream(site.path("edited.json")));
    EXPECT_EQ(edited["effects"][0]["params"]["beta"], 0.3);
    EXPECT_FALSE(edited["effects"][0].contains("std")) << edited.dump();
    EXPECT_EQ(edited["effects"][1]["std"]["scale"], 0.01);
    EXPECT_FALSE(edited.contains("fit"));
    EXPECT_FALSE(edited.contains("covariance")) << edited.dump();
    // Back to the value read, another effect turned on: the read ones keep
    // theirs, covariance included; the new one has none.
    ASSERT_TRUE(s.apply(param_action("downslope_slide.beta", 0.5)).ok);
    ASSERT_TRUE(s.apply(effect_on("wheel_slip", {{"alpha", "0.2"}})).ok);
    ASSERT_TRUE(s.apply(save_action("model", site.path("other.json"))).ok);
    const Json other = Json::parse(std::ifstream(site.path("other.json")));
    ASSERT_EQ(other["effects"].size(), 3u);
    EXPECT_EQ(other["effects"][0]["std"]["beta"], 0.03);
    EXPECT_EQ(other["effects"][1]["std"]["scale"], 0.01);
    EXPECT_FALSE(other["effects"][2].contains("std"));
    EXPECT_FALSE(other.contains("fit"));
    ASSERT_TRUE(other.contains("covariance"));
    EXPECT_EQ(other["covariance"]["params"].size(), 2u);
}

TEST(EditorSession, SavingAfterUndoingALoadSavesWhatTheSessionShows) {
    // Undo restores the document's terrain and materials; a scenario saved
    // then must name the files the session shows, not the ones undone.
    Site site;
    ASSERT_TRUE(site.ok());
    ASSERT_TRUE(site.dem("ramp", std::tan(deg_to_rad(10.0))));
    site.write("sand.geojson",
               R"({"type": "FeatureCollection", "features": [{"type": "Feature", "properties": {"material": "sand"},)"
               R"( "geometry": {"type": "Polygon", "coordinates": [[[-1, -1], [3, -1], [3, 1], [-1, 1], [-1, -1]]]}}]})");
    const std::string rock = site.write(
        "rock.geojson",
        R"({"type": "FeatureCollection", "features": [{"type": "Feature", "properties": {"material": "bedrock"},)"
        R"( "geometry": {"type": "Polygon", "coordinates": [[[-1, -1], [3, -1], [3, 1], [-1, 1], [-1, -1]]]}}]})");
    Session s;
    open_and_wait(s, site.scenario("ARC length=2\n", 0, 0, 0, R"("materials": "sand.geojson", )"));
    const Pose2 flat_end = end_pose(*s.current());
    EXPECT_NEAR(flat_end.x_m, 2.0, 1e-3);

    ASSERT_TRUE(s.apply(load_action("terrain", site.path("ramp.dem.json"))).ok);
    s.wait();
    EXPECT_LT(end_pose(*s.current()).x_m, 1.98);  // 2 m up a 10 deg ramp: 1.97 m horizontally
    ASSERT_TRUE(s.apply(load_action("materials", rock)).ok);
    ASSERT_EQ(s.document().terrain->materials.zones.at(0).name, "bedrock");
    ASSERT_TRUE(s.apply(make(K::Undo)).ok);
    ASSERT_TRUE(s.apply(make(K::Undo)).ok);
    s.wait();
    EXPECT_EQ(end_pose(*s.current()).x_m, flat_end.x_m);  // the flat plane again
    ASSERT_EQ(s.document().terrain->materials.zones.at(0).name, "sand");

    ASSERT_TRUE(s.apply(save_action("scenario", site.path("saved.json"))).ok);
    Session t;
    open_and_wait(t, site.path("saved.json"));
    EXPECT_EQ(end_pose(*t.current()).x_m, flat_end.x_m) << "the saved scenario names the undone terrain";
    ASSERT_FALSE(t.document().terrain->materials.zones.empty());
    EXPECT_EQ(t.document().terrain->materials.zones[0].name, "sand") << "the saved scenario names the undone materials";
}

TEST(EditorSession, SavedScenarioKeepsTheGoalWithItsHeading) {
    Site site;
    ASSERT_TRUE(site.ok());
    Session s;
    open_and_wait(s, site.scenario("ARC length=1\n", 0, 0, 0,
                                   R"("goal": {"x": 1, "y": 0, "tolerance_m": 0.3, "yaw_deg": 90, "yaw_tolerance_deg": 5}, )"));
    ASSERT_TRUE(s.scenario().goal.has_value());
    ASSERT_TRUE(s.scenario().goal->yaw_rad.has_value());
    ASSERT_TRUE(s.apply(save_action("scenario", site.path("saved.json"))).ok);
    Session t;
    open_and_wait(t, site.path("saved.json"));
    ASSERT_TRUE(t.scenario().goal.has_value());
    EXPECT_EQ(t.scenario().goal->p_m, Vec2(1, 0));
    EXPECT_EQ(t.scenario().goal->tolerance_m, 0.3);
    ASSERT_TRUE(t.scenario().goal->yaw_rad.has_value()) << "save scenario dropped the goal's yaw_deg";
    EXPECT_NEAR(rad_to_deg(*t.scenario().goal->yaw_rad), 90.0, 1e-9);
    EXPECT_NEAR(rad_to_deg(t.scenario().goal->yaw_tolerance_rad), 5.0, 1e-9);
}

// What a driver wrote in a .seq file is theirs: opened and saved back
// unedited it is the same text (an absolute heading of 270.25 stays 270.25,
// not -89.75 through a wrap, nor 68.13499999999999 through radians; the
// comments stay); after edits the commands still there keep their lines and
// comments, and a deleted command's line goes with it.
TEST(EditorSession, AnOpenedSequenceIsSavedAsWrittenWithItsComments) {
    Site site;
    ASSERT_TRUE(site.ok());
    const std::string source = "# tomorrow's drive\nTURN heading=270.25  # face west\n\n# second leg\nARC length=1.50\n"
                               "TURN heading=68.135\n# end\n";
    Session s;
    open_and_wait(s, site.scenario(source));
    ASSERT_TRUE(s.apply(save_action("sequence", site.path("same.seq"))).ok);
    EXPECT_EQ(text_of(site.path("same.seq")), source);
    ASSERT_TRUE(s.apply(append_action(arc_command(2.0))).ok);
    ASSERT_TRUE(s.apply(delete_action(1)).ok);
    ASSERT_TRUE(s.apply(save_action("sequence", site.path("edited.seq"))).ok);
    EXPECT_EQ(text_of(site.path("edited.seq")),
              "# tomorrow's drive\n\n# second leg\nARC length=1.50\nTURN heading=68.135\nARC length=2\n# end\n");
    // And the commands are the session's, bit for bit.
    Loaded<Sequence> back = parse_sequence(text_of(site.path("edited.seq")), "edited");
    ASSERT_TRUE(back.ok());
    ASSERT_EQ(back.value->commands.size(), s.commands().size());
    for (size_t k = 0; k < s.commands().size(); ++k)
        EXPECT_EQ(canonical_text(back.value->commands[k]), canonical_text(s.commands()[k]));
    // A comment typed in the text view is kept too.
    ASSERT_TRUE(s.apply(text_action("# typed\nARC length=3\n")).ok);
    EXPECT_EQ(s.sequence_text(), "# typed\nARC length=3\n");
}

// A script run twice (a fresh session each time) saves over what its first
// run saved; saved over the scenario it was opened from, a scenario keeps
// its own files (no X.seq beside an unreferenced drive.seq); a file named by
// `save sequence` that the session did not write is replaced as asked, and
// the log says so.
TEST(EditorSession, SavesOverAnEarlierRunAndOverTheOpenedScenarioKeepItsFiles) {
    Site site;
    ASSERT_TRUE(site.ok());
    site.rock_zone();
    site.write("drive.seq", "# legs\nARC length=1\n");
    const std::string scenario = site.write(
        "plan.json", R"({"terrain": "plane.dem.json", "rover": "mer", "sequence": "drive.seq", "keepout": "keepout.geojson", )"
                     R"("start": {"x": 0, "y": 0, "yaw_deg": 0}})");
    for (int run = 0; run < 2; ++run) {
        SCOPED_TRACE(run);
        Session s;
        open_and_wait(s, scenario);
        const ActionResult r = s.apply(save_action("session", site.path("out/day.session.json")));
        EXPECT_TRUE(r.ok) << r.message;
    }
    Session s;
    open_and_wait(s, scenario);
    const std::string zones_as_written = text_of(site.path("keepout.geojson"));
    ASSERT_TRUE(s.apply(append_action(turn_command(10, false))).ok);
    ASSERT_TRUE(s.apply(save_action("scenario", scenario)).ok);
    EXPECT_EQ(text_of(site.path("keepout.geojson")), zones_as_written) << "unchanged zones are not rewritten";
    const nlohmann::json j = nlohmann::json::parse(text_of(scenario));
    EXPECT_EQ(j["sequence"], "drive.seq");
    EXPECT_EQ(j["keepout"], "keepout.geojson");
    EXPECT_EQ(text_of(site.path("drive.seq")), "# legs\nARC length=1\nTURN by=10\n");
    EXPECT_FALSE(fs::exists(site.path("plan.seq")));
    EXPECT_FALSE(fs::exists(site.path("plan.keepout.geojson")));

    // A terrain the scenario named by an absolute path keeps it.
    const std::string abs = site.write(
        "abs.json", R"({"terrain": ")" + site.path("plane.dem.json") +
                        R"(", "rover": "mer", "sequence": "drive.seq", "start": {"x": 0, "y": 0, "yaw_deg": 0}})");
    {
        Session a;
        open_and_wait(a, abs);
        ASSERT_TRUE(a.apply(save_action("scenario", site.path("out/abs2.json"))).ok);
        EXPECT_EQ(nlohmann::json::parse(text_of(site.path("out/abs2.json")))["terrain"], site.path("plane.dem.json"));
        EXPECT_EQ(nlohmann::json::parse(text_of(site.path("out/abs2.json")))["sequence"], "abs2.seq");
    }

    const std::string theirs = site.write("theirs.seq", "ARC length=9\n");
    ASSERT_TRUE(s.apply(save_action("sequence", theirs)).ok);
    bool said = false;
    for (const auto& l : s.log()) said = said || l.text.find("replaced " + theirs) != std::string::npos;
    EXPECT_TRUE(said);
}

namespace {

// While it lives, files this process writes are limited to `bytes` (a write
// past it fails with EFBIG, as on a full disk; SIGXFSZ is ignored so the
// process is not killed): a save that fails part-way, on demand.
class FileSizeLimit {
public:
    explicit FileSizeLimit(rlim_t bytes) {
        ::getrlimit(RLIMIT_FSIZE, &old_);
        old_handler_ = std::signal(SIGXFSZ, SIG_IGN);
        rlimit l = old_;
        l.rlim_cur = bytes;
        ::setrlimit(RLIMIT_FSIZE, &l);
    }
    ~FileSizeLimit() {
        ::setrlimit(RLIMIT_FSIZE, &old_);
        std::signal(SIGXFSZ, old_handler_);
    }
    FileSizeLimit(const FileSizeLimit&) = delete;
    FileSizeLimit& operator=(const FileSizeLimit&) = delete;

private:
    rlimit old_{};
    void (*old_handler_)(int) = nullptr;
};

// The names in a folder (a failed save must leave no temporary behind).
std::vector<std::string> names_in(const fs::path& dir) {
    std::vector<std::string> out;
    for (const auto& e : fs::directory_iterator(dir)) out.push_back(e.path().filename().string());
    std::sort(out.begin(), out.end());
    return out;
}

bool log_has(const Session& s, const std::string& text) {
    for (const auto& l : s.log())
        if (l.text.find(text) != std::string::npos) return true;
    return false;
}

}  // namespace

// A save that fails part-way (the disk, here the file-size limit, is full)
// leaves every file it would have replaced byte for byte as it was, and no
// temporary file: a sequence, and a scenario whose sequence had been
// written before its scenario file failed. A target that is a folder is
// refused, and says so.
TEST(EditorSession, ASaveThatFailsLeavesTheFilesItWouldReplaceAsTheyWere) {
    Site site;
    ASSERT_TRUE(site.ok());
    Session s;
    open_and_wait(s, site.scenario("ARC length=1\n"));
    for (int k = 2; k <= 6; ++k) ASSERT_TRUE(s.apply(append_action(arc_command(k))).ok);
    fs::create_directories(site.path("out"));
    ASSERT_TRUE(s.apply(save_action("sequence", site.path("out/drive.seq"))).ok);
    ASSERT_TRUE(s.apply(save_action("scenario", site.path("out/plan.json"))).ok);
    const std::string seq_before = text_of(site.path("out/drive.seq"));
    const std::string plan_before = text_of(site.path("out/plan.json"));
    const std::string plan_seq_before = text_of(site.path("out/plan.seq"));
    ASSERT_GT(seq_before.size(), 40u);
    const std::vector<std::string> names_before = names_in(site.path("out"));

    // The sequence grows past the limit: its write fails.
    ASSERT_TRUE(s.apply(append_action(arc_command(7))).ok);
    {
        FileSizeLimit limit(seq_before.size() / 2);
        const ActionResult r = s.apply(save_action("sequence", site.path("out/drive.seq")));
        EXPECT_FALSE(r.ok);
        EXPECT_NE(r.message.find(site.path("out/drive.seq")), std::string::npos) << r.message;
        EXPECT_NE(r.message.find("left as it was"), std::string::npos) << r.message;
    }
    EXPECT_EQ(text_of(site.path("out/drive.seq")), seq_before);
    EXPECT_EQ(names_in(site.path("out")), names_before) << "no temporary is left behind";

    // A short sequence fits, the scenario file after it does not: neither is replaced.
    ASSERT_TRUE(s.apply(text_action("ARC length=2\n")).ok);
    {
        FileSizeLimit limit(20);
        const ActionResult r = s.apply(save_action("scenario", site.path("out/plan.json")));
        EXPECT_FALSE(r.ok);
    }
    EXPECT_EQ(text_of(site.path("out/plan.seq")), plan_seq_before) << "the scenario's sequence is left with it";
    EXPECT_EQ(text_of(site.path("out/plan.json")), plan_before);
    EXPECT_EQ(names_in(site.path("out")), names_before);

    // A target that is a folder.
    fs::create_directories(site.path("out/folder.seq"));
    const ActionResult r = s.apply(save_action("sequence", site.path("out/folder.seq")));
    EXPECT_FALSE(r.ok);
    EXPECT_NE(r.message.find("is a folder"), std::string::npos) << r.message;
    EXPECT_TRUE(fs::is_directory(site.path("out/folder.seq")));

    // With room again, the same save replaces the file.
    ASSERT_TRUE(s.apply(save_action("sequence", site.path("out/drive.seq"))).ok);
    EXPECT_EQ(text_of(site.path("out/drive.seq")), "ARC length=2\n");
}

// `save sequence` over a file this session did not write replaces it (the
// spec's `save sequence FILE` says nothing of refusing, unlike the files a
// scenario save writes beside it, README), and the warning that it did
// comes only after the file was written: a save that failed says it failed,
// not that it replaced anything.
TEST(EditorSession, TheReplacedWarningComesOnlyAfterTheSaveSucceeded) {
    Site site;
    ASSERT_TRUE(site.ok());
    Session s;
    open_and_wait(s, site.scenario("ARC length=1\nARC length=2\nARC length=3\n"));
    const std::string theirs = site.write("theirs.seq", "# someone's\nARC length=9\n");
    {
        FileSizeLimit limit(8);
        EXPECT_FALSE(s.apply(save_action("sequence", theirs)).ok);
    }
    EXPECT_EQ(text_of(theirs), "# someone's\nARC length=9\n");
    EXPECT_FALSE(log_has(s, "replaced " + theirs)) << "nothing was replaced";
    ASSERT_TRUE(s.apply(save_action("sequence", theirs)).ok);
    EXPECT_EQ(text_of(theirs), "ARC length=1\nARC length=2\nARC length=3\n");
    size_t saved = 0, replaced = 0;
    for (size_t i = 0; i < s.log().size(); ++i) {
        if (s.log()[i].text.rfind("saved sequence " + theirs, 0) == 0) saved = i + 1;
        if (s.log()[i].text.find("replaced " + theirs) != std::string::npos) replaced = i + 1;
    }
    EXPECT_GT(saved, 0u);
    EXPECT_GT(replaced, saved) << "said after the write";
    // A scenario save, by contrast, refuses to replace a hand-written file beside it.
    site.write("mine.seq", "ARC length=5\n");
    EXPECT_FALSE(s.apply(save_action("scenario", site.path("mine.json"))).ok);
    EXPECT_EQ(text_of(site.path("mine.seq")), "ARC length=5\n");
}

// Each comment stays with its own command: a deleted command's comments go
// with it (the command added where it was takes none, appended or
// inserted), a moved command takes its comments along, an edited one keeps
// its own.
TEST(EditorSession, CommentsStayWithTheirOwnCommand) {
    Site site;
    ASSERT_TRUE(site.ok());
    const std::string source = "# head\nARC length=1  # one\n# above two\nARC length=2  # two\nTURN by=30  # three\n";
    const std::string scenario = site.scenario(source);
    {
        SCOPED_TRACE("delete the last, append");
        Session s;
        open_and_wait(s, scenario);
        ASSERT_TRUE(s.apply(delete_action(3)).ok);
        ASSERT_TRUE(s.apply(append_action(arc_command(5))).ok);
        EXPECT_EQ(s.sequence_text(), "# head\nARC length=1  # one\n# above two\nARC length=2  # two\nARC length=5\n");
    }
    {
        SCOPED_TRACE("delete, insert at its place");
        Session s;
        open_and_wait(s, scenario);
        ASSERT_TRUE(s.apply(delete_action(2)).ok);
        Action ins = make(K::Insert);
        ins.index = 2;
        ins.command = turn_command(-25, false);
        ASSERT_TRUE(s.apply(ins).ok);
        EXPECT_EQ(s.sequence_text(), "# head\nARC length=1  # one\nTURN by=-25\nTURN by=30  # three\n");
    }
    {
        SCOPED_TRACE("move");
        Session s;
        open_and_wait(s, scenario);
        ASSERT_TRUE(s.apply(move_action(3, 1)).ok);
        EXPECT_EQ(s.sequence_text(), "# head\nTURN by=30  # three\nARC length=1  # one\n# above two\nARC length=2  # two\n");
        ASSERT_TRUE(s.apply(move_action(3, 1)).ok);
        EXPECT_EQ(s.sequence_text(), "# head\n# above two\nARC length=2  # two\nTURN by=30  # three\nARC length=1  # one\n");
    }
    {
        SCOPED_TRACE("edit, then move the edited command");
        Session s;
        open_and_wait(s, scenario);
        ASSERT_TRUE(s.apply(edit_action(2, {{"length", "4"}})).ok);
        ASSERT_TRUE(s.apply(move_action(2, 3)).ok);
        EXPECT_EQ(s.sequence_text(), "# head\nARC length=1  # one\nTURN by=30  # three\n# above two\nARC length=4  # two\n");
        // Undone, the text is as it was written.
        ASSERT_TRUE(s.apply(make(K::Undo)).ok);
        ASSERT_TRUE(s.apply(make(K::Undo)).ok);
        EXPECT_EQ(s.sequence_text(), source);
    }
}

// The session knows what is not saved: nothing after opening; an edit makes
// its part unsaved, a save of it (or of the scenario) saves it, and an edit
// undone back to the saved state is saved again. (The window's title and
// its close dialog read this; a script never asks.)
TEST(EditorSession, EditsAreUnsavedUntilSavedAndUndoingBackToTheSavedStateIsSaved) {
    Site site;
    ASSERT_TRUE(site.ok());
    Session s;
    EXPECT_FALSE(s.unsaved()) << "nothing open";
    open_and_wait(s, site.scenario("ARC length=1\n"));
    EXPECT_FALSE(s.unsaved());
    ASSERT_TRUE(s.apply(append_action(arc_command(2))).ok);
    EXPECT_EQ(s.unsaved_parts(), std::vector<std::string>{"sequence"});
    ASSERT_TRUE(s.apply(make(K::Undo)).ok);
    EXPECT_FALSE(s.unsaved()) << "undone back to what was opened";
    ASSERT_TRUE(s.apply(make(K::Redo)).ok);
    EXPECT_TRUE(s.unsaved());
    ASSERT_TRUE(s.apply(save_action("sequence", site.path("saved.seq"))).ok);
    EXPECT_FALSE(s.unsaved()) << "saved.seq is the sequence's file now, as after Save As";
    ASSERT_FALSE(s.default_save_path("sequence").empty());
    EXPECT_TRUE(fs::equivalent(s.default_save_path("sequence"), site.path("saved.seq")))
        << "the next default Save goes to saved.seq, not the scenario's original";
    ASSERT_TRUE(s.apply(keepout_add("pit", {Vec2(3, 3), Vec2(4, 3), Vec2(4, 4)})).ok);
    Action on = make(K::EffectOn);
    on.name = "downslope_slide";
    ASSERT_TRUE(s.apply(on).ok);
    EXPECT_EQ(s.unsaved_parts(), (std::vector<std::string>{"keep-out zones", "model"}));
    ASSERT_TRUE(s.apply(save_action("model", site.path("m.json"))).ok);
    EXPECT_EQ(s.unsaved_parts(), std::vector<std::string>{"keep-out zones"});
    ASSERT_TRUE(s.apply(save_action("scenario", site.path("all.json"))).ok);
    EXPECT_FALSE(s.unsaved());
    // A save that fails saves nothing.
    ASSERT_TRUE(s.apply(append_action(arc_command(3))).ok);
    fs::create_directories(site.path("folder.seq"));
    EXPECT_FALSE(s.apply(save_action("sequence", site.path("folder.seq"))).ok);
    EXPECT_TRUE(s.unsaved());
    // Opening another scenario starts saved.
    open_and_wait(s, site.scenario("ARC length=2\n", 0, 0, 0, "", "other"));
    EXPECT_FALSE(s.unsaved());
}

// With no path typed, a save goes to the file the session opened for it
// (the scenario's sequence, the scenario, its model), never to the working
// directory; a kind the session opened no file for has none.
TEST(EditorSession, TheDefaultSavePathsAreTheFilesTheSessionOpened) {
    Site site;
    ASSERT_TRUE(site.ok());
    Session s;
    const std::string scenario = site.scenario("ARC length=1\n");
    open_and_wait(s, scenario);
    ASSERT_FALSE(s.default_save_path("sequence").empty());
    EXPECT_TRUE(fs::equivalent(s.default_save_path("sequence"), site.path("scenario.seq")));
    ASSERT_FALSE(s.default_save_path("scenario").empty());
    EXPECT_TRUE(fs::equivalent(s.default_save_path("scenario"), scenario));
    EXPECT_EQ(s.default_save_path("model"), "") << "the scenario names no model";
    EXPECT_EQ(s.default_save_path("session"), "");
}

// A save through a dangling symbolic link writes the file the link names
// (the link stays a link), as a plain write would.
TEST(EditorSession, ASaveThroughADanglingLinkWritesWhereItPoints) {
    Site site;
    ASSERT_TRUE(site.ok());
    const fs::path link = fs::path(site.path("link.seq"));
    fs::create_symlink("real.seq", link);
    ASSERT_EQ(write_text_file_atomic(link.string(), "ARC length=1\n"), "");
    EXPECT_TRUE(fs::is_symlink(link)) << "the link was replaced by a file";
    ASSERT_TRUE(fs::is_regular_file(site.path("real.seq")));
    std::ifstream in(site.path("real.seq"));
    EXPECT_EQ(std::string(std::istreambuf_iterator<char>(in), {}), "ARC length=1\n");
    // Links that lead round in a loop are refused, and stay links (the last
    // one tried had been replaced by a file).
    fs::create_symlink("loop_b.seq", site.path("loop_a.seq"));
    fs::create_symlink("loop_a.seq", site.path("loop_b.seq"));
    const std::string err = write_text_file_atomic(site.path("loop_a.seq"), "ARC length=1\n");
    EXPECT_NE(err.find("loop"), std::string::npos) << err;
    EXPECT_TRUE(fs::is_symlink(site.path("loop_a.seq")));
    EXPECT_TRUE(fs::is_symlink(site.path("loop_b.seq")));
}

// Where a rename over the target cannot work but writing it does (here a
// file bind-mounted on its own: EBUSY), the save writes it in place, with no
// error. Needs mount rights; skipped without them.
TEST(EditorSession, ASaveOverAFileMountedOnItsOwnWritesItInPlace) {
    Site site;
    ASSERT_TRUE(site.ok());
    const std::string target = site.write("target.seq", "ARC length=1\n");
    const std::string source = site.write("source.seq", "ARC length=2\n");
    if (std::system(("mount --bind '" + source + "' '" + target + "' 2>/dev/null").c_str()) != 0)
        GTEST_SKIP() << "cannot bind-mount here";
    const std::string err = write_text_file_atomic(target, "ARC length=3\n");
    std::ifstream in(source);
    const std::string now = std::string(std::istreambuf_iterator<char>(in), {});
    std::system(("umount '" + target + "'").c_str());
    EXPECT_EQ(err, "");
    EXPECT_EQ(now, "ARC length=3\n");
}

// A part's default save path is the file it was last loaded from or saved
// to: after `load sequence B.seq` a default Save writes B.seq, never the
// scenario's own sequence; after `load model M.json`, M.json.
TEST(EditorSession, TheDefaultSavePathFollowsTheLastLoadOrSaveOfThePart) {
    Site site;
    ASSERT_TRUE(site.ok());
    auto read = [](const std::string& f) {
        std::ifstream in(f, std::ios::binary);
        return std::string(std::istreambuf_iterator<char>(in), {});
    };
    Session s;
    open_and_wait(s, site.scenario("ARC length=1\n"));
    const std::string a_text = read(site.path("scenario.seq"));
    const std::string b = site.write("b.seq", "ARC length=2\n");
    ASSERT_TRUE(s.apply(load_action("sequence", b)).ok);
    EXPECT_FALSE(s.unsaved()) << "the sequence is B's, as B has it";
    ASSERT_TRUE(fs::equivalent(s.default_save_path("sequence"), b));
    ASSERT_TRUE(s.apply(append_action(arc_command(3))).ok);
    ASSERT_TRUE(s.apply(save_action("sequence", s.default_save_path("sequence"))).ok);
    EXPECT_EQ(read(site.path("scenario.seq")), a_text) << "the scenario's sequence is not overwritten with B's";
    EXPECT_EQ(read(b), "ARC length=2\nARC length=3\n");
    EXPECT_FALSE(s.unsaved());
    // Undone past the load, the sequence is the scenario's again, and so is
    // its default file (it stayed B's: a default save wrote A's commands over B).
    Action undo, redo;
    undo.kind = Action::Kind::Undo;
    redo.kind = Action::Kind::Redo;
    ASSERT_TRUE(s.apply(undo).ok);
    ASSERT_TRUE(s.apply(undo).ok);
    ASSERT_TRUE(fs::equivalent(s.default_save_path("sequence"), site.path("scenario.seq")));
    ASSERT_TRUE(s.apply(redo).ok);
    ASSERT_TRUE(s.apply(redo).ok);
    ASSERT_TRUE(fs::equivalent(s.default_save_path("sequence"), b));
    // The model: saved to one file, loaded from another, each becomes the default.
    ASSERT_TRUE(s.apply(effect_on("wheel_slip", {{"alpha", "0.45"}})).ok);
    EXPECT_EQ(s.default_save_path("model"), "");
    ASSERT_TRUE(s.apply(save_action("model", site.path("m1.json"))).ok);
    ASSERT_TRUE(fs::equivalent(s.default_save_path("model"), site.path("m1.json")));
    fs::copy_file(site.path("m1.json"), site.path("m2.json"));
    ASSERT_TRUE(s.apply(load_action("model", site.path("m2.json"))).ok);
    ASSERT_TRUE(fs::equivalent(s.default_save_path("model"), site.path("m2.json")));
    // Another scenario: its own files again.
    open_and_wait(s, site.scenario("ARC length=2\n", 0, 0, 0, "", "other"));
    EXPECT_FALSE(fs::equivalent(s.default_save_path("sequence"), b));
    EXPECT_EQ(s.default_save_path("model"), "");
}

// edit takes what append takes: one kind's keys, each once, values by the
// .seq reader's rules; radius=straight (the list's own word) drives straight.
TEST(EditorSession, EditRefusesWhatAppendRefuses) {
    Site site;
    ASSERT_TRUE(site.ok());
    Session s;
    open_and_wait(s, site.scenario("ARC length=1\nARC length=2 radius=5\nTURN heading=30\n"));
    const std::string before = s.sequence_text();
    for (const auto& [index, params] : std::vector<std::pair<int, std::vector<std::pair<std::string, std::string>>>>{
             {3, {{"heading", "10"}, {"by", "5"}}},
             {1, {{"length", "2"}, {"length", "3"}}},
             {3, {{"radius", "straight"}}},
             {3, {{"length", "2"}}},
             {2, {{"by", "5"}}},
             {1, {{"length", "2"}, {"by", "5"}}},
             {1, {{"speed", "2"}}}}) {
        const ActionResult r = s.apply(edit_action(index, params));
        EXPECT_FALSE(r.ok) << "edit " << index << " " << params.front().first << "=" << params.front().second;
        EXPECT_EQ(r.message.rfind("edit " + std::to_string(index) + ": ", 0), 0u) << r.message;
    }
    EXPECT_EQ(s.sequence_text(), before);
    // A TURN is told it takes no ARC key (radius=straight on it once changed nothing, silently).
    const ActionResult turn = s.apply(edit_action(3, {{"radius", "straight"}}));
    EXPECT_NE(turn.message.find("is a TURN"), std::string::npos) << turn.message;
    // radius=inf (the window's radius field), none and straight drive the ARC straight, as on main.
    for (const std::string word : {"inf", "none", "straight"}) {
        SCOPED_TRACE(word);
        ASSERT_TRUE(s.apply(edit_action(2, {{"radius", "5"}})).ok);
        ASSERT_TRUE(std::isfinite(s.commands()[1].radius_m));
        ASSERT_TRUE(s.apply(edit_action(2, {{"radius", word}})).ok);
        EXPECT_FALSE(std::isfinite(s.commands()[1].radius_m));
    }
    ASSERT_TRUE(s.apply(edit_action(3, {{"by", "5"}})).ok);
    EXPECT_FALSE(s.commands()[2].turn_absolute);
}

// A goto after a drive that halts (a keep-out zone in the way) appends a
// TURN and ARC the drive never reaches: said, naming where the drive stops.
TEST(EditorSession, AGotoAfterAHaltedDriveWarnsThatItIsNeverReached) {
    Site site;
    ASSERT_TRUE(site.ok());
    site.rock_zone();
    Session s;
    open_and_wait(s, site.scenario("ARC length=1\nARC length=4\n", 0, 1.5, 0, R"("keepout": "keepout.geojson", )"));
    ASSERT_FALSE(s.current()->completed) << "the drive halts at the rock";
    ASSERT_TRUE(s.apply(goto_action(0, -3)).ok);
    EXPECT_EQ(s.commands().size(), 4u);
    EXPECT_TRUE(log_has(s, "never reached")) << (s.log().empty() ? "" : s.log().back().text);
    // A completed drive's goto says nothing of the kind.
    Session t;
    open_and_wait(t, site.scenario("ARC length=1\n", 0, -1, 0, "", "clear"));
    ASSERT_TRUE(t.current()->completed);
    ASSERT_TRUE(t.apply(goto_action(0, -3)).ok);
    EXPECT_FALSE(log_has(t, "never reached"));
}
