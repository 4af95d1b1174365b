#include "modeling/metaballs/skeleton.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace sb::modeling::metaballs {

namespace {

std::string joint_label(const Joint& j, std::size_t i) {
  return "joint " + std::to_string(i) + (j.name.empty() ? "" : " (" + j.name + ")");
}

}  // namespace

Eigen::Vector3d Skeleton::anchor_position(const FieldModel& m, const Anchor& a) const {
  switch (a.kind) {
    case Anchor::Kind::kBallCentre:
      return m.balls[a.primitive].centre;
    case Anchor::Kind::kLineA:
      return m.lines[a.primitive].a;
    case Anchor::Kind::kLineB:
      return m.lines[a.primitive].b;
  }
  return Eigen::Vector3d::Zero();
}

Skeleton::Skeleton(const FieldModel& rest, std::vector<Joint> joints) : joints_(std::move(joints)) {
  const std::size_t n = joints_.size();
  if (n == 0) {
    return;
  }
  std::optional<std::size_t> root;
  for (std::size_t i = 0; i < n; ++i) {
    const auto& j = joints_[i];
    const std::size_t count =
        j.anchor.kind == Anchor::Kind::kBallCentre ? rest.balls.size() : rest.lines.size();
    if (j.anchor.primitive >= count) {
      throw std::invalid_argument("skeleton: " + joint_label(j, i) + " anchor primitive " +
                                  std::to_string(j.anchor.primitive) + " does not exist (" +
                                  std::to_string(count) + " of that kind)");
    }
    for (std::size_t k = 0; k < i; ++k) {
      if (joints_[k].anchor == j.anchor) {
        throw std::invalid_argument("skeleton: " + joint_label(j, i) +
                                    " uses the same anchor as " + joint_label(joints_[k], k));
      }
    }
    if (j.parent) {
      if (*j.parent >= n || *j.parent == i) {
        throw std::invalid_argument("skeleton: " + joint_label(j, i) + " parent " +
                                    std::to_string(*j.parent) + ", expected another joint index < " +
                                    std::to_string(n));
      }
    } else {
      if (root) {
        throw std::invalid_argument("skeleton: " + joint_label(j, i) + " and " +
                                    joint_label(joints_[*root], *root) +
                                    " both have no parent, expected exactly one root");
      }
      root = i;
    }
  }
  if (!root) {
    throw std::invalid_argument("skeleton: every joint has a parent, expected one root");
  }
  root_ = *root;
  // Parents before children (breadth first from the root); a joint not reached is in a cycle.
  std::vector<std::vector<std::size_t>> children(n);
  for (std::size_t i = 0; i < n; ++i) {
    if (joints_[i].parent) {
      children[*joints_[i].parent].push_back(i);
    }
  }
  order_.push_back(root_);
  for (std::size_t k = 0; k < order_.size(); ++k) {
    for (const auto c : children[order_[k]]) {
      order_.push_back(c);
    }
  }
  if (order_.size() != n) {
    throw std::invalid_argument("skeleton: the joints' parents form a cycle, expected a tree");
  }
  rest_.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    rest_[i] = anchor_position(rest, joints_[i].anchor);
  }
  for (std::size_t i = 0; i < n; ++i) {
    if (joints_[i].parent && (rest_[i] - rest_[*joints_[i].parent]).norm() <= 1e-12) {
      throw std::invalid_argument("skeleton: " + joint_label(joints_[i], i) +
                                  " bone has zero length, expected its ends apart");
    }
  }
  auto nearest = [&](const Eigen::Vector3d& p, const Anchor& self) {
    std::size_t best = root_;
    double best_d = std::numeric_limits<double>::infinity();
    for (std::size_t i = 0; i < n; ++i) {
      if (joints_[i].anchor == self) {
        return i;
      }
      const double d = (rest_[i] - p).squaredNorm();
      if (d < best_d) {
        best_d = d;
        best = i;
      }
    }
    return best;
  };
  for (std::size_t i = 0; i < rest.balls.size(); ++i) {
    ball_joint_.push_back(nearest(rest.balls[i].centre, {Anchor::Kind::kBallCentre, i}));
  }
  for (std::size_t i = 0; i < rest.lines.size(); ++i) {
    line_a_joint_.push_back(nearest(rest.lines[i].a, {Anchor::Kind::kLineA, i}));
    line_b_joint_.push_back(nearest(rest.lines[i].b, {Anchor::Kind::kLineB, i}));
  }
}

double Skeleton::bone_length(std::size_t j) const {
  const auto& p = joints_.at(j).parent;
  return p ? (rest_[j] - rest_[*p]).norm() : 0.0;
}

std::optional<std::size_t> Skeleton::find(const std::string& name) const {
  for (std::size_t i = 0; i < joints_.size(); ++i) {
    if (joints_[i].name == name) {
      return i;
    }
  }
  return std::nullopt;
}

Pose Skeleton::rest_pose() const {
  Pose p;
  p.rotations.assign(joints_.size(), Eigen::Quaterniond::Identity());
  return p;
}

