#include "haptics/sim/sim_workstation.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace sb::haptics::sim {
namespace {

constexpr const char* kDeviceNames[kSimDevices] = {
    "left.wrist",       "right.wrist",        "left.glove",        "right.glove",
    "left.wrist_force", "right.wrist_force",  "left.finger_force", "right.finger_force",
    "left.buttons",     "right.buttons",      "head"};
constexpr const char* kFaultNames[] = {"dropout",     "nan",          "frozen",   "timestamp_jump",
                                       "stall",       "out_of_range", "disconnect"};

std::int64_t period_ns(double rate_hz) {
  return static_cast<std::int64_t>(std::llround(1e9 / rate_hz));
}

Eigen::Isometry3d make_pose(const Eigen::Vector3d& t, const Eigen::AngleAxisd& r) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = r.toRotationMatrix();
  T.translation() = t;
  return T;
}

}  // namespace

const char* sim_device_name(SimDevice d) noexcept { return kDeviceNames[static_cast<int>(d)]; }

bool sim_device_from_name(const std::string& name, SimDevice& out) noexcept {
  for (int i = 0; i < kSimDevices; ++i) {
    if (name == kDeviceNames[i]) {
      out = static_cast<SimDevice>(i);
      return true;
    }
  }
  return false;
}

const char* fault_kind_name(FaultKind k) noexcept { return kFaultNames[static_cast<int>(k)]; }

bool fault_kind_from_name(const std::string& name, FaultKind& out) noexcept {
  for (int i = 0; i < 7; ++i) {
    if (name == kFaultNames[i]) {
      out = static_cast<FaultKind>(i);
      return true;
    }
  }
  return false;
}

std::array<ArmMount, kHands> SimConfig::default_mounts() {
  // Shoulders behind and above the hands' rest position, arms reaching forward (-z world):
  // the base frame is turned half a turn about +y, and neither base is exactly where a
  // drawing would put it (that is what calibration finds).
  std::array<ArmMount, kHands> m;
  m[kLeftHand].T_world_base =
      make_pose({-0.215, 0.31, 0.56}, Eigen::AngleAxisd(M_PI + 0.03, Eigen::Vector3d::UnitY()));
  m[kRightHand].T_world_base =
      make_pose({0.205, 0.29, 0.545}, Eigen::AngleAxisd(M_PI - 0.02, Eigen::Vector3d::UnitY()));
  m[kLeftHand].T_wrist_tracker =
      make_pose({0.015, 0.03, -0.02}, Eigen::AngleAxisd(0.08, Eigen::Vector3d(1, 0.2, 0).normalized()));
  m[kRightHand].T_wrist_tracker =
      make_pose({-0.012, 0.028, -0.025}, Eigen::AngleAxisd(-0.06, Eigen::Vector3d(0.1, 1, 0).normalized()));
  return m;
}

Eigen::Isometry3d SimConfig::default_head_ref() {
  return make_pose({0.05, 1.2, -0.3}, Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitY()));
}

Eigen::Isometry3d SimConfig::default_head_mount() {
  return make_pose({0.0, 0.09, 0.04}, Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitX()));
}

UserTargets rest_targets() {
  UserTargets t;
  PostureShape relaxed;
  named_posture("relaxed", relaxed);
  for (int h = 0; h < kHands; ++h) {
    t.hands[h].T_world_hand = Eigen::Isometry3d::Identity();
    t.hands[h].T_world_hand.translation() = Eigen::Vector3d(h == kLeftHand ? -0.2 : 0.2, 0.0, 0.2);
    t.hands[h].angles_rad = posture_angles(relaxed);
  }
  t.T_world_head = Eigen::Isometry3d::Identity();
  t.T_world_head.translation() = Eigen::Vector3d(0.0, 0.45, 0.6);
  return t;
}

// ------------------------------------------------------------------------------------------
// Devices and state.

class SimWorkstation::Impl {
 public:
  struct FaultState {
    SimFault f;
    bool stall_done = false;
  };

