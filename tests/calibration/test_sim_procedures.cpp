// The calibration procedures end to end on the simulated workstation: random, unknown mounting
// offsets and tracker noise; the procedures only see what the devices report.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>

#include "calibration/sim_procedures.h"

namespace sb::calibration {
namespace {
namespace hs = haptics::sim;

constexpr double kDeg = std::numbers::pi / 180.0;

Eigen::Isometry3d jitter(const Eigen::Isometry3d& t, std::mt19937& rng, double metres, double degrees) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Isometry3d out = t;
  out.translation() += Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized() * metres;
  out.linear() = Eigen::AngleAxisd(degrees * kDeg, Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized())
                     .toRotationMatrix() *
                 out.linear();
  return out;
}

hs::SimConfig random_mounting(std::uint32_t seed) {
  std::mt19937 rng(seed);
  hs::SimConfig c;
  c.seed = seed;
  for (auto& m : c.mounts) {
    m.T_world_base = jitter(m.T_world_base, rng, 0.03, 3.0);
    m.T_wrist_tracker = jitter(m.T_wrist_tracker, rng, 0.015, 8.0);
  }
  c.T_world_head_ref = jitter(c.T_world_head_ref, rng, 0.05, 5.0);
  c.T_head_tracker = jitter(c.T_head_tracker, rng, 0.02, 5.0);
  c.tracker_noise_m = 1e-4;
  c.tracker_noise_rad = 5e-4;
  return c;
}

double angle_deg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return std::abs(Eigen::AngleAxisd(a.transpose() * b).angle()) / kDeg;
}

ProcedureOptions quick() {
  ProcedureOptions o;
  o.settle_s = 0.7;
  o.window_s = 0.2;
  return o;
}

TEST(SimCalibration, RecoversUnknownMountingsWithin1mmAnd02Degrees) {
  for (std::uint32_t seed : {101U, 202U}) {
    const hs::SimConfig config = random_mounting(seed);
    std::vector<std::string> guidance;
    SimCalibrationSession session(config, quick(), [&](const std::string& s) { guidance.push_back(s); });
    Calibration c;
    RegistrationReport report;
    const auto err = session.registration(c, &report);
    ASSERT_FALSE(err.has_value()) << err->reason;
    EXPECT_FALSE(guidance.empty());
    // The virtual user is still settling onto some marks when the first window opens: the
    // procedure waits for rest without a word, and nobody is ever told to hold still.
    EXPECT_GT(report.rest_windows, 0);
    EXPECT_EQ(report.retaken_samples, 0);
    for (const std::string& line : guidance) {
      EXPECT_EQ(line.find("hold still ("), std::string::npos) << line;
    }
    for (int h = 0; h < 2; ++h) {
      const auto& got = c.trackers.at(h == 0 ? "left" : "right");
      const auto& mount = config.mounts[static_cast<std::size_t>(h)];
      EXPECT_LT((got.T_world_base.translation() - mount.T_world_base.translation()).norm(), 0.001)
          << "seed " << seed << " hand " << h;
      EXPECT_LT(angle_deg(got.T_world_base.linear(), mount.T_world_base.linear()), 0.2) << "seed " << seed;
      // The hand point is the wrist origin: in tracker coordinates, minus the mount.
      EXPECT_LT((got.p_tracker - mount.T_wrist_tracker.inverse().translation()).norm(), 0.001);
    }
    const auto& head = c.trackers.at("head");
    // The head tracker's reference frame sits about 1.2 m from the head, so its origin is a
    // lever's end: judge the recovered transform where it is used, on the head tracker's world
    // pose over the head's working range, and its rotation everywhere.
    EXPECT_LT(angle_deg(head.T_world_base.linear(), config.T_world_head_ref.linear()), 0.2);
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(-0.1, 0.1);
    for (int k = 0; k < 20; ++k) {
      Eigen::Isometry3d T_world_head = hs::rest_targets().T_world_head;
      T_world_head.translation() += Eigen::Vector3d(u(rng), u(rng), u(rng));
      T_world_head.linear() = Eigen::AngleAxisd(3.0 * u(rng), Eigen::Vector3d(u(rng), 1.0, u(rng)).normalized()).toRotationMatrix();
      const Eigen::Isometry3d T_ref_tracker = config.T_world_head_ref.inverse() * T_world_head * config.T_head_tracker;
      const Eigen::Isometry3d want = config.T_world_head_ref * T_ref_tracker;
      const Eigen::Isometry3d got = head.T_world_base * T_ref_tracker;
      EXPECT_LT((got.translation() - want.translation()).norm(), 0.001);
      EXPECT_LT(angle_deg(got.linear(), want.linear()), 0.2);
    }
    // Joined hands after calibration are within 2 mm of each other.
    for (const double e : report.hands.join_residuals_m) {
      EXPECT_LT(e, 0.002);
    }
    EXPECT_EQ(c.devices.size(), 3U);
  }
}

