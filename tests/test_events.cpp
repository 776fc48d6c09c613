// How persistent conditions are reported (sim/rehearsal.hpp, Event): once
// when they start, once ("<code>_end") when they have been absent for
// kConditionGapS seconds, with the command they happened in; and a
// re-run from an edited command reports exactly what a full run does.
// (Tilt and high_centre once across commands, and the start pose's tilt as
// the start's, are in test_clearance.cpp.)
#include "assets/rover_io.hpp"
#include "sim/rehearsal.hpp"
#include "sim/synthetic_terrain.hpp"
#include "tests/sanitizer_build.hpp"
#include "tests/scenes.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <regex>
#include <string>
#include <vector>

namespace traverse {
namespace {

int count_code(const Rehearsal& r, const std::string& code) {
    int n = 0;
    for (const Event& e : r.events) n += e.code == code;
    return n;
}

const Event* find_code(const Rehearsal& r, const std::string& code) {
    for (const Event& e : r.events)
        if (e.code == code) return &e;
    return nullptr;
}

// A ramp of `slope_deg` from x = 0 to x = run_m between two level floors,
// as an extruded profile.
Terrain ramp(double slope_deg, double run_m) {
    const double top = run_m * std::tan(deg_to_rad(slope_deg));
    TerrainMesh mesh;
    std::vector<Vec2> xz;
    for (double x = -4.0; x < 0.0 - 1e-9; x += 0.05) xz.emplace_back(x, 0.0);
    for (int k = 0; k <= 60; ++k) xz.emplace_back(run_m * k / 60.0, top * k / 60.0);
    for (double x = run_m + 0.05; x < run_m + 4.0 + 1e-9; x += 0.05) xz.emplace_back(x, top);
    const int ny = 60;
    for (const Vec2& p : xz)
        for (int j = 0; j <= ny; ++j) mesh.vertices_m.emplace_back(p.x(), -1.5 + 3.0 * j / ny, p.y());
    auto v = [&](size_t i, int j) { return uint32_t(i * (ny + 1) + j); };
    for (size_t i = 0; i + 1 < xz.size(); ++i)
        for (int j = 0; j < ny; ++j) {
            mesh.triangles.push_back({v(i, j), v(i + 1, j), v(i + 1, j + 1)});
            mesh.triangles.push_back({v(i, j), v(i + 1, j + 1), v(i, j + 1)});
        }
    return build_or_die(mesh);
}

// The degrees quoted in a message.
std::vector<double> degrees_in(const std::string& message) {
    std::vector<double> out;
    const std::regex re(R"(([0-9]+(?:\.[0-9]+)?)\s*deg)");
    for (auto it = std::sregex_iterator(message.begin(), message.end(), re); it != std::sregex_iterator(); ++it)
        out.push_back(std::stod((*it)[1].str()));
    return out;
}

}  // namespace

// Up a 32-degree ramp (the limit is 30) in the second of three commands: one
// tilt when the chassis passes 30 degrees on the ramp, in command 1; one
// tilt_end over the top; the worst tilt, with all six wheels on the ramp, is
// the ramp's slope.
TEST(Events, ATiltThatStartsMidDriveIsThatCommandsAndEndsOnceOverTheTop) {
    const RoverModel m = builtin_mer();
    const double slope = rad_to_deg(m.max_tilt_rad) + 2.0, run = 3.0;
    const Terrain t = ramp(slope, run);
    const Rehearsal r =
        rehearse(m, t, {arc_command(1.0), arc_command(5.5), arc_command(1.5)}, {-2.2, 0.0, 0.0});
    ASSERT_TRUE(r.completed);
    ASSERT_EQ(count_code(r, "tilt"), 1);
    ASSERT_EQ(count_code(r, "tilt_end"), 1);
    const Event& on = *find_code(r, "tilt");
    const Event& off = *find_code(r, "tilt_end");
    EXPECT_EQ(on.command, 1);
    EXPECT_EQ(on.kind, Event::Kind::Violation);
    EXPECT_GT(on.at_m.x(), 0.0) << "on the ramp";
    EXPECT_LT(on.at_m.x(), run);
    EXPECT_GT(off.sample, on.sample);
    EXPECT_EQ(off.kind, Event::Kind::Info);
    EXPECT_GT(off.at_m.x(), run - 1.0) << "over the top";
    double worst = 0.0;
    for (const Sample& s : r.samples) worst = std::max(worst, rad_to_deg(tilt_rad(s.state)));
    EXPECT_NEAR(worst, slope, 1e-4);
    bool quotes_worst = false;
    for (double d : degrees_in(off.message)) quotes_worst |= std::abs(d - slope) < 0.06;
    EXPECT_TRUE(quotes_worst) << off.message;
    // Flags and events agree: flagged exactly from the start event's sample
    // to the sample before the end event's (a single episode: no flicker).
    for (size_t i = 0; i < r.samples.size(); ++i)
        EXPECT_EQ((r.samples[i].flags & kFlagTiltLimit) != 0, i >= on.sample && i < off.sample) << i;
}

// Every condition's events follow from the samples' flags by the rule in
// sim/rehearsal.hpp, applied here on its own: a start when a flag is set and
// was not seen in the kConditionGapS seconds before, an end (at the first
// clear sample) once it was last seen that long ago. A rough drive
// with stiff bogies lifts wheels and hits joint limits over and over, with
// gaps shorter and longer than the debounce.
TEST(Events, EveryConditionsEventsFollowFromItsFlagsByTheDebounceRule) {
    RoverModel m = builtin_mer();
    m.bogie_min_rad = deg_to_rad(-5);
    m.bogie_max_rad = deg_to_rad(5);
    const Terrain t = build_or_die(grid_mesh(-6, -6, 300, 300, 0.04, [](double x, double y) {
        return 0.03 * std::sin(6.2 * x) * std::cos(4.6 * y) + 0.02 * std::sin(10.6 * y + 2 * x);
    }));
    const Rehearsal r = rehearse(m, t, {arc_command(1.3), arc_command(0.9, 4.0), arc_command(1.0)}, {-2, 0.3, 0.1});
    ASSERT_TRUE(r.completed);
    const std::map<std::string, uint32_t> flags = {{"lift_off", kFlagLiftOff},     {"joint_limit", kFlagJointLimit},
                                                   {"tilt", kFlagTiltLimit},       {"unstable", kFlagUnstable},
                                                   {"not_converged", kFlagNotConverged}, {"high_centre", kFlagHighCentre}};
    int flickers = 0, episodes = 0;
    for (const auto& [code, flag_bits] : flags) {
        std::vector<size_t> starts, ends;
        const auto& S = r.samples;
        const uint32_t flag = flag_bits;  // clang 14 cannot capture a structured binding in a lambda
        auto has = [&](size_t i) { return (S[i].flags & flag) != 0; };
        size_t last_on = 0;
        bool on = false;
        for (size_t i = 0; i < S.size(); ++i) {
            if (on && S[i].time_s - S[last_on].time_s >= kConditionGapS) {
                ends.push_back(last_on + 1);  // last seen the gap ago: ended at the sample after
                on = false;
            }
            if (has(i)) {
                if (!on) starts.push_back(i);
                else if (i - last_on > 1) ++flickers;  // a gap inside one episode
                on = true;
                last_on = i;
            }
        }
        // A violation still on at the drive's end is summed up there (at the
        // first clear sample, or the last one).
        const bool violation = code == "tilt" || code == "unstable" || code == "high_centre";
        if (on && violation) ends.push_back(std::min(last_on + 1, S.size() - 1));
        episodes += int(starts.size());
        std::vector<size_t> got_starts, got_ends;
        for (const Event& e : r.events) {
            if (e.code == code) got_starts.push_back(e.sample);
            if (e.code == code + "_end") got_ends.push_back(e.sample);
        }
        EXPECT_EQ(got_starts, starts) << code;
        EXPECT_EQ(got_ends, ends) << code;
    }
    ASSERT_GT(episodes, 2) << "the scene must raise conditions";
    ASSERT_GT(flickers, 0) << "the scene must flicker within the debounce";
}

// Each event names the command it happened in: a start in the command of its
// sample (the start pose's as -1); an end in the command of the sample where
// the condition ended, even when the debounce is confirmed in the next one.
TEST(Events, AnEventsCommandIsTheCommandOfTheSampleItNames) {
    // Bogies held to +-8 degrees: lift-offs and joint limits come and go.
    // (Stiffer, the settle can lose its support on this ground within these
    // twelve arcs -- the contact set is the solver's weak point, see
    // docs/kinematics.md -- which is not what this test is about.)
    const RoverModel m = test_scenes::stiff_mer(8.0);
    const Terrain t = test_scenes::undulating_ground(-6, -6, 300);
    std::vector<Command> cmds;
    for (int i = 0; i < 12; ++i) cmds.push_back(arc_command(0.3, i % 2 ? 3.0 : -3.0));
    const Rehearsal r = rehearse(m, t, cmds, {-2, 0.3, 0.1});
    ASSERT_TRUE(r.completed) << r.events.back().message;
    ASSERT_GT(r.events.size(), 4u);
    for (const Event& e : r.events) {
        ASSERT_LT(e.sample, r.samples.size());
        const int expected = e.sample == 0 ? -1 : r.samples[e.sample].command;
        EXPECT_EQ(e.command, expected) << e.code << " at sample " << e.sample;
    }
}

// rehearse_from keeps the events before the edit and continues the debounce
// from the recorded samples: the events are those of a full run, one by one.
// (At any step; under the sanitizers, tests/sanitizer_build.hpp, at 3 cm:
// a contact-set search at nearly every pose.)
TEST(Events, ARerunFromAnEditedCommandReportsExactlyWhatAFullRunDoes) {
    RehearsalOptions o;
    o.step_m = testing_build::kCheapStepM;
    const RoverModel m = test_scenes::stiff_mer(5.0);
    const Terrain t = test_scenes::undulating_ground(-6, -6, 300);
    std::vector<Command> cmds = {arc_command(1.3), arc_command(0.9, 4.0), arc_command(1.0), arc_command(0.8, -3.0)};
    const Rehearsal first = rehearse(m, t, cmds, {-2, 0.3, 0.1}, o);
    cmds[2] = arc_command(0.7, -2.0);
    const Rehearsal full = rehearse(m, t, cmds, {-2, 0.3, 0.1}, o);
    ASSERT_GT(full.events.size(), 2u);
    for (int from : {1, 2}) {  // any command up to the edited one
        const Rehearsal part = rehearse_from(m, t, cmds, first, from, {-2, 0.3, 0.1}, o);
        auto list = [](const Rehearsal& r) {
            std::string s;
            for (const Event& e : r.events) s += e.code + "@" + std::to_string(e.command) + ":" + std::to_string(e.sample) + " ";
            return s;
        };
        ASSERT_EQ(part.events.size(), full.events.size()) << "from " << from << "\n" << list(part) << "\n" << list(full);
        for (size_t i = 0; i < full.events.size(); ++i) {
            EXPECT_EQ(part.events[i].code, full.events[i].code) << from << " " << i;
            EXPECT_EQ(part.events[i].command, full.events[i].command) << from << " " << i;
            EXPECT_EQ(part.events[i].sample, full.events[i].sample) << from << " " << i;
            EXPECT_EQ(part.events[i].message, full.events[i].message) << from << " " << i;
        }
    }
}

}  // namespace traverse
