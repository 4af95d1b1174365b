#include "modeling/flow/flow.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "modeling/flow/curvature.h"
#include "modeling/shown.h"

namespace sb::modeling::flow {

namespace {

using V3 = Eigen::Vector3d;

void require(bool ok, const std::string& field, double value, const std::string& expected) {
  if (!ok) {
    throw std::invalid_argument("flow parameter " + field + " = " + modeling::shown(value) +
                                ": expected " + expected);
  }
}

// Per-vertex scratch marks without clearing: a mark is valid when it equals the current epoch.
// Paged (mutation.h): only the pages of the region's vertices are ever allocated.
struct Marks {
  PagedArray<std::uint32_t> mark;
  std::uint32_t epoch = 0;
  void next() {
    if (++epoch == 0) {
      mark.reset();
      epoch = 1;
    }
  }
  void set(VertexHandle v) { mark.at(static_cast<std::size_t>(v.idx())) = epoch; }
  bool get(VertexHandle v) const { return mark.get(static_cast<std::size_t>(v.idx())) == epoch; }
  void clear(VertexHandle v) {
    if (get(v)) {
      mark.at(static_cast<std::size_t>(v.idx())) = 0;  // epochs start at 1
    }
  }
};

thread_local Marks g_moving;

int valence_target(const TriMesh& mesh, VertexHandle v) { return mesh.is_boundary(v) ? 4 : 6; }

// Valence deviations (valence minus its target, valence_target) of the vertices a flip pass
// looks at: filled for the region while its candidates are gathered, computed on demand for the
// others, and kept current across the pass's flips (a flip never changes which vertices are on
// the boundary, so only the valence part moves).
struct ValenceCache {
  Marks marks;
  PagedArray<int> value;
  void next() { marks.next(); }
  void put(VertexHandle v, int deviation) {
    marks.set(v);
    value.at(static_cast<std::size_t>(v.idx())) = deviation;
  }
  int get(const TriMesh& mesh, VertexHandle v) {
    if (!marks.get(v)) {
      put(v, static_cast<int>(fast_valence(mesh, v)) - valence_target(mesh, v));
    }
    return value.get(static_cast<std::size_t>(v.idx()));
  }
  void add(VertexHandle v, int delta) {
    if (marks.get(v)) {
      value.at(static_cast<std::size_t>(v.idx())) += delta;
    }
  }
};
thread_local ValenceCache g_valence;

// What the flip pass may keep from one pass to the next: a quiet set of vertices, no interior
// edge between two of which has a flip gain, valid while the editor's connectivity is the one
// it was made on (topology_version; 0: no set) or one that remesh_active changed itself and
// accounted for (a split or collapse takes the vertices within two rings of where it happened
// out of the set: the valences and corners it changed are theirs). A flip's test of gain
// reads valences and the boundary alone, so the set holds however the vertices move; the
// fold-over guard (geometry) is only consulted for edges with a gain.
struct FlipMemo {
  std::uint64_t topology = 0;
  Marks quiet;
  Marks hot;        // the pass's vertices whose edges may have a gain (pass 1 of remesh_active)
  Marks changed;    // the pass's vertices near a flip or at a refused one: not quiet after it
  Marks processed;  // the pass's region vertices whose turn has come
  Marks snapped;    // vertices whose pass-start candidates are in snapshot
  PagedArray<std::uint32_t> snap_first, snap_n;
  std::vector<HalfedgeHandle> snapshot, mine;
  std::vector<VertexHandle> frontier, next;
};
thread_local FlipMemo g_flip_memo;

// Candidate lists of remesh_active, reused from step to step.
struct RemeshScratch {
  std::vector<VertexHandle> region;
  std::vector<HalfedgeHandle> candidates, collapse_candidates;
  std::vector<std::pair<VertexHandle, Eigen::Vector3d>> targets;
  std::vector<std::pair<HalfedgeHandle, Eigen::Vector3d>> tries;
  std::vector<VertexHandle> short_from;  // the vertex whose walk found each collapse candidate
  Marks split_near;  // the last split pass's new vertices and their one-rings
  Marks split_near_any;  // the same over all split passes of the call
};
thread_local RemeshScratch g_remesh;

// Per-step lists of flow_step, reused from step to step.
struct FlowScratch {
  std::vector<VertexHandle> region, fast;
  std::vector<V3> vel;
  std::vector<double> speed;  // |vel|, computed once for the three tests that read it
};
thread_local FlowScratch g_flow;

// The outgoing halfedges of v in voh_range's (clockwise) order, walked by hand: the passes over
// the region visit every edge of it, where circulator objects cost more than the work.
template <class Fn>
void for_each_outgoing(const TriMesh& mesh, VertexHandle v, Fn&& fn) {
  const HalfedgeHandle h0 = mesh.halfedge_handle(v);
  if (!h0.is_valid()) {
    return;
  }
  HalfedgeHandle h = h0;
  int n = 0;
  do {
    fn(h);
    h = mesh.next_halfedge_handle(mesh.opposite_halfedge_handle(h));
  } while (h != h0 && ++n < 1024);
}

// The one-ring of v in vv_range's (clockwise) order.
template <class Fn>
void for_each_neighbour(const TriMesh& mesh, VertexHandle v, Fn&& fn) {
  for_each_outgoing(mesh, v, [&](HalfedgeHandle h) { fn(mesh.to_vertex_handle(h)); });
}

// Unit tangent of the boundary at a boundary vertex (from its previous to its next boundary
// neighbour); zero when it is not on a boundary or where the boundary has a corner (turns by more
// than 30 degrees), so that corners stay put while straight and gently curved runs slide.
V3 boundary_tangent(const TriMesh& mesh, VertexHandle v) {
  constexpr double kCornerCos = 0.8660254037844387;  // cos 30 deg
  for (auto h : mesh.voh_range(v)) {
    if (mesh.is_boundary(h)) {
      const V3 p = to_eigen(mesh.point(v));
      const V3 next = to_eigen(mesh.point(mesh.to_vertex_handle(h)));
      const V3 prev = to_eigen(mesh.point(mesh.from_vertex_handle(mesh.prev_halfedge_handle(h))));
      const V3 a = p - prev;
      const V3 b = next - p;
      if (a.dot(b) < kCornerCos * a.norm() * b.norm()) {
        return V3::Zero();
      }
      const V3 t = next - prev;
      const double l = t.norm();
      return l > 0.0 ? V3(t / l) : V3::Zero();
    }
  }
  return V3::Zero();
}

}  // namespace

void validate(const FlowParams& p) {
  const auto& r = p.remesh;
  require(r.max_edge_m > 0.0 && std::isfinite(r.max_edge_m), "remesh.max_edge_m", r.max_edge_m,
          "a finite length > 0");
  require(r.min_edge_m > 0.0 && r.min_edge_m <= 0.5 * r.max_edge_m, "remesh.min_edge_m",
          r.min_edge_m, "0 < min_edge_m <= max_edge_m / 2");
  require(r.relax_weight >= 0.0 && r.relax_weight <= 1.0, "remesh.relax_weight", r.relax_weight,
          "a value in [0, 1]");
  require(r.min_normal_cos >= -1.0 && r.min_normal_cos < 1.0, "remesh.min_normal_cos",
          r.min_normal_cos, "a cosine in [-1, 1)");
  require(r.max_split_passes >= 1, "remesh.max_split_passes", r.max_split_passes, ">= 1");
  require(p.cfl_fraction > 0.0 && p.cfl_fraction <= 1.0, "cfl_fraction", p.cfl_fraction,
          "a value in (0, 1]");
  require(p.diffusion_coefficient >= 0.0 && std::isfinite(p.diffusion_coefficient),
          "diffusion_coefficient", p.diffusion_coefficient, ">= 0");
  require(p.diffusion_fraction > 0.0 && p.diffusion_fraction <= 0.25, "diffusion_fraction",
          p.diffusion_fraction, "a value in (0, 0.25]");
  require(p.max_dt_s > 0.0, "max_dt_s", p.max_dt_s, "> 0");
  require(p.rest_speed_m_per_s >= 0.0, "rest_speed_m_per_s", p.rest_speed_m_per_s, ">= 0");
  require(p.relax_speed_factor >= 0.0, "relax_speed_factor", p.relax_speed_factor, ">= 0");
}

VelocityFn mean_curvature_velocity() {
  return [](const TriMesh& mesh, VertexHandle v) { return laplace_beltrami(mesh, v); };
}

RemeshReport remesh_active(MeshEditor& editor, const RemeshParams& params, BoundaryMode boundary,
                           bool whole_mesh, const std::vector<VertexHandle>* relax_only) {
  TriMesh& mesh = editor.mesh();
  RemeshReport report;
  const auto in_region = [&](VertexHandle v) {
    return !mesh.status(v).deleted() && (whole_mesh || editor.is_active(v));
  };
  // Scratch reused across steps (no allocation in steady state). A nested call (none today)
  // would only cost the reuse, not correctness: each list is filled right before it is read.
  RemeshScratch& scratch = g_remesh;
  std::vector<VertexHandle>& region = scratch.region;
  const auto collect_region = [&]() {
    region.clear();
    if (whole_mesh) {
      for (auto v : mesh.vertices()) {
        region.push_back(v);
      }
    } else {
      region.assign(editor.active_vertices().begin(), editor.active_vertices().end());
    }
  };
  std::vector<HalfedgeHandle>& candidates = scratch.candidates;
  // After a split or collapse of this call, at `at` (the new or the kept vertex): the flip
  // pass's quiet set follows when it was current before (FlipMemo), else it is dropped.
  const auto own_topology_change = [&](std::uint64_t before, VertexHandle at) {
    FlipMemo& memo = g_flip_memo;
    if (whole_mesh || memo.topology == 0 || memo.topology != before) {
      memo.topology = 0;
      return;
    }
    memo.quiet.clear(at);
    for_each_neighbour(mesh, at, [&](VertexHandle w) {
      memo.quiet.clear(w);
      for_each_neighbour(mesh, w, [&](VertexHandle u) { memo.quiet.clear(u); });
    });
    memo.topology = editor.topology_version();
  };

  // 1. Flips toward valence 6 (seed 004, 0.2.1): flip when sum (valence - target)^2 over the
  //    four vertices strictly drops. The region's valences come from the same walk that gathers
  //    the candidate edges.
  //    A pass that found no edge with a gain leaves its region as a quiet set (FlipMemo); while
  //    the connectivity stays the same, the next pass only tests the edges of the vertices that
  //    joined the region since (to the set or to the region), and does nothing when none has a
  //    gain: exactly what the whole pass would have done (every other candidate's gain is
  //    unchanged, so no flip). When one has a gain, the whole pass runs, in its order.
  collect_region();
  if (params.flips) {
    candidates.clear();
    ValenceCache& valence = g_valence;
    valence.next();
    // sum over the four of (dev + delta)^2 - dev^2 < 0, with deltas -1, -1, +1, +1:
    // 4 + 2 (dev_c + dev_d - dev_a - dev_b) < 0, i.e. a gain dev_a + dev_b - dev_c - dev_d > 2.
    struct Quad {
      VertexHandle a, b, c, d;  // the edge's ends, the opposite corners
    };
    const auto quad_of = [&](HalfedgeHandle h) {
      return Quad{mesh.to_vertex_handle(h), mesh.from_vertex_handle(h),
                  mesh.to_vertex_handle(mesh.next_halfedge_handle(h)),
                  mesh.to_vertex_handle(
                      mesh.next_halfedge_handle(mesh.opposite_halfedge_handle(h)))};
    };
    const auto gain_of = [&](const Quad& q) {
      return valence.get(mesh, q.a) + valence.get(mesh, q.b) - valence.get(mesh, q.c) -
             valence.get(mesh, q.d);
    };
    FlipMemo& memo = g_flip_memo;
    // The candidates of v as the pass's start saw them: v's outgoing halfedges to a higher
    // region vertex over an interior edge, in for_each_outgoing's order (into out).
    const auto gather = [&](VertexHandle v, std::vector<HalfedgeHandle>& out) {
      for_each_outgoing(mesh, v, [&](HalfedgeHandle h) {
        const VertexHandle w = mesh.to_vertex_handle(h);
        if (v.idx() < w.idx() && in_region(w) && !mesh.is_boundary(mesh.edge_handle(h))) {
          out.push_back(h);
        }
      });
    };
    const auto heat_ring = [&](VertexHandle v, bool changed) {
      memo.hot.set(v);
      if (changed) {
        memo.changed.set(v);
      }
      for_each_neighbour(mesh, v, [&](VertexHandle w) {
        memo.hot.set(w);
        if (changed) {
          memo.changed.set(w);
        }
      });
    };
    memo.hot.next();
    memo.changed.next();
    // The pass's candidates in order, and what it does with each: skip a deleted or boundary
    // edge or one without a gain, else try the flip. Each flip heats its four vertices and
    // their rings (every edge whose gain it changed has an end there).
    bool any_gain = false;
    const auto try_edge = [&](HalfedgeHandle h, bool emulated) {
      const auto e = mesh.edge_handle(h);
      if (mesh.status(e).deleted() || mesh.is_boundary(e)) {
        return;
      }
      const Quad q = quad_of(h);
      if (gain_of(q) <= 2) {
        return;
      }
      any_gain = true;
      if (emulated) {
        // The four vertices' rings change with the flip: keep the pass-start candidates of
        // those whose turn is still to come.
        for (const VertexHandle x : {q.a, q.b, q.c, q.d}) {
          if (!memo.processed.get(x) && !memo.snapped.get(x) && in_region(x)) {
            memo.snapped.set(x);
            memo.snap_first.at(static_cast<std::size_t>(x.idx())) =
                static_cast<std::uint32_t>(memo.snapshot.size());
            gather(x, memo.snapshot);
            memo.snap_n.at(static_cast<std::size_t>(x.idx())) =
                static_cast<std::uint32_t>(memo.snapshot.size()) -
                memo.snap_first.get(static_cast<std::size_t>(x.idx()));
          }
        }
      }
      if (editor.flip_edge(e, params.min_normal_cos) == MutationCheck::kOk) {
        valence.add(q.a, -1);
        valence.add(q.b, -1);
        valence.add(q.c, 1);
        valence.add(q.d, 1);
        ++report.flips;
        for (const VertexHandle x : {q.a, q.b, q.c, q.d}) {
          heat_ring(x, true);
        }
      } else {
        memo.changed.set(q.a);  // its gain stays: test it again next pass
        memo.changed.set(q.b);
      }
    };
    if (!whole_mesh && memo.topology != 0 && memo.topology == editor.topology_version()) {
      // The same pass, visiting only what can flip: the region in order, each vertex's
      // pass-start candidates, but only for hot vertices. At the start the hot vertices are
      // those outside the quiet set and their rings (an edge with a gain has a non-quiet end);
      // a vertex that is not hot at its turn has only candidates whose gain nothing changed
      // since the start, where it was at most 2: the whole pass would skip them too.
      for (const VertexHandle v : region) {
        if (!memo.quiet.get(v)) {
          heat_ring(v, false);
        }
      }
      memo.processed.next();
      memo.snapped.next();
      memo.snapshot.clear();
      for (const VertexHandle v : region) {
        memo.processed.set(v);
        if (!memo.hot.get(v)) {
          continue;
        }
        memo.mine.clear();
        if (memo.snapped.get(v)) {
          const std::uint32_t first = memo.snap_first.get(static_cast<std::size_t>(v.idx()));
          const std::uint32_t n = memo.snap_n.get(static_cast<std::size_t>(v.idx()));
          memo.mine.assign(memo.snapshot.begin() + first, memo.snapshot.begin() + first + n);
        } else {
          gather(v, memo.mine);
        }
        for (const HalfedgeHandle h : memo.mine) {
          try_edge(h, true);
        }
      }
    } else {
      for (const VertexHandle v : region) {
        int n = 0;
        for_each_outgoing(mesh, v, [&](HalfedgeHandle h) {
          ++n;
          const VertexHandle w = mesh.to_vertex_handle(h);
          if (v.idx() < w.idx() && in_region(w) && !mesh.is_boundary(mesh.edge_handle(h))) {
            candidates.push_back(h);
          }
        });
        valence.put(v, n - valence_target(mesh, v));
      }
      for (const HalfedgeHandle h : candidates) {
        try_edge(h, false);
      }
    }
    // The region less the vertices near a flip or at a refused one is quiet: an edge between
    // two such vertices had no gain at its turn (or at the start, when it was not visited)
    // and no later flip changed its gain.
    memo.topology = 0;
    if (!whole_mesh) {
      memo.quiet.next();
      for (const VertexHandle v : region) {
        if (!memo.changed.get(v)) {
          memo.quiet.set(v);
        }
      }
      memo.topology = editor.topology_version();
    }
    (void)any_gain;
  }

  // 2. Tangential relaxation (eq. 6), Jacobi style: all targets from the same positions. The
  //    umbrella mean and the vertex normal (as vertex_normal computes it) come from one walk.
  if (params.relax_weight > 0.0) {
    auto& targets = scratch.targets;
    targets.clear();
    const std::vector<VertexHandle>& relax_set = relax_only ? *relax_only : region;
    const OpenMesh::Vec3d* pts = mesh.points();
    for (const VertexHandle v : relax_set) {
      if (mesh.status(v).deleted() || editor.is_frozen(v) || mesh.is_boundary(v)) {
        continue;
      }
      const V3 p = to_eigen(pts[v.idx()]);
      V3 mean = V3::Zero();
      V3 normal = V3::Zero();
      int n = 0;
      for_each_outgoing(mesh, v, [&](HalfedgeHandle h) {
        const V3 q = to_eigen(pts[mesh.to_vertex_handle(h).idx()]);
        mean += q;
        ++n;
        if (!mesh.is_boundary(h)) {
          const V3 r = to_eigen(pts[mesh.to_vertex_handle(mesh.next_halfedge_handle(h)).idx()]);
          normal += (q - p).cross(r - p);
        }
      });
      if (n == 0) {
        continue;
      }
      const double l = normal.norm();
      const V3 nrm = l > 0.0 ? V3(normal / l) : V3::Zero();
      const V3 u = mean / n - p;
      const V3 t = params.relax_weight * (u - u.dot(nrm) * nrm);
      if (t.squaredNorm() > 0.0) {
        targets.emplace_back(v, p + t);
      }
    }
    for (const auto& [v, p] : targets) {
      editor.move_vertex(v, p);
    }
    report.relaxed = targets.size();
  }

  // 3. Splits above the maximum length, at the midpoint, until none is left. The first pass's
  //    walk also gathers the collapse candidates of step 4, used when no split changed the mesh.
  //    A split moves no vertex and changes only the edges at its new vertex, so every edge of a
  //    later pass longer than the maximum has an end that is new or next to a new vertex
  //    (split_near, marked as each vertex is made: an adjacency to a vertex made earlier can
  //    only come from a split that makes a newer one): a later pass walks only those vertices,
  //    in the region's order, and finds the same candidates in the same order as a walk of
  //    the whole region.
  const double max2 = params.max_edge_m * params.max_edge_m;
  const double min2 = params.min_edge_m * params.min_edge_m;
  std::vector<HalfedgeHandle>& short_edges = scratch.collapse_candidates;
  std::vector<VertexHandle>& short_from = scratch.short_from;
  short_edges.clear();
  short_from.clear();
  Marks& near = scratch.split_near;
  Marks& near_any = scratch.split_near_any;
  near_any.next();
  bool split_any = false;
  for (int pass = 0; pass < params.max_split_passes; ++pass) {
    collect_region();
    candidates.clear();
    const OpenMesh::Vec3d* pts = mesh.points();
    for (const VertexHandle v : region) {
      if (pass > 0 && !near.get(v)) {
        continue;
      }
      const V3 pv = to_eigen(pts[v.idx()]);
      for_each_outgoing(mesh, v, [&](HalfedgeHandle h) {
        const VertexHandle w = mesh.to_vertex_handle(h);
        if (v.idx() < w.idx() && in_region(w)) {
          const double l2 = (to_eigen(pts[w.idx()]) - pv).squaredNorm();
          if (l2 > max2) {
            candidates.push_back(h);
          } else if (pass == 0 && l2 < min2) {
            short_edges.push_back(h);
            short_from.push_back(v);
          }
        }
      });
    }
    if (candidates.empty()) {
      break;
    }
    split_any = true;
    near.next();  // this pass's new vertices and their rings, for the next pass
    // Longest first, so that a split never leaves a neighbour's longer edge for later.
    std::sort(candidates.begin(), candidates.end(), [&](HalfedgeHandle x, HalfedgeHandle y) {
      return mesh.calc_edge_sqr_length(x) > mesh.calc_edge_sqr_length(y);
    });
    for (const HalfedgeHandle h : candidates) {
      const auto e = mesh.edge_handle(h);
      if (mesh.status(e).deleted() || mesh.calc_edge_sqr_length(e) <= max2) {
        continue;
      }
      const V3 mid = 0.5 * (editor.point(mesh.from_vertex_handle(h)) +
                            editor.point(mesh.to_vertex_handle(h)));
      const std::uint64_t before = editor.topology_version();
      const VertexHandle v = editor.split_edge(e, mid);
      own_topology_change(before, v);
      near.set(v);
      near_any.set(v);
      for_each_neighbour(mesh, v, [&](VertexHandle w) {
        near.set(w);
        near_any.set(w);
      });
      ++report.splits;
    }
  }

  // 4. Collapses below the minimum length, never creating an edge above the maximum, never
  //    removing a boundary vertex. After splits, the candidates are gathered again, in the
  //    region's order; only the vertices at the splits (split_near_any) are walked again: the
  //    others kept their one-rings, positions and neighbours, so their walk finds what the
  //    first split pass's walk found (short_from), and the new vertices come after the old
  //    ones in the region, which keeps its order otherwise.
  if (split_any) {
    collect_region();
    std::vector<HalfedgeHandle>& gathered = scratch.candidates;  // free now: the splits are done
    gathered.clear();
    std::size_t j = 0;
    const OpenMesh::Vec3d* pts = mesh.points();
    for (const VertexHandle v : region) {
      const bool walk = near_any.get(v);
      for (; j < short_from.size() && short_from[j] == v; ++j) {
        if (!walk) {
          gathered.push_back(short_edges[j]);
        }
      }
      if (!walk) {
        continue;
      }
      const V3 pv = to_eigen(pts[v.idx()]);
      for_each_outgoing(mesh, v, [&](HalfedgeHandle h) {
        const VertexHandle w = mesh.to_vertex_handle(h);
        if (v.idx() < w.idx() && in_region(w) &&
            (to_eigen(pts[w.idx()]) - pv).squaredNorm() < min2) {
          gathered.push_back(h);
        }
      });
    }
    std::swap(short_edges, gathered);
  }
  CollapseLimits limits;
  limits.max_result_edge_m = params.max_edge_m;
  limits.min_normal_cos = params.min_normal_cos;
  auto& tries = scratch.tries;
  for (const HalfedgeHandle h : short_edges) {
    if (mesh.status(mesh.edge_handle(h)).deleted() || mesh.calc_edge_sqr_length(h) >= min2) {
      continue;
    }
    const VertexHandle a = mesh.from_vertex_handle(h);
    const VertexHandle b = mesh.to_vertex_handle(h);
    if (!in_region(a) || !in_region(b)) {
      continue;
    }
    const bool ba = mesh.is_boundary(a);
    const bool bb = mesh.is_boundary(b);
    if (ba && bb) {
      continue;  // both on the boundary: keeping the boundary polyline wins over edge length
    }
    // Remove an interior vertex; keep a boundary vertex where it is.
    tries.clear();
    if (ba) {
      tries.emplace_back(mesh.opposite_halfedge_handle(h), editor.point(a));
    } else if (bb) {
      tries.emplace_back(h, editor.point(b));
    } else {
      const V3 mid = 0.5 * (editor.point(a) + editor.point(b));
      tries.emplace_back(h, mid);
      tries.emplace_back(mesh.opposite_halfedge_handle(h), mid);
      tries.emplace_back(h, editor.point(b));
      tries.emplace_back(mesh.opposite_halfedge_handle(h), editor.point(a));
    }
    for (const auto& [hh, p] : tries) {
      const std::uint64_t before = editor.topology_version();
      const VertexHandle kept = mesh.to_vertex_handle(hh);
      if (editor.collapse_edge(hh, p, limits) == MutationCheck::kOk) {
        own_topology_change(before, kept);
        ++report.collapses;
        break;
      }
    }
  }
  (void)boundary;
  return report;
}

FlowStepReport flow_step(MeshEditor& editor, const VelocityFn& velocity,
                         const FlowParams& params) {
  validate(params);
  TriMesh& mesh = editor.mesh();
  FlowStepReport report;

  // Scratch reused from step to step: a step allocates nothing once the region's size is seen.
  FlowScratch& scratch = g_flow;
  std::vector<VertexHandle>& region = scratch.region;
  region.clear();
  if (params.whole_mesh) {
    region.reserve(mesh.n_vertices());
    for (auto v : mesh.vertices()) {
      region.push_back(v);
    }
  } else {
    region.assign(editor.active_vertices().begin(), editor.active_vertices().end());
  }
  report.evaluated = region.size();

  std::vector<V3>& vel = scratch.vel;
  vel.assign(region.size(), V3::Zero());
  std::vector<double>& speed = scratch.speed;
  speed.assign(region.size(), 0.0);
  double max_speed = 0.0;
  for (std::size_t i = 0; i < region.size(); ++i) {
    const VertexHandle v = region[i];
    if (editor.is_frozen(v)) {
      continue;
    }
    V3 u = velocity(mesh, v);
    if (!u.allFinite()) {
      u.setZero();
    }
    if (mesh.is_boundary(v)) {
      if (params.boundary == BoundaryMode::kFixed) {
        u.setZero();
      } else {
        const V3 t = boundary_tangent(mesh, v);
        u = u.dot(t) * t;
      }
    }
    vel[i] = u;
    speed[i] = u.norm();
    max_speed = std::max(max_speed, speed[i]);
  }
  report.max_speed_m_per_s = max_speed;

  Marks& moving = g_moving;
  moving.next();
  double min_edge2 = std::numeric_limits<double>::infinity();
  {
    const OpenMesh::Vec3d* pts = mesh.points();
    for (std::size_t i = 0; i < region.size(); ++i) {
      if (speed[i] > params.rest_speed_m_per_s) {
        moving.set(region[i]);
        const V3 p = to_eigen(pts[region[i].idx()]);
        for_each_neighbour(mesh, region[i], [&](VertexHandle w) {
          min_edge2 = std::min(min_edge2, (to_eigen(pts[w.idx()]) - p).squaredNorm());
        });
      }
    }
  }

  if (max_speed <= params.rest_speed_m_per_s || !std::isfinite(min_edge2)) {
    if (!params.whole_mesh) {
      editor.clear_active();
    }
    report.at_rest = true;
    return report;
  }
  const double m_e = std::sqrt(min_edge2);
  report.min_edge_m = m_e;
  double dt = params.cfl_fraction * m_e / max_speed;
  if (params.diffusion_coefficient > 0.0) {
    dt = std::min(dt, params.diffusion_fraction * m_e * m_e / params.diffusion_coefficient);
  }
  dt = std::min(dt, params.max_dt_s);
  report.dt_s = dt;

  for (std::size_t i = 0; i < region.size(); ++i) {
    if (moving.get(region[i])) {
      editor.move_vertex(region[i], editor.point(region[i]) + dt * vel[i]);
      ++report.moved;
    }
  }

  if (!params.whole_mesh) {
    // Region update: moving vertices and (grow_region) their one-rings stay active; a still
    // vertex stays only when a neighbour moved.
    for (const VertexHandle v : region) {
      if (moving.get(v)) {
        if (params.grow_region) {
          for_each_neighbour(mesh, v, [&](VertexHandle w) {
            if (!editor.is_active(w)) {
              editor.set_active(w, true);
            }
          });
        }
        continue;
      }
      bool near_motion = false;
      if (params.grow_region) {
        for_each_neighbour(mesh, v, [&](VertexHandle w) {
          near_motion = near_motion || moving.get(w);
        });
      }
      if (!near_motion) {
        editor.set_active(v, false);
      }
    }
  }

  if (params.remesh_enabled) {
    std::vector<VertexHandle>& fast = scratch.fast;
    fast.clear();
    const double relax_speed = params.relax_speed_factor * params.rest_speed_m_per_s;
    for (std::size_t i = 0; i < region.size(); ++i) {
      if (speed[i] > relax_speed && !mesh.status(region[i]).deleted()) {
        fast.push_back(region[i]);
      }
    }
    report.remesh =
        remesh_active(editor, params.remesh, params.boundary, params.whole_mesh, &fast);
  }
  report.active_after = params.whole_mesh ? mesh.n_vertices() : editor.active_vertices().size();
  return report;
}

FlowRunReport run_flow(MeshEditor& editor, const VelocityFn& velocity, const FlowParams& params,
                       int max_steps, double max_time_s) {
  FlowRunReport run;
  FlowParams p = params;
  while (run.steps < max_steps && run.time_s < max_time_s) {
    p.max_dt_s = std::min(params.max_dt_s, max_time_s - run.time_s);
    const FlowStepReport step = flow_step(editor, velocity, p);
    run.max_active = std::max(run.max_active, step.evaluated);
    if (step.at_rest) {
      run.at_rest = true;
    } else {
      run.time_s += step.dt_s;
      ++run.steps;
    }
    if (params.on_step) {
      params.on_step(run, step);
    }
    if (run.at_rest) {
      break;
    }
  }
  return run;
}

}  // namespace sb::modeling::flow
