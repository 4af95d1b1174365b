// A simulated workstation, a haptic loop on the virtual clock and a scene publisher for the
// haptics tests. The scene is a function of the query (tests may use std::function here; real
// scenes never allocate).
#pragma once

#include <functional>
#include <memory>
#include <vector>

#include "haptics/haptic_loop.h"
#include "haptics/runtime/loop_runner.h"
#include "haptics/sim/sim_workstation.h"

namespace sb::haptics::testing {

using SceneFn = std::function<void(const ForceQuery&, ContactState&, ForceOutput&)>;

class FnScene final : public HapticScene {
 public:
  explicit FnScene(SceneFn fn) : fn_(std::move(fn)) {}
  void evaluate(const ForceQuery& q, ContactState& s, ForceOutput& out) const noexcept override {
    fn_(q, s, out);
  }

 private:
  SceneFn fn_;
};

// Collects every tick report (copied) for assertions.
class ReportLog final : public TickObserver {
 public:
  void on_tick(const TickReport& r) noexcept override {
    reports.push_back(r);
    if (r.query != nullptr) {
      queries.push_back(*r.query);
    }
  }
  std::vector<TickReport> reports;
  std::vector<ForceQuery> queries;
};

struct LoopFixture {
  explicit LoopFixture(sim::SimConfig sim_config = {}, HapticLoopConfig loop_config = {})
      : clock(0), sim(clock, sim_config), loop(clock, sim.devices(), loop_config) {
    loop.set_scenes(&scenes);
    loop.set_observer(&log);
    // A perfect calibration, from the ground truth (what issue 5 finds by measurement).
    for (int h = 0; h < kHands; ++h) {
      loop.set_T_world_ref(h, sim.ground_truth().mounts[h].T_world_base);
    }
    loop.set_T_world_head_ref(sim.ground_truth().T_world_head_ref);
  }

  void publish(SceneFn fn) {
    fn_ = std::move(fn);
    auto s = std::make_shared<FnScene>(fn_);
    s->published_ns = clock.now_ns();
    scenes.publish(std::move(s));
  }

  // Runs ticks on one schedule, republishing the current scene every 10 ms like a simulation
  // thread would.
  void run_ticks(int ticks) {
    LoopRunner runner(clock, LoopConfig{.rate_hz = 1e9 / static_cast<double>(loop.period_ns())});
    runner.run(
        [&](const TickInfo& info) {
          if (fn_ && info.index % 10 == 0) {
            auto s = std::make_shared<FnScene>(fn_);
            s->published_ns = clock.now_ns();
            scenes.publish(std::move(s));
          }
          loop.tick(info);
          return true;
        },
        static_cast<std::uint64_t>(ticks));
  }
  void run_seconds(double s) { run_ticks(static_cast<int>(s * 1000.0 + 0.5)); }

  const TickReport& last() const { return log.reports.back(); }
  double right_sent_n() const { return last().hands[kRightHand].sent_ref_n.norm(); }

  VirtualClock clock;
  sim::SimWorkstation sim;
  HapticLoop loop;
  SnapshotExchange<HapticScene> scenes;
  ReportLog log;
  SceneFn fn_;
};

// A constant push on the right wrist (world frame) that starts small so the guard engages.
inline SceneFn steady_push(Eigen::Vector3d force_world_n) {
  return [force_world_n](const ForceQuery& q, ContactState&, ForceOutput& out) {
    const double ramp = std::min(1.0, static_cast<double>(q.t_ns) * 1e-9 / 0.3);
    if (q.hands[kRightHand].tracked) {
      out.hands[kRightHand].wrist_n = force_world_n * ramp;
    }
  };
}

}  // namespace sb::haptics::testing
