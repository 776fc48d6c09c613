#include "sim/settle.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <optional>
#include <tuple>

namespace traverse {
namespace {

// A wheel this close to the ground at the start of a settle (the last pose's
// contact set, moved one step) carries in the first retry (settle()).
constexpr double kNearGapM = 0.005;

using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat6 = Eigen::Matrix<double, 6, 6>;

// Unknowns of the contact equations.
enum Q { kZ = 0, kRoll, kPitch, kRocker, kBogieL, kBogieR };

Vec6 to_q(const RoverState& s) {
    Vec6 q;
    q << s.z_m, s.roll_rad, s.pitch_rad, s.rocker_rad, s.bogie_left_rad, s.bogie_right_rad;
    return q;
}

void from_q(const Vec6& q, RoverState& s) {
    s.z_m = q[kZ];
    s.roll_rad = q[kRoll];
    s.pitch_rad = q[kPitch];
    s.rocker_rad = q[kRocker];
    s.bogie_left_rad = q[kBogieL];
    s.bogie_right_rad = q[kBogieR];
}

// Rodrigues' rotation about a unit axis.
Mat3 rot(const Vec3& axis, double angle) {
    const double c = std::cos(angle), s = std::sin(angle), t = 1.0 - c;
    const double x = axis.x(), y = axis.y(), z = axis.z();
    Mat3 R;
    R << t * x * x + c, t * x * y - s * z, t * x * z + s * y,  //
        t * x * y + s * z, t * y * y + c, t * y * z - s * x,     //
        t * x * z - s * y, t * y * z + s * x, t * z * z + c;
    return R;
}

// Wheel centres in the rover frame and their derivatives with respect to the
// rocker and the bogie of their side.
struct RoverFrameKinematics {
    std::array<Vec3, kWheels> centre;
    std::array<Vec3, kWheels> d_rocker;  // d centre / d rocker (with the differential sign)
    std::array<Vec3, kWheels> d_bogie;   // d centre / d own-side bogie
};

RoverFrameKinematics rover_frame_kinematics(const RoverModel& m, double rocker, double bogie_l,
                                            double bogie_r) {
    RoverFrameKinematics k;
    const Vec3& a = m.joint_axis;
    const Mat3 R_rocker_left = rot(a, rocker);
    std::array<Mat3, 2> R_rocker{R_rocker_left, R_rocker_left.transpose()};  // the differential: -rocker
    std::array<Mat3, 2> R_rb{rot(a, rocker + bogie_l), rot(a, -rocker + bogie_r)};
    std::array<Vec3, 2> bogie_pivot;
    for (int s = 0; s < 2; ++s)
        bogie_pivot[s] = m.rocker_pivot_m[s] + R_rocker[s] * (m.bogie_pivot_m[s] - m.rocker_pivot_m[s]);
    for (int i = 0; i < kWheels; ++i) {
        const WheelMount& w = m.wheels[i];
        const int s = static_cast<int>(w.side);
        const double sign = s == 0 ? 1.0 : -1.0;
        Vec3 c;
        if (w.link == Link::Rocker) {
            c = m.rocker_pivot_m[s] + R_rocker[s] * (w.centre_rover_m - m.rocker_pivot_m[s]);
            k.d_bogie[i].setZero();
        } else {
            c = bogie_pivot[s] + R_rb[s] * (w.centre_rover_m - m.bogie_pivot_m[s]);
            k.d_bogie[i] = a.cross(c - bogie_pivot[s]);
        }
        k.centre[i] = c;
        k.d_rocker[i] = sign * a.cross(c - m.rocker_pivot_m[s]);
    }
    return k;
}

// One evaluation of the contact equations at q.
struct Evaluation {
    std::array<double, kWheels> residual{};   // distance - radius
    std::array<Vec6, kWheels> gradient{};     // d residual / d q
    std::array<WheelContact, kWheels> wheel{};
    std::array<uint32_t, kWheels> triangle = [] {  // the closest triangle found (UINT32_MAX: none)
        std::array<uint32_t, kWheels> a{};
        a.fill(UINT32_MAX);
        return a;
    }();
    std::array<Vec3, kWheels> searched_at{};  // where that triangle was searched for (reuse is measured from there)
};

class ContactSystem {
public:
    ContactSystem(const RoverModel& m, const Terrain& t, Pose2 pose, SettleScratch& scratch,
                  const SettleOptions& opt)
        : m_(m), t_(t), pose_(pose), Rz_(rot(Vec3::UnitZ(), pose.yaw_rad)), scratch_(scratch), opt_(opt) {
        // Roll and pitch within a quarter turn: beyond it the rover is on its
        // back, which no settle of a rover on its wheels reaches (with only
        // the wheels of one side on the ground -- the others off the map's
        // edge -- the descent had rolled it over onto them).
        lo_ << -1e300, -0.5 * kPi, -0.5 * kPi, m.rocker_min_rad, m.bogie_min_rad, m.bogie_min_rad;
        hi_ << 1e300, 0.5 * kPi, 0.5 * kPi, m.rocker_max_rad, m.bogie_max_rad, m.bogie_max_rad;
    }

