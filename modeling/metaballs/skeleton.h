// Skeletons and key-frame animation of metaball models (seed 003, section 3.2).
//
// A joint sits on a metaball's centre or on an end of a metaline; a bone joins a joint to its
// parent, and one joint is the root. Bones have fixed lengths: a pose is the root's translation
// and one rotation per joint (the rotation of the bone from its parent to it, relative to the
// parent's frame), so moving an extremity turns its bone about the parent joint and the extremity
// stays on the sphere of the bone's length. Every other primitive point (a centre or metaline end
// that is not a joint) follows the nearest joint of the rest pose rigidly; so the primitives, and
// the surface, follow the bones. Key frames on a timeline are interpolated on playback: root
// translation linearly, joint rotations by quaternion slerp.
//
// Threading: values and const functions, any thread.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <optional>
#include <string>
#include <vector>

#include "modeling/metaballs/field.h"

namespace sb::modeling::metaballs {

struct Anchor {
  enum class Kind { kBallCentre, kLineA, kLineB };
  Kind kind = Kind::kBallCentre;
  std::size_t primitive = 0;  // index into FieldModel::balls (kBallCentre) or ::lines
  bool operator==(const Anchor&) const = default;
};

struct Joint {
  std::string name;
  std::optional<std::size_t> parent;  // none for the root
  Anchor anchor;
};

struct Pose {
  Eigen::Vector3d root_translation = Eigen::Vector3d::Zero();
  std::vector<Eigen::Quaterniond> rotations;  // one per joint, unit
};

class Skeleton {
 public:
  Skeleton() = default;
  // Throws std::invalid_argument (naming the joint) when an anchor is out of range or used
  // twice, a parent is out of range, there is not exactly one root, the parents form a cycle, or
  // a bone has zero length.
  Skeleton(const FieldModel& rest, std::vector<Joint> joints);

  std::size_t joint_count() const { return joints_.size(); }
  const std::vector<Joint>& joints() const { return joints_; }
  std::size_t root() const { return root_; }
  const Eigen::Vector3d& rest_position(std::size_t j) const { return rest_[j]; }
  double bone_length(std::size_t j) const;  // 0 for the root
  std::optional<std::size_t> find(const std::string& name) const;

  Pose rest_pose() const;
  // Throws std::invalid_argument when the pose has the wrong number of rotations.
  void check(const Pose& pose) const;
  std::vector<Eigen::Vector3d> joint_positions(const Pose& pose) const;
  // Moves joint j toward target: the root translates the whole skeleton; any other joint turns
  // its bone about its parent by the smallest rotation that points it at target (children
  // follow), so the joint ends on its sphere around the parent.
  void move_joint(Pose& pose, std::size_t j, const Eigen::Vector3d& target) const;
  // The rest model with every primitive point carried by its joint.
  FieldModel apply(const FieldModel& rest, const Pose& pose) const;

 private:
  std::vector<Eigen::Quaterniond> world_rotations(const Pose& pose) const;
  Eigen::Vector3d anchor_position(const FieldModel& m, const Anchor& a) const;

  std::vector<Joint> joints_;
  std::vector<Eigen::Vector3d> rest_;
  std::vector<std::size_t> order_;  // parents before children
  std::size_t root_ = 0;
  std::vector<std::size_t> ball_joint_;  // joint carrying each ball centre
  std::vector<std::size_t> line_a_joint_;
  std::vector<std::size_t> line_b_joint_;
};

struct KeyFrame {
  double time_s = 0.0;
  Pose pose;
};

// Key frames sorted by time. sample() clamps before the first and after the last key.
class Timeline {
 public:
  // Inserts a key, replacing one at the same time. Throws std::invalid_argument on a time that is
  // not finite.
  void set_key(KeyFrame key);
  const std::vector<KeyFrame>& keys() const { return keys_; }
  bool empty() const { return keys_.empty(); }
  double duration_s() const { return keys_.empty() ? 0.0 : keys_.back().time_s; }
  // Throws std::logic_error when empty.
  Pose sample(double time_s) const;

 private:
  std::vector<KeyFrame> keys_;
};

}  // namespace sb::modeling::metaballs
