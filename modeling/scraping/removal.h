// Material removal by the rake (seed 000, section 4.4, Fig. 5): between two successive blade
// poses the blade plate sweeps a volume; every mesh vertex inside it is moved onto the swept
// edge (the blade's trailing surface, the new floor), and the region is remeshed locally (split
// long edges, collapse short ones, flip toward valence 6, tangential relaxation). Every change
// goes through the mutation layer (modeling/flow/mutation.h) and reuses surface flow's local
// remeshing (flow.h remesh_active), so a pass is undoable like any other edit and the mesh stays
// a 2-manifold: moving vertices never changes connectivity, and the layer refuses every split,
// collapse or flip that would break the link condition.
//
// The sweep. The motion T_a -> T_b is cut into sub-steps short enough that no edge point moves
// more than max_substep_m. In a sub-step, seen from the blade's middle pose, the edge point at u
// moves by d(u) (from the two end poses); a point q is in the swept volume when
//   q = edge(u) + s d(u) + t y,   s in [-1/2, 1/2], |u| <= width/2, t in (0, height],
// (a point on a plate, s = +-1/2, to 1e-9 m: the plate two sub-steps, or two passes of a stroke,
// share is in both, never by rounding in neither, which left a fin of uncut clay there)
// and it is moved to edge(u) + s d(u) (t = 0), along the blade's y axis, onto the floor; or,
// where it is nearer the side of the sweep (|u| = width/2, the wall a blade's end cuts where it
// runs below the surface) than the floor, onto that side, as far down as it was in from it (along
// the bisector of the corner the side makes with the floor: points of one height spread over the
// wall instead of meeting on its top line) and no lower than the floor there; only where that
// side holds clay (a vertex of the surface near the landing point on its plane or beyond it):
// where the blade's end runs past the model's own side, the side of the sweep stands in the air. A
// sub-step whose motion lies in the blade plane (no component along the blade normal) sweeps no
// volume. The pass alternates "project, remesh" (refine_iterations times) so that the split pass's
// new vertices on the walls of the groove are projected too, and ends with a projection: after a
// pass no vertex lies inside the swept volume, and a straight pass over a flat surface leaves every
// vertex of the groove's floor exactly at the edge's height. Faces the last projection flattens
// to zero area (two vertices projected onto one point) are then collapsed or flipped away.
//
// After the pass, faces its projections flattened to zero area are collapsed or flipped away,
// and so are faces around the cut turned over (facing down the blade's up axis: a plate's wall
// that the next pass of a stroke flattens could leave triangles folded back on the floor).
//
// Landings in the clay: a vertex goes down the blade's up axis, and the hands hold the blade at
// its rake angle, its plate leaning back from the edge: a point lands ahead of where it was by
// its depth x tan(lean) (behind, leaning forward). Where the pass leaves the model through its
// end face (or enters it, leaning forward), that landing would stand beyond the face. So each
// landing is tested first: from its foot (the landing less that move along the motion), just
// past the surface it lands on, along the motion toward the landing, where the line meets a face
// that faces along the motion (the clay ends there) before the landing or within a few soft
// margins past it, the landing comes back to that face less a soft margin that shrinks the
// farther out it was and grows with its height (landings keep their order and stay apart). The
// round finds all its landings on the surface as the round found it, then makes them.
//
// Known limit (the clay can grow): where a rolled blade's end runs past the model's side, points
// near the model's corner land on the side of the sweep in the air (side_in_clay sees the
// model's wall below that side's plane). See docs/scraping.md for the figures and what was tried.
//
// Known limit: where a pass enters or leaves the model through a wall parallel to the blade's up
// axis (the side of a slab), the wall's strip above the floor is flattened onto the floor's edge
// line; its vertices coincide and the layer refuses to collapse faces among coincident vertices,
// so zero-area faces stay there (counted in RemovalReport::degenerate_left where the repair was
// tried). The mesh stays a closed 2-manifold; only those faces are flat.
//
// Ridges. Where the new floor meets the surface the pass cut into (the crest between two
// overlapping grooves, the rim of a groove in a sloping surface), the edges from vertices moved
// onto the floor to vertices left are chords under the ridge, and the ridge drew as a saw-tooth
// of triangle size, up to 0.5 mm under its crest. After the first projection, each such edge is
// split where the segment from the moved vertex's original position to the vertex left leaves the
// swept volume (by bisection; that point is on the old surface and on the floor), or its nearer
// end moved there when the split would leave an edge shorter than min_edge_m; those ridge points
// are frozen while the pass remeshes. Where the segment leaves through the side of the sweep,
// the point is on the groove's rim. Not
// on walls along the blade's up axis (see the known limit) and not through the blade's plate at
// the pass's start or end (the next pass of a stroke cuts on from there).
// RemovalReport::creases counts them.
//
// Feet. The remeshing joins a side wall's lowest vertices to the floor's outermost ones across
// the corner where the side meets the floor, a zig-zag of chamfer facets as wide as an edge.
// After the last projection each edge from a vertex on the side to one on the floor is split
// where it passes nearest that corner, the point moved onto it (or the nearer end moved there
// where a split would leave an edge shorter than min_edge_m). With the points landed on the side
// and the rim's points, a straight blade's groove is an exact L in cross-section: wall in its
// plane from the rim to the foot, floor from the foot in. RemovalReport::feet counts them.
//
// What is approximate: the groove's end walls (where the plate stood at the pass's start and
// end) are as sharp as the local resolution (max_edge_m): the removed volume differs from the swept
// one by at most about (groove perimeter) x depth x max_edge_m / 2; rotation within a sub-step is
// linearised.
//
// Threading: simulation thread (the editor's owner).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "modeling/flow/flow.h"
#include "modeling/flow/mutation.h"
#include "modeling/scraping/rake.h"

