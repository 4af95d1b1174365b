#include "modeling/flow/merge.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <unordered_map>
#include <unordered_set>

#include "modeling/flow/curvature.h"
#include "modeling/flow/shape_flow.h"

namespace sb::modeling::flow {

namespace {

using V3 = Eigen::Vector3d;

// A facing patch: the faces to remove, the vertices they remove (all faces in the patch) and
// the border loop (vertices in the order of the patch's border halfedges, which become the
// free halfedges of the hole).
struct Patch {
  std::vector<FaceHandle> faces;
  std::unordered_set<int> face_set;
  std::unordered_set<int> removed;  // vertices whose every face is in the patch
  std::vector<VertexHandle> loop;
};

// The patch of the faces touching `cluster`; false when its border is not one simple loop of
// interior vertices (touches a mesh boundary, pinches, several loops) or it is too small.
bool make_patch(const TriMesh& mesh, const std::vector<VertexHandle>& cluster, Patch& out) {
  out = Patch{};
  for (const VertexHandle v : cluster) {
    if (mesh.is_boundary(v)) {
      return false;
    }
    for (auto f : mesh.vf_range(v)) {
      if (out.face_set.insert(f.idx()).second) {
        out.faces.push_back(f);
      }
    }
  }
  std::unordered_map<int, HalfedgeHandle> border;  // from-vertex -> border halfedge
  for (const FaceHandle f : out.faces) {
    for (auto h : mesh.fh_range(f)) {
      const auto o = mesh.opposite_halfedge_handle(h);
      if (mesh.is_boundary(o)) {
        return false;
      }
      if (out.face_set.count(mesh.face_handle(o).idx()) != 0) {
        continue;
      }
      if (!border.emplace(mesh.from_vertex_handle(h).idx(), h).second) {
        return false;  // the vertex would keep two gaps: not manifold
      }
    }
  }
  if (border.size() < 3) {
    return false;
  }
  HalfedgeHandle h = border.begin()->second;
  const HalfedgeHandle h0 = h;
  do {
    out.loop.push_back(mesh.from_vertex_handle(h));
    const auto it = border.find(mesh.to_vertex_handle(h).idx());
    if (it == border.end()) {
      return false;
    }
    h = it->second;
  } while (h != h0 && out.loop.size() <= border.size());
  if (h != h0 || out.loop.size() != border.size()) {
    return false;  // several loops
  }
  for (const FaceHandle f : out.faces) {
    for (auto v : mesh.fv_range(f)) {
      bool all = true;
      for (auto g : mesh.vf_range(v)) {
        if (out.face_set.count(g.idx()) == 0) {
          all = false;
          break;
        }
      }
      if (all) {
        out.removed.insert(v.idx());
      }
    }
  }
  return true;
}

// Candidate clusters around centre c, preferred first: the connected frozen cluster, then the
// two-ring and one-ring discs.
std::vector<std::vector<VertexHandle>> clusters_around(const MeshEditor& editor, VertexHandle c,
                                                       std::size_t max_vertices) {
  const TriMesh& mesh = editor.mesh();
  std::vector<std::vector<VertexHandle>> out;
  {
    std::vector<VertexHandle> cl{c};
    std::unordered_set<int> seen{c.idx()};
    bool too_big = false;
    for (std::size_t i = 0; i < cl.size() && !too_big; ++i) {
      for (auto w : mesh.vv_range(cl[i])) {
        if (editor.is_frozen(w) && seen.insert(w.idx()).second) {
          cl.push_back(w);
          if (cl.size() > max_vertices) {
            too_big = true;
            break;
          }
        }
      }
    }
    if (!too_big && cl.size() > 1) {
      out.push_back(std::move(cl));
    }
  }
  std::vector<VertexHandle> disc{c};
  for (auto w : mesh.vv_range(c)) {
    disc.push_back(w);
  }
  out.push_back(disc);                   // two-ring disc: faces touching the one-ring
  out.push_back(std::vector<VertexHandle>{c});  // one-ring disc (seed 004)
  return out;
}

// Patches a and b can be reconnected: disjoint, neither loop touches the other patch, and no
// edge already joins the loops (the tube adds such edges).
bool compatible(const TriMesh& mesh, const Patch& a, const Patch& b) {
  for (const FaceHandle f : a.faces) {
    if (b.face_set.count(f.idx()) != 0) {
      return false;
    }
  }
  std::unordered_set<int> loop_b;
  for (const VertexHandle v : b.loop) {
    loop_b.insert(v.idx());
  }
  for (const VertexHandle v : a.loop) {
    if (loop_b.count(v.idx()) != 0 || b.removed.count(v.idx()) != 0) {
      return false;
    }
    for (auto w : mesh.vv_range(v)) {
      if (loop_b.count(w.idx()) != 0) {
        return false;
      }
    }
  }
  for (const VertexHandle v : b.loop) {
    if (a.removed.count(v.idx()) != 0) {
      return false;
    }
  }
  return true;
}

// Splits the longest edge of `loop` (a hole's free halfedges run loop[i] -> loop[i+1]) and
// inserts the new vertex.
void split_longest(MeshEditor& editor, std::vector<VertexHandle>& loop) {
  const TriMesh& mesh = editor.mesh();
  std::size_t best = 0;
  double best_len = -1.0;
  for (std::size_t i = 0; i < loop.size(); ++i) {
    const double l = (editor.point(loop[(i + 1) % loop.size()]) - editor.point(loop[i])).norm();
    if (l > best_len) {
      best_len = l;
      best = i;
    }
  }
  const VertexHandle u = loop[best];
  const VertexHandle w = loop[(best + 1) % loop.size()];
  const HalfedgeHandle h = mesh.find_halfedge(u, w);
  if (!h.is_valid() || !mesh.is_boundary(h)) {
    throw std::logic_error("merge: a loop edge is not a free boundary edge");
  }
  const VertexHandle m =
      editor.split_edge(mesh.edge_handle(h), 0.5 * (editor.point(u) + editor.point(w)));
  loop.insert(loop.begin() + static_cast<std::ptrdiff_t>(best + 1), m);
}

V3 centroid(const MeshEditor& editor, const std::vector<VertexHandle>& loop) {
  V3 c = V3::Zero();
  for (const VertexHandle v : loop) {
    c += editor.point(v);
  }
  return c / static_cast<double>(loop.size());
}

void relax_seam(MeshEditor& editor, const std::vector<VertexHandle>& seam,
                const MergeParams& params) {
  const TriMesh& mesh = editor.mesh();
  for (int it = 0; it < params.relax_iterations; ++it) {
    std::vector<std::pair<VertexHandle, V3>> targets;
    targets.reserve(seam.size());
    for (const VertexHandle v : seam) {
      if (mesh.status(v).deleted() || mesh.is_boundary(v) || editor.is_frozen(v)) {
        continue;
      }
      V3 mean = V3::Zero();
      int n = 0;
      for (auto w : mesh.vv_range(v)) {
        mean += editor.point(w);
        ++n;
      }
      if (n > 0) {
        const V3 p = editor.point(v);
        targets.emplace_back(v, p + params.relax_weight * (mean / n - p));
      }
    }
    for (const auto& [v, p] : targets) {
      editor.move_vertex(v, p);
    }
  }
}

}  // namespace

const char* to_string(MergeStatus s) {
  switch (s) {
    case MergeStatus::kMerged: return "merged";
    case MergeStatus::kNoPairs: return "no colliding pairs";
    case MergeStatus::kNotFacing: return "the best pair's normals are not within 30 deg of facing";
    case MergeStatus::kNoValidPatches: return "no pair gave two disjoint patches with simple loops";
  }
  return "?";
}

MergeReport merge_collision(MeshEditor& editor, const std::vector<CollisionPair>& pairs,
                            const MergeParams& params, const RemeshParams* remesh) {
  TriMesh& mesh = editor.mesh();
  MergeReport report;
  struct Scored {
    CollisionPair pair;
    double dot;
  };
  std::vector<Scored> scored;
  for (const CollisionPair& c : pairs) {
    if (mesh.status(c.a).deleted() || mesh.status(c.b).deleted()) {
      continue;
    }
    scored.push_back({c, vertex_normal(mesh, c.a).dot(vertex_normal(mesh, c.b))});
  }
  if (scored.empty()) {
    return report;
  }
  std::sort(scored.begin(), scored.end(),
            [](const Scored& x, const Scored& y) { return x.dot < y.dot; });
  if (!(scored.front().dot <= params.centre_max_normal_dot)) {
    report.status = MergeStatus::kNotFacing;
    return report;
  }
  Patch pa, pb;
  bool found = false;
  const std::size_t tries = std::min(scored.size(), std::max<std::size_t>(1, params.max_pairs_tried));
  for (std::size_t t = 0; t < tries && !found; ++t) {
    if (!(scored[t].dot <= params.centre_max_normal_dot)) {
      break;
    }
    const auto ca = clusters_around(editor, scored[t].pair.a, params.max_patch_vertices);
    const auto cb = clusters_around(editor, scored[t].pair.b, params.max_patch_vertices);
    // Try the pairs of candidates in order of preference (largest first on both sides).
    for (std::size_t level = 0; level < std::max(ca.size(), cb.size()) && !found; ++level) {
      const auto& xa = ca[std::min(level, ca.size() - 1)];
      const auto& xb = cb[std::min(level, cb.size() - 1)];
      if (make_patch(mesh, xa, pa) && make_patch(mesh, xb, pb) && compatible(mesh, pa, pb) &&
          compatible(mesh, pb, pa)) {
        found = true;
        report.centre_a = scored[t].pair.a;
        report.centre_b = scored[t].pair.b;
      }
    }
  }
  if (!found) {
    report.status = MergeStatus::kNoValidPatches;
    return report;
  }

  // Remove the facing patches: each leaves one hole bounded by its loop.
  for (const Patch* p : {&pa, &pb}) {
    for (const FaceHandle f : p->faces) {
      editor.delete_face(f);
      ++report.removed_faces;
    }
  }
  std::vector<VertexHandle> la = pa.loop;
  std::vector<VertexHandle> lb = pb.loop;
  const std::size_t splits0 = editor.splits();
  while (la.size() != lb.size()) {
    split_longest(editor, la.size() < lb.size() ? la : lb);
  }
  report.splits = editor.splits() - splits0;
  const std::size_t n = la.size();
  report.loop_vertices = n;

  // The second hole's free halfedges run the other way round the common axis: walk it in
  // reverse, then pick the cyclic offset with the least sum of squared distances between the
  // loops' vertices relative to their centroids (the loops aligned to face each other).
  std::reverse(lb.begin(), lb.end());
  const V3 ca = centroid(editor, la);
  const V3 cb = centroid(editor, lb);
  std::size_t best_s = 0;
  double best_cost = std::numeric_limits<double>::infinity();
  for (std::size_t s = 0; s < n; ++s) {
    double cost = 0.0;
    for (std::size_t i = 0; i < n && cost < best_cost; ++i) {
      cost += ((editor.point(la[i]) - ca) - (editor.point(lb[(i + s) % n]) - cb)).squaredNorm();
    }
    if (cost < best_cost) {
      best_cost = cost;
      best_s = s;
    }
  }
  std::rotate(lb.begin(), lb.begin() + static_cast<std::ptrdiff_t>(best_s), lb.end());

  // Free halfedges la[i] -> la[i+1] and lb[i+1] -> lb[i]: quadrilateral
  // la[i] -> la[i+1] -> lb[i+1] -> lb[i], split along the diagonal la[i] - lb[i+1].
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t j = (i + 1) % n;
    for (const auto& tri : {std::array<VertexHandle, 3>{la[i], la[j], lb[j]},
                            std::array<VertexHandle, 3>{la[i], lb[j], lb[i]}}) {
      if (!editor.add_face(tri[0], tri[1], tri[2]).is_valid()) {
        throw std::logic_error("merge: the mesh refused a tube face at loop position " +
                               std::to_string(i) + " of " + std::to_string(n));
      }
      ++report.added_faces;
    }
  }
  report.seam = la;
  report.seam.insert(report.seam.end(), lb.begin(), lb.end());
  for (const VertexHandle v : report.seam) {
    editor.set_frozen(v, false);
  }
  relax_seam(editor, report.seam, params);
  if (remesh != nullptr) {
    for (const VertexHandle v : report.seam) {
      editor.set_active(v, true);
    }
    remesh_active(editor, *remesh, BoundaryMode::kFixed);
  }
  report.status = MergeStatus::kMerged;
  return report;
}

