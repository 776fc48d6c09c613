#include "sim/fit.hpp"

#include "sim/parallel.hpp"

#include <ceres/ceres.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cassert>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <mutex>

namespace traverse {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

const EffectInfo* catalogue_entry(const std::string& effect) {
    for (const EffectInfo& e : effect_catalogue())
        if (effect == e.name) return &e;
    return nullptr;
}

// The effect label and parameter key of a flat parameter name "label.key".
std::pair<std::string, std::string> split_name(const std::string& name) {
    const size_t dot = name.rfind('.');
    if (dot == std::string::npos) return {name, ""};
    return {name.substr(0, dot), name.substr(dot + 1)};
}

// The effect of the spec whose label (as EffectsModel numbers them) is `label`.
const EffectSpec* effect_of_label(const ModelSpec& spec, const std::string& label) {
    std::map<std::string, int> count;
    for (const EffectSpec& e : spec.effects) {
        std::string l = !e.name.empty() ? e.name : e.effect;
        if (int n = ++count[l]; n > 1) l += "#" + std::to_string(n);
        if (l == label) return &e;
    }
    return nullptr;
}

// The command a piece predicts: the part of the drive's command from p0 to p1.
Command piece_command(const Command& c, double p0, double p1) {
    Command out = c;
    if (c.kind == Command::Kind::Arc) out.length_m = c.length_m * (p1 - p0);
    else if (!c.turn_absolute) out.turn_rad = c.turn_rad * (p1 - p0);
    return out;  // an absolute TURN keeps its target
}

struct RowRef {
    int drive = 0;
    size_t row = 0;  // measured row
    int unit = 0;
};

struct Unit {
    int drive = 0;
    int piece = -1;        // index into options.pieces (anchored), -1: the whole drive
    size_t first = 0, count = 0;  // range of rows_
};

// The memoised evaluation every residual row reads: residuals at one
// parameter vector and, when asked, the forward-difference Jacobian there.
class Evaluator {
public:
    Evaluator(const ModelSpec& spec, std::vector<int> free_index, const std::vector<FitDrive>& drives,
              const FitOptions& o)
        : spec_(spec), free_(std::move(free_index)), drives_(drives), o_(o), threads_(thread_count(o.threads)) {
        std::unique_ptr<EffectsModel> m = build_or_assert(spec);
        base_.assign(m->params().begin(), m->params().end());
        names_ = m->param_names();
        channels_ = o.use_heading ? 3 : 2;
        models_.resize(size_t(threads_));
        for (auto& per_thread : models_) per_thread.resize(drives.size());
        // Units and rows.
        auto skipped = [&](int d, size_t r) {
            return d < int(o.skip_rows.size()) && r < o.skip_rows[size_t(d)].size() && o.skip_rows[size_t(d)][r];
        };
        if (o.prediction == Prediction::Full) {
            for (int d = 0; d < int(drives.size()); ++d) {
                Unit u;
                u.drive = d;
                u.first = rows_.size();
                for (size_t r = 0; r < drives[size_t(d)].measured.size(); ++r)
                    if (!skipped(d, r)) rows_.push_back({d, r, int(units_.size())});
                u.count = rows_.size() - u.first;
                units_.push_back(u);
            }
        } else {
            for (size_t p = 0; p < o.pieces.size(); ++p) {
                const Piece& pc = o.pieces[p];
                Unit u;
                u.drive = pc.drive;
                u.piece = int(p);
                u.first = rows_.size();
                for (size_t r : pc.rows)
                    if (!skipped(pc.drive, r)) rows_.push_back({pc.drive, r, int(units_.size())});
                u.count = rows_.size() - u.first;
                if (u.count > 0) units_.push_back(u);
            }
        }
        for (int j : free_) {
            const ParamBounds b = parameter_bounds(spec, names_[size_t(j)]);
            step_.push_back(1e-3 * b.scale);
            lower_.push_back(b.lower);
            upper_.push_back(b.upper);
        }
    }

    size_t rows() const { return rows_.size(); }
    int channels() const { return channels_; }
    int free_count() const { return int(free_.size()); }
    int rehearsals() const { return rehearsals_; }
    const std::vector<RowRef>& row_refs() const { return rows_; }

    std::vector<double> full(const double* x) const {
        std::vector<double> p = base_;
        for (size_t j = 0; j < free_.size(); ++j) p[size_t(free_[j])] = x[j];
        return p;
    }

