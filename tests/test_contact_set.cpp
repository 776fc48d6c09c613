// The contact set gravity chooses, for an ARTICULATED suspension at its
// limits. tests/test_settle.cpp checks the settle's choice of contact set for
// a rigid rover (all joints locked); here the rocker is free (or limited to
// +-3 degrees) and the bogies are limited to +-5 degrees, so a block or pit
// under a bogie wheel (a bogie spans at most 2 * 0.30 * sin 5 = 5.2 cm) drives
// a bogie to its limit and leaves the rover able to rest on more than one set
// of wheels, with joints at more than one set of limits. The test computes
// gravity's answer itself, with none of the settle's code (its own forward
// kinematics, equations, solver and support-polygon test), and asks the
// settle -- cold (initial_guess, then settle) and warm while driving -- for
// the same z, roll, pitch, rocker and bogies (1e-4 m, 0.01 degree) and the
// same wheels in contact (SettleResult::wheels[i].in_contact).
//
// Gravity's answer, for a mechanism whose mass is all at the chassis centre
// of mass, on ground made of horizontal flat patches (every wheel well away
// from a patch edge, so a wheel's distance to the ground is the height of its
// centre above the patch straight below it): among the configurations q =
// (z, roll, pitch, rocker, bogie_left, bogie_right) within the joint limits
// with no wheel centre less than one radius above its ground and the centre
// of mass over the support polygon of the touching wheels, the one with the
// lowest centre of mass.
//
// How the test finds it. The lowest point f(q) = COM height of that set is a
// KKT point of some active set A: wheels touching (gap = 0) and joints held
// at a limit, with f stationary on {g_A(q) = 0} (grad f = G_A^T mu). The
// test enumerates every active set with at least three wheels:
//   - six active constraints (a vertex, e.g. five wheels and a bogie at its
//     limit): six equations in six unknowns, Newton with a numeric Jacobian
//     from two starting heights;
//   - fewer (a face, the rover free to move along it): the Lagrange system
//     g_A(q) = 0, grad f(q) = G_A(q)^T mu, Newton with a numeric Jacobian;
// keeps the solutions with no wheel in the ground and every joint within
// its limits ("rests"), and takes the lowest one that is statically stable
// (the COM's xy strictly inside a triangle of touching wheels, i.e. inside
// their convex hull). The multipliers mu are each touching wheel's share of
// the weight and each limit's reaction: the test requires them all positive
// at the answer (a strict local minimum: no wheel that would have to pull,
// no limit that holds nothing, no hanging link whose angle is arbitrary).
// A pose is judged only when the answer is sharp: no rest within 0.1 mm of
// it with a wheel near a patch edge, no other stable rest within 0.02 mm
// (the settle keeps its current set unless another is lower by 0.01 mm), no
// lifted wheel within 2 mm of the ground (the settle counts a relaxed wheel
// within 1 mm as in contact). Cold scenes must be sharp; driving poses that
// are not are skipped.
//
// On a mismatch the message gives both configurations, their COM heights,
// the active sets, and the settle's configuration judged as a rest: the
// residual of grad f = G^T mu for its touching wheels and held limits (not
// zero: not an equilibrium) and the multipliers (negative: a wheel pulling).
#include "assets/rover_io.hpp"
#include "sim/settle.hpp"
#include "sim/synthetic_terrain.hpp"
#include "tests/sanitizer_build.hpp"
#include "tests/scenes.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <functional>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

using namespace traverse;

