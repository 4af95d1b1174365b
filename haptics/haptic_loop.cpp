#include "haptics/haptic_loop.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace sb::haptics {
namespace {

std::int64_t seconds_to_ns(double s) { return static_cast<std::int64_t>(std::llround(s * 1e9)); }

ForceGuardLimits wrist_limits(const HandDevices& h, const HapticLoopConfig& c) {
  const double rating =
      h.wrist_force ? h.wrist_force->capabilities().max_force_n : kCyberForceWristRatingN;
  return ForceGuardLimits{.rating_n = rating,
                          .limit_n = c.wrist_limit_n,
                          .slew_rate_n_per_s = c.slew_rate_n_per_s,
                          .ramp_in_s = c.ramp_in_s};
}

ForceGuardLimits finger_limits(const HandDevices& h, const HapticLoopConfig& c) {
  const double rating =
      h.finger_force ? h.finger_force->capabilities().max_force_n : kCyberGraspFingerRatingN;
  return ForceGuardLimits{.rating_n = rating,
                          .limit_n = c.finger_limit_n,
                          .slew_rate_n_per_s = c.slew_rate_n_per_s,
                          .ramp_in_s = c.ramp_in_s,
                          .pull_only = true};
}

std::array<FingerForceGuard, kFingers> finger_guards(const HandDevices& h,
                                                     const HapticLoopConfig& c) {
  const auto l = finger_limits(h, c);
  return {FingerForceGuard(l), FingerForceGuard(l), FingerForceGuard(l), FingerForceGuard(l),
          FingerForceGuard(l)};
}

LoopConfig runner_config(const HapticLoopConfig& c) {
  if (!(c.rate_hz >= kMinLoopRateHz && c.rate_hz <= kMaxLoopRateHz)) {
    throw std::invalid_argument("haptic loop: rate_hz " + std::to_string(c.rate_hz) +
                                " is outside [100, 4000]");
  }
  if (!(c.max_sample_age_s > 0.0) || !(c.max_snapshot_age_s > 0.0) ||
      !(c.max_glove_sample_age_s > 0.0)) {
    throw std::invalid_argument("haptic loop: max_sample_age_s and max_snapshot_age_s must be > 0");
  }
  return LoopConfig{.rate_hz = c.rate_hz, .wait = c.wait};
}

bool pose_finite(const Eigen::Isometry3d& T) { return T.matrix().allFinite(); }

}  // namespace

HapticLoop::HapticLoop(Clock& clock, const WorkstationDevices& devices,
                       const HapticLoopConfig& config)
    : clock_(clock),
      devices_(devices),
      config_(config),
      runner_(clock, runner_config(config)),
      dt_s_(1.0 / config.rate_hz),
      wrist_guards_{WristForceGuard(wrist_limits(devices.hands[0], config)),
                    WristForceGuard(wrist_limits(devices.hands[1], config))},
      finger_guards_{finger_guards(devices.hands[0], config),
                     finger_guards(devices.hands[1], config)} {
  for (int h = 0; h < kHands; ++h) {
    T_world_ref_[h].store(to_words(Eigen::Isometry3d::Identity()));
  }
  T_world_head_ref_.store(to_words(Eigen::Isometry3d::Identity()));
  if (config_.arm_on_start) {
    request_arm(-1);
  }
}

HapticLoop::PoseWords HapticLoop::to_words(const Eigen::Isometry3d& T) noexcept {
  PoseWords w;
  Eigen::Map<Eigen::Matrix4d>(w.m.data()) = T.matrix();
  return w;
}

Eigen::Isometry3d HapticLoop::from_words(const PoseWords& w) noexcept {
  Eigen::Isometry3d T;
  T.matrix() = Eigen::Map<const Eigen::Matrix4d>(w.m.data());
  return T;
}

void HapticLoop::set_T_world_ref(int hand, const Eigen::Isometry3d& T_world_ref) noexcept {
  if (hand >= 0 && hand < kHands) {
    T_world_ref_[hand].store(to_words(T_world_ref));
  }
}

