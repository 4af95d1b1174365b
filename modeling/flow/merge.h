// Topology merging of two colliding parts of a flow-edited surface (seed 004 "Topology
// Modification", Fig. 7; seed 002 section 3, Fig. 3: merging-vertices clustering and contour
// stitching), and the lazy-merging flow driver that detects, freezes and merges.
//
// A merge, given the colliding pairs of collision.h:
//   1. centre pair: the pair whose normals are most opposite (smallest n_a . n_b); it must be
//      within 30 degrees of facing (centre_max_normal_dot), else no merge happens now;
//   2. the two facing patches: around each centre, the connected cluster of frozen (colliding)
//      vertices (seed 002), or, where that cluster's border is not one simple loop or the two
//      patches touch, the two-ring and then the one-ring disc (seed 004); every face touching
//      the patch is removed, which leaves one boundary loop on each side;
//   3. correspondence: the loop with fewer vertices has its longest edge split until both have
//      the same count; the second loop is walked in reverse (its boundary runs the other way
//      round the common axis when the sheets face each other) and the cyclic offset with the
//      least sum of squared distances between the loops' centred vertices is chosen;
//   4. reconnection: each pair of corresponding edges becomes a quadrilateral split into two
//      triangles, a tube whose orientation follows from the loops' halfedges, so the result is
//      consistently oriented whatever the geometry;
//   5. relaxation: umbrella smoothing of the seam (both loops), then (given remeshing bounds)
//      local remeshing of the seam.
// Every change goes through the MeshEditor (delete_face, split_edge, add_face, move_vertex),
// so a merge is undone exactly like any other change. Merging two parts of one component adds
// a handle (genus + 1: a drilled hole, a closed handle); merging two components joins them.
// The patches never include a mesh boundary vertex, so open meshes keep their boundary loops.
//
// Threading: simulation thread (the editor's owner).
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "modeling/flow/collision.h"
#include "modeling/flow/flow.h"
#include "modeling/flow/implicit.h"
#include "modeling/flow/mutation.h"

namespace sb::modeling::flow {

struct MergeParams {
  double centre_max_normal_dot = -0.8660254037844386;  // -cos 30 deg (seed 004)
  std::size_t max_patch_vertices = 4096;  // a larger frozen cluster falls back to a disc
  int relax_iterations = 3;
  double relax_weight = 0.5;  // umbrella step of the seam vertices, in [0, 1]
  std::size_t max_pairs_tried = 16;  // centre pairs tried, most opposite first
  // Lazy merging waits for rest; a front that only creeps (a vertex settling against a curved
  // primitive wall at about the rest speed) would keep it waiting, so the driver also merges
  // once the colliding set has not grown for this many flow steps.
  int settle_steps = 50;
};

enum class MergeStatus {
  kMerged,
  kNoPairs,        // nothing pending
  kNotFacing,      // the best pair's normals are further than 30 deg from opposite
  kNoValidPatches, // no tried pair gave two disjoint patches with simple interior loops
};
const char* to_string(MergeStatus s);

struct MergeReport {
  MergeStatus status = MergeStatus::kNoPairs;
  VertexHandle centre_a, centre_b;
  std::size_t removed_faces = 0, added_faces = 0, splits = 0;
  std::size_t loop_vertices = 0;  // per loop, after equalisation
  std::vector<VertexHandle> seam;  // both loops' vertices
};

// Merges at the best of `pairs` (live vertices). Requires an open change. Unfreezes the seam.
// remesh: when given, the seam is remeshed to its bounds afterwards. Throws std::logic_error if
// the mesh's connectivity refuses a face that the checks admitted (a bug, not an input error).
MergeReport merge_collision(MeshEditor& editor, const std::vector<CollisionPair>& pairs,
                            const MergeParams& params = {}, const RemeshParams* remesh = nullptr);

struct MergingRunReport {
  FlowRunReport flow;
  std::size_t collisions = 0;  // pairs found and frozen
  std::size_t merges = 0;
  MergeStatus last_merge = MergeStatus::kNoPairs;
  double detect_ms = 0.0;  // thread CPU time of collision detection
};

// Lazy merging (seed 002): flow steps as run_flow, each followed by collision detection over the
// active region, freezing colliding vertices; when the region comes to rest with pairs pending
// (or the pairs have stopped growing for merge.settle_steps steps), merges (at most max_merges
// times), releases the frozen vertices, calls reactivate (to mark
// the operation's region active again, e.g. the vertices inside a primitive) and goes on.
// Requires an open change.
MergingRunReport run_flow_merging(MeshEditor& editor, const VelocityFn& velocity,
                                  const FlowParams& flow, const CollisionParams& collision,
                                  const MergeParams& merge, int max_steps, int max_merges,
                                  const std::function<void(MeshEditor&)>& reactivate = {});

// apply_primitive (implicit.h) with lazy merging: a drill right through meets itself and
// leaves a hole; a blend whose fronts meet closes a handle or joins parts.
MergingRunReport apply_primitive_merging(MeshEditor& editor, const ImplicitPrimitive& primitive,
                                         PrimitiveOp op, const ShapeFlowParams& params,
                                         const FlowParams& flow,
                                         const CollisionParams& collision = {},
                                         const MergeParams& merge = {}, int max_steps = 5000,
                                         int max_merges = 4);

}  // namespace sb::modeling::flow
