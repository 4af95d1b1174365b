// The sketching state machine (app/sketch_state_machine.h): every row of its table driven from
// its state, debounce against posture noise, the paper's attractor law and its bound, forces
// through the force guard, and a full two-balls-and-a-bone sequence.
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <numbers>
#include <optional>
#include <random>
#include <sstream>
#include <vector>

#include <gtest/gtest.h>

#include "app/sketch_state_machine.h"
#include "haptics/force_guard.h"
#include "haptics/posture.h"

namespace sk = sb::app::sketch;
namespace hp = sb::haptics;
namespace mb = sb::modeling::metaballs;
using hp::Posture;
using sk::Action;
using sk::CommandKind;
using sk::Guard;
using sk::State;
using sk::Trigger;

namespace {

constexpr int kL = hp::kLeftHand;
constexpr int kR = hp::kRightHand;

std::array<double, hp::kFingers> curls_of(Posture p) {
  switch (p) {
    case Posture::kFist:
      return {1, 1, 1, 1, 1};
    case Posture::kPointing:
      return {1, 0, 1, 1, 1};
    case Posture::kTwoFingers:
      return {1, 0, 0, 1, 1};
    case Posture::kOpen:
      return {0, 0, 0, 0, 0};
    default:
      return {0.5, 0.5, 0.5, 0.5, 0.5};
  }
}

// Fixed places of the test world, far enough apart that no two guards overlap.
const Eigen::Vector3d kAway(0.1, 0.1, 0.1);
const Eigen::Vector3d kP0(0.0, 0.0, 0.0);  // ball 0 (the root joint when there is one)
const Eigen::Vector3d kP1(0.2, 0.0, 0.0);  // ball 1, never a joint in the fixture
const Eigen::Vector3d kTimelineStart(-0.3, 0.3, 0.0);
const Eigen::Vector3d kTimelineEnd(0.3, 0.3, 0.0);
const Eigen::Vector3d kWorkspaceCentre(0.0, -0.2, 0.0);
const Eigen::Vector3d kHandle(0.0, -0.4, 0.0);

// Holds the hands' inputs and the world, steps the machine and logs what it emitted.
struct Rig {
  explicit Rig(sk::SketchParams p = {}) : sm(p) {
    for (auto& h : in.hands) {
      h.tracked = true;
      h.point_world_m = kAway;
    }
    set(kL, Posture::kOpen, kAway + Eigen::Vector3d(-0.3, 0, 0));
    set(kR, Posture::kOpen, kAway);
    settle();
  }

  void set(int h, Posture p, std::optional<Eigen::Vector3d> at = std::nullopt) {
    auto& x = in.hands[static_cast<std::size_t>(h)];
    x.posture = p;
    x.confidence = 1.0;
    x.curl = curls_of(p);
    if (at) {
      x.point_world_m = *at;
    }
  }
  void move(int h, const Eigen::Vector3d& at) {
    in.hands[static_cast<std::size_t>(h)].point_world_m = at;
  }

  sk::SketchWorld world() const {
    sk::SketchWorld w;
    w.points = points;
    w.joints = joints;
    w.has_root = has_root;
    w.timeline = timeline;
    w.workspace = workspace;
    return w;
  }

  // One tick; returns the row that fired (-1 none).
  int tick() {
    const auto w = world();
    sm.step(in, w, out);
    for (const auto& c : out.command_list()) {
      log.push_back(c);
    }
    if (out.fired_row >= 0) {
      fired.push_back(out.fired_row);
    }
    return out.fired_row;
  }
  // Ticks until a row fires (at most dwell + 2 ticks); returns it or -1.
  int until_fired() {
    for (int i = 0; i < sm.params().dwell_ticks + 2; ++i) {
      if (const int r = tick(); r >= 0) {
        return r;
      }
    }
    return -1;
  }
  void settle() {
    for (int i = 0; i < sm.params().dwell_ticks + 2; ++i) {
      tick();
    }
  }

