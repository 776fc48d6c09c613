#include "sim/clearance.hpp"

#include <algorithm>
#include <cmath>

namespace traverse {

std::vector<RoverModel::BodyBox> body_boxes(const RoverModel& m) {
    if (!m.body_boxes.empty()) return m.body_boxes;
    return {{m.chassis_centre_m, m.chassis_size_m}};
}

BodyClearance body_clearance(const RoverModel& m, const Terrain& t, const RoverState& s) {
    BodyClearance out;
    const Mat3 R = R_site_rover(s);
    const Vec3 p = p_site_rover(s);
    const std::vector<RoverModel::BodyBox> boxes = body_boxes(m);
    for (size_t b = 0; b < boxes.size(); ++b) {
        const Vec3 h = 0.5 * boxes[b].size_m;
        const Vec3 c = p + R * boxes[b].centre_m;
        // The footprint of the box's bottom face on the x-y plane.
        double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
        for (int k = 0; k < 4; ++k) {
            const Vec3 q = c + R * Vec3((k & 1) ? h.x() : -h.x(), (k & 2) ? h.y() : -h.y(), -h.z());
            x0 = std::min(x0, q.x());
            y0 = std::min(y0, q.y());
            x1 = std::max(x1, q.x());
            y1 = std::max(y1, q.y());
        }
        auto consider = [&](double gap, const Vec3& at) {
            if (gap < out.min_m) {
                out.min_m = gap;
                out.at_m = at;
                out.box = m.body_boxes.empty() ? -1 : int(b);
            }
        };
        // Terrain vertices under the bottom face: the gap along the box's z.
        const auto vertex = [&](const Vec3& v) {
            const Vec3 q = R.transpose() * (v - c);
            if (std::abs(q.x()) <= h.x() && std::abs(q.y()) <= h.y()) consider(-h.z() - q.z(), v);
        };
        t.for_each_triangle_in(x0, y0, x1, y1, [&](const Vec3& a, const Vec3& bb, const Vec3& cc) {
            vertex(a);
            vertex(bb);
            vertex(cc);
        });
        // The bottom face's corners, mid-sides and centre: the gap down to the
        // ground below them (vertically, scaled onto the box's z axis).
        const double cz = std::max(R(2, 2), 1e-3);
        for (int i = -1; i <= 1; ++i)
            for (int j = -1; j <= 1; ++j) {
                const Vec3 q = c + R * Vec3(i * h.x(), j * h.y(), -h.z());
                if (const auto g = t.height_at(q.x(), q.y())) consider((q.z() - *g) * cz, Vec3(q.x(), q.y(), *g));
            }
    }
    return out;
}

}  // namespace traverse
