// URDF rover import (issue 6): the RSVP team's Perseverance model in our
// frame, checked against a hand computation from the URDF's joint origins;
// the imported rover obeys the settle laws; real terrains rehearse and render;
// bad URDFs are refused (or warned about) each with its own message.
//
// The real terrains' extents and z-up are checked in test_terrain_io.cpp
// (TerrainIoMesh.RealTerrainsComeOutZUpWithSensibleExtents), not repeated here.
#include "app/world.hpp"
#include "assets/mesh_io.hpp"
#include "assets/rover_io.hpp"
#include "assets/urdf_io.hpp"
#include "render/offscreen.hpp"
#include "render/scene.hpp"
#include "sim/rehearsal.hpp"
#include "sim/settle.hpp"
#include "sim/synthetic_terrain.hpp"
#include "tests/diagnostics_text.hpp"
#include "tests/scenes.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <stdexcept>
#include <set>

using namespace traverse;
using testing_text::all;
using testing_text::has;
namespace fs = std::filesystem;

namespace {

const fs::path kUrdf = test_scenes::kSharedData / "m2020-rsvp/m2020.urdf";
const fs::path kScenarios = fs::path(TRAVERSE_ASSETS_DIR) / "scenarios";

bool any_contains(const std::vector<Diagnostic>& d, const std::string& needle) {
    return std::any_of(d.begin(), d.end(), [&](const Diagnostic& x) {
        return (x.file + " " + x.message).find(needle) != std::string::npos;
    });
}

const Loaded<RoverModel>& m2020() {
    static const Loaded<RoverModel> r = load_urdf_rover(kUrdf.string());
    return r;
}

void expect_vec(const Vec3& got, const Vec3& want, double tol, const std::string& what) {
    EXPECT_NEAR(got.x(), want.x(), tol) << what;
    EXPECT_NEAR(got.y(), want.y(), tol) << what;
    EXPECT_NEAR(got.z(), want.z(), tol) << what;
}

}  // namespace

// ------------------------------------------------------------ geometry ----

