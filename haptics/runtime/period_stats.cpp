#include "haptics/runtime/period_stats.h"

#include <algorithm>
#include <cmath>

namespace sb::haptics {

void DurationHistogram::record_ns(std::int64_t ns) noexcept {
  ns = std::max<std::int64_t>(ns, 0);
  const std::int64_t us = ns / 1000;
  bins_[static_cast<std::size_t>(std::min(us, kMaxUs))] += 1;
  ++count_;
  max_ns_ = std::max(max_ns_, ns);
  sum_ns_ += static_cast<double>(ns);
}

void DurationHistogram::reset() noexcept {
  bins_.fill(0);
  count_ = 0;
  max_ns_ = 0;
  sum_ns_ = 0.0;
}

double DurationHistogram::quantile_us(double q) const noexcept {
  if (count_ == 0) {
    return 0.0;
  }
  q = std::clamp(q, 0.0, 1.0);
  // The smallest bin whose cumulative count reaches ceil(q * n).
  const auto target = std::max<std::uint64_t>(
      1, static_cast<std::uint64_t>(std::ceil(q * static_cast<double>(count_))));
  std::uint64_t seen = 0;
  for (std::size_t i = 0; i < bins_.size(); ++i) {
    seen += bins_[i];
    if (seen >= target) {
      if (static_cast<std::int64_t>(i) == kMaxUs) {
        return static_cast<double>(max_ns_) / 1000.0;
      }
      return std::min(static_cast<double>(i + 1), static_cast<double>(max_ns_) / 1000.0);
    }
  }
  return static_cast<double>(max_ns_) / 1000.0;
}

double DurationHistogram::mean_us() const noexcept {
  return count_ == 0 ? 0.0 : sum_ns_ / static_cast<double>(count_) / 1000.0;
}

void PeriodStats::reset() noexcept {
  lateness_.reset();
  period_.reset();
  work_.reset();
  missed_ = skipped_ = on_time_ = 0;
}

void PeriodStats::record(std::int64_t lateness_ns, std::int64_t period_ns, std::int64_t work_ns,
                         bool missed_deadline, bool on_time) noexcept {
  lateness_.record_ns(lateness_ns);
  if (period_ns >= 0) {
    period_.record_ns(period_ns);
  }
  work_.record_ns(work_ns);
  missed_ += missed_deadline ? 1 : 0;
  on_time_ += on_time ? 1 : 0;
}

LoopSummary PeriodStats::summary(double rate_hz) const noexcept {
  LoopSummary s;
  s.rate_hz = rate_hz;
  s.ticks = lateness_.count();
  s.missed_deadlines = missed_ + skipped_;
  s.skipped_ticks = skipped_;
  const double slots = static_cast<double>(s.ticks + skipped_);
  s.on_time_fraction = slots > 0 ? static_cast<double>(on_time_) / slots : 0.0;
  s.lateness_p50_us = lateness_.quantile_us(0.50);
  s.lateness_p99_us = lateness_.quantile_us(0.99);
  s.lateness_p999_us = lateness_.quantile_us(0.999);
  s.lateness_max_us = static_cast<double>(lateness_.max_ns()) / 1000.0;
  s.period_p50_us = period_.quantile_us(0.50);
  s.period_p99_us = period_.quantile_us(0.99);
  s.work_p99_us = work_.quantile_us(0.99);
  return s;
}

}  // namespace sb::haptics