    // Residuals of one row (and its Jacobian row block, row-major channels x n).
    bool row(const double* x, size_t i, double* residuals, double* jacobian) {
        std::lock_guard<std::mutex> lock(mutex_);
        const size_t n = free_.size();
        if (!cached_ || !std::equal(x, x + n, key_.begin())) {
            key_.assign(x, x + n);
            cached_ = true;
            have_jacobian_ = false;
            std::vector<std::vector<double>> res;
            std::vector<char> ok;
            run({full(x)}, res, ok);
            ok_ = ok[0] != 0;
            r0_ = std::move(res[0]);
        }
        if (!ok_) return false;
        const size_t c = size_t(channels_);
        for (size_t k = 0; k < c; ++k) residuals[k] = r0_[c * i + k];
        if (!jacobian) return true;
        if (!have_jacobian_) {
            compute_jacobian();
            have_jacobian_ = true;
        }
        if (!jac_ok_) return false;
        for (size_t k = 0; k < c; ++k)
            for (size_t j = 0; j < n; ++j) jacobian[k * n + j] = J_(Eigen::Index(c * i + k), Eigen::Index(j));
        return true;
    }

    // The Jacobian at the cached point (computing it if needed).
    const Eigen::MatrixXd& jacobian_at(const double* x, bool* ok) {
        std::vector<double> r(static_cast<size_t>(channels_), 0.0);
        std::vector<double> jr(size_t(channels_) * free_.size());
        *ok = row(x, 0, r.data(), jr.data());
        return J_;
    }
    const std::vector<double>& residuals_at_cache() const { return r0_; }

    // Rehearses every unit for each full parameter vector; residuals[k] holds
    // channels * rows() values, ok[k] whether every row was reached.
    void run(const std::vector<std::vector<double>>& params, std::vector<std::vector<double>>& residuals,
             std::vector<char>& ok) {
        const size_t K = params.size(), U = units_.size();
        residuals.assign(K, std::vector<double>(size_t(channels_) * rows_.size(), 0.0));
        std::vector<char> unit_ok(K * U, 1);
        parallel_for(K * U, threads_, [&](size_t task, int worker) {
            const size_t k = task / U, u = task % U;
            unit_ok[task] = predict(params[k], units_[u], worker, residuals[k].data(), nullptr) ? 1 : 0;
        });
        rehearsals_ += int(K * U);
        ok.assign(K, 1);
        for (size_t t = 0; t < K * U; ++t)
            if (!unit_ok[t]) ok[t / U] = 0;
    }

    // Aligned rows of every unit at one parameter vector (for scores).
    bool aligned(const std::vector<double>& params, std::vector<std::vector<AlignedRow>>& per_drive,
                 std::vector<Rehearsal>* full_rehearsals) {
        const size_t U = units_.size();
        std::vector<std::vector<AlignedRow>> per_unit(U);
        std::vector<Rehearsal> rehearsals(U);
        std::vector<char> ok(U, 1);
        std::vector<double> scratch(size_t(channels_) * rows_.size());
        parallel_for(U, threads_, [&](size_t u, int worker) {
            ok[u] = predict(params, units_[u], worker, scratch.data(), &per_unit[u],
                            full_rehearsals ? &rehearsals[u] : nullptr);
        });
        rehearsals_ += int(U);
        per_drive.assign(drives_.size(), {});
        for (size_t u = 0; u < U; ++u)
            for (AlignedRow& a : per_unit[u]) per_drive[size_t(units_[u].drive)].push_back(std::move(a));
        if (full_rehearsals) {
            full_rehearsals->assign(drives_.size(), Rehearsal{});
            for (size_t u = 0; u < U; ++u) (*full_rehearsals)[size_t(units_[u].drive)] = std::move(rehearsals[u]);
        }
        return std::all_of(ok.begin(), ok.end(), [](char c) { return c != 0; });
    }

    const std::vector<double>& steps() const { return step_; }

private:
    EffectsModel& model_for(int worker, int drive) {
        auto& slot = models_[size_t(worker)][size_t(drive)];
        if (!slot) {
            slot = build_or_assert(spec_);
            slot->bind(drives_[size_t(drive)].terrain->materials);
        }
        return *slot;
    }