// Hand computation from m2020.urdf. Body_Chassis is Frame_RNAV (joint
// Joint_for_Frame_RNAV: xyz 0 0 0, rpy 0 0 0); every mobility joint has
// rpy = 0, so positions add up. RNAV: x forward, y right, z down, origin on
// the ground midway between the middle wheels.
//
//   LEFT_DIFFERENTIAL (chassis -> Body_RockerLeft)  xyz ( 0.30402, -0.79959, -0.89288)
//     rocker pivot L  = ( 0.30402, -0.79959, -0.89288)
//   LEFT_BOGIE (rocker -> bogie)                    xyz (-0.754,   -0.12,     0.23)
//     bogie pivot L   = (-0.44998, -0.91959, -0.66288)
//   LM_DRIVE (bogie -> wheel)                       xyz ( 0.44998, -0.26491,  0.4)
//     wheel LM        = ( 0.0,     -1.1845,  -0.26288)
//   LR_STEER (bogie -> steer) + LR_DRIVE (0 0 0)    xyz (-0.625,   -0.14291,  0.4)
//     wheel LR        = (-1.07498, -1.0625,  -0.26288)
//   LF_STEER (rocker -> steer) + LF_DRIVE (0 0 0)   xyz ( 0.881,   -0.26291,  0.63)
//     wheel LF        = ( 1.18502, -1.0625,  -0.26288)
//   The right side is the same with y negated (RIGHT_* joints).
//
// Middle wheel centres midpoint (RNAV) = (0, 0, -0.26288): wheel radius =
// its height above the RNAV ground origin = 0.26288 m (published 52.5 cm
// diameter, 0.2625 m radius). To ours (x forward, y left, z up, origin at
// that midpoint): p_ours = (x, -y, -z) - (0, 0, 0.26288):
//   rocker pivot L = ( 0.30402, 0.79959, 0.63)     bogie pivot L = (-0.44998, 0.91959, 0.40)
//   wheel LF = (1.18502, 1.0625, 0)  LM = (0, 1.1845, 0)  LR = (-1.07498, 1.0625, 0)
// The rocker axis (0 1 0) in RNAV is (0 -1 0) in ours: our default axis, on
// which a positive angle raises the link's front end (as the URDF's does).
TEST(UrdfImport, M2020PivotsAndWheelsEqualTheHandComputation) {
    const auto& r = m2020();
    ASSERT_TRUE(r.ok()) << all(r.errors);
    const RoverModel& m = *r.value;
    constexpr double tol = 1e-9;
    for (int s = 0; s < 2; ++s) {
        const double y = s == 0 ? 1.0 : -1.0;  // left: +y in ours
        expect_vec(m.rocker_pivot_m[s], Vec3(0.30402, y * 0.79959, 0.63), tol, "rocker pivot");
        expect_vec(m.bogie_pivot_m[s], Vec3(-0.44998, y * 0.91959, 0.40), tol, "bogie pivot");
        expect_vec(m.wheels[s * 3 + 0].centre_rover_m, Vec3(1.18502, y * 1.0625, 0.0), tol, "front wheel");
        expect_vec(m.wheels[s * 3 + 1].centre_rover_m, Vec3(0.0, y * 1.1845, 0.0), tol, "middle wheel");
        expect_vec(m.wheels[s * 3 + 2].centre_rover_m, Vec3(-1.07498, y * 1.0625, 0.0), tol, "rear wheel");
        EXPECT_EQ(m.wheels[s * 3 + 0].link, Link::Rocker);
        EXPECT_EQ(m.wheels[s * 3 + 1].link, Link::Bogie);
        EXPECT_EQ(m.wheels[s * 3 + 2].link, Link::Bogie);
        for (int k = 0; k < 3; ++k) EXPECT_EQ(m.wheels[s * 3 + k].side, s == 0 ? Side::Left : Side::Right);
    }
    expect_vec(m.joint_axis, Vec3(0, -1, 0), 1e-12, "joint axis");
    EXPECT_NEAR(m.wheel_radius_m, 0.26288, 1e-9);
    EXPECT_NEAR(2 * m.wheel_radius_m, 0.525, 0.002);  // the published diameter
    EXPECT_EQ(m.name, "perseverance");
    // Limits (+-1.8e308 in the URDF) and rates are documented assumptions, noted.
    EXPECT_NEAR(rad_to_deg(m.max_tilt_rad), 30.0, 1e-9);
    EXPECT_TRUE(std::isfinite(m.rocker_max_rad) && m.rocker_max_rad < kPi);
    auto noted = [&](const std::string& s) {
        return std::any_of(m.notes.begin(), m.notes.end(), [&](const std::string& n) { return n.find(s) != n.npos; });
    };
    EXPECT_TRUE(noted("rocker limits assumed")) << "notes must say the limits were assumed";
    EXPECT_TRUE(noted("no <mimic>"));
    EXPECT_TRUE(noted("CENTER_DIFFERENTIAL"));
    EXPECT_TRUE(noted("Frame_RNAV"));
    // Notes are not warnings: the CLI prints them as notes unless --quiet (app/world.cpp).
    EXPECT_FALSE(any_contains(r.warnings, "assumed"));
}

