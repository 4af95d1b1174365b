// The force guard: the one path by which a force reaches an actuator (DESIGN.md, "The force
// guard"). One guard per actuator; each update() takes the force the loop wants and the faults it
// saw this tick, and returns the force that may be sent.
//
//   disarmed --request_arm()--> waiting for a small command --|cmd| <= engage threshold-->
//   ramping in (gain 0 -> 1 over ramp_in_s) --> active
//   ramping in or active --fault--> fault ramp-down (to zero within fault_ramp_periods ticks)
//   --> tripped (zero until request_arm(), which starts over at "waiting");
//   waiting --fault--> tripped at once (it sends nothing yet), once a tick without faults has
//   been seen since the arming (faults before that, devices still starting, keep it waiting)
//
// On top of the state machine every output is clamped to min(device rating, configured limit),
// the rating itself at most kMaxForceRatingN (kMaxFingerRatingN for fingers),
// and rate-limited (slew_rate_n_per_s) except on the way down after a fault, which must reach
// zero within two loop periods whatever the slew limit. A non-finite command is never sent: it
// counts as a fault (kNonFiniteCommand).
//
// Threading: one guard belongs to the haptic loop's thread. update() never blocks, allocates,
// locks or throws. request_arm() is called on that thread too (the loop forwards requests that
// other threads post through an atomic flag).
#pragma once

#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <string>

#include <Eigen/Core>

#include "haptics/devices/capabilities.h"

namespace sb::haptics {

// Named limits, each with a test in tests/haptics/test_force_guard.cpp.
// Fastest change of the output in normal operation: 4 N per millisecond.
inline constexpr double kDefaultSlewRateNPerS = 4000.0;
// The guard engages only once the commanded force is at most this large.
inline constexpr double kEngageThresholdN = 0.5;
// Duration of the ramp-in after arming (gain 0 -> 1, linear).
inline constexpr double kDefaultRampInS = 0.25;
// After a fault the output reaches zero within this many loop periods.
inline constexpr int kFaultRampPeriods = 2;
// Hard caps on a guard's rating, whatever a device, configuration or recording claims: the
// strongest actuators the design names (DESIGN.md: HapticMaster 250 N for arms and wrists,
// CyberGrasp 10 N per finger). A rating above them is refused.
inline constexpr double kMaxForceRatingN = kHapticMasterRatingN;
inline constexpr double kMaxFingerRatingN = kCyberGraspFingerRatingN;

enum class GuardState : std::uint8_t {
  kDisarmed,             // never armed: output zero
  kWaitingForSmallForce,  // armed on request, waiting for |command| <= engage threshold
  kRampingIn,
  kActive,
  kFaultRampDown,
  kTripped,              // a fault stopped it: output zero until request_arm()
};
const char* guard_state_name(GuardState s) noexcept;

// Why a guard tripped (bit mask).
enum GuardFault : std::uint32_t {
  kFaultNone = 0,
  kFaultLoopOverrun = 1U << 0,
  kFaultStaleSnapshot = 1U << 1,
  kFaultMissingSample = 1U << 2,
  kFaultInvalidSample = 1U << 3,  // NaN, out of the workspace, timestamp jump
  kFaultDisconnected = 1U << 4,
  kFaultNonFiniteCommand = 1U << 5,
  kFaultWriteFailed = 1U << 6,
};
// "loop_overrun|stale_snapshot" (allocates: not for the loop thread).
std::string guard_faults_text(std::uint32_t faults);

struct ForceGuardLimits {
  double rating_n = 0.0;  // the device's rating (DeviceCapabilities::max_force_n)
  double limit_n = 0.0;   // configured limit; <= 0 means the rating
  double slew_rate_n_per_s = kDefaultSlewRateNPerS;
  double engage_threshold_n = kEngageThresholdN;
  double ramp_in_s = kDefaultRampInS;
  int fault_ramp_periods = kFaultRampPeriods;
  bool pull_only = false;  // components clamped to >= 0 (finger pull actuators)
};

template <int N>
class ForceGuard {
 public:
  using Vec = Eigen::Matrix<double, N, 1>;

  // Throws std::invalid_argument when the rating is not positive, the limit exceeds the rating,
  // or a rate, threshold, ramp or period count is not positive.
  explicit ForceGuard(const ForceGuardLimits& limits) : limits_(limits) {
    if (!(limits_.rating_n > 0.0) || !std::isfinite(limits_.rating_n)) {
      throw std::invalid_argument("force guard: rating_n must be positive, got " +
                                  std::to_string(limits_.rating_n));
    }
    const double cap = limits_.pull_only ? kMaxFingerRatingN : kMaxForceRatingN;
    if (limits_.rating_n > cap) {
      throw std::invalid_argument("force guard: rating_n " + std::to_string(limits_.rating_n) +
                                  " N exceeds the hard cap of " + std::to_string(cap) +
                                  " N (the strongest device supported)");
    }
    if (limits_.limit_n <= 0.0) {
      limits_.limit_n = limits_.rating_n;
    }
    if (limits_.limit_n > limits_.rating_n) {
      throw std::invalid_argument("force guard: limit_n " + std::to_string(limits_.limit_n) +
                                  " exceeds the device rating " +
                                  std::to_string(limits_.rating_n));
    }
    if (!(limits_.slew_rate_n_per_s > 0.0) || !(limits_.engage_threshold_n > 0.0) ||
        !(limits_.ramp_in_s > 0.0) || limits_.fault_ramp_periods < 1) {
      throw std::invalid_argument(
          "force guard: slew_rate_n_per_s, engage_threshold_n, ramp_in_s and "
          "fault_ramp_periods must be positive");
    }
  }

