#include "sim/effects.hpp"

#include <muParser.h>

#include <algorithm>
#include <array>
#include <cassert>
#include <cmath>
#include <map>

namespace traverse {

// ---------------------------------------------------------------------------
// Reading the paper (equations 6-8) -- decisions where it is ambiguous.
//
// 1. What alpha weighs. Eq 7 reads v = sum_i alpha/6 (1 + s_i) v_i + beta delta
//    with alpha in [0, 1]. Taken literally alpha scales the rover speed, so the
//    paper's own Victoria values (alpha = 0.23) would drive 23 % of the
//    commanded distance, which contradicts its "10 % slip" result. The text
//    says the weight factors come from the slip tables ("the baseline method to
//    compute the weight factors in Eq. 7"). So here alpha weighs the slip
//    table: wheel i achieves f_i = (1 + s_i)(1 - alpha * sigma(theta_i)) of its
//    nominal motion, where theta_i is the contact plane's slope along that
//    wheel's direction of travel (uphill positive) and sigma the signed table
//    value (the paper's tables are measured against the vehicle's tilt, "a
//    flat surface underneath"; each wheel's own patch made slip steer wherever
//    the ground twists under the rover). alpha = 0
//    or a flat table gives rigid kinematics; the 1/6 is the average.
// 2. Downhill. The table is over 0-30 deg of tilt. sigma(theta) =
//    S(0) + sign(theta) (S(|theta|) - S(0)): uphill the wheels lose progress,
//    downhill they skid ahead (the paper's "14 % down-slope slip" driving
//    downhill), and on level ground the 0-degree value applies.
// 3. The rover velocity from the wheel velocities. Rather than the paper's
//    fixed weights (1/6 for translation, 1/3 for the heading rate, which only
//    reproduce the nominal motion for one wheel layout) we fit the rigid
//    planar motion (along, left, yaw) to the six wheels' achieved horizontal
//    displacements by least squares, over the wheels in contact. This is the
//    average of eq 7 when all f_i are equal, gives exactly the nominal motion
//    when no wheel slips, and turns the rover when left and right slip
//    differently (eq 7's omega_z = sum r_i x v_i). The projection of eq 6 onto
//    the contact plane is already done by the rigid kinematics (the core
//    advances ds cos(pitch) horizontally and settles on the surface), so
//    effects only change that nominal motion.
// 4. The sliding vector delta (eq 8). As written, (I - P P^T) v / |v| is the
//    nominal velocity direction itself; the text says delta "is along the down
//    slope direction ... where the vehicle is treated as a point mass on a
//    gravitational field" and its magnitude "is determined by the slip
//    tables". So delta is the unit down-slope direction of the mean contact
//    plane (gravity projected onto it) and the slide is beta * S(tilt) metres
//    per metre of wheel travel, measured in that plane. It acts in every
//    direction of travel and during turns in place (wheel travel = turn angle
//    times the mean wheel distance from the turn centre).
// 5. Defaults. The paper's test-bed defaults are not published. Section 3's
//    14-degree ramp gives ~14 % down-slope slip up and down and ~10 % across:
//    with the default table (S(14) = 0.14) that is beta = 0.71 (across) and
//    alpha = 0.29 (alpha + beta = 1 along the slope). The Victoria values
//    (0.23, 0.81) also sum to about 1, which supports this reading.
// 6. Composition. Effects compose in a fixed physical order, not file order:
//    first what the wheels achieve (odometry_scale, material_slip, wheel_slip,
//    turn_slip, custom turn_fraction: scale factors), then what is added on
//    top (downslope_slide, yaw_drift, custom rates), so an added slide is never
//    scaled by an odometry factor listed after it.
// ---------------------------------------------------------------------------

double SlipTable::at(double deg) const {
    assert(!tilt_deg.empty() && tilt_deg.size() == slip.size() && "slip table must have matching knots");
    if (deg <= tilt_deg.front()) return slip.front();
    if (deg >= tilt_deg.back()) return slip.back();
    size_t k = 1;
    while (tilt_deg[k] < deg) ++k;
    const double t = (deg - tilt_deg[k - 1]) / (tilt_deg[k] - tilt_deg[k - 1]);
    return slip[k - 1] + t * (slip[k] - slip[k - 1]);
}

SlipTable SlipTable::paper_default() {
    return {{0, 5, 10, 15, 20, 25, 30}, {0.0, 0.03, 0.10, 0.15, 0.20, 0.30, 0.45}};
}

namespace {

enum class Kind { WheelSlip, DownslopeSlide, YawDrift, MaterialSlip, TurnSlip, OdometryScale, Custom };
enum class Target { Along, Lateral, Yaw, TurnFraction };

// Custom-formula variables, in slot order.
enum Var {
    kTilt, kSlopeAlong, kSlopeAcross, kDownslopeDir,
    kTiltRad, kSlopeAlongRad, kSlopeAcrossRad, kDownslopeDirRad,
    kCurvature, kSpeed, kDistance, kTotalDistance, kDirection, kIsArc, kIsTurn, kTurnStep,
    kX, kY, kHeading, kRoll, kPitch, kMaterial, kVarCount
};
const std::array<const char*, kVarCount> kVarNames = {
    "tilt", "slope_along", "slope_across", "downslope_dir",
    "tilt_rad", "slope_along_rad", "slope_across_rad", "downslope_dir_rad",
    "curvature", "speed", "distance", "total_distance", "direction", "is_arc", "is_turn", "turn_step",
    "x", "y", "heading", "roll", "pitch", "material"};

}  // namespace

const std::vector<EffectInfo>& effect_catalogue() {
    static const std::vector<EffectInfo> c = {
        {"wheel_slip",
         "longitudinal wheel slip: on a slope the wheels lose progress driving uphill and skid ahead downhill, "
         "by the slip table at the slope along each wheel's travel (paper eq 6-7: alpha, s_i)",
         {{"alpha", 0.29, 0.0, 1.0, "1", "weight of the slip table (paper's alpha)"},
          {"s_lf", 0.0, -1.0, 1.0, "1", "extra slip of the left-front wheel (paper's s_i; >0 drives further)", false},
          {"s_lm", 0.0, -1.0, 1.0, "1", "left-middle wheel", false},
          {"s_lr", 0.0, -1.0, 1.0, "1", "left-rear wheel", false},
          {"s_rf", 0.0, -1.0, 1.0, "1", "right-front wheel", false},
          {"s_rm", 0.0, -1.0, 1.0, "1", "right-middle wheel", false},
          {"s_rr", 0.0, -1.0, 1.0, "1", "right-rear wheel", false}}},
        {"downslope_slide",
         "gravity sliding: the rover slides along the local down-slope direction by beta times the slip table at "
         "the tilt, per metre of wheel travel (paper eq 7-8: beta, delta)",
         {{"beta", 0.71, 0.0, 1.0, "1", "weight of the slip table for sliding (paper's beta)"}}},
        {"yaw_drift",
         "heading drift on a side slope: the downhill wheels sink and slip more, turning the rover",
         {{"k", 0.05, -10.0, 10.0, "deg/m/deg",
           "heading change per metre driven per degree of side slope; > 0 turns the nose towards down-slope"}}},
        {"material_slip",
         "surface-dependent progress loss: loose sand loses more than bedrock (materials GeoJSON)",
         {}},
        {"turn_slip",
         "turns in place scrub and slip: the rover turns less (or more) than commanded",
         {{"fraction", 0.05, -1.0, 1.0, "1", "fraction of the commanded turn not achieved (> 0 under-rotates)"},
          {"per_deg", 0.0, -0.05, 0.05, "1/deg", "additional fraction per degree of tilt", false}}},
        {"odometry_scale",
         "distance actually covered per commanded wheel distance (effective wheel radius, wheel sinkage)",
         {{"scale", 1.0, 0.0, 2.0, "1", "covered / commanded (0.97 = 3 % short)", true, 1.0}}},
        {"custom", "a user formula over the step's variables for one target (see docs/effects.md)", {}},
    };
    return c;
}

std::string catalogue_names() {
    std::string s;
    for (const EffectInfo& e : effect_catalogue()) s += (s.empty() ? "" : ", ") + std::string(e.name);
    return s;
}

const std::vector<std::string>& custom_targets() {
    static const std::vector<std::string> t = {"along_rate", "lateral_rate", "yaw_rate", "turn_fraction"};
    return t;
}

const std::vector<std::string>& custom_variables() {
    static const std::vector<std::string> v = [] {
        std::vector<std::string> out(kVarNames.begin(), kVarNames.end());
        out.push_back("mat_<material name>");
        return out;
    }();
    return v;
}

struct EffectsModel::Compiled {
    Kind kind = Kind::WheelSlip;
    size_t p0 = 0;  // first parameter in the flat array
    size_t np = 0;
    SlipTable table;
    // material_slip: the material each parameter names; after bind(), the
    // parameter slot of each bound material (-1: no loss).
    std::vector<std::string> materials;
    std::vector<int> slot_of_material;
    // custom
    Target target = Target::Along;
    std::unique_ptr<mu::Parser> parser;
    std::array<double, kVarCount> vars{};
    std::vector<std::string> mat_var_names;   // material names of the mat_* variables used
    std::vector<double> mat_vars;             // their values (1 inside, 0 outside); addresses fixed after build
    std::vector<int> mat_var_material;        // after bind(): index in material_names_, or -2
    bool uses_material = false;               // `material` or a mat_* variable appears
};

namespace {

// What every effect may want to know about the step, computed once.
struct StepGeometry {
    double yaw = 0.0;
    Vec3 n{0, 0, 1};         // normal of the contact plane (see contact_plane_normal), site frame
    double tilt = 0.0;       // rad
    Vec2 down_site{0, 0};    // unit horizontal down-slope direction (zero when level)
    double slope_along = 0.0;   // rad, rise along the direction of travel
    double slope_across = 0.0;  // rad, rise towards the rover's left
    double downslope_dir = 0.0; // rad, down-slope direction relative to the heading, CCW
    double wheel_dist = 0.0;    // m of wheel travel this step (ARC |ds|; TURN |da| * mean wheel radius)
    double dir = 1.0;           // +1 forward, -1 backward
    bool is_arc = true;
    int material = -1;          // bound: index in material_names_; unbound: -1
    const std::string* material_name = nullptr;
};

double mean_wheel_radius(const RoverModel& rover) {
    double r = 0;
    for (const WheelMount& w : rover.wheels) r += w.centre_rover_m.head<2>().norm();
    return r / kWheels;
}

// The plane the rover stands on (the seed paper's P in eq 8: "a local patch
// of the terrain where the vehicle is treated as a point mass"): the
// least-squares plane z = a + gx x + gy y through the contact points of the
// wheels on the ground. Averaging the per-wheel contact directions instead
// would weigh each wheel's own bump or rock edge (a closest point on a
// triangle edge points anywhere round the wheel) and, on rough ground, give
// a tilt that is neither the ground's nor the rover's. Falls back to the
// mean contact direction with fewer than three contacts (or collinear ones),
// and to the chassis z axis with none.
Vec3 contact_plane_normal(const SettleResult* contacts, const RoverState& s) {
    if (!contacts) return R_site_rover(s).col(2);
    Vec3 mean_p(0, 0, 0), mean_n(0, 0, 0);
    int k = 0;
    for (const WheelContact& w : contacts->wheels)
        if (w.in_contact && w.has_surface) {
            mean_p += w.point_m;
            mean_n += w.normal;
            ++k;
        }
    if (k == 0) return R_site_rover(s).col(2);
    mean_p /= k;
    if (k >= 3) {
        Eigen::Matrix2d A = Eigen::Matrix2d::Zero();
        Eigen::Vector2d b = Eigen::Vector2d::Zero();
        for (const WheelContact& w : contacts->wheels)
            if (w.in_contact && w.has_surface) {
                const Vec3 d = w.point_m - mean_p;
                A(0, 0) += d.x() * d.x();
                A(0, 1) += d.x() * d.y();
                A(1, 1) += d.y() * d.y();
                b += Eigen::Vector2d(d.x() * d.z(), d.y() * d.z());
            }
        A(1, 0) = A(0, 1);
        const double det = A.determinant(), tr = A.trace();
        if (det > 1e-6 * tr * tr) {  // the contacts span an area, not a line
            const Eigen::Vector2d gr = A.inverse() * b;
            return Vec3(-gr.x(), -gr.y(), 1.0).normalized();
        }
    }
    return mean_n.normalized();
}

StepGeometry geometry(const StepContext& ctx) {
    StepGeometry g;
    const RoverState& s = *ctx.state;
    g.yaw = s.pose.yaw_rad;
    g.is_arc = ctx.command == nullptr || ctx.command->kind == Command::Kind::Arc;
    g.dir = ctx.wheel_step_m < 0 ? -1.0 : 1.0;
    g.wheel_dist = g.is_arc ? std::abs(ctx.wheel_step_m) : std::abs(ctx.turn_step_rad) * mean_wheel_radius(*ctx.rover);
    g.n = contact_plane_normal(ctx.contacts, s);
    g.tilt = std::acos(std::clamp(g.n.z(), -1.0, 1.0));
    const double c = std::cos(g.yaw), sn = std::sin(g.yaw);
    const Vec2 h(g.n.x(), g.n.y());
    const double hn = h.norm();
    if (hn > 1e-12) {
        g.down_site = h / hn;
        g.downslope_dir = std::atan2(-sn * g.down_site.x() + c * g.down_site.y(), c * g.down_site.x() + sn * g.down_site.y());
    }
    const double nz = std::max(g.n.z(), 1e-9);
    g.slope_along = g.dir * std::atan(-(g.n.x() * c + g.n.y() * sn) / nz);
    g.slope_across = std::atan(-(-g.n.x() * sn + g.n.y() * c) / nz);
    return g;
}

// A site-frame horizontal vector in the heading frame (along, left) of yaw.
Vec2 to_heading(const Vec2& v, double yaw) {
    const double c = std::cos(yaw), s = std::sin(yaw);
    return {c * v.x() + s * v.y(), -s * v.x() + c * v.y()};
}

// The formula variables of a step (all but `material`), in kVarNames order.
void fill_variables(const StepGeometry& g, const StepContext& ctx, double* v) {
    v[kTilt] = rad_to_deg(g.tilt);
    v[kSlopeAlong] = rad_to_deg(g.slope_along);
    v[kSlopeAcross] = rad_to_deg(g.slope_across);
    v[kDownslopeDir] = rad_to_deg(g.downslope_dir);
    v[kTiltRad] = g.tilt;
    v[kSlopeAlongRad] = g.slope_along;
    v[kSlopeAcrossRad] = g.slope_across;
    v[kDownslopeDirRad] = g.downslope_dir;
    v[kCurvature] = ctx.curvature_1pm;
    v[kSpeed] = ctx.speed_mps;
    v[kDistance] = ctx.command_distance_m;
    v[kTotalDistance] = ctx.total_distance_m;
    v[kDirection] = g.dir;
    v[kIsArc] = g.is_arc ? 1.0 : 0.0;
    v[kIsTurn] = g.is_arc ? 0.0 : 1.0;
    v[kTurnStep] = ctx.turn_step_rad;
    v[kX] = ctx.state->pose.x_m;
    v[kY] = ctx.state->pose.y_m;
    v[kHeading] = rad_to_deg(ctx.state->pose.yaw_rad);
    v[kRoll] = rad_to_deg(ctx.state->roll_rad);
    v[kPitch] = rad_to_deg(ctx.state->pitch_rad);
}

}  // namespace

static_assert(kStepVariables == kVarCount, "step_variables() covers every formula variable");

const std::vector<std::string>& step_variable_names() {
    static const std::vector<std::string> v(kVarNames.begin(), kVarNames.end());
    return v;
}

StepVariables step_variables(const StepContext& ctx) {
    assert(ctx.state && ctx.rover && "step_variables needs the step's state and rover");
    StepVariables v{};
    const StepGeometry g = geometry(ctx);
    fill_variables(g, ctx, v.data());
    const std::string* name =
        ctx.terrain ? &ctx.terrain->materials.name_at(Vec2(ctx.state->pose.x_m, ctx.state->pose.y_m)) : nullptr;
    v[kMaterial] = !name || *name == "default" ? 0.0 : -1.0;
    return v;
}

std::vector<std::string> formula_parameters(const std::string& formula, std::string* error) {
    std::vector<std::string> out;
    // Undefined names are collected by muparser's variable factory; each
    // gets a slot so the expression can be checked by evaluating it once.
    struct Collect {
        std::vector<std::string>* names;
        std::vector<std::unique_ptr<double>> slots;
    } collect{&out, {}};
    auto factory = [](const char* name, void* user) -> double* {
        auto* c = static_cast<Collect*>(user);
        c->names->push_back(name);
        c->slots.push_back(std::make_unique<double>(0.0));
        return c->slots.back().get();
    };
    try {
        mu::Parser p;
        std::array<double, kVarCount> vars{};
        for (int v = 0; v < kVarCount; ++v) p.DefineVar(kVarNames[v], &vars[v]);
        p.SetVarFactory(factory, &collect);
        p.SetExpr(formula);
        p.Eval();
        if (p.GetNumResults() != 1) {
            if (error) *error = "the formula must give one value, not a comma-separated list";
            return {};
        }
    } catch (const mu::Parser::exception_type& ex) {
        if (error) *error = ex.GetMsg() + " (at character " + std::to_string(ex.GetPos() + 1) + ")";
        return {};
    }
    std::vector<std::string> params;
    for (const std::string& n : out)
        if (n.rfind("mat_", 0) != 0 && std::find(params.begin(), params.end(), n) == params.end()) params.push_back(n);
    return params;
}

EffectsModel::~EffectsModel() = default;

std::unique_ptr<EffectsModel> EffectsModel::build(const ModelSpec& spec, std::vector<EffectsError>* errors) {
    std::vector<EffectsError> errs;
    auto m = std::unique_ptr<EffectsModel>(new EffectsModel());
    m->spec_ = spec;
    std::map<std::string, int> label_count;
    // First pass: parameters (so the flat array is final before formulas take addresses).
    struct Pending {
        const EffectSpec* spec;
        std::unique_ptr<Compiled> c;
    };
    std::vector<Pending> pending;
    for (size_t i = 0; i < spec.effects.size(); ++i) {
        const EffectSpec& e = spec.effects[i];
        auto err = [&](std::string field, std::string msg, int pos = -1) {
            errs.push_back({int(i), std::move(field), pos, std::move(msg)});
        };
        const EffectInfo* info = nullptr;
        for (const EffectInfo& ci : effect_catalogue())
            if (e.effect == ci.name) info = &ci;
        if (!info) {
            err("effect", "unknown effect '" + e.effect + "'; the catalogue is: " + catalogue_names());
            continue;
        }
        auto c = std::make_unique<Compiled>();
        const std::string& nm = e.effect;
        c->kind = nm == "wheel_slip" ? Kind::WheelSlip
                  : nm == "downslope_slide" ? Kind::DownslopeSlide
                  : nm == "yaw_drift" ? Kind::YawDrift
                  : nm == "material_slip" ? Kind::MaterialSlip
                  : nm == "turn_slip" ? Kind::TurnSlip
                  : nm == "odometry_scale" ? Kind::OdometryScale
                                           : Kind::Custom;
        std::string label = !e.name.empty() ? e.name : e.effect;
        if (int n = ++label_count[label]; n > 1) label.append("#").append(std::to_string(n));
        c->p0 = m->params_.size();
        for (const auto& [k, v] : e.params)
            if (!std::isfinite(v)) err("params/" + k, "parameter '" + k + "' must be a finite number");
        if (c->kind == Kind::MaterialSlip) {
            for (const auto& [k, v] : e.params) {
                if (v > 1.0 || v < -1.0)
                    err("params/" + k, "progress lost on '" + k + "' must be within [-1, 1] (1 = no progress)");
                c->materials.push_back(k);
                m->params_.push_back(v);
                m->param_names_.push_back(label + "." + k);
            }
            if (e.params.empty())
                err("params", "material_slip needs at least one material, e.g. \"params\": {\"sand\": 0.2}");
        } else if (c->kind == Kind::Custom) {
            for (const auto& [k, v] : e.params) {
                if (std::find(kVarNames.begin(), kVarNames.end(), k) != kVarNames.end() || k.rfind("mat_", 0) == 0)
                    err("params/" + k, "parameter '" + k + "' has the name of a formula variable; rename it");
                m->params_.push_back(v);
                m->param_names_.push_back(label + "." + k);
            }
        } else {
            for (const auto& [k, v] : e.params) {
                bool known = false;
                for (const ParamInfo& p : info->params) known |= k == p.name;
                if (!known) {
                    std::string names;
                    for (const ParamInfo& p : info->params) names += (names.empty() ? "" : ", ") + std::string(p.name);
                    err("params/" + k, "unknown parameter '" + k + "' for " + e.effect + "; its parameters are: " + names);
                }
            }
            for (const ParamInfo& p : info->params) {
                double v = p.default_value;
                for (const auto& [k, val] : e.params)
                    if (k == p.name) v = val;
                if (std::isfinite(v) && (v < p.min_value || v > p.max_value))
                    err(std::string("params/") + p.name, std::string("parameter '") + p.name + "' = " +
                                                             std::to_string(v) + " is outside [" +
                                                             std::to_string(p.min_value) + ", " +
                                                             std::to_string(p.max_value) + "]");
                m->params_.push_back(v);
                m->param_names_.push_back(label + "." + p.name);
            }
        }
        c->np = m->params_.size() - c->p0;
        for (const std::string& f : e.fixed) {
            bool known = false;
            for (size_t k = c->p0; k < m->params_.size(); ++k) known |= m->param_names_[k] == label + "." + f;
            if (!known) err("fixed", "\"fixed\" names '" + f + "', which is not a parameter of this effect");
        }
        if (e.has_table) {
            if (c->kind != Kind::WheelSlip && c->kind != Kind::DownslopeSlide)
                err("table", "only wheel_slip and downslope_slide take a slip table");
            const SlipTable& t = e.table;
            bool ok = t.tilt_deg.size() >= 1 && t.tilt_deg.size() == t.slip.size();
            for (size_t k = 0; ok && k < t.tilt_deg.size(); ++k)
                ok = std::isfinite(t.tilt_deg[k]) && std::isfinite(t.slip[k]) && t.tilt_deg[k] >= 0 &&
                     t.tilt_deg[k] <= 90 && t.slip[k] >= -1 && t.slip[k] <= 1 &&
                     (k == 0 || t.tilt_deg[k] > t.tilt_deg[k - 1]);
            if (!ok)
                err("table", "a slip table needs equally long tilt_deg and slip lists, tilt_deg ascending within "
                             "0..90 degrees, slip within -1..1");
            c->table = t;
        } else {
            c->table = SlipTable::paper_default();
        }
        if (c->kind == Kind::Custom) {
            const auto& ts = custom_targets();
            auto it = std::find(ts.begin(), ts.end(), e.target);
            if (it == ts.end())
                err("target", "unknown target '" + e.target + "'; targets are: along_rate, lateral_rate, yaw_rate, "
                              "turn_fraction");
            else
                c->target = Target(it - ts.begin());
            if (e.formula.empty()) err("formula", "a custom effect needs a formula");
        } else if (!e.formula.empty() || !e.target.empty()) {
            err(e.formula.empty() ? "target" : "formula", "only custom effects take a target and a formula");
        }
        pending.push_back({&e, std::move(c)});
    }
    // Second pass: compile formulas against the final parameter array.
    for (size_t pi = 0; pi < pending.size(); ++pi) {
        Compiled& c = *pending[pi].c;
        const EffectSpec& e = *pending[pi].spec;
        const int idx = int(pending[pi].spec - spec.effects.data());
        if (c.kind != Kind::Custom || e.formula.empty()) continue;
        c.parser = std::make_unique<mu::Parser>();
        mu::Parser& p = *c.parser;
        try {
            for (int v = 0; v < kVarCount; ++v) p.DefineVar(kVarNames[v], &c.vars[v]);
            for (size_t k = 0; k < e.params.size(); ++k)
                if (std::find(kVarNames.begin(), kVarNames.end(), e.params[k].first) == kVarNames.end())
                    p.DefineVar(e.params[k].first, &m->params_[c.p0 + k]);
            p.SetExpr(e.formula);
            // Undefined names: material indicators are created, anything else is an error.
            const mu::varmap_type used = p.GetUsedVar();
            std::vector<std::string> mats;
            const size_t errors_before = errs.size();
            for (const auto& [name, ptr] : used) {
                (void)ptr;
                if (name == "material") c.uses_material = true;
                bool defined = std::find(kVarNames.begin(), kVarNames.end(), name) != kVarNames.end();
                for (const auto& kv : e.params) defined |= kv.first == name;
                if (defined) continue;
                if (name.rfind("mat_", 0) == 0 && name.size() > 4) {
                    mats.push_back(name);
                    c.uses_material = true;
                } else {
                    std::string params;
                    for (const auto& kv : e.params) params += (params.empty() ? "" : ", ") + kv.first;
                    errs.push_back({idx, "formula", int(e.formula.find(name)),
                                    "unknown name '" + name + "' in the formula: it is neither a variable (" +
                                        "see docs/effects.md: tilt, slope_along, slope_across, downslope_dir, "
                                        "curvature, speed, distance, is_arc, is_turn, material, mat_<name>, ...) "
                                        "nor a parameter of this effect (" +
                                        (params.empty() ? std::string("none; add it to \"params\"") : params) + ")"});
                }
            }
            c.mat_vars.assign(mats.size(), 0.0);
            for (size_t k = 0; k < mats.size(); ++k) {
                c.mat_var_names.push_back(mats[k].substr(4));
                p.DefineVar(mats[k], &c.mat_vars[k]);
            }
            c.mat_var_material.assign(mats.size(), -2);
            if (errs.size() > errors_before) continue;  // muparser would repeat the unknown name
            c.vars[kDirection] = 1.0;
            c.vars[kIsArc] = 1.0;
            p.Eval();
            if (p.GetNumResults() != 1)
                errs.push_back({idx, "formula", -1, "the formula must give one value, not a comma-separated list"});
        } catch (const mu::Parser::exception_type& ex) {
            errs.push_back({idx, "formula", ex.GetPos(), ex.GetMsg()});
        }
    }
    if (!errs.empty()) {
        if (errors) *errors = std::move(errs);
        return nullptr;
    }
    for (Pending& pd : pending) {
        Compiled* c = pd.c.get();
        const bool scale = c->kind == Kind::WheelSlip || c->kind == Kind::MaterialSlip ||
                           c->kind == Kind::TurnSlip || c->kind == Kind::OdometryScale ||
                           (c->kind == Kind::Custom && c->target == Target::TurnFraction);
        (scale ? m->scale_stage_ : m->add_stage_).push_back(c);
        m->needs_geometry_ |= c->kind != Kind::OdometryScale;
        m->effects_.push_back(std::move(pd.c));
    }
    // The documented order of the scale stage, whatever the file's order:
    // some terms (wheel_slip during a TURN) depend on what came before.
    auto rank = [](const Compiled* c) {
        switch (c->kind) {
            case Kind::OdometryScale: return 0;
            case Kind::MaterialSlip: return 1;
            case Kind::WheelSlip: return 2;
            case Kind::TurnSlip: return 3;
            default: return 4;  // custom turn_fraction
        }
    };
    std::stable_sort(m->scale_stage_.begin(), m->scale_stage_.end(),
                     [&](const Compiled* a, const Compiled* b) { return rank(a) < rank(b); });
    return m;
}

void EffectsModel::set_params(std::span<const double> values) {
    assert(values.size() == params_.size() && "set_params: one value per parameter_names() entry");
    std::copy(values.begin(), values.end(), params_.begin());
}

void EffectsModel::set_param(size_t index, double value) {
    assert(index < params_.size() && "set_param: index out of range");
    params_[index] = value;
}

int EffectsModel::param_index(const std::string& name) const {
    for (size_t i = 0; i < param_names_.size(); ++i)
        if (param_names_[i] == name) return int(i);
    return -1;
}

void EffectsModel::bind(const MaterialMap& materials) {
    bound_ = &materials;
    material_names_ = {"default"};
    zone_to_material_.clear();
    for (const Zone& z : materials.zones) {
        auto it = std::find(material_names_.begin(), material_names_.end(), z.name);
        zone_to_material_.push_back(int(it - material_names_.begin()));
        if (it == material_names_.end()) material_names_.push_back(z.name);
    }
    for (auto& c : effects_) {
        c->slot_of_material.assign(material_names_.size(), -1);
        for (size_t k = 0; k < c->materials.size(); ++k) {
            auto it = std::find(material_names_.begin(), material_names_.end(), c->materials[k]);
            if (it != material_names_.end()) c->slot_of_material[it - material_names_.begin()] = int(c->p0 + k);
        }
        for (size_t k = 0; k < c->mat_var_names.size(); ++k) {
            auto it = std::find(material_names_.begin(), material_names_.end(), c->mat_var_names[k]);
            c->mat_var_material[k] = it == material_names_.end() ? -2 : int(it - material_names_.begin());
        }
    }
}

ModelSpec EffectsModel::spec() const {
    ModelSpec s = spec_;
    for (size_t i = 0; i < effects_.size(); ++i) {
        const Compiled& c = *effects_[i];
        EffectSpec& e = s.effects[i];
        if (c.kind == Kind::MaterialSlip || c.kind == Kind::Custom) {
            for (size_t k = 0; k < e.params.size(); ++k) e.params[k].second = params_[c.p0 + k];
        } else {
            // Primary parameters, and secondary ones the file named (a
            // per-wheel slip left at its default stays out of the file).
            const ParamList given = std::move(e.params);
            e.params.clear();
            const EffectInfo& info = effect_catalogue()[size_t(c.kind)];
            for (size_t k = 0; k < c.np; ++k) {
                bool named = info.params[k].primary;
                for (const auto& kv : given) named |= kv.first == info.params[k].name;
                if (named) e.params.push_back({info.params[k].name, params_[c.p0 + k]});
            }
        }
    }
    return s;
}

std::vector<std::string> EffectsModel::labels() const {
    std::vector<std::string> out;
    for (const EffectSpec& e : spec_.effects) out.push_back(e.name.empty() ? e.effect : e.name);
    return out;
}

void EffectsModel::apply(const StepContext& ctx, StepMotion& m) const {
    if (effects_.empty()) return;
    StepGeometry g;
    if (needs_geometry_) g = geometry(ctx);
    else {
        g.is_arc = ctx.command == nullptr || ctx.command->kind == Command::Kind::Arc;
        g.dir = ctx.wheel_step_m < 0 ? -1.0 : 1.0;
    }
    // Material under the rover reference point, once per step.
    bool material_known = false;
    auto material = [&]() {
        if (!material_known && ctx.terrain) {
            material_known = true;
            const Vec2 p(ctx.state->pose.x_m, ctx.state->pose.y_m);
            if (bound_ == &ctx.terrain->materials) {
                const int z = bound_->material_at(p);
                g.material = z < 0 ? 0 : zone_to_material_[size_t(z)];
                g.material_name = &material_names_[size_t(g.material)];
            } else {
                g.material_name = &ctx.terrain->materials.name_at(p);
            }
        }
        return g.material_name;
    };
    auto param = [&](const Compiled& c, size_t k) { return params_[c.p0 + k]; };
    auto eval_custom = [&](const Compiled& c) {
        Compiled& cc = const_cast<Compiled&>(c);  // variable slots only (see the header on threads)
        auto& v = cc.vars;
        fill_variables(g, ctx, v.data());
        if (cc.uses_material) {
            // `material`: index in the bound material list (0 = default); -1 when unbound and not default.
            const std::string* name = material();
            if (bound_ && bound_ == &ctx.terrain->materials) {
                v[kMaterial] = g.material;
                for (size_t k = 0; k < cc.mat_vars.size(); ++k)
                    cc.mat_vars[k] = cc.mat_var_material[k] == g.material ? 1.0 : 0.0;
            } else {
                v[kMaterial] = name && *name == "default" ? 0.0 : -1.0;
                for (size_t k = 0; k < cc.mat_vars.size(); ++k)
                    cc.mat_vars[k] = name && *name == cc.mat_var_names[k] ? 1.0 : 0.0;
            }
        }
        return c.parser->Eval();
    };

    // Stage 1: what the wheels achieve (scale factors).
    for (const Compiled* cp : scale_stage_) {
        const Compiled& c = *cp;
        switch (c.kind) {
        case Kind::OdometryScale:
            if (g.is_arc) {
                const double k = param(c, 0);
                m.along_m *= k;
                m.left_m *= k;
                m.dyaw_rad *= k;
            }
            break;
        case Kind::MaterialSlip:
            if (g.is_arc) {
                double loss = 0.0;
                const std::string* name = material();
                if (bound_ && bound_ == &ctx.terrain->materials) {
                    const int slot = c.slot_of_material[size_t(g.material)];
                    if (slot >= 0) loss = params_[size_t(slot)];
                } else if (name) {
                    for (size_t k = 0; k < c.materials.size(); ++k)
                        if (c.materials[k] == *name) loss = param(c, k);
                }
                m.along_m *= 1.0 - loss;
                m.left_m *= 1.0 - loss;
                m.dyaw_rad *= 1.0 - loss;
            }
            break;
        case Kind::TurnSlip:
            if (!g.is_arc) m.dyaw_rad *= 1.0 - (param(c, 0) + param(c, 1) * rad_to_deg(g.tilt));
            break;
        case Kind::Custom:  // turn_fraction
            if (!g.is_arc) m.dyaw_rad *= 1.0 + eval_custom(c);
            break;
        case Kind::WheelSlip: {
            if (!ctx.contacts || !ctx.rover) break;
            const double alpha = param(c, 0);
            const double s0 = c.table.at(0.0);
            const double cy = std::cos(g.yaw), sy = std::sin(g.yaw);
            // Normal equations of the planar rigid fit of the wheels' extra displacement.
            Mat3 A = Mat3::Zero();
            Vec3 b = Vec3::Zero();
            int n = 0;
            for (int w = 0; w < kWheels; ++w) {
                const WheelContact& wc = ctx.contacts->wheels[w];
                if (!wc.in_contact) continue;
                const Vec3& r3 = ctx.rover->wheels[w].centre_rover_m;
                const double x = r3.x(), y = r3.y();
                const Vec2 d(m.along_m - m.dyaw_rad * y, m.left_m + m.dyaw_rad * x);  // nominal, heading frame
                const double len = d.norm();
                double f = 1.0 + param(c, 1 + w);
                if (len > 1e-15) {
                    // The contact plane's slope along this wheel's own
                    // direction of travel (the paper's slip tables are
                    // measured against the vehicle's tilt). Not the patch
                    // under each wheel: where the ground twists under the
                    // rover, left and right patches differ by degrees and
                    // the unequal slip steered it, 55 cm RMS off a truth of
                    // the same alpha on the Gale DEM, worse than no slip.
                    const Vec3& pn = g.n;
                    const Vec2 t_site(cy * d.x() - sy * d.y(), sy * d.x() + cy * d.y());
                    const double up = -(pn.x() * t_site.x() + pn.y() * t_site.y()) / len;
                    const double theta = rad_to_deg(std::atan2(up, std::max(pn.z(), 1e-9)));
                    const double sigma = s0 + (theta >= 0 ? 1.0 : -1.0) * (c.table.at(std::abs(theta)) - s0);
                    f *= 1.0 - alpha * sigma;
                }
                const Vec2 e = (f - 1.0) * d;
                A(0, 0) += 1;
                A(1, 1) += 1;
                A(0, 2) -= y;
                A(1, 2) += x;
                A(2, 2) += x * x + y * y;
                b += Vec3(e.x(), e.y(), -y * e.x() + x * e.y());
                ++n;
            }
            if (n < 2 || b.isZero(0.0)) break;
            A(2, 0) = A(0, 2);
            A(2, 1) = A(1, 2);
            const Vec3 delta = A.ldlt().solve(b);
            m.along_m += delta.x();
            m.left_m += delta.y();
            m.dyaw_rad += delta.z();
            break;
        }
        default:
            break;
        }
    }
    if (add_stage_.empty()) return;
    // Stage 2: what is added on top. Displacements are expressed in the
    // mid-step heading frame, which is how the rehearsal applies them.
    const double yaw_mid = g.yaw + 0.5 * m.dyaw_rad;
    for (const Compiled* cp : add_stage_) {
        const Compiled& c = *cp;
        switch (c.kind) {
        case Kind::DownslopeSlide: {
            if (g.down_site.isZero(0.0) || g.wheel_dist == 0.0) break;
            const double slide_m = param(c, 0) * c.table.at(rad_to_deg(g.tilt)) * g.wheel_dist;
            const Vec2 d = to_heading(g.down_site, yaw_mid) * (slide_m * std::cos(g.tilt));
            m.along_m += d.x();
            m.left_m += d.y();
            break;
        }
        case Kind::YawDrift:
            // The leading end swings downhill: driving backwards that turns the nose uphill.
            if (g.is_arc) m.dyaw_rad += deg_to_rad(param(c, 0) * -rad_to_deg(g.slope_across)) * g.wheel_dist * g.dir;
            break;
        case Kind::Custom: {
            if (!g.is_arc) break;
            const double f = eval_custom(c);
            if (c.target == Target::Along) m.along_m += f * ctx.wheel_step_m;
            else if (c.target == Target::Lateral) m.left_m += f * g.wheel_dist;
            else if (c.target == Target::Yaw) m.dyaw_rad += f * g.wheel_dist;
            break;
        }
        default:
            break;
        }
    }
}

}  // namespace traverse