    // `near`: an evaluation close by (the line search's base); a wheel whose
    // centre is within SettleOptions::reuse_contact_m of its centre there
    // is measured against the triangle found there, not searched for again.
    void evaluate(const Vec6& q, Evaluation& ev, const Evaluation* near = nullptr) {
        const RoverFrameKinematics k = rover_frame_kinematics(m_, q[kRocker], q[kBogieL], q[kBogieR]);
        const Mat3& Rz = Rz_;
        const Mat3 Ry = rot(Vec3::UnitY(), -q[kPitch]);
        const Mat3 Rx = rot(Vec3::UnitX(), q[kRoll]);
        const Mat3 RzRy = Rz * Ry;
        const Mat3 R = RzRy * Rx;
        const Vec3 p(pose_.x_m, pose_.y_m, q[kZ]);
        const double reach = m_.wheel_radius_m + opt_.search_m;
        for (int i = 0; i < kWheels; ++i) {
            const Vec3 c = p + R * k.centre[i];
            WheelContact& wc = ev.wheel[i];
            wc.centre_m = c;
            SurfacePoint sp;
            ev.triangle[i] = UINT32_MAX;
            if (!over_hole_[i]) {
                const bool reuse = near && probed_[i] && near->triangle[i] != UINT32_MAX &&
                                   (c - near->searched_at[i]).norm() < opt_.reuse_contact_m;
                sp = reuse ? t_.closest_on(near->triangle[i], c) : t_.closest_point(c, reach, scratch_.caches[i]);
                if (!probed_[i]) probe(i, c, sp);
                if (sp.found) {
                    ev.triangle[i] = sp.triangle;
                    ev.searched_at[i] = reuse ? near->searched_at[i] : c;
                }
            }
            if (over_hole_[i]) {  // unknown terrain: never lean on it
                wc.has_surface = false;
                ev.residual[i] = opt_.search_m;
                ev.gradient[i].setZero();
                wc.gap_m = opt_.search_m;
                continue;
            }
            wc.has_surface = true;
            if (!sp.found) {
                // Far above the surface (a cold start): fall towards the ground below.
                wc.point_m = Vec3(c.x(), c.y(), ground_below_[i]);
                wc.normal = Vec3::UnitZ();
                wc.gap_m = c.z() - ground_below_[i] - m_.wheel_radius_m;
                ev.residual[i] = wc.gap_m;
            }
            if (sp.found) {
                wc.point_m = sp.point_m;
                wc.normal = sp.direction;
                double distance = sp.distance_m;
                // Signed distance: a centre under the surface (sunk into a
                // rock) must be pushed out, not held at one radius below it.
                if ((c - sp.point_m).dot(sp.face_normal) < 0.0) {
                    const auto h = t_.height_at(c.x(), c.y());
                    if (h && *h > c.z()) {
                        distance = -distance;
                        wc.normal = -sp.direction;
                    }
                }
                wc.gap_m = distance - m_.wheel_radius_m;
                ev.residual[i] = wc.gap_m;
            }
            // d c / d q, then project on the contact direction.
            const Vec3 rx = Rx * k.centre[i];
            const Vec3 d_roll = RzRy * Vec3::UnitX().cross(rx);
            const Vec3 d_pitch = Rz * (-Vec3::UnitY()).cross(Ry * rx);
            const Vec3& n = wc.normal;
            Vec6& g = ev.gradient[i];
            g[kZ] = n.z();
            g[kRoll] = n.dot(d_roll);
            g[kPitch] = n.dot(d_pitch);
            g[kRocker] = n.dot(R * k.d_rocker[i]);
            g[kBogieL] = m_.wheels[i].side == Side::Left ? n.dot(R * k.d_bogie[i]) : 0.0;
            g[kBogieR] = m_.wheels[i].side == Side::Right ? n.dot(R * k.d_bogie[i]) : 0.0;
        }
    }

    static double merit(const Evaluation& ev, const std::array<bool, kWheels>& enabled) {
        double f = 0.0;
        for (int i = 0; i < kWheels; ++i)
            if (enabled[i]) f += ev.residual[i] * ev.residual[i];
        return f;
    }

    static double max_abs_residual(const Evaluation& ev, const std::array<bool, kWheels>& enabled) {
        double r = 0.0;
        for (int i = 0; i < kWheels; ++i)
            if (enabled[i]) r = std::max(r, std::abs(ev.residual[i]));
        return r;
    }

