#include "modeling/flow/collision.h"

#include <time.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "modeling/flow/curvature.h"

namespace sb::modeling::flow {

namespace {

using V3 = Eigen::Vector3d;

double thread_cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
}

std::uint64_t pair_key(VertexHandle a, VertexHandle b) {
  return (static_cast<std::uint64_t>(static_cast<std::uint32_t>(a.idx())) << 32) |
         static_cast<std::uint32_t>(b.idx());
}

// Scratch of the ring search: marks valid when equal to the epoch, so no clearing per search.
struct RingScratch {
  PagedArray<std::uint32_t> mark;  // paged (mutation.h): only the searched pages are allocated
  std::uint32_t epoch = 0;
  std::vector<VertexHandle> frontier, next;
};
thread_local RingScratch g_rings;

// Vertex normals computed at most once per query (each vertex is a candidate of many probes).
// Paged (mutation.h): a query near a few thousand vertices touches a few pages of a
// million-vertex mesh, not a million stamps and normals.
struct NormalCache {
  struct Entry {
    std::uint32_t stamp = 0;
    V3 normal = V3::Zero();
  };
  PagedArray<Entry> entries;
  std::uint32_t epoch = 0;
  void next() {
    if (++epoch == 0) {
      entries.reset();
      epoch = 1;
    }
  }
  const V3& get(const TriMesh& mesh, VertexHandle v) {
    Entry& e = entries.at(static_cast<std::size_t>(v.idx()));
    if (e.stamp != epoch) {
      e.stamp = epoch;
      e.normal = vertex_normal(mesh, v);
    }
    return e.normal;
  }
};
thread_local NormalCache g_normals;

}  // namespace

CollisionParams resolve(const CollisionParams& params, const RemeshParams& remesh) {
  CollisionParams p = params;
  if (!(p.radius_m > 0.0)) {
    p.radius_m = remesh.max_edge_m;
  }
  if (!(p.radius_m > 0.0) || !std::isfinite(p.radius_m)) {
    throw std::invalid_argument("collision radius_m = " + std::to_string(p.radius_m) +
                                ": expected a finite length > 0 (or remesh.max_edge_m > 0)");
  }
  if (p.neighbour_rings <= 0) {
    if (!(remesh.min_edge_m > 0.0)) {
      throw std::invalid_argument("collision neighbour_rings: remesh.min_edge_m = " +
                                  std::to_string(remesh.min_edge_m) +
                                  ": expected > 0 to derive the ring count");
    }
    p.neighbour_rings = 2 * static_cast<int>(std::ceil(p.radius_m / remesh.min_edge_m)) + 2;
  }
  if (!(p.max_normal_dot >= -1.0 && p.max_normal_dot <= 1.0)) {
    throw std::invalid_argument("collision max_normal_dot = " + std::to_string(p.max_normal_dot) +
                                ": expected a cosine in [-1, 1]");
  }
  return p;
}

bool within_rings(const TriMesh& mesh, VertexHandle a, VertexHandle b, int rings) {
  if (a == b) {
    return true;
  }
  RingScratch& s = g_rings;
  if (++s.epoch == 0) {
    s.mark.reset();
    s.epoch = 1;
  }
  s.frontier.assign(1, a);
  s.mark.at(static_cast<std::size_t>(a.idx())) = s.epoch;
  for (int ring = 0; ring < rings && !s.frontier.empty(); ++ring) {
    s.next.clear();
    for (const VertexHandle v : s.frontier) {
      for (auto w : mesh.vv_range(v)) {
        if (w == b) {
          return true;
        }
        auto& m = s.mark.at(static_cast<std::size_t>(w.idx()));
        if (m != s.epoch) {
          m = s.epoch;
          s.next.push_back(w);
        }
      }
    }
    std::swap(s.frontier, s.next);
  }
  return false;
}