  struct Stream {
    std::int64_t period_ns = 0;
    std::int64_t next_ns = 0;
    std::uint64_t sequence = 0;
    std::mt19937_64 rng;
  };

  // The simulated sensing devices differ only in the interface and the sample type.
  template <class Base, class Sample>
  class SimSensor final : public Base {
   public:
    SimSensor(Impl* impl, SimDevice id, DeviceCapabilities caps)
        : impl_(impl), id_(id), caps_(std::move(caps)) {}
    const DeviceCapabilities& capabilities() const noexcept override { return caps_; }
    bool read(Sample& out) noexcept override {
      impl_->before_read(id_);
      if (!connected() || sample_.sequence == 0) {
        return false;
      }
      out = sample_;
      return true;
    }
    bool connected() const noexcept override { return !impl_->active(id_, FaultKind::kDisconnect); }
    Sample sample_{};

   private:
    Impl* impl_;
    SimDevice id_;
    DeviceCapabilities caps_;
  };
  using SimTracker = SimSensor<Tracker, TrackerSample>;
  using SimGlove = SimSensor<Glove, GloveSample>;
  using SimButtons = SimSensor<Buttons, ButtonSample>;

  class SimWristForce final : public WristForceActuator {
   public:
    SimWristForce(Impl* impl, SimDevice id, DeviceCapabilities caps)
        : impl_(impl), id_(id), caps_(std::move(caps)) {}
    const DeviceCapabilities& capabilities() const noexcept override { return caps_; }
    bool write(const Eigen::Vector3d& f, std::int64_t) noexcept override {
      impl_->owner_->sync();
      if (!connected() || !f.allFinite()) {
        return false;
      }
      // The device's own hard limit, behind the guard.
      const double n = f.norm();
      force_n_ = n > caps_.max_force_n ? Eigen::Vector3d(f * (caps_.max_force_n / n)) : f;
      return true;
    }
    bool connected() const noexcept override { return !impl_->active(id_, FaultKind::kDisconnect); }
    Eigen::Vector3d force_n_ = Eigen::Vector3d::Zero();

   private:
    Impl* impl_;
    SimDevice id_;
    DeviceCapabilities caps_;
  };

  class SimFingerForce final : public FingerForceActuators {
   public:
    SimFingerForce(Impl* impl, SimDevice id, DeviceCapabilities caps)
        : impl_(impl), id_(id), caps_(std::move(caps)) {}
    const DeviceCapabilities& capabilities() const noexcept override { return caps_; }
    bool write(const FingerForces& f, std::int64_t) noexcept override {
      impl_->owner_->sync();
      if (!connected()) {
        return false;
      }
      for (int i = 0; i < kFingers; ++i) {
        if (!std::isfinite(f[i])) {
          return false;
        }
      }
      for (int i = 0; i < kFingers; ++i) {
        pull_n_[i] = std::clamp(f[i], 0.0, caps_.max_force_n);
      }
      return true;
    }
    bool connected() const noexcept override { return !impl_->active(id_, FaultKind::kDisconnect); }
    FingerForces pull_n_{};

   private:
    Impl* impl_;
    SimDevice id_;
    DeviceCapabilities caps_;
  };

  struct ArmState {
    Eigen::Vector3d p = Eigen::Vector3d::Zero();  // wrist, base frame
    Eigen::Vector3d v = Eigen::Vector3d::Zero();
    Eigen::Quaterniond q = Eigen::Quaterniond::Identity();  // wrist orientation, base frame
    GloveAngles angles{};
    // The fraction of the arm's weight the user carries, learned (step()). It starts at all of
    // it: at the start nothing else holds the arm (the loop's forces ramp in).
    double carried = 0.0;
  };

  explicit Impl(SimWorkstation* owner);