    // Gauss-Newton with line search and joint limits until the enabled
    // contacts are met or no progress is possible. Returns iterations used.
    // `held`: coordinates kept where they are (the descent's joints at a limit).
    int solve(Vec6& q, Evaluation& ev, const std::array<bool, kWheels>& enabled, int budget,
              const std::array<bool, 6>* held = nullptr) {
        int it = 0;
        for (; it < budget; ++it) {
            const double f0 = merit(ev, enabled);
            if (max_abs_residual(ev, enabled) <= opt_.tolerance_m) break;
            Mat6 H = Mat6::Zero();
            Vec6 g = Vec6::Zero();
            for (int i = 0; i < kWheels; ++i) {
                if (!enabled[i]) continue;
                H.noalias() += ev.gradient[i] * ev.gradient[i].transpose();
                g.noalias() += ev.residual[i] * ev.gradient[i];
            }
            // Active set: a coordinate at a bound, pushed outward, is frozen.
            std::array<bool, 6> frozen = held ? *held : std::array<bool, 6>{};
            Vec6 step;
            for (int pass = 0; pass < 4; ++pass) {
                Mat6 A = H;
                Vec6 b = -g;
                for (int j = 0; j < 6; ++j) {
                    A(j, j) += 1e-9 + 1e-7 * H(j, j);
                    if (frozen[j]) {
                        A.row(j).setZero();
                        A.col(j).setZero();
                        A(j, j) = 1.0;
                        b[j] = 0.0;
                    }
                }
                step = A.ldlt().solve(b);
                bool changed = false;
                for (int j = kRoll; j < 6; ++j) {
                    if (frozen[j]) continue;
                    if ((q[j] <= lo_[j] && step[j] < 0) || (q[j] >= hi_[j] && step[j] > 0)) {
                        frozen[j] = true;
                        changed = true;
                    }
                }
                if (!changed) break;
            }
            if (!step.allFinite()) break;
            // Backtracking line search on the weighted squared residual.
            double t = 1.0;
            bool accepted = false;
            Vec6 q_try;
            for (int ls = 0; ls < 12; ++ls, t *= 0.5) {
                q_try = (q + t * step).cwiseMax(lo_).cwiseMin(hi_);
                evaluate(q_try, trial_, &ev);
                if (merit(trial_, enabled) < f0 * (1.0 - 1e-4 * t) || merit(trial_, enabled) == 0.0) {
                    accepted = true;
                    break;
                }
            }
            if (!accepted) break;  // a least-squares minimum: the contacts conflict
            const double moved = (q_try - q).cwiseAbs().maxCoeff();
            q = q_try;
            ev = trial_;
            if (moved < 1e-12) break;
        }
        return it;
    }

    // Height of the centre of mass and its gradient with respect to q (the
    // mass is the chassis's: the joints move none of it).
    double com_height(const Vec6& q) const {
        const Mat3 R = rot(Vec3::UnitZ(), pose_.yaw_rad) * rot(Vec3::UnitY(), -q[kPitch]) * rot(Vec3::UnitX(), q[kRoll]);
        return q[kZ] + (R * m_.centre_of_mass_m).z();
    }
    Vec6 com_gradient(const Vec6& q) const {
        const Mat3 Rz = rot(Vec3::UnitZ(), pose_.yaw_rad);
        const Mat3 Ry = rot(Vec3::UnitY(), -q[kPitch]);
        const Vec3 rx = rot(Vec3::UnitX(), q[kRoll]) * m_.centre_of_mass_m;
        Vec6 g = Vec6::Zero();
        g[kZ] = 1.0;
        g[kRoll] = (Rz * Ry * Vec3::UnitX().cross(rx)).z();
        g[kPitch] = (Rz * (-Vec3::UnitY()).cross(Ry * rx)).z();
        return g;
    }

