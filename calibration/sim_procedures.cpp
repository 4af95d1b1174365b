#include "calibration/sim_procedures.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <numbers>
#include <random>
#include <stdexcept>

#include "calibration/gravity_compensation.h"
#include "haptics/haptic_loop.h"

namespace sb::calibration {
namespace hs = haptics::sim;
using haptics::kHands;

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;
constexpr double kLoopRateHz = 1000.0;
constexpr int kStillTries = 3;

Eigen::Isometry3d pose(const Eigen::Vector3d& p, const Eigen::Matrix3d& r) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = r;
  t.translation() = p;
  return t;
}

double smoothstep(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * (3.0 - 2.0 * x);
}

Eigen::Isometry3d blend(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b, double s) {
  const Eigen::Quaterniond qa(a.linear()), qb(b.linear());
  return pose(a.translation() + s * (b.translation() - a.translation()),
              qa.slerp(s, qb).normalized().toRotationMatrix());
}

std::string fmt_point(const Eigen::Vector3d& p) {
  char buf[96];
  std::snprintf(buf, sizeof(buf), "(%.3f, %.3f, %.3f) m", p.x(), p.y(), p.z());
  return buf;
}

const char* hand_upper(int h) { return h == haptics::kLeftHand ? "LEFT" : "RIGHT"; }

// The virtual user's intent: where each hand and the head should go, moving smoothly, with a
// person's closed loop for precise touches (they feel when they are not yet on the mark).
class Plan final : public hs::UserPlan {
 public:
  explicit Plan(const hs::SimWorkstation* sim) : sim_(sim), base_(hs::rest_targets()) {
    for (int h = 0; h < kHands; ++h) {
      from_[h] = to_[h] = base_.hands[h].T_world_hand;
    }
    head_from_ = head_to_ = base_.T_world_head;
  }

  void move_hand(int h, const Eigen::Isometry3d& target, std::int64_t now_ns, std::int64_t dur_ns,
                 bool precise) {
    from_[h] = commanded(h, now_ns);
    to_[h] = target;
    t0_[h] = now_ns;
    dur_[h] = std::max<std::int64_t>(dur_ns, 1);
    precise_[h] = precise;
    passive_[h] = false;
    correction_[h].setZero();
  }
  void relax(int h) { passive_[h] = true; }
  void move_head(const Eigen::Isometry3d& target, std::int64_t now_ns, std::int64_t dur_ns) {
    head_from_ = head_commanded(now_ns);
    head_to_ = target;
    head_t0_ = now_ns;
    head_dur_ = std::max<std::int64_t>(dur_ns, 1);
  }
  Eigen::Isometry3d true_hand_world(int h) const {
    const auto& truth = sim_->ground_truth();
    return truth.mounts[h].T_world_base *
           pose(truth.arms[h].wrist_base_m, truth.arms[h].orientation_base.toRotationMatrix());
  }

  void targets_at(std::int64_t t_ns, hs::UserTargets& out) const noexcept override {
    out = base_;
    const double dt = last_t_ns_ >= 0 ? static_cast<double>(t_ns - last_t_ns_) * 1e-9 : 0.0;
    last_t_ns_ = t_ns;
    for (int h = 0; h < kHands; ++h) {
      if (passive_[h]) {
        out.hands[h].T_world_hand = true_hand_world(h);
        out.hands[h].relaxed = true;  // a limp arm carries none of its weight
        continue;
      }
      Eigen::Isometry3d t = commanded(h, t_ns);
      if (precise_[h] && t_ns >= t0_[h] + dur_[h]) {
        // Integral correction toward the mark, as a person presses the hand onto it.
        const Eigen::Vector3d err = to_[h].translation() - true_hand_world(h).translation();
        correction_[h] += 8.0 * dt * err;
        if (correction_[h].norm() > 0.05) {
          correction_[h] *= 0.05 / correction_[h].norm();
        }
      }
      t.translation() += correction_[h];
      out.hands[h].T_world_hand = t;
    }
    out.T_world_head = head_commanded(t_ns);
  }

