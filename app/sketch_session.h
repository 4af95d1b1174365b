// The sketching tool of a session: wires the interaction state machine
// (app/sketch_state_machine.h) to a MetaballSession. Each simulation tick it takes what the
// haptic runtime saw of both hands (recognised postures, wrist positions in the world frame,
// buttons), steps the machine against a view of the session (pick points, joints, widgets),
// applies the commands it emits to the session (primitives, skeleton, pose, key frames), and
// keeps the machine's force requests for the haptic scene, which hands them to the loop and
// so through the force guards. At the end it writes the model as a mesh and as a session JSON.
//
// Units: the session is in model units (MetaballSession::unit_m metres each); the machine and
// its inputs are in world metres. A radius r sets a primitive's influence to K (1 + r^2) in
// model units, so that a lone primitive's surface is at r (field.h; with the bounded kernel,
// K / (1 - r^2 / R^2)^3). Workspace rotations turn the view, not the model: the model is seen
// and picked turned by the accumulated rotation about the workspace centre (T_world_view), so
// a hand reaches what it sees, and the saved session keeps the model as it was drawn.
//
// History: with set_history(), every tick whose discrete commands changed the session (a new
// metaball or metaline, a root or bone, a key frame) is recorded in the session's one History as
// a snapshot of the session before and after; the radius that follows a creation is folded into
// that creation's "after" until the next operation. Undo and redo go through restore(), which
// also rebuilds what the tool derives from the session (skeleton, pose, pick view).
//
// Threading: the simulation thread only. step() rebuilds its view of the model (into reused
// buffers) only after the model or the pose changed, and otherwise allocates only to log a
// discrete command or a state change.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "app/history.h"
#include "app/metaball_session.h"
#include "app/sketch_state_machine.h"

namespace sb::app {

// The `sketch` object of a version-2 script (docs/scripted-sessions.md).
struct SketchToolSpec {
  double unit_m = 0.05;    // metres per model unit of the session
  double iso_level = 1.0;  // K
  // The field's kernel; the bounded one's support radius is in model units.
  modeling::metaballs::Kernel kernel = modeling::metaballs::Kernel::kInverseSquare;
  double support_radius = 2.0;
  int resolution = 48;     // grid of the written mesh
  int dwell_ticks = sketch::kDefaultDwellTicks;
  int dominant_hand = haptics::kRightHand;
  sketch::TimelineWidget timeline;
  sketch::WorkspaceHandle workspace;
};

// With the bounded kernel a radius is kept below this fraction of the support radius (at the
// support radius itself the influence would be infinite).
inline constexpr double kMaxBoundedRadiusFraction = 0.9;

class SketchTool {
 public:
  // Throws std::invalid_argument on a spec the state machine refuses.
  explicit SketchTool(const SketchToolSpec& spec);

  // One simulation tick at t_ns.
  void step(std::int64_t t_ns, const sketch::SketchInput& in);

  const sketch::SketchOutput& output() const { return out_; }
  const sketch::SketchStateMachine& machine() const { return sm_; }
  const MetaballSession& session() const { return session_; }
  // Changes whenever the session's model may have changed (commands, radius, restore): the
  // live view re-polygonises when it differs from what it last drew.
  std::uint64_t model_revision() const { return model_revision_; }

  // The model as it stands now: the rest model, or with a skeleton, its current pose applied.
  modeling::metaballs::FieldModel current_model() const;

  // Records the tool's operations in history from now on (nullptr: stop). The history must not
  // outlive the tool while it holds the tool's operations (clear it first).
  void set_history(History* history) { history_ = history; }
  // Replaces the session (undo, redo, --recover) and rebuilds the skeleton, the pose (the
  // timeline's at the current time, else the rest pose) and the pick view. The state machine
  // keeps its state; a radius still following the last creation stops following it. Throws
  // std::invalid_argument when the session's skeleton is invalid (the tool is then unchanged).
  void restore(const MetaballSession& session);
  double timeline_time_s() const { return time_s_; }
  const Eigen::Quaterniond& workspace_rotation() const { return workspace_rotation_; }
  // The skeleton's joints in the world as the machine saw them on the last step.
  const std::vector<sketch::JointView>& joint_views() const { return joints_; }
  const SketchToolSpec& spec() const { return spec_; }
  // The view of the model in the world: the workspace rotation about its centre. A model point
  // m (model units) is seen, and picked, at T_world_view() * (m * unit_m).
  Eigen::Isometry3d T_world_view() const;
  Eigen::Vector3d to_world_m(const Eigen::Vector3d& model) const;
  Eigen::Vector3d to_model(const Eigen::Vector3d& world_m) const;

  // Writes sketch_session.json, sketch_mesh.obj (at the timeline's current time; skipped with
  // no primitives), sketch_states.csv and sketch_commands.csv into dir; returns the summary.
  nlohmann::json write_outputs(const std::filesystem::path& dir) const;

 private:
  void rebuild_world();
  void apply(std::int64_t t_ns, const sketch::Command& c);
  void add_joint(const modeling::metaballs::Anchor& anchor, std::optional<std::size_t> parent);
  Eigen::Vector3d anchor_world_m(const modeling::metaballs::FieldModel& m,
                                 const modeling::metaballs::Anchor& a) const;
  static bool changes_session(sketch::CommandKind kind);
  static std::size_t approximate_bytes(const MetaballSession& s);
  void note_change(const char* label);
  void record_change(MetaballSession before);
  void log_command(std::int64_t t_ns, const sketch::Command& c, const std::string& note);

  SketchToolSpec spec_;
  sketch::SketchStateMachine sm_;
  sketch::SketchOutput out_;
  MetaballSession session_;
  modeling::metaballs::Skeleton skeleton_;
  modeling::metaballs::Pose pose_;
  double time_s_ = 0.0;
  Eigen::Quaterniond workspace_rotation_ = Eigen::Quaterniond::Identity();
  enum class LastCreated { kNone, kBall, kLine } last_created_ = LastCreated::kNone;
  // The machine's view, rebuilt each tick into reused buffers.
  std::vector<sketch::PickPoint> points_;
  std::vector<sketch::JointView> joints_;
  bool world_dirty_ = true;  // the view is rebuilt only after the model or pose changed
  std::string states_csv_ = "t_ns,from,to,row\n";
  std::string commands_csv_ = "t_ns,command,hand,x_m,y_m,z_m,radius_m,joint,note\n";
  History* history_ = nullptr;
  bool session_changed_ = false;  // a discrete command changed the session this tick
  std::string change_label_;
  // The "after" of the newest recorded creation, while its radius may still follow the hand.
  std::shared_ptr<MetaballSession> pending_after_;
  std::uint64_t model_revision_ = 0;
  std::uint64_t commands_applied_ = 0;
  std::uint64_t commands_rejected_ = 0;
};

}  // namespace sb::app