namespace {

// A bound on the normals of a set of vertices (those of a grid cell, or its probes): every
// normal n of the set with n != 0 is within the angle a of the axis (cos_a = min axis . n > 0).
// Two cones whose axes make the angle t bound the dot product of any two of their normals from
// below by cos(t + a1 + a2) (triangle inequality on the sphere; when t + a1 + a2 <= pi), so a
// pair of cells with t + a1 + a2 below acos(max_normal_dot) holds no pair that passes the
// normal test: such cells are skipped without a distance test. A zero normal dots to exactly 0
// with anything, so it passes the test only when max_normal_dot > 0: it is left out of the cone
// otherwise and makes the cone unbounded then (as does a non-finite normal).
struct NormalCone {
  V3 axis = V3::Zero();
  double cos_a = 1.0, sin_a = 0.0;  // of the half-angle a
  bool unbounded = false;  // no useful bound: the cell is always tested
  bool empty = true;       // no normal that can pass the test: the cell is never tested
};

template <class Normals, class Range>
NormalCone normal_cone(Normals&& normal_of, const Range& vertices, double max_normal_dot) {
  NormalCone cone;
  V3 sum = V3::Zero();
  for (const auto v : vertices) {
    const V3& n = normal_of(v);
    if (!n.allFinite()) {
      cone.unbounded = true;
      return cone;
    }
    if (n.x() == 0.0 && n.y() == 0.0 && n.z() == 0.0) {
      if (max_normal_dot > 0.0) {
        cone.unbounded = true;
        return cone;
      }
      continue;
    }
    sum += n;
    cone.empty = false;
  }
  if (cone.empty) {
    return cone;
  }
  const double l = sum.norm();
  if (!(l > 0.0)) {
    cone.unbounded = true;
    return cone;
  }
  cone.axis = sum / l;
  // The cosine and the sine of the widest normal's angle, each from its own product (a sine
  // from sqrt(1 - cos^2) would lose half its digits for the nearly parallel normals of a smooth
  // cell, more than the test's margin).
  double cos_a = 1.0, sin_a = 0.0;
  for (const auto v : vertices) {
    const V3& n = normal_of(v);
    if (n.x() != 0.0 || n.y() != 0.0 || n.z() != 0.0) {
      cos_a = std::min(cos_a, cone.axis.dot(n));
      sin_a = std::max(sin_a, cone.axis.cross(n).norm());
    }
  }
  if (!(cos_a > 0.0)) {  // half-angle of 90 deg or more: no use bounding it
    cone.unbounded = true;
    return cone;
  }
  cone.cos_a = std::min(cos_a, 1.0);
  cone.sin_a = std::min(sin_a, 1.0);
  return cone;
}

// The test of the cells around one probe cell against the cone of its probes. With
// G = acos(max_normal_dot) - 1e-6 and g = G - a_p, a cell's normals cannot face the probes'
// when a_q <= g (sin(g - a_q) >= 0) and axis_p . axis_q > cos(g - a_q): then t < g - a_q, so
// t + a_p + a_q < G. Everything is sines and cosines (G's once per query): one dot product per
// pair of cells. The 1e-6 rad margin exceeds what rounding can add to the angles (about 1e-8
// rad, where the cosine of a near-zero angle is compared) and keeps the bound above
// max_normal_dot by far more than the rounding of the dot products it stands for.
class FacingTest {
 public:
  FacingTest(const NormalCone& probes, double cos_big_g, double sin_big_g) : probes_(probes) {
    if (probes.empty) {
      never_ = true;
      return;
    }
    cos_g_ = cos_big_g * probes.cos_a + sin_big_g * probes.sin_a;
    sin_g_ = sin_big_g * probes.cos_a - cos_big_g * probes.sin_a;
    always_ = probes.unbounded || !(sin_g_ >= 0.0);  // g < 0: every cell may face
  }
  bool never() const { return never_; }
  bool may_face(const NormalCone& q) const {
    if (never_ || q.empty) {
      return false;
    }
    if (always_ || q.unbounded || !(sin_g_ * q.cos_a - cos_g_ * q.sin_a >= 0.0)) {
      return true;  // a_q > g
    }
    return !(probes_.axis.dot(q.axis) > cos_g_ * q.cos_a + sin_g_ * q.sin_a);
  }

