#include "assets/rules_io.hpp"

#include "assets/scenario_io.hpp"

#include <cmath>
#include <limits>

namespace traverse {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Reads one rules file, collecting every problem.
class RulesReader {
public:
    RulesReader(const std::string& file, std::vector<Diagnostic>& errors) : r_(file, errors) {}

    // Unknown keys are errors, with the nearest known key.
    void known_keys(const Json& obj, const std::string& path, std::initializer_list<const char*> known) {
        if (!obj.is_object()) return;
        for (auto it = obj.begin(); it != obj.end(); ++it) {
            const std::string& key = it.key();
            bool ok = false;
            for (const char* k : known) ok = ok || key == k;
            if (ok) continue;
            std::string best, list;
            size_t best_d = 4;
            for (const char* k : known) {
                list += (list.empty() ? "" : ", ") + std::string(k);
                const size_t d = edit_distance(key, k);
                if (d < best_d) {
                    best_d = d;
                    best = k;
                }
            }
            r_.error(path + "/" + key, "unknown key \"" + key + "\"" +
                                           (best.empty() ? "" : "; did you mean \"" + best + "\"?") +
                                           " (expected " + list + ")");
        }
    }

    // An object member (or null when absent / not an object, which is an error).
    const Json* object(const Json& obj, const std::string& path, const char* key) {
        const Json* v = r_.member(obj, path, key, false);
        if (!v) return nullptr;
        if (!v->is_object()) {
            r_.error(path + "/" + key, std::string("expected an object, found ") + v->type_name());
            return nullptr;
        }
        return v;
    }

    // A limit: finite and not negative (or, with allow_null, null = no limit).
    void limit(const Json& obj, const std::string& path, const char* key, double& dst, bool allow_null = false,
               double max = kInf) {
        const Json* v = r_.member(obj, path, key, false);
        if (!v) return;
        if (allow_null && v->is_null()) {
            dst = kInf;
            return;
        }
        auto d = r_.number(obj, path, key, false);
        if (!d) return;
        if (*d < 0) {
            r_.error(path + "/" + key, "must not be negative, found " + Json(*d).dump());
            return;
        }
        if (*d > max) {
            r_.error(path + "/" + key, "must be at most " + Json(max).dump() + ", found " + Json(*d).dump());
            return;
        }
        dst = *d;
    }

    void flag(const Json& obj, const std::string& path, const char* key, bool& dst) {
        const Json* v = r_.member(obj, path, key, false);
        if (!v) return;
        if (!v->is_boolean()) {
            r_.error(path + "/" + key, std::string("expected true or false, found ") + v->type_name());
            return;
        }
        dst = v->get<bool>();
    }

    ZoneReference reference(const Json& obj, const std::string& path, ZoneReference dflt) {
        auto s = r_.string(obj, path, "reference", false);
        if (!s) return dflt;
        if (*s == "centre" || *s == "center") return ZoneReference::Centre;
        if (*s == "footprint") return ZoneReference::Footprint;
        r_.error(path + "/reference", "expected \"centre\" (the rover reference point) or \"footprint\", found \"" +
                                          *s + "\"");
        return dflt;
    }

    JsonReader r_;
};

const char* reference_name(ZoneReference r) { return r == ZoneReference::Centre ? "centre" : "footprint"; }

Json limit_json(double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); }

}  // namespace

RulesFile default_rules_file(const RoverModel& rover) {
    RulesFile f;
    f.check = default_rules(rover);
    return f;
}