// The virtual user learns its arm's load over about 0.3 s, as a person does: while it does, the
// hand drifts slowly onto the mark and scatters little within one window. Sampled then, the
// registration was off by most of a millimetre; waiting until the window's two halves agree keeps
// it within a few tenths.
TEST(SimCalibration, ASampleWaitsUntilTheHandStopsDrifting) {
  const auto worst_error_m = [](const ProcedureOptions& o) {
    double worst = 0.0;
    for (std::uint32_t seed : {1000U, 1001U}) {
      const hs::SimConfig config = random_mounting(seed);
      SimCalibrationSession session(config, o);
      Calibration c;
      const auto err = session.registration(c);
      EXPECT_FALSE(err.has_value()) << err->reason;
      for (int h = 0; h < 2; ++h) {
        const auto& got = c.trackers.at(h == 0 ? "left" : "right").T_world_base;
        const auto& want = config.mounts[static_cast<std::size_t>(h)].T_world_base;
        worst = std::max(worst, (got.translation() - want.translation()).norm());
      }
    }
    return worst;
  };
  const double with_drift_test = worst_error_m(ProcedureOptions{});
  ProcedureOptions scatter_only;
  scatter_only.max_still_drift_m = 1.0;  // any drift passes: only the scatter is judged
  const double without = worst_error_m(scatter_only);
  EXPECT_LT(with_drift_test, 0.0003);
  EXPECT_GT(without, 2.0 * with_drift_test);
}

// Hands that never come to rest (trackers scattering by millimetres): after the silent wait the
// person is asked to hold still three times, then the procedure gives up with advice.
TEST(SimCalibration, HandsThatNeverRestAreAskedThreeTimesThenTheProcedureFails) {
  hs::SimConfig config = random_mounting(5);
  config.tracker_noise_m = 0.002;
  std::vector<std::string> guidance;
  SimCalibrationSession session(config, quick(), [&](const std::string& s) { guidance.push_back(s); });
  Calibration c;
  RegistrationReport report;
  const auto err = session.registration(c, &report);
  ASSERT_TRUE(err.has_value());
  EXPECT_NE(err->reason.find("hands not still"), std::string::npos) << err->reason;
  EXPECT_NE(err->reason.find("hold the hand still"), std::string::npos) << err->reason;
  const auto asked = std::count_if(guidance.begin(), guidance.end(), [](const std::string& l) {
    return l.find("hold still (the tracker") != std::string::npos;
  });
  EXPECT_EQ(asked, 3);
}

TEST(SimCalibration, ScreenCornersAreFoundAfterRegistration) {
  const hs::SimConfig config = random_mounting(7);
  const ProcedureOptions o = quick();
  SimCalibrationSession session(config, o);
  Calibration c;
  EXPECT_TRUE(session.screen(c).has_value());  // needs registration first, says so
  ASSERT_FALSE(session.registration(c).has_value());
  const auto err = session.screen(c);
  ASSERT_FALSE(err.has_value()) << err->reason;
  ASSERT_TRUE(c.screen.has_value());
  EXPECT_LT((c.screen->lower_left - o.screen_corners_m[0]).norm(), 0.002);
  EXPECT_LT((c.screen->upper_right - o.screen_corners_m[2]).norm(), 0.002);
  EXPECT_NEAR(c.screen->width_m, 0.35, 0.002);
  EXPECT_NEAR(c.screen->height_m, std::hypot(0.12, 0.18), 0.002);
}

TEST(SimCalibration, GravityCompensationCutsHoldingEffortBy95Percent) {
  const hs::SimConfig config = random_mounting(9);
  ProcedureOptions o = quick();
  o.gravity_grid.nodes = {5, 5, 4};
  SimCalibrationSession session(config, o);
  Calibration c;
  session.gravity(c);
  ASSERT_EQ(c.gravity.size(), 2U);
  for (int h = 0; h < 2; ++h) {
    const ComfortReport r = session.comfort(c, h, 6);
    EXPECT_GT(r.effort.mean_without_n, 3.0);  // the arm really is heavy
    EXPECT_GT(r.effort.reduction(), 0.95) << "hand " << h << ": " << r.effort.mean_with_n << " N left";
    EXPECT_GT(r.effort.min_reduction, 0.95);
  }
}

}  // namespace
}  // namespace sb::calibration
