// The Monte Carlo dispersion (sim/dispersion): probabilities against an
// analytic answer, 0 and 1 where nothing else is possible, the same bits for
// any thread count and any split into shards, correlated draws, the Wilson
// interval and the end-pose ellipse against their formulas.
#include "assets/check_io.hpp"
#include "assets/rover_io.hpp"
#include "sim/dispersion.hpp"
#include "sim/fit.hpp"
#include "sim/synthetic_terrain.hpp"
#include "tests/scenes.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

using namespace traverse;
using test_scenes::flat;
using test_scenes::box;

namespace {

double phi(double x) { return 0.5 * std::erfc(-x / std::sqrt(2.0)); }

// A straight 4 m drive east on flat ground with only odometry_scale uncertain
// (normal, mean 1, std sigma): the rover ends at x = 4 s, so it enters a zone
// whose west edge is at x = d exactly when s >= d / 4: P = 1 - Phi((d/4 - 1) / sigma).
struct OdometryCase {
    RoverModel rover = builtin_mer();
    std::vector<Command> commands = {arc_command(4.0)};
    std::vector<Zone> zones = {box("edge", 4.1, -1.0, 6.0, 1.0), box("far", 8.0, 5.0, 9.0, 6.0),
                               box("under", 1.0, -1.0, 2.0, 1.0)};
    ModelSpec model;
    DispersionSpec spec;
    DispersionInputs in;
    explicit OdometryCase(int samples, double sigma = 0.05) {
        EffectSpec e;
        e.effect = "odometry_scale";
        e.params = {{"scale", 1.0}};
        model.effects = {e};
        ParamDraw d;
        d.name = "odometry_scale.scale";
        d.index = 0;
        d.mean = 1.0;
        d.std = sigma;
        d.lower = 0.0;
        d.upper = 2.0;
        spec.params = {d};
        spec.samples = samples;
        spec.seed = 42;
        in.rover = &rover;
        in.terrain = &flat();
        in.commands = &commands;
        in.start = {0, 0, 0};
        in.rehearsal.step_m = 0.02;
        in.model = &model;
        in.context = CheckContext{&rover, &zones, nullptr, std::nullopt};
        in.rules = default_rules(rover);
    }
    DispersionSummary run(int threads) const {
        const auto r = run_dispersion(in, spec, 0, spec.samples, threads);
        return summarize(r, {"edge", "far", "under"}, rule_codes(in.rules, in.context, {}), 0.05);
    }
};

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

bool same(const SampleResult& a, const SampleResult& b) {
    bool eq = a.index == b.index && a.completed == b.completed && a.zones == b.zones && a.rules == b.rules &&
              a.params.size() == b.params.size() && same_bits(a.end.x_m, b.end.x_m) &&
              same_bits(a.end.y_m, b.end.y_m) && same_bits(a.end.yaw_rad, b.end.yaw_rad) &&
              same_bits(a.start.x_m, b.start.x_m);
    for (size_t i = 0; eq && i < a.params.size(); ++i) eq = same_bits(a.params[i], b.params[i]);
    return eq;
}

}  // namespace

TEST(Dispersion, ZoneProbabilityConvergesOnTheAnalyticAnswer) {
    const double sigma = 0.05, expected = 1.0 - phi((4.1 / 4.0 - 1.0) / sigma);  // 0.3085
    double previous_width = 1.0;
    for (int n : {60, 240}) {
        const OdometryCase c(n, sigma);
        const DispersionSummary s = c.run(0);
        const Proportion& p = s.zones[0].second;
        const double se = std::sqrt(expected * (1 - expected) / n);
        EXPECT_NEAR(p.probability, expected, 4.0 * se) << n;
        EXPECT_LE(p.lo, expected) << n;
        EXPECT_GE(p.hi, expected) << n;
        EXPECT_LT(p.hi - p.lo, previous_width);  // the interval narrows as samples grow
        previous_width = p.hi - p.lo;
        // A zone far from every path: never; one under the path: always.
        EXPECT_EQ(s.zones[1].second.count, 0);
        EXPECT_EQ(s.zones[1].second.hi < 0.1, true);
        EXPECT_EQ(s.zones[2].second.count, n);
        EXPECT_EQ(s.zones[2].second.probability, 1.0);
        // The keepout rule is broken by every sample (the zone under the path).
        EXPECT_EQ(s.rules[0].first, "keepout");
        EXPECT_EQ(s.rules[0].second.count, n);
    }
}

