// A bounding-volume hierarchy over a triangle mesh given as plain arrays (haptics knows no
// modeling types): vertex positions as x, y, z triples and triangles as index triples. Queries
// cost O(log n): first front-face hit along a segment, and whether a point is inside a closed
// mesh (ray parity).
//
// Threading: build once (any thread, allocates); the queries are const, never allocate and may
// run on the haptic loop thread, from any number of threads at once.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <span>
#include <vector>

namespace sb::haptics::render {

struct SegmentHit {
  bool hit = false;
  double t = 0.0;  // along the segment, [0, 1]
  std::uint32_t triangle = 0;
  Eigen::Vector3d point = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();  // unit, outward (counter-clockwise winding)
};

class TriangleBvh {
 public:
  // Throws std::invalid_argument for sizes that are not multiples of 3, indices out of range,
  // non-finite vertices, or an empty mesh.
  TriangleBvh(std::span<const double> vertices_xyz, std::span<const std::uint32_t> triangles);
  TriangleBvh(std::span<const float> vertices_xyz, std::span<const std::uint32_t> triangles);

  // First hit of the segment a -> b with a triangle facing it (the segment enters the
  // triangle from its outer side). Back faces are ignored so that a point inside can leave.
  SegmentHit first_front_hit(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const noexcept;
  // Parity of crossings of a ray from p (closed meshes only).
  bool inside(const Eigen::Vector3d& p) const noexcept;

  std::size_t triangle_count() const noexcept { return tri_.size() / 3; }
  const Eigen::Vector3d& vertex(std::uint32_t i) const noexcept { return v_[i]; }
  Eigen::Vector3d triangle_normal(std::uint32_t t) const noexcept;
  // Nodes visited by the last query on this thread (for tests of the index's efficiency).
  static std::size_t last_visits() noexcept;

 private:
  struct Node {
    Eigen::Vector3d lo;
    Eigen::Vector3d hi;
    std::uint32_t first = 0;  // leaf: first triangle in order_; inner: right child index
    std::uint32_t count = 0;  // leaf: number of triangles; inner: 0
  };
  void build();
  std::uint32_t build_node(std::uint32_t first, std::uint32_t count, int depth);
  template <class Visit>
  void traverse(const Eigen::Vector3d& a, const Eigen::Vector3d& d, double t_max, Visit&& visit) const noexcept;

  std::vector<Eigen::Vector3d> v_;
  std::vector<std::uint32_t> tri_;
  std::vector<std::uint32_t> order_;
  std::vector<Eigen::Vector3d> centroid_;
  std::vector<Node> nodes_;
};

}  // namespace sb::haptics::render
