#include "app/calibration_support.h"

#include <spdlog/spdlog.h>

#include "app/json_input.h"

namespace sb::app {

AppliedCalibration load_calibration_for(const std::string& path,
                                        const std::map<std::string, calibration::DeviceIdentity>& attached,
                                        bool nominal_wanted) {
  AppliedCalibration out;
  if (path.empty() && nominal_wanted) {
    spdlog::debug("nominal tracker frames and no gravity compensation, as asked");
  } else if (path.empty()) {
    out.warnings.push_back(
        "no calibration given (--calibration FILE, made by `sculptbench calibrate`): using the "
        "workstation's nominal tracker frames and no gravity compensation");
  } else {
    // Named but not there (a typo, a folder): an error, not a session run without the gravity
    // compensation the user asked for.
    require_input_file(path, kCalibrationExpected);
    calibration::Calibration c = calibration::load_calibration(path);  // throws on a corrupt file
    const auto mismatches = calibration::check_devices(c, attached);
    if (!mismatches.empty()) {
      for (const auto& m : mismatches) {
        out.warnings.push_back(path + ": " + m);
      }
      out.warnings.push_back(path + ": not used: nominal tracker frames and no gravity compensation");
    } else {
      const auto field = [&](const char* key) {
        const auto it = c.gravity.find(key);
        return it == c.gravity.end() ? calibration::GravityField() : it->second;
      };
      if (!c.gravity.empty()) {
        out.compensation =
            std::make_unique<calibration::GravityCompensation>(field("left"), field("right"));
      }
      out.calibration = std::move(c);
      out.source = path;
    }
  }
  for (const auto& w : out.warnings) {
    spdlog::warn("{}", w);
  }
  return out;
}

void apply_calibration(const AppliedCalibration& applied, haptics::HapticLoop& loop,
                       const Eigen::Isometry3d (&nominal_T_world_base)[haptics::kHands],
                       const Eigen::Isometry3d& nominal_head) {
  for (int h = 0; h < haptics::kHands; ++h) {
    const std::string key = haptics::hand_name(h);
    if (applied.calibration && applied.calibration->trackers.count(key)) {
      loop.set_T_world_ref(h, applied.calibration->trackers.at(key).T_world_base);
    } else {
      loop.set_T_world_ref(h, nominal_T_world_base[h]);
    }
  }
  if (applied.calibration && applied.calibration->trackers.count("head")) {
    loop.set_T_world_head_ref(applied.calibration->trackers.at("head").T_world_base);
  } else {
    loop.set_T_world_head_ref(nominal_head);
  }
  loop.set_compensation(applied.compensation.get());
}

}  // namespace sb::app
