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
  std::vector<std::uint32_t> mark;
  std::uint32_t epoch = 0;
  std::vector<VertexHandle> frontier, next;
};
thread_local RingScratch g_rings;

// Vertex normals computed at most once per query (each vertex is a candidate of many probes).
struct NormalCache {
  std::vector<std::uint32_t> stamp;
  std::vector<V3> normal;
  std::uint32_t epoch = 0;
  void next(std::size_t n) {
    if (stamp.size() < n) {
      stamp.resize(n + n / 4 + 16, 0);
      normal.resize(stamp.size());
    }
    if (++epoch == 0) {
      std::fill(stamp.begin(), stamp.end(), 0);
      epoch = 1;
    }
  }
  const V3& get(const TriMesh& mesh, VertexHandle v) {
    const auto i = static_cast<std::size_t>(v.idx());
    if (stamp[i] != epoch) {
      stamp[i] = epoch;
      normal[i] = vertex_normal(mesh, v);
    }
    return normal[i];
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
  if (s.mark.size() < mesh.n_vertices()) {
    s.mark.resize(mesh.n_vertices() + mesh.n_vertices() / 4 + 16, 0);
  }
  if (++s.epoch == 0) {
    std::fill(s.mark.begin(), s.mark.end(), 0);
    s.epoch = 1;
  }
  s.frontier.assign(1, a);
  s.mark[static_cast<std::size_t>(a.idx())] = s.epoch;
  for (int ring = 0; ring < rings && !s.frontier.empty(); ++ring) {
    s.next.clear();
    for (const VertexHandle v : s.frontier) {
      for (auto w : mesh.vv_range(v)) {
        if (w == b) {
          return true;
        }
        auto& m = s.mark[static_cast<std::size_t>(w.idx())];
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

std::vector<CollisionPair> find_collisions(const MeshEditor& editor,
                                           const std::vector<VertexHandle>& probe,
                                           const CollisionParams& params) {
  const TriMesh& mesh = editor.mesh();
  const double r = params.radius_m;
  const double r2 = r * r;
  std::vector<CollisionPair> out;
  std::unordered_set<std::uint64_t> seen;
  NormalCache& normals = g_normals;
  normals.next(mesh.n_vertices());
  for (const VertexHandle p : probe) {
    if (mesh.status(p).deleted()) {
      continue;
    }
    const V3 pp = editor.point(p);
    editor.grid().for_each_candidate(pp, r, [&](int qi) {
      const VertexHandle q(qi);
      if (q == p) {
        return;
      }
      const double d2 = (editor.point(q) - pp).squaredNorm();
      if (d2 >= r2) {
        return;
      }
      const double dot = normals.get(mesh, p).dot(normals.get(mesh, q));
      if (!(dot < params.max_normal_dot)) {
        return;
      }
      const VertexHandle a = p.idx() < q.idx() ? p : q;
      const VertexHandle b = p.idx() < q.idx() ? q : p;
      const std::uint64_t key = pair_key(a, b);
      if (seen.count(key) != 0) {
        return;
      }
      if (within_rings(mesh, p, q, params.neighbour_rings)) {
        return;
      }
      seen.insert(key);
      out.push_back({a, b, std::sqrt(d2), dot});
    });
  }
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
