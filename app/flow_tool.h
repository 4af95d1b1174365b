// The surface-flow tools of a session (seed 004 and seed 002, modeling/flow/), wired to the
// haptic runtime. One tool is chosen at a time (FlowToolChoice, the script's `flow.tool` event):
//
//   grab     a hand that closes (fist) within grab_distance_m of the surface grabs the nearest
//            point; while it stays closed the surface flows toward the hand (a Hooke spring
//            spread by a finite-support Gaussian, grab.h), and the hand feels
//            -k (p_hand - p_surface); opening the hand releases the grab.
//   emboss,  while the hand is closed a stroke is drawn at the tracked point, on the surface or
//   engrave  in the air; each point's blob strength follows the pressure (the compressive force
//            magnitude, the brush rule of strokes.h). While drawing on the surface the hand
//            feels the compressive force lambda ((q - p) . n) n (only when inside) plus friction
//            -mu |f_n| v_t / |v_t| opposite its tangential motion. When the hand opens the
//            surface flows onto the stroke's shape (outward: emboss, inward: engrave).
//   blend,   a primitive (sphere, cylinder, torus, box) is placed at the hand when it closes
//   drill    (centre = hand + offset, axis from the params or the hand's frame) and the mesh
//            flows onto its union (blend) or difference (drill) with the primitive.
//
// Every tool detects collisions between non-neighbouring parts of the surface (collision.h) and
// merges them lazily (merge.h): a grab when it is released, a stroke or a primitive when its
// region comes to rest (or the colliding set stops growing), so pushing or drilling a surface
// through itself makes a hole and blending a ring onto a body makes a handle.
//
// Rates: at the geometry rate the simulation advances the flow by the time elapsed since the
// last update (as many CFL-limited steps as that takes, at most max_steps_per_update) and
// publishes a snapshot (a small value: the grabbed point and stiffness, or the few triangles of
// the surface near the drawing hand with the contact law's constants); the haptic loop
// evaluates the force at its own rate at the hand's newest position and velocity from the
// newest snapshot (FlowSnapshot::force_at), so it never touches the mesh.
//
// History: each grab, stroke and primitive is one change of the mutation layer and one
// operation of the session's History ("flow: grab N", "flow: emboss N", "flow: drill N", ...);
// undo restores the exact mesh.
//
// Threading: FlowTool on the simulation thread; a published FlowSnapshot is immutable and
// force_at() is const, noexcept and allocation-free for the loop thread.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "app/history.h"
#include "haptics/haptic_scene.h"
#include "modeling/flow/collision.h"
#include "modeling/flow/flow.h"
#include "modeling/flow/grab.h"
#include "modeling/flow/implicit.h"
#include "modeling/flow/mutation.h"
#include "modeling/flow/shape_flow.h"
#include "modeling/flow/strokes.h"
#include "modeling/mesh/mesh.h"