 private:
  Eigen::Isometry3d commanded(int h, std::int64_t t_ns) const {
    return blend(from_[h], to_[h], smoothstep(static_cast<double>(t_ns - t0_[h]) / static_cast<double>(dur_[h])));
  }
  Eigen::Isometry3d head_commanded(std::int64_t t_ns) const {
    return blend(head_from_, head_to_,
                 smoothstep(static_cast<double>(t_ns - head_t0_) / static_cast<double>(head_dur_)));
  }

  const hs::SimWorkstation* sim_;
  hs::UserTargets base_;
  std::array<Eigen::Isometry3d, kHands> from_, to_;
  std::array<std::int64_t, kHands> t0_{0, 0}, dur_{1, 1};
  std::array<bool, kHands> precise_{false, false}, passive_{false, false};
  Eigen::Isometry3d head_from_, head_to_;
  std::int64_t head_t0_ = 0, head_dur_ = 1;
  mutable std::array<Eigen::Vector3d, kHands> correction_{Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()};
  mutable std::int64_t last_t_ns_ = -1;
};

// Records what the loop saw, into storage reserved up front (the observer runs on the loop).
class Recorder final : public haptics::TickObserver {
 public:
  struct Row {
    std::array<Eigen::Isometry3d, kHands> T_ref_tracker;
    std::array<bool, kHands> tracked;
    std::array<Eigen::Vector3d, kHands> sent_ref_n;
    std::array<Eigen::Vector3d, kHands> user_force_n;
    Eigen::Isometry3d T_head_raw;
    bool head_tracked;
  };
  Recorder(const hs::SimWorkstation* sim, std::size_t capacity) : sim_(sim) { rows_.reserve(capacity); }
  void start() {
    rows_.clear();
    recording_ = true;
  }
  void stop() { recording_ = false; }
  const std::vector<Row>& rows() const { return rows_; }

  void on_tick(const haptics::TickReport& r) noexcept override {
    if (!recording_ || r.query == nullptr || rows_.size() == rows_.capacity()) {
      return;
    }
    Row row;
    for (int h = 0; h < kHands; ++h) {
      row.T_ref_tracker[h] = r.query->hands[h].T_ref_tracker;
      row.tracked[h] = r.query->hands[h].tracked;
      row.sent_ref_n[h] = r.hands[h].sent_ref_n;
      row.user_force_n[h] = sim_->ground_truth().arms[h].user_force_base_n;
    }
    row.T_head_raw = r.query->T_world_head;  // the loop's head reference is identity: raw
    row.head_tracked = r.query->head_tracked;
    rows_.push_back(row);
  }

 private:
  const hs::SimWorkstation* sim_;
  std::vector<Row> rows_;
  bool recording_ = false;
};

// Holds each arm's tracker at a set point with a PID controller in the arm's own frame; the
// force it settles to is what holds the arm against gravity. Its output goes through the guard.
class HoldController final : public haptics::CompensationSource {
 public:
  void hold(int h, const Eigen::Vector3d& target, std::int64_t now_ns, std::int64_t dur_ns) {
    from_[h] = active_[h] ? setpoint(h, now_ns) : last_p_[h];
    to_[h] = target;
    t0_[h] = now_ns;
    dur_[h] = std::max<std::int64_t>(dur_ns, 1);
    active_[h] = true;
  }
  void release_all() { active_ = {false, false}; }

  void add_compensation(const haptics::ForceQuery& q, haptics::ForceOutput& out) noexcept override {
    for (int h = 0; h < kHands; ++h) {
      const Eigen::Vector3d p = q.hands[h].T_ref_tracker.translation();
      if (have_p_[h] && q.dt_s > 0.0) {
        const Eigen::Vector3d v = (p - last_p_[h]) / q.dt_s;
        velocity_[h] += 0.15 * (v - velocity_[h]);
      }
      last_p_[h] = p;
      have_p_[h] = true;
      if (!active_[h] || !q.hands[h].tracked) {
        continue;
      }
      const Eigen::Vector3d e = setpoint(h, q.t_ns) - p;
      // Integrate only once the set point has arrived: the lag while moving would wind the
      // integral up, and the relaxed user's damping makes it slow to unwind.
      if (q.t_ns >= t0_[h] + dur_[h]) {
        integral_[h] += kKi * e * q.dt_s;
      }
      if (integral_[h].norm() > kMaxIntegralN) {
        integral_[h] *= kMaxIntegralN / integral_[h].norm();
      }
      out.hands[h].wrist_n += kKp * e - kKd * velocity_[h] + integral_[h];
    }
  }

