// The devices of one workstation as the haptic loop sees them: per hand a wrist tracker, a
// glove, a wrist force actuator, finger force actuators and buttons, plus a head tracker. Any
// pointer may be null (that device is absent). Drivers own the devices; this only refers.
#pragma once

#include <array>

#include "haptics/devices/buttons.h"
#include "haptics/devices/force_actuator.h"
#include "haptics/devices/glove.h"
#include "haptics/devices/tracker.h"

namespace sb::haptics {

inline constexpr int kHands = 2;
enum Hand : int { kLeftHand = 0, kRightHand = 1 };
const char* hand_name(int hand) noexcept;  // "left", "right"

struct HandDevices {
  Tracker* wrist = nullptr;
  Glove* glove = nullptr;
  WristForceActuator* wrist_force = nullptr;
  FingerForceActuators* finger_force = nullptr;
  Buttons* buttons = nullptr;
};

struct WorkstationDevices {
  std::array<HandDevices, kHands> hands{};
  Tracker* head = nullptr;
};

}  // namespace sb::haptics
