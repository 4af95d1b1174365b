// Meshes built in code: the shapes the demo starts from and the fixtures the tests measure.
// Every function returns a closed (or, where named, open) consistently oriented 2-manifold with
// outward normals computed.
//
// Threading: pure functions, any thread.
#pragma once

#include "modeling/mesh/mesh.h"

namespace sb::modeling {

// Icosahedron subdivided `subdivisions` times (each level splits every triangle into four) and
// projected onto the sphere. 20 * 4^s faces.
TriMesh make_icosphere(double radius, int subdivisions,
                       const Eigen::Vector3d& centre = Eigen::Vector3d::Zero());

// Torus around the y axis: major radius R (centre to tube centre), minor radius r.
TriMesh make_torus(double major_radius, double minor_radius, int major_segments,
                   int minor_segments);

// Axis-aligned box with corners min and max, each face split into n x n quads (two triangles).
TriMesh make_box(const Eigen::Vector3d& min, const Eigen::Vector3d& max, int n = 1);

// Open cylinder (no caps) around the y axis from y = 0 to y = height: two boundary loops.
TriMesh make_open_cylinder(double radius, double height, int segments, int rings);

// Flat open grid in the xz plane at height y, nx by nz quads over [x0, x1] x [z0, z1].
TriMesh make_grid(double x0, double x1, double z0, double z1, int nx, int nz, double y = 0.0);

// Appends b's vertices and faces to a (no merging): used for multi-component fixtures.
void append_mesh(TriMesh& a, const TriMesh& b);

}  // namespace sb::modeling