  sk::SketchStateMachine sm;
  sk::SketchInput in;
  sk::SketchOutput out;
  std::vector<sk::PickPoint> points;
  std::vector<sk::JointView> joints;
  bool has_root = false;
  sk::TimelineWidget timeline;
  sk::WorkspaceHandle workspace;
  std::vector<sk::Command> log;
  std::vector<int> fired;
};

// The fixture world: two balls, optionally with ball 0 as the root joint, the timeline widget
// and the workspace handle.
void make_world(Rig& rig, bool with_root) {
  using K = mb::Anchor::Kind;
  rig.points = {{{K::kBallCentre, 0}, kP0, with_root ? 0 : -1}, {{K::kBallCentre, 1}, kP1, -1}};
  rig.joints.clear();
  if (with_root) {
    rig.joints.push_back({0, kP0, false, Eigen::Vector3d::Zero()});
  }
  rig.has_root = with_root;
  rig.timeline = {true, kTimelineStart, kTimelineEnd, 2.0, 0.03};
  rig.workspace = {true, kWorkspaceCentre, kHandle, 0.04};
}

// Drives the right (dominant) hand into `s` through the machine's own transitions.
void drive_to(Rig& rig, State s) {
  auto hold = [&](int h, Posture p, const Eigen::Vector3d& at) {
    rig.set(h, p, at);
    rig.settle();
  };
  switch (s) {
    case State::kRest:
      return;
    case State::kPreviewMetaball:
      hold(kR, Posture::kPointing, kAway);
      return;
    case State::kMetaballRadius:
      drive_to(rig, State::kPreviewMetaball);
      hold(kR, Posture::kFist, kAway);
      return;
    case State::kMetalineOneHand:
      hold(kR, Posture::kTwoFingers, kAway);
      return;
    case State::kPreviewMetaline:
      drive_to(rig, State::kMetalineOneHand);
      hold(kL, Posture::kTwoFingers, kAway + Eigen::Vector3d(-0.3, 0, 0));
      return;
    case State::kMetalineRadius:
      drive_to(rig, State::kPreviewMetaline);
      rig.set(kL, Posture::kFist);
      rig.set(kR, Posture::kFist);
      rig.settle();
      return;
    case State::kSelectPoint:
      hold(kR, Posture::kPointing, kP1);
      return;
    case State::kPointSelected:
      drive_to(rig, State::kSelectPoint);
      hold(kR, Posture::kFist, kP1);
      return;
    case State::kCreateBone:
      drive_to(rig, State::kPointSelected);
      hold(kR, Posture::kOpen, kP1);
      return;
    case State::kMoveExtremity:
      hold(kR, Posture::kOpen, kP0);
      hold(kR, Posture::kFist, kP0);
      return;
    case State::kTimeline:
      hold(kR, Posture::kOpen, kTimelineStart + Eigen::Vector3d(0.15, 0, 0));
      hold(kR, Posture::kFist, kTimelineStart + Eigen::Vector3d(0.15, 0, 0));
      return;
    case State::kRotateWorkspace:
      hold(kR, Posture::kOpen, kHandle);
      hold(kR, Posture::kFist, kHandle);
      return;
    case State::kAnyButRest:
      break;
  }
  FAIL() << "no path to " << sk::state_name(s);
}

// A posture for "the active hand changes" that no earlier row of the state consumes.
Posture change_posture_for(State s) {
  switch (s) {
    case State::kPreviewMetaball:
    case State::kSelectPoint:
    case State::kMetaballRadius:
    case State::kMetalineOneHand:
    case State::kMoveExtremity:
    case State::kTimeline:
    case State::kRotateWorkspace:
      return Posture::kOpen;
    case State::kPointSelected:
      return Posture::kTwoFingers;  // open is taken by the root and bone rows
    default:
      return Posture::kUnknown;
  }
}

// Applies row t's trigger (and makes its guard true) from its state.
void fire(Rig& rig, const sk::Transition& t, State from) {
  switch (t.trigger) {
    case Trigger::kCancelButton:
      rig.in.hands[kR].buttons = sk::kCancelButtonMask;
      return;
    case Trigger::kAnyBecomesPoint:
      rig.set(kR, Posture::kPointing, t.guard == Guard::kNearPoint ? kP1 : kAway);
      return;
    case Trigger::kAnyBecomesTwo:
      rig.set(kR, Posture::kTwoFingers);
      if (t.guard == Guard::kOtherIsTwo) {
        rig.set(kL, Posture::kTwoFingers);  // both at once from rest
      }
      return;
    case Trigger::kAnyBecomesFist:
      if (t.guard == Guard::kOtherIsFist) {
        rig.set(kL, Posture::kFist);
        rig.settle();  // one closed hand alone does not create the line
        ASSERT_EQ(rig.sm.state(), from);
      }
      if (t.guard == Guard::kInJointSphere) {
        rig.move(kR, kP0 + Eigen::Vector3d(0.01, 0, 0));
      } else if (t.guard == Guard::kOnTimeline) {
        rig.move(kR, kTimelineStart + Eigen::Vector3d(0.45, 0.01, 0));
      } else if (t.guard == Guard::kOnWorkspaceHandle) {
        rig.move(kR, kHandle + Eigen::Vector3d(0, 0.01, 0));
      }
      rig.tick();  // moving alone fires nothing
      ASSERT_EQ(rig.sm.state(), from);
      rig.set(kR, Posture::kFist);
      return;
    case Trigger::kAnyBecomesOpen:
    case Trigger::kActiveBecomesOpen:
      rig.set(kR, Posture::kOpen);
      return;
    case Trigger::kActiveBecomesFist:
      if (from == State::kCreateBone) {
        rig.set(kR, Posture::kPointing, t.guard == Guard::kValidBoneEnd ? kP0 : kAway);
        rig.settle();
        ASSERT_EQ(rig.sm.state(), from);
      }
      rig.set(kR, Posture::kFist);
      return;
    case Trigger::kActiveChanges:
      rig.set(kR, change_posture_for(from));
      return;
    case Trigger::kOtherBecomesTwo:
      rig.set(kL, Posture::kTwoFingers);
      return;
    case Trigger::kActiveNearPoint:
      rig.move(kR, kP1 + Eigen::Vector3d(0.015, 0, 0));
      return;
    case Trigger::kActiveAwayFromPoint:
      rig.move(kR, kP1 + Eigen::Vector3d(0.05, 0, 0));
      return;
  }
}

std::optional<CommandKind> command_of(Action a, State from) {
  switch (a) {
    case Action::kCreateMetaball:
      return CommandKind::kCreateMetaball;
    case Action::kCreateMetaline:
      return CommandKind::kCreateMetaline;
    case Action::kSelect:
      return CommandKind::kSelect;
    case Action::kCreateRoot:
      return CommandKind::kCreateRoot;
    case Action::kCreateBone:
      return CommandKind::kCreateBone;
    case Action::kReleaseJoint:
      return CommandKind::kRecordKey;
    case Action::kGrabJoint:
      return CommandKind::kMoveExtremity;  // the same tick moves it
    case Action::kGrabTimeline:
      return CommandKind::kTimelineTime;
    case Action::kGrabWorkspace:
      return CommandKind::kRotateWorkspace;
    case Action::kCancel:
      if (from == State::kPointSelected || from == State::kCreateBone) {
        return CommandKind::kClearSelection;
      }
      return std::nullopt;
    case Action::kNone:
      return std::nullopt;
  }
  return std::nullopt;
}

bool needs_root(const sk::Transition& t, State from) {
  return t.guard == Guard::kHasRoot || t.guard == Guard::kValidBoneEnd ||
         t.guard == Guard::kInJointSphere || from == State::kCreateBone ||
         from == State::kMoveExtremity;
}

void check_row(std::size_t r, State from) {
  const sk::Transition& t = sk::kSketchTransitions[r];
  SCOPED_TRACE(::testing::Message() << "row " << r << " from " << sk::state_name(from) << " on "
                                    << sk::trigger_name(t.trigger) << " ["
                                    << sk::guard_name(t.guard) << "] to " << sk::state_name(t.to));
  Rig rig;
  make_world(rig, needs_root(t, from));
  drive_to(rig, from);
  ASSERT_EQ(rig.sm.state(), from);
  const std::size_t log_before = rig.log.size();
  fire(rig, t, from);
  const int got = rig.until_fired();
  ASSERT_EQ(got, static_cast<int>(r));
  EXPECT_EQ(rig.sm.state(), t.to);
  // The action's command is the first of the firing tick; actions without one emit nothing
  // but the new state's per-tick command.
  const auto want = command_of(t.action, from);
  const auto cmds = rig.out.command_list();
  if (want) {
    ASSERT_FALSE(cmds.empty());
    EXPECT_EQ(cmds[0].kind, *want) << sk::command_name(cmds[0].kind);
  } else {
    for (const auto& c : cmds) {
      EXPECT_TRUE(c.kind == CommandKind::kSetRadius) << sk::command_name(c.kind);
    }
  }
  EXPECT_GE(rig.log.size(), log_before);
}

}  // namespace

