// Cutting forces of clay scraping (seed 000, section 4.5): the blade's cross-section in the
// material, the simplified cutting-pressure model F = k_p * A (eqs. 3-4) and the full Merchant
// model (eq. 2), contact without cutting as a stiff surface spring, and the lever-rule split of
// the total between the two hands (section 4.5.2, steps 1-4). Clay presets give stiffness and
// cutting resistance for a few materials; both may be changed live (the rake's buttons in the
// seed) by passing different ForceParams on the next tick.
//
// Cross-section. The edge is cut into `slices` thin slices across the width (the seed's Fig. 8).
// For slice i, at edge point e_i, the patch column under e_i gives the material interval
// [bottom, top] along the patch's up axis; the blade plate covers [e_i.y, e_i.y + height]. The
// chip thickness h_i is the overlap, converted to the direction m normal to the cutting direction
// (rake.h). Then
//   contact area  A_c = sum h_i du                       (material against the blade)
//   chip area     A   = sum h_i du sin(zeta)             (the chip's section across the cutting
//                                                         velocity; zeta = angle edge/velocity)
//   centroid      C   = sum (h_i du) mid_i / A_c          (mid_i: middle of slice i's overlap)
//
// Force (on the blade, i.e. what the hands feel, world frame):
//   cutting   -k * A * v/|v|         k = k_p (simplified) or Merchant's F_1 / (L h) (eq. 2 with
//                                     the rake angle in use, rake.h effective_rake_angle)
//   thrust    +t * k * A * m         t = thrust_ratio (simplified) or tan(beta - gamma) (Merchant)
//   spring    +stiffness * (A_c / width) * m   (contact without cutting)
// blended by alpha = min(1, speed across the edge / velocity_regularisation): a blade held still
// or slid along its own edge in the clay feels a stiff surface; one moving through it cuts. Out
// of contact (A_c = 0) every term is zero.
//
// Hands. The total acts at C (step 1); it is moved along m onto the joint line (step 2), and split
// by the lever rule between the grips (step 3): with t the position of C's projection along the
// joint line (0 at the left grip, 1 at the right), F_left = (1 - t) F, F_right = t F. The torque
// of step 2's shift is neglected, as in the seed, and reported.
//
// Cost per call: O(slices) patch samples (bilinear, 4 cells each) and a few dozen flops per
// slice, independent of the mesh: 64 slices take about a microsecond (bench area `scraping`).
//
// Threading: every function here is a pure function of its arguments: noexcept, allocation-free
// and lock-free, callable from the haptic loop. The forces it returns must still pass the
// device's force guard (haptics/force_guard.h) before reaching an actuator.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <span>
#include <string_view>

#include "modeling/scraping/height_patch.h"
#include "modeling/scraping/rake.h"

