// The motion primitives a rehearsal drives: ARC and TURN, as plain values.
// sequence/ parses the command language into these.
#pragma once

#include <cmath>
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

// Builders, for code that writes commands (tests, benchmarks, the editor).
inline Command arc_command(double length_m, double radius_m = std::numeric_limits<double>::infinity()) {
    Command c;
    c.kind = Command::Kind::Arc;
    c.length_m = length_m;
    c.radius_m = radius_m;
    return c;
}

inline Command turn_command(double degrees, bool absolute) {
    Command c;
    c.kind = Command::Kind::Turn;
    c.turn_absolute = absolute;
    c.turn_rad = degrees * 3.14159265358979323846 / 180.0;
    return c;
}

}  // namespace traverse
