#include "sim/dispersion.hpp"

#include "sim/fit.hpp"  // build_or_assert
#include "sim/parallel.hpp"

#include <algorithm>
#include <atomic>
#include <cassert>
#include <cmath>
#include <memory>
#include <random>

namespace traverse {
namespace {

uint64_t splitmix64(uint64_t x) {
    x += 0x9E3779B97F4A7C15ull;
    x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
    x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
    return x ^ (x >> 31);
}

// Sample i's generator, from (seed, i) only.
std::mt19937_64 sample_rng(uint64_t seed, int index) {
    return std::mt19937_64(splitmix64(splitmix64(seed) ^ splitmix64(uint64_t(index) * 2 + 1)));
}

// Uniform in [0, 1) from the top 53 bits.
double uniform01(std::mt19937_64& g) { return double(g() >> 11) * 0x1.0p-53; }

// Standard normal by Box-Muller (two uniforms per value, the second value
// dropped: every draw consumes the same amount of the stream).
double normal01(std::mt19937_64& g) {
    const double u1 = 1.0 - uniform01(g);  // (0, 1]
    const double u2 = uniform01(g);
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * kPi * u2);
}

}  // namespace

std::pair<int, int> shard_range(int samples, int index, int count) {
    assert(count >= 1 && index >= 1 && index <= count && "shard index counts from 1 to the shard count");
    const long long n = samples;
    return {int(n * (index - 1) / count), int(n * index / count)};
}

void draw_sample(const DispersionSpec& spec, const Pose2& nominal, int index, SampleResult& out) {
    std::mt19937_64 g = sample_rng(spec.seed, index);
    out.index = index;
    // Fixed slots: the start's three normals are drawn whether or not they
    // are used, so adding start uncertainty leaves the parameter draws alone.
    const double zx = normal01(g), zy = normal01(g), zyaw = normal01(g);
    out.start = nominal;
    out.start.x_m += spec.start_x_std_m * zx;
    out.start.y_m += spec.start_y_std_m * zy;
    out.start.yaw_rad = wrap_angle_rad(nominal.yaw_rad + spec.start_yaw_std_rad * zyaw);
    out.params.assign(spec.params.size(), 0.0);
    std::vector<char> done(spec.params.size(), 0);
    if (!spec.correlated.empty()) {
        Eigen::VectorXd z(spec.correlated.size());
        for (int k = 0; k < z.size(); ++k) z[k] = normal01(g);
        const Eigen::VectorXd d = spec.factor * z;
        for (size_t k = 0; k < spec.correlated.size(); ++k) {
            const ParamDraw& p = spec.params[spec.correlated[k]];
            out.params[spec.correlated[k]] = std::clamp(p.mean + d[Eigen::Index(k)], p.lower, p.upper);
            done[spec.correlated[k]] = 1;
        }
    }
    for (size_t k = 0; k < spec.params.size(); ++k) {
        if (done[k]) continue;
        const ParamDraw& p = spec.params[k];
        if (p.law == ParamDraw::Law::Uniform) {
            const double u = uniform01(g);
            (void)uniform01(g);  // same stream use as a normal
            out.params[k] = p.lower + (p.upper - p.lower) * u;
        } else {
            out.params[k] = std::clamp(p.mean + p.std * normal01(g), p.lower, p.upper);
        }
    }
}

std::vector<SampleResult> run_dispersion(const DispersionInputs& in, const DispersionSpec& spec, int first, int end,
                                         int threads, const std::function<void(double)>& progress) {
    assert(in.rover && in.terrain && in.commands && "dispersion inputs incomplete");
    const int n = std::max(0, end - first);
    std::vector<SampleResult> out(static_cast<size_t>(n));
    const int t = std::max(1, std::min(thread_count(threads), std::max(1, n)));
    // One effects model per worker (a model must not be applied from two threads).
    std::vector<std::unique_ptr<EffectsModel>> models(static_cast<size_t>(t));
    std::vector<double> nominal;
    if (in.model) {
        std::unique_ptr<EffectsModel> m = build_or_assert(*in.model);
        nominal.assign(m->params().begin(), m->params().end());
    }
    std::atomic<int> finished{0};
    parallel_for(size_t(n), t, [&](size_t k, int worker) {
        SampleResult& r = out[k];
        draw_sample(spec, in.start, first + int(k), r);
        RehearsalOptions opt = in.rehearsal;
        opt.keepout = nullptr;
        opt.progress = nullptr;
        if (in.model) {
            std::unique_ptr<EffectsModel>& m = models[size_t(worker)];
            if (!m) {
                m = build_or_assert(*in.model);
                m->bind(in.terrain->materials);
            }
            std::vector<double> values = nominal;
            for (size_t p = 0; p < spec.params.size(); ++p) values[size_t(spec.params[p].index)] = r.params[p];
            m->set_params(values);
            opt.effects = m->empty() ? nullptr : m.get();
        } else {
            opt.effects = nullptr;
        }
        const Rehearsal reh = rehearse(*in.rover, *in.terrain, *in.commands, r.start, opt);
        std::vector<char> entered;
        const std::vector<RuleViolation> v = check_rehearsal(reh, in.context, in.rules, &entered);
        r.completed = reh.completed;
        r.end = reh.samples.empty() ? r.start : reh.samples.back().state.pose;
        for (size_t z = 0; z < entered.size(); ++z)
            if (entered[z]) r.zones.push_back(int(z));
        for (const RuleViolation& x : v)
            if (std::find(r.rules.begin(), r.rules.end(), x.code) == r.rules.end()) r.rules.push_back(x.code);
        for (const std::string& c : in.static_codes)
            if (std::find(r.rules.begin(), r.rules.end(), c) == r.rules.end()) r.rules.push_back(c);
        const int f = ++finished;
        if (progress && worker == 0) progress(double(f) / n);
    });
    return out;
}

