#include "modeling/flow/curvature.h"

#include <cmath>
#include <numbers>

namespace sb::modeling::flow {

namespace {

using V3 = Eigen::Vector3d;

// cot of the angle between u and v; clamped so that a degenerate triangle cannot blow up a sum.
double cot(const V3& u, const V3& v) {
  const double s = u.cross(v).norm();
  const double c = u.dot(v);
  constexpr double kMaxCot = 1e5;
  if (s <= std::abs(c) / kMaxCot) {
    return c >= 0.0 ? kMaxCot : -kMaxCot;
  }
  return c / s;
}

double angle(const V3& u, const V3& v) { return std::atan2(u.cross(v).norm(), u.dot(v)); }

}  // namespace

Eigen::Vector3d face_normal(const TriMesh& mesh, TriMesh::FaceHandle f) {
  auto h = mesh.halfedge_handle(f);
  const V3 a = to_eigen(mesh.point(mesh.from_vertex_handle(h)));
  const V3 b = to_eigen(mesh.point(mesh.to_vertex_handle(h)));
  const V3 c = to_eigen(mesh.point(mesh.to_vertex_handle(mesh.next_halfedge_handle(h))));
  const V3 n = (b - a).cross(c - a);
  const double l = n.norm();
  return l > 0.0 ? V3(n / l) : V3::Zero();
}

double face_area(const TriMesh& mesh, TriMesh::FaceHandle f) {
  auto h = mesh.halfedge_handle(f);
  const V3 a = to_eigen(mesh.point(mesh.from_vertex_handle(h)));
  const V3 b = to_eigen(mesh.point(mesh.to_vertex_handle(h)));
  const V3 c = to_eigen(mesh.point(mesh.to_vertex_handle(mesh.next_halfedge_handle(h))));
  return 0.5 * (b - a).cross(c - a).norm();
}

Eigen::Vector3d vertex_normal(const TriMesh& mesh, TriMesh::VertexHandle v) {
  // The outgoing halfedges walked by hand in voh_range's order (the same sum, bit for bit):
  // collision detection asks for the normal of every vertex near the moving region each step,
  // where the circulator objects cost more than the six cross products.
  const OpenMesh::Vec3d* pts = mesh.points();
  const V3 p = to_eigen(pts[v.idx()]);
  V3 n = V3::Zero();
  const TriMesh::HalfedgeHandle h0 = mesh.halfedge_handle(v);
  if (h0.is_valid()) {
    TriMesh::HalfedgeHandle h = h0;
    int guard = 0;
    do {
      if (!mesh.is_boundary(h)) {
        const V3 a = to_eigen(pts[mesh.to_vertex_handle(h).idx()]);
        const V3 b = to_eigen(pts[mesh.to_vertex_handle(mesh.next_halfedge_handle(h)).idx()]);
        n += (a - p).cross(b - p);
      }
      h = mesh.next_halfedge_handle(mesh.opposite_halfedge_handle(h));
    } while (h != h0 && ++guard < 1024);
  }
  const double l = n.norm();
  return l > 0.0 ? V3(n / l) : V3::Zero();
}

double mixed_area(const TriMesh& mesh, TriMesh::VertexHandle v) {
  const V3 p = to_eigen(mesh.point(v));
  double area = 0.0;
  for (auto h : mesh.voh_range(v)) {
    if (mesh.is_boundary(h)) {
      continue;
    }
    const V3 q = to_eigen(mesh.point(mesh.to_vertex_handle(h)));
    const V3 r = to_eigen(mesh.point(mesh.to_vertex_handle(mesh.next_halfedge_handle(h))));
    const double t_area = 0.5 * (q - p).cross(r - p).norm();
    const bool obtuse_p = (q - p).dot(r - p) < 0.0;
    const bool obtuse_q = (p - q).dot(r - q) < 0.0;
    const bool obtuse_r = (p - r).dot(q - r) < 0.0;
    if (!obtuse_p && !obtuse_q && !obtuse_r) {
      // Voronoi region: (|pr|^2 cot q + |pq|^2 cot r) / 8.
      area += ((r - p).squaredNorm() * cot(p - q, r - q) +
               (q - p).squaredNorm() * cot(p - r, q - r)) /
              8.0;
    } else if (obtuse_p) {
      area += t_area / 2.0;
    } else {
      area += t_area / 4.0;
    }
  }
  return area;
}

Eigen::Vector3d laplace_beltrami(const TriMesh& mesh, TriMesh::VertexHandle v) {
  const V3 p = to_eigen(mesh.point(v));
  V3 sum = V3::Zero();
  for (auto h : mesh.voh_range(v)) {
    const V3 q = to_eigen(mesh.point(mesh.to_vertex_handle(h)));
    double w = 0.0;
    if (!mesh.is_boundary(h)) {  // the face left of p->q: opposite corner r
      const V3 r = to_eigen(mesh.point(mesh.to_vertex_handle(mesh.next_halfedge_handle(h))));
      w += cot(p - r, q - r);
    }
    const auto o = mesh.opposite_halfedge_handle(h);
    if (!mesh.is_boundary(o)) {  // the face right of p->q
      const V3 s = to_eigen(mesh.point(mesh.to_vertex_handle(mesh.next_halfedge_handle(o))));
      w += cot(p - s, q - s);
    }
    sum += w * (q - p);
  }
  const double a = mixed_area(mesh, v);
  return a > 0.0 ? V3(sum / (2.0 * a)) : V3::Zero();
}

double mean_curvature(const TriMesh& mesh, TriMesh::VertexHandle v) {
  return -0.5 * laplace_beltrami(mesh, v).dot(vertex_normal(mesh, v));
}

double gaussian_curvature(const TriMesh& mesh, TriMesh::VertexHandle v) {
  const V3 p = to_eigen(mesh.point(v));
  double sum = 0.0;
  for (auto h : mesh.voh_range(v)) {
    if (mesh.is_boundary(h)) {
      continue;
    }
    const V3 q = to_eigen(mesh.point(mesh.to_vertex_handle(h)));
    const V3 r = to_eigen(mesh.point(mesh.to_vertex_handle(mesh.next_halfedge_handle(h))));
    sum += angle(q - p, r - p);
  }
  const double full = mesh.is_boundary(v) ? std::numbers::pi : 2.0 * std::numbers::pi;
  const double a = mixed_area(mesh, v);
  return a > 0.0 ? (full - sum) / a : 0.0;
}

}  // namespace sb::modeling::flow
