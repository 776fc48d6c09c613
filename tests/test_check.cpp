// Flight rules (sim/check, sequence/command_rules, assets/rules_io): every
// rule has a drive that trips it and one that passes just inside its limit.
// Limits are set from what the physics must give (a straight ARC on flat
// ground ends at its length, a plane's tilt is its slope), not from runs.
#include "assets/check_io.hpp"
#include "assets/rover_io.hpp"
#include "assets/rules_io.hpp"
#include "sequence/command_rules.hpp"
#include "sim/check.hpp"
#include "sim/rehearsal.hpp"
#include "sim/synthetic_terrain.hpp"
#include "tests/scenes.hpp"

#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <cmath>

using namespace traverse;
using test_scenes::flat;
using test_scenes::box;

namespace {

struct Drive {
    RoverModel rover = builtin_mer();
    std::vector<Zone> keepout, keepin;
    std::optional<Goal> goal;
    CheckRules rules = default_rules(builtin_mer());

    std::vector<RuleViolation> run(const std::vector<Command>& commands, const Terrain& t = flat(),
                                   Pose2 start = {0, 0, 0}) const {
        RehearsalOptions o;
        o.step_m = 0.02;
        const Rehearsal r = rehearse(rover, t, commands, start, o);
        CheckContext c{&rover, &keepout, &keepin, goal};
        return check_rehearsal(r, c, rules);
    }
};

bool has(const std::vector<RuleViolation>& v, const std::string& code) {
    return std::any_of(v.begin(), v.end(), [&](const RuleViolation& x) { return x.code == code; });
}

// The footprint's front edge ahead of the reference point (front wheels' front).
double front_m(const RoverModel& m) {
    double x = -1e9;
    for (const Vec2& c : footprint(m, Pose2{})) x = std::max(x, c.x());
    return x;
}

// A hand-made rehearsal: straight 1 cm steps along x, flags and contacts per sample.
Rehearsal made(int n, const std::function<void(int, Sample&)>& set) {
    Rehearsal r;
    r.commands = 1;
    r.completed = true;
    r.command_first_sample = {0};
    for (int i = 0; i <= n; ++i) {
        Sample s;
        s.command = 0;
        s.progress = double(i) / n;
        s.state.pose.x_m = 0.01 * i;
        s.distance_m = 0.01 * i;
        s.contact_mask = 0x3f;
        for (int w = 0; w < kWheels; ++w) s.contact_m[w] = Vec3(0.01 * i + w, double(w), 0.0);
        set(i, s);
        r.samples.push_back(s);
    }
    r.command_start = {r.samples.front().state};
    return r;
}

template <typename S>
bool set_clearance(S& s, double v) {
    if constexpr (requires { s.clearance_m; }) {
        s.clearance_m = v;
        return true;
    } else {
        return false;
    }
}

}  // namespace

TEST(CheckRules, DefaultsComeFromTheRoverModel) {
    RoverModel m = builtin_mer();
    m.max_tilt_rad = deg_to_rad(22.0);
    EXPECT_DOUBLE_EQ(default_rules(m).max_tilt_deg, 22.0);
    // Exactly what the rover file says, as the JSON echo prints it (not 29.999999999999996).
    EXPECT_EQ(default_rules(builtin_mer()).max_tilt_deg, 30.0);
}

TEST(CheckRules, KeepOutCentreTripsAtTheEdgeAndPassesJustShort) {
    Drive d;
    d.keepout = {box("dune", 3.0, -1.0, 4.0, 1.0)};
    EXPECT_FALSE(has(d.run({arc_command(2.98)}), rule::kKeepout));
    const auto v = d.run({arc_command(3.02)});
    ASSERT_TRUE(has(v, rule::kKeepout));
    EXPECT_EQ(v.front().zone, "dune");
    EXPECT_EQ(v.front().command, 0);
    EXPECT_GT(v.front().progress, 0.98);
    EXPECT_GE(v.front().state.pose.x_m, 3.0);
    EXPECT_NE(v.front().message.find("would halt"), std::string::npos);
}

