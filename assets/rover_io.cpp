#include "assets/rover_io.hpp"

#include "assets/urdf_io.hpp"

#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>

namespace traverse {

// MER-class geometry. Sources (public):
//  - NASA/JPL MER fact sheet and mission pages: wheel diameter 26 cm (radius
//    0.13 m), top speed 5 cm/s, 174 kg, rover about 1.6 m long, 1.5 m tall.
//  - R. Lindemann, C. Voorhees, "Mars Exploration Rover Mobility Assembly
//    Design, Test and Performance", IEEE SMC 2005: rocker-bogie with a
//    differential through the body, front wheels on the rockers, middle and
//    rear wheels on the bogies, about 30 cm ground clearance; the rover is
//    designed statically stable to 45 degrees, operated to 30.
//  - The seed paper (Slip Validation and Prediction for MER, 2008): max
//    static-stable tilt 35 degrees, slip tables over 0-30 degrees.
// Lengths not published exactly (pivot heights, wheelbase split) are
// approximations read off the published drawings to about 2 cm.
RoverModel builtin_mer() {
    RoverModel m;
    m.name = "mer";
    m.wheel_radius_m = 0.13;
    m.wheel_width_m = 0.16;
    const double half_track = 0.53;  // wheel centre to the rover's centre line
    m.rocker_pivot_m = {Vec3(0.10, 0.45, 0.28), Vec3(0.10, -0.45, 0.28)};
    m.bogie_pivot_m = {Vec3(-0.30, half_track, 0.12), Vec3(-0.30, -half_track, 0.12)};
    m.wheels = {{
        {Side::Left, Link::Rocker, Vec3(0.66, half_track, 0.0)},
        {Side::Left, Link::Bogie, Vec3(0.0, half_track, 0.0)},
        {Side::Left, Link::Bogie, Vec3(-0.60, half_track, 0.0)},
        {Side::Right, Link::Rocker, Vec3(0.66, -half_track, 0.0)},
        {Side::Right, Link::Bogie, Vec3(0.0, -half_track, 0.0)},
        {Side::Right, Link::Bogie, Vec3(-0.60, -half_track, 0.0)},
    }};
    m.rocker_min_rad = deg_to_rad(-25.0);
    m.rocker_max_rad = deg_to_rad(25.0);
    m.bogie_min_rad = deg_to_rad(-40.0);
    m.bogie_max_rad = deg_to_rad(40.0);
    m.max_tilt_rad = deg_to_rad(30.0);
    m.drive_speed_mps = 0.0375;              // nominal commanded ARC speed (top speed 0.05)
    m.turn_rate_radps = deg_to_rad(2.1);     // turn in place
    m.chassis_centre_m = Vec3(0.0, 0.0, 0.30);
    m.chassis_size_m = Vec3(1.05, 0.75, 0.26);
    m.centre_of_mass_m = Vec3(0.02, 0.0, 0.28);
    return m;
}

namespace {

std::optional<Side> parse_side(const std::string& s) {
    if (s == "left") return Side::Left;
    if (s == "right") return Side::Right;
    return std::nullopt;
}

Json v3(const Vec3& v) { return Json::array({v.x(), v.y(), v.z()}); }

constexpr std::array<std::pair<const char*, VisualLink>, 6> kVisualLinks = {{
    {"chassis", VisualLink::Chassis},         {"rocker_left", VisualLink::RockerLeft},
    {"rocker_right", VisualLink::RockerRight}, {"bogie_left", VisualLink::BogieLeft},
    {"bogie_right", VisualLink::BogieRight},  {"wheel", VisualLink::Wheel},
}};

// "visuals": [{"link": "bogie_left", "mesh": "parts/bogie.glb", "translation_m": [x, y, z],
//              "rpy_deg": [roll, pitch, yaw], "scale": 1.0}, {"link": "wheel", "wheel": "lf", ...}]
// The transform places the mesh in the rover frame with the suspension at rest;
// each part then moves with its link.
void read_visuals(JsonReader& r, const Json& vis, const std::string& dir, RoverModel& m) {
    if (!vis.is_array()) {
        r.error("/visuals", "expected an array of {\"link\", \"mesh\", ...} parts");
        return;
    }
    for (size_t i = 0; i < vis.size(); ++i) {
        const Json& e = vis[i];
        const std::string path = "/visuals/" + std::to_string(i);
        RoverVisual v;
        auto link = r.string(e, path, "link", true);
        auto mesh = r.string(e, path, "mesh", true);
        if (!link || !mesh) continue;
        bool known = false;
        for (const auto& [name, l] : kVisualLinks)
            if (*link == name) {
                v.link = l;
                known = true;
            }
        if (!known) {
            r.error(path + "/link", "expected chassis, rocker_left, rocker_right, bogie_left, bogie_right or wheel");
            continue;
        }
        if (v.link == VisualLink::Wheel) {
            auto w = r.string(e, path, "wheel", true);
            if (!w) continue;
            for (int k = 0; k < kWheels; ++k)
                if (*w == kWheelNames[k]) v.wheel = k;
            if (v.wheel < 0) {
                r.error(path + "/wheel", "expected one of lf, lm, lr, rf, rm, rr");
                continue;
            }
        }
        v.mesh_path = resolve_path(dir, *mesh);
        const Vec3 t = r.vec3(e, path, "translation_m", false).value_or(Vec3::Zero());
        const Vec3 rpy = r.vec3(e, path, "rpy_deg", false).value_or(Vec3::Zero());
        const double scale = r.number(e, path, "scale", false).value_or(1.0);
        if (!(scale > 0.0)) {
            r.error(path + "/scale", "scale must be positive");
            continue;
        }
        Eigen::Affine3d T = Eigen::Translation3d(t) *
                            Eigen::AngleAxisd(deg_to_rad(rpy.z()), Vec3::UnitZ()) *
                            Eigen::AngleAxisd(deg_to_rad(rpy.y()), Vec3::UnitY()) *
                            Eigen::AngleAxisd(deg_to_rad(rpy.x()), Vec3::UnitX()) * Eigen::Scaling(scale);
        v.T_link_mesh = T.matrix();
        m.visuals.push_back(v);
    }
}

}  // namespace

Loaded<RoverModel> rover_from_json(const Json& j, const std::string& file) {
    Loaded<RoverModel> out;
    JsonReader r(file, out.errors);
    if (!j.is_object()) {
        r.error("", "a rover model must be a JSON object");
        return out;
    }
    RoverModel m = builtin_mer();  // documented defaults for what is optional
    m.visuals.clear();
    if (auto s = r.string(j, "", "name", false)) m.name = *s;
    if (auto v = r.number(j, "", "wheel_radius_m", true)) m.wheel_radius_m = *v;
    if (auto v = r.number(j, "", "wheel_width_m", false)) {
        if (*v > 0.0) m.wheel_width_m = *v;
        else r.error("/wheel_width_m", "the wheel width must be positive (metres), found " + Json(*v).dump());
    }
    if (auto v = r.vec3(j, "", "joint_axis", false)) {
        m.joint_axis = v->normalized();
        // A length other than 1 is read as its direction: said, since a typo
        // ([0, -2, 0] for [0, -1, 0]) would pass unseen otherwise.
        if (const double n = v->norm(); std::isfinite(n) && n > 0 && std::abs(n - 1.0) > 1e-6)
            out.warnings.push_back({file, 0, 0, "/joint_axis",
                                    "joint_axis has length " + std::to_string(n) +
                                        ", not 1: its direction is used (a unit vector along the joints' axis)"});
        // The rockers and bogies of a rocker-bogie turn about the lateral
        // axis; one along x or z makes the suspension a different machine
        // (an axis along x had the joints start at their limits and the
        // rover "blocked" by a 2 cm step).
        if (const double n = v->norm(); std::isfinite(n) && n > 0 && std::abs(v->y()) < std::cos(deg_to_rad(30.0)) * n) {
            char buf[96];
            std::snprintf(buf, sizeof buf, "[%g, %g, %g]", v->x(), v->y(), v->z());
            r.error("/joint_axis", std::string("joint_axis ") + buf +
                                       " is not lateral: the rocker and bogie joints of a rocker-bogie turn about the "
                                       "rover's y axis (x forward, y left, z up); give [0, -1, 0] or [0, 1, 0] (within "
                                       "30 degrees of it)");
        }
    }

    auto pair = [&](const char* key, std::array<Vec3, 2>& dst) {
        const Json* p = r.member(j, "", key, true);
        if (!p) return;
        const std::string path = std::string("/") + key;
        if (p->is_array()) {  // left side given, right mirrored
            if (auto v = r.vec3(j, "", key, true)) dst = {*v, Vec3(v->x(), -v->y(), v->z())};
        } else if (p->is_object()) {
            auto l = r.vec3(*p, path, "left", true);
            auto rr = r.vec3(*p, path, "right", false);
            if (l) dst = {*l, rr ? *rr : Vec3(l->x(), -l->y(), l->z())};
        } else {
            r.error(path, "expected [x, y, z] (left side, right mirrored) or {\"left\": [...], \"right\": [...]}");
        }
    };
    pair("rocker_pivot_m", m.rocker_pivot_m);
    pair("bogie_pivot_m", m.bogie_pivot_m);

    if (const Json* w = r.member(j, "", "wheels", true)) {
        if (!w->is_array() || w->size() != kWheels) {
            r.error("/wheels", "expected an array of six wheels (lf, lm, lr, rf, rm, rr)");
        } else {
            for (int i = 0; i < kWheels; ++i) {
                const Json& e = (*w)[i];
                const std::string path = "/wheels/" + std::to_string(i);
                auto name = r.string(e, path, "name", false);
                if (name && *name != kWheelNames[i])
                    r.error(path + "/name", std::string("wheel ") + std::to_string(i) + " must be \"" +
                                                kWheelNames[i] + "\" (order lf, lm, lr, rf, rm, rr)");
                WheelMount mount;
                mount.side = i < 3 ? Side::Left : Side::Right;
                if (auto s = r.string(e, path, "side", false)) {
                    auto side = parse_side(*s);
                    if (!side) r.error(path + "/side", "expected \"left\" or \"right\"");
                    else if (*side != mount.side) r.error(path + "/side", "side does not match the wheel order");
                }
                if (auto l = r.string(e, path, "link", true)) {
                    if (*l == "rocker") mount.link = Link::Rocker;
                    else if (*l == "bogie") mount.link = Link::Bogie;
                    else r.error(path + "/link", "expected \"rocker\" or \"bogie\"");
                }
                if (auto c = r.vec3(e, path, "centre_m", true)) mount.centre_rover_m = *c;
                if (e.is_object()) warn_unknown_keys(e, path, {"name", "side", "link", "centre_m"}, file, out.warnings);
                m.wheels[i] = mount;
            }
        }
    }
    if (const Json* lim = r.member(j, "", "limits_deg", false)) {
        for (const char* key : {"rocker", "bogie"}) {
            if (auto v = r.vec2(*lim, "/limits_deg", key, false)) {
                (std::string(key) == "rocker" ? m.rocker_min_rad : m.bogie_min_rad) = deg_to_rad(v->x());
                (std::string(key) == "rocker" ? m.rocker_max_rad : m.bogie_max_rad) = deg_to_rad(v->y());
            }
        }
        if (lim->is_object()) warn_unknown_keys(*lim, "/limits_deg", {"rocker", "bogie"}, file, out.warnings);
    }
    if (auto v = r.number(j, "", "max_tilt_deg", false)) m.max_tilt_rad = deg_to_rad(*v);
    if (auto v = r.number(j, "", "drive_speed_mps", false)) m.drive_speed_mps = *v;
    if (auto v = r.number(j, "", "turn_rate_deg_s", false)) m.turn_rate_radps = deg_to_rad(*v);
    if (auto v = r.vec3(j, "", "centre_of_mass_m", false)) m.centre_of_mass_m = *v;
    if (const Json* c = r.member(j, "", "chassis", false)) {
        if (auto v = r.vec3(*c, "/chassis", "centre_m", false)) m.chassis_centre_m = *v;
        if (auto v = r.vec3(*c, "/chassis", "size_m", false)) m.chassis_size_m = *v;
        // A misspelt key here would leave MER's box in place without a word.
        if (c->is_object()) warn_unknown_keys(*c, "/chassis", {"centre_m", "size_m"}, file, out.warnings);
    }
    // "collision": boxes of the body for chassis clearance (default: the chassis box).
    if (const Json* col = r.member(j, "", "collision", false)) {
        if (!col->is_array() || col->empty()) {
            r.error("/collision", "expected a non-empty array of boxes {\"centre_m\": [x, y, z], \"size_m\": [l, w, h]}");
        } else {
            for (size_t i = 0; i < col->size(); ++i) {
                const std::string path = "/collision/" + std::to_string(i);
                const Json& e = (*col)[i];
                if (!e.is_object()) {
                    r.error(path, "expected a box {\"centre_m\": [x, y, z], \"size_m\": [l, w, h]}");
                    continue;
                }
                RoverModel::BodyBox b;
                const auto c = r.vec3(e, path, "centre_m", true);
                const auto z = r.vec3(e, path, "size_m", true);
                if (!c || !z) continue;
                if (!(z->minCoeff() > 0.0)) {
                    r.error(path + "/size_m", "every extent must be positive (metres along the rover's x, y, z)");
                    continue;
                }
                b.centre_m = *c;
                b.size_m = *z;
                m.body_boxes.push_back(b);
                warn_unknown_keys(e, path, {"centre_m", "size_m", "name"}, file, out.warnings);
            }
        }
    }
    if (const Json* vis = r.member(j, "", "visuals", false)) read_visuals(r, *vis, directory_of(file), m);
    if (auto f = r.string(j, "", "format", false); f && *f != "traverse-rover/1")
        r.error("/format", "unsupported rover-model format \"" + *f + "\"; this version reads \"traverse-rover/1\"");
    warn_unknown_keys(j, "", {"format", "name", "wheel_radius_m", "wheel_width_m", "joint_axis", "rocker_pivot_m",
                              "bogie_pivot_m", "wheels", "limits_deg", "max_tilt_deg", "drive_speed_mps",
                              "turn_rate_deg_s", "centre_of_mass_m", "chassis", "collision", "visuals", "description"},
                      file, out.warnings);
    if (!out.errors.empty()) return out;
    // Each of the model's problems at the field it comes from.
    static const std::pair<const char*, const char*> kFieldOf[] = {
        {"wheel_radius_m", "/wheel_radius_m"}, {"rocker limits", "/limits_deg/rocker"},
        {"bogie limits", "/limits_deg/bogie"}, {"max tilt", "/max_tilt_deg"},
        {"drive speed", "/drive_speed_mps"},   {"turn rate", "/turn_rate_deg_s"},
        {"joint axis", "/joint_axis"},         {"wheel positions", "/wheels"},
        {"a rocker-bogie", "/wheels"},         {"each side", "/wheels"},
        {"wheel ", "/wheels"},                 {"chassis size", "/chassis/size_m"}};
    for (const std::string& p : validate(m)) {
        std::string where;
        for (const auto& [prefix, field] : kFieldOf)
            if (p.rfind(prefix, 0) == 0) where = field;
        r.error(where, p);
    }
    // The frame's origin is midway between the middle wheel centres
    // (docs/rover-model.md): elsewhere, poses are reported for another point
    // of the rover than the user may think.
    if (out.errors.empty()) {
        const Vec3 mid = 0.5 * (m.wheels[1].centre_rover_m + m.wheels[4].centre_rover_m);
        if (mid.allFinite() && (std::abs(mid.x()) > 0.01 || std::abs(mid.y()) > 0.01 || std::abs(mid.z()) > 0.01)) {
            char buf[300];
            std::snprintf(buf, sizeof buf,
                          "the middle wheels' midpoint is at (%.3f, %.3f, %.3f) m, not the origin: the rover frame's "
                          "origin is defined midway between them, so poses are reported for another point",
                          mid.x(), mid.y(), mid.z());
            out.warnings.push_back({file, 0, 0, "/wheels", buf});
        }
        // Neighbouring wheels of a side closer than a diameter overlap: most
        // likely a radius given in the wrong unit or a diameter as the radius.
        for (int side = 0; side < 2; ++side)
            for (int k = 0; k < 2; ++k) {
                const WheelMount& a = m.wheels[side * 3 + k];
                const WheelMount& b = m.wheels[side * 3 + k + 1];
                const double apart = (a.centre_rover_m - b.centre_rover_m).norm();
                if (!(apart < 2.0 * m.wheel_radius_m)) continue;
                char buf[300];
                std::snprintf(buf, sizeof buf,
                              "wheels %s and %s overlap: their centres are %.3f m apart, less than a wheel diameter "
                              "(2 x %.3f m): is wheel_radius_m a diameter, or in another unit?",
                              kWheelNames[side * 3 + k], kWheelNames[side * 3 + k + 1], apart, m.wheel_radius_m);
                out.warnings.push_back({file, 0, 0, "/wheel_radius_m", buf});
            }
    }
    if (out.errors.empty()) out.value = std::move(m);
    return out;
}

Loaded<RoverModel> load_rover(const std::string& spec, const std::string& base_dir) {
    // A built-in name (no '/' or '.', as the scenario reader keeps it): never
    // a file, and blind to case.
    if (spec.find_first_of("/.") == std::string::npos) {
        std::string lower = spec;
        for (char& c : lower) c = char(std::tolower(static_cast<unsigned char>(c)));
        Loaded<RoverModel> out;
        if (lower == "mer") {
            out.value = builtin_mer();
            return out;
        }
        out.errors.push_back({spec, 0, 0, "",
                              "no built-in rover is called \"" + spec +
                                  "\": the built-in is \"mer\"; otherwise give a rover-model JSON file or a URDF "
                                  "(with its extension)"});
        return out;
    }
    const std::string path = resolve_path(base_dir, spec);
    if (!std::filesystem::exists(path)) {
        Loaded<RoverModel> out;
        out.errors.push_back({path, 0, 0, "",
                              "rover model not found: give a built-in name (mer), a rover-model JSON file or a URDF"});
        return out;
    }
    std::string ext = std::filesystem::path(path).extension().string();
    for (char& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
    if (ext == ".urdf") return load_urdf_rover(path);
    Loaded<Json> j = read_json_file(path);
    if (!j.ok()) {
        Loaded<RoverModel> out;
        out.errors = j.errors;
        return out;
    }
    if (is_urdf_sidecar(*j.value)) return load_urdf_sidecar(*j.value, path);  // {"urdf": ..., sidecar fields}
    return rover_from_json(*j.value, path);
}

Json rover_to_json(const RoverModel& m) {
    Json j;
    j["format"] = "traverse-rover/1";
    j["name"] = m.name;
    j["wheel_radius_m"] = m.wheel_radius_m;
    j["wheel_width_m"] = m.wheel_width_m;
    j["joint_axis"] = v3(m.joint_axis);
    j["rocker_pivot_m"] = {{"left", v3(m.rocker_pivot_m[0])}, {"right", v3(m.rocker_pivot_m[1])}};
    j["bogie_pivot_m"] = {{"left", v3(m.bogie_pivot_m[0])}, {"right", v3(m.bogie_pivot_m[1])}};
    Json wheels = Json::array();
    for (int i = 0; i < kWheels; ++i) {
        const WheelMount& w = m.wheels[i];
        wheels.push_back({{"name", kWheelNames[i]},
                          {"side", w.side == Side::Left ? "left" : "right"},
                          {"link", w.link == Link::Rocker ? "rocker" : "bogie"},
                          {"centre_m", v3(w.centre_rover_m)}});
    }
    j["wheels"] = wheels;
    j["limits_deg"] = {{"rocker", {rad_to_deg(m.rocker_min_rad), rad_to_deg(m.rocker_max_rad)}},
                       {"bogie", {rad_to_deg(m.bogie_min_rad), rad_to_deg(m.bogie_max_rad)}}};
    j["max_tilt_deg"] = rad_to_deg(m.max_tilt_rad);
    j["drive_speed_mps"] = m.drive_speed_mps;
    j["turn_rate_deg_s"] = rad_to_deg(m.turn_rate_radps);
    j["centre_of_mass_m"] = v3(m.centre_of_mass_m);
    j["chassis"] = {{"centre_m", v3(m.chassis_centre_m)}, {"size_m", v3(m.chassis_size_m)}};
    if (!m.body_boxes.empty()) {
        Json col = Json::array();
        for (const RoverModel::BodyBox& b : m.body_boxes) col.push_back({{"centre_m", v3(b.centre_m)}, {"size_m", v3(b.size_m)}});
        j["collision"] = col;
    }
    return j;
}

}  // namespace traverse