 private:
  static constexpr double kKp = 900.0;   // N/m
  static constexpr double kKd = 10.0;    // N s/m (the relaxed user adds about 35)
  static constexpr double kKi = 6000.0;  // N/(m s)
  static constexpr double kMaxIntegralN = 40.0;

  Eigen::Vector3d setpoint(int h, std::int64_t t_ns) const {
    const double s = smoothstep(static_cast<double>(t_ns - t0_[h]) / static_cast<double>(dur_[h]));
    return from_[h] + s * (to_[h] - from_[h]);
  }

  std::array<bool, kHands> active_{false, false};
  std::array<bool, kHands> have_p_{false, false};
  std::array<Eigen::Vector3d, kHands> from_{Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()};
  std::array<Eigen::Vector3d, kHands> to_{Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()};
  std::array<std::int64_t, kHands> t0_{0, 0}, dur_{1, 1};
  std::array<Eigen::Vector3d, kHands> last_p_{Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()};
  std::array<Eigen::Vector3d, kHands> velocity_{Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()};
  std::array<Eigen::Vector3d, kHands> integral_{Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()};
};

Eigen::Isometry3d mean_pose(const std::vector<Eigen::Isometry3d>& poses) {
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  Eigen::Vector4d q = Eigen::Vector4d::Zero();
  const Eigen::Quaterniond ref(poses.front().linear());
  for (const auto& p : poses) {
    t += p.translation();
    Eigen::Quaterniond qi(p.linear());
    if (qi.dot(ref) < 0) {
      qi.coeffs() *= -1.0;
    }
    q += qi.coeffs();
  }
  Eigen::Quaterniond qm;
  qm.coeffs() = q.normalized();
  return pose(t / static_cast<double>(poses.size()), qm.toRotationMatrix());
}

// How far the mean position of a window's second half is from its first half's: a hand still
// drifting onto its mark (an arm still learning its load, say) scatters little within one short
// window and yet moves.
double drift_m(const std::vector<Eigen::Isometry3d>& poses) {
  const std::size_t half = poses.size() / 2;
  if (half == 0) {
    return 0.0;
  }
  Eigen::Vector3d first = Eigen::Vector3d::Zero();
  Eigen::Vector3d second = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < half; ++i) {
    first += poses[i].translation();
    second += poses[poses.size() - half + i].translation();
  }
  return (second - first).norm() / static_cast<double>(half);
}

double scatter_m(const std::vector<Eigen::Isometry3d>& poses, const Eigen::Vector3d& mean) {
  double sum = 0.0;
  for (const auto& p : poses) {
    sum += (p.translation() - mean).squaredNorm();
  }
  return std::sqrt(sum / static_cast<double>(poses.size()));
}

Eigen::Matrix3d random_turn(std::mt19937_64& rng, double max_rad) {
  std::normal_distribution<double> n(0.0, 1.0);
  std::uniform_real_distribution<double> u(0.3, 1.0);
  const Eigen::Vector3d axis = Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
  return Eigen::AngleAxisd(max_rad * u(rng), axis).toRotationMatrix();
}

