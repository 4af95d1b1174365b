// The mutation layer: exact undo/redo of every kind of change, consistency of the spatial index
// and the active set, and the collapse/flip guards.
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <vector>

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
using testing::MeshState;

// A random mix of moves, splits, collapses, flips, relaxations and flag changes; with a radius,
// only of the edges and vertices within it of centre (the rest of the mesh never touched, as in
// a tool's edit).
void random_edits(MeshEditor& ed, std::mt19937& rng, int count,
                  const Eigen::Vector3d& centre = Eigen::Vector3d::Zero(),
                  double radius = std::numeric_limits<double>::infinity()) {
  TriMesh& m = ed.mesh();
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int i = 0; i < count; ++i) {
    std::uniform_int_distribution<int> pick_e(0, static_cast<int>(m.n_edges()) - 1);
    std::uniform_int_distribution<int> pick_v(0, static_cast<int>(m.n_vertices()) - 1);
    EdgeHandle e(pick_e(rng));
    VertexHandle v(pick_v(rng));
    const auto inside = [&](VertexHandle w) { return (ed.point(w) - centre).norm() < radius; };
    for (int draw = 0; draw < 100000 && std::isfinite(radius); ++draw) {
      const auto h = m.halfedge_handle(e, 0);
      if (!m.status(e).deleted() && inside(m.from_vertex_handle(h)) &&
          inside(m.to_vertex_handle(h))) {
        break;
      }
      e = EdgeHandle(pick_e(rng));
    }
    for (int draw = 0; draw < 100000 && std::isfinite(radius); ++draw) {
      if (!m.status(v).deleted() && inside(v)) {
        break;
      }
      v = VertexHandle(pick_v(rng));
    }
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

// The live surface as a set: each live face's corner positions (rotated to start at the
// smallest, so the orientation counts) with each corner's tracked values, sorted. Equal for
// two meshes that differ only in how their elements are numbered.
std::vector<std::vector<double>> live_surface(const MeshEditor& ed,
                                              OpenMesh::VPropHandleT<double> wetness) {
  const TriMesh& m = ed.mesh();
  std::vector<std::vector<double>> faces;
  for (auto f : m.faces()) {
    std::vector<std::vector<double>> corners;
    for (auto v : m.fv_range(f)) {
      const auto p = m.point(v);
      corners.push_back({p[0], p[1], p[2], m.property(wetness, v), ed.is_active(v) ? 1.0 : 0.0,
                         ed.is_frozen(v) ? 1.0 : 0.0});
    }
    std::rotate(corners.begin(), std::min_element(corners.begin(), corners.end()), corners.end());
    std::vector<double> row;
    for (const auto& c : corners)
      row.insert(row.end(), c.begin(), c.end());
    faces.push_back(std::move(row));
  }
  std::sort(faces.begin(), faces.end());
  return faces;
}

// What the editor keeps beside the mesh agrees with it: every live vertex is in the index (and
// nothing else), the active list is exactly the live active vertices, every live vertex's and
// face's halfedge is live and belongs to it.
::testing::AssertionResult editor_consistent(const MeshEditor& ed) {
  const TriMesh& m = ed.mesh();
  std::size_t live = 0, active = 0;
  for (auto v : m.vertices()) {
    ++live;
    if (!ed.grid().contains(v.idx())) {
      return ::testing::AssertionFailure() << "vertex " << v.idx() << " not in the index";
    }
    active += ed.is_active(v) ? 1 : 0;
    const auto h = m.halfedge_handle(v);
    if (h.is_valid() && (m.status(m.edge_handle(h)).deleted() || m.from_vertex_handle(h) != v)) {
      return ::testing::AssertionFailure() << "vertex " << v.idx() << ": bad halfedge";
    }
  }
  if (ed.grid().size() != live) {
    return ::testing::AssertionFailure() << "index holds " << ed.grid().size() << " of " << live;
  }
  if (ed.active_vertices().size() != active) {
    return ::testing::AssertionFailure()
           << "active list " << ed.active_vertices().size() << ", active vertices " << active;
  }
  for (const VertexHandle v : ed.active_vertices()) {
    if (m.status(v).deleted() || !ed.is_active(v)) {
      return ::testing::AssertionFailure() << "active list holds " << v.idx();
    }
  }
  for (auto f : m.faces()) {
    const auto h = m.halfedge_handle(f);
    if (m.status(m.edge_handle(h)).deleted() || m.face_handle(h) != f) {
      return ::testing::AssertionFailure() << "face " << f.idx() << ": bad halfedge";
    }
  }
  return connectivity_consistent(m);
}

// compact_tail removes what a change created and deleted again, mid-change or once committed,
// renumbers only the change's own elements, keeps the surface, the tracked properties, the
// index and the active set, and keeps undo exact: undo gives the mesh before the change bit for
// bit, redo the compacted one.
// An icosphere with a tool's vertex property (a different value at every vertex).
TriMesh wet_icosphere(int subdivisions, OpenMesh::VPropHandleT<double>& wetness) {
  TriMesh mesh = make_icosphere(1.0, subdivisions);
  mesh.add_property(wetness);
  for (auto v : mesh.vertices())
    mesh.property(wetness, v) = 0.001 * v.idx();
  return mesh;
}

TEST(Mutation, CompactTailRemovesTheChangesGarbageAndKeepsUndoExact) {
  OpenMesh::VPropHandleT<double> wetness;
  TriMesh mesh = wet_icosphere(3, wetness);
  MeshEditor ed(mesh);
  ed.track_vertex_property(wetness);
  std::mt19937 rng(5);
  const auto s0 = capture(mesh);
  const std::size_t nv0 = mesh.n_vertices(), nf0 = mesh.n_faces();
  EXPECT_EQ(ed.compact_tail(), 0U);  // no change yet

  ed.begin_change("first");
  random_edits(ed, rng, 3000);
  const std::size_t garbage = ed.tail_garbage();
  ASSERT_GT(garbage, 100U);
  EXPECT_EQ(ed.compact_tail(garbage + 1), 0U);  // below the caller's minimum: nothing moves
  const auto surface = live_surface(ed, wetness);
  const std::size_t nv = mesh.n_vertices();
  std::vector<double> older;  // the vertices before the change keep their numbers
  for (std::size_t i = 0; i < nv0; ++i)
    older.push_back(mesh.point(VertexHandle(int(i)))[0]);
  EXPECT_EQ(ed.compact_tail(), garbage);
  EXPECT_EQ(ed.tail_garbage(), 0U);
  EXPECT_LT(mesh.n_vertices(), nv);
  for (std::size_t i = nv0; i < mesh.n_vertices(); ++i) {
    EXPECT_FALSE(mesh.status(VertexHandle(int(i))).deleted());
  }
  for (std::size_t i = nf0; i < mesh.n_faces(); ++i) {
    EXPECT_FALSE(mesh.status(FaceHandle(int(i))).deleted());
  }
  for (std::size_t i = 0; i < nv0; ++i) {
    EXPECT_EQ(mesh.point(VertexHandle(int(i)))[0], older[i]);
  }
  EXPECT_EQ(live_surface(ed, wetness), surface);
  EXPECT_TRUE(editor_consistent(ed));
  const auto info = compacted_info(mesh);
  EXPECT_TRUE(info.manifold);
  EXPECT_TRUE(info.closed);

  // Editing goes on over the compacted tail; the rest is compacted once committed.
  random_edits(ed, rng, 1000);
  ed.commit_change();
  EXPECT_GT(ed.tail_garbage(), 0U);
  EXPECT_GT(ed.compact_tail(), 0U);
  EXPECT_TRUE(editor_consistent(ed));
  const auto s1 = capture(mesh);

  // A second change, compacted mid-change, then aborted: the exact s1.
  ed.begin_change("aborted");
  random_edits(ed, rng, 1000);
  EXPECT_GT(ed.compact_tail(), 0U);
  ed.abort_change();
  EXPECT_EQ(capture(mesh), s1);

  ed.begin_change("second");
  random_edits(ed, rng, 1000);
  EXPECT_GT(ed.compact_tail(), 0U);
  random_edits(ed, rng, 500);
  ed.commit_change();
  ed.compact_tail();
  const auto s2 = capture(mesh);
  EXPECT_TRUE(editor_consistent(ed));

  ASSERT_TRUE(ed.undo());
  EXPECT_EQ(capture(mesh), s1);
  EXPECT_EQ(ed.compact_tail(), 0U);  // the redo record may hold the tail's numbers
  ASSERT_TRUE(ed.undo());
  EXPECT_EQ(capture(mesh), s0);
  EXPECT_TRUE(editor_consistent(ed));
  ASSERT_TRUE(ed.redo());
  EXPECT_EQ(capture(mesh), s1);
  ASSERT_TRUE(ed.redo());
  EXPECT_EQ(capture(mesh), s2);
  EXPECT_TRUE(editor_consistent(ed));
  EXPECT_TRUE(compacted_info(mesh).manifold);
}

// The same where each change edits one region of a larger mesh, as a tool does, compacted
// after every few hundred edits: most of the mesh is neither in the tail nor in the record.
// (tests/scraping/test_removal.cpp compacts real rake strokes.)
TEST(Mutation, CompactTailOfARegionsEditsLeavesTheRestAlone) {
  OpenMesh::VPropHandleT<double> wetness;
  TriMesh mesh = wet_icosphere(4, wetness);
  MeshEditor ed(mesh);
  ed.track_vertex_property(wetness);
  std::mt19937 rng(9);
  const auto s0 = capture(mesh);
  std::vector<MeshState> states{s0};
  for (int k = 0; k < 6; ++k) {
    const Eigen::Vector3d centre(std::cos(k), std::sin(k), 0.3 * k - 0.8);
    ed.begin_change("region " + std::to_string(k));
    for (int round = 0; round < 4; ++round) {
      random_edits(ed, rng, 400, centre.normalized(), 0.45);
      const auto surface = live_surface(ed, wetness);
      ed.compact_tail();
      ASSERT_TRUE(editor_consistent(ed)) << "change " << k << " round " << round;
      ASSERT_EQ(live_surface(ed, wetness), surface);
    }
    ed.commit_change();
    states.push_back(capture(mesh));
  }
  const auto info = compacted_info(mesh);
  EXPECT_TRUE(info.manifold);
  EXPECT_TRUE(info.closed);
  for (std::size_t k = states.size() - 1; k > 0; --k) {
    ASSERT_TRUE(ed.undo());
    EXPECT_EQ(capture(mesh), states[k - 1]);
  }
  EXPECT_TRUE(editor_consistent(ed));
  for (std::size_t k = 1; k < states.size(); ++k) {
    ASSERT_TRUE(ed.redo());
    EXPECT_EQ(capture(mesh), states[k]);
  }
  EXPECT_TRUE(editor_consistent(ed));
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
