#include "modeling/scraping/sanding.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>

#include <Eigen/Cholesky>

#include "modeling/flow/curvature.h"
#include "modeling/scraping/rake.h"
#include "modeling/shown.h"

namespace sb::modeling::scraping {

namespace {

using V3 = Eigen::Vector3d;
using flow::VertexHandle;

constexpr double kPi = 3.14159265358979323846;
constexpr int kMaxSubsteps = 20000;
// Below this reciprocal condition number the fit's normal equations are treated as singular.
constexpr double kMinRcond = 1e-9;

void require(bool ok, const std::string& field, double value, const std::string& expected) {
  if (!ok) {
    throw std::invalid_argument("sanding " + field + " = " + modeling::shown(value) +
                                ": expected " + expected);
  }
}

double first_non_finite(const Eigen::Isometry3d& T) {
  for (int i = 0; i < 16; ++i) {
    if (!std::isfinite(T.matrix().data()[i])) {
      return T.matrix().data()[i];
    }
  }
  return 0.0;
}

bool finite_positive(double x) {
  return std::isfinite(x) && x > 0.0;
}

double falloff(double rho2, double r2) {
  const double s = 1.0 - rho2 / r2;
  return s * s;
}

V3 umbrella(const TriMesh& mesh, VertexHandle v) {
  V3 sum = V3::Zero();
  int n = 0;
  for (auto w : mesh.vv_range(v)) {
    sum += to_eigen(mesh.point(w));
    ++n;
  }
  return n == 0 ? V3::Zero() : V3(sum / n - to_eigen(mesh.point(v)));
}

}  // namespace

void validate(const SandingPad& pad) {
  require(finite_positive(pad.radius_m), "radius_m", pad.radius_m, "a finite length > 0");
}

void validate(const SandingParams& p) {
  require(std::isfinite(p.rate_per_n_m) && p.rate_per_n_m >= 0.0, "rate_per_n_m", p.rate_per_n_m,
          "a finite value >= 0");
  require(p.max_weight > 0.0 && p.max_weight <= 1.0, "max_weight", p.max_weight,
          "a value in (0, 1]");
  require(finite_positive(p.max_substep_m), "max_substep_m", p.max_substep_m,
          "a finite length > 0");
  require(std::isfinite(p.contact_band_m) && p.contact_band_m >= 0.0, "contact_band_m",
          p.contact_band_m, "a finite length >= 0");
  require(finite_positive(p.reach_m), "reach_m", p.reach_m, "a finite length > 0");
  require(finite_positive(p.max_edge_m), "max_edge_m", p.max_edge_m, "a finite length > 0");
  require(p.min_edge_m > 0.0 && p.min_edge_m <= 0.5 * p.max_edge_m, "min_edge_m", p.min_edge_m,
          "0 < min_edge_m <= max_edge_m / 2");
  require(p.relax_weight >= 0.0 && p.relax_weight <= 1.0, "relax_weight", p.relax_weight,
          "a value in [0, 1]");
}

SandingReport sand(flow::MeshEditor& editor, const SandingPad& pad,
                   const Eigen::Isometry3d& T_world_pad_a, const Eigen::Isometry3d& T_world_pad_b,
                   double normal_force_n, const SandingParams& params) {
  validate(pad);
  validate(params);
  require(std::isfinite(normal_force_n) && normal_force_n >= 0.0, "normal_force_n", normal_force_n,
          "a finite force >= 0");
  require(T_world_pad_a.matrix().allFinite(), "T_world_pad_a entry",
          first_non_finite(T_world_pad_a), "a finite pose");
  require(T_world_pad_b.matrix().allFinite(), "T_world_pad_b entry",
          first_non_finite(T_world_pad_b), "a finite pose");
  TriMesh& mesh = editor.mesh();
  SandingReport report;

  const V3 z_a = T_world_pad_a.linear().col(2);
  const V3 d = T_world_pad_b.translation() - T_world_pad_a.translation();
  report.travel_m = (d - d.dot(z_a) * z_a).norm();
  const int n = std::clamp(static_cast<int>(std::ceil(report.travel_m / params.max_substep_m)), 1,
                           kMaxSubsteps);
  report.substeps = n;
  const double ds = report.travel_m / n;
  const double r2 = pad.radius_m * pad.radius_m;
  const double query_r =
      std::hypot(pad.radius_m, std::max(params.contact_band_m, params.reach_m)) + 1e-12;

  std::vector<VertexHandle> touched;
  std::vector<std::pair<VertexHandle, V3>> moves;
  for (int k = 0; k < n && ds > 0.0 && normal_force_n > 0.0 && params.rate_per_n_m > 0.0; ++k) {
    const Eigen::Isometry3d T = interpolate_pose(T_world_pad_a, T_world_pad_b, (k + 0.5) / n);
    const Eigen::Isometry3d T_inv = T.inverse();
    const V3 z = T.linear().col(2);
    std::vector<VertexHandle> near;
    if (params.whole_mesh) {
      near.reserve(mesh.n_vertices());
      for (auto v : mesh.vertices()) {
        near.push_back(v);
      }
    } else {
      near = editor.vertices_in_ball(T.translation(), query_r);
      // Index order, as the whole-mesh baseline visits them: the same result either way, and one
      // that does not depend on the hash grid's iteration order.
      std::sort(near.begin(), near.end());
    }
    moves.clear();
    for (const VertexHandle v : near) {
      const V3 p = editor.point(v);
      const V3 q = T_inv * p;
      const double rho2 = q.x() * q.x() + q.y() * q.y();
      if (rho2 > r2 || q.z() < -params.contact_band_m || q.z() > params.reach_m ||
          mesh.is_boundary(v) || editor.is_frozen(v)) {
        continue;
      }
      const V3 nv = flow::vertex_normal(mesh, v);
      if (!(nv.dot(z) > 0.0)) {
        continue;
      }
      const double s = umbrella(mesh, v).dot(nv);
      if (!(s < 0.0)) {
        continue;
      }
      const double w = std::min(params.max_weight,
                                params.rate_per_n_m * normal_force_n * ds * falloff(rho2, r2));
      if (w > 0.0) {
        moves.emplace_back(v, p + w * s * nv);
      }
    }
    for (const auto& [v, p] : moves) {
      report.max_displacement_m = std::max(report.max_displacement_m, (p - editor.point(v)).norm());
      editor.move_vertex(v, p);
      touched.push_back(v);
    }
    report.moved += moves.size();
  }
  std::sort(touched.begin(), touched.end());
  touched.erase(std::unique(touched.begin(), touched.end()), touched.end());

  if (params.remesh && !touched.empty()) {
    for (const VertexHandle v : touched) {
      editor.set_active(v, true);
      for (auto w : mesh.vv_range(v)) {
        editor.set_active(w, true);
      }
    }
    flow::RemeshParams rp;
    rp.max_edge_m = params.max_edge_m;
    rp.min_edge_m = params.min_edge_m;
    rp.relax_weight = params.relax_weight;
    report.remesh = flow::remesh_active(editor, rp, flow::BoundaryMode::kFixed, false, &touched);
    editor.clear_active();
  }
  return report;
}

SandingSnapshot build_sanding_snapshot(const flow::MeshEditor& editor, const SandingPad& pad,
                                       const Eigen::Isometry3d& T_world_pad, double margin_m) {
  validate(pad);
  require(std::isfinite(margin_m) && margin_m >= 0.0, "margin_m", margin_m, "a finite length >= 0");
  const TriMesh& mesh = editor.mesh();
  std::vector<VertexHandle> near =
      editor.vertices_in_ball(T_world_pad.translation(), pad.radius_m + margin_m);
  std::sort(near.begin(), near.end());
  SandingSnapshot s;
  s.points_m.reserve(near.size());
  s.normals.reserve(near.size());
  s.areas_m2.reserve(near.size());
  for (const VertexHandle v : near) {
    double area = 0.0;
    for (auto f : mesh.vf_range(v)) {
      area += flow::face_area(mesh, f) / 3.0;
    }
    s.points_m.push_back(editor.point(v));
    s.normals.push_back(flow::vertex_normal(mesh, v));
    s.areas_m2.push_back(area);
  }
  return s;
}

SandingForce sanding_force(const SandingSnapshot& snapshot, const SandingPad& pad,
                           const SandingForceParams& params, const Eigen::Isometry3d& T_world_pad,
                           const V3& velocity_world_m_per_s) noexcept {
  SandingForce out;
  const double R = pad.radius_m;
  if (!finite_positive(R) || !finite_positive(params.stiffness_n_per_m) ||
      !(std::isfinite(params.friction_coefficient) && params.friction_coefficient >= 0.0) ||
      !finite_positive(params.velocity_regularisation_m_per_s) ||
      !(std::isfinite(params.contact_band_m) && params.contact_band_m >= 0.0) ||
      !finite_positive(params.reach_m) || !T_world_pad.matrix().allFinite() ||
      !velocity_world_m_per_s.allFinite()) {
    return out;
  }
  const std::size_t count =
      std::min({snapshot.points_m.size(), snapshot.normals.size(), snapshot.areas_m2.size()});
  const Eigen::Isometry3d T_pad_world = T_world_pad.inverse();
  const V3 z_world = T_world_pad.linear().col(2);
  const double r2 = R * R;

  using M6 = Eigen::Matrix<double, 6, 6>;
  using B6 = Eigen::Matrix<double, 6, 1>;
  M6 normal_eq = M6::Zero();
  B6 rhs = B6::Zero();
  int fit_points = 0;
  double pressure_sum = 0.0;  // sum a_i phi_i z_i, m^3
  V3 cop_pad = V3::Zero();
  for (std::size_t i = 0; i < count; ++i) {
    const V3 q = T_pad_world * snapshot.points_m[i];
    const double rho2 = q.x() * q.x() + q.y() * q.y();
    if (rho2 > r2 || q.z() < -params.contact_band_m || q.z() > params.reach_m ||
        !(snapshot.normals[i].dot(z_world) > 0.0) || !(snapshot.areas_m2[i] > 0.0)) {
      continue;
    }
    // Points enter the fit gradually across the band below the face, so that the normal does
    // not step as the pad is pressed.
    const double band_ramp =
        q.z() >= 0.0 ? 1.0
                     : (params.contact_band_m > 0.0 ? 1.0 + q.z() / params.contact_band_m : 0.0);
    const double w = snapshot.areas_m2[i] * falloff(rho2, r2) * band_ramp;
    const double u = q.x() / R, v = q.y() / R;
    B6 b;
    b << 1.0, u, v, u * u, u * v, v * v;
    normal_eq.noalias() += w * b * b.transpose();
    rhs.noalias() += (w * q.z()) * b;
    ++fit_points;
    if (q.z() > 0.0) {
      const double wc = snapshot.areas_m2[i] * falloff(rho2, r2) * q.z();
      pressure_sum += wc;
      cop_pad += wc * q;
      ++out.points_in_contact;
    }
  }
  if (out.points_in_contact == 0 || !(pressure_sum > 0.0)) {
    return out;
  }
  cop_pad /= pressure_sum;
  const double normal_magnitude = params.stiffness_n_per_m * pressure_sum / (kPi * r2 / 3.0);

  // Height field h(u, v) with u = x / R, v = y / R: the plane's slope gives the normal, the
  // quadric's second-order terms the curvature.
  Eigen::Vector3d plane = Eigen::Vector3d::Zero();
  if (fit_points >= 3) {
    const Eigen::Matrix3d m3 = normal_eq.topLeftCorner<3, 3>();
    const Eigen::LDLT<Eigen::Matrix3d> ldlt(m3);
    if (ldlt.info() == Eigen::Success && ldlt.rcond() > kMinRcond) {
      plane = ldlt.solve(Eigen::Vector3d(rhs.head<3>()));
      out.plane_fitted = true;
    }
  }
  if (fit_points >= 6) {
    const Eigen::LDLT<M6> ldlt(normal_eq);
    if (ldlt.info() == Eigen::Success && ldlt.rcond() > kMinRcond) {
      const B6 c = ldlt.solve(rhs);
      // Mean curvature of the graph at the centre, positive where the surface bulges toward
      // the pad (a dome: 1/r on a sphere, the sign of curvature.h).
      const double gx = c[1] / R, gy = c[2] / R;
      const double hxx = 2.0 * c[3] / r2, hyy = 2.0 * c[5] / r2, hxy = c[4] / r2;
      const double g2 = 1.0 + gx * gx + gy * gy;
      out.mean_curvature_1_per_m =
          -((1.0 + gy * gy) * hxx - 2.0 * gx * gy * hxy + (1.0 + gx * gx) * hyy) /
          (2.0 * std::pow(g2, 1.5));
      out.quadric_fitted = true;
    }
  }
  const V3 n_pad = V3(-plane[1] / R, -plane[2] / R, 1.0).normalized();
  const V3 n = T_world_pad.linear() * n_pad;

  out.in_contact = true;
  out.contact_normal = n;
  out.centre_of_pressure_m = T_world_pad * cop_pad;
  out.normal_n = normal_magnitude * n;
  const V3 v_t = velocity_world_m_per_s - velocity_world_m_per_s.dot(n) * n;
  const double speed = v_t.norm();
  if (speed > 0.0) {
    const double ramp = std::min(1.0, speed / params.velocity_regularisation_m_per_s);
    out.friction_n = -(params.friction_coefficient * normal_magnitude * ramp / speed) * v_t;
  }
  out.total_n = out.normal_n + out.friction_n;
  return out;
}

}  // namespace sb::modeling::scraping