namespace {

using Q = Eigen::Matrix<double, 6, 1>;  // z, roll, pitch, rocker, bogie_left, bogie_right
using VecX = Eigen::VectorXd;
using MatX = Eigen::MatrixXd;
constexpr const char* kCoordNames[6] = {"z", "roll", "pitch", "rocker", "bogie_l", "bogie_r"};

RoverState state_of(Pose2 pose, const Q& q) {
    RoverState s;
    s.pose = pose;
    s.z_m = q[0];
    s.roll_rad = q[1];
    s.pitch_rad = q[2];
    s.rocker_rad = q[3];
    s.bogie_left_rad = q[4];
    s.bogie_right_rad = q[5];
    return s;
}

Q q_of(const RoverState& s) {
    Q q;
    q << s.z_m, s.roll_rad, s.pitch_rad, s.rocker_rad, s.bogie_left_rad, s.bogie_right_rad;
    return q;
}

// The chassis placed by yaw, then pitch (nose up = negative rotation about y),
// then roll (sim/types.hpp's convention, written out again here).
Eigen::Affine3d chassis_of(const RoverState& s) {
    return Eigen::Translation3d(s.pose.x_m, s.pose.y_m, s.z_m) * Eigen::AngleAxisd(s.pose.yaw_rad, Vec3::UnitZ()) *
           Eigen::AngleAxisd(-s.pitch_rad, Vec3::UnitY()) * Eigen::AngleAxisd(s.roll_rad, Vec3::UnitX());
}

// Forward kinematics written in the test from the rover's pivot geometry, as
// a chain of rigid motions (the construction of tests/test_settle.cpp's
// independent_wheel_centres, not sim's code): a bogie wheel turns with its
// bogie about the joint axis through the bogie pivot, then every wheel turns
// with its rocker about the axis through the rocker pivot, the right rocker
// by minus the left (the differential); then the chassis places it.
std::array<Vec3, kWheels> fk_wheel_centres(const RoverModel& m, const RoverState& s) {
    const Eigen::Affine3d chassis = chassis_of(s);
    const Mat3 rocker[2] = {Eigen::AngleAxisd(s.rocker_rad, m.joint_axis).toRotationMatrix(),
                            Eigen::AngleAxisd(-s.rocker_rad, m.joint_axis).toRotationMatrix()};
    const Mat3 bogie[2] = {Eigen::AngleAxisd(s.bogie_left_rad, m.joint_axis).toRotationMatrix(),
                           Eigen::AngleAxisd(s.bogie_right_rad, m.joint_axis).toRotationMatrix()};
    std::array<Vec3, kWheels> out;
    for (int i = 0; i < kWheels; ++i) {
        const WheelMount& w = m.wheels[i];
        const int side = int(w.side);
        Vec3 v = w.centre_rover_m;
        if (w.link == Link::Bogie) v = m.bogie_pivot_m[side] + bogie[side] * (v - m.bogie_pivot_m[side]);
        v = m.rocker_pivot_m[side] + rocker[side] * (v - m.rocker_pivot_m[side]);
        out[i] = chassis * v;
    }
    return out;
}

Vec3 fk_com(const RoverModel& m, const RoverState& s) { return chassis_of(s) * m.centre_of_mass_m; }

// Ground of horizontal rectangular patches on a base height of 0: the first
// patch containing (x, y) gives its height.
struct Patch {
    double x0, x1, y0, y1, h;
};
struct Ground {
    std::vector<Patch> patches;
    double operator()(double x, double y) const {
        for (const Patch& p : patches)
            if (x >= p.x0 && x <= p.x1 && y >= p.y0 && y <= p.y1) return p.h;
        return 0.0;
    }
    // Is (x, y) within `reach` (horizontally) of a patch edge?
    bool near_edge(double x, double y, double reach) const {
        for (const Patch& p : patches) {
            const bool inside = x >= p.x0 && x <= p.x1 && y >= p.y0 && y <= p.y1;
            double d;
            if (inside) {
                d = std::min({x - p.x0, p.x1 - x, y - p.y0, p.y1 - y});
            } else {
                const double dx = std::max({p.x0 - x, 0.0, x - p.x1}), dy = std::max({p.y0 - y, 0.0, y - p.y1});
                d = std::hypot(dx, dy);
            }
            if (d < reach) return true;
        }
        return false;
    }
};

// The grid the settle sees: 2 cm cells, so the mesh differs from the patches
// only within one cell of an edge (a ramp).
constexpr double kCell = 0.02;
Terrain terrain_of(const Ground& g, double x0, double y0, double x1, double y1) {
    return build_or_die(grid_mesh(x0, y0, int(std::lround((x1 - x0) / kCell)), int(std::lround((y1 - y0) / kCell)),
                                  kCell, [&g](double x, double y) { return g(x, y); }));
}

// One active set: which wheels touch, which joints sit at which limit
// (-1 lower, +1 upper, 0 free) for the rocker and the two bogies.
struct ActiveSet {
    int wheels = 0;  // bit i: wheel i touches
    std::array<int, 3> joint{0, 0, 0};
    int size() const {
        int n = __builtin_popcount(unsigned(wheels));
        for (int j : joint) n += j != 0;
        return n;
    }
    std::string str() const {
        std::string s = "wheels";
        for (int i = 0; i < kWheels; ++i)
            if (wheels >> i & 1) s += std::string(" ") + kWheelNames[i];
        const char* jn[3] = {"rocker", "bogie_l", "bogie_r"};
        for (int j = 0; j < 3; ++j)
            if (joint[j]) s += std::string(", ") + jn[j] + (joint[j] < 0 ? " at min" : " at max");
        return s;
    }
};

// A solution of an active set's equations that is a physically possible rest.
struct Rest {
    Q q;
    double com_z = 0.0;
    ActiveSet set;
    std::array<double, kWheels> gap{};  // wheel centre height above its ground, less the radius
    int touching = 0;                   // bit i: wheel i within 1e-8 m of its ground
    bool stable = false;
    bool near_edge = false;             // a wheel within a wheel radius and a cell of a patch edge
    VecX mu;                            // KKT multipliers, in the set's order (wheels, then joints)
};

class Gravity {
public:
    Gravity(const RoverModel& m, const Ground& g, Pose2 pose) : m_(m), g_(g), pose_(pose) {
        lo_ = {m.rocker_min_rad, m.bogie_min_rad, m.bogie_min_rad};
        hi_ = {m.rocker_max_rad, m.bogie_max_rad, m.bogie_max_rad};
    }

