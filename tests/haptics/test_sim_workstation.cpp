// The simulated workstation: linkage gravity load, the virtual user's impedance, fingers
// against the pull actuators, glove postures with noise, hidden mounting offsets, determinism.
#include <gtest/gtest.h>

#include <cmath>

#include "haptics/sim/sim_workstation.h"

namespace sb::haptics::sim {
namespace {

constexpr std::int64_t kMs = 1'000'000;

TEST(ArmDynamics, MasslessLinksCarryOnlyTheWristWeight) {
  ArmDynamics arm(ArmParameters{.upper_link_mass_kg = 0.0, .fore_link_mass_kg = 0.0});
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(0.0, -0.3, 0.35), Eigen::Vector3d(0.2, 0.1, 0.3),
                                  Eigen::Vector3d(-0.1, -0.2, 0.5)}) {
    const Eigen::Vector3d f = arm.gravity_load_n(p);
    EXPECT_NEAR(f.x(), 0.0, 1e-9);
    EXPECT_NEAR(f.z(), 0.0, 1e-9);
    EXPECT_NEAR(f.y(), -kDefaultWristMassKg * kGravityMPerS2, 1e-9);
  }
}

TEST(ArmDynamics, GravityLoadDependsOnTheConfigurationAsALinkagesDoes) {
  ArmDynamics arm;
  const Eigen::Vector3d near_body = arm.gravity_load_n({0.0, -0.35, 0.25});
  const Eigen::Vector3d stretched = arm.gravity_load_n({0.0, -0.1, 0.6});
  // Heavier than the wrist alone, and different between configurations.
  EXPECT_LT(near_body.y(), -kDefaultWristMassKg * kGravityMPerS2);
  EXPECT_GT((near_body - stretched).norm(), 1.0);
  // The load is minus the gradient of the potential energy: check by finite differences of
  // the work done moving the wrist.
  const Eigen::Vector3d p(0.05, -0.25, 0.4);
  const auto potential = [&](const Eigen::Vector3d& x) {
    const ArmJoints q = arm.inverse_kinematics(x);
    const auto& a = arm.parameters();
    const double l1 = a.upper_link_m;
    const double l2 = a.fore_link_m;
    const double y1 = l1 * std::sin(q.shoulder_rad);
    const double y2 = y1 + l2 * std::sin(q.shoulder_rad + q.elbow_rad);
    return kGravityMPerS2 * (a.upper_link_mass_kg * y1 * 0.5 +
                             a.fore_link_mass_kg * 0.5 * (y1 + y2) + a.wrist_mass_kg * y2);
  };
  const Eigen::Vector3d f = arm.gravity_load_n(p);
  for (int i = 0; i < 3; ++i) {
    Eigen::Vector3d d = Eigen::Vector3d::Zero();
    d[i] = 1e-6;
    const double grad = (potential(p + d) - potential(p - d)) / 2e-6;
    EXPECT_NEAR(f[i], -grad, 1e-4) << "axis " << i;
  }
  // Kinematics round trip.
  EXPECT_LT((arm.forward_kinematics(arm.inverse_kinematics(p)) - p).norm(), 1e-12);
}

TEST(SimWorkstation, TrackersReportRawPosesThroughTheHiddenMounts) {
  VirtualClock clock;
  SimConfig c;
  c.tracker_noise_m = 0.0;
  c.tracker_noise_rad = 0.0;
  SimWorkstation sim(clock, c);
  auto dev = sim.devices();
  clock.advance_ns(100 * kMs);
  TrackerSample s;
  ASSERT_TRUE(dev.hands[kRightHand].wrist->read(s));
  const auto& truth = sim.ground_truth();
  Eigen::Isometry3d T_base_wrist = Eigen::Isometry3d::Identity();
  T_base_wrist.linear() = truth.arms[kRightHand].orientation_base.toRotationMatrix();
  T_base_wrist.translation() = truth.arms[kRightHand].wrist_base_m;
  const Eigen::Isometry3d expected = T_base_wrist * truth.mounts[kRightHand].T_wrist_tracker;
  EXPECT_LT((s.T_ref_tracker.matrix() - expected.matrix()).norm(), 1e-9);
  // The raw pose is not the world pose: calibration has an offset to find.
  const Eigen::Vector3d world = truth.mounts[kRightHand].T_world_base * T_base_wrist.translation();
  EXPECT_GT((s.T_ref_tracker.translation() - world).norm(), 0.1);
  EXPECT_EQ(s.t_ns, 100 * kMs);
  // Head tracker.
  ASSERT_TRUE(dev.head->read(s));
  const Eigen::Isometry3d head =
      truth.T_world_head_ref.inverse() * truth.T_world_head * truth.T_head_tracker;
  EXPECT_LT((s.T_ref_tracker.matrix() - head.matrix()).norm(), 1e-9);
}

