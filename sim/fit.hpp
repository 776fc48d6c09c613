// Fitting an effects model to measurements: least squares (Ceres Solver,
// Levenberg-Marquardt) over the free parameters of a model, on one or many
// drives at once, with a robust (Huber) loss against visual-odometry
// outliers, bounds from the effect catalogue, parameter standard deviations
// from the covariance and a plain statement of what the drives cannot tell.
//
// The residuals are the aligned errors of sim/compare.hpp (along, cross and
// heading; height is left out: effects move the rover on the ground, the
// ground decides the height), each divided by the measurement noise so the
// channels weigh alike. The rehearsal is not differentiable in closed form,
// so Jacobians are forward differences, one rehearsal per parameter, all of
// them (and all drives) run in parallel; every residual row reads one shared,
// memoised evaluation.
//
// Two ways to predict a drive:
// - full: rehearse the whole sequence from the scenario's start (what a
//   planner would have predicted; the errors accumulate);
// - anchored: rehearse each short piece of the drive from the measured pose
//   at its start, so every piece tests the physics of that piece alone.
//   Diagnosis uses it for held-out checks: fit on some pieces, score others.
#pragma once

#include "sim/compare.hpp"
#include "sim/effects.hpp"
#include "sim/rehearsal.hpp"

#include <functional>
#include <string>
#include <vector>

namespace traverse {

// One drive to compare or fit: the models and what was measured.
struct FitDrive {
    std::string name;
    const RoverModel* rover = nullptr;
    const Terrain* terrain = nullptr;
    std::vector<Command> commands;
    Pose2 start;
    std::vector<MeasuredPose> measured;
};

// A piece of a drive for anchored prediction: the rows of one command after
// an anchor row, predicted from the anchor's measured pose.
struct Piece {
    int drive = 0;
    int command = 0;
    size_t anchor_row = 0;     // measured row the piece starts from
    double p0 = 0.0, p1 = 0.0; // command progress at the anchor and at the piece's last row
    std::vector<size_t> rows;  // measured rows scored (after the anchor)
};
// Pieces of at most about piece_m of wheel travel (turns are one piece).
std::vector<Piece> make_pieces(const std::vector<FitDrive>& drives, double piece_m = 3.0);

enum class Prediction { Full, Anchored };

struct FitOptions {
    RehearsalOptions rehearsal;          // step sizes (effects and keep-out are set by the fit)
    Prediction prediction = Prediction::Full;
    std::vector<Piece> pieces;           // Anchored: the pieces to use
    // Rows to leave out, per drive (e.g. rows the starting model never
    // reached); empty: use every row the starting model reaches.
    std::vector<std::vector<char>> skip_rows;
    NoiseEstimate noise;                 // residual weights
    bool use_heading = true;
    double huber_delta = 3.0;            // robust loss threshold, in noise units
    int max_iterations = 40;
    double function_tolerance = 1e-6;    // relative change of the cost that ends the solve
    int threads = 0;                     // 0: every hardware thread
    // Called after each solver iteration (iteration, cost).
    std::function<void(int, double)> progress;
};

// What one evaluation of a model on the drives gives.
struct ModelScore {
    bool ok = false;               // every used row was reached by the rehearsals
    ErrorStats overall;
    std::vector<ErrorStats> per_drive;
    std::vector<Comparison> comparisons;  // Full prediction only: per drive
    double sum_sq = 0.0;           // sum of squared weighted residuals (outliers excluded)
    int residuals = 0;             // how many enter sum_sq
    int rehearsals = 0;
    std::vector<std::vector<char>> reached;  // per drive, per measured row: the model reached it
};

struct ParamReport {
    std::string name;        // "downslope_slide.beta"
    double initial = 0.0, value = 0.0;
    double std = 0.0;        // NaN when not identifiable
    double lower = 0.0, upper = 0.0;  // bounds (+-inf when none)
    bool at_bound = false;
    bool identifiable = true;
    std::string note;        // why it is not identifiable, or that it sits on a bound
};

struct FitResult {
    bool converged = false;       // the solver stopped on a tolerance, not on a limit or a failure
    std::string termination;      // the solver's words
    int iterations = 0;
    int rehearsals = 0;
    double seconds = 0.0;
    ModelSpec spec;               // the model with the fitted values
    std::vector<ParamReport> params;  // the free parameters
    std::vector<std::vector<double>> correlation;  // between free parameters (NaN where undefined)
    // before: the starting model on the rows it reaches (those the fit uses);
    // after: the fitted model on every row it reaches, as compare scores it.
    ModelScore before, after;
    int rows_fitted = 0;          // measured rows the fit's residuals came from
    std::vector<std::string> warnings;  // plain sentences (identifiability, bounds, convergence)
};

// The parameters a fit adjusts by default: each effect's primary parameters
// and the secondary ones the model names, minus the effect's "fixed" list.
std::vector<std::string> default_free_parameters(const ModelSpec& spec);

// Bounds and a typical scale of a parameter of a built model (catalogue
// ranges; custom parameters are unbounded with the scale of their value).
struct ParamBounds {
    double lower, upper, scale, null_value;
};
ParamBounds parameter_bounds(const ModelSpec& spec, const std::string& param_name);

// Scores a model (its own parameter values) on the drives.
ModelScore score_model(const ModelSpec& spec, const std::vector<FitDrive>& drives, const FitOptions& options);

// Fits `free` (names from EffectsModel::param_names()) of `spec` to the drives.
// A spec that does not build is a programmer error (callers validate first).
FitResult fit_model(const ModelSpec& spec, const std::vector<std::string>& free, const std::vector<FitDrive>& drives,
                    const FitOptions& options);

// Builds a model (asserting that the spec is valid) bound to nothing.
std::unique_ptr<EffectsModel> build_or_assert(const ModelSpec& spec);

}  // namespace traverse
