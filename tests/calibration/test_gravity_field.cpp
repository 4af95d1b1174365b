// The gravity-compensation field: interpolation quality, the 95% effort reduction inside the
// grid, bounded and continuous force outside it.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "calibration/gravity_field.h"

namespace sb::calibration {
namespace {

// The holding force of a two-link arm whose 0.6 kg wrist mass and link masses load the joints
// differently over the workspace: smooth, vertical, varying with position.
Eigen::Vector3d linkage_hold_force(const Eigen::Vector3d& p) {
  const double reach = std::hypot(p.x(), p.z() + 0.45);
  const double g = 9.81;
  const double fy = 0.6 * g * (1.0 + 0.35 * std::cos(3.0 * reach) + 0.2 * p.y());
  return {0.0, fy, 0.0};
}

GridSpec workspace() {
  GridSpec s;
  s.min_m = {-0.4, -0.3, -0.3};
  s.max_m = {0.4, 0.4, 0.3};
  s.nodes = {9, 8, 7};
  return s;
}

TEST(GravityField, ReproducesNodesAndRejectsBadGrids) {
  const auto field = measure_gravity_field(workspace(), linkage_hold_force);
  for (int k = 0; k < 7; k += 3) {
    for (int j = 0; j < 8; j += 3) {
      for (int i = 0; i < 9; i += 4) {
        const Eigen::Vector3d p = field.node_position(i, j, k);
        EXPECT_LT((field.evaluate(p) - linkage_hold_force(p)).norm(), 1e-9);
      }
    }
  }
  GridSpec bad = workspace();
  bad.nodes.x() = 1;
  EXPECT_THROW(measure_gravity_field(bad, linkage_hold_force), std::invalid_argument);
  EXPECT_THROW(GravityField(workspace(), {}), std::invalid_argument);
  std::vector<Eigen::Vector3d> nan_values(9 * 8 * 7, Eigen::Vector3d(0, std::nan(""), 0));
  EXPECT_THROW(GravityField(workspace(), nan_values), std::invalid_argument);
}

TEST(GravityField, CutsHoldingEffortByAtLeast95PercentEverywhereInside) {
  const auto field = measure_gravity_field(workspace(), linkage_hold_force);
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<Eigen::Vector3d> pts;
  const auto s = workspace();
  for (int i = 0; i < 2000; ++i) {
    pts.push_back(s.min_m + (s.max_m - s.min_m).cwiseProduct(Eigen::Vector3d(u(rng), u(rng), u(rng))));
  }
  const auto e = holding_effort(field, pts, linkage_hold_force);
  EXPECT_GT(e.reduction(), 0.95);
  EXPECT_GT(e.min_reduction, 0.95);  // at every sampled point, not just on average
  EXPECT_GT(e.mean_without_n, 3.0);  // the arm is really heavy without it
}

TEST(GravityField, BoundedAndContinuousOutsideTheGrid) {
  auto field = measure_gravity_field(workspace(), linkage_hold_force);
  field.fade_margin_m = 0.05;
  // Walk from inside, across the border, to far outside in small steps: no step bigger than the
  // field's own slope allows, and zero far away.
  Eigen::Vector3d prev = field.evaluate({0.0, 0.0, 0.0});
  double worst_step = 0.0;
  for (double x = 0.0; x <= 1.0; x += 0.0005) {
    const Eigen::Vector3d f = field.evaluate({x, 0.0, 0.0});
    worst_step = std::max(worst_step, (f - prev).norm());
    EXPECT_LE(f.norm(), field.max_force_n);
    prev = f;
  }
  EXPECT_LT(worst_step, 0.2);  // N per 0.5 mm
  EXPECT_EQ(field.evaluate({1.0, 0.0, 0.0}), Eigen::Vector3d::Zero());
  EXPECT_EQ(field.evaluate({0.0, 5.0, 0.0}), Eigen::Vector3d::Zero());
  EXPECT_EQ(field.evaluate({std::nan(""), 0.0, 0.0}), Eigen::Vector3d::Zero());
  // Capped.
  field.extra_force_n = {0.0, 1000.0, 0.0};
  EXPECT_LE(field.evaluate({0.0, 0.0, 0.0}).norm(), field.max_force_n + 1e-9);
}

TEST(GravityField, UserArmShareAddsUpwardForce) {
  auto field = measure_gravity_field(workspace(), linkage_hold_force);
  const Eigen::Vector3d p(0.1, 0.1, 0.0);
  const Eigen::Vector3d base = field.evaluate(p);
  field.extra_force_n = {0.0, 0.3 * 3.5 * 9.81, 0.0};  // 30% of a 3.5 kg arm
  EXPECT_NEAR(field.evaluate(p).y() - base.y(), 0.3 * 3.5 * 9.81, 1e-9);
}

}  // namespace
}  // namespace sb::calibration
