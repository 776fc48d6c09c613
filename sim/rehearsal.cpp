#include "sim/rehearsal.hpp"

#include "sim/clearance.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>

namespace traverse {
namespace {

// How far a wheel may sink into an obstacle before the drive counts as blocked.
constexpr double kBlockedDepthM = 0.005;
// A ledge counts as higher than a wheel's radius by more than this (a
// millimetre: a ledge of exactly the radius is rolled down).
constexpr double kLedgeSlackM = 0.001;
// Sub-steps: the finest motion a step is halved to, the wheel reach that
// converts a heading change to motion, and how far a contact direction may
// turn within a sub-step before it is halved again.
constexpr double kMinSubstepM = 0.001;
// A wheel coming down onto the ground under it within this of how high it was
// above that ground (Driver::rocks_onto).
constexpr double kRockToleranceM = 0.005;
// A contact this far from straight below the axle is an obstacle's edge or face.
const double kJamFaceAngleRad = deg_to_rad(30.0);
constexpr double kTurnReachM = 1.0;
const double kContactTurnCos = std::cos(deg_to_rad(10.0));

// Conditions that persist over many poses (Driver::conditions()).
struct Condition {
    uint32_t flag;
    Event::Kind kind;
    const char* code;
};
const Condition kConditions[] = {
    {kFlagTiltLimit, Event::Kind::Violation, "tilt"},
    {kFlagUnstable, Event::Kind::Violation, "unstable"},
    {kFlagHighCentre, Event::Kind::Violation, "high_centre"},
    {kFlagNotConverged, Event::Kind::Warning, "not_converged"},
    {kFlagJointLimit, Event::Kind::Warning, "joint_limit"},
    {kFlagLiftOff, Event::Kind::Info, "lift_off"},
};

// An obstacle's size for a message: "20 cm", "3.40 m".
std::string size_text(double m) {
    m = std::max(m, 0.0);
    char buf[64];
    if (m < 1.0) std::snprintf(buf, sizeof buf, "%.0f cm", 100.0 * m);
    else if (m < 50.0) std::snprintf(buf, sizeof buf, "%.2f m", m);
    else std::snprintf(buf, sizeof buf, "%.0f m", m);
    return buf;
}

// Beyond 50 m a step is no rock or ledge but most likely a no-data value
// (-9999, -32768) the DEM does not declare: the message says so, before its
// "; rehearsal stopped".
std::string with_nodata_note(std::string message, double size_m) {
    if (!(size_m >= 50.0)) return message;
    const std::string note = "; a height step this large is most likely a no-data value (such as -9999) that the "
                             "terrain file does not declare: declare it as the DEM's nodata";
    const size_t at = message.rfind("; rehearsal stopped");
    message.insert(at == std::string::npos ? message.size() : at, note);
    return message;
}

bool state_finite(const RoverState& s) {
    return std::isfinite(s.pose.x_m) && std::isfinite(s.pose.y_m) && std::isfinite(s.pose.yaw_rad) &&
           std::isfinite(s.z_m) && std::isfinite(s.roll_rad) && std::isfinite(s.pitch_rad) &&
           std::isfinite(s.rocker_rad) && std::isfinite(s.bogie_left_rad) && std::isfinite(s.bogie_right_rad);
}

class Driver {
public:
    Driver(const RoverModel& rover, const Terrain& terrain, const std::vector<Command>& commands,
           const RehearsalOptions& opt, Rehearsal& out)
        : rover_(rover), terrain_(terrain), commands_(commands), opt_(opt), out_(out) {
        for (const Command& c : commands)
            total_motion_ += c.kind == Command::Kind::Arc ? std::abs(c.length_m) / opt.step_m
                             : c.turn_absolute        ? 0.5 * kPi / opt.step_rad  // unknown until reached
                                                      : std::abs(c.turn_rad) / opt.step_rad;
    }

    // Settles the start and records sample 0. False when the start is unusable.
    bool start(Pose2 pose) {
        state_ = initial_guess(rover_, terrain_, pose);
        last_ = settle(rover_, terrain_, pose, state_, scratch_, opt_.settle);
        // A cold start may need a second pass from the settled guess.
        if (!last_.converged) last_ = settle(rover_, terrain_, pose, state_, scratch_, opt_.settle);
        record(0, 0.0, 0.0, 0.0);
        // A wheel placed where there is no terrain (past the map's edge, over
        // a hole) is the start's problem, whatever the settle made of the
        // others: with the wheels of one side on the ground it tips the rover
        // (the settled pose is kept, for the picture).
        const double c = std::cos(pose.yaw_rad), s = std::sin(pose.yaw_rad);
        const bool centre_on = terrain_.height_at(pose.x_m, pose.y_m).has_value();  // else check() says off_terrain
        for (int w = 0; w < kWheels && centre_on; ++w) {
            const Vec3& mount = rover_.wheels[w].centre_rover_m;
            const double x = pose.x_m + c * mount.x() - s * mount.y(), y = pose.y_m + s * mount.x() + c * mount.y();
            if (terrain_.height_at(x, y)) continue;
            const Vec3 at(x, y, state_.z_m);
            event_at(Event::Kind::Stop, -1, "hole", hole_message(w, at), at);
            return false;
        }
        return check(0, true);
    }

    // Continues from a recorded command start (rehearse_from).
    // The state and contacts are restored as recorded, not settled again, so
    // the continuation is the same computation as in the full run.
    void resume(const Sample& s, const SettleResult& contacts, const std::array<double, 2 * kWheels>& steep_top) {
        steep_top_ = steep_top;
        conditions_through_ = out_.samples.size() - 1;  // the samples kept were judged in the run they come from
        state_ = s.state;
        time_s_ = s.time_s;
        distance_m_ = s.distance_m;
        wheel_distance_m = s.wheel_distance_m;
        last_ = contacts;
        prev_origin_ = p_site_rover(state_);
    }

    // Drives command i. False when the drive must stop.
    bool drive(int i) {
        const Command& c = commands_[i];
        out_.command_first_sample.push_back(out_.samples.size() - 1);
        out_.command_start.push_back(state_);
        out_.command_start_contacts.push_back(last_);
        out_.command_start_steep.push_back(steep_top_);
        return c.kind == Command::Kind::Arc ? arc(i, c) : turn(i, c);
    }

    double wheel_distance_m = 0.0;
    const SettleResult& contacts() const { return last_; }
    const std::array<double, 2 * kWheels>& steep_top() const { return steep_top_; }

private:
    bool arc(int i, const Command& c) {
        const double L = std::abs(c.length_m);
        const double dir = c.length_m < 0 ? -1.0 : 1.0;
        const int n = std::max(1, int(std::ceil(L / opt_.step_m - 1e-9)));
        const double curvature = std::isfinite(c.radius_m) ? 1.0 / c.radius_m : 0.0;
        double prev_pitch = state_.pitch_rad, prev_roll = state_.roll_rad;
        for (int k = 1; k <= n; ++k) {
            const double done = L * (k - 1) / n;
            const double ds = L * k / n - done;  // wheel distance this step
            // Horizontal advance for a surface distance ds: the origin moves
            // along the chassis x axis, so use the pitch extrapolated to mid-step.
            const double pitch_mid = state_.pitch_rad + 0.5 * (state_.pitch_rad - prev_pitch);
            const double roll_mid = state_.roll_rad + 0.5 * (state_.roll_rad - prev_roll);
            StepMotion m;
            // The arc's radius is in the chassis plane (the wheels steer and
            // roll on the terrain): the rover turns ds / R about its own z
            // axis, the seed paper's heading rate from the wheel velocities
            // projected on the terrain (eq 6-7). With Z-Y-X angles (pitch nose
            // up) the body-z rate is r = cos(roll) cos(pitch) dyaw + sin(roll) dpitch, so
            //   dyaw = (ds / R - sin(roll) dpitch) / (cos(roll) cos(pitch)),
            // dpitch extrapolated from the last step: on a plane that is
            // cos(roll) / cos(pitch) times ds / R (a circle in the plane), on
            // a crater wall's contour 1 / cos(roll) (the wall's geodesic
            // curvature), ds / R on level ground.
            const double dpitch = state_.pitch_rad - prev_pitch;
            m.dyaw_rad = (dir * ds * curvature - std::sin(roll_mid) * dpitch) / (std::cos(roll_mid) * std::cos(pitch_mid));
            if (curvature == 0.0) m.dyaw_rad = 0.0;  // a straight ARC keeps its heading whatever the ground
            const double h = ds * std::cos(pitch_mid);
            // A chord of the circle (exact on flat ground) in the mid-step heading.
            const double chord = std::abs(m.dyaw_rad) > 1e-12 ? h * std::sin(0.5 * m.dyaw_rad) / (0.5 * m.dyaw_rad) : h;
            m.along_m = dir * chord;
            StepContext ctx = context(i, c, dir * ds, 0.0, curvature, done);
            ctx.command_progress = double(k - 1) / n;
            if (opt_.effects && !apply_effects(i, ctx, m, ds)) return false;
            prev_pitch = state_.pitch_rad;
            prev_roll = state_.roll_rad;
            if (!step(m, ds / rover_.drive_speed_mps)) return false;
            wheel_distance_m += step_fraction_ * ds;
            record(i, (k - 1 + step_fraction_) / n, step_fraction_ * ds / rover_.drive_speed_mps, 0.0);
            if (!check(i, false)) return false;
        }
        return true;
    }