TEST(CheckRules, PerZoneMarginGrowsOnlyThatZone) {
    Drive d;
    d.keepout = {box("dune", 3.0, -1.0, 4.0, 1.0), box("rock", -4.0, -1.0, -3.0, 1.0)};
    d.rules.zone_margins = {{"dune", 0.20}};
    // 2.85 m: 0.15 m short of the dune, inside its 0.2 m margin.
    EXPECT_TRUE(has(d.run({arc_command(2.85)}), rule::kKeepout));
    d.rules.zone_margins = {{"dune", 0.10}};
    EXPECT_FALSE(has(d.run({arc_command(2.85)}), rule::kKeepout));
    // The default margin applies to the other zone: 0.15 m from the rock backwards.
    d.rules.keepout_margin_m = 0.2;
    EXPECT_TRUE(has(d.run({arc_command(-2.85)}), rule::kKeepout));
    d.rules.keepout_margin_m = 0.1;
    EXPECT_FALSE(has(d.run({arc_command(-2.85)}), rule::kKeepout));
}

TEST(CheckRules, KeepOutFootprintSeesTheWheelsBeforeTheCentre) {
    Drive d;
    d.keepout = {box("dune", 3.0, -1.0, 4.0, 1.0)};
    d.rules.keepout_reference = ZoneReference::Footprint;
    const double f = front_m(d.rover);
    ASSERT_GT(f, 0.3);
    EXPECT_FALSE(has(d.run({arc_command(3.0 - f - 0.03)}), rule::kKeepout));
    EXPECT_TRUE(has(d.run({arc_command(3.0 - f + 0.03)}), rule::kKeepout));
}

TEST(CheckRules, KeepInCorridor) {
    Drive d;
    d.keepin = {box("corridor", -1.0, -1.0, 5.0, 1.0)};
    EXPECT_FALSE(has(d.run({arc_command(4.98)}), rule::kKeepin));
    EXPECT_TRUE(has(d.run({arc_command(5.02)}), rule::kKeepin));
    d.rules.keepin_margin_m = 0.5;  // must stay half a metre inside
    EXPECT_FALSE(has(d.run({arc_command(4.48)}), rule::kKeepin));
    EXPECT_TRUE(has(d.run({arc_command(4.52)}), rule::kKeepin));
}

// A near-miss within the margin does not hide a later exit: per command, a
// near-miss once and a departure once. The corridor ends at x = 5 with a
// 0.5 m margin, so the centre is within the margin from 4.5 m and out at 5 m.
TEST(CheckRules, KeepInNearMissThenExitAreBothReportedEachCommand) {
    Drive d;
    d.keepin = {box("corridor", -1.0, -1.0, 5.0, 1.0)};
    d.rules.keepin_margin_m = 0.5;
    std::vector<RuleViolation> k;
    for (const RuleViolation& v : d.run({arc_command(4.7), arc_command(0.6)}))
        if (v.code == rule::kKeepin) k.push_back(v);
    ASSERT_EQ(k.size(), 3u);
    EXPECT_EQ(k[0].command, 0);
    EXPECT_NE(k[0].message.find("came within"), std::string::npos) << k[0].message;
    EXPECT_NEAR(k[0].state.pose.x_m, 4.5, 0.03);
    EXPECT_EQ(k[1].command, 1);  // still within the margin as command 2 starts
    EXPECT_NE(k[1].message.find("came within"), std::string::npos) << k[1].message;
    EXPECT_EQ(k[2].command, 1);
    EXPECT_NE(k[2].message.find("left the keep-in corridor"), std::string::npos) << k[2].message;
    EXPECT_NEAR(k[2].state.pose.x_m, 5.0, 0.03);
}