TEST(Dispersion, SameBitsForAnyThreadCountAndShards) {
    const OdometryCase c(24);
    const auto one = run_dispersion(c.in, c.spec, 0, 24, 1);
    const auto two = run_dispersion(c.in, c.spec, 0, 24, 2);
    std::vector<SampleResult> shards;
    for (int i = 1; i <= 3; ++i) {
        const auto [a, b] = shard_range(24, i, 3);
        const auto part = run_dispersion(c.in, c.spec, a, b, 2);
        shards.insert(shards.end(), part.begin(), part.end());
    }
    ASSERT_EQ(one.size(), 24u);
    ASSERT_EQ(two.size(), 24u);
    ASSERT_EQ(shards.size(), 24u);
    for (size_t i = 0; i < one.size(); ++i) {
        EXPECT_TRUE(same(one[i], two[i])) << i;
        EXPECT_TRUE(same(one[i], shards[i])) << i;
    }
    // The ends really vary (the draws are not all the nominal drive).
    EXPECT_NE(one[0].end.x_m, one[1].end.x_m);
    const Json a = dispersion_json({24, 42, 0.05, {"edge", "far", "under"}, {}, 0, 0, 0, 24, one, nullptr}, nullptr,
                                   FrameConvention::Site);
    const Json b = dispersion_json({24, 42, 0.05, {"edge", "far", "under"}, {}, 0, 0, 0, 24, shards, nullptr}, nullptr,
                                   FrameConvention::Site);
    EXPECT_EQ(a.dump(), b.dump());
}

TEST(Dispersion, ShardRangesCoverEverySampleOnce) {
    for (int n : {1, 7, 100, 1001})
        for (int k : {1, 2, 3, 8}) {
            int next = 0;
            for (int i = 1; i <= k; ++i) {
                const auto [a, b] = shard_range(n, i, k);
                EXPECT_EQ(a, next);
                EXPECT_GE(b, a);
                next = b;
            }
            EXPECT_EQ(next, n);
        }
}

TEST(Dispersion, WilsonIntervalFormula) {
    const Proportion none = wilson_interval(0, 10);
    EXPECT_EQ(none.lo, 0.0);
    const double z2 = 1.959963984540054 * 1.959963984540054;
    EXPECT_NEAR(none.hi, z2 / (10 + z2), 1e-12);  // k = 0: z^2 / (n + z^2)
    const Proportion all = wilson_interval(10, 10);
    EXPECT_EQ(all.hi, 1.0);
    EXPECT_NEAR(all.lo, 10 / (10 + z2), 1e-12);
    const Proportion half = wilson_interval(50, 100);
    EXPECT_NEAR(half.lo + half.hi, 1.0, 1e-12);  // symmetric about 1/2
    EXPECT_NEAR(half.hi - half.lo, 2 * 1.959963984540054 * std::sqrt(0.25 / 100 + z2 / 40000) / (1 + z2 / 100), 1e-12);
}

TEST(Dispersion, EndEllipseFollowsTheStartUncertainty) {
    // Only the start varies (x std 0.10 m, y std 0.04 m, no heading error):
    // the end of a straight drive is the start shifted, so its 95 % ellipse
    // has semi-axes sqrt(5.991) * std along x and y.
    RoverModel rover = builtin_mer();
    std::vector<Command> commands = {arc_command(1.0)};
    DispersionSpec spec;
    spec.samples = 200;
    spec.seed = 3;
    spec.start_x_std_m = 0.10;
    spec.start_y_std_m = 0.04;
    DispersionInputs in;
    in.rover = &rover;
    in.terrain = &flat();
    in.commands = &commands;
    in.rehearsal.step_m = 0.05;
    in.context = CheckContext{&rover, nullptr, nullptr, std::nullopt};
    in.rules = default_rules(rover);
    const auto r = run_dispersion(in, spec, 0, spec.samples, 0);
    const EndEllipse e = end_ellipse_95(r);
    const double k = std::sqrt(5.991464547107979);
    EXPECT_NEAR(e.x_m, 1.0, 0.03);
    EXPECT_NEAR(e.y_m, 0.0, 0.01);
    EXPECT_NEAR(e.semi_major_m, k * 0.10, 0.15 * k * 0.10);
    EXPECT_NEAR(e.semi_minor_m, k * 0.04, 0.15 * k * 0.04);
    EXPECT_LT(std::abs(std::remainder(e.angle_deg, 180.0)), 10.0);  // major axis east-west
}