std::string hex_hash(const std::vector<double>& values) {
  std::uint64_t h = 1469598103934665603ULL;
  for (const double v : values) {
    std::uint64_t bits = 0;
    static_assert(sizeof(bits) == sizeof(v));
    std::memcpy(&bits, &v, sizeof(bits));
    for (int i = 0; i < 8; ++i) {
      h ^= (bits >> (8 * i)) & 0xFFU;
      h *= 1099511628211ULL;
    }
  }
  char buf[20];
  std::snprintf(buf, sizeof(buf), "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

void push_pose(std::vector<double>& v, const Eigen::Isometry3d& t) {
  for (int i = 0; i < 16; ++i) {
    v.push_back(t.matrix()(i / 4, i % 4));
  }
}

}  // namespace

std::vector<Eigen::Vector3d> ProcedureOptions::default_reference_points() {
  // Comfortably inside both arms' reach (not stretched out, where the linkage is stiff and
  // slow), in two depths so that the rotation is well determined.
  return {{-0.12, -0.1, 0.3}, {0.12, -0.1, 0.3}, {0.12, 0.05, 0.3},
          {-0.12, 0.05, 0.3}, {-0.08, 0.12, 0.18}, {0.08, 0.12, 0.18}};
}

std::array<Eigen::Vector3d, 4> ProcedureOptions::default_screen_corners() {
  // A 0.35 m x 0.216 m table surface in reach of the right arm, tilted toward the user.
  return {Eigen::Vector3d(-0.05, -0.12, 0.35), Eigen::Vector3d(0.3, -0.12, 0.35),
          Eigen::Vector3d(0.3, 0.0, 0.17), Eigen::Vector3d(-0.05, 0.0, 0.17)};
}

GridSpec ProcedureOptions::default_gravity_grid() {
  GridSpec g;
  g.min_m = {-0.18, -0.35, 0.15};
  g.max_m = {0.18, -0.05, 0.42};
  g.nodes = {7, 6, 6};
  return g;
}

std::map<std::string, DeviceIdentity> sim_identities(const hs::SimConfig& config) {
  std::map<std::string, DeviceIdentity> ids;
  // The simulator's devices always carry the same serials; what differs between workstations
  // is how the trackers are mounted.
  const std::string serial = "SIM";
  for (int h = 0; h < kHands; ++h) {
    std::vector<double> v;
    push_pose(v, config.mounts[static_cast<std::size_t>(h)].T_world_base);
    push_pose(v, config.mounts[static_cast<std::size_t>(h)].T_wrist_tracker);
    const std::string side = haptics::hand_name(h);
    ids[side] = {"sim." + side + ".wrist_tracker", serial + "-" + side, hex_hash(v)};
  }
  std::vector<double> v;
  push_pose(v, config.T_world_head_ref);
  push_pose(v, config.T_head_tracker);
  ids["head"] = {"sim.head_tracker", serial + "-head", hex_hash(v)};
  return ids;
}

// The procedures' plan places the wrists (its marks and comfort points are wrist points, its
// corrections follow the true wrist), so their virtual user puts the wrist, not the tracker, at
// its targets.
hs::SimConfig wrist_placing(hs::SimConfig c) {
  c.user.places_tracker = false;
  return c;
}

class SimCalibrationSession::Impl {
 public:
  Impl(const hs::SimConfig& config, const ProcedureOptions& options, Guidance guidance)
      : config_(config),
        opt_(options),
        guide_(std::move(guidance)),
        sim_(clock_, wrist_placing(config)),
        plan_(&sim_),
        recorder_(&sim_, static_cast<std::size_t>(std::max(options.window_s, options.gravity_window_s) * kLoopRateHz) + 16),
        rng_(options.seed) {
    if (opt_.reference_points_m.size() < 3 || opt_.touches_per_point < 1 || opt_.window_s <= 0 ||
        opt_.settle_s < 0 || !(opt_.rest_wait_s >= 0) || opt_.joins < 0 || opt_.head_touches < 0) {
      throw std::invalid_argument("calibration procedure: expected >= 3 reference points, >= 1 touch each, a positive window, no negative waits");
    }
    sim_.set_plan(&plan_);
    haptics::HapticLoopConfig lc;
    lc.rate_hz = kLoopRateHz;
    lc.arm_on_start = true;
    loop_ = std::make_unique<haptics::HapticLoop>(clock_, sim_.devices(), lc);
    loop_->set_observer(&recorder_);
    run_s(0.5);  // the guard ramps in
  }

  void say(const std::string& line) {
    if (guide_) guide_(line);
  }
  void run_s(double s) { loop_->run(static_cast<std::uint64_t>(std::llround(s * kLoopRateHz))); }
  std::int64_t now() const { return clock_.now_ns(); }
  std::int64_t ns(double s) const { return static_cast<std::int64_t>(s * 1e9); }

  // Runs a window and returns the rows; false when a tracker was lost or the hands moved
  // (scattered by more than max_still_std_m, or drifted by more than max_still_drift_m).
  bool still_window(double window_s, const std::array<bool, kHands>& hands, bool head,
                    std::vector<Recorder::Row>& rows, double& worst_scatter, double& worst_drift) {
    recorder_.start();
    run_s(window_s);
    recorder_.stop();
    rows = recorder_.rows();
    worst_scatter = 0.0;
    worst_drift = 0.0;
    if (rows.empty()) return false;
    const auto judge = [&](const std::vector<Eigen::Isometry3d>& poses) {
      worst_scatter = std::max(worst_scatter, scatter_m(poses, mean_pose(poses).translation()));
      worst_drift = std::max(worst_drift, drift_m(poses));
    };
    for (int h = 0; h < kHands; ++h) {
      if (!hands[h]) continue;
      std::vector<Eigen::Isometry3d> poses;
      for (const auto& r : rows) {
        if (!r.tracked[h]) return false;
        poses.push_back(r.T_ref_tracker[h]);
      }
      judge(poses);
    }
    if (head) {
      std::vector<Eigen::Isometry3d> poses;
      for (const auto& r : rows) {
        if (!r.head_tracked) return false;
        poses.push_back(r.T_head_raw);
      }
      judge(poses);
    }
    return worst_scatter <= opt_.max_still_std_m && worst_drift <= opt_.max_still_drift_m;
  }

  // Settles, waits up to rest_wait_s for a still window, then retakes the sample up to
  // kStillTries times, asking the person to hold still.
  std::optional<RegistrationError> still_sample(const std::array<bool, kHands>& hands, bool head,
                                                std::array<Eigen::Isometry3d, kHands>& out,
                                                Eigen::Isometry3d& head_out) {
    run_s(opt_.settle_s);
    double waited_s = 0.0;
    for (int attempt = 0; attempt < kStillTries;) {
      std::vector<Recorder::Row> rows;
      double scatter = 0.0;
      double drift = 0.0;
      const bool still = still_window(opt_.window_s, hands, head, rows, scatter, drift);
      if (!still && waited_s < opt_.rest_wait_s) {
        waited_s += opt_.window_s;  // still coming to rest: no word yet
        ++rest_windows_;
        continue;
      }
      ++attempt;
      if (still) {
        for (int h = 0; h < kHands; ++h) {
          if (!hands[h]) continue;
          std::vector<Eigen::Isometry3d> poses;
          for (const auto& r : rows) poses.push_back(r.T_ref_tracker[h]);
          out[h] = mean_pose(poses);
        }
        if (head) {
          std::vector<Eigen::Isometry3d> poses;
          for (const auto& r : rows) poses.push_back(r.T_head_raw);
          head_out = mean_pose(poses);
        }
        return std::nullopt;
      }
      ++retaken_;
      say("  hold still (the tracker scattered by " + std::to_string(scatter * 1000.0) +
          " mm and drifted by " + std::to_string(drift * 1000.0) +
          " mm during the sample, or was lost); taking it again");
    }
    return RegistrationError{"hands not still: three samples in a row scattered by more than " +
                             std::to_string(opt_.max_still_std_m * 1000.0) + " mm, drifted by more than " +
                             std::to_string(opt_.max_still_drift_m * 1000.0) +
                             " mm or lost tracking; rest the elbow and hold the hand still on the mark"};
  }

  std::optional<RegistrationError> registration(Calibration& c, RegistrationReport* report) {
    retaken_ = 0;
    rest_windows_ = 0;
    std::vector<TouchSample> touches[kHands];
    const auto rest = hs::rest_targets();
    const double turn = opt_.wrist_turn_deg * kDeg;
    say("Registration: touch each reference mark with each hand, " + std::to_string(opt_.touches_per_point) +
        " times, turning the wrist differently each time.");
    for (int rep = 0; rep < opt_.touches_per_point; ++rep) {
      for (std::size_t i = 0; i < opt_.reference_points_m.size(); ++i) {
        for (int h = 0; h < kHands; ++h) {
          const Eigen::Vector3d& p = opt_.reference_points_m[i];
          say("Touch reference mark " + std::to_string(i + 1) + " at " + fmt_point(p) + " with your " +
              hand_upper(h) + " hand (touch " + std::to_string(rep + 1) + " of " +
              std::to_string(opt_.touches_per_point) + "), then hold still.");
          const int other = 1 - h;
          plan_.move_hand(other, rest.hands[other].T_world_hand, now(), ns(opt_.move_s), false);
          plan_.move_hand(h, pose(p, random_turn(rng_, turn)), now(), ns(opt_.move_s), true);
          std::array<bool, kHands> which{};
          which[h] = true;
          std::array<Eigen::Isometry3d, kHands> got;
          Eigen::Isometry3d unused;
          if (auto err = still_sample(which, false, got, unused)) return err;
          touches[h].push_back({got[h], p});
        }
      }
    }
    std::vector<JoinSample> joins;
    std::uniform_real_distribution<double> ux(-0.1, 0.1), uy(-0.05, 0.1), uz(0.2, 0.32);
    say("Now join both hands (palms together) at " + std::to_string(opt_.joins) + " places, holding still at each.");
    for (int j = 0; j < opt_.joins; ++j) {
      const Eigen::Vector3d p(ux(rng_), uy(rng_), uz(rng_));
      say("Join your hands at " + fmt_point(p) + " and hold still.");
      for (int h = 0; h < kHands; ++h) {
        plan_.move_hand(h, pose(p, random_turn(rng_, turn)), now(), ns(opt_.move_s), true);
      }
      std::array<Eigen::Isometry3d, kHands> got;
      Eigen::Isometry3d unused;
      if (auto err = still_sample({true, true}, false, got, unused)) return err;
      joins.push_back({got[0], got[1]});
    }
    // The head: the right hand touches the HMD's marker at several head poses.
    std::vector<HeadTouchSample> head_touches;
    say("Head: touch the marker on the front of the HMD, with the hand named each time, while you turn your head as asked.");
    std::uniform_real_distribution<double> uh(-0.1, 0.1);  // the user leans as well as turns
    for (int k = 0; k < opt_.head_touches; ++k) {
      const Eigen::Isometry3d head =
          pose(rest.T_world_head.translation() + Eigen::Vector3d(uh(rng_), uh(rng_), uh(rng_)),
               random_turn(rng_, opt_.head_turn_deg * kDeg));
      // Alternate the hands: their small registration errors differ, and the head averages them.
      const int h = k % 2;
      say("Head pose " + std::to_string(k + 1) + " of " + std::to_string(opt_.head_touches) +
          ": turn your head, touch the marker with your " + hand_upper(h) + " hand, hold still.");
      plan_.move_head(head, now(), ns(opt_.move_s));
      plan_.move_hand(1 - h, rest.hands[1 - h].T_world_hand, now(), ns(opt_.move_s), false);
      plan_.move_hand(h, pose(head * opt_.head_marker_m, random_turn(rng_, turn)), now(), ns(opt_.move_s), true);
      std::array<Eigen::Isometry3d, kHands> got;
      Eigen::Isometry3d head_raw;
      std::array<bool, kHands> which{};
      which[h] = true;
      if (auto err = still_sample(which, true, got, head_raw)) return err;
      head_touches.push_back({head_raw, got[h], h});
    }
    WorkstationRegistrationResult all;
    if (opt_.head_touches > 0) {
      if (auto err = register_workstation(touches[0], touches[1], joins, head_touches, all)) return err;
      c.trackers["head"] = all.head;
    } else if (auto err = register_two_hands(touches[0], touches[1], joins, all.hands)) {
      return err;
    }
    const RegistrationResult& hands = all.hands;
    say("Registered: rms residual " + std::to_string(hands.rms_m * 1000.0) + " mm, largest " +
        std::to_string(hands.max_m * 1000.0) + " mm.");
    // Back to rest.
    plan_.move_head(rest.T_world_head, now(), ns(opt_.move_s));
    for (int h = 0; h < kHands; ++h) {
      plan_.move_hand(h, rest.hands[h].T_world_hand, now(), ns(opt_.move_s), false);
    }
    run_s(opt_.move_s);

    c.trackers["left"] = hands.left;
    c.trackers["right"] = hands.right;
    c.registration_rms_m = hands.rms_m;
    c.registration_max_m = hands.max_m;
    for (const auto& [k, id] : sim_identities(config_)) c.devices[k] = id;
    if (report) {
      report->hands = hands;
      report->head_residuals_m = all.head_residuals_m;
      report->retaken_samples = retaken_;
      report->rest_windows = rest_windows_;
    }
    return std::nullopt;
  }

  std::optional<RegistrationError> screen(Calibration& c) {
    const auto it = c.trackers.find("right");
    if (it == c.trackers.end()) {
      return RegistrationError{"screen: the right hand is not registered yet; run the registration procedure first"};
    }
    static const char* names[4] = {"lower-left", "lower-right", "upper-right", "upper-left"};
    std::vector<Eigen::Vector3d> corners;
    say("Screen: touch the four corners of the screen with your RIGHT hand, in order.");
    for (int i = 0; i < 4; ++i) {
      say(std::string("Touch the ") + names[i] + " corner of the screen and hold still.");
      plan_.move_hand(1, pose(opt_.screen_corners_m[static_cast<std::size_t>(i)], random_turn(rng_, opt_.wrist_turn_deg * kDeg)),
                      now(), ns(opt_.move_s), true);
      std::array<Eigen::Isometry3d, kHands> got;
      Eigen::Isometry3d unused;
      if (auto err = still_sample({false, true}, false, got, unused)) return err;
      corners.push_back(it->second.T_world_base * (got[1] * it->second.p_tracker));
    }
    plan_.move_hand(1, hs::rest_targets().hands[1].T_world_hand, now(), ns(opt_.move_s), false);
    run_s(opt_.move_s);
    ScreenRectangle rect;
    if (auto err = register_screen(corners, rect)) return err;
    c.screen = rect;
    say("Screen registered: " + std::to_string(rect.width_m) + " m x " + std::to_string(rect.height_m) + " m.");
    return std::nullopt;
  }

  void gravity(Calibration& c) {
    const GridSpec& g = opt_.gravity_grid;
    say("Gravity compensation: relax both arms and let the exoskeleton move them over the workspace (" +
        std::to_string(g.nodes.prod()) + " places per arm).");
    for (int h = 0; h < kHands; ++h) plan_.relax(h);
    loop_->set_compensation(&hold_);
    const Eigen::Vector3d step = (g.max_m - g.min_m).cwiseQuotient((g.nodes.array() - 1).cast<double>().matrix());
    std::vector<Eigen::Vector3d> values[kHands];
    for (auto& v : values) v.assign(static_cast<std::size_t>(g.nodes.prod()), Eigen::Vector3d::Zero());
    // Serpentine order keeps every move short.
    for (int k = 0; k < g.nodes.z(); ++k) {
      for (int jj = 0; jj < g.nodes.y(); ++jj) {
        const int j = (k % 2 == 0) ? jj : g.nodes.y() - 1 - jj;
        for (int ii = 0; ii < g.nodes.x(); ++ii) {
          const int i = ((k * g.nodes.y() + jj) % 2 == 0) ? ii : g.nodes.x() - 1 - ii;
          const Eigen::Vector3d p = g.min_m + step.cwiseProduct(Eigen::Vector3d(i, j, k));
          for (int h = 0; h < kHands; ++h) hold_.hold(h, p, now(), ns(0.15));
          run_s(opt_.gravity_settle_s);
          recorder_.start();
          run_s(opt_.gravity_window_s);
          recorder_.stop();
          for (int h = 0; h < kHands; ++h) {
            Eigen::Vector3d sum = Eigen::Vector3d::Zero();
            for (const auto& r : recorder_.rows()) sum += r.sent_ref_n[h];
            values[h][static_cast<std::size_t>((k * g.nodes.y() + j) * g.nodes.x() + i)] =
                sum / static_cast<double>(std::max<std::size_t>(1, recorder_.rows().size()));
          }
        }
      }
    }
    hold_.release_all();
    loop_->set_compensation(nullptr);
    const auto rest = hs::rest_targets();
    for (int h = 0; h < kHands; ++h) plan_.move_hand(h, rest.hands[h].T_world_hand, now(), ns(opt_.move_s), false);
    run_s(opt_.move_s + opt_.settle_s);
    for (int h = 0; h < kHands; ++h) {
      c.gravity.insert_or_assign(haptics::hand_name(h), GravityField(g, std::move(values[h])));
    }
    for (const auto& [k, id] : sim_identities(config_)) c.devices[k] = id;
    say("Gravity compensation measured.");
  }

  ComfortReport comfort(const Calibration& c, int hand, int points) {
    ComfortReport out;
    const GridSpec& g = opt_.gravity_grid;
    const auto field_of = [&](const char* key) {
      const auto it = c.gravity.find(key);
      return it == c.gravity.end() ? GravityField() : it->second;
    };
    GravityCompensation comp(field_of("left"), field_of("right"));
    std::uniform_real_distribution<double> u(0.0, 1.0);
    const auto& truth = sim_.ground_truth();
    const Eigen::Isometry3d T_world_base = truth.mounts[static_cast<std::size_t>(hand)].T_world_base;
    // Wrist points a few centimetres inside the grid, so the tracker stays inside it.
    const Eigen::Vector3d margin = Eigen::Vector3d::Constant(0.035);
    const Eigen::Vector3d lo = g.min_m + margin, hi = g.max_m - margin;
    double sum_without = 0, sum_with = 0;
    EffortFigure& e = out.effort;
    for (int n = 0; n < points; ++n) {
      const Eigen::Vector3d p_base = lo + (hi - lo).cwiseProduct(Eigen::Vector3d(u(rng_), u(rng_), u(rng_)));
      // The hand held as during the measurement (the rest orientation), so that the tracker
      // sits where it sat then relative to the wrist.
      const Eigen::Isometry3d target = pose(T_world_base * p_base, Eigen::Matrix3d::Identity());
      double effort[2] = {0, 0};
      for (int with = 0; with < 2; ++with) {
        loop_->set_compensation(with ? &comp : nullptr);
        plan_.move_hand(hand, target, now(), ns(opt_.move_s), false);
        run_s(opt_.move_s + opt_.settle_s);
        recorder_.start();
        run_s(opt_.window_s);
        recorder_.stop();
        Eigen::Vector3d sum = Eigen::Vector3d::Zero();
        for (const auto& r : recorder_.rows()) sum += r.user_force_n[static_cast<std::size_t>(hand)];
        effort[with] = (sum / static_cast<double>(std::max<std::size_t>(1, recorder_.rows().size()))).norm();
      }
      sum_without += effort[0];
      sum_with += effort[1];
      e.max_without_n = std::max(e.max_without_n, effort[0]);
      e.max_with_n = std::max(e.max_with_n, effort[1]);
      if (effort[0] > 1e-9) e.min_reduction = std::min(e.min_reduction, 1.0 - effort[1] / effort[0]);
    }
    loop_->set_compensation(nullptr);
    out.points = points;
    if (points > 0) {
      e.mean_without_n = sum_without / points;
      e.mean_with_n = sum_with / points;
    }
    return out;
  }

  hs::SimConfig config_;
  ProcedureOptions opt_;
  Guidance guide_;
  haptics::VirtualClock clock_;
  hs::SimWorkstation sim_;
  Plan plan_;
  Recorder recorder_;
  HoldController hold_;
  std::unique_ptr<haptics::HapticLoop> loop_;
  std::mt19937_64 rng_;
  int retaken_ = 0;
  int rest_windows_ = 0;
};

SimCalibrationSession::SimCalibrationSession(const hs::SimConfig& config, const ProcedureOptions& options,
                                             Guidance guidance)
    : impl_(std::make_unique<Impl>(config, options, std::move(guidance))) {}
SimCalibrationSession::~SimCalibrationSession() = default;

std::optional<RegistrationError> SimCalibrationSession::registration(Calibration& c, RegistrationReport* r) {
  return impl_->registration(c, r);
}
std::optional<RegistrationError> SimCalibrationSession::screen(Calibration& c) { return impl_->screen(c); }
void SimCalibrationSession::gravity(Calibration& c) { impl_->gravity(c); }
ComfortReport SimCalibrationSession::comfort(const Calibration& c, int hand, int points) {
  return impl_->comfort(c, hand, points);
}
std::map<std::string, DeviceIdentity> SimCalibrationSession::identities() const {
  return sim_identities(impl_->config_);
}
const hs::SimWorkstation& SimCalibrationSession::workstation() const { return impl_->sim_; }

}  // namespace sb::calibration