 private:
  const NormalCone& probes_;
  bool never_ = false, always_ = false;
  double cos_g_ = 1.0, sin_g_ = 0.0;
};

// Per-vertex marks of one query: probes, vertices whose cell was done, and the ring
// neighbourhood of the probe being tested. Valid when equal to the current epoch, so nothing is
// cleared per query; all buffers are reused, so a query allocates nothing in steady state.
struct QueryScratch {
  PagedArray<std::uint32_t> probe, cell_done, ring;  // paged (mutation.h)
  std::uint32_t epoch = 0, ring_epoch = 0;
  std::vector<VertexHandle> cell_probes, frontier, next;
  std::vector<std::pair<std::uint64_t, int>> cells;  // probe cells: (order key, a probe in it)
  std::vector<int> cand;  // candidate index q, or -q - 1 when q is a probe
  std::vector<double> cx, cy, cz, d2;
  std::vector<std::uint32_t> hits;
  std::vector<V3> cell_lo;              // lower corner of each gathered cell
  std::vector<std::size_t> cell_begin;  // its first candidate (one more entry at the end)
  // Direct-mapped cache of the grid's buckets for one query: neighbouring cells share most of
  // their stencils, so each cell's hash-map lookup (several cache misses on a large mesh) is
  // done about once per query instead of once per stencil it appears in.
  static constexpr std::size_t kBucketSlots = 8192;
  std::vector<std::uint64_t> slot_key = std::vector<std::uint64_t>(kBucketSlots, 0);
  std::vector<std::uint32_t> slot_epoch = std::vector<std::uint32_t>(kBucketSlots, 0);
  std::vector<const std::vector<int>*> slot_bucket =
      std::vector<const std::vector<int>*>(kBucketSlots, nullptr);
  // The normal cone of each cached cell's vertices, computed when first asked for: an index
  // into cones (kNoCone before), which holds only the cones of this query's non-empty cells.
  static constexpr std::uint32_t kNoCone = ~std::uint32_t{0};
  std::vector<std::uint32_t> slot_cone = std::vector<std::uint32_t>(kBucketSlots, kNoCone);
  std::vector<NormalCone> cones;
  // The slot of a cell (its bucket: slot_bucket[slot], nullptr when the cell is empty).
  std::size_t slot_of(const VertexGrid& grid, const Eigen::Vector3i& c) {
    const auto u = [](int v) { return static_cast<std::uint64_t>(v + (1 << 20)) & 0x1FFFFFu; };
    const std::uint64_t key = (u(c.x()) << 42) | (u(c.y()) << 21) | u(c.z());
    const std::size_t slot = static_cast<std::size_t>((key * 0x9E3779B97F4A7C15ull) >> 51);
    if (slot_epoch[slot] != epoch || slot_key[slot] != key) {
      slot_epoch[slot] = epoch;
      slot_key[slot] = key;
      slot_bucket[slot] = grid.bucket(c);
      slot_cone[slot] = kNoCone;
    }
    return slot;
  }
  const std::vector<int>* bucket(const VertexGrid& grid, const Eigen::Vector3i& c) {
    return slot_bucket[slot_of(grid, c)];
  }
  void start() {
    if (++epoch == 0) {
      probe.reset();
      cell_done.reset();
      std::fill(slot_epoch.begin(), slot_epoch.end(), 0);
      epoch = 1;
    }
  }
  // Stamps every vertex within `rings` edge rings of a (a included): the same set for which
  // within_rings(a, ., rings) is true, computed once per probe instead of once per candidate.
  void stamp_rings(const TriMesh& mesh, VertexHandle a, int rings) {
    if (++ring_epoch == 0) {
      ring.reset();
      ring_epoch = 1;
    }
    frontier.assign(1, a);
    ring.at(static_cast<std::size_t>(a.idx())) = ring_epoch;
    for (int k = 0; k < rings && !frontier.empty(); ++k) {
      next.clear();
      for (const VertexHandle v : frontier) {
        for (auto w : mesh.vv_range(v)) {
          auto& m = ring.at(static_cast<std::size_t>(w.idx()));
          if (m != ring_epoch) {
            m = ring_epoch;
            next.push_back(w);
          }
        }
      }
      std::swap(frontier, next);
    }
  }
};
thread_local QueryScratch g_query;

}  // namespace