TEST(SketchStateMachine, EveryTransitionOfTheTableFiresFromItsState) {
  for (std::size_t r = 0; r < sk::kSketchTransitions.size(); ++r) {
    const State from = sk::kSketchTransitions[r].from;
    if (from == State::kAnyButRest) {
      for (int s = 0; s < sk::kStateCount; ++s) {
        if (static_cast<State>(s) != State::kRest) {
          check_row(r, static_cast<State>(s));
        }
      }
    } else {
      check_row(r, from);
    }
  }
}

TEST(SketchStateMachine, EveryStateIsReachedByTheTableAndNamed) {
  std::array<bool, sk::kStateCount> target{};
  target[static_cast<std::size_t>(State::kRest)] = true;
  for (const auto& t : sk::kSketchTransitions) {
    target[static_cast<std::size_t>(t.to)] = true;
  }
  for (int s = 0; s < sk::kStateCount; ++s) {
    EXPECT_TRUE(target[static_cast<std::size_t>(s)]) << sk::state_name(static_cast<State>(s));
    EXPECT_STRNE(sk::state_name(static_cast<State>(s)), "?");
  }
  ASSERT_EQ(sk::kStateBehaviours.size(), static_cast<std::size_t>(sk::kStateCount));
  for (std::size_t i = 0; i < sk::kStateBehaviours.size(); ++i) {
    EXPECT_EQ(static_cast<std::size_t>(sk::kStateBehaviours[i].state), i);
  }
  Rig rig;
  EXPECT_STREQ(rig.sm.state_name(), "rest");
  drive_to(rig, State::kPreviewMetaball);
  EXPECT_STREQ(rig.sm.state_name(), "preview_metaball");
}

TEST(SketchStateMachine, APostureFiresOnlyAfterItsDwell) {
  Rig rig;
  const int dwell = rig.sm.params().dwell_ticks;
  rig.set(kR, Posture::kPointing);
  for (int i = 0; i < dwell - 1; ++i) {
    rig.tick();
    ASSERT_EQ(rig.sm.state(), State::kRest) << i;
  }
  rig.tick();
  EXPECT_EQ(rig.sm.state(), State::kPreviewMetaball);
  // Unconfident samples of another posture are no evidence at all.
  rig.in.hands[kR].posture = Posture::kFist;
  rig.in.hands[kR].confidence = sk::kDefaultMinConfidence * 0.5;
  for (int i = 0; i < 10 * dwell; ++i) {
    rig.tick();
  }
  EXPECT_EQ(rig.sm.state(), State::kPreviewMetaball);
  EXPECT_TRUE(rig.log.empty());
}

