// Statistics of a fixed-rate loop: how late each tick started, how long it worked, which
// deadlines it missed. Recording never allocates (fixed histograms), so the haptic loop can call
// it every tick.
//
// Threading: record() from the loop's own thread; summary() from that thread, or from another
// after the loop has stopped.
#pragma once

#include <array>
#include <cstdint>

namespace sb::haptics {

// A histogram of durations with 1 microsecond bins up to kMaxUs, plus an overflow bin and the
// exact maximum. Percentiles are exact to the microsecond below kMaxUs.
class DurationHistogram {
 public:
  static constexpr std::int64_t kMaxUs = 20'000;

  void record_ns(std::int64_t ns) noexcept;
  void reset() noexcept;
  std::uint64_t count() const noexcept { return count_; }
  std::int64_t max_ns() const noexcept { return max_ns_; }
  // q in [0, 1]; the upper edge of the bin holding that quantile, in microseconds. 0 when empty.
  double quantile_us(double q) const noexcept;
  double mean_us() const noexcept;

 private:
  std::array<std::uint32_t, kMaxUs + 1> bins_{};
  std::uint64_t count_ = 0;
  std::int64_t max_ns_ = 0;
  double sum_ns_ = 0.0;
};

struct LoopSummary {
  double rate_hz = 0.0;
  std::uint64_t ticks = 0;
  std::uint64_t missed_deadlines = 0;  // ticks that ended after the next tick was due
  std::uint64_t skipped_ticks = 0;     // slots dropped after an overrun longer than a period
  double on_time_fraction = 0.0;       // ticks that started within the tolerance
  double lateness_p50_us = 0.0;
  double lateness_p99_us = 0.0;
  double lateness_p999_us = 0.0;
  double lateness_max_us = 0.0;
  double period_p50_us = 0.0;
  double period_p99_us = 0.0;
  double work_p99_us = 0.0;
};

class PeriodStats {
 public:
  void reset() noexcept;
  // lateness: start - scheduled start; period: start - previous start (negative: first tick).
  void record(std::int64_t lateness_ns, std::int64_t period_ns, std::int64_t work_ns,
              bool missed_deadline, bool on_time) noexcept;
  void record_skipped(std::uint64_t n) noexcept { skipped_ += n; }
  LoopSummary summary(double rate_hz) const noexcept;

 private:
  DurationHistogram lateness_;
  DurationHistogram period_;
  DurationHistogram work_;
  std::uint64_t missed_ = 0;
  std::uint64_t skipped_ = 0;
  std::uint64_t on_time_ = 0;
};

}  // namespace sb::haptics
