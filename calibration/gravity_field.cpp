#include "calibration/gravity_field.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace sb::calibration {
namespace {

// Catmull-Rom weights for the four nodes around t in [0, 1].
void catmull_rom(double t, double w[4]) {
  const double t2 = t * t;
  const double t3 = t2 * t;
  w[0] = 0.5 * (-t3 + 2.0 * t2 - t);
  w[1] = 0.5 * (3.0 * t3 - 5.0 * t2 + 2.0);
  w[2] = 0.5 * (-3.0 * t3 + 4.0 * t2 + t);
  w[3] = 0.5 * (t3 - t2);
}

double smoothstep(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * (3.0 - 2.0 * x);
}

}  // namespace

GravityField::GravityField(const GridSpec& spec, std::vector<Eigen::Vector3d> values)
    : spec_(spec), values_(std::move(values)) {
  if ((spec.nodes.array() < 2).any()) {
    throw std::invalid_argument("gravity grid nodes: expected at least 2 per axis");
  }
  if (!((spec.max_m - spec.min_m).array() > 0.0).all()) {
    throw std::invalid_argument("gravity grid bounds: expected max > min on every axis");
  }
  const auto n = static_cast<std::size_t>(spec.nodes.prod());
  if (values_.size() != n) {
    throw std::invalid_argument("gravity grid values: " + std::to_string(values_.size()) +
                                " given, expected " + std::to_string(n));
  }
  for (const auto& v : values_) {
    if (!v.allFinite()) {
      throw std::invalid_argument("gravity grid values: expected finite forces");
    }
  }
  step_m_ = (spec.max_m - spec.min_m).cwiseQuotient((spec.nodes.array() - 1).cast<double>().matrix());
}

const Eigen::Vector3d& GravityField::at(int i, int j, int k) const noexcept {
  i = std::clamp(i, 0, spec_.nodes.x() - 1);
  j = std::clamp(j, 0, spec_.nodes.y() - 1);
  k = std::clamp(k, 0, spec_.nodes.z() - 1);
  return values_[static_cast<std::size_t>((k * spec_.nodes.y() + j) * spec_.nodes.x() + i)];
}

Eigen::Vector3d GravityField::node_position(int i, int j, int k) const noexcept {
  return spec_.min_m + step_m_.cwiseProduct(Eigen::Vector3d(i, j, k));
}

Eigen::Vector3d GravityField::evaluate(const Eigen::Vector3d& p_m) const noexcept {
  if (values_.empty() || !p_m.allFinite()) {
    return Eigen::Vector3d::Zero();
  }
  const Eigen::Vector3d clamped = p_m.cwiseMax(spec_.min_m).cwiseMin(spec_.max_m);
  const double outside = (p_m - clamped).norm();
  const double fade = fade_margin_m > 0.0 ? 1.0 - smoothstep(outside / fade_margin_m) : (outside > 0 ? 0.0 : 1.0);
  if (fade <= 0.0) {
    return Eigen::Vector3d::Zero();
  }
  const Eigen::Vector3d g = (clamped - spec_.min_m).cwiseQuotient(step_m_);
  int base[3];
  double w[3][4];
  for (int a = 0; a < 3; ++a) {
    const int last_cell = spec_.nodes[a] - 2;
    const int c = std::clamp(static_cast<int>(std::floor(g[a])), 0, last_cell);
    base[a] = c;
    catmull_rom(g[a] - c, w[a]);
  }
  Eigen::Vector3d f = Eigen::Vector3d::Zero();
  for (int dk = 0; dk < 4; ++dk) {
    for (int dj = 0; dj < 4; ++dj) {
      const double wjk = w[1][dj] * w[2][dk];
      for (int di = 0; di < 4; ++di) {
        f += (w[0][di] * wjk) * at(base[0] + di - 1, base[1] + dj - 1, base[2] + dk - 1);
      }
    }
  }
  f += extra_force_n;
  f *= fade;
  const double mag = f.norm();
  if (mag > max_force_n) {
    f *= max_force_n / mag;
  }
  return f;
}

GravityField measure_gravity_field(const GridSpec& spec,
                                   const std::function<Eigen::Vector3d(const Eigen::Vector3d&)>& hold_force) {
  if ((spec.nodes.array() < 2).any() || !((spec.max_m - spec.min_m).array() > 0.0).all()) {
    throw std::invalid_argument("gravity grid: expected at least 2 nodes per axis and max > min");
  }
  std::vector<Eigen::Vector3d> values;
  values.reserve(static_cast<std::size_t>(spec.nodes.prod()));
  const Eigen::Vector3d step =
      (spec.max_m - spec.min_m).cwiseQuotient((spec.nodes.array() - 1).cast<double>().matrix());
  for (int k = 0; k < spec.nodes.z(); ++k) {
    for (int j = 0; j < spec.nodes.y(); ++j) {
      for (int i = 0; i < spec.nodes.x(); ++i) {
        values.push_back(hold_force(spec.min_m + step.cwiseProduct(Eigen::Vector3d(i, j, k))));
      }
    }
  }
  return GravityField(spec, std::move(values));
}

EffortFigure holding_effort(const GravityField& field, const std::vector<Eigen::Vector3d>& points_m,
                            const std::function<Eigen::Vector3d(const Eigen::Vector3d&)>& hold_force) {
  EffortFigure e;
  if (points_m.empty()) {
    return e;
  }
  double sum_without = 0.0, sum_with = 0.0;
  for (const auto& p : points_m) {
    const Eigen::Vector3d needed = hold_force(p);
    // Without compensation the user supplies all of it; with it, only what the field misses.
    const double without = needed.norm();
    const double with = (needed - field.evaluate(p)).norm();
    sum_without += without;
    sum_with += with;
    e.max_without_n = std::max(e.max_without_n, without);
    e.max_with_n = std::max(e.max_with_n, with);
    if (without > 1e-9) {
      e.min_reduction = std::min(e.min_reduction, 1.0 - with / without);
    }
  }
  e.mean_without_n = sum_without / static_cast<double>(points_m.size());
  e.mean_with_n = sum_with / static_cast<double>(points_m.size());
  return e;
}

}  // namespace sb::calibration
