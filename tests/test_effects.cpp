// Effects obey their physics: nothing happens on level ground that should not,
// a slope acts the same whatever the heading, each effect pushes the rover the
// way its mechanism says, parameters are cheap to change, and bad model files
// are rejected with a located sentence.
#include "assets/model_io.hpp"
#include "assets/rover_io.hpp"
#include "sim/effects.hpp"
#include "sim/synthetic_terrain.hpp"
#include "tests/scenes.hpp"

#include <gtest/gtest.h>

#include <limits>

using namespace traverse;
using test_scenes::flat;

namespace {

Command arc(double length, double radius = std::numeric_limits<double>::infinity()) { return arc_command(length, radius); }
Command turn_by(double deg) { return turn_command(deg, false); }

// A plane of `slope_deg` rising towards compass heading `uphill_deg`.
const Terrain& slope(double slope_deg, double uphill_deg) {
    static std::map<std::pair<double, double>, Terrain> cache;
    auto key = std::make_pair(slope_deg, uphill_deg);
    auto it = cache.find(key);
    if (it == cache.end())
        it = cache.emplace(key, build_or_die(tilted_plane(deg_to_rad(slope_deg), deg_to_rad(uphill_deg), 10.0, 0.5)))
                 .first;
    return it->second;
}

std::shared_ptr<EffectsModel> model(const std::string& json) {
    Loaded<LoadedModel> m = load_model_text(json, "model.json");
    EXPECT_TRUE(m.ok()) << (m.errors.empty() ? std::string("?") : format(m.errors[0]));
    return m.ok() ? m.value->model : nullptr;
}

std::string effect(const std::string& body) { return R"({"effects": [)" + body + "]}"; }

RoverState drive(const Terrain& t, const std::vector<Command>& cmds, Pose2 start, const EffectsModel* fx) {
    RehearsalOptions o;
    o.effects = fx;
    const Rehearsal r = rehearse(builtin_mer(), t, cmds, start, o);
    EXPECT_TRUE(r.completed);
    return r.samples.back().state;
}

Vec2 xy(const RoverState& s) { return {s.pose.x_m, s.pose.y_m}; }

std::vector<std::string> errors_of(const std::string& json) {
    Loaded<LoadedModel> m = load_model_text(json, "model.json");
    EXPECT_FALSE(m.ok()) << json;
    std::vector<std::string> out;
    for (const Diagnostic& d : m.errors) out.push_back(format(d));
    return out;
}

bool any_contains(const std::vector<std::string>& v, const std::string& s) {
    for (const std::string& x : v)
        if (x.find(s) != std::string::npos) return true;
    return false;
}

}  // namespace

TEST(Effects, LevelGroundChangesNothingThatNeedsASlope) {
    // Every slope-driven effect, with large parameters, on level ground.
    const std::vector<std::string> models = {
        effect(R"({"effect": "wheel_slip", "params": {"alpha": 1.0}})"),
        effect(R"({"effect": "downslope_slide", "params": {"beta": 1.0},
                   "table": {"tilt_deg": [0, 30], "slip": [0.5, 0.9]}})"),
        effect(R"({"effect": "yaw_drift", "params": {"k": 5.0}})"),
        effect(R"({"effect": "material_slip", "params": {"sand": 0.9}})"),  // no sand here
        effect(R"({"effect": "turn_slip", "params": {"fraction": 0.0, "per_deg": 0.05}})"),
        effect(R"({"effect": "custom", "name": "c", "target": "lateral_rate", "formula": "k * tilt + slope_across",
                   "params": {"k": 3.0}})"),
    };
    const std::vector<Command> cmds = {arc(2.0), arc(1.5, 3.0), turn_by(60), arc(-1.0)};
    const Pose2 start{0.5, -1.0, deg_to_rad(20)};
    const RoverState rigid = drive(flat(), cmds, start, nullptr);
    for (const std::string& j : models) {
        auto fx = model(j);
        ASSERT_TRUE(fx);
        const RoverState s = drive(flat(), cmds, start, fx.get());
        EXPECT_NEAR(s.pose.x_m, rigid.pose.x_m, 1e-9) << j;
        EXPECT_NEAR(s.pose.y_m, rigid.pose.y_m, 1e-9) << j;
        EXPECT_NEAR(wrap_angle_rad(s.pose.yaw_rad - rigid.pose.yaw_rad), 0.0, 1e-9) << j;
    }
    // A turn-only effect leaves ARCs alone; a drive-only effect leaves TURNs alone.
    auto ts = model(effect(R"({"effect": "turn_slip", "params": {"fraction": 0.3}})"));
    EXPECT_NEAR((xy(drive(flat(), {arc(2.0, 4.0)}, start, ts.get())) - xy(drive(flat(), {arc(2.0, 4.0)}, start, nullptr))).norm(), 0, 1e-12);
    auto od = model(effect(R"({"effect": "odometry_scale", "params": {"scale": 0.5}})"));
    EXPECT_NEAR(drive(flat(), {turn_by(70)}, start, od.get()).pose.yaw_rad, drive(flat(), {turn_by(70)}, start, nullptr).pose.yaw_rad, 1e-12);
}

