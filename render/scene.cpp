#include "render/scene.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <cstdint>
#include <cmath>
#include <stdexcept>

namespace sb::render {

void validate_part(const MeshData& m, std::size_t first_vertex, std::size_t vertex_count,
                   bool check_indices) {
  if (m.positions.size() % 3 != 0) {
    throw std::invalid_argument("mesh: positions: size " + std::to_string(m.positions.size()) +
                                " is not a multiple of 3");
  }
  const std::size_t n = m.vertex_count();
  if (!m.normals.empty() && m.normals.size() != 3 * n) {
    throw std::invalid_argument("mesh: normals: expected " + std::to_string(3 * n) +
                                " floats, got " + std::to_string(m.normals.size()));
  }
  if (!m.colors.empty() && m.colors.size() != 3 * n) {
    throw std::invalid_argument("mesh: colors: expected " + std::to_string(3 * n) +
                                " floats, got " + std::to_string(m.colors.size()));
  }
  if (!m.scalars.empty() && m.scalars.size() != n) {
    throw std::invalid_argument("mesh: scalars: expected " + std::to_string(n) +
                                " floats, got " + std::to_string(m.scalars.size()));
  }
  if (!m.creases.empty() && m.creases.size() != n) {
    throw std::invalid_argument("mesh: creases: expected " + std::to_string(n) + " floats, got " +
                                std::to_string(m.creases.size()));
  }
  if (m.indices.size() % 3 != 0) {
    throw std::invalid_argument("mesh: indices: size " + std::to_string(m.indices.size()) +
                                " is not a multiple of 3");
  }
  if (check_indices) {
    validate_indices(m, 0, m.indices.size());
  }
  const std::size_t begin = std::min(first_vertex, n);
  const std::size_t end = std::min(n, begin + vertex_count);
  for (std::size_t k = 3 * begin; k < 3 * end; ++k) {
    if (!std::isfinite(m.positions[k])) {
      throw std::invalid_argument("mesh: positions: vertex " + std::to_string(k / 3) +
                                  " is not finite");
    }
  }
}

void validate_indices(const MeshData& m, std::size_t first, std::size_t count) {
  const std::size_t n = m.vertex_count();
  const std::size_t begin = std::min(first, m.indices.size());
  const std::size_t end = std::min(m.indices.size(), begin + count);
  for (std::size_t k = begin; k < end; ++k) {
    const std::uint32_t i = m.indices[k];
    if (i >= n) {
      throw std::invalid_argument("mesh: indices: " + std::to_string(i) + " out of range (" +
                                  std::to_string(n) + " vertices)");
    }
  }
}

void validate(const MeshData& m) { validate_part(m, 0, m.vertex_count(), true); }

namespace {
std::atomic<std::uint64_t> next_revision{1};

void record_change(MeshData& m, MeshChange c) {
  c.from_revision = m.revision;
  c.to_revision = next_revision.fetch_add(1, std::memory_order_relaxed);
  m.revision = c.to_revision;
  if (m.changes.size() >= kMaxMeshChanges) {
    m.changes.erase(m.changes.begin());
  }
  m.changes.push_back(std::move(c));
}
}  // namespace

void mark_changed(MeshData& m) {
  MeshChange c;
  c.vertices.push_back(
      {0, static_cast<std::uint32_t>(std::min<std::size_t>(m.vertex_count(), UINT32_MAX))});
  c.indices_changed = true;
  record_change(m, std::move(c));
}

void mark_changed(MeshData& m, std::uint32_t first_vertex, std::uint32_t vertex_count,
                  bool indices_changed) {
  MeshChange c;
  if (vertex_count > 0) {
    c.vertices.push_back({first_vertex, vertex_count});
  }
  c.indices_changed = indices_changed;
  record_change(m, std::move(c));
}

void mark_changed(MeshData& m, std::vector<ElementRange> vertices,
                  std::vector<ElementRange> indices) {
  MeshChange c;
  c.vertices = std::move(vertices);
  c.indices = std::move(indices);
  record_change(m, std::move(c));
}

void compute_vertex_normals(MeshData& m) {
  const std::size_t n = m.vertex_count();
  std::vector<glm::vec3> acc(n, glm::vec3(0.0F));
  auto p = [&](std::uint32_t i) {
    return glm::vec3(m.positions[3 * i], m.positions[3 * i + 1], m.positions[3 * i + 2]);
  };
  for (std::size_t t = 0; t + 2 < m.indices.size(); t += 3) {
    const std::uint32_t a = m.indices[t];
    const std::uint32_t b = m.indices[t + 1];
    const std::uint32_t c = m.indices[t + 2];
    const glm::vec3 fn = glm::cross(p(b) - p(a), p(c) - p(a));  // length = 2 * area
    acc[a] += fn;
    acc[b] += fn;
    acc[c] += fn;
  }
  m.normals.assign(3 * n, 0.0F);
  for (std::size_t i = 0; i < n; ++i) {
    const float len = glm::length(acc[i]);
    const glm::vec3 nn = len > 0.0F ? acc[i] / len : glm::vec3(0, 0, 1);
    m.normals[3 * i] = nn.x;
    m.normals[3 * i + 1] = nn.y;
    m.normals[3 * i + 2] = nn.z;
  }
}

glm::vec3 facet_normal(const MeshData& m, std::size_t t) {
  const auto p = [&](std::uint32_t i) {
    return glm::vec3(m.positions[3 * i], m.positions[3 * i + 1], m.positions[3 * i + 2]);
  };
  const std::uint32_t a = m.indices[3 * t];
  const std::uint32_t b = m.indices[3 * t + 1];
  const std::uint32_t c = m.indices[3 * t + 2];
  const glm::vec3 ab = p(b) - p(a);
  const glm::vec3 bc = p(c) - p(b);
  const glm::vec3 ca = p(a) - p(c);
  const glm::vec3 n = glm::cross(ab, -ca);
  const float len = glm::length(n);  // twice the area
  const float longest = std::max({glm::dot(ab, ab), glm::dot(bc, bc), glm::dot(ca, ca)});
  // A needle or a cap whose height is under 1/1000 of its longest side (the fans at a
  // latitude-longitude sphere's poles, a sliver a remesher left): its normal is rounding noise.
  const bool sliver = !(len > 1e-3F * longest);
  return sliver || !std::isfinite(len) ? glm::vec3(0.0F) : n / len;
}

void compute_creases(MeshData& m, float angle_rad) {
  const std::size_t nv = m.vertex_count();
  const std::size_t nt = m.triangle_count();
  // The triangles around each vertex (compressed rows): an edge's other triangles are among
  // those around either end.
  std::vector<std::uint32_t> first(nv + 1, 0);
  for (const std::uint32_t i : m.indices) {
    ++first[i + 1];
  }
  for (std::size_t i = 0; i < nv; ++i) {
    first[i + 1] += first[i];
  }
  std::vector<std::uint32_t> around(m.indices.size());
  {
    std::vector<std::uint32_t> fill(first.begin(), first.end() - 1);
    for (std::size_t k = 0; k < m.indices.size(); ++k) {
      around[fill[m.indices[k]]++] = static_cast<std::uint32_t>(k / 3);
    }
  }
  std::vector<glm::vec3> normals(nt);
  for (std::size_t t = 0; t < nt; ++t) {
    normals[t] = facet_normal(m, t);
  }
  const float cos_angle = std::cos(angle_rad);
  m.creases.assign(nv, 0.0F);
  for (std::size_t t = 0; t < nt; ++t) {
    const std::uint32_t* c = &m.indices[3 * t];
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t a = c[k];
      const std::uint32_t b = c[(k + 1) % 3];
      if (a == b || (m.creases[a] > 0.0F && m.creases[b] > 0.0F)) {
        continue;
      }
      // Each pair of triangles on edge ab once: from the lower-numbered one.
      for (std::uint32_t r = first[a]; r < first[a + 1]; ++r) {
        const std::uint32_t u = around[r];
        if (u <= t) {
          continue;
        }
        const std::uint32_t* d = &m.indices[3 * static_cast<std::size_t>(u)];
        if ((d[0] == b || d[1] == b || d[2] == b) && is_crease(normals[t], normals[u], cos_angle)) {
          m.creases[a] = 1.0F;
          m.creases[b] = 1.0F;
          break;
        }
      }
    }
  }
}

