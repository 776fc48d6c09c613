// Rover models: the built-in MER is a valid rocker-bogie with the published
// numbers, its JSON form reads back identically, and bad files say what is wrong.
#include "assets/rover_io.hpp"
#include "sim/settle.hpp"
#include "sim/synthetic_terrain.hpp"

#include <gtest/gtest.h>

using namespace traverse;

TEST(RoverModel, BuiltInMerIsAValidRockerBogie) {
    const RoverModel m = builtin_mer();
    EXPECT_TRUE(validate(m).empty());
    EXPECT_DOUBLE_EQ(m.wheel_radius_m, 0.13);
    EXPECT_NEAR(rad_to_deg(m.max_tilt_rad), 30.0, 1e-12);
    // The rover frame origin is midway between the middle wheel centres.
    const Vec3 mid = 0.5 * (m.wheels[1].centre_rover_m + m.wheels[4].centre_rover_m);
    EXPECT_NEAR(mid.norm(), 0.0, 1e-12);
    // Left and right are mirror images.
    for (int i = 0; i < 3; ++i) {
        const Vec3 l = m.wheels[i].centre_rover_m, r = m.wheels[i + 3].centre_rover_m;
        EXPECT_NEAR(l.x(), r.x(), 1e-12);
        EXPECT_NEAR(l.y(), -r.y(), 1e-12);
    }
}

TEST(RoverModel, BundledJsonEqualsTheBuiltIn) {
    const Loaded<RoverModel> r = load_rover(std::string(TRAVERSE_ASSETS_DIR) + "/rovers/mer.json", "");
    ASSERT_TRUE(r.ok()) << (r.errors.empty() ? "" : format(r.errors[0]));
    const RoverModel a = builtin_mer(), &b = *r.value;
    EXPECT_NEAR(a.wheel_radius_m, b.wheel_radius_m, 1e-12);
    for (int i = 0; i < kWheels; ++i) {
        EXPECT_NEAR((a.wheels[i].centre_rover_m - b.wheels[i].centre_rover_m).norm(), 0.0, 1e-12);
        EXPECT_EQ(a.wheels[i].link, b.wheels[i].link);
    }
    EXPECT_NEAR(a.bogie_max_rad, b.bogie_max_rad, 1e-12);
}

TEST(RoverModel, AnMslClassRoverFromJsonStandsOnATiltedPlane) {
    const Loaded<RoverModel> r = load_rover(std::string(TRAVERSE_ASSETS_DIR) + "/rovers/msl-like.json", "");
    ASSERT_TRUE(r.ok()) << (r.errors.empty() ? "" : format(r.errors[0]));
    EXPECT_DOUBLE_EQ(r.value->wheel_radius_m, 0.25);
    const Terrain t = build_or_die(tilted_plane(deg_to_rad(12.0), 1.0, 8.0, 0.4));
    SettleScratch scratch;
    RoverState s = initial_guess(*r.value, t, {0, 0, 2.0});
    const SettleResult res = settle(*r.value, t, s.pose, s, scratch);
    ASSERT_TRUE(res.converged);
    EXPECT_EQ(res.contacts, 6);
    EXPECT_NEAR(tilt_rad(s), deg_to_rad(12.0), 1e-6);
    for (const WheelContact& w : res.wheels) EXPECT_NEAR(w.gap_m, 0.0, 1e-5);
}

// JSON keeps only the last of two equal keys in an object: a field written
// twice (by hand, or by a tool that appends) silently lost its first value.
// Every JSON input is parsed by parse_json_text, which refuses it at the
// second key's line, with the object's path.
TEST(JsonText, ADuplicateKeyIsRefusedAtItsSecondPlace) {
    const Loaded<Json> j = parse_json_text("{\"a\": 1,\n \"b\": {\"x\": 1,\n  \"x\": 2}}", "in.json");
    ASSERT_FALSE(j.ok());
    ASSERT_EQ(j.errors.size(), 1u);
    EXPECT_EQ(j.errors[0].line, 3);
    EXPECT_EQ(j.errors[0].column, 3);
    EXPECT_EQ(j.errors[0].where, "/b");
    EXPECT_NE(j.errors[0].message.find("\"x\" appears twice in this object (first at line 2)"), std::string::npos)
        << j.errors[0].message;

    const Loaded<Json> in_array = parse_json_text(R"({"w": [{"x": 1}, {"y": "\"x\": 0", "x": 1, "x": 2}]})", "in.json");
    ASSERT_FALSE(in_array.ok());
    EXPECT_EQ(in_array.errors[0].where, "/w/1");
    EXPECT_EQ(in_array.errors[0].column, 44);  // the second "x" of element 1, not the string value's
    // A key spelled with an escape the second time is still a duplicate; no
    // line is given rather than a wrong one.
    const Loaded<Json> escaped = parse_json_text("{\"x\": 1,\n \"\\u0078\": 2}", "in.json");
    ASSERT_FALSE(escaped.ok());
    EXPECT_EQ(escaped.errors[0].line, 0);
    // Equal keys in different objects are not duplicates.
    EXPECT_TRUE(parse_json_text(R"({"a": {"x": 1}, "b": {"x": 2}, "c": [{"x": 1}, {"x": 2}], "x": 3})", "in.json").ok());
}