    std::array<double, kWheels> gaps(const Q& q) const {
        const auto c = fk_wheel_centres(m_, state_of(pose_, q));
        std::array<double, kWheels> out;
        for (int i = 0; i < kWheels; ++i) out[i] = c[i].z() - g_(c[i].x(), c[i].y()) - m_.wheel_radius_m;
        return out;
    }
    double com_z(const Q& q) const { return fk_com(m_, state_of(pose_, q)).z(); }

    // The active constraints g_a(q) >= 0 as equalities g_a(q) = 0.
    VecX constraints(const ActiveSet& a, const Q& q) const {
        VecX r(a.size());
        const auto gp = gaps(q);
        int k = 0;
        for (int i = 0; i < kWheels; ++i)
            if (a.wheels >> i & 1) r[k++] = gp[i];
        for (int j = 0; j < 3; ++j)
            if (a.joint[j] < 0) r[k++] = q[3 + j] - lo_[j];
            else if (a.joint[j] > 0) r[k++] = hi_[j] - q[3 + j];
        return r;
    }
    MatX constraint_jacobian(const ActiveSet& a, const Q& q) const {
        const double h = 1e-6;
        MatX G(a.size(), 6);
        for (int j = 0; j < 6; ++j) {
            Q qp = q, qm = q;
            qp[j] += h;
            qm[j] -= h;
            G.col(j) = (constraints(a, qp) - constraints(a, qm)) / (2 * h);
        }
        return G;
    }
    // The COM height is z + (sin p, cos p sin r, cos p cos r) . c for the COM c
    // in the rover frame (yaw does not tilt): its gradient in closed form.
    Q com_gradient(const Q& q) const {
        const Vec3& c = m_.centre_of_mass_m;
        const double sr = std::sin(q[1]), cr = std::cos(q[1]), sp = std::sin(q[2]), cp = std::cos(q[2]);
        Q g = Q::Zero();
        g[0] = 1.0;
        g[1] = cp * cr * c.y() - cp * sr * c.z();
        g[2] = cp * c.x() - sp * sr * c.y() - sp * cr * c.z();
        return g;
    }

    Q start(const ActiveSet& a, double lift) const {
        double ground = 0.0;
        for (const WheelMount& w : m_.wheels) {
            const Vec3 c = chassis_of(state_of(pose_, Q::Zero())) * w.centre_rover_m;
            ground += g_(c.x(), c.y()) / kWheels;
        }
        Q q = Q::Zero();
        q[0] = ground + m_.wheel_radius_m + lift;
        for (int j = 0; j < 3; ++j) q[3 + j] = a.joint[j] < 0 ? lo_[j] : a.joint[j] > 0 ? hi_[j] : 0.0;
        return q;
    }

    // Six equations, six unknowns: Newton with a numeric Jacobian.
    std::optional<Q> solve_vertex(const ActiveSet& a, Q q) const {
        for (int it = 0; it < 40; ++it) {
            const VecX f = constraints(a, q);
            if (f.cwiseAbs().maxCoeff() < 1e-12) return q;
            const MatX J = constraint_jacobian(a, q);
            Eigen::FullPivLU<MatX> lu(J);
            if (lu.rank() < 6) return std::nullopt;
            Q dq = lu.solve(-f);
            const double big = dq.cwiseAbs().maxCoeff();
            if (big > 0.2) dq *= 0.2 / big;
            q += dq;
        }
        return constraints(a, q).cwiseAbs().maxCoeff() < 1e-10 ? std::optional<Q>(q) : std::nullopt;
    }

    // Fewer than six: the Lagrange system (q, mu) by Newton with a numeric Jacobian.
    std::optional<std::pair<Q, VecX>> solve_face(const ActiveSet& a, Q q) const {
        const int n = a.size();
        MatX G = constraint_jacobian(a, q);
        VecX mu = G.transpose().colPivHouseholderQr().solve(com_gradient(q));
        auto residual = [&](const Q& qq, const VecX& mm) {
            VecX r(6 + n);
            r.head<6>() = com_gradient(qq) - constraint_jacobian(a, qq).transpose() * mm;
            r.tail(n) = constraints(a, qq);
            return r;
        };
        double last = 1e300;
        for (int it = 0; it < 25; ++it) {
            const VecX r = residual(q, mu);
            const double size = r.cwiseAbs().maxCoeff();
            if (size < 1e-9) return std::make_pair(q, mu);
            if (it >= 8 && size > 0.5 * last) return std::nullopt;  // not converging
            last = size;
            MatX K(6 + n, 6 + n);
            const double h = 1e-5;
            for (int j = 0; j < 6; ++j) {
                Q qp = q;
                qp[j] += h;
                K.col(j) = (residual(qp, mu) - r) / h;
            }
            G = constraint_jacobian(a, q);
            K.block(0, 6, 6, n) = -G.transpose();
            K.block(6, 6, n, n).setZero();
            Eigen::FullPivLU<MatX> lu(K);
            if (lu.rank() < 6 + n) return std::nullopt;
            VecX d = lu.solve(-r);
            const double big = d.head<6>().cwiseAbs().maxCoeff();
            if (big > 0.1) d *= 0.1 / big;
            q += d.head<6>();
            mu += d.tail(n);
        }
        return std::nullopt;
    }

