// Every stop, violation and condition a rehearsal can report, each driven
// just inside and just outside its limit. Each limit is derived here from the
// rover's geometry (wheel radius, track, centre of mass, joint ranges) or from
// the scene (a zone's edge, a hole's edge), never copied from a run.
//
// Covered elsewhere, not repeated: tilt across a slope and its start-pose
// report (test_clearance.cpp, Events.*), high_centre just below and above the
// body's clearance (test_clearance.cpp).
#include "assets/model_io.hpp"
#include "assets/rover_io.hpp"
#include "sim/effects.hpp"
#include "sim/rehearsal.hpp"
#include "sim/settle.hpp"
#include "sim/synthetic_terrain.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <regex>
#include <string>
#include <vector>

namespace traverse {
namespace {

// The step sizes a verdict must not depend on (issue 10).
const double kSteps[] = {0.005, 0.01, 0.02, 0.05};

int count_code(const Rehearsal& r, const std::string& code) {
    int n = 0;
    for (const Event& e : r.events) n += e.code == code;
    return n;
}

int count_kind(const Rehearsal& r, Event::Kind kind) {
    int n = 0;
    for (const Event& e : r.events) n += e.kind == kind;
    return n;
}

const Event* find_code(const Rehearsal& r, const std::string& code) {
    for (const Event& e : r.events)
        if (e.code == code) return &e;
    return nullptr;
}

std::string codes(const Rehearsal& r) {
    std::string s;
    for (const Event& e : r.events) s += e.code + "@" + std::to_string(e.command) + " ";
    return s;
}

Rehearsal drive(const RoverModel& m, const Terrain& t, const std::vector<Command>& cmds, Pose2 start,
                double step_m = 0.01, const MotionEffects* fx = nullptr, const std::vector<Zone>* zones = nullptr) {
    RehearsalOptions o;
    o.step_m = step_m;
    o.effects = fx;
    o.keepout = zones;
    return rehearse(m, t, cmds, start, o);
}

// A profile z(x), a polyline of (x, z) points in increasing x, extruded along
// y over [y0, y1]. Two points with the same x make an exactly vertical face
// (a grid of heights could only lean it over one cell). Sloped segments are
// split every `dx` metres.
Terrain profile(const std::vector<Vec2>& xz, double y0 = -2.0, double y1 = 2.0, double dx = 0.05, double dy = 0.05) {
    std::vector<Vec2> stations{xz.front()};
    for (size_t i = 1; i < xz.size(); ++i) {
        const Vec2 a = xz[i - 1], b = xz[i];
        const int n = std::max(1, int(std::ceil((b.x() - a.x()) / dx - 1e-9)));
        for (int k = 1; k <= n; ++k) stations.push_back(a + (b - a) * double(k) / n);
    }
    const int ny = int(std::ceil((y1 - y0) / dy - 1e-9));
    TerrainMesh mesh;
    for (const Vec2& s : stations)
        for (int j = 0; j <= ny; ++j) mesh.vertices_m.emplace_back(s.x(), y0 + (y1 - y0) * j / ny, s.y());
    auto v = [&](size_t i, int j) { return uint32_t(i * (ny + 1) + j); };
    for (size_t i = 0; i + 1 < stations.size(); ++i)
        for (int j = 0; j < ny; ++j) {
            mesh.triangles.push_back({v(i, j), v(i + 1, j), v(i + 1, j + 1)});
            mesh.triangles.push_back({v(i, j), v(i + 1, j + 1), v(i, j + 1)});
        }
    return build_or_die(mesh);
}

// A vertical step of height h (negative: down) at x = x_edge.
Terrain vertical_step(double x_edge, double h) {
    return profile({{-3.0, 0.0}, {x_edge, 0.0}, {x_edge, h}, {6.0, h}});
}

double front_x(const RoverModel& m) { return m.wheels[0].centre_rover_m.x(); }
double rear_x(const RoverModel& m) { return m.wheels[2].centre_rover_m.x(); }

// Numbers with a length unit in a message, in metres ("0.16 m", "16 cm").
std::vector<double> lengths_in(const std::string& message) {
    std::vector<double> out;
    const std::regex re(R"(([0-9]+(?:\.[0-9]+)?)\s*(cm|m)\b)");
    for (auto it = std::sregex_iterator(message.begin(), message.end(), re); it != std::sregex_iterator(); ++it)
        out.push_back(std::stod((*it)[1].str()) * ((*it)[2].str() == "cm" ? 0.01 : 1.0));
    return out;
}

}  // namespace

// ---- blocked: a vertical step up --------------------------------------------
//
// The kinematic limit is the wheel radius r. A wheel rolling against a step of
// height h < r first touches its top edge below the wheel centre, so the
// contact direction has an upward component and driving on rolls the centre
// round the edge (a circle of radius r) onto the top. For h >= r the edge is
// level with or above the centre: the contact pushes straight back and
// nothing the suspension can do lifts the wheel. (MER's one-wheel-diameter
// climbing needs friction pushing the wheel up the face, which configuration
// kinematics does not model.) 0.8 r and 1.2 r keep the two cases clear of the
// limit itself, where the climb starts vertical.

TEST(Violations, AStepUpLowerThanTheWheelRadiusIsClimbedAtEveryStepSize) {
    const RoverModel m = builtin_mer();
    // Half a radius: each wheel alone could climb up to 0.91 r (kMaxClimbAngleRad),
    // but with the front wheels on the top and the rear ones on the floor
    // MER's bogie jams its middle wheels against a step of about 0.75 r
    // (Obstacles.*, docs/kinematics.md); 0.5 r is clear of both.
    const double r = m.wheel_radius_m, h = 0.5 * r, x_edge = 1.0;
    const Terrain t = vertical_step(x_edge, h);
    // Front wheels 1 m before the edge; 3.2 m of wheel travel brings the rear
    // wheels (0.6 m behind the origin) well past it.
    const Pose2 start{x_edge - 1.0 - front_x(m), 0.0, 0.0};
    for (double step : kSteps) {
        const Rehearsal d = drive(m, t, {arc_command(3.2)}, start, step);
        EXPECT_TRUE(d.completed) << "step " << step << ": " << codes(d);
        EXPECT_EQ(count_kind(d, Event::Kind::Stop), 0) << step << ": " << codes(d);
        EXPECT_EQ(count_code(d, "not_converged"), 0) << step << ": " << codes(d);
        if (d.samples.empty()) continue;
        const RoverState& end = d.samples.back().state;
        ASSERT_GT(end.pose.x_m + rear_x(m), x_edge + r) << "every wheel ends on the top";
        // All six on the upper level: exactly h higher, level again.
        EXPECT_NEAR(end.z_m - d.samples.front().state.z_m, h, 1e-4) << step;
        EXPECT_NEAR(end.pitch_rad, 0.0, 1e-4) << step;
        // Never through the step: every wheel centre at least (almost) r from the ground.
        for (const Sample& s : d.samples)
            for (const Vec3& c : wheel_centres(m, s.state)) {
                const SurfacePoint sp = t.closest_point(c, r);
                if (sp.found) { ASSERT_GT(sp.distance_m, r - 2e-3) << "step " << step << " at x " << s.state.pose.x_m; }
            }
    }
}

TEST(Violations, AStepUpHigherThanTheWheelRadiusStopsTheDriveOnceAtTheWall) {
    const RoverModel m = builtin_mer();
    const double r = m.wheel_radius_m, h = 1.2 * r, x_edge = 1.0;
    const Terrain t = vertical_step(x_edge, h);
    const Pose2 start{x_edge - 1.0 - front_x(m), 0.0, 0.0};
    for (double step : kSteps) {
        const Rehearsal d = drive(m, t, {arc_command(3.2)}, start, step);
        EXPECT_FALSE(d.completed) << step;
        EXPECT_EQ(count_kind(d, Event::Kind::Stop), 1) << step << ": " << codes(d);
        EXPECT_EQ(count_code(d, "blocked"), 1) << step << ": " << codes(d);
        if (const Event* e = find_code(d, "blocked")) {
            EXPECT_NEAR(e->at_m.x(), x_edge, 0.02) << "at the wall: " << step;
        }
        // Stopped with the front wheels against the face (centre r before it),
        // not through it and not short of it by more than a step.
        const auto c = wheel_centres(m, d.samples.back().state);
        for (int w : {0, 3}) {
            EXPECT_LT(c[w].x(), x_edge - r + 0.005) << kWheelNames[w] << " step " << step;
            EXPECT_GT(c[w].x(), x_edge - r - step - 1e-9) << kWheelNames[w] << " step " << step;
            EXPECT_LT(c[w].z(), h) << "the wheel did not end up on the top";
        }
    }
}

// ---- drop: a vertical step down ---------------------------------------------
//
// Rolling off a ledge of height h, the wheel centre circles the edge (radius
// r) until it is r above the floor, a horizontal distance sqrt(r^2 - (r-h)^2)
// past the edge: for h < r the two meet and the descent is continuous. For
// h > r the circle ends at the edge's level (h, a distance r past the edge)
// and the wheel falls h - r with no contact: the drive stops, and says how
// high the ledge is.

TEST(Violations, AStepDownLowerThanTheWheelRadiusIsDescendedAtEveryStepSize) {
    const RoverModel m = builtin_mer();
    const double r = m.wheel_radius_m, h = 0.8 * r, x_edge = 1.0;
    const Terrain t = vertical_step(x_edge, -h);
    const Pose2 start{x_edge - 1.0 - front_x(m), 0.0, 0.0};
    for (double step : kSteps) {
        const Rehearsal d = drive(m, t, {arc_command(3.2)}, start, step);
        EXPECT_TRUE(d.completed) << "step " << step << ": " << codes(d);
        EXPECT_EQ(count_kind(d, Event::Kind::Stop), 0) << step << ": " << codes(d);
        EXPECT_EQ(count_code(d, "not_converged"), 0) << step << ": " << codes(d);
        if (d.samples.empty()) continue;
        const RoverState& end = d.samples.back().state;
        ASSERT_GT(end.pose.x_m + rear_x(m), x_edge + r);
        EXPECT_NEAR(end.z_m - d.samples.front().state.z_m, -h, 1e-4) << step;
        // Continuous: rolling round the edge the centre moves on a circle of
        // radius r, at most 1 / cos(theta) times as fast as the rover, theta
        // the contact's angle from below when the wheel meets the floor,
        // cos(theta) = (r - h) / r. Nothing moves faster than that.
        const double fastest = r / (r - h);
        for (size_t i = 1; i < d.samples.size(); ++i) {
            const auto a = wheel_centres(m, d.samples[i - 1].state), b = wheel_centres(m, d.samples[i].state);
            for (int w = 0; w < kWheels; ++w)
                ASSERT_LT((b[w] - a[w]).norm(), 1.2 * fastest * step + 1e-3) << step << " sample " << i;
        }
    }
}

TEST(Violations, AStepDownHigherThanTheWheelRadiusStopsWithOneDropThatGivesItsHeight) {
    const RoverModel m = builtin_mer();
    const double r = m.wheel_radius_m, h = 1.2 * r, x_edge = 1.0;
    const Terrain t = vertical_step(x_edge, -h);
    const Pose2 start{x_edge - 1.0 - front_x(m), 0.0, 0.0};
    for (double step : kSteps) {
        const Rehearsal d = drive(m, t, {arc_command(3.2)}, start, step);
        EXPECT_FALSE(d.completed) << step;
        EXPECT_EQ(count_kind(d, Event::Kind::Stop), 1) << step << ": " << codes(d);
        const Event* e = find_code(d, "drop");
        ASSERT_NE(e, nullptr) << step << ": " << codes(d);
        EXPECT_NEAR(e->at_m.x(), x_edge, 0.02 + step) << "at the ledge: " << step;
        // The message gives the ledge's real height (not the one-step jump).
        bool says_height = false;
        for (double v : lengths_in(e->message)) says_height |= std::abs(v - h) < 0.01;
        EXPECT_TRUE(says_height) << e->message;
        // Stopped at the edge: the front wheels have not gone down.
        const auto c = wheel_centres(m, d.samples.back().state);
        for (int w : {0, 3}) EXPECT_LT(c[w].x(), x_edge + r + step) << step;
    }
}

// ---- unstable: the centre of mass leaves the support polygon ----------------
//
// On a plane of slope theta with the suspension at rest, the contacts lie one
// radius below the wheel centres and the centre of mass sits H = r + com_z
// above the plane. Its vertical through it meets the plane H tan(theta)
// downhill of its foot on the plane's normal. Across the slope the support
// edge is the downhill wheels' line, half_track from the centre line; facing
// uphill it is the rear axle, com_x - rear_x behind the centre of mass.

TEST(Violations, TheCentreOfMassOutsideTheSupportPolygonIsUnstable) {
    const RoverModel m = builtin_mer();
    const double H = m.wheel_radius_m + m.centre_of_mass_m.z();
    const double half_track = m.wheels[0].centre_rover_m.y();
    struct Case {
        const char* what;
        double yaw_deg;   // on a plane rising to the north
        double limit_deg;
    };
    const Case cases[] = {
        {"across the slope", 0.0, rad_to_deg(std::atan((half_track - std::abs(m.centre_of_mass_m.y())) / H))},
        {"facing uphill", 90.0, rad_to_deg(std::atan((m.centre_of_mass_m.x() - rear_x(m)) / H))},
    };
    for (const Case& c : cases) {
        ASSERT_GT(c.limit_deg, 45.0) << "MER is statically stable far beyond its 30-degree tilt limit";
        for (double off : {-1.0, 1.0}) {
            const double slope = c.limit_deg + off;
            const Terrain t = build_or_die(tilted_plane(deg_to_rad(slope), deg_to_rad(90.0), 5.0, 0.25));
            const Rehearsal d = drive(m, t, {arc_command(0.2)}, {0, 0, deg_to_rad(c.yaw_deg)});
            EXPECT_TRUE(d.completed) << c.what << " " << slope;
            EXPECT_EQ(count_code(d, "tilt"), 1) << c.what << " " << slope << " is over the 30-degree tilt limit";
            const bool unstable = off > 0;
            EXPECT_EQ(count_code(d, "unstable"), unstable ? 1 : 0) << c.what << " at " << slope << " deg, limit "
                                                                  << c.limit_deg << ": " << codes(d);
            for (const Sample& s : d.samples)
                EXPECT_EQ((s.flags & kFlagUnstable) != 0, unstable) << c.what << " " << slope;
            if (const Event* e = find_code(d, "unstable")) {
                EXPECT_EQ(e->kind, Event::Kind::Violation);
                EXPECT_EQ(e->command, -1) << "unstable from the start pose";
            }
        }
    }
}

// ---- tilt: the pitch route ---------------------------------------------------
// test_clearance.cpp checks tilt across a slope (roll). Facing uphill and
// diagonally the tilt comes from pitch, and from both: the plane's slope
// whatever the heading.
TEST(Violations, TiltFromPitchOrFromBothIsTheSlopeWhateverTheHeading) {
    const RoverModel m = builtin_mer();
    const double limit = rad_to_deg(m.max_tilt_rad);
    for (double yaw_deg : {90.0, 45.0, 210.0})
        for (double off : {-0.3, 0.3}) {
            const Terrain t = build_or_die(tilted_plane(deg_to_rad(limit + off), deg_to_rad(90.0), 5.0, 0.25));
            const Rehearsal d = drive(m, t, {arc_command(0.3)}, {0, 0, deg_to_rad(yaw_deg)});
            EXPECT_TRUE(d.completed);
            EXPECT_EQ(count_code(d, "tilt"), off > 0 ? 1 : 0) << yaw_deg << " " << off << ": " << codes(d);
            EXPECT_NEAR(rad_to_deg(tilt_rad(d.samples.back().state)), limit + off, 1e-4);
        }
}

// ---- joint_limit and lift_off -----------------------------------------------
//
// A rocker-bogie keeps six wheels down on any ground its joints can follow;
// a wheel leaves the ground exactly when the ground asks a joint for more than
// its range. The scene is built from a state: six flat plateaus, one under
// each wheel at the height that state puts it, borders midway between wheels.
// That state meets all six contacts and (six equations, six unknowns) is the
// answer; with its joint 1.5 degrees inside the range nothing is at a limit,
// 1.5 degrees outside the joint stops at its limit and a wheel hangs.

namespace {

Terrain plateaus_for(const RoverModel& m, const RoverState& s) {
    const auto c = wheel_centres(m, s);
    const double r = m.wheel_radius_m;
    return build_or_die(grid_mesh(-2, -2, 200, 200, 0.02, [c, r](double x, double y) {
        const int side = y >= 0 ? 0 : 3;
        const double front_mid = 0.5 * (c[side].x() + c[side + 1].x());
        const double mid_rear = 0.5 * (c[side + 1].x() + c[side + 2].x());
        const int w = side + (x > front_mid ? 0 : x > mid_rear ? 1 : 2);
        return c[w].z() - r;
    }));
}

struct JointCase {
    const char* joint;
    double limit_rad;
    double RoverState::*angle;
};

}  // namespace

TEST(Violations, AJointLimitAndALiftedWheelComeExactlyWhenTheGroundAsksMoreThanTheRange) {
    const RoverModel m = builtin_mer();
    const JointCase cases[] = {
        {"left bogie, front up", m.bogie_max_rad, &RoverState::bogie_left_rad},
        {"left bogie, front down", m.bogie_min_rad, &RoverState::bogie_left_rad},
        {"rocker, left front up", m.rocker_max_rad, &RoverState::rocker_rad},
        {"rocker, left front down", m.rocker_min_rad, &RoverState::rocker_rad},
    };
    for (const JointCase& c : cases)
        for (double off_deg : {-1.5, 1.5}) {
            // off > 0: beyond the limit (away from zero).
            const double angle = c.limit_rad + (c.limit_rad > 0 ? 1 : -1) * deg_to_rad(off_deg);
            RoverState target;
            target.z_m = 0.5;
            target.*c.angle = angle;
            const Terrain t = plateaus_for(m, target);
            const Rehearsal d = drive(m, t, {turn_command(0.0, false)}, target.pose);
            ASSERT_FALSE(d.samples.empty());
            const Sample& s = d.samples.front();
            const bool beyond = off_deg > 0;
            SCOPED_TRACE(std::string(c.joint) + (beyond ? ", beyond the limit" : ", inside the limit"));
            EXPECT_EQ(count_code(d, "joint_limit"), beyond ? 1 : 0) << codes(d);
            EXPECT_EQ(count_code(d, "lift_off"), beyond ? 1 : 0) << codes(d);
            EXPECT_EQ(count_code(d, "not_converged"), 0) << codes(d);
            EXPECT_EQ(s.contact_mask == 0x3f, !beyond) << int(s.contact_mask);
            if (!beyond) {
                // The answer is the state the ground was built from.
                EXPECT_NEAR(s.state.*c.angle, angle, 1e-5);
                EXPECT_NEAR(s.state.z_m, target.z_m, 1e-5);
                EXPECT_NEAR(s.state.roll_rad, 0.0, 1e-5);
                EXPECT_NEAR(s.state.pitch_rad, 0.0, 1e-5);
            } else {
                EXPECT_NEAR(s.state.*c.angle, c.limit_rad, 1e-9) << "held at its limit";
                EXPECT_GE(__builtin_popcount(s.contact_mask), 4) << "one or two wheels hang, the rest stand";
            }
            for (const Event& e : d.events)  // (a violation still on at the end is summed up at the drive's end)
                if (!e.at_drive_end) EXPECT_EQ(e.command, -1) << e.code << " is the start pose's";
        }
}

// ---- hole and off_terrain ------------------------------------------------------
//
// A wheel is over a hole when its centre's x-y has no terrain under it; the
// rover is off the terrain when its reference point has none. Each drive ends
// 1 cm before or 1 cm past the edge; on level ground the wheel distance is
// the horizontal distance, so the end is known exactly.

TEST(Violations, AWheelOverAHoleStopsTheDriveWhenItsCentreCrossesTheEdge) {
    const RoverModel m = builtin_mer();
    const double x_hole = 2.0, y_wheel = m.wheels[0].centre_rover_m.y();
    // A 0.6 x 0.5 m hole on the left wheels' track, its near edge at x = 2 (a cell border).
    const Terrain t = build_or_die(grid_mesh(-3, -3, 120, 120, 0.05, [](double, double) { return 0.0; },
                                             [&](double x, double y) {
                                                 return !(x > x_hole && x < x_hole + 0.6 && std::abs(y - y_wheel) < 0.25);
                                             }));
    const Pose2 start{0.0, 0.0, 0.0};
    const double to_edge = x_hole - front_x(m);
    const Rehearsal before = drive(m, t, {arc_command(to_edge - 0.01)}, start);
    EXPECT_TRUE(before.completed) << codes(before);
    EXPECT_EQ(count_code(before, "hole"), 0);
    const Rehearsal past = drive(m, t, {arc_command(to_edge + 0.01)}, start);
    EXPECT_FALSE(past.completed);
    ASSERT_EQ(count_code(past, "hole"), 1) << codes(past);
    EXPECT_EQ(count_kind(past, Event::Kind::Stop), 1);
    const Event& e = *find_code(past, "hole");
    EXPECT_EQ(e.command, 0);
    EXPECT_NE(e.message.find("lf"), std::string::npos) << "names the wheel: " << e.message;
    EXPECT_GT(e.at_m.x(), x_hole);
    EXPECT_LE(e.at_m.x(), x_hole + 0.01 + 1e-9) << "the first step with the centre over the hole";
    EXPECT_NEAR(e.at_m.y(), y_wheel, 1e-6);
}

TEST(Violations, TheRoverCentreOverAHoleIsOffTheTerrain) {
    const RoverModel m = builtin_mer();
    // A 0.3 m square hole on the centre line: the wheels (0.53 m either side) pass beside it.
    const double x_hole = 2.0;
    const Terrain t = build_or_die(grid_mesh(-3, -3, 120, 120, 0.05, [](double, double) { return 0.0; },
                                             [&](double x, double y) {
                                                 return !(x > x_hole && x < x_hole + 0.3 && std::abs(y) < 0.15);
                                             }));
    const Rehearsal before = drive(m, t, {arc_command(x_hole - 0.01)}, {0, 0, 0});
    EXPECT_TRUE(before.completed) << codes(before);
    EXPECT_EQ(count_code(before, "off_terrain"), 0);
    const Rehearsal past = drive(m, t, {arc_command(x_hole + 0.01)}, {0, 0, 0});
    EXPECT_FALSE(past.completed);
    ASSERT_EQ(count_code(past, "off_terrain"), 1) << codes(past);
    EXPECT_EQ(count_kind(past, Event::Kind::Stop), 1);
    EXPECT_GT(past.samples.back().state.pose.x_m, x_hole);
    EXPECT_LE(past.samples.back().state.pose.x_m, x_hole + 0.01 + 1e-9);
    // Inside the map, wheels on the ground: the message says it is a gap, not the map's edge.
    EXPECT_NE(find_code(past, "off_terrain")->message.find("over a gap in the terrain"), std::string::npos)
        << find_code(past, "off_terrain")->message;
    // Starting over it, it is the start's problem.
    const Rehearsal at_start = drive(m, t, {arc_command(1.0)}, {x_hole + 0.15, 0, 0});
    ASSERT_EQ(count_code(at_start, "off_terrain"), 1) << codes(at_start);
    EXPECT_EQ(find_code(at_start, "off_terrain")->command, -1);
    EXPECT_EQ(at_start.samples.size(), 1u);
}

// Side on to the map's edge, the right wheels past it: the rover stays on
// its wheels and the drive stops with the wheel off the edge. The heights
// are a 7 x 5 node corner of the Gale crater DEM (1 m cells, its south
// edge), the start 0.3 m north of the last row as a tester placed it there:
// with only the left wheels on the ground the settle's descent rolled the
// rover onto its back (roll 180 degrees, reported as a tilt violation).
TEST(Violations, ARoverSideOnAtTheMapsEdgeStaysOnItsWheels) {
    const RoverModel m = builtin_mer();
    const double z[5][7] = {
        {-4443.121, -4443.217, -4443.332, -4443.471, -4443.628, -4443.786, -4443.922},
        {-4443.244, -4443.330, -4443.438, -4443.573, -4443.728, -4443.881, -4444.012},
        {-4443.401, -4443.480, -4443.580, -4443.706, -4443.850, -4443.989, -4444.100},
        {-4443.583, -4443.662, -4443.760, -4443.880, -4444.004, -4444.113, -4444.192},
        {-4443.781, -4443.852, -4443.936, -4444.035, -4444.137, -4444.223, -4444.277}};
    HeightGrid g;
    g.cols = 7;
    g.rows = 5;
    g.x0_m = -2.5;
    g.y0_m = 3.7;  // the last row at y = -0.3
    for (const auto& row : z) g.z_m.insert(g.z_m.end(), row, row + 7);
    g.valid.assign(g.z_m.size(), 1);
    std::string err;
    const std::optional<Terrain> t = Terrain::build(g, &err);
    ASSERT_TRUE(t) << err;
    for (const double yaw_deg : {0.0, 180.0}) {  // the right side out, then the left
        const Rehearsal r = drive(m, *t, {turn_command(90.0, false), arc_command(1.0)}, {0.0, 0.0, deg_to_rad(yaw_deg)});
        for (const Sample& s : r.samples) {
            ASSERT_LT(std::abs(rad_to_deg(s.state.roll_rad)), 45.0) << "heading " << yaw_deg;
            ASSERT_LT(std::abs(rad_to_deg(s.state.pitch_rad)), 45.0) << "heading " << yaw_deg;
        }
        EXPECT_FALSE(r.completed);
        const Event& stop = r.events.back();
        EXPECT_TRUE(stop.code == "off_terrain" || stop.code == "hole") << codes(r);
        EXPECT_NE(stop.message.find("off the edge"), std::string::npos) << stop.message;
    }
}

// ---- keepout -------------------------------------------------------------------

namespace {
// A keep-out square x 2..3, y -1..1, on level ground.
Zone rock_garden() {
    Zone z;
    z.name = "rock garden";
    z.parts.push_back({{{2, -1}, {3, -1}, {3, 1}, {2, 1}}, {}});
    update_bounds(z);
    return z;
}
}  // namespace

TEST(Violations, AKeepOutZoneHaltsTheRoverWhenItsCentreCrossesTheEdge) {
    const RoverModel m = builtin_mer();
    const Terrain t = build_or_die(tilted_plane(0.0, 0.0, 6.0, 0.5));
    const std::vector<Zone> zones = {rock_garden()};
    const Rehearsal before = drive(m, t, {arc_command(1.99)}, {0, 0, 0}, 0.01, nullptr, &zones);
    EXPECT_TRUE(before.completed);
    EXPECT_EQ(count_code(before, "keepout"), 0);
    const Rehearsal past = drive(m, t, {arc_command(2.01), arc_command(1.0)}, {0, 0, 0}, 0.01, nullptr, &zones);
    EXPECT_FALSE(past.completed);
    ASSERT_EQ(count_code(past, "keepout"), 1) << codes(past);
    const Event& e = *find_code(past, "keepout");
    EXPECT_EQ(e.kind, Event::Kind::Violation);
    EXPECT_EQ(e.command, 0);
    EXPECT_NE(e.message.find("rock garden"), std::string::npos);
    EXPECT_GE(e.at_m.x(), 2.0);
    EXPECT_LE(e.at_m.x(), 2.01 + 1e-9);
    // Approached along the other axis, the same edge rule: entering through y = -1.
    const Rehearsal side = drive(m, t, {arc_command(0.52)}, {2.5, -1.5, kPi / 2}, 0.01, nullptr, &zones);
    ASSERT_EQ(count_code(side, "keepout"), 1) << codes(side);
    EXPECT_GE(side.samples.back().state.pose.y_m, -1.0);
    EXPECT_LE(side.samples.back().state.pose.y_m, -0.99 + 1e-9);
}

// The halt is where the centre crosses the edge, at every step size: the
// entering step is cut there (to 0.1 mm), and the stop sample's distance,
// time and progress are those of the part of the step driven. On level
// ground the centre advances the wheel distance exactly, so the edge at x = 2
// is reached after 2 m (time 2 m / the drive speed).
TEST(Violations, AKeepOutHaltIsWhereTheCentreEntersAtEveryStepSize) {
    const RoverModel m = builtin_mer();
    const Terrain t = build_or_die(tilted_plane(0.0, 0.0, 6.0, 0.5));
    const std::vector<Zone> zones = {rock_garden()};
    for (double step : {0.005, 0.01, 0.03, 0.07}) {
        SCOPED_TRACE("step " + std::to_string(step));
        const Rehearsal r = drive(m, t, {arc_command(2.55)}, {0.013, 0, 0}, step, nullptr, &zones);
        ASSERT_EQ(count_code(r, "keepout"), 1) << codes(r);
        const Sample& s = r.samples.back();
        EXPECT_GE(s.state.pose.x_m, 2.0);
        EXPECT_LE(s.state.pose.x_m, 2.0 + 2e-4);
        EXPECT_NEAR(s.wheel_distance_m, 2.0 - 0.013, 2e-4);
        EXPECT_NEAR(s.time_s, (2.0 - 0.013) / m.drive_speed_mps, 2e-4 / m.drive_speed_mps);
        EXPECT_NEAR(s.progress, (2.0 - 0.013) / 2.55, 1e-4);
        // The sample before is a whole step back, outside.
        EXPECT_LT(r.samples[r.samples.size() - 2].state.pose.x_m, 2.0);
    }
}

// ---- effects: an implausible step ---------------------------------------------
//
// The rehearsal refuses an effects step that moves the rover more than ten
// times the commanded step plus 5 cm (sim/rehearsal.cpp, apply_effects). A
// custom along_rate k adds k metres per metre of wheel travel: on level
// ground a 1 cm step moves (1 + k) cm, so the bound is k = 14.

namespace {
std::shared_ptr<EffectsModel> along_rate(double k) {
    const std::string json = R"({"effects": [{"effect": "custom", "name": "push", "target": "along_rate",
        "formula": "k", "params": {"k": )" + std::to_string(k) + "}}]}";
    Loaded<LoadedModel> lm = load_model_text(json, "model.json");
    EXPECT_TRUE(lm.ok()) << (lm.errors.empty() ? std::string("?") : format(lm.errors[0]));
    return lm.ok() ? lm.value->model : nullptr;
}
}  // namespace