  // Where the user puts its wrist (base frame) for a hand target: the target is the tracker's
  // pose unless VirtualUserParameters::places_tracker is off.
  Eigen::Isometry3d wrist_target(int h, const HandTarget& t) const noexcept {
    const SimConfig& c = owner_->config_;
    const Eigen::Isometry3d T_base_target = c.mounts[h].T_world_base.inverse() * t.T_world_hand;
    return c.user.places_tracker ? Eigen::Isometry3d(T_base_target * c.mounts[h].T_wrist_tracker.inverse())
                                 : T_base_target;
  }

  bool active(SimDevice d, FaultKind k) const noexcept {
    const std::int64_t now = owner_->clock_.now_ns();
    for (const auto& fs : faults_) {
      if (fs.f.device == d && fs.f.kind == k && now >= fs.f.start_ns &&
          now < fs.f.start_ns + fs.f.duration_ns) {
        return true;
      }
    }
    return false;
  }
  // Fault active at physics time t (for sample generation).
  const SimFault* fault_at(SimDevice d, std::int64_t t) const noexcept {
    for (const auto& fs : faults_) {
      if (fs.f.device == d && t >= fs.f.start_ns && t < fs.f.start_ns + fs.f.duration_ns &&
          fs.f.kind != FaultKind::kStall && fs.f.kind != FaultKind::kDisconnect) {
        return &fs.f;
      }
    }
    return nullptr;
  }

  void before_read(SimDevice d) noexcept {
    const std::int64_t now = owner_->clock_.now_ns();
    for (auto& fs : faults_) {
      if (fs.f.device == d && fs.f.kind == FaultKind::kStall && !fs.stall_done &&
          now >= fs.f.start_ns && now < fs.f.start_ns + std::max<std::int64_t>(fs.f.duration_ns, 1)) {
        fs.stall_done = true;
        owner_->clock_.sleep_until_ns(now + static_cast<std::int64_t>(fs.f.magnitude * 1e9));
      }
    }
    owner_->sync();
  }

  void step(std::int64_t t_ns, double dt) noexcept;
  void emit(std::int64_t t_ns) noexcept;
  void emit_tracker(int h, std::int64_t t_ns) noexcept;
  void emit_glove(int h, std::int64_t t_ns) noexcept;
  void emit_head(std::int64_t t_ns) noexcept;
  void emit_buttons(int h, std::int64_t t_ns) noexcept;
  double gauss(Stream& s, double sigma) noexcept {
    return sigma > 0.0 ? std::normal_distribution<double>(0.0, sigma)(s.rng) : 0.0;
  }

  SimWorkstation* owner_;
  std::vector<FaultState> faults_;
  std::array<std::unique_ptr<SimTracker>, kHands> wrist_;
  std::array<std::unique_ptr<SimGlove>, kHands> glove_;
  std::array<std::unique_ptr<SimButtons>, kHands> buttons_;
  std::array<std::unique_ptr<SimWristForce>, kHands> wrist_force_;
  std::array<std::unique_ptr<SimFingerForce>, kHands> finger_force_;
  std::unique_ptr<SimTracker> head_;
  std::array<ArmState, kHands> arm_{};
  Eigen::Isometry3d T_world_head_ = Eigen::Isometry3d::Identity();
  std::array<Stream, kHands> wrist_stream_{};
  std::array<Stream, kHands> glove_stream_{};
  std::array<Stream, kHands> buttons_stream_{};
  Stream head_stream_{};
  UserTargets targets_{};
  std::int64_t sim_t_ns_ = 0;
  std::int64_t step_ns_ = 0;
};

