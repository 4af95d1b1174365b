// Surface flow over the active region: mean-curvature flow of a sphere against the analytic
// solution, the CFL step, locality (the outside stays bit-identical), remeshing bounds, open
// meshes with fixed and sliding boundaries, undo of a whole flow.
#include <gtest/gtest.h>

#include <cmath>
#include <set>

#include "modeling/flow/curvature.h"
#include "modeling/flow/flow.h"
#include "modeling/mesh/mesh_info.h"
#include "modeling/mesh/primitives.h"
#include "tests/flow/flow_test_util.h"

namespace sb::modeling::flow {
namespace {

using testing::capture;
using testing::compacted_info;
using testing::connectivity_consistent;

void activate_all(MeshEditor& ed) {
  for (auto v : ed.mesh().vertices()) ed.set_active(v, true);
}

struct Radii {
  double mean = 0, min = 1e9, max = 0;
};
Radii radii(const TriMesh& m) {
  Radii r;
  std::size_t n = 0;
  for (auto v : m.vertices()) {
    const double d = to_eigen(m.point(v)).norm();
    r.mean += d;
    r.min = std::min(r.min, d);
    r.max = std::max(r.max, d);
    ++n;
  }
  r.mean /= static_cast<double>(n);
  return r;
}

TEST(Flow, SphereUnderMeanCurvatureFlowFollowsTheAnalyticRadius) {
  // r(t) = sqrt(r0^2 - 4 t) for S_t = laplace_beltrami(S) = -2 H n. Tolerance: the mean radius
  // within 1.5 % of r0 of the analytic value, the spread (max - min radius) within 2 % of the
  // mean, at t = 0.04, 0.08, 0.12 (r from 1 to 0.72).
  TriMesh mesh = make_icosphere(1.0, 3);
  MeshEditor ed(mesh);
  FlowParams p;
  p.remesh.max_edge_m = 0.2;
  p.remesh.min_edge_m = 0.09;
  p.diffusion_coefficient = 1.0;
  ed.begin_change("mcf");
  activate_all(ed);
  double t = 0.0;
  std::size_t collapses = 0;
  for (const double t_check : {0.04, 0.08, 0.12}) {
    const auto run = run_flow(ed, mean_curvature_velocity(), p, 100000, t_check - t);
    t += run.time_s;
    ASSERT_NEAR(t, t_check, 1e-12);
    const Radii r = radii(mesh);
    const double expected = std::sqrt(1.0 - 4.0 * t);
    EXPECT_NEAR(r.mean, expected, 0.015) << "t = " << t;
    EXPECT_LT((r.max - r.min) / r.mean, 0.02) << "t = " << t;
    collapses = ed.collapses();
  }
  ed.commit_change();
  EXPECT_GT(collapses, 0U);  // the shrinking sphere was remeshed on the way
  EXPECT_TRUE(connectivity_consistent(mesh));
  const auto info = compacted_info(mesh);
  EXPECT_TRUE(info.closed && info.manifold);
  EXPECT_EQ(info.genus.value_or(-1), 0);
}

TEST(Flow, StepHonoursCfl) {
  TriMesh mesh = make_icosphere(1.0, 3);
  MeshEditor ed(mesh);
  FlowParams p;
  p.remesh.max_edge_m = 0.3;
  p.remesh.min_edge_m = 0.05;
  p.remesh_enabled = false;
  p.cfl_fraction = 0.8;
  // Outward speed growing with height: a pure advection field (no diffusion bound).
  const VelocityFn vel = [](const TriMesh& m, VertexHandle v) {
    const Eigen::Vector3d q = to_eigen(m.point(v));
    return Eigen::Vector3d(3.0 * (q.y() + 1.0) * q.normalized());
  };
  ed.begin_change("cfl");
  activate_all(ed);
  for (int i = 0; i < 5; ++i) {
    // The bound, computed independently of the step.
    double min_edge = 1e9, max_speed = 0.0;
    for (auto e : mesh.edges()) min_edge = std::min(min_edge, mesh.calc_edge_length(e));
    for (auto v : mesh.vertices()) max_speed = std::max(max_speed, vel(mesh, v).norm());
    const auto before = capture(mesh);
    const auto step = flow_step(ed, vel, p);
    EXPECT_LE(step.dt_s, 0.8 * min_edge / max_speed * (1 + 1e-12));
    EXPECT_NEAR(step.dt_s, 0.8 * step.min_edge_m / step.max_speed_m_per_s, 1e-15);
    // No vertex moved farther than cfl * m_e.
    for (std::size_t k = 0; k < mesh.n_vertices(); ++k) {
      const Eigen::Vector3d a(before.points[3 * k], before.points[3 * k + 1],
                              before.points[3 * k + 2]);
      const Eigen::Vector3d b = to_eigen(mesh.point(VertexHandle(static_cast<int>(k))));
      EXPECT_LE((b - a).norm(), 0.8 * min_edge * (1 + 1e-9));
    }
  }
  ed.commit_change();
}

// A compact bump: outward speed in a ball of radius 0.3 around the north pole for a while.
VelocityFn bump(const Eigen::Vector3d& centre, double radius, double speed) {
  return [=](const TriMesh& m, VertexHandle v) {
    const Eigen::Vector3d q = to_eigen(m.point(v));
    const double d = (q - centre).norm() / radius;
    if (d >= 1.0) return Eigen::Vector3d::Zero().eval();
    const double w = (1 - d * d) * (1 - d * d);
    return Eigen::Vector3d(speed * w * vertex_normal(m, v));
  };
}

TEST(Flow, LocalFlowLeavesTheOutsideBitIdenticalAndKeepsEdgeBounds) {
  TriMesh mesh = make_icosphere(1.0, 4);
  const TriMesh original = mesh;
  MeshEditor ed(mesh);
  FlowParams p;
  p.remesh.max_edge_m = 0.09;
  p.remesh.min_edge_m = 0.03;
  p.rest_speed_m_per_s = 1e-6;
  const Eigen::Vector3d pole(0, 1, 0);
  const auto vel = bump(pole, 0.3, 1.0);
  const auto before = capture(mesh);
  ed.begin_change("bump");
  for (const VertexHandle v : ed.vertices_in_ball(pole, 0.3)) ed.set_active(v, true);
  std::set<int> ever_active;
  double t = 0.0;
  for (int i = 0; i < 400 && t < 0.25; ++i) {
    for (const VertexHandle v : ed.active_vertices()) ever_active.insert(v.idx());
    const auto step = flow_step(ed, vel, p);
    t += step.dt_s;
    ASSERT_FALSE(step.at_rest);
    // Remeshing bounds in the edited region after every step.
    for (const VertexHandle v : ed.active_vertices()) {
      for (auto w : mesh.vv_range(v)) {
        if (ed.is_active(w)) {
          ASSERT_LE((ed.point(w) - ed.point(v)).norm(), p.remesh.max_edge_m * (1 + 1e-12));
        }
      }
    }
  }
  ed.commit_change();
  EXPECT_GT(ed.splits(), 0U);
  EXPECT_GT(to_eigen(mesh.point(ed.nearest_vertex(pole * 1.3))).norm(), 1.15);  // it grew

  // Short edges the collapse guards refused are rare.
  std::size_t region_edges = 0, short_edges = 0;
  for (auto e : mesh.edges()) {
    const auto h = mesh.halfedge_handle(e, 0);
    if (ever_active.count(mesh.from_vertex_handle(h).idx()) &&
        ever_active.count(mesh.to_vertex_handle(h).idx())) {
      ++region_edges;
      short_edges += mesh.calc_edge_length(e) < p.remesh.min_edge_m ? 1 : 0;
    }
  }
  EXPECT_LT(static_cast<double>(short_edges), 0.02 * static_cast<double>(region_edges));

  // Outside: every vertex never active, and every face none of whose vertices was active, is
  // exactly as before.
  std::size_t outside = 0;
  for (auto v : original.vertices()) {
    if (ever_active.count(v.idx())) continue;
    ++outside;
    ASSERT_EQ(mesh.point(v), original.point(v));
    ASSERT_FALSE(mesh.status(v).deleted());
  }
  EXPECT_GT(outside, original.n_vertices() / 2);
  for (auto f : original.faces()) {
    bool touched = false;
    for (auto v : original.fv_range(f)) touched = touched || ever_active.count(v.idx()) > 0;
    if (touched) continue;
    auto a = original.fv_range(f).to_vector();
    auto b = mesh.fv_range(f).to_vector();
    ASSERT_EQ(a, b);
  }
  EXPECT_TRUE(connectivity_consistent(mesh));
  const auto info = compacted_info(mesh);
  EXPECT_TRUE(info.closed && info.manifold);
  EXPECT_EQ(info.genus.value_or(-1), 0);

  // The whole flow is one change: undo restores the exact mesh.
  ASSERT_TRUE(ed.undo());
  EXPECT_EQ(capture(mesh), before);
}

TEST(Flow, RegionComesToRestAndEmpties) {
  TriMesh mesh = make_icosphere(1.0, 3);
  MeshEditor ed(mesh);
  FlowParams p;
  p.remesh.max_edge_m = 0.25;
  p.remesh.min_edge_m = 0.06;
  p.rest_speed_m_per_s = 1e-4;
  p.max_dt_s = 0.5;  // speed = 1/s * distance to go: no overshoot with dt <= 1 s
  const Eigen::Vector3d pole(0, 1, 0);
  // Grow outward until the radius reaches 1.2, then stop: a target shape.
  const VelocityFn vel = [&](const TriMesh& m, VertexHandle v) {
    const Eigen::Vector3d q = to_eigen(m.point(v));
    if ((q.normalized() - pole).norm() > 0.5) return Eigen::Vector3d::Zero().eval();
    return Eigen::Vector3d(std::max(0.0, 1.2 - q.norm()) * q.normalized());
  };
  // Progress: one call per step with the run so far; the last is the step that found the
  // region at rest.
  std::vector<std::pair<int, bool>> calls;
  p.on_step = [&](const FlowRunReport& so_far, const FlowStepReport& step) {
    calls.emplace_back(so_far.steps, step.at_rest);
  };
  ed.begin_change("rest");
  for (const VertexHandle v : ed.vertices_in_ball(pole, 0.5)) ed.set_active(v, true);
  const auto run = run_flow(ed, vel, p, 5000);
  ed.commit_change();
  ASSERT_EQ(calls.size(), static_cast<std::size_t>(run.steps) + 1);
  for (int i = 0; i < run.steps; ++i) {
    EXPECT_EQ(calls[static_cast<std::size_t>(i)], std::make_pair(i + 1, false));
  }
  EXPECT_EQ(calls.back(), std::make_pair(run.steps, true));
  EXPECT_TRUE(run.at_rest) << run.steps << " steps, t = " << run.time_s << ", max active "
                           << run.max_active << ", now " << ed.active_vertices().size();
  EXPECT_TRUE(ed.active_vertices().empty());
  EXPECT_NEAR(to_eigen(mesh.point(ed.nearest_vertex(pole * 1.2))).norm(), 1.2, 1e-3);
}

TEST(Flow, OpenMeshFixedBoundaryStaysAndSlidingBoundarySlides) {
  for (const auto mode : {BoundaryMode::kFixed, BoundaryMode::kSliding}) {
    TriMesh mesh = make_grid(0, 1, 0, 1, 20, 20);
    const TriMesh original = mesh;
    MeshEditor ed(mesh);
    FlowParams p;
    p.remesh.max_edge_m = 0.08;
    p.remesh.min_edge_m = 0.02;
    p.boundary = mode;
    // Up and along +x, strongest in the middle.
    const VelocityFn vel = [](const TriMesh& m, VertexHandle v) {
      const Eigen::Vector3d q = to_eigen(m.point(v));
      const double w = std::sin(3.14159 * q.x()) * std::sin(3.14159 * q.z());
      return Eigen::Vector3d(0.3 * w + 0.1, w, 0.0);
    };
    ed.begin_change("open");
    activate_all(ed);
    for (int i = 0; i < 60; ++i) flow_step(ed, vel, p);
    ed.commit_change();
    EXPECT_TRUE(connectivity_consistent(mesh));
    const auto info = compacted_info(mesh);
    EXPECT_TRUE(info.manifold);
    EXPECT_EQ(info.boundary_loops, 1U);
    std::size_t slid = 0;
    for (auto v : original.vertices()) {
      if (!original.is_boundary(v)) continue;
      const Eigen::Vector3d a = to_eigen(original.point(v));
      const Eigen::Vector3d b = to_eigen(mesh.point(v));
      ASSERT_FALSE(mesh.status(v).deleted());
      if (mode == BoundaryMode::kFixed) {
        ASSERT_EQ(a, b);
      } else {
        // Sliding along z = 0 / z = 1 runs: stays on the boundary line, moves along x.
        EXPECT_EQ(a.y(), b.y());
        EXPECT_EQ(a.z(), b.z());
        if (b.x() != a.x()) ++slid;
      }
    }
    if (mode == BoundaryMode::kSliding) {
      EXPECT_GT(slid, 10U);
    }
    EXPECT_GT(radii(mesh).max, 0.5);  // the interior rose
  }
}

// The flip pass keeps a quiet set from one pass to the next (flow.cpp, FlipMemo): a vertex that
// joins the region later, next to an edge with a gain, still gets its flip, as does the region
// after an undo brings the irregular edge back.
TEST(Flow, FlipPassSeesWhatJoinsTheRegionAndWhatUndoBringsBack) {
  TriMesh mesh = make_grid(0, 1, 0, 1, 20, 20);
  MeshEditor ed(mesh);
  RemeshParams p;
  p.max_edge_m = 10.0;  // no splits
  p.min_edge_m = 1e-6;  // no collapses
  p.relax_weight = 0.0;
  // An interior edge near one corner, flipped away from valence 6 (gain 4 to flip it back).
  const VertexHandle corner = ed.nearest_vertex(Eigen::Vector3d(0.2, 0.0, 0.2));
  EdgeHandle e;
  for (auto h : mesh.voh_range(corner)) {
    if (!mesh.is_boundary(mesh.edge_handle(h))) {
      e = mesh.edge_handle(h);
      break;
    }
  }
  ASSERT_TRUE(e.is_valid());
  ed.begin_change("irregular");
  ASSERT_EQ(ed.flip_edge(e), MutationCheck::kOk);
  ed.commit_change();
  const auto near = [&](const Eigen::Vector3d& c, double r) {
    std::vector<VertexHandle> out;
    for (auto v : mesh.vertices()) {
      if ((ed.point(v) - c).norm() < r) out.push_back(v);
    }
    return out;
  };
  ed.begin_change("flips");
  // A regular patch far from it: nothing to flip, twice (the second pass from the quiet set).
  for (const VertexHandle v : near(Eigen::Vector3d(0.75, 0.0, 0.75), 0.15)) ed.set_active(v, true);
  EXPECT_EQ(remesh_active(ed, p, BoundaryMode::kFixed).flips, 0u);
  EXPECT_EQ(remesh_active(ed, p, BoundaryMode::kFixed).flips, 0u);
  // The region grows over the irregular edge without any change of connectivity.
  for (const VertexHandle v : near(Eigen::Vector3d(0.2, 0.0, 0.2), 0.15)) ed.set_active(v, true);
  EXPECT_EQ(remesh_active(ed, p, BoundaryMode::kFixed).flips, 1u);
  EXPECT_EQ(remesh_active(ed, p, BoundaryMode::kFixed).flips, 0u);
  ed.clear_active();
  ed.commit_change();
  // Undo brings the irregular edge back under a region whose vertices were all quiet.
  ASSERT_TRUE(ed.undo());
  ed.begin_change("again");
  for (const VertexHandle v : near(Eigen::Vector3d(0.2, 0.0, 0.2), 0.15)) ed.set_active(v, true);
  EXPECT_EQ(remesh_active(ed, p, BoundaryMode::kFixed).flips, 1u);
  ed.clear_active();
  ed.commit_change();
}

TEST(Flow, BadParametersAreRejected) {
  FlowParams p;
  EXPECT_THROW(validate(p), std::invalid_argument);  // no edge bounds
  p.remesh.max_edge_m = 0.1;
  p.remesh.min_edge_m = 0.06;  // > max / 2
  EXPECT_THROW(validate(p), std::invalid_argument);
  p.remesh.min_edge_m = 0.04;
  EXPECT_NO_THROW(validate(p));
  p.cfl_fraction = 1.5;
  EXPECT_THROW(validate(p), std::invalid_argument);
}

}  // namespace
}  // namespace sb::modeling::flow
