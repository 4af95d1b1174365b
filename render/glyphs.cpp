#include "render/glyphs.h"

#include <cmath>
#include <glm/gtc/matrix_transform.hpp>
#include <stdexcept>
#include <string>

namespace sb::render {
namespace {

constexpr float kPi = 3.14159265358979F;

// Proportions of an adult hand (metres, unscaled), right hand in the hand frame.
struct FingerShape {
  glm::vec3 base;                 // MCP joint (thumb: CMC)
  float rest_rad;                 // rest direction: rotation about +z from +y
  std::array<float, 3> length_m;  // phalanges, palm outward
  float width_m;
  float thickness_m;
};
constexpr std::array<FingerShape, kGlyphFingers> kFingers = {{
    {{-0.030F, 0.028F, -0.004F}, 0.85F, {0.040F, 0.032F, 0.027F}, 0.020F, 0.018F},  // thumb
    {{-0.027F, 0.100F, 0.0F}, 0.05F, {0.042F, 0.025F, 0.016F}, 0.017F, 0.016F},     // index
    {{-0.009F, 0.100F, 0.0F}, 0.0F, {0.046F, 0.027F, 0.017F}, 0.018F, 0.016F},      // middle
    {{0.009F, 0.098F, 0.0F}, -0.04F, {0.044F, 0.026F, 0.016F}, 0.017F, 0.015F},     // ring
    {{0.027F, 0.093F, 0.0F}, -0.10F, {0.034F, 0.020F, 0.015F}, 0.015F, 0.014F},     // little
}};
constexpr glm::vec3 kPalmHalf{0.040F, 0.050F, 0.013F};
constexpr glm::vec3 kPalmCentre{-0.001F, 0.050F, 0.0F};

// Abduction away from the middle finger: toward -x (positive rotation about z) for the thumb
// and index, toward +x for ring and little.
float abduction_sign(int finger) { return finger <= 1 ? 1.0F : (finger == 2 ? 0.0F : -1.0F); }

glm::mat4 hand_to_world(const HandGlyph& h) {
  glm::mat4 m = h.T_world_hand * glm::scale(glm::mat4(1.0F), glm::vec3(h.scale));
  if (h.left) {
    m = m * glm::scale(glm::mat4(1.0F), glm::vec3(-1.0F, 1.0F, 1.0F));
  }
  return m;
}

void check(const HandGlyph& h) {
  if (!(h.scale > 0.0F && h.scale <= 10.0F)) {
    throw std::invalid_argument("hand glyph: scale = " + std::to_string(h.scale) +
                                ", expected a value in (0, 10]");
  }
  for (int f = 0; f < kGlyphFingers; ++f) {
    for (const float a : h.flexion_rad[static_cast<std::size_t>(f)]) {
      if (!std::isfinite(a)) {
        throw std::invalid_argument("hand glyph: flexion of finger " + std::to_string(f) +
                                    " is not finite");
      }
    }
    if (!std::isfinite(h.abduction_rad[static_cast<std::size_t>(f)])) {
      throw std::invalid_argument("hand glyph: abduction of finger " + std::to_string(f) +
                                  " is not finite");
    }
  }
}

// Walks one finger's joint chain (hand frame), calling part(local_to_hand, phalanx) for each
// phalanx; returns the fingertip in the hand frame.
template <typename Part>
glm::vec3 walk_finger(const HandGlyph& h, int f, Part&& part) {
  const FingerShape& s = kFingers[static_cast<std::size_t>(f)];
  const auto fi = static_cast<std::size_t>(f);
  glm::mat4 m = glm::translate(glm::mat4(1.0F), s.base);
  m = glm::rotate(m, s.rest_rad + abduction_sign(f) * h.abduction_rad[fi], glm::vec3(0, 0, 1));
  if (f == 0) {
    // The thumb's first angle rolls it about its own axis (turning its pad toward the fingers);
    // its metacarpal then carries no flexion, the MCP and IP joints bend the two phalanges.
    m = glm::rotate(m, h.flexion_rad[0][0], glm::vec3(0, 1, 0));
  }
  for (std::size_t j = 0; j < 3; ++j) {
    const float flex = (f == 0 && j == 0) ? 0.0F : h.flexion_rad[fi][j];
    // Curling turns +y toward the palm (-z): a negative rotation about +x.
    m = glm::rotate(m, -flex, glm::vec3(1, 0, 0));
    part(m, j);
    m = glm::translate(m, glm::vec3(0.0F, s.length_m[j], 0.0F));
  }
  return glm::vec3(m * glm::vec4(0, 0, 0, 1));
}

// Appends one vertex; returns its index.
std::uint32_t add_vertex(MeshData& m, const glm::vec3& p, const glm::vec3& n,
                         const glm::vec3& color) {
  m.positions.insert(m.positions.end(), {p.x, p.y, p.z});
  m.normals.insert(m.normals.end(), {n.x, n.y, n.z});
  m.colors.insert(m.colors.end(), {color.r, color.g, color.b});
  m.scalars.push_back(0.0F);
  return static_cast<std::uint32_t>(m.vertex_count() - 1);
}

void fill_to(std::vector<float>& a, std::size_t count, float value) {
  if (a.size() < count) {
    a.resize(count, value);
  }
}

}  // namespace

void append_transformed(MeshData& into, const MeshData& part, const glm::mat4& t) {
  const std::size_t base_n = into.vertex_count();
  const auto base = static_cast<std::uint32_t>(base_n);
  const glm::mat3 linear(t);
  const glm::mat3 normal_matrix = glm::transpose(glm::inverse(linear));
  const bool mirror = glm::determinant(linear) < 0.0F;
  const std::size_t n = part.vertex_count();
  // Keep the optional arrays aligned: either both meshes have one or the missing side is filled.
  const bool normals = !into.normals.empty() || !part.normals.empty();
  const bool colors = !into.colors.empty() || !part.colors.empty();
  const bool scalars = !into.scalars.empty() || !part.scalars.empty();
  if (normals) fill_to(into.normals, 3 * base_n, 0.0F);
  if (colors) fill_to(into.colors, 3 * base_n, 0.8F);
  if (scalars) fill_to(into.scalars, base_n, 0.0F);
  for (std::size_t i = 0; i < n; ++i) {
    const glm::vec3 p(part.positions[3 * i], part.positions[3 * i + 1], part.positions[3 * i + 2]);
    const glm::vec3 q(t * glm::vec4(p, 1.0F));
    into.positions.insert(into.positions.end(), {q.x, q.y, q.z});
    if (normals) {
      glm::vec3 nn(0.0F, 0.0F, 1.0F);
      if (!part.normals.empty()) {
        nn = normal_matrix *
             glm::vec3(part.normals[3 * i], part.normals[3 * i + 1], part.normals[3 * i + 2]);
        const float len = glm::length(nn);
        nn = len > 0.0F ? nn / len : glm::vec3(0.0F, 0.0F, 1.0F);
      }
      into.normals.insert(into.normals.end(), {nn.x, nn.y, nn.z});
    }
    if (colors) {
      if (!part.colors.empty()) {
        into.colors.insert(into.colors.end(), part.colors.begin() + static_cast<std::ptrdiff_t>(3 * i),
                           part.colors.begin() + static_cast<std::ptrdiff_t>(3 * i + 3));
      } else {
        into.colors.insert(into.colors.end(), {0.8F, 0.8F, 0.8F});
      }
    }
    if (scalars) {
      into.scalars.push_back(part.scalars.empty() ? 0.0F : part.scalars[i]);
    }
  }
  for (std::size_t k = 0; k + 2 < part.indices.size(); k += 3) {
    const std::uint32_t a = base + part.indices[k];
    const std::uint32_t b = base + part.indices[k + 1];
    const std::uint32_t c = base + part.indices[k + 2];
    if (mirror) {
      into.indices.insert(into.indices.end(), {a, c, b});
    } else {
      into.indices.insert(into.indices.end(), {a, b, c});
    }
  }
}

MeshData make_cylinder(float radius_m, float length_m, const glm::vec3& color, int segments) {
  if (!(radius_m > 0.0F) || !(length_m > 0.0F) || segments < 3) {
    throw std::invalid_argument("make_cylinder: expected radius > 0, length > 0, segments >= 3");
  }
  MeshData m;
  auto vertex = [&](const glm::vec3& p, const glm::vec3& n) { return add_vertex(m, p, n, color); };
  const auto seg = static_cast<std::uint32_t>(segments);
  const std::uint32_t side = static_cast<std::uint32_t>(m.vertex_count());
  for (std::uint32_t s = 0; s <= seg; ++s) {
    const float a = 2.0F * kPi * static_cast<float>(s) / static_cast<float>(seg);
    const glm::vec3 n(std::cos(a), std::sin(a), 0.0F);
    vertex(radius_m * n, n);
    vertex(radius_m * n + glm::vec3(0, 0, length_m), n);
  }
  for (std::uint32_t s = 0; s < seg; ++s) {
    const std::uint32_t a = side + 2 * s;
    m.indices.insert(m.indices.end(), {a, a + 2, a + 1, a + 1, a + 2, a + 3});
  }
  for (int cap = 0; cap < 2; ++cap) {
    const float z = cap == 0 ? 0.0F : length_m;
    const glm::vec3 n(0.0F, 0.0F, cap == 0 ? -1.0F : 1.0F);
    const std::uint32_t centre = vertex({0.0F, 0.0F, z}, n);
    for (std::uint32_t s = 0; s <= seg; ++s) {
      const float a = 2.0F * kPi * static_cast<float>(s) / static_cast<float>(seg);
      vertex({radius_m * std::cos(a), radius_m * std::sin(a), z}, n);
    }
    for (std::uint32_t s = 0; s < seg; ++s) {
      const std::uint32_t a = centre + 1 + s;
      if (cap == 0) {
        m.indices.insert(m.indices.end(), {centre, a + 1, a});
      } else {
        m.indices.insert(m.indices.end(), {centre, a, a + 1});
      }
    }
  }
  return m;
}

MeshData make_cone(float radius_m, float length_m, const glm::vec3& color, int segments) {
  if (!(radius_m > 0.0F) || !(length_m > 0.0F) || segments < 3) {
    throw std::invalid_argument("make_cone: expected radius > 0, length > 0, segments >= 3");
  }
  MeshData m;
  auto vertex = [&](const glm::vec3& p, const glm::vec3& n) { return add_vertex(m, p, n, color); };
  const auto seg = static_cast<std::uint32_t>(segments);
  // Side normals lean back toward the apex: (cos a, sin a, -r/L) normalised.
  const float lean = -radius_m / length_m;
  for (std::uint32_t s = 0; s <= seg; ++s) {
    const float a = 2.0F * kPi * static_cast<float>(s) / static_cast<float>(seg);
    const glm::vec3 n = glm::normalize(glm::vec3(std::cos(a), std::sin(a), lean));
    vertex({0.0F, 0.0F, 0.0F}, n);
    vertex({radius_m * std::cos(a), radius_m * std::sin(a), length_m}, n);
  }
  for (std::uint32_t s = 0; s < seg; ++s) {
    const std::uint32_t a = 2 * s;
    m.indices.insert(m.indices.end(), {a, a + 3, a + 1});
  }
  const glm::vec3 up(0.0F, 0.0F, 1.0F);
  const std::uint32_t centre = vertex({0.0F, 0.0F, length_m}, up);
  for (std::uint32_t s = 0; s <= seg; ++s) {
    const float a = 2.0F * kPi * static_cast<float>(s) / static_cast<float>(seg);
    vertex({radius_m * std::cos(a), radius_m * std::sin(a), length_m}, up);
  }
  for (std::uint32_t s = 0; s < seg; ++s) {
    const std::uint32_t a = centre + 1 + s;
    m.indices.insert(m.indices.end(), {centre, a, a + 1});
  }
  return m;
}

MeshData make_hand_glyph(const HandGlyph& h) {
  check(h);
  const glm::mat4 to_world = hand_to_world(h);
  MeshData m;
  append_transformed(m, make_box(kPalmHalf, kPalmCentre, h.color), to_world);
  for (int f = 0; f < kGlyphFingers; ++f) {
    const FingerShape& s = kFingers[static_cast<std::size_t>(f)];
    walk_finger(h, f, [&](const glm::mat4& local, std::size_t j) {
      // Each phalanx a little shorter than its bone so that neighbours do not overlap when bent.
      const float len = s.length_m[j];
      const float taper = 1.0F - 0.08F * static_cast<float>(j);
      const glm::vec3 half(0.5F * s.width_m * taper, 0.46F * len, 0.5F * s.thickness_m * taper);
      append_transformed(m, make_box(half, {0.0F, 0.5F * len, 0.0F}, h.color), to_world * local);
    });
  }
  return m;
}

std::array<glm::vec3, kGlyphFingers> hand_glyph_fingertips(const HandGlyph& h) {
  check(h);
  const glm::mat4 to_world = hand_to_world(h);
  std::array<glm::vec3, kGlyphFingers> tips{};
  for (int f = 0; f < kGlyphFingers; ++f) {
    const glm::vec3 tip = walk_finger(h, f, [](const glm::mat4&, std::size_t) {});
    tips[static_cast<std::size_t>(f)] = glm::vec3(to_world * glm::vec4(tip, 1.0F));
  }
  return tips;
}

MeshData make_cursor_glyph(const glm::vec3& position, float radius_m, const glm::vec3& color) {
  if (!(radius_m > 0.0F)) {
    throw std::invalid_argument("cursor glyph: radius = " + std::to_string(radius_m) +
                                ", expected > 0");
  }
  MeshData m = make_sphere(radius_m, position, color, 24, 12);
  const float bar = radius_m / 6.0F;
  const float reach = 2.0F * radius_m;
  append_transformed(m, make_box({reach, bar, bar}, position, color), glm::mat4(1.0F));
  append_transformed(m, make_box({bar, reach, bar}, position, color), glm::mat4(1.0F));
  append_transformed(m, make_box({bar, bar, reach}, position, color), glm::mat4(1.0F));
  return m;
}

MeshData make_tool_glyph(const ToolGlyph& t) {
  if (!(t.length_m > 0.0F) || !(t.radius_m > 0.0F) ||
      (t.kind == ToolKind::kRake && !(t.width_m > 0.0F))) {
    throw std::invalid_argument("tool glyph: expected length, radius (and rake width) > 0");
  }
  MeshData m;
  const glm::mat4& w = t.T_world_tool;
  auto at_z = [&](float z) { return w * glm::translate(glm::mat4(1.0F), glm::vec3(0, 0, z)); };
  switch (t.kind) {
    case ToolKind::kStylus: {
      const float tip = std::min(0.2F * t.length_m, 4.0F * t.radius_m);
      append_transformed(m, make_cone(t.radius_m, tip, t.color), w);
      append_transformed(m, make_cylinder(t.radius_m, t.length_m - tip, t.color), at_z(tip));
      break;
    }
    case ToolKind::kDrill:
      append_transformed(m, make_cylinder(t.radius_m, t.length_m, t.color), w);
      break;
    case ToolKind::kSphere:
      append_transformed(m, make_sphere(t.radius_m, {0, 0, 0}, t.color, 32, 16), w);
      if (t.length_m > t.radius_m) {
        append_transformed(m, make_cylinder(t.radius_m / 3.0F, t.length_m - t.radius_m, t.color),
                           at_z(t.radius_m));
      }
      break;
    case ToolKind::kRake: {
      // The blade: its lower (cutting) edge on the x axis, 0.3 of the length tall, 3 mm thick.
      const float height = 0.3F * t.length_m;
      append_transformed(m,
                         make_box({0.5F * t.width_m, 0.0015F, 0.5F * height},
                                  {0.0F, 0.0F, 0.5F * height}, t.color),
                         w);
      for (const float x : {-0.5F * t.width_m, 0.5F * t.width_m}) {
        const glm::mat4 handle = w * glm::translate(glm::mat4(1.0F), glm::vec3(x, 0.0F, height));
        append_transformed(m, make_cylinder(t.radius_m, t.length_m - height, t.color), handle);
      }
      break;
    }
  }
  return m;
}

}  // namespace sb::render