TEST(UrdfImport, M2020VisualsArePerLinkWithTheLowResChassis) {
    const auto& r = m2020();
    ASSERT_TRUE(r.ok()) << all(r.errors);
    const RoverModel& m = *r.value;
    int per_link[6] = {};
    bool low_res = false;
    for (const RoverVisual& v : m.visuals) {
        per_link[int(v.link)]++;
        EXPECT_TRUE(fs::is_regular_file(v.mesh_path)) << v.mesh_path;
        low_res = low_res || v.mesh_path.find("CHASSIS_low_res.stl") != std::string::npos;
    }
    EXPECT_TRUE(low_res);
    EXPECT_EQ(per_link[int(VisualLink::RockerLeft)], 2);   // rocker + front steering
    EXPECT_EQ(per_link[int(VisualLink::RockerRight)], 2);
    EXPECT_EQ(per_link[int(VisualLink::BogieLeft)], 2);    // bogie + rear steering
    EXPECT_EQ(per_link[int(VisualLink::BogieRight)], 2);
    EXPECT_EQ(per_link[int(VisualLink::Wheel)], 6);
    // Missing meshes are warnings naming the file; the chassis' stand-in is said.
    EXPECT_TRUE(any_contains(r.warnings, "CHASSIS.gltf"));
    EXPECT_TRUE(any_contains(r.warnings, "Arm_LINK_1.gltf"));

    // Each wheel mesh, placed by its T_link_mesh, is centred on its wheel
    // centre with the wheel's radius: the mesh frame (RMECH) went through the
    // same one conversion as the joints.
    for (const RoverVisual& v : m.visuals) {
        if (v.link != VisualLink::Wheel) continue;
        const Loaded<MeshData> md = load_mesh(v.mesh_path);
        ASSERT_TRUE(md.ok()) << all(md.errors);
        Vec3 lo = Vec3::Constant(1e9), hi = Vec3::Constant(-1e9);
        for (const auto& p : md.value->positions) {
            const Vec3 q = (v.T_link_mesh * p.cast<double>().homogeneous()).head<3>();
            lo = lo.cwiseMin(q);
            hi = hi.cwiseMax(q);
        }
        expect_vec(0.5 * (lo + hi), m.wheels[v.wheel].centre_rover_m, 0.01, kWheelNames[v.wheel]);
        EXPECT_NEAR(0.5 * (hi.z() - lo.z()), m.wheel_radius_m, 0.02);  // tread without the grousers
    }
    // The low-res chassis (bounds x -1.73..1.29, z -0.72..0.59 in RMECH, z down)
    // lands above the wheels' bottom and below the mast, between the sides.
    for (const RoverVisual& v : m.visuals) {
        if (v.mesh_path.find("CHASSIS_low_res") == std::string::npos) continue;
        const Loaded<MeshData> md = load_mesh(v.mesh_path);
        ASSERT_TRUE(md.ok());
        Vec3 lo = Vec3::Constant(1e9), hi = Vec3::Constant(-1e9);
        for (const auto& p : md.value->positions) {
            const Vec3 q = (v.T_link_mesh * p.cast<double>().homogeneous()).head<3>();
            lo = lo.cwiseMin(q);
            hi = hi.cwiseMax(q);
        }
        EXPECT_GT(lo.z(), 0.0);  // belly above the wheel centres (0.55 m above ground)
        EXPECT_LT(hi.z(), 2.0);
        EXPECT_LT(hi.y(), m.wheels[1].centre_rover_m.y());
        EXPECT_GT(lo.y(), m.wheels[4].centre_rover_m.y());
    }
}

TEST(UrdfImport, ScenarioMayNameTheUrdfOrASidecar) {
    const auto direct = load_rover(kUrdf.string(), "");
    ASSERT_TRUE(direct.ok()) << all(direct.errors);
    const fs::path sidecar = fs::path(TRAVERSE_ASSETS_DIR) / "rovers/m2020.rover.json";
    const auto via = load_rover(sidecar.string(), "");
    ASSERT_TRUE(via.ok()) << all(via.errors);
    EXPECT_EQ(via.value->name, "m2020");
    for (int i = 0; i < kWheels; ++i)
        expect_vec(via.value->wheels[i].centre_rover_m, direct.value->wheels[i].centre_rover_m, 1e-12, "same geometry");
    // What the sidecar gives is no longer an assumption.
    const auto& notes = via.value->notes;
    EXPECT_FALSE(std::any_of(notes.begin(), notes.end(),
                             [](const std::string& n) { return n.find("rocker limits assumed") != n.npos; }));
}

// -------------------------------------------------------------- settle ----

TEST(UrdfSettle, M2020StandsLevelOnFlatGroundWithSixWheelsDown) {
    ASSERT_TRUE(m2020().ok());
    const RoverModel& m = *m2020().value;
    const Terrain t = build_or_die(tilted_plane(0.0, 0.0, 6.0, 0.25));
    for (double yaw_deg : {0.0, 63.0, 180.0}) {
        RoverState s;
        SettleScratch scratch;
        s.pose = {0.2, -0.1, deg_to_rad(yaw_deg)};
        s.z_m = 0.8;
        s.pitch_rad = 0.05;
        const SettleResult r = settle(m, t, s.pose, s, scratch);
        ASSERT_TRUE(r.converged) << yaw_deg;
        EXPECT_EQ(r.contacts, 6);
        EXPECT_NEAR(s.roll_rad, 0.0, 1e-6);
        EXPECT_NEAR(s.pitch_rad, 0.0, 1e-6);
        EXPECT_NEAR(s.rocker_rad, 0.0, 1e-6);
        EXPECT_NEAR(s.bogie_left_rad, 0.0, 1e-6);
        EXPECT_NEAR(s.bogie_right_rad, 0.0, 1e-6);
        EXPECT_NEAR(s.z_m, m.wheel_radius_m, 1e-6);
        for (const WheelContact& w : r.wheels) EXPECT_TRUE(w.in_contact);
        EXPECT_EQ(r.flags & (kFlagLiftOff | kFlagJointLimit | kFlagTiltLimit | kFlagUnstable), 0u);
    }
}

