#include "modeling/flow/implicit.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <Eigen/Geometry>

#include "modeling/shown.h"

namespace sb::modeling::flow {

namespace {
using V3 = Eigen::Vector3d;
void require(bool ok, const std::string& field, double v, const std::string& expected) {
  if (!ok) {
    throw std::invalid_argument("primitive " + field + " = " + modeling::shown(v) + ": expected " +
                                expected);
  }
}
}  // namespace

void validate(const ImplicitPrimitive& p) {
  require(p.centre_m.allFinite(), "centre", p.centre_m.norm(), "finite coordinates");
  require(p.radius_m > 0.0 && std::isfinite(p.radius_m), "radius", p.radius_m, "> 0");
  switch (p.kind) {
    case ImplicitPrimitive::Kind::kSphere: break;
    case ImplicitPrimitive::Kind::kCylinder:
      require(p.axis.norm() > 0.0, "axis length", p.axis.norm(), "> 0");
      require(p.half_length_m > 0.0, "half_length", p.half_length_m, "> 0");
      break;
    case ImplicitPrimitive::Kind::kTorus:
      require(p.axis.norm() > 0.0, "axis length", p.axis.norm(), "> 0");
      require(p.minor_radius_m > 0.0 && p.minor_radius_m < p.radius_m, "minor_radius",
              p.minor_radius_m, "0 < minor radius < major radius");
      break;
    case ImplicitPrimitive::Kind::kBox:
      require(p.half_extent_m.minCoeff() > 0.0, "half_extent", p.half_extent_m.minCoeff(), "> 0");
      require(p.box_frame.allFinite() &&
                  (p.box_frame.transpose() * p.box_frame - Eigen::Matrix3d::Identity())
                          .cwiseAbs()
                          .maxCoeff() < 1e-6,
              "frame orthonormality error",
              (p.box_frame.transpose() * p.box_frame - Eigen::Matrix3d::Identity())
                  .cwiseAbs()
                  .maxCoeff(),
              "< 1e-6 (the columns are the box's unit axes)");
      require(p.box_frame.determinant() > 0.0, "frame determinant", p.box_frame.determinant(),
              "+1 (a rotation, not a mirror)");
      break;
  }
}

double signed_distance(const ImplicitPrimitive& p, const V3& x) {
  const V3 d = x - p.centre_m;
  switch (p.kind) {
    case ImplicitPrimitive::Kind::kSphere:
      return d.norm() - p.radius_m;
    case ImplicitPrimitive::Kind::kCylinder: {
      const V3 a = p.axis.normalized();
      const double h = d.dot(a);
      const double r = (d - h * a).norm();
      const double dr = r - p.radius_m;
      const double dh = std::abs(h) - p.half_length_m;
      const double outside = std::hypot(std::max(dr, 0.0), std::max(dh, 0.0));
      return outside + std::min(std::max(dr, dh), 0.0);
    }
    case ImplicitPrimitive::Kind::kTorus: {
      const V3 a = p.axis.normalized();
      const double h = d.dot(a);
      const double r = (d - h * a).norm();
      return std::hypot(r - p.radius_m, h) - p.minor_radius_m;
    }
    case ImplicitPrimitive::Kind::kBox: {
      const V3 q = (p.box_frame.transpose() * d).cwiseAbs() - p.half_extent_m;
      return q.cwiseMax(0.0).norm() + std::min(q.maxCoeff(), 0.0);
    }
  }
  return 0.0;
}

double bounding_radius(const ImplicitPrimitive& p) {
  switch (p.kind) {
    case ImplicitPrimitive::Kind::kSphere: return p.radius_m;
    case ImplicitPrimitive::Kind::kCylinder: return std::hypot(p.radius_m, p.half_length_m);
    case ImplicitPrimitive::Kind::kTorus: return p.radius_m + p.minor_radius_m;
    case ImplicitPrimitive::Kind::kBox: return p.half_extent_m.norm();
  }
  return 0.0;
}

Eigen::Matrix3d box_frame_along(const V3& axis) {
  if (!(axis.norm() > 0.0) || !axis.allFinite()) {
    throw std::invalid_argument("box axis: expected a non-zero direction");
  }
  return Eigen::Quaterniond::FromTwoVectors(V3::UnitY(), axis.normalized()).toRotationMatrix();
}

ShapeField primitive_shape(const ImplicitPrimitive& p) {
  validate(p);
  ShapeField s;
  s.depth = [p](const V3& x) { return -signed_distance(p, x); };
  s.centre = p.centre_m;
  s.bound_radius_m = bounding_radius(p);
  return s;
}

FlowRunReport apply_primitive(MeshEditor& editor, const ImplicitPrimitive& primitive,
                              PrimitiveOp op, const ShapeFlowParams& params,
                              const FlowParams& flow, int max_steps) {
  return run_shape_flow(editor, primitive_shape(primitive),
                        op == PrimitiveOp::kBlend ? ShapeDirection::kOutward
                                                  : ShapeDirection::kInward,
                        params, flow, max_steps);
}

ImplicitPrimitive::Kind parse_primitive_kind(const std::string& name) {
  if (name == "sphere") return ImplicitPrimitive::Kind::kSphere;
  if (name == "cylinder") return ImplicitPrimitive::Kind::kCylinder;
  if (name == "torus") return ImplicitPrimitive::Kind::kTorus;
  if (name == "box") return ImplicitPrimitive::Kind::kBox;
  throw std::invalid_argument("primitive kind '" + name +
                              "': expected sphere, cylinder, torus or box");
}

}  // namespace sb::modeling::flow
