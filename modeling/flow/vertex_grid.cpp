#include "modeling/flow/vertex_grid.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace sb::modeling::flow {

namespace {
constexpr int kRange = 1 << 20;
}

VertexGrid::VertexGrid(double cell_size_m) : cell_(cell_size_m) {
  if (!(cell_size_m > 0.0) || !std::isfinite(cell_size_m)) {
    throw std::invalid_argument("vertex grid cell size: expected a finite value > 0, got " +
                                std::to_string(cell_size_m));
  }
}

bool VertexGrid::contains(int v) const {
  return v >= 0 && static_cast<std::size_t>(v) < key_of_.size() &&
         key_of_[static_cast<std::size_t>(v)] != kAbsent;
}

Eigen::Vector3i VertexGrid::cell_of(const Eigen::Vector3d& p) const {
  Eigen::Vector3i c;
  for (int i = 0; i < 3; ++i) {
    const double f = std::floor(p[i] / cell_);
    c[i] = static_cast<int>(std::clamp(f, -static_cast<double>(kRange - 1),
                                       static_cast<double>(kRange - 1)));
  }
  return c;
}

std::uint64_t VertexGrid::key(const Eigen::Vector3i& c) {
  const auto u = [](int x) { return static_cast<std::uint64_t>(x + kRange) & 0x1FFFFFu; };
  return (u(c.x()) << 42) | (u(c.y()) << 21) | u(c.z());
}

Eigen::Vector3i VertexGrid::cell_of_vertex(int v) const {
  const std::uint64_t k = key_of_[static_cast<std::size_t>(v)];
  const auto coord = [](std::uint64_t u) { return static_cast<int>(u & 0x1FFFFFu) - kRange; };
  return {coord(k >> 42), coord(k >> 21), coord(k)};
}

VertexGrid::Block& VertexGrid::block_for_insert(std::uint64_t bkey) {
  if (2 * (blocks_ + 1) > slot_key_.size()) {
    // Grow to keep the table at most half full (the only allocation besides new blocks and
    // growing cell lists).
    const std::size_t size = std::max<std::size_t>(64, 2 * slot_key_.size());
    std::vector<std::uint64_t> keys(size, kAbsent);
    std::vector<std::unique_ptr<Block>> blocks(size);
    int shift = 64;
    while ((std::size_t{1} << (64 - shift)) < size) {
      --shift;
    }
    slot_shift_ = shift;
    for (std::size_t i = 0; i < slot_key_.size(); ++i) {
      if (slot_key_[i] != kAbsent) {
        std::size_t j = home_slot(slot_key_[i]);
        while (keys[j] != kAbsent) {
          j = (j + 1) & (size - 1);
        }
        keys[j] = slot_key_[i];
        blocks[j] = std::move(slot_block_[i]);
      }
    }
    slot_key_ = std::move(keys);
    slot_block_ = std::move(blocks);
  }
  const std::size_t mask = slot_key_.size() - 1;
  std::size_t i = home_slot(bkey);
  while (slot_key_[i] != kAbsent) {
    if (slot_key_[i] == bkey) {
      return *slot_block_[i];
    }
    i = (i + 1) & mask;
  }
  slot_key_[i] = bkey;
  slot_block_[i] = std::make_unique<Block>();
  ++blocks_;
  return *slot_block_[i];
}

std::vector<int>& VertexGrid::cell_list_for_insert(std::uint64_t cell_key) {
  const auto coord = [](std::uint64_t u) { return static_cast<int>(u & 0x1FFFFFu) - kRange; };
  const Eigen::Vector3i c(coord(cell_key >> 42), coord(cell_key >> 21), coord(cell_key));
  return block_for_insert(block_key(c)).cells[cell_in_block(c)];
}

void VertexGrid::insert(int v, const Eigen::Vector3d& p) {
  const auto i = static_cast<std::size_t>(v);
  if (i >= key_of_.size()) {
    key_of_.resize(std::max(i + 1, key_of_.size() + key_of_.size() / 4 + 1024), kAbsent);
  }
  const Eigen::Vector3i c = cell_of(p);
  if (filed_lo_.x() > filed_hi_.x()) {  // the first since clear()
    filed_lo_ = filed_hi_ = c;
  } else {
    filed_lo_ = filed_lo_.cwiseMin(c);
    filed_hi_ = filed_hi_.cwiseMax(c);
  }
  const std::uint64_t k = key(c);
  key_of_[i] = k;
  cell_list_for_insert(k).push_back(v);
  ++count_;
}

void VertexGrid::remove(int v) {
  if (!contains(v)) {
    return;
  }
  const auto i = static_cast<std::size_t>(v);
  const Eigen::Vector3i c = cell_of_vertex(v);
  auto& bucket = find_block(block_key(c))->cells[cell_in_block(c)];
  const auto pos = std::find(bucket.begin(), bucket.end(), v);
  *pos = bucket.back();
  bucket.pop_back();
  key_of_[i] = kAbsent;
  --count_;
}

void VertexGrid::move(int v, const Eigen::Vector3d& p) {
  if (contains(v) && key_of_[static_cast<std::size_t>(v)] == key(cell_of(p))) {
    return;
  }
  remove(v);
  insert(v, p);
}

void VertexGrid::reserve(std::size_t n) {
  if (key_of_.size() < n) {
    key_of_.resize(n, kAbsent);
  }
}

void VertexGrid::clear() {
  slot_key_.clear();
  slot_block_.clear();
  blocks_ = 0;
  slot_shift_ = 64;
  std::fill(key_of_.begin(), key_of_.end(), kAbsent);  // keep the table's size (reserve)
  count_ = 0;
  filed_lo_ = Eigen::Vector3i::Constant(1);
  filed_hi_ = Eigen::Vector3i::Constant(0);
}

}  // namespace sb::modeling::flow
