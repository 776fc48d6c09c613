#include "sim/diagnose.hpp"

#include "sim/parallel.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <set>

namespace traverse {

namespace {

bool channel_uses(GrowthChannel ch, const GrowthSegment& s) {
    return ch == GrowthChannel::Turn ? s.is_turn : !s.is_turn;
}

// Weight of a segment's rate: its noise is the position (heading) noise over
// the segment's length, so the weight goes with the length squared.
double segment_weight(const GrowthSegment& s) {
    const double len = s.is_turn ? std::abs(s.turn_rad) : s.wheel_m;
    return len * len;
}

// Variables that are not a physical cause (where the rover is, which way it
// faces) or that are constant in a channel: left out of the proposals.
bool proposable(const std::string& f, GrowthChannel ch) {
    static const std::set<std::string> never = {"x", "y", "heading", "downslope_dir", "is_arc", "is_turn",
                                                "speed", "distance", "total_distance"};
    if (never.count(f)) return false;
    if (ch != GrowthChannel::Turn && f == "turn_step") return false;
    if (ch == GrowthChannel::Turn && (f == "curvature" || f == "abs(curvature)" || f == "direction")) return false;
    return true;
}

std::string fmt(const char* f, double a) {
    char buf[64];
    std::snprintf(buf, sizeof buf, f, a);
    return buf;
}

std::string cm(double m) { return fmt("%.1f cm", m * 100.0); }

double bic_of(double sum_sq, int n, int k) {
    if (n <= 0) return 0.0;
    return n * std::log(std::max(sum_sq, 1e-300) / n) + k * std::log(double(n));
}

// Combined RMS position of several scores.
double pooled_rms(const std::vector<ModelScore>& s) {
    double sq = 0.0;
    int n = 0;
    for (const ModelScore& m : s) {
        sq += m.overall.position_m.rms * m.overall.position_m.rms * m.overall.samples;
        n += m.overall.samples;
    }
    return n > 0 ? std::sqrt(sq / n) : 0.0;
}

std::string label_of(const ModelSpec& spec, size_t i) {
    // As EffectsModel labels them: name, else effect, with "#k" for repeats.
    int count = 0;
    const std::string l = !spec.effects[i].name.empty() ? spec.effects[i].name : spec.effects[i].effect;
    for (size_t k = 0; k <= i; ++k) {
        const std::string lk = !spec.effects[k].name.empty() ? spec.effects[k].name : spec.effects[k].effect;
        count += lk == l;
    }
    return count > 1 ? l + "#" + std::to_string(count) : l;
}

}  // namespace

Baseline rehearse_baseline(const ModelSpec& current, const std::vector<FitDrive>& drives,
                           const RehearsalOptions& rehearsal, int threads) {
    Baseline b;
    const size_t D = drives.size();
    b.rehearsals.resize(D);
    b.comparisons.resize(D);
    b.steps.resize(D);
    parallel_for(D, thread_count(threads), [&](size_t d, int) {
        std::unique_ptr<EffectsModel> m = build_or_assert(current);
        m->bind(drives[d].terrain->materials);
        StepRecorder rec(m->empty() ? nullptr : m.get());
        RehearsalOptions ro = rehearsal;
        ro.effects = &rec;
        ro.keepout = nullptr;
        ro.progress = nullptr;
        b.rehearsals[d] = rehearse(*drives[d].rover, *drives[d].terrain, drives[d].commands, drives[d].start, ro);
        b.comparisons[d] = compare(b.rehearsals[d], int(drives[d].commands.size()), drives[d].measured);
        b.steps[d] = rec.steps();
    });
    // Pooled noise: the row-weighted mean of the drives' variances.
    double vp = 0, vh = 0;
    int n = 0;
    std::vector<AlignedRow> all;
    for (const Comparison& c : b.comparisons) {
        const int k = c.overall.samples;
        vp += k * c.noise.position_m * c.noise.position_m;
        vh += k * c.noise.heading_rad * c.noise.heading_rad;
        n += k;
        all.insert(all.end(), c.rows.begin(), c.rows.end());
    }
    if (n > 0) {
        b.noise.position_m = std::sqrt(vp / n);
        b.noise.heading_rad = std::sqrt(vh / n);
    }
    b.overall = error_stats(all);
    return b;
}

std::vector<FeatureCorrelation> correlate(const std::vector<GrowthSegment>& segments, const FeatureSet& features) {
    std::vector<FeatureCorrelation> out;
    for (GrowthChannel ch : kGrowthChannels) {
        std::vector<const GrowthSegment*> s;
        for (const GrowthSegment& g : segments)
            if (channel_uses(ch, g)) s.push_back(&g);
        if (s.size() < 6) continue;  // fewer segments make any correlation a coincidence
        std::vector<FeatureCorrelation> rows;
        for (size_t f = 0; f < features.names.size(); ++f) {
            double mx = 0, my = 0;
            for (const GrowthSegment* g : s) {
                mx += g->features[f];
                my += g->rates[size_t(ch)];
            }
            mx /= double(s.size());
            my /= double(s.size());
            double sxx = 0, syy = 0, sxy = 0;
            for (const GrowthSegment* g : s) {
                const double dx = g->features[f] - mx, dy = g->rates[size_t(ch)] - my;
                sxx += dx * dx;
                syy += dy * dy;
                sxy += dx * dy;
            }
            // A feature that does not vary over these segments says nothing.
            if (sxx <= 1e-12 * (1.0 + mx * mx) * double(s.size()) || syy <= 0.0) continue;
            FeatureCorrelation c;
            c.channel = channel_name(ch);
            c.target = channel_target(ch);
            c.feature = features.names[f];
            c.correlation = sxy / std::sqrt(sxx * syy);
            c.slope = sxy / sxx;
            c.segments = int(s.size());
            rows.push_back(c);
        }
        std::stable_sort(rows.begin(), rows.end(), [](const FeatureCorrelation& a, const FeatureCorrelation& b) {
            return std::abs(a.correlation) > std::abs(b.correlation);
        });
        out.insert(out.end(), rows.begin(), rows.end());
    }
    return out;
}

std::optional<EffectSpec> propose_custom(const std::vector<GrowthSegment>& segments, const FeatureSet& features,
                                         const std::vector<FeatureCorrelation>& correlations, GrowthChannel ch,
                                         int max_terms, double min_t, const std::string& name) {
    std::vector<const GrowthSegment*> s;
    for (const GrowthSegment& g : segments)
        if (channel_uses(ch, g)) s.push_back(&g);
    if (s.size() < 6) return std::nullopt;
    // The library: a constant and the six best-correlated proposable features.
    std::vector<int> terms = {-1};
    for (const FeatureCorrelation& c : correlations) {
        if (c.channel != channel_name(ch) || !proposable(c.feature, ch) || terms.size() >= 7) continue;
        const auto it = std::find(features.names.begin(), features.names.end(), c.feature);
        if (it != features.names.end()) terms.push_back(int(it - features.names.begin()));
    }
    const Eigen::Index n = Eigen::Index(s.size());
    Eigen::VectorXd y(n), w(n);
    for (Eigen::Index i = 0; i < n; ++i) {
        y(i) = s[size_t(i)]->rates[size_t(ch)];
        w(i) = std::sqrt(segment_weight(*s[size_t(i)]));
    }
    auto column = [&](int t) {
        Eigen::VectorXd c(n);
        for (Eigen::Index i = 0; i < n; ++i) c(i) = t < 0 ? 1.0 : s[size_t(i)]->features[size_t(t)];
        return c;
    };
    Eigen::VectorXd beta, tstat;
    // Sequential thresholding: refit, drop the least significant term, until
    // every remaining term is significant (|t| >= min_t).
    for (;;) {
        if (terms.empty()) return std::nullopt;
        const Eigen::Index p = Eigen::Index(terms.size());
        if (n <= p + 1) {
            terms.pop_back();
            continue;
        }
        Eigen::MatrixXd X(n, p);
        for (Eigen::Index k = 0; k < p; ++k) X.col(k) = column(terms[size_t(k)]).cwiseProduct(w);
        const Eigen::VectorXd yw = y.cwiseProduct(w);
        Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(X);
        if (qr.rank() < p) {  // collinear terms: drop the last (least correlated)
            terms.pop_back();
            continue;
        }
        beta = qr.solve(yw);
        const double s2 = (yw - X * beta).squaredNorm() / double(n - p);
        const Eigen::MatrixXd cov = (X.transpose() * X).inverse() * s2;
        tstat.resize(p);
        Eigen::Index worst = 0;
        for (Eigen::Index k = 0; k < p; ++k) {
            tstat(k) = beta(k) / std::sqrt(std::max(cov(k, k), 1e-300));
            if (std::abs(tstat(k)) < std::abs(tstat(worst))) worst = k;
        }
        if (std::abs(tstat(worst)) >= min_t) {
            if (p <= max_terms) break;
        }
        terms.erase(terms.begin() + worst);
    }
    EffectSpec e;
    e.effect = "custom";
    e.name = name;
    e.target = channel_target(ch);
    std::string formula;
    int next = 1;
    for (size_t k = 0; k < terms.size(); ++k) {
        const std::string param = terms[k] < 0 ? std::string("k0") : "k" + std::to_string(next++);
        formula += (formula.empty() ? "" : " + ") + param + (terms[k] < 0 ? "" : "*" + features.names[size_t(terms[k])]);
        e.params.push_back({param, beta(Eigen::Index(k))});
    }
    e.formula = formula;
    return e;
}

Diagnosis diagnose(const ModelSpec& current, const std::vector<FitDrive>& drives, const DiagnoseOptions& o) {
    const auto t0 = std::chrono::steady_clock::now();
    auto say = [&](const std::string& s) {
        if (o.progress) o.progress(s);
    };
    Diagnosis out;
    say("rehearsing the current model");
    Baseline base = rehearse_baseline(current, drives, o.fit.rehearsal, o.fit.threads);
    out.rehearsal_count += int(drives.size());
    out.noise = base.noise;
    out.comparisons = base.comparisons;
    out.rehearsals = base.rehearsals;

    // Rows to use: what the current model reaches; outliers also leave the
    // anchored scores (the full-drive scores test outliers themselves).
    FitOptions full = o.fit;
    full.prediction = Prediction::Full;
    full.max_iterations = o.max_iterations;
    full.function_tolerance = o.function_tolerance;
    full.noise = base.noise;
    full.skip_rows.assign(drives.size(), {});
    std::vector<std::vector<char>> skip_anchored(drives.size());
    for (size_t d = 0; d < drives.size(); ++d) {
        full.skip_rows[d].assign(drives[d].measured.size(), 0);
        for (size_t r : base.comparisons[d].unmatched) full.skip_rows[d][r] = 1;
        skip_anchored[d] = full.skip_rows[d];
        for (size_t r : base.comparisons[d].outliers) skip_anchored[d][r] = 1;
    }
    ModelScore base_score = score_model(current, drives, full);
    out.rehearsal_count += base_score.rehearsals;
    out.baseline = base_score.overall;
    // Candidates are fitted together with the current model's own free
    // parameters, as `fit --model M --add E` fits them: held at their values,
    // a parameter fitted without the missing effect keeps the share of its
    // error it absorbed (an odometry scale 0.2 % off over 100 m let a hidden
    // slide of 0.5 be found as 0.21, "not significant"). Their gain is
    // measured against the current model refitted alone, so that refitting
    // is not credited to the candidate. (Where that refit did not converge,
    // a candidate's fit would go on with it: the candidates then fit their
    // own parameters only.)
    ModelSpec reference = current;
    const std::vector<std::string> free_current = default_free_parameters(current);
    bool joint = false;
    if (!free_current.empty()) {
        say("refitting the current model's parameters");
        FitResult rf = fit_model(current, free_current, drives, full);
        out.rehearsal_count += rf.rehearsals;
        // Converged, the current parameters are at their optimum (moved or
        // not: a model fitted just now does not move), and a candidate may
        // move them with it fairly.
        joint = rf.converged;
        if (rf.after.sum_sq < base_score.sum_sq) {
            reference = rf.spec;
            base_score = rf.after;
            out.refit_rms_m = rf.after.overall.position_m.rms;
        }
    }
    out.reference = base_score.overall;
    const int N = base_score.residuals;
    out.baseline_bic = bic_of(base_score.sum_sq, N, 0);

    // Growth and correlations.
    std::vector<std::string> materials;
    for (const FitDrive& d : drives)
        for (const Zone& z : d.terrain->materials.zones)
            if (std::find(materials.begin(), materials.end(), z.name) == materials.end()) materials.push_back(z.name);
    out.feature_set = growth_features(materials);
    for (size_t d = 0; d < drives.size(); ++d) {
        std::vector<GrowthSegment> g = growth_segments(base.comparisons[d], base.steps[d], drives[d].commands,
                                                       out.feature_set, int(d), o.segment_m, o.segment_deg);
        out.segments.insert(out.segments.end(), g.begin(), g.end());
    }
    out.features = correlate(out.segments, out.feature_set);

    // Held-out folds: pieces alternate between two folds, ARCs and TURNs
    // counted separately so that each fold has both kinds.
    const std::vector<Piece> pieces = make_pieces(drives, o.piece_m);
    std::vector<Piece> fold[2];
    int k_arc = 0, k_turn = 0;
    for (const Piece& p : pieces) {
        const bool turn = drives[size_t(p.drive)].commands[size_t(p.command)].kind == Command::Kind::Turn;
        fold[(turn ? k_turn++ : k_arc++) % 2].push_back(p);
    }
    auto anchored = [&](const std::vector<Piece>& ps) {
        FitOptions a = full;
        a.prediction = Prediction::Anchored;
        a.pieces = ps;
        a.skip_rows = skip_anchored;
        return a;
    };
    const bool can_hold_out = !fold[0].empty() && !fold[1].empty();
    std::vector<ModelScore> base_held;
    if (can_hold_out) {
        for (int f = 0; f < 2; ++f) {
            // Fitted on the other fold, as each candidate is (a reference
            // fitted on every row would be scored in-sample).
            ModelSpec fold_reference = reference;
            if (joint) {
                FitResult tr = fit_model(reference, free_current, drives, anchored(fold[1 - f]));
                out.rehearsal_count += tr.rehearsals;
                fold_reference = tr.spec;
            }
            base_held.push_back(score_model(fold_reference, drives, anchored(fold[f])));
            out.rehearsal_count += base_held.back().rehearsals;
        }
        out.baseline_heldout_rms_m = pooled_rms(base_held);
    }

    // The candidates.
    std::vector<EffectSpec> cands;
    std::set<std::string> have;
    for (const EffectSpec& e : current.effects) have.insert(e.effect);
    bool any_turn = false;
    for (const FitDrive& d : drives)
        for (const Command& c : d.commands) any_turn |= c.kind == Command::Kind::Turn;
    std::vector<std::string> visited;  // non-default materials the drives cross
    for (const auto& steps : base.steps)
        for (const StepRecorder::Step& s : steps)
            if (s.material != "default" && std::find(visited.begin(), visited.end(), s.material) == visited.end())
                visited.push_back(s.material);
    for (const EffectInfo& info : effect_catalogue()) {
        const std::string name = info.name;
        if (name == "custom") continue;
        if (have.count(name)) {
            out.skipped.push_back({name, "already in the model"});
            continue;
        }
        EffectSpec e;
        e.effect = name;
        if (name == "material_slip") {
            if (materials.empty()) {
                out.skipped.push_back({name, "the scenario has no materials map"});
                continue;
            }
            if (visited.empty()) {
                out.skipped.push_back({name, "the drives never cross a mapped material"});
                continue;
            }
            for (const std::string& m : visited) e.params.push_back({m, 0.0});
        } else {
            if (name == "turn_slip" && !any_turn) {
                out.skipped.push_back({name, "no TURN in place in these drives"});
                continue;
            }
            for (const ParamInfo& p : info.params)
                if (p.primary) e.params.push_back({p.name, p.null_value});
        }
        cands.push_back(e);
    }
    const size_t n_catalogue = cands.size();
    std::set<std::string> names;
    for (const EffectSpec& e : current.effects) names.insert(e.name);
    for (GrowthChannel ch : kGrowthChannels) {
        std::string nm = std::string(channel_target(ch)) + "_fit";
        while (names.count(nm)) nm += "_";
        if (auto e = propose_custom(out.segments, out.feature_set, out.features, ch, o.max_custom_terms, o.min_t, nm)) {
            bool dup = false;
            for (const EffectSpec& c : current.effects) dup |= c.effect == "custom" && c.formula == e->formula && c.target == e->target;
            if (!dup) cands.push_back(*e);
        }
    }

    // Fit and score each.
    const double rms0 = out.reference.position_m.rms;
    for (size_t ci = 0; ci < cands.size(); ++ci) {
        const EffectSpec& add = cands[ci];
        Candidate c;
        c.custom = ci >= n_catalogue;
        c.effect = c.custom ? "custom " + add.target + " = " + add.formula : add.effect;
        c.add = c.custom ? "custom:" + add.target + "=" + add.formula : add.effect;
        say("trying " + c.effect);
        ModelSpec spec = reference;
        spec.effects.push_back(add);
        const std::string label = label_of(spec, spec.effects.size() - 1);
        std::vector<std::string> free;  // the current model's too, when its refit converged
        for (const std::string& f : default_free_parameters(spec))
            if (joint || f.rfind(label + ".", 0) == 0) free.push_back(f);
        FitResult fr = fit_model(spec, free, drives, full);
        out.rehearsal_count += fr.rehearsals;
        c.rehearsals += fr.rehearsals;
        const auto own = [&](const ParamReport& p) { return p.name.rfind(label + ".", 0) == 0; };
        for (const ParamReport& p : fr.params)
            if (own(p)) c.params.push_back(p);
        c.spec = fr.spec.effects.back();
        bool identifiable = false;
        for (const ParamReport& p : c.params) identifiable |= p.identifiable;
        if (!identifiable) {
            // Named: an effect's other parameters may well change it (wheel_slip's per-wheel slips on flat ground).
            std::string names, held;
            for (const ParamReport& p : c.params) {
                names += (names.empty() ? "" : ", ") + p.name.substr(label.size() + 1);
                if (p.note.find("cannot separate") != std::string::npos) held = p.name + ": " + p.note;
            }
            if (!held.empty()) {  // parallel to a parameter already free, not without effect
                out.skipped.push_back({c.effect, "the drives cannot tell it from the current model (" + held + ")"});
                continue;
            }
            out.skipped.push_back({c.effect, c.params.size() == 1
                                                 ? "its parameter " + names + " does not change the predicted path on these drives"
                                                 : "its parameters " + names + " do not change the predicted path on these drives"});
            continue;
        }
        c.rms_position_m = fr.after.overall.position_m.rms;
        c.rms_heading_rad = fr.after.overall.heading_rad.rms;
        // Improvement of what the fit minimises: position and heading, each
        // in noise units (a turn effect may fix the heading first).
        c.improvement = base_score.sum_sq > 0 ? 1.0 - std::sqrt(fr.after.sum_sq / base_score.sum_sq) : 0.0;
        c.sum_sq = fr.after.sum_sq;
        int k = 0;  // the parameters the candidate adds (the current model's are in the reference too)
        for (const ParamReport& p : c.params) k += p.identifiable;
        c.bic = bic_of(fr.after.sum_sq, N, k);
        c.bic_delta = c.bic - out.baseline_bic;
        // Held out: fit on one fold's pieces, score the other's -- only for a
        // candidate that passes the other tests (one that fails them cannot
        // be ranked first anyway). The fold fits start from the full fit's
        // values: the optimum does not depend on the start, the time does.
        const bool passes = rms0 > o.noise_floor * out.noise.position_m && c.bic_delta <= o.max_bic_delta &&
                            c.improvement >= o.min_improvement;
        if (can_hold_out && passes) {
            std::vector<ModelScore> held;
            for (int f = 0; f < 2; ++f) {
                FitOptions train = anchored(fold[1 - f]);
                FitResult tr = fit_model(fr.spec, free, drives, train);
                held.push_back(score_model(tr.spec, drives, anchored(fold[f])));
                c.rehearsals += tr.rehearsals + held.back().rehearsals;
                out.rehearsal_count += tr.rehearsals + held.back().rehearsals;
            }
            c.heldout_rms_m = pooled_rms(held);
            const double ss = held[0].sum_sq + held[1].sum_sq, ss0 = base_held[0].sum_sq + base_held[1].sum_sq;
            c.heldout_improvement = ss0 > 0 ? 1.0 - std::sqrt(ss / ss0) : 0.0;
            const int n_held = std::max(2, base_held[0].residuals + base_held[1].residuals);
            c.heldout_drop = ss0 - ss;
            c.heldout_drop_needed = 2.0 * std::max(k, 1) * std::log(double(n_held));
            // Only where the reference's pieces are mostly noise (their mean
            // square, in noise units, under 2): a model wrong over 3 m gains
            // a large sum from a useless term, and a small share is no sign.
            c.heldout_mostly_noise = ss0 < 2.0 * n_held;
            c.heldout_checked = true;
        }
        // The verdict.
        std::vector<std::string> why;
        if (rms0 <= o.noise_floor * out.noise.position_m)
            why.push_back("the current model already matches to within the noise");
        if (c.bic_delta > o.max_bic_delta) why.push_back("BIC change " + fmt("%+.1f", c.bic_delta) + " does not earn its parameters");
        if (c.improvement < o.min_improvement)
            why.push_back("improves the weighted error by only " + fmt("%.0f %%", 100 * c.improvement));
        // Held out: a clear relative gain, or (where the pieces are short
        // against an effect that grows over the whole drive, and noise fills
        // them) a fall of their error the noise cannot explain: more than
        // the BIC's 2 k ln n, in noise units.
        if (c.heldout_checked && c.heldout_improvement < o.min_heldout_improvement &&
            !(c.heldout_mostly_noise && c.heldout_drop > c.heldout_drop_needed && c.heldout_improvement >= 0.01))
            why.push_back("held-out pieces improve by only " + fmt("%.0f %%", 100 * c.heldout_improvement) +
                          (c.heldout_mostly_noise
                               ? " (their squared error, in noise units, falls by " + fmt("%.0f", c.heldout_drop) +
                                     ", under the " + fmt("%.0f", c.heldout_drop_needed) + " the noise could explain)"
                               : std::string()));
        c.significant = why.empty();
        if (c.significant) {
            c.verdict = "significant: RMS " + cm(rms0) + " -> " + cm(c.rms_position_m) + ", BIC " +
                        fmt("%+.0f", c.bic_delta) +
                        (can_hold_out ? ", held-out error " + fmt("%+.0f %%", -100 * c.heldout_improvement) : std::string());
        } else {
            c.verdict = "not significant: ";
            for (size_t i = 0; i < why.size(); ++i) c.verdict += (i ? "; " : "") + why[i];
        }
        out.candidates.push_back(std::move(c));
    }
    // Best first: significant ones by BIC, then the rest by BIC. A custom
    // formula goes before a significant catalogue effect only when it leaves
    // clearly less error (5 %): the catalogue effect names the physics.
    std::stable_sort(out.candidates.begin(), out.candidates.end(), [](const Candidate& a, const Candidate& b) {
        if (a.significant != b.significant) return a.significant;
        return a.bic < b.bic;
    });
    if (!out.candidates.empty() && out.candidates.front().custom && out.candidates.front().significant) {
        const double best = out.candidates.front().sum_sq;
        for (size_t i = 1; i < out.candidates.size(); ++i) {
            const Candidate& k = out.candidates[i];
            if (!k.custom && k.significant && std::sqrt(k.sum_sq / std::max(best, 1e-300)) < 1.05) {
                std::rotate(out.candidates.begin(), out.candidates.begin() + long(i), out.candidates.begin() + long(i) + 1);
                break;
            }
        }
    }
    out.significant = !out.candidates.empty() && out.candidates.front().significant;

    // The finding, in plain words: the strongest physical correlation first.
    std::string top;
    double strongest = 0.0;
    for (const FeatureCorrelation& f : out.features) {
        const GrowthChannel ch = f.channel == std::string("turn") ? GrowthChannel::Turn : GrowthChannel::Along;
        if (!proposable(f.feature, ch) || std::abs(f.correlation) <= strongest) continue;
        strongest = std::abs(f.correlation);
        top = f.channel + " error grows with " + f.feature + " (r = " + fmt("%.2f", f.correlation) + ")";
    }
    if (out.significant) {
        const Candidate& b = out.candidates.front();
        // `improvement` is of the fit's weighted error (position and heading
        // together): say so, as the position alone may not improve.
        out.finding = (top.empty() ? std::string() : top + "; ") + b.effect + " cuts the weighted error (position and heading) by " +
                      fmt("%.0f %%", 100 * b.improvement) + " (RMS position " + cm(rms0) + " -> " +
                      cm(b.rms_position_m) + ", heading " + fmt("%.2f", rad_to_deg(out.reference.heading_rad.rms)) +
                      " -> " + fmt("%.2f deg", rad_to_deg(b.rms_heading_rad)) + ")" +
                      (b.heldout_checked ? "; on pieces of the drive it was not fitted to, by " +
                                               fmt("%.0f %%", 100 * b.heldout_improvement)
                                         : std::string()) +
                      ". Add it with: fit --add '" + b.add + "'.";
    } else if (rms0 <= o.noise_floor * out.noise.position_m) {
        out.finding = "No significant candidate: the model already matches the measurements to within their noise "
                      "(RMS position error " + cm(rms0) + ", measurement noise about " + cm(out.noise.position_m) +
                      "). Nothing to add.";
    } else {
        out.finding = "No candidate effect explains the error significantly (RMS position error " + cm(rms0) +
                      ", noise about " + cm(out.noise.position_m) + ")" +
                      (out.candidates.empty() ? std::string(".")
                                              : "; the best, " + out.candidates.front().effect + ", is " +
                                                    out.candidates.front().verdict + ".") +
                      (top.empty() ? std::string() : " The strongest pattern: " + top +
                                                         "; a custom formula over that variable may capture it.");
    }
    // What the candidates were measured from, when it is not the model as given.
    if (out.refit_rms_m > 0 && out.refit_rms_m < 0.99 * out.baseline.position_m.rms)
        out.finding += " (The RMS figures start from the current model with its own parameters refitted to these "
                       "drives: " + cm(out.baseline.position_m.rms) + " -> " + cm(out.refit_rms_m) +
                       "; `fit --model` with no --add does that refit.)";
    out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return out;
}

}  // namespace traverse
