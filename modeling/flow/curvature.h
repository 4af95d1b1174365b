// Discrete differential geometry of a triangle mesh at a vertex: normals, the mixed Voronoi area,
// the cotangent Laplace-Beltrami operator applied to the position (the mean-curvature vector),
// mean and Gaussian curvature. Computed on demand from the current geometry (no caches), so that
// they are always consistent with whatever the mutation layer did last.
//
// Relation to seed 004. The flow paper takes the mean-curvature vector from Desbrun et al.'s
// estimator (the formula after its eq. 4; the OCR of the seed has lost it, and the issue cites it
// as "eq. 9"): H n = 1/(4A) sum_j (cot a_j + cot b_j)(p - q_j) with A an area around p. Read with
// A the area of the whole one-ring, that form is not consistently area-normalised: the one-ring
// area is about three times the area a vertex owns, so the estimate comes out about 3x too small
// and varies with the triangulation. We use Meyer, Desbrun, Schroeder and Barr (2003):
//   laplace_beltrami(p) = 1/(2 A_mixed) sum_j (cot a_j + cot b_j)(q_j - p) = -2 H n,
// where A_mixed is the mixed Voronoi area (Voronoi area for non-obtuse triangles, half or a
// quarter of the triangle's area for obtuse ones), so that the pieces tile the surface. On a
// sphere of radius r with outward normals it converges to -(2/r) n: mean-curvature flow
// S_t = laplace_beltrami shrinks the sphere as r(t) = sqrt(r0^2 - 4 t).
//
// Boundary vertices: the sums run over the faces present (a one-sided estimate); Gaussian
// curvature there uses the boundary defect pi - sum(angles) (geodesic curvature).
//
// Threading: pure functions of a mesh, any thread that may read it.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "modeling/mesh/mesh.h"

namespace sb::modeling::flow {

// Unit normal of a face from its points (right-hand rule); zero for a degenerate face.
Eigen::Vector3d face_normal(const TriMesh& mesh, TriMesh::FaceHandle f);
double face_area(const TriMesh& mesh, TriMesh::FaceHandle f);

// Area-weighted unit vertex normal (sum of the incident faces' cross products); zero for an
// isolated vertex or an all-degenerate fan.
Eigen::Vector3d vertex_normal(const TriMesh& mesh, TriMesh::VertexHandle v);

// Mixed Voronoi area of a vertex (Meyer et al. 2003, fig. 4), m^2. Sums to the mesh's area.
double mixed_area(const TriMesh& mesh, TriMesh::VertexHandle v);

// The cotangent Laplace-Beltrami operator applied to the position: -2 H n, in 1/m.
Eigen::Vector3d laplace_beltrami(const TriMesh& mesh, TriMesh::VertexHandle v);

// Signed mean curvature H = (k1 + k2) / 2 in 1/m, positive where the surface bends away from its
// normal (1/r on a sphere with outward normals).
double mean_curvature(const TriMesh& mesh, TriMesh::VertexHandle v);

// Gaussian curvature K = k1 k2 (angle defect / mixed area) in 1/m^2; for display.
double gaussian_curvature(const TriMesh& mesh, TriMesh::VertexHandle v);

}  // namespace sb::modeling::flow