    // Is the solution a possible rest, and is it stable? Fills a Rest.
    std::optional<Rest> judge(const ActiveSet& a, const Q& q) const {
        for (int j = 0; j < 3; ++j)
            if (q[3 + j] < lo_[j] - 1e-9 || q[3 + j] > hi_[j] + 1e-9) return std::nullopt;
        if (std::abs(q[1]) > 1.0 || std::abs(q[2]) > 1.0) return std::nullopt;  // tipped over (57 degrees)
        Rest r;
        r.q = q;
        r.set = a;
        r.gap = gaps(q);
        for (int i = 0; i < kWheels; ++i) {
            if (r.gap[i] < -1e-8) return std::nullopt;  // in the ground
            if (r.gap[i] <= 1e-8) r.touching |= 1 << i;
        }
        const RoverState s = state_of(pose_, q);
        const Vec3 com = fk_com(m_, s);
        r.com_z = com.z();
        const auto c = fk_wheel_centres(m_, s);
        for (int i = 0; i < kWheels; ++i)
            r.near_edge |= g_.near_edge(c[i].x(), c[i].y(), m_.wheel_radius_m + kCell + 0.005);
        // Strictly inside the convex hull of the touching wheels = strictly
        // inside some triangle of them (Caratheodory, in the plane).
        for (int i = 0; i < kWheels; ++i)
            for (int j = i + 1; j < kWheels; ++j)
                for (int k = j + 1; k < kWheels; ++k) {
                    if (!(r.touching >> i & 1) || !(r.touching >> j & 1) || !(r.touching >> k & 1)) continue;
                    const Vec2 A = c[i].head<2>(), B = c[j].head<2>(), C = c[k].head<2>(), P = com.head<2>();
                    auto cr = [](const Vec2& o, const Vec2& u, const Vec2& v) {
                        return (u - o).x() * (v - o).y() - (u - o).y() * (v - o).x();
                    };
                    const double area = cr(A, B, C);
                    if (std::abs(area) < 1e-9) continue;
                    const double l0 = cr(P, B, C) / area, l1 = cr(A, P, C) / area, l2 = cr(A, B, P) / area;
                    if (std::min({l0, l1, l2}) > 1e-6) r.stable = true;
                }
        // KKT multipliers: grad f = G^T mu (least squares at a face).
        const MatX G = constraint_jacobian(a, q);
        r.mu = G.transpose().colPivHouseholderQr().solve(com_gradient(q));
        return r;
    }

