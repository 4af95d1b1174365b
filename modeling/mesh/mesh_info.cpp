#include "modeling/mesh/mesh_info.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <vector>

namespace sb::modeling {
namespace {

// Union-find over vertex indices.
class DisjointSets {
 public:
  explicit DisjointSets(std::size_t n) : parent_(n) { std::iota(parent_.begin(), parent_.end(), 0); }
  std::size_t find(std::size_t x) {
    while (parent_[x] != x) {
      parent_[x] = parent_[parent_[x]];
      x = parent_[x];
    }
    return x;
  }
  void join(std::size_t a, std::size_t b) { parent_[find(a)] = find(b); }

 private:
  std::vector<std::size_t> parent_;
};

}  // namespace

MeshInfo compute_mesh_info(const TriMesh& mesh, std::size_t load_repairs) {
  MeshInfo info;
  info.vertices = mesh.n_vertices();
  info.faces = mesh.n_faces();
  info.edges = mesh.n_edges();
  info.euler_characteristic = static_cast<long>(info.vertices) - static_cast<long>(info.edges) +
                              static_cast<long>(info.faces);

  // Bounding box.
  if (info.vertices > 0) {
    info.bbox_min = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
    info.bbox_max = -info.bbox_min;
    for (const auto v : mesh.vertices()) {
      const Eigen::Vector3d p = to_eigen(mesh.point(v));
      info.bbox_min = info.bbox_min.cwiseMin(p);
      info.bbox_max = info.bbox_max.cwiseMax(p);
    }
  }

  // Edge lengths.
  if (info.edges > 0) {
    double sum = 0.0;
    info.edge_length_min = std::numeric_limits<double>::infinity();
    for (const auto e : mesh.edges()) {
      const double len = mesh.calc_edge_length(e);
      sum += len;
      info.edge_length_min = std::min(info.edge_length_min, len);
      info.edge_length_max = std::max(info.edge_length_max, len);
    }
    info.edge_length_mean = sum / static_cast<double>(info.edges);
  }

  // Area, signed volume, degenerate faces.
  const double diag = (info.bbox_max - info.bbox_min).norm();
  const double degenerate_area = 1e-14 * diag * diag;
  double signed_volume = 0.0;
  for (const auto f : mesh.faces()) {
    auto it = mesh.cfv_iter(f);
    const Eigen::Vector3d a = to_eigen(mesh.point(*it));
    const Eigen::Vector3d b = to_eigen(mesh.point(*++it));
    const Eigen::Vector3d c = to_eigen(mesh.point(*++it));
    const double area = 0.5 * (b - a).cross(c - a).norm();
    info.area += area;
    if (area <= degenerate_area) {
      ++info.degenerate_faces;
    }
    signed_volume += a.dot(b.cross(c)) / 6.0;
  }

  // Folded edges: the unit normals of the two faces more than 120 degrees apart.
  std::vector<Eigen::Vector3d> unit_normal(mesh.n_faces(), Eigen::Vector3d::Zero());
  for (const auto f : mesh.faces()) {
    auto it = mesh.cfv_iter(f);
    const Eigen::Vector3d a = to_eigen(mesh.point(*it));
    const Eigen::Vector3d b = to_eigen(mesh.point(*++it));
    const Eigen::Vector3d c = to_eigen(mesh.point(*++it));
    const Eigen::Vector3d n = (b - a).cross(c - a);
    if (0.5 * n.norm() > degenerate_area) {
      unit_normal[static_cast<std::size_t>(f.idx())] = n.normalized();
    }
  }
  for (const auto e : mesh.edges()) {
    if (mesh.is_boundary(e)) {
      continue;
    }
    const auto f0 = mesh.face_handle(mesh.halfedge_handle(e, 0));
    const auto f1 = mesh.face_handle(mesh.halfedge_handle(e, 1));
    const Eigen::Vector3d& n0 = unit_normal[static_cast<std::size_t>(f0.idx())];
    const Eigen::Vector3d& n1 = unit_normal[static_cast<std::size_t>(f1.idx())];
    if (!n0.isZero() && !n1.isZero() && n0.dot(n1) < -0.5) {
      ++info.folded_edges;
    }
  }

  // Boundary loops: walk each unvisited boundary halfedge around its hole.
  std::vector<char> visited(mesh.n_halfedges(), 0);
  std::size_t boundary_halfedges = 0;
  for (const auto h : mesh.halfedges()) {
    if (!mesh.is_boundary(h)) {
      continue;
    }
    ++boundary_halfedges;
    if (visited[static_cast<std::size_t>(h.idx())]) {
      continue;
    }
    ++info.boundary_loops;
    auto cur = h;
    // A non-manifold vertex can make the walk revisit; the visited flags bound it.
    while (!visited[static_cast<std::size_t>(cur.idx())]) {
      visited[static_cast<std::size_t>(cur.idx())] = 1;
      cur = mesh.next_halfedge_handle(cur);
    }
  }

  // Components over faces, and manifold vertices.
  DisjointSets sets(info.vertices);
  for (const auto f : mesh.faces()) {
    auto it = mesh.cfv_iter(f);
    const auto first = static_cast<std::size_t>(it->idx());
    for (++it; it.is_valid(); ++it) {
      sets.join(first, static_cast<std::size_t>(it->idx()));
    }
  }
  std::vector<char> root_seen(info.vertices, 0);
  for (const auto v : mesh.vertices()) {
    if (mesh.is_isolated(v)) {
      ++info.isolated_vertices;
      continue;
    }
    if (!mesh.is_manifold(v)) {
      ++info.nonmanifold_vertices;
    }
    const std::size_t r = sets.find(static_cast<std::size_t>(v.idx()));
    if (!root_seen[r]) {
      root_seen[r] = 1;
      ++info.components;
    }
  }

  info.closed = info.faces > 0 && boundary_halfedges == 0;
  info.manifold = info.nonmanifold_vertices == 0 && load_repairs == 0;
  info.outward_oriented = signed_volume >= 0.0;
  if (info.closed) {
    info.volume = std::abs(signed_volume);
  }
  // A halfedge mesh is consistently oriented by construction; a non-orientable input shows up as
  // load repairs, which clear `manifold`.
  if (info.closed && info.manifold) {
    // Per-component Euler characteristic: sum (2 - chi_c) / 2 = (2 * C - chi) / 2, isolated
    // vertices excluded from chi.
    const long chi = info.euler_characteristic - static_cast<long>(info.isolated_vertices);
    const long twice_genus = 2 * static_cast<long>(info.components) - chi;
    if (twice_genus >= 0 && twice_genus % 2 == 0) {
      info.genus = twice_genus / 2;
    }
  }
  return info;
}

double mean_edge_length(const TriMesh& mesh) {
  double sum = 0.0;
  for (const auto e : mesh.edges()) {
    sum += mesh.calc_edge_length(e);
  }
  return mesh.n_edges() > 0 ? sum / static_cast<double>(mesh.n_edges()) : 0.0;
}

}  // namespace sb::modeling
