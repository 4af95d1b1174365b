#include "modeling/scraping/removal.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "modeling/shown.h"

namespace sb::modeling::scraping {

namespace {

using V3 = Eigen::Vector3d;
using flow::VertexHandle;

// A vertex closer than this above the floor counts as on it (already cut).
constexpr double kOnFloorM = 1e-9;
// A face lower than this (over its longest edge) is flat: float coordinates of a model 0.1 m
// across are 7.5e-9 m apart.
constexpr double kFlatM = 2e-8;
// No ridge points on a surface whose normal is this close to perpendicular to the blade's up
// axis (cosine): a wall the projection flattens.
constexpr double kWallNormalCos = 0.3;
constexpr int kRidgeBisections = 28;
constexpr double kOnPlateM = 1e-6;
// A vertex this close to a side of the sweep, or to the floor, lies on it.
constexpr double kOnSideM = 1e-7;
// Where a landing ahead of the point would leave the clay, it comes back to the clay's end less a
// soft margin (see the header, "Landings in the clay"): a scale of this many times the point's
// height over the landing's foot, the correction fading out where the landing is this many
// scales inside.
constexpr double kLandingSoftness = 0.1;
constexpr double kLandingWindow = 4.0;

void require(bool ok, const std::string& field, double value, const std::string& expected) {
  if (!ok) {
    throw std::invalid_argument("removal " + field + " = " + modeling::shown(value) +
                                ": expected " + expected);
  }
}

struct Substep {
  Eigen::Isometry3d a, b, mid, mid_inv;
  V3 centre_m;
  double radius_m = 0.0;
};

double max_point_motion(const Rake& rake, const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  const double half = 0.5 * rake.width_m();
  double best = 0.0;
  for (const double u : {-half, 0.0, half}) {
    const V3 e = rake.edge_point_blade(u);
    for (const double t : {0.0, rake.height_m}) {
      const V3 p = e + V3(0.0, t, 0.0);
      best = std::max(best, (b * p - a * p).norm());
    }
  }
  return best;
}

std::vector<Substep> make_substeps(const Rake& rake, const Eigen::Isometry3d& A,
                                   const Eigen::Isometry3d& B, const RemovalParams& params) {
  const double motion = max_point_motion(rake, A, B);
  const double needed = std::ceil(motion / params.max_substep_m);
  if (!(needed <= kMaxRemovalSubsteps)) {
    char what[160];
    std::snprintf(what, sizeof what,
                  "pass: the blade moves %g m; expected at most %d sub-steps of max_substep_m = "
                  "%g m (%g m)",
                  motion, kMaxRemovalSubsteps, params.max_substep_m,
                  kMaxRemovalSubsteps * params.max_substep_m);
    throw std::invalid_argument(what);
  }
  const int n = std::max(1, static_cast<int>(needed));
  const double reach = std::hypot(0.5 * rake.width_m(),
                                  rake.height_m + rake.profile.max_reach_m());
  std::vector<Substep> steps(static_cast<std::size_t>(n));
  for (int k = 0; k < n; ++k) {
    Substep& s = steps[static_cast<std::size_t>(k)];
    const double s0 = static_cast<double>(k) / n;
    const double s1 = static_cast<double>(k + 1) / n;
    s.a = interpolate_pose(A, B, s0);
    s.b = interpolate_pose(A, B, s1);
    s.mid = interpolate_pose(A, B, 0.5 * (s0 + s1));
    s.mid_inv = s.mid.inverse();
    s.centre_m = s.mid.translation();
    s.radius_m = reach + 0.5 * max_point_motion(rake, s.a, s.b) + 1e-9;
  }
  return steps;
}

// A point in a sub-step's blade coordinates (see the header): q in the middle pose's frame, the
// edge parameter u (|u| <= width/2 inside) and sweep parameter s (|s| <= 1/2 inside), the floor's
// height under it and at the nearer side (a curved edge's ends are higher than its middle).
struct SweepPoint {
  V3 q;
  double u = 0.0, s = 0.0, to_side = 0.0, floor_y = 0.0, floor_at_side = 0.0;
  double past_plate_m = 0.0;  // how far past the sub-step's start or end plate (<= 0: between)
  V3 d = V3::Zero();          // the edge point's motion over the sub-step, in the same frame
  // Between the plates, or on one: a point on the plate two sub-steps (or two passes of a
  // stroke) share is in both, not (by rounding) in neither.
  bool between_plates() const { return past_plate_m <= kOnFloorM; }
};

bool sweep_point(const Rake& rake, const Substep& st, const V3& p, SweepPoint& out) {
  const V3 q = st.mid_inv * p;
  const double half = 0.5 * rake.width_m();
  double u = q.x();
  double uc = 0.0, s = 0.0;
  V3 base = V3::Zero(), d = V3::Zero();
  for (int iter = 0; iter < 3; ++iter) {
    uc = std::clamp(u, -half, half);
    const V3 e = rake.edge_point_blade(uc);
    const V3 ea = st.a * e;
    const V3 eb = st.b * e;
    base = st.mid_inv * (0.5 * (ea + eb));
    d = st.mid.linear().transpose() * (eb - ea);
    if (std::abs(d.z()) < 1e-12) {
      return false;  // motion in the blade plane: no volume
    }
    s = (q.z() - base.z()) / d.z();
    u = uc + (q.x() - (base.x() + s * d.x()));
  }
  out.q = q;
  out.u = u;
  out.s = s;
  out.d = d;
  out.past_plate_m = (std::abs(s) - 0.5) * std::abs(d.z());
  out.to_side = half - std::abs(u);
  out.floor_y = base.y() + s * d.y();
  out.floor_at_side = out.floor_y + rake.edge_point_blade(std::copysign(half, u)).y() -
                      rake.edge_point_blade(uc).y();
  return true;
}

// Where a point inside a sub-step's swept volume goes (see the header): onto the floor under
// it, or onto the side of the sweep (the wall a blade's end cuts) where that is nearer.
enum class Landing { kOutside, kFloor, kSide };

// The floor's unit normal at a sweep point, in the middle pose's frame: across the edge's
// tangent and the edge point's motion, on the blade's up side.
V3 floor_normal(const Rake& rake, const SweepPoint& w) {
  const double half = 0.5 * rake.width_m();
  const double uc = std::clamp(w.u, -half, half);
  const double h = 1e-6 * rake.width_m();
  const V3 n = (rake.edge_point_blade(std::min(uc + h, half)) -
                rake.edge_point_blade(std::max(uc - h, -half)))
                   .cross(w.d);
  const double length = n.norm();
  if (!(length > 0.0)) {
    return V3::UnitY();
  }
  return (n.y() < 0.0 ? -n : n) / length;
}

// The side's unit normal at a sweep point, same frame: across the blade's up axis and the motion.
V3 side_normal(const SweepPoint& w) {
  const V3 n = V3::UnitY().cross(w.d);
  const double length = n.norm();
  return length > 0.0 ? V3(n / length) : V3::UnitX();
}

// Where a landing is, in the world: the unit normal of the surface it is on (the floor or the
// side), the floor's there, and the edge point's motion (unit).
struct LandingFrame {
  V3 across = V3::UnitY();
  V3 floor_across = V3::UnitY();
  V3 motion = V3::UnitZ();
};

Landing project(const Rake& rake, const Substep& st, const V3& p, V3& target_world,
                V3* floor_world = nullptr, LandingFrame* frame = nullptr) {
  SweepPoint w;
  if (!sweep_point(rake, st, p, w) || !w.between_plates() || !(w.to_side > kOnFloorM)) {
    return Landing::kOutside;
  }
  const double t = w.q.y() - w.floor_y;
  if (!(t > kOnFloorM) || t > rake.height_m) {
    return Landing::kOutside;
  }
  if (floor_world != nullptr) {
    *floor_world = st.mid * V3(w.q.x(), w.floor_y, w.q.z());
  }
  const bool side = w.to_side < t;
  if (frame != nullptr) {
    frame->floor_across = st.mid.linear() * floor_normal(rake, w);
    frame->across = side ? V3(st.mid.linear() * side_normal(w)) : frame->floor_across;
    frame->motion = st.mid.linear() * w.d.normalized();
  }
  if (side) {
    // Nearer the side than the floor: onto the side, as far down as it is in (along the
    // bisector of the corner the side makes with the floor, so that a row of points at one
    // height spreads over the wall instead of all landing on its top line), and not under the
    // floor where it meets the side.
    target_world = st.mid * V3(w.q.x() + std::copysign(w.to_side, w.u),
                               std::max(w.q.y() - w.to_side, w.floor_at_side), w.q.z());
    return Landing::kSide;
  }
  target_world = st.mid * V3(w.q.x(), w.floor_y, w.q.z());
  return Landing::kFloor;
}

// How far from `from` along the unit direction `dir`, within `length`, the line leaves the
// surface: the nearest face it meets there, if that face faces along dir (from is inside the
// clay, and that is where its material ends); +inf where it meets none, or first meets a face
// that faces back (from is outside). Faces are found through vertices within `radius` of the
// line; a hit on a face's edge or corner counts, and one just behind from (a point on the face)
// counts as at 0.
double exit_distance(const flow::MeshEditor& editor, const V3& from, const V3& dir, double length,
                     double radius) {
  constexpr double kBary = 1e-9;
  const TriMesh& mesh = editor.mesh();
  thread_local std::vector<std::uint32_t> seen;
  thread_local std::uint32_t stamp = 0;
  if (++stamp == 0) {
    std::fill(seen.begin(), seen.end(), 0);
    stamp = 1;
  }
  if (seen.size() < mesh.n_faces()) {
    seen.resize(mesh.n_faces() + mesh.n_faces() / 4 + 16, 0);
  }
  double nearest = std::numeric_limits<double>::infinity();
  bool leaves = false;
  const int balls = 1 + static_cast<int>(std::ceil(length / radius));
  for (int k = 0; k <= balls; ++k) {
    const V3 centre = from + (length * k / balls) * dir;
    for (const VertexHandle v : editor.vertices_in_ball(centre, radius)) {
      for (const auto f : mesh.vf_range(v)) {
        auto& mark = seen[static_cast<std::size_t>(f.idx())];
        if (mark == stamp) {
          continue;
        }
        mark = stamp;
        auto fv = mesh.cfv_iter(f);
        const V3 a = editor.point(*fv), b = editor.point(*++fv), c = editor.point(*++fv);
        // Moeller and Trumbore's ray-triangle test.
        const V3 e1 = b - a, e2 = c - a;
        const V3 n = e1.cross(e2);
        const V3 pv = dir.cross(e2);
        const double det = e1.dot(pv);
        if (!(std::abs(det) > 1e-14 * n.norm())) {
          continue;  // flat, or along the line
        }
        const V3 tv = from - a;
        const double bu = tv.dot(pv) / det;
        const V3 qv = tv.cross(e1);
        const double bv = dir.dot(qv) / det;
        const double at = e2.dot(qv) / det;
        if (bu < -kBary || bv < -kBary || bu + bv > 1.0 + kBary || at < -kOnSideM || at > length) {
          continue;
        }
        const double d = std::max(at, 0.0);
        const bool out = n.dot(dir) > 0.0;
        if (d < nearest || (d == nearest && out)) {
          nearest = d;
          leaves = out;
        }
      }
    }
  }
  return leaves ? nearest : std::numeric_limits<double>::infinity();
}

// The foot of a side wall, where the side of the sweep meets the floor. The remeshing joins the
// wall's lowest vertices to the floor's outermost ones across that corner: a zig-zag of chamfer
// facets as wide as an edge, each drawn with its own normal. Each edge from a vertex on the side
// (above the floor) to one on the floor (in from the side) is split where it passes the corner
// nearest, that point moved onto the corner line, or the nearer end moved there where a split
// would leave an edge shorter than min_edge_m: the wall and the floor then meet along a line of
// vertices. Returns the vertices placed on the corner.
std::vector<VertexHandle> split_feet(flow::MeshEditor& editor, const Rake& rake,
                                     const std::vector<Substep>& steps, double min_edge_m) {
  TriMesh& mesh = editor.mesh();
  enum Kind : std::uint8_t { kNone, kWall, kFloor };
  struct Seen {
    VertexHandle v;
    Kind kind;
    const Substep* step;
  };
  std::vector<Seen> seen;
  SweepPoint w;
  for (const Substep& st : steps) {
    for (const VertexHandle v : editor.vertices_in_ball(st.centre_m, st.radius_m)) {
      if (!sweep_point(rake, st, editor.point(v), w) || !w.between_plates()) {
        continue;
      }
      const double height = w.q.y() - w.floor_at_side;
      if (std::abs(w.to_side) < kOnSideM && height > kOnSideM && height < rake.height_m) {
        seen.push_back({v, kWall, &st});
      } else if (std::abs(w.q.y() - w.floor_y) < kOnSideM && w.to_side > kOnSideM) {
        seen.push_back({v, kFloor, &st});
      }
    }
  }
  std::stable_sort(seen.begin(), seen.end(), [](const Seen& x, const Seen& y) {
    return x.v < y.v;
  });  // each vertex's first sub-step first
  seen.erase(std::unique(seen.begin(), seen.end(),
                         [](const Seen& x, const Seen& y) { return x.v == y.v; }),
             seen.end());
  const auto kind_of = [&](VertexHandle v) {
    const auto it = std::lower_bound(seen.begin(), seen.end(), v,
                                     [](const Seen& x, VertexHandle y) { return x.v < y; });
    return it != seen.end() && it->v == v ? it->kind : kNone;
  };
  std::vector<std::pair<VertexHandle, VertexHandle>> straddling;  // (on the wall, on the floor)
  for (const Seen& x : seen) {
    if (x.kind == kWall) {
      for (auto n : mesh.vv_range(x.v)) {
        if (kind_of(n) == kFloor) {
          straddling.emplace_back(x.v, n);
        }
      }
    }
  }
  std::vector<VertexHandle> placed;
  for (const auto& [a, b] : straddling) {
    const flow::HalfedgeHandle h = mesh.find_halfedge(a, b);
    if (!h.is_valid() || mesh.status(a).deleted() || mesh.status(b).deleted()) {
      continue;
    }
    const Substep& st =
        *std::lower_bound(seen.begin(), seen.end(), a, [](const Seen& x, VertexHandle y) {
           return x.v < y;
         })->step;
    SweepPoint wa, wb;
    if (!sweep_point(rake, st, editor.point(a), wa) ||
        !sweep_point(rake, st, editor.point(b), wb)) {
      continue;
    }
    // Along the edge the distance to the side grows from 0 and the height over the floor falls
    // to 0: they are equal, the edge nearest the corner, at t.
    const double up = wa.q.y() - wa.floor_at_side;
    const double in = std::abs(wb.to_side);
    const double t = up / (up + in);
    const V3 p = editor.point(a) + t * (editor.point(b) - editor.point(a));
    SweepPoint wp;
    if (!(t > 0.0 && t < 1.0) || !sweep_point(rake, st, p, wp)) {
      continue;
    }
    // Onto the corner line (the side's foot, swept along the motion) where it passes nearest
    // p: straight down the blade's up axis would move it ahead by its height times the tangent
    // of the blade's lean, beyond the wall where the pass leaves the model.
    V3 on_line(wp.q.x() + std::copysign(wp.to_side, wp.u), wp.floor_at_side, wp.q.z());
    const double motion = wp.d.norm();
    if (motion > 0.0) {
      const V3 along = wp.d / motion;
      on_line -= (on_line - wp.q).dot(along) * along;
    }
    const V3 corner = st.mid * on_line;
    if ((corner - editor.point(a)).norm() < min_edge_m && !editor.is_frozen(a)) {
      editor.move_vertex(a, corner);
      placed.push_back(a);
    } else if ((corner - editor.point(b)).norm() < min_edge_m && !editor.is_frozen(b)) {
      editor.move_vertex(b, corner);
      placed.push_back(b);
    } else {
      placed.push_back(editor.split_edge(mesh.edge_handle(h), corner));
    }
  }
  std::sort(placed.begin(), placed.end());
  placed.erase(std::unique(placed.begin(), placed.end()), placed.end());
  return placed;
}

// The faces around these vertices, each once, in handle order.
std::vector<TriMesh::FaceHandle> faces_around(const TriMesh& mesh,
                                              const std::vector<VertexHandle>& vertices) {
  std::vector<TriMesh::FaceHandle> faces;
  for (const VertexHandle v : vertices) {
    if (!mesh.status(v).deleted()) {
      for (auto f : mesh.vf_range(v)) {
        faces.push_back(f);
      }
    }
  }
  std::sort(faces.begin(), faces.end());
  faces.erase(std::unique(faces.begin(), faces.end()), faces.end());
  return faces;
}

// Collapsed to zero area by the last projection (two vertices projected onto one floor point, or
// one onto the line through two others): collapse the shortest edge where it is (nearly) zero,
// else flip the longest edge or merge the middle vertex into an end of it; all through the
// layer, which refuses what would break the mesh.
std::size_t repair_degenerate(flow::MeshEditor& editor, const std::vector<VertexHandle>& moved) {
  TriMesh& mesh = editor.mesh();
  std::size_t left = 0;
  const std::vector<TriMesh::FaceHandle> faces = faces_around(mesh, moved);
  for (const auto f : faces) {
    if (mesh.status(f).deleted()) {
      continue;
    }
    std::array<flow::HalfedgeHandle, 3> h;
    std::array<double, 3> len2{};
    int k = 0;
    for (auto he : mesh.fh_range(f)) {
      if (k < 3) {
        h[static_cast<std::size_t>(k)] = he;
        len2[static_cast<std::size_t>(k)] = mesh.calc_edge_sqr_length(he);
      }
      ++k;
    }
    if (k != 3) {
      continue;
    }
    const V3 a = editor.point(mesh.from_vertex_handle(h[0]));
    const V3 b = editor.point(mesh.to_vertex_handle(h[0]));
    const V3 c = editor.point(mesh.to_vertex_handle(h[1]));
    const double longest2 = *std::max_element(len2.begin(), len2.end());
    // Flat when its height over the longest edge is below what a mesh file in single precision
    // keeps (kFlatM): two vertices a few nanometres apart are one point there.
    if ((b - a).cross(c - a).squaredNorm() > kFlatM * kFlatM * longest2) {
      continue;
    }
    const auto i_min = static_cast<std::size_t>(std::min_element(len2.begin(), len2.end()) -
                                                len2.begin());
    const auto i_max = static_cast<std::size_t>(std::max_element(len2.begin(), len2.end()) -
                                                len2.begin());
    bool fixed = false;
    if (len2[i_min] <= kFlatM * kFlatM) {
      const auto hh = h[i_min];
      const auto oo = mesh.opposite_halfedge_handle(hh);
      fixed = editor.collapse_edge(hh, editor.point(mesh.to_vertex_handle(hh))) ==
                  flow::MutationCheck::kOk ||
              editor.collapse_edge(oo, editor.point(mesh.to_vertex_handle(oo))) ==
                  flow::MutationCheck::kOk;
    } else {
      // A cap: one vertex on the longest edge. Flip that edge, or else merge the vertex into
      // one of the edge's ends (it removes the cap and keeps the ends where they are).
      fixed = editor.flip_edge(mesh.edge_handle(h[i_max])) == flow::MutationCheck::kOk;
      for (const auto hh : {h[(i_max + 2) % 3], mesh.opposite_halfedge_handle(h[(i_max + 1) % 3])}) {
        if (fixed) {
          break;
        }
        fixed = editor.collapse_edge(hh, editor.point(mesh.to_vertex_handle(hh))) ==
                flow::MutationCheck::kOk;
      }
    }
    if (!fixed) {
      ++left;
    }
  }
  return left;
}

// Faces of the cut turned over: a face around the pass's vertices whose normal points down the
// blade's up axis (a plate's wall that the next pass of a stroke flattens, or a flip among
// vertices projected onto one plane, can leave a triangle folded back over its neighbours on the
// floor, a spike when drawn). Each is removed by collapsing its shortest edge, or else flipping
// its longest; all through the layer. Returns how many are left.
std::size_t repair_inverted(flow::MeshEditor& editor, const std::vector<VertexHandle>& moved,
                            const V3& up) {
  TriMesh& mesh = editor.mesh();
  const std::vector<TriMesh::FaceHandle> faces = faces_around(mesh, moved);
  std::size_t left = 0;
  for (const auto f : faces) {
    if (mesh.status(f).deleted()) {
      continue;
    }
    std::array<flow::HalfedgeHandle, 3> h;
    std::array<double, 3> len2{};
    std::array<V3, 3> p;
    int k = 0;
    for (auto he : mesh.fh_range(f)) {
      if (k < 3) {
        const auto i = static_cast<std::size_t>(k);
        h[i] = he;
        len2[i] = mesh.calc_edge_sqr_length(he);
        p[i] = editor.point(mesh.from_vertex_handle(he));
      }
      ++k;
    }
    if (k != 3) {
      continue;
    }
    const V3 n = (p[1] - p[0]).cross(p[2] - p[0]);
    if (!(n.dot(up) < -0.5 * n.norm())) {
      continue;
    }
    const auto i_min =
        static_cast<std::size_t>(std::min_element(len2.begin(), len2.end()) - len2.begin());
    const auto i_max =
        static_cast<std::size_t>(std::max_element(len2.begin(), len2.end()) - len2.begin());
    const auto hh = h[i_min];
    const auto oo = mesh.opposite_halfedge_handle(hh);
    const bool fixed = editor.collapse_edge(hh, editor.point(mesh.to_vertex_handle(hh))) ==
                           flow::MutationCheck::kOk ||
                       editor.collapse_edge(oo, editor.point(mesh.to_vertex_handle(oo))) ==
                           flow::MutationCheck::kOk ||
                       editor.flip_edge(mesh.edge_handle(h[i_max])) == flow::MutationCheck::kOk;
    left += fixed ? 0 : 1;
  }
  return left;
}

// The first sub-step whose swept volume holds p, or null.
template <class Steps>
const Substep* inside_any(const Rake& rake, const Steps& steps, const V3& p) {
  V3 floor;
  for (const Substep* st : steps) {
    if ((p - st->centre_m).squaredNorm() <= st->radius_m * st->radius_m &&
        project(rake, *st, p, floor) != Landing::kOutside) {
      return st;
    }
  }
  return nullptr;
}

// The ridge where the new floor meets the surface the pass cut into, and the rim where a side
// of the sweep does. An edge from a vertex the
// pass moved onto the floor to one it left is a chord under that ridge, and the chords' ends lie
// wherever the vertices happened to be: the ridge drew as a saw-tooth of triangle size. Along
// the segment from the moved vertex's original position to the vertex left, the point where it
// leaves the swept volume lies on the old surface and on the volume's boundary, on the ridge
// itself: the edge is split there, or its nearer end moved there where a split would leave an
// edge shorter than min_edge_m. Returns the ridge's vertices.
template <class MovedInPass, class HasOriginal>
std::vector<VertexHandle> split_creases(flow::MeshEditor& editor, const Rake& rake,
                                        const std::vector<Substep>& steps,
                                        const std::vector<VertexHandle>& ever_moved,
                                        const MovedInPass& moved_in_pass,
                                        const HasOriginal& has_original,
                                        const std::vector<V3>& original, double min_edge_m) {
  TriMesh& mesh = editor.mesh();
  std::vector<std::pair<VertexHandle, VertexHandle>> chords;
  for (const VertexHandle m : ever_moved) {
    if (mesh.status(m).deleted() || !has_original(m)) {
      continue;
    }
    for (auto n : mesh.vv_range(m)) {
      if (!moved_in_pass(n)) {
        chords.emplace_back(m, n);
      }
    }
  }
  std::sort(chords.begin(), chords.end());
  chords.erase(std::unique(chords.begin(), chords.end()), chords.end());
  std::vector<VertexHandle> placed;
  std::vector<const Substep*> near;  // the sub-steps whose ball reaches the chord
  const Eigen::Isometry3d start_inv = steps.front().a.inverse();
  const Eigen::Isometry3d end_inv = steps.back().b.inverse();
  const V3 up = steps[steps.size() / 2].mid.linear().col(1);
  for (const auto& [m, n] : chords) {
    if (mesh.status(m).deleted() || mesh.status(n).deleted()) {
      continue;
    }
    const flow::HalfedgeHandle h = mesh.find_halfedge(m, n);
    if (!h.is_valid()) {
      continue;
    }
    V3 in = original[static_cast<std::size_t>(m.idx())];
    V3 out = editor.point(n);
    near.clear();
    const V3 along = out - in;
    for (const Substep& st : steps) {
      const double t = std::clamp((st.centre_m - in).dot(along) / along.squaredNorm(), 0.0, 1.0);
      if ((in + t * along - st.centre_m).norm() <= st.radius_m) {
        near.push_back(&st);
      }
    }
    const Substep* holds = inside_any(rake, near, in);
    if (holds == nullptr || inside_any(rake, near, out) != nullptr) {
      continue;
    }
    // Where the surface left is a wall along the blade's up axis, the projection flattens the
    // wall onto the floor's edge line (removal.h, "Known limit"): a ridge point there would only
    // coincide with the wall's vertices. The surface's normal at n: its faces the pass left.
    V3 normal = V3::Zero();
    for (auto f : mesh.vf_range(n)) {
      std::array<V3, 3> p;
      int k = 0;
      bool left = true;
      for (auto w : mesh.fv_range(f)) {
        left = left && !moved_in_pass(w);
        p[static_cast<std::size_t>(std::min(k++, 2))] = editor.point(w);
      }
      if (left) {
        normal += (p[1] - p[0]).cross(p[2] - p[0]);
      }
    }
    if (!(normal.norm() > 0.0) || std::abs(normal.normalized().dot(up)) < kWallNormalCos) {
      continue;
    }
    for (int i = 0; i < kRidgeBisections; ++i) {  // to 2^-28 of the chord
      const V3 mid = 0.5 * (in + out);
      if (const Substep* st = inside_any(rake, near, mid)) {
        in = mid;
        holds = st;
      } else {
        out = mid;
      }
    }
    const V3 ridge = out;  // the outside end: not cut again by the final projection
    // Through the floor (a ridge) or the side of the sweep (the rim of a wall the blade's end
    // cut), not through the blade's plate at the pass's start or end: there is no ridge there,
    // only the material the next pass of a stroke goes on to cut.
    if (std::abs((start_inv * ridge).z()) < kOnPlateM ||
        std::abs((end_inv * ridge).z()) < kOnPlateM) {
      continue;
    }
    if ((ridge - editor.point(n)).norm() < min_edge_m) {
      editor.move_vertex(n, ridge);
      placed.push_back(n);
    } else if ((ridge - editor.point(m)).norm() < min_edge_m) {
      editor.move_vertex(m, ridge);
      placed.push_back(m);
    } else {
      placed.push_back(editor.split_edge(mesh.edge_handle(h), ridge));
    }
  }
  std::sort(placed.begin(), placed.end());
  placed.erase(std::unique(placed.begin(), placed.end()), placed.end());
  return placed;
}
}  // namespace

void validate(const RemovalParams& p) {
  require(p.max_edge_m > 0.0 && std::isfinite(p.max_edge_m), "max_edge_m", p.max_edge_m,
          "a finite length > 0");
  require(p.min_edge_m > 0.0 && p.min_edge_m <= 0.5 * p.max_edge_m, "min_edge_m", p.min_edge_m,
          "0 < min_edge_m <= max_edge_m / 2");
  require(p.max_substep_m > 0.0 && std::isfinite(p.max_substep_m), "max_substep_m",
          p.max_substep_m, "a finite length > 0");
  require(p.relax_weight >= 0.0 && p.relax_weight <= 1.0, "relax_weight", p.relax_weight,
          "a value in [0, 1]");
  require(p.refine_iterations >= 0 && p.refine_iterations <= 16, "refine_iterations",
          p.refine_iterations, "0 ... 16");
}

bool in_swept_volume(const Rake& rake, const Eigen::Isometry3d& a, const Eigen::Isometry3d& b,
                     const V3& p, const RemovalParams& params) {
  validate(rake);
  validate(params);
  V3 floor;
  for (const Substep& st : make_substeps(rake, a, b, params)) {
    if ((p - st.centre_m).norm() <= st.radius_m &&
        project(rake, st, p, floor) != Landing::kOutside) {
      return true;
    }
  }
  return false;
}

RemovalReport remove_material(flow::MeshEditor& editor, const Rake& rake,
                              const Eigen::Isometry3d& T_world_blade_a,
                              const Eigen::Isometry3d& T_world_blade_b,
                              const RemovalParams& params) {
  validate(rake);
  validate(params);
  TriMesh& mesh = editor.mesh();
  RemovalReport report;
  const std::vector<Substep> steps = make_substeps(rake, T_world_blade_a, T_world_blade_b, params);
  report.substeps = static_cast<int>(steps.size());

  std::vector<VertexHandle> moved;
  std::vector<VertexHandle> ever_moved;  // over all rounds (may repeat)
  // Marks of the vertices moved in the current round (epoch-stamped, never cleared).
  thread_local std::vector<std::uint32_t> mark;
  // Of those, the ones the round's last projection put on the side of the sweep.
  thread_local std::vector<std::uint32_t> side_mark;
  // The vertices a round has found a landing for.
  thread_local std::vector<std::uint32_t> claimed;
  thread_local std::uint32_t epoch = 0;
  // The vertices this pass moved (stamped with the pass), and where those of the surface as it
  // was (the first round's) had been.
  thread_local std::vector<std::uint32_t> pass_mark;
  thread_local std::vector<std::uint32_t> original_mark;
  thread_local std::vector<V3> original;
  thread_local std::uint32_t pass_stamp = 0;
  if (++pass_stamp == 0) {
    std::fill(pass_mark.begin(), pass_mark.end(), 0);
    std::fill(original_mark.begin(), original_mark.end(), 0);
    pass_stamp = 1;
  }
  const auto moved_in_pass = [&](VertexHandle v) {
    const auto i = static_cast<std::size_t>(v.idx());
    return i < pass_mark.size() && pass_mark[i] == pass_stamp;
  };
  const auto has_original = [&](VertexHandle v) {
    const auto i = static_cast<std::size_t>(v.idx());
    return i < original_mark.size() && original_mark[i] == pass_stamp;
  };
  bool first_round = true;
  // Whether the side of the sweep holds clay where v would land on it: some vertex of the surface
  // near that point on the side's plane or beyond it. Where the pass runs past the model's own
  // side, the side of the sweep stands in the air, and landing there would pull the model out to
  // it.
  const auto side_in_clay = [&](VertexHandle v, const V3& landing, const Substep& st) {
    SweepPoint at;
    if (!sweep_point(rake, st, editor.point(v), at)) {
      return false;
    }
    const double reach = (landing - editor.point(v)).norm() + params.max_edge_m;
    for (const VertexHandle n : editor.vertices_in_ball(landing, reach)) {
      SweepPoint nb;
      if (n != v && sweep_point(rake, st, editor.point(n), nb) && nb.to_side <= kOnSideM &&
          (nb.u > 0.0) == (at.u > 0.0)) {
        return true;
      }
    }
    return false;
  };

  // Where v at p lands in sub-step st (project), the side of the sweep only where it holds clay,
  // with the unit normal of the surface it lands on and the motion there.
  const auto land = [&](VertexHandle v, const Substep& st, const V3& p, V3& target,
                        LandingFrame* frame = nullptr) {
    V3 under;
    Landing landing = project(rake, st, p, target, &under, frame);
    if (landing == Landing::kSide && !side_in_clay(v, target, st)) {
      // The side of the sweep stands in the air there (the pass runs past the model's own side):
      // what is left of the surface goes down to the floor, as it always did.
      target = under;
      landing = Landing::kFloor;
      if (frame != nullptr) {
        frame->across = frame->floor_across;
      }
    }
    return landing;
  };
  // In the clay (see the header, "Landings in the clay"): a landing down the blade's up axis
  // goes ahead of the vertex along the motion by its height times the tangent of the blade's
  // lean. From its foot (the landing less that move), a little past the surface it lands on,
  // along the motion toward the landing: where the clay ends before the landing, or a little
  // past it, the landing comes back, to a soft margin inside that shrinks the farther out it
  // was (landings keep their order and stay apart).
  const auto into_clay = [&](VertexHandle v, const Substep& st, Landing landing,
                             const LandingFrame& frame, V3& target) {
    const V3& across = frame.across;
    const V3& motion = frame.motion;
    const V3 from = editor.point(v);
    const V3 foot = target - (target - from).dot(motion) * motion;
    const V3 ahead = target - foot;
    const double gone = ahead.norm();
    const double soft = kLandingSoftness * (foot - from).norm();
    if (!(gone > kOnSideM && soft > 0.0)) {
      return;
    }
    const V3 dir = ahead / gone;
    const double reach = gone + kLandingWindow * soft;
    // Past the surface, not on it: there its own faces, and a wall it meets at the wall's top
    // edge, would meet the line only at grazing angles.
    const V3 deeper = foot + std::copysign(0.5 * soft, (foot - from).dot(across)) * across;
    const double end = exit_distance(editor, deeper, dir, reach, 2.0 * params.max_edge_m);
    if (!(end < reach)) {
      return;
    }
    const double x = end - gone;  // how far inside the clay the landing is
    const double back = x > 30.0 * soft ? x : soft * std::log1p(std::exp(x / soft));
    const V3 in = foot + (end - back) * dir;
    SweepPoint w;
    if (landing == Landing::kSide) {
      target = in;
    } else if (sweep_point(rake, st, in, w)) {
      target = st.mid * V3(w.q.x(), w.floor_y, w.q.z());
    }
  };
  const auto round = [&]() {
    moved.clear();
    if (++epoch == 0) {
      std::fill(mark.begin(), mark.end(), 0);
      std::fill(side_mark.begin(), side_mark.end(), 0);
      std::fill(claimed.begin(), claimed.end(), 0);
      epoch = 1;
    }
    V3 floor;
    std::vector<VertexHandle> all;
    if (params.whole_mesh) {
      all.reserve(mesh.n_vertices());
      for (auto v : mesh.vertices()) {
        all.push_back(v);
      }
    }
    // All of a round's landings are found on the surface as the round found it, then made: the
    // test for where the clay ends ahead of a landing must not see a wall half moved.
    struct Pending {
      VertexHandle v;
      V3 target;
      LandingFrame frame;
      Landing landing;
      const Substep* step;
    };
    thread_local std::vector<Pending> pending;
    pending.clear();
    std::vector<VertexHandle> near;
    for (const Substep& st : steps) {
      if (!params.whole_mesh) {
        near = editor.vertices_in_ball(st.centre_m, st.radius_m);
        // Index order, as the whole-mesh baseline visits them: the same cut either way, and one
        // that does not depend on the hash grid's iteration order.
        std::sort(near.begin(), near.end());
      }
      for (const VertexHandle v : params.whole_mesh ? all : near) {
        const auto i = static_cast<std::size_t>(v.idx());
        if (i < claimed.size() && claimed[i] == epoch) {
          continue;  // landed by an earlier sub-step of this round
        }
        ++report.candidates;
        LandingFrame frame;
        const Landing landing = land(v, st, editor.point(v), floor, &frame);
        if (landing == Landing::kOutside) {
          continue;
        }
        if (claimed.size() <= i) {
          claimed.resize(mesh.n_vertices() + mesh.n_vertices() / 4 + 16, 0);
        }
        claimed[i] = epoch;
        pending.push_back({v, floor, frame, landing, &st});
      }
    }
    for (Pending& landed : pending) {
      into_clay(landed.v, *landed.step, landed.landing, landed.frame, landed.target);
    }
    for (const Pending& landed : pending) {
      const VertexHandle v = landed.v;
      const auto i = static_cast<std::size_t>(v.idx());
      if (pass_mark.size() <= i) {
        const std::size_t n = mesh.n_vertices() + mesh.n_vertices() / 4 + 16;
        pass_mark.resize(n, 0);
        original_mark.resize(n, 0);
        original.resize(n);
      }
      if (pass_mark[i] != pass_stamp) {
        pass_mark[i] = pass_stamp;
        if (first_round) {
          original_mark[i] = pass_stamp;
          original[i] = editor.point(v);
        }
      }
      editor.move_vertex(v, landed.target);
      ++report.moved;
      report.swept = true;
      if (mark.size() <= i) {
        mark.resize(mesh.n_vertices() + mesh.n_vertices() / 4 + 16, 0);
      }
      if (mark[i] != epoch) {
        mark[i] = epoch;
        moved.push_back(v);
        ever_moved.push_back(v);
      }
      if (side_mark.size() <= i) {
        side_mark.resize(mark.size(), 0);
      }
      Landing landing = landed.landing;
      // Where it landed may be inside a later sub-step's volume (a rotating blade's floors are
      // not one plane): on from there, as the sub-steps go.
      for (const Substep* st = landed.step + 1; st != steps.data() + steps.size(); ++st) {
        const V3 at = editor.point(v);
        if ((at - st->centre_m).squaredNorm() > st->radius_m * st->radius_m) {
          continue;
        }
        V3 again;
        const Landing next = land(v, *st, at, again);
        if (next != Landing::kOutside) {
          editor.move_vertex(v, again);
          ++report.moved;
          landing = next;
        }
      }
      side_mark[i] = landing == Landing::kSide ? epoch : 0;
    }
    first_round = false;
  };
  const auto was_moved = [&](VertexHandle v) {
    const auto i = static_cast<std::size_t>(v.idx());
    return i < mark.size() && mark[i] == epoch;
  };
  const auto on_floor = [&](VertexHandle v) {
    const auto i = static_cast<std::size_t>(v.idx());
    return was_moved(v) && !(i < side_mark.size() && side_mark[i] == epoch);
  };

  flow::RemeshParams remesh;
  remesh.max_edge_m = params.max_edge_m;
  remesh.min_edge_m = params.min_edge_m;
  remesh.relax_weight = params.relax_weight;

  // The ridge's points, kept where they are (frozen) while the local remeshing runs.
  std::vector<VertexHandle> ridge;
  for (int it = 0; it < params.refine_iterations; ++it) {
    round();
    if (moved.empty() || !params.remesh) {
      break;
    }
    if (it == 0) {
      ridge = split_creases(editor, rake, steps, ever_moved, moved_in_pass, has_original, original,
                            params.min_edge_m);
      report.creases = ridge.size();
      std::erase_if(ridge, [&](VertexHandle v) { return editor.is_frozen(v); });
      for (const VertexHandle v : ridge) {
        editor.set_frozen(v, true);
      }
    }
    // Relax only the floor's inside (every neighbour on the floor too): its normals are the
    // floor's, so tangential relaxation keeps a flat floor flat; the walls stay where cut.
    std::vector<VertexHandle> relax;
    for (const VertexHandle v : moved) {
      bool inner = on_floor(v);
      for (auto w : mesh.vv_range(v)) {
        if (!on_floor(w)) {
          inner = false;
          break;
        }
      }
      if (inner) {
        relax.push_back(v);
      }
    }
    for (const VertexHandle v : moved) {
      editor.set_active(v, true);
      for (auto w : mesh.vv_range(v)) {
        editor.set_active(w, true);
      }
    }
    const flow::RemeshReport r =
        flow::remesh_active(editor, remesh, flow::BoundaryMode::kFixed, false, &relax);
    report.remesh.splits += r.splits;
    report.remesh.collapses += r.collapses;
    report.remesh.flips += r.flips;
    report.remesh.relaxed += r.relaxed;
    editor.clear_active();
  }
  round();  // the split pass's new wall vertices, and anything relaxation lifted
  std::vector<VertexHandle> feet;
  if (params.remesh) {
    feet = split_feet(editor, rake, steps, params.min_edge_m);
    report.feet = feet.size();
  }
  for (const VertexHandle v : ridge) {
    if (!mesh.status(v).deleted()) {
      editor.set_frozen(v, false);
    }
  }
  const V3 up_axis = steps[steps.size() / 2].mid.linear().col(1);
  if (params.remesh && !ever_moved.empty()) {
    // Each repair can make a neighbour repairable (a collapse that was refused next to another
    // flat face); a few rounds settle it.
    std::size_t left = 0;
    for (int attempt = 0; attempt < 4; ++attempt) {
      std::vector<VertexHandle> live;
      for (const auto* list : {&ever_moved, &ridge, &feet}) {
        for (const VertexHandle v : *list) {
          if (!mesh.status(v).deleted()) {
            live.push_back(v);
          }
        }
      }
      const std::size_t now =
          repair_degenerate(editor, live) + repair_inverted(editor, live, up_axis);
      if (now == 0 || (attempt > 0 && now >= left)) {
        left = now;
        break;
      }
      left = now;
    }
    report.degenerate_left = left;
  }
  return report;
}

}  // namespace sb::modeling::scraping
