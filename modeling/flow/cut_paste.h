// Cutting, contour stitching and pasting of flow-edited meshes (seed 002 section 5.4: mesh
// cutting by implicit primitives, blending by contour stitching with the seam smoothed by
// mean-curvature flow, eq. 10, mesh pasting with snapping, and detail-preserving pasting).
// Every operation edits the target in place through the MeshEditor, as one change of its own
// (labelled "cut", "stitch", "paste"): undo() returns the exact previous mesh, and an operation
// that finds half-way that it cannot finish aborts its change (MeshEditor::abort_change), so a
// throw leaves the mesh as it was (with history recording off there is nothing to roll back).
//
// Cut (cut_with_primitive). The signed distance d of the primitive (implicit.h) is evaluated at
// the vertices (those in the primitive's bounding ball when the inside is removed, all when the
// outside is). Each edge whose endpoints have opposite signs is cut at its zero crossing, found
// by bisection on d along the edge to |d| <= tolerance_m: when the crossing lies within
// snap_fraction of the edge's length from an endpoint, that endpoint moves onto the crossing
// (no sliver faces), else the edge is split there. No face then has vertices on both sides;
// the faces with a vertex on the removed side (or, lying on the surface, whose centroid is on
// it) are deleted. The cut contour is thus on the implicit surface to within tolerance_m at
// every vertex (the edges between contour vertices are chords of the surface). A contour vertex
// left with two fans (the surface touching the primitive tangentially) keeps its largest fan;
// the others are removed, so the result stays a 2-manifold (those loop vertices are the only
// ones off the surface, and CutReport::max_contour_distance_m says by how much). Reported: the
// new boundary loops. Cost: proportional to the vertices evaluated plus the faces removed.
//
// Stitch (stitch_loops). Two open boundary loops (of one mesh or of two components of it) are
// joined by a band of triangles, as the seam of topology merging (merge.h): the loop with fewer
// vertices has its longest edge split (at the midpoint) until both have the same count, the
// second loop is walked against the first (the orientation the band's faces need), and the
// cyclic offset with the least sum of squared distances between corresponding vertices is
// chosen; each pair of corresponding edges becomes two triangles. The seam is then smoothed by
// mean-curvature flow (seed 002 eq. 10) restricted to the vertices within smooth_rings edges
// of the seam, integrated implicitly (backward Euler, Desbrun et al. 1999: cotangent weights
// clamped to >= 0, mixed areas, one sparse Cholesky solve per step) over smooth_time_s (<= 0:
// an eighth of the squared band width w, so that diffusion spreads a kink over w / 2) in
// smooth_steps steps. Implicit rather than flow.h's explicit steps because a cut leaves edges as
// short as snap_fraction of an edge, which would hold an explicit step to a tiny dt. Every
// vertex further from the seam is left bit-identical; boundary and frozen vertices do not move.
// Joining two components leaves one; joining two loops of one component adds a handle.
//
// Paste (paste_patch). A source patch (a disc: one component, one boundary loop) is pasted onto
// the target surface near which it was placed:
//   1. its boundary vertices are projected onto the target (closest point on the triangles of
//      the nearest target vertex's two-ring: exact where the target is sampled finer than its
//      curvature radius); the projected loop, seen along its mean normal, is a polygon;
//   2. the target is refined where the patch lands: edges longer than refine_factor times the
//      patch's mean boundary edge are split at their midpoints (the surface does not move), up
//      to max_refine_passes passes, so that each target triangle there holds about one patch
//      vertex (seed 002's quadrisection, by edge splits);
//   3. the covered region is cut out as in a cut, with the field "signed distance to the
//      polygon, measured in its plane" over the target vertices connected to the patch's
//      landing point within the ball around the polygon; it must leave exactly one new loop,
//      all of it on the cut (not running along a boundary the target already had);
//   4. snapping (seed 002 section 5.4.3): the hole's loop and the patch's boundary are brought
//      to the same count (shortest hole edges collapsed while the collapse checks allow, else
//      the patch's longest boundary edge split, and the hole's longest edge split when it has
//      fewer), aligned (orientation forced by the halfedges, cyclic offset by least squared
//      distance to the projected boundary), and the patch's boundary vertices are merged with
//      the hole's (which stay where the cut put them, on the target);
//   5. the patch's interior vertices and faces are added (its faces reversed when its normals
//      face away from the target's) and the join band smoothed as a stitched seam.
// Detail-preserving pasting (detail_preserving): the source is a smooth base plus details. The
// base is the harmonic surface spanned by the source's boundary (uniform-weight Laplace
// equation with the boundary fixed, solved exactly by a sparse Cholesky factorisation: planar
// for a planar boundary); each vertex's detail is its offset from the base, d = p - b. The base
// vertices are projected onto the target (b' = closest point, n' = the target's interpolated
// vertex normal there) and the details re-added in the target's frame: p' = b' + R d, R the
// least rotation taking the base normal at b to n', so the height along the normal is kept
// exactly (d . n_base = (R d) . n') and the tangential part turns with the surface. Without
// detail preservation the patch's interior stays where it was placed.
// The result is closed when the target was, with the genus of the target (a disc replaced by a
// disc).
//
// Input errors throw std::invalid_argument naming the value: a parameter out of range, a loop
// that is not a boundary loop, loops that share or neighbour vertices, a source that is not a
// disc, a projected boundary that does not bound one disc inside the target. A change already
// open on the editor is a std::logic_error (each operation is its own change).
//
// Threading: simulation thread (the editor's owner); boundary_loops is a pure function.
#pragma once

