// Cutting forces against a height patch of a flat slab: F = k_p L h, direction, contact without
// cutting, the lever rule, Merchant's trends and the clay presets.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <utility>

#include "modeling/flow/mutation.h"
#include "modeling/mesh/primitives.h"
#include "modeling/scraping/cutting_force.h"

namespace sb::modeling::scraping {
namespace {

using V3 = Eigen::Vector3d;
constexpr double kDeg = 3.14159265358979323846 / 180.0;

// A 20 x 20 cm slab, 3 cm thick, top at y = 0; a 4 cm straight blade, upright, cutting toward +z.
class SlabForce : public ::testing::Test {
 protected:
  SlabForce()
      : mesh_(make_box(V3(-0.1, -0.03, -0.1), V3(0.1, 0.0, 0.1), 40)), editor_(mesh_) {
    rake_.profile = RakeProfile::straight(0.04);
    rake_.height_m = 0.03;
    params_.material = *find_clay("medium_oil_clay");
    params_.slices = 64;
  }
  static Eigen::Isometry3d blade_at(const V3& origin, double pitch_rad = 0.0) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = Eigen::AngleAxisd(pitch_rad, V3::UnitX()).toRotationMatrix();
    T.translation() = origin;
    return T;
  }
  // The snapshot the geometry loop would publish around a blade pose.
  HeightPatch patch_at(const Eigen::Isometry3d& T) const {
    PatchExtent e;
    e.x_min_m = -0.04;
    e.x_max_m = 0.04;
    e.z_min_m = -0.03;
    e.z_max_m = 0.03;
    e.y_min_m = -0.05;
    e.y_max_m = 0.05;
    e.cell_m = 0.0005;
    return build_height_patch(editor_, T, e, 0.01);
  }

