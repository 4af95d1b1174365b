#include "modeling/flow/grab.h"

#include <cmath>
#include <stdexcept>
#include <string>

#include "modeling/flow/curvature.h"
#include "modeling/flow/strokes.h"
#include "modeling/shown.h"

namespace sb::modeling::flow {

Eigen::Vector3d hooke_force(double stiffness_n_per_m, const Eigen::Vector3d& p_cursor_m,
                            const Eigen::Vector3d& p_surface_m) noexcept {
  return stiffness_n_per_m * (p_cursor_m - p_surface_m);
}

double finite_gaussian(double distance_m, double radius_m) noexcept {
  if (!(radius_m > 0.0) || !(distance_m < radius_m)) {
    return 0.0;
  }
  // exp(-4.5 x^2) - exp(-4.5) (x = d / R) rescaled to 1 at 0: zero at the support's edge; the
  // slope there is -9 exp(-4.5) / (1 - exp(-4.5)) = -0.1, small against the peak.
  constexpr double kTail = 0.011108996538242306;  // exp(-4.5)
  const double x = distance_m / radius_m;
  return (std::exp(-4.5 * x * x) - kTail) / (1.0 - kTail);
}

void validate(const GrabParams& p) {
  const auto bad = [](const std::string& field, double v) {
    throw std::invalid_argument("grab parameter " + field + " = " + modeling::shown(v) +
                                ": expected a finite value > 0");
  };
  if (!(p.stiffness_n_per_m > 0.0) || !std::isfinite(p.stiffness_n_per_m)) {
    bad("stiffness_n_per_m", p.stiffness_n_per_m);
  }
  if (!(p.radius_m > 0.0) || !std::isfinite(p.radius_m)) bad("radius_m", p.radius_m);
  if (!(p.mobility_m_per_s_per_n > 0.0) || !std::isfinite(p.mobility_m_per_s_per_n)) {
    bad("mobility_m_per_s_per_n", p.mobility_m_per_s_per_n);
  }
}

Eigen::Vector3d grab_reaction_force(const GrabSnapshot& s,
                                    const Eigen::Vector3d& p_cursor_m) noexcept {
  if (!s.engaged) {
    return Eigen::Vector3d::Zero();
  }
  return -hooke_force(s.stiffness_n_per_m, p_cursor_m, s.p_surface_m);
}

VelocityFn grab_velocity(const GrabParams& params, const Eigen::Vector3d& p_surface_m,
                         const Eigen::Vector3d& force_n) {
  const double radius = params.radius_m;
  const Eigen::Vector3d scaled = params.mobility_m_per_s_per_n * force_n;
  return [radius, scaled, p_surface_m](const TriMesh& mesh, VertexHandle v) -> Eigen::Vector3d {
    const double s = finite_gaussian((to_eigen(mesh.point(v)) - p_surface_m).norm(), radius);
    return s * scaled;
  };
}

GrabTool::GrabTool(const GrabParams& grab, const FlowParams& flow) : grab_(grab), flow_(flow) {
  validate(grab_);
  validate(flow_);
  flow_.max_dt_s =
      std::min(flow_.max_dt_s, 0.5 / (grab_.mobility_m_per_s_per_n * grab_.stiffness_n_per_m));
}

void GrabTool::update_anchor(MeshEditor& editor) {
  if (!anchor_.is_valid() || editor.mesh().status(anchor_).deleted()) {
    anchor_ = editor.nearest_vertex(snapshot_.p_surface_m);
  }
  snapshot_.p_surface_m = editor.point(anchor_);
  snapshot_.normal = vertex_normal(editor.mesh(), anchor_);
  ++snapshot_.version;
}

void GrabTool::begin(MeshEditor& editor, const Eigen::Vector3d& p_pick_m) {
  if (snapshot_.engaged) {
    throw std::logic_error("GrabTool::begin: already engaged");
  }
  anchor_ = editor.nearest_vertex(p_pick_m);
  editor.begin_change("grab");
  snapshot_.engaged = true;
  snapshot_.stiffness_n_per_m = grab_.stiffness_n_per_m;
  update_anchor(editor);
}

Eigen::Vector3d GrabTool::force(const Eigen::Vector3d& p_cursor_m) const {
  if (!snapshot_.engaged) {
    return Eigen::Vector3d::Zero();
  }
  return hooke_force(grab_.stiffness_n_per_m, p_cursor_m, snapshot_.p_surface_m);
}

FlowStepReport GrabTool::step(MeshEditor& editor, const Eigen::Vector3d& p_cursor_m) {
  if (!snapshot_.engaged) {
    throw std::logic_error("GrabTool::step: not engaged");
  }
  // The support follows the grabbed point.
  editor.connected_in_ball(anchor_, snapshot_.p_surface_m, grab_.radius_m, support_);
  for (const VertexHandle v : support_) {
    editor.set_active(v, true);
  }
  const Eigen::Vector3d f = force(p_cursor_m);
  const FlowStepReport report =
      flow_step(editor, grab_velocity(grab_, snapshot_.p_surface_m, f), flow_);
  // The grabbed point is a point of the surface that moves with the flow there (S(0) = 1), not
  // whichever vertex is nearest: remeshing's tangential relaxation slides vertices along the
  // surface, and a grab that followed its vertex off the peak kept pulling the peak on past the
  // cursor (and raised a second bump beside it) while that vertex lagged behind.
  const Eigen::Vector3d moved =
      snapshot_.p_surface_m + report.dt_s * grab_.mobility_m_per_s_per_n * f;
  const SurfacePoint on = closest_surface_point(editor, moved);
  snapshot_.p_surface_m = on.face.is_valid() ? on.p_m : moved;
  anchor_ = editor.nearest_vertex(snapshot_.p_surface_m);
  snapshot_.normal = on.face.is_valid() ? on.normal : vertex_normal(editor.mesh(), anchor_);
  ++snapshot_.version;
  return report;
}

void GrabTool::end(MeshEditor& editor) {
  if (!snapshot_.engaged) {
    return;
  }
  editor.clear_active();
  editor.commit_change();
  snapshot_.engaged = false;
  ++snapshot_.version;
}

}  // namespace sb::modeling::flow
