// The session's one history: undo and redo in order across tools, the redo branch dropped by a
// new operation, limits, and the flow mutation layer's exact undo driven through it.
#include <gtest/gtest.h>

#include "app/editor_operation.h"
#include "app/history.h"
#include "modeling/flow/mutation.h"
#include "modeling/mesh/primitives.h"

namespace sb::app {
namespace {

TEST(History, UndoAndRedoReplayOperationsOfDifferentToolsInOrder) {
  std::vector<int> balls;   // stands for the metaball tool's document
  std::string surface = "s0";  // stands for another tool's document
  History h;
  balls.push_back(1);
  h.record(make_snapshot_operation("metaballs.create", balls, std::vector<int>{}));
  h.perform(make_operation("flow.grab", [&] { surface = "s1"; }, [&] { surface = "s0"; }));
  EXPECT_EQ(surface, "s1");  // perform applies
  const std::vector<int> before = balls;
  balls.push_back(2);
  h.record(make_snapshot_operation("metaballs.create", balls, before));
  EXPECT_EQ(h.labels(), (std::vector<std::string>{"metaballs.create", "flow.grab", "metaballs.create"}));

  ASSERT_TRUE(h.undo());
  EXPECT_EQ(balls, std::vector<int>{1});
  EXPECT_EQ(surface, "s1");
  ASSERT_TRUE(h.undo());
  EXPECT_EQ(surface, "s0");
  EXPECT_EQ(balls, std::vector<int>{1});
  EXPECT_EQ(h.next_undo_label(), "metaballs.create");
  EXPECT_EQ(h.next_redo_label(), "flow.grab");
  ASSERT_TRUE(h.undo());
  EXPECT_TRUE(balls.empty());
  EXPECT_FALSE(h.undo());

  ASSERT_TRUE(h.redo());
  ASSERT_TRUE(h.redo());
  EXPECT_EQ(balls, std::vector<int>{1});
  EXPECT_EQ(surface, "s1");
  ASSERT_TRUE(h.redo());
  EXPECT_EQ(balls, (std::vector<int>{1, 2}));
  EXPECT_FALSE(h.redo());
}

TEST(History, ANewOperationDropsTheRedoBranchAndEveryChangeMovesTheRevision) {
  int value = 0;
  History h;
  const auto set = [&](int to) {
    const int from = value;
    value = to;
    h.record(make_snapshot_operation("set", value, from));
  };
  set(1);
  set(2);
  const std::uint64_t r0 = h.revision();
  h.undo();
  EXPECT_NE(h.revision(), r0);
  EXPECT_EQ(value, 1);
  set(5);
  EXPECT_EQ(h.redo_depth(), 0U);
  EXPECT_FALSE(h.redo());
  h.undo();
  EXPECT_EQ(value, 1);
  h.undo();
  EXPECT_EQ(value, 0);
}

TEST(History, LimitsDropTheOldestOperations) {
  HistoryLimits limits;
  limits.max_operations = 3;
  limits.max_bytes = 1000;
  History h(limits);
  int value = 0;
  for (int i = 1; i <= 5; ++i) {
    const int from = value;
    value = i;
    h.record(make_snapshot_operation("set", value, from, 100));
  }
  EXPECT_EQ(h.undo_depth(), 3U);
  EXPECT_EQ(h.dropped(), 2U);
  while (h.undo()) {
  }
  EXPECT_EQ(value, 2);  // 1 and 2's "before" states were dropped
  // The byte budget: an operation of 700 bytes pushes out older ones until the total fits.
  History b(limits);
  b.record(make_operation("a", [] {}, [] {}, 500));
  b.record(make_operation("b", [] {}, [] {}, 400));
  b.record(make_operation("c", [] {}, [] {}, 700));
  EXPECT_EQ(b.labels(), std::vector<std::string>{"c"});
  EXPECT_EQ(b.bytes(), 700U);
  EXPECT_THROW(make_operation("x", nullptr, [] {}), std::invalid_argument);
  EXPECT_THROW(History(HistoryLimits{0, 1}), std::invalid_argument);
}

// The flow tools' exact mesh undo, driven through the session history.
TEST(History, FlowMeshChangesUndoExactlyThroughTheHistory) {
  modeling::TriMesh mesh = modeling::make_icosphere(1.0, 2);
  const modeling::TriMesh original = mesh;
  modeling::flow::MeshEditor editor(mesh);
  History h;
  auto edit = [&](double dz) {
    editor.begin_change("flow.push");
    for (auto v : mesh.vertices()) {
      if (mesh.point(v)[2] > 0.5) {
        const auto q = mesh.point(v);
        editor.move_vertex(v, Eigen::Vector3d(q[0], q[1], q[2] + dz));
      }
    }
    editor.commit_change();
    h.record(make_operation("flow.push", [&] { editor.redo(); }, [&] { editor.undo(); }));
  };
  edit(0.1);
  const modeling::TriMesh after_one = mesh;
  edit(0.2);
  ASSERT_TRUE(h.undo());
  ASSERT_TRUE(h.undo());
  for (auto v : mesh.vertices()) {
    EXPECT_EQ(mesh.point(v), original.point(v));
  }
  ASSERT_TRUE(h.redo());
  for (auto v : mesh.vertices()) {
    EXPECT_EQ(mesh.point(v), after_one.point(v));
  }
}

// An editor that follows the history keeps every change the history can still undo: 70 changes
// (beyond the editor's own default depth of 64) all undo, back to the original mesh. Before, the
// six oldest undos did nothing while the history counted them done. The history's limits drop
// the editor's oldest changes with its own, and each operation's bytes are the change's.
TEST(History, AnEditorFollowingTheHistoryUndoesAllItHoldsAndForgetsWhatItDrops) {
  modeling::TriMesh mesh = modeling::make_icosphere(1.0, 2);
  const modeling::TriMesh original = mesh;
  modeling::flow::MeshEditor editor(mesh);
  HistoryLimits limits;
  limits.max_operations = 80;
  History h(limits);
  follow_history(editor, &h);
  auto edit = [&](int i) {
    editor.begin_change("push");
    for (auto v : mesh.vertices()) {
      if (mesh.point(v)[2] > 0.5) {
        const auto q = mesh.point(v);
        editor.move_vertex(v, Eigen::Vector3d(q[0], q[1], q[2] + 0.001 * (i + 1)));
      }
    }
    editor.commit_change();
    h.record(editor_operation("push " + std::to_string(i), editor));
  };
  for (int i = 0; i < 70; ++i) {
    edit(i);
  }
  EXPECT_EQ(editor.undo_depth(), 70U);
  EXPECT_GT(h.bytes(), 70 * sizeof(Eigen::Vector3d));  // the changes' memory is counted
  int undone = 0;
  while (h.undo()) {
    ++undone;
  }
  EXPECT_EQ(undone, 70);
  for (auto v : mesh.vertices()) {
    ASSERT_EQ(mesh.point(v), original.point(v));
  }
  // Redo them all, then ten more: the history drops its ten oldest, the editor its ten oldest.
  while (h.redo()) {
  }
  for (int i = 70; i < 90; ++i) {
    edit(i);
  }
  EXPECT_EQ(h.undo_depth(), 80U);
  EXPECT_EQ(editor.undo_depth(), 80U);
  EXPECT_EQ(h.dropped(), 10U);
  // Without a history the editor has its own limit again.
  follow_history(editor, nullptr);
  EXPECT_EQ(editor.undo_depth(), modeling::flow::EditorParams{}.max_history);
}

}  // namespace
}  // namespace sb::app
