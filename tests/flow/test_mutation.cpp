// The mutation layer: exact undo/redo of every kind of change, consistency of the spatial index
// and the active set, and the collapse/flip guards.
#include <random>

#include <gtest/gtest.h>

#include "modeling/flow/curvature.h"
#include "modeling/flow/mutation.h"
#include "modeling/flow/vertex_grid.h"
#include "modeling/mesh/primitives.h"
#include "tests/flow/flow_test_util.h"

namespace sb::modeling::flow {
namespace {

using testing::capture;
using testing::compacted_info;
using testing::connectivity_consistent;

// A random mix of moves, splits, collapses, flips, relaxations and flag changes.
void random_edits(MeshEditor& ed, std::mt19937& rng, int count) {
  TriMesh& m = ed.mesh();
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int i = 0; i < count; ++i) {
    std::uniform_int_distribution<int> pick_e(0, static_cast<int>(m.n_edges()) - 1);
    std::uniform_int_distribution<int> pick_v(0, static_cast<int>(m.n_vertices()) - 1);
    const EdgeHandle e(pick_e(rng));
    const VertexHandle v(pick_v(rng));
    switch (i % 6) {
      case 0:
        if (!m.status(v).deleted()) {
          ed.move_vertex(v, ed.point(v) + 0.01 * Eigen::Vector3d(u(rng), u(rng), u(rng)));
        }
        break;
      case 1:
        if (!m.status(e).deleted()) {
          const auto h = m.halfedge_handle(e, 0);
          ed.split_edge(e, 0.5 * (ed.point(m.from_vertex_handle(h)) +
                                  ed.point(m.to_vertex_handle(h))));
        }
        break;
      case 2:
        if (!m.status(e).deleted()) {
          const auto h = m.halfedge_handle(e, 0);
          ed.collapse_edge(h, 0.5 * (ed.point(m.from_vertex_handle(h)) +
                                     ed.point(m.to_vertex_handle(h))));
        }
        break;
      case 3:
        if (!m.status(e).deleted()) {
          ed.flip_edge(e);
        }
        break;
      case 4:
        if (!m.status(v).deleted()) {
          ed.relax_vertex(v, 0.5);
        }
        break;
      default:
        if (!m.status(v).deleted()) {
          ed.set_active(v, !ed.is_active(v));
          ed.set_frozen(v, (i / 6) % 5 == 0);
        }
        break;
    }
  }
}

TEST(Mutation, UndoReturnsTheExactPreviousMeshAndRedoTheExactNext) {
  TriMesh mesh = make_icosphere(1.0, 2);
  MeshEditor ed(mesh);
  std::mt19937 rng(7);
  const auto s0 = capture(mesh);

  ed.begin_change("first");
  random_edits(ed, rng, 300);
  ed.commit_change();
  const auto s1 = capture(mesh);
  ASSERT_NE(s0, s1);
  EXPECT_GT(ed.splits(), 0U);
  EXPECT_GT(ed.collapses(), 0U);
  EXPECT_GT(ed.flips(), 0U);

  ed.begin_change("second");
  random_edits(ed, rng, 300);
  ed.commit_change();
  const auto s2 = capture(mesh);
  EXPECT_EQ(ed.undo_depth(), 2U);
  EXPECT_EQ(ed.undo_label(), "second");

  ASSERT_TRUE(ed.undo());
  EXPECT_EQ(capture(mesh), s1);
  ASSERT_TRUE(ed.undo());
  EXPECT_EQ(capture(mesh), s0);
  EXPECT_FALSE(ed.undo());
  ASSERT_TRUE(ed.redo());
  EXPECT_EQ(capture(mesh), s1);
  ASSERT_TRUE(ed.redo());
  EXPECT_EQ(capture(mesh), s2);
  EXPECT_FALSE(ed.redo());
  ASSERT_TRUE(ed.undo());
  EXPECT_EQ(capture(mesh), s1);
  EXPECT_TRUE(connectivity_consistent(mesh));

  // A new change after an undo drops the redo stack.
  ed.begin_change("third");
  random_edits(ed, rng, 50);
  ed.commit_change();
  EXPECT_EQ(ed.redo_depth(), 0U);
  ASSERT_TRUE(ed.undo());
  EXPECT_EQ(capture(mesh), s1);
}

TEST(Mutation, UndoRestoresTrackedPropertiesIndexAndActiveSet) {
  TriMesh mesh = make_icosphere(1.0, 2);
  OpenMesh::VPropHandleT<double> wetness;
  mesh.add_property(wetness);
  for (auto v : mesh.vertices()) mesh.property(wetness, v) = 0.25;
  MeshEditor ed(mesh);
  ed.track_vertex_property(wetness);
  const VertexHandle v0(3);
  const Eigen::Vector3d p0 = ed.point(v0);

  ed.begin_change("edit");
  ed.set_active(v0, true);
  ed.will_modify(v0);
  mesh.property(wetness, v0) = 0.9;
  ed.move_vertex(v0, p0 + Eigen::Vector3d(0.5, 0, 0));
  const auto h = mesh.halfedge_handle(v0);
  const VertexHandle src = mesh.from_vertex_handle(mesh.halfedge_handle(mesh.edge_handle(h), 0));
  const double src_wetness = mesh.property(wetness, src);
  const VertexHandle vs = ed.split_edge(mesh.edge_handle(h), ed.point(v0));
  ed.commit_change();
  EXPECT_TRUE(ed.is_active(vs));  // a split of an active vertex's edge is active
  EXPECT_DOUBLE_EQ(mesh.property(wetness, vs), src_wetness);  // from the edge's first endpoint
  EXPECT_EQ(ed.active_vertices().size(), 2U);

  ASSERT_TRUE(ed.undo());
  EXPECT_TRUE(ed.active_vertices().empty());
  EXPECT_FALSE(ed.is_active(v0));
  EXPECT_DOUBLE_EQ(mesh.property(wetness, v0), 0.25);
  EXPECT_EQ(ed.nearest_vertex(p0), v0);
  EXPECT_EQ(ed.grid().size(), mesh.n_vertices());
  EXPECT_FALSE(ed.grid().contains(vs.idx()));
}

TEST(Mutation, RandomEditsKeepAValidManifoldAndAConsistentIndex) {
  TriMesh mesh = make_icosphere(1.0, 3);
  MeshEditor ed(mesh);
  std::mt19937 rng(11);
  ed.begin_change("random");
  random_edits(ed, rng, 2000);
  ed.commit_change();
  EXPECT_TRUE(connectivity_consistent(mesh));
  const auto info = compacted_info(mesh);
  EXPECT_TRUE(info.manifold);
  EXPECT_TRUE(info.closed);
  EXPECT_EQ(info.components, 1U);
  ASSERT_TRUE(info.genus.has_value());
  EXPECT_EQ(*info.genus, 0);

  // Index: every live vertex is found by a ball query at its own position, and ball queries
  // agree with brute force.
  std::size_t live = 0;
  for (auto v : mesh.vertices()) {
    ++live;
    ASSERT_TRUE(ed.grid().contains(v.idx()));
  }
  EXPECT_EQ(ed.grid().size(), live);
  const Eigen::Vector3d c(0.3, 0.5, -0.7);
  std::size_t brute = 0;
  for (auto v : mesh.vertices()) {
    if ((ed.point(v) - c).norm() <= 0.4) ++brute;
  }
  EXPECT_EQ(ed.vertices_in_ball(c, 0.4).size(), brute);
  for (const VertexHandle v : ed.active_vertices()) {
    EXPECT_FALSE(mesh.status(v).deleted());
    EXPECT_TRUE(ed.is_active(v));
  }

  ed.collect_garbage();
  EXPECT_EQ(ed.undo_depth(), 0U);
  EXPECT_EQ(ed.grid().size(), mesh.n_vertices());
}

TEST(Mutation, CollapseGuards) {
  // A tetrahedron: every collapse would leave two faces on the same three vertices.
  TriMesh tet = make_icosphere(1.0, 0);
  {
    TriMesh t;
    const auto a = t.add_vertex({0, 0, 0}), b = t.add_vertex({1, 0, 0}),
               c = t.add_vertex({0, 1, 0}), d = t.add_vertex({0, 0, 1});
    t.add_face(a, c, b);
    t.add_face(a, b, d);
    t.add_face(a, d, c);
    t.add_face(b, c, d);
    tet = t;
  }
  MeshEditor ed(tet);
  ed.begin_change("tet");
  for (auto h : tet.halfedges()) {
    EXPECT_EQ(ed.collapse_edge(h, ed.point(tet.to_vertex_handle(h))),
              MutationCheck::kLinkCondition);
  }
  ed.commit_change();

  TriMesh sphere = make_icosphere(1.0, 2);
  MeshEditor es(sphere);
  const auto h = sphere.halfedge_handle(VertexHandle(0));
  es.begin_change("guards");
  es.set_frozen(sphere.to_vertex_handle(h), true);
  EXPECT_EQ(es.collapse_edge(h, es.point(sphere.to_vertex_handle(h))), MutationCheck::kFrozen);
  es.set_frozen(sphere.to_vertex_handle(h), false);
  // Moving the kept vertex far through the surface flips faces.
  EXPECT_EQ(es.check_collapse(h, -2.0 * es.point(sphere.to_vertex_handle(h))),
            MutationCheck::kFoldOver);
  CollapseLimits tight;
  tight.max_result_edge_m = 1e-3;
  EXPECT_EQ(es.check_collapse(h, es.point(sphere.to_vertex_handle(h)), tight),
            MutationCheck::kTooLong);
  EXPECT_EQ(es.collapse_edge(h, es.point(sphere.to_vertex_handle(h))), MutationCheck::kOk);
  es.commit_change();

  // Open grid: boundary vertices are not pulled inside.
  TriMesh grid = make_grid(0, 1, 0, 1, 4, 4);
  MeshEditor eg(grid);
  eg.begin_change("boundary");
  for (auto hh : grid.halfedges()) {
    const auto from = grid.from_vertex_handle(hh);
    if (grid.is_boundary(from) && !grid.is_boundary(grid.edge_handle(hh))) {
      EXPECT_EQ(eg.check_collapse(hh, eg.point(grid.to_vertex_handle(hh))),
                MutationCheck::kBoundary);
    }
  }
  eg.commit_change();
}

TEST(Mutation, FlipGuardsAndValence) {
  TriMesh mesh = make_grid(0, 1, 0, 1, 3, 3);
  MeshEditor ed(mesh);
  ed.begin_change("flip");
  for (auto e : mesh.edges()) {
    if (mesh.is_boundary(e)) {
      EXPECT_EQ(ed.flip_edge(e), MutationCheck::kBoundary);
    }
  }
  // An interior diagonal of the planar grid flips (the quad is convex) and keeps planarity.
  std::size_t flipped = 0;
  for (auto e : mesh.edges()) {
    if (!mesh.is_boundary(e) && ed.flip_edge(e, 0.99) == MutationCheck::kOk) {
      ++flipped;
      break;
    }
  }
  ed.commit_change();
  EXPECT_EQ(flipped, 1U);
  EXPECT_TRUE(connectivity_consistent(mesh));
  for (auto f : mesh.faces()) {
    EXPECT_GT(face_normal(mesh, f).y(), 0.99);
  }
}

TEST(Mutation, MutationOutsideAChangeIsALogicError) {
  TriMesh mesh = make_icosphere(1.0, 1);
  MeshEditor ed(mesh);
  EXPECT_THROW(ed.move_vertex(VertexHandle(0), Eigen::Vector3d::Zero()), std::logic_error);
  ed.begin_change("a");
  EXPECT_THROW(ed.begin_change("b"), std::logic_error);
  EXPECT_THROW(ed.undo(), std::logic_error);
  ed.commit_change();
  EXPECT_THROW(ed.commit_change(), std::logic_error);
}

TEST(Mutation, NearestVertexMatchesBruteForce) {
  TriMesh mesh = make_icosphere(1.0, 3);
  MeshEditor ed(mesh);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-3.0, 3.0);
  for (int i = 0; i < 50; ++i) {
    const Eigen::Vector3d q(u(rng), u(rng), u(rng));
    double best = 1e9;
    for (auto v : mesh.vertices()) best = std::min(best, (ed.point(v) - q).norm());
    EXPECT_DOUBLE_EQ((ed.point(ed.nearest_vertex(q)) - q).norm(), best);
  }
}