    // TURN. A relative turn commands its angle: slip may leave it short (or
    // long). An absolute turn commands a heading: the rover closes the loop
    // on its heading (as MER's flight software does on its IMU), so it keeps
    // turning until it faces the target, whatever the slip -- slip costs
    // time, not the end heading. Progress is the fraction of the needed
    // heading change achieved.
    bool turn(int i, const Command& c) {
        if (c.turn_absolute) return turn_to_heading(i, c);
        const double total = c.turn_rad;
        const double A = std::abs(total);
        const int n = A < 1e-12 ? 0 : std::max(1, int(std::ceil(A / opt_.step_rad - 1e-9)));
        for (int k = 1; k <= n; ++k) {
            const double da = total * (double(k) / n) - total * (double(k - 1) / n);
            if (!turn_step(i, c, da, double(k - 1) / n, double(k) / n, nullptr)) return false;
        }
        if (n == 0) {  // a zero turn: one sample, no motion
            prev_origin_ = p_site_rover(state_);
            record(i, 1.0, 0.0, 0.0);
        }
        return true;
    }

    bool turn_to_heading(int i, const Command& c) {
        const double target = c.turn_rad;
        const double total = wrap_angle_rad(target - state_.pose.yaw_rad);
        const double A = std::abs(total), sign = total < 0 ? -1.0 : 1.0;
        constexpr double kReached = 1e-7;  // rad
        if (A < kReached) {  // already facing there: one sample, no motion
            prev_origin_ = p_site_rover(state_);
            record(i, 1.0, 0.0, 0.0);
            return true;
        }
        const int n = std::max(1, int(std::ceil(A / opt_.step_rad - 1e-9)));
        const double step = A / n;
        // Enough steps for any slip that still turns the rover (a quarter of
        // the commanded rate); beyond that the turn does not converge.
        const int max_steps = 4 * n + 64;
        double progress = 0.0;
        for (int k = 0; k < max_steps; ++k) {
            // The heading still to go, in the turn's direction (never back).
            const double remaining = sign * wrap_angle_rad(target - state_.pose.yaw_rad);
            if (remaining < kReached) return true;
            const double da = sign * std::min(step, remaining);
            if (!turn_step(i, c, da, progress, -1.0, &remaining)) return false;
            const double after = std::max(0.0, sign * wrap_angle_rad(target - state_.pose.yaw_rad));
            // Monotonic, so that (command, progress) names one pose.
            progress = after < kReached ? 1.0 : std::clamp(1.0 - after / A, progress, 1.0);
            out_.samples.back().progress = progress;
        }
        event(Event::Kind::Stop, i, "turn_not_converged",
              "the turn to heading " + std::to_string(int(std::lround(rad_to_deg(target)))) +
                  " deg does not get there (the effects model leaves less than a quarter of each turn step) at {at}; "
                  "rehearsal stopped");
        return false;
    }

    // One turn step of commanded angle da: effects, settle, record, check.
    // `limit` (absolute turns): the heading left to the target, which the
    // step may not pass.
    bool turn_step(int i, const Command& c, double da, double progress_before, double progress_after,
                   const double* limit) {
        StepMotion m;
        m.dyaw_rad = da;
        StepContext ctx = context(i, c, 0.0, da, 0.0, 0.0);
        ctx.command_progress = progress_before;
        if (opt_.effects && !apply_effects(i, ctx, m, std::abs(da) * 2.0)) return false;
        if (limit && m.dyaw_rad * (da < 0 ? -1.0 : 1.0) > *limit) m.dyaw_rad = (da < 0 ? -1.0 : 1.0) * *limit;
        const double dt = std::abs(da) / rover_.turn_rate_radps;
        if (!step(m, dt)) return false;
        const double progress =
            progress_after < 0 ? progress_before : progress_before + step_fraction_ * (progress_after - progress_before);
        record(i, progress, step_fraction_ * dt, step_fraction_ * std::abs(da));
        return check(i, false);
    }

    // Runs the effects on a step's motion and checks what they return: a
    // formula that divides by zero or explodes must be named as the cause,
    // not surface later as a NaN in the rover state.
    bool apply_effects(int i, const StepContext& ctx, StepMotion& m, double nominal_m) {
        opt_.effects->apply(ctx, m);
        const double moved = std::hypot(m.along_m, m.left_m);
        if (std::isfinite(m.along_m) && std::isfinite(m.left_m) && std::isfinite(m.dyaw_rad) &&
            moved <= 10.0 * nominal_m + 0.05 && std::abs(m.dyaw_rad) <= 0.5)
            return true;
        char buf[240];
        std::snprintf(buf, sizeof buf,
                      "the effects model gave a %s step (along %.3g m, left %.3g m, heading %.3g rad for a %.3g m "
                      "command step) at {at}: check its custom formulas and parameters; rehearsal stopped",
                      std::isfinite(moved + m.dyaw_rad) ? "implausible" : "non-finite", m.along_m, m.left_m,
                      m.dyaw_rad, nominal_m);
        event(Event::Kind::Stop, i, "effects", buf);
        return false;
    }

    StepContext context(int i, const Command& c, double ds, double da, double curvature, double done) const {
        StepContext ctx;
        ctx.command = &c;
        ctx.command_index = i;
        ctx.wheel_step_m = ds;
        ctx.turn_step_rad = da;
        ctx.curvature_1pm = curvature;
        ctx.speed_mps = rover_.drive_speed_mps;
        ctx.command_distance_m = done;
        ctx.total_distance_m = wheel_distance_m;
        ctx.state = &state_;
        ctx.contacts = &last_;
        ctx.terrain = &terrain_;
        ctx.rover = &rover_;
        return ctx;
    }

    // Applies a horizontal motion in the mid-step heading frame and settles.
    //
    // Sub-stepping: where the configuration changes fast within the step --
    // a wheel moves much further than the step, starts or stops touching,
    // starts to sink, or its contact turns (onto an edge, a face) -- the step
    // is halved, down to kMinSubstepM of motion. The verdicts are taken at
    // that resolution, so they do not depend on the rehearsal's step: a wheel
    // that still jumps onto the ground within kMinSubstepM is a discontinuity
    // (blocked up, or a drop); one pushed against a contact steeper than
    // kMaxClimbAngleRad from straight below its centre is blocked; one going
    // down beside a contact level with its axle drops; one pressed into a
    // face the suspension cannot lift it onto is jammed (blocked). The output
    // keeps one sample per rehearsal step (docs/kinematics.md).
    bool step(const StepMotion& m, double /*dt*/) {
        prev_origin_ = p_site_rover(state_);
        jumped_wheel_ = -1;
        blocked_wheel_ = -1;
        touch_.set = false;
        hole_wheel_ = -1;
        climbed_wall_ = false;
        dropped_wheel_ = -1;
        ledge_.set = false;
        rocks_.clear();
        step_fraction_ = 1.0;
        driven_ = 0.0;
        for (int w = 0; w < kWheels; ++w) {
            centre_before_[w] = last_.wheels[w].centre_m;
            contact_before_[w] = last_.wheels[w].in_contact && last_.wheels[w].has_surface
                                     ? last_.wheels[w].point_m.z()
                                     : std::numeric_limits<double>::quiet_NaN();
        }
        const RoverState s0 = state_;
        const SettleResult c0 = last_;
        advance(m, 0);
        if (jumped_wheel_ < 0 && blocked_wheel_ < 0 && dropped_wheel_ < 0 && hole_wheel_ < 0) find_keepout_entry(m, s0, c0);
        return true;
    }

    bool in_keepout(const RoverState& s) const {
        if (!opt_.keepout) return false;
        for (const Zone& z : *opt_.keepout)
            if (contains(z, Vec2(s.pose.x_m, s.pose.y_m))) return true;
        return false;
    }

