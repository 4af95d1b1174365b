// The haptic loop: at a fixed rate (1 kHz default, up to 4 kHz) on a given clock it
//   1. reads every device and checks each sample (missing, stale, NaN, out of the workspace,
//      implausible jump, timestamp jump, disconnect); a faulty sample never reaches the scene,
//   2. evaluates the active force source, the newest published HapticScene (wait-free), and
//      interpolates across a snapshot change so that the force never steps (seed 000, 4.6),
//   3. adds compensation forces from a pluggable CompensationSource (gravity compensation),
//   4. passes every force through its actuator's ForceGuard, whose watchdog sees the faults of
//      step 1, loop overruns (TickInfo::overran) and stale snapshots,
//   5. writes the forces.
//
// Threading: run() / tick() on the loop's thread only; they never block (except waiting for
// the next tick), allocate, lock or throw. request_arm(), request_stop(), set_T_world_ref()
// and set_compensation() may be called from any thread. Construction and set_scenes() happen
// before run().
#pragma once

#include <Eigen/Geometry>
#include <array>
#include <atomic>
#include <cstdint>

#include "haptics/devices/workstation.h"
#include "haptics/force_guard.h"
#include "haptics/haptic_scene.h"
#include "haptics/runtime/latest_value.h"
#include "haptics/runtime/loop_runner.h"

namespace sb::haptics {

// Sample checks, each a named constant tested in tests/haptics/test_haptic_loop.cpp.
// A tracker or glove sample older than this counts as missing (frozen devices land here).
inline constexpr double kDefaultMaxSampleAgeS = 0.010;
// Gloves sample slower (CyberGlove: 90-150 Hz), so their samples may be older.
inline constexpr double kDefaultMaxGloveSampleAgeS = 0.050;
// A snapshot older than this is stale.
inline constexpr double kDefaultMaxSnapshotAgeS = 0.100;
// Faster apparent motion between two samples is a tracking glitch, not a hand.
inline constexpr double kMaxPlausibleSpeedMPerS = 10.0;
// After such a jump the samples that follow it (a track of their own: each within the plausible
// speed of the one before) are accepted only once that track has held for this long; a sample
// back within the plausible speed of the last good one is accepted at once. (Measured from the
// last good sample alone, an offset that persists looked plausible once enough time had passed:
// a 0.3 m glitch was taken for the hand after 30 ms.)
inline constexpr double kReacquireS = 0.25;
// A hand's velocity is the least-squares slope of its good samples over this much time (at most
// kVelocitySamples of them): the difference of two samples 1 ms apart turns 0.05 mm of tracker
// noise into 0.07 m/s, which reversed the rake's cutting direction and the sander's friction
// from tick to tick (forces chattering at the slew limit); over 20 ms it is about 0.002 m/s,
// 10 ms behind the newest sample.
inline constexpr double kVelocityWindowS = 0.020;
inline constexpr int kVelocitySamples = 64;
// Samples further than this outside the declared workspace are out of range.
inline constexpr double kWorkspaceMarginM = 0.05;
// Glove angles beyond +-this are out of range.
inline constexpr double kMaxGloveAngleRad = 3.2;
// A sample timestamp more than this ahead of the loop clock is a timestamp jump.
inline constexpr double kMaxFutureSampleS = 0.001;
// Bounds of the interpolation window across a snapshot change.
inline constexpr double kMaxInterpolationS = 0.1;
// A gap of more than this many periods between two ticks is an overrun even when the caller's
// schedule did not report one.
inline constexpr double kOverrunGapPeriods = 2.0;
// Allowed loop rates.
inline constexpr double kMinLoopRateHz = 100.0;
inline constexpr double kMaxLoopRateHz = 4000.0;

struct HapticLoopConfig {
  double rate_hz = 1000.0;
  WaitStrategy wait = WaitStrategy::kSleepThenSpin;
  double max_sample_age_s = kDefaultMaxSampleAgeS;
  double max_glove_sample_age_s = kDefaultMaxGloveSampleAgeS;
  double max_snapshot_age_s = kDefaultMaxSnapshotAgeS;
  // Configured limits per actuator; <= 0: the device's rating. Ratings come from capabilities.
  double wrist_limit_n = 0.0;
  double finger_limit_n = 0.0;
  double slew_rate_n_per_s = kDefaultSlewRateNPerS;
  double ramp_in_s = kDefaultRampInS;
  bool interpolate_snapshots = true;
  bool arm_on_start = false;  // request_arm() for every actuator before the first tick
};

// What one tick saw and did, for observers (recorders, tests, telemetry).
struct HandTickReport {
  std::uint32_t faults = 0;        // wrist path faults this tick
  std::uint32_t glove_faults = 0;  // finger path faults this tick
  bool new_wrist_sample = false;
  bool new_glove_sample = false;
  GuardState wrist_state = GuardState::kDisarmed;
  Eigen::Vector3d commanded_ref_n = Eigen::Vector3d::Zero();  // before the guard
  Eigen::Vector3d sent_ref_n = Eigen::Vector3d::Zero();       // after the guard, as written
  FingerForces fingers_sent_n{};
};

struct TickReport {
  std::uint64_t index = 0;
  std::int64_t t_ns = 0;
  bool overran = false;
  bool stale_snapshot = false;
  const ForceQuery* query = nullptr;  // valid during on_tick only
  std::array<HandTickReport, kHands> hands{};
};

class TickObserver {
 public:
  virtual ~TickObserver() = default;
  // On the loop thread, after the writes; must keep the loop's promises.
  virtual void on_tick(const TickReport& report) noexcept = 0;
};

class HapticLoop {
 public:
  // Throws std::invalid_argument for a rate outside [kMinLoopRateHz, kMaxLoopRateHz] or limits
  // above a device's rating.
  HapticLoop(Clock& clock, const WorkstationDevices& devices, const HapticLoopConfig& config);
  // Calls shutdown(): the devices must outlive the loop (it holds pointers to them).
  ~HapticLoop();
  HapticLoop(const HapticLoop&) = delete;
  HapticLoop& operator=(const HapticLoop&) = delete;

