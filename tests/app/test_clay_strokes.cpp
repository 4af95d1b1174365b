// The clay tools' strokes (app/clay_strokes.h): what a stroke's remeshing makes and removes again
// is compacted while the stroke goes on and when it ends, so a long session's mesh holds the
// live surface and what undo needs, not every element any update ever made; undo stays exact.
#include <gtest/gtest.h>

#include "app/clay_strokes.h"
#include "app/history.h"
#include "modeling/mesh/mesh_info.h"
#include "modeling/scraping/removal.h"
#include "tests/flow/flow_test_util.h"

namespace sb::app {
namespace {

using V3 = Eigen::Vector3d;
namespace sc = modeling::scraping;

Eigen::Isometry3d blade_at(const V3& origin) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = origin;
  return T;
}

TEST(ClayStrokes, AStrokesGarbageIsCompactedAsItGoesAndWhenItEnds) {
  ClaySpec spec;
  spec.box_min_m = {-0.06, -0.03, -0.06};
  spec.box_max_m = {0.06, 0.0, 0.06};
  spec.box_cells = 60;
  ClayStrokes clay(spec, "rake");
  History history;
  clay.set_history(&history, {});
  const auto start = modeling::flow::testing::capture(clay.mesh());
  sc::Rake rake;
  rake.profile = sc::RakeProfile::straight(0.04);
  rake.height_m = 0.03;
  sc::RemovalParams params;
  params.max_edge_m = 0.003;
  params.min_edge_m = 0.001;
  int shrank = 0;  // updates whose compaction dropped slots mid-stroke
  std::vector<modeling::flow::testing::MeshState> after;
  for (int k = 0; k < 3; ++k) {
    const double depth = 0.004 + 0.006 * k, x = 0.015 * (k - 1);
    for (int u = 0; u < 20; ++u) {
      const double z0 = -0.05 + 0.005 * u;
      clay.begin_edit();
      const sc::RemovalReport r =
          sc::remove_material(clay.editor(), rake, blade_at(V3(x, -depth, z0)),
                              blade_at(V3(x, -depth, z0 + 0.005)), params);
      const std::size_t before = clay.mesh().n_vertices() + clay.mesh().n_faces();
      clay.end_edit(r.moved);
      shrank += clay.mesh().n_vertices() + clay.mesh().n_faces() < before ? 1 : 0;
      ASSERT_LT(clay.editor().tail_garbage(), kStrokeCompactElements);
    }
    for (int i = 0; i < kStrokeEndUpdates; ++i) {  // the blade rests: the stroke ends
      clay.begin_edit();
      clay.end_edit(0);
    }
    ASSERT_EQ(history.undo_depth(), static_cast<std::size_t>(k + 1));
    EXPECT_EQ(clay.editor().tail_garbage(), 0U) << "stroke " << k;
    after.push_back(modeling::flow::testing::capture(clay.mesh()));
  }
  EXPECT_GT(shrank, 0);  // deep strokes made enough garbage to compact mid-stroke
  modeling::TriMesh compact = clay.mesh();
  compact.garbage_collection();
  const auto info = modeling::compute_mesh_info(compact);
  EXPECT_TRUE(info.closed && info.manifold);
  // Undo and redo through the history give the exact meshes.
  for (int k = 2; k >= 0; --k) {
    ASSERT_TRUE(history.undo());
    EXPECT_TRUE(modeling::flow::testing::capture(clay.mesh()) ==
                (k > 0 ? after[static_cast<std::size_t>(k - 1)] : start))
        << "undo of stroke " << k;
  }
  for (int k = 0; k < 3; ++k) {
    ASSERT_TRUE(history.redo());
    EXPECT_TRUE(modeling::flow::testing::capture(clay.mesh()) == after[static_cast<std::size_t>(k)])
        << "redo of stroke " << k;
  }
}

}  // namespace
}  // namespace sb::app
