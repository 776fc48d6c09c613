// Chassis clearance: how far the rover's body (its collision boxes, fixed to
// the chassis) is from the terrain at a pose. Configuration kinematics puts
// the wheels on the ground and nothing else: a ridge or a rock between the
// wheels can pass straight through the body unless it is measured. A body
// that touches or enters the terrain is high-centred.
#pragma once

#include "sim/rover_model.hpp"
#include "sim/terrain.hpp"

#include <limits>

namespace traverse {

struct BodyClearance {
    // Smallest distance from the bottom of a body box down to the terrain,
    // along the box's z axis; negative: the terrain is that far inside the
    // body. +inf when no terrain lies under the body.
    double min_m = std::numeric_limits<double>::infinity();
    Vec3 at_m{0, 0, 0};  // the terrain point where it is smallest, site frame
    int box = -1;        // which box (index into the model's body boxes, -1: the chassis box)
};

// The body boxes of a model: its collision boxes, or the chassis box.
std::vector<RoverModel::BodyBox> body_boxes(const RoverModel& model);

// The body's clearance at a state. Exact for a piecewise-planar terrain up to
// where a terrain edge crosses the box's outline between vertices: the
// smallest gap is at a terrain vertex under the box or at one of the box's
// corners and mid-sides, which are all tested.
BodyClearance body_clearance(const RoverModel& model, const Terrain& terrain, const RoverState& state);

}  // namespace traverse
