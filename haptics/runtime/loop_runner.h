// A fixed-rate loop: calls a tick function at a configured rate on a given Clock and records
// how well it kept time.
//
// The schedule is absolute (tick k is due at start + k * period), so lateness never accumulates.
// A tick that ends after the next one was due counts as a missed deadline; when the loop falls
// more than a whole period behind it drops the slots it missed (counted as skipped) instead of
// running a burst of catch-up ticks, and tells the next tick through TickInfo::overran, so that a
// force watchdog can react.
//
// Threading: run() occupies the calling thread until request_stop() (from any thread), the tick
// function returns false, or max_ticks ticks have run. run() never allocates or locks; the tick
// function must keep that promise too when the loop is the haptic loop.
#pragma once

#include <atomic>
#include <cstdint>

#include "haptics/runtime/clock.h"
#include "haptics/runtime/period_stats.h"

namespace sb::haptics {

enum class WaitStrategy {
  kSleep,          // absolute-deadline sleep only: cheap, late by the kernel's wake-up latency
  kSleepThenSpin,  // sleep until spin_margin_ns before the deadline, then spin on the clock
};

struct LoopConfig {
  double rate_hz = 1000.0;
  WaitStrategy wait = WaitStrategy::kSleepThenSpin;
  std::int64_t spin_margin_ns = 200'000;
  // A tick is on time when it starts at most this late; <= 0 means a tenth of the period.
  std::int64_t on_time_tolerance_ns = 0;
};

struct TickInfo {
  std::uint64_t index = 0;         // 0, 1, 2, ... (skipped slots are not numbered)
  std::int64_t scheduled_ns = 0;   // when this tick was due
  std::int64_t start_ns = 0;       // when it began
  std::int64_t period_ns = 0;      // the configured period
  bool overran = false;            // the previous tick missed its deadline
};

class LoopRunner {
 public:
  // Throws std::invalid_argument when the rate is not in (0, 100 kHz] or the margin is negative.
  LoopRunner(Clock& clock, const LoopConfig& config);

  // Runs until stopped. tick(const TickInfo&) returns true to go on, false to stop.
  // max_ticks == 0 means no limit.
  template <class TickFn>
  void run(TickFn&& tick, std::uint64_t max_ticks = 0);

  // Any thread.
  void request_stop() noexcept { stop_.store(true, std::memory_order_release); }
  bool stop_requested() const noexcept { return stop_.load(std::memory_order_acquire); }

  std::int64_t period_ns() const noexcept { return period_ns_; }
  const LoopConfig& config() const noexcept { return config_; }
  LoopSummary summary() const noexcept { return stats_.summary(config_.rate_hz); }
  void reset_stats() noexcept { stats_.reset(); }

 private:
  void wait_until(std::int64_t t_ns) noexcept;

  Clock& clock_;
  LoopConfig config_;
  std::int64_t period_ns_;
  std::int64_t on_time_tolerance_ns_;
  std::atomic<bool> stop_{false};
  PeriodStats stats_;
};

template <class TickFn>
void LoopRunner::run(TickFn&& tick, std::uint64_t max_ticks) {
  stop_.store(false, std::memory_order_release);
  std::int64_t due_ns = clock_.now_ns() + period_ns_;
  std::int64_t previous_start_ns = -1;
  bool overran = false;
  for (std::uint64_t index = 0; max_ticks == 0 || index < max_ticks; ++index) {
    if (stop_requested()) {
      break;
    }
    wait_until(due_ns);
    const std::int64_t start_ns = clock_.now_ns();
    TickInfo info{index, due_ns, start_ns, period_ns_, overran};
    const bool go_on = tick(static_cast<const TickInfo&>(info));
    const std::int64_t end_ns = clock_.now_ns();

    const std::int64_t lateness_ns = start_ns - due_ns;
    const std::int64_t next_due_ns = due_ns + period_ns_;
    overran = end_ns > next_due_ns;
    stats_.record(lateness_ns, previous_start_ns < 0 ? -1 : start_ns - previous_start_ns,
                  end_ns - start_ns, overran, lateness_ns <= on_time_tolerance_ns_);
    previous_start_ns = start_ns;
    due_ns = next_due_ns;
    if (end_ns > due_ns + period_ns_) {
      // More than a whole period behind: drop the missed slots rather than burst.
      const std::int64_t behind = (end_ns - due_ns) / period_ns_;
      stats_.record_skipped(static_cast<std::uint64_t>(behind));
      due_ns += behind * period_ns_;
    }
    if (!go_on) {
      break;
    }
  }
}

}  // namespace sb::haptics
