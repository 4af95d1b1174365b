// Implicit primitives for blending (union: the mesh grows out to cover the primitive where they
// overlap) and drilling (subtraction: the mesh is carved inward until it leaves the primitive),
// seed 002 section 5 and seed 004. Each primitive is a signed distance function (negative inside,
// exact for sphere, cylinder and torus, exact outside and a lower bound inside for the box, which
// may be turned any way: its frame holds its own axes); the
// affected region (the mesh vertices inside the primitive) is made active and flows by
// shape_flow.h until it stops on the primitive's surface.
//
// Blending onto a primitive that changes the genus (a torus ring through a sphere) and drilling
// right through (a hole) need collision detection and topology merging of the meeting fronts:
// apply_primitive_merging (merge.h) does that. apply_primitive alone lets the fronts meet
// without merging, so with it a drill should end inside the mesh (a blind hole).
//
// Threading: pure functions and the simulation thread.
#pragma once

#include <Eigen/Core>
#include <string>

#include "modeling/flow/shape_flow.h"

namespace sb::modeling::flow {

struct ImplicitPrimitive {
  enum class Kind { kSphere, kCylinder, kTorus, kBox };
  Kind kind = Kind::kSphere;
  Eigen::Vector3d centre_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d axis = Eigen::Vector3d::UnitY();  // cylinder and torus axis (normalised)
  double radius_m = 0.1;        // sphere radius, cylinder radius, torus major radius
  double minor_radius_m = 0.0;  // torus tube radius
  double half_length_m = 0.1;   // cylinder half length (capped)
  Eigen::Vector3d half_extent_m = Eigen::Vector3d::Constant(0.1);  // box, along its own axes
  // Box: its own x, y, z axes in the world (the columns; orthonormal, right-handed).
  Eigen::Matrix3d box_frame = Eigen::Matrix3d::Identity();
};

// The box frame whose y axis is `axis` (normalised; non-zero), turned from the world's by the
// shortest rotation taking the world's y onto it: [0, 1, 0] gives the identity.
Eigen::Matrix3d box_frame_along(const Eigen::Vector3d& axis);

// Throws std::invalid_argument naming the field.
void validate(const ImplicitPrimitive& primitive);

// Signed distance, m: < 0 inside.
double signed_distance(const ImplicitPrimitive& primitive, const Eigen::Vector3d& x);

// Radius of a ball around centre_m containing the primitive.
double bounding_radius(const ImplicitPrimitive& primitive);

ShapeField primitive_shape(const ImplicitPrimitive& primitive);

enum class PrimitiveOp { kBlend, kDrill };

// Flows the mesh onto the union (blend) or difference (drill) with the primitive; requires an
// open change on the editor.
FlowRunReport apply_primitive(MeshEditor& editor, const ImplicitPrimitive& primitive,
                              PrimitiveOp op, const ShapeFlowParams& params,
                              const FlowParams& flow, int max_steps = 5000);

ImplicitPrimitive::Kind parse_primitive_kind(const std::string& name);  // sphere, cylinder, ...

}  // namespace sb::modeling::flow