MeshData make_sphere(float radius_m, const glm::vec3& centre, const glm::vec3& color,
                     int segments, int rings) {
  if (segments < 3 || rings < 2 || !(radius_m > 0.0F)) {
    throw std::invalid_argument("make_sphere: expected radius > 0, segments >= 3, rings >= 2");
  }
  MeshData m;
  const float pi = 3.14159265358979F;
  for (int r = 0; r <= rings; ++r) {
    const float theta = pi * static_cast<float>(r) / static_cast<float>(rings);
    for (int s = 0; s <= segments; ++s) {
      const float phi = 2.0F * pi * static_cast<float>(s) / static_cast<float>(segments);
      const glm::vec3 n(std::sin(theta) * std::cos(phi), std::cos(theta),
                        -std::sin(theta) * std::sin(phi));
      const glm::vec3 q = centre + radius_m * n;
      m.positions.insert(m.positions.end(), {q.x, q.y, q.z});
      m.normals.insert(m.normals.end(), {n.x, n.y, n.z});
      m.colors.insert(m.colors.end(), {color.r, color.g, color.b});
      m.scalars.push_back(n.y);
    }
  }
  const auto row = static_cast<std::uint32_t>(segments + 1);
  for (std::uint32_t r = 0; r < static_cast<std::uint32_t>(rings); ++r) {
    for (std::uint32_t s = 0; s < static_cast<std::uint32_t>(segments); ++s) {
      const std::uint32_t a = r * row + s;
      const std::uint32_t b = a + row;
      m.indices.insert(m.indices.end(), {a, b, a + 1, a + 1, b, b + 1});
    }
  }
  return m;
}

