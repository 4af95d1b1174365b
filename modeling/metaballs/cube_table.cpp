#include "modeling/metaballs/cube_table.h"

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <bit>
#include <stdexcept>
#include <vector>

namespace sb::modeling::metaballs::cube_table {

namespace {

Eigen::Vector3d corner_position(int c) {
  return {static_cast<double>(c & 1), static_cast<double>((c >> 1) & 1),
          static_cast<double>((c >> 2) & 1)};
}

int edge_between(int c0, int c1) {
  for (int e = 0; e < 12; ++e) {
    const int s = kEdgeStartCorner[e];
    const int t = s | (1 << kEdgeDirection[e]);
    if ((s == c0 && t == c1) || (s == c1 && t == c0)) {
      return e;
    }
  }
  throw std::logic_error("cube_table: corners are not adjacent");
}

// Bit f set for the two faces edge e lies on.
int edge_faces(int e) {
  const int s = kEdgeStartCorner[e];
  const int dir = kEdgeDirection[e];
  int mask = 0;
  for (int axis = 0; axis < 3; ++axis) {
    if (axis == dir) {
      continue;
    }
    const int side = (s >> axis) & 1;
    mask |= 1 << (2 * axis + side);
  }
  return mask;
}

Eigen::Vector3d edge_midpoint(int e) {
  const int s = kEdgeStartCorner[e];
  return 0.5 * (corner_position(s) + corner_position(s | (1 << kEdgeDirection[e])));
}

struct Tables {
  std::array<std::array<int, 4>, 6> faces{};
  std::array<std::uint8_t, 256> ambiguous{};
  // Per configuration, one case per subset of its ambiguous faces (the joined bits of the other
  // faces are ignored), in the order of compress_joined: 1 KB of offsets and about 900 cases
  // instead of 256 * 64 (1.5 MB read at random, a TLB miss per cell).
  std::array<std::uint16_t, 256> offset{};
  std::vector<Case> cases;
};

Case build_case(const Tables& t, int config, int joined) {
  std::array<int, 12> next;
  next.fill(-1);
  std::array<int, 12> prev;
  prev.fill(-1);
  auto inside = [config](int c) { return ((config >> c) & 1) != 0; };
  auto add_segment = [&](int f, int e1, int e2, int c) {
    // Orient so that the in-face direction from inside to outside, N, satisfies
    // ((p2 - p1) x N) . n_face > 0 (the patch lies on the inner side of the face).
    const int axis = f / 2;
    Eigen::Vector3d n = Eigen::Vector3d::Zero();
    n[axis] = (f % 2) != 0 ? 1.0 : -1.0;
    const Eigen::Vector3d p1 = edge_midpoint(e1);
    const Eigen::Vector3d p2 = edge_midpoint(e2);
    const double s = (p2 - p1).cross(corner_position(c) - p1).dot(n);
    const bool want_positive = !inside(c);
    if ((s > 0.0) != want_positive) {
      std::swap(e1, e2);
    }
    if (next[static_cast<std::size_t>(e1)] != -1 || prev[static_cast<std::size_t>(e2)] != -1) {
      throw std::logic_error("cube_table: inconsistent segment orientation");
    }
    next[static_cast<std::size_t>(e1)] = e2;
    prev[static_cast<std::size_t>(e2)] = e1;
  };
  for (int f = 0; f < 6; ++f) {
    const auto& q = t.faces[static_cast<std::size_t>(f)];
    std::array<int, 4> fe{};
    std::array<bool, 4> cross{};
    int crossings = 0;
    for (int k = 0; k < 4; ++k) {
      const int a = q[static_cast<std::size_t>(k)];
      const int b = q[static_cast<std::size_t>((k + 1) % 4)];
      fe[static_cast<std::size_t>(k)] = edge_between(a, b);
      cross[static_cast<std::size_t>(k)] = inside(a) != inside(b);
      crossings += cross[static_cast<std::size_t>(k)] ? 1 : 0;
    }
    if (crossings == 2) {
      int k1 = -1;
      int k2 = -1;
      for (int k = 0; k < 4; ++k) {
        if (cross[static_cast<std::size_t>(k)]) {
          (k1 < 0 ? k1 : k2) = k;
        }
      }
      int c = q[static_cast<std::size_t>(k1)];  // an end of the first edge
      if (k2 == k1 + 1) {
        c = q[static_cast<std::size_t>(k2)];  // shared corner of adjacent edges k1, k1+1
      } else if (k1 == 0 && k2 == 3) {
        c = q[0];  // shared corner of edges 3 and 0
      }
      add_segment(f, fe[static_cast<std::size_t>(k1)], fe[static_cast<std::size_t>(k2)], c);
    } else if (crossings == 4) {
      const bool join_inside = ((joined >> f) & 1) != 0;
      for (int k = 0; k < 4; ++k) {
        const int c = q[static_cast<std::size_t>(k)];
        // Joining the inside corners cuts off the outside ones, and vice versa.
        if (inside(c) == join_inside) {
          continue;
        }
        add_segment(f, fe[static_cast<std::size_t>((k + 3) % 4)], fe[static_cast<std::size_t>(k)],
                    c);
      }
    }
  }
  Case out;
  std::array<bool, 12> used{};
  int n = 0;
  for (int start = 0; start < 12; ++start) {
    if (next[static_cast<std::size_t>(start)] == -1 || used[static_cast<std::size_t>(start)]) {
      continue;
    }
    std::vector<int> loop;
    int e = start;
    while (!used[static_cast<std::size_t>(e)]) {
      used[static_cast<std::size_t>(e)] = true;
      loop.push_back(e);
      e = next[static_cast<std::size_t>(e)];
      if (e < 0) {
        throw std::logic_error("cube_table: open loop");
      }
    }
    if (e != start || loop.size() < 3) {
      throw std::logic_error("cube_table: malformed loop");
    }
    // Do two loop vertices that are not neighbours in the loop lie on one cube face?
    bool shares_face = false;
    const std::size_t len = loop.size();
    for (std::size_t a = 0; a < len && !shares_face; ++a) {
      for (std::size_t b = a + 2; b < len && !shares_face; ++b) {
        if (a == 0 && b == len - 1) {
          continue;
        }
        shares_face = (edge_faces(loop[a]) & edge_faces(loop[b])) != 0;
      }
    }
    if (shares_face) {
      if (out.centre_count >= kMaxCentres) {
        throw std::logic_error("cube_table: too many centred loops");
      }
      const int c = out.centre_count++;
      out.centre_loop_size[static_cast<std::size_t>(c)] = static_cast<std::uint8_t>(len);
      for (std::size_t i = 0; i < len; ++i) {
        out.centre_loop[static_cast<std::size_t>(c)][i] = static_cast<std::uint8_t>(loop[i]);
        out.edges[static_cast<std::size_t>(3 * n)] = static_cast<std::uint8_t>(kCentreId + c);
        out.edges[static_cast<std::size_t>(3 * n + 1)] = static_cast<std::uint8_t>(loop[i]);
        out.edges[static_cast<std::size_t>(3 * n + 2)] =
            static_cast<std::uint8_t>(loop[(i + 1) % len]);
        ++n;
      }
      continue;
    }
    for (std::size_t i = 1; i + 1 < loop.size(); ++i) {
      out.edges[static_cast<std::size_t>(3 * n)] = static_cast<std::uint8_t>(loop[0]);
      out.edges[static_cast<std::size_t>(3 * n + 1)] = static_cast<std::uint8_t>(loop[i]);
      out.edges[static_cast<std::size_t>(3 * n + 2)] = static_cast<std::uint8_t>(loop[i + 1]);
      ++n;
    }
  }
  out.triangle_count = static_cast<std::uint8_t>(n);
  return out;
}

const Tables& tables() {
  static const Tables t = [] {
    Tables r;
    for (int f = 0; f < 6; ++f) {
      const int axis = f / 2;
      const int side = f % 2;
      const int u = (axis + 1) % 3;
      const int v = (axis + 2) % 3;
      const int uv[4][2] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
      for (int k = 0; k < 4; ++k) {
        r.faces[static_cast<std::size_t>(f)][static_cast<std::size_t>(k)] =
            (side << axis) | (uv[k][0] << u) | (uv[k][1] << v);
      }
    }
    for (int config = 0; config < 256; ++config) {
      std::uint8_t mask = 0;
      for (int f = 0; f < 6; ++f) {
        const auto& q = r.faces[static_cast<std::size_t>(f)];
        auto in = [config](int c) { return (config >> c) & 1; };
        if (in(q[0]) == in(q[2]) && in(q[1]) == in(q[3]) && in(q[0]) != in(q[1])) {
          mask = static_cast<std::uint8_t>(mask | (1u << f));
        }
      }
      r.ambiguous[static_cast<std::size_t>(config)] = mask;
    }
    for (int config = 0; config < 256; ++config) {
      const unsigned amb = r.ambiguous[static_cast<std::size_t>(config)];
      r.offset[static_cast<std::size_t>(config)] = static_cast<std::uint16_t>(r.cases.size());
      const std::size_t first = r.cases.size();
      r.cases.resize(first + (std::size_t{1} << std::popcount(amb)));
      for (int joined = 0; joined < 64; ++joined) {
        if ((static_cast<unsigned>(joined) & ~amb) == 0) {
          r.cases[first + static_cast<std::size_t>(compress_joined(joined, amb))] =
              build_case(r, config, joined);
        }
      }
    }
    return r;
  }();
  return t;
}

}  // namespace

const std::array<std::array<int, 4>, 6>& face_corners() { return tables().faces; }

std::uint8_t ambiguous_faces(int config) {
  return tables().ambiguous[static_cast<std::size_t>(config)];
}

View view() {
  const auto& t = tables();
  return {t.ambiguous.data(), t.offset.data(), t.cases.data()};
}

const Case& lookup(int config, int joined) {
  const auto& t = tables();
  const auto c = static_cast<std::size_t>(config);
  return t.cases[t.offset[c] + compress_joined(joined, t.ambiguous[c])];
}

}  // namespace sb::modeling::metaballs::cube_table
