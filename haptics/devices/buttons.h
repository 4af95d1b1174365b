// Buttons (and the joystick of a glove): a bit mask of pressed buttons plus two axes.
// Threading: as Tracker.
#pragma once

#include <cstdint>

#include "haptics/devices/capabilities.h"

namespace sb::haptics {

inline constexpr int kMaxButtons = 32;

struct ButtonSample {
  std::int64_t t_ns = 0;
  std::uint64_t sequence = 0;
  std::uint32_t pressed = 0;   // bit i: button i is down
  double axis_x = 0.0;         // joystick, [-1, 1]
  double axis_y = 0.0;
  bool valid = false;
};

class Buttons {
 public:
  virtual ~Buttons() = default;
  virtual const DeviceCapabilities& capabilities() const noexcept = 0;
  virtual bool read(ButtonSample& out) noexcept = 0;
  virtual bool connected() const noexcept = 0;
};

}  // namespace sb::haptics