    // A step that takes the rover centre into a keep-out zone ends where it
    // enters (bisection to 0.1 mm of motion), so that the stop is the same
    // at every step size; step_fraction_ is the part of the step driven.
    void find_keepout_entry(const StepMotion& m, const RoverState& s0, const SettleResult& c0) {
        if (!in_keepout(state_) || in_keepout(s0)) return;
        const double nominal = std::hypot(m.along_m, m.left_m) + std::abs(m.dyaw_rad) * kTurnReachM;
        RoverState s_in = state_;
        SettleResult c_in = last_;
        double lo = 0.0, hi = 1.0;  // outside at lo, inside at hi
        for (int it = 0; it < 30 && (hi - lo) * nominal > 1e-4; ++it) {
            const double f = 0.5 * (lo + hi);
            state_ = s0;
            last_ = c0;
            move_and_settle({f * m.along_m, f * m.left_m, f * m.dyaw_rad});
            if (in_keepout(state_)) {
                hi = f;
                s_in = state_;
                c_in = last_;
            } else {
                lo = f;
            }
        }
        state_ = s_in;
        last_ = c_in;
        step_fraction_ = hi;
    }

    // The terrain height under wheel w before the step (for messages only:
    // not paid on every step).
    double ground_before(int w) const {
        // The ground it stood on: the lower of the surface under its centre
        // and its contact. (Under an overhang the highest surface over the
        // wheel is the ledge above it; on a rounded rock's flank the contact
        // is already partway up.)
        const Vec3& c = centre_before_[w];
        const double under = terrain_.height_at(c.x(), c.y()).value_or(c.z() - rover_.wheel_radius_m);
        return std::isfinite(contact_before_[w]) ? std::min(under, contact_before_[w]) : under;
    }

    void move_and_settle(const StepMotion& m) {
        const double yaw_mid = state_.pose.yaw_rad + 0.5 * m.dyaw_rad;
        const double c = std::cos(yaw_mid), s = std::sin(yaw_mid);
        Pose2 p = state_.pose;
        p.x_m += c * m.along_m - s * m.left_m;
        p.y_m += s * m.along_m + c * m.left_m;
        p.yaw_rad = wrap_angle_rad(p.yaw_rad + m.dyaw_rad);
        last_ = settle(rover_, terrain_, p, state_, scratch_, opt_.settle);
    }

    // A wheel pressed deeper than kBlockedDepthM into an edge or face (its
    // contact more than kJamFaceAngleRad from straight below): an obstacle
    // the suspension cannot lift it onto. Pressed into gentle ground it is the
    // solver's compromise where the contacts conflict (not_converged).
    static bool jammed(const WheelContact& wc) {
        return wc.has_surface && wc.gap_m < -kBlockedDepthM && wc.normal.z() < std::cos(kJamFaceAngleRad);
    }

    // A wheel that jumps into the air is the rover rocking onto another set
    // of wheels where a joint is at its limit (the others hold it up). One
    // that was in the air and comes down onto the ground right under it --
    // falling no further than its lowest point was above that ground, within
    // kRockToleranceM (the ground under it moves a little as it does) -- is
    // the rover rocking onto it: a stiff bogie on bumps tips the chassis a
    // few degrees at once. Not a ledge: that needs the ground to fall away
    // under a wheel on it (one hanging on an edge is touching it). (A rock
    // that lets a wheel down further than its radius is still a drop, see
    // advance().)
    bool rocks_onto(const WheelContact& a, const WheelContact& b) const {
        if (!a.has_surface || a.gap_m <= opt_.settle.contact_gap_m) return false;
        const double down = a.centre_m.z() - b.centre_m.z();
        const auto ground = terrain_.height_at(a.centre_m.x(), a.centre_m.y());
        if (down <= 0 || !ground) return false;
        const double above = a.centre_m.z() - rover_.wheel_radius_m - *ground;  // vertically, the wheel's lowest point
        return down <= above + kRockToleranceM;
    }

    // The angle the chassis' z axis turns through from s0 to s1.
    static double tip_rad(const RoverState& s0, const RoverState& s1) {
        const Vec3 z0 = R_site_rover(s0).col(2), z1 = R_site_rover(s1).col(2);
        return std::atan2(z0.cross(z1).norm(), z0.dot(z1));
    }

    // The horizontal motion of a point carried rigidly with the rover by m.
    static Vec2 commanded_motion(const RoverState& s, const StepMotion& m, const Vec3& point) {
        const double yaw_mid = s.pose.yaw_rad + 0.5 * m.dyaw_rad;
        const double c = std::cos(yaw_mid), sn = std::sin(yaw_mid);
        const Vec2 r(point.x() - s.pose.x_m, point.y() - s.pose.y_m);
        return Vec2(c * m.along_m - sn * m.left_m, sn * m.along_m + c * m.left_m) + m.dyaw_rad * Vec2(-r.y(), r.x());
    }