  // Arms a disarmed or tripped guard; it then waits for a small command and ramps in.
  void request_arm() noexcept {
    if (state_ == GuardState::kDisarmed || state_ == GuardState::kTripped) {
      state_ = GuardState::kWaitingForSmallForce;
      seen_fault_free_ = false;
    }
  }

  // Output zero at once and forget the arming (for shutdown; faults use the ramp).
  void disarm() noexcept {
    state_ = GuardState::kDisarmed;
    output_.setZero();
    gain_ = 0.0;
  }

  // One loop tick: dt_s is the loop period. Returns the force that may be sent.
  //
  // braced_for: the part of the command that is a steady support the user expects (gravity
  // compensation). Engagement waits only for the rest (contact forces) to be small; the ramp-in
  // then brings in the whole command, support included, so it still never steps.
  const Vec& update(const Vec& commanded, std::uint32_t faults, double dt_s,
                    const Vec& braced_for = Vec::Zero()) noexcept {
    Vec cmd = commanded;
    if (!cmd.allFinite()) {
      faults |= kFaultNonFiniteCommand;
      cmd.setZero();
    }
    last_faults_ = faults;
    switch (state_) {
      case GuardState::kDisarmed:
      case GuardState::kTripped:
        output_.setZero();
        return output_;
      case GuardState::kWaitingForSmallForce:
        output_.setZero();
        if (faults != kFaultNone) {
          // A fault after a fault-free tick since the arming trips the guard as it would an
          // engaged one: it stays off until the next request_arm(). (It used to go on waiting,
          // and engaged on its own once the device was back, the command being zero for the
          // tick it returned.) Faults that were there when it was armed (devices still
          // starting, no sample yet) only delay the engagement.
          if (seen_fault_free_) {
            trip_faults_ |= faults;
            state_ = GuardState::kTripped;
            gain_ = 0.0;
          }
          return output_;
        }
        seen_fault_free_ = true;
        if (braced_for.allFinite() && (cmd - braced_for).norm() <= limits_.engage_threshold_n) {
          state_ = GuardState::kRampingIn;
          gain_ = 0.0;
        }
        return output_;
      case GuardState::kFaultRampDown:
        step_fault_ramp();
        return output_;
      case GuardState::kRampingIn:
      case GuardState::kActive:
        break;
    }
    if (faults != kFaultNone) {
      trip_faults_ |= faults;
      state_ = GuardState::kFaultRampDown;
      fault_start_ = output_;
      fault_ticks_left_ = limits_.fault_ramp_periods;
      step_fault_ramp();
      return output_;
    }
    if (state_ == GuardState::kRampingIn) {
      gain_ += dt_s / limits_.ramp_in_s;
      if (gain_ >= 1.0) {
        gain_ = 1.0;
        state_ = GuardState::kActive;
      }
    }
    Vec target = clamp_magnitude(cmd) * gain_;
    const Vec delta = target - output_;
    const double max_step = limits_.slew_rate_n_per_s * dt_s;
    const double step = delta.norm();
    output_ = step > max_step ? Vec(output_ + delta * (max_step / step)) : target;
    return output_;
  }

  GuardState state() const noexcept { return state_; }
  bool armed() const noexcept {
    return state_ == GuardState::kRampingIn || state_ == GuardState::kActive;
  }
  // Faults that tripped the guard since construction or the last clear_trip_faults().
  std::uint32_t trip_faults() const noexcept { return trip_faults_; }
  void clear_trip_faults() noexcept { trip_faults_ = 0; }
  std::uint32_t last_faults() const noexcept { return last_faults_; }
  const Vec& output() const noexcept { return output_; }
  double gain() const noexcept { return gain_; }
  const ForceGuardLimits& limits() const noexcept { return limits_; }

 private:
  Vec clamp_magnitude(Vec v) const noexcept {
    if (limits_.pull_only) {
      v = v.cwiseMax(0.0);
    }
    const double n = v.norm();
    if (!std::isfinite(n)) {
      // A finite command whose norm overflows (components beyond about 1e154): scaled by its
      // largest component first, so that it is clamped to the limit along its direction rather
      // than to a force of zero.
      v /= v.cwiseAbs().maxCoeff();
      v *= limits_.limit_n / v.norm();
    } else if (n > limits_.limit_n) {
      v *= limits_.limit_n / n;
    }
    return v;
  }

  void step_fault_ramp() noexcept {
    --fault_ticks_left_;
    if (fault_ticks_left_ <= 0) {
      output_.setZero();
      gain_ = 0.0;
      state_ = GuardState::kTripped;
      return;
    }
    output_ = fault_start_ * (static_cast<double>(fault_ticks_left_) / limits_.fault_ramp_periods);
  }

  ForceGuardLimits limits_;
  GuardState state_ = GuardState::kDisarmed;
  Vec output_ = Vec::Zero();
  Vec fault_start_ = Vec::Zero();
  double gain_ = 0.0;
  int fault_ticks_left_ = 0;
  bool seen_fault_free_ = false;  // a tick without faults since request_arm()
  std::uint32_t trip_faults_ = 0;
  std::uint32_t last_faults_ = 0;
};

using WristForceGuard = ForceGuard<3>;
using FingerForceGuard = ForceGuard<1>;

}  // namespace sb::haptics
