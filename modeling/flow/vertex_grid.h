// Uniform grid hash of mesh vertices: the spatial index the mutation layer keeps consistent with
// every vertex move, split, collapse and undo, so that tools find the vertices near a point (the
// grab support, a stroke's blobs, a primitive) without scanning a million-vertex mesh.
//
// The grid stores vertex indices only; positions stay in the mesh. A ball query returns the
// candidates of the cells the ball's bounding box overlaps; MeshEditor::vertices_in_ball filters
// them by distance.
//
// Threading: owned by the simulation thread together with its mesh.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <unordered_map>
#include <vector>

namespace sb::modeling::flow {

class VertexGrid {
 public:
  // cell_size_m > 0 and finite, else std::invalid_argument.
  explicit VertexGrid(double cell_size_m);

  double cell_size() const { return cell_; }
  std::size_t size() const { return count_; }
  bool contains(int v) const;

  // insert: v must not be in the grid; remove: no-op when absent; move: insert when absent.
  void insert(int v, const Eigen::Vector3d& p);
  void remove(int v);
  void move(int v, const Eigen::Vector3d& p);
  void clear();
  // Sizes the per-vertex table for vertex indices below n (avoids growth during an edit).
  void reserve(std::size_t n);

  // Calls fn(int v) for every vertex in the cells overlapping the box [c - r, c + r].
  template <class Fn>
  void for_each_candidate(const Eigen::Vector3d& c, double r, Fn&& fn) const {
    const Eigen::Vector3i lo = cell_of(c - Eigen::Vector3d::Constant(r));
    const Eigen::Vector3i hi = cell_of(c + Eigen::Vector3d::Constant(r));
    for (int x = lo.x(); x <= hi.x(); ++x) {
      for (int y = lo.y(); y <= hi.y(); ++y) {
        for (int z = lo.z(); z <= hi.z(); ++z) {
          const auto it = cells_.find(key({x, y, z}));
          if (it == cells_.end()) {
            continue;
          }
          for (const int v : it->second) {
            fn(v);
          }
        }
      }
    }
  }

  // Cell coordinates of a point (floor(p / cell)), clamped to the key range (+-2^20 cells).
  Eigen::Vector3i cell_of(const Eigen::Vector3d& p) const;

  // Cell-wise access for queries that walk cells rather than balls (collision.h): the cell a
  // vertex is filed under (v must be in the grid) and the vertices of a cell (nullptr when the
  // cell is empty). A bucket stays valid until the next insert, remove or move.
  Eigen::Vector3i cell_of_vertex(int v) const;
  const std::vector<int>* bucket(const Eigen::Vector3i& cell) const;

 private:
  static std::uint64_t key(const Eigen::Vector3i& c);
  static constexpr std::uint64_t kAbsent = ~std::uint64_t{0};

  double cell_;
  std::size_t count_ = 0;
  std::unordered_map<std::uint64_t, std::vector<int>> cells_;
  std::vector<std::uint64_t> key_of_;  // per vertex index; kAbsent when not in the grid
};

}  // namespace sb::modeling::flow
