#include "app/sketch_state_machine.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace sb::app::sketch {

namespace {

using haptics::Posture;
namespace mb = modeling::metaballs;

int other(int h) noexcept {
  return 1 - h;
}

bool is_any_role(Trigger t) noexcept {
  switch (t) {
    case Trigger::kCancelButton:
    case Trigger::kAnyBecomesPoint:
    case Trigger::kAnyBecomesTwo:
    case Trigger::kAnyBecomesFist:
    case Trigger::kAnyBecomesOpen:
      return true;
    default:
      return false;
  }
}

const PickPoint* find_point(const SketchWorld& world, const mb::Anchor& a) noexcept {
  for (const auto& p : world.points) {
    if (p.anchor == a) {
      return &p;
    }
  }
  return nullptr;
}

// Which fingers a posture has extended (index .. little; the thumb is not guided).
std::array<bool, haptics::kFingers> extended_fingers(Posture p) noexcept {
  switch (p) {
    case Posture::kPointing:
      return {false, true, false, false, false};
    case Posture::kTwoFingers:
      return {false, true, true, false, false};
    case Posture::kOpen:
      return {false, true, true, true, true};
    default:
      return {};
  }
}

const StateBehaviour& behaviour(State s) noexcept {
  for (const auto& b : kStateBehaviours) {
    if (b.state == s) {
      return b;
    }
  }
  return kStateBehaviours[0];
}

}  // namespace

const char* state_name(State s) noexcept {
  switch (s) {
    case State::kRest:
      return "rest";
    case State::kPreviewMetaball:
      return "preview_metaball";
    case State::kMetaballRadius:
      return "metaball_radius";
    case State::kMetalineOneHand:
      return "metaline_one_hand";
    case State::kPreviewMetaline:
      return "preview_metaline";
    case State::kMetalineRadius:
      return "metaline_radius";
    case State::kSelectPoint:
      return "select_point";
    case State::kPointSelected:
      return "point_selected";
    case State::kCreateBone:
      return "create_bone";
    case State::kMoveExtremity:
      return "move_extremity";
    case State::kTimeline:
      return "timeline";
    case State::kRotateWorkspace:
      return "rotate_workspace";
    case State::kAnyButRest:
      return "any_but_rest";
  }
  return "?";
}

const char* trigger_name(Trigger t) noexcept {
  switch (t) {
    case Trigger::kCancelButton:
      return "cancel button down (either hand)";
    case Trigger::kAnyBecomesPoint:
      return "a hand becomes point";
    case Trigger::kAnyBecomesTwo:
      return "a hand becomes two";
    case Trigger::kAnyBecomesFist:
      return "a hand becomes fist";
    case Trigger::kAnyBecomesOpen:
      return "a hand becomes open";
    case Trigger::kActiveBecomesFist:
      return "active hand becomes fist";
    case Trigger::kActiveBecomesOpen:
      return "active hand becomes open";
    case Trigger::kActiveChanges:
      return "active hand changes posture";
    case Trigger::kOtherBecomesTwo:
      return "other hand becomes two";
    case Trigger::kActiveNearPoint:
      return "active finger near a pick point";
    case Trigger::kActiveAwayFromPoint:
      return "active finger away from its pick point";
  }
  return "?";
}

const char* guard_name(Guard g) noexcept {
  switch (g) {
    case Guard::kNone:
      return "-";
    case Guard::kNearPoint:
      return "near a pick point";
    case Guard::kNotNearPoint:
      return "not near a pick point";
    case Guard::kOtherIsTwo:
      return "other hand is two";
    case Guard::kOtherIsFist:
      return "other hand is fist";
    case Guard::kInJointSphere:
      return "in a joint's collision sphere";
    case Guard::kOnTimeline:
      return "on the timeline widget";
    case Guard::kOnWorkspaceHandle:
      return "on the workspace handle";
    case Guard::kNoRoot:
      return "no root yet";
    case Guard::kHasRoot:
      return "a root exists";
    case Guard::kValidBoneEnd:
      return "near a point that makes a bone with the selection";
  }
  return "?";
}

