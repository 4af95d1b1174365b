// A declarative map from HID reports to device samples and from forces to output reports.
//
// A HidDeviceMap names a device (vendor and product id) and lists fields: where a value sits in
// an input report (report id, byte offset, type), how to scale it (value = raw * scale +
// offset) and what it means (a glove joint angle, a tracker position or orientation component,
// a button bit, a joystick axis). Output fields place finger pulls or wrist force components
// into an output report. The map itself is plain data; app/ loads it from JSON (see
// docs/hid-device-map.md) and validates it with validate_hid_map().
//
// parse_input_report() and build_output_report() never allocate: the haptic loop's driver may
// call them. They reject reports of the wrong id or length and values that decode to
// non-finite numbers.
//
// Threading: pure functions over immutable maps; any thread.
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "haptics/devices/buttons.h"
#include "haptics/devices/force_actuator.h"
#include "haptics/devices/glove.h"
#include "haptics/devices/tracker.h"

namespace sb::haptics::hid {

enum class FieldType : std::uint8_t { kU8, kI8, kU16Le, kI16Le, kU32Le, kI32Le, kF32Le };
bool field_type_from_name(const std::string& name, FieldType& out) noexcept;  // "u8", "i16le", ...
std::size_t field_type_bytes(FieldType t) noexcept;

enum class Meaning : std::uint8_t {
  kGloveAngle,    // index = GloveJoint
  kPosition,      // index = 0, 1, 2 (x, y, z), metres after scaling
  kOrientation,   // index = 0..3 (w, x, y, z) of a quaternion
  kButton,        // index = button number; set when the value is non-zero
  kAxis,          // index = 0 (x) or 1 (y), in [-1, 1] after scaling
  kFingerPull,    // output: index = finger, newtons -> raw = (force - offset) / scale
  kWristForce,    // output: index = 0..2 component, newtons
};
bool meaning_from_name(const std::string& name, Meaning& out) noexcept;

struct HidField {
  std::uint8_t report_id = 0;
  std::size_t byte_offset = 0;  // from the start of the report, report id byte included
  FieldType type = FieldType::kU8;
  double scale = 1.0;
  double offset = 0.0;
  Meaning meaning = Meaning::kButton;
  int index = 0;
};

struct HidDeviceMap {
  std::string name;
  std::uint16_t vendor_id = 0;
  std::uint16_t product_id = 0;
  std::size_t input_report_bytes = 0;   // including the report id byte
  std::size_t output_report_bytes = 0;
  std::uint8_t output_report_id = 0;
  std::vector<HidField> inputs;
  std::vector<HidField> outputs;
  // Where the tracker's samples are plausible, in its own frame (metres): the haptic loop takes
  // a sample outside it (plus its margin) as faulty. Absent: the box the position fields can
  // decode (tracker_workspace()).
  bool has_tracker_workspace = false;
  Eigen::AlignedBox3d tracker_workspace_m;
};

// Bounds of declared workspaces, metres from the device's origin.
inline constexpr double kMaxWorkspaceM = 1000.0;
// The workspace the tracker's capabilities declare: the map's, else per axis the values its
// position fields can decode (0 on an axis without one), within +-1e9 m.
Eigen::AlignedBox3d tracker_workspace(const HidDeviceMap& map);

// Throws std::invalid_argument naming the field (inputs[3].byte_offset, ...), its value and what
// was expected, for fields outside the report, bad indices, zero scales of outputs, output
// fields that cannot carry zero force (a wrist force field must carry forces both ways: a signed
// type, or an offset inside the raw range; a finger pull field zero and up), or a map with
// neither inputs nor outputs, and a declared tracker workspace that is not finite, min <= max and
// within kMaxWorkspaceM.
void validate_hid_map(const HidDeviceMap& map);

// The values a field can carry, lo <= hi (offset + scale * the type's raw range): the forces of
// an output field, the positions of a tracker's.
void field_value_range(const HidField& field, double& lo, double& hi) noexcept;

struct HidInput {
  bool has_glove = false;
  GloveAngles angles_rad{};
  std::array<double, kGloveAngles> raw{};
  bool has_pose = false;
  Eigen::Isometry3d T_ref_tracker = Eigen::Isometry3d::Identity();
  std::uint32_t buttons = 0;
  double axis_x = 0.0;
  double axis_y = 0.0;
};

enum class ReportStatus : std::uint8_t { kOk, kWrongId, kTooShort, kNonFinite, kBadOrientation };
const char* report_status_name(ReportStatus s) noexcept;

ReportStatus parse_input_report(const HidDeviceMap& map, std::span<const std::uint8_t> report,
                                HidInput& out) noexcept;
// Fills out (output_report_bytes long) from the forces; returns false when a value does not fit
// its field type or is non-finite (nothing should be sent then).
bool build_output_report(const HidDeviceMap& map, const FingerForces& pull_n,
                         const Eigen::Vector3d& wrist_n, std::span<std::uint8_t> out) noexcept;

}  // namespace sb::haptics::hid
