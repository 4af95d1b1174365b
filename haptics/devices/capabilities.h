// What a device can do, declared by every driver (after CHAI3D's cHapticDeviceInfo): its rates,
// the degrees of freedom it senses and actuates, its force rating and its workspace. The force
// guard clamps against max_force_n; the haptic loop checks samples against the workspace.
//
// Depends on nothing but Eigen. Plain values: safe to copy between threads.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <string>

namespace sb::haptics {

// Force ratings of the actuators Sculptbench knows (DESIGN.md, "The force guard"), newtons.
inline constexpr double kCyberForceWristRatingN = 80.0;
inline constexpr double kCyberGraspFingerRatingN = 10.0;
inline constexpr double kHapticMasterRatingN = 250.0;

enum class DeviceKind : std::uint8_t {
  kTracker,
  kGlove,
  kWristForce,
  kFingerForce,
  kButtons,
};

struct DeviceCapabilities {
  std::string name;            // e.g. "sim.right.wrist_tracker"
  DeviceKind kind = DeviceKind::kTracker;
  double sample_rate_hz = 0.0;  // sensing rate; 0 when the device senses nothing
  double command_rate_hz = 0.0;  // how often it accepts commands; 0 when it actuates nothing
  int dof_sensed = 0;
  int dof_actuated = 0;
  double max_force_n = 0.0;    // per actuated DOF (per finger for finger actuators)
  // Axis-aligned box in the device's own frame (metres) where samples are plausible.
  Eigen::AlignedBox3d workspace_m{Eigen::Vector3d::Constant(-1e9), Eigen::Vector3d::Constant(1e9)};
};

}  // namespace sb::haptics
