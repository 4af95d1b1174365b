// The haptic side's view of the clay near the blade: a height patch, a 2-D grid of the material's
// extent along one "up" direction, built from the mesh at geometry time (simulation thread) and
// then read, immutable, by the haptic loop, which computes the blade's cross-section against it
// (cutting_force.h) at a cost independent of the mesh's size.
//
// The patch frame P (T_world_patch) is normally the blade frame at build time: x along the edge,
// z across the blade, y up (rake.h). Cell (i, k) covers x in [x0 + i c, x0 + (i+1) c] and z in
// [z0 + k c, z0 + (k+1) c] and stores the material's interval along y in that column:
//   top     the highest crossing of a face whose normal points up (+y): material lies below it;
//   bottom  the lowest crossing of a face whose normal points down: material lies above it;
//           when no down-facing face crosses the column inside the patch, the material goes on
//           below the patch (bottom = -infinity).
// A column without an up-facing crossing holds no material. This is exact for a model that each
// column crosses at most once on the way in and once on the way out (a slab, a clay buck seen from
// the blade's handle side); material under an overhang is merged into one interval. Faces nearly
// parallel to y (|n.y| < 1e-6 of their area) are skipped: they cover no cell centre robustly.
//
// Cost: building rasterises each face near the patch into the cells its projection covers
// (sampling at cell centres): O(faces in the patch + cells). The editor variant finds those faces
// through the editor's vertex grid (cost independent of mesh size); the brute-force variant scans
// every face (the benchmark's baseline and a cross-check in tests).
//
// Threading: build_* on the simulation thread (they read the live mesh). A built HeightPatch is
// immutable data; sample() is const, noexcept and allocation-free, for any thread.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <limits>
#include <vector>

#include "modeling/flow/mutation.h"
#include "modeling/mesh/mesh.h"

namespace sb::modeling::scraping {

struct PatchExtent {
  double x_min_m = -0.05, x_max_m = 0.05;  // along the edge
  double z_min_m = -0.05, z_max_m = 0.05;  // across the blade
  double y_min_m = -0.05, y_max_m = 0.05;  // faces outside this band are ignored
  double cell_m = 0.001;
};

// Throws std::invalid_argument naming the field: cell > 0, max > min on every axis, at most
// 4096 x 4096 cells.
void validate(const PatchExtent& extent);

struct ColumnSample {
  bool material = false;  // false: no material in this column (or outside the patch)
  bool inside = false;    // the point lies inside the patch's x/z extent
  double top_m = 0.0;     // patch y
  double bottom_m = -std::numeric_limits<double>::infinity();
};

struct HeightPatch {
  Eigen::Isometry3d T_world_patch = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d T_patch_world = Eigen::Isometry3d::Identity();
  PatchExtent extent;
  int nx = 0, nz = 0;
  // nx * nz, row-major in x (index i + nx * k); NaN where no face of that kind crosses.
  std::vector<float> top_m, bottom_m;
  std::uint64_t version = 0;  // the model's edit count when built (for the caller's hand-off)
  std::size_t faces_rasterised = 0;

  // The material in the column under p_patch (x, z in patch coordinates): bilinear between the
  // four nearest cell centres when all four hold material, else the nearest cell's value.
  ColumnSample sample(double x_m, double z_m) const noexcept;
};

// Editor variant: finds the faces through the editor's spatial index (vertices within a ball
// around the patch enlarged by margin_m, which must be at least the longest edge near the patch,
// and their faces).
HeightPatch build_height_patch(const flow::MeshEditor& editor,
                               const Eigen::Isometry3d& T_world_patch, const PatchExtent& extent,
                               double margin_m);

// Baseline: every live face of the mesh.
HeightPatch build_height_patch_brute_force(const TriMesh& mesh,
                                           const Eigen::Isometry3d& T_world_patch,
                                           const PatchExtent& extent);

}  // namespace sb::modeling::scraping