// A ball far larger than the mesh (a tool swept across kilometres, a volume with a huge spacing)
// walks only the cells vertices were filed under: it returns every vertex, and returns at all.
// (It walked every cell of its bounding box, up to 2^21 a side: such calls never came back.)
TEST(Mutation, HugeBallQueriesVisitOnlyTheOccupiedCells) {
  TriMesh mesh = make_icosphere(1.0, 3);
  MeshEditor ed(mesh);
  EXPECT_EQ(ed.vertices_in_ball(Eigen::Vector3d::Zero(), 1e30).size(), mesh.n_vertices());
  EXPECT_EQ(ed.vertices_in_ball(Eigen::Vector3d(1e29, 0.0, 0.0), 1e30).size(), mesh.n_vertices());
  EXPECT_TRUE(ed.vertices_in_ball(Eigen::Vector3d(1e6, 0.0, 0.0), 10.0).empty());
  // Moved far away and back, the vertices are still found; the grid cleared and filled again too.
  const VertexHandle v0(0);
  const Eigen::Vector3d p0 = ed.point(v0);
  ed.begin_change("far");
  ed.move_vertex(v0, Eigen::Vector3d(500.0, 0.0, 0.0));
  ed.commit_change();
  EXPECT_EQ(ed.vertices_in_ball(Eigen::Vector3d(500.0, 0.0, 0.0), 1.0).size(), 1U);
  EXPECT_EQ(ed.vertices_in_ball(p0, 1e9).size(), mesh.n_vertices());
  VertexGrid grid(0.1);
  grid.insert(7, Eigen::Vector3d(1.0, 2.0, 3.0));
  grid.clear();
  grid.insert(8, Eigen::Vector3d(-4.0, 0.0, 0.0));
  std::vector<int> seen;
  grid.for_each_candidate(Eigen::Vector3d::Zero(), 1e30, [&](int v) { seen.push_back(v); });
  EXPECT_EQ(seen, std::vector<int>{8});
}

}  // namespace
}  // namespace sb::modeling::flow
