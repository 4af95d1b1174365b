// A data glove: 22 joint angles in radians, with the raw sensor values they came from.
//
// The angle layout is the CyberGlove's 22 sensors (seed 003, section 3.3), indexed by
// GloveJoint. Flexion is positive when the finger curls; abduction is positive when the fingers
// spread. Threading: as Tracker.
#pragma once

#include <array>
#include <cstdint>

#include "haptics/devices/capabilities.h"

namespace sb::haptics {

inline constexpr int kGloveAngles = 22;
inline constexpr int kFingers = 5;  // thumb, index, middle, ring, little

enum GloveJoint : int {
  kThumbRoll = 0,
  kThumbMcp,
  kThumbIp,
  kThumbAbduction,
  kIndexMcp,
  kIndexPip,
  kIndexDip,
  kMiddleMcp,
  kMiddlePip,
  kMiddleDip,
  kMiddleIndexAbduction,
  kRingMcp,
  kRingPip,
  kRingDip,
  kRingMiddleAbduction,
  kLittleMcp,
  kLittlePip,
  kLittleDip,
  kLittleRingAbduction,
  kPalmArch,
  kWristPitch,
  kWristYaw,
};

// Stable names of the 22 joints, for files and scripts ("index_pip", ...).
const char* glove_joint_name(int joint) noexcept;
// -1 when the name is not a joint.
int glove_joint_from_name(const char* name) noexcept;

using GloveAngles = std::array<double, kGloveAngles>;

struct GloveSample {
  std::int64_t t_ns = 0;
  std::uint64_t sequence = 0;
  GloveAngles angles_rad{};
  std::array<double, kGloveAngles> raw{};  // sensor values as the device sent them
  bool valid = false;
};

class Glove {
 public:
  virtual ~Glove() = default;
  virtual const DeviceCapabilities& capabilities() const noexcept = 0;
  virtual bool read(GloveSample& out) noexcept = 0;
  virtual bool connected() const noexcept = 0;
};

}  // namespace sb::haptics