TEST(CheckRules, TiltOnAPlaneIsItsSlope) {
    static const Terrain ramp = build_or_die(tilted_plane(deg_to_rad(10.0), 0.0, 10.0, 0.5));
    Drive d;
    d.rules.max_tilt_deg = 10.05;
    EXPECT_FALSE(has(d.run({arc_command(1.0)}, ramp), rule::kTilt));
    d.rules.max_tilt_deg = 9.95;
    const auto v = d.run({arc_command(1.0)}, ramp);
    ASSERT_TRUE(has(v, rule::kTilt));
    EXPECT_NEAR(v.front().value, 10.0, 0.01);
    d.rules.tilt = false;
    EXPECT_FALSE(has(d.run({arc_command(1.0)}, ramp), rule::kTilt));
}

TEST(CheckRules, LeavingTheTerrain) {
    static const Terrain small = build_or_die(tilted_plane(0.0, 0.0, 5.0, 0.5));
    Drive d;
    // The front wheels reach 5 m (the edge) after 5 - front metres.
    EXPECT_FALSE(has(d.run({arc_command(5.0 - front_m(d.rover) - 0.1)}, small), rule::kTerrain));
    const auto v = d.run({arc_command(6.0)}, small);
    ASSERT_TRUE(has(v, rule::kTerrain));
}

TEST(CheckRules, GoalTolerance) {
    Drive d;
    d.goal = Goal{Vec2(3.4, 0.0), 0.5, std::nullopt, 0.0};
    EXPECT_FALSE(has(d.run({arc_command(3.0)}), rule::kGoal));  // 0.4 m away
    d.goal->tolerance_m = 0.38;
    EXPECT_TRUE(has(d.run({arc_command(3.0)}), rule::kGoal));
    d.goal->tolerance_m = 0.5;
    d.goal->yaw_rad = deg_to_rad(5.0);
    d.goal->yaw_tolerance_rad = deg_to_rad(5.5);
    EXPECT_FALSE(has(d.run({arc_command(3.0)}), rule::kGoal));
    d.goal->yaw_tolerance_rad = deg_to_rad(4.5);
    EXPECT_TRUE(has(d.run({arc_command(3.0)}), rule::kGoal));
}

TEST(CheckRules, LiftOffLongerThanItsDistance) {
    // Wheel 2 off the ground from sample 10 to 60: 0.50 m of its travel.
    const Rehearsal r = made(100, [](int i, Sample& s) {
        if (i >= 10 && i <= 60) s.contact_mask = uint8_t(0x3f & ~(1u << 2));
    });
    const RoverModel m = builtin_mer();
    CheckRules rules = default_rules(m);
    CheckContext c{&m, nullptr, nullptr, std::nullopt};
    rules.lift_off_max_m = 0.505;
    EXPECT_FALSE(has(check_rehearsal(r, c, rules), rule::kLiftOff));
    rules.lift_off_max_m = 0.495;
    const auto v = check_rehearsal(r, c, rules);
    ASSERT_TRUE(has(v, rule::kLiftOff));
    EXPECT_NE(v.front().message.find("wheel lr"), std::string::npos) << v.front().message;
}

TEST(CheckRules, JointAtItsLimit) {
    const Rehearsal r = made(100, [](int i, Sample& s) {
        if (i >= 20 && i <= 50) s.flags |= kFlagJointLimit;
    });
    const RoverModel m = builtin_mer();
    CheckRules rules = default_rules(m);
    CheckContext c{&m, nullptr, nullptr, std::nullopt};
    EXPECT_TRUE(has(check_rehearsal(r, c, rules), rule::kJointLimit));  // default: none allowed
    rules.joint_limit_max_m = 0.315;  // 31 steps of 1 cm
    EXPECT_FALSE(has(check_rehearsal(r, c, rules), rule::kJointLimit));
    rules.joint_limit_max_m = 0.305;
    EXPECT_TRUE(has(check_rehearsal(r, c, rules), rule::kJointLimit));
    const Rehearsal clean = made(100, [](int, Sample&) {});
    rules.joint_limit_max_m = 0.0;
    EXPECT_FALSE(has(check_rehearsal(clean, c, rules), rule::kJointLimit));
}

