// The simulated two-arm haptic workstation: the default device set wherever there is no
// hardware, and what every test and scripted session drives.
//
// - Two exoskeleton arms with dynamics (ArmDynamics: a 3-DOF linkage with a 0.6 kg wrist mass
//   whose gravity load depends on the configuration), moved by the actuator forces the haptic
//   loop writes, by gravity, by joint friction and by the virtual user.
// - A virtual user whose hands are impedance-controlled toward targets (a UserPlan: a script,
//   or mouse and keyboard later), so the system's forces really move or resist the hands, and
//   whose fingers follow glove-angle targets against the finger pull actuators. Like a person
//   it carries its arm: it learns, in a few hundred milliseconds, how much of the arm's weight
//   the workstation leaves to it (all without gravity compensation, none with it), so its
//   hands reach their targets either way. A target is where it puts the hand's tracker: where
//   the system, calibrated, sees and draws the hand.
// - Per hand a wrist tracker, a 22-angle glove (raw 8-bit sensor counts plus angles, with
//   noise), a wrist force actuator, finger pull actuators and buttons; a head tracker.
// - Mounting offsets of every tracker (arm base in the world, tracker on the wrist, head tracker
//   reference and mount) are configurable and unknown to the rest of the system: devices report
//   only raw poses in their own frames, so calibration has something real to find. ground_truth()
//   exposes them for tests and for scoring a calibration, never for the loop.
// - Injectable faults per device (SimFault): dropouts, NaN samples, frozen samples, timestamp
//   jumps, stalls, out-of-range samples, disconnect and reconnect.
//
// Deterministic: the physics advances in fixed steps on the given clock's time, every noise
// stream is seeded from SimConfig::seed, so the same plan on the virtual clock always produces
// the same samples.
//
// Threading: every device method and sync() belong to one thread (the haptic loop's); the
// physics runs lazily inside the device reads. Construction, set_plan() and faults are set up
// before the loop starts. Nothing allocates after construction.
#pragma once

#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "haptics/devices/workstation.h"
#include "haptics/runtime/clock.h"
#include "haptics/sim/arm_dynamics.h"
#include "haptics/sim/hand_postures.h"

namespace sb::haptics::sim {

enum class SimDevice : std::uint8_t {
  kLeftWrist,
  kRightWrist,
  kLeftGlove,
  kRightGlove,
  kLeftWristForce,
  kRightWristForce,
  kLeftFingerForce,
  kRightFingerForce,
  kLeftButtons,
  kRightButtons,
  kHead,
};
inline constexpr int kSimDevices = 11;
// "left.wrist", "right.glove", "left.wrist_force", "right.finger_force", "left.buttons", "head".
const char* sim_device_name(SimDevice d) noexcept;
bool sim_device_from_name(const std::string& name, SimDevice& out) noexcept;

enum class FaultKind : std::uint8_t {
  kDropout,        // no new samples
  kNaN,            // samples with NaN values
  kFrozen,         // the driver repeats its last sample (old timestamp, new sequence number)
  kTimestampJump,  // timestamps shifted by magnitude seconds
  kStall,          // the first read in the window blocks for magnitude seconds (on the clock)
  kOutOfRange,     // positions (or angles) shifted by magnitude metres (radians)
  kDisconnect,     // the device is gone for the window, then reconnects
};
const char* fault_kind_name(FaultKind k) noexcept;
bool fault_kind_from_name(const std::string& name, FaultKind& out) noexcept;

struct SimFault {
  SimDevice device = SimDevice::kRightWrist;
  FaultKind kind = FaultKind::kDropout;
  std::int64_t start_ns = 0;
  std::int64_t duration_ns = 0;
  double magnitude = 0.0;
};

struct HandTarget {
  // The hand's pose: its tracker's (VirtualUserParameters::places_tracker), else the wrist's.
  Eigen::Isometry3d T_world_hand = Eigen::Isometry3d::Identity();
  GloveAngles angles_rad{};
  std::uint32_t buttons = 0;
  // The user lets the arm go limp (as the gravity calibration asks): it carries none of the
  // arm's weight and learns nothing; T_world_hand should then follow the hand.
  bool relaxed = false;
};

struct UserTargets {
  std::array<HandTarget, kHands> hands{};
  Eigen::Isometry3d T_world_head = Eigen::Isometry3d::Identity();
};

// What the virtual user wants at time t. Called from the physics step: never allocates.
class UserPlan {
 public:
  virtual ~UserPlan() = default;
  virtual void targets_at(std::int64_t t_ns, UserTargets& out) const noexcept = 0;
};

struct VirtualUserParameters {
  double stiffness_n_per_m = 500.0;  // impedance of the arm holding the hand at its target
  double damping_n_s_per_m = 35.0;
  double max_force_n = 60.0;         // what a person pushes with, at most
  // How fast the user learns how much of its arm's weight it carries itself (all of it without
  // gravity compensation, none with a good one): the time constant of an integral on the
  // hand's vertical position error. It learns only that fraction of the weight, bounded to
  // [0, 1], so a contact force is still felt (a contact from below takes away at most the
  // weight carried; sim_workstation.cpp says why). 0: no learning, a pure impedance spring
  // that carries nothing, so the hand sags under any load the workstation does not carry.
  // 0.2 s tightened the default registration (rms 0.15 mm against 0.36 mm) but loosened the
  // random mountings' (1.1-1.3 mm, their test asks 1 mm).
  double load_adaptation_time_constant_s = 0.3;
  // A hand target is where the user puts the hand's tracker, as a person puts the hand where
  // the system draws it (with a calibration, where the trackers are; the tracker sits a few
  // centimetres from the wrist). Off: the target is the wrist's pose.
  bool places_tracker = true;
  double orientation_time_constant_s = 0.05;
  double finger_stiffness_n = 15.0;  // pull that straightens a fully curled finger
  double finger_time_constant_s = 0.04;
};

struct ArmMount {
  Eigen::Isometry3d T_world_base = Eigen::Isometry3d::Identity();   // arm base in the world
  Eigen::Isometry3d T_wrist_tracker = Eigen::Isometry3d::Identity();  // tracker on the wrist
};

struct SimConfig {
  std::uint64_t seed = 1;
  std::array<ArmParameters, kHands> arms{};
  std::array<ArmMount, kHands> mounts = default_mounts();
  Eigen::Isometry3d T_world_head_ref = default_head_ref();  // head tracker's reference frame
  Eigen::Isometry3d T_head_tracker = default_head_mount();  // tracker on the head
  double tracker_rate_hz = 1000.0;
  double glove_rate_hz = 150.0;
  double head_rate_hz = 250.0;
  double buttons_rate_hz = 250.0;
  double tracker_noise_m = 5e-5;      // standard deviation per axis
  double tracker_noise_rad = 2e-4;
  double glove_noise_rad = 0.01;
  double glove_counts_per_rad = 80.0;  // raw sensor counts (8 bit) per radian
  double glove_offset_counts = 40.0;
  std::array<HandProfile, kHands> profiles{};
  VirtualUserParameters user{};
  double physics_step_s = 0.00025;
  double wrist_rating_n = 80.0;   // CyberForce
  double finger_rating_n = 10.0;  // CyberGrasp
  std::vector<SimFault> faults;