TEST(SimWorkstation, MountsAreConfigurable) {
  VirtualClock clock;
  SimConfig c;
  c.tracker_noise_m = 0.0;
  c.tracker_noise_rad = 0.0;
  c.mounts[kLeftHand].T_wrist_tracker = Eigen::Isometry3d::Identity();
  c.mounts[kLeftHand].T_wrist_tracker.translation() = Eigen::Vector3d(0.0, 0.1, 0.0);
  SimWorkstation sim(clock, c);
  clock.advance_ns(5 * kMs);
  TrackerSample s;
  ASSERT_TRUE(sim.devices().hands[kLeftHand].wrist->read(s));
  const auto& a = sim.ground_truth().arms[kLeftHand];
  EXPECT_LT((s.T_ref_tracker.translation() - (a.wrist_base_m + a.orientation_base * Eigen::Vector3d(0, 0.1, 0))).norm(), 1e-9);
}

// The virtual user that carries its arm (load adaptation, 0.3 s) and places its tracker.
SimConfig carrying_user() {
  SimConfig c;
  c.user.load_adaptation_time_constant_s = 0.3;
  c.user.places_tracker = true;
  return c;
}

// Where the wrist goes for the rest target (base frame).
Eigen::Vector3d rest_target_base(const SimWorkstation& sim, int hand) {
  const ArmMount& m = sim.config().mounts[hand];
  const Eigen::Isometry3d T_base_target = m.T_world_base.inverse() * rest_targets().hands[hand].T_world_hand;
  return (sim.config().user.places_tracker ? Eigen::Isometry3d(T_base_target * m.T_wrist_tracker.inverse())
                                           : T_base_target)
      .translation();
}

// Runs the simulation for `seconds` in 1 ms steps; each step the wrist actuator pushes with
// push(truth) (a stand-in for the haptic loop).
template <class Push>
void run_pushing(VirtualClock& clock, SimWorkstation& sim, int hand, double seconds, Push push) {
  auto dev = sim.devices();
  for (int i = 0; i < static_cast<int>(seconds * 1000.0); ++i) {
    sim.sync();
    ASSERT_TRUE(dev.hands[hand].wrist_force->write(push(sim.ground_truth().arms[hand]), clock.now_ns()));
    clock.advance_ns(kMs);
  }
  sim.sync();
}

TEST(SimWorkstation, WithoutLoadAdaptationTheArmSagsUnderItsGravityLoadAgainstTheUser) {
  VirtualClock clock;
  SimConfig c;
  c.user.load_adaptation_time_constant_s = 0.0;  // the pure impedance spring
  SimWorkstation sim(clock, c);
  const Eigen::Vector3d target = rest_target_base(sim, kRightHand);
  clock.advance_ns(2000 * kMs);
  sim.sync();
  const auto& a = sim.ground_truth().arms[kRightHand];
  // Equilibrium: user force balances gravity, the hand sits below its target.
  EXPECT_NEAR((a.user_force_base_n + a.gravity_load_base_n).norm(), 0.0, 0.05);
  EXPECT_LT(a.wrist_base_m.y(), target.y() - 0.01);
  EXPECT_EQ(a.carried_weight_fraction, 0.0);
}

TEST(SimWorkstation, TheUserCarriesItsArmAndHoldsTheHandAtItsTargetWithoutCompensation) {
  VirtualClock clock;
  SimWorkstation sim(clock, carrying_user());
  for (int h = 0; h < kHands; ++h) {
    // A hand that starts sagging (as after a relaxed arm) learns to carry the weight again.
    clock.advance_ns(3000 * kMs);
    sim.sync();
    const auto& a = sim.ground_truth().arms[h];
    EXPECT_LT((a.wrist_base_m - rest_target_base(sim, h)).norm(), 0.001) << hand_name(h);
    EXPECT_NEAR(a.carried_weight_fraction, 1.0, 0.02);
    EXPECT_NEAR((a.user_force_base_n + a.gravity_load_base_n).norm(), 0.0, 0.3);
  }
}

TEST(SimWorkstation, WithGravityCompensationTheUserLearnsToCarryNothingAndStillHoldsItsTarget) {
  VirtualClock clock;
  SimWorkstation sim(clock, carrying_user());
  const ArmDynamics& dyn = sim.arm_dynamics(kLeftHand);
  // Compensation ramped in over 0.3 s, as the guard ramps a force in.
  int step = 0;
  run_pushing(clock, sim, kLeftHand, 3.0, [&](const ArmTruth& a) {
    return Eigen::Vector3d(-std::min(1.0, ++step / 300.0) * dyn.gravity_load_n(a.wrist_base_m));
  });
  const auto& a = sim.ground_truth().arms[kLeftHand];
  EXPECT_LT((a.wrist_base_m - rest_target_base(sim, kLeftHand)).norm(), 0.001);
  EXPECT_LT(a.carried_weight_fraction, 0.02);
  EXPECT_LT(a.user_force_base_n.norm(), 0.3);  // the compensation carries the arm
}

