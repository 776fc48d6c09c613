#include "sim/check.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstdio>

namespace traverse {
namespace {

double segment_point_distance(Vec2 a, Vec2 b, Vec2 p) {
    const Vec2 ab = b - a;
    const double len2 = ab.squaredNorm();
    const double t = len2 > 0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
    return (a + t * ab - p).norm();
}

double cross(Vec2 a, Vec2 b) { return a.x() * b.y() - a.y() * b.x(); }

// (A touching or collinear pair that segments_cross lets through has an end
// on the other segment: distance 0 by the ends.)
double segment_distance(Vec2 a, Vec2 b, Vec2 c, Vec2 d) {
    if (segments_cross(a, b, c, d)) return 0.0;
    return std::min({segment_point_distance(a, b, c), segment_point_distance(a, b, d), segment_point_distance(c, d, a),
                     segment_point_distance(c, d, b)});
}

template <typename F>
void for_each_edge(const Zone& z, F&& f) {
    auto ring = [&](const Ring& r) {
        for (size_t i = 0, j = r.size() - 1; i < r.size(); j = i++) f(r[j], r[i]);
    };
    for (const PolygonPart& part : z.parts) {
        ring(part.outer);
        for (const Ring& h : part.holes) ring(h);
    }
}

double edge_distance_m(const Zone& z, Vec2 p) {
    double best = std::numeric_limits<double>::infinity();
    for_each_edge(z, [&](Vec2 a, Vec2 b) { best = std::min(best, segment_point_distance(a, b, p)); });
    return best;
}

bool in_rectangle(const std::array<Vec2, 4>& r, Vec2 p) {
    for (int i = 0; i < 4; ++i)
        if (cross(r[(i + 1) % 4] - r[i], p - r[i]) < 0) return false;
    return true;
}

// Distance from the footprint rectangle to the zone's area (0 when they overlap).
double footprint_distance_m(const Zone& z, const std::array<Vec2, 4>& fp) {
    for (const Vec2& c : fp)
        if (contains(z, c)) return 0.0;
    double best = std::numeric_limits<double>::infinity();
    bool overlap = false;
    for_each_edge(z, [&](Vec2 a, Vec2 b) {
        if (overlap) return;
        if (in_rectangle(fp, a)) {
            overlap = true;
            return;
        }
        for (int i = 0; i < 4; ++i) best = std::min(best, segment_distance(fp[i], fp[(i + 1) % 4], a, b));
    });
    return overlap ? 0.0 : best;
}

// Depth of the footprint inside a corridor: the least depth of its corners,
// negative as soon as a corridor vertex pokes into it.
double footprint_depth_m(const Zone& z, const std::array<Vec2, 4>& fp) {
    double d = std::numeric_limits<double>::infinity();
    for (const Vec2& c : fp) d = std::min(d, depth_in_zone_m(z, c));
    if (d > 0) {
        bool poke = false;
        for_each_edge(z, [&](Vec2 a, Vec2) { poke = poke || in_rectangle(fp, a); });
        if (poke) d = -0.0 - 1e-9;
    }
    return d;
}

std::string fmt(const char* f, double a) {
    char buf[64];
    std::snprintf(buf, sizeof buf, f, a);
    return buf;
}

// Collects violations, at most one per (rule, command) except zones (one per zone).
class Collector {
public:
    Collector(const Rehearsal& r, std::vector<RuleViolation>& out) : r_(r), out_(out) {}
    bool seen(const std::string& code, int command) const {
        for (const RuleViolation& v : out_)
            if (v.code == code && v.command == command) return true;
        return false;
    }
    RuleViolation* find(const std::string& code, int command) {
        for (RuleViolation& v : out_)
            if (v.code == code && v.command == command) return &v;
        return nullptr;
    }
    void add(const char* code, size_t sample, double value, double limit, std::string message,
             std::string zone = "") {
        RuleViolation v;
        v.code = code;
        v.zone = std::move(zone);
        v.sample = sample;
        const Sample& s = r_.samples[sample];
        v.command = sample == 0 ? -1 : s.command;
        v.progress = sample == 0 ? 0.0 : s.progress;
        v.state = s.state;
        v.value = value;
        v.limit = limit;
        v.message = std::move(message);
        out_.push_back(std::move(v));
    }

private:
    const Rehearsal& r_;
    std::vector<RuleViolation>& out_;
};

}  // namespace

CheckRules default_rules(const RoverModel& rover) {
    CheckRules r;
    // In degrees as the rover file gave it (30, not 29.999999999999996 from the round trip through radians).
    r.max_tilt_deg = std::round(rad_to_deg(rover.max_tilt_rad) * 1e9) / 1e9;
    return r;
}

double zone_margin_m(const CheckRules& rules, const std::string& zone) {
    for (const ZoneMargin& m : rules.zone_margins)
        if (m.zone == zone) return m.margin_m;
    return rules.keepout_margin_m;
}

double distance_to_zone_m(const Zone& zone, Vec2 p) {
    if (contains(zone, p)) return 0.0;
    return edge_distance_m(zone, p);
}

double depth_in_zone_m(const Zone& zone, Vec2 p) {
    const double e = edge_distance_m(zone, p);
    return contains(zone, p) ? e : -e;
}

std::array<Vec2, 4> footprint(const RoverModel& rover, const Pose2& pose) {
    double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
    for (const WheelMount& w : rover.wheels) {
        x0 = std::min(x0, w.centre_rover_m.x() - rover.wheel_radius_m);
        x1 = std::max(x1, w.centre_rover_m.x() + rover.wheel_radius_m);
        y0 = std::min(y0, w.centre_rover_m.y() - 0.5 * rover.wheel_width_m);
        y1 = std::max(y1, w.centre_rover_m.y() + 0.5 * rover.wheel_width_m);
    }
    const double c = std::cos(pose.yaw_rad), s = std::sin(pose.yaw_rad);
    auto at = [&](double x, double y) { return Vec2(pose.x_m + c * x - s * y, pose.y_m + s * x + c * y); };
    return {at(x0, y0), at(x1, y0), at(x1, y1), at(x0, y1)};
}

// Sample::clearance_m arrives with issue 10 (sim/clearance.hpp): read it
// when the rehearsal has it, so this builds with and without.
template <typename S>
double clearance_of(const S& s) {
    if constexpr (requires { s.clearance_m; }) return s.clearance_m;
    else return std::numeric_limits<double>::quiet_NaN();
}

double sample_clearance_m(const Sample& s) { return clearance_of(s); }

std::vector<RuleViolation> check_rehearsal(const Rehearsal& r, const CheckContext& ctx, const CheckRules& rules,
                                           std::vector<char>* zone_entered) {
    std::vector<RuleViolation> out;
    const std::vector<Zone> none;
    const std::vector<Zone>& keepout = ctx.keepout ? *ctx.keepout : none;
    const std::vector<Zone>& keepin = ctx.keepin ? *ctx.keepin : none;
    if (zone_entered) zone_entered->assign(keepout.size(), 0);
    if (r.samples.empty()) return out;
    Collector col(r, out);
    const RoverModel& rover = *ctx.rover;

    // Per-zone margins and a reject radius round the reference.
    std::vector<double> margin(keepout.size());
    for (size_t z = 0; z < keepout.size(); ++z) margin[z] = zone_margin_m(rules, keepout[z].name);
    double reach_m = 0.0;  // footprint corners' farthest distance from the reference
    for (const Vec2& c : footprint(rover, Pose2{}))
        reach_m = std::max(reach_m, c.norm());
    const bool keepout_fp = rules.keepout_reference == ZoneReference::Footprint;
    const bool keepin_fp = rules.keepin_reference == ZoneReference::Footprint;
    std::vector<char> entered(keepout.size(), 0);

    // Stretches: per wheel off the ground, and joints at a limit.
    std::array<double, kWheels> lifted_m{};
    std::array<bool, kWheels> lift_reported{};
    double joint_m = 0.0;
    bool joint_reported = false;
    // Keep-in: per command, a near-miss once and a departure once (a
    // departure after a near-miss is still reported).
    int keepin_command = std::numeric_limits<int>::min();
    bool keepin_near_reported = false, keepin_left_reported = false;
    const double nan = std::numeric_limits<double>::quiet_NaN();

    for (size_t i = 0; i < r.samples.size(); ++i) {
        const Sample& s = r.samples[i];
        const Vec2 p(s.state.pose.x_m, s.state.pose.y_m);
        const int cmd = i == 0 ? -1 : s.command;
        const std::string where = i == 0 ? "at the start {at}" : "at {at}";
        std::array<Vec2, 4> fp;
        if (keepout_fp || keepin_fp) fp = footprint(rover, s.state.pose);

        if (rules.keepout) {
            for (size_t z = 0; z < keepout.size(); ++z) {
                if (entered[z]) continue;
                const Zone& zone = keepout[z];
                const double grow = margin[z] + (keepout_fp ? reach_m : 0.0);
                if (p.x() < zone.min_m.x() - grow || p.y() < zone.min_m.y() - grow || p.x() > zone.max_m.x() + grow ||
                    p.y() > zone.max_m.y() + grow)
                    continue;
                const double d = keepout_fp ? footprint_distance_m(zone, fp) : distance_to_zone_m(zone, p);
                const bool hit = margin[z] > 0 ? d <= margin[z] : d == 0.0;
                if (!hit) continue;
                entered[z] = 1;
                std::string what = keepout_fp ? "the rover footprint" : "the rover centre";
                std::string msg = d == 0.0 ? what + " entered keep-out zone '" + zone.name + "' " + where +
                                                 "; the rover would halt here"
                                           : what + " came within " + fmt("%.2f", d) + " m of keep-out zone '" +
                                                 zone.name + "' " + where + " (margin " + fmt("%.2f", margin[z]) +
                                                 " m)";
                col.add(rule::kKeepout, i, d, margin[z], std::move(msg), zone.name);
            }
        }
        if (cmd != keepin_command) {
            keepin_command = cmd;
            keepin_near_reported = keepin_left_reported = false;
        }
        if (rules.keepin && !keepin.empty() && !keepin_left_reported) {
            double depth = -std::numeric_limits<double>::infinity();
            const Zone* best = &keepin.front();
            for (const Zone& z : keepin) {
                const double d = keepin_fp ? footprint_depth_m(z, fp) : depth_in_zone_m(z, p);
                if (d > depth) {
                    depth = d;
                    best = &z;
                }
            }
            const bool left = depth < 0;
            const bool near = !left && rules.keepin_margin_m > 0 && depth < rules.keepin_margin_m;
            if ((left && !keepin_left_reported) || (near && !keepin_near_reported)) {
                keepin_near_reported = true;
                keepin_left_reported = left;
                const std::string what = keepin_fp ? "the rover footprint" : "the rover centre";
                std::string msg = depth < 0 ? what + " left the keep-in corridor" +
                                                  (keepin.size() > 1 ? "s" : " '" + best->name + "'") + " " + where
                                            : what + " came within " + fmt("%.2f", depth) + " m of the edge of keep-in corridor '" +
                                                  best->name + "' " + where + " (margin " +
                                                  fmt("%.2f", rules.keepin_margin_m) + " m)";
                col.add(rule::kKeepin, i, depth, rules.keepin_margin_m, std::move(msg), best->name);
            }
        }
        // Tilt and clearance: reported once per command where the limit is
        // first broken, with the worst value the command reaches (`value`).
        if (rules.tilt) {
            const double tilt_deg = rad_to_deg(tilt_rad(s.state));
            const auto tilt_text = [&](double first, double worst, const std::string& at) {
                // Enough decimals to show it is beyond: 12.04 is not "12.0 exceeds 12".
                std::string shown = fmt("%.1f", first);
                for (int d = 2; d <= 4 && std::strtod(shown.c_str(), nullptr) <= rules.max_tilt_deg; ++d)
                    shown = fmt(("%." + std::to_string(d) + "f").c_str(), first);
                return "tilt " + shown + " deg exceeds the " + fmt("%g", rules.max_tilt_deg) +
                       " deg limit " + at + (worst > first + 0.05 ? " (up to " + fmt("%.1f", worst) + " deg in this command)" : "");
            };
            if (tilt_deg > rules.max_tilt_deg) {
                if (RuleViolation* v = col.find(rule::kTilt, cmd)) {
                    if (tilt_deg > v->value) {
                        v->value = tilt_deg;
                        v->message = tilt_text(rad_to_deg(tilt_rad(v->state)), tilt_deg, v->sample == 0 ? "at the start {at}" : "at {at}");
                    }
                } else {
                    col.add(rule::kTilt, i, tilt_deg, rules.max_tilt_deg, tilt_text(tilt_deg, tilt_deg, where));
                }
            }
        }
        if (rules.stability && (s.flags & kFlagUnstable) && !col.seen(rule::kStability, cmd))
            col.add(rule::kStability, i, nan, nan,
                    "the centre of mass is outside the wheels' support polygon " + where + " (tip-over risk)");
        if (rules.settle && (s.flags & kFlagNotConverged) && !col.seen(rule::kSettle, cmd))
            col.add(rule::kSettle, i, nan, nan,
                    "the wheel-terrain contacts could not all be met " + where +
                        " (rough terrain or joint limits): the predicted pose is a compromise, not a solution");
        if (rules.clearance) {
            const double c = sample_clearance_m(s);
            const auto clearance_text = [&](double first, double worst, const std::string& at) {
                return "chassis clearance " + fmt("%.3f", first) + " m is below the " + fmt("%g", rules.min_clearance_m) +
                       " m margin " + at +
                       (worst < first - 5e-4 ? " (down to " + fmt("%.3f", worst) + " m in this command)" : "") +
                       (worst <= 0 ? (worst < 0 ? " (the body enters the ground by up to " + fmt("%.3f", -worst) +
                                                      " m: high-centred)"
                                                : " (the body touches the ground: high-centred)")
                                   : "");
            };
            // The margin itself passes: clearance equal to it to within float
            // rounding (a ridge exactly at it) is not below it.
            if (std::isfinite(c) && c < rules.min_clearance_m - 1e-6) {
                if (RuleViolation* v = col.find(rule::kClearance, cmd)) {
                    if (c < v->value) {
                        const double first = sample_clearance_m(r.samples[v->sample]);
                        v->value = c;
                        v->message = clearance_text(first, c, v->sample == 0 ? "at the start {at}" : "at {at}");
                    }
                } else {
                    col.add(rule::kClearance, i, c, rules.min_clearance_m, clearance_text(c, c, where));
                }
            }
        }
        // Stretches, measured by the wheels' travel over the ground (so turns in place count).
        if (i > 0) {
            const Sample& prev = r.samples[i - 1];
            double mean_step = 0.0;
            std::array<double, kWheels> step{};
            for (int w = 0; w < kWheels; ++w) {
                step[w] = (s.contact_m[w] - prev.contact_m[w]).head<2>().norm();
                mean_step += step[w] / kWheels;
            }
            if (rules.joint_limit) {
                if (s.flags & kFlagJointLimit) {
                    joint_m += mean_step;
                    const bool broke = rules.joint_limit_max_m > 0 ? joint_m > rules.joint_limit_max_m : true;
                    if (broke && !joint_reported && !col.seen(rule::kJointLimit, cmd)) {
                        joint_reported = true;
                        col.add(rule::kJointLimit, i, joint_m, rules.joint_limit_max_m,
                                rules.joint_limit_max_m > 0
                                    ? "a suspension joint has been at its limit for " + fmt("%.2f", joint_m) +
                                          " m, more than the " + fmt("%g", rules.joint_limit_max_m) + " m allowed, " + where
                                    : "a suspension joint reached its limit " + where);
                    }
                } else {
                    joint_m = 0.0;
                    joint_reported = false;
                }
            }
            if (rules.lift_off) {
                for (int w = 0; w < kWheels; ++w) {
                    if (!(s.contact_mask & (1u << w))) {
                        // The travel since the previous sample, when it was already off.
                        if (!(prev.contact_mask & (1u << w))) lifted_m[w] += step[w];
                        if (lifted_m[w] > rules.lift_off_max_m && !lift_reported[w] && !col.seen(rule::kLiftOff, cmd)) {
                            lift_reported[w] = true;
                            col.add(rule::kLiftOff, i, lifted_m[w], rules.lift_off_max_m,
                                    std::string("wheel ") + kWheelNames[w] + " has been off the ground for " +
                                        fmt("%.2f", lifted_m[w]) + " m, more than the " +
                                        fmt("%g", rules.lift_off_max_m) + " m allowed, " + where);
                        }
                    } else {
                        lifted_m[w] = 0.0;
                        lift_reported[w] = false;
                    }
                }
            }
        }
    }
    // Stops: the rehearsal could not go on.
    for (const Event& e : r.events) {
        if (e.kind != Event::Kind::Stop || e.code == "keepout") continue;
        const bool terrain = e.code == "off_terrain" || e.code == "hole";
        const size_t i = std::min(e.sample, r.samples.size() - 1);
        std::string msg = e.message;
        col.add(terrain ? rule::kTerrain : rule::kStopped, i, nan, nan, std::move(msg));
        out.back().zone = e.code;  // which stop
        // The event's own position (a wheel over a hole) is where it happened.
        out.back().state.pose.x_m = e.at_m.x();
        out.back().state.pose.y_m = e.at_m.y();
        out.back().state.z_m = e.at_m.z();
    }
    if (rules.goal && ctx.goal) {
        const Sample& end = r.samples.back();
        const Vec2 p(end.state.pose.x_m, end.state.pose.y_m);
        const double d = (p - ctx.goal->p_m).norm();
        if (d > ctx.goal->tolerance_m)
            col.add(rule::kGoal, r.samples.size() - 1, d, ctx.goal->tolerance_m,
                    "the drive ends " + fmt("%.2f", d) + " m from the goal, beyond its " +
                        fmt("%g", ctx.goal->tolerance_m) + " m tolerance, at {at}");
        if (ctx.goal->yaw_rad) {
            const double dyaw = std::abs(rad_to_deg(wrap_angle_rad(end.state.pose.yaw_rad - *ctx.goal->yaw_rad)));
            if (dyaw > rad_to_deg(ctx.goal->yaw_tolerance_rad))
                col.add(rule::kGoal, r.samples.size() - 1, dyaw, rad_to_deg(ctx.goal->yaw_tolerance_rad),
                        "the drive ends facing " + fmt("%.1f", dyaw) + " deg away from the goal heading, beyond its " +
                            fmt("%g", rad_to_deg(ctx.goal->yaw_tolerance_rad)) + " deg tolerance, at {at}");
        }
    }
    std::stable_sort(out.begin(), out.end(),
                     [](const RuleViolation& a, const RuleViolation& b) { return a.sample < b.sample; });
    if (zone_entered) *zone_entered = entered;
    return out;
}

std::vector<CommandRow> command_table(const Rehearsal& r) {
    std::vector<CommandRow> rows(size_t(std::max(0, r.commands)));
    for (size_t i = 0; i < rows.size(); ++i) {
        CommandRow& row = rows[i];
        row.index = int(i);
        if (i >= r.command_first_sample.size() || r.samples.empty()) continue;
        row.driven = true;
        const size_t first = r.command_first_sample[i];
        const size_t last = i + 1 < r.command_first_sample.size() ? r.command_first_sample[i + 1]
                                                                   : r.samples.size() - 1;
        row.completed = i + 1 < r.command_first_sample.size() || r.completed;
        row.start = r.samples[first].state;
        row.end = r.samples[last].state;
        row.distance_m = r.samples[last].distance_m - r.samples[first].distance_m;
        row.duration_s = r.samples[last].time_s - r.samples[first].time_s;
        double min_c = std::numeric_limits<double>::infinity();
        bool any_c = false;
        for (size_t k = first; k <= last; ++k) {
            row.max_tilt_deg = std::max(row.max_tilt_deg, rad_to_deg(tilt_rad(r.samples[k].state)));
            const double c = sample_clearance_m(r.samples[k]);
            if (std::isfinite(c)) {
                min_c = std::min(min_c, c);
                any_c = true;
            }
        }
        if (any_c) row.min_clearance_m = min_c;
        for (const Event& e : r.events)
            if (e.command == int(i) && std::find(row.events.begin(), row.events.end(), e.code) == row.events.end())
                row.events.push_back(e.code);
    }
    return rows;
}

}  // namespace traverse
