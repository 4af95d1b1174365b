// Tracker registration on synthetic samples with known truth: mounting transforms, touching
// offsets and tracker noise drawn at random, as the simulated workstation does.
#include <gtest/gtest.h>

#include <numbers>
#include <random>

#include "calibration/registration.h"

namespace sb::calibration {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

Eigen::Isometry3d random_pose(std::mt19937& rng, double max_angle_rad, double max_offset_m) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::Vector3d axis(u(rng), u(rng), u(rng));
  axis.normalize();
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = Eigen::AngleAxisd(max_angle_rad * u(rng), axis).toRotationMatrix();
  t.translation() = Eigen::Vector3d(u(rng), u(rng), u(rng)) * max_offset_m;
  return t;
}

double angle_deg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return std::abs(Eigen::AngleAxisd(a.transpose() * b).angle()) / kDeg;
}

struct Truth {
  TrackerRegistration left, right;
};

// A sensor pose that puts the touching point at p_world with a random wrist orientation.
Eigen::Isometry3d pose_touching(const TrackerRegistration& t, const Eigen::Vector3d& p_world,
                                std::mt19937& rng, double noise_m, double noise_rad) {
  Eigen::Isometry3d sensor_world = random_pose(rng, 50 * kDeg, 0.0);
  // World pose of the sensor: rotation R_s, translation such that R_s * p_tracker + t_s = p.
  sensor_world.translation() = p_world - sensor_world.linear() * t.p_tracker;
  Eigen::Isometry3d T_base_tracker = t.T_world_base.inverse() * sensor_world;
  std::normal_distribution<double> n(0.0, 1.0);
  T_base_tracker.translation() += Eigen::Vector3d(n(rng), n(rng), n(rng)) * noise_m;
  T_base_tracker.linear() =
      Eigen::AngleAxisd(noise_rad * n(rng), Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized())
          .toRotationMatrix() *
      T_base_tracker.linear();
  return T_base_tracker;
}

std::vector<Eigen::Vector3d> screen_corners() {
  return {{-0.5, -0.3, 0.0}, {0.5, -0.3, 0.0}, {0.5, 0.3, 0.0}, {-0.5, 0.3, 0.0}};
}

TEST(Registration, RecoversBothWristTrackersWithin1mmAnd02Degrees) {
  std::mt19937 rng(7);
  for (int trial = 0; trial < 10; ++trial) {
    Truth truth;
    truth.left.T_world_base = random_pose(rng, 40 * kDeg, 0.5);
    truth.left.p_tracker = random_pose(rng, 0, 0.08).translation();
    truth.right.T_world_base = random_pose(rng, 40 * kDeg, 0.5);
    truth.right.p_tracker = random_pose(rng, 0, 0.08).translation();
    const double noise_m = 0.0002, noise_rad = 0.02 * kDeg;
    std::vector<TouchSample> left, right;
    for (int rep = 0; rep < 3; ++rep) {
      for (const auto& c : screen_corners()) {
        left.push_back({pose_touching(truth.left, c, rng, noise_m, noise_rad), c});
        right.push_back({pose_touching(truth.right, c, rng, noise_m, noise_rad), c});
      }
    }
    std::vector<JoinSample> joins;
    std::uniform_real_distribution<double> u(-0.3, 0.3);
    for (int i = 0; i < 12; ++i) {
      const Eigen::Vector3d p(u(rng), u(rng), 0.1 + 0.5 * std::abs(u(rng)));
      joins.push_back({pose_touching(truth.left, p, rng, noise_m, noise_rad),
                       pose_touching(truth.right, p, rng, noise_m, noise_rad)});
    }
    RegistrationResult r;
    const auto err = register_two_hands(left, right, joins, r);
    ASSERT_FALSE(err.has_value()) << err->reason;
    for (const auto& [got, want] : {std::pair{r.left, truth.left}, std::pair{r.right, truth.right}}) {
      EXPECT_LT((got.T_world_base.translation() - want.T_world_base.translation()).norm(), 0.001);
      EXPECT_LT(angle_deg(got.T_world_base.linear(), want.T_world_base.linear()), 0.2);
      EXPECT_LT((got.p_tracker - want.p_tracker).norm(), 0.001);
    }
    // Joined hands after calibration: within 2 mm of each other.
    for (const double e : r.join_residuals_m) {
      EXPECT_LT(e, 0.002);
    }
    EXPECT_EQ(r.touch_residuals_left_m.size(), left.size());
    EXPECT_LT(r.rms_m, 0.001);
  }
}