TEST(SimWorkstation, TheUserLearnsOnlyItsArmsWeightNotAContactForce) {
  // A contact pushing the hand up (a surface pressed from above) and one pushing it sideways
  // still hold the hand off its target after seconds: with compensation fully, without it
  // less the weight the user stops carrying (at most all of it).
  const double contact_n = 25.0;
  for (const bool compensated : {true, false}) {
    for (const Eigen::Vector3d dir : {Eigen::Vector3d::UnitY(), Eigen::Vector3d::UnitZ()}) {
      VirtualClock clock;
      SimWorkstation sim(clock, carrying_user());
      const ArmDynamics& dyn = sim.arm_dynamics(kRightHand);
      run_pushing(clock, sim, kRightHand, 4.0, [&](const ArmTruth& a) {
        const Eigen::Vector3d comp = compensated ? Eigen::Vector3d(-dyn.gravity_load_n(a.wrist_base_m)) : Eigen::Vector3d::Zero();
        return Eigen::Vector3d(comp + contact_n * dir);
      });
      const auto& a = sim.ground_truth().arms[kRightHand];
      const double moved = (a.wrist_base_m - rest_target_base(sim, kRightHand)).dot(dir);
      const double k = sim.config().user.stiffness_n_per_m;
      const double weight_n = a.gravity_load_base_n.norm();
      const double least = compensated || dir.y() == 0.0 ? contact_n : contact_n - weight_n;
      EXPECT_GT(moved, 0.95 * least / k) << "compensated " << compensated << " dir " << dir.transpose();
      if (compensated) {
        EXPECT_LT(a.carried_weight_fraction, 0.02);
      }
      // At rest: user, gravity and actuator balance.
      EXPECT_NEAR((a.user_force_base_n + a.gravity_load_base_n + a.actuator_force_base_n).norm(), 0.0, 0.3);
    }
  }
}

TEST(SimWorkstation, ARelaxedArmCarriesNothing) {
  struct Limp final : UserPlan {
    void targets_at(std::int64_t, UserTargets& out) const noexcept override {
      out = rest_targets();
      for (auto& h : out.hands) h.relaxed = true;
    }
  } limp;
  VirtualClock clock;
  SimWorkstation sim(clock, carrying_user());
  sim.set_plan(&limp);
  clock.advance_ns(200 * kMs);
  sim.sync();
  const auto& a = sim.ground_truth().arms[kLeftHand];
  // Falling: the user's force is only its damping, against the fall.
  EXPECT_LT(a.velocity_base_m_per_s.y(), -0.05);
  EXPECT_NEAR(a.user_force_base_n.y(), -sim.config().user.damping_n_s_per_m * a.velocity_base_m_per_s.y(), 0.01);
  EXPECT_EQ(a.carried_weight_fraction, 1.0);  // what it learned stays for when it takes the arm again
}

TEST(SimWorkstation, ActuatorForceMovesTheHandAndTheUserResists) {
  VirtualClock clock;
  SimWorkstation sim(clock, {});
  auto dev = sim.devices();
  clock.advance_ns(1000 * kMs);
  sim.sync();
  const Eigen::Vector3d p0 = sim.ground_truth().arms[kLeftHand].wrist_base_m;
  ASSERT_TRUE(dev.hands[kLeftHand].wrist_force->write(Eigen::Vector3d(0, 0, 25.0), clock.now_ns()));
  clock.advance_ns(1000 * kMs);
  sim.sync();
  const auto& a = sim.ground_truth().arms[kLeftHand];
  EXPECT_NEAR(a.wrist_base_m.z() - p0.z(), 25.0 / sim.config().user.stiffness_n_per_m, 0.01);
  EXPECT_LT(a.user_force_base_n.z(), -23.0);
  // At rest: user, gravity and actuator balance.
  EXPECT_NEAR((a.user_force_base_n + a.gravity_load_base_n + a.actuator_force_base_n).norm(), 0.0, 0.05);
  // Non-finite forces are refused by the driver too.
  EXPECT_FALSE(dev.hands[kLeftHand].wrist_force->write(Eigen::Vector3d(NAN, 0, 0), clock.now_ns()));
}

struct Posture final : UserPlan {
  GloveAngles angles{};
  void targets_at(std::int64_t, UserTargets& out) const noexcept override {
    out = rest_targets();
    out.hands[kRightHand].angles_rad = angles;
  }
};

