// Gravity compensation: a force field over an arm's workspace that cancels the exoskeleton's
// weight (seed 003, section 3.4), measured once on a grid and evaluated at loop rate.
//
// The field stores, per grid node, the force (newtons, in the arm's device frame) that holds the
// arm still at that hand position. Evaluation is tricubic Catmull-Rom interpolation (C1: no
// force steps and no kinks as the hand moves between nodes). Beyond the grid the query is
// clamped to the grid's box and the force fades smoothly to zero over `fade_margin_m`, so the
// field is bounded and continuous everywhere. The result is capped at `max_force_n`. The
// field's force goes through the force guard like any other force.
//
// Threading: build on any thread; evaluate() is const, allocation-free and lock-free, safe from
// the haptic loop while no thread modifies the field.
#pragma once

#include <Eigen/Core>
#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace sb::calibration {

struct GridSpec {
  Eigen::Vector3d min_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d max_m = Eigen::Vector3d::Ones();
  Eigen::Vector3i nodes = Eigen::Vector3i::Constant(5);  // per axis, >= 2
};

class GravityField {
 public:
  GravityField() = default;
  // values: nodes.x * nodes.y * nodes.z forces, x fastest. Throws std::invalid_argument on a bad
  // spec or a non-finite value.
  GravityField(const GridSpec& spec, std::vector<Eigen::Vector3d> values);

  // Force (N, device frame) that holds the arm at hand position p_m (device frame), scaled by
  // the border fade; zero for an empty field.
  Eigen::Vector3d evaluate(const Eigen::Vector3d& p_m) const noexcept;

  bool empty() const noexcept { return values_.empty(); }
  const GridSpec& spec() const noexcept { return spec_; }
  const std::vector<Eigen::Vector3d>& values() const noexcept { return values_; }
  Eigen::Vector3d node_position(int i, int j, int k) const noexcept;

  double fade_margin_m = 0.05;
  double max_force_n = 40.0;
  // Extra force added everywhere inside the grid (for example a share of the user's own arm
  // weight, upward), faded at the border like the rest.
  Eigen::Vector3d extra_force_n = Eigen::Vector3d::Zero();

 private:
  const Eigen::Vector3d& at(int i, int j, int k) const noexcept;

  GridSpec spec_;
  Eigen::Vector3d step_m_ = Eigen::Vector3d::Ones();
  std::vector<Eigen::Vector3d> values_;
};

// Measures a field: hold_force(p) returns the force that holds the arm still at p (on the
// simulated workstation through its dynamics, on hardware through the device's controller).
GravityField measure_gravity_field(const GridSpec& spec,
                                   const std::function<Eigen::Vector3d(const Eigen::Vector3d&)>& hold_force);

// The effort a user must exert to hold the hand still: |weight + compensation| averaged and
// maximised over sample points (comfort figure of issue 5).
struct EffortFigure {
  double mean_without_n = 0.0;
  double mean_with_n = 0.0;
  double max_without_n = 0.0;
  double max_with_n = 0.0;
  double min_reduction = 1.0;  // the smallest per-point reduction 1 - with / without
  double reduction() const { return mean_without_n > 0 ? 1.0 - mean_with_n / mean_without_n : 0.0; }
};

EffortFigure holding_effort(const GravityField& field, const std::vector<Eigen::Vector3d>& points_m,
                            const std::function<Eigen::Vector3d(const Eigen::Vector3d&)>& hold_force);

}  // namespace sb::calibration