    bool predict(const std::vector<double>& params, const Unit& u, int worker, double* residuals,
                 std::vector<AlignedRow>* aligned_out, Rehearsal* keep = nullptr) {
        const FitDrive& d = drives_[size_t(u.drive)];
        EffectsModel& m = model_for(worker, u.drive);
        m.set_params(params);
        RehearsalOptions ro = o_.rehearsal;
        ro.effects = m.empty() ? nullptr : &m;
        ro.keepout = nullptr;  // the real rover drove on: compare everywhere it went
        ro.progress = nullptr;
        Rehearsal r;
        int command_offset = 0;
        double p0 = 0.0, p1 = 1.0;
        if (u.piece < 0) {
            r = rehearse(*d.rover, *d.terrain, d.commands, d.start, ro);
        } else {
            const Piece& pc = o_.pieces[size_t(u.piece)];
            const MeasuredPose& a = d.measured[pc.anchor_row];
            p0 = pc.p0;
            p1 = pc.p1;
            const std::vector<Command> one = {piece_command(d.commands[size_t(pc.command)], p0, p1)};
            r = rehearse(*d.rover, *d.terrain, one, Pose2{a.p_m.x(), a.p_m.y(), a.yaw_rad}, ro);
            command_offset = pc.command;
        }
        bool ok = true;
        const size_t c = size_t(channels_);
        for (size_t i = u.first; i < u.first + u.count; ++i) {
            const MeasuredPose& mp = d.measured[rows_[i].row];
            double q = mp.progress;
            if (u.piece >= 0) {
                const Command& cmd = d.commands[size_t(o_.pieces[size_t(u.piece)].command)];
                const double span = (cmd.kind == Command::Kind::Turn && cmd.turn_absolute) ? 1.0 - p0 : p1 - p0;
                q = span > 1e-12 ? (mp.progress - p0) / span : 1.0;
            }
            const std::optional<ModelPoint> pt = model_at(r, mp.command - command_offset, q);
            if (!pt) {
                ok = false;
                for (size_t k = 0; k < c; ++k) residuals[c * i + k] = 0.0;
                continue;
            }
            AlignedRow a = align(*pt, mp);
            a.row = rows_[i].row;
            residuals[c * i + 0] = a.along_m / o_.noise.position_m;
            residuals[c * i + 1] = a.cross_m / o_.noise.position_m;
            if (c > 2) residuals[c * i + 2] = a.heading_rad / o_.noise.heading_rad;
            if (aligned_out) aligned_out->push_back(std::move(a));
        }
        if (keep) *keep = std::move(r);
        return ok;
    }

    void compute_jacobian() {
        const size_t n = free_.size();
        std::vector<std::vector<double>> params;
        std::vector<double> h(n);
        for (size_t j = 0; j < n; ++j) {
            std::vector<double> x = key_;
            h[j] = step_[j];
            if (x[j] + h[j] > upper_[j]) h[j] = -h[j];  // backward difference at an upper bound
            x[j] += h[j];
            params.push_back(full(x.data()));
        }
        std::vector<std::vector<double>> res;
        std::vector<char> ok;
        run(params, res, ok);
        jac_ok_ = true;
        J_.resize(Eigen::Index(r0_.size()), Eigen::Index(n));
        for (size_t j = 0; j < n; ++j) {
            if (!ok[j]) jac_ok_ = false;
            for (size_t i = 0; i < r0_.size(); ++i) J_(Eigen::Index(i), Eigen::Index(j)) = (res[j][i] - r0_[i]) / h[j];
        }
    }

