// Model versus measurement: a rehearsal aligned with measured poses (visual
// odometry telemetry) at equal (command, progress), the errors along-track,
// cross-track, in height and heading, their statistics overall and per
// command, visual-odometry outliers, the measurement noise, and the errors'
// growth per metre driven (or per degree turned) over short segments of the
// drive -- what an effect changes, which diagnosis correlates with the
// terrain and motion variables.
//
// Sign conventions: an error is measured minus model. Along-track and
// cross-track are in the model's heading frame at that point (cross > 0: the
// rover is to the left of the model); heading > 0: the rover is turned
// counter-clockwise of the model. Position errors are horizontal; height is
// its own channel (the rover settles on the same ground wherever it is, so
// height errors mostly say where the terrain model is wrong).
#pragma once

#include "sim/effects.hpp"
#include "sim/rehearsal.hpp"

#include <array>
#include <optional>
#include <string>
#include <vector>

namespace traverse {

// One measured pose (telemetry row), site frame.
struct MeasuredPose {
    double time_s = 0.0;
    int command = 0;        // 0-based command index
    double progress = 0.0;  // 0..1 of the command's commanded motion
    Vec3 p_m{0, 0, 0};
    double roll_rad = 0.0, pitch_rad = 0.0, yaw_rad = 0.0;
    int line = 0;           // line in the source file (messages), 0 when unknown
};

// The model's pose interpolated at a (command, progress).
struct ModelPoint {
    Vec3 p_m{0, 0, 0};
    double roll_rad = 0.0, pitch_rad = 0.0, yaw_rad = 0.0;
    double wheel_distance_m = 0.0;  // commanded wheel distance driven since the start
};

// Where a rehearsal's model is at (command, progress); nullopt when the
// rehearsal stopped before it.
std::optional<ModelPoint> model_at(const Rehearsal& r, int command, double progress);

struct AlignedRow {
    size_t row = 0;                  // index into the measured poses
    int command = 0;
    double progress = 0.0;
    ModelPoint model;
    MeasuredPose measured;
    double along_m = 0.0, cross_m = 0.0, height_m = 0.0, heading_rad = 0.0;
    double position_m = 0.0;         // hypot(along, cross)
    double roll_rad = 0.0, pitch_rad = 0.0;  // measured minus model attitude (the ground decides them)
    bool outlier = false;            // a visual-odometry outlier: kept out of the statistics
    double departure_m = 0.0;        // how far its error departs from its neighbours' trend (outliers' reason)
    double departure_rad = 0.0;      // the same for the heading error
};

// RMS, final and largest absolute value of one error channel.
struct ChannelStats {
    double rms = 0.0, final = 0.0, max = 0.0;  // final: signed value at the last row
};

struct ErrorStats {
    int samples = 0;  // rows counted (outliers excluded)
    ChannelStats position_m, along_m, cross_m, height_m, heading_rad;
    ChannelStats roll_rad, pitch_rad;
};

// The noise of the measurements, estimated from the rows themselves (the
// spread of second differences of the errors, which a smooth model error
// does not have). Floors keep a noise-free synthetic run usable as weights.
struct NoiseEstimate {
    double position_m = 0.01;
    double heading_rad = deg_to_rad(0.15);
};

// A step in the error that stays: at `row` (an index into Comparison::rows)
// the measured poses jump by `jump_m` from the model's and stay there (a
// visual-odometry re-localisation, or two logs joined). A model's error
// neither jumps nor, after an outlier, stays.
struct TelemetryJump {
    size_t row = 0;
    Vec2 jump_m{0, 0};  // site frame, the error after minus before
    double before_m = 0.0, after_m = 0.0;  // the error's size just before and after
};

struct Comparison {
    std::vector<AlignedRow> rows;        // every row the model reached, outliers included
    std::vector<TelemetryJump> jumps;    // steps of the error that stay (inlier rows only)
    // Rows (indices into `rows`) that depart from their neighbours' trend as
    // outliers do, but with many others close by: a fast-changing error, kept.
    std::vector<size_t> clustered;
    std::vector<size_t> unmatched;       // measured rows after the rehearsal stopped
    std::vector<size_t> outliers;        // measured rows flagged as outliers
    ErrorStats overall;
    std::vector<ErrorStats> per_command; // index = command (empty stats for commands without rows)
    NoiseEstimate noise;
};

struct CompareOptions {
    // A row is an outlier when its error departs from the median of its
    // neighbours' trend by more than max(outlier_sigmas * robust spread, floor).
    double outlier_sigmas = 10.0;
    double outlier_floor_m = 0.10;
    double outlier_floor_rad = deg_to_rad(3.0);
    int outlier_window = 5;  // neighbours on each side
    int outlier_cluster = 3;  // this many flagged within the window either side: kept (not glitches)
    // A jump: the median error of the jump_window rows after a row minus that
    // of the rows before is over max(jump_sigmas * noise, jump_floor_m), most
    // of it (70 %) in that one row, each side within 30 % of it of its median.
    int jump_window = 5;
    double jump_sigmas = 10.0;
    double jump_floor_m = 0.05;
};

Comparison compare(const Rehearsal& model, int commands, const std::vector<MeasuredPose>& measured,
                   const CompareOptions& options = {});

// The errors of one measured pose against the model's point (no outlier test).
AlignedRow align(const ModelPoint& model, const MeasuredPose& measured);

// The first row's roll or pitch against the settled start's, when the first
// row is at the start of command 0 (the rover has not moved): a sign
// flipped, or radians written as degrees, as the telemetry reader says of
// the heading. Plain sentences naming the column; empty when they agree.
std::vector<std::string> start_attitude_problems(const Comparison& c);

// Statistics of a subset of aligned rows (outliers are skipped).
ErrorStats error_stats(const std::vector<AlignedRow>& rows);

// ---- Growth: what an effect changes, per short segment ---------------------

// The step variables recorded during a rehearsal (a MotionEffects wrapper:
// it applies the wrapped effects, if any, and records what a custom formula
// would have seen at every step).
class StepRecorder final : public MotionEffects {
public:
    explicit StepRecorder(const MotionEffects* inner) : inner_(inner) {}
    void apply(const StepContext& ctx, StepMotion& motion) const override;

