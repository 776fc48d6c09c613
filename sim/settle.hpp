// Configuration kinematics (the seed paper's equations 1-5): for a commanded
// horizontal pose (x, y, yaw), solve the six wheel-terrain contact equations
// -- wheel centre at one wheel radius from the surface -- for the dependent
// coordinates z, roll, pitch, the rocker (with the differential: right = -left)
// and both bogies.
//
// Method: Gauss-Newton on the weighted contact residuals with an analytic
// Jacobian, a small Levenberg damping (which holds a joint that no contact
// constrains, e.g. a bogie whose wheel hangs over a hole), a backtracking line
// search on the weighted squared residual, and joint limits as an active set.
// A wheel whose contact cannot be met together with the others (a joint at its
// limit, a wheel over a ditch) is relaxed: its weight goes to zero when it is
// the one that would have to be pulled down to the ground, and it is brought
// back when probing shows it would penetrate. Always warm-started from the
// state passed in.
#pragma once

#include "sim/rover_model.hpp"
#include "sim/terrain.hpp"

#include <array>
#include <cstdint>

namespace traverse {

// Per-pose flags (trajectory.csv's flags column).
enum PoseFlag : uint32_t {
    kFlagLiftOff = 1u << 0,      // at least one wheel not in contact
    kFlagJointLimit = 1u << 1,   // rocker or a bogie at its limit
    kFlagTiltLimit = 1u << 2,    // tilt above the model's maximum static tilt
    kFlagKeepOut = 1u << 3,      // reference point inside a keep-out zone
    kFlagOffTerrain = 1u << 4,   // a wheel or the reference point has no terrain under it
    kFlagNotConverged = 1u << 5, // the contact equations could not be solved
    kFlagUnstable = 1u << 6,     // centre of mass outside the support polygon
    kFlagHighCentre = 1u << 7,   // the body touches or enters the terrain (sim/clearance.hpp)
};

struct SettleOptions {
    double tolerance_m = 1e-6;     // contact residual accepted as touching
    double contact_gap_m = 1e-3;   // a relaxed wheel closer than this counts as touching
    double search_m = 0.05;        // exact wheel-surface distance within radius + this; beyond, the
                                   // wheel falls towards the ground below it (cold starts)
    int max_iterations = 40;       // per solve; a settle that runs out before meeting its contacts
                                   // tries once more with ten times as many (sim/settle.cpp)
    // A line-search trial that moves a wheel's centre less than this from the
    // evaluation it starts from measures it against the triangle found there
    // instead of searching again: a contact that moves onto a neighbouring
    // triangle within so small a move is off by less than the move (0: always
    // search; the accuracy against that is tested, Settle.*ReusedContacts*).
    double reuse_contact_m = 1e-3;
};

struct WheelContact {
    Vec3 centre_m{0, 0, 0};   // wheel centre, site frame
    Vec3 point_m{0, 0, 0};    // closest surface point (valid when has_surface)
    Vec3 normal{0, 0, 1};     // contact direction, unit: from the closest surface point towards the wheel
                              // centre (what the solver moves along). Not the terrain's slope: on an edge
                              // it points anywhere round the wheel (the effects read the contact plane, sim/effects.cpp)
    double gap_m = 0.0;       // distance(centre, surface) - wheel radius; > 0 above ground
    bool has_surface = false; // terrain found within the search distance
    bool in_contact = false;
};

struct SettleResult {
    bool converged = false;
    int iterations = 0;  // every solve and descent summed (the retry and the contact-set
                         // search included), so it may exceed SettleOptions::max_iterations
    int contacts = 0;
    uint32_t flags = 0;
    double max_residual_m = 0.0;  // over wheels in contact
    std::array<WheelContact, kWheels> wheels{};
};

// Scratch kept between settles of one drive: the per-wheel terrain caches.
struct SettleScratch {
    std::array<ContactCache, kWheels> caches;
};

// Wheel centres (site frame) of a state, by forward kinematics.
std::array<Vec3, kWheels> wheel_centres(const RoverModel& model, const RoverState& state);

// A first guess for a cold start: heights under the wheels, a plane fitted through them.
RoverState initial_guess(const RoverModel& model, const Terrain& terrain, Pose2 pose);

// Settles the rover at the commanded pose, starting from (and writing back to) state.
SettleResult settle(const RoverModel& model, const Terrain& terrain, Pose2 commanded,
                    RoverState& state, SettleScratch& scratch, const SettleOptions& options = {});

// Testing hook: the contact equations at a state as settle() evaluates them (the
// same code), so a test can check the analytic Jacobian against finite differences.
struct ContactEquations {
    std::array<double, kWheels> residual_m{};                // distance(centre, surface) - radius
    std::array<std::array<double, 6>, kWheels> gradient{};   // d residual / d (z, roll, pitch, rocker, bogie_l, bogie_r)
    std::array<WheelContact, kWheels> wheels{};
};
ContactEquations contact_equations(const RoverModel& model, const Terrain& terrain, const RoverState& state,
                                   const SettleOptions& options = {});

}  // namespace traverse