namespace sb::modeling::scraping {

inline constexpr int kMaxSlices = 512;

// --- Merchant's model (seed eq. 2) -----------------------------------------------------------
// Shear stress on the shear plane rises with the normal stress on it: tau = tau0 + xi sigma, and
// the shear angle follows Merchant's relation 2 phi + beta - gamma = C, beta = atan(mu) the
// friction angle between chip and rake face. Then
//   F_1 = L h tau0 (cot phi + tan(C - phi)) / (1 - xi tan(C - phi)),  phi = (C - beta + gamma) / 2.
struct MerchantParams {
  double shear_strength_pa = 4.0e4;       // tau0
  double normal_stress_slope = 0.2;       // xi (dimensionless)
  double machining_constant_rad = 1.5;    // C
  double friction_coefficient = 0.5;      // mu
};

// Throws std::invalid_argument naming the field: tau0 > 0, xi >= 0, 0 < C < pi, mu >= 0.
void validate(const MerchantParams& params);

struct MerchantResult {
  bool valid = false;        // false: phi outside (0, pi/2) or the denominator <= 0
  double shear_angle_rad = 0.0;  // phi
  double friction_angle_rad = 0.0;  // beta
  double specific_force_pa = 0.0;  // F_1 / (L h)
  double thrust_ratio = 0.0;       // F_thrust / F_1 = tan(beta - gamma)
  double chip_ratio = 0.0;         // h_c / h = cos(phi - gamma) / sin(phi) (eq. 1, L_c = L)
};
MerchantResult merchant(const MerchantParams& params, double rake_angle_rad) noexcept;

// --- materials --------------------------------------------------------------------------------
struct ClayMaterial {
  std::string_view name;
  double stiffness_n_per_m = 3000.0;    // contact spring, whole blade pressed in evenly
  double cutting_pressure_pa = 1.5e5;   // k_p (eq. 3)
  double thrust_ratio = 0.3;            // normal / cutting force of the simplified model
  MerchantParams merchant;
};

// A few named clays. The values are plausible starting points for oil-based modelling clays
// (a 40 mm blade 2 mm deep needs a few newtons to tens of newtons), not measurements; each
// Merchant set gives about the preset's k_p at a 10 deg rake angle.
std::span<const ClayMaterial> clay_presets() noexcept;
// nullptr when no preset has that name.
const ClayMaterial* find_clay(std::string_view name) noexcept;

// The rake's buttons (seed 4.3): two set the clay's stiffness, two its resistance to scraping.
// Each press scales by kButtonStepFactor; the result stays within [1/kButtonRange, kButtonRange]
// times the preset. Resistance scales k_p and Merchant's tau0 together.
inline constexpr double kButtonStepFactor = 1.25;
inline constexpr double kButtonRange = 8.0;
ClayMaterial with_button_steps(const ClayMaterial& preset, int stiffness_steps,
                               int resistance_steps) noexcept;

enum class ForceModel { kCuttingPressure, kMerchant };

struct ForceParams {
  ClayMaterial material;
  ForceModel model = ForceModel::kCuttingPressure;
  double velocity_regularisation_m_per_s = 0.005;
  int slices = 64;  // 1 ... kMaxSlices
};
// Throws std::invalid_argument naming the field.
void validate(const ForceParams& params);

// --- cross-section and force ------------------------------------------------------------------
struct CrossSection {
  double chip_area_m2 = 0.0;     // A
  double contact_area_m2 = 0.0;  // A_c
  Eigen::Vector3d centroid_m = Eigen::Vector3d::Zero();  // world; blade origin when no contact
  double max_depth_m = 0.0;      // largest h_i
  int slices_in_material = 0;
  int slices_outside_patch = 0;  // > 0: the blade has left the snapshot's extent
  Eigen::Vector3d cutting_dir = Eigen::Vector3d::Zero();  // v / |v| (zero when still)
  Eigen::Vector3d normal = Eigen::Vector3d::UnitY();      // m, world
  double sin_setting = 0.0;      // sin(zeta)
};

CrossSection cross_section(const HeightPatch& patch, const Rake& rake,
                           const Eigen::Isometry3d& T_world_blade,
                           const Eigen::Vector3d& velocity_m_per_s, int slices) noexcept;

struct HandForces {
  Eigen::Vector3d left_n = Eigen::Vector3d::Zero();
  Eigen::Vector3d right_n = Eigen::Vector3d::Zero();
  double lever_t = 0.5;  // 0: all on the left grip, 1: all on the right
};

// Lever rule about the point of application (steps 2-3 above). Grips at u = -+ grip_half_span.
HandForces split_between_hands(const Rake& rake, const Eigen::Isometry3d& T_world_blade,
                               const Eigen::Vector3d& force_n,
                               const Eigen::Vector3d& point_m) noexcept;

struct RakeForce {
  CrossSection section;
  Eigen::Vector3d total_n = Eigen::Vector3d::Zero();
  Eigen::Vector3d cutting_n = Eigen::Vector3d::Zero();
  Eigen::Vector3d thrust_n = Eigen::Vector3d::Zero();
  Eigen::Vector3d spring_n = Eigen::Vector3d::Zero();
  HandForces hands;
  double neglected_torque_nm = 0.0;  // |(C - C on the joint line) x F|
  double specific_force_pa = 0.0;    // k_p, or Merchant's F_1 / (L h)
  double rake_angle_rad = 0.0;       // in use
  double cutting_blend = 0.0;        // alpha
  bool merchant_valid = true;        // false: Merchant undefined at this angle; k_p used instead
};

RakeForce rake_force(const HeightPatch& patch, const Rake& rake, const ForceParams& params,
                     const Eigen::Isometry3d& T_world_blade,
                     const Eigen::Vector3d& velocity_m_per_s) noexcept;

// --- between geometry updates (seed 4.6) -----------------------------------------------------
// The geometry loop publishes a new patch at 5-60 Hz; the force computed against it jumps when
// the cut it reflects catches up with the blade. So the haptic loop keeps the previous patch
// too and blends the two forces over one geometry period after each publication: the force is
// continuous when a new patch arrives and reaches the new geometry's force one period later.

// lambda = (now - published) / period, clamped to [0, 1]; 1 when period <= 0.
double snapshot_blend(std::int64_t now_ns, std::int64_t latest_published_ns,
                      std::int64_t period_ns) noexcept;

// (1 - lambda) F(previous) + lambda F(latest), for the total, its parts and each hand (so that
// the hands still sum to the total); the cross-section and angles are the latest patch's.
RakeForce rake_force_blended(const HeightPatch& previous, const HeightPatch& latest,
                             double lambda, const Rake& rake, const ForceParams& params,
                             const Eigen::Isometry3d& T_world_blade,
                             const Eigen::Vector3d& velocity_m_per_s) noexcept;

}  // namespace sb::modeling::scraping
