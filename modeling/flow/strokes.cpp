#include "modeling/flow/strokes.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>

#include "modeling/flow/curvature.h"
#include "modeling/mesh/closest_point.h"
#include "modeling/shown.h"

namespace sb::modeling::flow {

namespace {
using V3 = Eigen::Vector3d;
constexpr double kCutoff = 3.0;  // blobs are ignored beyond 3 radii (exp(-9) ~ 1e-4)

void require(bool ok, const std::string& field, double v, const std::string& expected) {
  if (!ok) {
    throw std::invalid_argument("stroke parameter " + field + " = " + modeling::shown(v) +
                                ": expected " + expected);
  }
}

}  // namespace

void validate(const StrokeParams& p) {
  require(p.radius_m > 0.0 && std::isfinite(p.radius_m), "radius_m", p.radius_m, "> 0");
  require(p.spacing_fraction > 0.0 && p.spacing_fraction <= 2.0, "spacing_fraction",
          p.spacing_fraction, "a value in (0, 2]");
  require(p.base_strength > 0.0 && std::isfinite(p.base_strength), "base_strength",
          p.base_strength, "> 0");
  require(p.pressure_gain_per_n >= 0.0, "pressure_gain_per_n", p.pressure_gain_per_n, ">= 0");
  require(p.iso > 0.0 && p.iso < p.base_strength, "iso", p.iso, "0 < iso < base_strength");
}

double blob_strength(const StrokeParams& p, double pressure_n) noexcept {
  return p.base_strength * (1.0 + p.pressure_gain_per_n * std::max(0.0, pressure_n));
}

double stroke_blob_count(double length_m, std::size_t points, const StrokeParams& params) noexcept {
  const double spacing = params.spacing_fraction * params.radius_m;
  const double n = 2.0 + length_m / spacing + static_cast<double>(points);
  return std::isfinite(n) ? n : std::numeric_limits<double>::infinity();
}

std::vector<Blob> sample_stroke(const std::vector<V3>& points, const std::vector<double>& pressure,
                                const StrokeParams& params) {
  validate(params);
  if (points.empty()) {
    throw std::invalid_argument("stroke: expected at least one point");
  }
  double length = 0.0;
  for (std::size_t i = 1; i < points.size(); ++i) {
    length += (points[i] - points[i - 1]).norm();
  }
  if (!(stroke_blob_count(length, points.size(), params) <= static_cast<double>(kMaxStrokeBlobs))) {
    throw std::invalid_argument(
        "stroke: " + modeling::shown(length) + " m long with a blob every " +
        modeling::shown(params.spacing_fraction * params.radius_m) + " m needs more than " +
        std::to_string(kMaxStrokeBlobs) +
        " blobs; expected a shorter stroke (a coordinate off?) or larger blobs");
  }
  if (!pressure.empty() && pressure.size() != points.size()) {
    throw std::invalid_argument("stroke pressure: expected " + std::to_string(points.size()) +
                                " values (one per point), got " +
                                std::to_string(pressure.size()));
  }
  const auto pressure_at = [&](std::size_t i) { return pressure.empty() ? 0.0 : pressure[i]; };
  const double spacing = params.spacing_fraction * params.radius_m;
  std::vector<Blob> blobs;
  blobs.push_back({points[0], params.radius_m, blob_strength(params, pressure_at(0))});
  double carry = 0.0;  // distance along the stroke since the last blob
  for (std::size_t i = 1; i < points.size(); ++i) {
    const V3 a = points[i - 1], b = points[i];
    const double len = (b - a).norm();
    double s = spacing - carry;
    while (s <= len) {
      const double t = len > 0 ? s / len : 0.0;
      const double pr = (1 - t) * pressure_at(i - 1) + t * pressure_at(i);
      blobs.push_back({a + t * (b - a), params.radius_m, blob_strength(params, pr)});
      s += spacing;
    }
    carry = len - (s - spacing);
  }
  if (points.size() > 1 && (blobs.back().centre_m - points.back()).norm() > 1e-12) {
    blobs.push_back(
        {points.back(), params.radius_m, blob_strength(params, pressure_at(points.size() - 1))});
  }
  return blobs;
}

BlobField::BlobField(std::vector<Blob> blobs, double iso) : blobs_(std::move(blobs)), iso_(iso) {
  if (blobs_.empty()) {
    throw std::invalid_argument("blob field: expected at least one blob");
  }
  for (const auto& b : blobs_) {
    max_radius_ = std::max(max_radius_, b.radius_m);
  }
}

double BlobField::value(const V3& x) const {
  double sum = 0.0;
  for (const auto& b : blobs_) {
    const double d2 = (x - b.centre_m).squaredNorm() / (b.radius_m * b.radius_m);
    if (d2 < kCutoff * kCutoff) {
      sum += b.strength * std::exp(-d2);
    }
  }
  return sum;
}

V3 BlobField::gradient(const V3& x) const {
  V3 g = V3::Zero();
  for (const auto& b : blobs_) {
    const double r2 = b.radius_m * b.radius_m;
    const double d2 = (x - b.centre_m).squaredNorm() / r2;
    if (d2 < kCutoff * kCutoff) {
      g += (-2.0 * b.strength * std::exp(-d2) / r2) * (x - b.centre_m);
    }
  }
  return g;
}

double BlobField::depth(const V3& x) const {
  const double excess = value(x) - iso_;
  if (excess <= 0.0) {
    return excess;
  }
  const double g = gradient(x).norm();
  return std::min(max_radius_, g > 0.0 ? excess / g : max_radius_);
}

double BlobField::weight(const V3& x) const {
  const double l = max_radius_ * gradient(x).norm();
  return 1.0 / (1.0 + l * l);
}

ShapeField BlobField::shape() const {
  auto self = std::make_shared<const BlobField>(*this);
  ShapeField s;
  s.depth = [self](const V3& x) { return self->depth(x); };
  s.weight = [self](const V3& x) { return self->weight(x); };
  V3 lo = blobs_[0].centre_m, hi = lo;
  for (const auto& b : blobs_) {
    lo = lo.cwiseMin(b.centre_m);
    hi = hi.cwiseMax(b.centre_m);
  }
  s.centre = 0.5 * (lo + hi);
  s.bound_radius_m = 0.5 * (hi - lo).norm() + kCutoff * max_radius_;
  return s;
}

FlowRunReport apply_stroke(MeshEditor& editor, const BlobField& field, StrokeMode mode,
                           const ShapeFlowParams& params, const FlowParams& flow, int max_steps) {
  return run_shape_flow(editor, field.shape(),
                        mode == StrokeMode::kEmboss ? ShapeDirection::kOutward
                                                    : ShapeDirection::kInward,
                        params, flow, max_steps);
}

Eigen::Vector3d compressive_force(double lambda_n_per_m, const V3& q, const V3& p,
                                  const V3& n) noexcept {
  const double d = (q - p).dot(n);
  if (!(d < 0.0)) {
    return V3::Zero();
  }
  return (lambda_n_per_m * d) * n;
}

Eigen::Vector3d friction_force(double mu, const V3& f_normal, const V3& v, const V3& n) noexcept {
  const V3 vt = v - v.dot(n) * n;
  const double s = vt.norm();
  if (!(s > 1e-9)) {
    return V3::Zero();
  }
  return (-mu * f_normal.norm() / s) * vt;
}

SurfacePoint closest_surface_point(const MeshEditor& editor, const V3& q) {
  const TriMesh& mesh = editor.mesh();
  const VertexHandle v = editor.nearest_vertex(q);
  SurfacePoint best;
  if (!v.is_valid()) {
    return best;
  }
  double best_d2 = std::numeric_limits<double>::infinity();
  const auto try_fan = [&](VertexHandle c) {
    for (auto f : mesh.vf_range(c)) {
      auto it = mesh.cfv_iter(f);
      const V3 a = editor.point(*it);
      const V3 b = editor.point(*++it);
      const V3 cc = editor.point(*++it);
      const V3 x = closest_point_on_triangle(q, a, b, cc);
      const double d2 = (x - q).squaredNorm();
      if (d2 < best_d2) {
        best_d2 = d2;
        best.p_m = x;
        best.normal = face_normal(mesh, f);
        best.face = f;
      }
    }
  };
  try_fan(v);
  for (auto w : mesh.vv_range(v)) {
    try_fan(w);
  }
  return best;
}

}  // namespace sb::modeling::flow
