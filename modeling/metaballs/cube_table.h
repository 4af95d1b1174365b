// The marching-cubes case table the polygoniser uses, generated (not typed in) from one rule so
// that the surface is watertight, manifold and consistently oriented by construction:
//   - on each cube face the crossing edges are paired into segments by the face alone: two
//     crossings give one segment; an ambiguous face (four crossings) joins its inside corners
//     when its bilinear saddle value is >= K (the asymptotic decider) and separates them
//     otherwise. Both cubes that share a face see the same four values in the same order, so
//     they pair the face's edge vertices the same way: no cracks, and every edge vertex has one
//     fan of triangles around it.
//   - segments are oriented so that the triangles' normals point from inside (field > K) to
//     outside, the segments chain into closed loops (one per sheet of surface in the cube), and
//     each loop is fanned into triangles. A loop that holds both segments of an ambiguous face
//     would get a fan diagonal lying in that face, which the neighbouring cube may produce too
//     (two triangles on one edge side: not manifold); such a loop is fanned from an extra vertex
//     at its centroid instead.
//
// Corners are numbered x + 2y + 4z. Edges 0-3 run along x from corners 0, 2, 4, 6; edges 4-7
// along y from corners 0, 1, 4, 5; edges 8-11 along z from corners 0, 1, 2, 3. Faces are
// 2 * axis + side.
//
// Threading: the table is built once, on first use (thread-safe static), then read-only.
#pragma once

#include <array>
#include <cstdint>

namespace sb::modeling::metaballs::cube_table {

// Ids >= kCentreId in `edges` name an extra vertex at the centroid of a loop (see lookup).
constexpr int kCentreId = 12;
constexpr int kMaxCentres = 4;

struct Case {
  std::uint8_t triangle_count = 0;
  std::array<std::uint8_t, 36> edges{};  // 3 ids per triangle: edge ids, or kCentreId + c
  std::uint8_t centre_count = 0;
  std::array<std::uint8_t, kMaxCentres> centre_loop_size{};
  std::array<std::array<std::uint8_t, 12>, kMaxCentres> centre_loop{};  // the loop's edge ids
};

constexpr int kEdgeStartCorner[12] = {0, 2, 4, 6, 0, 1, 4, 5, 0, 1, 2, 3};
constexpr int kEdgeDirection[12] = {0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2};

// The four corners of face f in cyclic order (u, v) = (0,0), (1,0), (1,1), (0,1) with
// u = axis + 1, v = axis + 2 (mod 3).
const std::array<std::array<int, 4>, 6>& face_corners();

// Bit f set when face f of configuration `config` (bit c set: corner c inside) is ambiguous.
std::uint8_t ambiguous_faces(int config);

// The case for `config` where bit f of `joined` says that the inside corners of ambiguous face f
// are joined (bits of unambiguous faces are ignored).
const Case& lookup(int config, int joined);

// The joined bits of the ambiguous faces `amb`, packed: bit q for the q-th face of amb (the order
// in which a configuration's cases are stored).
inline unsigned compress_joined(int joined, unsigned amb) {
  unsigned packed = 0;
  unsigned q = 0;
  for (unsigned m = amb; m != 0; m &= m - 1, ++q) {
    packed |= ((static_cast<unsigned>(joined) & m & (~m + 1u)) != 0 ? 1u : 0u) << q;
  }
  return packed;
}

// The same tables for a loop over many cells: taken once (view()), read with plain loads
// (ambiguous_faces and lookup above go through the thread-safe static on every call, which cost
// about 1% of a polygonisation).
struct View {
  const std::uint8_t* ambiguous;  // per configuration, as ambiguous_faces
  const std::uint16_t* offset;    // per configuration, its first case
  const Case* cases;              // one per subset of its ambiguous faces, in packed order
  std::uint8_t ambiguous_faces(int config) const {
    return ambiguous[static_cast<unsigned>(config) & 0xFFu];
  }
  const Case& lookup(int config, int joined) const {
    const unsigned c = static_cast<unsigned>(config) & 0xFFu;
    return cases[offset[c] + compress_joined(joined, ambiguous[c])];
  }
};
View view();

}  // namespace sb::modeling::metaballs::cube_table