TEST(Violations, AnEffectsStepBeyondThePlausibleBoundStopsTheDrive) {
    const RoverModel m = builtin_mer();
    const Terrain t = build_or_die(tilted_plane(0.0, 0.0, 6.0, 0.5));
    const double bound_k = (10.0 * 0.01 + 0.05) / 0.01 - 1.0;  // 14
    auto inside = along_rate(bound_k - 1.0), outside = along_rate(bound_k + 1.0);
    ASSERT_TRUE(inside && outside);
    const Rehearsal a = drive(m, t, {arc_command(0.1)}, {0, 0, 0}, 0.01, inside.get());
    EXPECT_TRUE(a.completed) << codes(a);
    EXPECT_EQ(count_code(a, "effects"), 0);
    EXPECT_NEAR(a.samples.back().state.pose.x_m, 0.1 * bound_k, 1e-9) << "ten steps of (1 + 13) cm";
    const Rehearsal b = drive(m, t, {arc_command(0.1)}, {0, 0, 0}, 0.01, outside.get());
    EXPECT_FALSE(b.completed);
    ASSERT_EQ(count_code(b, "effects"), 1) << codes(b);
    EXPECT_EQ(find_code(b, "effects")->kind, Event::Kind::Stop);
    EXPECT_EQ(b.samples.size(), 1u) << "refused before the first step moved the rover";
}

