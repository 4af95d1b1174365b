#include "haptics/runtime/clock.h"

#include <cerrno>
#include <ctime>

namespace sb::haptics {
namespace {
constexpr std::int64_t kNsPerS = 1'000'000'000;
}

std::int64_t SteadyClock::now_ns() const noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * kNsPerS + ts.tv_nsec;
}

void SteadyClock::sleep_until_ns(std::int64_t t_ns) noexcept {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(t_ns / kNsPerS);
  ts.tv_nsec = static_cast<long>(t_ns % kNsPerS);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

void VirtualClock::sleep_until_ns(std::int64_t t_ns) noexcept {
  std::int64_t cur = now_ns_.load(std::memory_order_relaxed);
  while (cur < t_ns &&
         !now_ns_.compare_exchange_weak(cur, t_ns, std::memory_order_acq_rel)) {
  }
}

void VirtualClock::advance_ns(std::int64_t dt_ns) noexcept {
  if (dt_ns > 0) {
    now_ns_.fetch_add(dt_ns, std::memory_order_acq_rel);
  }
}

}  // namespace sb::haptics
