#include "modeling/metaballs/field.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>

namespace sb::modeling::metaballs {

namespace {

bool finite(const Eigen::Vector3d& v) { return v.allFinite(); }

// Shortest form that shows the value (std::to_string would print 1e-45 as 0.000000).
std::string str(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

// The polygonisation divides influences by the iso level and sums them in single precision.
void check_ratio(const char* what, std::size_t i, double influence, double iso_level) {
  if (!(influence / iso_level <= kMaxInfluenceRatio)) {
    throw std::invalid_argument("metaballs: " + std::string(what) + " " + std::to_string(i) +
                                " influence = " + str(influence) + ", expected at most 1e30 " +
                                "times iso_level (" + str(iso_level) + ")");
  }
}

}  // namespace

void validate(const FieldModel& model) {
  if (!(model.iso_level > 0.0) || !std::isfinite(model.iso_level)) {
    throw std::invalid_argument("metaballs: iso_level = " + str(model.iso_level) +
                                ", expected a finite number > 0");
  }
  if (model.kernel == Kernel::kBounded &&
      (!(model.support_radius > 0.0) || !std::isfinite(model.support_radius))) {
    throw std::invalid_argument("metaballs: support_radius = " + str(model.support_radius) +
                                ", expected a finite number > 0");
  }
  for (std::size_t i = 0; i < model.balls.size(); ++i) {
    const auto& b = model.balls[i];
    if (!finite(b.centre)) {
      throw std::invalid_argument("metaballs: metaball " + std::to_string(i) +
                                  " centre is not finite, expected three finite numbers");
    }
    if (!(b.influence > 0.0) || !std::isfinite(b.influence)) {
      throw std::invalid_argument("metaballs: metaball " + std::to_string(i) + " influence = " +
                                  str(b.influence) + ", expected a finite number > 0");
    }
    check_ratio("metaball", i, b.influence, model.iso_level);
  }
  for (std::size_t i = 0; i < model.lines.size(); ++i) {
    const auto& l = model.lines[i];
    if (!finite(l.a) || !finite(l.b)) {
      throw std::invalid_argument("metaballs: metaline " + std::to_string(i) +
                                  " end is not finite, expected three finite numbers");
    }
    if (!(l.influence > 0.0) || !std::isfinite(l.influence)) {
      throw std::invalid_argument("metaballs: metaline " + std::to_string(i) + " influence = " +
                                  str(l.influence) + ", expected a finite number > 0");
    }
    check_ratio("metaline", i, l.influence, model.iso_level);
  }
}

Eigen::Vector3d closest_point_on_segment(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                         const Eigen::Vector3d& b) {
  const Eigen::Vector3d u = b - a;
  const double uu = u.squaredNorm();
  if (uu <= 0.0) {
    return a;
  }
  const double t = std::clamp((p - a).dot(u) / uu, 0.0, 1.0);
  return a + t * u;
}

double field_value(const FieldModel& model, const Eigen::Vector3d& p) {
  double f = 0.0;
  for (const auto& b : model.balls) {
    f += kernel_value(model.kernel, (p - b.centre).squaredNorm(), b.influence,
                      model.support_radius);
  }
  for (const auto& l : model.lines) {
    f += kernel_value(model.kernel, (p - closest_point_on_segment(p, l.a, l.b)).squaredNorm(),
                      l.influence, model.support_radius);
  }
  return f;
}

Eigen::Vector3d field_gradient(const FieldModel& model, const Eigen::Vector3d& p) {
  // d/dp k(|p - q|^2) = k'(d^2) * 2 (p - q), also for the segment (q the closest point: the
  // distance to a segment is differentiable away from it with that gradient).
  Eigen::Vector3d g = Eigen::Vector3d::Zero();
  for (const auto& b : model.balls) {
    const Eigen::Vector3d d = p - b.centre;
    g += 2.0 * kernel_derivative_d2(model.kernel, d.squaredNorm(), b.influence,
                                    model.support_radius) * d;
  }
  for (const auto& l : model.lines) {
    const Eigen::Vector3d d = p - closest_point_on_segment(p, l.a, l.b);
    g += 2.0 * kernel_derivative_d2(model.kernel, d.squaredNorm(), l.influence,
                                    model.support_radius) * d;
  }
  return g;
}

double lone_iso_radius(Kernel kernel, double influence, double iso_level, double support_radius) {
  if (influence <= iso_level) {
    return 0.0;
  }
  if (kernel == Kernel::kInverseSquare) {
    return std::sqrt(influence / iso_level - 1.0);
  }
  return support_radius * std::sqrt(1.0 - std::cbrt(iso_level / influence));
}

double influence_for_radius(Kernel kernel, double radius, double iso_level, double support_radius) {
  if (!std::isfinite(radius) || radius < 0.0) {
    throw std::invalid_argument("metaball radius " + std::to_string(radius) +
                                ": expected a finite number >= 0");
  }
  if (kernel == Kernel::kInverseSquare) {
    return iso_level * (1.0 + radius * radius);
  }
  if (!(radius < support_radius)) {
    throw std::invalid_argument("metaball radius " + std::to_string(radius) +
                                ": expected less than the bounded kernel's support radius " +
                                std::to_string(support_radius));
  }
  const double s = 1.0 - radius * radius / (support_radius * support_radius);
  return iso_level / (s * s * s);
}

}  // namespace sb::modeling::metaballs