  TriMesh mesh_;
  flow::MeshEditor editor_;
  Rake rake_;
  ForceParams params_;
};

TEST_F(SlabForce, StraightCutForceIsKpTimesWidthTimesDepth) {
  const double h = 0.004;
  const auto T = blade_at(V3(0.01, -h, 0.02));
  const HeightPatch patch = patch_at(T);
  const V3 v(0, 0, 0.1);
  const RakeForce f = rake_force(patch, rake_, params_, T, v);
  const double L = rake_.width_m();
  EXPECT_NEAR(f.section.chip_area_m2, L * h, 1e-3 * L * h);
  EXPECT_NEAR(f.section.max_depth_m, h, 1e-6);
  const double expected = params_.material.cutting_pressure_pa * L * h;
  // Cutting component: k_p L h within 0.1 %, straight against the velocity.
  EXPECT_NEAR(f.cutting_n.norm(), expected, 1e-3 * expected);
  EXPECT_NEAR(f.cutting_n.normalized().dot(-v.normalized()), 1.0, 1e-12);
  // Normal component: the thrust ratio of it, pushing the blade up out of the clay.
  EXPECT_NEAR(f.thrust_n.y(), params_.material.thrust_ratio * expected, 1e-3 * expected);
  EXPECT_EQ(f.spring_n.norm(), 0.0);
  EXPECT_DOUBLE_EQ(f.cutting_blend, 1.0);
  // Applied at the middle of the chip section.
  EXPECT_NEAR(f.section.centroid_m.y(), -0.5 * h, 1e-6);
  EXPECT_NEAR(f.section.centroid_m.x(), 0.01, 1e-6);
}

TEST_F(SlabForce, ForceOpposesAnyCuttingVelocity) {
  const auto T = blade_at(V3(0.0, -0.003, 0.0));
  const HeightPatch patch = patch_at(T);
  for (const V3& v : {V3(0, 0, 0.2), V3(0, 0, -0.05), V3(0.05, 0, 0.1), V3(-0.1, 0.0, -0.1),
                      V3(0.0, -0.01, 0.1)}) {
    const RakeForce f = rake_force(patch, rake_, params_, T, v);
    ASSERT_GT(f.cutting_n.norm(), 0.0) << v.transpose();
    EXPECT_NEAR(f.cutting_n.normalized().dot(-v.normalized()), 1.0, 1e-12) << v.transpose();
    // The total resists the motion too.
    EXPECT_LT(f.total_n.dot(v), 0.0) << v.transpose();
  }
  // An oblique edge cuts a narrower chip (sin zeta), not a wider one.
  const RakeForce square = rake_force(patch, rake_, params_, T, V3(0, 0, 0.1));
  const RakeForce oblique = rake_force(patch, rake_, params_, T, V3(0.1, 0, 0.1));
  EXPECT_NEAR(oblique.section.chip_area_m2,
              square.section.chip_area_m2 * std::sin(45 * kDeg), 1e-9);
}

TEST_F(SlabForce, NoForceOutOfContact) {
  for (const V3& o : {V3(0, 0.002, 0), V3(0, 0.0, 0), V3(0.2, -0.01, 0), V3(0, -0.01, 0.3)}) {
    const auto T = blade_at(o);
    const HeightPatch patch = patch_at(blade_at(V3(0, -0.01, 0)));
    for (const V3& v : {V3(0, 0, 0.1), V3(V3::Zero())}) {
      const RakeForce f = rake_force(patch, rake_, params_, T, v);
      EXPECT_EQ(f.total_n, V3::Zero()) << o.transpose();
      EXPECT_EQ(f.hands.left_n, V3::Zero());
      EXPECT_EQ(f.hands.right_n, V3::Zero());
      EXPECT_EQ(f.section.contact_area_m2, 0.0);
    }
  }
}

TEST_F(SlabForce, ContactWithoutCuttingIsAStiffSurface) {
  const double h = 0.002;
  const auto T = blade_at(V3(0, -h, 0));
  const HeightPatch patch = patch_at(T);
  // Held still, or slid along its own edge: no cutting, a spring pushing out of the clay.
  for (const V3& v : {V3(V3::Zero()), V3(0.1, 0, 0)}) {
    const RakeForce f = rake_force(patch, rake_, params_, T, v);
    EXPECT_EQ(f.cutting_n.norm(), 0.0);
    EXPECT_NEAR(f.total_n.y(), params_.material.stiffness_n_per_m * h, 1e-6);
    EXPECT_NEAR(f.total_n.x(), 0.0, 1e-12);
    EXPECT_NEAR(f.total_n.z(), 0.0, 1e-12);
  }
  // Stiffness changed live: the next tick feels it.
  ForceParams stiffer = params_;
  stiffer.material.stiffness_n_per_m *= 2.0;
  EXPECT_NEAR(rake_force(patch, rake_, stiffer, T, V3::Zero()).total_n.y(),
              2.0 * params_.material.stiffness_n_per_m * h, 1e-6);
  // Pressed deeper: stiffer response, proportional to depth.
  const auto T2 = blade_at(V3(0, -2 * h, 0));
  EXPECT_NEAR(rake_force(patch_at(T2), rake_, params_, T2, V3::Zero()).total_n.y(),
              params_.material.stiffness_n_per_m * 2 * h, 1e-6);
  // Half the regularisation speed across the edge: half cutting, half spring.
  const V3 slow(0, 0, 0.5 * params_.velocity_regularisation_m_per_s);
  const RakeForce f = rake_force(patch, rake_, params_, T, slow);
  EXPECT_NEAR(f.cutting_blend, 0.5, 1e-12);
  EXPECT_NEAR(f.cutting_n.norm(), 0.5 * params_.material.cutting_pressure_pa * 0.04 * h, 1e-6);
}

TEST_F(SlabForce, HandsShareByTheLeverRuleForAnOffCentreCut) {
  // Blade centred at x = 0.09: only u in [-0.02, 0.01] is over the slab (its edge is x = 0.1).
  const double h = 0.003;
  const auto T = blade_at(V3(0.09, -h, 0.0));
  const HeightPatch patch = patch_at(T);
  const RakeForce f = rake_force(patch, rake_, params_, T, V3(0, 0, 0.1));
  ASSERT_GT(f.total_n.norm(), 0.0);
  EXPECT_NEAR(f.section.chip_area_m2, 0.03 * h, 0.03 * h * 0.03);
  // Sum: exactly the total.
  EXPECT_TRUE((f.hands.left_n + f.hands.right_n).isApprox(f.total_n, 1e-12));
  // Lever rule about the centroid (u = -0.005): t = (u + 0.02) / 0.04 = 0.375.
  EXPECT_NEAR(f.section.centroid_m.x(), 0.085, 0.0005);
  EXPECT_NEAR(f.hands.lever_t, 0.375, 0.0125);
  const double u_c = f.section.centroid_m.x() - 0.09;
  // Moments about the centroid's projection cancel: |F_L| (u_c + w/2) = |F_R| (w/2 - u_c).
  EXPECT_NEAR(f.hands.left_n.norm() * (u_c + 0.02), f.hands.right_n.norm() * (0.02 - u_c),
              1e-9);
  EXPECT_GT(f.hands.left_n.norm(), f.hands.right_n.norm());  // more material on the left

  // Centred cut: equal shares.
  const auto Tc = blade_at(V3(0.0, -h, 0.0));
  const RakeForce c = rake_force(patch_at(Tc), rake_, params_, Tc, V3(0, 0, 0.1));
  EXPECT_NEAR(c.hands.lever_t, 0.5, 1e-9);
  EXPECT_TRUE(c.hands.left_n.isApprox(c.hands.right_n, 1e-9));

  // Grips closer than the blade's ends: a cut outside them loads the near hand beyond the total
  // and pulls the far one the other way, still summing to the total.
  Rake narrow = rake_;
  narrow.grip_half_span_m = 0.01;
  const HandForces s = split_between_hands(narrow, T, f.total_n, f.section.centroid_m);
  EXPECT_TRUE((s.left_n + s.right_n).isApprox(f.total_n, 1e-12));
  EXPECT_NEAR(s.lever_t, (u_c + 0.01) / 0.02, 1e-12);
}

TEST_F(SlabForce, EditorPatchEqualsBruteForcePatch) {
  const auto T = blade_at(V3(0.05, -0.004, -0.02), 15 * kDeg);
  PatchExtent e;
  e.x_min_m = -0.04;
  e.x_max_m = 0.04;
  e.z_min_m = -0.03;
  e.z_max_m = 0.03;
  e.cell_m = 0.001;
  const HeightPatch fast = build_height_patch(editor_, T, e, 0.01);
  const HeightPatch all = build_height_patch_brute_force(mesh_, T, e);
  ASSERT_EQ(fast.top_m.size(), all.top_m.size());
  std::size_t with_material = 0;
  for (std::size_t i = 0; i < all.top_m.size(); ++i) {
    const bool a = std::isnan(fast.top_m[i]), b = std::isnan(all.top_m[i]);
    ASSERT_EQ(a, b) << i;
    if (!a) {
      ASSERT_EQ(fast.top_m[i], all.top_m[i]) << i;
      ++with_material;
    }
  }
  EXPECT_GT(with_material, all.top_m.size() / 2);
  EXPECT_LT(fast.faces_rasterised, mesh_.n_faces());
}

TEST(Merchant, LargerRakeAngleLowersTheForceMoreFrictionRaisesIt) {
  const MerchantParams p;
  double previous = merchant(p, -10 * kDeg).specific_force_pa;
  for (double g = -5; g <= 30; g += 5) {
    const MerchantResult r = merchant(p, g * kDeg);
    ASSERT_TRUE(r.valid) << g;
    EXPECT_LT(r.specific_force_pa, previous) << "rake angle " << g;
    // Seed 4.5.1 point 4: larger rake angle -> larger shear angle.
    EXPECT_GT(r.shear_angle_rad, merchant(p, (g - 5) * kDeg).shear_angle_rad);
    previous = r.specific_force_pa;
  }
  MerchantParams q = p;
  q.friction_coefficient = 0.1;
  previous = merchant(q, 10 * kDeg).specific_force_pa;
  for (double mu = 0.2; mu <= 0.8; mu += 0.1) {
    q.friction_coefficient = mu;
    const MerchantResult r = merchant(q, 10 * kDeg);
    ASSERT_TRUE(r.valid) << mu;
    EXPECT_GT(r.specific_force_pa, previous) << "friction " << mu;
    previous = r.specific_force_pa;
  }
  // Proportional to the shear strength (seed point 2), and eq. 2 evaluated by hand at one point.
  MerchantParams twice = p;
  twice.shear_strength_pa *= 2.0;
  EXPECT_NEAR(merchant(twice, 0.1).specific_force_pa, 2.0 * merchant(p, 0.1).specific_force_pa,
              1e-9);
  const double beta = std::atan(p.friction_coefficient);
  const double phi = 0.5 * (p.machining_constant_rad - beta + 0.1);
  const double rest = p.machining_constant_rad - phi;
  EXPECT_NEAR(merchant(p, 0.1).specific_force_pa,
              p.shear_strength_pa * (1.0 / std::tan(phi) + std::tan(rest)) /
                  (1.0 - p.normal_stress_slope * std::tan(rest)),
              1e-9);
  // Outside the model's range: reported invalid, never a negative or infinite force.
  MerchantParams bad = p;
  bad.normal_stress_slope = 5.0;
  EXPECT_FALSE(merchant(bad, 0.0).valid);
}

TEST_F(SlabForce, MerchantModelFeelsASharperRakeAngleAsEasier) {
  params_.model = ForceModel::kMerchant;
  const double h = 0.003;
  const V3 v(0, 0, 0.1);
  double previous = std::numeric_limits<double>::infinity();
  for (double g : {0.0, 10.0, 20.0, 30.0}) {
    // Blade leaning back from the cutting direction (+z) by g: rotation about x by -g.
    const auto T = blade_at(V3(0, -h, 0), -g * kDeg);
    const RakeForce f = rake_force(patch_at(T), rake_, params_, T, v);
    EXPECT_NEAR(f.rake_angle_rad, g * kDeg, 1e-9);
    ASSERT_TRUE(f.merchant_valid);
    const double along = -f.total_n.dot(v.normalized());
    EXPECT_LT(along, previous) << "rake angle " << g;
    // The chip section stays L h whatever the lean.
    EXPECT_NEAR(f.section.chip_area_m2, 0.04 * h, 0.04 * h * 0.01) << g;
    previous = along;
  }
}

TEST(ClayPresets, NamedAndConsistentBetweenModels) {
  ASSERT_GE(clay_presets().size(), 3u);
  double previous_kp = 0.0;
  for (const ClayMaterial& m : clay_presets()) {
    EXPECT_EQ(find_clay(m.name), &m);
    ForceParams p;
    p.material = m;
    EXPECT_NO_THROW(validate(p));
    EXPECT_GT(m.cutting_pressure_pa, previous_kp) << m.name;  // ordered soft to hard
    previous_kp = m.cutting_pressure_pa;
    const MerchantResult r = merchant(m.merchant, 10 * kDeg);
    ASSERT_TRUE(r.valid);
    EXPECT_NEAR(r.specific_force_pa, m.cutting_pressure_pa, 0.05 * m.cutting_pressure_pa)
        << m.name;
  }
  EXPECT_EQ(find_clay("plasticine_from_the_moon"), nullptr);
  ForceParams bad;
  bad.slices = 0;
  EXPECT_THROW(validate(bad), std::invalid_argument);
}

TEST_F(SlabForce, ButtonsChangeStiffnessAndResistanceLive) {
  const ClayMaterial& preset = *find_clay("medium_oil_clay");
  const double h = 0.002;
  const auto T = blade_at(V3(0, -h, 0));
  const HeightPatch patch = patch_at(T);
  ForceParams p = params_;
  p.material = with_button_steps(preset, 2, 0);  // two presses on "stiffer"
  EXPECT_NEAR(rake_force(patch, rake_, p, T, V3::Zero()).total_n.y(),
              1.25 * 1.25 * preset.stiffness_n_per_m * h, 1e-6);
  p.material = with_button_steps(preset, 0, -1);  // one press on "softer to scrape"
  EXPECT_NEAR(rake_force(patch, rake_, p, T, V3(0, 0, 0.1)).cutting_n.norm(),
              preset.cutting_pressure_pa / 1.25 * 0.04 * h, 1e-6);
  EXPECT_NEAR(p.material.merchant.shear_strength_pa, preset.merchant.shear_strength_pa / 1.25,
              1e-9);
  EXPECT_EQ(p.material.stiffness_n_per_m, preset.stiffness_n_per_m);
  // Held down: clamped to the range around the preset.
  EXPECT_NEAR(with_button_steps(preset, 100, -100).stiffness_n_per_m,
              kButtonRange * preset.stiffness_n_per_m, 1e-9);
  EXPECT_NEAR(with_button_steps(preset, 100, -100).cutting_pressure_pa,
              preset.cutting_pressure_pa / kButtonRange, 1e-9);
}

TEST(HapticPath, PureNoexceptFunctions) {
  static_assert(noexcept(rake_force(std::declval<const HeightPatch&>(), std::declval<const Rake&>(),
                                    std::declval<const ForceParams&>(),
                                    std::declval<const Eigen::Isometry3d&>(),
                                    std::declval<const Eigen::Vector3d&>())));
  static_assert(noexcept(merchant(MerchantParams{}, 0.0)));
  // An empty (never built) patch is safe to query.
  const HeightPatch empty;
  const RakeForce f = rake_force(empty, Rake{}, ForceParams{}, Eigen::Isometry3d::Identity(),
                                 V3(0, 0, 1));
  EXPECT_EQ(f.total_n, V3::Zero());
  EXPECT_EQ(f.section.slices_outside_patch, ForceParams{}.slices);
}

}  // namespace
}  // namespace sb::modeling::scraping