const char* action_name(Action a) noexcept {
  switch (a) {
    case Action::kNone:
      return "-";
    case Action::kCancel:
      return "cancel";
    case Action::kCreateMetaball:
      return "create_metaball";
    case Action::kCreateMetaline:
      return "create_metaline";
    case Action::kSelect:
      return "select";
    case Action::kCreateRoot:
      return "create_root";
    case Action::kCreateBone:
      return "create_bone";
    case Action::kGrabJoint:
      return "grab joint";
    case Action::kReleaseJoint:
      return "record_key";
    case Action::kGrabTimeline:
      return "grab timeline";
    case Action::kGrabWorkspace:
      return "grab workspace";
  }
  return "?";
}

const char* command_name(CommandKind k) noexcept {
  switch (k) {
    case CommandKind::kCreateMetaball:
      return "create_metaball";
    case CommandKind::kCreateMetaline:
      return "create_metaline";
    case CommandKind::kSetRadius:
      return "set_radius";
    case CommandKind::kSelect:
      return "select";
    case CommandKind::kClearSelection:
      return "clear_selection";
    case CommandKind::kCreateRoot:
      return "create_root";
    case CommandKind::kCreateBone:
      return "create_bone";
    case CommandKind::kMoveExtremity:
      return "move_extremity";
    case CommandKind::kRecordKey:
      return "record_key";
    case CommandKind::kTimelineTime:
      return "timeline_time";
    case CommandKind::kRotateWorkspace:
      return "rotate_workspace";
  }
  return "?";
}

std::string transition_table_markdown() {
  std::string s;
  s += "| # | from | trigger | guard | to | action |\n";
  s += "| --- | --- | --- | --- | --- | --- |\n";
  int i = 0;
  for (const auto& t : kSketchTransitions) {
    s += "| " + std::to_string(i++) + " | " +
         (t.from == State::kAnyButRest ? std::string("any but rest")
                                       : std::string("`") + state_name(t.from) + "`") +
         " | " + trigger_name(t.trigger) + " | " + guard_name(t.guard) + " | `" + state_name(t.to) +
         "` | " + action_name(t.action) + " |\n";
  }
  s += "\n";
  s += "| state | pull active hand toward | pull other hand toward | every tick |\n";
  s += "| --- | --- | --- | --- |\n";
  for (const auto& b : kStateBehaviours) {
    const auto name = [](Posture p) {
      return p == Posture::kUnknown ? std::string("-") : std::string(haptics::posture_name(p));
    };
    s += std::string("| `") + state_name(b.state) + "` | " + name(b.active_toward) + " | " +
         name(b.other_toward) + " | " + b.each_tick + " |\n";
  }
  return s;
}

Eigen::Vector3d attractor_force_n(const Eigen::Vector3d& finger_m,
                                  const Eigen::Vector3d& closest_m) noexcept {
  const Eigen::Vector3d d = closest_m - finger_m;
  const double r_m = d.norm();
  if (!(r_m > 0.0) || !std::isfinite(r_m)) {
    return Eigen::Vector3d::Zero();
  }
  const double magnitude_n = std::min(kAttractorNPerM * r_m, kAttractorMaxN);
  return d * (magnitude_n / r_m);
}

SketchStateMachine::SketchStateMachine(const SketchParams& params) : params_(params) {
  if (params_.dwell_ticks < 1) {
    throw std::invalid_argument("sketch state machine: dwell_ticks = " +
                                std::to_string(params_.dwell_ticks) + ", expected >= 1");
  }
  if (!(params_.min_confidence >= 0.0 && params_.min_confidence <= 1.0)) {
    throw std::invalid_argument("sketch state machine: min_confidence = " +
                                std::to_string(params_.min_confidence) + ", expected in [0, 1]");
  }
  if (params_.dominant_hand != haptics::kLeftHand && params_.dominant_hand != haptics::kRightHand) {
    throw std::invalid_argument("sketch state machine: dominant_hand = " +
                                std::to_string(params_.dominant_hand) + ", expected 0 or 1");
  }
  if (!(params_.pick_enter_radius_m > 0.0) ||
      !(params_.pick_leave_radius_m >= params_.pick_enter_radius_m) ||
      !(params_.joint_sphere_radius_m > 0.0)) {
    throw std::invalid_argument(
        "sketch state machine: pick_enter_radius_m, pick_leave_radius_m, joint_sphere_radius_m "
        "= " +
        std::to_string(params_.pick_enter_radius_m) + ", " +
        std::to_string(params_.pick_leave_radius_m) + ", " +
        std::to_string(params_.joint_sphere_radius_m) + ", expected positive with enter <= leave");
  }
  active_ = params_.dominant_hand;
}

