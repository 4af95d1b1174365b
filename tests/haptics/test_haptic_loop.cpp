// The haptic loop on the virtual clock with the simulated workstation: the fault-injection
// cases of issue 4, sample checks (each named constant), interpolation across snapshots and
// compensation.
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include <gtest/gtest.h>

#include "loop_fixture.h"

namespace sb::haptics {
namespace {

using testing::LoopFixture;
using testing::steady_push;

constexpr std::int64_t kMs = 1'000'000;

HapticLoopConfig armed() { return HapticLoopConfig{.arm_on_start = true}; }

sim::SimConfig with_fault(sim::SimDevice d, sim::FaultKind k, double start_s, double duration_s,
                          double magnitude = 0.0) {
  sim::SimConfig c;
  c.faults.push_back({d, k, static_cast<std::int64_t>(start_s * 1e9),
                      static_cast<std::int64_t>(duration_s * 1e9), magnitude});
  return c;
}

// Index of the first report at or after t_ns.
std::size_t first_at(const testing::ReportLog& log, std::int64_t t_ns) {
  for (std::size_t i = 0; i < log.reports.size(); ++i) {
    if (log.reports[i].t_ns >= t_ns) {
      return i;
    }
  }
  return log.reports.size();
}

TEST(HapticLoop, RejectsRatesOutsideOneHundredHzToFourKHz) {
  EXPECT_DOUBLE_EQ(kMinLoopRateHz, 100.0);
  EXPECT_DOUBLE_EQ(kMaxLoopRateHz, 4000.0);
  VirtualClock clock;
  sim::SimWorkstation sim(clock, {});
  EXPECT_THROW(HapticLoop(clock, sim.devices(), {.rate_hz = 5000.0}), std::invalid_argument);
  EXPECT_THROW(HapticLoop(clock, sim.devices(), {.rate_hz = 50.0}), std::invalid_argument);
  EXPECT_THROW(HapticLoop(clock, sim.devices(), {.wrist_limit_n = 81.0}), std::invalid_argument);
  EXPECT_NO_THROW(HapticLoop(clock, sim.devices(), {.rate_hz = 4000.0}));
}

TEST(HapticLoop, EngagesRampsAndDeliversTheForceThatMovesTheHand) {
  LoopFixture f({}, armed());
  // Calibration's job, taken from the ground truth here: forces are asked for in the world frame.
  const Eigen::Isometry3d T_world_base = f.sim.ground_truth().mounts[kRightHand].T_world_base;
  f.loop.set_T_world_ref(kRightHand, T_world_base);
  const Eigen::Vector3d p0 = T_world_base * f.sim.ground_truth().arms[kRightHand].wrist_base_m;
  f.publish(steady_push({20.0, 0.0, 0.0}));
  f.run_seconds(1.5);
  EXPECT_EQ(f.last().hands[kRightHand].wrist_state, GuardState::kActive);
  EXPECT_NEAR(f.right_sent_n(), 20.0, 1e-6);
  // The push moves the wrist against the user's 500 N/m impedance by about 20 / 500 m.
  const Eigen::Vector3d d =
      T_world_base * f.sim.ground_truth().arms[kRightHand].wrist_base_m - p0;
  EXPECT_GT(d.x(), 0.03);
  EXPECT_LT(d.x(), 0.05);
  EXPECT_LT(std::abs(d.z()), 0.01);
  EXPECT_EQ(f.loop.faulty_samples(), 0U);
}

class LoopStall : public ::testing::TestWithParam<int> {};

TEST_P(LoopStall, ForceFallsBelowATenthOfANewtonWithinTwoPeriodsOfTheTrip) {
  const int stall_ms = GetParam();
  LoopFixture f(with_fault(sim::SimDevice::kRightWrist, sim::FaultKind::kStall, 1.0, 0.001,
                           stall_ms * 1e-3),
                armed());
  f.publish(steady_push({30.0, 0.0, 0.0}));
  f.run_seconds(1.3);
  const auto& log = f.log.reports;
  std::size_t trip = log.size();
  for (std::size_t i = 0; i < log.size(); ++i) {
    if (log[i].overran) {
      trip = i;
      break;
    }
  }
  ASSERT_LT(trip, log.size()) << "the stall was not seen as an overrun";
  EXPECT_GE(log[trip].t_ns, 1000 * kMs + stall_ms * kMs);
  EXPECT_NEAR(log[trip - 1].hands[kRightHand].sent_ref_n.norm(), 30.0, 1e-6)
      << guard_state_name(log[trip - 1].hands[kRightHand].wrist_state) << " "
      << guard_faults_text(log[trip - 1].hands[kRightHand].faults) << " at " << log[trip].t_ns;
  // Within two periods: the tripping tick and the next.
  EXPECT_LT(log[trip + 1].hands[kRightHand].sent_ref_n.norm(), 0.1);
  for (std::size_t i = trip + 1; i < log.size(); ++i) {
    ASSERT_LT(log[i].hands[kRightHand].sent_ref_n.norm(), 0.1);
    ASSERT_LT(log[i].hands[kLeftHand].sent_ref_n.norm(), 0.1);
  }
  EXPECT_EQ(f.loop.wrist_guard(kRightHand).state(), GuardState::kTripped);
  EXPECT_NE(f.loop.wrist_guard(kRightHand).trip_faults() & kFaultLoopOverrun, 0U);
  ::testing::Test::RecordProperty("stall_ms", stall_ms);
  ::testing::Test::RecordProperty(
      "force_after_two_periods_n",
      std::to_string(log[trip + 1].hands[kRightHand].sent_ref_n.norm()));
}

INSTANTIATE_TEST_SUITE_P(Stalls, LoopStall, ::testing::Values(2, 5, 20, 100));

TEST(HapticLoop, DisconnectMidStrokeDropsForceKeepsRunningAndNeedsReArm) {
  sim::SimConfig c;
  for (auto d : {sim::SimDevice::kRightWrist, sim::SimDevice::kRightWristForce}) {
    c.faults.push_back({d, sim::FaultKind::kDisconnect, 1000 * kMs, 200 * kMs, 0.0});
  }
  LoopFixture f(c, armed());
  f.publish(steady_push({0.0, 0.0, 25.0}));
  f.run_seconds(1.5);
  const auto& log = f.log.reports;
  const std::size_t cut = first_at(f.log, 1000 * kMs);
  EXPECT_NEAR(log[cut - 1].hands[kRightHand].sent_ref_n.norm(), 25.0, 1e-6);
  EXPECT_NE(log[cut].hands[kRightHand].faults & kFaultDisconnected, 0U);
  EXPECT_LT(log[cut + 1].hands[kRightHand].sent_ref_n.norm(), 0.1);
  // The loop kept running through the disconnect and after the reconnect...
  EXPECT_EQ(log.size(), 1500U);
  EXPECT_EQ(log.back().hands[kRightHand].faults, 0U);
  // ... the right arm stays off without a re-arm, the left was never touched.
  EXPECT_EQ(f.loop.wrist_guard(kRightHand).state(), GuardState::kTripped);
  EXPECT_EQ(f.right_sent_n(), 0.0);
  EXPECT_EQ(f.loop.wrist_guard(kLeftHand).state(), GuardState::kActive);
  // Re-arm: the command is 25 N, so it waits; a scene that starts small again lets it ramp in.
  f.loop.request_arm(kRightHand);
  f.run_seconds(0.1);
  EXPECT_EQ(f.loop.wrist_guard(kRightHand).state(), GuardState::kWaitingForSmallForce);
  const std::int64_t t0 = f.clock.now_ns();
  f.publish([t0](const ForceQuery& q, ContactState&, ForceOutput& out) {
    const double s = std::clamp(static_cast<double>(q.t_ns - t0) * 1e-9 / 0.3 - 0.5, 0.0, 1.0);
    out.hands[kRightHand].wrist_n = Eigen::Vector3d(0, 0, 25.0 * s);
  });
  f.run_seconds(1.0);
  EXPECT_EQ(f.loop.wrist_guard(kRightHand).state(), GuardState::kActive);
  EXPECT_NEAR(f.right_sent_n(), 25.0, 1e-6);
}

// The end of a session, normal or by an exception: shutdown() (the loop's destructor calls it)
// disarms every guard and writes zero to every actuator. Before, the device kept the last force
// the loop had sent, 25 N here.
TEST(HapticLoop, ShutdownWritesZeroToEveryActuatorAndDisarms) {
  LoopFixture f({}, armed());
  f.publish([](const ForceQuery& q, ContactState&, ForceOutput& out) {
    const double ramp = std::min(1.0, static_cast<double>(q.t_ns) * 1e-9 / 0.3);
    out.hands[kRightHand].wrist_n = Eigen::Vector3d(0.0, 0.0, 25.0 * ramp);
    out.hands[kRightHand].fingers_n.fill(4.0 * ramp);
  });
  f.run_seconds(1.0);
  f.sim.sync();
  ASSERT_GT(f.sim.ground_truth().arms[kRightHand].actuator_force_base_n.norm(), 20.0);
  f.loop.shutdown();
  f.clock.advance_ns(kMs);
  f.sim.sync();
  EXPECT_EQ(f.sim.ground_truth().arms[kRightHand].actuator_force_base_n.norm(), 0.0);
  for (const double p : f.sim.ground_truth().arms[kRightHand].finger_pull_n) {
    EXPECT_EQ(p, 0.0);
  }
  EXPECT_EQ(f.loop.wrist_guard(kRightHand).state(), GuardState::kDisarmed);
  EXPECT_EQ(f.loop.finger_guard(kRightHand, 1).state(), GuardState::kDisarmed);
  f.run_seconds(0.1);  // and it stays at zero until re-armed
  EXPECT_EQ(f.right_sent_n(), 0.0);
}

TEST(HapticLoop, NaNAndHugeForcesFromTheSourceAreNeverSent) {
  LoopFixture f({}, armed());
  f.publish(steady_push({10.0, 0.0, 0.0}));
  f.run_seconds(1.0);
  // Huge: clamped to the rating, no trip.
  f.publish([](const ForceQuery&, ContactState&, ForceOutput& out) {
    out.hands[kRightHand].wrist_n = Eigen::Vector3d(1e12, -1e12, 0);
    out.hands[kRightHand].fingers_n.fill(1e9);
  });
  f.run_seconds(0.5);
  for (const auto& r : f.log.reports) {
    ASSERT_LE(r.hands[kRightHand].sent_ref_n.norm(), kCyberForceWristRatingN + 1e-9);
    for (double p : r.hands[kRightHand].fingers_sent_n) {
      ASSERT_LE(p, kCyberGraspFingerRatingN + 1e-9);
    }
  }
  EXPECT_NEAR(f.right_sent_n(), kCyberForceWristRatingN, 1e-9);
  EXPECT_NEAR(f.last().hands[kRightHand].fingers_sent_n[1], kCyberGraspFingerRatingN, 1e-9);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  f.publish([nan](const ForceQuery&, ContactState&, ForceOutput& out) {
    out.hands[kRightHand].wrist_n = Eigen::Vector3d(nan, 0, 0);
  });
  const std::size_t from = f.log.reports.size();
  f.run_seconds(0.2);
  for (std::size_t i = from; i < f.log.reports.size(); ++i) {
    ASSERT_TRUE(f.log.reports[i].hands[kRightHand].sent_ref_n.allFinite());
    ASSERT_LE(f.log.reports[i].hands[kRightHand].sent_ref_n.norm(), kCyberForceWristRatingN);
  }
  EXPECT_LT(f.log.reports[from + 1].hands[kRightHand].sent_ref_n.norm(), 0.1);
  EXPECT_NE(f.loop.wrist_guard(kRightHand).trip_faults() & kFaultNonFiniteCommand, 0U);
  EXPECT_TRUE(f.sim.ground_truth().arms[kRightHand].actuator_force_base_n.allFinite());
}

TEST(HapticLoop, StartWithTheHandInsideASurfaceGivesNoJolt) {
  // A stiff half-space y < 0.05 m (world) penalised at 2000 N/m; the right hand rests at y = 0,
  // 5 cm deep (100 N commanded). The user lifts it out over a second.
  struct Lift final : sim::UserPlan {
    void targets_at(std::int64_t t_ns, sim::UserTargets& out) const noexcept override {
      out = sim::rest_targets();
      const double s = std::min(1.0, static_cast<double>(t_ns) * 1e-9);
      out.hands[kRightHand].T_world_hand.translation().y() = 0.2 * s;
    }
  } lift;
  LoopFixture f({}, armed());
  f.sim.set_plan(&lift);
  f.publish([](const ForceQuery& q, ContactState&, ForceOutput& out) {
    const double depth = 0.05 - q.hands[kRightHand].T_world_tracker.translation().y();
    if (q.hands[kRightHand].tracked && depth > 0.0) {
      out.hands[kRightHand].wrist_n = Eigen::Vector3d(0, 2000.0 * depth, 0);
    }
  });
  f.run_seconds(2.0);
  const auto& log = f.log.reports;
  EXPECT_GT(log.front().hands[kRightHand].commanded_ref_n.norm(), 30.0);
  std::size_t engage = log.size();
  for (std::size_t i = 0; i < log.size(); ++i) {
    if (log[i].hands[kRightHand].wrist_state == GuardState::kRampingIn) {
      engage = i;
      break;
    }
  }
  ASSERT_LT(engage, log.size());
  double peak = 0.0;
  for (std::size_t i = 0; i < log.size(); ++i) {
    const double sent = log[i].hands[kRightHand].sent_ref_n.norm();
    peak = std::max(peak, sent);
    // Bound of the ramp: gain(t) times the (clamped) command, never above it.
    const double t_since = static_cast<double>(i >= engage ? i - engage : 0) * 1e-3;
    const double gain = i < engage ? 0.0 : std::min(1.0, t_since / kDefaultRampInS + 1e-3);
    ASSERT_LE(sent, gain * log[i].hands[kRightHand].commanded_ref_n.norm() + 1e-9) << "tick " << i;
  }
  EXPECT_LT(peak, 0.5 + 1e-9) << "the guard engaged only once the command was small";
  ::testing::Test::RecordProperty("peak_force_during_engagement_n", std::to_string(peak));
}

TEST(HapticLoop, FaultySamplesNeverReachTheScene) {
  sim::SimConfig c;
  c.faults.push_back({sim::SimDevice::kRightWrist, sim::FaultKind::kNaN, 800 * kMs, 50 * kMs, 0.0});
  c.faults.push_back({sim::SimDevice::kRightWrist, sim::FaultKind::kOutOfRange, 900 * kMs,
                      20 * kMs, 3.0});
  c.faults.push_back({sim::SimDevice::kRightGlove, sim::FaultKind::kNaN, 800 * kMs, 50 * kMs, 0.0});
  LoopFixture f(c, armed());
  int tracked_bad = 0;
  int glove_bad = 0;
  f.publish([&](const ForceQuery& q, ContactState&, ForceOutput&) {
    const auto& h = q.hands[kRightHand];
    if (h.tracked && (!h.T_world_tracker.matrix().allFinite() ||
                      h.T_ref_tracker.translation().norm() > 1.0)) {
      ++tracked_bad;
    }
    for (double a : h.angles_rad) {
      if (!std::isfinite(a)) {
        ++glove_bad;
      }
    }
  });
  f.run_seconds(1.2);
  EXPECT_EQ(tracked_bad, 0);
  EXPECT_EQ(glove_bad, 0);
  EXPECT_GT(f.loop.faulty_samples(), 50U);
  const std::size_t i = first_at(f.log, 810 * kMs);
  EXPECT_NE(f.log.reports[i].hands[kRightHand].faults & kFaultInvalidSample, 0U);
  EXPECT_FALSE(f.log.queries[i].hands[kRightHand].tracked);
}

TEST(HapticLoop, DropoutLongerThanTheSampleAgeLimitIsAMissingSample) {
  EXPECT_DOUBLE_EQ(kDefaultMaxSampleAgeS, 0.010);
  sim::SimConfig c;
  c.faults.push_back({sim::SimDevice::kRightWrist, sim::FaultKind::kDropout, 500 * kMs, 8 * kMs, 0.0});
  c.faults.push_back({sim::SimDevice::kRightWrist, sim::FaultKind::kDropout, 700 * kMs, 30 * kMs, 0.0});
  LoopFixture f(c, {});
  f.run_seconds(0.8);
  auto missing_between = [&](std::int64_t a, std::int64_t b) {
    for (const auto& r : f.log.reports) {
      if (r.t_ns >= a && r.t_ns < b && (r.hands[kRightHand].faults & kFaultMissingSample)) {
        return true;
      }
    }
    return false;
  };
  EXPECT_FALSE(missing_between(490 * kMs, 600 * kMs));  // 8 ms: within the age limit
  EXPECT_TRUE(missing_between(700 * kMs, 740 * kMs));
  EXPECT_FALSE(missing_between(700 * kMs, 709 * kMs));  // last sample at 699 ms
}

TEST(HapticLoop, FrozenSamplesAndTimestampJumpsAreInvalid) {
  EXPECT_DOUBLE_EQ(kMaxFutureSampleS, 0.001);
  sim::SimConfig c;
  c.faults.push_back({sim::SimDevice::kRightWrist, sim::FaultKind::kFrozen, 300 * kMs, 20 * kMs, 0.0});
  c.faults.push_back({sim::SimDevice::kLeftWrist, sim::FaultKind::kTimestampJump, 300 * kMs,
                      20 * kMs, 0.05});
  LoopFixture f(c, {});
  f.run_seconds(0.5);
  const auto& r = f.log.reports[first_at(f.log, 305 * kMs)];
  EXPECT_NE(r.hands[kRightHand].faults & kFaultInvalidSample, 0U);
  EXPECT_NE(r.hands[kLeftHand].faults & kFaultInvalidSample, 0U);
  // Both recover once the device behaves (the jumped clock has to be caught up first).
  EXPECT_EQ(f.last().hands[kRightHand].faults, 0U);
  EXPECT_EQ(f.last().hands[kLeftHand].faults, 0U);
}

TEST(HapticLoop, ImplausibleJumpAndWorkspaceMarginAreInvalid) {
  EXPECT_DOUBLE_EQ(kMaxPlausibleSpeedMPerS, 10.0);
  EXPECT_DOUBLE_EQ(kWorkspaceMarginM, 0.05);
  sim::SimConfig c;
  // 2 cm in one 1 ms sample is 20 m/s: a glitch.
  c.faults.push_back({sim::SimDevice::kRightWrist, sim::FaultKind::kOutOfRange, 300 * kMs,
                      5 * kMs, 0.02});
  LoopFixture f(c, {});
  f.run_seconds(0.4);
  EXPECT_NE(f.log.reports[first_at(f.log, 301 * kMs)].hands[kRightHand].faults &
                kFaultInvalidSample,
            0U);
  EXPECT_EQ(f.last().hands[kRightHand].faults, 0U);
}

// A jump that persists is not taken for the hand because enough time has passed to make it
// look plausible from the last good sample (a 0.3 m glitch passed after 30 ms): its track is
// accepted only once it has held for kReacquireS, and the true pose coming back is accepted at
// once.
TEST(HapticLoop, APersistingJumpIsAcceptedOnlyAfterItHasHeld) {
  EXPECT_DOUBLE_EQ(kReacquireS, 0.25);
  const auto invalid_ticks = [](const LoopFixture& f, std::int64_t a, std::int64_t b) {
    int n = 0;
    for (const auto& r : f.log.reports) {
      n += r.t_ns >= a && r.t_ns < b && (r.hands[kRightHand].faults & kFaultInvalidSample) ? 1 : 0;
    }
    return n;
  };
  {
    sim::SimConfig c;  // 0.3 m for 100 ms, then back
    c.faults.push_back(
        {sim::SimDevice::kRightWrist, sim::FaultKind::kOutOfRange, 300 * kMs, 100 * kMs, 0.3});
    LoopFixture f(c, {});
    f.run_seconds(0.6);
    EXPECT_EQ(invalid_ticks(f, 300 * kMs, 400 * kMs), 100);  // every one of them
    EXPECT_EQ(invalid_ticks(f, 402 * kMs, 600 * kMs), 0);
  }
  {
    sim::SimConfig c;  // 0.3 m for 1 s: the tracker's new frame, taken after kReacquireS
    c.faults.push_back(
        {sim::SimDevice::kRightWrist, sim::FaultKind::kOutOfRange, 300 * kMs, 1000 * kMs, 0.3});
    LoopFixture f(c, {});
    f.run_seconds(1.0);
    EXPECT_EQ(invalid_ticks(f, 300 * kMs, 549 * kMs), 249);
    EXPECT_EQ(invalid_ticks(f, 552 * kMs, 1000 * kMs), 0);
  }
}

// The hand's velocity is a least-squares slope over kVelocityWindowS, not the difference of two
// samples: a hand at rest with the simulated trackers' 0.05 mm of noise reads well under a
// centimetre per second (two samples 1 ms apart made 0.07 m/s of noise per axis, which turned
// the rake's cutting direction and the sander's friction from tick to tick).
TEST(HapticLoop, AHandAtRestReadsNearlyNoVelocityThroughTrackerNoise) {
  EXPECT_DOUBLE_EQ(kVelocityWindowS, 0.020);
  LoopFixture f({}, {});
  std::vector<double> speeds;
  speeds.reserve(2000);
  f.publish([&speeds](const ForceQuery& q, ContactState&, ForceOutput&) {
    if (q.hands[kRightHand].tracked) {
      speeds.push_back(q.hands[kRightHand].velocity_world_m_per_s.norm());
    }
  });
  f.run_seconds(1.5);
  ASSERT_GT(speeds.size(), 1400U);
  // After the rest pose has settled (the arm starts at it), every tick.
  const double largest = *std::max_element(speeds.begin() + 500, speeds.end());
  EXPECT_LT(largest, 0.01);
  EXPECT_GT(f.sim.config().tracker_noise_m, 0.0);
}

TEST(HapticLoop, StaleSnapshotTripsTheGuards) {
  EXPECT_DOUBLE_EQ(kDefaultMaxSnapshotAgeS, 0.100);
  LoopFixture f({}, armed());
  f.publish(steady_push({5.0, 0, 0}));
  f.run_seconds(0.8);
  ASSERT_NEAR(f.right_sent_n(), 5.0, 1e-6);
  // The simulation stops publishing.
  f.fn_ = nullptr;
  f.run_seconds(0.2);
  EXPECT_NE(f.loop.wrist_guard(kRightHand).trip_faults() & kFaultStaleSnapshot, 0U);
  EXPECT_EQ(f.right_sent_n(), 0.0);
  bool saw_stale = false;
  for (const auto& r : f.log.reports) {
    saw_stale = saw_stale || r.stale_snapshot;
  }
  EXPECT_TRUE(saw_stale);
}

TEST(HapticLoop, InterpolatesAcrossSlowGeometryUpdatesSoForceNeverSteps) {
  EXPECT_DOUBLE_EQ(kMaxInterpolationS, 0.1);
  // Geometry at 20 Hz: each snapshot's force is 2 N higher than the last.
  for (bool interpolate : {true, false}) {
    LoopFixture f({}, HapticLoopConfig{.max_snapshot_age_s = 1.0,
                                       .interpolate_snapshots = interpolate,
                                       .arm_on_start = true});
    double max_step = 0.0;
    double prev = 0.0;
    for (int k = 0; k < 20; ++k) {
      const double level = 2.0 * k;
      auto s = std::make_shared<testing::FnScene>(
          [level](const ForceQuery&, ContactState&, ForceOutput& out) {
            out.hands[kRightHand].wrist_n = Eigen::Vector3d(level, 0, 0);
          });
      s->published_ns = f.clock.now_ns();
      f.scenes.publish(std::move(s));
      f.loop.run(50);
      for (std::size_t i = f.log.reports.size() - 50; i < f.log.reports.size(); ++i) {
        const double c = f.log.reports[i].hands[kRightHand].commanded_ref_n.norm();
        if (k > 1) {
          max_step = std::max(max_step, std::abs(c - prev));
        }
        prev = c;
      }
    }
    if (interpolate) {
      // 2 N spread over the 49 ticks between the first tick on a snapshot and the next snapshot.
      EXPECT_LT(max_step, 2.0 / 49.0 + 1e-6);
    } else {
      EXPECT_NEAR(max_step, 2.0, 1e-9);
    }
  }
}

class AntiGravity final : public CompensationSource {
 public:
  explicit AntiGravity(const sim::SimWorkstation& s) : sim_(s) {}
  void add_compensation(const ForceQuery& q, ForceOutput& out) noexcept override {
    for (int h = 0; h < kHands; ++h) {
      // Uses the raw tracker position (the wrist offset is small): what calibration would fit.
      out.hands[h].wrist_n -= sim_.arm_dynamics(h).gravity_load_n(q.hands[h].T_ref_tracker.translation());
    }
  }