    // Gravity's rest from a configuration that meets the enabled contacts: an
    // active-set descent of the centre of mass's height with the wheels as
    // unilateral contacts and the joint limits as bounds. Where the contacts
    // and limits leave the rover a way to move (a bogie with one wheel down
    // and one lifted), it moves along it, downhill, until a limit stops it or
    // a lifted wheel touches (then that wheel carries). At a stationary
    // point a limit that holds nothing (its reaction would pull the joint
    // back into its range) is let go and the descent goes on. At most
    // kDescentRounds moves; returns the solver iterations used.
    static constexpr int kDescentRounds = 4 * kWheels;
    int descend(Vec6& q, Evaluation& ev, std::array<bool, kWheels>& enabled, int budget) {
        using MatA = Eigen::Matrix<double, Eigen::Dynamic, 6, 0, kWheels + 3, 6>;
        using VecA = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kWheels + 3, 1>;
        std::array<bool, 6> released{};
        int used = 0;
        for (int round = 0; round < kDescentRounds && used < budget; ++round) {
            std::array<bool, 6> held{};
            int n_held = 0;
            for (int j = kRocker; j <= kBogieR; ++j) {
                const bool locked = hi_[j] - lo_[j] < 1e-12;
                held[j] = locked || (!released[j] && (q[j] <= lo_[j] + 1e-9 || q[j] >= hi_[j] - 1e-9));
                n_held += held[j];
            }
            std::array<int, kWheels> rows{};
            int n = 0;
            for (int i = 0; i < kWheels; ++i)
                if (enabled[i]) rows[n++] = i;
            // Six wheels down and no joint held (the usual pose): six
            // independent contacts fix all six coordinates, no limit to let go.
            // Fewer than three: no support to descend on (reported unstable).
            if ((n == kWheels && n_held == 0) || n < 3) break;
            // The active constraints' gradients: the carrying wheels, then the
            // held joints (unit rows). Gravity balanced by them, in the least
            // squares sense: g = A^T m; what is left, -(g - A^T m), is the
            // steepest way down that keeps them (zero at an equilibrium).
            MatA A(n + n_held, 6);
            for (int r = 0; r < n; ++r) A.row(r) = ev.gradient[rows[r]].transpose();
            std::array<int, 3> held_joint{};
            for (int j = kRocker, r = n; j <= kBogieR; ++j)
                if (held[j]) {
                    A.row(r).setZero();
                    A(r, j) = 1.0;
                    held_joint[r - n] = j;
                    ++r;
                }
            const Vec6 g = com_gradient(q);
            Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kWheels + 3, kWheels + 3> N = A * A.transpose();
            N.diagonal().array() += 1e-12;
            const VecA mult = N.ldlt().solve(A * g);
            Vec6 d = -(g - A.transpose() * mult);
            for (int j = 0; j < 6; ++j)
                if (held[j]) d[j] = 0.0;
            if (!d.allFinite() || !mult.allFinite()) break;
            if (d.cwiseAbs().maxCoeff() > 1e-7) {
                // Downhill along the contacts: as far as 5 cm or 0.05 rad, a
                // joint's limit, or the first lifted wheel that would touch.
                double t = 0.05 / d.cwiseAbs().maxCoeff();
                int cut_joint = -1;
                for (int j = kRocker; j <= kBogieR; ++j) {
                    if (held[j]) continue;
                    const double room = d[j] > 0 ? hi_[j] - q[j] : d[j] < 0 ? q[j] - lo_[j] : 1e300;
                    if (std::max(0.0, room) / std::abs(d[j]) < t) {
                        t = std::max(0.0, room) / std::abs(d[j]);
                        cut_joint = j;
                    }
                }
                int touch = -1;
                for (int i = 0; i < kWheels; ++i) {
                    if (enabled[i] || !ev.wheel[i].has_surface || over_hole_[i]) continue;
                    const double rate = ev.gradient[i].dot(d);
                    if (rate >= 0) continue;
                    const double ti = std::max(0.0, ev.residual[i]) / -rate;
                    if (ti < t) {
                        t = ti;
                        touch = i;
                        cut_joint = -1;
                    }
                }
                // Line search: lower, every enabled contact met, no lifted
                // wheel in the ground. At the touch point the touching wheel
                // carries from there on (the body may rise by the solver's
                // tolerance band to meet it exactly, never more).
                const double f0 = com_height(q);
                bool accepted = false;
                Vec6 q_try;
                Evaluation ev_try;
                std::array<bool, kWheels> next;
                for (int ls = 0; ls < 6 && !accepted; ++ls, t *= 0.5) {
                    next = enabled;
                    const bool touching = touch >= 0 && ls == 0;
                    if (touching) next[touch] = true;
                    q_try = (q + t * d).cwiseMax(lo_).cwiseMin(hi_);
                    for (int j = 0; j < 6; ++j)
                        if (held[j]) q_try[j] = q[j];
                    evaluate(q_try, ev_try);
                    used += solve(q_try, ev_try, next, std::max(1, budget - used), &held);
                    // A lifted wheel the step's curvature (or an edge) put in the ground carries too.
                    bool sunk = false;
                    for (int i = 0; i < kWheels; ++i)
                        if (!next[i] && ev_try.wheel[i].has_surface && !over_hole_[i] &&
                            ev_try.wheel[i].gap_m < -opt_.contact_gap_m) {
                            next[i] = true;
                            sunk = true;
                        }
                    if (sunk) used += solve(q_try, ev_try, next, std::max(1, budget - used), &held);
                    if (max_abs_residual(ev_try, next) > 10 * opt_.tolerance_m) continue;
                    bool in_ground = false;
                    for (int i = 0; i < kWheels; ++i)
                        in_ground |= !next[i] && ev_try.wheel[i].has_surface && !over_hole_[i] &&
                                     ev_try.wheel[i].gap_m < -opt_.contact_gap_m;
                    if (in_ground) continue;
                    const double f = com_height(q_try);
                    accepted = f < f0 || ((touching || sunk) && f <= f0 + opt_.contact_gap_m);
                }
                if (!accepted) break;
                q = q_try;
                ev = ev_try;
                enabled = next;
                // A limit let go stays free until the step that meets it again.
                if (cut_joint >= 0) released[cut_joint] = false;
                continue;
            }
            // Stationary: every held limit must hold (its multiplier pushes
            // the joint into the limit). Wheels are not lifted here by the
            // sign of their normal loads: on an edge that sign says a
            // frictionless wheel would slide off it, which a driven wheel does
            // not (the contact-set search lifts wheels).
            const double tol = -1e-9 * std::max(1.0, g.norm());
            double worst = tol;
            int let_go = -1;
            for (int r = n; r < n + n_held; ++r) {
                const int j = held_joint[r - n];
                if (hi_[j] - lo_[j] < 1e-12) continue;
                const double push = q[j] <= lo_[j] + 1e-9 ? mult[r] : -mult[r];  // >= 0: the limit holds
                if (push < worst) {
                    worst = push;
                    let_go = j;
                }
            }
            if (let_go < 0) break;
            released[let_go] = true;
        }
        return used;
    }

