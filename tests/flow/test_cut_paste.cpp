// Cutting with implicit primitives, contour stitching with a smoothed seam, pasting (with
// detail preservation), their exact undo, and the mutation layer's add_vertex / abort_change.
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>
#include <unordered_set>
#include <vector>

#include <gtest/gtest.h>

#include "modeling/flow/curvature.h"
#include "modeling/flow/cut_paste.h"
#include "modeling/mesh/mesh_info.h"
#include "modeling/mesh/primitives.h"
#include "tests/flow/flow_test_util.h"

namespace sb::modeling::flow {
namespace {

using testing::capture;
using testing::compacted_info;
using testing::connectivity_consistent;
using V3 = Eigen::Vector3d;

// The vertices within `rings` edges of seed.
std::unordered_set<int> rings_around(const TriMesh& m, const std::vector<VertexHandle>& seed,
                                     int rings) {
  std::unordered_set<int> in(seed.size());
  std::vector<VertexHandle> front;
  for (const VertexHandle v : seed) {
    if (in.insert(v.idx()).second)
      front.push_back(v);
  }
  for (int r = 0; r < rings; ++r) {
    std::vector<VertexHandle> next;
    for (const VertexHandle v : front) {
      for (auto w : m.vv_range(v)) {
        if (in.insert(w.idx()).second)
          next.push_back(w);
      }
    }
    front = std::move(next);
  }
  return in;
}

// Largest angle (rad) between the normals of two faces sharing an interior edge whose
// endpoints are both in `region`.
double max_dihedral(const TriMesh& m, const std::unordered_set<int>& region) {
  double worst = 0.0;
  for (auto e : m.edges()) {
    if (m.is_boundary(e))
      continue;
    const auto h = m.halfedge_handle(e, 0);
    if (region.count(m.from_vertex_handle(h).idx()) == 0 ||
        region.count(m.to_vertex_handle(h).idx()) == 0) {
      continue;
    }
    const V3 a = face_normal(m, m.face_handle(h));
    const V3 b = face_normal(m, m.face_handle(m.opposite_halfedge_handle(h)));
    worst = std::max(worst, std::acos(std::clamp(a.dot(b), -1.0, 1.0)));
  }
  return worst;
}

// Largest |laplace_beltrami| (2 |H|, 1/m) over the interior vertices within two edges of seam.
double max_curvature_near(const TriMesh& m, const std::vector<VertexHandle>& seam) {
  double worst = 0.0;
  for (const int i : rings_around(m, seam, 2)) {
    const VertexHandle v(i);
    if (!m.is_boundary(v))
      worst = std::max(worst, laplace_beltrami(m, v).norm());
  }
  return worst;
}

ImplicitPrimitive half_space_box(double y_from) {
  ImplicitPrimitive box;  // everything above y_from, as far as the unit sphere is concerned
  box.kind = ImplicitPrimitive::Kind::kBox;
  box.centre_m = {0.0, y_from + 2.0, 0.0};
  box.half_extent_m = {3.0, 2.0, 3.0};
  return box;
}

TEST(CutPaste, HalfSpaceCutOfASphereLeavesOneLoopOnTheSurface) {
  TriMesh mesh = make_icosphere(1.0, 4);
  MeshEditor ed(mesh);
  const auto before = capture(mesh);
  const ImplicitPrimitive box = half_space_box(0.3);
  const CutReport r = cut_with_primitive(ed, box);
  ASSERT_EQ(r.loops.size(), 1u);
  EXPECT_GT(r.removed_faces, 0u);
  EXPECT_EQ(r.unpinched, 0u);
  EXPECT_LE(r.max_contour_distance_m, 1e-8);
  for (const VertexHandle v : r.loops.front()) {
    EXPECT_NEAR(ed.point(v).y(), 0.3, 1e-8);
  }
  for (auto v : mesh.vertices()) {
    EXPECT_LE(ed.point(v).y(), 0.3 + 1e-8);
  }
  EXPECT_TRUE(connectivity_consistent(mesh));
  const MeshInfo info = compacted_info(mesh);
  EXPECT_TRUE(info.manifold);
  EXPECT_EQ(info.boundary_loops, 1u);
  EXPECT_EQ(info.components, 1u);
  EXPECT_EQ(info.euler_characteristic, 1);  // a disc
  // The sphere's area minus the cap above y = 0.3 (2 pi r h, h = 0.7): the icosphere's area
  // is within 1% of the sphere's at this level.
  const double expected = 4.0 * std::numbers::pi - 2.0 * std::numbers::pi * 0.7;
  EXPECT_NEAR(info.area, expected, 0.01 * expected);
  ASSERT_TRUE(ed.undo());
  EXPECT_TRUE(capture(mesh) == before);
}

TEST(CutPaste, KeepingTheInsideKeepsTheCap) {
  TriMesh mesh = make_icosphere(1.0, 4);
  MeshEditor ed(mesh);
  CutParams p;
  p.keep = CutKeep::kInside;
  const CutReport r = cut_with_primitive(ed, half_space_box(0.3), p);
  ASSERT_EQ(r.loops.size(), 1u);
  for (auto v : mesh.vertices()) {
    EXPECT_GE(ed.point(v).y(), 0.3 - 1e-8);
  }
  const MeshInfo info = compacted_info(mesh);
  EXPECT_TRUE(info.manifold);
  EXPECT_EQ(info.euler_characteristic, 1);
  const double cap = 2.0 * std::numbers::pi * 0.7;
  EXPECT_NEAR(info.area, cap, 0.01 * cap);
}

TEST(CutPaste, CylinderThroughASphereLeavesTwoLoops) {
  TriMesh mesh = make_icosphere(1.0, 4);
  MeshEditor ed(mesh);
  const auto before = capture(mesh);
  ImplicitPrimitive cyl;
  cyl.kind = ImplicitPrimitive::Kind::kCylinder;
  cyl.axis = V3::UnitX();
  cyl.radius_m = 0.37;
  cyl.half_length_m = 2.0;
  const CutReport r = cut_with_primitive(ed, cyl);
  ASSERT_EQ(r.loops.size(), 2u);
  EXPECT_LE(r.max_contour_distance_m, 1e-8);
  for (const auto& loop : r.loops) {
    EXPECT_GT(loop.size(), 8u);
  }
  EXPECT_TRUE(connectivity_consistent(mesh));
  const MeshInfo info = compacted_info(mesh);
  EXPECT_TRUE(info.manifold);
  EXPECT_EQ(info.components, 1u);
  EXPECT_EQ(info.boundary_loops, 2u);
  EXPECT_EQ(info.euler_characteristic, 0);  // a sphere less two discs
  ASSERT_TRUE(ed.undo());
  EXPECT_TRUE(capture(mesh) == before);
  ASSERT_TRUE(ed.redo());
  EXPECT_EQ(compacted_info(mesh).boundary_loops, 2u);
}

TEST(CutPaste, StitchingTheTwoHolesOfADrilledSphereMakesAHandle) {
  TriMesh mesh = make_icosphere(1.0, 4);
  MeshEditor ed(mesh);
  ImplicitPrimitive cyl;
  cyl.kind = ImplicitPrimitive::Kind::kCylinder;
  cyl.axis = V3::UnitX();
  cyl.radius_m = 0.37;
  cyl.half_length_m = 2.0;
  const CutReport cut = cut_with_primitive(ed, cyl);
  ASSERT_EQ(cut.loops.size(), 2u);
  const auto before = capture(mesh);
  const StitchReport r = stitch_loops(ed, cut.loops[0], cut.loops[1]);
  EXPECT_EQ(r.added_faces, 2 * r.loop_vertices);
  EXPECT_TRUE(connectivity_consistent(mesh));
  const MeshInfo info = compacted_info(mesh);
  EXPECT_TRUE(info.manifold);
  EXPECT_TRUE(info.closed);
  EXPECT_EQ(info.components, 1u);
  ASSERT_TRUE(info.genus.has_value());
  EXPECT_EQ(*info.genus, 1);  // a tube through the sphere: a drilled hole
  ASSERT_TRUE(ed.undo());
  EXPECT_TRUE(capture(mesh) == before);
}

TEST(CutPaste, SphereCutOutOfASphereKeepsTheLoopOnTheCuttingSphere) {
  TriMesh mesh = make_icosphere(1.0, 4);
  MeshEditor ed(mesh);
  ImplicitPrimitive head;  // seed 002 Fig. 6: a head cut off by an implicit sphere
  head.centre_m = {0.0, 1.0, 0.0};
  head.radius_m = 0.55;
  CutParams p;
  p.keep = CutKeep::kInside;
  const CutReport r = cut_with_primitive(ed, head, p);
  ASSERT_EQ(r.loops.size(), 1u);
  EXPECT_LE(r.max_contour_distance_m, 1e-8);
  for (auto v : mesh.vertices()) {
    EXPECT_LE(signed_distance(head, ed.point(v)), 1e-8);
  }
  const MeshInfo info = compacted_info(mesh);
  EXPECT_TRUE(info.manifold);
  EXPECT_EQ(info.components, 1u);
  EXPECT_EQ(info.euler_characteristic, 1);
}

TEST(CutPaste, CuttingNothingRecordsNothing) {
  TriMesh mesh = make_icosphere(1.0, 2);
  MeshEditor ed(mesh);
  ImplicitPrimitive far;
  far.centre_m = {5.0, 0.0, 0.0};
  far.radius_m = 0.5;
  const CutReport r = cut_with_primitive(ed, far);
  EXPECT_TRUE(r.loops.empty());
  EXPECT_EQ(ed.undo_depth(), 0u);
}

// An open tube along y cut in two by a slab, its upper half shifted sideways (a kink to
// smooth), then stitched back.
struct CutTube {
  TriMesh mesh = make_open_cylinder(0.5, 2.0, 32, 40);
  std::vector<std::vector<VertexHandle>> loops;
};

void cut_tube(MeshEditor& ed, CutTube& t) {
  ImplicitPrimitive slab;
  slab.kind = ImplicitPrimitive::Kind::kBox;
  slab.centre_m = {0.0, 1.02, 0.0};
  slab.half_extent_m = {1.0, 0.13, 1.0};
  t.loops = cut_with_primitive(ed, slab).loops;
  ed.begin_change("shift");
  for (auto v : t.mesh.vertices()) {
    if (ed.point(v).y() > 1.0)
      ed.move_vertex(v, ed.point(v) + V3(0.06, 0.0, 0.0));
  }
  ed.commit_change();
}

TEST(CutPaste, StitchingATubeCutInTwoJoinsItWithASmoothSeam) {
  CutTube t;
  MeshEditor ed(t.mesh);
  cut_tube(ed, t);
  ASSERT_EQ(t.loops.size(), 2u);
  {
    const MeshInfo info = compacted_info(t.mesh);
    EXPECT_EQ(info.components, 2u);
    EXPECT_EQ(info.boundary_loops, 4u);
  }
  const auto before = capture(t.mesh);
  std::vector<V3> old_points;
  for (std::size_t i = 0; i < t.mesh.n_vertices(); ++i) {
    old_points.push_back(ed.point(VertexHandle(static_cast<int>(i))));
  }

  StitchParams rough;
  rough.smooth_steps = 0;
  const StitchReport r0 = stitch_loops(ed, t.loops[0], t.loops[1], rough);
  const double kink = max_curvature_near(t.mesh, r0.seam);
  ASSERT_TRUE(ed.undo());
  ASSERT_TRUE(capture(t.mesh) == before);

  const StitchParams smooth;  // 3 rings, 40 steps
  const StitchReport r = stitch_loops(ed, t.loops[1], t.loops[0], smooth);
  EXPECT_EQ(r.added_faces, 2 * r.loop_vertices);
  EXPECT_GT(r.flow_time_s, 0.0);
  EXPECT_TRUE(connectivity_consistent(t.mesh));
  const MeshInfo info = compacted_info(t.mesh);
  EXPECT_TRUE(info.manifold);
  EXPECT_EQ(info.components, 1u);
  EXPECT_EQ(info.boundary_loops, 2u);  // the tube's own ends
  EXPECT_EQ(info.euler_characteristic, 0);
  EXPECT_EQ(info.degenerate_faces, 0u);
  // genus of the tube, (2 - chi - boundary loops) / 2 = 0
  EXPECT_EQ(2 - info.euler_characteristic - static_cast<long>(info.boundary_loops), 0);

  const auto band = rings_around(t.mesh, r.seam, smooth.smooth_rings);
  EXPECT_EQ(band.size(), r.band_vertices);
  // The seam is smooth: the largest mean-curvature vector near it (1 / r = 2 on the tube
  // itself) is at most half what the unsmoothed band has and within 1.5 times the tube's.
  const double curvature = max_curvature_near(t.mesh, r.seam);
  EXPECT_LT(curvature, 0.5 * kink) << "unsmoothed " << kink;
  EXPECT_LT(curvature, 3.0) << "unsmoothed " << kink;
  // The tube's own crease between neighbouring segments is 2 pi / 32 = 0.196 rad.
  EXPECT_LT(max_dihedral(t.mesh, band), 0.3);
  // The flow shrinks the band only a little (t / r).
  for (const int i : band) {
    const V3 p = ed.point(VertexHandle(i));
    const double x = p.y() > 1.0 ? p.x() - 0.06 : p.x();
    EXPECT_GT(std::hypot(x, p.z()), 0.45);
  }
  std::size_t outside = 0;
  for (std::size_t i = 0; i < old_points.size(); ++i) {
    const VertexHandle v(static_cast<int>(i));
    if (t.mesh.status(v).deleted() || band.count(v.idx()) != 0)
      continue;
    ++outside;
    EXPECT_EQ(ed.point(v), old_points[i]) << "vertex " << i;  // bit-identical
  }
  EXPECT_GT(outside, 500u);

  ASSERT_TRUE(ed.undo());
  EXPECT_TRUE(capture(t.mesh) == before);
}

TEST(CutPaste, StitchingTwoMeshesWithUnequalLoopsJoinsThem) {
  // Two open tubes put in one mesh, 32 and 20 segments, 0.2 apart along y.
  TriMesh mesh = make_open_cylinder(0.5, 1.0, 32, 10);
  TriMesh upper = make_open_cylinder(0.45, 1.0, 20, 10);
  for (auto v : upper.vertices())
    upper.set_point(v, upper.point(v) + OpenMesh::Vec3d(0, 1.2, 0));
  append_mesh(mesh, upper);
  MeshEditor ed(mesh);
  std::vector<VertexHandle> low, high;  // the loops at y = 1 and y = 1.2
  for (const auto& loop : boundary_loops(mesh)) {
    const double y = ed.point(loop.front()).y();
    if (std::abs(y - 1.0) < 1e-9)
      low = loop;
    if (std::abs(y - 1.2) < 1e-9)
      high = loop;
  }
  ASSERT_EQ(low.size(), 32u);
  ASSERT_EQ(high.size(), 20u);
  const auto before = capture(mesh);
  const StitchReport r = stitch_loops(ed, low, high);
  EXPECT_EQ(r.loop_vertices, 32u);
  EXPECT_EQ(r.splits, 12u);
  EXPECT_TRUE(connectivity_consistent(mesh));
  const MeshInfo info = compacted_info(mesh);
  EXPECT_TRUE(info.manifold);
  EXPECT_EQ(info.components, 1u);
  EXPECT_EQ(info.boundary_loops, 2u);
  EXPECT_EQ(info.euler_characteristic, 0);
  EXPECT_EQ(info.degenerate_faces, 0u);
  ASSERT_TRUE(ed.undo());
  EXPECT_TRUE(capture(mesh) == before);
}

// A square sheet (a disc) over the sphere's north pole with two Gaussian bumps of height
// kBump, flat near its boundary.
constexpr double kBump = 0.08;
TriMesh bumpy_sheet(std::vector<int>& peaks) {
  TriMesh sheet = make_grid(-0.3, 0.3, -0.3, 0.3, 24, 24, 1.03);
  peaks.clear();
  for (auto v : sheet.vertices()) {
    const auto p = sheet.point(v);
    double h = 0.0;
    for (const double cx : {-0.1, 0.1}) {
      const double r2 = (p[0] - cx) * (p[0] - cx) + p[2] * p[2];
      h += kBump * std::exp(-r2 / (0.05 * 0.05));
      if (r2 < 1e-12)
        peaks.push_back(v.idx());
    }
    sheet.set_point(v, {p[0], p[1] + h, p[2]});
  }
  return sheet;
}

TEST(CutPaste, PastingABumpyDiscOntoASphereKeepsTheBumpsAlongTheNormals) {
  TriMesh mesh = make_icosphere(1.0, 4);
  MeshEditor ed(mesh);
  std::vector<int> peaks;
  const TriMesh sheet = bumpy_sheet(peaks);
  ASSERT_EQ(peaks.size(), 2u);
  const auto before = capture(mesh);

  const PasteReport r = paste_patch(ed, sheet);
  EXPECT_GT(r.refine_splits, 0u);  // the sphere's edges (~0.07 m) are longer than the sheet's
  EXPECT_GT(r.removed_faces, 0u);
  EXPECT_EQ(r.patch_vertices.size(), sheet.n_vertices());
  EXPECT_TRUE(connectivity_consistent(mesh));
  const MeshInfo info = compacted_info(mesh);
  EXPECT_TRUE(info.manifold);
  EXPECT_TRUE(info.closed);
  EXPECT_EQ(info.components, 1u);
  ASSERT_TRUE(info.genus.has_value());
  EXPECT_EQ(*info.genus, 0);
  EXPECT_TRUE(info.outward_oriented);
  EXPECT_EQ(info.degenerate_faces, 0u);
  // The bumps stand on the sphere along its normals: the peak's distance from the centre is the
  // sphere's radius (less the icosphere's sagitta, < 0.002) plus the bump's height.
  for (const int i : peaks) {
    const V3 p = ed.point(r.patch_vertices[static_cast<std::size_t>(i)]);
    EXPECT_NEAR(p.norm(), 1.0 + kBump, 0.004) << "peak " << i;
  }
  // Flat parts of the sheet lie on the sphere.
  std::size_t flat = 0;
  for (auto v : sheet.vertices()) {
    const auto q = sheet.point(v);
    if (std::abs(q[1] - 1.03) < 1e-9 && !sheet.is_boundary(v)) {
      const double rho = std::hypot(q[0], q[2]);
      if (rho < 0.2)
        continue;  // might be in the smoothed band otherwise: measure the middle
      ++flat;
      EXPECT_NEAR(ed.point(r.patch_vertices[static_cast<std::size_t>(v.idx())]).norm(), 1.0, 0.01);
    }
  }
  EXPECT_GT(flat, 0u);

  ASSERT_TRUE(ed.undo());
  EXPECT_TRUE(capture(mesh) == before);
  ASSERT_TRUE(ed.redo());
  EXPECT_TRUE(compacted_info(mesh).closed);
}

TEST(CutPaste, PastingWithoutDetailPreservationKeepsThePatchWhereItWasPlaced) {
  TriMesh mesh = make_icosphere(1.0, 4);
  MeshEditor ed(mesh);
  std::vector<int> peaks;
  const TriMesh sheet = bumpy_sheet(peaks);
  PasteParams p;
  p.detail_preserving = false;
  const PasteReport r = paste_patch(ed, sheet, p);
  const MeshInfo info = compacted_info(mesh);
  EXPECT_TRUE(info.manifold);
  EXPECT_TRUE(info.closed);
  ASSERT_TRUE(info.genus.has_value());
  EXPECT_EQ(*info.genus, 0);
  for (const int i : peaks) {
    const auto q = sheet.point(VertexHandle(i));
    EXPECT_EQ(ed.point(r.patch_vertices[static_cast<std::size_t>(i)]), V3(q[0], q[1], q[2]));
  }
}

TEST(CutPaste, PastingAPatchFacingAwayTurnsItToTheTargetsSide) {
  TriMesh mesh = make_icosphere(1.0, 4);
  MeshEditor ed(mesh);
  std::vector<int> peaks;
  const TriMesh sheet = bumpy_sheet(peaks);
  TriMesh flipped;  // the same sheet, its faces (and normals) reversed
  for (auto v : sheet.vertices())
    flipped.add_vertex(sheet.point(v));
  for (auto f : sheet.faces()) {
    std::vector<VertexHandle> vs;
    for (auto v : sheet.fv_range(f))
      vs.push_back(v);
    flipped.add_face(vs[0], vs[2], vs[1]);
  }
  const PasteReport r = paste_patch(ed, flipped);
  const MeshInfo info = compacted_info(mesh);
  EXPECT_TRUE(info.manifold);
  EXPECT_TRUE(info.closed);
  EXPECT_TRUE(info.outward_oriented);
  ASSERT_TRUE(info.genus.has_value());
  EXPECT_EQ(*info.genus, 0);
  // The patch's faces are turned to the target's orientation; the geometry is the sheet's, so
  // the bumps still stand out of the sphere.
  for (const int i : peaks) {
    EXPECT_NEAR(ed.point(r.patch_vertices[static_cast<std::size_t>(i)]).norm(), 1.0 + kBump, 0.004);
  }
}

template <class F>
std::string invalid_argument_message(F&& f);

TEST(CutPaste, PastingOffTheTargetsEdgeThrowsAndLeavesItUnchanged) {
  // The sheet hangs over the edge of an open grid: the hole would run along the grid's own
  // boundary, which no disc can be snapped to.
  TriMesh mesh = make_grid(-1.0, 0.1, -1.0, 1.0, 30, 50, 1.0);
  MeshEditor ed(mesh);
  const auto before = capture(mesh);
  std::vector<int> peaks;
  const TriMesh sheet = bumpy_sheet(peaks);
  const std::string m = invalid_argument_message([&] { paste_patch(ed, sheet); });
  EXPECT_NE(m.find("paste_patch: hole vertex"), std::string::npos) << m;
  EXPECT_EQ(ed.undo_depth(), 0u);
  EXPECT_EQ(ed.redo_depth(), 0u);
  EXPECT_TRUE(capture(mesh) == before);
}

template <class F>
std::string invalid_argument_message(F&& f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "(no std::invalid_argument)";
}

TEST(CutPaste, BadInputThrowsNamingTheValueAndChangesNothing) {
  TriMesh mesh = make_icosphere(1.0, 3);
  MeshEditor ed(mesh);
  const auto before = capture(mesh);
  CutParams cp;
  cp.snap_fraction = 0.7;
  std::string m =
      invalid_argument_message([&] { cut_with_primitive(ed, half_space_box(0.0), cp); });
  EXPECT_NE(m.find("snap_fraction = 0.7"), std::string::npos) << m;
  ImplicitPrimitive bad;
  bad.radius_m = -1.0;
  m = invalid_argument_message([&] { cut_with_primitive(ed, bad); });
  EXPECT_NE(m.find("-1"), std::string::npos) << m;

  StitchParams sp;
  sp.smooth_rings = 0;
  m = invalid_argument_message([&] { stitch_loops(ed, {}, {}, sp); });
  EXPECT_NE(m.find("smooth_rings = 0"), std::string::npos) << m;
  const std::vector<VertexHandle> not_a_loop = {VertexHandle(0), VertexHandle(1), VertexHandle(2)};
  m = invalid_argument_message([&] { stitch_loops(ed, not_a_loop, not_a_loop); });
  EXPECT_NE(m.find("loop a vertex"), std::string::npos) << m;

  m = invalid_argument_message([&] { paste_patch(ed, make_icosphere(0.2, 1)); });
  EXPECT_NE(m.find("source boundary_loops = 0"), std::string::npos) << m;
  PasteParams pp;
  pp.refine_factor = 0.0;
  m = invalid_argument_message([&] { paste_patch(ed, make_grid(0, 1, 0, 1, 2, 2), pp); });
  EXPECT_NE(m.find("refine_factor = 0"), std::string::npos) << m;

  EXPECT_EQ(ed.undo_depth(), 0u);
  EXPECT_TRUE(capture(mesh) == before);
}

TEST(CutPaste, StitchingLoopsOfATubeWithTheirOwnEndsRefusesNeighbouringLoops) {
  // The two ends of a one-ring tube are joined by edges: a band between them would double
  // those edges.
  TriMesh mesh = make_open_cylinder(0.5, 0.2, 12, 1);
  MeshEditor ed(mesh);
  const auto loops = boundary_loops(mesh);
  ASSERT_EQ(loops.size(), 2u);
  const std::string m = invalid_argument_message([&] { stitch_loops(ed, loops[0], loops[1]); });
  EXPECT_NE(m.find("no edge to loop b"), std::string::npos) << m;
  EXPECT_EQ(ed.undo_depth(), 0u);
}

TEST(CutPasteMutation, AddVertexAndAbortChangeRestoreTheMeshExactly) {
  TriMesh mesh = make_icosphere(1.0, 2);
  MeshEditor ed(mesh);
  const auto before = capture(mesh);
  ed.begin_change("scratch");
  const VertexHandle v = ed.add_vertex({3.0, 0.0, 0.0});
  EXPECT_EQ(ed.nearest_vertex({3.0, 0.1, 0.0}), v);
  EXPECT_FALSE(ed.is_active(v));
  ed.delete_face(FaceHandle(0));
  ed.split_edge(EdgeHandle(5), V3(0.0, 0.0, 0.0));
  ed.abort_change();
  EXPECT_FALSE(ed.change_open());
  EXPECT_TRUE(capture(mesh) == before);
  EXPECT_EQ(ed.undo_depth(), 0u);
  EXPECT_EQ(ed.redo_depth(), 0u);
  EXPECT_NE(ed.nearest_vertex({3.0, 0.1, 0.0}), v);
  EXPECT_THROW(ed.abort_change(), std::logic_error);
}

}  // namespace
}  // namespace sb::modeling::flow
