// The clay-scraping tool of a session: a rake held in both hands scrapes a clay model
// (modeling/scraping/), the way seed 000 does it, wired to the haptic runtime.
//
// Rates (seed 4.6, done better). The simulation thread runs the geometry at
// geometry_rate_hz (60 Hz by default): the blade's pose comes from the two wrists as the loop
// saw them (rake.h blade_pose_from_wrists), the blade's sweep since the previous geometry update
// removes material (removal.h), and a height patch around the blade is published as an immutable
// RakeSnapshot. The haptic loop computes the blade's cross-section and the cutting force at its
// own rate from the newest snapshot and the wrists' newest poses (RakeScene::evaluate), blending
// the previous and the latest patch over one geometry period so that the force never steps when
// a patch arrives; the lever rule splits it between the hands, and every newton goes through the
// force guards like any scene force.
//
// History: a stroke (app/clay_strokes.h) is one operation in the session's History: undo restores
// the exact mesh before the stroke (the mutation layer's undo), redo brings the stroke back, and
// either republishes the snapshot.
//
// Threading: RakeTool belongs to the simulation thread. A RakeSnapshot is immutable once
// published; force() is const, noexcept and allocation-free, for the loop thread.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "app/clay_strokes.h"
#include "app/history.h"
#include "haptics/haptic_scene.h"
#include "modeling/flow/mutation.h"
#include "modeling/mesh/mesh.h"
#include "modeling/scraping/cutting_force.h"
#include "modeling/scraping/height_patch.h"
#include "modeling/scraping/rake.h"
#include "modeling/scraping/removal.h"

namespace sb::app {

// The `rake` object of a version-2 script (docs/scripted-sessions.md).
struct RakeToolSpec {
  ClaySpec clay;
  modeling::scraping::Rake rake;
  // How the wrists hold the blade: the grip in each wrist's frame, and the blade's up axis seen
  // from the wrists (tilted back by the rake angle from the wrists' +y).
  modeling::scraping::WristGrip grip;
  // The seed's set-up instead: two 3-DOF devices (here the two wrists' tracked points) joined to
  // the blade's lower edge by spherical joints; the roll about the edge is not sensed and settles
  // at the design rake angle against the cutting direction (rake.h blade_pose_from_joints).
  bool spherical_joints = false;
  modeling::scraping::ForceParams force;
  modeling::scraping::RemovalParams removal;
  double geometry_rate_hz = 60.0;
};

// The blade's pose from what holds it (the wrists' grips or the spherical joints), with
// `previous` keeping the joints' roll where the motion does not define it. False when undefined.
bool rake_blade_pose(const modeling::scraping::Rake& rake,
                     const modeling::scraping::WristGrip& grip, bool spherical_joints,
                     const Eigen::Isometry3d& T_world_left, const Eigen::Isometry3d& T_world_right,
                     const Eigen::Vector3d& velocity_m_per_s, const Eigen::Isometry3d& previous,
                     Eigen::Isometry3d& T_world_blade) noexcept;

struct RakeSnapshot {
  std::int64_t published_ns = 0;
  std::int64_t period_ns = 16'666'667;
  modeling::scraping::HeightPatch previous;
  modeling::scraping::HeightPatch latest;
  modeling::scraping::Rake rake;
  modeling::scraping::ForceParams force;
  modeling::scraping::WristGrip grip;
  bool spherical_joints = false;
  Eigen::Isometry3d T_world_blade = Eigen::Isometry3d::Identity();  // at publication

  // The force both hands feel at t_ns with the wrists at these poses (world), blended between
  // the previous and the latest patch; zero when the blade's pose is undefined.
  modeling::scraping::RakeForce force_at(std::int64_t t_ns, const Eigen::Isometry3d& T_world_left,
                                         const Eigen::Isometry3d& T_world_right,
                                         const Eigen::Vector3d& velocity_m_per_s) const noexcept;
};

class RakeTool {
 public:
  // Builds the clay. Throws std::invalid_argument (bad spec) or the mesh reader's errors.
  explicit RakeTool(const RakeToolSpec& spec);
  RakeTool(const RakeTool&) = delete;
  RakeTool& operator=(const RakeTool&) = delete;

  // One simulation tick: with both wrists tracked, runs a geometry update when one is due.
  // Returns true when it published a new snapshot.
  bool step(std::int64_t t_ns, bool tracked, const Eigen::Isometry3d& T_world_left,
            const Eigen::Isometry3d& T_world_right, const Eigen::Vector3d& velocity_m_per_s);
  // Ends an open stroke (records it in the history); called at the end of the session.
  void finish();

  std::shared_ptr<const RakeSnapshot> snapshot() const { return snapshot_; }
  const modeling::TriMesh& mesh() const { return clay_.mesh(); }
  void set_history(History* history);

  // Writes rake_mesh.ply (binary) into dir; returns the summary.
  nlohmann::json write_outputs(const std::filesystem::path& dir) const;

 private:
  void publish(std::int64_t t_ns, const Eigen::Isometry3d& T_world_blade);

  RakeToolSpec spec_;
  ClayStrokes clay_;
  std::shared_ptr<const RakeSnapshot> snapshot_;
  std::int64_t period_ns_ = 16'666'667;
  std::int64_t next_update_ns_ = 0;
  std::optional<Eigen::Isometry3d> last_blade_;
  std::uint64_t updates_ = 0;
  std::size_t degenerate_left_ = 0;
};

}  // namespace sb::app