    void advance(const StepMotion& m, int depth) {
        const RoverState s0 = state_;
        const SettleResult c0 = last_;
        move_and_settle(m);
        const double nominal = std::hypot(m.along_m, m.left_m) + std::abs(m.dyaw_rad) * kTurnReachM;
        double worst = 0.0;
        bool changed = false;
        for (int w = 0; w < kWheels; ++w) {
            const WheelContact& a = c0.wheels[w];
            const WheelContact& b = last_.wheels[w];
            worst = std::max(worst, (b.centre_m - a.centre_m).norm());
            changed |= a.in_contact != b.in_contact;
            changed |= a.in_contact && b.in_contact && a.normal.dot(b.normal) < kContactTurnCos;
            // A wheel starting to sink into the terrain (a contact the solver cannot meet).
            changed |= b.has_surface && b.gap_m < -kBlockedDepthM && !(a.has_surface && a.gap_m < -kBlockedDepthM);
        }
        const bool fast = worst > 2.0 * nominal + 0.002;
        if ((fast || changed) && nominal > 2.0 * kMinSubstepM && depth < 16) {
            state_ = s0;
            last_ = c0;
            const StepMotion half{0.5 * m.along_m, 0.5 * m.left_m, 0.5 * m.dyaw_rad};
            advance(half, depth + 1);
            if (jumped_wheel_ >= 0 || blocked_wheel_ >= 0 || dropped_wheel_ >= 0 || hole_wheel_ >= 0) return;
            advance(half, depth + 1);
            return;
        }
        // What a wheel meets within the finest sub-step decides, not where the
        // solver puts it at its end: a face taller than the axle is met at
        // the axle's height, square on, yet the solver may lift the wheel
        // straight onto its top edge (2.8 cm within 1.25 mm of driving, a
        // contact 82 degrees from below that looks climbable). Each wheel
        // that met something new (its contact turned or it moved fast) is
        // swept from where it was along its mount's motion; pushed into a
        // first contact steeper than kMaxClimbAngleRad it is blocked there,
        // and the rover stays where the sub-step began (docs/kinematics.md).
        for (int w = 0; w < kWheels && blocked_wheel_ < 0; ++w) {
            const WheelContact& a = c0.wheels[w];
            const WheelContact& b = last_.wheels[w];
            const bool turned = a.in_contact != b.in_contact ||
                                (a.in_contact && b.in_contact && a.normal.dot(b.normal) < kContactTurnCos);
            if (!turned && (b.centre_m - a.centre_m).norm() <= 2.0 * nominal + 0.002) continue;
            const std::optional<SurfacePoint> touch = first_touch(w, s0, c0, m);
            if (!touch || touch->direction.z() >= std::cos(kMaxClimbAngleRad)) continue;
            const Vec2 nh(touch->direction.x(), touch->direction.y());
            const Vec2 push = commanded_motion(s0, m, a.centre_m);
            if (push.dot(nh) >= -0.1 * push.norm() * nh.norm()) continue;
            state_ = s0;
            last_ = c0;
            step_fraction_ = driven_;
            blocked_wheel_ = w;
            touch_ = {true, touch->point_m, touch->direction};
            return;
        }
        // A wheel whose centre passes over a gap in a height grid's data
        // between two sub-step ends is over a hole there, however short the
        // gap (a single missing 2 cm cell was driven over at 5 cm steps).
        // The rover stops where the wheel's centre reaches the gap (the
        // sub-step cut there), so the stop is the same at every step size.
        // Of several wheels, the one that reaches its gap first.
        const double leaf = std::ldexp(1.0, -depth);  // of the whole step
        int first_gap = -1;
        double first_f = 2.0;
        Vec2 first_at(0, 0);
        for (int w = 0; w < kWheels; ++w) {
            const Vec2 from = c0.wheels[w].centre_m.head<2>(), to = last_.wheels[w].centre_m.head<2>();
            const std::optional<Terrain::Gap> gap = terrain_.gap_along(from, to, &gap_hint_[w]);
            if (!gap) continue;
            const double f = (to - from).norm() > 0 ? (gap->before_m - from).norm() / (to - from).norm() : 0.0;
            if (f < first_f) {
                first_f = f;
                first_gap = w;
                first_at = gap->at_m;
            }
        }
        if (first_gap >= 0) {
            const double f = first_f;
            state_ = s0;
            last_ = c0;
            if (f > 0) move_and_settle({f * m.along_m, f * m.left_m, f * m.dyaw_rad});
            step_fraction_ = driven_ + f * leaf;
            hole_wheel_ = first_gap;
            hole_at_ = Vec3(first_at.x(), first_at.y(), c0.wheels[first_gap].centre_m.z() - rover_.wheel_radius_m);
            return;
        }
        // Off a ledge higher than its radius a wheel leaves the edge for
        // ground more than a radius below it: its contact falls that far
        // within the finest sub-step, however briefly the contact was at
        // the axle's level (a vertical 14 cm ledge puts it there for 20 um
        // of driving, which a sub-step end rarely meets). Rolling down a
        // lower ledge, the contact steps from the edge to the floor, less
        // than a radius down.
        for (int w = 0; w < kWheels && blocked_wheel_ < 0 && dropped_wheel_ < 0; ++w) {
            const WheelContact& a = c0.wheels[w];
            const WheelContact& b = last_.wheels[w];
            const bool b_touches = b.in_contact || (b.has_surface && b.gap_m <= opt_.settle.contact_gap_m);
            // Leaving the edge: it lies behind the wheel along the drive's
            // push, and the wheel lands beyond it (not a wheel coming down
            // beside a wall it touched).
            const Vec2 push = commanded_motion(s0, m, a.centre_m);
            const bool leaving = Vec2(a.normal.x(), a.normal.y()).dot(push) > 0.0 &&
                                 (b.point_m - a.point_m).head<2>().dot(push) > 0.0;
            if (a.in_contact && a.has_surface && b_touches && leaving &&
                a.point_m.z() - b.point_m.z() > rover_.wheel_radius_m + kLedgeSlackM && b.centre_m.z() < a.centre_m.z()) {
                dropped_wheel_ = w;
                ledge_ = {true, a.point_m};
            }
        }
        // At the finest resolution a wheel may still move fast: rolling up or
        // down a face just inside the climbing limit raises it up to
        // 1 / cos(kMaxClimbAngleRad) times the motion. Further than that is a
        // discontinuity: the solution jumped onto something or off it, or
        // the rover rocked onto another set of wheels (below).
        const double jump_limit = 2.0 * nominal / std::cos(kMaxClimbAngleRad) + 0.005;
        if (worst > jump_limit && jumped_wheel_ < 0) {
            // Every wheel that jumped is judged: one landing on something
            // that is not the ground it was above is a jump, even where
            // another wheel's jump is the rover rocking.
            int rock_w = -1;
            bool rock_lands = false;
            double rock_d = 0.0;
            for (int w = 0; w < kWheels; ++w) {
                const WheelContact& a = c0.wheels[w];
                const WheelContact& b = last_.wheels[w];
                const double d = (b.centre_m - a.centre_m).norm();
                if (d <= jump_limit) continue;
                const bool lands = b.has_surface && b.gap_m <= opt_.settle.contact_gap_m;
                const bool rocks = !lands || rocks_onto(a, b);
                // Coming down further than its radius a wheel falls, as off
                // a ledge higher than that: a drop, rocking or not.
                const bool falls = lands && a.centre_m.z() - b.centre_m.z() > rover_.wheel_radius_m;
                if (!rocks || falls) {
                    if (jumped_wheel_ < 0 || d > (last_.wheels[jumped_wheel_].centre_m -
                                                  c0.wheels[jumped_wheel_].centre_m).norm()) {
                        jumped_wheel_ = w;
                        jump_m_ = b.centre_m.z() - a.centre_m.z();
                        jump_rocks_ = rocks;
                        jump_above_m_ = a.gap_m;
                    }
                } else if (d > rock_d) {
                    rock_w = w;
                    rock_lands = lands;
                    rock_d = d;
                }
            }
            if (jumped_wheel_ < 0 && rock_w >= 0) {
                const WheelContact& b = last_.wheels[rock_w];
                rocks_.push_back({rock_w, rock_lands, tip_rad(s0, state_), rock_lands ? b.point_m : b.centre_m});
            }
        }
        // A wheel pressed into an edge or face that no suspension motion lifts
        // it out of (the contact equations have no solution with it on the
        // surface): a jam (see jammed()).
        if (!last_.converged)
            for (int w = 0; w < kWheels && blocked_wheel_ < 0; ++w)
                if (jammed(last_.wheels[w])) blocked_wheel_ = w;
        // A wheel pushed into a contact steeper than kMaxClimbAngleRad from
        // straight below its axle is blocked; one going down beside a contact
        // level with its axle has left a ledge higher than its radius (rolling
        // off a lower one it meets the ground before the contact gets there).
        for (int w = 0; w < kWheels && blocked_wheel_ < 0 && dropped_wheel_ < 0; ++w) {
            const WheelContact& b = last_.wheels[w];
            // Touching or pressed in (a contact the solver could not meet is not in_contact).
            const bool touching = b.in_contact || (b.has_surface && b.gap_m <= opt_.settle.contact_gap_m);
            const Vec3 u = b.centre_m - c0.wheels[w].centre_m;  // this wheel's motion
            // Going down beside a contact steeper than kSteepFaceRad: off a
            // ledge of height h the centre comes down h - r (1 - cos) of it
            // (circling a vertical edge, or sliding down a steep wall), so
            // more than r cos(kSteepFaceRad) is a ledge higher than the
            // radius: a drop, whatever the wall's angle past the limit.
            // Counted while it goes down faster than half its motion (down a
            // face, not rubbing along a wall the rover passes); kept through
            // pauses and rises of a few millimetres (another wheel rocking
            // the chassis); forgotten off the face.
            const bool steep = touching && b.normal.z() < std::cos(kSteepFaceRad);
            if (steep && u.z() < -0.5 * nominal) {
                // Where the contact turned past the angle: r cos(angle) above
                // the edge it hangs on (the step before may be well before it).
                if (!std::isfinite(steep_top_[w]))
                    steep_top_[w] = std::min(c0.wheels[w].centre_m.z(),
                                             b.point_m.z() + rover_.wheel_radius_m * std::cos(kSteepFaceRad));
                if (steep_top_[w] - b.centre_m.z() > rover_.wheel_radius_m * std::cos(kSteepFaceRad)) {
                    dropped_wheel_ = w;
                    continue;
                }
            } else if (!steep || (std::isfinite(steep_top_[w]) && b.centre_m.z() > steep_top_[w] + 0.003)) {
                steep_top_[w] = std::numeric_limits<double>::quiet_NaN();
            }
            // Going up beside a contact steeper than kSteepFaceRad, the same
            // rule upwards: onto an obstacle of height h, vertical or steeper
            // than that, the centre rises h - r (1 - cos) while its contact
            // is steeper (over the edge of a vertical face, or sliding up a
            // DEM's 84- or 76-degree "wall"); more than r (cos(kSteepFaceRad) -
            // cos(kMaxClimbAngleRad)) is an obstacle higher than one wheel can
            // climb (0.91 r): blocked, whatever the wall's angle past 70
            // degrees and whatever the DEM's cell size.
            double& climb_from = steep_top_[kWheels + w];
            if (steep && u.z() > 0.5 * nominal) {
                if (!std::isfinite(climb_from)) climb_from = c0.wheels[w].centre_m.z();
                const Vec2 nh(b.normal.x(), b.normal.y());
                const Vec2 push = commanded_motion(s0, m, c0.wheels[w].centre_m);
                if (b.centre_m.z() - climb_from >
                        rover_.wheel_radius_m * (std::cos(kSteepFaceRad) - std::cos(kMaxClimbAngleRad)) + kLedgeSlackM &&
                    push.dot(nh) < -0.1 * push.norm() * nh.norm()) {
                    blocked_wheel_ = w;
                    climbed_wall_ = true;
                    continue;
                }
            } else if (!steep || (std::isfinite(climb_from) && b.centre_m.z() < climb_from - 0.003)) {
                climb_from = std::numeric_limits<double>::quiet_NaN();
            }
            // Pushed into such a face the suspension may take the push
            // instead of the wheel rising (the bogie swings back, the chassis
            // tips): the face's own height decides then -- where it stops
            // being steeper than 70 degrees, walked in 5 mm steps from the
            // contact for up to a wheel radius (a rock's steep foot, as a
            // gridded dome has, is climbed when it is low enough).
            if (steep) {
                const Vec2 nh(b.normal.x(), b.normal.y());
                const Vec2 push = commanded_motion(s0, m, c0.wheels[w].centre_m);
                if (nh.norm() > 1e-9 && push.dot(nh) < -0.1 * push.norm() * nh.norm()) {
                    const Vec2 into = -nh.normalized();
                    constexpr double kWalkM = 0.005;
                    const double rise = kWalkM * std::tan(kSteepFaceRad);
                    // Up the face to where it stops being steep, and down it
                    // (back towards the wheel) to its foot: on a slope the
                    // foot is higher than the ground under the wheel.
                    double top = b.point_m.z(), prev = top;
                    for (double d = kWalkM; d <= rover_.wheel_radius_m + 1e-9; d += kWalkM) {
                        const auto h = terrain_.height_at(b.point_m.x() + d * into.x(), b.point_m.y() + d * into.y());
                        if (!h) break;
                        if (*h - prev < rise && d > kWalkM) break;  // the face ends
                        prev = *h;
                        top = std::max(top, *h);
                    }
                    double foot = b.point_m.z();
                    prev = std::numeric_limits<double>::quiet_NaN();
                    for (double d = 0.0; d <= rover_.wheel_radius_m + 1e-9; d += kWalkM) {
                        const auto h = terrain_.height_at(b.point_m.x() - d * into.x(), b.point_m.y() - d * into.y());
                        if (!h) break;
                        if (std::isfinite(prev) && prev - *h < rise && d > kWalkM) break;  // below the foot
                        prev = *h;
                        foot = std::min(foot, *h);
                    }
                    if (top - foot > climb_limit_m() + kLedgeSlackM) {
                        blocked_wheel_ = w;
                        climbed_wall_ = true;
                        continue;
                    }
                }
            }
            if (!touching || b.normal.z() >= std::cos(kMaxClimbAngleRad)) continue;
            // Where the drive pushes it: its mount carried rigidly with the
            // commanded motion (the solver may slide a frictionless wheel up
            // a wall it is pushed into; gravity would not).
            const Vec2 nh(b.normal.x(), b.normal.y());
            const Vec2 push = commanded_motion(s0, m, c0.wheels[w].centre_m);
            if (push.dot(nh) < -0.1 * push.norm() * nh.norm()) blocked_wheel_ = w;
        }
        driven_ += leaf;
        // A stop found in this sub-step: the step was driven up to its end.
        if (blocked_wheel_ >= 0 || dropped_wheel_ >= 0 || jumped_wheel_ >= 0) step_fraction_ = driven_;
    }