SimWorkstation::Impl::Impl(SimWorkstation* owner) : owner_(owner) {
  const SimConfig& c = owner->config_;
  for (int h = 0; h < kHands; ++h) {
    const std::string side = hand_name(h);
    const double reach = owner->dynamics_[h].reach_m();
    DeviceCapabilities t{.name = "sim." + side + ".wrist_tracker",
                         .kind = DeviceKind::kTracker,
                         .sample_rate_hz = c.tracker_rate_hz,
                         .dof_sensed = 6,
                         .workspace_m = Eigen::AlignedBox3d(Eigen::Vector3d(-reach, -reach, -0.2),
                                                            Eigen::Vector3d(reach, reach, reach))};
    wrist_[h] = std::make_unique<SimTracker>(this, h == 0 ? SimDevice::kLeftWrist : SimDevice::kRightWrist, t);
    DeviceCapabilities g{.name = "sim." + side + ".glove",
                         .kind = DeviceKind::kGlove,
                         .sample_rate_hz = c.glove_rate_hz,
                         .dof_sensed = kGloveAngles};
    glove_[h] = std::make_unique<SimGlove>(this, h == 0 ? SimDevice::kLeftGlove : SimDevice::kRightGlove, g);
    DeviceCapabilities b{.name = "sim." + side + ".buttons",
                         .kind = DeviceKind::kButtons,
                         .sample_rate_hz = c.buttons_rate_hz,
                         .dof_sensed = 4};
    buttons_[h] = std::make_unique<SimButtons>(this, h == 0 ? SimDevice::kLeftButtons : SimDevice::kRightButtons, b);
    DeviceCapabilities wf{.name = "sim." + side + ".wrist_force",
                          .kind = DeviceKind::kWristForce,
                          .command_rate_hz = 4000.0,
                          .dof_actuated = 3,
                          .max_force_n = c.wrist_rating_n,
                          .workspace_m = t.workspace_m};
    wrist_force_[h] = std::make_unique<SimWristForce>(
        this, h == 0 ? SimDevice::kLeftWristForce : SimDevice::kRightWristForce, wf);
    DeviceCapabilities ff{.name = "sim." + side + ".finger_force",
                          .kind = DeviceKind::kFingerForce,
                          .command_rate_hz = 4000.0,
                          .dof_actuated = kFingers,
                          .max_force_n = c.finger_rating_n};
    finger_force_[h] = std::make_unique<SimFingerForce>(
        this, h == 0 ? SimDevice::kLeftFingerForce : SimDevice::kRightFingerForce, ff);
    wrist_stream_[h].period_ns = period_ns(c.tracker_rate_hz);
    glove_stream_[h].period_ns = period_ns(c.glove_rate_hz);
    buttons_stream_[h].period_ns = period_ns(c.buttons_rate_hz);
    wrist_stream_[h].rng.seed(c.seed * 1000003ULL + 11 + static_cast<std::uint64_t>(h));
    glove_stream_[h].rng.seed(c.seed * 1000003ULL + 23 + static_cast<std::uint64_t>(h));
    buttons_stream_[h].rng.seed(c.seed * 1000003ULL + 37 + static_cast<std::uint64_t>(h));
  }
  DeviceCapabilities hd{.name = "sim.head_tracker",
                        .kind = DeviceKind::kTracker,
                        .sample_rate_hz = c.head_rate_hz,
                        .dof_sensed = 6,
                        .workspace_m = Eigen::AlignedBox3d(Eigen::Vector3d::Constant(-3.0),
                                                           Eigen::Vector3d::Constant(3.0))};
  head_ = std::make_unique<SimTracker>(this, SimDevice::kHead, hd);
  head_stream_.period_ns = period_ns(c.head_rate_hz);
  head_stream_.rng.seed(c.seed * 1000003ULL + 51);
  step_ns_ = static_cast<std::int64_t>(std::llround(c.physics_step_s * 1e9));

  // Start at rest at the plan's first targets.
  sim_t_ns_ = owner->clock_.now_ns();
  targets_ = rest_targets();
  if (owner->plan_ != nullptr) {
    owner->plan_->targets_at(sim_t_ns_, targets_);
  }
  for (int h = 0; h < kHands; ++h) {
    const Eigen::Isometry3d T_base_hand = wrist_target(h, targets_.hands[h]);
    arm_[h].p = T_base_hand.translation();
    arm_[h].q = Eigen::Quaterniond(T_base_hand.linear());
    arm_[h].angles = targets_.hands[h].angles_rad;
    arm_[h].carried = c.user.load_adaptation_time_constant_s > 0.0 ? 1.0 : 0.0;
    owner->truth_.arms[h].carried_weight_fraction = arm_[h].carried;
    owner->truth_.arms[h].wrist_base_m = arm_[h].p;
    owner->truth_.arms[h].orientation_base = arm_[h].q;
    owner->truth_.arms[h].angles_rad = arm_[h].angles;
    owner->truth_.arms[h].gravity_load_base_n = owner->dynamics_[h].gravity_load_n(arm_[h].p);
    wrist_stream_[h].next_ns = sim_t_ns_;
    glove_stream_[h].next_ns = sim_t_ns_;
    buttons_stream_[h].next_ns = sim_t_ns_;
  }
  T_world_head_ = targets_.T_world_head;
  owner->truth_.t_ns = sim_t_ns_;
  owner->truth_.T_world_head = T_world_head_;
  head_stream_.next_ns = sim_t_ns_;
}