void Skeleton::check(const Pose& pose) const {
  if (pose.rotations.size() != joints_.size()) {
    throw std::invalid_argument("skeleton: pose has " + std::to_string(pose.rotations.size()) +
                                " rotations, expected one per joint (" +
                                std::to_string(joints_.size()) + ")");
  }
}

std::vector<Eigen::Quaterniond> Skeleton::world_rotations(const Pose& pose) const {
  check(pose);
  std::vector<Eigen::Quaterniond> w(joints_.size(), Eigen::Quaterniond::Identity());
  for (const auto j : order_) {
    const auto& parent = joints_[j].parent;
    const Eigen::Quaterniond q = pose.rotations[j].normalized();
    w[j] = parent ? (w[*parent] * q).normalized() : q;
  }
  return w;
}

std::vector<Eigen::Vector3d> Skeleton::joint_positions(const Pose& pose) const {
  const auto w = world_rotations(pose);
  std::vector<Eigen::Vector3d> p(joints_.size(), Eigen::Vector3d::Zero());
  for (const auto j : order_) {
    const auto& parent = joints_[j].parent;
    p[j] = parent ? Eigen::Vector3d(p[*parent] + w[j] * (rest_[j] - rest_[*parent]))
                  : Eigen::Vector3d(rest_[j] + pose.root_translation);
  }
  return p;
}

void Skeleton::move_joint(Pose& pose, std::size_t j, const Eigen::Vector3d& target) const {
  if (j >= joints_.size()) {
    throw std::invalid_argument("skeleton: joint " + std::to_string(j) + " does not exist");
  }
  const auto p = joint_positions(pose);
  const auto& parent = joints_[j].parent;
  if (!parent) {
    pose.root_translation += target - p[j];
    return;
  }
  const Eigen::Vector3d u = p[j] - p[*parent];
  const Eigen::Vector3d v = target - p[*parent];
  if (v.norm() <= 1e-12 * std::max(1.0, u.norm())) {
    return;  // no direction to point at
  }
  const auto w = world_rotations(pose);
  const Eigen::Quaterniond delta = Eigen::Quaterniond::FromTwoVectors(u, v);
  pose.rotations[j] = (w[*parent].conjugate() * delta * w[j]).normalized();
}

FieldModel Skeleton::apply(const FieldModel& rest, const Pose& pose) const {
  if (joints_.empty()) {
    return rest;
  }
  if (rest.balls.size() != ball_joint_.size() || rest.lines.size() != line_a_joint_.size()) {
    throw std::invalid_argument("skeleton: model has " + std::to_string(rest.balls.size()) +
                                " metaballs and " + std::to_string(rest.lines.size()) +
                                " metalines, expected the skeleton's rest model's counts");
  }
  const auto w = world_rotations(pose);
  const auto p = joint_positions(pose);
  auto carry = [&](const Eigen::Vector3d& x, std::size_t j) -> Eigen::Vector3d {
    return p[j] + w[j] * (x - rest_[j]);
  };
  FieldModel out = rest;
  for (std::size_t i = 0; i < rest.balls.size(); ++i) {
    out.balls[i].centre = carry(rest.balls[i].centre, ball_joint_[i]);
  }
  for (std::size_t i = 0; i < rest.lines.size(); ++i) {
    out.lines[i].a = carry(rest.lines[i].a, line_a_joint_[i]);
    out.lines[i].b = carry(rest.lines[i].b, line_b_joint_[i]);
  }
  return out;
}

void Timeline::set_key(KeyFrame key) {
  if (!std::isfinite(key.time_s)) {
    throw std::invalid_argument("timeline: key time is not finite");
  }
  auto it = std::lower_bound(keys_.begin(), keys_.end(), key.time_s,
                             [](const KeyFrame& k, double t) { return k.time_s < t; });
  if (it != keys_.end() && it->time_s == key.time_s) {
    *it = std::move(key);
  } else {
    keys_.insert(it, std::move(key));
  }
}

Pose Timeline::sample(double time_s) const {
  if (keys_.empty()) {
    throw std::logic_error("timeline: no key frames to sample");
  }
  if (time_s <= keys_.front().time_s) {
    return keys_.front().pose;
  }
  if (time_s >= keys_.back().time_s) {
    return keys_.back().pose;
  }
  auto hi = std::upper_bound(keys_.begin(), keys_.end(), time_s,
                             [](double t, const KeyFrame& k) { return t < k.time_s; });
  auto lo = hi - 1;
  const double s = (time_s - lo->time_s) / (hi->time_s - lo->time_s);
  Pose out;
  out.root_translation = (1.0 - s) * lo->pose.root_translation + s * hi->pose.root_translation;
  const std::size_t n = std::min(lo->pose.rotations.size(), hi->pose.rotations.size());
  out.rotations.resize(n);
  for (std::size_t j = 0; j < n; ++j) {
    out.rotations[j] = lo->pose.rotations[j].slerp(s, hi->pose.rotations[j]).normalized();
  }
  return out;
}

}  // namespace sb::modeling::metaballs
