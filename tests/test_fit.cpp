// Model versus measurement in the library (sim/compare, sim/fit,
// sim/diagnose): alignment laws, and recovery -- measurements made by the
// rehearsal itself with a known effect are fitted back to that effect. The
// independent truth generator (tools/make_truth) is exercised end to end in
// tests/test_investigation.cpp.
#include "sim/compare.hpp"
#include "sim/diagnose.hpp"
#include "sim/fit.hpp"
#include "assets/rover_io.hpp"
#include "sim/rover_model.hpp"
#include "sim/synthetic_terrain.hpp"

#include <gtest/gtest.h>

#include <random>

namespace traverse {
namespace {

ModelSpec one_effect(const std::string& effect, ParamList params) {
    ModelSpec s;
    EffectSpec e;
    e.effect = effect;
    e.params = std::move(params);
    s.effects.push_back(e);
    return s;
}

// Measured poses taken from a rehearsal every `every` samples (and at every
// command's end), with Gaussian noise.
std::vector<MeasuredPose> measure(const Rehearsal& r, int every, double sigma_m, double sigma_deg, unsigned seed) {
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> n(0.0, 1.0);
    std::vector<MeasuredPose> out;
    for (size_t i = 0; i < r.samples.size(); ++i) {
        const Sample& s = r.samples[i];
        const bool end = i + 1 == r.samples.size() || r.samples[i + 1].command != s.command;
        if (i % size_t(every) != 0 && !end) continue;
        MeasuredPose m;
        m.time_s = s.time_s;
        m.command = s.command;
        m.progress = s.progress;
        m.p_m = p_site_rover(s.state) + Vec3(n(rng), n(rng), n(rng)) * sigma_m;
        m.yaw_rad = s.state.pose.yaw_rad + deg_to_rad(sigma_deg) * n(rng);
        m.roll_rad = s.state.roll_rad;
        m.pitch_rad = s.state.pitch_rad;
        out.push_back(m);
    }
    return out;
}

Rehearsal drive_with(const RoverModel& rover, const Terrain& t, const std::vector<Command>& cmds, Pose2 start,
                     const ModelSpec* spec) {
    RehearsalOptions o;
    std::unique_ptr<EffectsModel> m;
    if (spec) {
        m = build_or_assert(*spec);
        o.effects = m.get();
    }
    return rehearse(rover, t, cmds, start, o);
}

// An 8 m straight ARC on flat ground, rehearsed once for the comparison tests
// that measure it with their own noise and glitches.
const Rehearsal& flat_straight_drive() {
    static const Terrain t = build_or_die(tilted_plane(0.0, 0.0, 20, 0.25));
    static const RoverModel rover = builtin_mer();
    static const Rehearsal r = drive_with(rover, t, {arc_command(8.0)}, {0, 0, 0}, nullptr);
    return r;
}

TEST(Compare, ModelAgainstItselfHasNoError) {
    const Terrain t = build_or_die(tilted_plane(deg_to_rad(10), deg_to_rad(90), 20, 0.25));
    const RoverModel rover = builtin_mer();
    const std::vector<Command> cmds = {arc_command(4.0), turn_command(30, false), arc_command(3.0, 5.0)};
    const Rehearsal r = drive_with(rover, t, cmds, {0, 0, 0}, nullptr);
    const Comparison c = compare(r, 3, measure(r, 10, 0.0, 0.0, 1));
    ASSERT_GT(c.rows.size(), 50u);
    EXPECT_TRUE(c.unmatched.empty());
    EXPECT_TRUE(c.outliers.empty());
    EXPECT_LT(c.overall.position_m.max, 1e-9);
    EXPECT_LT(c.overall.heading_rad.max, 1e-9);
}

TEST(Compare, ErrorsAreInTheModelHeadingFrame) {
    // A measurement shifted 1 m north of a rover heading north is 1 m along
    // track; shifted west, 1 m to the left (cross > 0).
    ModelPoint m;
    m.yaw_rad = deg_to_rad(90);
    MeasuredPose p;
    p.yaw_rad = deg_to_rad(95);
    p.p_m = Vec3(0, 1, 0.2);
    AlignedRow a = align(m, p);
    EXPECT_NEAR(a.along_m, 1.0, 1e-12);
    EXPECT_NEAR(a.cross_m, 0.0, 1e-12);
    EXPECT_NEAR(a.height_m, 0.2, 1e-12);
    EXPECT_NEAR(rad_to_deg(a.heading_rad), 5.0, 1e-9);
    p.p_m = Vec3(-1, 0, 0);
    a = align(m, p);
    EXPECT_NEAR(a.along_m, 0.0, 1e-12);
    EXPECT_NEAR(a.cross_m, 1.0, 1e-12);
}

TEST(Compare, InterpolatesBetweenSamplesAndRefusesBeyondAStop) {
    const Terrain t = build_or_die(tilted_plane(0.0, 0.0, 10, 0.25));
    const RoverModel rover = builtin_mer();
    const Rehearsal r = drive_with(rover, t, {arc_command(2.0)}, {0, 0, 0}, nullptr);
    // Half way through a straight 2 m ARC on flat ground: 1 m east.
    const std::optional<ModelPoint> half = model_at(r, 0, 0.5);
    ASSERT_TRUE(half);
    EXPECT_NEAR(half->p_m.x(), 1.0, 1e-6);
    EXPECT_NEAR(half->wheel_distance_m, 1.0, 1e-9);
    const std::optional<ModelPoint> odd = model_at(r, 0, 0.5037);
    ASSERT_TRUE(odd);
    EXPECT_NEAR(odd->p_m.x(), 2.0 * 0.5037, 1e-6);
    EXPECT_FALSE(model_at(r, 1, 0.1)) << "command 1 does not exist in the rehearsal";
}

TEST(Compare, OneVisualOdometryOutlierIsFlaggedAndKeptOutOfTheStatistics) {
    const Rehearsal& r = flat_straight_drive();
    std::vector<MeasuredPose> m = measure(r, 10, 0.01, 0.15, 3);
    m[40].p_m.x() += 1000.0;
    const Comparison c = compare(r, 1, m);
    ASSERT_EQ(c.outliers.size(), 1u);
    EXPECT_EQ(c.outliers[0], 40u);
    EXPECT_LT(c.overall.position_m.max, 0.06);
    EXPECT_NEAR(c.noise.position_m, 0.01 * std::sqrt(2.0), 0.005) << "two axes of 1 cm noise";
}

// An error that grows steadily (a missing effect, another drive's log) is
// no outlier, at the ends of the drive either: the first row's neighbours all
// lie after it, and against their median (not their trend) the start row,
// where model and measurement agree, was flagged "0.00 m from the model".
// One glitch on top of the ramp still is, and its reason is its departure.
TEST(Compare, ASteadilyGrowingErrorIsNoOutlierAtTheEnds) {
    const Rehearsal& r = flat_straight_drive();
    std::vector<MeasuredPose> m = measure(r, 10, 0.0, 0.0, 3);
    ASSERT_GT(m.size(), 60u);
    for (size_t i = 0; i < m.size(); ++i) {  // 4 cm more cross-track error, and 0.5 degree, at every row
        m[i].p_m.y() += 0.04 * double(i);
        m[i].yaw_rad += deg_to_rad(0.5) * double(i);
    }
    Comparison c = compare(r, 1, m);
    EXPECT_TRUE(c.outliers.empty()) << c.outliers.size() << " outliers, the first row " << c.outliers.front();
    m[40].p_m.x() += 1.0;
    c = compare(r, 1, m);
    ASSERT_EQ(c.outliers.size(), 1u);
    EXPECT_EQ(c.outliers[0], 40u);
    EXPECT_NEAR(c.rows[40].departure_m, 1.0, 1e-6);
}

// Rows that depart from their neighbours' trend together (three within the
// window: a time lag in a turn, an effect at a command's start) are a
// fast-changing error, not glitches: kept in the statistics and listed; a lone
// row stays an outlier.
TEST(Compare, RowsThatDepartTogetherAreKeptAndListedNotOutliers) {
    const Rehearsal& r = flat_straight_drive();
    std::vector<MeasuredPose> m = measure(r, 10, 0.005, 0.1, 7);
    ASSERT_GT(m.size(), 60u);
    for (size_t i : {30u, 31u, 33u}) m[i].p_m.y() += 0.4;
    m[50].p_m.y() += 0.4;
    const Comparison c = compare(r, 1, m);
    ASSERT_EQ(c.outliers.size(), 1u);
    EXPECT_EQ(c.outliers[0], 50u);
    ASSERT_EQ(c.clustered.size(), 3u);
    for (size_t k : c.clustered) EXPECT_FALSE(c.rows[k].outlier);
    EXPECT_GT(c.overall.position_m.max, 0.35) << "the kept rows count";
}

// A visual-odometry re-localisation: from one row on every measured pose is
// 25 cm off and stays. It is one jump, at that row, of that size; a growing
// error (4 cm a row) and a lone glitch are none.
TEST(Compare, AStepInTheMeasurementsThatStaysIsOneJumpAtItsRow) {
    const Rehearsal& r = flat_straight_drive();
    std::vector<MeasuredPose> m = measure(r, 10, 0.007, 0.1, 5);
    ASSERT_GT(m.size(), 60u);
    Comparison c = compare(r, 1, m);
    EXPECT_TRUE(c.jumps.empty());
    std::vector<MeasuredPose> stepped = m;
    for (size_t i = 37; i < stepped.size(); ++i) stepped[i].p_m += Vec3(0.15, -0.2, 0.0);
    c = compare(r, 1, stepped);
    ASSERT_EQ(c.jumps.size(), 1u);
    EXPECT_EQ(c.rows[c.jumps[0].row].row, 37u);
    EXPECT_NEAR(c.jumps[0].jump_m.norm(), 0.25, 0.02);
    EXPECT_LT(c.jumps[0].before_m, 0.03);
    EXPECT_NEAR(c.jumps[0].after_m, 0.25, 0.03);
    EXPECT_TRUE(c.outliers.empty()) << "the rows after the step are not outliers: they agree with each other";
    std::vector<MeasuredPose> growing = m;
    for (size_t i = 0; i < growing.size(); ++i) growing[i].p_m.y() += 0.04 * double(i);
    EXPECT_TRUE(compare(r, 1, growing).jumps.empty());
    std::vector<MeasuredPose> glitch = m;
    glitch[40].p_m.x() += 0.5;
    EXPECT_TRUE(compare(r, 1, glitch).jumps.empty());
}

// The recovery law: a drive rehearsed with a known slide, measured with VO
// noise, is fitted back to that slide from no slip.
TEST(Fit, RecoversTheSlideThatMadeTheMeasurements) {
    const Terrain t = build_or_die(tilted_plane(deg_to_rad(15), deg_to_rad(90), 25, 0.25));
    const RoverModel rover = builtin_mer();
    // Across the slope (uphill is north, the rover drives east and back west).
    const std::vector<Command> cmds = {arc_command(6.0), turn_command(180, false), arc_command(6.0)};
    const ModelSpec truth = one_effect("downslope_slide", {{"beta", 0.5}});
    const Rehearsal r = drive_with(rover, t, cmds, {-3, 0, 0}, &truth);
    FitDrive d;
    d.name = "ramp";
    d.rover = &rover;
    d.terrain = &t;
    d.commands = cmds;
    d.start = {-3, 0, 0};
    d.measured = measure(r, 10, 0.01 / std::sqrt(2.0), 0.15, 11);
    FitOptions o;
    o.noise = compare(drive_with(rover, t, cmds, d.start, nullptr), 3, d.measured).noise;
    const ModelSpec start = one_effect("downslope_slide", {{"beta", 0.0}});
    const FitResult f = fit_model(start, {"downslope_slide.beta"}, {d}, o);
    ASSERT_EQ(f.params.size(), 1u);
    EXPECT_TRUE(f.converged) << f.termination;
    EXPECT_GT(f.before.overall.position_m.rms, 0.10) << "the slide is large without the effect";
    EXPECT_NEAR(f.params[0].value, 0.5, 3.0 * f.params[0].std + 1e-3);
    EXPECT_GT(f.params[0].std, 0.0);
    EXPECT_LT(f.params[0].std, 0.05);
    EXPECT_LT(f.after.overall.position_m.rms, 0.02);
}

TEST(Fit, SaysWhatTheDriveCannotTell) {
    // A turn in place's slip is invisible on a drive without a TURN.
    const Terrain t = build_or_die(tilted_plane(0.0, 0.0, 20, 0.25));
    const RoverModel rover = builtin_mer();
    const std::vector<Command> cmds = {arc_command(5.0)};
    const Rehearsal r = drive_with(rover, t, cmds, {0, 0, 0}, nullptr);
    FitDrive d{"flat", &rover, &t, cmds, {0, 0, 0}, measure(r, 10, 0.005, 0.1, 5)};
    const FitResult f = fit_model(one_effect("turn_slip", {{"fraction", 0.0}}), {"turn_slip.fraction"}, {d}, {});
    ASSERT_EQ(f.params.size(), 1u);
    EXPECT_FALSE(f.params[0].identifiable);
    EXPECT_TRUE(std::isnan(f.params[0].std));
    EXPECT_DOUBLE_EQ(f.params[0].value, 0.0) << "a parameter the data cannot see keeps its value";
    ASSERT_FALSE(f.warnings.empty());
    EXPECT_NE(f.warnings.back().find("not identifiable"), std::string::npos);
}

// Two wheels of one side slipping move a straight drive alike: the drive
// learns their combination, not each. The fit holds one of each pair at its
// value and fits the other (all free, the covariance is singular; the old fit
// then kept nothing and reported the error unchanged as converged).
TEST(Fit, ParametersTheDrivesCannotTellApartAreHeldAndTheirCombinationFitted) {
    const Terrain t = build_or_die(tilted_plane(0.0, 0.0, 24, 0.25));
    const RoverModel rover = builtin_mer();
    const std::vector<Command> cmds = {arc_command(9.0)};
    const ModelSpec truth = one_effect("wheel_slip", {{"alpha", 0.0}, {"s_lf", 0.1}, {"s_lm", 0.1}, {"s_lr", 0.1},
                                                      {"s_rf", 0.1}, {"s_rm", 0.1}, {"s_rr", 0.1}});
    const Rehearsal r = drive_with(rover, t, cmds, {-5, 0, 0}, &truth);
    FitDrive d{"straight", &rover, &t, cmds, {-5, 0, 0}, measure(r, 10, 0.005, 0.1, 4)};
    const ModelSpec start = one_effect("wheel_slip", {{"alpha", 0.0}});
    const FitResult f = fit_model(start, {"wheel_slip.s_lf", "wheel_slip.s_lm", "wheel_slip.s_rf", "wheel_slip.s_rm"},
                                  {d}, FitOptions{});
    ASSERT_EQ(f.params.size(), 4u);
    EXPECT_GT(f.before.overall.position_m.rms, 0.3) << "10 % slip over 9 m";
    EXPECT_LT(f.after.overall.position_m.rms, 0.02) << "the combination is fitted";
    int held = 0;
    for (const ParamReport& p : f.params)
        if (!p.identifiable) {
            ++held;
            EXPECT_EQ(p.value, 0.0) << p.name << " is held at its value";
            EXPECT_NE(p.note.find("cannot separate"), std::string::npos) << p.note;
        } else {
            EXPECT_GT(p.value, 0.0) << p.name;
        }
    EXPECT_GE(held, 1);
    EXPECT_LE(held, 3);
}

TEST(Fit, AnOutlierAKilometreAwayDoesNotMoveTheFit) {
    const Terrain t = build_or_die(tilted_plane(0.0, 0.0, 20, 0.25));
    const RoverModel rover = builtin_mer();
    const std::vector<Command> cmds = {arc_command(8.0)};
    const ModelSpec truth = one_effect("odometry_scale", {{"scale", 0.9}});
    const Rehearsal r = drive_with(rover, t, cmds, {-4, 0, 0}, &truth);
    FitDrive d{"flat", &rover, &t, cmds, {-4, 0, 0}, measure(r, 10, 0.007, 0.15, 9)};
    FitOptions o;
    const FitResult clean = fit_model(one_effect("odometry_scale", {{"scale", 1.0}}), {"odometry_scale.scale"}, {d}, o);
    d.measured[30].p_m += Vec3(1000.0, -300.0, 0.0);
    const FitResult dirty = fit_model(one_effect("odometry_scale", {{"scale", 1.0}}), {"odometry_scale.scale"}, {d}, o);
    EXPECT_NEAR(clean.params[0].value, 0.9, 0.003);
    EXPECT_NEAR(dirty.params[0].value, clean.params[0].value, 0.002);
}

TEST(Fit, ManyDrivesGiveTheSameAnswerOnOneThreadAndTwo) {
    const Terrain t = build_or_die(tilted_plane(deg_to_rad(12), deg_to_rad(45), 25, 0.25));
    const RoverModel rover = builtin_mer();
    const ModelSpec truth = one_effect("downslope_slide", {{"beta", 0.4}});
    std::vector<FitDrive> drives;
    for (int k = 0; k < 3; ++k) {
        const std::vector<Command> cmds = {arc_command(3.0 + k), turn_command(40.0 * (k + 1), false), arc_command(2.0)};
        const Pose2 start{-4.0 + 2.0 * k, -2.0 + k, deg_to_rad(30.0 * k)};
        const Rehearsal r = drive_with(rover, t, cmds, start, &truth);
        drives.push_back({"d" + std::to_string(k), &rover, &t, cmds, start, measure(r, 8, 0.005, 0.1, 20 + k)});
    }
    FitOptions o;
    o.threads = 1;
    const FitResult one = fit_model(one_effect("downslope_slide", {{"beta", 0.0}}), {"downslope_slide.beta"}, drives, o);
    o.threads = 2;
    const FitResult two = fit_model(one_effect("downslope_slide", {{"beta", 0.0}}), {"downslope_slide.beta"}, drives, o);
    EXPECT_EQ(one.params[0].value, two.params[0].value) << "bit-identical for any thread count";
    EXPECT_NEAR(one.params[0].value, 0.4, 0.02);
    EXPECT_EQ(one.before.per_drive.size(), 3u);
}

TEST(Diagnose, RanksTheHiddenEffectFirstAndFindsNothingWhenThereIsNothing) {
    const Terrain t = build_or_die(tilted_plane(deg_to_rad(14), deg_to_rad(90), 25, 0.25));
    const RoverModel rover = builtin_mer();
    const std::vector<Command> cmds = {arc_command(6.0), turn_command(180, false), arc_command(6.0),
                                       turn_command(90, false), arc_command(4.0)};
    const Pose2 start{-3, -2, 0};
    const ModelSpec truth = one_effect("yaw_drift", {{"k", 0.15}});
    const Rehearsal r = drive_with(rover, t, cmds, start, &truth);
    FitDrive d{"ramp", &rover, &t, cmds, start, measure(r, 10, 0.007, 0.15, 4)};
    DiagnoseOptions o;
    const Diagnosis g = diagnose(ModelSpec{}, {d}, o);
    ASSERT_FALSE(g.candidates.empty());
    EXPECT_TRUE(g.significant) << g.finding;
    EXPECT_EQ(g.candidates.front().effect, "yaw_drift") << g.finding;
    EXPECT_GT(g.candidates.front().improvement, 0.8);
    // The heading channel's growth follows the side slope.
    bool found = false;
    for (const FeatureCorrelation& f : g.features)
        if (f.channel == "heading") {
            EXPECT_TRUE(f.feature == "slope_across" || f.feature == "roll") << f.feature;
            found = true;
            break;
        }
    EXPECT_TRUE(found);

    // No effect in the data: nothing significant.
    const Rehearsal r0 = drive_with(rover, t, cmds, start, nullptr);
    FitDrive d0{"ramp", &rover, &t, cmds, start, measure(r0, 10, 0.007, 0.15, 4)};
    const Diagnosis g0 = diagnose(ModelSpec{}, {d0}, o);
    EXPECT_FALSE(g0.significant) << g0.finding;
    for (const Candidate& c : g0.candidates) EXPECT_FALSE(c.significant) << c.effect << ": " << c.verdict;
    EXPECT_NE(g0.finding.find("No significant candidate"), std::string::npos) << g0.finding;
}

TEST(Diagnose, ProposesACustomTermForAnEffectOutsideTheCatalogue) {
    // Arcs that under-steer: the heading rate is 20 % short of the curvature.
    const Terrain t = build_or_die(tilted_plane(0.0, 0.0, 30, 0.25));
    const RoverModel rover = builtin_mer();
    const std::vector<Command> cmds = {arc_command(5.0, 4.0), arc_command(4.0, -3.0), arc_command(3.0),
                                       arc_command(5.0, 6.0), arc_command(4.0, -5.0)};
    ModelSpec truth;
    EffectSpec e;
    e.effect = "custom";
    e.name = "understeer";
    e.target = "yaw_rate";
    e.formula = "-0.2*curvature";
    truth.effects.push_back(e);
    const Rehearsal r = drive_with(rover, t, cmds, {-8, 0, 0}, &truth);
    FitDrive d{"plain", &rover, &t, cmds, {-8, 0, 0}, measure(r, 10, 0.007, 0.15, 8)};
    const Diagnosis g = diagnose(ModelSpec{}, {d}, DiagnoseOptions{});
    ASSERT_FALSE(g.features.empty());
    for (const FeatureCorrelation& f : g.features)
        if (f.channel == "heading") {
            EXPECT_EQ(f.feature, "curvature");
            EXPECT_LT(f.correlation, -0.9);
            break;
        }
    ASSERT_FALSE(g.candidates.empty());
    const Candidate& best = g.candidates.front();
    EXPECT_TRUE(best.custom) << best.effect;
    EXPECT_EQ(best.spec.target, "yaw_rate");
    EXPECT_NE(best.spec.formula.find("curvature"), std::string::npos) << best.spec.formula;
    EXPECT_TRUE(best.significant) << best.verdict;
}

}  // namespace
}  // namespace traverse