void SketchStateMachine::track_hand(int h, const HandInput& in, const SketchWorld& world) noexcept {
  HandTrack& t = hands_[h];
  t.changed = false;
  t.cancel_edge = false;
  t.tracked = in.tracked && in.point_world_m.allFinite();
  if (!t.tracked) {
    return;  // posture, position, buttons and proximity hold their last values
  }
  t.point_m = in.point_world_m;
  t.curl = in.curl;
  t.cancel_edge = (in.buttons & kCancelButtonMask) != 0 && (t.buttons & kCancelButtonMask) == 0;
  t.buttons = in.buttons;

  // Debounce: only confident, known postures are evidence.
  if (in.posture != Posture::kUnknown && in.confidence >= params_.min_confidence) {
    if (in.posture == t.stable) {
      t.candidate = in.posture;
      t.candidate_ticks = 0;
    } else if (in.posture == t.candidate) {
      ++t.candidate_ticks;
    } else {
      t.candidate = in.posture;
      t.candidate_ticks = 1;
    }
    if (t.candidate != t.stable && t.candidate_ticks >= params_.dwell_ticks) {
      t.stable = t.candidate;
      t.candidate_ticks = 0;
      t.changed = true;
    }
  }

  // Proximity with hysteresis: keep the current point until past the leave radius, else take
  // the nearest within the enter radius.
  if (t.near_point >= 0) {
    const auto i = static_cast<std::size_t>(t.near_point);
    if (i >= world.points.size() ||
        (world.points[i].position_m - t.point_m).norm() > params_.pick_leave_radius_m) {
      t.near_point = -1;
    }
  }
  if (t.near_point < 0) {
    double best = params_.pick_enter_radius_m;
    for (std::size_t i = 0; i < world.points.size(); ++i) {
      const double d = (world.points[i].position_m - t.point_m).norm();
      if (d <= best) {
        best = d;
        t.near_point = static_cast<int>(i);
      }
    }
  }
}

bool SketchStateMachine::trigger_holds(Trigger t, int h) const noexcept {
  const HandTrack& x = hands_[h];
  const auto became = [&](Posture p) { return x.changed && x.stable == p; };
  switch (t) {
    case Trigger::kCancelButton:
      return x.cancel_edge;
    case Trigger::kAnyBecomesPoint:
      return became(Posture::kPointing);
    case Trigger::kAnyBecomesTwo:
      return became(Posture::kTwoFingers);
    case Trigger::kAnyBecomesFist:
      return became(Posture::kFist);
    case Trigger::kAnyBecomesOpen:
      return became(Posture::kOpen);
    case Trigger::kActiveBecomesFist:
      return h == active_ && became(Posture::kFist);
    case Trigger::kActiveBecomesOpen:
      return h == active_ && became(Posture::kOpen);
    case Trigger::kActiveChanges:
      return h == active_ && x.changed;
    case Trigger::kOtherBecomesTwo:
      return h == other(active_) && became(Posture::kTwoFingers);
    case Trigger::kActiveNearPoint:
      return h == active_ && x.tracked && x.near_point >= 0;
    case Trigger::kActiveAwayFromPoint:
      return h == active_ && x.tracked && x.near_point < 0;
  }
  return false;
}

int SketchStateMachine::joint_sphere_at(int h, const SketchWorld& world) const noexcept {
  int best = -1;
  double best_d = params_.joint_sphere_radius_m;
  for (std::size_t i = 0; i < world.joints.size(); ++i) {
    const double d = (world.joints[i].position_m - hands_[h].point_m).norm();
    if (d <= best_d) {
      best_d = d;
      best = static_cast<int>(i);
    }
  }
  return best;
}