TEST(UrdfSettle, M2020AttitudeOnATiltedPlaneEqualsThePlane) {
    ASSERT_TRUE(m2020().ok());
    const RoverModel& m = *m2020().value;
    for (double slope_deg : {8.0, 20.0}) {
        const double uphill = deg_to_rad(120.0);
        const Terrain t = build_or_die(tilted_plane(deg_to_rad(slope_deg), uphill, 7.0, 0.35));
        const Vec3 n = Vec3(-std::tan(deg_to_rad(slope_deg)) * std::cos(uphill),
                            -std::tan(deg_to_rad(slope_deg)) * std::sin(uphill), 1.0)
                           .normalized();
        for (double yaw_deg : {0.0, 90.0, 120.0, 215.0, 300.0}) {
            RoverState s = initial_guess(m, t, {0.0, 0.0, deg_to_rad(yaw_deg)});
            SettleScratch scratch;
            const SettleResult r = settle(m, t, s.pose, s, scratch);
            ASSERT_TRUE(r.converged) << slope_deg << " " << yaw_deg;
            EXPECT_EQ(r.contacts, 6);
            const Vec3 z = R_site_rover(s).col(2);
            EXPECT_NEAR(std::acos(std::clamp(z.dot(n), -1.0, 1.0)), 0.0, 1e-6) << slope_deg << " " << yaw_deg;
            EXPECT_NEAR(s.rocker_rad, 0.0, 1e-6);
            EXPECT_NEAR(s.bogie_left_rad, 0.0, 1e-6);
            EXPECT_NEAR(s.bogie_right_rad, 0.0, 1e-6);
            const double along = std::tan(deg_to_rad(slope_deg)) * std::cos(deg_to_rad(yaw_deg) - uphill);
            EXPECT_NEAR(std::tan(s.pitch_rad), along, 1e-6);
        }
    }
}

// ----------------------------------------------- real terrain scenarios ----

namespace {
const char* kRealScenarios[] = {"curiosity-path-mer", "curiosity-path-m2020", "hirise-mountain-mer",
                                "hirise-mountain-m2020"};

const World& world(const std::string& name) {
    static std::map<std::string, World> cache;
    auto it = cache.find(name);
    if (it == cache.end()) {
        WorldOptions o;
        o.quiet = true;
        auto w = load_world((kScenarios / name / "scenario.json").string(), o);
        // A clean failure of the test that asked (gtest reports the
        // exception), not an abort: the scenarios read ../shared/data.
        if (!w) throw std::runtime_error("scenario " + name + " does not load (is " + test_scenes::kSharedData.string() + " there?)");
        it = cache.emplace(name, std::move(*w)).first;
    }
    return it->second;
}
}  // namespace

TEST(UrdfRealTerrain, RehearsalOverEachCompletes) {
    for (const char* name : kRealScenarios) {
        const World& w = world(name);
        const Rehearsal r = rehearse(w.rover, *w.terrain, w.sequence.commands, w.scenario.start);
        EXPECT_TRUE(r.completed) << name;
        EXPECT_EQ(r.not_converged, 0) << name;
        ASSERT_GT(r.samples.size(), 100u) << name;
        double wheel_m = 0.0;
        for (const Command& c : w.sequence.commands)
            if (c.kind == Command::Kind::Arc) wheel_m += std::abs(c.length_m);
        const Vec3 a = p_site_rover(r.samples.front().state), b = p_site_rover(r.samples.back().state);
        EXPECT_GT((b - a).norm(), 0.2 * wheel_m) << name;  // it went somewhere
        for (const Sample& s : r.samples) ASSERT_TRUE(p_site_rover(s.state).allFinite()) << name;
    }
}

