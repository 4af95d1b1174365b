// The haptic side of a session on the simulated workstation, shared by the scripted run
// (app/script_session.cpp) and the live mode (app/live_session.h): the haptic scene (an optional
// implicit sphere, per-hand attractors, the rake's cutting force and the sanding pad's force
// computed from their tools' newest snapshots, the surface-flow grab's spring, and the sketching tool's force requests, all of which
// the loop sends through its force guards), and the tick observer that recognises both hands'
// postures from the glove angles the loop read and keeps what the loop saw of each hand for the
// simulation's sketching step.
//
// Threading: a ScriptScene is immutable once published; the loop thread calls evaluate(). The
// SessionObserver's on_tick() runs inside the loop's tick (it never allocates: its row buffers
// are reserved up front and stop filling when full); the simulation reads its fields between
// ticks, on the same thread in virtual time (both users step the loop themselves).
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include <Eigen/Geometry>

#include "app/flow_tool.h"
#include "app/rake_tool.h"
#include "app/sander_tool.h"
#include "app/sketch_state_machine.h"
#include "haptics/haptic_loop.h"
#include "haptics/posture.h"
#include "haptics/render/proxy.h"
#include "modeling/metaballs/field.h"

namespace sb::app {

// The haptic runtime's vocabulary, by name (not a using-directive: haptics::render would clash
// with sb::render where both are visible).
using haptics::ContactState;
using haptics::FingerForces;
using haptics::ForceOutput;
using haptics::ForceQuery;
using haptics::GloveAngles;
using haptics::GuardState;
using haptics::HandQuery;
using haptics::HandTickReport;
using haptics::HapticScene;
using haptics::kFingers;
using haptics::kHands;
using haptics::Posture;
using haptics::PostureRecognizer;
using haptics::PostureResult;
using haptics::TickObserver;
using haptics::TickReport;

struct SphereSurface {
  Eigen::Vector3d center_m = Eigen::Vector3d::Zero();
  double radius_m = 0.1;
  static double field(const void* c, const Eigen::Vector3d& p) {
    const auto* s = static_cast<const SphereSurface*>(c);
    return (p - s->center_m).norm() - s->radius_m;
  }
  static Eigen::Vector3d gradient(const void* c, const Eigen::Vector3d& p) {
    const auto* s = static_cast<const SphereSurface*>(c);
    const Eigen::Vector3d d = p - s->center_m;
    return d.norm() > 1e-12 ? Eigen::Vector3d(d.normalized()) : Eigen::Vector3d::UnitY();
  }
};

// The scene the script's haptics.* events describe: at most one implicit sphere felt by both
// hands through a proxy and a virtual coupling, and an attractor per hand.
struct SceneSpec {
  bool sphere = false;
  SphereSurface surface;
  haptics::render::VirtualCoupling coupling;
  haptics::render::ProxyParameters friction;
  std::array<bool, kHands> attract{};
  std::array<haptics::render::Attractor, kHands> attractors{};
  std::array<double, kHands> finger_pull_n{};  // constant pull while in contact
  // The sketching tool's force requests (world frame), as of the snapshot's publication.
  std::array<sketch::ForceRequest, kHands> sketch_force{};
  // The rake tool's newest geometry: the cutting force is computed from it at the loop's rate.
  std::shared_ptr<const RakeSnapshot> rake;
  // The sanding tool's newest surface near its pad: the pad's force is computed from it at the
  // loop's rate.
  std::shared_ptr<const SanderSnapshot> sander;
  // The surface-flow tool's newest state: its grab spring or stroke contact is evaluated at the
  // loop's rate.
  std::shared_ptr<const FlowSnapshot> flow;
};

class ScriptScene final : public HapticScene {
 public:
  explicit ScriptScene(const SceneSpec& spec) : spec_(spec) {}
  void evaluate(const ForceQuery& q, ContactState& state, ForceOutput& out) const noexcept override {
    const haptics::render::ImplicitProxy proxy(
        {&SphereSurface::field, &SphereSurface::gradient, &spec_.surface, 1.0}, spec_.friction);
    for (int h = 0; h < kHands; ++h) {
      const HandQuery& hq = q.hands[h];
      if (!hq.tracked) {
        continue;
      }
      const Eigen::Vector3d p = hq.T_world_tracker.translation();
      if (spec_.sphere) {
        proxy.update(state.proxies[h], p);
        if (state.proxies[h].in_contact) {
          out.hands[h].wrist_n += spec_.coupling.force_n(state.proxies[h].position_m, p,
                                                         Eigen::Vector3d::Zero(),
                                                         hq.velocity_world_m_per_s);
          out.hands[h].fingers_n.fill(spec_.finger_pull_n[h]);
        }
      }
      if (spec_.attract[h]) {
        out.hands[h].wrist_n += haptics::render::attractor_force(spec_.attractors[h], p);
      }
      // The sketch's radius attractor is a law: evaluated here, at the loop's rate, at the
      // hand's newest position; its other forces are the values of the last sketch tick.
      const sketch::ForceRequest& sf = spec_.sketch_force[h];
      out.hands[h].wrist_n +=
          sf.attractor ? sketch::attractor_force_n(
                             p, modeling::metaballs::closest_point_on_segment(p, sf.attractor_a_m,
                                                                              sf.attractor_b_m))
                       : sf.wrist_world_n;
      for (int f = 0; f < kFingers; ++f) {
        out.hands[h].fingers_n[f] += sf.finger_pull_n[f];
      }
    }
    // The rake held in both hands: the clay's resistance at the wrists' newest poses, split
    // between the hands by the lever rule (rake_tool.h).
    const HandQuery& l = q.hands[haptics::kLeftHand];
    const HandQuery& r = q.hands[haptics::kRightHand];
    if (spec_.rake && l.tracked && r.tracked) {
      const modeling::scraping::RakeForce f = spec_.rake->force_at(
          q.t_ns, l.T_world_tracker, r.T_world_tracker,
          0.5 * (l.velocity_world_m_per_s + r.velocity_world_m_per_s));
      out.hands[haptics::kLeftHand].wrist_n += f.hands.left_n;
      out.hands[haptics::kRightHand].wrist_n += f.hands.right_n;
    }
    if (spec_.flow && q.hands[spec_.flow->hand].tracked) {
      const HandQuery& hq = q.hands[spec_.flow->hand];
      out.hands[spec_.flow->hand].wrist_n +=
          spec_.flow->force_at(hq.T_world_tracker.translation(), hq.velocity_world_m_per_s);
    }
    if (spec_.sander && q.hands[spec_.sander->hand].tracked) {
      const HandQuery& hq = q.hands[spec_.sander->hand];
      out.hands[spec_.sander->hand].wrist_n +=
          spec_.sander->force_at(hq.T_world_tracker, hq.velocity_world_m_per_s).total_n;
    }
  }

