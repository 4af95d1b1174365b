// Collision detection and topology merging (issue 7, part 7): a smooth surface never collides
// with itself, approaching sheets do; drilling right through a sphere makes a hole (genus 1),
// blending a torus onto a sphere closes a handle (genus 1), two parts pushed into each other
// become one, open meshes keep their boundary loops; every merge leaves a consistently oriented
// closed 2-manifold and undoes exactly.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "modeling/flow/collision.h"
#include "modeling/flow/curvature.h"
#include "modeling/flow/merge.h"
#include "modeling/mesh/mesh_info.h"
#include "modeling/mesh/primitives.h"
#include "tests/flow/flow_test_util.h"

namespace sb::modeling::flow {
namespace {

using testing::capture;
using testing::compacted_info;
using testing::connectivity_consistent;

FlowParams primitive_flow() {
  FlowParams p;
  p.remesh.max_edge_m = 0.1;
  p.remesh.min_edge_m = 0.03;
  p.rest_speed_m_per_s = 1e-5;
  return p;
}

void translate(TriMesh& mesh, const Eigen::Vector3d& d) {
  for (auto v : mesh.vertices()) {
    mesh.set_point(v, mesh.point(v) + to_om(d));
  }
}

// Every face's normal agrees with its neighbours' across each edge: each interior edge's two
// halfedges run in opposite directions (guaranteed by the halfedge structure) and the compacted
// mesh is outward oriented as a whole (positive signed volume).
::testing::AssertionResult valid_closed_oriented(const TriMesh& mesh) {
  const auto c = connectivity_consistent(mesh);
  if (!c) return c;
  const auto info = compacted_info(mesh);
  if (!info.closed || !info.manifold || info.nonmanifold_vertices != 0) {
    return ::testing::AssertionFailure() << "closed " << info.closed << " manifold "
                                         << info.manifold;
  }
  if (!info.outward_oriented || !info.genus.has_value()) {
    return ::testing::AssertionFailure() << "not consistently outward oriented";
  }
  return ::testing::AssertionSuccess();
}

TEST(Collision, ASmoothSphereNeverCollidesWithItself) {
  for (int level : {2, 3, 4}) {
    TriMesh mesh = make_icosphere(1.0, level);
    MeshEditor ed(mesh);
    const double edge = compute_mesh_info(mesh).edge_length_mean;
    RemeshParams remesh;
    remesh.max_edge_m = 1.5 * edge;
    remesh.min_edge_m = 0.5 * edge;
    const CollisionParams p = resolve({}, remesh);
    EXPECT_DOUBLE_EQ(p.radius_m, remesh.max_edge_m);
    EXPECT_TRUE(find_all_collisions(ed, p).empty()) << "level " << level;
    // Even with the ring exclusion at its least (1 ring) and a sphere twice the edge length,
    // the normals of one smooth sheet never face each other.
    CollisionParams tight = p;
    tight.neighbour_rings = 1;
    tight.radius_m = 2.0 * edge;
    EXPECT_TRUE(find_all_collisions(ed, tight).empty()) << "level " << level;
  }
}

TEST(Collision, FindsTwoApproachingSheetsAndIgnoresTheirOwnNeighbours) {
  // Two unit spheres 0.05 apart along x: the facing caps collide, nothing else does.
  TriMesh mesh = make_icosphere(1.0, 3);
  TriMesh b = make_icosphere(1.0, 3);
  translate(mesh, {-1.025, 0, 0});
  translate(b, {1.025, 0, 0});
  append_mesh(mesh, b);
  MeshEditor ed(mesh);
  const double edge = compute_mesh_info(mesh).edge_length_mean;
  RemeshParams remesh;
  remesh.max_edge_m = 1.5 * edge;
  remesh.min_edge_m = 0.5 * edge;
  const CollisionParams p = resolve({}, remesh);
  const auto pairs = find_all_collisions(ed, p);
  ASSERT_FALSE(pairs.empty());
  for (const auto& c : pairs) {
    const Eigen::Vector3d pa = ed.point(c.a), pb = ed.point(c.b);
    EXPECT_LT((pa - pb).norm(), p.radius_m);
    EXPECT_LT(pa.x() * pb.x(), 0.0) << "a pair within one sphere";
    EXPECT_LT(c.normal_dot, p.max_normal_dot);
    EXPECT_FALSE(within_rings(mesh, c.a, c.b, p.neighbour_rings));
  }
  // Moved apart beyond the radius, nothing collides.
  TriMesh far = make_icosphere(1.0, 3);
  TriMesh far_b = make_icosphere(1.0, 3);
  translate(far, {-1.0 - p.radius_m, 0, 0});
  translate(far_b, {1.0 + p.radius_m, 0, 0});
  append_mesh(far, far_b);
  MeshEditor ed_far(far);
  EXPECT_TRUE(find_all_collisions(ed_far, p).empty());

  // The tracker freezes both vertices of each pair, and releasing thaws them.
  CollisionTracker tracker(p);
  ed.begin_change("detect");
  std::vector<VertexHandle> all;
  for (auto v : mesh.vertices()) all.push_back(v);
  EXPECT_EQ(tracker.detect_and_freeze(ed, all), pairs.size());
  for (const auto& c : pairs) {
    EXPECT_TRUE(ed.is_frozen(c.a) && ed.is_frozen(c.b));
  }
  EXPECT_EQ(tracker.detect_and_freeze(ed, all), 0u);  // frozen vertices are not probed again
  tracker.release(ed);
  ed.commit_change();
  for (const auto& c : pairs) {
    EXPECT_FALSE(ed.is_frozen(c.a) || ed.is_frozen(c.b));
  }
}

// The cell-wise query (collision.h) finds exactly the pairs of the definition, checked by brute
// force over all pairs: two spheres pushed into each other by random dents, probed by random
// subsets (a pair counts when at least one of its vertices is probed), at the default normal
// threshold and at looser ones where the cells' normal cones cull little.
TEST(Collision, CellWiseQueryFindsTheSamePairsAsBruteForceOnRandomPushes) {
  TriMesh mesh = make_icosphere(1.0, 3);
  TriMesh b = make_icosphere(1.0, 3);
  translate(mesh, {-1.02, 0, 0});
  translate(b, {1.02, 0, 0});
  append_mesh(mesh, b);
  MeshEditor ed(mesh);
  const double edge = compute_mesh_info(mesh).edge_length_mean;
  RemeshParams remesh;
  remesh.max_edge_m = 1.5 * edge;
  remesh.min_edge_m = 0.5 * edge;
  CollisionParams p = resolve({}, remesh);
  p.radius_m = 2.5 * edge;  // larger than the grid's cell: the query looks further than one cell
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::uniform_int_distribution<int> pick(0, static_cast<int>(mesh.n_vertices()) - 1);
  std::size_t found_total = 0;
  for (int round = 0; round < 6; ++round) {
    ed.begin_change("push");
    for (int i = 0; i < 200; ++i) {
      const VertexHandle v(pick(rng));
      const Eigen::Vector3d q = ed.point(v);
      // Push toward the other sphere's side and jitter, so that sheets approach and cross.
      ed.move_vertex(v, q + Eigen::Vector3d(-0.04 * q.x(), 0, 0) +
                            0.3 * edge * Eigen::Vector3d(u(rng), u(rng), u(rng)));
    }
    ed.commit_change();
    std::vector<VertexHandle> probe;
    std::vector<char> probed(mesh.n_vertices(), 0);
    for (auto v : mesh.vertices()) {
      if (round == 0 || u(rng) < 0.3) {
        probe.push_back(v);
        probed[static_cast<std::size_t>(v.idx())] = 1;
      }
    }
    // The default normal threshold, and thresholds at which the cells' normal cones (the
    // query's culling) decide little or nothing: a right angle, and nearly parallel normals
    // (most pairs within the radius pass the normal test and the ring exclusion decides).
    const std::vector<double> thresholds = {p.max_normal_dot, 0.0, 0.999};
    std::vector<std::vector<std::pair<int, int>>> expected(thresholds.size());
    for (auto a : mesh.vertices()) {
      for (auto c : mesh.vertices()) {
        if (a.idx() >= c.idx() || !(probed[static_cast<std::size_t>(a.idx())] ||
                                    probed[static_cast<std::size_t>(c.idx())])) {
          continue;
        }
        if ((ed.point(a) - ed.point(c)).squaredNorm() >= p.radius_m * p.radius_m) {
          continue;
        }
        const double dot = vertex_normal(mesh, a).dot(vertex_normal(mesh, c));
        bool near_on_mesh = false;
        bool rings_known = false;
        for (std::size_t t = 0; t < thresholds.size(); ++t) {
          if (!(dot < thresholds[t])) {
            continue;
          }
          if (!rings_known) {
            near_on_mesh = within_rings(mesh, a, c, p.neighbour_rings);
            rings_known = true;
          }
          if (!near_on_mesh) {
            expected[t].emplace_back(a.idx(), c.idx());
          }
        }
      }
    }
    for (std::size_t t = 0; t < thresholds.size(); ++t) {
      CollisionParams pt = p;
      pt.max_normal_dot = thresholds[t];
      std::vector<std::pair<int, int>> got;
      for (const auto& c : find_collisions(ed, probe, pt)) {
        ASSERT_LT(c.a.idx(), c.b.idx());
        got.emplace_back(c.a.idx(), c.b.idx());
      }
      EXPECT_TRUE(std::is_sorted(got.begin(), got.end()))
          << "round " << round << " max_normal_dot " << pt.max_normal_dot;
      EXPECT_EQ(got, expected[t]) << "round " << round << " max_normal_dot " << pt.max_normal_dot;
      found_total += t == 0 ? got.size() : 0;
    }
    // The loosest threshold finds more than the default (the comparison is not vacuous).
    EXPECT_GT(expected.back().size(), expected.front().size()) << "round " << round;
  }
  EXPECT_GT(found_total, 0u);  // the pushes did bring the sheets together
}

TEST(Mutation, DeleteAndAddFaceUndoExactly) {
  TriMesh mesh = make_icosphere(1.0, 2);
  MeshEditor ed(mesh);
  const auto s0 = capture(mesh);
  const VertexHandle c(0);
  const VertexHandle first = *mesh.vv_range(c).begin();
  ed.begin_change("hole");
  std::vector<FaceHandle> faces;
  for (auto f : mesh.vf_range(c)) faces.push_back(f);
  for (const auto f : faces) ed.delete_face(f);
  ed.commit_change();
  EXPECT_TRUE(mesh.status(c).deleted());
  EXPECT_FALSE(ed.grid().contains(c.idx()));
  EXPECT_EQ(compacted_info(mesh).boundary_loops, 1u);
  const auto s1 = capture(mesh);
  // The hole's loop in the order of its free halfedges.
  std::vector<VertexHandle> ring;
  for (auto h : mesh.voh_range(first)) {
    if (mesh.is_boundary(h)) {
      auto g = h;
      do {
        ring.push_back(mesh.from_vertex_handle(g));
        g = mesh.next_halfedge_handle(g);
      } while (g != h);
      break;
    }
  }
  ASSERT_GE(ring.size(), 5u);
  // Refill it as a triangle fan from ring[0]; each face takes the free side of the loop.
  ed.begin_change("fill");
  EXPECT_FALSE(ed.add_face(ring[1], ring[0], ring[2]).is_valid());  // wrong way round: refused
  for (std::size_t i = 1; i + 1 < ring.size(); ++i) {
    ASSERT_TRUE(ed.add_face(ring[0], ring[i], ring[i + 1]).is_valid()) << i;
  }
  EXPECT_FALSE(ed.add_face(ring[0], ring[1], ring[2]).is_valid());
  ed.commit_change();
  EXPECT_TRUE(valid_closed_oriented(mesh));
  EXPECT_EQ(compacted_info(mesh).genus.value_or(-1), 0);
  ASSERT_TRUE(ed.undo());
  EXPECT_EQ(capture(mesh), s1);
  ASSERT_TRUE(ed.undo());
  EXPECT_EQ(capture(mesh), s0);
  EXPECT_TRUE(ed.grid().contains(c.idx()));
  ASSERT_TRUE(ed.redo());
  EXPECT_EQ(capture(mesh), s1);
}

TEST(Merge, TwoComponentsBecomeOneAndUndoIsExact) {
  TriMesh mesh = make_icosphere(1.0, 3);
  TriMesh b = make_icosphere(1.0, 3);
  translate(mesh, {-1.025, 0, 0});
  translate(b, {1.025, 0, 0});
  append_mesh(mesh, b);
  ASSERT_EQ(compute_mesh_info(mesh).components, 2u);
  MeshEditor ed(mesh);
  const double edge = compute_mesh_info(mesh).edge_length_mean;
  RemeshParams remesh;
  remesh.max_edge_m = 1.5 * edge;
  remesh.min_edge_m = 0.5 * edge;
  CollisionTracker tracker(resolve({}, remesh));
  const auto before = capture(mesh);
  ed.begin_change("merge");
  tracker.add(ed, find_all_collisions(ed, tracker.params()));
  const MergeReport m = merge_collision(ed, tracker.pending(ed), {}, &remesh);
  tracker.release(ed);
  ed.commit_change();
  ASSERT_EQ(m.status, MergeStatus::kMerged) << to_string(m.status);
  EXPECT_GE(m.loop_vertices, 3u);
  EXPECT_EQ(m.added_faces, 2 * m.loop_vertices);
  EXPECT_TRUE(valid_closed_oriented(mesh));
  const auto info = compacted_info(mesh);
  EXPECT_EQ(info.components, 1u);
  EXPECT_EQ(info.genus.value_or(-1), 0);
  for (auto v : mesh.vertices()) {
    if (!mesh.status(v).deleted()) {
      ASSERT_TRUE(mesh.is_manifold(v)) << v.idx();
    }
  }
  ASSERT_TRUE(ed.undo());
  EXPECT_EQ(capture(mesh), before);
  EXPECT_EQ(compacted_info(mesh).components, 2u);
}

TEST(Merge, DrillingASphereRightThroughMakesAHole) {
  TriMesh mesh = make_icosphere(1.0, 4);
  MeshEditor ed(mesh);
  ImplicitPrimitive drill;
  drill.kind = ImplicitPrimitive::Kind::kCylinder;
  drill.radius_m = 0.25;
  drill.half_length_m = 1.5;  // through the whole sphere
  ShapeFlowParams sf;
  sf.speed_m_per_s = 0.5;
  const auto before = capture(mesh);
  ed.begin_change("drill");
  const auto run = apply_primitive_merging(ed, drill, PrimitiveOp::kDrill, sf, primitive_flow(),
                                           {}, {}, 2000);
  ed.commit_change();
  // Not asserted: that the flow comes to rest. A few vertices where the hole meets the outer
  // surface keep creeping against the cylinder wall at about the rest speed (the merge does not
  // wait for them: MergeParams::settle_steps).
  EXPECT_EQ(run.merges, 1u) << to_string(run.last_merge);
  EXPECT_GT(run.collisions, 0u);
  EXPECT_TRUE(valid_closed_oriented(mesh));
  const auto info = compacted_info(mesh);
  EXPECT_EQ(info.components, 1u);
  EXPECT_EQ(info.genus.value_or(-1), 1);
  // The hole is open along the axis, and in the middle it has opened out to the drill's radius.
  for (auto v : mesh.vertices()) {
    if (mesh.status(v).deleted()) continue;
    const Eigen::Vector3d p = ed.point(v);
    EXPECT_GT(std::hypot(p.x(), p.z()), std::abs(p.y()) < 0.5 ? 0.22 : 0.1) << p.transpose();
  }
  ASSERT_TRUE(ed.undo());
  EXPECT_EQ(capture(mesh), before);
}

TEST(Merge, BlendingATorusOntoASphereClosesAHandle) {
  TriMesh mesh = make_icosphere(1.0, 4);
  MeshEditor ed(mesh);
  ImplicitPrimitive torus;
  torus.kind = ImplicitPrimitive::Kind::kTorus;
  torus.centre_m = {1.1, 0, 0};
  torus.axis = {0, 0, 1};
  torus.radius_m = 0.45;
  torus.minor_radius_m = 0.15;  // the ring pierces the sphere twice; the outer arc is a handle
  ShapeFlowParams sf;
  sf.speed_m_per_s = 0.5;
  // Progress is reported after every step of the merging run too.
  FlowParams fp = primitive_flow();
  int last_reported = -1;
  std::size_t reports = 0;
  fp.on_step = [&](const FlowRunReport& so_far, const FlowStepReport&) {
    EXPECT_GE(so_far.steps, last_reported);
    last_reported = so_far.steps;
    ++reports;
  };
  ed.begin_change("blend");
  const auto run = apply_primitive_merging(ed, torus, PrimitiveOp::kBlend, sf, fp);
  ed.commit_change();
  EXPECT_TRUE(run.flow.at_rest);
  EXPECT_EQ(last_reported, run.flow.steps);
  EXPECT_GE(reports, static_cast<std::size_t>(run.flow.steps));
  EXPECT_EQ(run.merges, 1u) << to_string(run.last_merge);
  EXPECT_TRUE(valid_closed_oriented(mesh));
  const auto info = compacted_info(mesh);
  EXPECT_EQ(info.components, 1u);
  EXPECT_EQ(info.genus.value_or(-1), 1);
  // The handle reaches the far side of the ring.
  double max_x = -10;
  for (auto v : mesh.vertices()) {
    if (!mesh.status(v).deleted()) max_x = std::max(max_x, ed.point(v).x());
  }
  EXPECT_NEAR(max_x, 1.1 + 0.45 + 0.15, 0.02);
}

TEST(Merge, PushingTwoPartsIntoEachOtherJoinsThem) {
  TriMesh mesh = make_icosphere(0.5, 4);
  TriMesh b = make_icosphere(0.5, 4);
  translate(mesh, {-0.7, 0, 0});
  translate(b, {0.7, 0, 0});
  append_mesh(mesh, b);
  MeshEditor ed(mesh);
  // A box between the spheres that both caps grow into until they meet in the middle.
  ImplicitPrimitive box;
  box.kind = ImplicitPrimitive::Kind::kBox;
  box.half_extent_m = {0.4, 0.15, 0.15};
  box.radius_m = box.half_extent_m.norm();
  ShapeFlowParams sf;
  sf.speed_m_per_s = 0.5;
  FlowParams fp = primitive_flow();
  fp.remesh.max_edge_m = 0.06;
  fp.remesh.min_edge_m = 0.02;
  ed.begin_change("push");
  const auto run = apply_primitive_merging(ed, box, PrimitiveOp::kBlend, sf, fp);
  ed.commit_change();
  EXPECT_EQ(run.merges, 1u) << to_string(run.last_merge);
  EXPECT_TRUE(valid_closed_oriented(mesh));
  const auto info = compacted_info(mesh);
  EXPECT_EQ(info.components, 1u);
  EXPECT_EQ(info.genus.value_or(-1), 0);
}

TEST(Merge, OpenSheetsKeepTheirBoundaryLoops) {
  // Two square sheets facing each other 0.3 apart (the upper one turned over, normal -y); a box
  // between them pulls their middles together until they merge into one surface with a tube.
  TriMesh mesh = make_grid(-1, 1, -1, 1, 40, 40, 0.0);
  TriMesh top = make_grid(-1, 1, -1, 1, 40, 40, 0.0);
  for (auto v : top.vertices()) {
    const auto p = top.point(v);
    top.set_point(v, OpenMesh::Vec3d(p[0], 0.3 - p[1], -p[2]));  // turned over about x
  }
  append_mesh(mesh, top);
  const auto info0 = compute_mesh_info(mesh);
  ASSERT_EQ(info0.boundary_loops, 2u);
  ASSERT_EQ(info0.components, 2u);
  MeshEditor ed(mesh);
  ImplicitPrimitive box;
  box.kind = ImplicitPrimitive::Kind::kBox;
  box.centre_m = {0, 0.15, 0};
  box.half_extent_m = {0.2, 0.2, 0.2};
  box.radius_m = box.half_extent_m.norm();
  ShapeFlowParams sf;
  sf.speed_m_per_s = 0.5;
  FlowParams fp = primitive_flow();
  fp.remesh.max_edge_m = 0.075;
  fp.remesh.min_edge_m = 0.025;
  ed.begin_change("pull");
  const auto run = apply_primitive_merging(ed, box, PrimitiveOp::kBlend, sf, fp);
  ed.commit_change();
  EXPECT_EQ(run.merges, 1u) << to_string(run.last_merge);
  EXPECT_TRUE(connectivity_consistent(mesh));
  const auto info = compacted_info(mesh);
  EXPECT_TRUE(info.manifold);
  EXPECT_EQ(info.boundary_loops, 2u);
  EXPECT_EQ(info.components, 1u);
}

}  // namespace
}  // namespace sb::modeling::flow