int SketchStateMachine::bone_end_for(int h, const SketchWorld& world) const noexcept {
  const int n = hands_[h].near_point;
  if (!has_selection_ || n < 0 || static_cast<std::size_t>(n) >= world.points.size()) {
    return -1;
  }
  const PickPoint& target = world.points[static_cast<std::size_t>(n)];
  const PickPoint* sel = find_point(world, selection_.anchor);
  if (sel == nullptr || target.anchor == sel->anchor) {
    return -1;
  }
  return (sel->joint >= 0) != (target.joint >= 0) ? n : -1;
}

bool SketchStateMachine::guard_holds(Guard g, int h, const SketchWorld& world) const noexcept {
  const HandTrack& x = hands_[h];
  switch (g) {
    case Guard::kNone:
      return true;
    case Guard::kNearPoint:
      return x.near_point >= 0;
    case Guard::kNotNearPoint:
      return x.near_point < 0;
    case Guard::kOtherIsTwo:
      return hands_[other(h)].stable == Posture::kTwoFingers;
    case Guard::kOtherIsFist:
      return hands_[other(h)].stable == Posture::kFist;
    case Guard::kInJointSphere:
      return joint_sphere_at(h, world) >= 0;
    case Guard::kOnTimeline: {
      const auto& w = world.timeline;
      return w.present &&
             (mb::closest_point_on_segment(x.point_m, w.start_m, w.end_m) - x.point_m).norm() <=
                 w.grab_radius_m;
    }
    case Guard::kOnWorkspaceHandle: {
      const auto& w = world.workspace;
      return w.present && (w.handle_m - x.point_m).norm() <= w.grab_radius_m;
    }
    case Guard::kNoRoot:
      return !world.has_root;
    case Guard::kHasRoot:
      return world.has_root;
    case Guard::kValidBoneEnd:
      return bone_end_for(h, world) >= 0;
  }
  return false;
}

void SketchStateMachine::emit(SketchOutput& out, const Command& c) const noexcept {
  if (out.command_count < out.commands.size()) {
    out.commands[out.command_count++] = c;
  }
}

void SketchStateMachine::act(Action a, int h, const SketchWorld& world,
                             SketchOutput& out) noexcept {
  Command c;
  c.hand = h;
  switch (a) {
    case Action::kNone:
      return;
    case Action::kCancel:
      if (has_selection_) {
        c.kind = CommandKind::kClearSelection;
        emit(out, c);
      }
      has_selection_ = false;
      return;
    case Action::kCreateMetaball:
      centre_m_ = hands_[h].point_m;
      c.kind = CommandKind::kCreateMetaball;
      c.a_m = centre_m_;
      emit(out, c);
      return;
    case Action::kCreateMetaline:
      line_a_m_ = hands_[haptics::kLeftHand].point_m;
      line_b_m_ = hands_[haptics::kRightHand].point_m;
      c.kind = CommandKind::kCreateMetaline;
      c.a_m = line_a_m_;
      c.b_m = line_b_m_;
      emit(out, c);
      return;
    case Action::kSelect: {
      const int n = hands_[h].near_point;
      if (n < 0 || static_cast<std::size_t>(n) >= world.points.size()) {
        return;
      }
      selection_ = world.points[static_cast<std::size_t>(n)];
      has_selection_ = true;
      c.kind = CommandKind::kSelect;
      c.anchor = selection_.anchor;
      c.a_m = selection_.position_m;
      emit(out, c);
      return;
    }
    case Action::kCreateRoot:
      if (has_selection_) {
        c.kind = CommandKind::kCreateRoot;
        c.anchor = selection_.anchor;
        emit(out, c);
        has_selection_ = false;
      }
      return;
    case Action::kCreateBone: {
      const int n = bone_end_for(h, world);
      const PickPoint* sel = find_point(world, selection_.anchor);
      if (n < 0 || sel == nullptr) {
        return;
      }
      const PickPoint& target = world.points[static_cast<std::size_t>(n)];
      const PickPoint& parent = sel->joint >= 0 ? *sel : target;
      const PickPoint& child = sel->joint >= 0 ? target : *sel;
      c.kind = CommandKind::kCreateBone;
      c.parent_joint = static_cast<std::size_t>(parent.joint);
      c.anchor = child.anchor;
      c.a_m = child.position_m;
      emit(out, c);
      has_selection_ = false;
      return;
    }
    case Action::kGrabJoint: {
      const int j = joint_sphere_at(h, world);
      if (j < 0) {
        return;
      }
      const JointView& jv = world.joints[static_cast<std::size_t>(j)];
      grabbed_joint_ = jv.joint;
      grabbed_bone_length_m_ = jv.has_parent ? (jv.position_m - jv.parent_m).norm() : 0.0;
      grab_offset_m_ = jv.position_m - hands_[h].point_m;
      return;
    }
    case Action::kReleaseJoint:
      c.kind = CommandKind::kRecordKey;
      emit(out, c);
      return;
    case Action::kGrabTimeline:
      return;
    case Action::kGrabWorkspace:
      last_rotation_dir_ = hands_[h].point_m - world.workspace.centre_m;
      return;
  }
}