void find_collisions(const MeshEditor& editor, const std::vector<VertexHandle>& probe,
                     const CollisionParams& params, std::vector<CollisionPair>& out) {
  out.clear();
  const TriMesh& mesh = editor.mesh();
  const VertexGrid& grid = editor.grid();
  const double r = params.radius_m;
  const double r2 = r * r;
  QueryScratch& s = g_query;
  s.start();
  s.cones.clear();
  NormalCache& normals = g_normals;
  normals.next();
  for (const VertexHandle p : probe) {
    if (!mesh.status(p).deleted()) {
      s.probe.at(static_cast<std::size_t>(p.idx())) = s.epoch;
    }
  }
  const auto is_probe = [&](int v) { return s.probe.get(static_cast<std::size_t>(v)) == s.epoch; };
  const OpenMesh::Vec3d* pts = mesh.points();
  // Every vertex within r of a point lies in the cells within k of the point's cell (the same
  // cells a ball query of radius r would visit, or a superset of them).
  const int k = std::max(1, static_cast<int>(std::ceil(r / grid.cell_size())));
  // G of FacingTest: no pair of normals within G of each other can pass the normal test.
  const double big_g = std::acos(std::clamp(params.max_normal_dot, -1.0, 1.0)) - 1e-6;
  const double cos_big_g = std::cos(big_g), sin_big_g = std::sin(big_g);
  // The cells holding probes, each once, visited in lexicographic order (z, y, x; x fastest)
  // rather than in the probes' order: neighbouring cells share most of their stencils, and on a
  // mesh whose vertex order follows space (a scanned or generated grid) their vertices, so each
  // cell's buckets, points and cached normals are still in cache when the next one asks. The
  // pairs found do not depend on the order (each cell is processed once, the tests of a pair
  // of cells are symmetric, the output is sorted).
  s.cells.clear();
  for (const VertexHandle seed : probe) {
    const auto seed_i = static_cast<std::size_t>(seed.idx());
    if (s.probe.get(seed_i) != s.epoch || s.cell_done.get(seed_i) == s.epoch) {
      continue;
    }
    const Eigen::Vector3i c = grid.cell_of_vertex(seed.idx());
    for (const int v : *s.bucket(grid, c)) {
      s.cell_done.at(static_cast<std::size_t>(v)) = s.epoch;
    }
    const auto u = [](int v) { return static_cast<std::uint64_t>(v + (1 << 20)) & 0x1FFFFFu; };
    s.cells.emplace_back((u(c.z()) << 42) | (u(c.y()) << 21) | u(c.x()), seed.idx());
  }
  std::sort(s.cells.begin(), s.cells.end());
  for (const auto& [order_key, seed_idx] : s.cells) {
    (void)order_key;
    // One cell at a time: its probes, and the buckets of the cells around it.
    const Eigen::Vector3i c = grid.cell_of_vertex(seed_idx);
    const std::vector<int>* own = s.bucket(grid, c);
    s.cell_probes.clear();
    for (const int v : *own) {
      if (is_probe(v)) {
        s.cell_probes.push_back(VertexHandle(v));
      }
    }
    const auto normal_of = [&](auto v) -> const V3& { return normals.get(mesh, VertexHandle(v)); };
    const NormalCone probe_cone = normal_cone(normal_of, s.cell_probes, params.max_normal_dot);
    const FacingTest facing(probe_cone, cos_big_g, sin_big_g);
    if (facing.never()) {
      continue;  // no probe of the cell can pass the normal test with anything
    }
    // The candidates of the cell's probes (all vertices of the cells around it), gathered into
    // contiguous arrays once, cell by cell, so that the distance test over them is a tight loop
    // and a probe skips whole cells farther than r from it.
    s.cand.clear();
    s.cx.clear();
    s.cy.clear();
    s.cz.clear();
    s.cell_lo.clear();
    s.cell_begin.clear();
    const double cell = grid.cell_size();
    for (int x = -k; x <= k; ++x) {
      for (int y = -k; y <= k; ++y) {
        for (int z = -k; z <= k; ++z) {
          const Eigen::Vector3i nc = c + Eigen::Vector3i(x, y, z);
          const std::size_t slot = s.slot_of(grid, nc);
          const std::vector<int>* b = s.slot_bucket[slot];
          if (b == nullptr) {
            continue;
          }
          // Cells whose normals cannot face the probes' (all of one smooth sheet): no pair
          // of them passes the normal test, so none is gathered or measured.
          if (s.slot_cone[slot] == QueryScratch::kNoCone) {
            s.slot_cone[slot] = static_cast<std::uint32_t>(s.cones.size());
            s.cones.push_back(normal_cone(normal_of, *b, params.max_normal_dot));
          }
          if (!facing.may_face(s.cones[s.slot_cone[slot]])) {
            continue;
          }
          // A pair of two probes is tested once: from the cell at a lexicographically
          // positive offset of the other's (a cell holding a probe is always processed), and
          // within one cell from its lower index (such a candidate carries -q - 1).
          const bool own_cell = x == 0 && y == 0 && z == 0;
          const bool before = x < 0 || (x == 0 && (y < 0 || (y == 0 && z < 0)));
          s.cell_lo.push_back(nc.cast<double>() * cell);
          s.cell_begin.push_back(s.cand.size());
          for (const int q : *b) {
            int code = q;
            if (is_probe(q)) {
              if (before) {
                continue;
              }
              code = own_cell ? -q - 1 : q;
            }
            const auto& pq = pts[q];
            s.cand.push_back(code);
            s.cx.push_back(pq[0]);
            s.cy.push_back(pq[1]);
            s.cz.push_back(pq[2]);
          }
        }
      }
    }
    s.cell_begin.push_back(s.cand.size());
    s.hits.resize(s.cand.size());
    s.d2.resize(s.cand.size());
    for (const VertexHandle p : s.cell_probes) {
      const auto& pp = pts[p.idx()];
      const double px = pp[0], py = pp[1], pz = pp[2];
      const double* cx = s.cx.data();
      const double* cy = s.cy.data();
      const double* cz = s.cz.data();
      double* d2 = s.d2.data();
      std::uint32_t* hits = s.hits.data();
      std::size_t n_hits = 0;
      for (std::size_t ci = 0; ci + 1 < s.cell_begin.size(); ++ci) {
        // Squared distance from p to the cell's box (a slack of 1e-9 cell for the rounding of
        // floor(p / cell) at the faces): beyond r, no vertex of the cell can collide with p.
        const V3& lo = s.cell_lo[ci];
        const double slack = 1e-9 * cell;
        const auto gap = [&](double v, double l) {
          return std::max({0.0, l - slack - v, v - (l + cell + slack)});
        };
        const double gx = gap(px, lo.x()), gy = gap(py, lo.y()), gz = gap(pz, lo.z());
        if (gx * gx + gy * gy + gz * gz >= r2) {
          continue;
        }
        const std::size_t j1 = s.cell_begin[ci + 1];
        for (std::size_t j = s.cell_begin[ci]; j < j1; ++j) {
          const double dx = cx[j] - px, dy = cy[j] - py, dz = cz[j] - pz;
          d2[j] = dx * dx + dy * dy + dz * dz;
          hits[n_hits] = static_cast<std::uint32_t>(j);
          n_hits += d2[j] < r2 ? 1u : 0u;  // branch-free compaction: most candidates miss
        }
      }
      bool rings_stamped = false;
      for (std::size_t h = 0; h < n_hits; ++h) {
        const std::size_t j = hits[h];
        const int code = s.cand[j];
        const int qi = code >= 0 ? code : -code - 1;
        if (qi == p.idx() || (code < 0 && qi < p.idx())) {
          continue;
        }
        const VertexHandle q(qi);
        const double dot = normals.get(mesh, p).dot(normals.get(mesh, q));
        if (!(dot < params.max_normal_dot)) {
          continue;
        }
        if (!rings_stamped) {
          s.stamp_rings(mesh, p, params.neighbour_rings);
          rings_stamped = true;
        }
        if (s.ring.get(static_cast<std::size_t>(qi)) == s.ring_epoch) {
          continue;
        }
        const VertexHandle a = p.idx() < qi ? p : q;
        const VertexHandle b = p.idx() < qi ? q : p;
        out.push_back({a, b, std::sqrt(d2[j]), dot});
      }
    }
  }
  // An order that depends on neither the probe order nor the grid's hashing.
  std::sort(out.begin(), out.end(), [](const CollisionPair& x, const CollisionPair& y) {
    return pair_key(x.a, x.b) < pair_key(y.a, y.b);
  });
}