    struct Step {
        int command = 0;
        double progress = 0.0;      // at the step's start
        double wheel_m = 0.0;       // |commanded wheel distance| of the step (ARC)
        double turn_rad = 0.0;      // commanded heading change of the step (TURN)
        bool is_turn = false;
        StepVariables vars{};
        std::string material;       // under the rover reference point
    };
    const std::vector<Step>& steps() const { return steps_; }

private:
    const MotionEffects* inner_;
    mutable std::vector<Step> steps_;
};

// The error channels of growth, named after the custom-formula targets that
// act on them: along (along_rate, m/m), cross (lateral_rate, m/m), heading
// (yaw_rate, rad/m) in ARCs, and turn (turn_fraction) in turns in place.
enum class GrowthChannel { Along, Cross, Heading, Turn };
constexpr std::array<GrowthChannel, 4> kGrowthChannels = {GrowthChannel::Along, GrowthChannel::Cross,
                                                          GrowthChannel::Heading, GrowthChannel::Turn};
const char* channel_name(GrowthChannel c);    // "along", "cross", "heading", "turn"
const char* channel_target(GrowthChannel c);  // "along_rate", "lateral_rate", "yaw_rate", "turn_fraction"

// One segment of a command between two measured rows: the measured and the
// modelled motion over it, each in its own heading frame at the segment's
// start, so a heading error made earlier does not count as growth here.
struct GrowthSegment {
    int drive = 0;
    int command = 0;
    double p0 = 0.0, p1 = 0.0;  // progress at the segment's ends
    bool is_turn = false;
    double wheel_m = 0.0;       // commanded wheel distance (ARC), > 0
    double direction = 1.0;     // +1 forward, -1 reversing
    double turn_rad = 0.0;      // commanded heading change (TURN), signed
    // Residual rates (measured minus model), in the custom targets' units:
    // along: m per m in the direction of travel; cross: m to the left per m;
    // heading: rad per m; turn: fraction of the commanded turn.
    std::array<double, 4> rates{};   // indexed by GrowthChannel (Turn only in TURNs, others only in ARCs)
    std::vector<double> features;    // mean of each feature over the segment's steps
};

// The features a growth rate is correlated with: the step variables that
// describe the terrain and motion (degrees, not their radian twins),
// abs(slope_across), abs(curvature), and one 0/1 indicator mat_<name> per
// material of the drives. Each name is a valid custom-formula expression.
struct FeatureSet {
    std::vector<std::string> names;
    std::vector<int> variable;           // per name: index into step_variable_names(), or -1
    std::vector<std::string> materials;  // the indicators' materials, in names order after the variables
};
FeatureSet growth_features(const std::vector<std::string>& materials);

// Cuts each command into segments of about segment_m of wheel travel
// (segment_deg for turns) between measured rows, skipping outliers.
std::vector<GrowthSegment> growth_segments(const Comparison& c, const std::vector<StepRecorder::Step>& steps,
                                           const std::vector<Command>& commands, const FeatureSet& features,
                                           int drive = 0, double segment_m = 1.0, double segment_deg = 10.0);

}  // namespace traverse