void SimWorkstation::Impl::step(std::int64_t t_ns, double dt) noexcept {
  const SimConfig& c = owner_->config_;
  const VirtualUserParameters& u = c.user;
  targets_ = rest_targets();
  if (owner_->plan_ != nullptr) {
    owner_->plan_->targets_at(t_ns, targets_);
  }
  for (int h = 0; h < kHands; ++h) {
    ArmState& a = arm_[h];
    const ArmDynamics& dyn = owner_->dynamics_[h];
    const Eigen::Isometry3d T_base_target = wrist_target(h, targets_.hands[h]);
    const HandTarget& ht = targets_.hands[h];
    const Eigen::Vector3d f_grav = dyn.gravity_load_n(a.p);
    // The user carries its arm as a person does: a feed-forward of the arm's own gravity load
    // (its shape over the workspace is the arm's: a person knows its arm), scaled by how much
    // of it the user has found it must carry. That fraction is an integral of the position
    // error along the load, with a time constant of a few hundred ms, bounded to [0, 1]: the
    // user carries at most its whole arm and never learns to push the arm down. Learning only
    // this one number, and only along gravity, is deliberate: an integral on the whole error
    // would, within the same few hundred ms, cancel every force the system means the user to
    // feel (the sphere's and the clay's resistance, the rake's and the flow tools' contact,
    // the attractors and the guidance), and the hand would go through a surface to its target.
    // This way a contact changes at most the carried fraction of the weight (about 15 N), only
    // its vertical part, and with gravity compensation none (the fraction sits at its bound).
    const Eigen::Vector3d e = T_base_target.translation() - a.p;
    const Eigen::Vector3d f_carry = ht.relaxed ? Eigen::Vector3d::Zero() : Eigen::Vector3d(-a.carried * f_grav);
    Eigen::Vector3d f_user = ht.relaxed ? Eigen::Vector3d(-u.damping_n_s_per_m * a.v)
                                            : Eigen::Vector3d(u.stiffness_n_per_m * e - u.damping_n_s_per_m * a.v + f_carry);
    const bool saturated = f_user.norm() > u.max_force_n;
    if (saturated) {
      f_user *= u.max_force_n / f_user.norm();
    }
    // The base frame's +y is up.
    if (!ht.relaxed && !saturated && u.load_adaptation_time_constant_s > 0.0 && f_grav.y() < -1e-6) {
      // d(carried)/dt = (the fraction of the weight missing in the vertical balance) / tau: a
      // hand sagging by (1 - carried) load / k is pulled back with time constant tau. Only the
      // vertical error teaches it, so a sideways push teaches nothing.
      const double missing = -u.stiffness_n_per_m * e.y() / f_grav.y();
      a.carried = std::clamp(a.carried + missing * dt / u.load_adaptation_time_constant_s, 0.0, 1.0);
    }
    const Eigen::Vector3d f_act =
        wrist_force_[h]->connected() ? wrist_force_[h]->force_n_ : Eigen::Vector3d::Zero();
    Eigen::Vector3d f = f_user + f_act + f_grav - dyn.parameters().damping_n_s_per_m * a.v;
    // Joint limits: a stiff stop at the reach and at the base.
    const double r = a.p.norm();
    const double reach = 0.97 * dyn.reach_m();
    if (r > reach) {
      const Eigen::Vector3d n = a.p / r;
      f -= n * (20000.0 * (r - reach) + 100.0 * std::max(0.0, a.v.dot(n)));
    }
    a.v += f / dyn.effective_mass_kg() * dt;
    a.p += a.v * dt;
    const double alpha = std::min(1.0, dt / u.orientation_time_constant_s);
    a.q = a.q.slerp(alpha, Eigen::Quaterniond(T_base_target.linear())).normalized();

    // Fingers: first-order toward the target, the pull actuators straighten them.
    const FingerForces pull =
        finger_force_[h]->connected() ? finger_force_[h]->pull_n_ : FingerForces{};
    const double beta = std::min(1.0, dt / u.finger_time_constant_s);
    for (int j = 0; j < kGloveAngles; ++j) {
      double target = targets_.hands[h].angles_rad[j];
      const int finger = finger_of_joint(j);
      const double range = flexion_range_rad(j);
      if (finger >= 0 && range > 0.0) {
        target = std::max(0.0, target - pull[finger] / u.finger_stiffness_n * range);
      }
      a.angles[j] += (target - a.angles[j]) * beta;
    }
    ArmTruth& tr = owner_->truth_.arms[h];
    tr.wrist_base_m = a.p;
    tr.velocity_base_m_per_s = a.v;
    tr.orientation_base = a.q;
    tr.user_force_base_n = f_user;
    tr.carried_weight_fraction = a.carried;
    tr.actuator_force_base_n = f_act;
    tr.gravity_load_base_n = f_grav;
    tr.angles_rad = a.angles;
    tr.finger_pull_n = pull;
  }
  const double alpha_head = std::min(1.0, dt / 0.03);
  T_world_head_.translation() +=
      (targets_.T_world_head.translation() - T_world_head_.translation()) * alpha_head;
  T_world_head_.linear() = Eigen::Quaterniond(T_world_head_.linear())
                               .slerp(alpha_head, Eigen::Quaterniond(targets_.T_world_head.linear()))
                               .normalized()
                               .toRotationMatrix();
  owner_->truth_.t_ns = t_ns;
  owner_->truth_.T_world_head = T_world_head_;
}