#include <cstddef>
#include <vector>

#include <Eigen/Core>

#include "modeling/flow/implicit.h"
#include "modeling/flow/mutation.h"

namespace sb::modeling::flow {

// Every boundary loop of the mesh, each in the order of its boundary halfedges (the free side
// of loop[i] -> loop[i + 1]).
std::vector<std::vector<VertexHandle>> boundary_loops(const TriMesh& mesh);

enum class CutKeep {
  kOutside,  // remove the part inside the primitive
  kInside,   // remove the part outside
};

struct CutParams {
  CutKeep keep = CutKeep::kOutside;
  // A crossing closer than this fraction of the edge's length to an endpoint moves the
  // endpoint instead of splitting the edge; in [0, 0.5).
  double snap_fraction = 0.1;
  // |d| at or below this counts as on the surface; the bisection stops there. > 0, m.
  double tolerance_m = 1e-9;
};

struct CutReport {
  std::size_t splits = 0;
  std::size_t snapped = 0;  // vertices moved onto the surface
  std::size_t removed_faces = 0;
  std::size_t unpinched = 0;                     // contour vertices whose extra fans were removed
  std::vector<std::vector<VertexHandle>> loops;  // the new boundary loops, halfedge order
  double max_contour_distance_m = 0.0;           // largest |d| over the loops' vertices
};

// Cuts the mesh with the primitive. Nothing is recorded when nothing is on the removed side
// (the report is then empty).
CutReport cut_with_primitive(MeshEditor& editor, const ImplicitPrimitive& primitive,
                             const CutParams& params = {});

struct StitchParams {
  int smooth_rings = 3;  // the flowing band: vertices within this many edges of the seam; >= 1
  int smooth_steps = 4;  // implicit mean-curvature steps; >= 0 (0: no smoothing)
  double smooth_time_s = 0.0;  // flow time, s; <= 0: an eighth of the squared band width
};

struct StitchReport {
  std::size_t splits = 0;  // loop edges split to equalise the counts
  std::size_t added_faces = 0;
  std::size_t loop_vertices = 0;   // per loop, after equalisation
  std::vector<VertexHandle> seam;  // both loops' vertices
  std::size_t band_vertices = 0;   // vertices in the smoothed band
  double flow_time_s = 0.0;
};

// Joins loops a and b (each a boundary loop, given in either direction from any vertex).
StitchReport stitch_loops(MeshEditor& editor, std::vector<VertexHandle> a,
                          std::vector<VertexHandle> b, const StitchParams& params = {});

struct PasteParams {
  bool detail_preserving = true;
  // Target edges in the landing region longer than this times the patch's mean boundary edge
  // are split; > 0.
  double refine_factor = 1.0;
  int max_refine_passes = 6;          // >= 0
  CutParams cut;                      // keep is ignored (the covered region is removed)
  StitchParams smooth = {2, 4, 0.0};  // the join band's smoothing
};

struct PasteReport {
  std::size_t refine_splits = 0;
  std::size_t removed_faces = 0;
  std::size_t hole_collapses = 0, hole_splits = 0, patch_splits = 0;  // snapping
  std::size_t loop_vertices = 0;  // the join, after equalisation
  // What each source vertex (in the order of the source without deleted elements) became: a
  // new vertex, or for a boundary vertex the hole's vertex it was merged with.
  std::vector<VertexHandle> patch_vertices;
  std::vector<VertexHandle> seam;  // the join loop
  std::size_t band_vertices = 0;
  double max_boundary_projection_m = 0.0;  // largest distance from a source boundary vertex
                                           // to its projection onto the target
};

// Pastes source onto the editor's mesh. source must be a disc (one face-connected component,
// one boundary loop, Euler characteristic 1) placed near the target.
PasteReport paste_patch(MeshEditor& target, const TriMesh& source, const PasteParams& params = {});

// Throws std::invalid_argument naming the field.
void validate(const CutParams& params);
void validate(const StitchParams& params);
void validate(const PasteParams& params);

}  // namespace sb::modeling::flow
