#include "modeling/scraping/cutting_force.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>
#include <string>

#include "modeling/shown.h"

namespace sb::modeling::scraping {

namespace {

using V3 = Eigen::Vector3d;
constexpr double kPi = 3.14159265358979323846;

void require(bool ok, const std::string& field, double value, const std::string& expected) {
  if (!ok) {
    throw std::invalid_argument("cutting force " + field + " = " + modeling::shown(value) +
                                ": expected " + expected);
  }
}

V3 unit_or_zero(const V3& v) {
  const double n = v.norm();
  return n > 1e-12 ? V3(v / n) : V3::Zero();
}

// tau0 chosen so that Merchant's specific force at a 10 deg rake angle with these xi, C and mu
// is about the preset's k_p (see the header): soft 6e4 Pa, medium 1.5e5 Pa, hard 3.5e5 Pa.
constexpr std::array<ClayMaterial, 3> kPresets = {{
    {"soft_oil_clay", 1500.0, 6.0e4, 0.3, {1.68e4, 0.2, 1.5, 0.5}},
    {"medium_oil_clay", 3000.0, 1.5e5, 0.3, {4.19e4, 0.2, 1.5, 0.5}},
    {"hard_industrial_clay", 6000.0, 3.5e5, 0.35, {9.78e4, 0.2, 1.5, 0.5}},
}};

}  // namespace

void validate(const MerchantParams& p) {
  require(p.shear_strength_pa > 0.0 && std::isfinite(p.shear_strength_pa),
          "merchant.shear_strength_pa", p.shear_strength_pa, "a finite stress > 0");
  require(p.normal_stress_slope >= 0.0 && std::isfinite(p.normal_stress_slope),
          "merchant.normal_stress_slope", p.normal_stress_slope, ">= 0");
  require(p.machining_constant_rad > 0.0 && p.machining_constant_rad < kPi,
          "merchant.machining_constant_rad", p.machining_constant_rad, "an angle in (0, pi)");
  require(p.friction_coefficient >= 0.0 && std::isfinite(p.friction_coefficient),
          "merchant.friction_coefficient", p.friction_coefficient, ">= 0");
}

MerchantResult merchant(const MerchantParams& p, double rake_angle_rad) noexcept {
  MerchantResult r;
  r.friction_angle_rad = std::atan(p.friction_coefficient);
  const double phi = 0.5 * (p.machining_constant_rad - r.friction_angle_rad + rake_angle_rad);
  r.shear_angle_rad = phi;
  const double rest = p.machining_constant_rad - phi;  // = phi + beta - gamma
  if (!(phi > 1e-6 && phi < 0.5 * kPi - 1e-6) || !(std::abs(rest) < 0.5 * kPi - 1e-6)) {
    return r;
  }
  const double tan_rest = std::tan(rest);
  const double denominator = 1.0 - p.normal_stress_slope * tan_rest;
  if (!(denominator > 1e-6)) {
    return r;
  }
  r.specific_force_pa =
      p.shear_strength_pa * (1.0 / std::tan(phi) + tan_rest) / denominator;
  r.thrust_ratio = std::tan(r.friction_angle_rad - rake_angle_rad);
  r.chip_ratio = std::cos(phi - rake_angle_rad) / std::sin(phi);
  r.valid = std::isfinite(r.specific_force_pa) && r.specific_force_pa > 0.0;
  return r;
}

std::span<const ClayMaterial> clay_presets() noexcept { return kPresets; }

const ClayMaterial* find_clay(std::string_view name) noexcept {
  for (const ClayMaterial& m : kPresets) {
    if (m.name == name) {
      return &m;
    }
  }
  return nullptr;
}

ClayMaterial with_button_steps(const ClayMaterial& preset, int stiffness_steps,
                               int resistance_steps) noexcept {
  const auto factor = [](int steps) {
    return std::clamp(std::pow(kButtonStepFactor, steps), 1.0 / kButtonRange, kButtonRange);
  };
  ClayMaterial m = preset;
  m.stiffness_n_per_m *= factor(stiffness_steps);
  const double r = factor(resistance_steps);
  m.cutting_pressure_pa *= r;
  m.merchant.shear_strength_pa *= r;
  return m;
}

void validate(const ForceParams& p) {
  require(p.material.stiffness_n_per_m >= 0.0 && std::isfinite(p.material.stiffness_n_per_m),
          "material.stiffness_n_per_m", p.material.stiffness_n_per_m, ">= 0");
  require(p.material.cutting_pressure_pa >= 0.0 && std::isfinite(p.material.cutting_pressure_pa),
          "material.cutting_pressure_pa", p.material.cutting_pressure_pa, ">= 0");
  require(std::isfinite(p.material.thrust_ratio), "material.thrust_ratio",
          p.material.thrust_ratio, "a finite ratio");
  validate(p.material.merchant);
  require(p.velocity_regularisation_m_per_s > 0.0, "velocity_regularisation_m_per_s",
          p.velocity_regularisation_m_per_s, "> 0");
  require(p.slices >= 1 && p.slices <= kMaxSlices, "slices", p.slices,
          "1 ... " + std::to_string(kMaxSlices));
}

CrossSection cross_section(const HeightPatch& patch, const Rake& rake,
                           const Eigen::Isometry3d& T_world_blade, const V3& velocity_m_per_s,
                           int slices) noexcept {
  CrossSection s;
  const int n = std::clamp(slices, 1, kMaxSlices);
  const V3 x = T_world_blade.linear().col(0);
  const V3 y = T_world_blade.linear().col(1);
  const double speed = velocity_m_per_s.norm();
  s.cutting_dir = speed > 1e-12 ? V3(velocity_m_per_s / speed) : V3::Zero();
  const V3 c_across = unit_or_zero(velocity_m_per_s - velocity_m_per_s.dot(x) * x);
  const V3 m = c_across.isZero() ? y : unit_or_zero(y - y.dot(c_across) * c_across);
  s.normal = m.isZero() ? y : m;
  s.sin_setting = s.cutting_dir.isZero()
                      ? 0.0
                      : std::sqrt(std::max(0.0, 1.0 - std::pow(s.cutting_dir.dot(x), 2)));

  // Patch axes in the world, for the blade plate's extent and the normal conversion.
  const Eigen::Matrix3d R_patch_world = patch.T_patch_world.linear();
  const V3 y_blade_in_patch = R_patch_world * y;
  // One unit along patch y moves this far along m (chip thickness per patch height).
  const V3 up_patch_world = patch.T_world_patch.linear().col(1);
  const double to_normal = std::abs(up_patch_world.dot(s.normal));
  const double plate_height = rake.height_m * std::max(0.0, y_blade_in_patch.y());

  const double w = rake.width_m();
  const double du = w / n;
  V3 moment = V3::Zero();
  for (int i = 0; i < n; ++i) {
    const double u = -0.5 * w + (i + 0.5) * du;
    const V3 e_world = T_world_blade * rake.edge_point_blade(u);
    const V3 e = patch.T_patch_world * e_world;
    const ColumnSample col = patch.sample(e.x(), e.z());
    if (!col.inside) {
      ++s.slices_outside_patch;
      continue;
    }
    if (!col.material) {
      continue;
    }
    const double lo = std::max(col.bottom_m, e.y());
    const double hi = std::min(col.top_m, e.y() + plate_height);
    if (!(hi > lo)) {
      continue;
    }
    const double h = (hi - lo) * to_normal;
    const double a = h * du;
    s.contact_area_m2 += a;
    s.max_depth_m = std::max(s.max_depth_m, h);
    ++s.slices_in_material;
    const V3 mid_patch(e.x(), 0.5 * (lo + hi), e.z());
    moment += a * (patch.T_world_patch * mid_patch);
  }
  s.chip_area_m2 = s.contact_area_m2 * s.sin_setting;
  s.centroid_m = s.contact_area_m2 > 0.0 ? V3(moment / s.contact_area_m2)
                                         : V3(T_world_blade.translation());
  return s;
}

HandForces split_between_hands(const Rake& rake, const Eigen::Isometry3d& T_world_blade,
                               const V3& force_n, const V3& point_m) noexcept {
  HandForces h;
  const double half = rake.grip_half_span();
  const V3 x = T_world_blade.linear().col(0);
  const V3 o = T_world_blade.translation();
  // Projection of the point onto the joint line, as a fraction from the left grip.
  const double u = (point_m - o).dot(x);
  h.lever_t = half > 0.0 ? (u + half) / (2.0 * half) : 0.5;
  h.left_n = (1.0 - h.lever_t) * force_n;
  h.right_n = h.lever_t * force_n;
  return h;
}

RakeForce rake_force(const HeightPatch& patch, const Rake& rake, const ForceParams& params,
                     const Eigen::Isometry3d& T_world_blade, const V3& velocity_m_per_s) noexcept {
  RakeForce f;
  f.section = cross_section(patch, rake, T_world_blade, velocity_m_per_s, params.slices);
  const CrossSection& s = f.section;
  f.rake_angle_rad = effective_rake_angle(T_world_blade, velocity_m_per_s);
  if (!(s.contact_area_m2 > 0.0)) {
    return f;
  }
  double k = params.material.cutting_pressure_pa;
  double thrust_ratio = params.material.thrust_ratio;
  if (params.model == ForceModel::kMerchant) {
    const MerchantResult mr = merchant(params.material.merchant, f.rake_angle_rad);
    f.merchant_valid = mr.valid;
    if (mr.valid) {
      k = mr.specific_force_pa;
      thrust_ratio = mr.thrust_ratio;
    }
  }
  f.specific_force_pa = k;
  const V3 x = T_world_blade.linear().col(0);
  const double across = (velocity_m_per_s - velocity_m_per_s.dot(x) * x).norm();
  const double alpha =
      std::clamp(across / params.velocity_regularisation_m_per_s, 0.0, 1.0);
  f.cutting_blend = alpha;
  f.cutting_n = -alpha * k * s.chip_area_m2 * s.cutting_dir;
  f.thrust_n = alpha * thrust_ratio * k * s.chip_area_m2 * s.normal;
  const double mean_depth = s.contact_area_m2 / rake.width_m();
  f.spring_n = (1.0 - alpha) * params.material.stiffness_n_per_m * mean_depth * s.normal;
  f.total_n = f.cutting_n + f.thrust_n + f.spring_n;
  f.hands = split_between_hands(rake, T_world_blade, f.total_n, s.centroid_m);
  // Step 2's shift: from C to its projection on the joint line.
  const V3 o = T_world_blade.translation();
  const V3 on_line = o + (s.centroid_m - o).dot(x) * x;
  f.neglected_torque_nm = (s.centroid_m - on_line).cross(f.total_n).norm();
  return f;
}

double snapshot_blend(std::int64_t now_ns, std::int64_t latest_published_ns,
                      std::int64_t period_ns) noexcept {
  if (period_ns <= 0) {
    return 1.0;
  }
  return std::clamp(static_cast<double>(now_ns - latest_published_ns) /
                        static_cast<double>(period_ns),
                    0.0, 1.0);
}

RakeForce rake_force_blended(const HeightPatch& previous, const HeightPatch& latest,
                             double lambda, const Rake& rake, const ForceParams& params,
                             const Eigen::Isometry3d& T_world_blade,
                             const V3& velocity_m_per_s) noexcept {
  const double l = std::clamp(lambda, 0.0, 1.0);
  RakeForce now = rake_force(latest, rake, params, T_world_blade, velocity_m_per_s);
  if (l >= 1.0) {
    return now;
  }
  const RakeForce before = rake_force(previous, rake, params, T_world_blade, velocity_m_per_s);
  const auto mix = [l](const V3& a, const V3& b) -> V3 { return (1.0 - l) * a + l * b; };
  now.total_n = mix(before.total_n, now.total_n);
  now.cutting_n = mix(before.cutting_n, now.cutting_n);
  now.thrust_n = mix(before.thrust_n, now.thrust_n);
  now.spring_n = mix(before.spring_n, now.spring_n);
  now.hands.left_n = mix(before.hands.left_n, now.hands.left_n);
  now.hands.right_n = mix(before.hands.right_n, now.hands.right_n);
  const double total = now.total_n.norm();
  now.hands.lever_t = total > 0.0 ? now.hands.right_n.dot(now.total_n) / (total * total)
                                  : now.hands.lever_t;
  now.neglected_torque_nm = (1.0 - l) * before.neglected_torque_nm + l * now.neglected_torque_nm;
  return now;
}

}  // namespace sb::modeling::scraping