    bool over_hole(int i) const { return over_hole_[i]; }

    // Once a settle per wheel: is there terrain right under it? Free when the
    // closest triangle lies below the wheel, a height query otherwise.
    void probe(int i, const Vec3& c, const SurfacePoint& sp) {
        probed_[i] = true;
        if (sp.found && sp.projects_inside) {
            ground_below_[i] = sp.point_m.z();
            return;
        }
        const auto h = t_.height_at(c.x(), c.y());
        over_hole_[i] = !h.has_value();
        ground_below_[i] = h.value_or(0.0);
    }

    const Vec6& lo() const { return lo_; }
    const Vec6& hi() const { return hi_; }

private:
    const RoverModel& m_;
    const Terrain& t_;
    Pose2 pose_;
    Mat3 Rz_;  // the commanded heading's rotation, fixed for the settle
    SettleScratch& scratch_;
    const SettleOptions& opt_;
    Vec6 lo_, hi_;
    Evaluation trial_;
    std::array<bool, kWheels> over_hole_{};  // no terrain under the wheel at this pose
    std::array<bool, kWheels> probed_{};
    std::array<double, kWheels> ground_below_{};
};

bool base_has_surface(const Evaluation& ev, int i) { return ev.wheel[i].has_surface; }

// Does wheel i touch? Carrying (enabled): its contact met; relaxed: within the contact gap.
bool touches(const Evaluation& ev, int i, bool enabled, const SettleOptions& o) {
    const WheelContact& w = ev.wheel[i];
    return w.has_surface && (enabled ? std::abs(ev.residual[i]) <= 10 * o.tolerance_m : w.gap_m <= o.contact_gap_m);
}

// Is p inside the convex hull of the n <= 6 points (2-D)? Monotone-chain hull, then side tests.
bool inside_support(std::array<Vec2, kWheels> pts, size_t n, Vec2 p) {
    if (n < 3) return false;
    std::sort(pts.begin(), pts.begin() + n, [](const Vec2& a, const Vec2& b) {
        return a.x() < b.x() || (a.x() == b.x() && a.y() < b.y());
    });
    auto cross = [](const Vec2& o, const Vec2& a, const Vec2& b) {
        return (a.x() - o.x()) * (b.y() - o.y()) - (a.y() - o.y()) * (b.x() - o.x());
    };
    std::array<Vec2, 2 * kWheels> hull;
    size_t k = 0;
    for (size_t i = 0; i < n; ++i) {
        while (k >= 2 && cross(hull[k - 2], hull[k - 1], pts[i]) <= 0) --k;
        hull[k++] = pts[i];
    }
    for (size_t i = n - 1, t = k + 1; i-- > 0;) {
        while (k >= t && cross(hull[k - 2], hull[k - 1], pts[i]) <= 0) --k;
        hull[k++] = pts[i];
    }
    const size_t h = k - 1;
    if (h < 3) return false;
    for (size_t i = 0; i < h; ++i)
        if (cross(hull[i], hull[(i + 1) % h], p) < 0) return false;
    return true;
}

}  // namespace

std::array<Vec3, kWheels> wheel_centres(const RoverModel& model, const RoverState& s) {
    const RoverFrameKinematics k =
        rover_frame_kinematics(model, s.rocker_rad, s.bogie_left_rad, s.bogie_right_rad);
    const Mat3 R = R_site_rover(s);
    const Vec3 p = p_site_rover(s);
    std::array<Vec3, kWheels> out;
    for (int i = 0; i < kWheels; ++i) out[i] = p + R * k.centre[i];
    return out;
}

RoverState initial_guess(const RoverModel& model, const Terrain& terrain, Pose2 pose) {
    RoverState s;
    s.pose = pose;
    const Mat3 Rz = rot(Vec3::UnitZ(), pose.yaw_rad);
    // Least-squares plane z = a + b*u + c*v in the heading frame (u forward, v left).
    Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
    Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
    int found = 0;
    double rest_height = 0.0;
    for (const WheelMount& w : model.wheels) {
        const Vec3 c = Vec3(pose.x_m, pose.y_m, 0) + Rz * Vec3(w.centre_rover_m.x(), w.centre_rover_m.y(), 0);
        const auto h = terrain.height_at(c.x(), c.y());
        rest_height += w.centre_rover_m.z();
        if (!h) continue;
        const Eigen::Vector3d row(1.0, w.centre_rover_m.x(), w.centre_rover_m.y());
        A += row * row.transpose();
        rhs += row * *h;
        ++found;
    }
    rest_height /= kWheels;
    double ground = 0.0, slope_u = 0.0, slope_v = 0.0;
    if (found >= 3) {
        const Eigen::Vector3d abc = (A + 1e-9 * Eigen::Matrix3d::Identity()).ldlt().solve(rhs);
        ground = abc[0];
        slope_u = abc[1];
        slope_v = abc[2];
    } else if (const auto h = terrain.height_at(pose.x_m, pose.y_m)) {
        ground = *h;
    } else if (found > 0) {
        ground = rhs[0] / A(0, 0);
    } else {
        ground = terrain.origin_m().z();
    }
    s.pitch_rad = std::atan(slope_u);
    s.roll_rad = std::atan(slope_v * std::cos(s.pitch_rad));  // left side higher = right side down
    s.z_m = ground + (model.wheel_radius_m - rest_height) / (std::cos(s.pitch_rad) * std::cos(s.roll_rad));
    return s;
}

SettleResult settle(const RoverModel& model, const Terrain& terrain, Pose2 commanded,
                    RoverState& state, SettleScratch& scratch, const SettleOptions& options) {
    state.pose = commanded;
    ContactSystem sys(model, terrain, commanded, scratch, options);
    Vec6 q = to_q(state).cwiseMax(sys.lo()).cwiseMin(sys.hi());
    Evaluation ev;
    sys.evaluate(q, ev);

    std::array<bool, kWheels> enabled{};
    for (int i = 0; i < kWheels; ++i) enabled[i] = ev.wheel[i].has_surface;

    SettleResult result;
    const Vec6 q_start = q;
    const Evaluation ev_start = ev;
    const std::array<bool, kWheels> enabled_start = enabled;
    int budget = options.max_iterations;
    bool feasible = false;
    auto rounds = [&] {
        for (int round = 0; round < 2 * kWheels && budget > 0; ++round) {
            const int used = sys.solve(q, ev, enabled, budget);
            result.iterations += used;
            budget -= std::max(used, 1);
            feasible = ContactSystem::max_abs_residual(ev, enabled) <= 10 * options.tolerance_m;
            if (feasible) {
                // Probe the relaxed wheels: one that would penetrate must carry load.
                int worst = -1;
                double worst_gap = -options.contact_gap_m;
                for (int i = 0; i < kWheels; ++i)
                    if (!enabled[i] && ev.wheel[i].has_surface && ev.wheel[i].gap_m < worst_gap) {
                        worst = i;
                        worst_gap = ev.wheel[i].gap_m;
                    }
                if (worst < 0) break;
                enabled[worst] = true;
                feasible = false;
            } else {
                // The contacts conflict (a joint at its limit): the wheel that sits
                // highest above the ground is the one that lifts off.
                int lift = -1;
                double lift_gap = 10 * options.tolerance_m;
                for (int i = 0; i < kWheels; ++i)
                    if (enabled[i] && ev.residual[i] > lift_gap) {
                        lift = i;
                        lift_gap = ev.residual[i];
                    }
                if (lift < 0) break;  // all conflicting wheels penetrate: no consistent support
                enabled[lift] = false;
            }
        }
    };
    bool any_hole = false;
    for (int i = 0; i < kWheels; ++i) any_hole |= sys.over_hole(i);

    // A set of carrying wheels judged as a rest: its centre of mass's height
    // and whether that is over the support polygon of the touching wheels.
    struct Choice {
        Vec6 q;
        Evaluation ev;
        std::array<bool, kWheels> enabled;
        bool stable = false;
        double com_z = 0.0;
    };
    auto judge = [&](Choice& c) {
        RoverState st = state;
        from_q(c.q, st);
        const Vec3 com = p_site_rover(st) + R_site_rover(st) * model.centre_of_mass_m;
        c.com_z = com.z();
        std::array<Vec2, kWheels> pts;
        size_t n = 0;
        for (int i = 0; i < kWheels; ++i)
            if (touches(c.ev, i, c.enabled[i], options)) pts[n++] = c.ev.wheel[i].point_m.head<2>();
        c.stable = inside_support(pts, n, com.head<2>());
    };
    // One alternative from q_from: the set's contacts met, gravity's rest
    // on them, no other wheel in the ground; kept in `best` if there is none
    // yet, if it is stable where best is not, or if it is as stable and lower
    // by more than 0.01 mm (no flicker between equals). So where no set is
    // stable the lowest unstable one is kept, and the pose is flagged
    // unstable (a tip-over risk, reported).
    auto consider = [&](std::array<bool, kWheels> set, const Vec6& q_from, std::optional<Choice>& best) {
        if (std::count(set.begin(), set.end(), true) < 3) return;
        Choice c{q_from, Evaluation{}, set};
        sys.evaluate(c.q, c.ev);
        const int used = sys.solve(c.q, c.ev, set, options.max_iterations);
        result.iterations += used;
        if (ContactSystem::max_abs_residual(c.ev, set) > 10 * options.tolerance_m) return;
        if (!any_hole) result.iterations += sys.descend(c.q, c.ev, c.enabled, options.max_iterations);
        set = c.enabled;
        for (int i = 0; i < kWheels; ++i)
            if (!set[i] && c.ev.wheel[i].has_surface && c.ev.wheel[i].gap_m < -options.contact_gap_m) return;
        judge(c);
        if (!best || (c.stable && !best->stable) || (c.stable == best->stable && c.com_z < best->com_z - 1e-5)) best = c;
    };

    rounds();
    // The greedy rounds can fail where joints at their limits make the
    // contacts conflict (stiff bogies on bumps): from the least-squares
    // compromise of all six they wander far from the pose before (a wheel
    // lifted 25 cm) and end on fewer than three wheels, or run out of
    // iterations swapping wheels. Then every set of three or more wheels
    // over terrain is tried from the start, and gravity's choice among the
    // valid rests is kept (as in the search below; wheels with terrain in
    // reach at the start only). First, cheaply, the rounds once more from
    // the start with the wheels that touch there carrying (within
    // kNearGapM: the last pose's contact set moved one step), which mends
    // most such poses. The usual pose never gets here;
    // one that needs the search costs up to 42 solves (a jam, which has no
    // solution, pays them each time it is settled).
    auto touching = [&] {
        int n = 0;
        for (int i = 0; i < kWheels; ++i) n += touches(ev, i, enabled[i], options);
        return n;
    };
    bool searched = false;
    if (!feasible || touching() < 3) {
        std::array<bool, kWheels> near{};
        for (int i = 0; i < kWheels; ++i)
            near[i] = ev_start.wheel[i].has_surface && ev_start.wheel[i].gap_m <= kNearGapM;
        if (std::count(near.begin(), near.end(), true) >= 3 && near != enabled_start) {
            struct Attempt {
                Vec6 q;
                Evaluation ev;
                std::array<bool, kWheels> enabled;
                bool feasible;
                int budget;
            };
            const Attempt first{q, ev, enabled, feasible, budget};
            q = q_start;
            ev = ev_start;
            enabled = near;
            budget = options.max_iterations;
            rounds();
            if (!feasible || touching() < 3)  // no better: back to the first rounds' outcome
                std::tie(q, ev, enabled, feasible, budget) =
                    std::tie(first.q, first.ev, first.enabled, first.feasible, first.budget);
        }
    }
    if (!feasible || touching() < 3) {
        std::optional<Choice> best;
        for (unsigned bits = 1; bits < (1u << kWheels); ++bits) {
            std::array<bool, kWheels> set{};
            bool over_terrain = true;
            for (int i = 0; i < kWheels; ++i) {
                set[i] = (bits >> i) & 1u;
                over_terrain &= !set[i] || enabled_start[i];
            }
            if (over_terrain) consider(set, q_start, best);
        }
        if (best) {
            q = best->q;
            ev = best->ev;
            enabled = best->enabled;
            feasible = true;
            searched = true;
        } else if (!feasible && budget <= 0) {
            // No set of wheels meets its contacts, and the rounds ran out of
            // iterations: once more from the start with a larger budget.
            // (Failing again, this attempt is kept: the attempts are not
            // comparable by their residuals, which are over different sets
            // of wheels.) A pose with no solution pays the retries too: a
            // jam, which stops the drive, or a pose the drive goes on
            // through flagged not-converged.
            q = q_start;
            ev = ev_start;
            enabled = enabled_start;
            budget = 10 * options.max_iterations;
            rounds();
        }
    }

    // Gravity's rest on these contacts. Not over a hole: where the terrain
    // is unknown so is the rest (the drive stops there); the pose stays the
    // nearest that meets the known contacts. (A set the search chose has
    // had its descent.)
    if (feasible && !any_hole && !searched) result.iterations += sys.descend(q, ev, enabled, options.max_iterations);

    // The contact set gravity chooses. Where joints at their limits leave
    // wheels relaxed, other sets of wheels may hold the rover too: try
    // bringing each relaxed wheel down, alone or in place of one that
    // carries, or lifting one that carries; among the sets that meet their
    // contacts with no other wheel in the ground, keep the statically stable
    // one with the lowest centre of mass (the current one unless another is
    // lower by more than 0.01 mm: no flicker between equals).
    bool at_limit = false;
    for (int j = kRocker; j <= kBogieR; ++j) at_limit |= q[j] <= sys.lo()[j] + 1e-9 || q[j] >= sys.hi()[j] - 1e-9;
    if (feasible && at_limit && !searched) {
        bool relaxed = false;
        for (int i = 0; i < kWheels; ++i) relaxed |= !enabled[i] && ev.wheel[i].has_surface && !sys.over_hole(i);
        if (relaxed) {
            std::optional<Choice> best = Choice{q, ev, enabled};
            judge(*best);
            const Vec6 q0 = q;  // every alternative starts from the same pose
            const std::array<bool, kWheels> base = enabled;
            for (int i = 0; i < kWheels; ++i) {
                if (!base[i] && base_has_surface(ev, i) && !sys.over_hole(i)) {
                    std::array<bool, kWheels> with = base;
                    with[i] = true;
                    consider(with, q0, best);
                    for (int j = 0; j < kWheels; ++j)
                        if (base[j]) {
                            std::array<bool, kWheels> swap = with;
                            swap[j] = false;
                            consider(swap, q0, best);
                        }
                }
                if (base[i]) {
                    std::array<bool, kWheels> without = base;
                    without[i] = false;
                    consider(without, q0, best);
                }
            }
            q = best->q;
            ev = best->ev;
            enabled = best->enabled;
        }
    }

    from_q(q, state);
    result.wheels = ev.wheel;
    bool off_terrain = false;
    for (int i = 0; i < kWheels; ++i) {
        WheelContact& w = result.wheels[i];
        w.in_contact = touches(ev, i, enabled[i], options);
        if (w.in_contact) {
            ++result.contacts;
            result.max_residual_m = std::max(result.max_residual_m, std::abs(w.gap_m));
        }
        if (sys.over_hole(i)) off_terrain = true;
    }
    if (!terrain.height_at(commanded.x_m, commanded.y_m)) off_terrain = true;

    result.converged = feasible && result.contacts >= 3 && q.allFinite();
    if (result.contacts < kWheels) result.flags |= kFlagLiftOff;
    for (int j = kRocker; j <= kBogieR; ++j)
        if (q[j] <= sys.lo()[j] + 1e-9 || q[j] >= sys.hi()[j] - 1e-9) result.flags |= kFlagJointLimit;
    if (tilt_rad(state) > model.max_tilt_rad) result.flags |= kFlagTiltLimit;
    if (off_terrain) result.flags |= kFlagOffTerrain;
    if (!result.converged) result.flags |= kFlagNotConverged;

    // Static stability: the centre of mass over the support polygon of the contacts.
    std::array<Vec2, kWheels> support;
    size_t n_support = 0;
    for (const WheelContact& w : result.wheels)
        if (w.in_contact) support[n_support++] = Vec2(w.point_m.x(), w.point_m.y());
    const Vec3 com = p_site_rover(state) + R_site_rover(state) * model.centre_of_mass_m;
    if (!inside_support(support, n_support, com.head<2>())) result.flags |= kFlagUnstable;
    return result;
}

ContactEquations contact_equations(const RoverModel& model, const Terrain& terrain, const RoverState& state,
                                   const SettleOptions& options) {
    SettleScratch scratch;
    ContactSystem sys(model, terrain, state.pose, scratch, options);
    Evaluation ev;
    sys.evaluate(to_q(state), ev);
    ContactEquations out;
    for (int i = 0; i < kWheels; ++i) {
        out.residual_m[i] = ev.residual[i];
        for (int j = 0; j < 6; ++j) out.gradient[i][j] = ev.gradient[i][j];
    }
    out.wheels = ev.wheel;
    return out;
}

}  // namespace traverse
