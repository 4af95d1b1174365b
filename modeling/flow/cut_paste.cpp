#include "modeling/flow/cut_paste.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <unordered_map>
#include <unordered_set>

#include <Eigen/Geometry>
#include <Eigen/Sparse>

#include "modeling/flow/curvature.h"
#include "modeling/mesh/closest_point.h"
#include "modeling/mesh/mesh_info.h"

namespace sb::modeling::flow {

namespace {

using V3 = Eigen::Vector3d;
using V2 = Eigen::Vector2d;
using Field = std::function<double(const V3&)>;

template <class T>
void require(bool ok, const std::string& field, const T& value, const std::string& expected) {
  if (!ok) {
    std::ostringstream s;
    s << field << " = " << value << ": expected " << expected;
    throw std::invalid_argument(s.str());
  }
}

// Each operation is one change of its own; a failure after the first edit aborts it.
class ChangeScope {
 public:
  ChangeScope(MeshEditor& editor, const char* label) : editor_(editor) {
    if (editor.change_open()) {
      throw std::logic_error(std::string(label) + ": a change is already open on the editor");
    }
    editor.begin_change(label);
  }
  ~ChangeScope() {
    if (!done_ && editor_.change_open()) {
      editor_.abort_change();
    }
  }
  ChangeScope(const ChangeScope&) = delete;
  ChangeScope& operator=(const ChangeScope&) = delete;
  void commit() {
    editor_.commit_change();
    done_ = true;
  }
  void abort() {
    if (editor_.change_open()) {
      editor_.abort_change();
    }
    done_ = true;
  }

