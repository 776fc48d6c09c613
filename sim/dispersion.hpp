// Monte Carlo dispersion of a drive: the effect parameters drawn from their
// uncertainty (a fitted model's standard deviations, normal and clipped to
// each parameter's accepted range, correlated through a covariance when the
// model gives one; or ranges / std from the rules file) and the start pose
// from its uncertainty; every sample rehearsed and checked (sim/check.hpp).
// The answer: the probability of entering each keep-out zone and of breaking
// each rule, with a 95 % Wilson score interval, and the 95 % end-pose ellipse.
//
// Determinism: sample i draws from its own generator, std::mt19937_64 seeded
// from (seed, i) through splitmix64, and normals come from our own
// Box-Muller on 53-bit uniforms (std::normal_distribution is not specified
// bit for bit). So a sample is a pure function of (inputs, seed, i): any
// thread count, and any split of the indices into shards (--shard I/K), gives
// the same per-sample results, and the summary is computed from them in
// index order. Merging shards merges per-sample results, never summaries.
#pragma once

#include "sim/check.hpp"
#include "sim/effects.hpp"
#include "sim/rehearsal.hpp"

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace traverse {

// How one effect parameter is drawn.
struct ParamDraw {
    enum class Law { Normal, Uniform };
    std::string name;     // EffectsModel::param_names() entry, "downslope_slide.beta"
    int index = -1;       // into EffectsModel::params()
    Law law = Law::Normal;
    double mean = 0.0, std = 0.0;          // Normal
    double lower = 0.0, upper = 0.0;       // Normal: clipped to this; Uniform: drawn in it
    std::string source;   // where it came from: "model std", "model covariance", "rules std", "rules range"
};

struct DispersionSpec {
    int samples = 0;
    uint64_t seed = 1;
    std::vector<ParamDraw> params;
    // Correlated normals: params[correlated[k]] = mean + (factor * z)_k + clipping,
    // factor * factor^T = the covariance of those parameters.
    std::vector<int> correlated;
    Eigen::MatrixXd factor;
    double start_x_std_m = 0.0, start_y_std_m = 0.0, start_yaw_std_rad = 0.0;
    double max_probability = 0.05;  // a rule (or zone) fails when its probability is above this
};

// The first and one-past-last sample index of shard `index` (1-based) of `count`.
std::pair<int, int> shard_range(int samples, int index, int count);

// What one sample drew and what became of it.
struct SampleResult {
    int index = 0;
    Pose2 start;
    std::vector<double> params;      // spec.params order
    Pose2 end;
    bool completed = false;
    std::vector<int> zones;          // keep-out zones entered (indices, ascending)
    std::vector<std::string> rules;  // rule codes broken (unique, in first-break order)
};

// Draws sample `index`'s start and parameters (no rehearsal).
void draw_sample(const DispersionSpec& spec, const Pose2& nominal_start, int index, SampleResult& out);

struct DispersionInputs {
    const RoverModel* rover = nullptr;
    const Terrain* terrain = nullptr;
    const std::vector<Command>* commands = nullptr;
    Pose2 start;
    RehearsalOptions rehearsal;          // step sizes (effects and keep-out are set here)
    const ModelSpec* model = nullptr;    // null: no effects (only the start varies)
    CheckContext context;
    CheckRules rules;
    // Codes of rules broken whatever the sample (the command limits): added to every sample.
    std::vector<std::string> static_codes;
};

// Runs samples [first, end) on `threads` threads (0: all). Results in index order.
std::vector<SampleResult> run_dispersion(const DispersionInputs& in, const DispersionSpec& spec, int first, int end,
                                         int threads, const std::function<void(double)>& progress = {});

// A proportion with its 95 % Wilson score interval.
struct Proportion {
    int count = 0, samples = 0;
    double probability = 0.0;
    double lo = 0.0, hi = 0.0;
};
Proportion wilson_interval(int count, int samples);

struct EndEllipse {
    double x_m = 0.0, y_m = 0.0;     // mean end position
    double semi_major_m = 0.0, semi_minor_m = 0.0;
    double angle_deg = 0.0;          // major axis, CCW from east
};
// The 95 % ellipse of the end positions (normal approximation: sample mean
// and covariance, scaled by the chi-square 95 % point for two degrees of freedom).
EndEllipse end_ellipse_95(const std::vector<SampleResult>& results);

struct DispersionSummary {
    int samples = 0;
    std::vector<std::pair<std::string, Proportion>> zones;  // keep-out zone name, P(enter)
    std::vector<std::pair<std::string, Proportion>> rules;  // rule code, P(broken)
    EndEllipse ellipse;
    int completed = 0;
    std::vector<std::string> failed;  // "keepout:NAME" and rule codes above max_probability
};
// `results` must hold every sample 0..N-1 in index order.
DispersionSummary summarize(const std::vector<SampleResult>& results, const std::vector<std::string>& zone_names,
                            const std::vector<std::string>& rule_codes, double max_probability);

// The rule codes a check with these rules can report, in a fixed order.
std::vector<std::string> rule_codes(const CheckRules& rules, const CheckContext& context,
                                    const std::vector<std::string>& static_codes);

}  // namespace traverse