TEST(SimWorkstation, GloveFollowsNamedPosturesWithNoiseAndRawCounts) {
  VirtualClock clock;
  SimWorkstation sim(clock, {});
  Posture plan;
  PostureShape fist;
  ASSERT_TRUE(named_posture("fist", fist));
  plan.angles = posture_angles(fist);
  sim.set_plan(&plan);
  clock.advance_ns(500 * kMs);
  GloveSample s;
  ASSERT_TRUE(sim.devices().hands[kRightHand].glove->read(s));
  double err = 0.0;
  for (int j = 0; j < kGloveAngles; ++j) {
    err = std::max(err, std::abs(s.angles_rad[j] - plan.angles[j]));
    EXPECT_EQ(s.raw[j], std::round(s.raw[j]));
    EXPECT_NEAR(s.angles_rad[j], (s.raw[j] - 40.0) / 80.0, 1e-12);
  }
  EXPECT_LT(err, 0.06);
  EXPECT_GT(s.angles_rad[kIndexPip], 1.4);
  // Two successive samples differ (noise), the posture stays.
  GloveSample s2;
  clock.advance_ns(10 * kMs);
  ASSERT_TRUE(sim.devices().hands[kRightHand].glove->read(s2));
  EXPECT_GT(s2.sequence, s.sequence);
  EXPECT_NE(s2.raw, s.raw);
}

TEST(SimWorkstation, FingerPullStraightensTheFinger) {
  VirtualClock clock;
  SimWorkstation sim(clock, {});
  Posture plan;
  PostureShape fist;
  named_posture("fist", fist);
  plan.angles = posture_angles(fist);
  sim.set_plan(&plan);
  clock.advance_ns(500 * kMs);
  sim.sync();
  const double curled = sim.ground_truth().arms[kRightHand].angles_rad[kIndexPip];
  FingerForces pull{};
  pull[1] = 7.5;  // half the user's finger stiffness
  ASSERT_TRUE(sim.devices().hands[kRightHand].finger_force->write(pull, clock.now_ns()));
  clock.advance_ns(500 * kMs);
  sim.sync();
  const auto& a = sim.ground_truth().arms[kRightHand];
  EXPECT_NEAR(a.angles_rad[kIndexPip], curled - 0.5 * flexion_range_rad(kIndexPip), 0.01);
  EXPECT_NEAR(a.angles_rad[kMiddlePip], curled, 0.01);  // the others stay
}

TEST(SimWorkstation, SameSeedSameSamplesDifferentSeedDifferentNoise) {
  auto run = [](std::uint64_t seed) {
    VirtualClock clock;
    SimConfig c;
    c.seed = seed;
    SimWorkstation sim(clock, c);
    std::vector<double> xs;
    for (int i = 0; i < 200; ++i) {
      clock.advance_ns(kMs);
      TrackerSample s;
      GloveSample g;
      sim.devices().hands[kLeftHand].wrist->read(s);
      sim.devices().hands[kLeftHand].glove->read(g);
      xs.push_back(s.T_ref_tracker.translation().x());
      xs.push_back(g.raw[5]);
    }
    return xs;
  };
  EXPECT_EQ(run(7), run(7));
  EXPECT_NE(run(7), run(8));
}

TEST(SimWorkstation, DisconnectAndReconnect) {
  VirtualClock clock;
  SimConfig c;
  c.faults.push_back({SimDevice::kRightGlove, FaultKind::kDisconnect, 100 * kMs, 50 * kMs, 0.0});
  SimWorkstation sim(clock, c);
  Glove* g = sim.devices().hands[kRightHand].glove;
  GloveSample s;
  clock.advance_ns(99 * kMs);
  EXPECT_TRUE(g->connected());
  clock.advance_ns(2 * kMs);
  EXPECT_FALSE(g->connected());
  EXPECT_FALSE(g->read(s));
  clock.advance_ns(60 * kMs);
  EXPECT_TRUE(g->connected());
  EXPECT_TRUE(g->read(s));
}

TEST(SimWorkstation, NamesOfDevicesAndFaultsRoundTrip) {
  for (int i = 0; i < kSimDevices; ++i) {
    SimDevice d{};
    ASSERT_TRUE(sim_device_from_name(sim_device_name(static_cast<SimDevice>(i)), d));
    EXPECT_EQ(static_cast<int>(d), i);
  }
  FaultKind k{};
  EXPECT_TRUE(fault_kind_from_name("timestamp_jump", k));
  EXPECT_EQ(k, FaultKind::kTimestampJump);
  EXPECT_FALSE(fault_kind_from_name("gremlins", k));
}

}  // namespace
}  // namespace sb::haptics::sim
