#include "modeling/flow/shape_flow.h"

#include <algorithm>
#include <stdexcept>
#include <string>

#include "modeling/flow/curvature.h"

namespace sb::modeling::flow {

VelocityFn shape_velocity(const ShapeField& field, ShapeDirection direction,
                          const ShapeFlowParams& params, double ramp_m) {
  const double sign = direction == ShapeDirection::kOutward ? 1.0 : -1.0;
  return [field, sign, params, ramp_m](const TriMesh& mesh, VertexHandle v) -> Eigen::Vector3d {
    const Eigen::Vector3d p = to_eigen(mesh.point(v));
    const double depth = field.depth(p);
    if (!(depth > 0.0)) {
      return Eigen::Vector3d::Zero();
    }
    const double g = field.weight ? field.weight(p) : 1.0;
    const double ramp = std::min(1.0, depth / ramp_m);
    Eigen::Vector3d u = (sign * g * params.speed_m_per_s * ramp) * vertex_normal(mesh, v);
    if (params.smoothing_m2_per_s > 0.0) {
      u += (g * params.smoothing_m2_per_s * ramp) * laplace_beltrami(mesh, v);
    }
    return u;
  };
}

std::size_t activate_inside(MeshEditor& editor, const ShapeField& field) {
  std::size_t n = 0;
  for (const VertexHandle v : editor.vertices_in_ball(field.centre, field.bound_radius_m)) {
    if (field.depth(editor.point(v)) > 0.0) {
      editor.set_active(v, true);
      ++n;
    }
  }
  return n;
}

PreparedShapeFlow prepare_shape_flow(const ShapeField& field, ShapeDirection direction,
                                     const ShapeFlowParams& params, FlowParams flow) {
  if (!(params.speed_m_per_s > 0.0)) {
    throw std::invalid_argument("shape flow speed_m_per_s = " +
                                std::to_string(params.speed_m_per_s) + ": expected > 0");
  }
  if (params.smoothing_m2_per_s < 0.0) {
    throw std::invalid_argument("shape flow smoothing_m2_per_s = " +
                                std::to_string(params.smoothing_m2_per_s) + ": expected >= 0");
  }
  validate(flow);
  flow.diffusion_coefficient = std::max(flow.diffusion_coefficient, params.smoothing_m2_per_s);
  const double ramp = params.ramp_m > 0.0 ? params.ramp_m : 2.0 * flow.remesh.min_edge_m;
  // With speed v ramp(depth) the front approaches depth 0 like exp(-v t / ramp): dt <= ramp / v
  // keeps it from overshooting the shape's surface.
  flow.max_dt_s = std::min(flow.max_dt_s, 0.5 * ramp / params.speed_m_per_s);
  return {flow, shape_velocity(field, direction, params, ramp), nullptr};
}

void confine_inward(PreparedShapeFlow& prepared, const MeshEditor& editor) {
  const TriMesh& mesh = editor.mesh();
  Eigen::AlignedBox3d box;
  for (const VertexHandle v : mesh.vertices()) {
    box.extend(to_eigen(mesh.point(v)));
  }
  const Eigen::Vector3d margin = Eigen::Vector3d::Constant(2.0 * prepared.flow.remesh.max_edge_m);
  const Eigen::AlignedBox3d allowed(box.min() - margin, box.max() + margin);
  auto escaped = std::make_shared<std::atomic<bool>>(false);
  prepared.velocity = [inner = std::move(prepared.velocity), allowed, escaped](
                          const TriMesh& m, VertexHandle v) -> Eigen::Vector3d {
    if (escaped->load(std::memory_order_relaxed)) {
      return Eigen::Vector3d::Zero();
    }
    if (!allowed.contains(to_eigen(m.point(v)))) {
      escaped->store(true, std::memory_order_relaxed);
      return Eigen::Vector3d::Zero();
    }
    return inner(m, v);
  };
  prepared.escaped = std::move(escaped);
}

FrontsCrossed::FrontsCrossed()
    : std::invalid_argument(
          "drill/engrave: the inward flow's fronts crossed each other and turned inside out: "
          "the shape covers the mesh's whole cross-section there, which carving by surface flow "
          "cannot part (a smaller shape: for a stroke smaller blobs or less pressure; or cut the "
          "mesh in two instead); nothing was changed") {}

FlowRunReport run_shape_flow(MeshEditor& editor, const ShapeField& field,
                             ShapeDirection direction, const ShapeFlowParams& params,
                             FlowParams flow, int max_steps) {
  PreparedShapeFlow prepared = prepare_shape_flow(field, direction, params, flow);
  if (direction == ShapeDirection::kInward) {
    confine_inward(prepared, editor);
  }
  activate_inside(editor, field);
  const FlowRunReport report = run_flow(editor, prepared.velocity, prepared.flow, max_steps);
  if (prepared.fronts_crossed()) {
    throw FrontsCrossed();
  }
  return report;
}

}  // namespace sb::modeling::flow