    ModelSpec spec_;
    std::vector<int> free_;
    const std::vector<FitDrive>& drives_;
    const FitOptions& o_;
    int threads_ = 1;
    int channels_ = 3;
    std::vector<double> base_;
    std::vector<std::string> names_;
    std::vector<double> step_, lower_, upper_;
    std::vector<Unit> units_;
    std::vector<RowRef> rows_;
    std::vector<std::vector<std::unique_ptr<EffectsModel>>> models_;  // [worker][drive]
    std::mutex mutex_;
    bool cached_ = false, ok_ = false, have_jacobian_ = false, jac_ok_ = false;
    std::vector<double> key_, r0_;
    Eigen::MatrixXd J_;
    int rehearsals_ = 0;
};

class RowCost final : public ceres::CostFunction {
public:
    RowCost(Evaluator& e, size_t row) : e_(e), row_(row) {
        set_num_residuals(e.channels());
        mutable_parameter_block_sizes()->push_back(e.free_count());
    }
    bool Evaluate(double const* const* x, double* residuals, double** jacobians) const override {
        return e_.row(x[0], row_, residuals, jacobians ? jacobians[0] : nullptr);
    }

private:
    Evaluator& e_;
    size_t row_;
};

class ProgressCallback final : public ceres::IterationCallback {
public:
    explicit ProgressCallback(const std::function<void(int, double)>& f) : f_(f) {}
    ceres::CallbackReturnType operator()(const ceres::IterationSummary& s) override {
        if (f_) f_(s.iteration, s.cost);
        return ceres::SOLVER_CONTINUE;
    }

private:
    const std::function<void(int, double)>& f_;
};

ModelScore score_with(Evaluator& e, const std::vector<double>& full_params, const std::vector<FitDrive>& drives,
                      const FitOptions& o) {
    ModelScore s;
    std::vector<std::vector<AlignedRow>> per_drive;
    std::vector<Rehearsal> rehearsals;
    const bool full = o.prediction == Prediction::Full;
    const int before = e.rehearsals();
    s.ok = e.aligned(full_params, per_drive, full ? &rehearsals : nullptr);
    s.rehearsals = e.rehearsals() - before;
    s.reached.resize(drives.size());
    for (size_t d = 0; d < drives.size(); ++d) {
        s.reached[d].assign(drives[d].measured.size(), 0);
        for (const AlignedRow& a : per_drive[d]) s.reached[d][a.row] = 1;
    }
    std::vector<AlignedRow> all;
    for (size_t d = 0; d < drives.size(); ++d) {
        if (full) {
            // The drive's comparison (with its outlier test) decides which rows count.
            Comparison c = compare(rehearsals[d], int(drives[d].commands.size()), drives[d].measured);
            std::vector<char> used(drives[d].measured.size(), 0);
            for (const AlignedRow& a : per_drive[d]) used[a.row] = 1;
            std::vector<AlignedRow> kept;
            for (const AlignedRow& a : c.rows)
                if (used[a.row]) kept.push_back(a);
            c.rows = kept;
            c.overall = error_stats(c.rows);
            per_drive[d] = c.rows;
            s.comparisons.push_back(std::move(c));
        }
        s.per_drive.push_back(error_stats(per_drive[d]));
        all.insert(all.end(), per_drive[d].begin(), per_drive[d].end());
    }
    s.overall = error_stats(all);
    for (const AlignedRow& a : all) {
        if (a.outlier) continue;
        s.sum_sq += std::pow(a.along_m / o.noise.position_m, 2) + std::pow(a.cross_m / o.noise.position_m, 2);
        s.residuals += 2;
        if (o.use_heading) {
            s.sum_sq += std::pow(a.heading_rad / o.noise.heading_rad, 2);
            s.residuals += 1;
        }
    }
    return s;
}

std::string fmt(const char* f, double a, double b = 0.0) {
    char buf[160];
    std::snprintf(buf, sizeof buf, f, a, b);
    return buf;
}

}  // namespace

std::unique_ptr<EffectsModel> build_or_assert(const ModelSpec& spec) {
    std::vector<EffectsError> errors;
    std::unique_ptr<EffectsModel> m = EffectsModel::build(spec, &errors);
    assert(m && "fit: the model spec must be valid (validate it before fitting)");
    if (!m) {
        std::fprintf(stderr, "internal error: an effects model failed to build: %s\n",
                     errors.empty() ? "?" : errors.front().message.c_str());
        std::abort();
    }
    return m;
}

std::vector<Piece> make_pieces(const std::vector<FitDrive>& drives, double piece_m) {
    std::vector<Piece> out;
    for (int d = 0; d < int(drives.size()); ++d) {
        const FitDrive& dr = drives[size_t(d)];
        const std::vector<MeasuredPose>& m = dr.measured;
        for (int c = 0; c < int(dr.commands.size()); ++c) {
            const Command& cmd = dr.commands[size_t(c)];
            std::vector<size_t> rows;
            for (size_t i = 0; i < m.size(); ++i)
                if (m[i].command == c) rows.push_back(i);
            if (rows.empty()) continue;
            // The anchor: the row just before, when it ends the previous command.
            size_t anchor = rows.front();
            size_t k0 = 1;
            double p_anchor = m[anchor].progress;
            if (rows.front() > 0) {
                const MeasuredPose& prev = m[rows.front() - 1];
                if (prev.command == c - 1 && prev.progress >= 1.0 - 1e-6) {
                    anchor = rows.front() - 1;
                    k0 = 0;
                    p_anchor = 0.0;
                }
            }
            const double length = cmd.kind == Command::Kind::Arc ? std::abs(cmd.length_m) : 0.0;
            Piece pc;
            pc.drive = d;
            pc.command = c;
            pc.anchor_row = anchor;
            pc.p0 = p_anchor;
            for (size_t k = k0; k < rows.size(); ++k) {
                const size_t i = rows[k];
                pc.rows.push_back(i);
                pc.p1 = m[i].progress;
                const bool last = k + 1 == rows.size();
                if (!last && cmd.kind == Command::Kind::Arc && length * (pc.p1 - pc.p0) >= piece_m) {
                    out.push_back(pc);
                    pc.rows.clear();
                    pc.anchor_row = i;
                    pc.p0 = m[i].progress;
                }
            }
            if (!pc.rows.empty() && pc.p1 > pc.p0) out.push_back(pc);
        }
    }
    return out;
}