void SimWorkstation::Impl::emit_tracker(int h, std::int64_t t_ns) noexcept {
  const SimConfig& c = owner_->config_;
  Stream& s = wrist_stream_[h];
  SimTracker& dev = *wrist_[h];
  const SimDevice id = h == 0 ? SimDevice::kLeftWrist : SimDevice::kRightWrist;
  Eigen::Isometry3d T_base_wrist = Eigen::Isometry3d::Identity();
  T_base_wrist.linear() = arm_[h].q.toRotationMatrix();
  T_base_wrist.translation() = arm_[h].p;
  TrackerSample smp;
  smp.t_ns = t_ns;
  smp.T_ref_tracker = T_base_wrist * c.mounts[h].T_wrist_tracker;
  const Eigen::Vector3d dn(gauss(s, c.tracker_noise_m), gauss(s, c.tracker_noise_m),
                           gauss(s, c.tracker_noise_m));
  const Eigen::Vector3d dr(gauss(s, c.tracker_noise_rad), gauss(s, c.tracker_noise_rad),
                           gauss(s, c.tracker_noise_rad));
  smp.T_ref_tracker.translation() += dn;
  if (dr.norm() > 0.0) {
    smp.T_ref_tracker.linear() =
        Eigen::AngleAxisd(dr.norm(), dr.normalized()).toRotationMatrix() * smp.T_ref_tracker.linear();
  }
  smp.valid = true;
  if (const SimFault* f = fault_at(id, t_ns)) {
    switch (f->kind) {
      case FaultKind::kDropout: return;
      case FaultKind::kNaN:
        smp.T_ref_tracker.translation().x() = std::numeric_limits<double>::quiet_NaN();
        break;
      case FaultKind::kFrozen:
        if (dev.sample_.sequence > 0) {
          smp = dev.sample_;
        }
        break;
      case FaultKind::kTimestampJump: smp.t_ns += static_cast<std::int64_t>(f->magnitude * 1e9); break;
      case FaultKind::kOutOfRange: smp.T_ref_tracker.translation().x() += f->magnitude; break;
      default: break;
    }
  }
  smp.sequence = ++s.sequence;
  dev.sample_ = smp;
}