// The parts follow their links: after a rehearsal step with the suspension
// articulated, each wheel mesh in the scene is centred on that wheel's centre
// from sim's forward kinematics.
TEST(UrdfRealTerrain, RenderedMeshesMoveWithTheSolvedSuspension) {
    const World& w = world("hirise-mountain-m2020");
    ASSERT_FALSE(w.rover.visuals.empty());
    RoverState s = initial_guess(w.rover, *w.terrain, w.scenario.start);
    s.rocker_rad = 0.15;
    s.bogie_left_rad = -0.2;
    s.bogie_right_rad = 0.25;
    const auto centres = wheel_centres(w.rover, s);
    for (const RoverVisual& v : w.rover.visuals) {
        if (v.link != VisualLink::Wheel) continue;
        const Loaded<MeshData> md = load_mesh(v.mesh_path);
        ASSERT_TRUE(md.ok());
        VisualMesh vm;
        vm.visual = v;
        vm.positions = md.value->positions;
        vm.normals = md.value->normals;
        vm.indices = md.value->indices;
        const std::vector<VisualMesh> one{vm};
        const SceneMesh sm = rover_mesh(w.rover, s, Vec3::Zero(), &one, 1.0f);
        Vec3 lo = Vec3::Constant(1e9), hi = Vec3::Constant(-1e9);
        for (const auto& p : sm.positions) {
            lo = lo.cwiseMin(p.cast<double>());
            hi = hi.cwiseMax(p.cast<double>());
        }
        EXPECT_LT((0.5 * (lo + hi) - centres[v.wheel]).norm(), 0.02) << kWheelNames[v.wheel];
    }
}

TEST(UrdfRealTerrain, RenderOfEachIsNotBlank) {
    unsetenv("DISPLAY");
    for (const char* name : {"curiosity-path-m2020", "hirise-mountain-m2020"}) {
        const World& w = world(name);
        const Rehearsal r = rehearse(w.rover, *w.terrain, w.sequence.commands, w.scenario.start);
        std::vector<VisualMesh> visuals;
        for (const RoverVisual& v : w.rover.visuals) {
            Loaded<MeshData> md = load_mesh(v.mesh_path);
            ASSERT_TRUE(md.ok()) << all(md.errors);
            VisualMesh vm;
            vm.visual = v;
            vm.positions = std::move(md.value->positions);
            vm.normals = std::move(md.value->normals);
            vm.indices = std::move(md.value->indices);
            visuals.push_back(std::move(vm));
        }
        SceneInputs in;
        in.terrain = &*w.terrain;
        in.rover = &w.rover;
        in.visual_meshes = &visuals;
        in.drives.push_back({&r, "no slip"});
        SceneOptions so;
        so.view = ViewKind::Chase;
        so.width_px = 160;
        so.height_px = 120;
        const Scene scene = build_scene(in, so);
        std::string err;
        auto ctx = OffscreenContext::create(160, 120, &err);
        ASSERT_TRUE(ctx) << err;
        GlRenderer gl;
        ASSERT_TRUE(gl.init(&err)) << err;
        const Image im = render_image(gl, scene, RenderOptions{160, 120, 1}, &err);
        gl.release();
        ASSERT_EQ(im.rgba.size(), size_t(160 * 120 * 4)) << err;
        // Not blank: many distinct colours, and a good share of pixels off the background.
        std::set<uint32_t> colours;
        int off_background = 0;
        const uint32_t bg = pack_rgba(scene.background);
        for (size_t i = 0; i < im.rgba.size(); i += 4) {
            uint32_t c;
            std::memcpy(&c, &im.rgba[i], 4);
            colours.insert(c >> 2 & 0x3f3f3f3f);
            off_background += (c | 0xff000000u) != (bg | 0xff000000u);
        }
        EXPECT_GT(colours.size(), 50u) << name;
        EXPECT_GT(off_background, 160 * 120 / 4) << name;
    }
}

// ------------------------------------------------------------- refusals ----