 private:
  MeshEditor& editor_;
  bool done_ = false;
};

// --- cutting by a scalar field ---------------------------------------------------------------

struct FieldCutResult {
  std::size_t splits = 0, snapped = 0, removed_faces = 0, unpinched = 0;
  std::vector<std::vector<VertexHandle>> loops;
  std::unordered_set<int> contour;  // vertices on the cut (and those the unpinching bared)
};

// Zero crossing of f on [a, b] with f(a) < 0 < f(b): the parameter t in (0, 1).
double crossing(const Field& f, const V3& a, const V3& b, double fa, double fb, double tol) {
  double lo = 0.0, hi = 1.0;
  for (int it = 0; it < 200; ++it) {
    // Regula falsi bracket step, falling back to bisection when it stalls near an end.
    double t = fa / (fa - fb);
    t = lo + (hi - lo) * std::clamp(t, 0.1, 0.9);
    const double ft = f(a + t * (b - a));
    if (std::abs(ft) <= tol || hi - lo < 1e-15) {
      return t;
    }
    if (ft < 0.0) {
      lo = t;
      fa = ft;
    } else {
      hi = t;
      fb = ft;
    }
  }
  return 0.5 * (lo + hi);
}

// The boundary loop through the free halfedge h.
std::vector<VertexHandle> walk_loop(const TriMesh& mesh, HalfedgeHandle h0,
                                    std::unordered_set<int>* seen) {
  std::vector<VertexHandle> loop;
  HalfedgeHandle h = h0;
  do {
    loop.push_back(mesh.from_vertex_handle(h));
    if (seen != nullptr) {
      seen->insert(h.idx());
    }
    h = mesh.next_halfedge_handle(h);
  } while (h != h0 && loop.size() <= mesh.n_halfedges());
  return loop;
}

// Faces at v grouped into fans (faces sharing an edge at v).
std::vector<std::vector<FaceHandle>> fans_at(const TriMesh& mesh, VertexHandle v) {
  std::vector<FaceHandle> faces;
  for (auto f : mesh.vf_range(v)) {
    faces.push_back(f);
  }
  std::unordered_map<int, int> fan_of;
  std::vector<std::vector<FaceHandle>> fans;
  for (const FaceHandle f0 : faces) {
    if (fan_of.count(f0.idx()) != 0) {
      continue;
    }
    const int id = static_cast<int>(fans.size());
    fans.emplace_back();
    std::vector<FaceHandle> stack{f0};
    fan_of[f0.idx()] = id;
    while (!stack.empty()) {
      const FaceHandle f = stack.back();
      stack.pop_back();
      fans[static_cast<std::size_t>(id)].push_back(f);
      for (auto h : mesh.fh_range(f)) {
        if (mesh.from_vertex_handle(h) != v && mesh.to_vertex_handle(h) != v) {
          continue;
        }
        const FaceHandle g = mesh.face_handle(mesh.opposite_halfedge_handle(h));
        if (g.is_valid() && fan_of.emplace(g.idx(), id).second) {
          stack.push_back(g);
        }
      }
    }
  }
  return fans;
}

// Cuts along the zero set of f and removes the side where f < 0. Only the vertices in `region`
// are evaluated; every other vertex counts as on the kept side (so the region must contain
// every vertex where f <= 0). Requires an open change.
FieldCutResult cut_by_field(MeshEditor& editor, const Field& f,
                            const std::vector<VertexHandle>& region, double snap_fraction,
                            double tol) {
  TriMesh& mesh = editor.mesh();
  FieldCutResult out;
  std::unordered_map<int, double> value;
  for (const VertexHandle v : region) {
    if (!mesh.status(v).deleted()) {
      const double d = f(editor.point(v));
      value[v.idx()] = std::abs(d) <= tol ? 0.0 : d;
    }
  }
  const auto val = [&](VertexHandle v) {
    const auto it = value.find(v.idx());
    return it == value.end() ? 1.0 : it->second;
  };
  std::vector<VertexHandle> inside;
  for (const auto& [i, d] : value) {
    if (d < 0.0) {
      inside.push_back(VertexHandle(i));
    }
  }
  if (inside.empty()) {
    return out;
  }
  std::sort(inside.begin(), inside.end());  // a deterministic order, whatever the hash

  // Snapping: an endpoint close to the crossing moves onto it (its value becomes 0).
  for (const VertexHandle a : inside) {
    for (auto h : mesh.voh_range(a)) {
      const VertexHandle b = mesh.to_vertex_handle(h);
      const double fa = val(a), fb = val(b);
      if (!(fa < 0.0 && fb > 0.0)) {
        continue;
      }
      const V3 pa = editor.point(a), pb = editor.point(b);
      const double t = crossing(f, pa, pb, fa, fb, tol);
      if (t < snap_fraction) {
        editor.move_vertex(a, pa + t * (pb - pa));
        value[a.idx()] = 0.0;
        ++out.snapped;
        break;  // a no longer crosses anything
      }
      if (t > 1.0 - snap_fraction) {
        editor.move_vertex(b, pa + t * (pb - pa));
        value[b.idx()] = 0.0;
        ++out.snapped;
      }
    }
  }

  // Splits at the crossings; every edge of a split is then incident to a zero vertex.
  std::vector<std::pair<EdgeHandle, V3>> splits;
  for (const VertexHandle a : inside) {
    if (val(a) >= 0.0) {
      continue;
    }
    for (auto h : mesh.voh_range(a)) {
      const VertexHandle b = mesh.to_vertex_handle(h);
      if (val(b) > 0.0) {
        const V3 pa = editor.point(a), pb = editor.point(b);
        const double t = crossing(f, pa, pb, val(a), val(b), tol);
        splits.emplace_back(mesh.edge_handle(h), pa + t * (pb - pa));
      }
    }
  }
  std::vector<VertexHandle> contour;
  for (const auto& [e, p] : splits) {
    const VertexHandle v = editor.split_edge(e, p);
    value[v.idx()] = 0.0;
    contour.push_back(v);
    ++out.splits;
  }
  for (const auto& [i, d] : value) {
    if (d == 0.0) {
      contour.push_back(VertexHandle(i));
    }
  }
  std::sort(contour.begin(), contour.end());
  contour.erase(std::unique(contour.begin(), contour.end()), contour.end());

  // Faces on the removed side: a vertex with f < 0, or all three on the surface and the
  // centroid inside.
  std::vector<FaceHandle> doomed;
  std::unordered_set<int> doomed_set;
  const auto consider = [&](FaceHandle fh) {
    if (doomed_set.count(fh.idx()) != 0) {
      return;
    }
    bool neg = false, pos = false;
    V3 c = V3::Zero();
    for (auto v : mesh.fv_range(fh)) {
      const double d = val(v);
      neg = neg || d < 0.0;
      pos = pos || d > 0.0;
      c += editor.point(v);
    }
    if (neg || (!pos && f(c / 3.0) < 0.0)) {
      doomed_set.insert(fh.idx());
      doomed.push_back(fh);
    }
  };
  for (const VertexHandle v : inside) {
    for (auto fh : mesh.vf_range(v)) {
      consider(fh);
    }
  }
  for (const VertexHandle v : contour) {
    for (auto fh : mesh.vf_range(v)) {
      consider(fh);
    }
  }
  for (const FaceHandle fh : doomed) {
    editor.delete_face(fh);
    ++out.removed_faces;
  }

  // A contour vertex with several fans keeps its largest; removing the others may pinch their
  // vertices in turn.
  std::vector<VertexHandle> work = contour;
  while (!work.empty()) {
    const VertexHandle v = work.back();
    work.pop_back();
    if (mesh.status(v).deleted() || mesh.is_manifold(v)) {
      continue;
    }
    auto fans = fans_at(mesh, v);
    std::sort(fans.begin(), fans.end(),
              [](const auto& x, const auto& y) { return x.size() > y.size(); });
    for (std::size_t k = 1; k < fans.size(); ++k) {
      for (const FaceHandle fh : fans[k]) {
        for (auto w : mesh.fv_range(fh)) {
          work.push_back(w);
          contour.push_back(w);
        }
        editor.delete_face(fh);
        ++out.removed_faces;
      }
    }
    ++out.unpinched;
  }

  // The new loops: those through a contour vertex. Vertices added by the unpinching are on
  // loops through the contour too (the removed fans touched it).
  std::unordered_set<int> seen;
  for (const VertexHandle v : contour) {
    if (mesh.status(v).deleted()) {
      continue;
    }
    out.contour.insert(v.idx());
    for (auto h : mesh.voh_range(v)) {
      if (mesh.is_boundary(h) && seen.count(h.idx()) == 0) {
        out.loops.push_back(walk_loop(mesh, h, &seen));
      }
    }
  }
  return out;
}

// --- stitching -------------------------------------------------------------------------------

// Loop as a boundary loop in halfedge order, or throws naming `name`.
std::vector<VertexHandle> as_boundary_loop(const TriMesh& mesh, std::vector<VertexHandle> loop,
                                           const char* name) {
  require(loop.size() >= 3, std::string(name) + ".size", loop.size(), "a loop of >= 3 vertices");
  for (const VertexHandle v : loop) {
    require(v.is_valid() && static_cast<std::size_t>(v.idx()) < mesh.n_vertices() &&
                !mesh.status(v).deleted(),
            std::string(name) + " vertex", v.idx(), "a live vertex of the mesh");
  }
  const auto follows = [&](const std::vector<VertexHandle>& l) {
    for (std::size_t i = 0; i < l.size(); ++i) {
      const HalfedgeHandle h = mesh.find_halfedge(l[i], l[(i + 1) % l.size()]);
      if (!h.is_valid() || !mesh.is_boundary(h)) {
        return i;
      }
    }
    return l.size();
  };
  const std::size_t bad = follows(loop);
  if (bad == loop.size()) {
    return loop;
  }
  std::reverse(loop.begin(), loop.end());
  if (follows(loop) == loop.size()) {
    return loop;
  }
  require(false, std::string(name) + " vertex " + std::to_string(bad), loop[bad].idx(),
          "consecutive loop vertices joined by a boundary edge");
  return loop;
}

// Splits the longest edge of `loop` (free halfedges loop[i] -> loop[i+1]) at its midpoint.
void split_longest(MeshEditor& editor, std::vector<VertexHandle>& loop) {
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
  const HalfedgeHandle h = editor.mesh().find_halfedge(u, w);
  const VertexHandle m =
      editor.split_edge(editor.mesh().edge_handle(h), 0.5 * (editor.point(u) + editor.point(w)));
  loop.insert(loop.begin() + static_cast<std::ptrdiff_t>(best + 1), m);
}

// The cyclic shift s minimising sum_i |p(a[i]) - q[(i + s) % n]|^2.
template <class PointOf>
std::size_t best_offset(const std::vector<V3>& a, std::size_t n, const PointOf& q) {
  std::size_t best_s = 0;
  double best_cost = std::numeric_limits<double>::infinity();
  for (std::size_t s = 0; s < n; ++s) {
    double cost = 0.0;
    for (std::size_t i = 0; i < n && cost < best_cost; ++i) {
      cost += (a[i] - q((i + s) % n)).squaredNorm();
    }
    if (cost < best_cost) {
      best_cost = cost;
      best_s = s;
    }
  }
  return best_s;
}

struct BandResult {
  std::size_t vertices = 0;
  double time_s = 0.0;
};

// Cotangent weight (cot a + cot b) / 2 of the edge of halfedge h, clamped to [0, 1e4] so that
// the implicit system stays symmetric positive definite on obtuse triangles.
double cot_weight(const MeshEditor& editor, HalfedgeHandle h) {
  const TriMesh& mesh = editor.mesh();
  double w = 0.0;
  for (const HalfedgeHandle g : {h, mesh.opposite_halfedge_handle(h)}) {
    if (mesh.is_boundary(g)) {
      continue;
    }
    const V3 a = editor.point(mesh.from_vertex_handle(g));
    const V3 b = editor.point(mesh.to_vertex_handle(g));
    const V3 c = editor.point(mesh.to_vertex_handle(mesh.next_halfedge_handle(g)));
    const V3 u = a - c, v = b - c;
    const double cross = u.cross(v).norm();
    if (cross > 0.0) {
      w += 0.5 * u.dot(v) / cross;
    }
  }
  return std::clamp(w, 0.0, 1e4);
}

// Mean-curvature flow (seed 002 eq. 10) of the vertices within `rings` edges of the seam, by
// `steps` backward-Euler steps (Desbrun et al. 1999) over flow time time_s (<= 0: an eighth
// of the squared band width w, rings times the band's mean edge: diffusion spreads a kink over
// sqrt(2 t) = w / 2, while a cylinder of radius r shrinks by t / r only). Implicit, because a
// cut leaves edges as short as snap_fraction of an edge, which would hold an explicit step
// (flow.h) to a tiny dt. Each step solves
//   (A_i + tau sum_j w_ij) x_i' - tau sum_{j in band} w_ij x_j'
//       = A_i x_i + tau sum_{j fixed} w_ij x_j
// (A the mixed area, w the cotangent weights of the current geometry) by a sparse Cholesky
// factorisation. Vertices outside the band, boundary and frozen vertices do not move.
// Requires an open change.
BandResult smooth_band(MeshEditor& editor, const std::vector<VertexHandle>& seam, int rings,
                       int steps, double time_s = 0.0) {
  TriMesh& mesh = editor.mesh();
  BandResult out;
  std::vector<VertexHandle> band;
  std::unordered_set<int> in_band;
  for (const VertexHandle v : seam) {
    if (!mesh.status(v).deleted() && in_band.insert(v.idx()).second) {
      band.push_back(v);
    }
  }
  std::size_t ring_begin = 0;
  for (int r = 0; r < rings; ++r) {
    const std::size_t ring_end = band.size();
    for (std::size_t i = ring_begin; i < ring_end; ++i) {
      for (auto w : mesh.vv_range(band[i])) {
        if (in_band.insert(w.idx()).second) {
          band.push_back(w);
        }
      }
    }
    ring_begin = ring_end;
  }
  out.vertices = band.size();
  std::unordered_map<int, int> unknown;
  std::vector<VertexHandle> moving;
  for (const VertexHandle v : band) {
    if (!mesh.is_boundary(v) && !editor.is_frozen(v)) {
      unknown.emplace(v.idx(), static_cast<int>(moving.size()));
      moving.push_back(v);
    }
  }
  if (steps <= 0 || moving.empty()) {
    return out;
  }
  double sum = 0.0;
  std::size_t n = 0;
  for (const VertexHandle v : band) {
    for (auto w : mesh.vv_range(v)) {
      sum += (editor.point(w) - editor.point(v)).norm();
      ++n;
    }
  }
  const double mean_edge = n > 0 ? sum / static_cast<double>(n) : 0.0;
  const double width = rings * mean_edge;
  const double total = time_s > 0.0 ? time_s : 0.125 * width * width;
  const double tau = total / steps;
  const auto m = static_cast<Eigen::Index>(moving.size());
  for (int s = 0; s < steps; ++s) {
    std::vector<Eigen::Triplet<double>> entries;
    Eigen::MatrixXd rhs(m, 3);
    for (Eigen::Index i = 0; i < m; ++i) {
      const VertexHandle v = moving[static_cast<std::size_t>(i)];
      const double area = std::max(mixed_area(mesh, v), 1e-300);
      double diag = area;
      V3 b = area * editor.point(v);
      for (auto h : mesh.voh_range(v)) {
        const VertexHandle w = mesh.to_vertex_handle(h);
        const double k = tau * cot_weight(editor, h);
        diag += k;
        const auto it = unknown.find(w.idx());
        if (it != unknown.end()) {
          entries.emplace_back(i, it->second, -k);
        } else {
          b += k * editor.point(w);
        }
      }
      entries.emplace_back(i, i, diag);
      rhs.row(i) = b.transpose();
    }
    Eigen::SparseMatrix<double> a(m, m);
    a.setFromTriplets(entries.begin(), entries.end());
    const Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(a);
    if (solver.info() != Eigen::Success) {
      break;  // cannot happen for a diagonally dominant system; keep what flowed so far
    }
    const Eigen::MatrixXd x = solver.solve(rhs);
    for (Eigen::Index i = 0; i < m; ++i) {
      editor.move_vertex(moving[static_cast<std::size_t>(i)], x.row(i).transpose());
    }
    out.time_s += tau;
  }
  return out;
}

// Two loops (free halfedges la[i] -> la[i+1], lb[i+1] -> lb[i], aligned) joined by a band of
// triangles. Requires an open change.
std::size_t add_band(MeshEditor& editor, const std::vector<VertexHandle>& la,
                     const std::vector<VertexHandle>& lb) {
  const std::size_t n = la.size();
  std::size_t added = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t j = (i + 1) % n;
    for (const auto& tri : {std::array<VertexHandle, 3>{la[i], la[j], lb[j]},
                            std::array<VertexHandle, 3>{la[i], lb[j], lb[i]}}) {
      if (!editor.add_face(tri[0], tri[1], tri[2]).is_valid()) {
        throw std::logic_error("stitch: the mesh refused a band face at loop position " +
                               std::to_string(i) + " of " + std::to_string(n));
      }
      ++added;
    }
  }
  return added;
}

// --- pasting ---------------------------------------------------------------------------------

struct Projection {
  V3 point = V3::Zero();
  V3 normal = V3::UnitZ();  // interpolated vertex normal, unit
  VertexHandle near;        // nearest target vertex
};

Projection project_onto(const MeshEditor& editor, const V3& p) {
  const TriMesh& mesh = editor.mesh();
  Projection out;
  out.near = editor.nearest_vertex(p);
  std::unordered_set<int> faces;
  for (auto w : mesh.vv_range(out.near)) {
    for (auto f : mesh.vf_range(w)) {
      faces.insert(f.idx());
    }
  }
  for (auto f : mesh.vf_range(out.near)) {
    faces.insert(f.idx());
  }
  double best = std::numeric_limits<double>::infinity();
  for (const int fi : faces) {
    const FaceHandle f(fi);
    std::array<VertexHandle, 3> vs;
    std::size_t k = 0;
    for (auto v : mesh.fv_range(f)) {
      vs[k++] = v;
    }
    V3 bary;
    const V3 q =
        closest_point_on_triangle(p, editor.point(vs[0]), editor.point(vs[1]), editor.point(vs[2]), &bary);
    const double d = (q - p).squaredNorm();
    if (d < best) {
      best = d;
      out.point = q;
      const V3 n = bary[0] * vertex_normal(mesh, vs[0]) + bary[1] * vertex_normal(mesh, vs[1]) +
                   bary[2] * vertex_normal(mesh, vs[2]);
      out.normal = n.norm() > 0.0 ? V3(n.normalized()) : face_normal(mesh, f);
    }
  }
  if (!std::isfinite(best)) {
    out.point = editor.point(out.near);
    out.normal = vertex_normal(mesh, out.near);
  }
  return out;
}

// Signed distance in the plane to a simple polygon (negative inside).
double polygon_distance(const std::vector<V2>& poly, const V2& x) {
  double d2 = std::numeric_limits<double>::infinity();
  bool inside = false;
  const std::size_t n = poly.size();
  for (std::size_t i = 0, j = n - 1; i < n; j = i++) {
    const V2& a = poly[j];
    const V2& b = poly[i];
    const V2 ab = b - a;
    const double t = std::clamp((x - a).dot(ab) / std::max(ab.squaredNorm(), 1e-300), 0.0, 1.0);
    d2 = std::min(d2, (x - (a + t * ab)).squaredNorm());
    if ((a.y() > x.y()) != (b.y() > x.y()) &&
        x.x() < a.x() + (x.y() - a.y()) * (b.x() - a.x()) / (b.y() - a.y())) {
      inside = !inside;
    }
  }
  const double d = std::sqrt(d2);
  return inside ? -d : d;
}

// The harmonic base of a disc (uniform weights, boundary fixed): positions per vertex.
std::vector<V3> harmonic_base(const TriMesh& mesh) {
  const std::size_t n = mesh.n_vertices();
  std::vector<int> unknown(n, -1);
  int m = 0;
  for (auto v : mesh.vertices()) {
    if (!mesh.is_boundary(v)) {
      unknown[static_cast<std::size_t>(v.idx())] = m++;
    }
  }
  std::vector<V3> base(n);
  for (auto v : mesh.vertices()) {
    base[static_cast<std::size_t>(v.idx())] = to_eigen(mesh.point(v));
  }
  if (m == 0) {
    return base;
  }
  std::vector<Eigen::Triplet<double>> entries;
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(m, 3);
  for (auto v : mesh.vertices()) {
    const int i = unknown[static_cast<std::size_t>(v.idx())];
    if (i < 0) {
      continue;
    }
    double degree = 0.0;
    for (auto w : mesh.vv_range(v)) {
      degree += 1.0;
      const int j = unknown[static_cast<std::size_t>(w.idx())];
      if (j >= 0) {
        entries.emplace_back(i, j, -1.0);
      } else {
        rhs.row(i) += to_eigen(mesh.point(w)).transpose();
      }
    }
    entries.emplace_back(i, i, degree);
  }
  Eigen::SparseMatrix<double> lap(m, m);
  lap.setFromTriplets(entries.begin(), entries.end());
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(lap);
  if (solver.info() != Eigen::Success) {
    throw std::invalid_argument("paste_patch: the source's Laplace system is singular");
  }
  const Eigen::MatrixXd x = solver.solve(rhs);
  for (auto v : mesh.vertices()) {
    const int i = unknown[static_cast<std::size_t>(v.idx())];
    if (i >= 0) {
      base[static_cast<std::size_t>(v.idx())] = x.row(i).transpose();
    }
  }
  return base;
}

V3 vertex_normal_at(const TriMesh& mesh, const std::vector<V3>& pos, VertexHandle v) {
  V3 n = V3::Zero();
  for (auto f : mesh.vf_range(v)) {
    std::array<V3, 3> q;
    std::size_t k = 0;
    for (auto w : mesh.fv_range(f)) {
      q[k++] = pos[static_cast<std::size_t>(w.idx())];
    }
    n += (q[1] - q[0]).cross(q[2] - q[0]);
  }
  return n.norm() > 0.0 ? V3(n.normalized()) : V3::Zero();
}

}  // namespace

