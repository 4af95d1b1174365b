// Loading a calibration for a command that drives a workstation (`script`, `demo`, `run`) and
// applying it to the haptic loop: tracker frames into the world, gravity compensation.
//
// No calibration given, or one measured on other devices or mountings, is warned about and not
// used: the loop then runs on the workstation's nominal frames (the drawing's placement) with
// no compensation. A calibration file named but not there, or corrupt, is bad input (exit code
// 2).
//
// Threading: main thread, before the loop starts.
#pragma once

#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "calibration/calibration_file.h"
#include "calibration/gravity_compensation.h"
#include "haptics/haptic_loop.h"

namespace sb::app {

// What a --calibration that is not there should have been (for its error message).
inline constexpr const char* kCalibrationExpected =
    "a calibration file made by `sculptbench calibrate` (without --calibration the nominal "
    "tracker frames are used)";

struct AppliedCalibration {
  std::optional<calibration::Calibration> calibration;  // empty: not used
  std::unique_ptr<calibration::GravityCompensation> compensation;
  std::vector<std::string> warnings;
  std::string source;  // the file, or "" when none was used
};

// Throws UsageError when path names no regular file (require_input_file).
// path may be empty (no calibration): that is warned about unless nominal_wanted says the
// nominal frames are meant (a script authored for the workstation as mounted, the live mode on
// the simulated workstation). Warnings are also logged.
AppliedCalibration load_calibration_for(const std::string& path,
                                        const std::map<std::string, calibration::DeviceIdentity>& attached,
                                        bool nominal_wanted = false);

// Sets the loop's tracker frames (calibrated, else `nominal_T_world_base` / `nominal_head`) and
// its compensation (calibrated fields, else none). `applied` must outlive the loop's use of it.
void apply_calibration(const AppliedCalibration& applied, haptics::HapticLoop& loop,
                       const Eigen::Isometry3d (&nominal_T_world_base)[haptics::kHands],
                       const Eigen::Isometry3d& nominal_head);

}  // namespace sb::app
