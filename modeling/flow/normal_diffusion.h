// Normal diffusion: recovers sharp edges that a blend or a drill rounded off (seed 002, section
// 5.1, after Ohtake, Belyaev and Bogaevski's normal-diffusion smoothing).
//
// Two stages, both local to a region (the vertices given and the faces around them):
//   1. the face planes are diffused anisotropically: each face's normal becomes the normalised,
//      area-weighted mean of its own and its edge neighbours' normals, each weighted by
//      exp(-|n_f - n_g|^2 / sigma^2), and its plane offset the same weighted mean of theirs, so
//      that planes on either side of a crease do not mix while the faces of a rounded strip are
//      drawn to one side or the other and take that side's plane: the field of planes becomes
//      piecewise constant with a crease;
//   2. each vertex moves to the point that best fits its faces' planes (area-weighted least
//      squares, with a small pull toward where it was for the directions the planes leave free):
//      on a flat region nothing moves, on a bevel the vertices go back onto the two planes and
//      their crease, at a corner onto the three planes' point. A move that would turn a face over
//      (or nearly collapse it) is not made. (Ohtake et al. fit the vertices by
//      gradient steps toward the planes of the diffused normals; solving each vertex's 3x3 system
//      converges in a few passes instead of hundreds, and diffusing the offsets with the normals
//      puts the crease where the flat sides say, not inside the rounded strip.)
// Faces outside the region keep their normals and act as fixed boundary data; vertices outside the
// region never move. Boundary vertices of an open mesh are kept unless move_boundary.
//
// All moves go through the MeshEditor (an open change is required), so undo is exact.
//
// Threading: the simulation thread (it edits the mesh).
#pragma once

#include <vector>

#include "modeling/flow/mutation.h"

namespace sb::modeling::flow {

struct NormalDiffusionParams {
  int normal_iterations = 50;  // stage 1 passes
  int vertex_iterations = 3;   // stage 2 passes
  double sigma = 0.35;         // normal-difference scale of the weights (|n_f - n_g|, 0..2)
  double step = 1.0;           // fraction of the stage 2 correction applied per pass, (0, 1]
  bool move_boundary = false;
};

struct NormalDiffusionReport {
  std::size_t faces = 0;     // faces whose normals were diffused
  std::size_t vertices = 0;  // vertices allowed to move
  double max_move_m = 0.0;   // largest total displacement of a vertex
};

// Diffuses normals and refits the vertices of `region` (vertex handles of the editor's mesh; an
// empty region means the editor's active vertices). Throws std::invalid_argument for parameters
// out of range, std::logic_error without an open change.
NormalDiffusionReport diffuse_normals(MeshEditor& editor, const std::vector<VertexHandle>& region,
                                      const NormalDiffusionParams& params = {});

}  // namespace sb::modeling::flow
