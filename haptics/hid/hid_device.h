// A HID device driven by a HidDeviceMap: an I/O thread reads input reports, decodes them with
// parse_input_report() and publishes the newest glove, tracker and button samples through
// SeqLocks; finger pulls and wrist forces written by the haptic loop are turned into output
// reports by the same thread. The byte transport is a ReportSource: hidapi for real devices
// (open_hidapi_source), or anything that produces report bytes (tests, bridges).
//
// Threading: construct and destroy on one thread; the device interfaces belong to the haptic
// loop's thread and never block, allocate or lock; stats() from any thread.
#pragma once

#include <atomic>
#include <memory>
#include <thread>

#include "haptics/hid/hid_map.h"
#include "haptics/runtime/clock.h"
#include "haptics/runtime/latest_value.h"

namespace sb::haptics::hid {

class ReportSource {
 public:
  virtual ~ReportSource() = default;
  // Bytes of one input report (0 on timeout), < 0 when the device is gone. I/O thread only.
  virtual int read_report(std::uint8_t* buf, std::size_t size, int timeout_ms) = 0;
  virtual int write_report(const std::uint8_t* buf, std::size_t size) = 0;
};

// Opens the first device with the map's vendor and product id; nullptr when none is attached.
std::unique_ptr<ReportSource> open_hidapi_source(const HidDeviceMap& map);

struct HidDeviceStats {
  std::uint64_t reports = 0;
  std::uint64_t rejected = 0;  // wrong id, too short, non-finite, bad orientation
  std::uint64_t outputs_sent = 0;
  std::uint64_t outputs_refused = 0;  // a force did not fit its field
};

struct HidDevices;

class HidMappedDevice {
 public:
  // Throws std::invalid_argument for an invalid map or a null source.
  HidMappedDevice(Clock& clock, HidDeviceMap map, std::unique_ptr<ReportSource> source);
  ~HidMappedDevice();
  HidMappedDevice(const HidMappedDevice&) = delete;
  HidMappedDevice& operator=(const HidMappedDevice&) = delete;

  Glove& glove() noexcept;
  Tracker& tracker() noexcept;
  Buttons& buttons() noexcept;
  FingerForceActuators& finger_force() noexcept;
  WristForceActuator& wrist_force() noexcept;
  bool connected() const noexcept { return connected_.load(std::memory_order_acquire); }
  HidDeviceStats stats() const noexcept;

  class Impl;

 private:
  std::atomic<bool> connected_{true};  // before impl_: the I/O thread uses it until joined
  std::unique_ptr<Impl> impl_;
  std::unique_ptr<HidDevices> devices_;
};

}  // namespace sb::haptics::hid
