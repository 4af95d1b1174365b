// The two-hand interaction state machine of metaball sketching (seed 003, section 3.5 and
// Fig. 5; docs/sketching.md).
//
// Once per simulation tick it takes what the haptic runtime recognised of both hands (posture
// with confidence and finger curls from haptics::PostureRecognizer, the pointing position in
// the world frame, buttons) and a read-only view of what can be picked (primitive centres and
// metaline ends, skeleton joints, the timeline widget, the workspace rotation handle), and
// returns modeling commands as values plus force requests. It changes no model and talks to no
// device: the wiring applies the commands to the session and hands the force requests to the
// haptic loop, where every one passes through that actuator's haptics::ForceGuard.
//
// Every transition is one row of kSketchTransitions ({from, trigger, guard, to, action}); rows
// are tried in order and the first whose trigger and guard hold fires (one per tick). Posture
// triggers are edges of a debounced posture: a hand's posture changes only after the
// recogniser reported the new one, with at least min_confidence, for dwell_ticks consecutive
// confident ticks; a different confident posture restarts the count, unknown or unconfident
// ticks neither count nor restart it. Proximity to a pick point has its own hysteresis (enter
// and leave radii). So noise near a posture or distance boundary does not flicker.
//
// Lengths are metres in the world frame, forces newtons in the world frame, finger pulls
// newtons per finger (thumb .. little, >= 0: a finger actuator only pulls a finger open).
//
// Threading: a machine belongs to the simulation thread. step() never allocates, locks or
// throws. The table and the *_name() functions are constants, readable from any thread;
// transition_table_markdown() allocates (docs and tests only).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>

#include <Eigen/Geometry>

#include "haptics/devices/force_actuator.h"
#include "haptics/devices/workstation.h"
#include "haptics/posture.h"
#include "modeling/metaballs/skeleton.h"