TEST(RoverModel, BadFilesNameTheFieldAndTheProblem) {
    auto error_of = [](const std::string& text) {
        Loaded<Json> j = parse_json_text(text, "rover.json");
        if (!j.ok()) return format(j.errors[0]);
        const Loaded<RoverModel> r = rover_from_json(*j.value, "rover.json");
        EXPECT_FALSE(r.ok()) << text;
        return r.errors.empty() ? std::string() : format(r.errors[0]);
    };
    const std::string wheels =
        R"("wheels": [{"link":"rocker","centre_m":[1,1,0]},{"link":"bogie","centre_m":[0,1,0]},)"
        R"({"link":"bogie","centre_m":[-1,1,0]},{"link":"rocker","centre_m":[1,-1,0]},)"
        R"({"link":"bogie","centre_m":[0,-1,0]},{"link":"bogie","centre_m":[-1,-1,0]}])";
    const std::string pivots = R"("rocker_pivot_m": [0.1, 0.9, 0.4], "bogie_pivot_m": [-0.5, 1, 0.2])";
    EXPECT_NE(error_of("{\"wheel_radius_m\": 0.2, " + pivots + "}").find("/wheels"), std::string::npos);
    EXPECT_NE(error_of("{" + pivots + ", " + wheels + "}").find("/wheel_radius_m"), std::string::npos);
    EXPECT_NE(error_of("{\"wheel_radius_m\": -1, " + pivots + ", " + wheels + "}").find("at /wheel_radius_m: wheel_radius_m must be"),
              std::string::npos);
    EXPECT_NE(error_of("{\"wheel_radius_m\": 0.2, \"limits_deg\": {\"bogie\": [30, -30]}, " + pivots + ", " + wheels + "}")
                  .find("at /limits_deg/bogie: bogie limits"),
              std::string::npos);
    EXPECT_NE(error_of("{\"wheel_radius_m\": 0.2, \"max_tilt_deg\": -5, " + pivots + ", " + wheels + "}")
                  .find("at /max_tilt_deg: max tilt"),
              std::string::npos);
    EXPECT_NE(error_of("{\"wheel_radius_m\": \"big\", " + pivots + ", " + wheels + "}").find("expected a number"),
              std::string::npos);
    // A wheel of no width (its footprint, slip and the drawing divide by it).
    EXPECT_NE(error_of("{\"wheel_radius_m\": 0.2, \"wheel_width_m\": 0, " + pivots + ", " + wheels + "}")
                  .find("at /wheel_width_m: the wheel width must be positive"),
              std::string::npos);
    EXPECT_NE(error_of("{\"wheel_radius_m\": 0.2,\n  " + pivots + ", }").find("rover.json:2:"), std::string::npos);
    EXPECT_NE(error_of("[1, 2]").find("JSON object"), std::string::npos);
    // All wheels on the rocker: not a rocker-bogie.
    std::string all_rocker = wheels;
    for (size_t p; (p = all_rocker.find("bogie")) != std::string::npos;) all_rocker.replace(p, 5, "rocker");
    EXPECT_NE(error_of("{\"wheel_radius_m\": 0.2, " + pivots + ", " + all_rocker + "}").find("both the rocker and the bogie"),
              std::string::npos);
    // A right wheel on the left (the rover's y points left): refused, named.
    std::string crossed = wheels;
    crossed.replace(crossed.find("[1,-1,0]"), 8, "[1,1,0]");
    EXPECT_NE(error_of("{\"wheel_radius_m\": 0.2, " + pivots + ", " + crossed + "}").find("at /wheels: wheel rf is a right wheel at y = 1"),
              std::string::npos);
    // A chassis box with no volume would clear every rock: refused like a collision box.
    for (const char* size : {"[1.05, 0.75, -0.26]", "[0, 0, 0]", "[1.05, -0.75, 0.26]"})
        EXPECT_NE(error_of("{\"wheel_radius_m\": 0.2, \"chassis\": {\"size_m\": " + std::string(size) + "}, " + pivots +
                           ", " + wheels + "}")
                      .find("at /chassis/size_m: chassis size must be positive"),
                  std::string::npos)
            << size;
}