  // Stops every actuator at once: each guard is disarmed (output zero) and zero force is written
  // to every connected wrist and finger actuator. The end of a session, normal or not (the
  // destructor calls it, so an exception unwinding past the loop stops the forces too); after
  // it the loop sends only zero until re-armed. On the loop's thread, or after it stopped.
  void shutdown() noexcept;

  void set_scenes(SnapshotExchange<HapticScene>* scenes) noexcept { scenes_ = scenes; }
  void set_observer(TickObserver* observer) noexcept { observer_ = observer; }
  // Any thread. nullptr removes it.
  void set_compensation(CompensationSource* source) noexcept {
    compensation_.store(source, std::memory_order_release);
  }
  // Any thread: the transform from a tracker's reference frame into the world frame.
  void set_T_world_ref(int hand, const Eigen::Isometry3d& T_world_ref) noexcept;
  void set_T_world_head_ref(const Eigen::Isometry3d& T_world_ref) noexcept;

  // Any thread: re-arm the actuators of one hand (or both with hand = -1); they wait for a small
  // command and ramp in.
  void request_arm(int hand = -1) noexcept;
  void request_stop() noexcept { runner_.request_stop(); }

  // Runs until request_stop() or max_ticks ticks (0: no limit).
  void run(std::uint64_t max_ticks = 0);
  // One tick, for callers that own the schedule.
  void tick(const TickInfo& info) noexcept;

  const LoopRunner& runner() const noexcept { return runner_; }
  LoopSummary summary() const noexcept { return runner_.summary(); }
  const TickReport& last_report() const noexcept { return report_; }
  const WristForceGuard& wrist_guard(int hand) const noexcept { return wrist_guards_[hand]; }
  const FingerForceGuard& finger_guard(int hand, int finger) const noexcept {
    return finger_guards_[hand][finger];
  }
  std::uint64_t faulty_samples() const noexcept { return faulty_samples_; }
  std::int64_t period_ns() const noexcept { return runner_.period_ns(); }