void SketchStateMachine::each_tick(const SketchWorld& world, SketchOutput& out) noexcept {
  const int h = active_;
  const HandTrack& x = hands_[h];
  Command c;
  c.hand = h;
  switch (state_) {
    case State::kRest:
    case State::kMetalineOneHand:
    case State::kAnyButRest:
      return;
    case State::kPreviewMetaball:
      out.preview = {PreviewKind::kBall, x.point_m, x.point_m};
      return;
    case State::kMetaballRadius: {
      if (!x.tracked) {
        return;
      }
      c.kind = CommandKind::kSetRadius;
      c.radius_m = (x.point_m - centre_m_).norm();
      emit(out, c);
      auto& f = out.forces[static_cast<std::size_t>(h)];
      f.wrist_world_n = attractor_force_n(x.point_m, centre_m_);
      f.attractor = true;
      f.attractor_a_m = centre_m_;
      f.attractor_b_m = centre_m_;
      return;
    }
    case State::kPreviewMetaline:
      out.preview = {PreviewKind::kSegment, hands_[haptics::kLeftHand].point_m,
                     hands_[haptics::kRightHand].point_m};
      return;
    case State::kMetalineRadius: {
      const int d = params_.dominant_hand;
      const HandTrack& dx = hands_[d];
      if (!dx.tracked) {
        return;
      }
      const Eigen::Vector3d closest =
          mb::closest_point_on_segment(dx.point_m, line_a_m_, line_b_m_);
      c.hand = d;
      c.kind = CommandKind::kSetRadius;
      c.radius_m = (dx.point_m - closest).norm();
      emit(out, c);
      auto& f = out.forces[static_cast<std::size_t>(d)];
      f.wrist_world_n = attractor_force_n(dx.point_m, closest);
      f.attractor = true;
      f.attractor_a_m = line_a_m_;
      f.attractor_b_m = line_b_m_;
      return;
    }
    case State::kSelectPoint:
      if (x.near_point >= 0 && static_cast<std::size_t>(x.near_point) < world.points.size()) {
        const auto& p = world.points[static_cast<std::size_t>(x.near_point)].position_m;
        out.preview = {PreviewKind::kHighlight, p, p};
      }
      return;
    case State::kPointSelected:
      if (const PickPoint* sel = find_point(world, selection_.anchor)) {
        out.preview = {PreviewKind::kHighlight, sel->position_m, sel->position_m};
      }
      return;
    case State::kCreateBone:
      if (const PickPoint* sel = find_point(world, selection_.anchor)) {
        out.preview = {PreviewKind::kBone, sel->position_m, x.point_m};
      }
      return;
    case State::kMoveExtremity: {
      if (!x.tracked) {
        return;
      }
      const JointView* jv = nullptr;
      for (const auto& j : world.joints) {
        if (j.joint == grabbed_joint_) {
          jv = &j;
        }
      }
      if (jv == nullptr) {
        return;
      }
      const Eigen::Vector3d wanted = x.point_m + grab_offset_m_;
      Eigen::Vector3d target = wanted;
      if (jv->has_parent) {
        const Eigen::Vector3d d = wanted - jv->parent_m;
        const double n = d.norm();
        if (!(n > 0.0)) {
          return;  // no direction: the bone stays as it is
        }
        target = jv->parent_m + d * (grabbed_bone_length_m_ / n);
      }
      c.kind = CommandKind::kMoveExtremity;
      c.joint = grabbed_joint_;
      c.a_m = target;
      emit(out, c);
      // The spring acts on the finger: from where the hand wants the joint to where it can be.
      Eigen::Vector3d f = (target - wanted) * kBoneSpringNPerM;
      const double fn = f.norm();
      if (fn > kBoneSpringMaxN) {
        f *= kBoneSpringMaxN / fn;
      }
      out.forces[static_cast<std::size_t>(h)].wrist_world_n = f;
      return;
    }
    case State::kTimeline: {
      const auto& w = world.timeline;
      if (!x.tracked || !w.present) {
        return;
      }
      const Eigen::Vector3d axis = w.end_m - w.start_m;
      const double len2 = axis.squaredNorm();
      const double u =
          len2 > 0.0 ? std::clamp((x.point_m - w.start_m).dot(axis) / len2, 0.0, 1.0) : 0.0;
      c.kind = CommandKind::kTimelineTime;
      c.time_s = u * w.duration_s;
      emit(out, c);
      return;
    }
    case State::kRotateWorkspace: {
      if (!x.tracked) {
        return;
      }
      const Eigen::Vector3d dir = x.point_m - world.workspace.centre_m;
      if (!(dir.norm() > 0.0) || !(last_rotation_dir_.norm() > 0.0)) {
        return;
      }
      c.kind = CommandKind::kRotateWorkspace;
      c.a_m = world.workspace.centre_m;
      c.rotation = Eigen::Quaterniond::FromTwoVectors(last_rotation_dir_, dir);
      last_rotation_dir_ = dir;
      emit(out, c);
      return;
    }
  }
}

