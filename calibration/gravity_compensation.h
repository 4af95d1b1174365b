// Gravity compensation at loop rate: a haptics::CompensationSource that adds, for each arm, the
// measured field's force at the arm tracker's position (both in the arm's own frame). The
// haptic loop passes the sum through the force guard like any other force.
//
// Threading: construct and set fields before the loop starts (or publish a new object and swap
// it in with HapticLoop::set_compensation); add_compensation() runs on the haptic loop thread
// and never blocks, allocates, locks or throws.
#pragma once

#include <array>

#include "calibration/gravity_field.h"
#include "haptics/haptic_scene.h"

namespace sb::calibration {

class GravityCompensation final : public haptics::CompensationSource {
 public:
  // Either field may be empty (that arm gets no compensation).
  GravityCompensation(GravityField left, GravityField right);

  void add_compensation(const haptics::ForceQuery& q, haptics::ForceOutput& out_ref) noexcept override;

  const GravityField& field(int hand) const noexcept { return fields_[static_cast<std::size_t>(hand)]; }

 private:
  std::array<GravityField, haptics::kHands> fields_;
};

}  // namespace sb::calibration
