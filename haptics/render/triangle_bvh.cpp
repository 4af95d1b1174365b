#include "haptics/render/triangle_bvh.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace sb::haptics::render {
namespace {

constexpr std::uint32_t kLeafSize = 4;
constexpr int kMaxDepth = 48;
thread_local std::size_t t_visits = 0;

// Segment a + t d, t in [0, t_max], against the box; slab test.
bool hits_box(const Eigen::Vector3d& a, const Eigen::Vector3d& inv_d, double t_max,
              const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) noexcept {
  double t0 = 0.0;
  double t1 = t_max;
  for (int i = 0; i < 3; ++i) {
    double ta = (lo[i] - a[i]) * inv_d[i];
    double tb = (hi[i] - a[i]) * inv_d[i];
    if (ta > tb) {
      std::swap(ta, tb);
    }
    // NaN (0 * inf) when the segment lies in the slab's plane: treat as inside.
    if (!std::isnan(ta)) {
      t0 = std::max(t0, ta);
    }
    if (!std::isnan(tb)) {
      t1 = std::min(t1, tb);
    }
    if (t0 > t1) {
      return false;
    }
  }
  return true;
}

// The vertices of a flat x, y, z array, in double.
template <class Real>
std::vector<Eigen::Vector3d> points(std::span<const Real> xyz) {
  if (xyz.size() % 3 != 0 || xyz.empty()) {
    throw std::invalid_argument("triangle mesh: vertex array size " + std::to_string(xyz.size()) +
                                ", expected a multiple of 3 > 0");
  }
  std::vector<Eigen::Vector3d> v(xyz.size() / 3);
  for (std::size_t i = 0; i < v.size(); ++i) {
    v[i] = Eigen::Vector3d(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]);
  }
  return v;
}

}  // namespace

TriangleBvh::TriangleBvh(std::span<const double> vertices_xyz,
                         std::span<const std::uint32_t> triangles)
    : v_(points(vertices_xyz)), tri_(triangles.begin(), triangles.end()) {
  build();
}

TriangleBvh::TriangleBvh(std::span<const float> vertices_xyz,
                         std::span<const std::uint32_t> triangles)
    : v_(points(vertices_xyz)), tri_(triangles.begin(), triangles.end()) {
  build();
}

void TriangleBvh::build() {
  if (tri_.empty() || tri_.size() % 3 != 0) {
    throw std::invalid_argument("triangle mesh: index array size " + std::to_string(tri_.size()) +
                                ", expected a multiple of 3 > 0");
  }
  for (std::size_t i = 0; i < tri_.size(); ++i) {
    if (tri_[i] >= v_.size()) {
      throw std::invalid_argument("triangle mesh: triangles[" + std::to_string(i) + "] = " +
                                  std::to_string(tri_[i]) + ", expected < " +
                                  std::to_string(v_.size()));
    }
  }
  for (std::size_t i = 0; i < v_.size(); ++i) {
    if (!v_[i].allFinite()) {
      throw std::invalid_argument("triangle mesh: vertex " + std::to_string(i) +
                                  " is not finite, expected finite coordinates");
    }
  }
  const std::size_t n = tri_.size() / 3;
  order_.resize(n);
  centroid_.resize(n);
  for (std::uint32_t t = 0; t < n; ++t) {
    order_[t] = t;
    centroid_[t] = (v_[tri_[3 * t]] + v_[tri_[3 * t + 1]] + v_[tri_[3 * t + 2]]) / 3.0;
  }
  nodes_.reserve(2 * n / kLeafSize + 2);
  build_node(0, static_cast<std::uint32_t>(n), 0);
  centroid_.clear();
  centroid_.shrink_to_fit();
}

std::uint32_t TriangleBvh::build_node(std::uint32_t first, std::uint32_t count, int depth) {
  const auto index = static_cast<std::uint32_t>(nodes_.size());
  nodes_.push_back({});
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo;
  Eigen::Vector3d clo = lo;
  Eigen::Vector3d chi = hi;
  for (std::uint32_t i = first; i < first + count; ++i) {
    const std::uint32_t t = order_[i];
    for (int k = 0; k < 3; ++k) {
      lo = lo.cwiseMin(v_[tri_[3 * t + k]]);
      hi = hi.cwiseMax(v_[tri_[3 * t + k]]);
    }
    clo = clo.cwiseMin(centroid_[t]);
    chi = chi.cwiseMax(centroid_[t]);
  }
  nodes_[index].lo = lo;
  nodes_[index].hi = hi;
  if (count <= kLeafSize || depth >= kMaxDepth) {
    nodes_[index].first = first;
    nodes_[index].count = count;
    return index;
  }
  int axis = 0;
  (chi - clo).maxCoeff(&axis);
  const std::uint32_t half = count / 2;
  std::nth_element(order_.begin() + first, order_.begin() + first + half,
                   order_.begin() + first + count, [&](std::uint32_t a, std::uint32_t b) {
                     return centroid_[a][axis] < centroid_[b][axis];
                   });
  build_node(first, half, depth + 1);
  const std::uint32_t right = build_node(first + half, count - half, depth + 1);
  nodes_[index].first = right;
  nodes_[index].count = 0;
  return index;
}

