#include "haptics/runtime/loop_runner.h"

#include <cmath>
#include <stdexcept>
#include <string>

namespace sb::haptics {

LoopRunner::LoopRunner(Clock& clock, const LoopConfig& config) : clock_(clock), config_(config) {
  if (!(config.rate_hz > 0.0) || config.rate_hz > 100'000.0 || !std::isfinite(config.rate_hz)) {
    throw std::invalid_argument("loop rate_hz: " + std::to_string(config.rate_hz) +
                                ": expected a rate in (0, 100000] Hz");
  }
  if (config.spin_margin_ns < 0) {
    throw std::invalid_argument("loop spin_margin_ns: " + std::to_string(config.spin_margin_ns) +
                                ": expected >= 0");
  }
  period_ns_ = static_cast<std::int64_t>(std::llround(1e9 / config.rate_hz));
  on_time_tolerance_ns_ =
      config.on_time_tolerance_ns > 0 ? config.on_time_tolerance_ns : period_ns_ / 10;
}

void LoopRunner::wait_until(std::int64_t t_ns) noexcept {
  if (clock_.is_virtual() || config_.wait == WaitStrategy::kSleep) {
    clock_.sleep_until_ns(t_ns);
    return;
  }
  const std::int64_t sleep_to = t_ns - config_.spin_margin_ns;
  if (clock_.now_ns() < sleep_to) {
    clock_.sleep_until_ns(sleep_to);
  }
  while (clock_.now_ns() < t_ns) {
    // Spin: the last stretch is shorter than the kernel's wake-up jitter.
  }
}

}  // namespace sb::haptics
