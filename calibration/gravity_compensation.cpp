#include "calibration/gravity_compensation.h"

namespace sb::calibration {

GravityCompensation::GravityCompensation(GravityField left, GravityField right)
    : fields_{std::move(left), std::move(right)} {}

void GravityCompensation::add_compensation(const haptics::ForceQuery& q,
                                           haptics::ForceOutput& out_ref) noexcept {
  for (int h = 0; h < haptics::kHands; ++h) {
    const auto& hand = q.hands[static_cast<std::size_t>(h)];
    // An untracked hand holds its last good pose; the guard is already ramping it down, and the
    // field's force there stays bounded and continuous.
    out_ref.hands[static_cast<std::size_t>(h)].wrist_n +=
        fields_[static_cast<std::size_t>(h)].evaluate(hand.T_ref_tracker.translation());
  }
}

}  // namespace sb::calibration