TEST(UrdfRefusal, MalformedUrdfSaysItIsNotValidUrdf) {
    const auto r = urdf_rover_from_string("<robot name=\"x\"><link name=\"a\"><visual>", "/tmp/broken.urdf");
    ASSERT_FALSE(r.ok());
    ASSERT_EQ(r.errors.size(), 1u);
    EXPECT_EQ(r.errors[0].file, "/tmp/broken.urdf");
    EXPECT_NE(r.errors[0].message.find("not a valid URDF"), std::string::npos) << r.errors[0].message;
    // A joint naming a link that does not exist is also refused, saying so.
    const auto j = urdf_rover_from_string(
        "<robot name=\"x\"><link name=\"a\"/><joint name=\"j\" type=\"fixed\"><parent link=\"a\"/>"
        "<child link=\"nope\"/></joint></robot>",
        "/tmp/dangling.urdf");
    ASSERT_FALSE(j.ok());
    EXPECT_NE(j.errors[0].message.find("not a valid URDF"), std::string::npos);
    EXPECT_NE(j.errors[0].message.find("nope"), std::string::npos) << j.errors[0].message;
}

TEST(UrdfRefusal, RobotArmIsNotARockerBogie) {
    // A three-joint arm: base -> shoulder (about y) -> elbow (about y) -> wrist (about z).
    const std::string arm = R"(<robot name="arm">
  <link name="base"/><link name="upper"/><link name="fore"/><link name="hand"/>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/>
    <origin xyz="0 0 0.3"/><axis xyz="0 1 0"/><limit lower="-1.5" upper="1.5" effort="1" velocity="1"/></joint>
  <joint name="elbow" type="revolute"><parent link="upper"/><child link="fore"/>
    <origin xyz="0.4 0 0"/><axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="wrist" type="continuous"><parent link="fore"/><child link="hand"/>
    <origin xyz="0.3 0 0"/><axis xyz="0 0 1"/></joint>
</robot>)";
    const auto r = urdf_rover_from_string(arm, "/tmp/arm.urdf");
    ASSERT_FALSE(r.ok());
    ASSERT_EQ(r.errors.size(), 1u);
    EXPECT_NE(r.errors[0].message.find("not a rocker-bogie"), std::string::npos) << r.errors[0].message;
    EXPECT_NE(r.errors[0].message.find("\"arm\""), std::string::npos) << r.errors[0].message;
}

namespace {
// A minimal rocker-bogie in ROS's convention (x forward, y left, z up), its
// meshes in a folder that does not exist.
std::string tiny_rover(const std::string& mesh_dir, const std::string& wheel_geometry = "") {
    std::string s = R"(<robot name="tiny">
  <link name="base_link"><visual><geometry><mesh filename=")" + mesh_dir + R"(/body.stl"/></geometry></visual></link>
)";
    for (const char* side : {"l", "r"}) {
        const std::string y = side == std::string("l") ? "0.3" : "-0.3";
        const std::string n(side);
        s += "  <link name=\"rocker_" + n + "\"><visual><geometry><mesh filename=\"package://tiny/meshes/rocker.dae\"/></geometry></visual></link>\n";
        s += "  <link name=\"bogie_" + n + "\"/>\n";
        for (const char* w : {"f", "m", "r"})
            s += "  <link name=\"wheel_" + n + w + "\"><visual><geometry>" +
                 (wheel_geometry.empty() ? "<mesh filename=\"" + mesh_dir + "/wheel.obj\"/>" : wheel_geometry) +
                 "</geometry></visual></link>\n";
        s += "  <joint name=\"rocker_" + n + "_joint\" type=\"revolute\"><parent link=\"base_link\"/><child link=\"rocker_" + n +
             "\"/><origin xyz=\"0.05 " + y + " 0.2\"/><axis xyz=\"0 1 0\"/><limit lower=\"-0.4\" upper=\"0.4\" effort=\"1\" velocity=\"1\"/></joint>\n";
        s += "  <joint name=\"bogie_" + n + "_joint\" type=\"revolute\"><parent link=\"rocker_" + n + "\"/><child link=\"bogie_" + n +
             "\"/><origin xyz=\"-0.25 0 -0.1\"/><axis xyz=\"0 1 0\"/><limit lower=\"-0.6\" upper=\"0.6\" effort=\"1\" velocity=\"1\"/></joint>\n";
        s += "  <joint name=\"wheel_" + n + "f_joint\" type=\"continuous\"><parent link=\"rocker_" + n + "\"/><child link=\"wheel_" + n +
             "f\"/><origin xyz=\"0.35 0 -0.2\"/><axis xyz=\"0 1 0\"/></joint>\n";
        s += "  <joint name=\"wheel_" + n + "m_joint\" type=\"continuous\"><parent link=\"bogie_" + n + "\"/><child link=\"wheel_" + n +
             "m\"/><origin xyz=\"0.2 0 -0.1\"/><axis xyz=\"0 1 0\"/></joint>\n";
        s += "  <joint name=\"wheel_" + n + "r_joint\" type=\"continuous\"><parent link=\"bogie_" + n + "\"/><child link=\"wheel_" + n +
             "r\"/><origin xyz=\"-0.2 0 -0.1\"/><axis xyz=\"0 1 0\"/></joint>\n";
    }
    return s + "</robot>\n";
}
}  // namespace