TEST(CheckRules, StabilitySettleAndStops) {
    const RoverModel m = builtin_mer();
    const CheckRules rules = default_rules(m);
    CheckContext c{&m, nullptr, nullptr, std::nullopt};
    const Rehearsal clean = made(50, [](int, Sample&) {});
    EXPECT_TRUE(check_rehearsal(clean, c, rules).empty());
    const Rehearsal unstable = made(50, [](int i, Sample& s) {
        if (i == 30) s.flags |= kFlagUnstable;
    });
    EXPECT_TRUE(has(check_rehearsal(unstable, c, rules), rule::kStability));
    const Rehearsal unsolved = made(50, [](int i, Sample& s) {
        if (i == 30) s.flags |= kFlagNotConverged;
    });
    const auto v = check_rehearsal(unsolved, c, rules);
    ASSERT_TRUE(has(v, rule::kSettle));
    EXPECT_EQ(v.front().sample, 30u);
    Rehearsal blocked = made(50, [](int, Sample&) {});
    blocked.completed = false;
    blocked.events.push_back({Event::Kind::Stop, 0, 50, "blocked", "wheel lf is blocked at {at}", Vec3(0.5, 0, 0)});
    const auto b = check_rehearsal(blocked, c, rules);
    ASSERT_TRUE(has(b, rule::kStopped));
    EXPECT_EQ(b.front().zone, "blocked");
}

TEST(CheckRules, ClearanceBelowItsMargin) {
    Sample probe;
    if (!set_clearance(probe, 0.1)) GTEST_SKIP() << "the rehearsal does not measure chassis clearance yet (issue 10)";
    const Rehearsal r = made(50, [](int i, Sample& s) { set_clearance(s, i == 25 ? 0.08 : 0.3); });
    const RoverModel m = builtin_mer();
    CheckRules rules = default_rules(m);
    CheckContext c{&m, nullptr, nullptr, std::nullopt};
    rules.min_clearance_m = 0.079;
    EXPECT_FALSE(has(check_rehearsal(r, c, rules), rule::kClearance));
    rules.min_clearance_m = 0.081;
    EXPECT_TRUE(has(check_rehearsal(r, c, rules), rule::kClearance));
    EXPECT_NEAR(command_table(r)[0].min_clearance_m, 0.08, 1e-12);

    // A dip that goes on after the margin is broken: one violation, where it
    // starts, whose value is the worst the command reaches (check.md) and
    // whose message gives both; exactly at the margin is not below it.
    const Rehearsal dip = made(50, [](int i, Sample& s) {
        set_clearance(s, i < 20 ? 0.3 : i <= 30 ? 0.3 - 0.04 * (i - 20) : 0.3);  // 0.3 down to -0.1 at sample 30
    });
    rules.min_clearance_m = 0.1;
    const auto v = check_rehearsal(dip, c, rules);
    ASSERT_EQ(std::count_if(v.begin(), v.end(), [](const RuleViolation& x) { return x.code == rule::kClearance; }), 1);
    const RuleViolation& first = *std::find_if(v.begin(), v.end(), [](const RuleViolation& x) { return x.code == rule::kClearance; });
    EXPECT_EQ(first.sample, 26u) << "0.3 - 0.04 * 6 = 0.06 is the first below 0.1 (0.10 at 25 is not)";
    EXPECT_NEAR(first.value, -0.1, 1e-9);
    EXPECT_NE(first.message.find("down to -0.100 m"), std::string::npos) << first.message;
    EXPECT_NE(first.message.find("enters the ground by up to 0.100 m"), std::string::npos) << first.message;
}

