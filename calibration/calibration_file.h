// The calibration file: a versioned JSON document (format "sculptbench-calibration", version 1)
// holding the registration of each tracker into the workbench frame, the workbench screen, the
// gravity-compensation fields, and the identity of the devices it was measured on. Documented in
// docs/calibration.md.
//
// Loading validates every field and throws CalibrationFileError ("FILE: FIELD: found X;
// expected Y"); saving is atomic (temporary file in the same folder, flushed, renamed).
// check_devices() compares the file's device identities with the devices attached now, so that
// `run`, `script` and `demo` can warn when a calibration belongs to another device or mounting.
//
// Threading: any thread (plain values and file I/O).
#pragma once

#include <filesystem>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "calibration/gravity_field.h"
#include "calibration/registration.h"

namespace sb::calibration {

class CalibrationFileError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

// Which physical device a part of the calibration was measured on.
struct DeviceIdentity {
  std::string name;      // e.g. "sim.left.wrist_tracker"
  std::string serial;    // the device's serial number ("" when it has none)
  std::string mounting;  // an id of how it is mounted (a hash of the mounting for the simulator)
  bool operator==(const DeviceIdentity&) const = default;
};

struct Calibration {
  // Keys "left", "right", "head".
  std::map<std::string, DeviceIdentity> devices;
  std::map<std::string, TrackerRegistration> trackers;
  double registration_rms_m = 0.0;
  double registration_max_m = 0.0;
  std::optional<ScreenRectangle> screen;
  // Keys "left", "right".
  std::map<std::string, GravityField> gravity;
  double user_arm_share = 0.0;      // 0..1 of the user's arm weight carried by the field
  double user_arm_weight_n = 0.0;   // the user's forearm-and-hand weight

  // The transform of a tracker's base into the world frame; identity when not calibrated.
  Eigen::Isometry3d T_world_base(const std::string& key) const;
};

inline constexpr const char* kCalibrationFormat = "sculptbench-calibration";
inline constexpr int kCalibrationVersion = 1;

// Throws std::invalid_argument naming the file and field for a bad file; the gravity fields come
// back with the user's arm share applied (apply_user_arm_share).
Calibration load_calibration(const std::filesystem::path& path);
// Sets every gravity field's extra_force_n to user_arm_share * user_arm_weight_n, upward.
void apply_user_arm_share(Calibration& calibration);
void save_calibration(const Calibration& calibration, const std::filesystem::path& path);

// One warning line per mismatch: a device in the file that is not attached, or attached with
// another serial or mounting. Empty when everything matches.
std::vector<std::string> check_devices(const Calibration& calibration,
                                       const std::map<std::string, DeviceIdentity>& attached);

}  // namespace sb::calibration
