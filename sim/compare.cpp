#include "sim/compare.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstdio>

namespace traverse {

namespace {

// Range of sample indices of command c: [first, last], where `first` is the
// sample the command starts from (progress 0) and `last` its final sample.
bool command_range(const Rehearsal& r, int c, size_t& first, size_t& last) {
    if (c < 0 || c >= int(r.command_first_sample.size()) || r.samples.empty()) return false;
    first = r.command_first_sample[size_t(c)];
    last = size_t(c) + 1 < r.command_first_sample.size() ? r.command_first_sample[size_t(c) + 1]
                                                          : r.samples.size() - 1;
    return first <= last && last < r.samples.size();
}

ModelPoint point_of(const Sample& s) {
    ModelPoint p;
    p.p_m = p_site_rover(s.state);
    p.roll_rad = s.state.roll_rad;
    p.pitch_rad = s.state.pitch_rad;
    p.yaw_rad = s.state.pose.yaw_rad;
    p.wheel_distance_m = s.wheel_distance_m;
    return p;
}

double median(std::vector<double> v) {
    if (v.empty()) return 0.0;
    const size_t m = v.size() / 2;
    std::nth_element(v.begin(), v.begin() + m, v.end());
    double x = v[m];
    if (v.size() % 2 == 0) x = 0.5 * (x + *std::max_element(v.begin(), v.begin() + m));
    return x;
}

void add(ChannelStats& c, double v, double& sum_sq) {
    sum_sq += v * v;
    c.max = std::max(c.max, std::abs(v));
    c.final = v;
}

// Robust noise of a series from its second differences (white noise of
// variance s^2 gives second differences of variance 6 s^2; a smooth error
// trend contributes next to nothing).
double second_difference_sigma(const std::vector<double>& v) {
    std::vector<double> d;
    for (size_t i = 1; i + 1 < v.size(); ++i) d.push_back(std::abs(v[i + 1] - 2.0 * v[i] + v[i - 1]));
    if (d.size() < 3) return 0.0;
    return 1.4826 * median(d) / std::sqrt(6.0);
}

}  // namespace

std::optional<ModelPoint> model_at(const Rehearsal& r, int command, double progress) {
    size_t first = 0, last = 0;
    if (!command_range(r, command, first, last)) return std::nullopt;
    const double p = std::clamp(progress, 0.0, 1.0);
    const bool complete = command + 1 < int(r.command_first_sample.size()) || r.completed;
    const double p_last = last > first ? r.samples[last].progress : (complete ? 1.0 : 0.0);
    if (!complete && p > p_last + 1e-9) return std::nullopt;
    if (last == first || p <= 0.0) return point_of(r.samples[first]);
    // Samples first+1..last carry this command's progress, increasing.
    size_t lo = first, hi = first + 1;
    {
        size_t a = first + 1, b = last;
        while (a < b) {
            const size_t m = (a + b) / 2;
            if (r.samples[m].progress < p) a = m + 1;
            else b = m;
        }
        hi = a;
        lo = hi - 1;
    }
    const double p0 = lo == first ? 0.0 : r.samples[lo].progress, p1 = r.samples[hi].progress;
    const double t = p1 > p0 ? std::clamp((p - p0) / (p1 - p0), 0.0, 1.0) : 1.0;
    const ModelPoint a = point_of(r.samples[lo]), b = point_of(r.samples[hi]);
    ModelPoint out;
    out.p_m = a.p_m + t * (b.p_m - a.p_m);
    out.roll_rad = a.roll_rad + t * (b.roll_rad - a.roll_rad);
    out.pitch_rad = a.pitch_rad + t * (b.pitch_rad - a.pitch_rad);
    out.yaw_rad = wrap_angle_rad(a.yaw_rad + t * wrap_angle_rad(b.yaw_rad - a.yaw_rad));
    out.wheel_distance_m = a.wheel_distance_m + t * (b.wheel_distance_m - a.wheel_distance_m);
    return out;
}

ErrorStats error_stats(const std::vector<AlignedRow>& rows) {
    ErrorStats s;
    double sp = 0, sa = 0, sc = 0, sh = 0, sy = 0, sr = 0, sq = 0;
    for (const AlignedRow& r : rows) {
        if (r.outlier) continue;
        ++s.samples;
        add(s.position_m, r.position_m, sp);
        add(s.along_m, r.along_m, sa);
        add(s.cross_m, r.cross_m, sc);
        add(s.height_m, r.height_m, sh);
        add(s.heading_rad, r.heading_rad, sy);
        add(s.roll_rad, r.roll_rad, sr);
        add(s.pitch_rad, r.pitch_rad, sq);
    }
    if (s.samples > 0) {
        const double n = s.samples;
        s.position_m.rms = std::sqrt(sp / n);
        s.along_m.rms = std::sqrt(sa / n);
        s.cross_m.rms = std::sqrt(sc / n);
        s.height_m.rms = std::sqrt(sh / n);
        s.heading_rad.rms = std::sqrt(sy / n);
        s.roll_rad.rms = std::sqrt(sr / n);
        s.pitch_rad.rms = std::sqrt(sq / n);
    }
    return s;
}

AlignedRow align(const ModelPoint& mp, const MeasuredPose& m) {
    AlignedRow a;
    a.command = m.command;
    a.progress = m.progress;
    a.model = mp;
    a.measured = m;
    const Vec3 d = m.p_m - mp.p_m;
    const double cy = std::cos(mp.yaw_rad), sy = std::sin(mp.yaw_rad);
    a.along_m = cy * d.x() + sy * d.y();
    a.cross_m = -sy * d.x() + cy * d.y();
    a.height_m = d.z();
    a.heading_rad = wrap_angle_rad(m.yaw_rad - mp.yaw_rad);
    a.position_m = std::hypot(a.along_m, a.cross_m);
    a.roll_rad = wrap_angle_rad(m.roll_rad - mp.roll_rad);
    a.pitch_rad = wrap_angle_rad(m.pitch_rad - mp.pitch_rad);
    return a;
}

std::vector<std::string> start_attitude_problems(const Comparison& c) {
    std::vector<std::string> out;
    if (c.rows.empty()) return out;
    const AlignedRow& r = c.rows.front();
    if (r.command != 0 || r.progress > 0.01) return out;  // the rover has moved: its attitude has changed
    auto check = [&](const char* column, double measured_rad, double settled_rad) {
        const double m = rad_to_deg(measured_rad), s = rad_to_deg(settled_rad);  // as the file wrote them
        const double tol = std::max(1.0, 0.2 * std::abs(s));
        if (std::abs(s) < 3.0 || std::abs(m - s) <= tol) return;  // level, or they agree
        char b[400];
        if (std::abs(m + s) <= tol)
            std::snprintf(b, sizeof b,
                          "the first row's %s is %.3g but the rover settled at the start has %.3g: the other sign "
                          "(formats.md: pitch nose-up positive, roll right side down positive); negate the column",
                          column, m, s);
        else if (std::abs(m - deg_to_rad(s)) <= 0.2 * std::abs(deg_to_rad(s)))
            std::snprintf(b, sizeof b,
                          "the first row's %s is %.3g but the rover settled at the start has %.3g degrees (%.3g "
                          "radians): the column looks like radians; %s is degrees (multiply by 57.2958)",
                          column, m, s, deg_to_rad(s), column);
        else
            return;
        out.push_back(b);
    };
    check("roll_deg", r.measured.roll_rad, r.model.roll_rad);
    check("pitch_deg", r.measured.pitch_rad, r.model.pitch_rad);
    return out;
}

Comparison compare(const Rehearsal& model, int commands, const std::vector<MeasuredPose>& measured,
                   const CompareOptions& o) {
    Comparison c;
    for (size_t i = 0; i < measured.size(); ++i) {
        const MeasuredPose& m = measured[i];
        const std::optional<ModelPoint> mp = model_at(model, m.command, m.progress);
        if (!mp) {
            c.unmatched.push_back(i);
            continue;
        }
        AlignedRow a = align(*mp, m);
        a.row = i;
        c.rows.push_back(a);
    }

    // Outliers: a row whose error departs from its neighbours' trend (a
    // smooth model error does not jump from one pose to the next; a VO glitch
    // does). The trend, not the neighbours' median: at the ends of a drive the
    // neighbours lie on one side, and an error that grows steadily (another
    // drive's log, a missing effect) put the first row far from their median.
    const int n = int(c.rows.size());
    // Where each row is along the drive: the model's motion from row to row
    // (metres driven, and kTurnM per radian turned in place), so that the
    // outlier and jump tests see a gap in the log (rows missing) as the
    // distance it is, not as one row's step.
    constexpr double kTurnM = 0.5;
    std::vector<double> along_s(size_t(n), 0.0);
    for (int i = 1; i < n; ++i) {
        const ModelPoint& a = c.rows[size_t(i - 1)].model;
        const ModelPoint& b = c.rows[size_t(i)].model;
        along_s[size_t(i)] = along_s[size_t(i - 1)] + (b.p_m - a.p_m).head<2>().norm() +
                             kTurnM * std::abs(wrap_angle_rad(b.yaw_rad - a.yaw_rad));
    }
    if (n >= 5) {
        std::vector<double> dev_p(size_t(n), 0.0), dev_h(size_t(n), 0.0);
        std::vector<double> ex, ey, eh, t, slopes;
        // The neighbours' robust line (Theil-Sen) evaluated at the row (offset 0).
        auto trend_at_row = [&](const std::vector<double>& v) {
            slopes.clear();
            for (size_t a = 0; a < v.size(); ++a)
                for (size_t b = a + 1; b < v.size(); ++b)
                    if (std::abs(t[b] - t[a]) > 1e-12) slopes.push_back((v[b] - v[a]) / (t[b] - t[a]));
            const double k = median(slopes);
            std::vector<double> at(v.size());
            for (size_t a = 0; a < v.size(); ++a) at[a] = v[a] - k * t[a];
            return median(at);
        };
        for (int i = 0; i < n; ++i) {
            ex.clear();
            ey.clear();
            eh.clear();
            t.clear();
            const Vec3 e = c.rows[size_t(i)].measured.p_m - c.rows[size_t(i)].model.p_m;
            for (int k = std::max(0, i - o.outlier_window); k <= std::min(n - 1, i + o.outlier_window); ++k) {
                if (k == i) continue;
                const Vec3 ek = c.rows[size_t(k)].measured.p_m - c.rows[size_t(k)].model.p_m;
                ex.push_back(ek.x() - e.x());  // relative to the row: far from the site's origin, no cancellation
                ey.push_back(ek.y() - e.y());
                eh.push_back(wrap_angle_rad(c.rows[size_t(k)].heading_rad - c.rows[size_t(i)].heading_rad));
                t.push_back(along_s[size_t(k)] - along_s[size_t(i)]);
            }
            dev_p[size_t(i)] = std::hypot(trend_at_row(ex), trend_at_row(ey));
            dev_h[size_t(i)] = std::abs(trend_at_row(eh));
            c.rows[size_t(i)].departure_m = dev_p[size_t(i)];
            c.rows[size_t(i)].departure_rad = dev_h[size_t(i)];
        }
        const double sp = 1.4826 * median(dev_p), sh = 1.4826 * median(dev_h);
        const double tp = std::max(o.outlier_sigmas * sp, o.outlier_floor_m);
        const double th = std::max(o.outlier_sigmas * sh, o.outlier_floor_rad);
        std::vector<char> flag(size_t(n), 0);
        for (int i = 0; i < n; ++i)
            flag[size_t(i)] = !std::isfinite(dev_p[size_t(i)]) || dev_p[size_t(i)] > tp || dev_h[size_t(i)] > th;
        // Many together are not glitches: three or more within eleven rows
        // depart from their neighbours because the error itself changes
        // fast there (a time lag in a turn, an effect at a command's start).
        // They are kept, and listed as such.
        std::vector<char> cluster(size_t(n), 0);
        const int w = o.outlier_window;
        for (int i = 0; i < n; ++i) {
            if (!flag[size_t(i)]) continue;
            int near = 0;
            for (int k = std::max(0, i - w); k <= std::min(n - 1, i + w); ++k) near += flag[size_t(k)];
            if (near >= o.outlier_cluster) cluster[size_t(i)] = 1;
        }
        for (int i = 0; i < n; ++i) {
            AlignedRow& r = c.rows[size_t(i)];
            if (!flag[size_t(i)]) continue;
            if (cluster[size_t(i)] && std::isfinite(dev_p[size_t(i)])) {
                c.clustered.push_back(size_t(i));
                continue;
            }
            r.outlier = true;
            c.outliers.push_back(r.row);
        }
    }

    c.overall = error_stats(c.rows);
    c.per_command.assign(size_t(std::max(commands, 0)), ErrorStats{});
    for (int k = 0; k < commands; ++k) {
        std::vector<AlignedRow> rows;
        for (const AlignedRow& r : c.rows)
            if (r.command == k) rows.push_back(r);
        c.per_command[size_t(k)] = error_stats(rows);
    }

    // Noise: second differences of each channel over consecutive inlier rows.
    std::vector<double> ex, ey, eh;
    for (const AlignedRow& r : c.rows) {
        if (r.outlier) continue;
        const Vec3 e = r.measured.p_m - r.model.p_m;
        ex.push_back(e.x());
        ey.push_back(e.y());
        eh.push_back(r.heading_rad);
    }
    const double sx = second_difference_sigma(ex), sy = second_difference_sigma(ey);
    c.noise.position_m = std::max(std::hypot(sx, sy), 1e-3);
    c.noise.heading_rad = std::max(second_difference_sigma(eh), deg_to_rad(0.01));

    // Jumps: the error steps at one row and stays. A growing error moves a
    // little every row (most of the step is not in one row); an outlier does
    // not stay (and is left out here).
    {
        std::vector<size_t> in;
        for (size_t i = 0; i < c.rows.size(); ++i)
            if (!c.rows[i].outlier) in.push_back(i);
        auto err = [&](size_t k) {
            const AlignedRow& r = c.rows[in[k]];
            return Vec2(r.measured.p_m.x() - r.model.p_m.x(), r.measured.p_m.y() - r.model.p_m.y());
        };
        const size_t w = size_t(std::max(2, o.jump_window));
        const double floor_m = std::max(o.jump_sigmas * c.noise.position_m, o.jump_floor_m);
        std::vector<double> gx, gy;
        auto median_of = [&](size_t a, size_t b) {  // component-wise median of err over [a, b)
            gx.clear();
            gy.clear();
            for (size_t k = a; k < b; ++k) {
                gx.push_back(err(k).x());
                gy.push_back(err(k).y());
            }
            return Vec2(median(gx), median(gy));
        };
        auto spread = [&](size_t a, size_t b, const Vec2& mid) {
            double s2 = 0.0;
            for (size_t k = a; k < b; ++k) s2 = std::max(s2, (err(k) - mid).norm());
            return s2;
        };
        // A gap in the log (rows missing: the step from the row before is
        // many times the usual spacing) carries the error's growth over the
        // distance missed, and its rate may change there (a turn in the gap
        // turns the error's growth too). There the step is what no such
        // growth explains: each side's error is a line over its last
        // kGapSideM of rows (at least the window's), and the jump is their
        // smallest difference anywhere in the gap, beyond what the change of
        // rate between the sides could bend.
        constexpr double kGapSideM = 2.0;
        auto s_of = [&](size_t k) { return along_s[in[k]]; };
        std::vector<double> spacing;
        for (size_t k = 1; k < in.size(); ++k) spacing.push_back(s_of(k) - s_of(k - 1));
        const double usual = median(spacing);
        struct Line {
            Vec2 at0{0, 0}, slope{0, 0};  // the error at s = s0, and per metre
        };
        auto line_of = [&](size_t a, size_t b, double s0) {  // least squares of err over [a, b) against s - s0
            double ms = 0;
            Vec2 me(0, 0);
            for (size_t k = a; k < b; ++k) {
                ms += s_of(k) - s0;
                me += err(k);
            }
            ms /= double(b - a);
            me /= double(b - a);
            double ss = 0;
            Vec2 se(0, 0);
            for (size_t k = a; k < b; ++k) {
                ss += (s_of(k) - s0 - ms) * (s_of(k) - s0 - ms);
                se += (s_of(k) - s0 - ms) * (err(k) - me);
            }
            Line l;
            if (ss > 1e-12) l.slope = se / ss;
            l.at0 = me - l.slope * ms;
            return l;
        };
        for (size_t i = w; i + w <= in.size(); ++i) {
            const Vec2 before = median_of(i - w, i), after = median_of(i, i + w);
            Vec2 jump = after - before;
            double allow_m = 0.0;
            const double gap_m = s_of(i) - s_of(i - 1);
            const bool gap = gap_m > 3.0 * usual && gap_m > 0.3;
            if (gap) {
                size_t a = i - w, b = i + w;
                while (a > 0 && s_of(a - 1) >= s_of(i - 1) - kGapSideM && s_of(a) - s_of(a - 1) <= 3.0 * usual) --a;
                while (b < in.size() && s_of(b) <= s_of(i) + kGapSideM && s_of(b) - s_of(b - 1) <= 3.0 * usual) ++b;
                // The difference after - before is d0 + u t, t in [0, gap_m] from the gap's start.
                const double s0 = s_of(i - 1);
                const Line lb = line_of(a, i, s0), la = line_of(i, b, s0);
                const Vec2 d0 = la.at0 - lb.at0, u = la.slope - lb.slope;
                const double t = u.squaredNorm() > 1e-18 ? std::clamp(-d0.dot(u) / u.squaredNorm(), 0.0, gap_m) : 0.0;
                jump = d0 + t * u;
                // Rates that differ by u may bend the error by up to u times
                // half the gap, wherever in it the change came: allowed too.
                allow_m = 0.5 * u.norm() * gap_m;
            }
            const double size = jump.norm();
            if (!(size > floor_m + allow_m)) continue;
            // Spread over rows: growth (across a gap, allowed for above).
            if (!gap && (err(i) - err(i - 1)).dot(jump) < 0.7 * size * size) continue;
            if (spread(i - w, i, before) > 0.3 * size || spread(i, i + w, after) > 0.3 * size) continue;
            c.jumps.push_back({in[i], jump, before.norm(), after.norm()});
            i += w - 1;
        }
    }
    return c;
}

// ---- Growth ----------------------------------------------------------------

void StepRecorder::apply(const StepContext& ctx, StepMotion& motion) const {
    Step s;
    s.command = ctx.command_index;
    s.progress = ctx.command_progress;
    s.is_turn = ctx.command && ctx.command->kind == Command::Kind::Turn;
    s.wheel_m = std::abs(ctx.wheel_step_m);
    s.turn_rad = ctx.turn_step_rad;
    s.vars = step_variables(ctx);
    if (ctx.terrain && ctx.state)
        s.material = ctx.terrain->materials.name_at(Vec2(ctx.state->pose.x_m, ctx.state->pose.y_m));
    steps_.push_back(std::move(s));
    if (inner_) inner_->apply(ctx, motion);
}

const char* channel_name(GrowthChannel c) {
    switch (c) {
        case GrowthChannel::Along: return "along";
        case GrowthChannel::Cross: return "cross";
        case GrowthChannel::Heading: return "heading";
        case GrowthChannel::Turn: return "turn";
    }
    return "?";
}

const char* channel_target(GrowthChannel c) {
    switch (c) {
        case GrowthChannel::Along: return "along_rate";
        case GrowthChannel::Cross: return "lateral_rate";
        case GrowthChannel::Heading: return "yaw_rate";
        case GrowthChannel::Turn: return "turn_fraction";
    }
    return "?";
}

FeatureSet growth_features(const std::vector<std::string>& materials) {
    FeatureSet f;
    const std::vector<std::string>& vars = step_variable_names();
    for (size_t i = 0; i < vars.size(); ++i) {
        const std::string& v = vars[i];
        // Radian twins correlate exactly as their degree versions; `material`
        // is an index, replaced by one indicator per material.
        if (v.size() > 4 && v.compare(v.size() - 4, 4, "_rad") == 0) continue;
        if (v == "material") continue;
        f.names.push_back(v);
        f.variable.push_back(int(i));
    }
    for (const char* extra : {"abs(slope_across)", "abs(curvature)"}) {
        f.names.push_back(extra);
        f.variable.push_back(-1);
    }
    for (const std::string& m : materials) {
        if (m == "default") continue;
        f.names.push_back("mat_" + m);
        f.variable.push_back(-1);
        f.materials.push_back(m);
    }
    return f;
}

namespace {

int variable_index(const char* name) {
    const std::vector<std::string>& vars = step_variable_names();
    return int(std::find(vars.begin(), vars.end(), name) - vars.begin());
}

std::vector<double> feature_values(const StepRecorder::Step& s, const FeatureSet& f) {
    static const int k_slope_across = variable_index("slope_across");
    static const int k_curvature = variable_index("curvature");
    std::vector<double> out(f.names.size(), 0.0);
    size_t mat = 0;
    for (size_t i = 0; i < f.names.size(); ++i) {
        if (f.variable[i] >= 0) out[i] = s.vars[size_t(f.variable[i])];
        else if (f.names[i] == "abs(slope_across)") out[i] = std::abs(s.vars[size_t(k_slope_across)]);
        else if (f.names[i] == "abs(curvature)") out[i] = std::abs(s.vars[size_t(k_curvature)]);
        else out[i] = s.material == f.materials[mat++] ? 1.0 : 0.0;
    }
    return out;
}

}  // namespace

std::vector<GrowthSegment> growth_segments(const Comparison& cmp, const std::vector<StepRecorder::Step>& steps,
                                           const std::vector<Command>& commands, const FeatureSet& features,
                                           int drive, double segment_m, double segment_deg) {
    std::vector<GrowthSegment> out;
    for (int c = 0; c < int(commands.size()); ++c) {
        const Command& cmd = commands[size_t(c)];
        std::vector<const AlignedRow*> rows;
        for (const AlignedRow& r : cmp.rows)
            if (r.command == c && !r.outlier) rows.push_back(&r);
        if (rows.size() < 2) continue;
        const bool is_turn = cmd.kind == Command::Kind::Turn;
        // The commanded total: |L| for an ARC; for a TURN its signed angle
        // (an absolute TURN's from the model's heading at the command start).
        double total = 0.0;
        if (is_turn) {
            total = cmd.turn_rad;
            if (cmd.turn_absolute) {
                const double yaw0 = rows.front()->model.yaw_rad;  // close to the command's start
                total = wrap_angle_rad(cmd.turn_rad - yaw0);
            }
            if (std::abs(total) < 1e-9) continue;
        }
        const double amount = is_turn ? std::abs(total) : std::abs(cmd.length_m);
        const double want = is_turn ? deg_to_rad(segment_deg) : segment_m;
        size_t a = 0;
        while (a + 1 < rows.size()) {
            size_t b = a + 1;
            while (b + 1 < rows.size() && amount * (rows[b]->progress - rows[a]->progress) < want) ++b;
            // Fold a short tail into this segment.
            if (b + 1 < rows.size() && amount * (rows.back()->progress - rows[b]->progress) < 0.5 * want)
                b = rows.size() - 1;
            const AlignedRow& ra = *rows[a];
            const AlignedRow& rb = *rows[b];
            const double dp = rb.progress - ra.progress;
            a = b;
            if (amount * dp < 0.2 * want) continue;
            GrowthSegment g;
            g.drive = drive;
            g.command = c;
            g.p0 = ra.progress;
            g.p1 = rb.progress;
            g.is_turn = is_turn;
            auto motion = [](const Vec3& p0, double yaw0, const Vec3& p1, double yaw1, double& along, double& left,
                             double& dyaw) {
                const Vec3 d = p1 - p0;
                along = std::cos(yaw0) * d.x() + std::sin(yaw0) * d.y();
                left = -std::sin(yaw0) * d.x() + std::cos(yaw0) * d.y();
                dyaw = wrap_angle_rad(yaw1 - yaw0);
            };
            double am, lm, ym, ax, lx, yx;
            motion(ra.measured.p_m, ra.measured.yaw_rad, rb.measured.p_m, rb.measured.yaw_rad, am, lm, ym);
            motion(ra.model.p_m, ra.model.yaw_rad, rb.model.p_m, rb.model.yaw_rad, ax, lx, yx);
            if (is_turn) {
                g.turn_rad = total * dp;
                g.rates[size_t(GrowthChannel::Turn)] = wrap_angle_rad(ym - yx) / g.turn_rad;
            } else {
                g.wheel_m = amount * dp;
                g.direction = cmd.length_m < 0 ? -1.0 : 1.0;
                g.rates[size_t(GrowthChannel::Along)] = (am - ax) / (g.direction * g.wheel_m);
                g.rates[size_t(GrowthChannel::Cross)] = (lm - lx) / g.wheel_m;
                g.rates[size_t(GrowthChannel::Heading)] = wrap_angle_rad(ym - yx) / g.wheel_m;
            }
            // Features: the mean over the model's steps inside the segment.
            g.features.assign(features.names.size(), 0.0);
            int k = 0;
            for (const StepRecorder::Step& s : steps) {
                if (s.command != c || s.progress < g.p0 - 1e-12 || s.progress >= g.p1) continue;
                const std::vector<double> v = feature_values(s, features);
                for (size_t i = 0; i < v.size(); ++i) g.features[i] += v[i];
                ++k;
            }
            if (k == 0) continue;
            for (double& v : g.features) v /= k;
            out.push_back(std::move(g));
        }
    }
    return out;
}

}  // namespace traverse
