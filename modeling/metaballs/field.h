// Metaball primitives and the scalar field they define (seed 003, section 3.1).
//
// A metaball is a centre C and an influence T; a metaline is a segment [a, b] and an influence T.
// Each contributes T * k(d) at a point at distance d from its centre (or from its segment), and the
// surface is where the sum equals the iso level K. The default kernel is the paper's
// k(d) = 1 / (1 + d^2), which has infinite support; a bounded kernel (1 - d^2 / R^2)^3 for d < R,
// 0 beyond, is offered as an option. A lone metaball's surface under the paper's kernel is the
// sphere of radius sqrt(T / K - 1). Inside the surface the field is above K.
//
// Threading: plain values and pure functions, any thread.
#pragma once

#include <Eigen/Core>
#include <vector>

namespace sb::modeling::metaballs {

enum class Kernel {
  kInverseSquare,  // T / (1 + d^2): the paper's field, infinite support
  kBounded,        // T * (1 - d^2 / R^2)^3 for d < R, else 0 (R = FieldModel::support_radius)
};

struct Metaball {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  double influence = 1.0;  // T > 0
};

struct Metaline {
  Eigen::Vector3d a = Eigen::Vector3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  double influence = 1.0;  // T > 0
};

struct FieldModel {
  std::vector<Metaball> balls;
  std::vector<Metaline> lines;
  double iso_level = 1.0;  // K > 0
  Kernel kernel = Kernel::kInverseSquare;
  double support_radius = 1.0;  // R of the bounded kernel (ignored by the paper's kernel)

  std::size_t primitive_count() const { return balls.size() + lines.size(); }
};

// Largest influence / iso_level validate accepts (the polygonisation's float sums need it).
inline constexpr double kMaxInfluenceRatio = 1e30;

// Throws std::invalid_argument naming the primitive and the value when a coordinate is not
// finite, an influence or the iso level is not > 0, an influence exceeds kMaxInfluenceRatio
// times the iso level, or the support radius is not > 0.
void validate(const FieldModel& model);

// k(d^2) * T and its derivative with respect to d^2 (inline: the polygoniser's intervals and
// drift bounds call them per block and primitive).
inline double kernel_value(Kernel kernel, double d2, double influence, double support_radius) {
  if (kernel == Kernel::kInverseSquare) {
    return influence / (1.0 + d2);
  }
  const double w = 1.0 - d2 / (support_radius * support_radius);
  return w > 0.0 ? influence * w * w * w : 0.0;
}
inline double kernel_derivative_d2(Kernel kernel, double d2, double influence,
                                   double support_radius) {
  if (kernel == Kernel::kInverseSquare) {
    const double q = 1.0 + d2;
    return -influence / (q * q);
  }
  const double r2 = support_radius * support_radius;
  const double w = 1.0 - d2 / r2;
  return w > 0.0 ? -3.0 * influence * w * w / r2 : 0.0;
}

// Closest point of segment [a, b] to p (a when a == b).
Eigen::Vector3d closest_point_on_segment(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                         const Eigen::Vector3d& b);

// The field at p: the sum over every primitive (exact, no cut-off).
double field_value(const FieldModel& model, const Eigen::Vector3d& p);
// Its analytic gradient at p.
Eigen::Vector3d field_gradient(const FieldModel& model, const Eigen::Vector3d& p);

// Radius of a lone metaball's surface (0 when T <= K: it has none).
double lone_iso_radius(Kernel kernel, double influence, double iso_level, double support_radius);
// Its inverse: the influence whose lone surface is at `radius` (K (1 + r^2) for the paper's
// kernel, K / (1 - r^2 / R^2)^3 for the bounded one, where radius must stay below R).
// Throws std::invalid_argument when radius is negative or not finite, or not below R.
double influence_for_radius(Kernel kernel, double radius, double iso_level, double support_radius);

}  // namespace sb::modeling::metaballs