    // The first surface wheel w sinks into when swept from its centre at the
    // sub-step's start along its mount's commanded motion m (along its
    // contact's tangent plane when it touched, so the ground it rolls on is
    // not met), to 0.1 mm of the motion; nullopt when it meets nothing.
    std::optional<SurfacePoint> first_touch(int w, const RoverState& s0, const SettleResult& c0,
                                            const StepMotion& m) const {
        const WheelContact& a = c0.wheels[w];
        const Vec2 push = commanded_motion(s0, m, a.centre_m);
        Vec3 d(push.x(), push.y(), 0.0);
        if (a.in_contact) d -= a.normal * a.normal.dot(d);
        const double length = d.norm();
        if (length < 1e-7) return std::nullopt;
        const double r = rover_.wheel_radius_m;
        constexpr double kSinkM = 2e-5;  // deeper than the solver's tolerance, far less than an obstacle
        auto sunk = [&](double t, SurfacePoint* sp) {
            *sp = terrain_.closest_point(a.centre_m + t * d, r);
            return sp->found && sp->distance_m < r - kSinkM;
        };
        SurfacePoint sp, at;
        if (sunk(0.0, &sp) || !sunk(1.0, &at)) return std::nullopt;
        double lo = 0.0, hi = 1.0;
        while ((hi - lo) * length > 1e-4) {
            const double mid = 0.5 * (lo + hi);
            if (sunk(mid, &sp)) {
                hi = mid;
                at = sp;
            } else {
                lo = mid;
            }
        }
        return at;
    }

    void record(int command, double progress, double dt, double /*turned*/) {
        Sample s;
        time_s_ += dt;
        if (!out_.samples.empty()) distance_m_ += (p_site_rover(state_) - prev_origin_).norm();
        s.time_s = time_s_;
        s.command = command;
        s.progress = progress;
        s.distance_m = distance_m_;
        s.wheel_distance_m = wheel_distance_m;
        s.state = state_;
        for (int w = 0; w < kWheels; ++w) {
            const WheelContact& wc = last_.wheels[w];
            s.contact_m[w] = wc.has_surface ? wc.point_m : Vec3(wc.centre_m - Vec3(0, 0, rover_.wheel_radius_m));
            if (wc.in_contact) s.contact_mask |= uint8_t(1u << w);
        }
        s.flags = last_.flags;
        const BodyClearance bc = body_clearance(rover_, terrain_, state_);
        s.clearance_m = bc.min_m;
        clearance_at_ = bc.at_m;
        if (bc.min_m < 0.0) s.flags |= kFlagHighCentre;
        out_.samples.push_back(s);
        ++steps_;
        if (opt_.progress && total_motion_ > 0 && steps_ % 256 == 0)
            opt_.progress(std::min(1.0, steps_ / total_motion_));
    }

    void event(Event::Kind kind, int command, std::string code, std::string message) {
        event_at(kind, command, std::move(code), std::move(message), p_site_rover(state_));
    }
    void event_at(Event::Kind kind, int command, std::string code, std::string message, const Vec3& at_m) {
        out_.events.push_back({kind, command, out_.samples.size() - 1, std::move(code), std::move(message), at_m});
    }

    // The terrain's highest and lowest points on the 0.5 m from p along dir.
    std::pair<double, double> height_range_ahead(const Vec3& p, Vec2 dir) const {
        double top = -std::numeric_limits<double>::infinity(), low = std::numeric_limits<double>::infinity();
        for (double d = 0.0; d <= 0.5 + 1e-9; d += 0.01)
            if (const auto h = terrain_.height_at(p.x() + d * dir.x(), p.y() + d * dir.y())) {
                top = std::max(top, *h);
                low = std::min(low, *h);
            }
        return {top, low};
    }

    Vec2 heading_dir() const { return Vec2(std::cos(state_.pose.yaw_rad), std::sin(state_.pose.yaw_rad)); }

    double climb_limit_m() const { return rover_.wheel_radius_m * (1.0 - std::cos(kMaxClimbAngleRad)); }