    // Every rest the enumeration finds, lowest centre of mass first, duplicates merged.
    std::vector<Rest> rests() const {
        std::vector<Rest> out;
        auto add = [&](const std::optional<Rest>& r) {
            if (!r) return;
            for (const Rest& o : out)
                if ((o.q - r->q).cwiseAbs().maxCoeff() < 1e-7) return;
            out.push_back(*r);
        };
        for (int w = 0; w < 64; ++w) {
            if (__builtin_popcount(unsigned(w)) < 3) continue;
            for (int js = 0; js < 27; ++js) {
                ActiveSet a;
                a.wheels = w;
                a.joint = {js % 3 - 1, js / 3 % 3 - 1, js / 9 - 1};
                if (a.size() > 6) continue;
                if (a.size() == 6) {
                    for (double lift : {0.0, 0.05})
                        if (auto q = solve_vertex(a, start(a, lift))) add(judge(a, *q));
                } else {
                    if (auto qm = solve_face(a, start(a, 0.0))) add(judge(a, qm->first));
                }
            }
        }
        std::sort(out.begin(), out.end(), [](const Rest& a, const Rest& b) { return a.com_z < b.com_z; });
        return out;
    }

private:
    const RoverModel& m_;
    const Ground& g_;
    Pose2 pose_;
    std::array<double, 3> lo_, hi_;
};

std::string describe(const Rest& r) {
    std::ostringstream o;
    o.precision(6);
    o << std::fixed << "com_z " << r.com_z << " m; z " << r.q[0];
    for (int j = 1; j < 6; ++j) o << ", " << kCoordNames[j] << " " << rad_to_deg(r.q[j]) << " deg";
    o << "; " << r.set.str() << "; touching";
    for (int i = 0; i < kWheels; ++i)
        if (r.touching >> i & 1) o << " " << kWheelNames[i];
    o << "; gaps";
    for (double g : r.gap) o << " " << g;
    o << "; mu";
    for (int k = 0; k < r.mu.size(); ++k) o << " " << r.mu[k];
    o << (r.stable ? "; stable" : "; UNSTABLE") << (r.near_edge ? "; NEAR EDGE" : "");
    return o.str();
}

std::string describe(const RoverState& s, const SettleResult& res, const RoverModel& m) {
    std::ostringstream o;
    o.precision(6);
    o << std::fixed << "com_z " << fk_com(m, s).z() << " m; z " << s.z_m << ", roll " << rad_to_deg(s.roll_rad)
      << " deg, pitch " << rad_to_deg(s.pitch_rad) << ", rocker " << rad_to_deg(s.rocker_rad) << ", bogie_l "
      << rad_to_deg(s.bogie_left_rad) << ", bogie_r " << rad_to_deg(s.bogie_right_rad) << "; in contact";
    for (int i = 0; i < kWheels; ++i)
        if (res.wheels[i].in_contact) o << " " << kWheelNames[i];
    o << "; gaps";
    for (const WheelContact& w : res.wheels) o << " " << w.gap_m;
    o << "; flags " << res.flags;
    return o.str();
}

SettleResult settle_cold(const RoverModel& m, const Terrain& t, Pose2 p, RoverState& s) {
    SettleScratch scratch;
    s = initial_guess(m, t, p);
    return settle(m, t, p, s, scratch);
}

RoverModel mer_bogies_at(double bogie_deg, double rocker_deg = 25.0) { return test_scenes::stiff_mer(bogie_deg, rocker_deg); }

// A square patch of half-size `half` and height `h` centred under wheel `i` of a rover at `pose` at rest.
Patch under(const RoverModel& m, Pose2 pose, int i, double h, double half = 0.25) {
    const Vec3 c = chassis_of(state_of(pose, Q::Zero())) * m.wheels[i].centre_rover_m;
    return {c.x() - half, c.x() + half, c.y() - half, c.y() + half, h};
}


// Gravity's answer at a pose and how the settle's result compares with it.
struct Verdict {
    std::optional<Rest> want;  // gravity's answer
    std::string invalid;       // why the pose cannot be judged exactly (empty: it can)
    std::string mismatch;      // how the settle differs (empty: it agrees)
    std::vector<Rest> rests;   // every rest found, lowest first
};

// The settle's configuration judged as a rest: its touching wheels and the
// joints it holds at a limit as the active set, and the KKT residual there
// (zero at an equilibrium: gravity balanced by the contacts and the limits).
std::string judge_settled(const RoverModel& m, const Ground& g, const RoverState& s) {
    Gravity grav(m, g, s.pose);
    const Q q = q_of(s);
    ActiveSet a;
    const auto gp = grav.gaps(q);
    for (int i = 0; i < kWheels; ++i)
        if (std::abs(gp[i]) < 1e-5) a.wheels |= 1 << i;
    const double lo[3] = {m.rocker_min_rad, m.bogie_min_rad, m.bogie_min_rad};
    const double hi[3] = {m.rocker_max_rad, m.bogie_max_rad, m.bogie_max_rad};
    for (int j = 0; j < 3; ++j) a.joint[j] = q[3 + j] <= lo[j] + 1e-9 ? -1 : q[3 + j] >= hi[j] - 1e-9 ? 1 : 0;
    const MatX G = grav.constraint_jacobian(a, q);
    const Q grad = grav.com_gradient(q);
    const VecX mu = G.transpose().colPivHouseholderQr().solve(grad);
    std::ostringstream o;
    o << "settle's active set: " << a.str() << "; equilibrium residual |grad f - G^T mu| = "
      << (grad - G.transpose() * mu).norm() << ", mu";
    for (int k = 0; k < mu.size(); ++k) o << " " << mu[k];
    return o.str();
}

Verdict judge_settle(const RoverModel& m, const Ground& g, Pose2 pose, const RoverState& s, const SettleResult& res) {
    Verdict v;
    Gravity grav(m, g, pose);
    v.rests = grav.rests();
    const Rest* want = nullptr;
    for (const Rest& r : v.rests)
        if (r.stable) {
            want = &r;
            break;
        }
    if (!want) {
        v.invalid = "no stable rest";
        return v;
    }
    v.want = *want;
    // Can the pose be judged exactly? Patches exact for every rest that could
    // be the answer; the answer a strict local minimum (every multiplier
    // positive: no hanging link, no wheel or limit carrying nothing); no wheel
    // within the settle's contact gap (1 mm) but not touching; no other
    // stable rest within 0.02 mm (the settle's hysteresis is 0.01 mm).
    auto differs = [&](const Rest& r) {
        double ang = 0.0;
        for (int j = 1; j < 6; ++j) ang = std::max(ang, std::abs(rad_to_deg(r.q[j] - want->q[j])));
        return std::abs(r.q[0] - want->q[0]) > 1e-4 || ang > 0.01 || r.touching != want->touching;
    };
    for (const Rest& r : v.rests) {
        if (r.com_z > want->com_z + 1e-4) break;
        if (r.near_edge) v.invalid += "a rest at " + std::to_string(r.com_z) + " m has a wheel near a patch edge; ";
        if (&r != want && r.stable && differs(r) && r.com_z < want->com_z + 2e-5)
            v.invalid += "a different rest within 0.02 mm: " + describe(r) + "; ";
    }
    for (int k = 0; k < want->mu.size(); ++k)
        if (want->mu[k] < 1e-4)
            v.invalid += "multiplier " + std::to_string(k) + " is " + std::to_string(want->mu[k]) + "; ";
    for (int i = 0; i < kWheels; ++i)
        if (want->gap[i] > 1e-8 && want->gap[i] < 2e-3) v.invalid += std::string(kWheelNames[i]) + " within 2 mm; ";

    // The settle's result against it: z, attitude, joints and wheels in contact.
    std::ostringstream o;
    const Q d = q_of(s) - want->q;
    if (std::abs(d[0]) > 1e-4) o << "z differs by " << d[0] << " m; ";
    for (int j = 1; j < 6; ++j)
        if (std::abs(rad_to_deg(d[j])) > 0.01) o << kCoordNames[j] << " differs by " << rad_to_deg(d[j]) << " deg; ";
    for (int i = 0; i < kWheels; ++i)
        if (res.wheels[i].in_contact != bool(want->touching >> i & 1))
            o << kWheelNames[i] << (res.wheels[i].in_contact ? " in contact" : " not in contact") << "; ";
    if (!o.str().empty()) {
        o << "\n  gravity's answer: " << describe(*want) << "\n  the settle:       " << describe(s, res, m) << "\n  "
          << judge_settled(m, g, s);
        v.mismatch = o.str();
    }
    return v;
}


// A scene: the MER with bogies limited to +-5 degrees and the rocker to
// +-`rocker_deg`, at `pose`, with square blocks (or pits) 0.5 m across
// centred under the given wheels' rest positions.
struct Scene {
    const char* name;
    double rocker_deg;
    Pose2 pose;
    std::vector<std::pair<int, double>> blocks;  // wheel, height
};

void expect_cold_settle_rests_where_gravity_puts_it(const Scene& sc) {
    SCOPED_TRACE(sc.name);
    const RoverModel m = mer_bogies_at(5.0, sc.rocker_deg);
    Ground g;
    for (auto [w, h] : sc.blocks) g.patches.push_back(under(m, sc.pose, w, h));
    const Terrain t = terrain_of(g, sc.pose.x_m - 2.5, sc.pose.y_m - 2.5, sc.pose.x_m + 2.5, sc.pose.y_m + 2.5);
    RoverState s;
    const SettleResult res = settle_cold(m, t, sc.pose, s);
    // The test's kinematics and the settle's agree on where the wheels of its state are.
    const auto mine = fk_wheel_centres(m, s);
    for (int i = 0; i < kWheels; ++i) ASSERT_LT((mine[i] - res.wheels[i].centre_m).norm(), 1e-9) << kWheelNames[i];
    const Verdict v = judge_settle(m, g, sc.pose, s, res);
    ASSERT_TRUE(v.want) << "the scene has a stable rest";
    ASSERT_EQ(v.invalid, "") << "the scene must be exactly judgeable";
    // Teeth: another stable rest that the settle could have picked instead.
    bool other = false;
    for (const Rest& r : v.rests) other |= r.stable && r.com_z > v.want->com_z + 2e-5;
    ASSERT_TRUE(other) << "the scene offers a choice";
    EXPECT_EQ(v.mismatch, "");
}

}  // namespace

