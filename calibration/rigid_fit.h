// Least-squares rigid registration of corresponding point sets (Kabsch / Umeyama without scale).
//
// The building block of tracker registration: given points measured in a tracker's frame and the
// same points known (or measured by another tracker) in the world frame, find T_world_tracker.
//
// Threading: pure functions, any thread.
#pragma once

#include <Eigen/Geometry>
#include <optional>
#include <string>
#include <vector>

namespace sb::calibration {

struct RigidFit {
  Eigen::Isometry3d T_target_source = Eigen::Isometry3d::Identity();
  std::vector<double> residuals_m;  // |T * source_i - target_i| per pair
  double rms_m = 0.0;
  double max_m = 0.0;
};

struct RigidFitError {
  std::string reason;  // what was wrong with the samples and what to do differently
};

// Finds T minimising sum |T * source_i - target_i|^2 over rotations and translations.
// Rejects fewer than 3 pairs, non-finite points, and point sets too close to a line to fix the
// rotation (the ratio of the second to the first singular value of the centred source set below
// min_spread_ratio), with a reason.
std::optional<RigidFitError> fit_rigid(const std::vector<Eigen::Vector3d>& source,
                                       const std::vector<Eigen::Vector3d>& target, RigidFit& out,
                                       double min_spread_ratio = 0.05);

}  // namespace sb::calibration