TEST(SketchStateMachine, RandomPostureNoiseAtABoundaryDoesNotFlicker) {
  Rig rig;
  drive_to(rig, State::kPreviewMetaball);
  const std::size_t fired_before = rig.fired.size();
  std::mt19937_64 rng(6);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  // Pointing and fist (the boundary of creating a ball) drawn at random each tick, with random
  // confidence; a quarter of the ticks unknown.
  for (int i = 0; i < 20000; ++i) {
    const double a = u(rng);
    const Posture p =
        a < 0.25 ? Posture::kUnknown : (a < 0.65 ? Posture::kFist : Posture::kPointing);
    rig.set(kR, p);
    rig.in.hands[kR].confidence = u(rng);
    rig.tick();
  }
  EXPECT_EQ(rig.fired.size(), fired_before);
  EXPECT_EQ(rig.sm.state(), State::kPreviewMetaball);
  EXPECT_TRUE(rig.log.empty());
  // A held, confident fist still goes through.
  rig.set(kR, Posture::kFist);
  EXPECT_GE(rig.until_fired(), 0);
  EXPECT_EQ(rig.sm.state(), State::kMetaballRadius);
}

// Glove angles of a hand whose fingers have these curls, for the nominal calibration.
hp::GloveAngles angles_for(const std::array<double, hp::kFingers>& c) {
  const auto cal = hp::nominal_posture_calibration();
  static const std::array<std::array<int, 3>, hp::kFingers> joints{{
      {hp::kThumbMcp, hp::kThumbIp, hp::kThumbIp},
      {hp::kIndexMcp, hp::kIndexPip, hp::kIndexDip},
      {hp::kMiddleMcp, hp::kMiddlePip, hp::kMiddleDip},
      {hp::kRingMcp, hp::kRingPip, hp::kRingDip},
      {hp::kLittleMcp, hp::kLittlePip, hp::kLittleDip},
  }};
  hp::GloveAngles a = cal.open_rad;
  for (int f = 0; f < hp::kFingers; ++f) {
    for (int j : joints[static_cast<std::size_t>(f)]) {
      a[static_cast<std::size_t>(j)] =
          cal.open_rad[static_cast<std::size_t>(j)] +
          c[static_cast<std::size_t>(f)] * (cal.closed_rad[static_cast<std::size_t>(j)] -
                                            cal.open_rad[static_cast<std::size_t>(j)]);
    }
  }
  return a;
}

TEST(SketchStateMachine, RecogniserNoiseAtTheIndexBoundaryDoesNotFlicker) {
  // The index finger's curl wanders over the whole hysteresis band of the recogniser, so its
  // raw posture flips between pointing and fist; the machine's posture must change far less
  // often, and never twice within its dwell.
  Rig rig;
  hp::PostureRecognizer rec;
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> index_curl(0.25, 0.75);
  const int dwell = rig.sm.params().dwell_ticks;
  int raw_changes = 0;
  int machine_changes = 0;
  int last_change_tick = -dwell;
  Posture raw_prev = Posture::kUnknown;
  Posture machine_prev = rig.sm.stable_posture(kR);
  int min_gap = 1 << 30;
  for (int i = 0; i < 20000; ++i) {
    const auto res = rec.update(angles_for({1.0, index_curl(rng), 1.0, 1.0, 1.0}));
    rig.in.hands[kR].posture = res.posture;
    rig.in.hands[kR].confidence = res.confidence;
    rig.in.hands[kR].curl = res.curl;
    rig.tick();
    if (res.posture != raw_prev) {
      ++raw_changes;
      raw_prev = res.posture;
    }
    if (rig.sm.stable_posture(kR) != machine_prev) {
      ++machine_changes;
      min_gap = std::min(min_gap, i - last_change_tick);
      last_change_tick = i;
      machine_prev = rig.sm.stable_posture(kR);
    }
  }
  RecordProperty("raw_changes", raw_changes);
  RecordProperty("machine_changes", machine_changes);
  EXPECT_GT(raw_changes, 100);
  EXPECT_LE(machine_changes * 20, raw_changes) << machine_changes << " vs " << raw_changes;
  if (machine_changes > 1) {
    EXPECT_GE(min_gap, dwell);
  }
}

TEST(SketchStateMachine, PickProximityHasHysteresis) {
  Rig rig;
  make_world(rig, false);
  drive_to(rig, State::kSelectPoint);
  // Between the enter and the leave radius nothing changes, whichever way the finger jitters.
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> r(sk::kPickEnterRadiusM * 1.05,
                                           sk::kPickLeaveRadiusM * 0.95);
  const std::size_t fired_before = rig.fired.size();
  for (int i = 0; i < 2000; ++i) {
    rig.move(kR, kP1 + Eigen::Vector3d(r(rng), 0, 0));
    rig.tick();
  }
  EXPECT_EQ(rig.fired.size(), fired_before);
  EXPECT_EQ(rig.sm.state(), State::kSelectPoint);
  rig.move(kR, kP1 + Eigen::Vector3d(sk::kPickLeaveRadiusM * 1.05, 0, 0));
  rig.tick();
  EXPECT_EQ(rig.sm.state(), State::kPreviewMetaball);
  for (int i = 0; i < 2000; ++i) {
    rig.move(kR, kP1 + Eigen::Vector3d(r(rng), 0, 0));
    rig.tick();
  }
  EXPECT_EQ(rig.sm.state(), State::kPreviewMetaball);
}