// The test's own answer, on ground where it is known: flat, the rover level
// on six wheels with every joint at zero; a 3 cm block under lm, within
// the bogie's reach (5.2 cm), all six down with no joint at a limit.
// A settle defect these tests found (fixed by the settle's descent,
// sim/settle.cpp, docs/kinematics.md): with one wheel of a bogie lifted, the
// settle left that bogie free where gravity turns it to its limit -- its
// Gauss-Newton step stopped at the nearest solution of the contact
// equations, not the lowest -- so the pose was no equilibrium (a torque
// imbalance of 0.11-0.14 in the message's terms): the bogie at 4.95 deg
// instead of 5, z 0.1-3 mm high; a wheel that would have to pull stayed
// down; a tripod 0.45 mm above the lowest was kept. The last four tests
// below reproduced it.

TEST(ContactSet, GravitysAnswerOnFlatGroundAndASmallBlockIsSixWheelsDown) {
    const RoverModel m = mer_bogies_at(5.0);
    Ground flat;
    {
        // The closed-form COM gradient against central differences of the test's kinematics.
        const Gravity grav(m, flat, {0.3, -0.2, 0.7});
        Q q;
        q << 0.2, 0.1, -0.15, 0.05, 0.02, -0.03;
        const Q g = grav.com_gradient(q);
        for (int j = 0; j < 6; ++j) {
            Q a = q, b = q;
            a[j] += 1e-6;
            b[j] -= 1e-6;
            EXPECT_NEAR(g[j], (grav.com_z(a) - grav.com_z(b)) / 2e-6, 1e-8) << kCoordNames[j];
        }
    }
    const auto rf = Gravity(m, flat, {0.3, -0.2, 0.7}).rests();
    ASSERT_FALSE(rf.empty());
    EXPECT_EQ(rf[0].touching, 0x3f);
    EXPECT_NEAR(rf[0].q[0], m.wheel_radius_m, 1e-9);
    for (int j = 1; j < 6; ++j) EXPECT_NEAR(rf[0].q[j], 0.0, 1e-9) << kCoordNames[j];
    Ground block;
    block.patches.push_back(under(m, {0, 0, 0}, 1, 0.03));
    const auto rb = Gravity(m, block, {0, 0, 0}).rests();
    ASSERT_FALSE(rb.empty());
    EXPECT_EQ(rb[0].touching, 0x3f);
    EXPECT_TRUE(rb[0].stable);
    for (int j = 3; j < 6; ++j) EXPECT_LT(std::abs(rb[0].q[j]), deg_to_rad(5.0) - 1e-3) << kCoordNames[j];
}