void SimWorkstation::Impl::emit_glove(int h, std::int64_t t_ns) noexcept {
  const SimConfig& c = owner_->config_;
  Stream& s = glove_stream_[h];
  SimGlove& dev = *glove_[h];
  const SimDevice id = h == 0 ? SimDevice::kLeftGlove : SimDevice::kRightGlove;
  GloveSample smp;
  smp.t_ns = t_ns;
  smp.valid = true;
  const SimFault* f = fault_at(id, t_ns);
  if (f != nullptr && f->kind == FaultKind::kDropout) {
    return;
  }
  for (int j = 0; j < kGloveAngles; ++j) {
    double a = arm_[h].angles[j] + gauss(s, c.glove_noise_rad);
    if (f != nullptr && f->kind == FaultKind::kOutOfRange) {
      a += f->magnitude;
    }
    const double raw = std::clamp(std::round(c.glove_offset_counts + c.glove_counts_per_rad * a),
                                  0.0, f != nullptr && f->kind == FaultKind::kOutOfRange ? 1e6 : 255.0);
    smp.raw[j] = raw;
    smp.angles_rad[j] = (raw - c.glove_offset_counts) / c.glove_counts_per_rad;
  }
  if (f != nullptr) {
    switch (f->kind) {
      case FaultKind::kNaN: smp.angles_rad[kIndexPip] = std::numeric_limits<double>::quiet_NaN(); break;
      case FaultKind::kFrozen:
        if (dev.sample_.sequence > 0) {
          smp = dev.sample_;
        }
        break;
      case FaultKind::kTimestampJump: smp.t_ns += static_cast<std::int64_t>(f->magnitude * 1e9); break;
      default: break;
    }
  }
  smp.sequence = ++s.sequence;
  dev.sample_ = smp;
}

void SimWorkstation::Impl::emit_head(std::int64_t t_ns) noexcept {
  const SimConfig& c = owner_->config_;
  Stream& s = head_stream_;
  TrackerSample smp;
  smp.t_ns = t_ns;
  smp.T_ref_tracker = c.T_world_head_ref.inverse() * T_world_head_ * c.T_head_tracker;
  smp.T_ref_tracker.translation() += Eigen::Vector3d(
      gauss(s, c.tracker_noise_m), gauss(s, c.tracker_noise_m), gauss(s, c.tracker_noise_m));
  smp.valid = true;
  if (const SimFault* f = fault_at(SimDevice::kHead, t_ns)) {
    switch (f->kind) {
      case FaultKind::kDropout: return;
      case FaultKind::kNaN: smp.T_ref_tracker.translation().y() = std::numeric_limits<double>::quiet_NaN(); break;
      case FaultKind::kFrozen:
        if (head_->sample_.sequence > 0) {
          smp = head_->sample_;
        }
        break;
      case FaultKind::kTimestampJump: smp.t_ns += static_cast<std::int64_t>(f->magnitude * 1e9); break;
      case FaultKind::kOutOfRange: smp.T_ref_tracker.translation().x() += f->magnitude; break;
      default: break;
    }
  }
  smp.sequence = ++s.sequence;
  head_->sample_ = smp;
}