TEST(Registration, HeadTrackerFromTouchesOfItsMarker) {
  std::mt19937 rng(11);
  TrackerRegistration head;
  head.T_world_base = random_pose(rng, 90 * kDeg, 1.0);
  head.p_tracker = Eigen::Vector3d(0.0, 0.02, 0.09);  // the marker on the HMD's front
  std::vector<TouchSample> touches;
  // The head moves over a comfortable range while a calibrated hand touches its marker.
  std::uniform_real_distribution<double> u(-0.25, 0.25);
  for (int i = 0; i < 24; ++i) {
    const Eigen::Vector3d p(u(rng), 0.35 + u(rng), 0.6 + u(rng));
    touches.push_back({pose_touching(head, p, rng, 0.0002, 0.02 * kDeg), p});
  }
  SingleRegistrationResult r;
  const auto err = register_tracker(touches, r);
  ASSERT_FALSE(err.has_value()) << err->reason;
  EXPECT_LT((r.tracker.T_world_base.translation() - head.T_world_base.translation()).norm(), 0.001);
  EXPECT_LT(angle_deg(r.tracker.T_world_base.linear(), head.T_world_base.linear()), 0.2);
  EXPECT_EQ(r.residuals_m.size(), touches.size());
}

TEST(Registration, RejectsDegenerateSampleSetsWithAdvice) {
  std::mt19937 rng(3);
  TrackerRegistration t;
  t.T_world_base = random_pose(rng, 30 * kDeg, 0.3);
  t.p_tracker = {0.02, 0.0, 0.05};
  SingleRegistrationResult r;

  // Too few.
  std::vector<TouchSample> few;
  for (int i = 0; i < 3; ++i) {
    few.push_back({pose_touching(t, screen_corners()[static_cast<std::size_t>(i)], rng, 0, 0),
                   screen_corners()[static_cast<std::size_t>(i)]});
  }
  auto err = register_tracker(few, r);
  ASSERT_TRUE(err.has_value());
  EXPECT_NE(err->reason.find("take at least"), std::string::npos) << err->reason;

  // Never turning the wrist.
  std::vector<TouchSample> stiff;
  const Eigen::Isometry3d fixed = random_pose(rng, 30 * kDeg, 0.0);
  for (const auto& c : screen_corners()) {
    Eigen::Isometry3d sensor_world = fixed;
    sensor_world.translation() = c - fixed.linear() * t.p_tracker;
    stiff.push_back({t.T_world_base.inverse() * sensor_world, c});
  }
  stiff.push_back(stiff.front());
  err = register_tracker(stiff, r);
  ASSERT_TRUE(err.has_value());
  EXPECT_NE(err->reason.find("turn the wrist"), std::string::npos) << err->reason;

  // All touches on one line.
  std::vector<TouchSample> line;
  for (int i = 0; i < 6; ++i) {
    const Eigen::Vector3d p(-0.3 + 0.1 * i, 0.0, 0.0);
    line.push_back({pose_touching(t, p, rng, 0, 0), p});
  }
  err = register_tracker(line, r);
  ASSERT_TRUE(err.has_value());
  EXPECT_NE(err->reason.find("one line"), std::string::npos) << err->reason;

  // A dropped-out sample.
  auto bad = few;
  bad.push_back(bad.front());
  bad[1].p_world.x() = std::nan("");
  err = register_tracker(bad, r);
  ASSERT_TRUE(err.has_value());
  EXPECT_NE(err->reason.find("non-finite"), std::string::npos) << err->reason;
}

TEST(ScreenRegistration, FitsTheRectangleAndChecksPlanarityAndAngles) {
  // A tilted table: the default screen turned 30 degrees about x and moved.
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = Eigen::AngleAxisd(-30 * kDeg, Eigen::Vector3d::UnitX()).toRotationMatrix();
  pose.translation() = Eigen::Vector3d(0.05, 0.8, -0.2);
  std::vector<Eigen::Vector3d> corners;
  std::mt19937 rng(5);
  std::normal_distribution<double> n(0.0, 0.0005);
  for (const auto& c : screen_corners()) {
    corners.push_back(pose * c + Eigen::Vector3d(n(rng), n(rng), n(rng)));
  }
  ScreenRectangle s;
  const auto err = register_screen(corners, s);
  ASSERT_FALSE(err.has_value()) << err->reason;
  EXPECT_NEAR(s.width_m, 1.0, 0.002);
  EXPECT_NEAR(s.height_m, 0.6, 0.002);
  EXPECT_LT((s.lower_left - pose * screen_corners()[0]).norm(), 0.002);
  EXPECT_LT((s.upper_right - pose * screen_corners()[2]).norm(), 0.002);
  // Right angles by construction.
  EXPECT_NEAR((s.lower_right - s.lower_left).dot(s.upper_left - s.lower_left), 0.0, 1e-12);

  auto bent = corners;
  bent[2] += pose.linear() * Eigen::Vector3d(0, 0, 0.03);  // 3 cm off the plane
  EXPECT_TRUE(register_screen(bent, s).has_value());
  auto skewed = corners;
  skewed[2] += pose.linear() * Eigen::Vector3d(0.1, 0, 0);
  skewed[3] += pose.linear() * Eigen::Vector3d(0.1, 0, 0);
  const auto e2 = register_screen(skewed, s);
  ASSERT_TRUE(e2.has_value());
  EXPECT_NE(e2->reason.find("right angle"), std::string::npos) << e2->reason;
  EXPECT_TRUE(register_screen({corners[0], corners[1], corners[2]}, s).has_value());
}

}  // namespace
}  // namespace sb::calibration