// Scenes the settle gets right. Why each answer is right (the test checks
// these numbers; all multipliers at each answer are positive, so it is a
// strict local minimum, and it is the lowest of every rest found):
//  - lr on a 10 cm block (pose 0.4, -0.3, yaw 30): a bogie spans at most
//    2 * 0.30 * sin 5 = 5.2 cm between its wheels, so lm cannot reach the
//    ground; bogie_l at -5 (turned as far as it goes towards lm), lm 13 mm
//    up, the five others down. Next lowest (rm lifted too, bogie_r at +5):
//    6.6 mm higher.
//  - lm on 10 cm, rr on 8 cm: lr 11.6 cm and rm 2.6 mm up, bogie_l at +5,
//    bogie_r at -5. Next lowest (lf lifted instead of lr): 1.2 mm higher.
//  - rocker also limited (+-3), lf on 14 cm, lm 1 cm, rm and rr on 7 cm, yaw
//    -120: the rocker at +3 and bogie_l at -5, lm 17 mm and rf 9.6 cm up.
//    Next lowest (bogie_l at +5 instead): 6.9 mm higher.
//  - lm over a 5 cm pit, lr on 12 cm, rr on 8 cm, yaw 150: both bogies at
//    -5, lm 7.4 cm and rm 2.6 mm up, four wheels down. Next: 13 mm higher.
TEST(ContactSet, ColdSettleHoldsTheLiftedWheelsLinkAtItsLimit) {
    const Pose2 p0{0, 0, 0}, p1{0.4, -0.3, deg_to_rad(30)};
    for (const Scene& sc : std::vector<Scene>{
             {"lr on 10 cm", 25, p1, {{2, 0.10}}},
             {"lm on 10 cm, rr on 8 cm", 25, p0, {{1, 0.10}, {5, 0.08}}},
             {"rocker +-3, lf on 14 cm, lm 1, rm 7, rr 7", 3, {-0.5, 0.7, deg_to_rad(-120)},
              {{0, 0.14}, {1, 0.01}, {4, 0.07}, {5, 0.07}}},
             {"lm over a 5 cm pit, lr on 12, rr on 8", 25, {0.2, 0.6, deg_to_rad(150)},
              {{1, -0.05}, {2, 0.12}, {5, 0.08}}},
         })
        expect_cold_settle_rests_where_gravity_puts_it(sc);
}

// A bogie with one wheel on the ground and the other lifted is in
// equilibrium only at a joint limit: the ground's push on the one wheel
// turns the bogie about its pivot until the limit stops it. Gravity's
// answer has the bogie at its limit (the limit's multiplier positive).
// Before the settle's descent it stopped short of it (bogie 4.95, 4.98,
// -2.82 degrees; the last also on the wrong wheels): the set it solved
// left the bogie free and its least-squares step ended at the nearest
// solution, not the lowest; that configuration is no equilibrium (the
// message's residual was about 0.1).
//  - lm on 10 cm: lr 11.6 cm up, bogie_l at +5. Next lowest (lf lifted
//    instead): 1.1 mm higher.
//  - uneven (yaw 30; lf +5 cm, lr +9, rf +3, rm +8, rr -2): bogie_l at -5
//    (lm 3.1 cm up), bogie_r at +5 (rr 6.9 cm up). Next: 0.29 mm higher.
//  - lm over a 3 cm pit, lr and rf on 10 cm, rm 1 cm down (yaw 75): both
//    bogies at -5, lm 4.3 cm and rm 1.8 cm up. Next: 13 mm higher.
//  - lf on 6, lm on 13, rf on 5 (yaw -40): lf 12.9 cm up, bogie_l at +5,
//    five others down. Next lowest (lr lifted instead of lf): 0.09 mm higher.
TEST(ContactSet, ColdSettleTurnsABogieWithOneWheelDownToItsLimit) {
    const Pose2 p0{0, 0, 0}, p1{0.4, -0.3, deg_to_rad(30)};
    for (const Scene& sc : std::vector<Scene>{
             {"lm on 10 cm", 25, p0, {{1, 0.10}}},
             {"uneven: lf 5, lr 9, rf 3, rm 8, rr -2", 25, p1,
              {{0, 0.05}, {2, 0.09}, {3, 0.03}, {4, 0.08}, {5, -0.02}}},
             {"lm -3, lr 10, rf 10, rm -1", 25, {-0.3, 0.2, deg_to_rad(75)},
              {{1, -0.03}, {2, 0.10}, {3, 0.10}, {4, -0.01}}},
             {"lf 6, lm 13, rf 5", 25, {0.7, -0.6, deg_to_rad(-40)}, {{0, 0.06}, {1, 0.13}, {3, 0.05}}},
         })
        expect_cold_settle_rests_where_gravity_puts_it(sc);
}