std::vector<std::string> default_free_parameters(const ModelSpec& spec) {
    std::vector<std::string> out;
    std::unique_ptr<EffectsModel> m = build_or_assert(spec);
    for (const std::string& name : m->param_names()) {
        const auto [label, key] = split_name(name);
        const EffectSpec* e = effect_of_label(spec, label);
        if (!e) continue;
        if (std::find(e->fixed.begin(), e->fixed.end(), key) != e->fixed.end()) continue;
        bool free = true;
        if (const EffectInfo* info = catalogue_entry(e->effect)) {
            for (const ParamInfo& p : info->params)
                if (key == p.name && !p.primary) {
                    free = false;
                    for (const auto& kv : e->params) free |= kv.first == key;
                }
        }
        if (free) out.push_back(name);
    }
    return out;
}

ParamBounds parameter_bounds(const ModelSpec& spec, const std::string& name) {
    const auto [label, key] = split_name(name);
    const EffectSpec* e = effect_of_label(spec, label);
    double value = 0.0;
    if (e)
        for (const auto& kv : e->params)
            if (kv.first == key) value = kv.second;
    if (e && e->effect == "material_slip") return {-1.0, 1.0, 0.1, 0.0};
    if (const EffectInfo* info = e ? catalogue_entry(e->effect) : nullptr) {
        for (const ParamInfo& p : info->params)
            if (key == p.name) {
                const double scale = std::max({std::abs(p.default_value - p.null_value), 0.05 * (p.max_value - p.min_value),
                                               1e-3});
                return {p.min_value, p.max_value, std::min(scale, 1.0), p.null_value};
            }
    }
    return {-kInf, kInf, std::max(std::abs(value), 1e-2), 0.0};
}

ModelScore score_model(const ModelSpec& spec, const std::vector<FitDrive>& drives, const FitOptions& options) {
    Evaluator e(spec, {}, drives, options);
    std::unique_ptr<EffectsModel> m = build_or_assert(spec);
    return score_with(e, std::vector<double>(m->params().begin(), m->params().end()), drives, options);
}

