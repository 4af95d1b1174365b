// Material removal: a straight pass over a flat slab (volume, flat floor, force afterwards),
// passes that leave the model or sweep nothing, steep and random passes (the mesh stays a closed
// 2-manifold), and undo through the mutation layer.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "modeling/flow/mutation.h"
#include "modeling/mesh/mesh_info.h"
#include "modeling/mesh/primitives.h"
#include "modeling/scraping/cutting_force.h"
#include "modeling/scraping/removal.h"
#include "tests/flow/flow_test_util.h"

namespace sb::modeling::scraping {
namespace {

using V3 = Eigen::Vector3d;
using flow::testing::capture;
using flow::testing::compacted_info;
using flow::testing::connectivity_consistent;
constexpr double kDeg = 3.14159265358979323846 / 180.0;

Eigen::Isometry3d blade_at(const V3& origin,
                           const Eigen::Matrix3d& R = Eigen::Matrix3d::Identity()) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = R;
  T.translation() = origin;
  return T;
}

double volume(const TriMesh& mesh) {
  const MeshInfo info = compacted_info(mesh);
  EXPECT_TRUE(info.volume.has_value());
  return info.volume.value_or(0.0);
}

::testing::AssertionResult closed_manifold(const TriMesh& mesh) {
  const auto c = connectivity_consistent(mesh);
  if (!c) {
    return c;
  }
  const MeshInfo info = compacted_info(mesh);
  if (!info.manifold || !info.closed || info.nonmanifold_vertices != 0) {
    return ::testing::AssertionFailure()
           << "manifold " << info.manifold << " closed " << info.closed << " boundary loops "
           << info.boundary_loops << " non-manifold vertices " << info.nonmanifold_vertices;
  }
  for (auto v : mesh.vertices()) {
    if (!to_eigen(mesh.point(v)).allFinite()) {
      return ::testing::AssertionFailure() << "non-finite vertex " << v.idx();
    }
  }
  return ::testing::AssertionSuccess();
}

// A 20 x 20 cm slab, 3 cm thick, top at y = 0, 2 mm grid on the top face.
class Slab : public ::testing::Test {
 protected:
  Slab() : mesh_(make_box(V3(-0.1, -0.03, -0.1), V3(0.1, 0.0, 0.1), 100)), editor_(mesh_) {
    rake_.profile = RakeProfile::straight(0.04);
    rake_.height_m = 0.03;
    params_.max_edge_m = 0.003;
    params_.min_edge_m = 0.001;
  }
  RemovalReport pass(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
    editor_.begin_change("scrape");
    const RemovalReport r = remove_material(editor_, rake_, a, b, params_);
    editor_.commit_change();
    return r;
  }
  TriMesh mesh_;
  flow::MeshEditor editor_;
  Rake rake_;
  RemovalParams params_;
};

TEST_F(Slab, StraightPassRemovesWidthTimesDepthTimesTravelAndLeavesAFlatFloor) {
  const double h = 0.004, L = 0.04, x0 = 0.003, z0 = -0.05, z1 = 0.05;
  const double v0 = volume(mesh_);
  const RemovalReport r = pass(blade_at(V3(x0, -h, z0)), blade_at(V3(x0, -h, z1)));
  EXPECT_TRUE(r.swept);
  EXPECT_GT(r.moved, 0u);
  EXPECT_GT(r.remesh.splits + r.remesh.flips + r.remesh.collapses, 0u);
  ASSERT_TRUE(closed_manifold(mesh_));

  // Volume: the groove's walls are as sharp as the local resolution, so the removed volume may
  // differ from L h travel by at most perimeter * h * max_edge / 2 (removal.h).
  const double travel = z1 - z0;
  const double expected = L * h * travel;
  const double tolerance = 2.0 * (L + travel) * h * params_.max_edge_m / 2.0;
  const double removed = v0 - volume(mesh_);
  EXPECT_NEAR(removed, expected, tolerance);
  RecordProperty("removed_over_expected", std::to_string(removed / expected));

  // Floor: every vertex of the groove's inside is exactly at -h; the top elsewhere untouched.
  const double e = params_.max_edge_m;
  std::size_t floor_vertices = 0;
  for (auto v : mesh_.vertices()) {
    const V3 p = to_eigen(mesh_.point(v));
    if (p.y() < -0.02) {
      continue;  // the slab's bottom and the lower sides
    }
    const bool inside = std::abs(p.x() - x0) < 0.5 * L - e && p.z() > z0 + e && p.z() < z1 - e;
    const bool outside = std::abs(p.x() - x0) > 0.5 * L + e || p.z() < z0 - e || p.z() > z1 + e;
    if (inside) {
      ++floor_vertices;
      EXPECT_NEAR(p.y(), -h, 1e-9) << p.transpose();
    } else if (outside && std::abs(p.x()) < 0.1 && std::abs(p.z()) < 0.1) {
      EXPECT_EQ(p.y(), 0.0) << p.transpose();
    }
    EXPECT_FALSE(in_swept_volume(rake_, blade_at(V3(x0, -h, z0)), blade_at(V3(x0, -h, z1)), p,
                                 params_))
        << "left inside the swept volume: " << p.transpose();
  }
  EXPECT_GT(floor_vertices, 300u);  // about (36 mm / 2 mm) x (94 mm / 2 mm)

  // Forces on the new geometry: nothing left to cut along the groove at depth h; a full chip at
  // 2h; the full L h chip where the groove ends.
  ForceParams fp;
  fp.material = *find_clay("medium_oil_clay");
  const V3 v(0, 0, 0.1);
  PatchExtent pe;
  pe.x_min_m = -0.03;
  pe.x_max_m = 0.03;
  pe.z_min_m = -0.02;
  pe.z_max_m = 0.02;
  pe.cell_m = 0.0005;
  const auto in_groove = blade_at(V3(x0, -h, 0.0));
  const HeightPatch patch = build_height_patch(editor_, in_groove, pe, 0.01);
  EXPECT_LT(rake_force(patch, rake_, fp, in_groove, v).section.chip_area_m2, 0.03 * L * h);
  const auto deeper = blade_at(V3(x0, -2 * h, 0.0));
  EXPECT_NEAR(rake_force(build_height_patch(editor_, deeper, pe, 0.01), rake_, fp, deeper, v)
                  .section.chip_area_m2,
              L * h, 0.03 * L * h);
  const auto ahead = blade_at(V3(x0, -h, z1 + 0.005));
  EXPECT_NEAR(rake_force(build_height_patch(editor_, ahead, pe, 0.01), rake_, fp, ahead, v)
                  .section.chip_area_m2,
              L * h, 0.03 * L * h);

  // The same pass again removes (almost) nothing more.
  const double v1 = volume(mesh_);
  pass(blade_at(V3(x0, -h, z0)), blade_at(V3(x0, -h, z1)));
  EXPECT_LT(std::abs(volume(mesh_) - v1), 0.1 * tolerance);
  ASSERT_TRUE(closed_manifold(mesh_));
}

// Where the cross-section z = const of the mesh crosses its edges.
std::vector<V3> cross_section(const TriMesh& mesh, double z) {
  std::vector<V3> out;
  for (auto e : mesh.edges()) {
    if (mesh.status(e).deleted()) {
      continue;
    }
    const auto h = mesh.halfedge_handle(e, 0);
    const V3 a = to_eigen(mesh.point(mesh.from_vertex_handle(h)));
    const V3 b = to_eigen(mesh.point(mesh.to_vertex_handle(h)));
    if ((a.z() - z) * (b.z() - z) < 0.0) {
      out.push_back(a + (z - a.z()) / (b.z() - a.z()) * (b - a));
    }
  }
  return out;
}

// A straight blade's ends cut the groove's side walls. A point inside the swept volume went
// straight down onto the floor, so each wall was a slanted strip from the floor's last vertices
// to the top's first ones outside, the rim wherever those happened to be (on the demo's buck 0.5
// to 0.8 mm off the wall's plane, saw-toothed). Points nearer a side than the floor now land on
// the side, the rim is split where the old surface leaves the sweep, and the edges across the
// foot where the side meets the floor: the cross-section is an exact L.
TEST_F(Slab, AStraightBladesGrooveHasVerticalWallsAndASharpRim) {
  const double h = 0.004, L = 0.04, x0 = 0.003, z0 = -0.05, z1 = 0.05;
  const RemovalReport r = pass(blade_at(V3(x0, -h, z0)), blade_at(V3(x0, -h, z1)));
  ASSERT_TRUE(closed_manifold(mesh_));
  EXPECT_EQ(compacted_info(mesh_).degenerate_faces, 0u);
  EXPECT_GT(r.creases, 40u);  // rim points along both walls
  EXPECT_GT(r.feet, 40u);     // and foot points
  int walls = 0;
  double off_plane = 0.0;  // from the side's plane, above the foot
  double foot = 0.0;       // within min_edge_m of the floor: from the wall's plane or the floor
  for (double z = z0 + 0.0051; z < z1 - 0.005; z += 0.0023) {
    for (const double side : {x0 - 0.5 * L, x0 + 0.5 * L}) {
      int on_wall = 0;
      for (const V3& p : cross_section(mesh_, z)) {
        if (std::abs(p.x() - side) > 0.003 || !(p.y() < -1e-9) || !(p.y() > -h + 1e-9)) {
          continue;  // the top, the floor, the slab's sides
        }
        ++on_wall;
        const double off = std::abs(p.x() - side);
        if (p.y() > -h + params_.min_edge_m) {
          off_plane = std::max(off_plane, off);
        } else {  // off the corner: the nearer of the wall's plane and the floor's
          foot = std::max(foot, std::min(off, p.y() + h));
        }
      }
      walls += on_wall > 0 ? 1 : 0;
    }
  }
  EXPECT_GE(walls, 70);
  EXPECT_LT(off_plane, 1e-8);  // 1e-9 here; 1e-3 before
  EXPECT_LT(foot, 1e-8);       // 1e-10 here; 0.7 mm with the walls in their planes alone
}

// Where the blade's end runs past the model's own side, the side of the sweep stands in the air:
// the model's side and the top's last vertices there, nearer that side of the sweep than the
// floor, landed on it and pulled the model out to it (2 mm past the slab here); they go down to
// the floor, as the vertices of a side do that the sweep passes.
TEST_F(Slab, APassRunningPastTheModelsSideDoesNotPullItOut) {
  const double h = 0.004, L = 0.04, x0 = 0.082;  // the sweep's side at x = 0.102, the slab's 0.1
  const RemovalReport r = pass(blade_at(V3(x0, -h, -0.05)), blade_at(V3(x0, -h, 0.05)));
  EXPECT_TRUE(r.swept);
  ASSERT_TRUE(closed_manifold(mesh_));
  EXPECT_EQ(compacted_info(mesh_).degenerate_faces, 0u);
  double max_x = -1.0;
  for (auto v : mesh_.vertices()) {
    max_x = std::max(max_x, to_eigen(mesh_.point(v)).x());
  }
  EXPECT_LE(max_x, 0.1 + 1e-12);
  // The groove's inner wall is still in its plane (the side of the sweep in the clay).
  double off_plane = 0.0;
  for (double z = -0.0449; z < 0.045; z += 0.0023) {
    for (const V3& p : cross_section(mesh_, z)) {
      if (std::abs(p.x() - (x0 - 0.5 * L)) < 0.003 && p.y() < -1e-9 && p.y() > -h + 0.001) {
        off_plane = std::max(off_plane, std::abs(p.x() - (x0 - 0.5 * L)));
      }
    }
  }
  EXPECT_LT(off_plane, 1e-8);
}

// The hands hold the blade at its rake angle, the plate leaning back from the edge: down the
// blade's up axis a point lands ahead of itself by its depth x tan(lean). Where a stroke leaves
// the slab through its end face, the points cut there landed beyond the face, a lip the blade
// never touched (1.7 mm at 8 mm and 12 degrees); leaning forward, the same at the face it enters
// by. Every landing now stays in the clay.
TEST_F(Slab, ALeaningBladeLeavesNoLipWhereItEntersOrLeaves) {
  const double depth = 0.008;
  for (const double lean_deg : {12.0, -12.0}) {
    for (const int passes : {1, 60}) {
      SCOPED_TRACE(::testing::Message() << "lean " << lean_deg << " deg, " << passes << " passes");
      TriMesh mesh = make_box(V3(-0.1, -0.03, -0.1), V3(0.1, 0.0, 0.1), 100);
      flow::MeshEditor editor(mesh);
      const Eigen::Matrix3d R = Eigen::AngleAxisd(-lean_deg * kDeg, V3::UnitX()).toRotationMatrix();
      RemovalReport r;
      for (int i = 0; i < passes; ++i) {
        const double z0 = -0.12 + 0.24 * i / passes, z1 = -0.12 + 0.24 * (i + 1) / passes;
        editor.begin_change("scrape");
        r = remove_material(editor, rake_, blade_at(V3(0.0, -depth, z0), R),
                            blade_at(V3(0.0, -depth, z1), R), params_);
        editor.commit_change();
      }
      ASSERT_TRUE(closed_manifold(mesh));
      double beyond = 0.0, floor_off = 0.0;
      for (auto v : mesh.vertices()) {
        const V3 p = to_eigen(mesh.point(v));
        beyond = std::max(beyond, std::abs(p.z()) - 0.1);
        if (std::abs(p.x()) < 0.015 && std::abs(p.z()) < 0.09 && p.y() > -depth - 0.001) {
          floor_off = std::max(floor_off, std::abs(p.y() + depth));
        }
      }
      EXPECT_LT(beyond, 2e-4);
      // And the groove was cut: its floor stands at the edge's depth all along.
      EXPECT_LT(floor_off, 1e-6);
    }
  }
}

// A stroke is cut in passes, one per geometry update, each starting where the last ended. The
// slab's vertices on a plate two passes share (here rows of the grid, every 6 mm) could be in
// neither by rounding: a fin of uncut clay then stood across the groove at that row, from the
// floor up to the old top.
TEST_F(Slab, PassesSharingPlatesLeaveNoFinBetweenThem) {
  const double h = 0.004, L = 0.04, x0 = 0.003;
  // The plates on rows of the grid exactly: the z of a vertex of each row, as the mesh has it.
  std::vector<double> plates;
  for (int k = 0; k <= 16; ++k) {
    const double want = -0.05 + 0.006 * k;
    double best = 1.0;
    for (auto v : mesh_.vertices()) {
      const double z = mesh_.point(v)[2];
      best = std::abs(z - want) < std::abs(best - want) ? z : best;
    }
    plates.push_back(best);
  }
  for (std::size_t k = 0; k + 1 < plates.size(); ++k) {
    pass(blade_at(V3(x0, -h, plates[k])), blade_at(V3(x0, -h, plates[k + 1])));
  }
  ASSERT_TRUE(closed_manifold(mesh_));
  std::size_t inside = 0;
  std::size_t left_high = 0;
  for (auto v : mesh_.vertices()) {
    const V3 p = to_eigen(mesh_.point(v));
    if (std::abs(p.x() - x0) < 0.5 * L - params_.max_edge_m && p.z() > -0.045 && p.z() < 0.04 &&
        p.y() > -0.02) {
      ++inside;
      left_high += std::abs(p.y() + h) > 1e-9 ? 1 : 0;
    }
  }
  EXPECT_GT(inside, 300u);
  EXPECT_EQ(left_high, 0u);
}

// A stroke cut in many short passes (one per geometry update, as the rake tool cuts it): each
// pass's end plate leaves a wall the next one flattens, and triangles of it could end up turned
// over on the floor, drawn as spikes. None is left facing down.
TEST_F(Slab, AStrokeCutInManyPassesLeavesNoFaceTurnedOver) {
  const double h = 0.004, x0 = 0.003, step = 0.0015;
  for (int k = 0; k < 60; ++k) {
    const double z = -0.05 + step * k;
    pass(blade_at(V3(x0, -h, z)), blade_at(V3(x0, -h, z + step)));
  }
  ASSERT_TRUE(closed_manifold(mesh_));
  int turned = 0;
  for (auto f : mesh_.faces()) {
    std::array<V3, 3> p;
    int k = 0;
    for (auto v : mesh_.fv_range(f)) {
      p[static_cast<std::size_t>(k++)] = to_eigen(mesh_.point(v));
    }
    const V3 n = (p[1] - p[0]).cross(p[2] - p[0]);
    const double y = (p[0].y() + p[1].y() + p[2].y()) / 3.0;
    turned += y > -0.02 && n.y() < -0.5 * n.norm() ? 1 : 0;  // not the slab's bottom
  }
  EXPECT_EQ(turned, 0);
}

TEST_F(Slab, ForceBlendsBetweenGeometryUpdatesWithoutAStep) {
  // The haptic loop holds the patch from before a geometry update and the one after; the blade
  // has moved into material the update has just removed.
  const double h = 0.003, L = 0.04;
  PatchExtent pe;
  pe.x_min_m = -0.03;
  pe.x_max_m = 0.03;
  pe.z_min_m = -0.03;
  pe.z_max_m = 0.03;
  pe.cell_m = 0.0005;
  const auto probe = blade_at(V3(0.0, -h, -0.01));
  const HeightPatch before = build_height_patch(editor_, probe, pe, 0.01);
  pass(blade_at(V3(0.0, -h, -0.04)), blade_at(V3(0.0, -h, 0.0)));
  const HeightPatch after = build_height_patch(editor_, probe, pe, 0.01);
  ForceParams fp;
  fp.material = *find_clay("soft_oil_clay");
  const V3 v(0, 0, 0.2);
  const RakeForce f_before = rake_force(before, rake_, fp, probe, v);
  const RakeForce f_after = rake_force(after, rake_, fp, probe, v);
  ASSERT_NEAR(f_before.section.chip_area_m2, L * h, 0.03 * L * h);
  ASSERT_LT(f_after.section.chip_area_m2, 0.05 * L * h);

  // 30 Hz geometry, 1 kHz ticks: the force walks from old to new over one period.
  const std::int64_t period = 33'333'333, published = 1'000'000'000;
  EXPECT_EQ(snapshot_blend(published, published, period), 0.0);
  EXPECT_EQ(snapshot_blend(published - 5, published, period), 0.0);
  EXPECT_EQ(snapshot_blend(published + 2 * period, published, period), 1.0);
  EXPECT_EQ(snapshot_blend(published, published, 0), 1.0);
  V3 last = f_before.total_n;
  double largest_step = 0.0;
  for (std::int64_t t = published; t <= published + period + 1'000'000; t += 1'000'000) {
    const double lambda = snapshot_blend(t, published, period);
    const RakeForce f = rake_force_blended(before, after, lambda, rake_, fp, probe, v);
    EXPECT_TRUE(f.total_n.isApprox((1 - lambda) * f_before.total_n + lambda * f_after.total_n,
                                   1e-12));
    EXPECT_TRUE((f.hands.left_n + f.hands.right_n).isApprox(f.total_n, 1e-12));
    largest_step = std::max(largest_step, (f.total_n - last).norm());
    last = f.total_n;
  }
  EXPECT_TRUE(last.isApprox(f_after.total_n, 1e-12));
  // Without blending the force would drop by all of it in one tick; blended, by 1/33 per tick.
  const double jump = (f_before.total_n - f_after.total_n).norm();
  EXPECT_GT(jump, 1.0);
  EXPECT_LT(largest_step, 0.04 * jump);
}

TEST_F(Slab, UndoReturnsTheExactPreviousMesh) {
  const auto before = capture(mesh_);
  pass(blade_at(V3(0, -0.003, -0.03)), blade_at(V3(0.01, -0.005, 0.04)));
  const auto after = capture(mesh_);
  ASSERT_FALSE(after == before);
  ASSERT_TRUE(editor_.undo());
  EXPECT_TRUE(capture(mesh_) == before);
  ASSERT_TRUE(editor_.redo());
  EXPECT_TRUE(capture(mesh_) == after);
}

TEST_F(Slab, PassesThatSweepNothingChangeNothing) {
  const auto before = capture(mesh_);
  // Above the model.
  RemovalReport r = pass(blade_at(V3(0, 0.01, -0.05)), blade_at(V3(0, 0.01, 0.05)));
  EXPECT_EQ(r.moved, 0u);
  // Beside it.
  r = pass(blade_at(V3(0.3, -0.01, -0.05)), blade_at(V3(0.3, -0.01, 0.05)));
  EXPECT_EQ(r.moved, 0u);
  // Moving in the blade's own plane (sliding along the edge, plunging): no volume is swept.
  r = pass(blade_at(V3(0, -0.005, 0)), blade_at(V3(0.03, -0.005, 0)));
  EXPECT_EQ(r.moved, 0u);
  r = pass(blade_at(V3(0, 0.01, 0.02)), blade_at(V3(0, -0.01, 0.02)));
  EXPECT_EQ(r.moved, 0u);
  EXPECT_FALSE(r.swept);
  EXPECT_TRUE(capture(mesh_) == before);
}

TEST_F(Slab, PassesThatLeaveTheModelAndSteepPassesKeepAClosedManifold) {
  const double v0 = volume(mesh_);
  // Through the whole slab, entering and leaving through its sides.
  pass(blade_at(V3(0.0, -0.004, -0.15)), blade_at(V3(0.0, -0.004, 0.15)));
  ASSERT_TRUE(closed_manifold(mesh_));
  // Over its edge, half the blade outside.
  pass(blade_at(V3(0.095, -0.003, -0.05)), blade_at(V3(0.095, -0.003, 0.05)));
  ASSERT_TRUE(closed_manifold(mesh_));
  // Steep: the edge turned 70 deg from the horizontal, cutting into a corner of the slab.
  pass(blade_at(V3(-0.1, -0.005, -0.12), Eigen::AngleAxisd(70 * kDeg, V3::UnitZ()).matrix()),
       blade_at(V3(-0.1, -0.005, -0.06), Eigen::AngleAxisd(70 * kDeg, V3::UnitZ()).matrix()));
  ASSERT_TRUE(closed_manifold(mesh_));
  // Tilted back 50 deg and yawing while it cuts.
  pass(blade_at(V3(-0.05, -0.002, 0.0), Eigen::AngleAxisd(-50 * kDeg, V3::UnitX()).matrix()),
       blade_at(V3(-0.02, -0.006, 0.06),
                (Eigen::AngleAxisd(0.6, V3::UnitY()) * Eigen::AngleAxisd(-50 * kDeg, V3::UnitX()))
                    .matrix()));
  ASSERT_TRUE(closed_manifold(mesh_));
  // Known limit (removal.h): where a pass enters or leaves through a wall parallel to the
  // blade's up axis, that wall's strip above the floor is flattened onto the floor's edge line;
  // the layer refuses to collapse faces among coincident vertices, so zero-area faces stay
  // there, and only there: on the slab's side planes.
  std::size_t degenerate = 0;
  for (auto f : mesh_.faces()) {
    auto it = mesh_.cfv_iter(f);
    const V3 a = to_eigen(mesh_.point(*it)), b = to_eigen(mesh_.point(*++it)),
             c = to_eigen(mesh_.point(*++it));
    if ((b - a).cross(c - a).norm() > 1e-14) {
      continue;
    }
    ++degenerate;
    for (const V3& p : {a, b, c}) {
      const bool on_side = std::abs(std::abs(p.x()) - 0.1) < 1e-3 ||
                           std::abs(std::abs(p.z()) - 0.1) < 1e-3;
      EXPECT_TRUE(on_side) << "zero-area face away from the slab's sides at " << p.transpose();
    }
  }
  RecordProperty("degenerate_faces_on_sides", std::to_string(degenerate));
  const double removed = v0 - volume(mesh_);
  EXPECT_GT(removed, 0.04 * 0.004 * 0.2 * 0.8);  // at least most of the first, through-pass
}

TEST_F(Slab, DeepAndShallowPassesKeepTheirFloors) {
  for (const double h : {0.0003, 0.015}) {  // a tenth of the resolution; half the slab
    const double v0 = volume(mesh_);
    const double x0 = h < 0.001 ? -0.05 : 0.05;
    pass(blade_at(V3(x0, -h, -0.04)), blade_at(V3(x0, -h, 0.04)));
    ASSERT_TRUE(closed_manifold(mesh_)) << h;
    const MeshInfo info = compacted_info(mesh_);
    EXPECT_EQ(info.degenerate_faces, 0u) << h;
    const double expected = 0.04 * h * 0.08;
    const double tolerance = 2.0 * (0.04 + 0.08) * h * params_.max_edge_m / 2.0;
    EXPECT_NEAR(v0 - volume(mesh_), expected, tolerance) << h;
    std::size_t floor = 0;
    for (auto v : mesh_.vertices()) {
      const V3 p = to_eigen(mesh_.point(v));
      if (p.y() > -0.025 && std::abs(p.x() - x0) < 0.02 - 0.003 && std::abs(p.z()) < 0.04 - 0.003) {
        ++floor;
        EXPECT_NEAR(p.y(), -h, 1e-9) << h << ": " << p.transpose();
      }
    }
    EXPECT_GT(floor, 100u) << h;
  }
}

TEST_F(Slab, CurvedBladeLeavesItsArcAsTheFloor) {
  rake_.profile = RakeProfile::arc(0.04, 0.005);
  const double depth = 0.002;  // of the joint line; the arc's bottom reaches depth + 5 mm
  pass(blade_at(V3(0, -depth, -0.04)), blade_at(V3(0, -depth, 0.04)));
  ASSERT_TRUE(closed_manifold(mesh_));
  std::size_t checked = 0;
  for (auto v : mesh_.vertices()) {
    const V3 p = to_eigen(mesh_.point(v));
    if (p.y() < -0.02 || std::abs(p.x()) > 0.02 - 0.003 || std::abs(p.z()) > 0.04 - 0.003) {
      continue;
    }
    ++checked;
    EXPECT_NEAR(p.y(), -depth - rake_.profile.reach_m(p.x()), 5e-5) << p.transpose();
  }
  EXPECT_GT(checked, 200u);
}

// Two overlapping grooves leave a ridge where their floors meet. Its crest was a chord between
// whatever vertices each pass had left on either side, 0.1 to 0.3 mm under the true crest and
// saw-toothed at triangle size; the second pass now places points on the crest itself.
TEST_F(Slab, TheRidgeBetweenTwoGroovesKeepsItsCrest) {
  rake_.profile = RakeProfile::arc(0.04, 0.005);
  const double depth = 0.002;
  const double half_gap = 0.018;  // the grooves' middles at x = -+18 mm, the crest at x = 0
  pass(blade_at(V3(-half_gap, -depth, -0.05)), blade_at(V3(-half_gap, -depth, 0.05)));
  const RemovalReport second =
      pass(blade_at(V3(half_gap, -depth, -0.05)), blade_at(V3(half_gap, -depth, 0.05)));
  ASSERT_TRUE(closed_manifold(mesh_));
  EXPECT_GT(second.creases, 30u);
  EXPECT_EQ(compacted_info(mesh_).degenerate_faces, 0u);
  const double crest_y = -depth - rake_.profile.reach_m(half_gap);
  ASSERT_LT(crest_y, -0.0025);  // below the slab's top: a ridge between the floors
  // The highest point of each cross-section z = const near the crest, against the crest.
  int slices = 0;
  int on_crest = 0;
  double worst = 0.0;
  for (double z = -0.0297; z <= 0.03; z += 0.0015) {  // between the grid's rows
    double top = -1.0;
    for (auto f : mesh_.faces()) {
      std::array<V3, 3> p;
      int k = 0;
      for (auto v : mesh_.fv_range(f)) {
        p[static_cast<std::size_t>(k++)] = to_eigen(mesh_.point(v));
      }
      for (int i = 0; i < 3; ++i) {
        const V3& a = p[static_cast<std::size_t>(i)];
        const V3& b = p[static_cast<std::size_t>((i + 1) % 3)];
        if ((a.z() - z) * (b.z() - z) < 0.0) {
          const V3 x = a + (z - a.z()) / (b.z() - a.z()) * (b - a);
          if (std::abs(x.x()) < 0.003) {
            top = std::max(top, x.y());
          }
        }
      }
    }
    ++slices;
    const double below = crest_y - top;
    EXPECT_GT(below, -1e-5) << "z " << z;  // nothing stands above the crest
    on_crest += below < 2e-5 ? 1 : 0;
    worst = std::max(worst, below);
  }
  EXPECT_GE(on_crest, slices * 9 / 10) << "worst " << worst;
  EXPECT_LT(worst, 2e-4);
}

TEST(WholeMeshBaseline, SameMeshAsTheSpatialIndex) {
  // The benchmark's baseline tests every vertex; it must cut exactly what the indexed pass cuts.
  TriMesh a = make_box(V3(-0.05, -0.02, -0.05), V3(0.05, 0.0, 0.05), 40);
  TriMesh b = a;
  flow::MeshEditor ea(a), eb(b);
  Rake rake;
  RemovalParams params;
  const auto from = blade_at(V3(0.0, -0.003, -0.03),
                             Eigen::AngleAxisd(-0.2, V3::UnitX()).toRotationMatrix());
  const auto to = blade_at(V3(0.01, -0.004, 0.03),
                           Eigen::AngleAxisd(-0.2, V3::UnitX()).toRotationMatrix());
  ea.begin_change("indexed");
  const RemovalReport ra = remove_material(ea, rake, from, to, params);
  ea.commit_change();
  params.whole_mesh = true;
  eb.begin_change("whole");
  const RemovalReport rb = remove_material(eb, rake, from, to, params);
  eb.commit_change();
  EXPECT_GT(ra.moved, 0u);
  EXPECT_EQ(ra.moved, rb.moved);
  EXPECT_GT(rb.candidates, ra.candidates);
  // Everything but colours and normals: OpenMesh leaves a new vertex's colour and normal
  // uninitialised (its vector type has no default value; the layer does not maintain normals),
  // so split-created vertices of two meshes may differ there.
  auto state_a = capture(a), state_b = capture(b);
  state_a.colors.clear();
  state_b.colors.clear();
  state_a.vnormals.clear();
  state_b.vnormals.clear();
  EXPECT_TRUE(state_a == state_b);
}

TEST(SweptVolume, InsideOutsideOfOneSweep) {
  Rake rake;
  rake.profile = RakeProfile::straight(0.04);
  rake.height_m = 0.02;
  const auto a = blade_at(V3(0, 0, 0));
  const auto b = blade_at(V3(0, 0, 0.1));
  EXPECT_TRUE(in_swept_volume(rake, a, b, V3(0.01, 0.01, 0.05)));
  EXPECT_FALSE(in_swept_volume(rake, a, b, V3(0.01, 0.03, 0.05)));   // above the plate
  EXPECT_FALSE(in_swept_volume(rake, a, b, V3(0.01, -0.001, 0.05)));  // below the edge
  EXPECT_FALSE(in_swept_volume(rake, a, b, V3(0.03, 0.01, 0.05)));   // beyond the blade's end
  EXPECT_FALSE(in_swept_volume(rake, a, b, V3(0.0, 0.01, -0.01)));   // behind the start
  EXPECT_FALSE(in_swept_volume(rake, a, b, V3(0.0, 0.01, 0.11)));    // ahead of the end
  // A blade yawing about its middle sweeps its ends, not its middle.
  const auto turned = blade_at(V3(0, 0, 0), Eigen::AngleAxisd(0.5, V3::UnitY()).matrix());
  EXPECT_TRUE(in_swept_volume(rake, a, turned, V3(0.018, 0.01, -0.004)));
  EXPECT_FALSE(in_swept_volume(rake, a, turned, V3(0.018, 0.01, 0.004)));
}

TEST(RandomPasses, ClosedManifoldThroughoutAndUndoneExactly) {
  TriMesh mesh = make_icosphere(0.05, 4);
  flow::MeshEditor editor(mesh);
  const auto initial = capture(mesh);
  Rake rake;
  rake.profile = RakeProfile::arc(0.03, 0.004);
  rake.height_m = 0.04;
  RemovalParams params;
  params.max_edge_m = 0.004;
  params.min_edge_m = 0.0015;
  std::mt19937 rng(8);
  std::uniform_real_distribution<double> uni(-1.0, 1.0);
  const auto random_unit = [&]() {
    V3 v;
    do {
      v = V3(uni(rng), uni(rng), uni(rng));
    } while (v.norm() < 0.1 || v.norm() > 1.0);
    return V3(v.normalized());
  };
  const auto random_pose = [&](double reach) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = Eigen::AngleAxisd(3.14159 * uni(rng), random_unit()).toRotationMatrix();
    T.translation() = reach * V3(uni(rng), uni(rng), uni(rng));
    return T;
  };
  const int passes = 30;
  std::size_t moved = 0, degenerate_left = 0;
  for (int i = 0; i < passes; ++i) {
    const Eigen::Isometry3d a = random_pose(0.06);
    Eigen::Isometry3d b = a;
    // Mostly across the blade (cutting), sometimes turning as well.
    b.translation() += 0.04 * (a.linear().col(2) + 0.5 * random_unit());
    if (i % 3 == 0) {
      b.linear() = a.linear() * Eigen::AngleAxisd(0.4 * uni(rng), V3::UnitY()).toRotationMatrix();
    }
    editor.begin_change("pass");
    const RemovalReport r = remove_material(editor, rake, a, b, params);
    moved += r.moved;
    degenerate_left += r.degenerate_left;
    editor.commit_change();
    ASSERT_TRUE(closed_manifold(mesh)) << "after pass " << i;
  }
  EXPECT_GT(moved, 100u);  // the passes really cut
  // Oblique passes over a sphere flatten a few faces the layer will not remove (removal.h);
  // they must stay rare.
  EXPECT_LT(compacted_info(mesh).degenerate_faces, mesh.n_faces() / 100);
  RecordProperty("degenerate_left", std::to_string(degenerate_left));
  for (int i = 0; i < passes; ++i) {
    ASSERT_TRUE(editor.undo());
  }
  EXPECT_TRUE(capture(mesh) == initial);
}

