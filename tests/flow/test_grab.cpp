// Force-based editing: Hooke force and its reaction from a snapshot, the finite-support
// Gaussian, pull (bump), push (dent), drag, local versus global radius, undo.
#include <algorithm>
#include <cmath>

#include <gtest/gtest.h>

#include "modeling/flow/grab.h"
#include "modeling/mesh/primitives.h"
#include "tests/flow/flow_test_util.h"

namespace sb::modeling::flow {
namespace {

using testing::capture;
using testing::compacted_info;
using testing::connectivity_consistent;

TEST(Grab, HookeForceAndReactionFromASnapshot) {
  const Eigen::Vector3d f = hooke_force(200.0, {0.1, 0, 0}, {0, 0, 0});
  EXPECT_TRUE(f.isApprox(Eigen::Vector3d(20.0, 0, 0)));
  GrabSnapshot s;
  EXPECT_EQ(grab_reaction_force(s, {1, 2, 3}), Eigen::Vector3d::Zero());  // not engaged
  s.engaged = true;
  s.stiffness_n_per_m = 200.0;
  s.p_surface_m = {0, 1, 0};
  EXPECT_TRUE(grab_reaction_force(s, {0, 1.05, 0}).isApprox(Eigen::Vector3d(0, -10.0, 0)));
}

TEST(Grab, FiniteGaussianHasFiniteSupport) {
  const double r = 0.2;
  EXPECT_DOUBLE_EQ(finite_gaussian(0.0, r), 1.0);
  EXPECT_NEAR(finite_gaussian(r * (1 - 1e-12), r), 0.0, 1e-9);
  EXPECT_EQ(finite_gaussian(r, r), 0.0);
  EXPECT_EQ(finite_gaussian(2 * r, r), 0.0);
  double prev = 1.0;
  for (int i = 1; i <= 100; ++i) {
    const double s = finite_gaussian(r * i / 100.0, r);
    EXPECT_LT(s, prev);
    EXPECT_GE(s, 0.0);
    prev = s;
  }
}

struct GrabRun {
  TriMesh original;
  TriMesh mesh;
  Eigen::Vector3d anchor;
  double final_force_n;
};

FlowParams grab_flow() {
  FlowParams p;
  p.remesh.max_edge_m = 0.1;
  p.remesh.min_edge_m = 0.03;
  p.rest_speed_m_per_s = 1e-7;
  return p;
}

void drive(GrabTool& tool, MeshEditor& ed, const Eigen::Vector3d& cursor, int max_steps) {
  for (int i = 0; i < max_steps; ++i) {
    tool.step(ed, cursor);
    if ((tool.snapshot().p_surface_m - cursor).norm() < 1e-3) break;
  }
}

TEST(Grab, SmallRadiusPullRaisesALocalBumpAndUndoRestores) {
  TriMesh mesh = make_icosphere(1.0, 4);
  const TriMesh original = mesh;
  MeshEditor ed(mesh);
  GrabParams g;
  g.radius_m = 0.3;
  GrabTool tool(g, grab_flow());
  const auto before = capture(mesh);
  tool.begin(ed, {0, 1.01, 0});
  const auto v0 = tool.snapshot().version;
  const Eigen::Vector3d cursor(0, 1.25, 0);
  EXPECT_NEAR(tool.force(cursor).y(), 100.0 * 0.25, 1e-9);
  drive(tool, ed, cursor, 4000);
  EXPECT_GT(tool.snapshot().version, v0);
  EXPECT_LT((tool.snapshot().p_surface_m - cursor).norm(), 1e-3);
  EXPECT_LT(grab_reaction_force(tool.snapshot(), cursor).norm(), 0.1);
  tool.end(ed);
  EXPECT_FALSE(tool.engaged());
  EXPECT_TRUE(ed.active_vertices().empty());

  // Outside the support (plus the one-ring margin the region may grow by) nothing moved.
  for (auto v : original.vertices()) {
    const Eigen::Vector3d p = to_eigen(original.point(v));
    if ((p - Eigen::Vector3d(0, 1, 0)).norm() > 0.3 + 0.25) {
      ASSERT_EQ(mesh.point(v), original.point(v));
    }
  }
  EXPECT_TRUE(connectivity_consistent(mesh));
  const auto info = compacted_info(mesh);
  EXPECT_TRUE(info.closed && info.manifold);
  EXPECT_EQ(info.genus.value_or(-1), 0);
  ASSERT_TRUE(ed.undo());
  EXPECT_EQ(capture(mesh), before);
}

// Pulling off the mesh's axes: the grabbed point settles on the cursor within a few hundred
// steps and nothing overshoots it. The grab used to follow whichever vertex was nearest, which
// remeshing slid off the peak: the peak was pulled on past the cursor (to 1.25 - 1.36 for a
// cursor at 1.2, and a second bump to 1.44 beside it) and 5000 steps never came to rest.
TEST(Grab, AnOffAxisPullSettlesOnTheCursorWithoutOvershoot) {
  for (const Eigen::Vector3d& pick :
       {Eigen::Vector3d(0.8, 0.6, 0.0), Eigen::Vector3d(Eigen::Vector3d(1, 1, 1).normalized())}) {
    for (const double radius : {0.2, 0.3, 0.4}) {
      TriMesh mesh = make_icosphere(1.0, 4);
      MeshEditor ed(mesh);
      GrabParams g;
      g.radius_m = radius;
      GrabTool tool(g, grab_flow());
      const Eigen::Vector3d dir = pick.normalized();
      const Eigen::Vector3d cursor = 1.2 * dir;
      tool.begin(ed, pick);
      int steps = 0;
      while (steps < 5000 && (tool.snapshot().p_surface_m - cursor).norm() >= 1e-3) {
        tool.step(ed, cursor);
        ++steps;
      }
      tool.end(ed);
      EXPECT_LT(steps, 1000) << pick.transpose() << " r " << radius;
      double extent = 0.0;
      double farthest = 0.0;
      for (const auto v : mesh.vertices()) {
        extent = std::max(extent, to_eigen(mesh.point(v)).dot(dir));
        farthest = std::max(farthest, to_eigen(mesh.point(v)).norm());
      }
      EXPECT_LT(extent, 1.22) << pick.transpose() << " r " << radius;
      EXPECT_LT(farthest, 1.22) << pick.transpose() << " r " << radius;
      const auto info = compacted_info(mesh);
      EXPECT_TRUE(info.closed && info.manifold);
    }
  }
}

TEST(Grab, PushMakesADentAndDragFollowsTheCursor) {
  TriMesh mesh = make_icosphere(1.0, 4);
  MeshEditor ed(mesh);
  GrabParams g;
  g.radius_m = 0.3;
  GrabTool tool(g, grab_flow());
  tool.begin(ed, {0, 1, 0});
  drive(tool, ed, {0, 0.85, 0}, 4000);
  EXPECT_NEAR(tool.snapshot().p_surface_m.y(), 0.85, 2e-3);
  tool.end(ed);

  // Drag: the cursor moves sideways in small steps; the grabbed point follows.
  tool.begin(ed, {1, 0, 0});
  for (int k = 1; k <= 10; ++k) {
    drive(tool, ed, Eigen::Vector3d(1.0 + 0.02 * k, 0.015 * k, 0), 50);
  }
  drive(tool, ed, {1.2, 0.15, 0}, 4000);
  EXPECT_LT((tool.snapshot().p_surface_m - Eigen::Vector3d(1.2, 0.15, 0)).norm(), 2e-3);
  tool.end(ed);
  EXPECT_EQ(ed.undo_depth(), 2U);
  EXPECT_TRUE(connectivity_consistent(mesh));
  EXPECT_TRUE(compacted_info(mesh).manifold);
}

TEST(Grab, LargeRadiusDeformsGloballySmallRadiusLocally) {
  const auto south_moved = [](double radius) {
    TriMesh mesh = make_icosphere(1.0, 3);
    const TriMesh original = mesh;
    MeshEditor ed(mesh);
    GrabParams g;
    g.radius_m = radius;
    FlowParams p = grab_flow();
    p.remesh.max_edge_m = 0.3;
    p.remesh.min_edge_m = 0.05;
    GrabTool tool(g, p);
    tool.begin(ed, {0, 1, 0});
    drive(tool, ed, {0, 1.3, 0}, 4000);
    tool.end(ed);
    const VertexHandle south = ed.nearest_vertex({0, -1, 0});
    std::size_t moved = 0;
    for (auto v : original.vertices()) {
      moved += (!mesh.status(v).deleted() && mesh.point(v) != original.point(v)) ? 1 : 0;
    }
    return std::make_pair((to_eigen(mesh.point(south)) - Eigen::Vector3d(0, -1, 0)).norm(),
                          static_cast<double>(moved) / static_cast<double>(original.n_vertices()));
  };
  const auto [south_global, frac_global] = south_moved(3.0);
  const auto [south_local, frac_local] = south_moved(0.3);
  EXPECT_GT(south_global, 0.01);
  EXPECT_GT(frac_global, 0.95);
  EXPECT_EQ(south_local, 0.0);
  EXPECT_LT(frac_local, 0.2);
}

// The remeshing passes keep what they found from one step to the next while the connectivity is
// theirs (flow.cpp: the flip pass's quiet set, the split passes' marks). Two drags stepped in
// turn on two copies of a mesh never find their own state (each step follows the other
// mesh's), so they remesh from scratch every step: all three meshes must end bit-identical.
TEST(Grab, DragGivesTheSameMeshWithAndWithoutKeptRemeshingState) {
  const int n = 60;
  const double spacing = 1.0 / n;
  const double radius = 12.0 * spacing;
  const int steps = 60;
  const TriMesh grid = make_grid(0, 1, 0, 1, n, n);
  TriMesh alone = grid;  // three copies alike (a copy's state need not equal the original's)
  TriMesh first = grid;
  TriMesh second = grid;
  FlowParams params;
  params.remesh.max_edge_m = 2.0 * spacing;
  params.remesh.min_edge_m = 0.5 * spacing;
  GrabParams grab;
  grab.radius_m = radius;
  const Eigen::Vector3d centre(0.5, 0.0, 0.5);
  const auto cursor = [&](int k) {
    const double s = static_cast<double>(k) / steps;
    return Eigen::Vector3d(centre + Eigen::Vector3d(0.6 * radius * s, 1.5 * radius * s, 0.0));
  };
  MeshEditor ea(alone), eb(first), ec(second);
  GrabTool ta(grab, params), tb(grab, params), tc(grab, params);
  ta.begin(ea, centre);
  tb.begin(eb, centre);
  tc.begin(ec, centre);
  RemeshReport total;
  for (int k = 1; k <= steps; ++k) {
    const RemeshReport r = ta.step(ea, cursor(k)).remesh;
    total.splits += r.splits;
    total.collapses += r.collapses;
    total.flips += r.flips;
  }
  for (int k = 1; k <= steps; ++k) {
    tb.step(eb, cursor(k));
    tc.step(ec, cursor(k));
  }
  ta.end(ea);
  tb.end(eb);
  tc.end(ec);
  EXPECT_GT(total.splits, 20u);  // the drag remeshes: the test compares something
  EXPECT_GT(total.flips, 20u);
  // Everything, vertex colours included (a split vertex's colour once came from whatever memory
  // the thread's earlier meshes left: MeshEditor::split_edge sets it now).
  EXPECT_TRUE(capture(alone) == capture(first));
  EXPECT_TRUE(capture(alone) == capture(second));
  EXPECT_TRUE(connectivity_consistent(alone));
}

TEST(Grab, BadParametersAreRejected) {
  GrabParams g;
  g.radius_m = -1;
  EXPECT_THROW(GrabTool(g, grab_flow()), std::invalid_argument);
  g.radius_m = 0.1;
  g.stiffness_n_per_m = 0;
  EXPECT_THROW(GrabTool(g, grab_flow()), std::invalid_argument);
}

}  // namespace
}  // namespace sb::modeling::flow
