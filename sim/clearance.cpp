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
        auto consider = [&](double gap, const Vec3& at) {
            if (gap < out.min_m) {
                out.min_m = gap;
                out.at_m = at;
                out.box = m.body_boxes.empty() ? -1 : int(b);
            }
        };
        // The bottom face's corners, mid-sides and centre: the gap down to the
        // ground below them (vertically, scaled onto the box's z axis).
        const double cz = std::max(R(2, 2), 1e-3);
        for (int i = -1; i <= 1; ++i)
            for (int j = -1; j <= 1; ++j) {
                const Vec3 q = c + R * Vec3(i * h.x(), j * h.y(), -h.z());
                if (const auto g = t.height_at(q.x(), q.y())) consider((q.z() - *g) * cz, Vec3(q.x(), q.y(), *g));
            }
        // Terrain vertices under the bottom face (inside the prism the face
        // sweeps along the box's -z): the gap along the box's z,
        // -h.z - e_z . (v - c), least for the vertex highest along e_z. A
        // vertex with gap G lies G |e_z.xy| beyond the face's footprint, so
        // only the footprint grown by that much for G below the least gap so
        // far can change the answer.
        const Vec3 ez = R.col(2);
        const double grow = std::clamp(out.min_m, 0.0, 5.0) * ez.head<2>().norm();
        double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
        for (int k = 0; k < 4; ++k) {
            const Vec3 q = c + R * Vec3((k & 1) ? h.x() : -h.x(), (k & 2) ? h.y() : -h.y(), -h.z());
            x0 = std::min(x0, q.x() - grow);
            y0 = std::min(y0, q.y() - grow);
            x1 = std::max(x1, q.x() + grow);
            y1 = std::max(y1, q.y() + grow);
        }
        const auto under = [&](const Vec3& v) {
            const Vec3 q = R.transpose() * (v - c);
            return std::abs(q.x()) <= h.x() && std::abs(q.y()) <= h.y();
        };
        if (ez.z() > 0) {
            // The prism as slabs along the box's x and y axes, a cheap first test.
            const std::array<Terrain::Slab, 2> slabs = {Terrain::Slab{R.col(0), R.col(0).dot(c), h.x()},
                                                        Terrain::Slab{R.col(1), R.col(1).dot(c), h.y()}};
            if (const auto v = t.max_vertex_along(ez, x0, y0, x1, y1, under, slabs)) consider(-h.z() - ez.dot(*v - c), *v);
        } else {  // upside down: every vertex
            t.for_each_vertex_in(x0, y0, x1, y1, [&](const Vec3& v) {
                if (under(v)) consider(-h.z() - ez.dot(v - c), v);
            });
        }
    }
    return out;
}

}  // namespace traverse