void SimWorkstation::Impl::emit_buttons(int h, std::int64_t t_ns) noexcept {
  const SimDevice id = h == 0 ? SimDevice::kLeftButtons : SimDevice::kRightButtons;
  const SimFault* f = fault_at(id, t_ns);
  if (f != nullptr && f->kind == FaultKind::kDropout) {
    return;
  }
  ButtonSample smp;
  smp.t_ns = t_ns;
  smp.pressed = targets_.hands[h].buttons;
  smp.valid = !(f != nullptr && f->kind == FaultKind::kNaN);
  smp.sequence = ++buttons_stream_[h].sequence;
  buttons_[h]->sample_ = smp;
}

void SimWorkstation::Impl::emit(std::int64_t t_ns) noexcept {
  for (int h = 0; h < kHands; ++h) {
    if (t_ns >= wrist_stream_[h].next_ns) {
      wrist_stream_[h].next_ns += wrist_stream_[h].period_ns;
      emit_tracker(h, t_ns);
    }
    if (t_ns >= glove_stream_[h].next_ns) {
      glove_stream_[h].next_ns += glove_stream_[h].period_ns;
      emit_glove(h, t_ns);
    }
    if (t_ns >= buttons_stream_[h].next_ns) {
      buttons_stream_[h].next_ns += buttons_stream_[h].period_ns;
      emit_buttons(h, t_ns);
    }
  }
  if (t_ns >= head_stream_.next_ns) {
    head_stream_.next_ns += head_stream_.period_ns;
    emit_head(t_ns);
  }
}

// ------------------------------------------------------------------------------------------

SimWorkstation::SimWorkstation(Clock& clock, const SimConfig& config, const UserPlan* plan)
    : clock_(clock),
      config_(config),
      dynamics_{ArmDynamics(config.arms[0]), ArmDynamics(config.arms[1])} {
  if (!(config_.tracker_rate_hz > 0.0 && config_.glove_rate_hz > 0.0 &&
        config_.head_rate_hz > 0.0 && config_.buttons_rate_hz > 0.0 &&
        config_.physics_step_s > 0.0 && config_.physics_step_s <= 0.001 &&
        config_.wrist_rating_n > 0.0 && config_.finger_rating_n > 0.0 &&
        config_.glove_counts_per_rad > 0.0)) {
    throw std::invalid_argument(
        "sim workstation: rates and ratings must be positive and physics_step_s in (0, 0.001]");
  }
  plan_ = plan;  // (before Impl, which starts the user at its first targets)
  impl_ = std::make_unique<Impl>(this);
  for (const auto& f : config_.faults) {
    add_fault(f);
  }
  truth_.mounts = config_.mounts;
  truth_.T_world_head_ref = config_.T_world_head_ref;
  truth_.T_head_tracker = config_.T_head_tracker;
  impl_->emit(impl_->sim_t_ns_);
}

SimWorkstation::~SimWorkstation() = default;

void SimWorkstation::add_fault(const SimFault& f) {
  if (f.duration_ns < 0) {
    throw std::invalid_argument("sim fault: duration must not be negative");
  }
  impl_->faults_.push_back({f, false});
}

WorkstationDevices SimWorkstation::devices() noexcept {
  WorkstationDevices d;
  for (int h = 0; h < kHands; ++h) {
    d.hands[h].wrist = impl_->wrist_[h].get();
    d.hands[h].glove = impl_->glove_[h].get();
    d.hands[h].buttons = impl_->buttons_[h].get();
    d.hands[h].wrist_force = impl_->wrist_force_[h].get();
    d.hands[h].finger_force = impl_->finger_force_[h].get();
  }
  d.head = impl_->head_.get();
  return d;
}

void SimWorkstation::sync() noexcept {
  Impl& m = *impl_;
  const std::int64_t now = clock_.now_ns();
  const double dt = static_cast<double>(m.step_ns_) * 1e-9;
  while (m.sim_t_ns_ + m.step_ns_ <= now) {
    m.step(m.sim_t_ns_, dt);
    m.sim_t_ns_ += m.step_ns_;
    m.emit(m.sim_t_ns_);
  }
}

}  // namespace sb::haptics::sim
