// The dynamics of one simulated exoskeleton arm: a 3-DOF linkage (base yaw about +y, shoulder
// and elbow pitch in the vertical plane) carrying a wrist mass. Its gravity load at the wrist
// depends on the arm's configuration as a real linkage's does: the link masses' torques map to
// the wrist through the Jacobian, F_load = -J^-T tau_g(q).
//
// Frames: the arm's base frame (its wrist tracker's reference frame): origin at the shoulder
// joint, +y up. Units SI. Pure functions of the configuration: any thread.
#pragma once

#include <Eigen/Core>

namespace sb::haptics::sim {

inline constexpr double kGravityMPerS2 = 9.81;
inline constexpr double kDefaultWristMassKg = 0.6;

struct ArmParameters {
  double upper_link_m = 0.35;
  double fore_link_m = 0.35;
  double upper_link_mass_kg = 0.8;  // centre of mass at the link's middle
  double fore_link_mass_kg = 0.5;
  double wrist_mass_kg = kDefaultWristMassKg;
  // Inertia felt at the wrist, lumped (the links' share added to the wrist mass).
  double link_effective_mass_kg = 0.4;
  double damping_n_s_per_m = 2.0;  // joint friction, seen at the wrist
};

struct ArmJoints {
  double yaw_rad = 0.0;
  double shoulder_rad = 0.0;
  double elbow_rad = 0.0;  // relative to the upper link
};

class ArmDynamics {
 public:
  explicit ArmDynamics(const ArmParameters& p = {});

  const ArmParameters& parameters() const noexcept { return p_; }
  // Elbow-up inverse kinematics; positions beyond reach are pulled to 0.98 of the reach.
  ArmJoints inverse_kinematics(const Eigen::Vector3d& wrist_base_m) const noexcept;
  Eigen::Vector3d forward_kinematics(const ArmJoints& q) const noexcept;
  // The force that gravity exerts on the wrist point through the linkage (base frame, newtons).
  // Compensation must apply minus this.
  Eigen::Vector3d gravity_load_n(const Eigen::Vector3d& wrist_base_m) const noexcept;
  double effective_mass_kg() const noexcept { return p_.wrist_mass_kg + p_.link_effective_mass_kg; }
  double reach_m() const noexcept { return p_.upper_link_m + p_.fore_link_m; }

 private:
  ArmParameters p_;
};

}  // namespace sb::haptics::sim