// Wheels described as cylinders (as most ROS rovers are): the radius and
// width are the cylinder's. (It was "cannot infer the wheel radius".)
TEST(UrdfImport, AWheelCylinderGivesTheRadiusAndWidth) {
    const auto r = urdf_rover_from_string(tiny_rover("no_such_meshes", R"(<cylinder radius="0.11" length="0.07"/>)"),
                                          "/tmp/traverse-tiny/tiny.urdf");
    ASSERT_TRUE(r.ok()) << all(r.errors);
    EXPECT_DOUBLE_EQ(r.value->wheel_radius_m, 0.11);
    EXPECT_DOUBLE_EQ(r.value->wheel_width_m, 0.07);
    bool said = false;
    for (const std::string& n : r.value->notes) said |= n.find("wheel radius 0.11 m from link wheel_lm's cylinder") != std::string::npos;
    EXPECT_TRUE(said);
    const auto sphere = urdf_rover_from_string(tiny_rover("no_such_meshes", R"(<sphere radius="0.09"/>)"),
                                               "/tmp/traverse-tiny/tiny.urdf");
    ASSERT_TRUE(sphere.ok()) << all(sphere.errors);
    EXPECT_DOUBLE_EQ(sphere.value->wheel_radius_m, 0.09);
}

TEST(UrdfRefusal, AllMeshesMissingIsOneClearWarningAndTheBoxRover) {
    const Json sidecar = {{"wheel_diameter_m", 0.1}};
    const auto r = urdf_rover_from_string(tiny_rover("no_such_meshes"), "/tmp/traverse-tiny/tiny.urdf", &sidecar,
                                          "/tmp/traverse-tiny/tiny.rover.json");
    ASSERT_TRUE(r.ok()) << all(r.errors);  // missing meshes never fail the import
    EXPECT_TRUE(r.value->visuals.empty());
    EXPECT_TRUE(any_contains(r.warnings, "none of the URDF's 9 visual meshes was found"));
    EXPECT_TRUE(any_contains(r.warnings, "built-in box geometry"));
    EXPECT_TRUE(any_contains(r.warnings, "no_such_meshes/wheel.obj"));  // and the files are named
    EXPECT_TRUE(any_contains(r.warnings, "meshes/rocker.dae"));
    // In that one warning: not one warning a mesh as well (docs/urdf.md).
    EXPECT_FALSE(any_contains(r.warnings, "mesh not found")) << all(r.warnings);
    // The geometry still imports (ROS convention: only the origin moves).
    const RoverModel& m = *r.value;
    expect_vec(m.wheels[0].centre_rover_m, Vec3(0.4, 0.3, 0.0), 1e-12, "lf");
    expect_vec(m.wheels[2].centre_rover_m, Vec3(-0.4, 0.3, 0.0), 1e-12, "lr");
    expect_vec(m.rocker_pivot_m[1], Vec3(0.05, -0.3, 0.2), 1e-12, "rocker r");
    expect_vec(m.joint_axis, Vec3(0, 1, 0), 1e-12, "axis");
    EXPECT_NEAR(rad_to_deg(m.rocker_max_rad), rad_to_deg(0.4), 1e-9);  // finite URDF limits are used
    // Without a navigation frame on the ground or a wheel mesh, the radius must be given.
    const auto no_radius = urdf_rover_from_string(tiny_rover("no_such_meshes"), "/tmp/traverse-tiny/tiny.urdf");
    ASSERT_FALSE(no_radius.ok());
    EXPECT_NE(no_radius.errors[0].message.find("wheel_diameter_m"), std::string::npos);
}