MergingRunReport run_flow_merging(MeshEditor& editor, const VelocityFn& velocity,
                                  const FlowParams& flow, const CollisionParams& collision,
                                  const MergeParams& merge, int max_steps, int max_merges,
                                  const std::function<void(MeshEditor&)>& reactivate) {
  validate(flow);
  CollisionTracker tracker(resolve(collision, flow.remesh));
  MergingRunReport report;
  FlowRunReport& run = report.flow;
  int quiet_steps = 0;  // steps since the last new pair
  while (run.steps < max_steps) {
    const FlowStepReport step = flow_step(editor, velocity, flow);
    run.max_active = std::max(run.max_active, step.evaluated);
    const bool can_merge = static_cast<int>(report.merges) < max_merges;
    if (!step.at_rest) {
      run.time_s += step.dt_s;
      ++run.steps;
    }
    if (flow.on_step) {
      flow.on_step(run, step);
    }
    if (!step.at_rest) {
      quiet_steps = tracker.detect_and_freeze(editor, editor.active_vertices()) > 0
                        ? 0
                        : quiet_steps + 1;
      if (!can_merge || quiet_steps < merge.settle_steps || tracker.total_pairs() == 0 ||
          tracker.pending(editor).empty()) {
        continue;
      }
    }
    const auto pending = tracker.pending(editor);
    if (pending.empty() || !can_merge) {
      run.at_rest = step.at_rest;
      if (step.at_rest) {
        break;
      }
      continue;
    }
    const MergeReport m = merge_collision(editor, pending, merge, &flow.remesh);
    report.last_merge = m.status;
    if (m.status != MergeStatus::kMerged) {
      // The colliding vertices stay frozen, so the parts stay apart; retry after the next
      // settling period (the fronts may still move into a mergeable position) or stop at rest.
      quiet_steps = 0;
      if (step.at_rest) {
        run.at_rest = true;
        break;
      }
      continue;
    }
    ++report.merges;
    quiet_steps = 0;
    tracker.release(editor);
    if (reactivate) {
      reactivate(editor);
    }
  }
  report.collisions = tracker.total_pairs();
  report.detect_ms = tracker.detect_ms();
  return report;
}

MergingRunReport apply_primitive_merging(MeshEditor& editor, const ImplicitPrimitive& primitive,
                                         PrimitiveOp op, const ShapeFlowParams& params,
                                         const FlowParams& flow, const CollisionParams& collision,
                                         const MergeParams& merge, int max_steps,
                                         int max_merges) {
  const ShapeField field = primitive_shape(primitive);
  PreparedShapeFlow prepared = prepare_shape_flow(
      field, op == PrimitiveOp::kBlend ? ShapeDirection::kOutward : ShapeDirection::kInward,
      params, flow);
  if (op == PrimitiveOp::kDrill) {
    confine_inward(prepared, editor);
  }
  const auto reactivate = [field](MeshEditor& ed) { activate_inside(ed, field); };
  reactivate(editor);
  MergingRunReport report = run_flow_merging(editor, prepared.velocity, prepared.flow, collision,
                                             merge, max_steps, max_merges, reactivate);
  if (prepared.fronts_crossed()) {
    throw FrontsCrossed();
  }
  return report;
}

}  // namespace sb::modeling::flow