TEST(Dispersion, CorrelatedDrawsFollowTheCovariance) {
    // Two parameters with std 0.02 and 0.01 and correlation 0.8, from a model's covariance.
    ModelSpec model;
    EffectSpec a, b;
    a.effect = "wheel_slip";
    a.params = {{"alpha", 0.3}};
    b.effect = "downslope_slide";
    b.params = {{"beta", 0.5}};
    model.effects = {a, b};
    ModelFile mf;
    mf.spec = model;
    mf.std = {{}, {}};
    mf.covariance = {{"params", {"wheel_slip.alpha", "downslope_slide.beta"}},
                     {"matrix", {{0.0004, 0.00016}, {0.00016, 0.0001}}}};
    RulesFile rules = default_rules_file(builtin_mer());
    const auto spec = make_dispersion_spec(&mf, "m.json", &model, rules, 4000, 9);
    ASSERT_TRUE(spec.ok()) << format(spec.errors[0]);
    ASSERT_EQ(spec.value->params.size(), 2u);
    double m0 = 0, m1 = 0, s00 = 0, s11 = 0, s01 = 0;
    const int n = 4000;
    std::vector<SampleResult> d(n);
    for (int i = 0; i < n; ++i) draw_sample(*spec.value, Pose2{}, i, d[i]);
    for (const SampleResult& r : d) {
        m0 += r.params[0] / n;
        m1 += r.params[1] / n;
    }
    for (const SampleResult& r : d) {
        s00 += (r.params[0] - m0) * (r.params[0] - m0) / (n - 1);
        s11 += (r.params[1] - m1) * (r.params[1] - m1) / (n - 1);
        s01 += (r.params[0] - m0) * (r.params[1] - m1) / (n - 1);
    }
    EXPECT_NEAR(m0, 0.3, 0.002);
    EXPECT_NEAR(m1, 0.5, 0.001);
    EXPECT_NEAR(std::sqrt(s00), 0.02, 0.001);
    EXPECT_NEAR(std::sqrt(s11), 0.01, 0.0005);
    EXPECT_NEAR(s01 / std::sqrt(s00 * s11), 0.8, 0.03);
    // A matrix that is not a covariance is refused, naming the file and field.
    mf.covariance["matrix"] = {{0.0004, 0.001}, {0.001, 0.0001}};
    const auto bad = make_dispersion_spec(&mf, "m.json", &model, rules, 10, 9);
    ASSERT_FALSE(bad.ok());
    EXPECT_EQ(bad.errors[0].file, "m.json");
    EXPECT_EQ(bad.errors[0].where, "/covariance/matrix");
    mf.covariance["params"] = {"wheel_slip.alfa", "downslope_slide.beta"};
    const auto unknown = make_dispersion_spec(&mf, "m.json", &model, rules, 10, 9);
    ASSERT_FALSE(unknown.ok());
    EXPECT_EQ(unknown.errors[0].where, "/covariance/params/0");
}

TEST(Dispersion, ModelStdIsClippedToTheParameterRange) {
    ModelSpec model;
    EffectSpec a;
    a.effect = "wheel_slip";
    a.params = {{"alpha", 0.98}};  // range 0..1
    model.effects = {a};
    ModelFile mf;
    mf.spec = model;
    mf.std = {{{"alpha", 0.2}}};
    const auto spec = make_dispersion_spec(&mf, "m.json", &model, default_rules_file(builtin_mer()), 500, 1);
    ASSERT_TRUE(spec.ok());
    int at_top = 0;
    for (int i = 0; i < 500; ++i) {
        SampleResult r;
        draw_sample(*spec.value, Pose2{}, i, r);
        EXPECT_GE(r.params[0], 0.0);
        EXPECT_LE(r.params[0], 1.0);
        at_top += r.params[0] == 1.0;
    }
    EXPECT_GT(at_top, 100);  // about 46 % of N(0.98, 0.2) lies above 1
}
