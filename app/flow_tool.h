// The surface-flow grab tool of a session (seed 004 force-based editing, modeling/flow/grab.h),
// wired to the haptic runtime: a hand that closes (fist) within grab_distance_m of the surface
// grabs the nearest point; while it stays closed the surface flows toward the hand (a Hooke
// spring spread by a finite-support Gaussian), and the hand feels -k (p_hand - p_surface)
// through its force guard; opening the hand releases the grab.
//
// Rates: at the geometry rate the simulation advances the flow by the time elapsed since the
// last update (as many CFL-limited steps as that takes, at most max_steps_per_update) and
// publishes the grab's snapshot (the grabbed point now and the stiffness, a small value); the
// haptic loop evaluates the spring at its own rate at the hand's newest position from the newest
// snapshot (FlowSnapshot::force_at), so it never touches the mesh.
//
// History: each grab (from closing to opening the hand) is one change of the mutation layer and
// one operation of the session's History ("flow: grab N"); undo restores the exact mesh.
//
// Threading: FlowTool on the simulation thread; a published FlowSnapshot is immutable and
// force_at() is const, noexcept and allocation-free for the loop thread.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "app/history.h"
#include "haptics/haptic_scene.h"
#include "modeling/flow/flow.h"
#include "modeling/flow/grab.h"
#include "modeling/flow/mutation.h"
#include "modeling/mesh/mesh.h"

namespace sb::app {

// The `flow` object of a version-2 script (docs/scripted-sessions.md).
struct FlowToolSpec {
  // The model: an icosphere (centre, radius, subdivisions) or a mesh file (metres).
  Eigen::Vector3d sphere_centre_m{0.0, 0.05, 0.0};
  double sphere_radius_m = 0.08;
  int sphere_subdivisions = 4;
  std::string mesh_path;
  int hand = haptics::kRightHand;
  modeling::flow::GrabParams grab;
  double grab_distance_m = 0.02;  // a fist this close to the surface grabs it
  double geometry_rate_hz = 60.0;
  int max_steps_per_update = 50;
};

struct FlowSnapshot {
  modeling::flow::GrabSnapshot grab;
  int hand = haptics::kRightHand;
  Eigen::Vector3d force_at(const Eigen::Vector3d& p_hand_m) const noexcept {
    return modeling::flow::grab_reaction_force(grab, p_hand_m);
  }
};

class FlowTool {
 public:
  // Throws std::invalid_argument (bad spec) or the mesh reader's errors.
  explicit FlowTool(const FlowToolSpec& spec);
  FlowTool(const FlowTool&) = delete;
  FlowTool& operator=(const FlowTool&) = delete;

  // One simulation tick; `closed`: the hand's recognised posture is a fist. Returns true when
  // it published a new snapshot.
  bool step(std::int64_t t_ns, bool tracked, bool closed, const Eigen::Vector3d& p_hand_m);
  // Releases an engaged grab (records it).
  void finish();

  std::shared_ptr<const FlowSnapshot> snapshot() const { return snapshot_; }
  const modeling::TriMesh& mesh() const { return mesh_; }
  int hand() const { return spec_.hand; }
  void set_history(History* history) { history_ = history; }

  // Writes flow_mesh.ply into dir; returns the summary.
  nlohmann::json write_outputs(const std::filesystem::path& dir) const;

 private:
  void publish();
  void release();

  FlowToolSpec spec_;
  modeling::TriMesh mesh_;
  std::unique_ptr<modeling::flow::MeshEditor> editor_;
  std::unique_ptr<modeling::flow::GrabTool> tool_;
  std::shared_ptr<const FlowSnapshot> snapshot_;
  History* history_ = nullptr;
  std::int64_t period_ns_ = 16'666'667;
  std::int64_t next_update_ns_ = 0;
  int grabs_ = 0;
  std::uint64_t steps_ = 0;
  double max_pull_m_ = 0.0;
};

}  // namespace sb::app