FitResult fit_model(const ModelSpec& spec, const std::vector<std::string>& free, const std::vector<FitDrive>& drives,
                    const FitOptions& o) {
    const auto t0 = std::chrono::steady_clock::now();
    FitResult out;
    std::unique_ptr<EffectsModel> model = build_or_assert(spec);
    std::vector<int> index;
    for (const std::string& f : free) {
        const int i = model->param_index(f);
        assert(i >= 0 && "fit: a free parameter must be one of the model's parameter_names()");
        if (i >= 0) index.push_back(i);
    }
    const size_t n = index.size();
    std::vector<double> x(n);
    for (size_t j = 0; j < n; ++j) x[j] = model->params()[size_t(index[j])];
    // Rows the starting model never reaches (it stops before them) cannot be
    // fitted from it: they are left out, and said so.
    FitOptions opt = o;
    {
        Evaluator probe(spec, index, drives, opt);
        const ModelScore s0 = score_with(probe, probe.full(x.data()), drives, opt);
        if (!s0.ok) {
            // Said per drive, with where its left-out rows start.
            std::string where;
            int left_out = 0;
            opt.skip_rows.resize(drives.size());
            for (size_t d = 0; d < drives.size(); ++d) {
                opt.skip_rows[d].resize(drives[d].measured.size(), 0);
                int here = 0, first_line = 0;
                for (size_t r = 0; r < drives[d].measured.size(); ++r)
                    if (!s0.reached[d][r] && !opt.skip_rows[d][r]) {
                        opt.skip_rows[d][r] = 1;
                        if (here++ == 0) first_line = drives[d].measured[r].line;
                        ++left_out;
                    }
                if (here == 0) continue;
                where += (where.empty() ? "" : "; ") + std::to_string(here) + " of " +
                         (drives[d].name.empty() ? "drive " + std::to_string(d + 1) : drives[d].name) +
                         (first_line > 0 ? ", from line " + std::to_string(first_line) + " of its telemetry" : "");
            }
            out.warnings.push_back(std::to_string(left_out) + " measured rows lie beyond where the starting model stops: " +
                                   where + "; they are left out of the fit");
        }
    }
    Evaluator e(spec, index, drives, opt);
    out.before = score_with(e, e.full(x.data()), drives, opt);

    std::vector<ParamReport> reports(n);
    for (size_t j = 0; j < n; ++j) {
        const ParamBounds b = parameter_bounds(spec, free[j]);
        reports[j].name = free[j];
        reports[j].initial = x[j];
        reports[j].lower = b.lower;
        reports[j].upper = b.upper;
        x[j] = std::clamp(x[j], b.lower, b.upper);
    }

    // Parameters the drives cannot tell apart (their columns of the Jacobian
    // at the start are parallel: three wheels of one side, k0 and k1 * x with
    // x constant): only their combination is learnt. All of them free, the
    // fit's covariance is singular and nothing would be kept; so each that
    // adds nothing to those before it (a pivoted QR of the columns, each
    // scaled to unit length) is held at its value, and the others carry the
    // combination.
    std::vector<char> held(n, 0);
    if (n >= 2 && e.rows() > 0) {
        bool ok0 = false;
        const Eigen::MatrixXd J0 = e.jacobian_at(x.data(), &ok0);
        if (ok0) {
            std::vector<int> live;
            for (size_t j = 0; j < n; ++j)
                if (J0.col(Eigen::Index(j)).norm() * e.steps()[j] * 1e3 > 1e-3) live.push_back(int(j));
            if (live.size() >= 2) {
                Eigen::MatrixXd U(J0.rows(), Eigen::Index(live.size()));
                for (size_t k = 0; k < live.size(); ++k) U.col(Eigen::Index(k)) = J0.col(live[k]).normalized();
                Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(U);
                qr.setThreshold(1e-5);
                const Eigen::Index rank = qr.rank();
                if (rank < Eigen::Index(live.size())) {
                    std::vector<int> kept;
                    for (Eigen::Index k = 0; k < rank; ++k) kept.push_back(live[size_t(qr.colsPermutation().indices()(k))]);
                    std::sort(kept.begin(), kept.end());
                    Eigen::MatrixXd K(J0.rows(), Eigen::Index(kept.size()));
                    for (size_t k = 0; k < kept.size(); ++k) K.col(Eigen::Index(k)) = J0.col(kept[k]).normalized();
                    for (Eigen::Index k = rank; k < Eigen::Index(live.size()); ++k) {
                        const int j = live[size_t(qr.colsPermutation().indices()(k))];
                        held[size_t(j)] = 1;
                        // Which of the kept ones it moves with.
                        const Eigen::VectorXd c = K.colPivHouseholderQr().solve(J0.col(j).normalized());
                        std::string with;
                        for (size_t k2 = 0; k2 < kept.size(); ++k2)
                            if (std::abs(c(Eigen::Index(k2))) > 1e-3)
                                with += (with.empty() ? "" : ", ") + reports[size_t(kept[k2])].name;
                        reports[size_t(j)].identifiable = false;
                        reports[size_t(j)].note = "the drives cannot separate it from " + (with.empty() ? "the others" : with) +
                                                  ": it is held and they carry the combination";
                    }
                }
            }
        }
    }

    if (n > 0 && e.rows() > 0) {
        ceres::Problem::Options po;
        po.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
        ceres::Problem problem(po);
        ceres::HuberLoss loss(opt.huber_delta);
        problem.AddParameterBlock(x.data(), int(n));
        for (size_t j = 0; j < n; ++j) {
            if (std::isfinite(reports[j].lower)) problem.SetParameterLowerBound(x.data(), int(j), reports[j].lower);
            if (std::isfinite(reports[j].upper)) problem.SetParameterUpperBound(x.data(), int(j), reports[j].upper);
        }
        for (size_t i = 0; i < e.rows(); ++i) problem.AddResidualBlock(new RowCost(e, i), &loss, x.data());
        std::vector<int> constant;
        for (size_t j = 0; j < n; ++j)
            if (held[j]) constant.push_back(int(j));
        if (!constant.empty())
            problem.SetManifold(x.data(), new ceres::SubsetManifold(int(n), constant));
        ceres::Solver::Options so;
        so.linear_solver_type = ceres::DENSE_QR;
        so.max_num_iterations = opt.max_iterations;
        so.function_tolerance = opt.function_tolerance;
        so.parameter_tolerance = 1e-6;
        so.gradient_tolerance = 1e-10;
        so.logging_type = ceres::SILENT;
        so.minimizer_progress_to_stdout = false;
        so.num_threads = 1;  // the evaluator runs the rehearsals in parallel itself
        ProgressCallback cb(opt.progress);
        if (opt.progress) so.callbacks.push_back(&cb);
        ceres::Solver::Summary summary;
        // Ceres logs some terminations through glog whatever logging_type
        // says ("Terminating: Residual and Jacobian evaluation failed", with
        // glog's own banner): the reason is in the summary, reported below
        // as the fit's warning, so glog is kept quiet.
        static std::once_flag quiet_glog;
        std::call_once(quiet_glog, [] { FLAGS_minloglevel = google::GLOG_FATAL; });
        ceres::Solve(so, &problem, &summary);
        out.converged = summary.termination_type == ceres::CONVERGENCE;
        out.termination = summary.message;
        out.iterations = int(summary.iterations.size()) - 1;
        if (summary.termination_type == ceres::FAILURE || summary.termination_type == ceres::USER_FAILURE) {
            out.converged = false;
            out.warnings.push_back("the solver failed: " + summary.message);
        } else if (!out.converged) {
            out.warnings.push_back("the fit did not converge within " + std::to_string(opt.max_iterations) +
                                   " iterations (" + summary.message + "); the values are the best found so far");
        }

        // Identifiability and the covariance, from the Jacobian at the solution.
        bool jac_ok = false;
        const Eigen::MatrixXd& J = e.jacobian_at(x.data(), &jac_ok);
        if (jac_ok) {
            const std::vector<double>& r = e.residuals_at_cache();
            // Every row, weighted as the robust loss weighs it at the solution
            // (Huber: 1 inside the threshold, threshold / |r| beyond), so an
            // outlier does not shrink the uncertainty and a poor model still
            // has rows to learn from.
            const int c = e.channels();
            Eigen::MatrixXd Jk = J;
            Eigen::VectorXd rk(Eigen::Index(r.size()));
            double weight_sum = 0.0;
            for (size_t i = 0; i < e.rows(); ++i) {
                double sq = 0.0;
                for (int k = 0; k < c; ++k) sq += r[size_t(c) * i + size_t(k)] * r[size_t(c) * i + size_t(k)];
                const double norm = std::sqrt(sq);
                const double w = norm <= opt.huber_delta ? 1.0 : opt.huber_delta / norm;
                weight_sum += w * c;
                for (int k = 0; k < c; ++k) {
                    const Eigen::Index row = Eigen::Index(size_t(c) * i + size_t(k));
                    Jk.row(row) *= std::sqrt(w);
                    rk(row) = r[size_t(row)] * std::sqrt(w);
                }
            }
            // A parameter whose column is (nearly) zero does not change the
            // prediction (over all rows: a poor model may have no inliers yet).
            std::vector<int> ident;
            for (size_t j = 0; j < n; ++j) {
                const double col = J.col(Eigen::Index(j)).norm() * e.steps()[j] * 1e3;  // response to one "scale"
                if (held[j]) continue;  // said above
                if (!(col > 1e-3)) {
                    reports[j].identifiable = false;
                    reports[j].note = "changing it does not change the predicted path on these drives";
                } else {
                    ident.push_back(int(j));
                }
            }
            const Eigen::Index m = Eigen::Index(ident.size());
            const double dof = weight_sum - double(m);
            if (m > 0 && dof > 0) {
                Eigen::MatrixXd Ji(Jk.rows(), m);
                for (Eigen::Index k = 0; k < m; ++k) Ji.col(k) = Jk.col(ident[size_t(k)]);
                const Eigen::MatrixXd H = Ji.transpose() * Ji;
                Eigen::JacobiSVD<Eigen::MatrixXd> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
                const double smax = svd.singularValues()(0);
                const double smin = svd.singularValues()(m - 1);
                // Residuals that are correlated along the drive carry less
                // information than their count says: inflate the covariance by
                // (1 + rho) / (1 - rho), rho their lag-1 autocorrelation.
                double num = 0.0, den = rk.squaredNorm();
                for (Eigen::Index i = Eigen::Index(c); i < rk.size(); ++i) num += rk(i) * rk(i - c);
                const double rho = den > 0 ? std::clamp(num / den, 0.0, 0.98) : 0.0;
                const double inflate = (1.0 + rho) / (1.0 - rho);
                const double s2 = rk.squaredNorm() / dof;
                if (smin > smax * 1e-12) {
                    const Eigen::MatrixXd raw = H.inverse() * s2 * inflate;
                    const Eigen::MatrixXd cov = 0.5 * (raw + raw.transpose());  // symmetric to the bit
                    out.correlation.assign(n, std::vector<double>(n, kNaN));
                    for (Eigen::Index a = 0; a < m; ++a) {
                        const size_t ja = size_t(ident[size_t(a)]);
                        reports[ja].std = std::sqrt(std::max(0.0, cov(a, a)));
                        for (Eigen::Index b = 0; b < m; ++b) {
                            const size_t jb = size_t(ident[size_t(b)]);
                            out.correlation[ja][jb] = cov(a, b) / std::sqrt(cov(a, a) * cov(b, b));
                        }
                    }
                    for (Eigen::Index a = 0; a < m; ++a)
                        for (Eigen::Index b = a + 1; b < m; ++b) {
                            const size_t ja = size_t(ident[size_t(a)]), jb = size_t(ident[size_t(b)]);
                            const double rab = out.correlation[ja][jb];
                            if (std::abs(rab) > 0.995)
                                out.warnings.push_back(reports[ja].name + " and " + reports[jb].name +
                                                       " cannot be told apart on these drives (correlation " +
                                                       fmt("%.3f", rab) +
                                                       "): fix one of them, or add drives that separate them");
                        }
                } else {
                    for (int j : ident) {
                        reports[size_t(j)].identifiable = false;
                        reports[size_t(j)].note = "the drives cannot separate it from the other parameters";
                    }
                }
            }
        } else {
            out.warnings.push_back("the model could not be differentiated at the solution (a rehearsal stopped "
                                   "before the measurements end); no standard deviations");
        }
        for (size_t j = 0; j < n; ++j) {
            ParamReport& p = reports[j];
            p.value = x[j];
            if (!p.identifiable) {
                p.std = kNaN;
                p.value = p.initial;  // not learnt: keep what the model said
                x[j] = p.initial;
                out.warnings.push_back(p.name + " is not identifiable from these drives (" + p.note +
                                       "); it keeps its value " + fmt("%.6g", p.initial));
            } else if (!(p.std >= 0)) {
                p.std = kNaN;
            }
            const double tol = 1e-6 * std::max(1.0, std::abs(p.value));
            if ((std::isfinite(p.lower) && p.value <= p.lower + tol) || (std::isfinite(p.upper) && p.value >= p.upper - tol)) {
                p.at_bound = true;
                if (p.identifiable) {
                    p.note = "at the bound of its physical range";
                    out.warnings.push_back(p.name + " = " + fmt("%.6g", p.value) +
                                           " sits on the bound of its physical range: the data push it further "
                                           "than the effect allows, a sign that another effect is missing");
                }
            }
        }
    } else {
        out.converged = true;
        out.termination = n == 0 ? "nothing to fit" : "no measured rows to fit";
        for (size_t j = 0; j < n; ++j) reports[j].value = x[j];
    }

    // The fitted model as a spec.
    for (size_t j = 0; j < n; ++j) model->set_param(size_t(index[j]), x[j]);
    out.spec = model->spec();
    out.params = reports;
    // "After" on every row the fitted model reaches -- the rows compare
    // would use with the model written -- not only those the starting model
    // reached: a fit that takes the model further along the drive is scored
    // there too. (Rows the caller asked to leave out stay out.)
    out.rows_fitted = int(e.rows());
    Evaluator e_after(spec, index, drives, o);
    out.after = score_with(e_after, e_after.full(x.data()), drives, o);
    out.rehearsals = e.rehearsals() + e_after.rehearsals();
    out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return out;
}

}  // namespace traverse