    // "wheel lf is blocked by a 20 cm step or rock ...": the obstacle's real
    // height, from the terrain ahead of the wheel, not from how far it moved.
    std::string blocked_message(int w) const {
        WheelContact wc = last_.wheels[w];
        if (blocked_wheel_ < 0 && jumped_wheel_ == w) {  // it would have jumped up onto it
            Vec2 ahead(wc.point_m.x() - wc.centre_m.x(), wc.point_m.y() - wc.centre_m.y());
            if (ahead.norm() < 1e-6) ahead = heading_dir();
            const double size = height_range_ahead(centre_before_[w] - Vec3(0, 0, rover_.wheel_radius_m),
                                                   ahead.normalized()).first - ground_before(w);
            char buf[800];
            std::snprintf(buf, sizeof buf,
                          "wheel %s is blocked by a %s step or rock at {at}: the suspension would have to lift it "
                          "%.0f cm onto it within a few millimetres of driving, which it cannot do (a discontinuity, "
                          "not a climb); rehearsal stopped",
                          kWheelNames[w], size_text(size).c_str(), 100.0 * jump_m_);
            return with_nodata_note(buf, size);
        }
        if (touch_.set) {  // met within a sub-step (advance()): what it ran into
            wc.point_m = touch_.point_m;
            wc.normal = touch_.direction;
            wc.gap_m = 0.0;
        }
        Vec2 ahead(wc.point_m.x() - wc.centre_m.x(), wc.point_m.y() - wc.centre_m.y());
        if (ahead.norm() < 1e-6) ahead = heading_dir();
        const double size = height_range_ahead(wc.point_m, ahead.normalized()).first - ground_before(w);
        const double angle = std::acos(std::clamp(wc.normal.z(), -1.0, 1.0));
        char buf[800];
        if (climbed_wall_ && w == blocked_wheel_) {
            std::snprintf(buf, sizeof buf,
                          "wheel %s is blocked by a %s step or rock at {at}: its face is steeper than %.0f deg "
                          "(contact %.0f deg from straight below the axle) and higher than the %.1f cm this model can "
                          "climb; rehearsal stopped",
                          kWheelNames[w], size_text(size).c_str(), rad_to_deg(kSteepFaceRad), rad_to_deg(angle),
                          100.0 * climb_limit_m());
            return with_nodata_note(buf, size);
        }
        if (angle < kMaxClimbAngleRad) {
            std::snprintf(buf, sizeof buf,
                          "wheel %s is blocked by a %s step or rock at {at}: pressed %.0f mm into it (contact %.0f "
                          "deg from straight below the axle), the suspension cannot lift it onto the obstacle while "
                          "the other wheels keep the ground (a kinematic jam: this model has no wheel traction to "
                          "push it up); rehearsal stopped",
                          kWheelNames[w], size_text(size).c_str(), std::max(0.0, -1000.0 * wc.gap_m) + 0.0,
                          rad_to_deg(angle));
            return with_nodata_note(buf, size);
        }
        std::snprintf(buf, sizeof buf,
                      "wheel %s is blocked by a %s step or rock at {at}: its contact is %.0f deg from straight "
                      "below the axle, beyond the %.0f deg this model can roll up (a vertical step of %.1f cm for "
                      "this wheel); rehearsal stopped",
                      kWheelNames[w], size_text(size).c_str(), rad_to_deg(angle), rad_to_deg(kMaxClimbAngleRad),
                      100.0 * climb_limit_m());
        return with_nodata_note(buf, size);
    }

    // "wheel lf drops off a 20 cm ledge ...": from the edge the wheel hangs
    // on down to the ground beyond it.
    std::string drop_message(int w) const {
        WheelContact wc = last_.wheels[w];
        Vec2 beyond(wc.centre_m.x() - wc.point_m.x(), wc.centre_m.y() - wc.point_m.y());
        if (ledge_.set) {  // left the edge within a sub-step (advance()): from the edge to where it landed
            beyond = Vec2(wc.point_m.x() - ledge_.edge_m.x(), wc.point_m.y() - ledge_.edge_m.y());
            wc.point_m = ledge_.edge_m;
        }
        if (beyond.norm() < 1e-6) beyond = heading_dir();
        beyond.normalize();
        // The ledge's top: the highest ground within a wheel radius behind the edge.
        double top = wc.point_m.z();
        for (double d = 0.0; d <= rover_.wheel_radius_m + 1e-9; d += 0.01)
            if (const auto h = terrain_.height_at(wc.point_m.x() - d * beyond.x(), wc.point_m.y() - d * beyond.y()))
                top = std::max(top, *h);
        const double depth = top - height_range_ahead(wc.point_m, beyond).second;
        char buf[800];
        std::snprintf(buf, sizeof buf,
                      "wheel %s drops off a %s ledge at {at}: higher than it can roll down (its radius, %.0f "
                      "cm); rehearsal stopped",
                      kWheelNames[w], size_text(depth).c_str(), 100.0 * rover_.wheel_radius_m);
        return with_nodata_note(buf, depth);
    }

    // "wheel lf is off the edge of the terrain" or "over a hole in it": the
    // map's x-y bounds tell which (a wheel over missing data inside them).
    std::string hole_message(int w, const Vec3& at) const {
        const Vec3 lo = terrain_.min_m(), hi = terrain_.max_m();
        const bool inside = at.x() > lo.x() && at.x() < hi.x() && at.y() > lo.y() && at.y() < hi.y();
        return std::string("wheel ") + kWheelNames[w] +
               (inside ? " is over a hole in the terrain (no surface under it: missing data or a gap in the mesh) at "
                         "{at}; rehearsal stopped"
                       : " is off the edge of the terrain at {at}; rehearsal stopped");
    }

    // Checks the last sample; records events. False when the drive must stop.
    bool check(int command, bool at_start) {
        Sample& s = out_.samples.back();
        // "{at}" is replaced by the position in the user's frame (event_text()).
        const std::string where = at_start ? std::string("at the start {at}") : std::string("at {at}");
        const int who = at_start ? -1 : command;  // the start pose's problems are the start's
        if (!state_finite(state_)) {
            event(Event::Kind::Stop, who, "nan",
                  "the rover state became non-finite (NaN) at step " + std::to_string(out_.samples.size() - 1) +
                      "; rehearsal stopped");
            return false;
        }
        if (last_.flags & kFlagOffTerrain) {  // settle found no terrain under the rover or a wheel
            if (!terrain_.height_at(state_.pose.x_m, state_.pose.y_m)) {
                // Inside the map with its wheels on the ground: a gap in the
                // data under the body (a void of a stereo DEM), not the edge.
                const Vec3 lo = terrain_.min_m(), hi = terrain_.max_m();
                bool wheels_down = true;
                for (const WheelContact& wc : last_.wheels)
                    wheels_down = wheels_down && wc.has_surface && terrain_.height_at(wc.centre_m.x(), wc.centre_m.y());
                const bool inside = state_.pose.x_m > lo.x() && state_.pose.x_m < hi.x() && state_.pose.y_m > lo.y() &&
                                    state_.pose.y_m < hi.y();
                event(Event::Kind::Stop, who, "off_terrain",
                      inside && wheels_down
                          ? "the rover's centre is over a gap in the terrain (no surface: a hole in the mesh or missing "
                            "DEM cells) " + where + ", its wheels beside it on the ground: the body's clearance there is "
                            "unknown; rehearsal stopped. Fill the gap in the terrain or steer around it"
                          : "the rover drove off the terrain " + where + "; rehearsal stopped");
                return false;
            }
            for (int w = 0; w < kWheels; ++w) {
                const WheelContact& wc = last_.wheels[w];
                if (!wc.has_surface && !terrain_.height_at(wc.centre_m.x(), wc.centre_m.y())) {
                    event_at(Event::Kind::Stop, who, "hole", hole_message(w, wc.centre_m), wc.centre_m);
                    return false;
                }
            }
        }
        if (hole_wheel_ >= 0) {
            event_at(Event::Kind::Stop, who, "hole", hole_message(hole_wheel_, hole_at_), hole_at_);
            return false;
        }
        // A wheel past the edge of the map (or of a hole) that meets the
        // edge from outside -- below it, or beside it -- is off the terrain,
        // not blocked by or dropping off an obstacle.
        for (int w : {blocked_wheel_, dropped_wheel_, jumped_wheel_}) {
            if (w < 0) continue;
            const WheelContact& wc = last_.wheels[w];
            if (!terrain_.height_at(wc.centre_m.x(), wc.centre_m.y())) {
                event_at(Event::Kind::Stop, who, "hole", hole_message(w, wc.centre_m), wc.centre_m);
                return false;
            }
        }
        if (blocked_wheel_ >= 0 || (jumped_wheel_ >= 0 && jump_m_ >= 0)) {
            const int w = blocked_wheel_ >= 0 ? blocked_wheel_ : jumped_wheel_;
            event_at(Event::Kind::Stop, who, "blocked", blocked_message(w),
                     touch_.set && w == blocked_wheel_ ? touch_.point_m : last_.wheels[w].point_m);
            return false;
        }
        if (dropped_wheel_ >= 0 || jumped_wheel_ >= 0) {
            const int w = dropped_wheel_ >= 0 ? dropped_wheel_ : jumped_wheel_;
            std::string message = drop_message(w);
            if (dropped_wheel_ < 0 && jump_rocks_) {
                char b[400];
                std::snprintf(b, sizeof b,
                              "wheel %s falls %.0f cm at {at} as the rover rocks onto it (a suspension joint at its "
                              "limit held it %.0f cm above the ground): further than it can roll down (its radius, "
                              "%.0f cm); rehearsal stopped",
                              kWheelNames[w], -100.0 * jump_m_, 100.0 * jump_above_m_, 100.0 * rover_.wheel_radius_m);
                message = b;
            }
            event_at(Event::Kind::Stop, who, "drop", message,
                     ledge_.set && w == dropped_wheel_ ? ledge_.edge_m : last_.wheels[w].point_m);
            return false;
        }
        if (!last_.converged) {
            // A wheel pressed into the face of an obstacle that no suspension
            // motion can lift out: a step or wall higher than it can climb.
            for (int w = 0; w < kWheels; ++w) {
                const WheelContact& wc = last_.wheels[w];
                if (jammed(wc)) {
                    event_at(Event::Kind::Stop, who, "blocked", blocked_message(w), wc.point_m);
                    return false;
                }
            }
        }
        if (last_.contacts < 3) {
            event(Event::Kind::Stop, who, "no_support",
                  "fewer than three wheels touch the ground " + where + "; rehearsal stopped");
            return false;
        }
        if (opt_.keepout) {
            for (const Zone& z : *opt_.keepout) {
                if (contains(z, Vec2(state_.pose.x_m, state_.pose.y_m))) {
                    s.flags |= kFlagKeepOut;
                    event(Event::Kind::Violation, who, "keepout",
                          "the rover centre entered keep-out zone '" + z.name + "' " + where +
                              "; the rover would halt here");
                    return false;
                }
            }
        }
        for (const Rock& k : rocks_) {
            char b[400];
            if (rad_to_deg(k.tip_rad) < 0.05)  // the chassis stays: a bogie swinging, not the rover rocking
                std::snprintf(b, sizeof b,
                              "wheel %s %s suddenly at {at} as its suspension swings within 2 mm of driving (a joint "
                              "at its limit; the chassis does not tip; the model is quasi-static, so how hard it "
                              "swings is not rehearsed)",
                              kWheelNames[k.wheel], k.lands ? "comes down" : "lifts off");
            else
                std::snprintf(b, sizeof b,
                              "the rover rocks onto another set of wheels at {at}: wheel %s %s and the chassis tips %.1f "
                              "deg within 2 mm of driving (a suspension joint at its limit; the model is quasi-static, so "
                              "how hard the real rover rocks is not rehearsed)",
                              kWheelNames[k.wheel], k.lands ? "comes down" : "lifts off", rad_to_deg(k.tip_rad));
            event_at(Event::Kind::Warning, who, "rock", b, k.at_m);
        }
        if (!last_.converged) ++out_.not_converged;
        conditions(who, where);
        return true;
    }

