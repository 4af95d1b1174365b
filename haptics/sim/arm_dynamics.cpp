#include "haptics/sim/arm_dynamics.h"

#include <algorithm>
#include <Eigen/LU>
#include <cmath>
#include <stdexcept>

namespace sb::haptics::sim {

ArmDynamics::ArmDynamics(const ArmParameters& p) : p_(p) {
  if (!(p_.upper_link_m > 0.0 && p_.fore_link_m > 0.0 && p_.wrist_mass_kg > 0.0 &&
        p_.upper_link_mass_kg >= 0.0 && p_.fore_link_mass_kg >= 0.0 &&
        p_.link_effective_mass_kg >= 0.0 && p_.damping_n_s_per_m >= 0.0)) {
    throw std::invalid_argument("arm parameters: lengths and wrist mass must be positive, "
                                "link masses and damping non-negative");
  }
}

ArmJoints ArmDynamics::inverse_kinematics(const Eigen::Vector3d& p) const noexcept {
  const double l1 = p_.upper_link_m;
  const double l2 = p_.fore_link_m;
  ArmJoints q;
  q.yaw_rad = std::atan2(p.x(), p.z());
  const double rho = std::hypot(p.x(), p.z());
  double r = std::hypot(rho, p.y());
  const double r_min = std::abs(l1 - l2) + 0.02 * (l1 + l2);
  r = std::clamp(r, r_min, 0.98 * (l1 + l2));
  const double phi = std::atan2(p.y(), rho);
  const double cos_elbow = std::clamp((r * r - l1 * l1 - l2 * l2) / (2.0 * l1 * l2), -1.0, 1.0);
  q.elbow_rad = -std::acos(cos_elbow);  // elbow up
  q.shoulder_rad = phi - std::atan2(l2 * std::sin(q.elbow_rad), l1 + l2 * std::cos(q.elbow_rad));
  return q;
}

Eigen::Vector3d ArmDynamics::forward_kinematics(const ArmJoints& q) const noexcept {
  const double rho = p_.upper_link_m * std::cos(q.shoulder_rad) +
                     p_.fore_link_m * std::cos(q.shoulder_rad + q.elbow_rad);
  const double y = p_.upper_link_m * std::sin(q.shoulder_rad) +
                   p_.fore_link_m * std::sin(q.shoulder_rad + q.elbow_rad);
  return {rho * std::sin(q.yaw_rad), y, rho * std::cos(q.yaw_rad)};
}

Eigen::Vector3d ArmDynamics::gravity_load_n(const Eigen::Vector3d& p) const noexcept {
  const ArmJoints q = inverse_kinematics(p);
  const double l1 = p_.upper_link_m;
  const double l2 = p_.fore_link_m;
  const double c1 = std::cos(q.shoulder_rad);
  const double s1 = std::sin(q.shoulder_rad);
  const double c12 = std::cos(q.shoulder_rad + q.elbow_rad);
  const double s12 = std::sin(q.shoulder_rad + q.elbow_rad);
  const double g = kGravityMPerS2;
  // tau = dU/dq with U = g * sum(m_i * height_i).
  const double a1 = (p_.upper_link_mass_kg * 0.5 + p_.fore_link_mass_kg + p_.wrist_mass_kg) * l1;
  const double a2 = (p_.fore_link_mass_kg * 0.5 + p_.wrist_mass_kg) * l2;
  const Eigen::Vector2d tau(g * (a1 * c1 + a2 * c12), g * a2 * c12);
  // Planar Jacobian of (rho, y) with respect to (shoulder, elbow).
  Eigen::Matrix2d J;
  J << -l1 * s1 - l2 * s12, -l2 * s12, l1 * c1 + l2 * c12, l2 * c12;
  const Eigen::Vector2d f = -J.transpose().partialPivLu().solve(tau);  // (f_rho, f_y)
  return {f.x() * std::sin(q.yaw_rad), f.y(), f.x() * std::cos(q.yaw_rad)};
}

}  // namespace sb::haptics::sim