// --- public ----------------------------------------------------------------------------------

std::vector<std::vector<VertexHandle>> boundary_loops(const TriMesh& mesh) {
  std::vector<std::vector<VertexHandle>> loops;
  std::unordered_set<int> seen;
  for (auto h : mesh.halfedges()) {
    if (mesh.status(mesh.edge_handle(h)).deleted() || !mesh.is_boundary(h) ||
        seen.count(h.idx()) != 0) {
      continue;
    }
    loops.push_back(walk_loop(mesh, h, &seen));
  }
  return loops;
}

void validate(const CutParams& p) {
  require(p.snap_fraction >= 0.0 && p.snap_fraction < 0.5, "snap_fraction", p.snap_fraction,
          "a fraction in [0, 0.5)");
  require(p.tolerance_m > 0.0 && std::isfinite(p.tolerance_m), "tolerance_m", p.tolerance_m,
          "a finite length > 0");
}

void validate(const StitchParams& p) {
  require(p.smooth_rings >= 1, "smooth_rings", p.smooth_rings, ">= 1");
  require(p.smooth_steps >= 0, "smooth_steps", p.smooth_steps, ">= 0");
  require(std::isfinite(p.smooth_time_s), "smooth_time_s", p.smooth_time_s,
          "a finite time (<= 0: automatic)");
}