TEST(Effects, SlipTableAtZeroDegreesGivesItsZeroDegreeValue) {
    // Level-ground slip of 5 %: a 2 m drive covers 1.9 m, straight.
    auto fx = model(effect(R"({"effect": "wheel_slip", "params": {"alpha": 1.0},
                               "table": {"tilt_deg": [0, 10, 30], "slip": [0.05, 0.2, 0.4]}})"));
    const RoverState s = drive(flat(), {arc(2.0)}, {0, 0, 0}, fx.get());
    EXPECT_NEAR(s.pose.x_m, 1.9, 1e-6);
    EXPECT_NEAR(s.pose.y_m, 0.0, 1e-9);
    EXPECT_NEAR(s.pose.yaw_rad, 0.0, 1e-9);
    SlipTable t = SlipTable::paper_default();
    EXPECT_DOUBLE_EQ(t.at(0), 0.0);
    EXPECT_NEAR(t.at(14), 0.14, 1e-12);  // "about 1 % slip per degree on 10-20 degrees"
    EXPECT_NEAR(t.at(20) - t.at(10), 0.10, 1e-12);
    EXPECT_DOUBLE_EQ(t.at(45), t.at(30));  // clamped past the table
}

TEST(Effects, SameSlopeAtAnyHeadingGivesTheSameSlideRelativeToTheSlope) {
    auto fx = model(effect(R"({"effect": "wheel_slip", "params": {"alpha": 0.3}},
                              {"effect": "downslope_slide", "params": {"beta": 0.8}},
                              {"effect": "yaw_drift", "params": {"k": 0.1}})"));
    for (double rel : {0.0, 90.0, 135.0}) {  // heading relative to uphill
        Vec2 first(0, 0);
        double first_dyaw = 0;
        for (double u : {0.0, 90.0, 180.0, 270.0}) {
            const Terrain& t = slope(15.0, u);
            const Pose2 start{0, 0, deg_to_rad(u + rel)};
            const std::vector<Command> cmds = {arc(2.5), turn_by(30)};
            const RoverState a = drive(t, cmds, start, fx.get());
            const RoverState b = drive(t, cmds, start, nullptr);
            // The slip displacement in the slope's own frame (x uphill).
            const Vec2 d = xy(a) - xy(b);
            const double c = std::cos(deg_to_rad(u)), s = std::sin(deg_to_rad(u));
            const Vec2 rel_d(c * d.x() + s * d.y(), -s * d.x() + c * d.y());
            const double dyaw = wrap_angle_rad(a.pose.yaw_rad - b.pose.yaw_rad);
            if (u == 0.0) {
                first = rel_d;
                first_dyaw = dyaw;
                EXPECT_GT(d.norm(), 0.1);
            } else {
                EXPECT_NEAR((rel_d - first).norm(), 0.0, 2e-3) << "rel " << rel << " uphill " << u;
                EXPECT_NEAR(dyaw, first_dyaw, 1e-3) << "rel " << rel << " uphill " << u;
            }
        }
    }
}

TEST(Effects, SlideGoesDownSlopeBySlipTableTimesBeta) {
    auto fx = model(effect(R"({"effect": "downslope_slide", "params": {"beta": 0.8}})"));
    const Terrain& t = slope(15.0, 90.0);  // rises to the north
    for (double heading : {0.0, 180.0, 90.0, -90.0, 45.0}) {
        const Pose2 start{0, 0, deg_to_rad(heading)};
        const RoverState a = drive(t, {arc(3.0)}, start, fx.get());
        const RoverState b = drive(t, {arc(3.0)}, start, nullptr);
        const Vec3 d = p_site_rover(a) - p_site_rover(b);
        const Vec3 down_in_plane = Vec3(0, -std::cos(deg_to_rad(15)), -std::sin(deg_to_rad(15)));
        EXPECT_GT(d.normalized().dot(down_in_plane), 0.999) << heading;
        // 0.8 * S(15 deg) = 12 % of the 3 m driven, measured in the slope's plane.
        EXPECT_NEAR(d.norm(), 0.8 * 0.15 * 3.0, 0.01) << heading;
    }
}

TEST(Effects, UphillSlipShortensTheDriveAndDownhillLengthensIt) {
    auto fx = model(effect(R"({"effect": "wheel_slip", "params": {"alpha": 1.0}})"));
    const Terrain& t = slope(15.0, 0.0);  // rises to the east
    const double up = drive(t, {arc(3.0)}, {0, 0, 0}, fx.get()).pose.x_m;
    const double up0 = drive(t, {arc(3.0)}, {0, 0, 0}, nullptr).pose.x_m;
    EXPECT_NEAR(up / up0, 1.0 - 0.15, 0.01);
    const double down = drive(t, {arc(3.0)}, {0, 0, kPi}, fx.get()).pose.x_m;
    const double down0 = drive(t, {arc(3.0)}, {0, 0, kPi}, nullptr).pose.x_m;
    EXPECT_NEAR(down / down0, 1.0 + 0.15, 0.01);
    // Reversing uphill also falls short: the slope is along the travel, not the heading.
    const double rev = drive(t, {arc(-3.0)}, {0, 0, kPi}, fx.get()).pose.x_m;
    const double rev0 = drive(t, {arc(-3.0)}, {0, 0, kPi}, nullptr).pose.x_m;
    EXPECT_LT(rev, rev0 - 0.3);
}

TEST(Effects, UnequalWheelSlipTurnsTheRover) {
    // Left wheels achieve 10 % more: like a faster left track, the rover turns right (CW).
    auto fx = model(effect(R"({"effect": "wheel_slip", "params": {"alpha": 0.0, "s_lf": 0.1, "s_lm": 0.1, "s_lr": 0.1}})"));
    const RoverState s = drive(flat(), {arc(2.0)}, {0, 0, 0}, fx.get());
    EXPECT_LT(s.pose.yaw_rad, -0.05);
}

TEST(Effects, YawDriftTurnsTowardsDownSlopeForPositiveK) {
    const Terrain& t = slope(15.0, 90.0);  // rises to the north; driving east, down-slope is to the right
    for (double k : {0.2, -0.2}) {
        auto fx = model(effect(R"({"effect": "yaw_drift", "params": {"k": )" + std::to_string(k) + "}}"));
        const RoverState s = drive(t, {arc(2.0)}, {0, 0, 0}, fx.get());
        // Towards down-slope (right, clockwise) = negative yaw for k > 0.
        EXPECT_NEAR(s.pose.yaw_rad, -deg_to_rad(k * 15.0 * 2.0), deg_to_rad(0.3)) << k;
    }
    // Driving west, down-slope is to the left: a positive k turns CCW.
    auto fx = model(effect(R"({"effect": "yaw_drift", "params": {"k": 0.2}})"));
    const RoverState s = drive(t, {arc(2.0)}, {0, 0, kPi}, fx.get());
    EXPECT_GT(wrap_angle_rad(s.pose.yaw_rad - kPi), deg_to_rad(5.0));
}

TEST(Effects, MaterialSlipActsOnlyInsideItsPolygon) {
    Terrain t = build_or_die(tilted_plane(0.0, 0.0, 12.0, 0.5));
    Zone sand;
    sand.name = "sand";
    sand.parts.push_back({{Vec2(1, -2), Vec2(3, -2), Vec2(3, 2), Vec2(1, 2)}, {}});
    update_bounds(sand);
    t.materials.zones.push_back(sand);
    auto fx = model(effect(R"({"effect": "material_slip", "params": {"sand": 0.5, "bedrock": 0.1}})"));
    for (bool bound : {false, true}) {
        if (bound) fx->bind(t.materials);
        // Outside: untouched.
        EXPECT_NEAR(drive(t, {arc(3.0)}, {-2, 5, 0}, fx.get()).pose.x_m, 1.0, 1e-9);
        // 2 m to the sand, then the other 3 m of wheel travel cover 1.5 m of sand.
        const double x = drive(t, {arc(5.0)}, {-1, 0, 0}, fx.get()).pose.x_m;
        EXPECT_NEAR(x, -1 + 2 + 1.5, 0.02) << bound;
    }
}

TEST(Effects, TurnSlipUnderRotatesForPositiveFraction) {
    auto fx = model(effect(R"({"effect": "turn_slip", "params": {"fraction": 0.1}})"));
    EXPECT_NEAR(rad_to_deg(drive(flat(), {turn_by(90)}, {0, 0, 0}, fx.get()).pose.yaw_rad), 81.0, 1e-6);
    auto over = model(effect(R"({"effect": "turn_slip", "params": {"fraction": -0.1}})"));
    EXPECT_NEAR(rad_to_deg(drive(flat(), {turn_by(-90)}, {0, 0, 0}, over.get()).pose.yaw_rad), -99.0, 1e-6);
}

// The spec makes an absolute TURN a target heading: slip changes how long it
// takes, not where it ends. Both ways round, under- and over-rotating.
TEST(Effects, AnAbsoluteTurnEndsAtItsHeadingWhateverTheTurnSlip) {
    for (double fraction : {0.3, 0.1, -0.1, -0.6}) {
        auto fx = model(effect(R"({"effect": "turn_slip", "params": {"fraction": )" + std::to_string(fraction) + "}}"));
        RehearsalOptions o;
        o.effects = fx.get();
        for (double target : {90.0, -135.0, 179.0}) {
            const Rehearsal r = rehearse(builtin_mer(), flat(), {turn_command(target, true)}, {0, 0, 0}, o);
            ASSERT_TRUE(r.completed) << fraction << " " << target;
            EXPECT_NEAR(rad_to_deg(wrap_angle_rad(r.samples.back().state.pose.yaw_rad - deg_to_rad(target))), 0.0, 1e-4)
                << "fraction " << fraction << ", target " << target;
            EXPECT_DOUBLE_EQ(r.samples.back().progress, 1.0);
            for (size_t k = 1; k < r.samples.size(); ++k) EXPECT_GE(r.samples[k].progress, r.samples[k - 1].progress);
            // Under-rotating costs time: the wheels turn 1 / (1 - fraction) as far.
            const double no_slip_s = std::abs(target) / rad_to_deg(builtin_mer().turn_rate_radps);
            if (fraction > 0) { EXPECT_NEAR(r.samples.back().time_s, no_slip_s / (1.0 - fraction), 0.02 * no_slip_s); }
        }
    }
}

TEST(Effects, AnAbsoluteTurnThatCannotGetThereStopsWithAClearEvent) {
    auto fx = model(effect(R"({"effect": "turn_slip", "params": {"fraction": 1.0}})"));
    RehearsalOptions o;
    o.effects = fx.get();
    const Rehearsal r = rehearse(builtin_mer(), flat(), {turn_command(90, true)}, {0, 0, 0}, o);
    EXPECT_FALSE(r.completed);
    ASSERT_FALSE(r.events.empty());
    EXPECT_EQ(r.events.back().code, "turn_not_converged");
}

TEST(Effects, OdometryScaleScalesTheDistanceCovered) {
    auto fx = model(effect(R"({"effect": "odometry_scale", "params": {"scale": 0.9}})"));
    EXPECT_NEAR(drive(flat(), {arc(2.0)}, {0, 0, 0}, fx.get()).pose.x_m, 1.8, 1e-9);
    // An arc keeps its radius: the heading change scales with the distance.
    EXPECT_NEAR(drive(flat(), {arc(2.0, 4.0)}, {0, 0, 0}, fx.get()).pose.yaw_rad, 0.9 * 0.5, 1e-9);
}

TEST(Effects, CustomFormulasActOnTheirTarget) {
    auto along = model(effect(R"({"effect": "custom", "name": "short", "target": "along_rate",
                                  "formula": "-k * is_arc", "params": {"k": 0.1}})"));
    EXPECT_NEAR(drive(flat(), {arc(2.0)}, {0, 0, 0}, along.get()).pose.x_m, 1.8, 1e-9);
    EXPECT_NEAR(drive(flat(), {arc(-2.0)}, {0, 0, 0}, along.get()).pose.x_m, -1.8, 1e-9);
    auto lat = model(effect(R"({"effect": "custom", "name": "crab", "target": "lateral_rate", "formula": "0.05"})"));
    EXPECT_NEAR(drive(flat(), {arc(2.0)}, {0, 0, 0}, lat.get()).pose.y_m, 0.1, 1e-9);
    auto yaw = model(effect(R"({"effect": "custom", "name": "scrub", "target": "yaw_rate",
                                "formula": "k * curvature", "params": {"k": -0.5}})"));
    EXPECT_NEAR(drive(flat(), {arc(2.0, 4.0)}, {0, 0, 0}, yaw.get()).pose.yaw_rad, 0.5 * (1 - 0.5), 1e-9);
    auto tf = model(effect(R"({"effect": "custom", "name": "t", "target": "turn_fraction", "formula": "-0.2"})"));
    EXPECT_NEAR(rad_to_deg(drive(flat(), {turn_by(50)}, {0, 0, 0}, tf.get()).pose.yaw_rad), 40.0, 1e-6);
    // Side-slope variables: slide to the left when the left is down.
    const Terrain& t = slope(10.0, 90.0);  // driving west, down-slope (south) is to the left
    auto side = model(effect(R"({"effect": "custom", "name": "side", "target": "lateral_rate",
                                 "formula": "-k * slope_across / 10 + 0 * downslope_dir", "params": {"k": 0.1}})"));
    const RoverState s = drive(t, {arc(2.0)}, {0, 0, kPi}, side.get());
    EXPECT_NEAR(s.pose.y_m, -0.1 * 2.0, 0.01);
}

TEST(Effects, CustomMaterialIndicators) {
    Terrain t = build_or_die(tilted_plane(0.0, 0.0, 12.0, 0.5));
    Zone sand;
    sand.name = "sand";
    sand.parts.push_back({{Vec2(1, -2), Vec2(3, -2), Vec2(3, 2), Vec2(1, 2)}, {}});
    update_bounds(sand);
    t.materials.zones.push_back(sand);
    auto fx = model(effect(R"({"effect": "custom", "name": "sink", "target": "along_rate",
                               "formula": "-k * mat_sand", "params": {"k": 0.5}})"));
    for (bool bound : {false, true}) {
        if (bound) fx->bind(t.materials);
        EXPECT_NEAR(drive(t, {arc(5.0)}, {-1, 0, 0}, fx.get()).pose.x_m, 2.5, 0.02) << bound;
    }
}

TEST(Effects, ParametersChangeWithoutRebuilding) {
    auto fx = model(effect(R"({"effect": "odometry_scale"},
                              {"effect": "custom", "name": "c", "target": "along_rate", "formula": "k", "params": {"k": 0.0}})"));
    ASSERT_EQ(fx->param_names(), (std::vector<std::string>{"odometry_scale.scale", "c.k"}));
    EXPECT_NEAR(drive(flat(), {arc(2.0)}, {0, 0, 0}, fx.get()).pose.x_m, 2.0, 1e-9);
    const std::vector<double> p = {0.5, 0.25};
    fx->set_params(p);
    EXPECT_NEAR(drive(flat(), {arc(2.0)}, {0, 0, 0}, fx.get()).pose.x_m, 1.0 + 0.5, 1e-9);
    fx->set_param(size_t(fx->param_index("c.k")), 0.0);
    EXPECT_NEAR(drive(flat(), {arc(2.0)}, {0, 0, 0}, fx.get()).pose.x_m, 1.0, 1e-9);
    // The written-back spec carries the current values.
    const Json j = model_to_json(fx->spec());
    EXPECT_DOUBLE_EQ(j["effects"][0]["params"]["scale"].get<double>(), 0.5);
    EXPECT_DOUBLE_EQ(j["effects"][1]["params"]["k"].get<double>(), 0.0);
}

TEST(Effects, ModelFilesRoundTripWithStdAndFit) {
    const std::string text = effect(R"({"effect": "wheel_slip", "params": {"alpha": 0.23}, "std": {"alpha": 0.02},
                                        "table": {"tilt_deg": [0, 30], "slip": [0, 0.3]}},
                                       {"effect": "custom", "name": "scrub", "target": "yaw_rate",
                                        "formula": "k * curvature", "params": {"k": 0.1}})");
    Loaded<LoadedModel> a = load_model_text(text, "a.json");
    ASSERT_TRUE(a.ok());
    Json fit = {{"rms_position_m_before", 0.5}, {"rms_position_m_after", 0.1}};
    const Json j = model_to_json(a.value->model->spec(), &a.value->file.std, &fit);
    Loaded<LoadedModel> b = load_model_text(j.dump(2), "b.json");
    ASSERT_TRUE(b.ok());
    EXPECT_EQ(b.value->model->param_names(), a.value->model->param_names());
    for (size_t i = 0; i < a.value->model->params().size(); ++i)
        EXPECT_DOUBLE_EQ(b.value->model->params()[i], a.value->model->params()[i]);
    EXPECT_DOUBLE_EQ(b.value->file.std[0][0].second, 0.02);
    EXPECT_DOUBLE_EQ(b.value->file.fit["rms_position_m_after"].get<double>(), 0.1);
    EXPECT_EQ(b.value->file.spec.effects[0].table.slip.back(), 0.3);
}

TEST(Effects, BadModelFilesGiveClearErrors) {
    EXPECT_TRUE(any_contains(errors_of(effect(R"({"effect": "wheelslip"})")),
                             "/effects/0/effect: unknown effect 'wheelslip'; the catalogue is: wheel_slip, downslope_slide"));
    EXPECT_TRUE(any_contains(errors_of(effect(R"({"effect": "wheel_slip", "params": {"alfa": 0.2}})")),
                             "/effects/0/params/alfa: unknown parameter 'alfa' for wheel_slip; its parameters are: alpha"));
    EXPECT_TRUE(any_contains(errors_of(effect(R"({"effect": "downslope_slide", "params": {"beta": 3}})")),
                             "outside [0.000000, 1.000000]"));
    EXPECT_TRUE(any_contains(errors_of(effect(R"({"effect": "downslope_slide", "params": {"beta": "high"}})")),
                             "/effects/0/params/beta: expected a number, found string"));
    EXPECT_TRUE(any_contains(errors_of(effect(R"({"effect": "downslope_slide", "params": {"beta": 1e999}})")),
                             "number overflow"));
    // A custom effect needs a name, and two may not share one (their parameters would clash).
    EXPECT_TRUE(any_contains(
        errors_of(effect(R"({"effect": "custom", "target": "yaw_rate", "formula": "k", "params": {"k": 0}})")),
        "missing required field \"name\""));
    EXPECT_TRUE(any_contains(
        errors_of(effect(R"({"effect": "custom", "name": "a", "target": "yaw_rate", "formula": "k", "params": {"k": 0}},)"
                         R"({"effect": "custom", "name": "a", "target": "along_rate", "formula": "k", "params": {"k": 0}})")),
        "both named"));
    EXPECT_TRUE(any_contains(errors_of(effect(R"({"effect": "custom", "name": "c", "target": "speed", "formula": "1"})")),
                             "/effects/0/target: unknown target 'speed'; targets are: along_rate"));
    EXPECT_TRUE(any_contains(errors_of(effect(R"({"effect": "custom", "name": "c", "target": "yaw_rate"})")),
                             "/effects/0/formula: missing required field"));
    // A parameter the formula uses but the file does not give.
    EXPECT_TRUE(any_contains(errors_of(effect(R"({"effect": "custom", "name": "c", "target": "yaw_rate", "formula": "k * curvature"})")),
                             "unknown name 'k' in the formula"));
    // A syntax error points into the file.
    const std::string bad = "{\"effects\": [\n  {\"effect\": \"custom\", \"name\": \"c\", \"target\": \"yaw_rate\",\n"
                            "   \"formula\": \"k * (curvature + \", \"params\": {\"k\": 1}}]}";
    const auto e = errors_of(bad);
    ASSERT_FALSE(e.empty());
    EXPECT_NE(e[0].find("model.json:3:"), std::string::npos) << e[0];
    EXPECT_NE(e[0].find("/effects/0/formula"), std::string::npos) << e[0];
    EXPECT_NE(e[0].find("of the formula \"k * (curvature + \""), std::string::npos) << e[0];
    EXPECT_TRUE(any_contains(errors_of(effect(R"({"effect": "custom", "name": "c", "target": "yaw_rate", "formula": "1, 2"})")),
                             "one value"));
    EXPECT_TRUE(any_contains(errors_of(effect(R"({"effect": "material_slip", "params": {"sand": 1.5}})")), "within [-1, 1]"));
    EXPECT_TRUE(any_contains(errors_of(effect(R"({"effect": "wheel_slip", "table": {"tilt_deg": [0, 10], "slip": [0]}})")),
                             "/effects/0/table: a slip table needs equally long"));
    EXPECT_TRUE(any_contains(errors_of(R"({"effect": []})"), "/effects: missing required field"));
    EXPECT_TRUE(any_contains(errors_of(R"({"effects": [1]})"), "/effects/0: expected an effect object"));
    EXPECT_TRUE(any_contains(errors_of("{\"effects\": [\n oops]}"), "model.json:2:"));
    // A negative standard deviation is refused when the model is read (rehearse reads it too, not only check).
    EXPECT_TRUE(any_contains(errors_of(effect(R"({"effect": "downslope_slide", "params": {"beta": 0.5}, "std": {"beta": -1}})")),
                             "/effects/0/std/beta: a standard deviation must not be negative"));
    // The same catalogue effect twice is legal (both apply) but rarely meant.
    const Loaded<LoadedModel> twice = load_model_text(
        effect(R"({"effect": "wheel_slip", "params": {"alpha": 0.1}}, {"effect": "wheel_slip", "params": {"alpha": 0.2}})"),
        "model.json");
    ASSERT_TRUE(twice.ok());
    ASSERT_EQ(twice.warnings.size(), 1u);
    EXPECT_NE(twice.warnings[0].message.find("wheel_slip is listed twice (effects 0 and 1)"), std::string::npos);
}

TEST(Effects, BundledModelsLoad) {
    for (const char* f : {"paper-mer.json", "testbed-ramp.json", "all-effects.json"}) {
        Loaded<LoadedModel> m = load_model(std::string(TRAVERSE_ASSETS_DIR) + "/models/" + f);
        EXPECT_TRUE(m.ok()) << f << (m.errors.empty() ? "" : format(m.errors[0]));
    }
}

TEST(Effects, ANonFiniteFormulaStopsTheRehearsalWithAMessage) {
    auto fx = model(effect(R"({"effect": "custom", "name": "bad", "target": "along_rate",
                               "formula": "distance > 1 ? sqrt(-1) : 0"})"));
    RehearsalOptions o;
    o.effects = fx.get();
    const Rehearsal r = rehearse(builtin_mer(), flat(), {arc(2.0)}, {0, 0, 0}, o);
    EXPECT_FALSE(r.completed);
    ASSERT_FALSE(r.events.empty());
    // The effects are named as the cause, before any NaN reaches the rover state.
    EXPECT_EQ(r.events.back().code, "effects");
    EXPECT_NE(r.events.back().message.find("non-finite"), std::string::npos);
    EXPECT_NE(r.events.back().message.find("custom formulas"), std::string::npos);
    for (const Sample& s : r.samples) EXPECT_TRUE(std::isfinite(s.state.pose.x_m));
    EXPECT_NEAR(r.samples.back().wheel_distance_m, 1.0, 0.03);
}

TEST(Effects, AnExplodingFormulaIsStoppedAsImplausible) {
    auto fx = model(effect(R"({"effect": "custom", "name": "big", "target": "lateral_rate", "formula": "1e300"})"));
    RehearsalOptions o;
    o.effects = fx.get();
    const Rehearsal r = rehearse(builtin_mer(), flat(), {arc(2.0)}, {0, 0, 0}, o);
    EXPECT_FALSE(r.completed);
    ASSERT_FALSE(r.events.empty());
    EXPECT_EQ(r.events.back().code, "effects");
    EXPECT_NE(r.events.back().message.find("implausible"), std::string::npos);
    EXPECT_LT(std::abs(r.samples.back().state.pose.y_m), 1.0);
}

TEST(Effects, TheOrderInTheFileDoesNotChangeTheResult) {
    const std::string a = R"({"effect": "turn_slip", "params": {"fraction": 0.5}})";
    const std::string b = R"({"effect": "wheel_slip", "params": {"alpha": 0.3}})";
    const std::string c = R"({"effect": "odometry_scale", "params": {"scale": 0.9}})";
    auto run = [](const std::string& body) {
        auto fx = model(effect(body));
        RehearsalOptions o;
        o.effects = fx.get();
        const Terrain t = build_or_die(tilted_plane(deg_to_rad(14.0), 0.5, 8.0, 0.4));
        return rehearse(builtin_mer(), t, {turn_by(60), arc(1.0, 3.0)}, {0, 0, 0}, o).samples.back().state;
    };
    const RoverState x = run(a + "," + b + "," + c), y = run(c + "," + b + "," + a);
    EXPECT_EQ(x.pose.x_m, y.pose.x_m);
    EXPECT_EQ(x.pose.y_m, y.pose.y_m);
    EXPECT_EQ(x.pose.yaw_rad, y.pose.yaw_rad);
}

namespace traverse {
namespace {

// `fit --add custom:TARGET=FORMULA` makes every name that is not a variable a
// parameter to fit: a misspelt variable, or a part of one ('slope' for
// slope_along), would be fitted as a constant that changes nothing. Refused
// with the variables it looks like; a name unlike them is a parameter.
TEST(Effects, ACustomFormulasParameterMayNotLookLikeAVariable) {
    for (const char* bad : {"custom:yaw_rate=k*slope", "custom:yaw_rate=k*curvatur", "custom:along_rate=k*downslope"}) {
        SCOPED_TRACE(bad);
        const Loaded<EffectSpec> e = effect_from_argument(bad, {});
        ASSERT_FALSE(e.ok());
        EXPECT_NE(e.errors.front().message.find("is not a variable; did you mean"), std::string::npos)
            << e.errors.front().message;
    }
    const Loaded<EffectSpec> s = effect_from_argument("custom:yaw_rate=k*slope", {});
    EXPECT_NE(s.errors.front().message.find("'slope_along'"), std::string::npos) << s.errors.front().message;
    const Loaded<EffectSpec> ok = effect_from_argument("custom:yaw_rate=k1 + gain*slope_across", {});
    ASSERT_TRUE(ok.ok());
    ASSERT_EQ(ok.value->params.size(), 2u);
    EXPECT_EQ(ok.value->params[0].first, "k1");
    EXPECT_EQ(ok.value->params[1].first, "gain");
}

}  // namespace
}  // namespace traverse