namespace sb::app::sketch {

// The paper's attractor while a radius is set: 0.2 N per cm of radius toward the centre, at
// most 16 N (its 80 cm workspace).
inline constexpr double kAttractorNPerM = 20.0;  // 0.2 N/cm
inline constexpr double kAttractorMaxN = 16.0;
// Feel of the fixed bone length while an extremity is dragged: a spring from the hand to the
// extremity (which stays on its sphere around the parent joint).
inline constexpr double kBoneSpringNPerM = 150.0;
inline constexpr double kBoneSpringMaxN = 8.0;
// Guidance pull on a finger that the next posture wants extended, per unit of curl beyond
// the target (gentle: the CyberGrasp is rated 10 N).
inline constexpr double kFingerPullNPerCurl = 1.0;
inline constexpr double kFingerPullMaxN = 1.0;
// Debounce of the recognised postures.
inline constexpr int kDefaultDwellTicks = 50;  // 50 ms at the 1 kHz simulation tick
inline constexpr double kDefaultMinConfidence = 0.3;
// A hand is near a pick point inside the enter radius and stays near it until past the leave
// radius.
inline constexpr double kPickEnterRadiusM = 0.02;
inline constexpr double kPickLeaveRadiusM = 0.03;
// Radius of a joint's collision sphere (what a hand grabs to move a bone extremity).
inline constexpr double kJointSphereRadiusM = 0.03;
// The button (bit of either hand's buttons) that cancels back to rest.
inline constexpr std::uint32_t kCancelButtonMask = 1U << 0;
inline constexpr std::size_t kMaxCommandsPerTick = 4;

enum class State : std::uint8_t {
  kRest,
  kPreviewMetaball,  // one hand points: a ball previewed at the finger
  kMetaballRadius,   // the hand closed: ball created, its radius follows the finger
  kMetalineOneHand,  // one hand shows two fingers; the other is guided to do the same
  kPreviewMetaline,  // both hands show two fingers: a segment previewed between them
  kMetalineRadius,   // both hands closed: line created, its radius follows the finger
  kSelectPoint,      // a pointing finger is near a centre or extremity (highlighted)
  kPointSelected,    // the hand closed on it: selected
  kCreateBone,       // a root exists: pointing at the bone's other end
  kMoveExtremity,    // a hand grabbed a joint's collision sphere
  kTimeline,         // a hand grabbed the timeline widget
  kRotateWorkspace,  // a hand grabbed the workspace rotation handle
  kAnyButRest,       // table wildcard only: never a machine's state
};
inline constexpr int kStateCount = static_cast<int>(State::kAnyButRest);

enum class Trigger : std::uint8_t {
  kCancelButton,         // the cancel button went down on either hand
  kAnyBecomesPoint,      // a hand's debounced posture became pointing
  kAnyBecomesTwo,        // ... became index and middle out
  kAnyBecomesFist,       // ... became a fist
  kAnyBecomesOpen,       // ... became open
  kActiveBecomesFist,    // the active hand's posture became a fist
  kActiveBecomesOpen,    // ... became open
  kActiveChanges,        // ... became anything else than it was
  kOtherBecomesTwo,      // the other hand's posture became two fingers
  kActiveNearPoint,      // the active hand came within the enter radius of a pick point
  kActiveAwayFromPoint,  // the active hand left the leave radius of its pick point
};

enum class Guard : std::uint8_t {
  kNone,
  kNearPoint,  // the hand is near a pick point
  kNotNearPoint,
  kOtherIsTwo,  // the other hand's posture is two fingers
  kOtherIsFist,
  kInJointSphere,      // the hand is inside a joint's collision sphere
  kOnTimeline,         // ... inside the timeline widget's grab radius
  kOnWorkspaceHandle,  // ... inside the workspace handle
  kNoRoot,             // the skeleton has no root yet
  kHasRoot,
  kValidBoneEnd,  // near a point that makes a bone with the selection (one end a joint)
};

enum class Action : std::uint8_t {
  kNone,
  kCancel,          // drop selection, preview and grab
  kCreateMetaball,  // at the active finger
  kCreateMetaline,  // between both fingers
  kSelect,          // the point the active hand is near
  kCreateRoot,      // at the selection
  kCreateBone,      // between the selection and the point the hand is near
  kGrabJoint,
  kReleaseJoint,  // records a key frame of the new pose
  kGrabTimeline,
  kGrabWorkspace,
};

struct Transition {
  State from;
  Trigger trigger;
  Guard guard;
  State to;
  Action action;
};

// The one table (docs/sketching.md shows it). Rows are tried in order; the first that holds
// fires. A row whose trigger names "a hand" is tried for the dominant hand first, and the hand
// that fires it becomes the active hand.
inline constexpr std::array kSketchTransitions{
    Transition{State::kAnyButRest, Trigger::kCancelButton, Guard::kNone, State::kRest,
               Action::kCancel},

    Transition{State::kRest, Trigger::kAnyBecomesPoint, Guard::kNearPoint, State::kSelectPoint,
               Action::kNone},
    Transition{State::kRest, Trigger::kAnyBecomesPoint, Guard::kNotNearPoint,
               State::kPreviewMetaball, Action::kNone},
    Transition{State::kRest, Trigger::kAnyBecomesTwo, Guard::kOtherIsTwo, State::kPreviewMetaline,
               Action::kNone},
    Transition{State::kRest, Trigger::kAnyBecomesTwo, Guard::kNone, State::kMetalineOneHand,
               Action::kNone},
    Transition{State::kRest, Trigger::kAnyBecomesFist, Guard::kInJointSphere, State::kMoveExtremity,
               Action::kGrabJoint},
    Transition{State::kRest, Trigger::kAnyBecomesFist, Guard::kOnTimeline, State::kTimeline,
               Action::kGrabTimeline},
    Transition{State::kRest, Trigger::kAnyBecomesFist, Guard::kOnWorkspaceHandle,
               State::kRotateWorkspace, Action::kGrabWorkspace},

    Transition{State::kPreviewMetaball, Trigger::kActiveBecomesFist, Guard::kNone,
               State::kMetaballRadius, Action::kCreateMetaball},
    Transition{State::kPreviewMetaball, Trigger::kActiveNearPoint, Guard::kNone,
               State::kSelectPoint, Action::kNone},
    Transition{State::kPreviewMetaball, Trigger::kActiveChanges, Guard::kNone, State::kRest,
               Action::kCancel},

    Transition{State::kMetaballRadius, Trigger::kActiveChanges, Guard::kNone, State::kRest,
               Action::kNone},

    Transition{State::kMetalineOneHand, Trigger::kOtherBecomesTwo, Guard::kNone,
               State::kPreviewMetaline, Action::kNone},
    Transition{State::kMetalineOneHand, Trigger::kActiveChanges, Guard::kNone, State::kRest,
               Action::kCancel},

    Transition{State::kPreviewMetaline, Trigger::kAnyBecomesFist, Guard::kOtherIsFist,
               State::kMetalineRadius, Action::kCreateMetaline},
    Transition{State::kPreviewMetaline, Trigger::kAnyBecomesPoint, Guard::kNone, State::kRest,
               Action::kCancel},
    Transition{State::kPreviewMetaline, Trigger::kAnyBecomesOpen, Guard::kNone, State::kRest,
               Action::kCancel},

    Transition{State::kMetalineRadius, Trigger::kAnyBecomesOpen, Guard::kNone, State::kRest,
               Action::kNone},

    Transition{State::kSelectPoint, Trigger::kActiveBecomesFist, Guard::kNone,
               State::kPointSelected, Action::kSelect},
    Transition{State::kSelectPoint, Trigger::kActiveAwayFromPoint, Guard::kNone,
               State::kPreviewMetaball, Action::kNone},
    Transition{State::kSelectPoint, Trigger::kActiveChanges, Guard::kNone, State::kRest,
               Action::kCancel},

    Transition{State::kPointSelected, Trigger::kActiveBecomesOpen, Guard::kNoRoot, State::kRest,
               Action::kCreateRoot},
    Transition{State::kPointSelected, Trigger::kActiveBecomesOpen, Guard::kHasRoot,
               State::kCreateBone, Action::kNone},
    Transition{State::kPointSelected, Trigger::kActiveChanges, Guard::kNone, State::kRest,
               Action::kCancel},

    Transition{State::kCreateBone, Trigger::kActiveBecomesFist, Guard::kValidBoneEnd, State::kRest,
               Action::kCreateBone},
    Transition{State::kCreateBone, Trigger::kActiveBecomesFist, Guard::kNone, State::kRest,
               Action::kCancel},

    Transition{State::kMoveExtremity, Trigger::kActiveChanges, Guard::kNone, State::kRest,
               Action::kReleaseJoint},
    Transition{State::kTimeline, Trigger::kActiveChanges, Guard::kNone, State::kRest,
               Action::kNone},
    Transition{State::kRotateWorkspace, Trigger::kActiveChanges, Guard::kNone, State::kRest,
               Action::kNone},
};

// What each state guides the hands toward (finger pulls) and does every tick.
struct StateBehaviour {
  State state;
  haptics::Posture active_toward;  // kUnknown: no guidance
  haptics::Posture other_toward;
  const char* each_tick;  // what the state emits every tick (for the docs)
};
inline constexpr std::array kStateBehaviours{
    StateBehaviour{State::kRest, haptics::Posture::kUnknown, haptics::Posture::kUnknown, "-"},
    StateBehaviour{State::kPreviewMetaball, haptics::Posture::kFist, haptics::Posture::kUnknown,
                   "preview ball at the finger"},
    StateBehaviour{State::kMetaballRadius, haptics::Posture::kOpen, haptics::Posture::kUnknown,
                   "set_radius = finger-centre distance; attractor force to the centre"},
    StateBehaviour{State::kMetalineOneHand, haptics::Posture::kUnknown,
                   haptics::Posture::kTwoFingers, "-"},
    StateBehaviour{State::kPreviewMetaline, haptics::Posture::kFist, haptics::Posture::kFist,
                   "preview segment between the fingers"},
    StateBehaviour{State::kMetalineRadius, haptics::Posture::kOpen, haptics::Posture::kUnknown,
                   "set_radius = dominant finger-segment distance; attractor force to the segment"},
    StateBehaviour{State::kSelectPoint, haptics::Posture::kFist, haptics::Posture::kUnknown,
                   "highlight the point"},
    StateBehaviour{State::kPointSelected, haptics::Posture::kOpen, haptics::Posture::kUnknown,
                   "highlight the selection"},
    StateBehaviour{State::kCreateBone, haptics::Posture::kPointing, haptics::Posture::kUnknown,
                   "preview bone from the selection to the finger"},
    StateBehaviour{
        State::kMoveExtremity, haptics::Posture::kOpen, haptics::Posture::kUnknown,
        "move_extremity to the finger's direction on the bone's sphere; bone spring force"},
    StateBehaviour{State::kTimeline, haptics::Posture::kOpen, haptics::Posture::kUnknown,
                   "timeline_time from the finger along the widget"},
    StateBehaviour{State::kRotateWorkspace, haptics::Posture::kOpen, haptics::Posture::kUnknown,
                   "rotate_workspace by the finger's turn about the centre"},
};

const char* state_name(State s) noexcept;
const char* trigger_name(Trigger t) noexcept;
const char* guard_name(Guard g) noexcept;
const char* action_name(Action a) noexcept;

// The transition and behaviour tables as markdown (the section between the markers in
// docs/sketching.md). Allocates.
std::string transition_table_markdown();

// ---- Inputs ---------------------------------------------------------------------------------

struct HandInput {
  bool tracked = false;  // false: posture, position and buttons of this tick are ignored
  haptics::Posture posture = haptics::Posture::kUnknown;  // haptics::PostureResult
  double confidence = 0.0;
  std::array<double, haptics::kFingers> curl{};             // 0 open .. 1 closed, thumb .. little
  Eigen::Vector3d point_world_m = Eigen::Vector3d::Zero();  // the pointing finger (or wrist)
  std::uint32_t buttons = 0;
};

struct SketchInput {
  std::array<HandInput, haptics::kHands> hands{};
};

// A primitive centre or metaline end, where it is now.
struct PickPoint {
  modeling::metaballs::Anchor anchor;
  Eigen::Vector3d position_m = Eigen::Vector3d::Zero();
  int joint = -1;  // the skeleton joint on this point, -1 when none
};

// A skeleton joint, where it is now: its collision sphere is centred there.
struct JointView {
  std::size_t joint = 0;
  Eigen::Vector3d position_m = Eigen::Vector3d::Zero();
  bool has_parent = false;  // false: the root (grabbing it moves the whole skeleton)
  Eigen::Vector3d parent_m = Eigen::Vector3d::Zero();
};

struct TimelineWidget {
  bool present = false;
  Eigen::Vector3d start_m = Eigen::Vector3d::Zero();  // time 0
  Eigen::Vector3d end_m = Eigen::Vector3d::Zero();    // time duration_s
  double duration_s = 0.0;
  double grab_radius_m = 0.03;
};

struct WorkspaceHandle {
  bool present = false;
  Eigen::Vector3d centre_m = Eigen::Vector3d::Zero();  // the rotation's centre
  Eigen::Vector3d handle_m = Eigen::Vector3d::Zero();  // what a hand grabs
  double grab_radius_m = 0.04;
};

// What the model offers to pick this tick (the wiring's view of the session; not owned).
struct SketchWorld {
  std::span<const PickPoint> points;
  std::span<const JointView> joints;
  bool has_root = false;
  TimelineWidget timeline;
  WorkspaceHandle workspace;
};

// ---- Outputs --------------------------------------------------------------------------------

enum class CommandKind : std::uint8_t {
  kCreateMetaball,  // a_m: centre; radius_m: 0 (set_radius follows)
  kCreateMetaline,  // a_m, b_m: ends (left hand, right hand)
  kSetRadius,       // radius_m of the primitive created last
  kSelect,          // anchor
  kClearSelection,
  kCreateRoot,       // anchor
  kCreateBone,       // parent_joint, anchor: the child's point
  kMoveExtremity,    // joint, a_m: where it goes (on its sphere; the root: anywhere)
  kRecordKey,        // store the pose as a key frame at the current timeline time
  kTimelineTime,     // time_s
  kRotateWorkspace,  // rotation about a_m (the centre), incremental since the last tick
};
const char* command_name(CommandKind k) noexcept;

struct Command {
  CommandKind kind = CommandKind::kClearSelection;
  int hand = haptics::kRightHand;
  Eigen::Vector3d a_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d b_m = Eigen::Vector3d::Zero();
  double radius_m = 0.0;
  modeling::metaballs::Anchor anchor;
  std::size_t joint = 0;
  std::size_t parent_joint = 0;
  double time_s = 0.0;
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
};

// Force requests for one hand: for the haptic loop, which passes them through the hand's
// force guards. Never send them to a device directly.
struct ForceRequest {
  Eigen::Vector3d wrist_world_n = Eigen::Vector3d::Zero();  // at this tick's finger position
  haptics::FingerForces finger_pull_n{};
  // The radius attractor as a law, for a haptic scene to evaluate at the loop's rate at the
  // finger's newest position: attractor_force_n(p, closest point of [a, b] to p) (a == b: a
  // ball's centre). When set, wrist_world_n is that law at this tick's position.
  bool attractor = false;
  Eigen::Vector3d attractor_a_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d attractor_b_m = Eigen::Vector3d::Zero();
};

enum class PreviewKind : std::uint8_t { kNone, kBall, kSegment, kBone, kHighlight };
struct Preview {
  PreviewKind kind = PreviewKind::kNone;
  Eigen::Vector3d a_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d b_m = Eigen::Vector3d::Zero();
};

struct SketchOutput {
  std::array<Command, kMaxCommandsPerTick> commands{};
  std::size_t command_count = 0;
  std::array<ForceRequest, haptics::kHands> forces{};
  Preview preview;
  int fired_row = -1;  // index into kSketchTransitions of this tick's transition, -1 none