namespace sb::modeling::scraping {

struct RemovalParams {
  double max_edge_m = 0.002;  // local resolution kept near the cut
  double min_edge_m = 0.0008;  // collapse below; 0 < min <= max / 2
  double max_substep_m = 0.001;
  double relax_weight = 0.25;
  int refine_iterations = 2;  // project + remesh rounds before the final projection
  bool remesh = true;
  // Baseline for benchmarks: test every vertex of the mesh against every sub-step instead of the
  // vertices the editor's spatial index returns near it (same result, cost proportional to the
  // mesh).
  bool whole_mesh = false;
};

// Throws std::invalid_argument naming the field.
void validate(const RemovalParams& params);

// Most sub-steps of one pass: a pass along which some point of the blade moves farther than this
// many max_substep_m is refused (20 m at the default 1 mm), not cut coarser than asked.
inline constexpr int kMaxRemovalSubsteps = 20000;

struct RemovalReport {
  int substeps = 0;
  std::size_t candidates = 0;  // vertices examined
  std::size_t moved =
      0;  // projections onto the floor or a side (a vertex may count more than once)
  flow::RemeshReport remesh;
  bool swept = false;          // some sub-step swept a volume
  std::size_t creases = 0;  // points placed on the ridge or rim where the cut meets the old surface
  std::size_t feet = 0;     // points placed where a side of the sweep meets the floor
  // Faces the projections flattened to zero area that neither a collapse nor a flip could
  // remove (the layer refused both); see "Known limit" above.
  std::size_t degenerate_left = 0;
};

// One pass of the blade from T_world_blade_a to T_world_blade_b. Requires an open change on the
// editor when it records history (std::logic_error otherwise, from the layer). Validates rake and
// params, and refuses a pass of more than kMaxRemovalSubsteps sub-steps (std::invalid_argument).
// Leaves the editor's active region empty.
RemovalReport remove_material(flow::MeshEditor& editor, const Rake& rake,
                              const Eigen::Isometry3d& T_world_blade_a,
                              const Eigen::Isometry3d& T_world_blade_b,
                              const RemovalParams& params = {});

// Whether p lies inside the volume the blade sweeps from a to b (same sub-steps as
// remove_material); for tests and tools that preview a cut.
bool in_swept_volume(const Rake& rake, const Eigen::Isometry3d& T_world_blade_a,
                     const Eigen::Isometry3d& T_world_blade_b, const Eigen::Vector3d& p,
                     const RemovalParams& params = {});

}  // namespace sb::modeling::scraping