// A misspelt key inside the chassis, a wheel or the limits would leave MER's
// value in place without a word (a chassis "size" for "size_m" kept MER's
// 26 cm body): each is warned at its path, as the top level's keys are.
TEST(RoverModel, AMisspeltNestedKeyIsWarnedAtItsPath) {
    const Loaded<Json> j = parse_json_text(
        R"({"wheel_radius_m": 0.2, "rocker_pivot_m": [0.1, 0.9, 0.4], "bogie_pivot_m": [-0.5, 1, 0.2],)"
        R"( "wheels": [{"link":"rocker","centre_m":[1,1,0],"tyre":"x"},{"link":"bogie","centre_m":[0,1,0]},)"
        R"({"link":"bogie","centre_m":[-1,1,0]},{"link":"rocker","centre_m":[1,-1,0]},)"
        R"({"link":"bogie","centre_m":[0,-1,0]},{"link":"bogie","centre_m":[-1,-1,0]}],)"
        R"( "chassis": {"centre_m": [0, 0, 0.75], "size": [1, 1, 1]}, "limits_deg": {"rocker": [-20, 20], "boogie": [-5, 5]}})",
        "rover.json");
    ASSERT_TRUE(j.ok());
    const Loaded<RoverModel> r = rover_from_json(*j.value, "rover.json");
    ASSERT_TRUE(r.ok());
    std::string all;
    for (const Diagnostic& d : r.warnings) all += format(d) + "\n";
    EXPECT_NE(all.find("at /chassis/size"), std::string::npos) << all;
    EXPECT_NE(all.find("at /wheels/0/tyre"), std::string::npos) << all;
    EXPECT_NE(all.find("at /limits_deg/boogie"), std::string::npos) << all;
    EXPECT_EQ(r.warnings.size(), 3u) << all;
}

TEST(RoverModel, UnknownBuiltInNameOrMissingFileIsAClearError) {
    const Loaded<RoverModel> r = load_rover("curiosity.json", "/nonexistent/");
    ASSERT_FALSE(r.ok());
    EXPECT_NE(r.errors[0].message.find("not found"), std::string::npos);
    // A name, not a path: the built-in names are case-blind, others are named in the error.
    const Loaded<RoverModel> upper = load_rover("MER", "/nonexistent/");
    ASSERT_TRUE(upper.ok());
    EXPECT_EQ(upper.value->wheel_radius_m, builtin_mer().wheel_radius_m);
    const Loaded<RoverModel> other = load_rover("curiosity", "/nonexistent/");
    ASSERT_FALSE(other.ok());
    EXPECT_NE(other.errors[0].message.find("no built-in rover is called \"curiosity\": the built-in is \"mer\""),
              std::string::npos)
        << other.errors[0].message;
}

TEST(RoverModel, VisualMeshesAreReadWithTheirLinkAndPlacement) {
    Json j = rover_to_json(builtin_mer());
    j["visuals"] = Json::parse(R"([
        {"link": "chassis", "mesh": "parts/body.obj", "translation_m": [0, 0, 0.3], "rpy_deg": [0, 0, 90], "scale": 0.5},
        {"link": "wheel", "wheel": "rm", "mesh": "/abs/wheel.stl"}])");
    const Loaded<RoverModel> r = rover_from_json(j, "/models/my_rover.json");
    ASSERT_TRUE(r.ok()) << (r.errors.empty() ? "" : format(r.errors[0]));
    ASSERT_EQ(r.value->visuals.size(), 2u);
    const RoverVisual& body = r.value->visuals[0];
    EXPECT_EQ(body.link, VisualLink::Chassis);
    EXPECT_EQ(body.mesh_path, "/models/parts/body.obj");  // relative to the model file
    // The mesh's x axis turns to the rover's y axis (yaw 90), halved, lifted 0.3 m.
    const Eigen::Vector4d p = body.T_link_mesh * Eigen::Vector4d(1, 0, 0, 1);
    EXPECT_NEAR(p.x(), 0.0, 1e-12);
    EXPECT_NEAR(p.y(), 0.5, 1e-12);
    EXPECT_NEAR(p.z(), 0.3, 1e-12);
    EXPECT_EQ(r.value->visuals[1].link, VisualLink::Wheel);
    EXPECT_EQ(r.value->visuals[1].wheel, 4);

    j["visuals"] = Json::parse(R"([{"link": "arm", "mesh": "a.obj"}])");
    const Loaded<RoverModel> bad = rover_from_json(j, "my_rover.json");
    ASSERT_FALSE(bad.ok());
    EXPECT_EQ(bad.errors[0].where, "/visuals/0/link");
}

