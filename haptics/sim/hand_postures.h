// Named hand postures as 22 glove angles (GloveJoint order), for the simulated user and for
// scripts: "open", "fist", "point" (index out), "two" (index and middle out), "relaxed".
// A HandProfile scales them per simulated user (how far this person curls and spreads).
//
// Pure functions: any thread.
#pragma once

#include <string_view>
#include <vector>

#include "haptics/devices/glove.h"

namespace sb::haptics::sim {

struct HandProfile {
  double curl_scale = 1.0;    // multiplies flexion angles
  double spread_scale = 1.0;  // multiplies abduction angles
  double open_flex_rad = 0.05;  // residual flexion of an "open" finger
};

// Per finger curl in [0, 1] (thumb, index, middle, ring, little) and a spread in [0, 1].
struct PostureShape {
  std::array<double, kFingers> curl{};
  double spread = 0.0;
};

// The glove angles of a posture shape for a given hand.
GloveAngles posture_angles(const PostureShape& shape, const HandProfile& profile = {}) noexcept;
// false when the name is unknown.
bool named_posture(std::string_view name, PostureShape& out) noexcept;
std::vector<std::string_view> posture_names();

// Largest flexion of each flexion joint for curl = 1, radians (index by GloveJoint; 0 for joints
// that do not flex with curl). The finger pull actuators act along these.
double flexion_range_rad(int joint) noexcept;
// Which finger (0..4) a joint belongs to for the pull actuators, -1 for none.
int finger_of_joint(int joint) noexcept;

}  // namespace sb::haptics::sim