void HapticLoop::set_T_world_head_ref(const Eigen::Isometry3d& T_world_ref) noexcept {
  T_world_head_ref_.store(to_words(T_world_ref));
}

void HapticLoop::request_arm(int hand) noexcept {
  const std::uint32_t bits = hand < 0 ? 0x3U : (1U << hand);
  arm_requests_.fetch_or(bits, std::memory_order_acq_rel);
}

void HapticLoop::run(std::uint64_t max_ticks) {
  runner_.run(
      [this](const TickInfo& info) {
        tick(info);
        return true;
      },
      max_ticks);
}

std::uint32_t HapticLoop::read_tracker(Tracker* t, TrackerCheck& chk, std::int64_t now_ns,
                                       bool& fresh, bool& accepted,
                                       Eigen::Vector3d& velocity) noexcept {
  fresh = false;
  accepted = false;
  if (t == nullptr) {
    return kFaultNone;
  }
  TrackerSample s;
  const bool got = t->read(s);
  if (!t->connected()) {
    return kFaultDisconnected;
  }
  if (!got) {
    return kFaultMissingSample;
  }
  std::uint32_t faults = kFaultNone;
  fresh = !chk.have_any || s.sequence != chk.last_sequence;
  if (fresh) {
    // The clock is read again: a read that blocked has moved time on.
    const bool timestamp_ok = s.t_ns <= clock_.now_ns() + seconds_to_ns(kMaxFutureSampleS) &&
                              (!chk.have_any || s.t_ns > chk.last_t_ns);
    chk.have_any = true;
    chk.last_sequence = s.sequence;
    chk.last_t_ns = s.t_ns;
    bool ok = s.valid && timestamp_ok && pose_finite(s.T_ref_tracker);
    if (ok) {
      Eigen::AlignedBox3d box = t->capabilities().workspace_m;
      box.min().array() -= kWorkspaceMarginM;
      box.max().array() += kWorkspaceMarginM;
      ok = box.contains(s.T_ref_tracker.translation());
    }
    if (ok && chk.have_good) {
      const auto plausible = [&s](const TrackerSample& from) {
        const double dt = static_cast<double>(s.t_ns - from.t_ns) * 1e-9;
        const double d = (s.T_ref_tracker.translation() - from.T_ref_tracker.translation()).norm();
        return !(dt > 0.0) || d <= kMaxPlausibleSpeedMPerS * dt;
      };
      if (chk.jumped && plausible(chk.track)) {
        // Still on the track that began with the jump: the hand only once it has held, and then
        // in a frame of its own (the samples before are no history of it).
        chk.track = s;
        ok = s.t_ns - chk.track_since_ns >= seconds_to_ns(kReacquireS);
        if (ok) {
          chk.history_count = 0;
        }
      } else if (!plausible(chk.last_good)) {
        chk.jumped = true;  // a jump (or, after one, a jump again): a new track begins
        chk.track = s;
        chk.track_since_ns = s.t_ns;
        ok = false;
      }
    }
    if (!ok) {
      ++faulty_samples_;
      return kFaultInvalidSample;
    }
    velocity = add_and_estimate_velocity(chk, s);
    chk.last_good = s;
    chk.have_good = true;
    chk.jumped = false;
  } else if (!chk.have_good) {
    return kFaultMissingSample;
  }
  if (now_ns - chk.last_good.t_ns > seconds_to_ns(config_.max_sample_age_s)) {
    faults |= kFaultMissingSample;
  } else {
    accepted = true;
  }
  return faults;
}

