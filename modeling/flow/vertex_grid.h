// Uniform grid hash of mesh vertices: the spatial index the mutation layer keeps consistent with
// every vertex move, split, collapse and undo, so that tools find the vertices near a point (the
// grab support, a stroke's blobs, a primitive) without scanning a million-vertex mesh.
//
// The grid stores vertex indices only; positions stay in the mesh. A ball query returns the
// candidates of the cells the ball's bounding box overlaps; MeshEditor::vertices_in_ball filters
// them by distance.
//
// Layout. Cells are grouped in blocks of 4 x 4 x 4; the blocks live in a flat open-addressing
// hash table (linear probing, power-of-two size) and each holds its 64 cells' vertex lists in
// place. A query walks neighbouring cells, which mostly share a block: one hash probe per block
// instead of a node-based map's several cache misses per cell, and an empty cell costs a load
// from a block already in cache. Blocks and cells are never given back before clear(): a cell
// that empties keeps its (empty) list, so an edit moving vertices back and forth allocates
// nothing once its cells have been seen.
//
// Threading: owned by the simulation thread together with its mesh.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <memory>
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

  // Calls fn(int v) for every vertex in the cells overlapping the box [c - r, c + r]. Only the
  // cells within the box of every cell a vertex was ever filed under are walked, so that a huge
  // ball (a tool swept across kilometres) costs the occupied cells, not 2^21 per axis.
  template <class Fn>
  void for_each_candidate(const Eigen::Vector3d& c, double r, Fn&& fn) const {
    const Eigen::Vector3i lo = cell_of(c - Eigen::Vector3d::Constant(r)).cwiseMax(filed_lo_);
    const Eigen::Vector3i hi = cell_of(c + Eigen::Vector3d::Constant(r)).cwiseMin(filed_hi_);
    for (int x = lo.x(); x <= hi.x(); ++x) {
      for (int y = lo.y(); y <= hi.y(); ++y) {
        for (int z = lo.z(); z <= hi.z(); ++z) {
          const std::vector<int>* b = bucket({x, y, z});
          if (b == nullptr) {
            continue;
          }
          for (const int v : *b) {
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
  const std::vector<int>* bucket(const Eigen::Vector3i& cell) const {
    const Block* b = find_block(block_key(cell));
    if (b == nullptr) {
      return nullptr;
    }
    const std::vector<int>& list = b->cells[cell_in_block(cell)];
    return list.empty() ? nullptr : &list;
  }

 private:
  static constexpr int kBlockShift = 2;  // blocks of 4^3 cells
  static constexpr std::size_t kBlockCells = std::size_t{1} << (3 * kBlockShift);
  struct Block {
    std::vector<int> cells[kBlockCells];
  };

  static std::uint64_t key(const Eigen::Vector3i& c);
  static std::uint64_t block_key(const Eigen::Vector3i& c) {
    // Arithmetic shifts (C++20): floor division of the cell coordinates by the block size.
    return key({c.x() >> kBlockShift, c.y() >> kBlockShift, c.z() >> kBlockShift});
  }
  static std::size_t cell_in_block(const Eigen::Vector3i& c) {
    constexpr int m = (1 << kBlockShift) - 1;
    return static_cast<std::size_t>(((c.x() & m) << (2 * kBlockShift)) |
                                    ((c.y() & m) << kBlockShift) | (c.z() & m));
  }
  std::size_t home_slot(std::uint64_t bkey) const {
    return static_cast<std::size_t>((bkey * 0x9E3779B97F4A7C15ull) >> slot_shift_);
  }
  // The block of a key, nullptr when absent (private: the grid's own writes go through it).
  Block* find_block(std::uint64_t bkey) const {
    if (slot_key_.empty()) {
      return nullptr;
    }
    const std::size_t mask = slot_key_.size() - 1;
    for (std::size_t i = home_slot(bkey);; i = (i + 1) & mask) {
      if (slot_key_[i] == bkey) {
        return slot_block_[i].get();
      }
      if (slot_key_[i] == kAbsent) {
        return nullptr;
      }
    }
  }
  Block& block_for_insert(std::uint64_t bkey);
  std::vector<int>& cell_list_for_insert(std::uint64_t cell_key);
  static constexpr std::uint64_t kAbsent = ~std::uint64_t{0};

  double cell_;
  std::size_t count_ = 0;
  // The box of the cells vertices were filed under since the last clear() (empty: lo > hi).
  Eigen::Vector3i filed_lo_ = Eigen::Vector3i::Constant(1);
  Eigen::Vector3i filed_hi_ = Eigen::Vector3i::Constant(0);
  // The block table: keys (kAbsent where free) and the blocks, parallel; never more than half
  // full. A block is owned through a pointer so that growing the table moves no vertex list.
  std::vector<std::uint64_t> slot_key_;
  std::vector<std::unique_ptr<Block>> slot_block_;
  std::size_t blocks_ = 0;
  int slot_shift_ = 64;
  std::vector<std::uint64_t> key_of_;  // per vertex index: its cell's key; kAbsent when absent
};

}  // namespace sb::modeling::flow
