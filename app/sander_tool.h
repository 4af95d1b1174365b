// The sanding tool of a session: a sanding pad held in one hand smooths a clay model
// (modeling/scraping/sanding.h) where it is pressed, wired to the haptic runtime like the rake
// (app/rake_tool.h).
//
// The pad: its centre at the hand's tracked point, its normal along the wrist's +y (a wrist held
// level presses the pad down onto the clay). At the geometry rate the simulation sands the
// clay over the pad's travel since the previous update, pressed with the normal force the hand
// feels at that moment, and publishes a SandingSnapshot of the surface near the pad. The haptic
// loop computes the pad's force at its own rate from the newest snapshot and the hand's newest
// pose and velocity (SanderSnapshot::force_at): the foam pad's normal force, friction against
// the sliding, and the shape under the pad felt in the force's direction; it goes through the
// force guards like every scene force. Strokes are operations of the session's History
// (app/clay_strokes.h).
//
// Threading: SanderTool belongs to the simulation thread; a SanderSnapshot is immutable once
// published and force_at() is const, noexcept and allocation-free, for the loop thread.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "app/clay_strokes.h"
#include "app/history.h"
#include "haptics/haptic_scene.h"
#include "modeling/scraping/sanding.h"

namespace sb::app {

// The `sander` object of a version-2 script (docs/scripted-sessions.md).
struct SanderToolSpec {
  ClaySpec clay;
  int hand = haptics::kRightHand;
  modeling::scraping::SandingPad pad;
  modeling::scraping::SandingParams sanding;
  modeling::scraping::SandingForceParams force;
  double geometry_rate_hz = 60.0;
};

// The pad's pose for a wrist pose: the centre at the wrist's point, the pad's z along the wrist's y.
Eigen::Isometry3d pad_pose_from_wrist(const Eigen::Isometry3d& T_world_wrist) noexcept;

struct SanderSnapshot {
  modeling::scraping::SandingSnapshot surface;
  modeling::scraping::SandingPad pad;
  modeling::scraping::SandingForceParams force;
  int hand = haptics::kRightHand;

  modeling::scraping::SandingForce force_at(const Eigen::Isometry3d& T_world_wrist,
                                            const Eigen::Vector3d& velocity_m_per_s) const noexcept;
};

class SanderTool {
 public:
  // Builds the clay. Throws std::invalid_argument (bad spec) or the mesh reader's errors.
  explicit SanderTool(const SanderToolSpec& spec);
  SanderTool(const SanderTool&) = delete;
  SanderTool& operator=(const SanderTool&) = delete;

  // One simulation tick: with the hand tracked, runs a geometry update when one is due. Returns
  // true when it published a new snapshot.
  bool step(std::int64_t t_ns, bool tracked, const Eigen::Isometry3d& T_world_wrist,
            const Eigen::Vector3d& velocity_m_per_s);
  void finish() { clay_.finish(); }

  std::shared_ptr<const SanderSnapshot> snapshot() const { return snapshot_; }
  const modeling::TriMesh& mesh() const { return clay_.mesh(); }
  int hand() const { return spec_.hand; }
  void set_history(History* history);

  // Writes sander_mesh.ply into dir; returns the summary (with the top face's roughness before
  // and after: RMS of each vertex's offset from its neighbours' mean along its normal).
  nlohmann::json write_outputs(const std::filesystem::path& dir) const;

 private:
  void publish(const Eigen::Isometry3d& T_world_pad);

  SanderToolSpec spec_;
  ClayStrokes clay_;
  std::shared_ptr<const SanderSnapshot> snapshot_;
  std::int64_t period_ns_ = 16'666'667;
  std::int64_t next_update_ns_ = 0;
  std::optional<Eigen::Isometry3d> last_pad_;
  std::uint64_t updates_ = 0;
  double max_pressing_n_ = 0.0;
  double roughness_before_m_ = 0.0;
};

}  // namespace sb::app