    // Conditions that persist over many poses: one event when a condition
    // starts, one ("<code>_end", with its worst value) once it has been absent
    // kConditionGapS seconds. Decided from the recorded samples alone, so
    // that rehearse_from continues exactly as the full run.
    void conditions(int who, const std::string& where) {
        const std::vector<Sample>& S = out_.samples;
        const size_t n = S.size() - 1;
        conditions_through_ = n;
        // j: the earliest sample before n less than the gap before it.
        size_t j = n;
        while (j > 0 && S[n].time_s - S[j - 1].time_s < kConditionGapS) --j;
        for (const Condition& c : kConditions) {
            auto has = [&](size_t i) { return (S[i].flags & c.flag) != 0; };
            bool recent = false;  // seen within the gap before n
            for (size_t i = j; i < n && !recent; ++i) recent = has(i);
            // Ends: last seen at j - 1, just the gap ago, and not at n - 1's
            // turn (j - 1 was still within the gap before n - 1).
            if (!recent && j > 0 && has(j - 1) && S[n - 1].time_s - S[j - 1].time_s < kConditionGapS)
                end_event(c.flag, c.code, j);
            // Starts: not seen within the gap before.
            if (has(n) && !recent) start_event(c.flag, c.kind, c.code, who, where);
        }
    }

public:
    // At the drive's end (completed or stopped), a violation (tilt,
    // unstable, high_centre) seen within kConditionGapS of the last sample
    // has had no end event yet (that needs samples the drive does not
    // have): it gets its summary now, how bad and how far,
    // marked at_drive_end so that a drive continued from here
    // (rehearse_from) drops it and reports the episode as the full run does.
    void close_conditions() {
        const std::vector<Sample>& S = out_.samples;
        // Up to the last sample the conditions were judged at (a stop's is not:
        // an episode must have had its start to be summed up).
        if (S.empty() || conditions_through_ >= S.size()) return;
        const size_t n = conditions_through_;
        // Before the stop, if the drive stopped: the stop stays the last event.
        size_t stops = 0;
        while (stops < out_.events.size() && out_.events[out_.events.size() - 1 - stops].kind == Event::Kind::Stop) ++stops;
        std::vector<Event> tail(out_.events.end() - long(stops), out_.events.end());
        out_.events.resize(out_.events.size() - stops);
        for (const Condition& c : kConditions) {
            if (c.kind != Event::Kind::Violation) continue;  // how bad and how far matters for violations
            size_t last = n + 1;
            for (size_t i = n + 1; i-- > 0 && S[n].time_s - S[i].time_s < kConditionGapS;)
                if (S[i].flags & c.flag) {
                    last = i;
                    break;
                }
            if (last > n) continue;
            end_event(c.flag, c.code, last + 1, /*open=*/last == n);
            out_.events.back().at_drive_end = true;
        }
        out_.events.insert(out_.events.end(), tail.begin(), tail.end());
    }

private:
    void start_event(uint32_t flag, Event::Kind kind, const char* code, int who, const std::string& where) {
        char b[320];
        switch (flag) {
            case kFlagTiltLimit:
                std::snprintf(b, sizeof b, "tilt %.1f deg exceeds the rover's %.0f deg limit %s", rad_to_deg(tilt_rad(state_)),
                              rad_to_deg(rover_.max_tilt_rad), where.c_str());
                break;
            case kFlagUnstable:
                std::snprintf(b, sizeof b, "the centre of mass is outside the wheels' support polygon %s (tip-over risk)",
                              where.c_str());
                break;
            case kFlagHighCentre:
                std::snprintf(b, sizeof b,
                              "the body touches the terrain at {at}: the ground is %.1f cm inside the chassis "
                              "(high-centred: the wheels would lose their load)",
                              -100.0 * out_.samples.back().clearance_m);
                event_at(kind, who, code, b, clearance_at_);
                return;
            case kFlagNotConverged:
                std::snprintf(b, sizeof b,
                              "the wheel-terrain contacts could not all be met %s (rough terrain or joint limits); "
                              "the pose is the best compromise",
                              where.c_str());
                break;
            case kFlagJointLimit: {
                // Which joints, at which end of their range.
                std::string joints;
                auto at_limit = [&](const char* name, double q, double lo, double hi) {
                    const char* end = q <= lo + 1e-9 ? "lower" : q >= hi - 1e-9 ? "upper" : nullptr;
                    if (!end) return;
                    char j[96];
                    std::snprintf(j, sizeof j, "%s%s at its %s limit (%.1f deg)", joints.empty() ? "" : ", ", name, end,
                                  rad_to_deg(q));
                    joints += j;
                };
                at_limit("the rocker", state_.rocker_rad, rover_.rocker_min_rad, rover_.rocker_max_rad);
                at_limit("the left bogie", state_.bogie_left_rad, rover_.bogie_min_rad, rover_.bogie_max_rad);
                at_limit("the right bogie", state_.bogie_right_rad, rover_.bogie_min_rad, rover_.bogie_max_rad);
                std::snprintf(b, sizeof b, "a suspension joint reached its limit %s%s%s", where.c_str(),
                              joints.empty() ? "" : ": ", joints.c_str());
                break;
            }
            default: {
                std::string wheels;
                for (int w = 0; w < kWheels; ++w)
                    if (!last_.wheels[w].in_contact) wheels += std::string(wheels.empty() ? "" : ", ") + kWheelNames[w];
                std::snprintf(b, sizeof b, "a wheel lifted off the ground %s%s%s", where.c_str(),
                              wheels.empty() ? "" : ": ", wheels.c_str());
                break;
            }
        }
        event(kind, who, code, b);
    }

