// Flow of a surface region onto a target shape: the common core of distance-field editing
// (strokes.h: emboss, engrave) and implicit primitives (implicit.h: blend, drill).
//
// A ShapeField says, for a point, how deep inside the target shape it is (about a distance, m;
// <= 0 outside) and a stopping weight g in (0, 1]. Vertices inside move along the outward
// normal (kOutward: emboss, blend) or against it (kInward: engrave, drill) with the weighted
// flow of seed 004 eq. 3, V = g (v ramp) N + g c ramp laplace_beltrami, where
// ramp = min(1, depth / ramp_m) brings the front to rest exactly on the shape's surface
// (depth = 0) instead of relying on g alone, which only slows it down. The curvature term uses
// the signed mean-curvature vector (smoothing) rather than the seed's |H| N, which would push
// every point outward regardless of the direction of bending.
//
// Threading: simulation thread.
#pragma once

#include <atomic>
#include <memory>
#include <stdexcept>

#include <Eigen/Core>
#include <functional>

#include "modeling/flow/flow.h"

namespace sb::modeling::flow {

struct ShapeField {
  std::function<double(const Eigen::Vector3d&)> depth;   // > 0 inside, m
  std::function<double(const Eigen::Vector3d&)> weight;  // g in (0, 1]; empty: 1
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();      // a ball containing the shape
  double bound_radius_m = 0.0;
};

enum class ShapeDirection { kOutward, kInward };

struct ShapeFlowParams {
  double speed_m_per_s = 0.1;  // v
  double ramp_m = 0.0;         // depth over which the speed ramps to zero; <= 0: 2 min_edge
  double smoothing_m2_per_s = 0.0;  // c, coefficient of the mean-curvature term
};

VelocityFn shape_velocity(const ShapeField& field, ShapeDirection direction,
                          const ShapeFlowParams& params, double ramp_m);

// Marks active the live vertices inside the field's bound whose depth is > 0; returns how many.
std::size_t activate_inside(MeshEditor& editor, const ShapeField& field);

// The flow parameters and velocity run_shape_flow uses (validated): the diffusion coefficient
// raised to the smoothing coefficient, the step limited so the front cannot overshoot.
struct PreparedShapeFlow {
  FlowParams flow;
  VelocityFn velocity;
  // Set by confine_inward (below) once the fronts crossed; null when not confined.
  std::shared_ptr<std::atomic<bool>> escaped;
  bool fronts_crossed() const { return escaped && escaped->load(std::memory_order_relaxed); }
};
PreparedShapeFlow prepare_shape_flow(const ShapeField& field, ShapeDirection direction,
                                     const ShapeFlowParams& params, FlowParams flow);

// Inward flows (engrave, drill) only take material away: no vertex of their result lies outside
// the mesh's bounding box before the flow. Fronts that pass through each other without merging
// (a primitive covering the mesh's whole cross-section moves its two sides toward each other)
// turn inside out and then grow without end, out to the primitive's surface. Confined, the
// velocity stops every vertex once one is more than two maximum edge lengths outside the box the
// editor's live vertices span now, and prepared.fronts_crossed() says so: the caller takes the
// edit back (FrontsCrossed below).
void confine_inward(PreparedShapeFlow& prepared, const MeshEditor& editor);

// Thrown by run_shape_flow (and the primitive and volume operations built on it) when an inward
// flow's fronts crossed; the change is still open, for the caller to abort. An invalid_argument:
// the operation cannot be done with that shape (the command line exits with code 2).
class FrontsCrossed : public std::invalid_argument {
 public:
  FrontsCrossed();
};

// Activates, then flows until the region is at rest or max_steps. Requires an open change.
// The flow's diffusion coefficient is raised to the smoothing coefficient.
FlowRunReport run_shape_flow(MeshEditor& editor, const ShapeField& field,
                             ShapeDirection direction, const ShapeFlowParams& params,
                             FlowParams flow, int max_steps);

}  // namespace sb::modeling::flow