Eigen::Vector3d HapticLoop::add_and_estimate_velocity(TrackerCheck& chk,
                                                      const TrackerSample& s) noexcept {
  chk.history_m[static_cast<std::size_t>(chk.history_next)] = s.T_ref_tracker.translation();
  chk.history_ns[static_cast<std::size_t>(chk.history_next)] = s.t_ns;
  chk.history_next = (chk.history_next + 1) % kVelocitySamples;
  chk.history_count = std::min(chk.history_count + 1, kVelocitySamples);
  // The samples within the window, times relative to the newest (in seconds, so that the sums
  // stay small), and their least-squares slope.
  const std::int64_t oldest_ns = s.t_ns - seconds_to_ns(kVelocityWindowS);
  int n = 0;
  double st = 0.0;
  Eigen::Vector3d sp = Eigen::Vector3d::Zero();
  for (int i = 0; i < chk.history_count; ++i) {
    const auto k =
        static_cast<std::size_t>((chk.history_next - 1 - i + kVelocitySamples) % kVelocitySamples);
    if (chk.history_ns[k] < oldest_ns) {
      break;
    }
    ++n;
    st += static_cast<double>(chk.history_ns[k] - s.t_ns) * 1e-9;
    sp += chk.history_m[k] - s.T_ref_tracker.translation();
  }
  if (n < 2) {
    return Eigen::Vector3d::Zero();
  }
  const double t_mean = st / n;
  const Eigen::Vector3d p_mean = sp / n;
  double stt = 0.0;
  Eigen::Vector3d stp = Eigen::Vector3d::Zero();
  for (int i = 0; i < n; ++i) {
    const auto k =
        static_cast<std::size_t>((chk.history_next - 1 - i + kVelocitySamples) % kVelocitySamples);
    const double dt = static_cast<double>(chk.history_ns[k] - s.t_ns) * 1e-9 - t_mean;
    stt += dt * dt;
    stp += dt * (chk.history_m[k] - s.T_ref_tracker.translation() - p_mean);
  }
  return stt > 0.0 ? Eigen::Vector3d(stp / stt) : Eigen::Vector3d::Zero();
}

std::uint32_t HapticLoop::read_glove(int hand, std::int64_t now_ns, bool& fresh) noexcept {
  fresh = false;
  Glove* g = devices_.hands[hand].glove;
  if (g == nullptr) {
    return kFaultNone;
  }
  GloveSample s;
  const bool got = g->read(s);
  if (!g->connected()) {
    return kFaultDisconnected;
  }
  if (!got) {
    return kFaultMissingSample;
  }
  fresh = !glove_have_any_[hand] || s.sequence != glove_sequence_[hand];
  if (fresh) {
    // The clock is read again: a read that blocked has moved time on.
    const bool timestamp_ok = s.t_ns <= clock_.now_ns() + seconds_to_ns(kMaxFutureSampleS) &&
                              (!glove_have_any_[hand] || s.t_ns > glove_last_t_ns_[hand]);
    glove_have_any_[hand] = true;
    glove_sequence_[hand] = s.sequence;
    glove_last_t_ns_[hand] = s.t_ns;
    bool ok = s.valid && timestamp_ok;
    for (double a : s.angles_rad) {
      ok = ok && std::isfinite(a) && std::abs(a) <= kMaxGloveAngleRad;
    }
    if (!ok) {
      ++faulty_samples_;
      return kFaultInvalidSample;
    }
    glove_good_[hand] = s;
  } else if (!glove_good_[hand].valid) {
    return kFaultMissingSample;
  }
  if (now_ns - glove_good_[hand].t_ns > seconds_to_ns(config_.max_glove_sample_age_s)) {
    return kFaultMissingSample;
  }
  return kFaultNone;
}