TEST(CheckRules, CommandLimitsJustInsideAndBeyond) {
    const RoverModel m = builtin_mer();  // 0.0375 m/s, 2.1 deg/s
    CommandLimits l;
    l.max_arc_m = 3.0;
    l.min_radius_m = 2.0;
    l.max_turn_deg = 90.0;
    l.max_total_distance_m = 5.0;
    auto codes = [&](const std::vector<Command>& c) {
        std::vector<std::string> out;
        for (const RuleViolation& v : check_command_limits(c, l, m, 0.0)) out.push_back(v.code);
        return out;
    };
    EXPECT_TRUE(codes({arc_command(3.0, 2.0), turn_command(90, false), arc_command(-2.0)}).empty());
    EXPECT_EQ(codes({arc_command(3.01)}), std::vector<std::string>{rule::kArcLength});
    EXPECT_EQ(codes({arc_command(1.0, -1.99)}), std::vector<std::string>{rule::kArcRadius});
    EXPECT_EQ(codes({turn_command(-90.5, false)}), std::vector<std::string>{rule::kTurnAngle});
    // An absolute turn is measured by the change it asks for: 0 -> 135 deg.
    EXPECT_EQ(codes({turn_command(135, true)}), std::vector<std::string>{rule::kTurnAngle});
    EXPECT_TRUE(codes({turn_command(80, true)}).empty());
    l.max_drive_time_s = 2.5 / m.drive_speed_mps * 2 + 0.01;
    EXPECT_TRUE(codes({arc_command(2.5), arc_command(2.5)}).empty());
    std::vector<std::string> over = codes({arc_command(2.5), arc_command(2.51)});
    EXPECT_NE(std::find(over.begin(), over.end(), rule::kTotalDistance), over.end());
    EXPECT_NE(std::find(over.begin(), over.end(), rule::kDriveTime), over.end());
    // Drive time alone: 90 deg of turning at the rover's turn rate.
    const double turn_s = deg_to_rad(90.0) / m.turn_rate_radps;
    l = CommandLimits{};
    l.max_drive_time_s = turn_s + 0.01;
    EXPECT_TRUE(codes({turn_command(90, false)}).empty());
    l.max_drive_time_s = turn_s - 0.01;
    EXPECT_EQ(codes({turn_command(90, false)}), std::vector<std::string>{rule::kDriveTime});
}

TEST(CheckRules, CommandTableHoldsEachCommand) {
    Drive d;
    RehearsalOptions o;
    o.step_m = 0.02;
    const Rehearsal r = rehearse(d.rover, flat(), {arc_command(2.0), turn_command(90, false), arc_command(1.0)}, {0, 0, 0}, o);
    const std::vector<CommandRow> rows = command_table(r);
    ASSERT_EQ(rows.size(), 3u);
    EXPECT_NEAR(rows[0].end.pose.x_m, 2.0, 1e-9);
    EXPECT_NEAR(rows[0].duration_s, 2.0 / d.rover.drive_speed_mps, 1e-9);
    EXPECT_NEAR(rows[1].duration_s, 90.0 / rad_to_deg(d.rover.turn_rate_radps), 1e-9);
    EXPECT_NEAR(rows[2].end.pose.y_m, 1.0, 1e-9);
    EXPECT_NEAR(rows[2].distance_m, 1.0, 1e-9);
    EXPECT_NEAR(rows[0].max_tilt_deg, 0.0, 1e-6);
    EXPECT_TRUE(rows[2].completed);
}

// ---- the rules file -------------------------------------------------------------

