// Calibration figures on the simulated workstation: registration error against the simulator's
// truth over repeated random mountings (baseline: assuming the nominal mounting, which is what
// an uncalibrated system does), and the holding effort with the gravity field (baseline:
// without it).
#include <numbers>

#include "app/bench.h"
#include "app/device_config.h"
#include "calibration/sim_procedures.h"

namespace sb::app {
namespace {

double angle_deg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return std::abs(Eigen::AngleAxisd(a.transpose() * b).angle()) * 180.0 / std::numbers::pi;
}

}  // namespace

std::vector<Figure> bench_calibration(const BenchOptions& options) {
  // More mountings for longer runs; two at the default duration.
  const int mountings = std::max(2, static_cast<int>(options.duration_s));
  double worst_mm = 0.0, worst_deg = 0.0, nominal_mm = 0.0, nominal_deg = 0.0;
  const haptics::sim::SimConfig nominal;
  for (int m = 0; m < mountings; ++m) {
    haptics::sim::SimConfig config;
    config.seed = static_cast<std::uint64_t>(m + 1);
    randomise_mounting(config, 1000 + static_cast<std::uint64_t>(m));
    calibration::SimCalibrationSession session(config, calibration::ProcedureOptions{});
    calibration::Calibration c;
    if (session.registration(c)) {
      continue;
    }
    for (int h = 0; h < haptics::kHands; ++h) {
      const auto& got = c.trackers.at(haptics::hand_name(h)).T_world_base;
      const auto& want = config.mounts[static_cast<std::size_t>(h)].T_world_base;
      const auto& assumed = nominal.mounts[static_cast<std::size_t>(h)].T_world_base;
      worst_mm = std::max(worst_mm, (got.translation() - want.translation()).norm() * 1e3);
      worst_deg = std::max(worst_deg, angle_deg(got.linear(), want.linear()));
      nominal_mm = std::max(nominal_mm, (assumed.translation() - want.translation()).norm() * 1e3);
      nominal_deg = std::max(nominal_deg, angle_deg(assumed.linear(), want.linear()));
    }
  }
  std::vector<Figure> out;
  out.push_back(lower_is_better("calibration.registration.error_mm", worst_mm, "mm", nominal_mm, 1.0));
  out.push_back(lower_is_better("calibration.registration.error_deg", worst_deg, "deg", nominal_deg, 0.2));

  haptics::sim::SimConfig config;
  randomise_mounting(config, 77);
  calibration::ProcedureOptions po;
  calibration::SimCalibrationSession session(config, po);
  calibration::Calibration c;
  session.gravity(c);
  const auto left = session.comfort(c, 0, 8);
  const auto right = session.comfort(c, 1, 8);
  const double with = 0.5 * (left.effort.mean_with_n + right.effort.mean_with_n);
  const double without = 0.5 * (left.effort.mean_without_n + right.effort.mean_without_n);
  out.push_back(higher_is_better("calibration.gravity.effort_reduction", without > 0 ? 1.0 - with / without : 0.0,
                                 "fraction", std::nullopt, 0.95));
  out.push_back(lower_is_better("calibration.gravity.holding_effort_n", with, "N", without));
  return out;
}

}  // namespace sb::app
