// Device recordings: every device stream the haptic loop sees, and every force it writes, as a
// documented, versioned binary file (docs/recording-format.md), replayed bit-exactly through the
// same Tracker / Glove / Buttons / actuator interfaces as live devices.
//
// Recording wraps live devices: RecordingSession::wrap() returns a WorkstationDevices whose
// devices forward to the live ones and append what the loop observed (each new sample, each
// connect/disconnect, each read that blocked, each force written) to a preallocated buffer, so
// the loop never allocates while recording (records beyond the capacity are counted as dropped).
// ReplaySession serves a recording on a clock: at each read it shows what the live device showed
// at that time, so a replayed loop on the virtual clock sees identical samples and computes
// identical forces.
//
// Threading: wrapped and replayed devices belong to the haptic loop's thread; save(), load and
// the accessors run before or after the loop.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "haptics/devices/workstation.h"
#include "haptics/runtime/clock.h"

namespace sb::haptics::recording {

inline constexpr std::uint32_t kRecordingVersion = 1;
// 8-byte magic at the start of every recording file.
inline constexpr char kRecordingMagic[8] = {'S', 'B', 'R', 'E', 'C', '\r', '\n', '\x1a'};

enum class RecordType : std::uint8_t {
  kTracker = 1,
  kGlove = 2,
  kButtons = 3,
  kWristForce = 4,
  kFingerForce = 5,
  kConnection = 6,
  kStall = 7,
};

// Device slots of a workstation, in file order.
enum DeviceSlot : std::uint8_t {
  kSlotLeftWrist,
  kSlotRightWrist,
  kSlotLeftGlove,
  kSlotRightGlove,
  kSlotLeftButtons,
  kSlotRightButtons,
  kSlotLeftWristForce,
  kSlotRightWristForce,
  kSlotLeftFingerForce,
  kSlotRightFingerForce,
  kSlotHead,
  kSlotCount,
};
const char* slot_name(int slot) noexcept;  // "left.wrist", ... (as the simulated devices)

// One decoded record. Only the fields of its type are meaningful.
struct Record {
  RecordType type = RecordType::kTracker;
  std::uint8_t slot = 0;
  std::int64_t t_ns = 0;  // when the loop observed it (clock time of the read or write)
  TrackerSample tracker{};
  GloveSample glove{};
  ButtonSample buttons{};
  Eigen::Vector3d force_n = Eigen::Vector3d::Zero();
  FingerForces fingers_n{};
  bool accepted = false;   // write result; for kConnection: connected
  std::int64_t until_ns = 0;  // kStall: the read returned at this time
};

struct Recording {
  std::uint32_t version = kRecordingVersion;
  std::array<bool, kSlotCount> present{};
  std::array<DeviceCapabilities, kSlotCount> capabilities{};
  std::uint64_t dropped_records = 0;
  std::vector<Record> records;
};

// Throws std::invalid_argument naming the file, the byte offset, the field, the value and what
// was expected, for a file that is not a valid version-1 recording (or no file at all: missing,
// a folder); std::runtime_error when the file cannot be read.
Recording load_recording(const std::string& path);
// Atomic write (temporary file, flush, rename). Throws std::runtime_error on I/O failure.
void save_recording(const Recording& rec, const std::string& path);

class RecordingSession {
 public:
  // capacity_bytes: preallocated buffer; records that do not fit are dropped and counted.
  RecordingSession(Clock& clock, const WorkstationDevices& live, std::size_t capacity_bytes);
  ~RecordingSession();
  RecordingSession(const RecordingSession&) = delete;
  RecordingSession& operator=(const RecordingSession&) = delete;

  // The devices to hand to the haptic loop.
  WorkstationDevices devices() noexcept;
  // Decodes what was recorded so far.
  Recording recording() const;
  // What recording() would give, without holding it all decoded (a long session's records take
  // several times the bytes they take encoded): save writes the file save_recording(recording())
  // writes, byte for byte, from the buffer as it is; for_each decodes one record at a time, in
  // order. save throws std::runtime_error on I/O failure.
  void save(const std::string& path) const;
  void for_each(const std::function<void(const Record&)>& fn) const;
  std::uint64_t records() const noexcept;
  std::uint64_t dropped_records() const noexcept;
  std::size_t bytes() const noexcept;

  class Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

class ReplaySession {
 public:
  ReplaySession(Clock& clock, Recording recording);
  ~ReplaySession();
  ReplaySession(const ReplaySession&) = delete;
  ReplaySession& operator=(const ReplaySession&) = delete;

  WorkstationDevices devices() noexcept;
  // Forces the replayed loop wrote, as records (kWristForce, kFingerForce), in order.
  const std::vector<Record>& written() const noexcept;
  // Reserve room for the written forces before the loop runs (no allocation while it runs).
  void reserve_written(std::size_t n);

  class Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace sb::haptics::recording
