// Explicit surface flow over the active region (seed 004, eqs. 1, 2, 6, 7):
//   S(t + dt) = S(t) + F U dt
// evaluated only at the editor's active vertices, with local remeshing (split above the maximum
// edge length, collapse below the minimum, flips toward valence 6, tangential Laplacian
// relaxation) only where the surface moves. Every change goes through the mutation layer, so
// a flow step is undoable like any other change and vertices that never became active are left
// bit-identical.
//
// The active region grows and shrinks with the motion: after a step, each vertex that moved
// faster than rest_speed stays active and activates its one-ring (the front can advance into
// still surface); a vertex that moved slower leaves the region unless a neighbour still moves.
// The region is empty when the surface has come to rest.
//
// Time step. dt = cfl_fraction * m_e / M_f (eq. 7, m_e the shortest edge at the moving
// vertices, M_f the largest speed). Eq. 7 bounds advection only; a velocity with an explicit
// curvature (diffusion) term is also bounded by the parabolic limit
// dt <= diffusion_fraction * m_e^2 / D, which the seed omits and without which explicit
// mean-curvature flow blows up on fine meshes. D is declared in FlowParams by the caller.
//
// Kept state. The passes reuse per-thread scratch, and remesh_active keeps one thing from call
// to call: the flip pass's quiet set (vertices between which no edge can gain by a flip), used
// only while the editor's connectivity is the one it was made on or one the call changed and
// accounted for (MeshEditor::topology_version); any other editor, undo, redo or outside edit
// drops it. It changes what a pass visits, never what it does: the mesh is the same, bit for
// bit, as with a fresh pass (tests/flow/test_grab.cpp).
//
// Threading: simulation thread (the editor's owner).
#pragma once

#include <Eigen/Core>
#include <functional>
#include <limits>
#include <vector>

#include "modeling/flow/mutation.h"

namespace sb::modeling::flow {

enum class BoundaryMode {
  kFixed,    // boundary vertices never move (and are never removed)
  kSliding,  // boundary vertices move along the boundary (velocity projected onto its
             // tangent); corners (a turn above 30 deg) stay fixed
};

struct RemeshParams {
  double min_edge_m = 0.0;  // collapse edges shorter than this; 0 < min <= max / 2
  double max_edge_m = 0.0;  // split edges longer than this
  double relax_weight = 0.25;     // C of eq. 6, in [0, 1]; 0 disables relaxation
  bool flips = true;              // swap edges toward valence 6 (4 on the boundary)
  double min_normal_cos = 0.5;    // fold-over guard of collapses and flips
  int max_split_passes = 8;
};

struct FlowRunReport;
struct FlowStepReport;

struct FlowParams {
  RemeshParams remesh;
  bool remesh_enabled = true;
  double cfl_fraction = 0.5;  // (0, 1]
  // Coefficient (m^2/s) of a curvature term in the velocity (1 for mean-curvature flow); when
  // > 0 the step also honours dt <= diffusion_fraction * m_e^2 / D.
  double diffusion_coefficient = 0.0;
  double diffusion_fraction = 0.1;
  double max_dt_s = std::numeric_limits<double>::infinity();
  double rest_speed_m_per_s = 1e-9;  // slower vertices stop and leave the active region
  BoundaryMode boundary = BoundaryMode::kFixed;
  bool grow_region = true;  // moving vertices activate their one-ring
  // Relaxation applies to vertices moving faster than relax_speed_factor * rest_speed, where
  // the surface really moves: a front settling on its target is not kept awake by relaxation
  // pulling it back and forth (which would otherwise never let the region come to rest).
  double relax_speed_factor = 100.0;
  // Baseline for benchmarks: evaluate and remesh every vertex of the mesh each step, as a
  // global method would (the active flags are then ignored).
  bool whole_mesh = false;
  // Called by run_flow (so by every operation built on it) after each step, on the flow's
  // thread, with the run so far and that step: for progress output. Empty: nothing is called.
  std::function<void(const FlowRunReport& run, const FlowStepReport& step)> on_step;
};

// Throws std::invalid_argument naming the field when a parameter is out of range.
void validate(const FlowParams& params);

// Velocity F U (m/s) at a vertex of the current mesh.
using VelocityFn = std::function<Eigen::Vector3d(const TriMesh&, VertexHandle)>;

// Mean-curvature flow: the cotangent Laplace-Beltrami of the position (curvature.h), D = 1.
VelocityFn mean_curvature_velocity();

struct RemeshReport {
  std::size_t splits = 0, collapses = 0, flips = 0, relaxed = 0;
};

struct FlowStepReport {
  double dt_s = 0.0;
  double max_speed_m_per_s = 0.0;
  double min_edge_m = 0.0;  // m_e of eq. 7
  std::size_t evaluated = 0;  // vertices whose velocity was computed
  std::size_t moved = 0;
  std::size_t active_after = 0;
  bool at_rest = false;  // nothing moved faster than rest_speed; the region is now empty
  RemeshReport remesh;
};

// One explicit step over the active region (or the whole mesh, params.whole_mesh), then local
// remeshing of the active region. Requires an open change on the editor (when it records).
// Guarantees: only active vertices (and, by remeshing, vertices created in the region) move;
// the step obeys dt <= cfl_fraction * m_e / M_f and the diffusion bound; after remeshing every
// edge between two active vertices is at most max_edge_m long (provided max_split_passes
// passes suffice: each halves the longest edges; the default 8 covers a 256x stretch per step).
FlowStepReport flow_step(MeshEditor& editor, const VelocityFn& velocity,
                         const FlowParams& params);

// Local remeshing of the edges between two active vertices (all edges with whole_mesh):
// flips, relaxation, splits, collapses, in that order, so that the split pass leaves no edge
// longer than max_edge_m and no collapse creates one.
// relax_only: when given, only these vertices are relaxed.
RemeshReport remesh_active(MeshEditor& editor, const RemeshParams& params, BoundaryMode boundary,
                           bool whole_mesh = false,
                           const std::vector<VertexHandle>* relax_only = nullptr);

struct FlowRunReport {
  int steps = 0;
  double time_s = 0.0;
  bool at_rest = false;
  std::size_t max_active = 0;
};

// Steps until the region comes to rest, max_steps steps or max_time_s of flow time.
FlowRunReport run_flow(MeshEditor& editor, const VelocityFn& velocity, const FlowParams& params,
                       int max_steps,
                       double max_time_s = std::numeric_limits<double>::infinity());

}  // namespace sb::modeling::flow