TEST(SketchAttractor, HasThePapersMagnitudeTowardTheCentreAndIsBounded) {
  const Eigen::Vector3d centre(0.1, -0.2, 0.3);
  const Eigen::Vector3d dir = Eigen::Vector3d(1, 2, -2).normalized();
  EXPECT_EQ(sk::attractor_force_n(centre, centre), Eigen::Vector3d::Zero());
  for (double r_cm : {0.1, 0.5, 1.0, 5.0, 10.0, 40.0, 79.0, 80.0, 81.0, 200.0}) {
    const Eigen::Vector3d finger = centre + dir * (r_cm / 100.0);
    const Eigen::Vector3d f = sk::attractor_force_n(finger, centre);
    EXPECT_NEAR(f.norm(), std::min(0.2 * r_cm, 16.0), 1e-12) << r_cm;
    EXPECT_NEAR((f.normalized() + dir).norm(), 0.0, 1e-12) << r_cm;  // toward the centre
    EXPECT_LE(f.norm(), sk::kAttractorMaxN + 1e-12);
  }
}

TEST(SketchAttractor, TheMachineSendsItWhileTheRadiusFollowsTheFinger) {
  Rig rig;
  drive_to(rig, State::kMetaballRadius);
  const Eigen::Vector3d centre = kAway;
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  double max_n = 0.0;
  for (int i = 0; i < 3000; ++i) {
    const Eigen::Vector3d offset = Eigen::Vector3d(u(rng), u(rng), u(rng)) * 1.2;  // up to ~2 m
    rig.move(kR, centre + offset);
    rig.tick();
    ASSERT_EQ(rig.sm.state(), State::kMetaballRadius);
    const auto cmds = rig.out.command_list();
    ASSERT_EQ(cmds.size(), 1U);
    EXPECT_EQ(cmds[0].kind, CommandKind::kSetRadius);
    EXPECT_NEAR(cmds[0].radius_m, offset.norm(), 1e-12);
    const Eigen::Vector3d f = rig.out.forces[kR].wrist_world_n;
    EXPECT_NEAR(f.norm(), std::min(20.0 * offset.norm(), 16.0), 1e-9);
    EXPECT_GT(f.dot(-offset), 0.0);
    EXPECT_NEAR(f.normalized().cross(offset).norm(), 0.0, 1e-9);
    EXPECT_EQ(rig.out.forces[kL].wrist_world_n, Eigen::Vector3d::Zero());
    // The same law, as a scene evaluates it at the loop's rate.
    const auto& req = rig.out.forces[kR];
    ASSERT_TRUE(req.attractor);
    EXPECT_EQ(req.attractor_a_m, centre);
    EXPECT_EQ(req.attractor_b_m, centre);
    EXPECT_EQ(sk::attractor_force_n(centre + offset, req.attractor_a_m), f);
    max_n = std::max(max_n, f.norm());
  }
  EXPECT_LE(max_n, 16.0 + 1e-12);  // rounding of the direction's norm only
  EXPECT_GT(max_n, 15.9);          // the sweep did reach the bound
}

TEST(SketchAttractor, AMetalinesRadiusFollowsTheDominantFingerFromTheSegment) {
  Rig rig;
  drive_to(rig, State::kMetalineRadius);
  const Eigen::Vector3d a = rig.in.hands[kL].point_world_m;
  const Eigen::Vector3d b = rig.in.hands[kR].point_world_m;
  const Eigen::Vector3d mid = 0.5 * (a + b);
  for (double r_m : {0.0, 0.02, 0.1, 0.5, 1.0}) {
    rig.move(kR, mid + Eigen::Vector3d(0, r_m, 0));  // perpendicular to the segment (along x)
    rig.tick();
    ASSERT_EQ(rig.sm.state(), State::kMetalineRadius);
    const auto cmds = rig.out.command_list();
    ASSERT_EQ(cmds.size(), 1U);
    EXPECT_EQ(cmds[0].kind, CommandKind::kSetRadius);
    EXPECT_NEAR(cmds[0].radius_m, r_m, 1e-12);
    const auto& req = rig.out.forces[kR];
    EXPECT_TRUE(req.attractor);
    EXPECT_EQ(req.attractor_a_m, a);
    EXPECT_EQ(req.attractor_b_m, b);
    EXPECT_NEAR(req.wrist_world_n.norm(), std::min(20.0 * r_m, 16.0), 1e-9) << r_m;
    if (r_m > 0.0) {
      EXPECT_NEAR((req.wrist_world_n.normalized() + Eigen::Vector3d::UnitY()).norm(), 0.0, 1e-12);
    }
  }
}

