#include "calibration/rigid_fit.h"

#include <Eigen/SVD>
#include <cmath>

namespace sb::calibration {

std::optional<RigidFitError> fit_rigid(const std::vector<Eigen::Vector3d>& source,
                                       const std::vector<Eigen::Vector3d>& target, RigidFit& out,
                                       double min_spread_ratio) {
  if (source.size() != target.size()) {
    return RigidFitError{"source and target hold " + std::to_string(source.size()) + " and " +
                         std::to_string(target.size()) + " points; every sample needs both"};
  }
  const std::size_t n = source.size();
  if (n < 3) {
    return RigidFitError{"only " + std::to_string(n) +
                         " samples; take at least 3, at places far apart and not on one line"};
  }
  for (std::size_t i = 0; i < n; ++i) {
    if (!source[i].allFinite() || !target[i].allFinite()) {
      return RigidFitError{"sample " + std::to_string(i) +
                           " holds a non-finite coordinate; the tracker dropped out, take it again"};
    }
  }
  Eigen::Vector3d cs = Eigen::Vector3d::Zero();
  Eigen::Vector3d ct = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    cs += source[i];
    ct += target[i];
  }
  cs /= static_cast<double>(n);
  ct /= static_cast<double>(n);

  Eigen::Matrix3d h = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d spread = Eigen::Matrix3d::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d ds = source[i] - cs;
    h += ds * (target[i] - ct).transpose();
    spread += ds * ds.transpose();
  }
  const Eigen::JacobiSVD<Eigen::Matrix3d> spread_svd(spread);
  const Eigen::Vector3d sv = spread_svd.singularValues().cwiseSqrt();
  if (!(sv(0) > 1e-9) || sv(1) / sv(0) < min_spread_ratio) {
    return RigidFitError{
        "the samples lie nearly on one line (spread ratio " + std::to_string(sv(0) > 0 ? sv(1) / sv(0) : 0.0) +
        ", need " + std::to_string(min_spread_ratio) +
        "); take samples spread over the workspace, not along one direction"};
  }

  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(h, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  d(2, 2) = (svd.matrixV() * svd.matrixU().transpose()).determinant() < 0 ? -1.0 : 1.0;
  const Eigen::Matrix3d r = svd.matrixV() * d * svd.matrixU().transpose();

  out.T_target_source = Eigen::Isometry3d::Identity();
  out.T_target_source.linear() = r;
  out.T_target_source.translation() = ct - r * cs;
  out.residuals_m.resize(n);
  double sum_sq = 0.0;
  out.max_m = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const double e = (out.T_target_source * source[i] - target[i]).norm();
    out.residuals_m[i] = e;
    sum_sq += e * e;
    out.max_m = std::max(out.max_m, e);
  }
  out.rms_m = std::sqrt(sum_sq / static_cast<double>(n));
  return std::nullopt;
}

}  // namespace sb::calibration
