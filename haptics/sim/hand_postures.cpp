#include "haptics/sim/hand_postures.h"

namespace sb::haptics::sim {
namespace {

struct Named {
  std::string_view name;
  PostureShape shape;
};

const Named kNamed[] = {
    {"open", {{0.0, 0.0, 0.0, 0.0, 0.0}, 0.8}},
    {"relaxed", {{0.2, 0.25, 0.3, 0.35, 0.4}, 0.3}},
    {"fist", {{0.9, 1.0, 1.0, 1.0, 1.0}, 0.0}},
    {"point", {{0.8, 0.0, 1.0, 1.0, 1.0}, 0.0}},
    {"two", {{0.8, 0.0, 0.0, 1.0, 1.0}, 0.4}},
};

}  // namespace

double flexion_range_rad(int joint) noexcept {
  switch (joint) {
    case kThumbMcp: return 0.7;
    case kThumbIp: return 0.9;
    case kIndexMcp: case kMiddleMcp: case kRingMcp: case kLittleMcp: return 1.4;
    case kIndexPip: case kMiddlePip: case kRingPip: case kLittlePip: return 1.6;
    case kIndexDip: case kMiddleDip: case kRingDip: case kLittleDip: return 1.1;
    default: return 0.0;
  }
}

int finger_of_joint(int joint) noexcept {
  switch (joint) {
    case kThumbRoll: case kThumbMcp: case kThumbIp: return 0;
    case kIndexMcp: case kIndexPip: case kIndexDip: return 1;
    case kMiddleMcp: case kMiddlePip: case kMiddleDip: return 2;
    case kRingMcp: case kRingPip: case kRingDip: return 3;
    case kLittleMcp: case kLittlePip: case kLittleDip: return 4;
    default: return -1;
  }
}

GloveAngles posture_angles(const PostureShape& s, const HandProfile& p) noexcept {
  GloveAngles a{};
  for (int j = 0; j < kGloveAngles; ++j) {
    const int f = finger_of_joint(j);
    const double range = flexion_range_rad(j);
    if (f >= 0 && range > 0.0) {
      a[j] = p.open_flex_rad + (range * p.curl_scale - p.open_flex_rad) * s.curl[f];
    }
  }
  a[kThumbRoll] = 0.2 + 0.5 * s.curl[0];
  const double spread = 0.35 * p.spread_scale * s.spread;
  a[kThumbAbduction] = 0.2 + 0.6 * p.spread_scale * s.spread * (1.0 - s.curl[0]);
  // Adjacent fingers cannot spread apart when both are curled.
  a[kMiddleIndexAbduction] = spread * (1.0 - 0.5 * (s.curl[1] + s.curl[2])) + 0.1 * (s.curl[2] - s.curl[1]);
  a[kRingMiddleAbduction] = spread * (1.0 - 0.5 * (s.curl[2] + s.curl[3]));
  a[kLittleRingAbduction] = spread * (1.0 - 0.5 * (s.curl[3] + s.curl[4]));
  a[kPalmArch] = 0.1 + 0.3 * s.curl[4];
  a[kWristPitch] = 0.0;
  a[kWristYaw] = 0.0;
  return a;
}

bool named_posture(std::string_view name, PostureShape& out) noexcept {
  for (const auto& n : kNamed) {
    if (n.name == name) {
      out = n.shape;
      return true;
    }
  }
  return false;
}

std::vector<std::string_view> posture_names() {
  std::vector<std::string_view> v;
  for (const auto& n : kNamed) {
    v.push_back(n.name);
  }
  return v;
}

}  // namespace sb::haptics::sim
