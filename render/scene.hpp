// The render scene: a plain, GL-free description of one picture of a drive --
// coloured triangle meshes, wide polylines, world-anchored and image-edge
// labels, a legend, colour bars, scale bar, north arrow and a camera -- built
// from the rehearsal (MuJoCo's mjv_ layer). Tests inspect it without GL;
// render/gl_renderer.hpp draws it.
//
// What a map carries so a driver can read it: a site-frame grid with numbers,
// terrain contours (index lines labelled with their real height), the start,
// the keep-out zones by name, a colour bar whenever colour carries a value,
// the reason at a stop marker, and measured paths with error whiskers.
//
// Contours: marching squares over heights sampled with Terrain::height_at on
// a regular grid over the visible ground only, rather than slicing the mesh's
// triangles: the cost is bounded by the sample count (about 0.1 M height
// queries) whatever the terrain's size, holes are plain missing samples, and
// at map scale the sampling error is far below a line's width.
//
// Precision: every position is float, relative to Scene::origin_m (the
// terrain's local origin, kept in double), so UTM-sized coordinates keep
// millimetre precision on the GPU.
#pragma once

#include "render/rgba.hpp"
#include "sim/check.hpp"
#include "sim/rehearsal.hpp"
#include "sim/rover_model.hpp"
#include "sim/terrain.hpp"
#include "sim/zones.hpp"

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace traverse {

using Vec3f = Eigen::Vector3f;
using Mat4f = Eigen::Matrix4f;

// Colours of the seed paper's Figure 6, and the rest of the palette.
namespace palette {
constexpr Rgba kCentrePath{0.10f, 0.35f, 1.00f, 1.0f};   // rover centre path: blue
constexpr Rgba kWheelTrack{0.05f, 0.80f, 0.15f, 1.0f};   // middle-wheel tracks: green
constexpr Rgba kKeepOut{0.95f, 0.05f, 0.05f, 1.0f};      // keep-out outlines: red
constexpr Rgba kKeepIn{0.55f, 0.45f, 1.00f, 1.0f};       // keep-in corridor outlines: lavender
constexpr Rgba kGoal{1.00f, 1.00f, 1.00f, 1.0f};         // the goal's tolerance circle: white
constexpr Rgba kSlipPath{1.00f, 0.55f, 0.00f, 1.0f};     // with-slip prediction: orange
constexpr Rgba kSlipTrack{0.95f, 0.85f, 0.10f, 1.0f};    // with-slip wheel tracks: yellow
constexpr Rgba kMeasured{0.85f, 0.10f, 0.85f, 1.0f};     // telemetry (VisOdom): magenta
constexpr Rgba kWhisker{0.20f, 0.20f, 0.20f, 1.0f};      // model-vs-measured error whiskers
}  // namespace palette

// An indexed triangle mesh; one entry per vertex in positions/normals/colours.
struct SceneMesh {
    std::string name;                   // "terrain", "rover", "ghost 2", ...
    std::vector<Vec3f> positions;       // relative to Scene::origin_m, metres
    std::vector<Vec3f> normals;         // unit, per vertex
    std::vector<uint32_t> colours;      // per vertex, packed RGBA8 (r in the low byte)
    std::vector<uint32_t> indices;      // 3 per triangle
    float alpha = 1.0f;                 // < 1: drawn translucent, after opaque meshes
    bool lit = true;
    uint64_t revision = 0;              // changes whenever the content changes (GPU cache key)
};

// A polyline drawn as a band of constant width in pixels.
struct ScenePolyline {
    std::string name;                   // "centre path", "track lm", "keep-out: crater rim", ...
    std::vector<Vec3f> points;          // relative to Scene::origin_m
    Rgba colour;
    float width_px = 3.0f;              // at 1080 pixels image height; scaled with the image
    bool closed = false;
    bool on_top = false;                // ignore depth (always visible)
    bool dashed = false;
};

// Text anchored at a world point (drawn in screen space).
struct SceneLabel {
    enum class Style {
        Tag,   // in a small white box centred above the anchor (command numbers, start, stop reason)
        Halo,  // plain text with a light outline, centred on the anchor (grid, contours, zone names)
    };
    std::string text;
    Vec3f anchor;                       // relative to Scene::origin_m
    Rgba colour{0, 0, 0, 1};
    Style style = Style::Tag;
    float size = 1.0f;                  // text scale; 1 = the legend's
    std::string kind;                   // what it names: "command", "start", "stop", "zone", "contour", "grid"
    Eigen::Vector2f offset_px{0, 0};    // screen shift from the anchor (x right, y down), pixels at 1080 lines
};

// Text at a fixed place in the image (the grid's numbers along the edges).
// Skipped by the renderer where it would overlap the legend, scale bar,
// north arrow or a colour bar.
struct SceneScreenLabel {
    std::string text;
    float ndc_x = 0.0f, ndc_y = 0.0f;   // anchor in normalised device coordinates (-1..1, y up)
    float align_x = 0.5f, align_y = 0.5f;  // the text box's point on the anchor: 0 = left/bottom, 1 = right/top
    Rgba colour{0.05f, 0.05f, 0.07f, 1.0f};
    std::string kind;                   // "grid x", "grid y"
};

// A colour scale: what a colour means when it carries a value (slope, error size).
struct SceneColourBar {
    std::string title;                  // with the unit: "slope, degrees", "position error, m"
    std::vector<Rgba> colours;          // evenly spaced from value_min to value_max
    double value_min = 0.0, value_max = 1.0;
    std::vector<double> ticks;          // labelled values, within [value_min, value_max]
    bool open_top = false;              // the top colour also stands for everything above value_max ("30+")
};

struct LegendEntry {
    std::string text;
    Rgba colour;
    bool swatch_is_line = true;         // a line sample, else a filled square
};

struct Camera {
    enum class Projection { Orthographic, Perspective };
    Projection projection = Projection::Perspective;
    Vec3f eye{0, -10, 10};              // relative to Scene::origin_m
    Vec3f target{0, 0, 0};
    Vec3f up{0, 0, 1};
    float fov_y_deg = 40.0f;            // perspective
    float ortho_half_height_m = 10.0f;  // orthographic: half the visible height
    float near_m = 0.1f, far_m = 1000.0f;
};

struct Scene {
    Vec3 origin_m{0, 0, 0};             // site frame of the local origin
    std::vector<SceneMesh> meshes;
    std::vector<ScenePolyline> polylines;
    std::vector<SceneLabel> labels;
    std::vector<SceneScreenLabel> screen_labels;
    std::vector<SceneColourBar> colour_bars;  // drawn bottom right, stacked upwards
    std::vector<LegendEntry> legend;
    double grid_spacing_m = 0.0;        // 0: no coordinate grid
    double contour_interval_m = 0.0;    // 0: no contours; every 5th line is an index contour
    std::string title;                  // first legend line
    double scale_bar_m = 0.0;           // 0: none
    bool north_arrow = true;
    Camera camera;
    Rgba background{0.08f, 0.08f, 0.10f, 1.0f};
    Vec3f light_dir{-0.45f, 0.55f, 0.70f};  // towards the sun (NW, cartographic hillshade)
};

// The camera matrices (column vectors, OpenGL clip conventions).
Mat4f view_matrix(const Camera& c);
Mat4f projection_matrix(const Camera& c, float aspect);
// Normalised device coordinates of a scene-local point; nullopt behind the camera.
std::optional<Vec3f> project_ndc(const Camera& c, float aspect, const Vec3f& p_local);

// ---- Building a scene from a rehearsal --------------------------------------

// A rover mesh loaded by assets/ (the scene opens no files), with the model
// visual it belongs to.
struct VisualMesh {
    RoverVisual visual;
    std::vector<Vec3f> positions;       // mesh frame
    std::vector<Vec3f> normals;
    std::vector<uint32_t> indices;
    Rgba colour{0.75f, 0.75f, 0.72f, 1.0f};
};

// One rehearsed drive to draw.
struct DriveLayer {
    const Rehearsal* rehearsal = nullptr;
    std::string label = "rehearsal";    // legend text prefix
    Rgba centre_colour = palette::kCentrePath;
    Rgba track_colour = palette::kWheelTrack;
    bool ghosts = true;                 // ghost rovers and numbers at each command's end
    bool rover = true;                  // the rover at the final pose
};

// A measured path (telemetry), compared with the first drive at equal (command, progress).
struct MeasuredPath {
    std::vector<Vec3> points_m;         // site frame
    std::vector<int> command;           // per point
    std::vector<double> progress;       // per point
    // Optional, same size as points_m when given: the model's position at
    // each point's (command, progress), for the error whiskers; and 1 for a
    // visual-odometry outlier (kept out of the framing and the path).
    std::vector<Vec3> model_m;
    std::vector<uint8_t> outlier;
    std::string label = "measured (telemetry)";
};

// A Monte Carlo dispersion (traverse check --dispersion): the sampled end
// positions, their 95 % ellipse and each keep-out zone's probability of being
// entered, drawn over the drive (render/dispersion_layer.cpp).
struct DispersionLayer {
    std::vector<Vec2> end_points_m;     // site frame, one per sample
    Vec2 ellipse_centre_m{0, 0};        // site frame
    double semi_major_m = 0.0, semi_minor_m = 0.0;
    double angle_deg = 0.0;             // major axis, CCW from east
    struct ZoneProbability {
        std::string zone;               // keep-out zone name (SceneInputs::keepout)
        double probability = 0.0, lo = 0.0, hi = 0.0;  // with its 95 % interval
    };
    std::vector<ZoneProbability> zones;
    int samples = 0;
};

enum class ViewKind { Top, Oblique, Chase, Explicit };
enum class TerrainColouring { Shaded, Slope, Material };

struct SceneOptions {
    ViewKind view = ViewKind::Top;
    Vec3 eye_m{0, 0, 0}, target_m{0, 0, 0};  // site frame, ViewKind::Explicit
    double fov_deg = 40.0;
    int width_px = 1920, height_px = 1080;   // for framing (aspect) and the scale bar
    TerrainColouring colouring = TerrainColouring::Shaded;
    double slope_red_deg = 30.0;             // slope colouring saturates here
    bool labels = true;
    std::string title;
    double margin_m = 1.5;                   // around the drive when framing (at least; 8 % of a long drive)
    bool grid = true;                        // site-frame coordinate grid with numbers
    bool contours = true;                    // terrain contour lines, index lines labelled
    int contour_samples = 320;               // height samples along the longer side of the contoured area
};

struct SceneInputs {
    const Terrain* terrain = nullptr;
    const RoverModel* rover = nullptr;
    std::vector<DriveLayer> drives;
    const std::vector<Zone>* keepout = nullptr;
    const std::vector<Zone>* keepin = nullptr;  // keep-in corridors (the scenario's "keepin"); null: none
    const Goal* goal = nullptr;                 // the scenario's end-pose goal; null: none
    const std::vector<VisualMesh>* visual_meshes = nullptr;  // empty/null: built-in box geometry
    const MeasuredPath* measured = nullptr;
    const DispersionLayer* dispersion = nullptr;  // null: none
    // false: no terrain mesh in the scene (the editor keeps its own, built once
    // per terrain and colouring, and puts it in before drawing).
    bool terrain_mesh = true;
};

Scene build_scene(const SceneInputs& in, const SceneOptions& options);

// Adds a dispersion's sampled ends (small diamonds), its 95 % ellipse and the
// zones' probabilities (a tag under each zone's name) to a scene being built;
// `frame_points_m` receives the ellipse so the camera frames it.
void add_dispersion_layer(Scene& scene, const DispersionLayer& layer, const Terrain& terrain,
                          const std::vector<Zone>* keepout, std::vector<Vec3>& frame_points_m);

// Pieces of build_scene, exposed for tests and the editor.
SceneMesh terrain_mesh(const Terrain& terrain, TerrainColouring colouring, double slope_red_deg);
// The rover posed at `state` (links by the same forward kinematics as sim's wheel_centres()).
SceneMesh rover_mesh(const RoverModel& rover, const RoverState& state, const Vec3& origin_m,
                     const std::vector<VisualMesh>* visual_meshes, float alpha);
// Rover-frame transforms of the links at a state: [rocker L, rocker R, bogie L, bogie R].
std::array<Eigen::Affine3d, 4> link_transforms(const RoverModel& rover, const RoverState& state);
// A ring densified to at most step_m per edge and draped on the terrain (z + lift_m).
std::vector<Vec3f> drape(const Terrain& terrain, const Ring& ring, bool closed, double step_m, double lift_m,
                         const Vec3& origin_m);
// The camera fitted to the drive for a view.
Camera fit_camera(const std::vector<Vec3>& drive_points_m, const Terrain& terrain, const SceneOptions& o,
                  const Vec3& origin_m, const RoverState* last_state);
// A round length (1, 2, 5 x 10^k metres) of about a fifth of the visible width.
double nice_scale_bar_m(double visible_width_m);
// Grid spacing (1, 2, 5 x 10^k metres) giving 5 to 10 lines across the visible width.
double nice_grid_spacing_m(double visible_width_m);
// Contour interval (1, 2, 2.5, 5 x 10^k metres, at least 1 cm) giving 10 to 20 lines over the relief.
double nice_contour_interval_m(double relief_m);

// Contour lines of the terrain over a rectangle: heights sampled with
// Terrain::height_at on a regular grid of at most max_samples along the longer
// side (so the cost is bounded whatever the terrain's size), marching squares
// per level, segments chained into polylines. Holes (no surface) are left out.
struct ContourLine {
    double height_m = 0.0;              // site frame (a multiple of the interval)
    bool index = false;                 // every 5th level: drawn thicker and labelled
    std::vector<Vec3> points_m;         // site frame, z = height_m
    bool closed = false;
};
struct Contours {
    double interval_m = 0.0;            // 0: flat or no surface in the rectangle
    double min_m = 0.0, max_m = 0.0;    // sampled height range
    int samples_x = 0, samples_y = 0;
    std::vector<ContourLine> lines;
};
Contours terrain_contours(const Terrain& terrain, const Vec2& lo_m, const Vec2& hi_m, int max_samples = 320);

// The site-frame x-y rectangle a camera sees of the ground: the exact view
// for the top view; for perspective views the framed area widened (the far
// ground is mostly sky and horizon), clamped to the terrain.
struct GroundRect {
    Vec2 lo{0, 0}, hi{0, 0};
};
GroundRect visible_ground(const Camera& camera, float aspect, const Terrain& terrain, const Vec3& origin_m);

uint32_t pack_rgba(const Rgba& c);

}  // namespace traverse
