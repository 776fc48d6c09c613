// Diagnosis: "which physical effect is missing?" For every catalogue effect
// the model does not have yet, add it, fit its parameters on top of the
// current model and score it three ways: the error it leaves, an
// information criterion (BIC: an extra parameter must earn its place), and
// a held-out check (fit on some pieces of the drives, score on the others,
// each piece predicted from its measured start) so that an effect that only
// overfits is not ranked first. Beside them: the correlation of each error
// channel's growth rate (per metre driven, per degree turned) with every
// terrain and motion variable, and custom candidates built from the
// best-correlated variables by sparse regression (sequential thresholding of
// a least-squares fit, as SINDy does, with a t-statistic as the threshold),
// fitted and ranked in the same list, ready for `fit --add`.
#pragma once

#include "sim/compare.hpp"
#include "sim/fit.hpp"

#include <functional>
#include <string>
#include <vector>

namespace traverse {

struct DiagnoseOptions {
    FitOptions fit;                  // rehearsal steps, threads (noise and prediction are set here)
    double segment_m = 1.0;          // growth segments
    double segment_deg = 10.0;
    double piece_m = 3.0;            // held-out pieces
    int max_custom_terms = 2;        // terms of a proposed custom formula
    int max_iterations = 12;         // per candidate fit (screening needs the RMS to about 1 %)
    double function_tolerance = 1e-5;
    double min_t = 4.0;              // sparse regression: |t| a term must reach
    // A candidate is significant when all hold: it lowers the BIC by at
    // least this much, lowers the full-drive RMS position error by at least
    // min_improvement, and the held-out RMS by at least min_heldout_improvement
    // -- or, where the reference's pieces are mostly noise (mean square under
    // 2 noise units), their sum of squares by more than 2 k ln n.
    double max_bic_delta = -10.0;
    double min_improvement = 0.10;
    double min_heldout_improvement = 0.05;
    // Below this many times the measurement noise there is nothing to explain.
    double noise_floor = 2.0;
    std::function<void(const std::string&)> progress;  // a line per step of the work
};

struct Candidate {
    std::string effect;       // "downslope_slide", or "custom yaw_rate = k1*curvature"
    std::string add;          // the `fit --add` argument: "downslope_slide", "custom:yaw_rate=k1*curvature"
    bool custom = false;
    EffectSpec spec;          // the effect as fitted
    std::vector<ParamReport> params;
    double rms_position_m = 0.0;
    double rms_heading_rad = 0.0;
    double improvement = 0.0;          // 1 - sqrt(sum_sq / baseline sum_sq): the weighted position and heading error
    double sum_sq = 0.0;               // sum of squared residuals in noise units (full drive)
    double bic = 0.0, bic_delta = 0.0; // BIC, and its change from the current model
    double heldout_rms_m = 0.0;        // anchored pieces, scored on the fold not fitted
    double heldout_improvement = 0.0;
    double heldout_drop = 0.0;         // the held-out sum of squares' fall, in noise units
    double heldout_drop_needed = 0.0;  // the fall the noise could explain (2 k ln n)
    bool heldout_mostly_noise = false; // the reference's pieces: mean square under 2 noise units
    bool heldout_checked = false;      // held-out scores exist (only for candidates passing the other tests)
    bool significant = false;
    std::string verdict;               // why (not) significant
    int rehearsals = 0;
};

struct FeatureCorrelation {
    std::string channel;   // along, cross, heading, turn
    std::string target;    // the custom target that acts on the channel
    std::string feature;
    double correlation = 0.0;  // Pearson r of the growth rate with the feature, over segments
    double slope = 0.0;        // least-squares rate per unit of the feature
    int segments = 0;
};

struct Diagnosis {
    ErrorStats baseline;
    double baseline_bic = 0.0;
    double baseline_heldout_rms_m = 0.0;
    // The current model's own parameters refitted to these drives (0 when
    // that gained nothing): the reference the candidates are measured against.
    double refit_rms_m = 0.0;
    ErrorStats reference;  // the reference's errors (the current model's, or refitted): what "RMS a -> b" starts from
    NoiseEstimate noise;
    std::vector<Candidate> candidates;  // best first
    std::vector<std::pair<std::string, std::string>> skipped;  // effect, why it was not tried
    std::vector<FeatureCorrelation> features;  // per channel, by |r|
    FeatureSet feature_set;
    std::vector<GrowthSegment> segments;
    std::vector<Comparison> comparisons;  // of the current model, per drive
    std::vector<Rehearsal> rehearsals;    // of the current model, per drive
    bool significant = false;  // some candidate is
    std::string finding;       // one paragraph, plain language
    int rehearsal_count = 0;
    double seconds = 0.0;
};

// The current model rehearsed over every drive with the step variables
// recorded: comparisons, growth segments and feature correlations.
struct Baseline {
    std::vector<Rehearsal> rehearsals;
    std::vector<Comparison> comparisons;
    std::vector<std::vector<StepRecorder::Step>> steps;
    NoiseEstimate noise;  // pooled over the drives
    ErrorStats overall;
};
Baseline rehearse_baseline(const ModelSpec& current, const std::vector<FitDrive>& drives,
                           const RehearsalOptions& rehearsal, int threads);

// Pearson correlations of each channel's growth with each feature.
std::vector<FeatureCorrelation> correlate(const std::vector<GrowthSegment>& segments, const FeatureSet& features);

// A custom formula for one channel by sparse regression over the segments;
// empty when no term is significant. Terms and initial values are returned
// as an EffectSpec (effect "custom", target the channel's).
std::optional<EffectSpec> propose_custom(const std::vector<GrowthSegment>& segments, const FeatureSet& features,
                                         const std::vector<FeatureCorrelation>& correlations, GrowthChannel channel,
                                         int max_terms, double min_t, const std::string& name);

Diagnosis diagnose(const ModelSpec& current, const std::vector<FitDrive>& drives, const DiagnoseOptions& options);

}  // namespace traverse