  std::span<const Command> command_list() const { return {commands.data(), command_count}; }
};

struct SketchParams {
  int dominant_hand = haptics::kRightHand;
  int dwell_ticks = kDefaultDwellTicks;
  double min_confidence = kDefaultMinConfidence;
  double pick_enter_radius_m = kPickEnterRadiusM;
  double pick_leave_radius_m = kPickLeaveRadiusM;
  double joint_sphere_radius_m = kJointSphereRadiusM;
};

// The attractor of the paper for a finger at distance r from the centre (or segment): toward
// closest_m, 0.2 N/cm of r, at most 16 N; zero at the centre itself.
Eigen::Vector3d attractor_force_n(const Eigen::Vector3d& finger_m,
                                  const Eigen::Vector3d& closest_m) noexcept;

class SketchStateMachine {
 public:
  // Throws std::invalid_argument when dwell_ticks < 1, min_confidence is outside [0, 1], the
  // dominant hand is not 0 or 1, or the radii are not positive with enter <= leave.
  explicit SketchStateMachine(const SketchParams& params = {});

  // One simulation tick.
  void step(const SketchInput& in, const SketchWorld& world, SketchOutput& out) noexcept;

  State state() const noexcept { return state_; }
  const char* state_name() const noexcept { return sketch::state_name(state_); }
  int active_hand() const noexcept { return active_; }
  // The debounced posture of a hand (what the triggers see).
  haptics::Posture stable_posture(int hand) const noexcept { return hands_[hand].stable; }
  const SketchParams& params() const noexcept { return params_; }