namespace sb::app {

enum class FlowToolKind { kGrab, kEmboss, kEngrave, kBlend, kDrill };
inline constexpr std::size_t kFlowToolKinds = 5;
const char* flow_tool_name(FlowToolKind kind);

// The tool a `flow.tool` event selects and its parameters (the fields of other tools are
// ignored). Lengths in metres.
struct FlowToolChoice {
  FlowToolKind kind = FlowToolKind::kGrab;
  // grab: the spring and its spread; unset fields keep the `flow` object's values.
  std::optional<double> grab_radius_m, grab_stiffness_n_per_m, grab_mobility;
  // emboss / engrave
  modeling::flow::StrokeParams stroke;  // radius_m 0: 3 mean edges
  double contact_stiffness_n_per_m = 300.0;  // lambda of the compressive force
  double friction = 0.3;                     // mu
  double min_point_spacing_m = 0.0;  // stroke points closer than this are skipped; 0: r / 4
  // blend / drill
  modeling::flow::ImplicitPrimitive primitive;
  Eigen::Vector3d offset_m = Eigen::Vector3d::Zero();  // primitive centre - hand (world)
  std::optional<Eigen::Vector3d> centre_m;  // the centre itself (the hand only triggers)
  int axis_from_hand = -1;  // 0, 1, 2: the hand frame's x, y or z axis; -1: primitive.axis
  bool merge = true;        // collision detection and lazy merging (topology change)
  int max_merges = 1;  // a drill through makes one hole, a ring blended through one handle
  // strokes and primitives: the shape flow (speed 0: 5 mean edges per second)
  double speed_m_per_s = 0.0;
  double smoothing_m2_per_s = 0.0;
};

// A one-shot edit of seed 002 section 5.4 (`flow.cut`, `flow.stitch`, `flow.paste` events,
// modeling/flow/cut_paste.h), applied at once by FlowTool::apply_edit. Lengths in metres.
struct FlowEdit {
  enum class Kind { kCut, kStitch, kPaste };
  Kind kind = Kind::kCut;
  // cut: the primitive and which side is kept (the outside: the primitive's inside removed)
  modeling::flow::ImplicitPrimitive primitive;
  bool keep_inside = false;
  // stitch: the mesh's two boundary loops are joined and the seam smoothed
  // paste: a disc-shaped patch (mesh file, metres) placed near the surface, moved by offset_m
  std::string patch_path;
  Eigen::Vector3d offset_m = Eigen::Vector3d::Zero();
  bool detail_preserving = true;
};
const char* flow_edit_name(FlowEdit::Kind kind);

// The `flow` object of a version-2 script (docs/scripted-sessions.md).
struct FlowToolSpec {
  // The model: an icosphere (centre, radius, subdivisions) or a mesh file (metres).
  Eigen::Vector3d sphere_centre_m{0.0, 0.05, 0.0};
  double sphere_radius_m = 0.08;
  int sphere_subdivisions = 4;
  std::string mesh_path;
  std::optional<modeling::TriMesh> mesh;  // set: the model is this mesh (a recovered session)
  int hand = haptics::kRightHand;
  modeling::flow::GrabParams grab;
  double grab_distance_m = 0.02;  // a fist this close to the surface grabs it
  double geometry_rate_hz = 60.0;
  int max_steps_per_update = 50;
  bool grab_merging = true;  // collision detection during a grab, merged on release
  int max_operation_steps = 5000;  // a stroke's or primitive's flow stops after this many steps
  // ... or after this much flow time (a front creeping along a crease would otherwise keep a
  // stroke flowing, and the next operation waiting, for thousands of steps).
  double max_operation_time_s = 5.0;
};

// Contact with the surface near a drawing hand: up to kMaxTriangles triangles (the nearest
// face, its neighbours' faces), their outward normals, and the contact law's constants.
struct FlowContact {
  static constexpr int kMaxTriangles = 32;
  struct Triangle {
    Eigen::Vector3d a, b, c, normal;
  };
  std::array<Triangle, kMaxTriangles> triangles{};
  int count = 0;
  double stiffness_n_per_m = 0.0;  // lambda
  double friction = 0.0;           // mu
  // The closest point of the triangles to q, with its face normal; false when there are none.
  bool closest(const Eigen::Vector3d& q, Eigen::Vector3d& p, Eigen::Vector3d& n) const noexcept;
};

struct FlowSnapshot {
  modeling::flow::GrabSnapshot grab;
  FlowContact contact;  // count > 0 while a stroke is being drawn
  int hand = haptics::kRightHand;
  // The force on the hand: the grab's spring, or while drawing the opposite of the compressive
  // force (only when the hand is inside) plus friction opposite the tangential velocity.
  Eigen::Vector3d force_at(const Eigen::Vector3d& p_hand_m,
                           const Eigen::Vector3d& v_hand_m_per_s = Eigen::Vector3d::Zero()) const
      noexcept;
};

class FlowTool {
 public:
  // Throws std::invalid_argument (bad spec) or the mesh reader's errors.
  explicit FlowTool(const FlowToolSpec& spec);
  ~FlowTool();
  FlowTool(const FlowTool&) = delete;
  FlowTool& operator=(const FlowTool&) = delete;

  // Switches the tool (finishing what the current one does first). Throws
  // std::invalid_argument naming the field for bad parameters.
  void set_tool(const FlowToolChoice& choice);
  FlowToolKind tool() const { return choice_.kind; }