 private:
  SceneSpec spec_;
};


struct ForceRow {
  std::int64_t t_ns;
  std::uint8_t hand;
  GuardState state;
  std::uint32_t faults;
  Eigen::Vector3d commanded_n;
  Eigen::Vector3d sent_n;
  FingerForces fingers_n;
  bool tracked;                // the wrist sample the loop used this tick was valid
  Eigen::Vector3d position_m;  // the wrist in the world frame, as the loop saw it
  std::uint32_t finger_faults;  // the finger path's fault bits (glove, finger actuators)
};

struct PostureRow {
  std::int64_t t_ns;
  std::uint8_t hand;
  Posture posture;
  double confidence;
};

class SessionObserver final : public TickObserver {
 public:
  explicit SessionObserver(std::size_t ticks) {
    rows.reserve(ticks * kHands + 16);
    postures.reserve(4096);
  }
  void on_tick(const TickReport& r) noexcept override {
    for (int h = 0; h < kHands; ++h) {
      const HandTickReport& hr = r.hands[h];
      if (r.query != nullptr) {
        const HandQuery& q = r.query->hands[h];
        hand_tracked[h] = q.tracked && q.glove_valid;
        hand_position_m[h] = q.T_world_tracker.translation();
        hand_T_world[h] = q.T_world_tracker;
        hand_velocity_m_per_s[h] = q.velocity_world_m_per_s;
        hand_angles_rad[h] = q.angles_rad;
        hand_buttons[h] = q.buttons;
      }
      if (rows.size() < rows.capacity()) {
        const bool tracked = r.query != nullptr && r.query->hands[h].tracked;
        rows.push_back({r.t_ns, static_cast<std::uint8_t>(h), hr.wrist_state, hr.faults,
                        hr.commanded_ref_n, hr.sent_ref_n, hr.fingers_sent_n, tracked,
                        tracked ? hand_position_m[h] : Eigen::Vector3d::Zero(), hr.glove_faults});
      }
      last_force_n[h] = hr.sent_ref_n.norm();
      max_force_n[h] = std::max(max_force_n[h], last_force_n[h]);
      if (hr.new_glove_sample && r.query != nullptr && r.query->hands[h].glove_valid) {
        const Posture before = recognizers[h].current().posture;
        const PostureResult p = recognizers[h].update(r.query->hands[h].angles_rad);
        if (p.posture != before && postures.size() < postures.capacity()) {
          postures.push_back({r.t_ns, static_cast<std::uint8_t>(h), p.posture, p.confidence});
        }
      }
    }
    stale += r.stale_snapshot ? 1 : 0;
    overruns += r.overran ? 1 : 0;
  }
  std::vector<ForceRow> rows;
  std::vector<PostureRow> postures;
  std::array<PostureRecognizer, kHands> recognizers{PostureRecognizer(), PostureRecognizer()};
  std::array<double, kHands> max_force_n{};
  std::array<double, kHands> last_force_n{};  // sent at the last tick
  // What the loop saw of each hand this tick (for the sketching tool).
  std::array<bool, kHands> hand_tracked{};
  std::array<Eigen::Vector3d, kHands> hand_position_m{Eigen::Vector3d::Zero(),
                                                      Eigen::Vector3d::Zero()};
  std::array<std::uint32_t, kHands> hand_buttons{};
  std::array<Eigen::Isometry3d, kHands> hand_T_world{Eigen::Isometry3d::Identity(),
                                                     Eigen::Isometry3d::Identity()};
  std::array<Eigen::Vector3d, kHands> hand_velocity_m_per_s{Eigen::Vector3d::Zero(),
                                                           Eigen::Vector3d::Zero()};
  std::array<GloveAngles, kHands> hand_angles_rad{};
  std::uint64_t stale = 0;
  std::uint64_t overruns = 0;
};


// What the loop saw this tick, as the sketching tool's input: the recognised postures and each
// hand's tracked position and buttons.
inline void fill_sketch_input(const SessionObserver& observer, sketch::SketchInput& in) noexcept {
  for (int h = 0; h < kHands; ++h) {
    const PostureResult& p = observer.recognizers[h].current();
    sketch::HandInput& hi = in.hands[h];
    hi.tracked = observer.hand_tracked[h];
    hi.posture = p.posture;
    hi.confidence = p.confidence;
    hi.curl = p.curl;
    hi.point_world_m = observer.hand_position_m[h];
    hi.buttons = observer.hand_buttons[h];
  }
}

}  // namespace sb::app
