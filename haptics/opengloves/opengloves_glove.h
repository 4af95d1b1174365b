// An OpenGloves glove (LucidGloves and compatible) on a serial port, through libserialport:
// curls, splay, joystick and buttons come in as alpha-encoded lines (alpha_encoding.h) and are
// exposed as a 22-angle Glove and as Buttons; finger pulls go out as force-feedback commands
// through FingerForceActuators.
//
// Ports that libserialport does not list (it knows only /sys/class/tty entries, so not
// pseudo-terminals such as glove bridges and emulators) are opened directly with termios, raw,
// at the configured baud rate; everything above the byte stream is the same.
//
// An I/O thread owns the port: it opens it (and reopens it after the port vanished, every
// reconnect_interval_s), reads with a short timeout, decodes, and publishes the newest sample
// through a SeqLock; the haptic loop's read() and write() only touch SeqLocks and atomics, so
// they never block, allocate or lock. Lines that are garbage, partial, overlong, out of range
// or malformed are dropped and counted; unknown keys are counted and ignored.
//
// Angles: a finger's curl c (0 open .. 1 curled) becomes c times the flexion range of each of
// its joints (MCP 1.4, PIP 1.6, DIP 1.1 rad; thumb MCP 0.7, IP 0.9), or the per-joint values
// when the glove sends them; splay s (-1 .. 1) becomes 0.35 s rad on the finger's abduction
// joint. The raw values kept beside the angles are the received integers.
//
// Threading: construct and destroy on one thread; the device interfaces belong to the haptic
// loop's thread; stats() from any thread.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <thread>

#include "haptics/devices/buttons.h"
#include "haptics/devices/force_actuator.h"
#include "haptics/devices/glove.h"
#include "haptics/runtime/clock.h"
#include "haptics/runtime/latest_value.h"

namespace sb::haptics::opengloves {

struct OpenGlovesConfig {
  std::string port;            // e.g. /dev/ttyUSB0, /dev/rfcomm0
  int baud = 115200;
  int max_analog = 1023;       // firmware's ANALOG_MAX
  double max_pull_n = 5.0;     // force of a full (1000) force-feedback command
  double command_rate_hz = 100.0;
  double reconnect_interval_s = 0.2;
  std::string name = "opengloves";
};

struct OpenGlovesStats {
  std::uint64_t lines = 0;
  std::uint64_t samples = 0;
  std::uint64_t rejected_lines = 0;  // out of range, malformed, empty
  std::uint64_t dropped_lines = 0;   // overlong
  std::uint64_t unknown_keys = 0;
  std::uint64_t disconnects = 0;
  std::uint64_t commands_sent = 0;
};

class OpenGlovesGlove {
 public:
  // Starts the I/O thread. Throws std::invalid_argument for an empty port name or bad numbers.
  OpenGlovesGlove(Clock& clock, const OpenGlovesConfig& config);
  ~OpenGlovesGlove();
  OpenGlovesGlove(const OpenGlovesGlove&) = delete;
  OpenGlovesGlove& operator=(const OpenGlovesGlove&) = delete;

  Glove& glove() noexcept;
  Buttons& buttons() noexcept;
  FingerForceActuators& finger_force() noexcept;
  bool connected() const noexcept { return connected_.load(std::memory_order_acquire); }
  OpenGlovesStats stats() const noexcept;

  class Impl;

 private:
  std::atomic<bool> connected_{false};  // before impl_: the I/O thread uses it until joined
  std::unique_ptr<Impl> impl_;
};

}  // namespace sb::haptics::opengloves