void validate(const PasteParams& p) {
  require(p.refine_factor > 0.0 && std::isfinite(p.refine_factor), "refine_factor", p.refine_factor,
          "a finite factor > 0");
  require(p.max_refine_passes >= 0, "max_refine_passes", p.max_refine_passes, ">= 0");
  validate(p.cut);
  validate(p.smooth);
}

CutReport cut_with_primitive(MeshEditor& editor, const ImplicitPrimitive& primitive,
                             const CutParams& params) {
  validate(params);
  validate(primitive);
  TriMesh& mesh = editor.mesh();
  const bool remove_inside = params.keep == CutKeep::kOutside;
  const Field f = [primitive, remove_inside](const V3& x) {
    const double d = signed_distance(primitive, x);
    return remove_inside ? d : -d;
  };
  std::vector<VertexHandle> region;
  if (remove_inside) {
    region = editor.vertices_in_ball(primitive.centre_m,
                                     bounding_radius(primitive) + params.tolerance_m);
  } else {
    for (auto v : mesh.vertices()) {
      region.push_back(v);
    }
  }
  ChangeScope change(editor, "cut");
  FieldCutResult cut = cut_by_field(editor, f, region, params.snap_fraction, params.tolerance_m);
  CutReport report;
  if (cut.removed_faces == 0 && cut.snapped == 0 && cut.splits == 0) {
    change.abort();
    return report;
  }
  change.commit();
  report.splits = cut.splits;
  report.snapped = cut.snapped;
  report.removed_faces = cut.removed_faces;
  report.unpinched = cut.unpinched;
  report.loops = std::move(cut.loops);
  for (const auto& loop : report.loops) {
    for (const VertexHandle v : loop) {
      report.max_contour_distance_m = std::max(
          report.max_contour_distance_m, std::abs(signed_distance(primitive, editor.point(v))));
    }
  }
  return report;
}

