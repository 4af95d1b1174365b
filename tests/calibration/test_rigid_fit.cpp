#include <gtest/gtest.h>

#include <random>

#include "calibration/rigid_fit.h"

namespace sb::calibration {
namespace {

Eigen::Isometry3d random_pose(std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Quaterniond q(n(rng), n(rng), n(rng), n(rng));
  q.normalize();
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = q.toRotationMatrix();
  t.translation() = Eigen::Vector3d(n(rng), n(rng), n(rng)) * 0.3;
  return t;
}

TEST(RigidFit, RecoversAKnownTransformFromNoisySamples) {
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> u(-0.4, 0.4);
  std::normal_distribution<double> noise(0.0, 0.0002);  // 0.2 mm tracker noise
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::Isometry3d truth = random_pose(rng);
    std::vector<Eigen::Vector3d> src, dst;
    for (int i = 0; i < 30; ++i) {
      const Eigen::Vector3d p(u(rng), u(rng), u(rng));
      src.push_back(p);
      dst.push_back(truth * p + Eigen::Vector3d(noise(rng), noise(rng), noise(rng)));
    }
    RigidFit fit;
    ASSERT_FALSE(fit_rigid(src, dst, fit).has_value());
    EXPECT_LT((fit.T_target_source.translation() - truth.translation()).norm(), 0.0005);
    const double angle =
        Eigen::AngleAxisd(fit.T_target_source.linear().transpose() * truth.linear()).angle();
    EXPECT_LT(angle, 0.1 * 3.14159265 / 180.0);
    EXPECT_LT(fit.rms_m, 0.0006);
    EXPECT_EQ(fit.residuals_m.size(), 30U);
    EXPECT_GT(fit.T_target_source.linear().determinant(), 0.0);  // a rotation, not a reflection
  }
}

TEST(RigidFit, RejectsTooFewCollinearAndNonFiniteSamples) {
  RigidFit fit;
  auto err = fit_rigid({{0, 0, 0}, {1, 0, 0}}, {{0, 0, 0}, {1, 0, 0}}, fit);
  ASSERT_TRUE(err.has_value());
  EXPECT_NE(err->reason.find("at least 3"), std::string::npos);

  std::vector<Eigen::Vector3d> line = {{0, 0, 0}, {0.1, 0, 0}, {0.2, 1e-5, 0}, {0.3, 0, 1e-5}};
  err = fit_rigid(line, line, fit);
  ASSERT_TRUE(err.has_value());
  EXPECT_NE(err->reason.find("one line"), std::string::npos);

  std::vector<Eigen::Vector3d> bad = {{0, 0, 0}, {1, 0, 0}, {0, std::nan(""), 0}};
  err = fit_rigid(bad, bad, fit);
  ASSERT_TRUE(err.has_value());
  EXPECT_NE(err->reason.find("non-finite"), std::string::npos);

  err = fit_rigid({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}, {{0, 0, 0}}, fit);
  ASSERT_TRUE(err.has_value());
}

}  // namespace
}  // namespace sb::calibration