Proportion wilson_interval(int count, int samples) {
    Proportion p;
    p.count = count;
    p.samples = samples;
    if (samples <= 0) return p;
    const double n = samples, z = 1.959963984540054;  // the normal's 97.5 % point
    p.probability = count / n;
    const double z2 = z * z, denom = 1.0 + z2 / n;
    const double centre = (p.probability + z2 / (2.0 * n)) / denom;
    const double half = z * std::sqrt(p.probability * (1.0 - p.probability) / n + z2 / (4.0 * n * n)) / denom;
    p.lo = count == 0 ? 0.0 : std::max(0.0, centre - half);
    p.hi = count == samples ? 1.0 : std::min(1.0, centre + half);
    return p;
}

EndEllipse end_ellipse_95(const std::vector<SampleResult>& results) {
    EndEllipse e;
    const size_t n = results.size();
    if (n == 0) return e;
    double mx = 0, my = 0;
    for (const SampleResult& r : results) {
        mx += r.end.x_m;
        my += r.end.y_m;
    }
    mx /= double(n);
    my /= double(n);
    e.x_m = mx;
    e.y_m = my;
    if (n < 2) return e;
    double sxx = 0, syy = 0, sxy = 0;
    for (const SampleResult& r : results) {
        const double dx = r.end.x_m - mx, dy = r.end.y_m - my;
        sxx += dx * dx;
        syy += dy * dy;
        sxy += dx * dy;
    }
    sxx /= double(n - 1);
    syy /= double(n - 1);
    sxy /= double(n - 1);
    // Eigenvalues of the 2 x 2 covariance, closed form.
    const double tr = 0.5 * (sxx + syy), diff = 0.5 * (sxx - syy);
    const double root = std::sqrt(diff * diff + sxy * sxy);
    const double l1 = tr + root, l2 = std::max(0.0, tr - root);
    constexpr double kChi2_95_2dof = 5.991464547107979;  // -2 ln(0.05)
    e.semi_major_m = std::sqrt(kChi2_95_2dof * std::max(0.0, l1));
    e.semi_minor_m = std::sqrt(kChi2_95_2dof * l2);
    e.angle_deg = root > 0 ? rad_to_deg(0.5 * std::atan2(2.0 * sxy, sxx - syy)) : 0.0;
    return e;
}

DispersionSummary summarize(const std::vector<SampleResult>& results, const std::vector<std::string>& zone_names,
                            const std::vector<std::string>& codes, double max_probability) {
    DispersionSummary s;
    const int n = int(results.size());
    s.samples = n;
    std::vector<int> zone_count(zone_names.size(), 0), rule_count(codes.size(), 0);
    for (const SampleResult& r : results) {
        if (r.completed) ++s.completed;
        for (int z : r.zones)
            if (z >= 0 && z < int(zone_count.size())) ++zone_count[size_t(z)];
        for (size_t c = 0; c < codes.size(); ++c)
            if (std::find(r.rules.begin(), r.rules.end(), codes[c]) != r.rules.end()) ++rule_count[c];
    }
    for (size_t z = 0; z < zone_names.size(); ++z) {
        s.zones.push_back({zone_names[z], wilson_interval(zone_count[z], n)});
        if (s.zones.back().second.probability > max_probability) s.failed.push_back("keepout:" + zone_names[z]);
    }
    for (size_t c = 0; c < codes.size(); ++c) {
        s.rules.push_back({codes[c], wilson_interval(rule_count[c], n)});
        if (s.rules.back().second.probability > max_probability) s.failed.push_back(codes[c]);
    }
    s.ellipse = end_ellipse_95(results);
    return s;
}

std::vector<std::string> rule_codes(const CheckRules& r, const CheckContext& ctx,
                                    const std::vector<std::string>& static_codes) {
    std::vector<std::string> out;
    if (r.keepout && ctx.keepout && !ctx.keepout->empty()) out.push_back(rule::kKeepout);
    if (r.keepin && ctx.keepin && !ctx.keepin->empty()) out.push_back(rule::kKeepin);
    if (r.tilt) out.push_back(rule::kTilt);
    if (r.stability) out.push_back(rule::kStability);
    if (r.joint_limit) out.push_back(rule::kJointLimit);
    if (r.lift_off) out.push_back(rule::kLiftOff);
    if (r.settle) out.push_back(rule::kSettle);
    out.push_back(rule::kTerrain);
    out.push_back(rule::kStopped);
    if (r.clearance) out.push_back(rule::kClearance);
    if (r.goal && ctx.goal) out.push_back(rule::kGoal);
    for (const std::string& c : static_codes)
        if (std::find(out.begin(), out.end(), c) == out.end()) out.push_back(c);
    return out;
}

}  // namespace traverse
