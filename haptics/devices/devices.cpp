#include <cstring>

#include "haptics/devices/glove.h"
#include "haptics/devices/workstation.h"

namespace sb::haptics {
namespace {
constexpr const char* kJointNames[kGloveAngles] = {
    "thumb_roll",  "thumb_mcp",  "thumb_ip",  "thumb_abduction",       "index_mcp",
    "index_pip",   "index_dip",  "middle_mcp", "middle_pip",           "middle_dip",
    "middle_index_abduction",    "ring_mcp",   "ring_pip",             "ring_dip",
    "ring_middle_abduction",     "little_mcp", "little_pip",           "little_dip",
    "little_ring_abduction",     "palm_arch",  "wrist_pitch",          "wrist_yaw"};
}  // namespace

const char* glove_joint_name(int joint) noexcept {
  return joint >= 0 && joint < kGloveAngles ? kJointNames[joint] : "";
}

int glove_joint_from_name(const char* name) noexcept {
  for (int i = 0; i < kGloveAngles; ++i) {
    if (std::strcmp(name, kJointNames[i]) == 0) {
      return i;
    }
  }
  return -1;
}

const char* hand_name(int hand) noexcept { return hand == kLeftHand ? "left" : "right"; }

}  // namespace sb::haptics
