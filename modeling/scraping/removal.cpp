#include "modeling/scraping/removal.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

namespace sb::modeling::scraping {

namespace {

using V3 = Eigen::Vector3d;
using flow::VertexHandle;

constexpr int kMaxSubsteps = 20000;
// A vertex closer than this above the floor counts as on it (already cut).
constexpr double kOnFloorM = 1e-9;

void require(bool ok, const std::string& field, double value, const std::string& expected) {
  if (!ok) {
    throw std::invalid_argument("removal " + field + " = " + std::to_string(value) +
                                ": expected " + expected);
  }
}

struct Substep {
  Eigen::Isometry3d a, b, mid, mid_inv;
  V3 centre_m;
  double radius_m = 0.0;
};

double max_point_motion(const Rake& rake, const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  const double half = 0.5 * rake.width_m();
  double best = 0.0;
  for (const double u : {-half, 0.0, half}) {
    const V3 e = rake.edge_point_blade(u);
    for (const double t : {0.0, rake.height_m}) {
      const V3 p = e + V3(0.0, t, 0.0);
      best = std::max(best, (b * p - a * p).norm());
    }
  }
  return best;
}

std::vector<Substep> make_substeps(const Rake& rake, const Eigen::Isometry3d& A,
                                   const Eigen::Isometry3d& B, const RemovalParams& params) {
  const double motion = max_point_motion(rake, A, B);
  const int n = std::clamp(static_cast<int>(std::ceil(motion / params.max_substep_m)), 1,
                           kMaxSubsteps);
  const double reach = std::hypot(0.5 * rake.width_m(),
                                  rake.height_m + rake.profile.max_reach_m());
  std::vector<Substep> steps(static_cast<std::size_t>(n));
  for (int k = 0; k < n; ++k) {
    Substep& s = steps[static_cast<std::size_t>(k)];
    const double s0 = static_cast<double>(k) / n;
    const double s1 = static_cast<double>(k + 1) / n;
    s.a = interpolate_pose(A, B, s0);
    s.b = interpolate_pose(A, B, s1);
    s.mid = interpolate_pose(A, B, 0.5 * (s0 + s1));
    s.mid_inv = s.mid.inverse();
    s.centre_m = s.mid.translation();
    s.radius_m = reach + 0.5 * max_point_motion(rake, s.a, s.b) + 1e-9;
  }
  return steps;
}

// The floor point under p when p lies in the sub-step's swept volume (see the header).
bool project(const Rake& rake, const Substep& st, const V3& p, V3& floor_world) {
  const V3 q = st.mid_inv * p;
  const double half = 0.5 * rake.width_m();
  double u = q.x();
  double uc = 0.0, s = 0.0;
  V3 base = V3::Zero(), d = V3::Zero();
  for (int iter = 0; iter < 3; ++iter) {
    uc = std::clamp(u, -half, half);
    const V3 e = rake.edge_point_blade(uc);
    const V3 ea = st.a * e;
    const V3 eb = st.b * e;
    base = st.mid_inv * (0.5 * (ea + eb));
    d = st.mid.linear().transpose() * (eb - ea);
    if (std::abs(d.z()) < 1e-12) {
      return false;  // motion in the blade plane: no volume
    }
    s = (q.z() - base.z()) / d.z();
    u = uc + (q.x() - (base.x() + s * d.x()));
  }
  if (std::abs(s) > 0.5 || std::abs(u) > half) {
    return false;
  }
  const double floor_y = base.y() + s * d.y();
  const double t = q.y() - floor_y;
  if (!(t > kOnFloorM) || t > rake.height_m) {
    return false;
  }
  floor_world = st.mid * V3(q.x(), floor_y, q.z());
  return true;
}

}  // namespace

void validate(const RemovalParams& p) {
  require(p.max_edge_m > 0.0 && std::isfinite(p.max_edge_m), "max_edge_m", p.max_edge_m,
          "a finite length > 0");
  require(p.min_edge_m > 0.0 && p.min_edge_m <= 0.5 * p.max_edge_m, "min_edge_m", p.min_edge_m,
          "0 < min_edge_m <= max_edge_m / 2");
  require(p.max_substep_m > 0.0 && std::isfinite(p.max_substep_m), "max_substep_m",
          p.max_substep_m, "a finite length > 0");
  require(p.relax_weight >= 0.0 && p.relax_weight <= 1.0, "relax_weight", p.relax_weight,
          "a value in [0, 1]");
  require(p.refine_iterations >= 0 && p.refine_iterations <= 16, "refine_iterations",
          p.refine_iterations, "0 ... 16");
}

bool in_swept_volume(const Rake& rake, const Eigen::Isometry3d& a, const Eigen::Isometry3d& b,
                     const V3& p, const RemovalParams& params) {
  validate(rake);
  validate(params);
  V3 floor;
  for (const Substep& st : make_substeps(rake, a, b, params)) {
    if ((p - st.centre_m).norm() <= st.radius_m && project(rake, st, p, floor)) {
      return true;
    }
  }
  return false;
}

RemovalReport remove_material(flow::MeshEditor& editor, const Rake& rake,
                              const Eigen::Isometry3d& T_world_blade_a,
                              const Eigen::Isometry3d& T_world_blade_b,
                              const RemovalParams& params) {
  validate(rake);
  validate(params);
  TriMesh& mesh = editor.mesh();
  RemovalReport report;
  const std::vector<Substep> steps = make_substeps(rake, T_world_blade_a, T_world_blade_b, params);
  report.substeps = static_cast<int>(steps.size());

  std::vector<VertexHandle> moved;
  // Marks of the vertices moved in the current round (epoch-stamped, never cleared).
  thread_local std::vector<std::uint32_t> mark;
  thread_local std::uint32_t epoch = 0;

  const auto round = [&]() {
    moved.clear();
    if (++epoch == 0) {
      std::fill(mark.begin(), mark.end(), 0);
      epoch = 1;
    }
    V3 floor;
    std::vector<VertexHandle> all;
    if (params.whole_mesh) {
      all.reserve(mesh.n_vertices());
      for (auto v : mesh.vertices()) {
        all.push_back(v);
      }
    }
    std::vector<VertexHandle> near;
    for (const Substep& st : steps) {
      if (!params.whole_mesh) {
        near = editor.vertices_in_ball(st.centre_m, st.radius_m);
        // Index order, as the whole-mesh baseline visits them: the same cut either way, and one
        // that does not depend on the hash grid's iteration order.
        std::sort(near.begin(), near.end());
      }
      for (const VertexHandle v : params.whole_mesh ? all : near) {
        ++report.candidates;
        if (project(rake, st, editor.point(v), floor)) {
          editor.move_vertex(v, floor);
          ++report.moved;
          report.swept = true;
          const auto i = static_cast<std::size_t>(v.idx());
          if (mark.size() <= i) {
            mark.resize(mesh.n_vertices() + mesh.n_vertices() / 4 + 16, 0);
          }
          if (mark[i] != epoch) {
            mark[i] = epoch;
            moved.push_back(v);
          }
        }
      }
    }
  };
  const auto was_moved = [&](VertexHandle v) {
    const auto i = static_cast<std::size_t>(v.idx());
    return i < mark.size() && mark[i] == epoch;
  };

  flow::RemeshParams remesh;
  remesh.max_edge_m = params.max_edge_m;
  remesh.min_edge_m = params.min_edge_m;
  remesh.relax_weight = params.relax_weight;

  for (int it = 0; it < params.refine_iterations; ++it) {
    round();
    if (moved.empty() || !params.remesh) {
      break;
    }
    // Relax only the floor's inside (every neighbour on the floor too): its normals are the
    // floor's, so tangential relaxation keeps a flat floor flat; the walls stay where cut.
    std::vector<VertexHandle> relax;
    for (const VertexHandle v : moved) {
      bool inner = true;
      for (auto w : mesh.vv_range(v)) {
        if (!was_moved(w)) {
          inner = false;
          break;
        }
      }
      if (inner) {
        relax.push_back(v);
      }
    }
    for (const VertexHandle v : moved) {
      editor.set_active(v, true);
      for (auto w : mesh.vv_range(v)) {
        editor.set_active(w, true);
      }
    }
    const flow::RemeshReport r =
        flow::remesh_active(editor, remesh, flow::BoundaryMode::kFixed, false, &relax);
    report.remesh.splits += r.splits;
    report.remesh.collapses += r.collapses;
    report.remesh.flips += r.flips;
    report.remesh.relaxed += r.relaxed;
    editor.clear_active();
  }
  round();  // the split pass's new wall vertices, and anything relaxation lifted
  return report;
}

}  // namespace sb::modeling::scraping
