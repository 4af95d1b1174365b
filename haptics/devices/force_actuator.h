// Force actuators: a 3-DOF wrist actuator (an exoskeleton arm) and per-finger pull actuators.
//
// Drivers receive only forces that went through the force guard (haptics/force_guard.h); they
// still refuse non-finite values. Forces are in the actuator's own frame (for a wrist
// actuator, the arm's base frame, the frame its tracker reports in), newtons.
//
// Threading: called by the haptic loop's thread only; write() never blocks, allocates or locks.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>

#include "haptics/devices/capabilities.h"
#include "haptics/devices/glove.h"

namespace sb::haptics {

class WristForceActuator {
 public:
  virtual ~WristForceActuator() = default;
  virtual const DeviceCapabilities& capabilities() const noexcept = 0;
  // Returns false when the device is disconnected or rejected the value (nothing applied).
  virtual bool write(const Eigen::Vector3d& force_n, std::int64_t t_ns) noexcept = 0;
  virtual bool connected() const noexcept = 0;
};

using FingerForces = std::array<double, kFingers>;  // pull per finger, newtons, >= 0

class FingerForceActuators {
 public:
  virtual ~FingerForceActuators() = default;
  virtual const DeviceCapabilities& capabilities() const noexcept = 0;
  virtual bool write(const FingerForces& pull_n, std::int64_t t_ns) noexcept = 0;
  virtual bool connected() const noexcept = 0;
};

}  // namespace sb::haptics