Eigen::Vector3d TriangleBvh::triangle_normal(std::uint32_t t) const noexcept {
  const Eigen::Vector3d& a = v_[tri_[3 * t]];
  const Eigen::Vector3d& b = v_[tri_[3 * t + 1]];
  const Eigen::Vector3d& c = v_[tri_[3 * t + 2]];
  return (b - a).cross(c - a).normalized();
}

template <class Visit>
void TriangleBvh::traverse(const Eigen::Vector3d& a, const Eigen::Vector3d& d, double t_max,
                           Visit&& visit) const noexcept {
  const Eigen::Vector3d inv_d = d.cwiseInverse();
  std::uint32_t stack[2 * kMaxDepth + 8];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node& node = nodes_[stack[--top]];
    ++t_visits;
    if (!hits_box(a, inv_d, t_max, node.lo, node.hi)) {
      continue;
    }
    if (node.count > 0) {
      for (std::uint32_t i = node.first; i < node.first + node.count; ++i) {
        t_max = visit(order_[i], t_max);
      }
    } else {
      const auto self = static_cast<std::uint32_t>(&node - nodes_.data());
      stack[top++] = node.first;
      stack[top++] = self + 1;
    }
  }
}

SegmentHit TriangleBvh::first_front_hit(const Eigen::Vector3d& a,
                                        const Eigen::Vector3d& b) const noexcept {
  t_visits = 0;
  SegmentHit best;
  const Eigen::Vector3d d = b - a;
  if (!(d.squaredNorm() > 0.0) || !a.allFinite() || !b.allFinite()) {
    return best;
  }
  traverse(a, d, 1.0, [&](std::uint32_t t, double t_max) {
    const Eigen::Vector3d& p0 = v_[tri_[3 * t]];
    const Eigen::Vector3d e1 = v_[tri_[3 * t + 1]] - p0;
    const Eigen::Vector3d e2 = v_[tri_[3 * t + 2]] - p0;
    const Eigen::Vector3d n = e1.cross(e2);
    const double facing = d.dot(n);
    if (facing >= 0.0) {
      return t_max;  // back face or parallel
    }
    // Moller-Trumbore, with closed edges so that a segment through a shared edge or vertex
    // hits one of its triangles.
    const Eigen::Vector3d pv = d.cross(e2);
    const double det = e1.dot(pv);
    const double inv = 1.0 / det;
    const Eigen::Vector3d tv = a - p0;
    const double u = tv.dot(pv) * inv;
    constexpr double kEdge = 1e-12;
    if (u < -kEdge || u > 1.0 + kEdge) {
      return t_max;
    }
    const Eigen::Vector3d qv = tv.cross(e1);
    const double v = d.dot(qv) * inv;
    if (v < -kEdge || u + v > 1.0 + kEdge) {
      return t_max;
    }
    const double tt = e2.dot(qv) * inv;
    if (tt < 0.0 || tt > t_max) {
      return t_max;
    }
    best.hit = true;
    best.t = tt;
    best.triangle = t;
    best.normal = n.normalized();
    return tt;
  });
  if (best.hit) {
    best.point = a + d * best.t;
  }
  return best;
}

bool TriangleBvh::inside(const Eigen::Vector3d& p) const noexcept {
  // A ray in an irrational direction to avoid edges; count every crossing.
  const Eigen::Vector3d dir = Eigen::Vector3d(0.5773502691896257, 0.5773912691896257,
                                              0.5772502691896257).normalized();
  Eigen::Vector3d lo = nodes_[0].lo;
  Eigen::Vector3d hi = nodes_[0].hi;
  const double len = (hi - lo).norm() * 2.0 + (p - lo).norm() + 1.0;
  const Eigen::Vector3d d = dir * len;
  int crossings = 0;
  traverse(p, d, 1.0, [&](std::uint32_t t, double t_max) {
    const Eigen::Vector3d& p0 = v_[tri_[3 * t]];
    const Eigen::Vector3d e1 = v_[tri_[3 * t + 1]] - p0;
    const Eigen::Vector3d e2 = v_[tri_[3 * t + 2]] - p0;
    const Eigen::Vector3d pv = d.cross(e2);
    const double det = e1.dot(pv);
    if (std::abs(det) < 1e-300) {
      return t_max;
    }
    const double inv = 1.0 / det;
    const Eigen::Vector3d tv = p - p0;
    const double u = tv.dot(pv) * inv;
    if (u < 0.0 || u > 1.0) {
      return t_max;
    }
    const Eigen::Vector3d qv = tv.cross(e1);
    const double v = d.dot(qv) * inv;
    if (v < 0.0 || u + v > 1.0) {
      return t_max;
    }
    const double tt = e2.dot(qv) * inv;
    if (tt >= 0.0 && tt <= 1.0) {
      ++crossings;
    }
    return t_max;
  });
  return (crossings & 1) != 0;
}

std::size_t TriangleBvh::last_visits() noexcept { return t_visits; }

}  // namespace sb::haptics::render
