#include "app/editor/editor_scene.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>

namespace traverse::editor {

namespace {

Vec3f local(const Vec3& p, const Vec3& origin) { return (p - origin).cast<float>(); }

}  // namespace

Scene editor_scene(const Session& s, const EditorSceneOptions& o) {
    Scene empty;
    if (!s.has_world()) {
        empty.title = "no scenario open";
        return empty;
    }
    const Document& d = s.document();
    const Terrain& t = *d.terrain;
    std::shared_ptr<const RehearsalResult> res = s.result();
    SceneInputs in;
    in.terrain = &t;
    in.rover = &s.rover();
    in.keepout = &d.keepout;
    in.keepin = &d.keepin;
    in.goal = s.scenario().goal ? &*s.scenario().goal : nullptr;
    in.terrain_mesh = o.terrain_mesh;
    const bool slip = res && res->slip;
    if (res) {
        DriveLayer rigid;
        rigid.rehearsal = res->rigid.get();
        rigid.label = slip ? "no slip" : "rehearsal";
        rigid.rover = false;
        rigid.ghosts = !slip;
        in.drives.push_back(rigid);
        if (slip) {
            DriveLayer m;
            m.rehearsal = res->slip.get();
            m.label = "with slip";
            m.centre_colour = palette::kSlipPath;
            m.track_colour = palette::kSlipTrack;
            m.rover = false;
            in.drives.push_back(m);
        }
    }
    MeasuredPath measured;
    if (d.telemetry) {
        for (const TelemetryRow& r : d.telemetry->rows) {
            measured.points_m.push_back(r.p_m);
            measured.command.push_back(r.command);
            measured.progress.push_back(r.progress);
        }
        if (res && res->comparison && res->comparison->rows.size() == d.telemetry->rows.size()) {
            for (const AlignedRow& a : res->comparison->rows) {
                measured.model_m.push_back(a.model.p_m);
                measured.outlier.push_back(a.outlier ? 1 : 0);
            }
        }
        in.measured = &measured;
    }
    SceneOptions so;
    const CameraState& c = o.camera ? *o.camera : s.camera();
    so.view = c.view;
    so.eye_m = c.eye_m;
    so.target_m = c.target_m;
    so.fov_deg = c.fov_deg;
    so.width_px = o.width_px;
    so.height_px = o.height_px;
    so.colouring = s.colouring();
    so.contours = o.contours;
    so.contour_samples = o.contour_samples;
    so.grid = o.grid;
    so.labels = o.labels;
    so.margin_m = 3.0;
    so.title = s.scenario().file.empty() ? "Traverse editor"
                                         : std::filesystem::path(s.scenario().file).lexically_normal().string();
    if (!s.result_is_current()) so.title += "  (rehearsing...)";
    Scene sc = build_scene(in, so);
    const Vec3 O = sc.origin_m;
    // The chase camera follows the rover at the timeline's cursor, not the drive's end.
    if (so.view == ViewKind::Chase)
        if (const Sample* at = s.scrub_sample()) sc.camera = fit_camera({}, t, so, O, &at->state);

    // The rover at the timeline cursor.
    if (const Sample* at = s.scrub_sample()) {
        sc.meshes.push_back(rover_mesh(s.rover(), at->state, O, nullptr, 1.0f));
        sc.meshes.back().name = "rover";
    } else {
        RoverState st;
        st.pose = s.start();
        st.z_m = t.height_at(st.pose.x_m, st.pose.y_m).value_or(0.0) + s.rover().wheel_radius_m;
        sc.meshes.push_back(rover_mesh(s.rover(), st, O, nullptr, 0.5f));
        sc.meshes.back().name = "rover";
    }
    // The selected command's stretch of the drive, drawn over the path.
    const Rehearsal* r = s.current();
    if (r && s.selected() > 0) {
        const int k = s.selected() - 1;
        ScenePolyline pl;
        pl.name = "selected command";
        pl.colour = Rgba{0.0f, 0.95f, 0.95f, 1.0f};
        pl.width_px = 7.0f;
        pl.on_top = true;
        for (const Sample& smp : r->samples)
            if (smp.command == k) pl.points.push_back(local(p_site_rover(smp.state) + Vec3(0, 0, 0.05), O));
        if (pl.points.size() >= 2) {
            sc.polylines.push_back(std::move(pl));
            sc.legend.push_back({"selected: command " + std::to_string(k + 1), Rgba{0.0f, 0.95f, 0.95f, 1.0f}, true});
        }
    }
    // Keep-out vertex handles (dragged in the top view).
    if (o.handles) {
        const double h = 0.12;
        for (const Zone& z : d.keepout)
            for (const PolygonPart& p : z.parts)
                for (const Vec2& v : p.outer) {
                    const double zt = t.height_at(v.x(), v.y()).value_or(t.max_m().z()) + 0.05;
                    ScenePolyline sq;
                    sq.name = "keep-out vertex: " + z.name;
                    sq.colour = palette::kKeepOut;
                    sq.width_px = 3.0f;
                    sq.closed = true;
                    sq.on_top = true;
                    for (const Vec2& q : {Vec2(-h, -h), Vec2(h, -h), Vec2(h, h), Vec2(-h, h)})
                        sq.points.push_back(local(Vec3(v.x() + q.x(), v.y() + q.y(), zt), O));
                    sc.polylines.push_back(std::move(sq));
                }
    }
    return sc;
}

CameraState explicit_camera(const Camera& c, const Vec3& origin) {
    CameraState out;
    out.view = ViewKind::Explicit;
    out.target_m = origin + c.target.cast<double>();
    out.fov_deg = c.fov_y_deg;
    if (c.projection == Camera::Projection::Orthographic) {
        out.fov_deg = 40.0;
        const double h = c.ortho_half_height_m / std::tan(deg_to_rad(out.fov_deg) * 0.5);
        out.eye_m = out.target_m + Vec3(0, -0.02 * h, h);
    } else {
        out.eye_m = origin + c.eye.cast<double>();
    }
    return out;
}

}  // namespace traverse::editor