  // One simulation tick; `closed`: the hand's recognised posture is a fist; R_world_hand: the
  // hand's orientation (a primitive's axis may follow it). Returns true when it published a new
  // snapshot.
  bool step(std::int64_t t_ns, bool tracked, bool closed, const Eigen::Vector3d& p_hand_m,
            const Eigen::Matrix3d& R_world_hand = Eigen::Matrix3d::Identity());
  // Releases an engaged grab, ends a stroke being drawn and flows a pending stroke or primitive
  // to rest (each recorded).
  void finish();
  // Applies a cut, stitch or paste now (finishing what the current tool does first) as one
  // operation of the History ("flow: cut N", ...; nothing is recorded when it changed nothing)
  // and returns its report. Throws std::invalid_argument naming the problem (a patch that is not
  // a disc, a mesh without exactly two boundary loops to stitch, ...), the mesh unchanged.
  // Defined in app/flow_edits.cpp.
  nlohmann::json apply_edit(const FlowEdit& edit);

  std::shared_ptr<const FlowSnapshot> snapshot() const { return snapshot_; }
  const modeling::TriMesh& mesh() const { return mesh_; }
  int hand() const { return spec_.hand; }
  // The history every operation is recorded in (null: none); the editor then keeps what it limits.
  void set_history(History* history);
  // From now on every vertex and face the tool's edits write is appended to *log (the editor's
  // touch log, modeling/flow/mutation.h), so that a view can take only those; nullptr stops.
  void set_touch_log(modeling::flow::MeshEditor::TouchLog* log);
  // Distance from p to the nearest vertex of the surface when it is within max_m, else nullopt:
  // a search of the editor's grid around p (not a scan of the mesh).
  std::optional<double> nearest_vertex_distance_m(const Eigen::Vector3d& p, double max_m) const;
  // Whether a stroke's or primitive's flow is still running.
  bool flowing() const { return run_ != nullptr; }
  double mean_edge_m() const { return mean_edge_; }

  // Writes flow_mesh.ply into dir; returns the summary.
  nlohmann::json write_outputs(const std::filesystem::path& dir) const;

 private:
  struct ShapeRun;
  void publish();
  void release();
  void start_run(std::string label, modeling::flow::ShapeField field,
                 modeling::flow::ShapeDirection direction);
  void advance_run(bool to_rest);
  void end_stroke();
  void place_primitive(const Eigen::Vector3d& p_hand_m, const Eigen::Matrix3d& R_world_hand);
  void add_stroke_point(const Eigen::Vector3d& p_hand_m);
  void fill_contact(const Eigen::Vector3d& p_hand_m, FlowContact& contact) const;
  modeling::flow::ShapeFlowParams shape_params() const;

  FlowToolSpec spec_;
  FlowToolChoice choice_;
  modeling::TriMesh mesh_;
  double mean_edge_ = 0.0;
  modeling::flow::FlowParams flow_params_;
  std::unique_ptr<modeling::flow::MeshEditor> editor_;
  std::unique_ptr<modeling::flow::GrabTool> tool_;
  std::unique_ptr<modeling::flow::CollisionTracker> grab_tracker_;
  std::unique_ptr<ShapeRun> run_;
  std::shared_ptr<const FlowSnapshot> snapshot_;
  History* history_ = nullptr;
  std::int64_t period_ns_ = 16'666'667;
  std::int64_t next_update_ns_ = 0;
  bool was_closed_ = false;
  bool drawing_ = false;
  std::vector<Eigen::Vector3d> stroke_points_;
  std::vector<double> stroke_pressure_;
  double stroke_length_m_ = 0.0;  // of stroke_points_' polyline
  int grabs_ = 0;
  int counts_[5] = {0, 0, 0, 0, 0};  // operations recorded per tool kind
  std::size_t merges_ = 0;
  std::size_t collisions_ = 0;
  int refused_ = 0;  // drills and engravings taken back because their fronts crossed
  std::uint64_t steps_ = 0;
  double max_pull_m_ = 0.0;
  double max_pressure_n_ = 0.0;
  std::size_t stroke_points_total_ = 0;
  int edits_ = 0;  // cuts, stitches and pastes applied
};

}  // namespace sb::app
