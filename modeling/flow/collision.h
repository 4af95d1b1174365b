// Particle-based collision detection between non-neighbouring parts of a flow-edited surface
// (seed 004, "Particle-Based Collision Detection"; seed 002 section 3, "lazy merging").
//
// Every vertex is a particle bounded by a sphere of radius r derived from the remeshing bounds
// (r = max_edge_m by default: since remeshing keeps every edge in [min_edge, max_edge] and a
// flow step moves a vertex at most cfl_fraction * min_edge, two fronts cannot pass through each
// other between two checks without coming closer than r). The uniform occupancy grid is the
// editor's own vertex index (vertex_grid.h, kept current by every mutation), so only vertices
// in the cells a sphere overlaps are tested. A pair (p, q) collides when
//   - |p - q| < r,
//   - their normals face each other: n_p . n_q < max_normal_dot (opposite sheets of the surface
//     approaching, as in the seed's Fig. 6; on a smooth sheet nearby normals agree), and
//   - q is not within neighbour_rings edge rings of p on the mesh (the seed's "non-adjacent",
//     widened to a geodesic neighbourhood so that a finely remeshed sheet, whose vertices are
//     closer than r over several rings, never collides with itself).
// The query walks the grid cell by cell: each cell holding a probed vertex has the buckets of
// the cells around it looked up once for all its probes (not once per vertex), a pair of two
// probed vertices is tested once, and the tests run cheapest first. First whole cells: each
// cell's normals are bounded by a cone (axis and half-angle), and a cell whose cone cannot face
// the cone of the probes' normals (the angle between the axes plus both half-angles stays
// below acos(max_normal_dot), less a margin for rounding, so every normal dot product is above
// max_normal_dot) holds no pair that could pass the normal test, so it is skipped without
// gathering or measuring its vertices (one dot product per pair of cells). Then, in the cells
// left, distance, normals, and the ring exclusion (one bounded breadth-first stamp of the
// probe's neighbourhood, made only when a candidate passes the first two tests and shared by all
// its candidates). A smooth surface thus costs a normal per vertex near the probes and a cone
// test per pair of neighbouring cells: no distance test and no ring search at all.
//
// Lazy merging: CollisionTracker freezes both vertices of every colliding pair (the flow then
// leaves them where they are, flow.h) and keeps the pairs until the model comes to rest or a
// merge is requested; merge.h performs the merge.
//
// Threading: simulation thread (the editor's owner).
#pragma once

#include <cstdint>
#include <unordered_set>
#include <vector>

#include "modeling/flow/flow.h"
#include "modeling/flow/mutation.h"

namespace sb::modeling::flow {

struct CollisionParams {
  double radius_m = 0.0;     // sphere radius r; <= 0: the remeshing max_edge_m
  int neighbour_rings = 0;   // <= 0: 2 * ceil(r / min_edge_m) + 2
  double max_normal_dot = -0.5;  // normals within 60 deg of opposite
};

// The parameters with their defaults filled in from the remeshing bounds. Throws
// std::invalid_argument naming the field when a value is out of range.
CollisionParams resolve(const CollisionParams& params, const RemeshParams& remesh);

struct CollisionPair {
  VertexHandle a, b;  // a.idx() < b.idx()
  double distance_m = 0.0;
  double normal_dot = 0.0;  // n_a . n_b, -1 for exactly facing sheets
};

// Whether b is within `rings` edge rings of a (bounded breadth-first search from a).
bool within_rings(const TriMesh& mesh, VertexHandle a, VertexHandle b, int rings);

// Colliding pairs with at least one vertex in probe (resolved params), each once, ordered by
// (a, b). Pure query.
std::vector<CollisionPair> find_collisions(const MeshEditor& editor,
                                           const std::vector<VertexHandle>& probe,
                                           const CollisionParams& params);
// The same into out (cleared first): with out and the thread's scratch reused, a query
// allocates nothing in steady state.
void find_collisions(const MeshEditor& editor, const std::vector<VertexHandle>& probe,
                     const CollisionParams& params, std::vector<CollisionPair>& out);

// Every colliding pair of the mesh (all live vertices probed).
std::vector<CollisionPair> find_all_collisions(const MeshEditor& editor,
                                               const CollisionParams& params);

// Lazy-merging state of one operation: the pairs found so far and the vertices it froze.
class CollisionTracker {
 public:
  explicit CollisionTracker(CollisionParams resolved_params);

  const CollisionParams& params() const { return params_; }

  // Probes the given vertices (the moving region) except frozen ones (they have stopped: a
  // vertex approaching them finds them from its side), freezes both vertices of each new pair
  // and records it. Requires an open change. Returns the number of new pairs.
  std::size_t detect_and_freeze(MeshEditor& editor, const std::vector<VertexHandle>& probe);

  // Records and freezes pairs found elsewhere (find_all_collisions). Requires an open change.
  std::size_t add(MeshEditor& editor, const std::vector<CollisionPair>& pairs);

  // The recorded pairs whose vertices are both still live.
  std::vector<CollisionPair> pending(const MeshEditor& editor) const;

  // Unfreezes every live vertex it froze and forgets all pairs. Requires an open change.
  void release(MeshEditor& editor);

  std::size_t total_pairs() const { return total_; }
  double detect_ms() const { return detect_ms_; }  // thread CPU time spent detecting

 private:
  CollisionParams params_;
  std::vector<CollisionPair> pairs_;
  std::unordered_set<std::uint64_t> keys_;
  std::vector<VertexHandle> frozen_;
  std::size_t total_ = 0;
  double detect_ms_ = 0.0;
};

}  // namespace sb::modeling::flow