    // The end of a condition that was last seen before sample `first_clear`
    // (open: still on at first_clear - 1, the last sample judged, where the
    // drive ended).
    void end_event(uint32_t flag, const char* code, size_t first_clear, bool open = false) {
        const std::vector<Sample>& S = out_.samples;
        const size_t at = open ? first_clear - 1 : first_clear;
        size_t from = first_clear;
        while (from > 0 && (S[from - 1].flags & flag)) --from;
        double worst_tilt = 0.0, worst_clearance = std::numeric_limits<double>::infinity();
        for (size_t i = from; i < first_clear; ++i) {
            worst_tilt = std::max(worst_tilt, tilt_rad(S[i].state));
            worst_clearance = std::min(worst_clearance, S[i].clearance_m);
        }
        const double metres = S[at].wheel_distance_m - S[from].wheel_distance_m;
        char b[320];
        switch (flag) {
            case kFlagTiltLimit:
                std::snprintf(b, sizeof b, "%s (at most %.1f deg, over %.2f m)",
                              open ? "tilt still beyond the limit at the drive's end {at}" : "tilt back within the limit at {at}",
                              rad_to_deg(worst_tilt), metres);
                break;
            case kFlagHighCentre:
                std::snprintf(b, sizeof b, "%s (up to %.1f cm inside, over %.2f m)",
                              open ? "the body is still in the terrain at the drive's end {at}"
                                   : "the body clears the terrain again at {at}",
                              -100.0 * worst_clearance, metres);
                break;
            case kFlagUnstable:
                std::snprintf(b, sizeof b, "%s (over %.2f m)",
                              open ? "the centre of mass is still outside the support polygon at the drive's end {at}"
                                   : "the centre of mass is back over the support polygon at {at}",
                              metres);
                break;
            default:
                std::snprintf(b, sizeof b, "%s {at} (after %.2f m)", open ? "still so at the drive's end" : "ended at", metres);
                break;
        }
        // The command of the sample where it ended, not of the one that confirmed it.
        const int command = at == 0 ? -1 : S[at].command;
        out_.events.push_back({Event::Kind::Info, command, at, std::string(code) + "_end", b, p_site_rover(S[at].state)});
    }

    const RoverModel& rover_;
    const Terrain& terrain_;
    const std::vector<Command>& commands_;
    const RehearsalOptions& opt_;
    Rehearsal& out_;
    RoverState state_;
    SettleResult last_;
    SettleScratch scratch_;
    Vec3 prev_origin_{0, 0, 0};
    double time_s_ = 0.0, distance_m_ = 0.0;
    double total_motion_ = 0.0;
    size_t steps_ = 0;
    Vec3 clearance_at_{0, 0, 0};  // where the last pose's body clearance is smallest
    int jumped_wheel_ = -1;  // wheel whose centre jumped in the last step (a discontinuity)
    int blocked_wheel_ = -1; // wheel pushed into a contact steeper than kMaxClimbAngleRad
    struct Touch {
        bool set = false;     // the blocked wheel was stopped by what it first met (advance())
        Vec3 point_m{0, 0, 0};
        Vec3 direction{0, 0, 1};  // from the point towards the wheel's centre
    } touch_;
    size_t conditions_through_ = SIZE_MAX;  // the last sample conditions() judged
    bool climbed_wall_ = false;  // the blocked wheel rose too far beside a steep contact (advance())
    int hole_wheel_ = -1;  // wheel whose centre passed over a gap in a height grid (advance())
    Vec3 hole_at_{0, 0, 0};
    struct Ledge {
        bool set = false;  // the dropped wheel left this edge within a sub-step (advance())
        Vec3 edge_m{0, 0, 0};
    } ledge_;
    int dropped_wheel_ = -1; // wheel going down beside a contact steeper than that
    // Per wheel: its centre's height where its descent beside a contact
    // steeper than kSteepFaceRad began (NaN when it is not descending so);
    // at kWheels + w, where its climb beside one began.
    std::array<double, 2 * kWheels> steep_top_ = [] {
        std::array<double, 2 * kWheels> a{};
        a.fill(std::numeric_limits<double>::quiet_NaN());
        return a;
    }();
    // Per wheel, a mesh triangle under its centre (gap_along's hint: only
    // makes the check cheaper, never changes its answer).
    std::array<uint32_t, kWheels> gap_hint_ = [] {
        std::array<uint32_t, kWheels> h;
        h.fill(UINT32_MAX);
        return h;
    }();
    // The rover rocking onto another set of wheels, each time within the step
    // (found at the finest sub-step, so the same at any step size).
    struct Rock {
        int wheel;        // the wheel that jumped furthest
        bool lands;       // it came down (else it went up into the air)
        double tip_rad;   // how far the chassis tipped in that sub-step
        Vec3 at_m;        // its contact point (lifting: its centre)
    };
    std::vector<Rock> rocks_;
    std::array<Vec3, kWheels> centre_before_{};  // wheel centres before the step
    std::array<double, kWheels> contact_before_{};  // and their contacts' heights (NaN: not touching)
    double jump_m_ = 0.0;
    bool jump_rocks_ = false;     // the jump was the rover rocking onto the wheel (falling further than its radius)
    double jump_above_m_ = 0.0;   // how high that wheel was above the ground before
    double step_fraction_ = 1.0;  // of the last step, driven (< 1: it stopped entering a keep-out zone)
    double driven_ = 0.0;         // of the current step, by the finest sub-steps done (advance())
};

void finish(Rehearsal& out, std::chrono::steady_clock::time_point t0, const RehearsalOptions& opt) {
    out.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (opt.progress) opt.progress(1.0);
}

}  // namespace

Rehearsal rehearse(const RoverModel& rover, const Terrain& terrain, const std::vector<Command>& commands,
                   Pose2 start, const RehearsalOptions& options) {
    const auto t0 = std::chrono::steady_clock::now();
    Rehearsal out;
    out.commands = int(commands.size());
    Driver d(rover, terrain, commands, options, out);
    if (d.start(start)) {
        int i = 0;
        for (; i < int(commands.size()); ++i)
            if (!d.drive(i)) break;
        out.completed = i == int(commands.size());
    }
    d.close_conditions();
    out.end_contacts = d.contacts();
    out.end_steep = d.steep_top();
    finish(out, t0, options);
    return out;
}

Rehearsal rehearse_from(const RoverModel& rover, const Terrain& terrain, const std::vector<Command>& commands,
                        const Rehearsal& previous, int first_changed, Pose2 start,
                        const RehearsalOptions& options) {
    const int done = int(previous.command_first_sample.size());
    const bool append = first_changed == done && previous.completed && previous.commands == done &&
                        !previous.samples.empty() && first_changed < int(commands.size());
    if (first_changed <= 0 || (first_changed >= done && !append))
        return rehearse(rover, terrain, commands, start, options);
    const auto t0 = std::chrono::steady_clock::now();
    Rehearsal out;
    out.commands = int(commands.size());
    const size_t keep = append ? previous.samples.size() : previous.command_first_sample[first_changed] + 1;
    out.samples.assign(previous.samples.begin(), previous.samples.begin() + keep);
    out.command_first_sample.assign(previous.command_first_sample.begin(),
                                    previous.command_first_sample.begin() + first_changed);
    out.command_start.assign(previous.command_start.begin(), previous.command_start.begin() + first_changed);
    out.command_start_contacts.assign(previous.command_start_contacts.begin(),
                                      previous.command_start_contacts.begin() + first_changed);
    std::array<double, 2 * kWheels> none{};
    none.fill(std::numeric_limits<double>::quiet_NaN());
    std::array<double, 2 * kWheels> steep = none;  // (a rehearsal made elsewhere may not carry the memory)
    if (append) steep = previous.end_steep;
    else if (size_t(first_changed) < previous.command_start_steep.size()) steep = previous.command_start_steep[size_t(first_changed)];
    out.command_start_steep.assign(previous.command_start_steep.begin(),
                                   previous.command_start_steep.begin() +
                                       std::min<long>(first_changed, long(previous.command_start_steep.size())));
    for (const Event& e : previous.events)
        if (e.command < first_changed && e.sample < keep && !e.at_drive_end) out.events.push_back(e);
    for (size_t k = 0; k < keep; ++k)
        if (out.samples[k].flags & kFlagNotConverged) ++out.not_converged;
    Driver d(rover, terrain, commands, options, out);
    d.resume(out.samples.back(), append ? previous.end_contacts : previous.command_start_contacts[first_changed], steep);
    int i = first_changed;
    for (; i < int(commands.size()); ++i)
        if (!d.drive(i)) break;
    out.completed = i == int(commands.size());
    d.close_conditions();
    out.end_contacts = d.contacts();
    out.end_steep = d.steep_top();
    finish(out, t0, options);
    return out;
}

std::string flag_names(uint32_t flags) {
    static const std::pair<uint32_t, const char*> kNames[] = {
        {kFlagLiftOff, "lift-off"},     {kFlagJointLimit, "joint-limit"}, {kFlagTiltLimit, "tilt-limit"},
        {kFlagKeepOut, "keep-out"},     {kFlagOffTerrain, "off-terrain"}, {kFlagNotConverged, "not-converged"},
        {kFlagUnstable, "unstable"},    {kFlagHighCentre, "high-centre"}};
    std::string out;
    for (const auto& [bit, name] : kNames)
        if (flags & bit) {
            if (!out.empty()) out += '|';
            out += name;
        }
    return out;
}

}  // namespace traverse