void SketchStateMachine::finger_guidance(SketchOutput& out) const noexcept {
  const StateBehaviour& b = behaviour(state_);
  for (int h = 0; h < haptics::kHands; ++h) {
    const HandTrack& x = hands_[h];
    const Posture toward = h == active_ ? b.active_toward : b.other_toward;
    const auto ext = extended_fingers(toward);
    auto& pull = out.forces[static_cast<std::size_t>(h)].finger_pull_n;
    for (int f = 0; f < haptics::kFingers; ++f) {
      const double curl = x.curl[static_cast<std::size_t>(f)];
      pull[static_cast<std::size_t>(f)] =
          x.tracked && ext[static_cast<std::size_t>(f)] && std::isfinite(curl)
              ? std::clamp(kFingerPullNPerCurl * curl, 0.0, kFingerPullMaxN)
              : 0.0;
    }
  }
}

void SketchStateMachine::step(const SketchInput& in, const SketchWorld& world,
                              SketchOutput& out) noexcept {
  out.command_count = 0;
  out.forces = {};
  out.preview = {};
  out.fired_row = -1;
  for (int h = 0; h < haptics::kHands; ++h) {
    track_hand(h, in.hands[static_cast<std::size_t>(h)], world);
  }

  const int order[2] = {params_.dominant_hand, other(params_.dominant_hand)};
  for (std::size_t r = 0; r < kSketchTransitions.size() && out.fired_row < 0; ++r) {
    const Transition& t = kSketchTransitions[r];
    const bool from_matches =
        t.from == state_ || (t.from == State::kAnyButRest && state_ != State::kRest);
    if (!from_matches) {
      continue;
    }
    for (int h : order) {
      if (!trigger_holds(t.trigger, h) || !guard_holds(t.guard, h, world)) {
        continue;
      }
      if (is_any_role(t.trigger)) {
        active_ = h;
      }
      act(t.action, h, world, out);
      state_ = t.to;
      out.fired_row = static_cast<int>(r);
      break;
    }
  }
  each_tick(world, out);
  finger_guidance(out);
}

}  // namespace sb::app::sketch
