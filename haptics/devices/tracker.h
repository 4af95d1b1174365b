// A 6-DOF tracker: the pose of the tracked body in the tracker's own reference frame.
//
// Naming after Monado: T_ref_tracker maps coordinates of the tracked body into the tracker's
// reference frame. Calibration (not the driver) owns the transform from that reference frame
// into the workbench frame, and the offset from the tracked body to the hand.
//
// Threading: a driver's methods are called by one thread, the haptic loop's. read() never
// blocks, allocates or locks.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>

#include "haptics/devices/capabilities.h"

namespace sb::haptics {

struct TrackerSample {
  std::int64_t t_ns = 0;        // when the pose was measured, steady-clock nanoseconds
  std::uint64_t sequence = 0;   // increases by one per new measurement
  Eigen::Isometry3d T_ref_tracker = Eigen::Isometry3d::Identity();
  bool valid = false;           // the driver's own opinion (tracking lost: false)
};

class Tracker {
 public:
  virtual ~Tracker() = default;
  virtual const DeviceCapabilities& capabilities() const noexcept = 0;
  // Copies the newest sample into out and returns true; false when the device has never
  // produced one or is disconnected (out untouched).
  virtual bool read(TrackerSample& out) noexcept = 0;
  virtual bool connected() const noexcept = 0;
};

}  // namespace sb::haptics