StitchReport stitch_loops(MeshEditor& editor, std::vector<VertexHandle> a,
                          std::vector<VertexHandle> b, const StitchParams& params) {
  validate(params);
  const TriMesh& mesh = editor.mesh();
  std::vector<VertexHandle> la = as_boundary_loop(mesh, std::move(a), "loop a");
  std::vector<VertexHandle> lb = as_boundary_loop(mesh, std::move(b), "loop b");
  std::unordered_set<int> in_b;
  for (const VertexHandle v : lb) {
    in_b.insert(v.idx());
  }
  for (const VertexHandle v : la) {
    require(in_b.count(v.idx()) == 0, "loop a vertex", v.idx(), "a vertex not on loop b");
    for (auto w : mesh.vv_range(v)) {
      require(in_b.count(w.idx()) == 0, "loop a vertex", v.idx(),
              "no edge to loop b (vertex " + std::to_string(w.idx()) + ")");
    }
  }
  ChangeScope change(editor, "stitch");
  StitchReport report;
  const std::size_t splits0 = editor.splits();
  while (la.size() != lb.size()) {
    split_longest(editor, la.size() < lb.size() ? la : lb);
  }
  report.splits = editor.splits() - splits0;
  const std::size_t n = la.size();
  report.loop_vertices = n;
  // lb's free halfedges must run lb[i+1] -> lb[i] along the band.
  std::reverse(lb.begin(), lb.end());
  std::vector<V3> pa(n);
  for (std::size_t i = 0; i < n; ++i) {
    pa[i] = editor.point(la[i]);
  }
  const std::size_t s = best_offset(pa, n, [&](std::size_t k) { return editor.point(lb[k]); });
  std::rotate(lb.begin(), lb.begin() + static_cast<std::ptrdiff_t>(s), lb.end());
  report.added_faces = add_band(editor, la, lb);
  report.seam = la;
  report.seam.insert(report.seam.end(), lb.begin(), lb.end());
  const BandResult band = smooth_band(editor, report.seam, params.smooth_rings, params.smooth_steps,
                                      params.smooth_time_s);
  report.band_vertices = band.vertices;
  report.flow_time_s = band.time_s;
  change.commit();
  return report;
}