Loaded<RulesFile> rules_from_json(const Json& j, const std::string& file, const RoverModel& rover) {
    Loaded<RulesFile> out;
    RulesReader rr(file, out.errors);
    JsonReader& r = rr.r_;
    if (!j.is_object()) {
        r.error("", "a rules file must be a JSON object, e.g. {\"tilt\": {\"max_deg\": 25}}");
        return out;
    }
    RulesFile f = default_rules_file(rover);
    f.file = file;
    CheckRules& c = f.check;
    rr.known_keys(j, "", {"name", "description", "keepout", "keepin", "tilt", "stability", "joint_limit", "lift_off",
                          "settle", "clearance", "goal", "commands", "dispersion"});
    if (const Json* k = rr.object(j, "", "keepout")) {
        rr.known_keys(*k, "/keepout", {"enabled", "reference", "margin_m", "zones"});
        rr.flag(*k, "/keepout", "enabled", c.keepout);
        c.keepout_reference = rr.reference(*k, "/keepout", c.keepout_reference);
        rr.limit(*k, "/keepout", "margin_m", c.keepout_margin_m, false, 1000.0);
        if (const Json* zones = rr.object(*k, "/keepout", "zones")) {
            for (auto it = zones->begin(); it != zones->end(); ++it) {
                const std::string zp = "/keepout/zones/" + it.key();
                if (!it->is_object()) {
                    r.error(zp, "expected {\"margin_m\": ...} for this zone");
                    continue;
                }
                rr.known_keys(*it, zp, {"margin_m"});
                ZoneMargin m{it.key(), c.keepout_margin_m};
                if (!it->contains("margin_m")) r.error(zp + "/margin_m", "missing required field \"margin_m\"");
                rr.limit(*it, zp, "margin_m", m.margin_m, false, 1000.0);
                c.zone_margins.push_back(m);
            }
        }
    }
    if (const Json* k = rr.object(j, "", "keepin")) {
        rr.known_keys(*k, "/keepin", {"enabled", "reference", "margin_m"});
        rr.flag(*k, "/keepin", "enabled", c.keepin);
        c.keepin_reference = rr.reference(*k, "/keepin", c.keepin_reference);
        rr.limit(*k, "/keepin", "margin_m", c.keepin_margin_m, false, 1000.0);
    }
    if (const Json* k = rr.object(j, "", "tilt")) {
        rr.known_keys(*k, "/tilt", {"enabled", "max_deg"});
        rr.flag(*k, "/tilt", "enabled", c.tilt);
        rr.limit(*k, "/tilt", "max_deg", c.max_tilt_deg, false, 90.0);
    }
    if (const Json* k = rr.object(j, "", "stability")) {
        rr.known_keys(*k, "/stability", {"enabled"});
        rr.flag(*k, "/stability", "enabled", c.stability);
    }
    if (const Json* k = rr.object(j, "", "joint_limit")) {
        rr.known_keys(*k, "/joint_limit", {"enabled", "max_distance_m"});
        rr.flag(*k, "/joint_limit", "enabled", c.joint_limit);
        rr.limit(*k, "/joint_limit", "max_distance_m", c.joint_limit_max_m);
    }
    if (const Json* k = rr.object(j, "", "lift_off")) {
        rr.known_keys(*k, "/lift_off", {"enabled", "max_distance_m"});
        rr.flag(*k, "/lift_off", "enabled", c.lift_off);
        rr.limit(*k, "/lift_off", "max_distance_m", c.lift_off_max_m);
    }
    if (const Json* k = rr.object(j, "", "settle")) {
        rr.known_keys(*k, "/settle", {"enabled"});
        rr.flag(*k, "/settle", "enabled", c.settle);
    }
    if (const Json* k = rr.object(j, "", "clearance")) {
        rr.known_keys(*k, "/clearance", {"enabled", "min_m"});
        rr.flag(*k, "/clearance", "enabled", c.clearance);
        rr.limit(*k, "/clearance", "min_m", c.min_clearance_m, false, 100.0);
    }
    if (const Json* k = rr.object(j, "", "goal")) {
        rr.known_keys(*k, "/goal", {"enabled"});
        rr.flag(*k, "/goal", "enabled", c.goal);
    }
    if (const Json* k = rr.object(j, "", "commands")) {
        CommandLimits& l = f.commands;
        rr.known_keys(*k, "/commands",
                      {"max_arc_m", "min_radius_m", "max_turn_deg", "max_total_distance_m", "max_drive_time_s"});
        rr.limit(*k, "/commands", "max_arc_m", l.max_arc_m, true);
        rr.limit(*k, "/commands", "min_radius_m", l.min_radius_m);
        rr.limit(*k, "/commands", "max_turn_deg", l.max_turn_deg, true);
        rr.limit(*k, "/commands", "max_total_distance_m", l.max_total_distance_m, true);
        rr.limit(*k, "/commands", "max_drive_time_s", l.max_drive_time_s, true);
    }
    if (const Json* k = rr.object(j, "", "dispersion")) {
        DispersionRules& d = f.dispersion;
        d.given = true;
        rr.known_keys(*k, "/dispersion", {"seed", "max_probability", "params", "start", "use_model_std"});
        if (const Json* s = r.member(*k, "/dispersion", "seed", false)) {
            if (!s->is_number_unsigned() && !(s->is_number_integer() && s->get<int64_t>() >= 0))
                r.error("/dispersion/seed", "expected a whole number from 0 to 2^64-1");
            else
                d.seed = s->get<uint64_t>();
        }
        rr.limit(*k, "/dispersion", "max_probability", d.max_probability, false, 1.0);
        rr.flag(*k, "/dispersion", "use_model_std", d.use_model_std);
        if (const Json* s = rr.object(*k, "/dispersion", "start")) {
            rr.known_keys(*s, "/dispersion/start", {"x_std_m", "y_std_m", "yaw_std_deg"});
            rr.limit(*s, "/dispersion/start", "x_std_m", d.start_x_std_m, false, 1000.0);
            rr.limit(*s, "/dispersion/start", "y_std_m", d.start_y_std_m, false, 1000.0);
            rr.limit(*s, "/dispersion/start", "yaw_std_deg", d.start_yaw_std_deg, false, 180.0);
        }
        if (const Json* ps = rr.object(*k, "/dispersion", "params")) {
            for (auto it = ps->begin(); it != ps->end(); ++it) {
                const std::string pp = "/dispersion/params/" + it.key();
                if (!it->is_object()) {
                    r.error(pp, "expected {\"std\": ...} or {\"min\": ..., \"max\": ...}");
                    continue;
                }
                rr.known_keys(*it, pp, {"std", "min", "max"});
                ParamUncertainty u;
                u.name = it.key();
                u.where = pp;
                const bool has_std = it->contains("std"), has_min = it->contains("min"), has_max = it->contains("max");
                if (has_std && (has_min || has_max)) {
                    r.error(pp, "give either \"std\" (normal about the model's value) or \"min\" and \"max\" "
                                "(uniform), not both");
                    continue;
                }
                if (has_std) {
                    rr.limit(*it, pp, "std", u.std);
                } else if (has_min && has_max) {
                    u.range = true;
                    auto lo = r.number(*it, pp, "min", true), hi = r.number(*it, pp, "max", true);
                    if (lo && hi) {
                        if (*lo > *hi) r.error(pp, "min " + Json(*lo).dump() + " is above max " + Json(*hi).dump());
                        u.min = *lo;
                        u.max = *hi;
                    }
                } else {
                    r.error(pp, "expected {\"std\": ...} or both \"min\" and \"max\"");
                    continue;
                }
                d.params.push_back(u);
            }
        }
    }
    if (out.errors.empty()) out.value = std::move(f);
    return out;
}