TEST(SketchForces, ReachTheDevicesOnlyThroughTheForceGuard) {
  // The wiring hands each request to the loop, whose guards clamp, slew and ramp it. Here the
  // machine's attractor and finger pulls go through guards built like the loop's.
  hp::WristForceGuard wrist({hp::kCyberForceWristRatingN, 10.0});  // configured down to 10 N
  std::array<hp::FingerForceGuard, hp::kFingers> fingers{
      hp::FingerForceGuard({hp::kCyberGraspFingerRatingN, 0.0, hp::kDefaultSlewRateNPerS,
                            hp::kEngageThresholdN, hp::kDefaultRampInS, hp::kFaultRampPeriods,
                            true}),
      hp::FingerForceGuard({hp::kCyberGraspFingerRatingN, 0.0, hp::kDefaultSlewRateNPerS,
                            hp::kEngageThresholdN, hp::kDefaultRampInS, hp::kFaultRampPeriods,
                            true}),
      hp::FingerForceGuard({hp::kCyberGraspFingerRatingN, 0.0, hp::kDefaultSlewRateNPerS,
                            hp::kEngageThresholdN, hp::kDefaultRampInS, hp::kFaultRampPeriods,
                            true}),
      hp::FingerForceGuard({hp::kCyberGraspFingerRatingN, 0.0, hp::kDefaultSlewRateNPerS,
                            hp::kEngageThresholdN, hp::kDefaultRampInS, hp::kFaultRampPeriods,
                            true}),
      hp::FingerForceGuard({hp::kCyberGraspFingerRatingN, 0.0, hp::kDefaultSlewRateNPerS,
                            hp::kEngageThresholdN, hp::kDefaultRampInS, hp::kFaultRampPeriods,
                            true})};
  // Armed while the machine rests (no force asked), so the guards engage and start ramping.
  const double dt_s = 0.001;
  wrist.request_arm();
  wrist.update(Eigen::Vector3d::Zero(), hp::kFaultNone, dt_s);
  for (auto& g : fingers) {
    g.request_arm();
    g.update(hp::FingerForceGuard::Vec::Zero(), hp::kFaultNone, dt_s);
  }
  EXPECT_EQ(wrist.state(), hp::GuardState::kRampingIn);
  Rig rig;
  drive_to(rig, State::kMetaballRadius);
  double max_sent_n = 0.0;
  Eigen::Vector3d sent = Eigen::Vector3d::Zero();
  std::array<double, hp::kFingers> pulls_sent{};
  // The finger goes out 70 cm (attractor 14 N, above the 10 N configured) and stays there.
  for (int i = 0; i < 1000; ++i) {
    const double r_m = std::min(0.7, 0.001 * i);
    rig.move(kR, kAway + Eigen::Vector3d(r_m, 0, 0));
    rig.tick();
    const auto& req = rig.out.forces[kR];
    sent = wrist.update(req.wrist_world_n, hp::kFaultNone, dt_s);
    max_sent_n = std::max(max_sent_n, sent.norm());
    for (int f = 0; f < hp::kFingers; ++f) {
      hp::FingerForceGuard::Vec cmd;
      cmd << req.finger_pull_n[static_cast<std::size_t>(f)];
      pulls_sent[static_cast<std::size_t>(f)] =
          fingers[static_cast<std::size_t>(f)].update(cmd, hp::kFaultNone, dt_s)(0);
    }
  }
  EXPECT_EQ(wrist.state(), hp::GuardState::kActive);
  EXPECT_LE(max_sent_n, 10.0 + 1e-12);
  EXPECT_NEAR(sent.norm(), 10.0, 1e-9);  // clamped to the configured limit
  EXPECT_NEAR(rig.out.forces[kR].wrist_world_n.norm(), 14.0, 1e-9);  // what was asked
  EXPECT_LT(sent.x(), 0.0);                                          // still toward the centre
  // The fist is pulled toward open (the next posture), gently, and the guard passes it.
  for (int f = 1; f < hp::kFingers; ++f) {
    EXPECT_NEAR(pulls_sent[static_cast<std::size_t>(f)], sk::kFingerPullMaxN, 1e-9) << f;
  }
  EXPECT_EQ(pulls_sent[0], 0.0);  // the thumb is not guided
  // A fault on the wrist path ramps the sent force to zero whatever the machine asks.
  rig.tick();
  wrist.update(rig.out.forces[kR].wrist_world_n, hp::kFaultStaleSnapshot, dt_s);
  const auto& after = wrist.update(rig.out.forces[kR].wrist_world_n, hp::kFaultNone, dt_s);
  EXPECT_EQ(after.norm(), 0.0);
}

TEST(SketchForces, FingersArePulledTowardThePostureOfTheNextState) {
  Rig rig;
  for (const auto& h : rig.out.forces) {
    for (double p : h.finger_pull_n) {
      EXPECT_EQ(p, 0.0);  // rest guides nothing
    }
  }
  // The paper's example: the right hand shows two fingers, the left hand's index and middle
  // are pulled open to lead it into "preview a metaline".
  rig.set(kL, Posture::kFist);
  rig.settle();
  rig.set(kR, Posture::kTwoFingers);
  rig.settle();
  ASSERT_EQ(rig.sm.state(), State::kMetalineOneHand);
  const auto& left = rig.out.forces[kL].finger_pull_n;
  EXPECT_GT(left[1], 0.0);
  EXPECT_GT(left[2], 0.0);
  EXPECT_LE(left[1], sk::kFingerPullMaxN);
  EXPECT_EQ(left[0], 0.0);
  EXPECT_EQ(left[3], 0.0);
  EXPECT_EQ(left[4], 0.0);
  for (double p : rig.out.forces[kR].finger_pull_n) {
    EXPECT_EQ(p, 0.0);
  }
  // As the left fingers open the pull fades.
  rig.in.hands[kL].curl = {1.0, 0.2, 0.2, 1.0, 1.0};
  rig.tick();
  EXPECT_NEAR(rig.out.forces[kL].finger_pull_n[1], 0.2 * sk::kFingerPullNPerCurl, 1e-12);
}

