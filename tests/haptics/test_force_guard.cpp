// The force guard: each named limit, the state machine and the fault ramp.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "haptics/devices/capabilities.h"
#include "haptics/force_guard.h"

namespace sb::haptics {
namespace {

constexpr double kDt = 0.001;
using V = WristForceGuard::Vec;

WristForceGuard armed_wrist_guard(double limit_n = 0.0) {
  WristForceGuard g(ForceGuardLimits{.rating_n = kCyberForceWristRatingN, .limit_n = limit_n});
  g.request_arm();
  g.update(V::Zero(), kFaultNone, kDt);  // engages (command small)
  for (int i = 0; i < 400; ++i) {
    g.update(V::Zero(), kFaultNone, kDt);
  }
  return g;
}

// Drives the guard toward a constant command long enough to reach steady state.
V settle(WristForceGuard& g, const V& cmd, int ticks = 200) {
  V out = V::Zero();
  for (int i = 0; i < ticks; ++i) {
    out = g.update(cmd, kFaultNone, kDt);
  }
  return out;
}

TEST(ForceGuard, RatingsOfTheKnownDevices) {
  EXPECT_DOUBLE_EQ(kCyberForceWristRatingN, 80.0);
  EXPECT_DOUBLE_EQ(kCyberGraspFingerRatingN, 10.0);
  EXPECT_DOUBLE_EQ(kHapticMasterRatingN, 250.0);
}

TEST(ForceGuard, RejectsALimitAboveTheRatingAndBadParameters) {
  EXPECT_THROW(WristForceGuard(ForceGuardLimits{.rating_n = 80.0, .limit_n = 81.0}),
               std::invalid_argument);
  EXPECT_THROW(WristForceGuard(ForceGuardLimits{.rating_n = 0.0}), std::invalid_argument);
  EXPECT_THROW(WristForceGuard(ForceGuardLimits{.rating_n = 80.0, .slew_rate_n_per_s = 0.0}),
               std::invalid_argument);
  EXPECT_THROW(WristForceGuard(ForceGuardLimits{.rating_n = 80.0, .fault_ramp_periods = 0}),
               std::invalid_argument);
}

// No device, configuration or recording can give a guard a rating above the strongest device
// supported (a replayed recording claiming 1000 N used to let 250 N through an 80 N wrist's
// guard): HapticMaster 250 N for a wrist or arm, CyberGrasp 10 N per finger.
TEST(ForceGuard, ARatingAboveTheHardCapIsRefused) {
  EXPECT_NO_THROW(WristForceGuard(ForceGuardLimits{.rating_n = kMaxForceRatingN}));
  EXPECT_THROW(WristForceGuard(ForceGuardLimits{.rating_n = 1000.0}), std::invalid_argument);
  EXPECT_THROW(FingerForceGuard(ForceGuardLimits{.rating_n = 11.0, .pull_only = true}),
               std::invalid_argument);
  EXPECT_DOUBLE_EQ(kMaxForceRatingN, 250.0);
  EXPECT_DOUBLE_EQ(kMaxFingerRatingN, 10.0);
}

// A command so large that its norm overflows is clamped to the limit along its direction (it
// used to come out as zero force, with no fault: safe, but not what the limit says).
TEST(ForceGuard, AHugeFiniteCommandIsClampedNotZeroed) {
  auto g = armed_wrist_guard();
  const V out = settle(g, V(1e300, -1e300, 0.0));
  EXPECT_NEAR(out.norm(), kCyberForceWristRatingN, 1e-9);
  EXPECT_NEAR(out.x(), -out.y(), 1e-9);
  EXPECT_GT(out.x(), 0.0);
}

TEST(ForceGuard, ClampsToTheDeviceRating) {
  auto g = armed_wrist_guard();
  ASSERT_EQ(g.state(), GuardState::kActive);
  const V out = settle(g, V(1e6, 0.0, 0.0));
  EXPECT_NEAR(out.norm(), kCyberForceWristRatingN, 1e-9);
  EXPECT_GT(out.x(), 0.0);
}

TEST(ForceGuard, ClampsToAConfiguredLowerLimit) {
  auto g = armed_wrist_guard(20.0);
  const V out = settle(g, V(0.0, -300.0, 300.0));
  EXPECT_NEAR(out.norm(), 20.0, 1e-9);
  EXPECT_NEAR(out.y(), -out.z(), 1e-9);  // direction kept
}

TEST(ForceGuard, FingerGuardPullsOnlyAndClampsToTheCyberGraspRating) {
  FingerForceGuard g(ForceGuardLimits{.rating_n = kCyberGraspFingerRatingN, .pull_only = true});
  g.request_arm();
  for (int i = 0; i < 400; ++i) {
    g.update(FingerForceGuard::Vec(0.0), kFaultNone, kDt);
  }
  FingerForceGuard::Vec out(0.0);
  for (int i = 0; i < 100; ++i) {
    out = g.update(FingerForceGuard::Vec(50.0), kFaultNone, kDt);
  }
  EXPECT_DOUBLE_EQ(out(0), kCyberGraspFingerRatingN);
  for (int i = 0; i < 100; ++i) {
    out = g.update(FingerForceGuard::Vec(-5.0), kFaultNone, kDt);
  }
  EXPECT_DOUBLE_EQ(out(0), 0.0);
}

TEST(ForceGuard, SlewRateLimitsEachStep) {
  EXPECT_DOUBLE_EQ(kDefaultSlewRateNPerS, 4000.0);
  auto g = armed_wrist_guard();
  V prev = g.output();
  double max_step = 0.0;
  for (int i = 0; i < 100; ++i) {
    const V out = g.update(V(70.0, 0.0, 0.0), kFaultNone, kDt);
    max_step = std::max(max_step, (out - prev).norm());
    prev = out;
  }
  EXPECT_NEAR(max_step, kDefaultSlewRateNPerS * kDt, 1e-9);
  EXPECT_NEAR(prev.x(), 70.0, 1e-9);
}

TEST(ForceGuard, StaysAtZeroUntilArmedThenEngagesOnlyOnASmallCommand) {
  EXPECT_DOUBLE_EQ(kEngageThresholdN, 0.5);
  WristForceGuard g(ForceGuardLimits{.rating_n = 80.0});
  for (int i = 0; i < 10; ++i) {
    EXPECT_EQ(g.update(V(0.1, 0, 0), kFaultNone, kDt).norm(), 0.0);
  }
  EXPECT_EQ(g.state(), GuardState::kDisarmed);
  g.request_arm();
  for (int i = 0; i < 100; ++i) {  // command too large: it waits, output zero
    EXPECT_EQ(g.update(V(5.0, 0, 0), kFaultNone, kDt).norm(), 0.0);
  }
  EXPECT_EQ(g.state(), GuardState::kWaitingForSmallForce);
  g.update(V(kEngageThresholdN * 1.01, 0, 0), kFaultNone, kDt);
  EXPECT_EQ(g.state(), GuardState::kWaitingForSmallForce);
  g.update(V(kEngageThresholdN * 0.99, 0, 0), kFaultNone, kDt);
  EXPECT_EQ(g.state(), GuardState::kRampingIn);
}

TEST(ForceGuard, SteadySupportDoesNotHoldBackEngagementAndRampsIn) {
  // Gravity compensation commands ~15 N from the first tick; a contact force on top of it must
  // still be small before the guard engages, and then everything ramps in.
  WristForceGuard g(ForceGuardLimits{.rating_n = 80.0});
  g.request_arm();
  const V support(0.0, 15.0, 0.0);
  const V contact(0.0, 0.0, 5.0);
  for (int i = 0; i < 50; ++i) {
    EXPECT_EQ(g.update(support + contact, kFaultNone, 0.001, support), V::Zero());
  }
  EXPECT_EQ(g.state(), GuardState::kWaitingForSmallForce);
  // Without telling the guard about the support, it would wait forever.
  WristForceGuard blind(ForceGuardLimits{.rating_n = 80.0});
  blind.request_arm();
  for (int i = 0; i < 50; ++i) {
    blind.update(support, kFaultNone, 0.001);
  }
  EXPECT_EQ(blind.state(), GuardState::kWaitingForSmallForce);
  // Contact gone: it engages and the support ramps in without a step.
  V prev = V::Zero();
  double worst_step = 0.0;
  for (int i = 0; i < 400; ++i) {
    const V out = g.update(support, kFaultNone, 0.001, support);
    worst_step = std::max(worst_step, (out - prev).norm());
    prev = out;
  }
  EXPECT_EQ(g.state(), GuardState::kActive);
  EXPECT_NEAR(prev.y(), 15.0, 1e-9);
  EXPECT_LE(worst_step, 15.0 * 0.001 / kDefaultRampInS + 1e-9);
}

TEST(ForceGuard, RampsInLinearlyOverTheRampDuration) {
  EXPECT_DOUBLE_EQ(kDefaultRampInS, 0.25);
  WristForceGuard g(ForceGuardLimits{.rating_n = 80.0});
  g.request_arm();
  g.update(V::Zero(), kFaultNone, kDt);
  const int ramp_ticks = static_cast<int>(std::lround(kDefaultRampInS / kDt));
  for (int i = 1; i <= ramp_ticks + 5; ++i) {
    const V out = g.update(V(0.0, 2.0, 0.0), kFaultNone, kDt);
    const double bound = std::min(1.0, i * kDt / kDefaultRampInS) * 2.0;
    EXPECT_LE(out.norm(), bound + 1e-9) << "tick " << i;
  }
  EXPECT_EQ(g.state(), GuardState::kActive);
  EXPECT_NEAR(g.output().y(), 2.0, 1e-9);
}

TEST(ForceGuard, FaultRampsToZeroWithinTwoPeriodsAndStaysTripped) {
  EXPECT_EQ(kFaultRampPeriods, 2);
  auto g = armed_wrist_guard();
  settle(g, V(60.0, 0, 0), 100);
  ASSERT_NEAR(g.output().x(), 60.0, 1e-9);
  const V first = g.update(V(60.0, 0, 0), kFaultLoopOverrun, kDt);
  EXPECT_LT(first.norm(), 60.0);
  const V second = g.update(V(60.0, 0, 0), kFaultNone, kDt);
  EXPECT_LT(second.norm(), 0.1);
  EXPECT_EQ(g.state(), GuardState::kTripped);
  EXPECT_EQ(g.trip_faults(), static_cast<std::uint32_t>(kFaultLoopOverrun));
  for (int i = 0; i < 50; ++i) {  // fault gone: still zero, no automatic re-arm
    EXPECT_EQ(g.update(V(1.0, 0, 0), kFaultNone, kDt).norm(), 0.0);
  }
}

TEST(ForceGuard, ReArmsOnlyOnRequestWithARamp) {
  auto g = armed_wrist_guard();
  settle(g, V(10.0, 0, 0));
  g.update(V(10.0, 0, 0), kFaultDisconnected, kDt);
  g.update(V(10.0, 0, 0), kFaultNone, kDt);
  ASSERT_EQ(g.state(), GuardState::kTripped);
  g.request_arm();
  g.update(V(0.2, 0, 0), kFaultNone, kDt);
  ASSERT_EQ(g.state(), GuardState::kRampingIn);
  const V out = g.update(V(10.0, 0, 0), kFaultNone, kDt);
  EXPECT_LE(out.norm(), 10.0 * kDt / kDefaultRampInS * 2.0 + 1e-9);
}

TEST(ForceGuard, NonFiniteCommandIsNeverSentAndTrips) {
  auto g = armed_wrist_guard();
  settle(g, V(5.0, 0, 0));
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const V out = g.update(V(nan, 1.0, 0), kFaultNone, kDt);
  EXPECT_TRUE(out.allFinite());
  EXPECT_LE(out.norm(), 5.0);
  g.update(V(std::numeric_limits<double>::infinity(), 0, 0), kFaultNone, kDt);
  EXPECT_TRUE(g.output().allFinite());
  EXPECT_EQ(g.output().norm(), 0.0);
  EXPECT_NE(g.trip_faults() & kFaultNonFiniteCommand, 0U);
}

// Faults that are there when the guard is armed (no sample yet) only delay its engagement; a
// fault after a fault-free tick trips it as it would an engaged guard, and it stays off until
// armed again, however small the command is once the device is back. (It went on waiting and
// engaged by itself after a disconnect, on the one zero command of the reconnecting tick.)
TEST(ForceGuard, AFaultWhileWaitingTripsItOnceTheDevicesWereUp) {
  WristForceGuard g(ForceGuardLimits{.rating_n = 80.0});
  g.request_arm();
  g.update(V::Zero(), kFaultMissingSample, kDt);  // starting: no sample yet
  EXPECT_EQ(g.state(), GuardState::kWaitingForSmallForce);
  EXPECT_EQ(g.trip_faults(), 0U);
  g.update(V(20.0, 0, 0), kFaultNone, kDt);  // up, in contact: waits for a small command
  ASSERT_EQ(g.state(), GuardState::kWaitingForSmallForce);
  g.update(V(20.0, 0, 0), kFaultDisconnected, kDt);
  EXPECT_EQ(g.state(), GuardState::kTripped);
  EXPECT_EQ(g.trip_faults(), static_cast<std::uint32_t>(kFaultDisconnected));
  for (int i = 0; i < 100; ++i) {  // back, and the command small: still off
    EXPECT_EQ(g.update(V::Zero(), kFaultNone, kDt).norm(), 0.0);
  }
  EXPECT_EQ(g.state(), GuardState::kTripped);
  g.request_arm();
  g.update(V::Zero(), kFaultNone, kDt);
  EXPECT_EQ(g.state(), GuardState::kRampingIn);
}

TEST(ForceGuard, FaultTextNamesEveryBit) {
  EXPECT_EQ(guard_faults_text(kFaultNone), "none");
  EXPECT_EQ(guard_faults_text(kFaultLoopOverrun | kFaultDisconnected), "loop_overrun|disconnected");
}

}  // namespace
}  // namespace sb::haptics