std::vector<CollisionPair> find_collisions(const MeshEditor& editor,
                                           const std::vector<VertexHandle>& probe,
                                           const CollisionParams& params) {
  std::vector<CollisionPair> out;
  find_collisions(editor, probe, params, out);
  return out;
}

std::vector<CollisionPair> find_all_collisions(const MeshEditor& editor,
                                               const CollisionParams& params) {
  std::vector<VertexHandle> all;
  all.reserve(editor.mesh().n_vertices());
  for (auto v : editor.mesh().vertices()) {
    all.push_back(v);
  }
  return find_collisions(editor, all, params);
}

CollisionTracker::CollisionTracker(CollisionParams resolved_params) : params_(resolved_params) {
  if (!(params_.radius_m > 0.0) || params_.neighbour_rings <= 0) {
    throw std::invalid_argument(
        "CollisionTracker: expected resolved parameters (radius_m > 0, neighbour_rings > 0), got "
        "radius_m = " + std::to_string(params_.radius_m) +
        ", neighbour_rings = " + std::to_string(params_.neighbour_rings));
  }
}

std::size_t CollisionTracker::detect_and_freeze(MeshEditor& editor,
                                                const std::vector<VertexHandle>& probe) {
  const double t0 = thread_cpu_ms();
  std::vector<VertexHandle> moving;
  moving.reserve(probe.size());
  for (const VertexHandle v : probe) {
    if (!editor.is_frozen(v)) {
      moving.push_back(v);
    }
  }
  const auto found = find_collisions(editor, moving, params_);
  detect_ms_ += thread_cpu_ms() - t0;
  return add(editor, found);
}