// ---- turn_not_converged ----------------------------------------------------------
//
// An absolute TURN closes the loop on heading; it gives up once the effects
// leave it turning less than a quarter of each commanded step (docs/effects.md).
// turn_slip's fraction f leaves 1 - f of each step: 0.3 of it turns, 0.2 does not.

TEST(Violations, AnAbsoluteTurnGivesUpWhenSlipLeavesLessThanAQuarterOfEachStep) {
    const RoverModel m = builtin_mer();
    const Terrain t = build_or_die(tilted_plane(0.0, 0.0, 6.0, 0.5));
    for (double achieved : {0.3, 0.2}) {
        Loaded<LoadedModel> lm = load_model_text(
            R"({"effects": [{"effect": "turn_slip", "params": {"fraction": )" + std::to_string(1.0 - achieved) + "}}]}",
            "model.json");
        ASSERT_TRUE(lm.ok());
        const Rehearsal d = drive(m, t, {turn_command(90.0, true)}, {0, 0, 0}, 0.01, lm.value->model.get());
        if (achieved > 0.25) {
            EXPECT_TRUE(d.completed) << codes(d);
            EXPECT_NEAR(wrap_angle_rad(d.samples.back().state.pose.yaw_rad - kPi / 2), 0.0, 1e-6);
            EXPECT_EQ(count_code(d, "turn_not_converged"), 0);
        } else {
            EXPECT_FALSE(d.completed);
            ASSERT_EQ(count_code(d, "turn_not_converged"), 1) << codes(d);
            EXPECT_EQ(find_code(d, "turn_not_converged")->command, 0);
        }
    }
}

}  // namespace traverse
