// Topology and geometry figures of a triangle mesh: what `sculptbench mesh-info` reports.
//
// Threading: pure function of a mesh, any thread.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstddef>
#include <optional>

#include "modeling/mesh/mesh.h"

namespace sb::modeling {

struct MeshInfo {
  std::size_t vertices = 0;
  std::size_t faces = 0;
  std::size_t edges = 0;
  std::size_t boundary_loops = 0;
  std::size_t components = 0;       // face-connected components (isolated vertices not counted)
  std::size_t isolated_vertices = 0;
  std::size_t degenerate_faces = 0;  // zero area, within a relative tolerance
  std::size_t nonmanifold_vertices = 0;
  // Edges whose two faces turn back on each other (their normals more than 120 degrees apart):
  // a triangle folded over its neighbour, drawn as a spike or a notch. Degenerate faces skipped.
  std::size_t folded_edges = 0;
  bool closed = false;    // no boundary edges (and at least one face)
  bool manifold = false;  // every vertex a single fan; no faces were dropped on load
  long euler_characteristic = 0;  // V - E + F
  // Sum over components of (2 - chi_c) / 2; only when closed and orientable.
  std::optional<long> genus;
  double area = 0.0;
  // Enclosed volume (divergence theorem, absolute value); only when closed.
  std::optional<double> volume;
  bool outward_oriented = true;  // signed volume >= 0 (meaningful when closed)
  Eigen::Vector3d bbox_min = Eigen::Vector3d::Zero();
  Eigen::Vector3d bbox_max = Eigen::Vector3d::Zero();
  double edge_length_min = 0.0;
  double edge_length_mean = 0.0;
  double edge_length_max = 0.0;
};

// load_repairs: what the loader had to change to fit the file into a halfedge mesh (faces it
// dropped, vertices it split at non-manifold edges; MeshLoadReport::repairs()). Any repair
// means the file's mesh is not manifold, even though the loaded structure is valid.
MeshInfo compute_mesh_info(const TriMesh& mesh, std::size_t load_repairs = 0);

// The mean length of the mesh's edges (0 without edges).
double mean_edge_length(const TriMesh& mesh);

}  // namespace sb::modeling