std::size_t CollisionTracker::add(MeshEditor& editor, const std::vector<CollisionPair>& pairs) {
  std::size_t added = 0;
  for (const CollisionPair& c : pairs) {
    if (!keys_.insert(pair_key(c.a, c.b)).second) {
      continue;
    }
    pairs_.push_back(c);
    for (const VertexHandle v : {c.a, c.b}) {
      if (!editor.is_frozen(v)) {
        editor.set_frozen(v, true);
        frozen_.push_back(v);
      }
    }
    ++added;
    ++total_;
  }
  return added;
}

std::vector<CollisionPair> CollisionTracker::pending(const MeshEditor& editor) const {
  std::vector<CollisionPair> out;
  for (const CollisionPair& c : pairs_) {
    if (!editor.mesh().status(c.a).deleted() && !editor.mesh().status(c.b).deleted()) {
      out.push_back(c);
    }
  }
  return out;
}

void CollisionTracker::release(MeshEditor& editor) {
  for (const VertexHandle v : frozen_) {
    if (static_cast<std::size_t>(v.idx()) < editor.mesh().n_vertices() &&
        !editor.mesh().status(v).deleted()) {
      editor.set_frozen(v, false);
    }
  }
  frozen_.clear();
  pairs_.clear();
  keys_.clear();
}

}  // namespace sb::modeling::flow