void HapticLoop::tick(const TickInfo& info) noexcept {
  const std::int64_t now_ns = clock_.now_ns();
  report_ = TickReport{};
  report_.index = info.index;
  report_.t_ns = now_ns;
  report_.overran = info.overran;
  query_.t_ns = now_ns;
  query_.dt_s = dt_s_;

  const std::uint32_t arm = arm_requests_.exchange(0, std::memory_order_acq_rel);

  // 1. Frames and samples.
  for (int h = 0; h < kHands; ++h) {
    PoseWords w;
    if (T_world_ref_[h].try_read(w)) {
      T_world_ref_cached_[h] = from_words(w);
    }
  }
  {
    PoseWords w;
    if (T_world_head_ref_.try_read(w)) {
      T_world_head_ref_cached_ = from_words(w);
    }
  }
  const bool gap = last_tick_ns_ >= 0 && static_cast<double>(now_ns - last_tick_ns_) >
                                              kOverrunGapPeriods * static_cast<double>(runner_.period_ns());
  last_tick_ns_ = now_ns;
  report_.overran = info.overran || gap;
  std::uint32_t common = report_.overran ? kFaultLoopOverrun : kFaultNone;
  for (int h = 0; h < kHands; ++h) {
    HandDevices& dev = devices_.hands[h];
    HandQuery& hq = query_.hands[h];
    HandTickReport& hr = report_.hands[h];
    bool accepted = false;
    Eigen::Vector3d velocity = hq.velocity_world_m_per_s;
    Eigen::Vector3d velocity_ref = T_world_ref_cached_[h].linear().transpose() * velocity;
    hr.faults = read_tracker(dev.wrist, wrist_checks_[h], now_ns, hr.new_wrist_sample, accepted,
                             velocity_ref);
    if (wrist_checks_[h].have_good) {
      hq.T_ref_tracker = wrist_checks_[h].last_good.T_ref_tracker;
      hq.T_world_tracker = T_world_ref_cached_[h] * hq.T_ref_tracker;
      hq.velocity_world_m_per_s = T_world_ref_cached_[h].linear() * velocity_ref;
    }
    hq.tracked = dev.wrist != nullptr && accepted && hr.faults == kFaultNone;
    if (!hq.tracked) {
      hq.velocity_world_m_per_s.setZero();
    }
    hr.glove_faults = read_glove(h, now_ns, hr.new_glove_sample);
    hq.glove_valid = dev.glove != nullptr && hr.glove_faults == kFaultNone;
    if (glove_good_[h].valid) {
      hq.angles_rad = glove_good_[h].angles_rad;
    }
    if (dev.buttons != nullptr) {
      ButtonSample b;
      if (dev.buttons->read(b) && b.valid) {
        buttons_[h] = b;
      }
      hq.buttons = buttons_[h].pressed;
    }
    if (dev.wrist_force != nullptr && !dev.wrist_force->connected()) {
      hr.faults |= kFaultDisconnected;
    }
    if (dev.finger_force != nullptr && !dev.finger_force->connected()) {
      hr.glove_faults |= kFaultDisconnected;
    }
    hr.glove_faults |= finger_write_failed_[h];
    hr.faults |= write_failed_[h];
    // The finger pull depends on where the hand is, so a wrist fault stops the fingers too.
    hr.glove_faults |= hr.faults;
    if (arm & (1U << h)) {
      wrist_guards_[h].request_arm();
      for (auto& g : finger_guards_[h]) {
        g.request_arm();
      }
    }
  }
  if (devices_.head != nullptr) {
    bool fresh = false;
    bool accepted = false;
    Eigen::Vector3d v = Eigen::Vector3d::Zero();
    read_tracker(devices_.head, head_check_, now_ns, fresh, accepted, v);
    query_.head_tracked = accepted;
    if (head_check_.have_good) {
      query_.T_world_head = T_world_head_ref_cached_ * head_check_.last_good.T_ref_tracker;
    }
  }

  // 2. The newest snapshot, with interpolation across a change.
  scene_out_.clear();
  const HapticScene* scene = scenes_ != nullptr ? scenes_->latest() : nullptr;
  if (scene != nullptr) {
    if (now_ns - scene->published_ns > seconds_to_ns(config_.max_snapshot_age_s)) {
      report_.stale_snapshot = true;
      common |= kFaultStaleSnapshot;
    }
    scene->evaluate(query_, contact_, scene_out_);
    const bool changed = scene != scene_ || scene->published_ns != scene_published_ns_;
    if (changed) {
      if (config_.interpolate_snapshots && scene_ != nullptr && have_last_scene_force_) {
        blend_span_ns_ = std::clamp<std::int64_t>(scene->published_ns - scene_published_ns_,
                                                  runner_.period_ns(),
                                                  seconds_to_ns(kMaxInterpolationS));
        blend_start_ns_ = now_ns;
        for (int h = 0; h < kHands; ++h) {
          blend_offset_.hands[h].wrist_n =
              last_scene_force_.hands[h].wrist_n - scene_out_.hands[h].wrist_n;
          for (int f = 0; f < kFingers; ++f) {
            blend_offset_.hands[h].fingers_n[f] =
                last_scene_force_.hands[h].fingers_n[f] - scene_out_.hands[h].fingers_n[f];
          }
        }
      } else {
        blend_span_ns_ = 0;
      }
      scene_ = scene;
      scene_published_ns_ = scene->published_ns;
    }
    if (blend_span_ns_ > 0) {
      const double a =
          static_cast<double>(now_ns - blend_start_ns_) / static_cast<double>(blend_span_ns_);
      if (a >= 1.0) {
        blend_span_ns_ = 0;
      } else {
        const double keep = 1.0 - a;
        for (int h = 0; h < kHands; ++h) {
          const Eigen::Vector3d add = blend_offset_.hands[h].wrist_n * keep;
          if (add.allFinite()) {
            scene_out_.hands[h].wrist_n += add;
          }
          for (int f = 0; f < kFingers; ++f) {
            const double fadd = blend_offset_.hands[h].fingers_n[f] * keep;
            if (std::isfinite(fadd)) {
              scene_out_.hands[h].fingers_n[f] += fadd;
            }
          }
        }
      }
    }
    last_scene_force_ = scene_out_;
    have_last_scene_force_ = true;
  }

  // 3. Compensation, in the actuators' frames.
  comp_out_.clear();
  if (CompensationSource* comp = compensation_.load(std::memory_order_acquire)) {
    comp->add_compensation(query_, comp_out_);
  }

  // 4. Guard and 5. write.
  for (int h = 0; h < kHands; ++h) {
    HandDevices& dev = devices_.hands[h];
    HandTickReport& hr = report_.hands[h];
    hr.faults |= common;
    hr.glove_faults |= common;
    const Eigen::Vector3d cmd =
        T_world_ref_cached_[h].linear().transpose() * scene_out_.hands[h].wrist_n +
        comp_out_.hands[h].wrist_n;
    hr.commanded_ref_n = cmd;
    // Compensation is support the user is braced for: it does not hold back engagement, and the
    // guard's ramp-in brings it in smoothly.
    const Eigen::Vector3d& sent =
        wrist_guards_[h].update(cmd, hr.faults, dt_s_, comp_out_.hands[h].wrist_n);
    hr.sent_ref_n = sent;
    hr.wrist_state = wrist_guards_[h].state();
    write_failed_[h] = kFaultNone;
    if (dev.wrist_force != nullptr && dev.wrist_force->connected()) {
      if (!dev.wrist_force->write(sent, now_ns)) {
        write_failed_[h] = kFaultWriteFailed;
      }
    }
    for (int f = 0; f < kFingers; ++f) {
      const double c = scene_out_.hands[h].fingers_n[f] + comp_out_.hands[h].fingers_n[f];
      hr.fingers_sent_n[f] =
          finger_guards_[h][f].update(FingerForceGuard::Vec(c), hr.glove_faults, dt_s_)(0);
    }
    finger_write_failed_[h] = kFaultNone;
    if (dev.finger_force != nullptr && dev.finger_force->connected()) {
      if (!dev.finger_force->write(hr.fingers_sent_n, now_ns)) {
        finger_write_failed_[h] = kFaultWriteFailed;
      }
    }
  }
  report_.query = &query_;
  if (observer_ != nullptr) {
    observer_->on_tick(report_);
  }
}

HapticLoop::~HapticLoop() {
  shutdown();
}

void HapticLoop::shutdown() noexcept {
  const std::int64_t now_ns = clock_.now_ns();
  for (int h = 0; h < kHands; ++h) {
    wrist_guards_[h].disarm();
    for (auto& g : finger_guards_[h]) {
      g.disarm();
    }
    const HandDevices& dev = devices_.hands[h];
    if (dev.wrist_force != nullptr && dev.wrist_force->connected()) {
      dev.wrist_force->write(Eigen::Vector3d::Zero(), now_ns);
    }
    if (dev.finger_force != nullptr && dev.finger_force->connected()) {
      dev.finger_force->write(FingerForces{}, now_ns);
    }
  }
}

}  // namespace sb::haptics