  static std::array<ArmMount, kHands> default_mounts();
  static Eigen::Isometry3d default_head_ref();
  static Eigen::Isometry3d default_head_mount();
};

// The hands' rest targets: in front of the user, relaxed, no buttons.
UserTargets rest_targets();

// What really happened, for tests and calibration scoring only.
struct ArmTruth {
  Eigen::Vector3d wrist_base_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d velocity_base_m_per_s = Eigen::Vector3d::Zero();
  Eigen::Quaterniond orientation_base = Eigen::Quaterniond::Identity();
  Eigen::Vector3d user_force_base_n = Eigen::Vector3d::Zero();
  Eigen::Vector3d actuator_force_base_n = Eigen::Vector3d::Zero();
  Eigen::Vector3d gravity_load_base_n = Eigen::Vector3d::Zero();
  // The fraction of its arm's weight the user has learned to carry (user_force_base_n holds it).
  double carried_weight_fraction = 0.0;
  GloveAngles angles_rad{};
  FingerForces finger_pull_n{};
};

struct GroundTruth {
  std::int64_t t_ns = 0;
  std::array<ArmTruth, kHands> arms{};
  std::array<ArmMount, kHands> mounts{};
  Eigen::Isometry3d T_world_head = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d T_world_head_ref = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d T_head_tracker = Eigen::Isometry3d::Identity();
};

class SimWorkstation {
 public:
  // Throws std::invalid_argument for non-positive rates or steps, or bad arm parameters. With a
  // plan the user starts at rest at its targets for the clock's time (a script's first key
  // frames), as set_plan's user would have walked there beforehand; without one at
  // rest_targets(). Not owned.
  SimWorkstation(Clock& clock, const SimConfig& config, const UserPlan* plan = nullptr);
  ~SimWorkstation();
  SimWorkstation(const SimWorkstation&) = delete;
  SimWorkstation& operator=(const SimWorkstation&) = delete;

  // The plan the virtual user follows from where they are; nullptr: rest_targets(). Not owned.
  void set_plan(const UserPlan* plan) noexcept { plan_ = plan; }
  // Adds a fault (before the loop starts).
  void add_fault(const SimFault& f);

  WorkstationDevices devices() noexcept;
  // Advances the physics to the clock's time (device reads call it).
  void sync() noexcept;

  const ArmDynamics& arm_dynamics(int hand) const noexcept { return dynamics_[hand]; }
  const GroundTruth& ground_truth() const noexcept { return truth_; }
  const SimConfig& config() const noexcept { return config_; }

  class Impl;

 private:
  std::unique_ptr<Impl> impl_;
  Clock& clock_;
  SimConfig config_;
  std::array<ArmDynamics, kHands> dynamics_;
  const UserPlan* plan_ = nullptr;
  GroundTruth truth_{};
  friend class Impl;
};

}  // namespace sb::haptics::sim