 private:
  struct PoseWords {
    std::array<double, 16> m{};
  };
  struct TrackerCheck {
    TrackerSample last_good{};
    bool have_good = false;
    // A jump was rejected since last_good: the newest sample of the track that began with it,
    // and when that track began (kReacquireS).
    bool jumped = false;
    TrackerSample track{};
    std::int64_t track_since_ns = 0;
    // The newest good samples' positions and times (a ring), for the velocity.
    std::array<Eigen::Vector3d, kVelocitySamples> history_m{};
    std::array<std::int64_t, kVelocitySamples> history_ns{};
    int history_next = 0;
    int history_count = 0;
    std::uint64_t last_sequence = 0;
    bool have_any = false;
    std::int64_t last_t_ns = 0;
  };
  std::uint32_t read_tracker(Tracker* t, TrackerCheck& chk, std::int64_t now_ns, bool& fresh,
                             bool& accepted, Eigen::Vector3d& velocity) noexcept;
  std::uint32_t read_glove(int hand, std::int64_t now_ns, bool& fresh) noexcept;
  // Adds a good sample to chk's history and returns the velocity over kVelocityWindowS (zero
  // with a single sample there).
  static Eigen::Vector3d add_and_estimate_velocity(TrackerCheck& chk,
                                                   const TrackerSample& s) noexcept;
  static PoseWords to_words(const Eigen::Isometry3d& T) noexcept;
  static Eigen::Isometry3d from_words(const PoseWords& w) noexcept;

  Clock& clock_;
  WorkstationDevices devices_;
  HapticLoopConfig config_;
  LoopRunner runner_;
  double dt_s_;
  SnapshotExchange<HapticScene>* scenes_ = nullptr;
  TickObserver* observer_ = nullptr;
  std::atomic<CompensationSource*> compensation_{nullptr};
  std::atomic<std::uint32_t> arm_requests_{0};
  std::array<SeqLock<PoseWords>, kHands> T_world_ref_;
  SeqLock<PoseWords> T_world_head_ref_;
  std::array<Eigen::Isometry3d, kHands> T_world_ref_cached_{Eigen::Isometry3d::Identity(),
                                                            Eigen::Isometry3d::Identity()};
  Eigen::Isometry3d T_world_head_ref_cached_ = Eigen::Isometry3d::Identity();

  std::array<WristForceGuard, kHands> wrist_guards_;
  std::array<std::array<FingerForceGuard, kFingers>, kHands> finger_guards_;
  std::array<TrackerCheck, kHands> wrist_checks_{};
  TrackerCheck head_check_{};
  std::array<GloveSample, kHands> glove_good_{};
  std::array<std::uint64_t, kHands> glove_sequence_{};
  std::array<bool, kHands> glove_have_any_{};
  std::array<std::int64_t, kHands> glove_last_t_ns_{};
  std::array<ButtonSample, kHands> buttons_{};
  std::array<std::uint32_t, kHands> write_failed_{};         // the wrist's, for the next tick
  std::array<std::uint32_t, kHands> finger_write_failed_{};  // the fingers' (a glove-path fault)

  // Snapshot interpolation: the force that the previous snapshot gave fades out linearly.
  const HapticScene* scene_ = nullptr;
  std::int64_t scene_published_ns_ = 0;
  std::int64_t blend_start_ns_ = 0;
  std::int64_t blend_span_ns_ = 0;
  ForceOutput blend_offset_{};
  ForceOutput last_scene_force_{};
  bool have_last_scene_force_ = false;

  ForceQuery query_{};
  ContactState contact_{};
  ForceOutput scene_out_{};
  ForceOutput comp_out_{};
  TickReport report_{};
  std::uint64_t faulty_samples_ = 0;
  std::int64_t last_tick_ns_ = -1;
};

}  // namespace sb::haptics