TEST(RulesFile, OverridesTheDefaultsAndRoundTrips) {
    const RoverModel m = builtin_mer();
    const auto r = load_rules_text(R"({"tilt": {"max_deg": 20}, "keepout": {"reference": "footprint", "margin_m": 0.3,
        "zones": {"dune": {"margin_m": 1}}}, "lift_off": {"max_distance_m": 0.2},
        "commands": {"max_arc_m": 10, "min_radius_m": 1.5, "max_drive_time_s": null},
        "dispersion": {"seed": 7, "max_probability": 0.01, "params": {"odometry_scale.scale": {"min": 0.9, "max": 1.1}},
                       "start": {"x_std_m": 0.1}}})",
                                  "r.json", m);
    ASSERT_TRUE(r.ok()) << (r.errors.empty() ? "" : format(r.errors[0]));
    EXPECT_EQ(r.value->check.max_tilt_deg, 20.0);
    EXPECT_EQ(r.value->check.keepout_reference, ZoneReference::Footprint);
    EXPECT_EQ(zone_margin_m(r.value->check, "dune"), 1.0);
    EXPECT_EQ(zone_margin_m(r.value->check, "other"), 0.3);
    EXPECT_EQ(r.value->commands.max_arc_m, 10.0);
    EXPECT_EQ(*r.value->dispersion.seed, 7u);
    ASSERT_EQ(r.value->dispersion.params.size(), 1u);
    EXPECT_TRUE(r.value->dispersion.params[0].range);
    // What rules_to_json writes reads back to the same rules.
    const Json j = rules_to_json(*r.value);
    const auto again = rules_from_json(j, "again.json", m);
    ASSERT_TRUE(again.ok()) << format(again.errors[0]);
    EXPECT_EQ(rules_to_json(*again.value), j);
}

TEST(RulesFile, BadInputNamesTheFieldAndSuggests) {
    const RoverModel m = builtin_mer();
    struct Case {
        std::string text, where, words;
    };
    const std::vector<Case> cases = {
        {R"({"tilt": {"max_dg": 20}})", "/tilt/max_dg", "did you mean \"max_deg\""},
        {R"({"tlit": {"max_deg": 20}})", "/tlit", "did you mean \"tilt\""},
        {R"({"lift_off": {"max_distance_m": -1}})", "/lift_off/max_distance_m", "must not be negative"},
        {R"({"tilt": {"max_deg": "NaN"}})", "/tilt/max_deg", "expected a number"},
        {R"({"clearance": {"min_m": 1e999}})", "", "finite"},
        {R"({"tilt": {"max_deg": NaN}})", "", "1:"},
        {R"({"keepout": {"reference": "wheels"}})", "/keepout/reference", "footprint"},
        {R"({"dispersion": {"params": {"a.b": {"min": 2, "max": 1}}}})", "/dispersion/params/a.b", "above max"},
        {R"({"dispersion": {"params": {"a.b": {"std": 0.1, "min": 0}}}})", "/dispersion/params/a.b", "not both"},
        {R"({"dispersion": {"max_probability": 1.5}})", "/dispersion/max_probability", "at most 1"},
        {R"({"keepout": {"zones": {"dune": {}}}})", "/keepout/zones/dune/margin_m", "missing"},
        {R"([1, 2])", "/", "JSON object"},
    };
    for (const Case& c : cases) {
        const auto r = load_rules_text(c.text, "rules.json", m);
        ASSERT_FALSE(r.ok()) << c.text;
        ASSERT_FALSE(r.errors.empty()) << c.text;
        const std::string msg = format(r.errors[0]);
        EXPECT_NE(msg.find("rules.json"), std::string::npos) << msg;
        if (!c.where.empty()) {
            EXPECT_EQ(r.errors[0].where, c.where) << msg;
        }
        EXPECT_NE(msg.find(c.words), std::string::npos) << c.text << " -> " << msg;
    }
}

// A report written over a folder of the same name says so (it once said
// "cannot write the file: Success": the error code was overwritten by the
// clean-up before its message was read), and leaves no temporary file.
TEST(WriteFileAtomic, AFolderInTheWayIsNamed) {
    const auto dir = std::filesystem::temp_directory_path() / ("traverse-atomic-" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir / "report.json");
    const std::string err = traverse::write_file_atomic((dir / "report.json").string(), "{}");
    EXPECT_NE(err.find("report.json"), std::string::npos) << err;
    EXPECT_NE(err.find("a folder of that name is in the way"), std::string::npos) << err;
    EXPECT_EQ(err.find("Success"), std::string::npos) << err;
    int left = 0;
    for (const auto& e : std::filesystem::directory_iterator(dir)) left += e.path().filename() != "report.json";
    EXPECT_EQ(left, 0) << "the temporary file is removed";
    std::filesystem::remove_all(dir);
}