// A wheel cannot pull the rover down. With the rocker limited to +-3 and lf
// on a 12 cm block, keeping rf on the ground would need a negative load on
// it (multiplier -0.17) with lr carrying nothing on a free bogie; gravity
// lifts rf (10.6 mm) and turns bogie_l to -5 (lm 17 mm up), the rocker at +3:
// 1.8 mm lower. (Before the descent the settle kept rf; now the contact-set
// search's alternative with rf lifted descends to this rest, which is lower.)
TEST(ContactSet, ColdSettleLiftsAWheelThatWouldHaveToPull) {
    expect_cold_settle_rests_where_gravity_puts_it({"rocker +-3, lf on 12 cm", 3, {0, 0, 0}, {{0, 0.12}}});
}

// Two tripods, both strict local minima: rocker limited to +-3, rf on 15 cm
// and lr on 6 cm (yaw 30). Gravity rests on lr, rf, rr (all three joints at
// limits), 0.45 mm below lm, lr, rf with rm and rr hanging (where the
// settle stayed before its descent).
TEST(ContactSet, ColdSettleFindsTheLowerOfTwoTripods) {
    expect_cold_settle_rests_where_gravity_puts_it(
        {"rocker +-3, rf on 15 cm, lr on 6 cm", 3, {0.4, -0.3, deg_to_rad(30)}, {{3, 0.15}, {2, 0.06}}});
}

// The same while driving: each pose settled warm from the last (as the
// rehearsal does), straight along x in 4 cm steps over ground with one
// patch, from before lf reaches it to after lr leaves it. Poses with a wheel within a radius and a
// grid cell of an edge (not flat patches) or where the answer is not sharp
// are skipped; at least `min_judged` must be judged. Under the sanitizers
// (tests/sanitizer_build.hpp) every pose is still settled but only every
// sixth is judged: the test's enumeration of every active set is what takes
// minutes there, not the settle.
namespace {
void expect_drive_rests_where_gravity_puts_it(const Patch& patch, int min_judged) {
    const int judge_every = testing_build::kSanitizerBuild ? 6 : 1;
    if (testing_build::kSanitizerBuild) min_judged = (min_judged + judge_every - 1) / judge_every;
    const RoverModel m = mer_bogies_at(5.0);
    Ground g;
    g.patches.push_back(patch);
    const Terrain t = terrain_of(g, -3.0, -2.5, 5.0, 2.5);
    const double x0 = patch.x0 - 0.9, x1 = patch.x1 + 0.8;  // lf reaches the patch .. lr leaves it
    RoverState s = initial_guess(m, t, {x0, 0, 0});
    SettleScratch scratch;
    int judged = 0, candidates = 0;
    for (int k = 0; x0 + 0.04 * k <= x1 + 1e-9; ++k) {
        const double x = x0 + 0.04 * k;
        SCOPED_TRACE("rover at x = " + std::to_string(x));
        const Pose2 p{x, 0.0, 0.0};
        const SettleResult res = settle(m, t, p, s, scratch);
        bool rim = false;
        for (const Vec3& c : fk_wheel_centres(m, s)) rim |= g.near_edge(c.x(), c.y(), m.wheel_radius_m + kCell + 0.005);
        if (rim || candidates++ % judge_every != 0) continue;
        const Verdict v = judge_settle(m, g, p, s, res);
        if (!v.want || !v.invalid.empty()) continue;
        ++judged;
        EXPECT_EQ(v.mismatch, "");
    }
    EXPECT_GE(judged, min_judged);
}
}  // namespace

// A 10 cm block 0.6 m long under the left wheels: lf on it (bogie_l at -5,
// lm lifted), lm on it (bogie_l at +5, lr lifted: the case of
// ColdSettleTurnsABogieWithOneWheelDownToItsLimit, which the settle before
// its descent left at bogie_l 4.952 degrees), lr on it (bogie_l at -5, lm
// lifted).
TEST(ContactSet, DrivingOverABlockUnderTheLeftWheelsEveryPoseRestsWhereGravityPutsIt) {
    const double y = builtin_mer().wheels[0].centre_rover_m.y();
    expect_drive_rests_where_gravity_puts_it({0.0, 0.60, y - 0.25, y + 0.25, 0.10}, 15);
}

// An 8 cm pit 0.6 m long under the right wheels: rf over it (six down: the
// rocker reaches), rm over it (bogie_r at -5, rm hanging), rr over it (a
// near tie, rr carrying almost nothing: skipped).
TEST(ContactSet, DrivingOverAPitUnderTheRightWheelsEveryPoseRestsWhereGravityPutsIt) {
    const double y = builtin_mer().wheels[3].centre_rover_m.y();
    expect_drive_rests_where_gravity_puts_it({0.80, 1.40, y - 0.25, y + 0.25, -0.08}, 15);
}
