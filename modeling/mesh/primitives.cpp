#include "modeling/mesh/primitives.h"

#include <array>
#include <cmath>
#include <map>
#include <numbers>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace sb::modeling {
namespace {

using VH = TriMesh::VertexHandle;

void require(bool ok, const std::string& what) {
  if (!ok) {
    throw std::invalid_argument(what);
  }
}

void finish(TriMesh& mesh) {
  mesh.update_face_normals();
  mesh.update_vertex_normals();
}

}  // namespace

TriMesh make_icosphere(double radius, int subdivisions, const Eigen::Vector3d& centre) {
  require(radius > 0.0 && std::isfinite(radius), "icosphere radius: expected > 0");
  require(subdivisions >= 0 && subdivisions <= 9, "icosphere subdivisions: expected 0..9");

  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<Eigen::Vector3d> pts = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0},
                                      {0, -1, t}, {0, 1, t}, {0, -1, -t}, {0, 1, -t},
                                      {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  for (auto& p : pts) {
    p.normalize();
  }
  std::vector<std::array<int, 3>> tris = {
      {0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
      {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
      {3, 8, 9},  {4, 9, 5},  {2, 4, 11}, {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};

  for (int level = 0; level < subdivisions; ++level) {
    std::map<std::pair<int, int>, int> midpoint;
    auto mid = [&](int a, int b) {
      const auto key = std::minmax(a, b);
      auto it = midpoint.find(key);
      if (it != midpoint.end()) {
        return it->second;
      }
      pts.push_back((pts[static_cast<std::size_t>(a)] + pts[static_cast<std::size_t>(b)]).normalized());
      const int idx = static_cast<int>(pts.size()) - 1;
      midpoint.emplace(key, idx);
      return idx;
    };
    std::vector<std::array<int, 3>> next;
    next.reserve(tris.size() * 4);
    for (const auto& f : tris) {
      const int ab = mid(f[0], f[1]);
      const int bc = mid(f[1], f[2]);
      const int ca = mid(f[2], f[0]);
      next.push_back({f[0], ab, ca});
      next.push_back({f[1], bc, ab});
      next.push_back({f[2], ca, bc});
      next.push_back({ab, bc, ca});
    }
    tris = std::move(next);
  }

  TriMesh mesh;
  std::vector<VH> vh;
  vh.reserve(pts.size());
  for (const auto& p : pts) {
    vh.push_back(mesh.add_vertex(to_om(centre + radius * p)));
  }
  for (const auto& f : tris) {
    mesh.add_face(vh[static_cast<std::size_t>(f[0])], vh[static_cast<std::size_t>(f[1])],
                  vh[static_cast<std::size_t>(f[2])]);
  }
  finish(mesh);
  return mesh;
}

TriMesh make_torus(double major_radius, double minor_radius, int major_segments,
                   int minor_segments) {
  require(major_radius > minor_radius && minor_radius > 0.0,
          "torus radii: expected major > minor > 0");
  require(major_segments >= 3 && minor_segments >= 3, "torus segments: expected >= 3 each");
  TriMesh mesh;
  const double two_pi = 2.0 * std::numbers::pi;
  std::vector<VH> vh(static_cast<std::size_t>(major_segments * minor_segments));
  auto index = [&](int i, int j) {
    return static_cast<std::size_t>(((i + major_segments) % major_segments) * minor_segments +
                                    (j + minor_segments) % minor_segments);
  };
  for (int i = 0; i < major_segments; ++i) {
    const double u = two_pi * i / major_segments;
    for (int j = 0; j < minor_segments; ++j) {
      const double v = two_pi * j / minor_segments;
      const double rr = major_radius + minor_radius * std::cos(v);
      vh[index(i, j)] = mesh.add_vertex({rr * std::cos(u), minor_radius * std::sin(v),
                                         -rr * std::sin(u)});
    }
  }
  for (int i = 0; i < major_segments; ++i) {
    for (int j = 0; j < minor_segments; ++j) {
      const VH a = vh[index(i, j)];
      const VH b = vh[index(i + 1, j)];
      const VH c = vh[index(i + 1, j + 1)];
      const VH d = vh[index(i, j + 1)];
      mesh.add_face(a, b, c);
      mesh.add_face(a, c, d);
    }
  }
  finish(mesh);
  return mesh;
}

TriMesh make_box(const Eigen::Vector3d& min, const Eigen::Vector3d& max, int n) {
  require((max - min).minCoeff() > 0.0, "box: expected max > min on every axis");
  require(n >= 1 && n <= 1024, "box subdivisions: expected 1..1024");
  TriMesh mesh;
  // Vertices on the box surface are shared between faces through a map on lattice coordinates.
  std::map<std::array<int, 3>, VH> lattice;
  auto vertex = [&](std::array<int, 3> c) {
    auto it = lattice.find(c);
    if (it != lattice.end()) {
      return it->second;
    }
    Eigen::Vector3d p;
    for (int k = 0; k < 3; ++k) {
      p[k] = min[k] + (max[k] - min[k]) * c[static_cast<std::size_t>(k)] / n;
    }
    const VH v = mesh.add_vertex(to_om(p));
    lattice.emplace(c, v);
    return v;
  };
  // For each axis and side, a grid over the other two axes, wound so that normals point out.
  for (int axis = 0; axis < 3; ++axis) {
    const int u_axis = (axis + 1) % 3;
    const int v_axis = (axis + 2) % 3;
    for (int side = 0; side < 2; ++side) {
      for (int i = 0; i < n; ++i) {
        for (int j = 0; j < n; ++j) {
          auto at = [&](int du, int dv) {
            std::array<int, 3> c{};
            c[static_cast<std::size_t>(axis)] = side * n;
            c[static_cast<std::size_t>(u_axis)] = i + du;
            c[static_cast<std::size_t>(v_axis)] = j + dv;
            return vertex(c);
          };
          const VH a = at(0, 0), b = at(1, 0), c = at(1, 1), d = at(0, 1);
          if (side == 1) {
            mesh.add_face(a, b, c);
            mesh.add_face(a, c, d);
          } else {
            mesh.add_face(a, c, b);
            mesh.add_face(a, d, c);
          }
        }
      }
    }
  }
  finish(mesh);
  return mesh;
}

TriMesh make_open_cylinder(double radius, double height, int segments, int rings) {
  require(radius > 0.0 && height > 0.0, "cylinder: expected radius > 0 and height > 0");
  require(segments >= 3 && rings >= 1, "cylinder: expected segments >= 3 and rings >= 1");
  TriMesh mesh;
  const double two_pi = 2.0 * std::numbers::pi;
  std::vector<VH> vh;
  for (int r = 0; r <= rings; ++r) {
    const double y = height * r / rings;
    for (int s = 0; s < segments; ++s) {
      const double a = two_pi * s / segments;
      vh.push_back(mesh.add_vertex({radius * std::cos(a), y, -radius * std::sin(a)}));
    }
  }
  auto at = [&](int r, int s) {
    return vh[static_cast<std::size_t>(r * segments + (s % segments))];
  };
  for (int r = 0; r < rings; ++r) {
    for (int s = 0; s < segments; ++s) {
      mesh.add_face(at(r, s), at(r, s + 1), at(r + 1, s + 1));
      mesh.add_face(at(r, s), at(r + 1, s + 1), at(r + 1, s));
    }
  }
  finish(mesh);
  return mesh;
}

TriMesh make_grid(double x0, double x1, double z0, double z1, int nx, int nz, double y) {
  require(x1 > x0 && z1 > z0 && nx >= 1 && nz >= 1, "grid: expected x1 > x0, z1 > z0, n >= 1");
  TriMesh mesh;
  std::vector<VH> vh;
  for (int j = 0; j <= nz; ++j) {
    for (int i = 0; i <= nx; ++i) {
      vh.push_back(mesh.add_vertex({x0 + (x1 - x0) * i / nx, y, z0 + (z1 - z0) * j / nz}));
    }
  }
  auto at = [&](int i, int j) { return vh[static_cast<std::size_t>(j * (nx + 1) + i)]; };
  for (int j = 0; j < nz; ++j) {
    for (int i = 0; i < nx; ++i) {
      // Wound so that the normal is +y.
      mesh.add_face(at(i, j), at(i, j + 1), at(i + 1, j + 1));
      mesh.add_face(at(i, j), at(i + 1, j + 1), at(i + 1, j));
    }
  }
  finish(mesh);
  return mesh;
}

void append_mesh(TriMesh& a, const TriMesh& b) {
  std::vector<VH> map(b.n_vertices());
  for (const auto v : b.vertices()) {
    map[v.idx()] = a.add_vertex(b.point(v));
  }
  for (const auto f : b.faces()) {
    std::vector<VH> fv;
    for (const auto v : b.fv_range(f)) {
      fv.push_back(map[static_cast<std::size_t>(v.idx())]);
    }
    a.add_face(fv);
  }
  finish(a);
}

}  // namespace sb::modeling