TEST(SketchStateMachine, MovingAnExtremityKeepsItOnItsBoneSphere) {
  Rig rig;
  make_world(rig, true);
  const Eigen::Vector3d child(0.1, 0.0, 0.0);
  rig.points.push_back({{mb::Anchor::Kind::kBallCentre, 2}, child, 1});
  rig.joints.push_back({1, child, true, kP0});
  rig.set(kR, Posture::kOpen, child);
  rig.settle();
  rig.set(kR, Posture::kFist);
  rig.settle();
  ASSERT_EQ(rig.sm.state(), State::kMoveExtremity);
  for (const Eigen::Vector3d& hand :
       {Eigen::Vector3d(0.3, 0.3, 0.0), Eigen::Vector3d(0.0, 0.02, 0.0),
        Eigen::Vector3d(-0.05, 0.0, 0.08)}) {
    rig.move(kR, hand);
    rig.tick();
    const auto cmds = rig.out.command_list();
    ASSERT_EQ(cmds.size(), 1U);
    EXPECT_EQ(cmds[0].kind, CommandKind::kMoveExtremity);
    EXPECT_EQ(cmds[0].joint, 1U);
    EXPECT_NEAR((cmds[0].a_m - kP0).norm(), 0.1, 1e-12);  // fixed bone length
    EXPECT_NEAR(((cmds[0].a_m - kP0).normalized() - (hand - kP0).normalized()).norm(), 0.0, 1e-12);
    EXPECT_LE(rig.out.forces[kR].wrist_world_n.norm(), sk::kBoneSpringMaxN + 1e-12);
    rig.joints[1].position_m = cmds[0].a_m;  // the wiring applies it
  }
  rig.set(kR, Posture::kOpen);
  rig.settle();
  EXPECT_EQ(rig.sm.state(), State::kRest);
  EXPECT_EQ(rig.log.back().kind, CommandKind::kRecordKey);
}

TEST(SketchStateMachine, TimelineAndWorkspaceFollowTheHand) {
  Rig rig;
  make_world(rig, false);
  drive_to(rig, State::kTimeline);
  rig.move(kR,
           kTimelineStart + (kTimelineEnd - kTimelineStart) * 0.75 + Eigen::Vector3d(0, 0.05, 0));
  rig.tick();
  ASSERT_EQ(rig.out.command_list().size(), 1U);
  EXPECT_NEAR(rig.out.commands[0].time_s, 1.5, 1e-12);
  rig.set(kR, Posture::kOpen);
  rig.settle();
  drive_to(rig, State::kRotateWorkspace);
  // A quarter turn about +z around the centre, in 100 steps.
  const Eigen::Vector3d arm = kHandle - kWorkspaceCentre;
  Eigen::Quaterniond total = Eigen::Quaterniond::Identity();
  for (int i = 1; i <= 100; ++i) {
    const Eigen::AngleAxisd turn(0.5 * std::numbers::pi * i / 100.0, Eigen::Vector3d::UnitZ());
    rig.move(kR, kWorkspaceCentre + turn * arm);
    rig.tick();
    ASSERT_EQ(rig.out.command_list().size(), 1U);
    total = rig.out.commands[0].rotation * total;
  }
  const Eigen::AngleAxisd got(total);
  EXPECT_NEAR(got.angle(), 0.5 * std::numbers::pi, 1e-9);
  EXPECT_NEAR((got.axis() - Eigen::Vector3d::UnitZ()).norm(), 0.0, 1e-9);
}

