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

const std::vector<int>* VertexGrid::bucket(const Eigen::Vector3i& cell) const {
  const auto it = cells_.find(key(cell));
  return it == cells_.end() ? nullptr : &it->second;
}

void VertexGrid::insert(int v, const Eigen::Vector3d& p) {
  const auto i = static_cast<std::size_t>(v);
  if (i >= key_of_.size()) {
    key_of_.resize(std::max(i + 1, key_of_.size() + key_of_.size() / 4 + 1024), kAbsent);
  }
  const std::uint64_t k = key(cell_of(p));
  key_of_[i] = k;
  cells_[k].push_back(v);
  ++count_;
}

void VertexGrid::remove(int v) {
  if (!contains(v)) {
    return;
  }
  const auto i = static_cast<std::size_t>(v);
  auto it = cells_.find(key_of_[i]);
  auto& bucket = it->second;
  const auto pos = std::find(bucket.begin(), bucket.end(), v);
  *pos = bucket.back();
  bucket.pop_back();
  if (bucket.empty()) {
    cells_.erase(it);
  }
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
  cells_.clear();
  std::fill(key_of_.begin(), key_of_.end(), kAbsent);  // keep the table's size (reserve)
  count_ = 0;
}

}  // namespace sb::modeling::flow
