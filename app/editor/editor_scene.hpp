// The picture of an editor session, GL-free: the rehearsed drive (rigid and,
// when slip is on, with the model), the rover at the timeline cursor, ghosts
// at command ends, the selected command highlighted, keep-out zones with
// their vertex handles, the measured path, built with render/scene's
// build_scene so the editor shows what `traverse render` draws. Tests read
// it without GL; the viewport and screenshots draw it with GlRenderer.
#pragma once

#include "app/editor/session.hpp"
#include "render/scene.hpp"

namespace traverse::editor {

struct EditorSceneOptions {
    int width_px = 1280, height_px = 720;
    bool terrain_mesh = true;   // false: the caller puts in its cached terrain mesh
    bool handles = true;        // keep-out vertex handles (the viewport), off in clean snapshots
    bool contours = true;
    int contour_samples = 320;  // height samples along the longer side (the viewport uses fewer)
    bool grid = true;
    bool labels = true;
    const CameraState* camera = nullptr;  // null: the session's camera (a second viewport has its own)
};

Scene editor_scene(const Session& session, const EditorSceneOptions& options);

// A shown camera as an explicit perspective eye and target (site frame): what
// orbit, pan and zoom start from. A top (orthographic) view becomes a
// perspective camera high above its centre, looking almost straight down.
CameraState explicit_camera(const Camera& shown, const Vec3& origin_m);

}  // namespace traverse::editor
