// The motion primitives a rehearsal drives: ARC and TURN, as plain values.
// sequence/ parses the command language into these.
#pragma once

#include <limits>

namespace traverse {

struct Command {
    enum class Kind { Arc, Turn };
    Kind kind = Kind::Arc;
    // ARC: wheel distance along the surface (negative = backwards) and the
    // turn radius (positive = left / counter-clockwise; infinite = straight).
    double length_m = 0.0;
    double radius_m = std::numeric_limits<double>::infinity();
    // TURN: an absolute heading (shortest way) or a relative angle (CCW positive).
    bool turn_absolute = false;
    double turn_rad = 0.0;
};

}  // namespace traverse