MeshData make_box(const glm::vec3& h, const glm::vec3& c, const glm::vec3& color) {
  MeshData m;
  const std::array<glm::vec3, 6> normals = {glm::vec3(1, 0, 0), glm::vec3(-1, 0, 0),
                                            glm::vec3(0, 1, 0), glm::vec3(0, -1, 0),
                                            glm::vec3(0, 0, 1), glm::vec3(0, 0, -1)};
  for (const glm::vec3& n : normals) {
    // Two axes spanning the face, chosen so that (u, v, n) is right-handed.
    const glm::vec3 u = std::abs(n.x) > 0.5F ? glm::vec3(0, 1, 0) : glm::vec3(1, 0, 0);
    const glm::vec3 v = glm::cross(n, u);
    const auto base = static_cast<std::uint32_t>(m.vertex_count());
    for (const glm::vec2 k : {glm::vec2(-1, -1), glm::vec2(1, -1), glm::vec2(1, 1),
                              glm::vec2(-1, 1)}) {
      const glm::vec3 q = c + h * (n + k.x * u + k.y * v);
      m.positions.insert(m.positions.end(), {q.x, q.y, q.z});
      m.normals.insert(m.normals.end(), {n.x, n.y, n.z});
      m.colors.insert(m.colors.end(), {color.r, color.g, color.b});
      m.scalars.push_back(0.0F);
    }
    m.indices.insert(m.indices.end(), {base, base + 1, base + 2, base, base + 2, base + 3});
  }
  return m;
}

}  // namespace sb::render
