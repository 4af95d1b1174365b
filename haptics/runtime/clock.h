// Clocks for every Sculptbench loop.
//
// Each loop is given a Clock: the steady clock in live use, a virtual clock in tests and scripted
// sessions, so that a scripted run is deterministic and no test depends on how busy the machine
// is. Timestamps are steady-clock nanoseconds (`*_ns`), as DESIGN.md says.
//
// Threading: SteadyClock is safe from any thread. VirtualClock is safe to read from any thread;
// its time is advanced by the one thread that drives the simulation (sleep_until_ns or
// advance_ns), which makes a virtual run single-threaded in time.
#pragma once

#include <atomic>
#include <cstdint>

namespace sb::haptics {

class Clock {
 public:
  virtual ~Clock() = default;
  // Current time, nanoseconds on a monotonic scale.
  virtual std::int64_t now_ns() const noexcept = 0;
  // Returns once now_ns() >= t_ns. The steady clock blocks; the virtual clock jumps forward.
  virtual void sleep_until_ns(std::int64_t t_ns) noexcept = 0;
  // True when time only moves because somebody moves it (tests, scripted runs).
  virtual bool is_virtual() const noexcept = 0;
};

// CLOCK_MONOTONIC, the same scale as std::chrono::steady_clock on Linux.
class SteadyClock final : public Clock {
 public:
  std::int64_t now_ns() const noexcept override;
  // Absolute-deadline sleep (clock_nanosleep with TIMER_ABSTIME), restarted after signals.
  void sleep_until_ns(std::int64_t t_ns) noexcept override;
  bool is_virtual() const noexcept override { return false; }
};

class VirtualClock final : public Clock {
 public:
  explicit VirtualClock(std::int64_t start_ns = 0) noexcept : now_ns_(start_ns) {}

  std::int64_t now_ns() const noexcept override { return now_ns_.load(std::memory_order_acquire); }
  // Moves time forward to t_ns (never backward).
  void sleep_until_ns(std::int64_t t_ns) noexcept override;
  bool is_virtual() const noexcept override { return true; }

  void advance_ns(std::int64_t dt_ns) noexcept;

 private:
  std::atomic<std::int64_t> now_ns_;
};

}  // namespace sb::haptics
