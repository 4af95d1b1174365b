#include "haptics/force_guard.h"

namespace sb::haptics {

const char* guard_state_name(GuardState s) noexcept {
  switch (s) {
    case GuardState::kDisarmed: return "disarmed";
    case GuardState::kWaitingForSmallForce: return "waiting";
    case GuardState::kRampingIn: return "ramping_in";
    case GuardState::kActive: return "active";
    case GuardState::kFaultRampDown: return "fault_ramp_down";
    case GuardState::kTripped: return "tripped";
  }
  return "unknown";
}

std::string guard_faults_text(std::uint32_t faults) {
  static constexpr const char* kNames[] = {"loop_overrun", "stale_snapshot", "missing_sample",
                                           "invalid_sample", "disconnected", "non_finite_command",
                                           "write_failed"};
  std::string out;
  for (int i = 0; i < 7; ++i) {
    if (faults & (1U << i)) {
      if (!out.empty()) {
        out += '|';
      }
      out += kNames[i];
    }
  }
  return out.empty() ? "none" : out;
}

}  // namespace sb::haptics