TEST(SketchStateMachine, TwoBallsAndABoneGiveTheExpectedCommands) {
  // A tiny wiring: created balls become pick points, the root and the bone become joints.
  Rig rig;
  using K = mb::Anchor::Kind;
  std::vector<Eigen::Vector3d> balls;
  std::vector<double> radii;
  auto apply = [&](std::size_t from) {
    for (std::size_t i = from; i < rig.log.size(); ++i) {
      const auto& c = rig.log[i];
      if (c.kind == CommandKind::kCreateMetaball) {
        balls.push_back(c.a_m);
        radii.push_back(0.0);
        rig.points.push_back({{K::kBallCentre, balls.size() - 1}, c.a_m, -1});
      } else if (c.kind == CommandKind::kSetRadius) {
        radii.back() = c.radius_m;
      } else if (c.kind == CommandKind::kCreateRoot) {
        rig.points[c.anchor.primitive].joint = 0;
        rig.joints.push_back({0, rig.points[c.anchor.primitive].position_m, false, {}});
        rig.has_root = true;
      } else if (c.kind == CommandKind::kCreateBone) {
        const int j = static_cast<int>(rig.joints.size());
        rig.points[c.anchor.primitive].joint = j;
        rig.joints.push_back(
            {static_cast<std::size_t>(j), c.a_m, true, rig.joints[c.parent_joint].position_m});
      }
    }
  };
  auto hold = [&](Posture p, const Eigen::Vector3d& at) {
    const std::size_t from = rig.log.size();
    rig.set(kR, p, at);
    rig.settle();
    apply(from);
  };
  const Eigen::Vector3d c1(0.0, 0.1, 0.0);
  const Eigen::Vector3d c2(0.15, 0.1, 0.0);
  hold(Posture::kOpen, c1);
  hold(Posture::kPointing, c1);
  hold(Posture::kFist, c1);
  hold(Posture::kFist, c1 + Eigen::Vector3d(0.0, 0.05, 0.0));  // radius 5 cm
  hold(Posture::kOpen, c1 + Eigen::Vector3d(0.0, 0.05, 0.0));
  hold(Posture::kPointing, c2);
  hold(Posture::kFist, c2);
  hold(Posture::kFist, c2 + Eigen::Vector3d(0.04, 0.0, 0.0));  // radius 4 cm
  hold(Posture::kOpen, c2 + Eigen::Vector3d(0.04, 0.0, 0.0));
  hold(Posture::kPointing, c1 + Eigen::Vector3d(0.005, 0, 0));  // near ball 0: select it
  hold(Posture::kFist, c1);
  hold(Posture::kOpen, c1);  // no root yet: root
  hold(Posture::kPointing, c1);
  hold(Posture::kFist, c1);
  hold(Posture::kOpen, c1);  // a root: bone from it
  ASSERT_EQ(rig.sm.state(), State::kCreateBone);
  hold(Posture::kPointing, c2 + Eigen::Vector3d(0, 0.01, 0));
  hold(Posture::kFist, c2);
  EXPECT_EQ(rig.sm.state(), State::kRest);

  // Consecutive set_radius commands collapse to one for the comparison.
  std::vector<CommandKind> kinds;
  for (const auto& c : rig.log) {
    if (kinds.empty() || kinds.back() != c.kind || c.kind != CommandKind::kSetRadius) {
      kinds.push_back(c.kind);
    }
  }
  const std::vector<CommandKind> want{CommandKind::kCreateMetaball, CommandKind::kSetRadius,
                                      CommandKind::kCreateMetaball, CommandKind::kSetRadius,
                                      CommandKind::kSelect,         CommandKind::kCreateRoot,
                                      CommandKind::kSelect,         CommandKind::kCreateBone};
  ASSERT_EQ(kinds.size(), want.size());
  for (std::size_t i = 0; i < want.size(); ++i) {
    EXPECT_EQ(kinds[i], want[i]) << i << ": " << sk::command_name(kinds[i]);
  }
  ASSERT_EQ(balls.size(), 2U);
  EXPECT_EQ(balls[0], c1);
  EXPECT_EQ(balls[1], c2);
  EXPECT_NEAR(radii[0], 0.05, 1e-12);
  EXPECT_NEAR(radii[1], 0.04, 1e-12);
  ASSERT_EQ(rig.joints.size(), 2U);
  EXPECT_EQ(rig.points[0].joint, 0);
  EXPECT_EQ(rig.points[1].joint, 1);
  const auto& bone = rig.log.back();
  EXPECT_EQ(bone.parent_joint, 0U);
  EXPECT_EQ(bone.anchor.primitive, 1U);
}

TEST(SketchStateMachine, RejectsBadParameters) {
  sk::SketchParams p;
  p.dwell_ticks = 0;
  EXPECT_THROW(sk::SketchStateMachine{p}, std::invalid_argument);
  p = {};
  p.pick_leave_radius_m = p.pick_enter_radius_m * 0.5;
  EXPECT_THROW(sk::SketchStateMachine{p}, std::invalid_argument);
  p = {};
  p.dominant_hand = 2;
  EXPECT_THROW(sk::SketchStateMachine{p}, std::invalid_argument);
}

TEST(SketchDocs, TheDocShowsTheTable) {
  const std::string path = std::string(SB_SOURCE_DIR) + "/docs/sketching.md";
  std::ifstream f(path);
  ASSERT_TRUE(f) << path;
  std::stringstream ss;
  ss << f.rdbuf();
  const std::string doc = ss.str();
  const std::string begin =
      "<!-- transition-table:begin (generated from kSketchTransitions: do not edit by hand) -->\n";
  const std::string end = "<!-- transition-table:end -->";
  const auto b = doc.find(begin);
  const auto e = doc.find(end);
  ASSERT_NE(b, std::string::npos);
  ASSERT_NE(e, std::string::npos);
  const std::string section = doc.substr(b + begin.size(), e - b - begin.size());
  const std::string want = sk::transition_table_markdown();
  if (section != want && std::getenv("SB_UPDATE_DOCS") != nullptr) {
    std::ofstream o(path, std::ios::trunc);
    o << doc.substr(0, b + begin.size()) << want << doc.substr(e);
    GTEST_SKIP() << "rewrote " << path;
  }
  EXPECT_EQ(section, want) << "docs/sketching.md is out of date; run this test with "
                              "SB_UPDATE_DOCS=1 to regenerate its table";
}