Loaded<RulesFile> load_rules_text(const std::string& text, const std::string& file, const RoverModel& rover) {
    Loaded<Json> j = parse_json_text(text, file);
    if (!j.ok()) {
        Loaded<RulesFile> out;
        out.errors = j.errors;
        return out;
    }
    return rules_from_json(*j.value, file, rover);
}

Loaded<RulesFile> load_rules(const std::string& path, const RoverModel& rover) {
    Loaded<std::string> text = read_text_file(path, 4u << 20);
    if (!text.ok()) {
        Loaded<RulesFile> out;
        out.errors = text.errors;
        return out;
    }
    return load_rules_text(*text.value, path, rover);
}

Json rules_to_json(const RulesFile& f) {
    const CheckRules& c = f.check;
    Json zones = Json::object();
    for (const ZoneMargin& m : c.zone_margins) zones[m.zone] = {{"margin_m", m.margin_m}};
    Json j = {
        {"keepout", {{"enabled", c.keepout}, {"reference", reference_name(c.keepout_reference)},
                     {"margin_m", c.keepout_margin_m}, {"zones", zones}}},
        {"keepin", {{"enabled", c.keepin}, {"reference", reference_name(c.keepin_reference)},
                    {"margin_m", c.keepin_margin_m}}},
        {"tilt", {{"enabled", c.tilt}, {"max_deg", c.max_tilt_deg}}},
        {"stability", {{"enabled", c.stability}}},
        {"joint_limit", {{"enabled", c.joint_limit}, {"max_distance_m", c.joint_limit_max_m}}},
        {"lift_off", {{"enabled", c.lift_off}, {"max_distance_m", c.lift_off_max_m}}},
        {"settle", {{"enabled", c.settle}}},
        {"clearance", {{"enabled", c.clearance}, {"min_m", c.min_clearance_m}}},
        {"goal", {{"enabled", c.goal}}},
        {"commands", {{"max_arc_m", limit_json(f.commands.max_arc_m)},
                      {"min_radius_m", f.commands.min_radius_m},
                      {"max_turn_deg", limit_json(f.commands.max_turn_deg)},
                      {"max_total_distance_m", limit_json(f.commands.max_total_distance_m)},
                      {"max_drive_time_s", limit_json(f.commands.max_drive_time_s)}}},
    };
    const DispersionRules& d = f.dispersion;
    Json params = Json::object();
    for (const ParamUncertainty& u : d.params)
        params[u.name] = u.range ? Json{{"min", u.min}, {"max", u.max}} : Json{{"std", u.std}};
    j["dispersion"] = {{"max_probability", d.max_probability},
                       {"use_model_std", d.use_model_std},
                       {"params", params},
                       {"start", {{"x_std_m", d.start_x_std_m}, {"y_std_m", d.start_y_std_m},
                                  {"yaw_std_deg", d.start_yaw_std_deg}}}};
    if (d.seed) j["dispersion"]["seed"] = *d.seed;
    return j;
}

}  // namespace traverse