// A joint axis along x or z is not a rocker-bogie's: refused at the field,
// with the lateral axis to give; 20 degrees off lateral is still read.
TEST(RoverModel, AJointAxisThatIsNotLateralIsRefused) {
    for (const Vec3& a : {Vec3(1, 0, 0), Vec3(0, 0, 1), Vec3(1, -1, 0)}) {
        Json j = rover_to_json(builtin_mer());
        j["joint_axis"] = {a.x(), a.y(), a.z()};
        const Loaded<RoverModel> r = rover_from_json(j, "rover.json");
        ASSERT_FALSE(r.ok()) << a.transpose();
        EXPECT_EQ(r.errors[0].where, "/joint_axis");
        EXPECT_NE(r.errors[0].message.find("not lateral"), std::string::npos) << r.errors[0].message;
        EXPECT_NE(r.errors[0].message.find("[0, -1, 0]"), std::string::npos) << r.errors[0].message;
    }
    Json j = rover_to_json(builtin_mer());
    j["joint_axis"] = {std::sin(deg_to_rad(20.0)), -std::cos(deg_to_rad(20.0)), 0.0};
    EXPECT_TRUE(rover_from_json(j, "rover.json").ok());
}

// A radius larger than half the distance between neighbouring wheels makes
// them overlap (a 5 m radius on a 2.1 m wheelbase was read without a word).
TEST(RoverModel, WheelsThatOverlapAreWarnedAtTheRadius) {
    Json j = rover_to_json(builtin_mer());
    const RoverModel mer = builtin_mer();
    const double apart = (mer.wheels[0].centre_rover_m - mer.wheels[1].centre_rover_m).norm();
    j["wheel_radius_m"] = 0.6 * apart;
    const Loaded<RoverModel> r = rover_from_json(j, "rover.json");
    ASSERT_TRUE(r.ok());
    bool said = false;
    for (const Diagnostic& w : r.warnings) said |= w.where == "/wheel_radius_m" && w.message.find("overlap") != std::string::npos;
    EXPECT_TRUE(said);
    j["wheel_radius_m"] = 0.45 * apart;
    const Loaded<RoverModel> fine = rover_from_json(j, "rover.json");
    ASSERT_TRUE(fine.ok());
    for (const Diagnostic& w : fine.warnings) EXPECT_EQ(w.message.find("overlap"), std::string::npos) << w.message;
}

// Read, but not as written: a joint axis whose length is not 1 (its
// direction is used) and middle wheels whose midpoint is not the frame's
// origin (poses would be of another point): each warned at its field.
TEST(RoverModel, ANonUnitJointAxisAndOffCentreMiddleWheelsAreWarned) {
    Json j = rover_to_json(builtin_mer());
    j["joint_axis"] = {0, -2, 0};
    j["wheels"][1]["centre_m"][0] = 0.2;
    j["wheels"][4]["centre_m"][0] = 0.2;
    const Loaded<RoverModel> r = rover_from_json(j, "rover.json");
    ASSERT_TRUE(r.ok());
    bool axis = false, middle = false;
    for (const Diagnostic& w : r.warnings) {
        axis |= w.where == "/joint_axis" && w.message.find("length 2") != std::string::npos;
        middle |= w.where == "/wheels" && w.message.find("midpoint is at (0.200, 0.000, 0.000)") != std::string::npos;
    }
    EXPECT_TRUE(axis);
    EXPECT_TRUE(middle);
    EXPECT_NEAR(r.value->joint_axis.y(), -1.0, 1e-12);
    // MER as built in: neither.
    const Loaded<RoverModel> mer = rover_from_json(rover_to_json(builtin_mer()), "mer.json");
    ASSERT_TRUE(mer.ok());
    EXPECT_TRUE(mer.warnings.empty()) << mer.warnings.front().message;
}