 private:
  struct HandTrack {
    haptics::Posture stable = haptics::Posture::kUnknown;
    haptics::Posture candidate = haptics::Posture::kUnknown;
    int candidate_ticks = 0;
    bool changed = false;  // stable changed this tick
    bool tracked = false;
    Eigen::Vector3d point_m = Eigen::Vector3d::Zero();
    std::array<double, haptics::kFingers> curl{};
    std::uint32_t buttons = 0;
    bool cancel_edge = false;
    int near_point = -1;  // index into SketchWorld::points (with hysteresis), -1 none
  };

  void track_hand(int h, const HandInput& in, const SketchWorld& world) noexcept;
  bool trigger_holds(Trigger t, int h) const noexcept;
  bool guard_holds(Guard g, int h, const SketchWorld& world) const noexcept;
  void act(Action a, int h, const SketchWorld& world, SketchOutput& out) noexcept;
  void each_tick(const SketchWorld& world, SketchOutput& out) noexcept;
  void finger_guidance(SketchOutput& out) const noexcept;
  void emit(SketchOutput& out, const Command& c) const noexcept;
  int joint_sphere_at(int h, const SketchWorld& world) const noexcept;
  int bone_end_for(int h, const SketchWorld& world) const noexcept;

  SketchParams params_;
  State state_ = State::kRest;
  int active_ = haptics::kRightHand;
  std::array<HandTrack, haptics::kHands> hands_{};
  // Interaction memory.
  Eigen::Vector3d centre_m_ = Eigen::Vector3d::Zero();  // ball created
  Eigen::Vector3d line_a_m_ = Eigen::Vector3d::Zero();  // line created
  Eigen::Vector3d line_b_m_ = Eigen::Vector3d::Zero();
  bool has_selection_ = false;
  PickPoint selection_;
  std::size_t grabbed_joint_ = 0;
  double grabbed_bone_length_m_ = 0.0;
  Eigen::Vector3d grab_offset_m_ = Eigen::Vector3d::Zero();  // joint minus finger at the grab
  Eigen::Vector3d last_rotation_dir_ = Eigen::Vector3d::Zero();
};

}  // namespace sb::app::sketch
