#include "assets/urdf_io.hpp"

#include "assets/json_util.hpp"
#include "assets/mesh_io.hpp"

#include <console_bridge/console.h>
#include <urdf_parser/urdf_parser.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <mutex>
#include <optional>
#include <sstream>

namespace traverse {

namespace fs = std::filesystem;

namespace {

using Iso = Eigen::Isometry3d;

// ---- urdfdom's messages, captured instead of printed ------------------------

class ConsoleCapture : public console_bridge::OutputHandler {
public:
    std::vector<std::string> errors;
    void log(const std::string& text, console_bridge::LogLevel level, const char*, int) override {
        if (level >= console_bridge::CONSOLE_BRIDGE_LOG_ERROR) errors.push_back(text);
    }
};

std::mutex& console_mutex() {
    static std::mutex m;
    return m;
}

urdf::ModelInterfaceSharedPtr parse_urdf(const std::string& xml, std::vector<std::string>& messages) {
    std::lock_guard<std::mutex> lock(console_mutex());  // the output handler is process-wide
    ConsoleCapture capture;
    console_bridge::useOutputHandler(&capture);
    urdf::ModelInterfaceSharedPtr model;
    try {
        model = urdf::parseURDF(xml);
    } catch (const std::exception& e) {
        capture.errors.push_back(e.what());
        model.reset();
    }
    console_bridge::restorePreviousOutputHandler();
    messages = std::move(capture.errors);
    return model;
}

Iso to_iso(const urdf::Pose& p) {
    Iso T = Iso::Identity();
    T.translation() = Vec3(p.position.x, p.position.y, p.position.z);
    T.linear() = Eigen::Quaterniond(p.rotation.w, p.rotation.x, p.rotation.y, p.rotation.z).normalized().toRotationMatrix();
    return T;
}

bool rotary(const urdf::JointConstSharedPtr& j) {
    return j && (j->type == urdf::Joint::REVOLUTE || j->type == urdf::Joint::CONTINUOUS);
}
bool movable(const urdf::JointConstSharedPtr& j) {
    return rotary(j) || (j && j->type == urdf::Joint::PRISMATIC);
}

// ---- the sidecar -------------------------------------------------------------

struct Sidecar {
    std::string file;  // "" when none
    std::optional<std::string> name, nav_frame, frame;
    std::optional<double> wheel_diameter_m, wheel_width_m, max_tilt_deg, drive_speed_mps, turn_rate_deg_s;
    std::optional<Vec2> rocker_limits_deg, bogie_limits_deg;
    std::optional<Vec3> centre_of_mass_m;
    std::map<std::string, std::string> mesh_substitutes;  // URDF filename (or its base name) -> path
};

Sidecar read_sidecar(const Json& j, const std::string& file, std::vector<Diagnostic>& errors) {
    Sidecar s;
    s.file = file;
    JsonReader r(file, errors);
    if (!j.is_object()) {
        r.error("", "a URDF sidecar must be a JSON object (see docs/urdf.md)");
        return s;
    }
    s.name = r.string(j, "", "name", false);
    s.nav_frame = r.string(j, "", "nav_frame", false);
    s.frame = r.string(j, "", "frame", false);
    if (s.frame && *s.frame != "rnav" && *s.frame != "ros")
        r.error("/frame", "expected \"rnav\" (x forward, y right, z down, origin on the ground) or \"ros\" "
                          "(x forward, y left, z up)");
    s.wheel_diameter_m = r.number(j, "", "wheel_diameter_m", false);
    s.wheel_width_m = r.number(j, "", "wheel_width_m", false);
    s.max_tilt_deg = r.number(j, "", "max_tilt_deg", false);
    s.drive_speed_mps = r.number(j, "", "drive_speed_mps", false);
    s.turn_rate_deg_s = r.number(j, "", "turn_rate_deg_s", false);
    s.centre_of_mass_m = r.vec3(j, "", "centre_of_mass_m", false);
    if (const Json* lim = r.member(j, "", "limits_deg", false)) {
        s.rocker_limits_deg = r.vec2(*lim, "/limits_deg", "rocker", false);
        s.bogie_limits_deg = r.vec2(*lim, "/limits_deg", "bogie", false);
    }
    if (const Json* subs = r.member(j, "", "mesh_substitutes", false)) {
        if (!subs->is_object()) {
            r.error("/mesh_substitutes", "expected {\"mesh as the URDF names it\": \"replacement path\", ...}");
        } else {
            for (const auto& [k, v] : subs->items()) {
                if (!v.is_string()) r.error("/mesh_substitutes/" + k, "expected a path (string)");
                else s.mesh_substitutes[k] = v.get<std::string>();
            }
        }
    }
    for (const char* key : {"wheel_diameter_m", "wheel_width_m"}) {
        auto v = key == std::string("wheel_diameter_m") ? s.wheel_diameter_m : s.wheel_width_m;
        if (v && !(*v > 0.0 && *v < 20.0)) r.error(std::string("/") + key, "expected a length in metres, > 0");
    }
    return s;
}

// Published values for rovers we know by their URDF robot name; used only
// where neither the URDF nor the sidecar says. Sources in docs/urdf.md.
struct KnownRover {
    const char* robot;
    double wheel_diameter_m;
    double max_tilt_deg;
    double drive_speed_mps;
};
constexpr KnownRover kKnownRovers[] = {
    // NASA Mars 2020 mission pages: wheels 52.5 cm in diameter, designed to
    // withstand a 45 degree tilt, operated to 30; top speed 4.2 cm/s.
    {"perseverance", 0.525, 30.0, 0.042},
    {"m2020", 0.525, 30.0, 0.042},
};
const KnownRover* known_rover(const std::string& robot) {
    for (const KnownRover& k : kKnownRovers)
        if (ascii_lower(robot) == k.robot) return &k;
    return nullptr;
}

// Generic defaults (documented in docs/urdf.md).
constexpr double kDefaultRockerDeg = 30.0, kDefaultBogieDeg = 45.0, kDefaultTiltDeg = 30.0;
constexpr double kDefaultSpeedMps = 0.04, kDefaultTurnDegS = 2.0;

// ---- the tree ---------------------------------------------------------------

struct Node {
    urdf::LinkConstSharedPtr link;
    urdf::JointConstSharedPtr joint;  // from the parent; null at the root
    int parent = -1;
    Iso T_root_link = Iso::Identity();  // all joints at zero
    std::vector<int> children;
    bool movable_below = false;
    std::vector<int> wheels;  // wheel nodes in this subtree (itself included)
};

struct Tree {
    std::vector<Node> nodes;
    std::map<std::string, int> index;
    bool is_descendant(int d, int a) const {
        for (int i = d; i >= 0; i = nodes[i].parent)
            if (i == a) return true;
        return false;
    }
};

Tree build_tree(const urdf::ModelInterface& model) {
    Tree t;
    std::vector<std::pair<urdf::LinkConstSharedPtr, int>> stack{{model.getRoot(), -1}};
    while (!stack.empty()) {
        auto [link, parent] = stack.back();
        stack.pop_back();
        Node n;
        n.link = link;
        n.parent = parent;
        n.joint = link->parent_joint;
        if (parent >= 0 && n.joint)
            n.T_root_link = t.nodes[parent].T_root_link * to_iso(n.joint->parent_to_joint_origin_transform);
        const int id = int(t.nodes.size());
        t.index[link->name] = id;
        if (parent >= 0) t.nodes[parent].children.push_back(id);
        t.nodes.push_back(n);
        for (const auto& c : link->child_links) stack.push_back({c, id});
    }
    return t;
}

// "package://pkg/rest", "file:///abs", or a path relative to the URDF.
std::vector<fs::path> mesh_candidates(const std::string& filename, const fs::path& urdf_dir) {
    std::vector<fs::path> out;
    const std::string pkg = "package://", file = "file://";
    if (filename.rfind(pkg, 0) == 0) {
        const std::string rest = filename.substr(pkg.size());
        const size_t slash = rest.find('/');
        const std::string name = rest.substr(0, slash);
        const std::string inner = slash == std::string::npos ? "" : rest.substr(slash + 1);
        // The package is a folder of that name at or above the URDF, or the
        // folder holding the URDF (or its parent: pkg/urdf/robot.urdf).
        for (fs::path d = urdf_dir; !d.empty(); d = d.parent_path()) {
            if (d.filename() == name) out.push_back(d / inner);
            if (d == d.parent_path()) break;
        }
        out.push_back(urdf_dir / inner);
        out.push_back(urdf_dir.parent_path() / inner);
    } else if (filename.rfind(file, 0) == 0) {
        out.push_back(fs::path(filename.substr(file.size())));
    } else {
        fs::path p(filename);
        out.push_back(p.is_absolute() ? p : urdf_dir / p);
    }
    for (fs::path& p : out) p = p.lexically_normal();
    return out;
}

std::optional<fs::path> first_existing(const std::vector<fs::path>& c) {
    for (const fs::path& p : c)
        if (fs::is_regular_file(p)) return p;
    return std::nullopt;
}

// A stand-in for a missing mesh: `<stem>_low_res.<any>` beside it.
std::optional<fs::path> low_res_substitute(const fs::path& missing) {
    const fs::path dir = missing.parent_path();
    if (!fs::is_directory(dir)) return std::nullopt;
    const std::string want = ascii_lower(missing.stem().string() + "_low_res");
    for (const auto& e : fs::directory_iterator(dir))
        if (e.is_regular_file() && ascii_lower(e.path().stem().string()) == want) return e.path();
    return std::nullopt;
}

// Texture images a glTF file names that are not there.
std::vector<std::string> missing_gltf_textures(const fs::path& gltf) {
    std::vector<std::string> out;
    if (ascii_lower(gltf.extension().string()) != ".gltf") return out;
    std::ifstream in(gltf);
    Json j = Json::parse(in, nullptr, false);
    if (j.is_discarded() || !j.contains("images") || !j["images"].is_array()) return out;
    for (const Json& im : j["images"]) {
        if (!im.contains("uri") || !im["uri"].is_string()) continue;
        const std::string uri = im["uri"].get<std::string>();
        if (uri.rfind("data:", 0) == 0) continue;
        const fs::path p = (gltf.parent_path() / uri).lexically_normal();
        if (!fs::is_regular_file(p)) out.push_back(p.string());
    }
    return out;
}

std::string fmt_m(double v) {
    std::ostringstream s;
    s.precision(4);
    s << v;
    return s.str();
}

}  // namespace

Loaded<RoverModel> urdf_rover_from_string(const std::string& xml, const std::string& urdf_path, const Json* sidecar_json,
                                          const std::string& sidecar_file) {
    Loaded<RoverModel> out;
    auto error = [&](const std::string& msg) { out.errors.push_back({urdf_path, 0, 0, "", msg}); };
    auto warn = [&](const std::string& file, const std::string& msg) { out.warnings.push_back({file, 0, 0, "", msg}); };

    Sidecar sc;
    if (sidecar_json) {
        sc = read_sidecar(*sidecar_json, sidecar_file, out.errors);
        if (!out.errors.empty()) return out;
    }

    std::vector<std::string> messages;
    const urdf::ModelInterfaceSharedPtr model = parse_urdf(xml, messages);
    if (!model || !model->getRoot()) {
        std::string why;
        for (const std::string& m : messages) why += (why.empty() ? "" : "; ") + m;
        error("not a valid URDF (urdfdom could not read it" + (why.empty() ? std::string(")") : "): " + why));
        return out;
    }
    const Tree tree = build_tree(*model);
    const auto& N = tree.nodes;

    // The navigation frame: named by the sidecar, else RSVP's Frame_RNAV,
    // else (below) the chassis link in ROS's convention.
    int nav = -1;
    std::string convention;
    if (sc.nav_frame) {
        auto it = tree.index.find(*sc.nav_frame);
        if (it == tree.index.end()) {
            out.errors.push_back({sc.file, 0, 0, "/nav_frame", "the URDF has no link named \"" + *sc.nav_frame + "\""});
            return out;
        }
        nav = it->second;
    } else if (auto it = tree.index.find("Frame_RNAV"); it != tree.index.end()) {
        nav = it->second;
    }
    convention = sc.frame ? *sc.frame : (nav >= 0 && N[nav].link->name == "Frame_RNAV" ? "rnav" : "ros");

    // Wheels: links turned by a rotary joint about the lateral axis with
    // nothing movable below them. Rockers: a lateral rotary joint carrying
    // three wheels, one lateral rotary joint (the bogie) among them carrying two.
    const Mat3 R_provisional = (nav >= 0 ? N[nav].T_root_link : N[0].T_root_link).linear().transpose();
    auto axis_nav = [&](int i) -> Vec3 {
        const Vec3 a(N[i].joint->axis.x, N[i].joint->axis.y, N[i].joint->axis.z);
        return (R_provisional * N[i].T_root_link.linear() * a).normalized();
    };
    auto lateral = [&](int i) { return rotary(N[i].joint) && std::abs(axis_nav(i).y()) > 0.95; };

    std::vector<bool> is_wheel(N.size(), false);
    std::vector<Node> nodes = N;  // with the subtree summaries filled in
    for (int i = int(nodes.size()) - 1; i >= 0; --i) {  // children come after parents
        for (int c : nodes[i].children) {
            nodes[i].movable_below = nodes[i].movable_below || nodes[c].movable_below || movable(nodes[c].joint);
            nodes[i].wheels.insert(nodes[i].wheels.end(), nodes[c].wheels.begin(), nodes[c].wheels.end());
        }
        if (lateral(i) && !nodes[i].movable_below) {
            is_wheel[i] = true;
            nodes[i].wheels.push_back(i);
        }
    }
    int wheel_count = 0;
    for (bool w : is_wheel) wheel_count += w;

    struct Candidate {
        int rocker, bogie;
    };
    std::vector<Candidate> rockers;
    for (int i = 0; i < int(nodes.size()); ++i) {
        if (!lateral(i) || is_wheel[i] || nodes[i].wheels.size() != 3) continue;
        std::vector<int> bogies;
        for (int b = 0; b < int(nodes.size()); ++b)
            if (b != i && lateral(b) && !is_wheel[b] && nodes[b].wheels.size() == 2 && tree.is_descendant(b, i))
                bogies.push_back(b);
        if (bogies.size() != 1) continue;
        bool nested = false;
        for (const Candidate& c : rockers) nested = nested || tree.is_descendant(i, c.rocker);
        if (!nested) rockers.push_back({i, bogies[0]});
    }
    if (rockers.size() != 2 || N[rockers[0].rocker].parent != N[rockers[1].rocker].parent) {
        std::ostringstream s;
        s << "not a rocker-bogie rover: expected a chassis link with two rocker joints (revolute about the lateral "
             "axis), each carrying three wheels, two of them through a bogie joint; found "
          << wheel_count << " wheel joint" << (wheel_count == 1 ? "" : "s")
          << " (revolute about the lateral axis, nothing movable below) and " << rockers.size()
          << " rocker" << (rockers.size() == 1 ? "" : "s") << " in robot \"" << model->getName() << "\" ("
          << N.size() << " links)";
        error(s.str());
        return out;
    }
    const int chassis = N[rockers[0].rocker].parent;
    if (nav < 0) nav = chassis;

    // ---- the one frame conversion: T_ours_nav -------------------------------
    // rnav (RSVP/MER): x forward, y right, z down  -> ours: x forward, y left, z up
    // ros (REP 103):   x forward, y left, z up     -> ours unchanged
    // then the origin moves to midway between the middle wheel centres.
    const Iso T_nav_root = N[nav].T_root_link.inverse();
    const Mat3 R_ours_nav = convention == "rnav" ? Vec3(1, -1, -1).asDiagonal().toDenseMatrix() : Mat3::Identity();
    auto p_nav = [&](int i) -> Vec3 { return T_nav_root * N[i].T_root_link.translation(); };

    std::array<std::array<int, 3>, 2> wheel_ids{};  // [side][front, middle, rear]
    std::array<Candidate, 2> side_rocker{};
    {
        const auto mean_y = [&](const Candidate& c) {
            double y = 0;
            for (int w : nodes[c.rocker].wheels) y += (R_ours_nav * p_nav(w)).y();
            return y / 3.0;
        };
        const bool first_left = mean_y(rockers[0]) > mean_y(rockers[1]);
        side_rocker = {first_left ? rockers[0] : rockers[1], first_left ? rockers[1] : rockers[0]};
        for (int s = 0; s < 2; ++s) {
            std::vector<int> w = nodes[side_rocker[s].rocker].wheels;
            std::sort(w.begin(), w.end(),
                      [&](int a, int b) { return (R_ours_nav * p_nav(a)).x() > (R_ours_nav * p_nav(b)).x(); });
            wheel_ids[s] = {w[0], w[1], w[2]};
        }
    }
    const Vec3 mid_nav = 0.5 * (p_nav(wheel_ids[0][1]) + p_nav(wheel_ids[1][1]));
    Iso T_ours_nav = Iso::Identity();
    T_ours_nav.linear() = R_ours_nav;
    T_ours_nav.translation() = -(R_ours_nav * mid_nav);
    const Iso T_ours_root = T_ours_nav * T_nav_root;
    auto p_ours = [&](int i) -> Vec3 { return T_ours_root * N[i].T_root_link.translation(); };
    auto axis_ours = [&](int i) -> Vec3 {
        const Vec3 a(N[i].joint->axis.x, N[i].joint->axis.y, N[i].joint->axis.z);
        return (T_ours_root.linear() * N[i].T_root_link.linear() * a).normalized();
    };

    RoverModel m = RoverModel{};
    m.visuals.clear();
    const KnownRover* known = known_rover(model->getName());
    m.name = sc.name ? *sc.name : ascii_lower(model->getName());
    std::vector<std::string>& notes = m.notes;
    notes.push_back(std::string("frame: ") +
                    (convention == "rnav" ? "link " + N[nav].link->name +
                                                " read as RSVP's rover navigation frame (x forward, y right, z down, "
                                                "origin on the ground), turned to ours (x forward, y left, z up)"
                                          : "link " + N[nav].link->name +
                                                " read as ROS's convention (x forward, y left, z up)") +
                    "; origin moved to midway between the middle wheel centres");

    m.joint_axis = axis_ours(side_rocker[0].rocker);
    for (int s = 0; s < 2; ++s) {
        m.rocker_pivot_m[s] = p_ours(side_rocker[s].rocker);
        m.bogie_pivot_m[s] = p_ours(side_rocker[s].bogie);
        for (int k : {side_rocker[s].rocker, side_rocker[s].bogie})
            if (std::abs(std::abs(axis_ours(k).dot(m.joint_axis)) - 1.0) > 1e-3) {
                error("joint " + N[k].joint->name + " is not parallel to " + N[side_rocker[0].rocker].joint->name +
                      ": the rocker and bogie joints of a rocker-bogie turn about one lateral axis");
                return out;
            }
        for (int k = 0; k < 3; ++k) {
            const int w = wheel_ids[s][k];
            WheelMount& wm = m.wheels[s * 3 + k];
            wm.side = s == 0 ? Side::Left : Side::Right;
            wm.link = tree.is_descendant(w, side_rocker[s].bogie) ? Link::Bogie : Link::Rocker;
            wm.centre_rover_m = p_ours(w);
        }
    }
    {
        const auto& lj = N[side_rocker[0].rocker].joint;
        const auto& rj = N[side_rocker[1].rocker].joint;
        const bool mimic = (lj->mimic && lj->mimic->joint_name == rj->name) || (rj->mimic && rj->mimic->joint_name == lj->name);
        std::string diff;
        for (int c : N[chassis].children)
            if (rotary(N[c].joint) && ascii_lower(N[c].joint->name).find("diff") != std::string::npos &&
                c != side_rocker[0].rocker && c != side_rocker[1].rocker)
                diff = N[c].joint->name;
        notes.push_back("rockers " + lj->name + " and " + rj->name +
                        (mimic ? " coupled by <mimic>; " : " have no <mimic>; ") +
                        "treated as coupled by the differential" + (diff.empty() ? "" : " (" + diff + ")") +
                        ": right rocker angle = -left");
    }

    // ---- visuals ------------------------------------------------------------
    const fs::path urdf_dir = fs::absolute(fs::path(urdf_path)).parent_path();
    const fs::path sidecar_dir = sc.file.empty() ? urdf_dir : fs::absolute(fs::path(sc.file)).parent_path();
    auto visual_link = [&](int i, int& wheel) {
        wheel = -1;
        for (int s = 0; s < 2; ++s)
            for (int k = 0; k < 3; ++k)
                if (wheel_ids[s][k] == i) {
                    wheel = s * 3 + k;
                    return VisualLink::Wheel;
                }
        for (int a = i; a >= 0; a = N[a].parent) {
            if (a == side_rocker[0].bogie) return VisualLink::BogieLeft;
            if (a == side_rocker[1].bogie) return VisualLink::BogieRight;
            if (a == side_rocker[0].rocker) return VisualLink::RockerLeft;
            if (a == side_rocker[1].rocker) return VisualLink::RockerRight;
        }
        return VisualLink::Chassis;
    };
    int mesh_count = 0, found = 0;
    std::vector<Diagnostic> missing;  // "mesh not found" warnings, one per visual
    std::map<int, fs::path> wheel_mesh;  // wheel index -> its mesh, for the bounds
    std::vector<std::string> looked_in;
    for (int i = 0; i < int(N.size()); ++i) {
        for (const urdf::VisualSharedPtr& v : N[i].link->visual_array) {
            if (!v || !v->geometry || v->geometry->type != urdf::Geometry::MESH) continue;
            const auto* mesh = static_cast<const urdf::Mesh*>(v->geometry.get());
            ++mesh_count;
            const std::vector<fs::path> cands = mesh_candidates(mesh->filename, urdf_dir);
            std::optional<fs::path> path = first_existing(cands);
            if (!path) {
                std::optional<fs::path> sub;
                const std::string base = fs::path(mesh->filename).filename().string();
                for (const std::string& key : {mesh->filename, base})
                    if (auto it = sc.mesh_substitutes.find(key); !sub && it != sc.mesh_substitutes.end()) {
                        const fs::path p = (sidecar_dir / it->second).lexically_normal();
                        if (fs::is_regular_file(p)) sub = p;
                        else warn(sc.file, "mesh_substitutes: " + p.string() + " does not exist either");
                    }
                if (!sub) sub = low_res_substitute(cands.front());
                // Held until the end: when no mesh is found at all, one warning says so.
                if (sub)
                    missing.push_back({cands.front().string(), 0, 0, "",
                                       "mesh not found (link " + N[i].link->name + "); drawing " + sub->string() +
                                           " in its place"});
                else
                    missing.push_back({cands.front().string(), 0, 0, "",
                                       "mesh not found (link " + N[i].link->name + "); that part is not drawn"});
                if (looked_in.empty() || looked_in.back() != cands.front().parent_path().string())
                    looked_in.push_back(cands.front().parent_path().string());
                path = sub;
            }
            if (!path) continue;
            ++found;
            for (const std::string& t : missing_gltf_textures(*path))
                warn(t, "texture not found (named by " + path->filename().string() +
                            "); the mesh is drawn in a flat colour, as all rover meshes are");
            RoverVisual rv;
            rv.link = visual_link(i, rv.wheel);
            rv.mesh_path = path->string();
            const Eigen::Vector3d scale(mesh->scale.x, mesh->scale.y, mesh->scale.z);
            const Eigen::Affine3d T = Eigen::Affine3d(T_ours_root * N[i].T_root_link * to_iso(v->origin)) *
                                      Eigen::Affine3d(scale.asDiagonal());
            rv.T_link_mesh = T.matrix();
            if (rv.link == VisualLink::Wheel && !wheel_mesh.count(rv.wheel)) wheel_mesh[rv.wheel] = *path;
            m.visuals.push_back(rv);
        }
    }
    if (mesh_count == 0 || found > 0) out.warnings.insert(out.warnings.end(), missing.begin(), missing.end());
    if (mesh_count > 0 && found == 0) {
        // One warning, not one a mesh: the files (the first few), where they were looked for.
        std::string dirs, files;
        for (const std::string& d : looked_in) dirs += (dirs.empty() ? "" : ", ") + d;
        std::set<std::string> names;
        for (const Diagnostic& d : missing) names.insert(d.file);
        int listed = 0;
        for (const std::string& f : names) {
            if (listed == 6) {
                files += ", and " + std::to_string(names.size() - 6) + " more";
                break;
            }
            files += (files.empty() ? "" : ", ") + f;
            ++listed;
        }
        warn(urdf_path, "none of the URDF's " + std::to_string(mesh_count) + " visual meshes was found (looked in " +
                            dirs + "; missing: " + files + "); the rover is drawn with the built-in box geometry");
    } else if (mesh_count == 0) {
        notes.push_back("the URDF has no visual meshes; the rover is drawn with the built-in box geometry");
    }

    // The middle-left wheel's mesh bounds, in ours (for the radius if nothing
    // better is known, and the width).
    std::optional<Vec3> wheel_extent_m;
    for (int w : {1, 4, 0, 2, 3, 5}) {
        if (!wheel_mesh.count(w)) continue;
        Loaded<MeshData> md = load_mesh(wheel_mesh[w].string());
        if (!md.ok()) {
            warn(wheel_mesh[w].string(), "the wheel mesh cannot be read (" +
                                             (md.errors.empty() ? std::string("no triangles") : md.errors[0].message) +
                                             "); its bounds are not used");
            continue;
        }
        Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
        for (const RoverVisual& rv : m.visuals)
            if (rv.link == VisualLink::Wheel && rv.wheel == w) T = rv.T_link_mesh;
        Vec3 lo = Vec3::Constant(1e300), hi = Vec3::Constant(-1e300);
        for (const auto& p : md.value->positions) {
            const Vec3 q = (T * p.cast<double>().homogeneous()).head<3>();
            lo = lo.cwiseMin(q);
            hi = hi.cwiseMax(q);
        }
        wheel_extent_m = hi - lo;
        break;
    }

    // ---- wheel radius and width ---------------------------------------------
    double published_radius = known ? 0.5 * known->wheel_diameter_m : 0.0;
    // A wheel drawn or collided as a cylinder (or a sphere), as most ROS
    // rovers describe their wheels: the middle-left wheel's, collision first.
    std::optional<std::pair<double, double>> wheel_cylinder;  // radius, length (0 for a sphere)
    {
        const urdf::LinkConstSharedPtr& wl = N[wheel_ids[0][1]].link;
        auto take = [&](const urdf::GeometrySharedPtr& g) {
            if (wheel_cylinder || !g) return;
            if (g->type == urdf::Geometry::CYLINDER) {
                const auto* c = static_cast<const urdf::Cylinder*>(g.get());
                if (c->radius > 0 && std::isfinite(c->radius)) wheel_cylinder = {{c->radius, c->length}};
            } else if (g->type == urdf::Geometry::SPHERE) {
                const auto* sp = static_cast<const urdf::Sphere*>(g.get());
                if (sp->radius > 0 && std::isfinite(sp->radius)) wheel_cylinder = {{sp->radius, 0.0}};
            }
        };
        for (const urdf::CollisionSharedPtr& c : wl->collision_array)
            if (c) take(c->geometry);
        if (wl->collision && !wheel_cylinder) take(wl->collision->geometry);
        for (const urdf::VisualSharedPtr& v : wl->visual_array)
            if (v) take(v->geometry);
        if (wl->visual && !wheel_cylinder) take(wl->visual->geometry);
    }
    if (sc.wheel_diameter_m) {
        m.wheel_radius_m = 0.5 * *sc.wheel_diameter_m;
        notes.push_back("wheel radius " + fmt_m(m.wheel_radius_m) + " m from the sidecar's wheel_diameter_m");
    } else if (convention == "rnav") {
        double h = 0.0, lo = 1e300, hi = -1e300;
        for (int s = 0; s < 2; ++s)
            for (int k = 0; k < 3; ++k) {
                const double z = -p_nav(wheel_ids[s][k]).z();  // height above the ground origin (z down)
                h += z / 6.0;
                lo = std::min(lo, z);
                hi = std::max(hi, z);
            }
        m.wheel_radius_m = h;
        notes.push_back("wheel radius " + fmt_m(h) + " m: the wheel centres' height above " + N[nav].link->name +
                        "'s ground origin" +
                        (published_radius > 0 ? " (published: " + fmt_m(2 * published_radius) + " m diameter)" : "") +
                        (hi - lo > 0.01 ? "; the six heights differ by " + fmt_m(hi - lo) + " m" : ""));
    } else if (wheel_extent_m) {
        m.wheel_radius_m = 0.5 * std::max(wheel_extent_m->x(), wheel_extent_m->z());
        notes.push_back("wheel radius " + fmt_m(m.wheel_radius_m) + " m from the wheel mesh's bounds");
    } else if (published_radius > 0) {
        m.wheel_radius_m = published_radius;
        notes.push_back("wheel radius " + fmt_m(m.wheel_radius_m) + " m: the published value for " + model->getName());
    } else if (wheel_cylinder) {
        m.wheel_radius_m = wheel_cylinder->first;
        notes.push_back("wheel radius " + fmt_m(m.wheel_radius_m) + " m from link " + N[wheel_ids[0][1]].link->name +
                        "'s " + (wheel_cylinder->second > 0 ? "cylinder" : "sphere"));
    } else {
        error("cannot infer the wheel radius (no navigation frame on the ground, no wheel mesh or cylinder): give "
              "wheel_diameter_m in the sidecar " + (sc.file.empty() ? fs::path(urdf_path).stem().string() + ".rover.json" : sc.file));
        return out;
    }
    if (sc.wheel_width_m) {
        m.wheel_width_m = *sc.wheel_width_m;
    } else if (wheel_extent_m) {
        m.wheel_width_m = wheel_extent_m->y();
        notes.push_back("wheel width " + fmt_m(m.wheel_width_m) + " m from the wheel mesh's bounds");
    } else if (wheel_cylinder && wheel_cylinder->second > 0) {
        m.wheel_width_m = wheel_cylinder->second;
        notes.push_back("wheel width " + fmt_m(m.wheel_width_m) + " m from link " + N[wheel_ids[0][1]].link->name +
                        "'s cylinder");
    } else {
        m.wheel_width_m = 0.6 * m.wheel_radius_m;
        notes.push_back("wheel width assumed " + fmt_m(m.wheel_width_m) + " m (0.6 x radius)");
    }

    // ---- limits and rates ---------------------------------------------------
    auto joint_limits = [&](int k, const std::optional<Vec2>& side_deg, double default_deg, const char* what,
                            double& lo, double& hi) {
        const auto& j = N[k].joint;
        const double sign = axis_ours(k).dot(m.joint_axis) > 0 ? 1.0 : -1.0;
        if (side_deg) {
            lo = deg_to_rad(side_deg->x());
            hi = deg_to_rad(side_deg->y());
            return;
        }
        if (j->type == urdf::Joint::REVOLUTE && j->limits && std::abs(j->limits->lower) < 2 * kPi &&
            std::abs(j->limits->upper) < 2 * kPi && j->limits->lower < j->limits->upper) {
            lo = sign > 0 ? j->limits->lower : -j->limits->upper;
            hi = sign > 0 ? j->limits->upper : -j->limits->lower;
            notes.push_back(std::string(what) + " limits from joint " + j->name);
            return;
        }
        lo = deg_to_rad(-default_deg);
        hi = deg_to_rad(default_deg);
        notes.push_back(std::string(what) + " limits assumed +-" + fmt_m(default_deg) + " deg (joint " + j->name +
                        " gives " + (j->limits ? "+-" + fmt_m(j->limits->upper) + ", i.e. none" : "none") + ")");
    };
    joint_limits(side_rocker[0].rocker, sc.rocker_limits_deg, kDefaultRockerDeg, "rocker", m.rocker_min_rad,
                 m.rocker_max_rad);
    joint_limits(side_rocker[0].bogie, sc.bogie_limits_deg, kDefaultBogieDeg, "bogie", m.bogie_min_rad,
                 m.bogie_max_rad);
    // known_v <= 0: nothing published for this rover either.
    auto pick = [&](const std::optional<double>& side, double known_v, double default_v, const char* what,
                    const char* unit) {
        if (side) return *side;
        const bool published = known && known_v > 0;
        const double v = published ? known_v : default_v;
        notes.push_back(std::string(what) + " assumed " + fmt_m(v) + " " + unit +
                        (published ? std::string(" (published for ") + model->getName() + ")"
                                   : std::string(" (default; give ") + what + " in the sidecar)"));
        return v;
    };
    m.max_tilt_rad = deg_to_rad(pick(sc.max_tilt_deg, known ? known->max_tilt_deg : 0, kDefaultTiltDeg,
                                     "max tilt", "deg"));
    m.drive_speed_mps = pick(sc.drive_speed_mps, known ? known->drive_speed_mps : 0, kDefaultSpeedMps,
                             "drive speed", "m/s");
    m.turn_rate_radps = deg_to_rad(pick(sc.turn_rate_deg_s, 0.0, kDefaultTurnDegS, "turn rate", "deg/s"));

    // ---- body ---------------------------------------------------------------
    const double pivot_z = 0.5 * (m.rocker_pivot_m[0].z() + m.rocker_pivot_m[1].z());
    const double half_y = 0.5 * std::abs(m.rocker_pivot_m[0].y() - m.rocker_pivot_m[1].y());
    const double front_x = m.wheels[0].centre_rover_m.x(), rear_x = m.wheels[2].centre_rover_m.x();
    m.chassis_centre_m = Vec3(0.5 * (front_x + rear_x), 0.0, pivot_z);
    m.chassis_size_m = Vec3(0.75 * (front_x - rear_x), 1.6 * half_y, std::max(0.1, 0.5 * (pivot_z + m.wheel_radius_m) - m.wheel_radius_m));
    // Collision geometry of the body: every <collision> box of the chassis
    // link and of the links fixed to it (not those of the rockers, bogies or
    // wheels, which move), as its bounding box in our frame.
    {
        std::vector<int> body{chassis};
        for (size_t k = 0; k < body.size(); ++k)
            for (int c : N[body[k]].children)
                if (N[c].joint && N[c].joint->type == urdf::Joint::FIXED) body.push_back(c);
        int other = 0;
        for (int i : body)
            for (const urdf::CollisionSharedPtr& col : N[i].link->collision_array) {
                if (!col || !col->geometry) continue;
                if (col->geometry->type != urdf::Geometry::BOX) {
                    ++other;
                    continue;
                }
                const auto* box = static_cast<const urdf::Box*>(col->geometry.get());
                const Iso T = T_ours_root * N[i].T_root_link * to_iso(col->origin);
                const Vec3 h(0.5 * box->dim.x, 0.5 * box->dim.y, 0.5 * box->dim.z);
                const Mat3 A = T.rotation().cwiseAbs();  // half extents of the rotated box
                m.body_boxes.push_back({T.translation(), 2.0 * (A * h)});
            }
        if (!m.body_boxes.empty())
            notes.push_back("chassis clearance from the URDF's " + std::to_string(m.body_boxes.size()) +
                            " body <collision> box(es)" +
                            (other ? " (" + std::to_string(other) + " non-box collision shapes ignored)" : ""));
        else if (other)
            notes.push_back("the body's " + std::to_string(other) +
                            " <collision> shapes are not boxes; chassis clearance uses a box estimated from the pivots");
    }
    if (sc.centre_of_mass_m) {
        m.centre_of_mass_m = *sc.centre_of_mass_m;
    } else {
        m.centre_of_mass_m = Vec3(0.0, 0.0, pivot_z);
        notes.push_back("centre of mass assumed at the differential axis height above the middle wheels (" +
                        fmt_m(pivot_z) + " m); the URDF's masses are " +
                        (N[chassis].link->inertial && N[chassis].link->inertial->mass > 0 ? "not used" : "zero"));
    }

    for (const std::string& p : validate(m)) error("imported model: " + p);
    if (!out.errors.empty()) return out;
    // The notes (what was assumed) stay in RoverModel::notes: the CLI prints
    // them unless --quiet (app/world.cpp); warnings are for what went wrong.
    out.value = std::move(m);
    return out;
}

Loaded<RoverModel> load_urdf_rover(const std::string& urdf_path, const std::string& sidecar_path) {
    Loaded<RoverModel> out;
    std::ifstream in(urdf_path, std::ios::binary);
    if (!in) {
        out.errors.push_back({urdf_path, 0, 0, "", "cannot open the URDF file"});
        return out;
    }
    std::ostringstream ss;
    ss << in.rdbuf();
    std::string sidecar = sidecar_path;
    if (sidecar.empty()) {
        const fs::path p = fs::path(urdf_path).parent_path() / (fs::path(urdf_path).stem().string() + ".rover.json");
        if (fs::is_regular_file(p)) sidecar = p.string();
    }
    if (sidecar.empty()) return urdf_rover_from_string(ss.str(), urdf_path);
    Loaded<Json> j = read_json_file(sidecar);
    if (!j.ok()) {
        out.errors = j.errors;
        return out;
    }
    return urdf_rover_from_string(ss.str(), urdf_path, &*j.value, sidecar);
}

bool is_urdf_sidecar(const Json& j) { return j.is_object() && j.contains("urdf"); }

Loaded<RoverModel> load_urdf_sidecar(const Json& j, const std::string& sidecar_file) {
    Loaded<RoverModel> out;
    if (!j["urdf"].is_string()) {
        out.errors.push_back({sidecar_file, 0, 0, "/urdf", "expected the path of the URDF file (string)"});
        return out;
    }
    const std::string urdf = resolve_path(directory_of(sidecar_file), j["urdf"].get<std::string>());
    if (!fs::is_regular_file(urdf)) {
        out.errors.push_back({sidecar_file, 0, 0, "/urdf", "the URDF file does not exist: " + urdf});
        return out;
    }
    std::ifstream in(urdf, std::ios::binary);
    std::ostringstream ss;
    ss << in.rdbuf();
    return urdf_rover_from_string(ss.str(), urdf, &j, sidecar_file);
}

}  // namespace traverse
