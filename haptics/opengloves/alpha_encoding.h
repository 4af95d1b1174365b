// The OpenGloves serial protocol, alpha encoding (LucidGloves and compatible DIY gloves), as
// described by the OpenGloves driver documentation ("Driver Input", encoding schemes):
//
// Glove -> host, one ASCII line per sample ending in '\n': a key followed by a decimal value,
// repeated. Single-letter keys: A..E curl of thumb, index, middle, ring, little (0 = open,
// max_analog = fully curled); F, G joystick x, y (0..max, centre max/2); H joystick click; I
// trigger button; J A button; K B button; L grab gesture; M pinch gesture; N menu; O calibrate;
// P analog trigger. Long keys in brackets: (AB)..(EB) splay per finger (max/2 = straight),
// (XAY) the joint Y (A..D) of finger X. A button key without a value is pressed; absent, it is
// released.
//
// Host -> glove: "A<t>B<i>C<m>D<r>E<l>\n", force-feedback per finger, 0 (free) .. 1000 (full).
//
// This file is pure parsing and formatting (no I/O, no allocation in decode): LineAssembler
// collects bytes into lines (garbage, partial and overlong lines are dropped and counted),
// decode_alpha_line() validates one line.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string_view>

namespace sb::haptics::opengloves {

inline constexpr int kDefaultMaxAnalog = 1023;
inline constexpr std::size_t kMaxLineBytes = 150;  // longer lines are garbage
inline constexpr int kMaxForceFeedback = 1000;

enum Button : std::uint32_t {
  kButtonJoystick = 1U << 0,
  kButtonTrigger = 1U << 1,
  kButtonA = 1U << 2,
  kButtonB = 1U << 3,
  kButtonGrab = 1U << 4,
  kButtonPinch = 1U << 5,
  kButtonMenu = 1U << 6,
  kButtonCalibrate = 1U << 7,
};

struct AlphaInput {
  std::array<bool, 5> has_curl{};
  std::array<double, 5> curl{};  // 0 open .. 1 curled
  std::array<int, 5> curl_raw{};
  std::array<bool, 5> has_splay{};
  std::array<double, 5> splay{};  // -1 .. 1, 0 straight
  std::array<int, 5> splay_raw{};
  std::array<std::array<bool, 4>, 5> has_joint{};
  std::array<std::array<double, 4>, 5> joint{};  // per-joint curl 0..1
  double joy_x = 0.0;                            // -1 .. 1
  double joy_y = 0.0;
  double trigger = 0.0;  // 0 .. 1
  std::uint32_t buttons = 0;
  int unknown_keys = 0;
};

enum class DecodeStatus : std::uint8_t {
  kOk,
  kEmpty,         // nothing that looks like a key
  kOutOfRange,    // a value beyond max_analog (the whole line is rejected)
  kMalformed,     // a bracket key not closed, a value too long
};
const char* decode_status_name(DecodeStatus s) noexcept;

DecodeStatus decode_alpha_line(std::string_view line, int max_analog, AlphaInput& out) noexcept;

// Formats the force-feedback command; pulls are fractions 0..1 (clamped; NaN counts as 0).
// Returns the number of characters written (buffer of at least 40 bytes).
std::size_t encode_force_feedback(const std::array<double, 5>& fraction, char* buffer,
                                  std::size_t size) noexcept;

// Splits a byte stream into lines without allocating (fixed buffer).
class LineAssembler {
 public:
  // Feeds bytes; calls on_line(std::string_view) for each complete line.
  template <class OnLine>
  void feed(const char* data, std::size_t n, OnLine&& on_line) {
    for (std::size_t i = 0; i < n; ++i) {
      const char c = data[i];
      if (c == '\n') {
        if (overflow_) {
          ++dropped_;
        } else if (len_ > 0) {
          on_line(std::string_view(buf_.data(), len_));
        }
        len_ = 0;
        overflow_ = false;
      } else if (c == '\r') {
        continue;
      } else if (len_ < kMaxLineBytes) {
        buf_[len_++] = c;
      } else {
        overflow_ = true;
      }
    }
  }
  void reset() noexcept {
    len_ = 0;
    overflow_ = false;
  }
  std::uint64_t dropped_lines() const noexcept { return dropped_; }

 private:
  std::array<char, kMaxLineBytes> buf_{};
  std::size_t len_ = 0;
  bool overflow_ = false;
  std::uint64_t dropped_ = 0;
};

}  // namespace sb::haptics::opengloves
