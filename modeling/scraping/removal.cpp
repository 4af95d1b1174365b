#include "modeling/scraping/removal.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>
#include <vector>

#include "modeling/shown.h"

namespace sb::modeling::scraping {

namespace {

using V3 = Eigen::Vector3d;
using flow::VertexHandle;

// A vertex closer than this above the floor counts as on it (already cut).
constexpr double kOnFloorM = 1e-9;

void require(bool ok, const std::string& field, double value, const std::string& expected) {
  if (!ok) {
    throw std::invalid_argument("removal " + field + " = " + modeling::shown(value) +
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
  const double needed = std::ceil(motion / params.max_substep_m);
  if (!(needed <= kMaxRemovalSubsteps)) {
    char what[160];
    std::snprintf(what, sizeof what,
                  "pass: the blade moves %g m; expected at most %d sub-steps of max_substep_m = "
                  "%g m (%g m)",
                  motion, kMaxRemovalSubsteps, params.max_substep_m,
                  kMaxRemovalSubsteps * params.max_substep_m);
    throw std::invalid_argument(what);
  }
  const int n = std::max(1, static_cast<int>(needed));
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


// Collapsed to zero area by the last projection (two vertices projected onto one floor point, or
// one onto the line through two others): collapse the shortest edge where it is (nearly) zero,
// else flip the longest edge or merge the middle vertex into an end of it; all through the
// layer, which refuses what would break the mesh.
std::size_t repair_degenerate(flow::MeshEditor& editor, const std::vector<VertexHandle>& moved) {
  TriMesh& mesh = editor.mesh();
  std::size_t left = 0;
  std::vector<TriMesh::FaceHandle> faces;
  for (const VertexHandle v : moved) {
    if (!mesh.status(v).deleted()) {
      for (auto f : mesh.vf_range(v)) {
        faces.push_back(f);
      }
    }
  }
  std::sort(faces.begin(), faces.end());
  faces.erase(std::unique(faces.begin(), faces.end()), faces.end());
  for (const auto f : faces) {
    if (mesh.status(f).deleted()) {
      continue;
    }
    std::array<flow::HalfedgeHandle, 3> h;
    std::array<double, 3> len2{};
    int k = 0;
    for (auto he : mesh.fh_range(f)) {
      if (k < 3) {
        h[static_cast<std::size_t>(k)] = he;
        len2[static_cast<std::size_t>(k)] = mesh.calc_edge_sqr_length(he);
      }
      ++k;
    }
    if (k != 3) {
      continue;
    }
    const V3 a = editor.point(mesh.from_vertex_handle(h[0]));
    const V3 b = editor.point(mesh.to_vertex_handle(h[0]));
    const V3 c = editor.point(mesh.to_vertex_handle(h[1]));
    const double longest2 = *std::max_element(len2.begin(), len2.end());
    if ((b - a).cross(c - a).squaredNorm() > 1e-20 * longest2 * longest2) {
      continue;
    }
    const auto i_min = static_cast<std::size_t>(std::min_element(len2.begin(), len2.end()) -
                                                len2.begin());
    const auto i_max = static_cast<std::size_t>(std::max_element(len2.begin(), len2.end()) -
                                                len2.begin());
    bool fixed = false;
    if (len2[i_min] <= 1e-12 * longest2) {
      const auto hh = h[i_min];
      const auto oo = mesh.opposite_halfedge_handle(hh);
      fixed = editor.collapse_edge(hh, editor.point(mesh.to_vertex_handle(hh))) ==
                  flow::MutationCheck::kOk ||
              editor.collapse_edge(oo, editor.point(mesh.to_vertex_handle(oo))) ==
                  flow::MutationCheck::kOk;
    } else {
      // A cap: one vertex on the longest edge. Flip that edge, or else merge the vertex into
      // one of the edge's ends (it removes the cap and keeps the ends where they are).
      fixed = editor.flip_edge(mesh.edge_handle(h[i_max])) == flow::MutationCheck::kOk;
      for (const auto hh : {h[(i_max + 2) % 3], mesh.opposite_halfedge_handle(h[(i_max + 1) % 3])}) {
        if (fixed) {
          break;
        }
        fixed = editor.collapse_edge(hh, editor.point(mesh.to_vertex_handle(hh))) ==
                flow::MutationCheck::kOk;
      }
    }
    if (!fixed) {
      ++left;
    }
  }
  return left;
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
  std::vector<VertexHandle> ever_moved;  // over all rounds (may repeat)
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
            ever_moved.push_back(v);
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
  if (params.remesh && !ever_moved.empty()) {
    // Each repair can make a neighbour repairable (a collapse that was refused next to another
    // flat face); a few rounds settle it.
    std::size_t left = 0;
    for (int attempt = 0; attempt < 4; ++attempt) {
      std::vector<VertexHandle> live;
      for (const VertexHandle v : ever_moved) {
        if (!mesh.status(v).deleted()) {
          live.push_back(v);
        }
      }
      const std::size_t now = repair_degenerate(editor, live);
      if (now == 0 || (attempt > 0 && now >= left)) {
        left = now;
        break;
      }
      left = now;
    }
    report.degenerate_left = left;
  }
  return report;
}

}  // namespace sb::modeling::scraping
