// What the haptic loop evaluates: an immutable HapticScene published by the simulation thread
// (through a SnapshotExchange), asked once per loop tick for the forces on both hands, and an
// optional CompensationSource (calibration supplies gravity compensation) that adds forces in
// each actuator's own frame.
//
// Frames: ForceQuery poses are in the workbench (world) frame, after the loop applied
// T_world_ref for each tracker; the raw tracker poses are there too for compensation, which
// works in the arm's base frame. Scenes return wrist forces in the world frame; compensation
// returns them in the actuator's (tracker reference) frame. Finger pulls are scalars, newtons.
//
// Threading: evaluate() and add_compensation() run on the haptic loop thread and must never
// block, allocate, lock or throw. A scene is immutable once published; per-contact state that
// must persist between ticks (a proxy position) lives in the loop-owned ContactState.
#pragma once

#include <Eigen/Geometry>
#include <array>
#include <cstdint>

#include "haptics/devices/force_actuator.h"
#include "haptics/devices/glove.h"
#include "haptics/devices/workstation.h"
#include "haptics/render/proxy.h"

namespace sb::haptics {

struct HandQuery {
  // False when the wrist sample was missing or faulty this tick: poses then hold the last good
  // values, and a scene should not act on them (the guard is already ramping down).
  bool tracked = false;
  Eigen::Isometry3d T_world_tracker = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d T_ref_tracker = Eigen::Isometry3d::Identity();  // raw, device frame
  Eigen::Vector3d velocity_world_m_per_s = Eigen::Vector3d::Zero();
  bool glove_valid = false;
  GloveAngles angles_rad{};
  std::uint32_t buttons = 0;
};

struct ForceQuery {
  std::int64_t t_ns = 0;
  double dt_s = 0.0;  // loop period
  std::array<HandQuery, kHands> hands{};
  bool head_tracked = false;
  Eigen::Isometry3d T_world_head = Eigen::Isometry3d::Identity();
};

struct HandForce {
  Eigen::Vector3d wrist_n = Eigen::Vector3d::Zero();
  FingerForces fingers_n{};
};

struct ForceOutput {
  std::array<HandForce, kHands> hands{};
  void clear() noexcept {
    for (auto& h : hands) {
      h.wrist_n.setZero();
      h.fingers_n.fill(0.0);
    }
  }
};

// Loop-owned state that scenes may read and write (it survives snapshot changes).
struct ContactState {
  std::array<render::ProxyState, kHands> proxies{};  // world frame
};

class HapticScene {
 public:
  virtual ~HapticScene() = default;
  // Forces in the world frame into out (already cleared by the loop).
  virtual void evaluate(const ForceQuery& q, ContactState& state, ForceOutput& out) const noexcept = 0;
  // When the publisher made this snapshot (same clock as the loop).
  std::int64_t published_ns = 0;
};

class CompensationSource {
 public:
  virtual ~CompensationSource() = default;
  // Adds forces in each actuator's own frame (for a wrist, its arm's base frame).
  virtual void add_compensation(const ForceQuery& q, ForceOutput& out_ref) noexcept = 0;
};

}  // namespace sb::haptics