 private:
  const sim::SimWorkstation& sim_;
};

TEST(HapticLoop, CompensationForcesReduceTheUsersEffort) {
  LoopFixture plain({}, armed());
  plain.run_seconds(1.0);
  const double effort_plain = plain.sim.ground_truth().arms[kRightHand].user_force_base_n.norm();
  // Compensation is in the actuator's frame and starts large: the guard waits for it to be
  // small... so it is faded in by the source itself in real use; here it ramps up in time.
  struct Faded final : CompensationSource {
    AntiGravity inner;
    explicit Faded(const sim::SimWorkstation& s) : inner(s) {}
    void add_compensation(const ForceQuery& q, ForceOutput& out) noexcept override {
      ForceOutput tmp;
      inner.add_compensation(q, tmp);
      const double a = std::min(1.0, static_cast<double>(q.t_ns) * 1e-9 / 0.5);
      for (int h = 0; h < kHands; ++h) {
        out.hands[h].wrist_n += tmp.hands[h].wrist_n * a;
      }
    }
  };
  LoopFixture comp({}, armed());
  Faded faded(comp.sim);
  comp.loop.set_compensation(&faded);
  comp.run_seconds(1.0);
  const double effort_comp = comp.sim.ground_truth().arms[kRightHand].user_force_base_n.norm();
  EXPECT_GT(effort_plain, 5.0);
  EXPECT_LT(effort_comp, 0.2 * effort_plain);
}

TEST(HapticLoop, RunsAtFourKilohertzOnTheVirtualClock) {
  LoopFixture f({}, HapticLoopConfig{.rate_hz = 4000.0, .arm_on_start = true});
  f.publish(steady_push({3.0, 0, 0}));
  f.loop.run(4000);
  EXPECT_EQ(f.log.reports.size(), 4000U);
  EXPECT_EQ(f.clock.now_ns(), 1'000'000'000);
  EXPECT_EQ(f.loop.summary().missed_deadlines, 0U);
}

}  // namespace
}  // namespace sb::haptics

#include "haptics/render/proxy.h"

namespace sb::haptics {
namespace {

// A closed box as plain arrays (counter-clockwise seen from outside).
struct BoxMesh {
  std::vector<double> v;
  std::vector<std::uint32_t> t;
  BoxMesh(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
    for (int i = 0; i < 8; ++i) {
      v.insert(v.end(), {(i & 1) ? hi.x() : lo.x(), (i & 2) ? hi.y() : lo.y(), (i & 4) ? hi.z() : lo.z()});
    }
    t = {0, 2, 1, 1, 2, 3, 4, 5, 6, 5, 7, 6, 0, 1, 4, 1, 5, 4,
         2, 6, 3, 3, 6, 7, 0, 4, 2, 2, 4, 6, 1, 3, 5, 3, 7, 5};
  }
};

TEST(HapticLoop, StartInsideAClosedMeshTheProxyFollowsOutWithoutAJoltThenResists) {
  // The right hand rests inside a box; it rises out through the top, then presses back in.
  struct Plan final : sim::UserPlan {
    void targets_at(std::int64_t t_ns, sim::UserTargets& out) const noexcept override {
      out = sim::rest_targets();
      const double t = static_cast<double>(t_ns) * 1e-9;
      const double y = t < 1.0 ? 0.25 * t : (t < 1.5 ? 0.25 : 0.25 - 0.3 * std::min(1.0, (t - 1.5) / 0.5));
      out.hands[kRightHand].T_world_hand.translation().y() = y;
    }
  } plan;
  LoopFixture f({}, armed());
  f.sim.set_plan(&plan);
  const Eigen::Vector3d p0 = f.sim.ground_truth().mounts[kRightHand].T_world_base *
                             f.sim.ground_truth().arms[kRightHand].wrist_base_m;
  const BoxMesh box(p0 - Eigen::Vector3d(0.1, 0.1, 0.1), p0 + Eigen::Vector3d(0.1, 0.12, 0.1));
  const render::TriangleBvh bvh(box.v, box.t);
  int proxy_inside = 0;
  f.publish([&](const ForceQuery& q, ContactState& s, ForceOutput& out) {
    const render::MeshProxy proxy(bvh);
    const render::VirtualCoupling coupling{.stiffness_n_per_m = 800.0, .damping_n_s_per_m = 0.0};
    if (!q.hands[kRightHand].tracked) {
      return;
    }
    const Eigen::Vector3d p = q.hands[kRightHand].T_world_tracker.translation();
    proxy.update(s.proxies[kRightHand], p);
    if (!s.proxies[kRightHand].started_inside && bvh.inside(s.proxies[kRightHand].position_m)) {
      ++proxy_inside;
    }
    out.hands[kRightHand].wrist_n = coupling.force_n(s.proxies[kRightHand].position_m, p, {}, {});
  });
  f.run_seconds(2.5);
  const auto& log = f.log.reports;
  ASSERT_TRUE(bvh.inside(f.log.queries.front().hands[kRightHand].T_world_tracker.translation()));
  double peak_first_second = 0.0;
  double peak_press = 0.0;
  for (std::size_t i = 0; i < log.size(); ++i) {
    const double sent = log[i].hands[kRightHand].sent_ref_n.norm();
    (i < 1000 ? peak_first_second : peak_press) = std::max(i < 1000 ? peak_first_second : peak_press, sent);
  }
  EXPECT_LT(peak_first_second, 1e-9) << "the hand left the box without feeling it";
  EXPECT_GT(peak_press, 10.0) << "pressing back in is resisted";
  EXPECT_LE(peak_press, kCyberForceWristRatingN);
  EXPECT_EQ(proxy_inside, 0);
  EXPECT_EQ(f.loop.wrist_guard(kRightHand).state(), GuardState::kActive);
}

}  // namespace
}  // namespace sb::haptics