// Strokes made of many small updates, as a rake tool makes them, each update's garbage
// compacted (MeshEditor::compact_tail) mid-stroke and the rest once the stroke is committed:
// the mesh stays a closed manifold whose every live halfedge is consistent, the compaction
// changes no volume, the tails end with no deleted element, and undo and redo stay exact.
// (Compaction once rewrote the stale next of a halfedge the stroke had deleted, which set a
// live halfedge's prev to it: the next pass's circulation never ended.)
TEST(RakeStrokes, CompactedMidStrokeStayClosedAndUndoExactly) {
  TriMesh mesh = make_box(V3(-0.06, -0.03, -0.06), V3(0.06, 0.0, 0.06), 30);
  flow::MeshEditor editor(mesh);
  Rake rake;
  rake.profile = RakeProfile::straight(0.03);
  rake.height_m = 0.03;
  RemovalParams params;
  params.max_edge_m = 0.004;
  params.min_edge_m = 0.0015;
  std::vector<flow::testing::MeshState> states{capture(mesh)};
  std::size_t compacted = 0;
  for (int k = 0; k < 6; ++k) {
    const double depth = 0.002 + 0.003 * k, x = k % 2 == 0 ? -0.02 : 0.02;
    editor.begin_change("stroke");
    for (int u = 0; u < 20; ++u) {
      const double z0 = -0.05 + 0.005 * u;
      remove_material(editor, rake, blade_at(V3(x, -depth, z0)),
                      blade_at(V3(x, -depth, z0 + 0.005)), params);
      const double before = volume(mesh);
      compacted += editor.compact_tail();
      ASSERT_TRUE(connectivity_consistent(mesh)) << "stroke " << k << " update " << u;
      ASSERT_EQ(editor.tail_garbage(), 0U);
      ASSERT_NEAR(volume(mesh), before, 1e-15) << "stroke " << k << " update " << u;
    }
    editor.commit_change();
    compacted += editor.compact_tail();
    ASSERT_TRUE(closed_manifold(mesh)) << "stroke " << k;
    states.push_back(capture(mesh));
  }
  EXPECT_GT(compacted, 1000U);  // the strokes really made garbage
  for (std::size_t k = states.size() - 1; k > 0; --k) {
    ASSERT_TRUE(editor.undo());
    EXPECT_TRUE(capture(mesh) == states[k - 1]) << "undo to " << k - 1;
  }
  for (std::size_t k = 1; k < states.size(); ++k) {
    ASSERT_TRUE(editor.redo());
    EXPECT_TRUE(capture(mesh) == states[k]) << "redo to " << k;
  }
  EXPECT_TRUE(closed_manifold(mesh));
}

}  // namespace
}  // namespace sb::modeling::scraping