PasteReport paste_patch(MeshEditor& target, const TriMesh& source_in, const PasteParams& params) {
  validate(params);
  TriMesh& mesh = target.mesh();
  TriMesh patch = source_in;
  patch.garbage_collection();
  {
    const MeshInfo info = compute_mesh_info(patch);
    require(info.faces > 0, "source faces", info.faces, "> 0");
    require(info.components == 1, "source components", info.components, "1 (a disc)");
    require(info.boundary_loops == 1, "source boundary_loops", info.boundary_loops, "1 (a disc)");
    require(info.euler_characteristic == 1, "source euler_characteristic",
            info.euler_characteristic, "1 (a disc)");
    require(info.manifold, "source manifold", info.manifold, "true");
    require(info.isolated_vertices == 0, "source isolated_vertices", info.isolated_vertices, "0");
  }
  const std::size_t n_source = patch.n_vertices();
  std::vector<VertexHandle> sloop = boundary_loops(patch).front();

  // 1. The boundary projected onto the target, its frame and polygon.
  PasteReport report;
  std::vector<V3> q(sloop.size());
  V3 target_n = V3::Zero();
  for (std::size_t i = 0; i < sloop.size(); ++i) {
    const V3 p = to_eigen(patch.point(sloop[i]));
    const Projection pr = project_onto(target, p);
    q[i] = pr.point;
    target_n += pr.normal;
    report.max_boundary_projection_m =
        std::max(report.max_boundary_projection_m, (pr.point - p).norm());
  }
  V3 newell = V3::Zero();
  V3 centre = V3::Zero();
  for (std::size_t i = 0; i < q.size(); ++i) {
    const V3& u = q[i];
    const V3& w = q[(i + 1) % q.size()];
    newell += u.cross(w);
    centre += u;
  }
  centre /= static_cast<double>(q.size());
  require(target_n.norm() > 0.0, "source boundary", "projection",
          "a boundary whose projection has a defined normal");
  V3 axis = newell.norm() > 1e-12 * static_cast<double>(q.size()) ? V3(newell.normalized())
                                                                  : V3(target_n.normalized());
  if (axis.dot(target_n) < 0.0) {
    axis = -axis;
  }
  const V3 e1 = axis.unitOrthogonal();
  const V3 e2 = axis.cross(e1);
  std::vector<V2> poly(q.size());
  double radius = 0.0;
  for (std::size_t i = 0; i < q.size(); ++i) {
    poly[i] = {(q[i] - centre).dot(e1), (q[i] - centre).dot(e2)};
    radius = std::max(radius, (q[i] - centre).norm());
  }
  const Field field = [poly, centre, e1, e2](const V3& x) {
    return polygon_distance(poly, V2((x - centre).dot(e1), (x - centre).dot(e2)));
  };

  // Orientation: the patch's faces turn with the target's normals or get reversed.
  V3 source_n = V3::Zero();
  for (auto f : patch.faces()) {
    source_n += face_normal(patch, f) * face_area(patch, f);
  }
  const bool reversed = source_n.dot(axis) < 0.0;

  // 2. Where the interior vertices go.
  std::vector<V3> pasted(n_source);
  for (auto v : patch.vertices()) {
    pasted[static_cast<std::size_t>(v.idx())] = to_eigen(patch.point(v));
  }
  if (params.detail_preserving) {
    const std::vector<V3> base = harmonic_base(patch);
    for (auto v : patch.vertices()) {
      if (patch.is_boundary(v)) {
        continue;
      }
      const std::size_t i = static_cast<std::size_t>(v.idx());
      V3 nb = vertex_normal_at(patch, base, v);
      if (reversed) {
        nb = -nb;
      }
      const Projection pr = project_onto(target, base[i]);
      const V3 d = pasted[i] - base[i];
      const Eigen::Quaterniond r = nb.norm() > 0.0
                                       ? Eigen::Quaterniond::FromTwoVectors(nb, pr.normal)
                                       : Eigen::Quaterniond::Identity();
      pasted[i] = pr.point + r * d;
    }
  }

  ChangeScope change(target, "paste");
  // 3. Refinement of the landing region.
  double boundary_edge = 0.0;
  for (std::size_t i = 0; i < sloop.size(); ++i) {
    boundary_edge += (patch.point(sloop[(i + 1) % sloop.size()]) - patch.point(sloop[i])).norm();
  }
  boundary_edge /= static_cast<double>(sloop.size());
  const double max_edge = params.refine_factor * boundary_edge;
  const VertexHandle seed = project_onto(target, centre).near;
  const double reach = radius + 2.0 * max_edge;
  for (int pass = 0; pass < params.max_refine_passes; ++pass) {
    const std::vector<VertexHandle> region = target.connected_in_ball(seed, centre, reach);
    std::unordered_set<int> in_region;
    for (const VertexHandle v : region) {
      in_region.insert(v.idx());
    }
    std::vector<std::pair<double, EdgeHandle>> long_edges;
    for (const VertexHandle v : region) {
      for (auto h : mesh.voh_range(v)) {
        const VertexHandle w = mesh.to_vertex_handle(h);
        if (v.idx() < w.idx() && in_region.count(w.idx()) != 0) {
          const double l = (target.point(w) - target.point(v)).norm();
          if (l > max_edge) {
            long_edges.emplace_back(l, mesh.edge_handle(h));
          }
        }
      }
    }
    if (long_edges.empty()) {
      break;
    }
    std::sort(long_edges.begin(), long_edges.end(),
              [](const auto& x, const auto& y) { return x.first > y.first; });
    for (const auto& [len, e] : long_edges) {
      const auto h = mesh.halfedge_handle(e, 0);
      const V3 a = target.point(mesh.from_vertex_handle(h));
      const V3 b = target.point(mesh.to_vertex_handle(h));
      if ((b - a).norm() > max_edge) {
        target.split_edge(e, 0.5 * (a + b));
        ++report.refine_splits;
      }
    }
  }

  // 4. The covered region cut out.
  const std::vector<VertexHandle> region = target.connected_in_ball(seed, centre, reach);
  FieldCutResult cut =
      cut_by_field(target, field, region, params.cut.snap_fraction, params.cut.tolerance_m);
  report.removed_faces = cut.removed_faces;
  if (cut.loops.size() != 1) {
    change.abort();
    require(false, "paste_patch: new boundary loops of the target", cut.loops.size(),
            "1 (the projected source boundary must bound one disc of the target)");
  }
  std::vector<VertexHandle> hole = std::move(cut.loops.front());
  for (const VertexHandle v : hole) {
    if (cut.contour.count(v.idx()) == 0) {
      change.abort();
      require(false, "paste_patch: hole vertex", v.idx(),
              "a vertex of the cut (the projected source boundary must lie inside the target, "
              "not run off its boundary)");
    }
  }

  // 5. Snapping: equal counts, then the correspondence.
  // The patch's loop in the order that meets the hole's free halfedges: its own boundary order
  // reversed (and reversed again when its faces are).
  std::vector<VertexHandle> sl = sloop;
  std::vector<V3> sq = q;
  if (!reversed) {
    std::reverse(sl.begin(), sl.end());
    std::reverse(sq.begin(), sq.end());
  }
  const auto split_patch_longest = [&]() {
    std::size_t best = 0;
    double best_len = -1.0;
    for (std::size_t i = 0; i < sl.size(); ++i) {
      const double l = (patch.point(sl[(i + 1) % sl.size()]) - patch.point(sl[i])).norm();
      if (l > best_len) {
        best_len = l;
        best = i;
      }
    }
    const std::size_t j = (best + 1) % sl.size();
    const auto e = patch.edge_handle(patch.find_halfedge(sl[best], sl[j]));
    const VertexHandle m = patch.split(e, 0.5 * (patch.point(sl[best]) + patch.point(sl[j])));
    sl.insert(sl.begin() + static_cast<std::ptrdiff_t>(best + 1), m);
    sq.insert(sq.begin() + static_cast<std::ptrdiff_t>(best + 1), 0.5 * (sq[best] + sq[j]));
    ++report.patch_splits;
  };
  while (hole.size() != sl.size()) {
    if (hole.size() < sl.size()) {
      split_longest(target, hole);
      ++report.hole_splits;
      continue;
    }
    std::vector<std::pair<double, std::size_t>> order;
    for (std::size_t i = 0; i < hole.size(); ++i) {
      order.emplace_back((target.point(hole[(i + 1) % hole.size()]) - target.point(hole[i])).norm(),
                         i);
    }
    std::sort(order.begin(), order.end());
    bool collapsed = false;
    for (const auto& [len, i] : order) {
      const std::size_t j = (i + 1) % hole.size();
      const HalfedgeHandle h = mesh.find_halfedge(hole[i], hole[j]);  // keeps hole[j]
      if (target.check_collapse(h, target.point(hole[j])) == MutationCheck::kOk) {
        target.collapse_edge(h, target.point(hole[j]));
        hole.erase(hole.begin() + static_cast<std::ptrdiff_t>(i));
        ++report.hole_collapses;
        collapsed = true;
        break;
      }
    }
    if (!collapsed) {
      split_patch_longest();
    }
  }
  const std::size_t n = hole.size();
  report.loop_vertices = n;
  std::vector<V3> hp(n);
  for (std::size_t i = 0; i < n; ++i) {
    hp[i] = target.point(hole[i]);
  }
  const std::size_t s = best_offset(hp, n, [&](std::size_t k) { return sq[k]; });

  // 6. The patch's vertices and faces, boundary merged with the hole.
  std::vector<VertexHandle> map(patch.n_vertices());
  for (std::size_t i = 0; i < n; ++i) {
    map[static_cast<std::size_t>(sl[(i + s) % n].idx())] = hole[i];
  }
  report.patch_vertices.resize(n_source);
  for (auto v : patch.vertices()) {
    const std::size_t i = static_cast<std::size_t>(v.idx());
    if (!patch.is_boundary(v)) {
      map[i] = target.add_vertex(pasted[i]);
    }
    if (i < n_source) {
      report.patch_vertices[i] = map[i];
    }
  }
  // Faces in breadth-first order from the boundary, so that each new face meets the surface
  // already built along an edge.
  std::vector<FaceHandle> order;
  std::unordered_set<int> queued;
  for (std::size_t i = 0; i < sl.size(); ++i) {
    const HalfedgeHandle h = patch.find_halfedge(sl[(i + 1) % sl.size()], sl[i]);
    const FaceHandle f = patch.face_handle(
        h.is_valid() && patch.is_boundary(h) ? patch.opposite_halfedge_handle(h) : h);
    if (f.is_valid() && queued.insert(f.idx()).second) {
      order.push_back(f);
    }
  }
  for (std::size_t k = 0; k < order.size(); ++k) {
    for (auto g : patch.ff_range(order[k])) {
      if (queued.insert(g.idx()).second) {
        order.push_back(g);
      }
    }
  }
  for (const FaceHandle f : order) {
    std::array<VertexHandle, 3> t;
    std::size_t k = 0;
    for (auto v : patch.fv_range(f)) {
      t[k++] = map[static_cast<std::size_t>(v.idx())];
    }
    if (reversed) {
      std::swap(t[1], t[2]);
    }
    if (!target.add_face(t[0], t[1], t[2]).is_valid()) {
      change.abort();
      throw std::logic_error("paste_patch: the target refused patch face " +
                             std::to_string(f.idx()));
    }
  }

  // 7. The join band smoothed.
  report.seam = hole;
  const BandResult band = smooth_band(target, hole, params.smooth.smooth_rings,
                                      params.smooth.smooth_steps, params.smooth.smooth_time_s);
  report.band_vertices = band.vertices;
  change.commit();
  return report;
}

}  // namespace sb::modeling::flow
