// Sketching through the session's one History: each discrete sketch command is an operation;
// undo and redo restore the tool's session and what it derives from it.
#include <gtest/gtest.h>

#include "app/history.h"
#include "app/sketch_session.h"

namespace sb::app {
namespace {

using haptics::Posture;

class SketchHistory : public ::testing::Test {
 protected:
  // Holds the right hand in a posture at a position for `ticks` ticks (the left hand rests open).
  void hold(Posture posture, const Eigen::Vector3d& at_m, int ticks) {
    for (int i = 0; i < ticks; ++i) {
      sketch::SketchInput in;
      for (int h = 0; h < haptics::kHands; ++h) {
        in.hands[h].tracked = true;
        in.hands[h].confidence = 1.0;
        in.hands[h].posture = h == haptics::kRightHand ? posture : Posture::kOpen;
        in.hands[h].point_world_m =
            h == haptics::kRightHand ? at_m : Eigen::Vector3d(-0.3, 0.0, 0.2);
      }
      t_ns_ += 1'000'000;
      tool_.step(t_ns_, in);
    }
  }
  // Point, close the hand (creates a ball), open again.
  void make_ball(const Eigen::Vector3d& at_m) {
    hold(Posture::kPointing, at_m, 100);
    hold(Posture::kFist, at_m, 100);
    hold(Posture::kOpen, at_m, 100);
  }

  SketchTool tool_{SketchToolSpec{}};
  History history_;
  std::int64_t t_ns_ = 0;
};

TEST_F(SketchHistory, UndoAndRedoOfCreatedBalls) {
  tool_.set_history(&history_);
  make_ball({0.0, 0.0, 0.2});
  ASSERT_EQ(tool_.session().model.balls.size(), 1U);
  make_ball({0.0, 0.2, 0.2});
  ASSERT_EQ(tool_.session().model.balls.size(), 2U);
  EXPECT_EQ(history_.undo_depth(), 2U);
  EXPECT_EQ(history_.next_undo_label(), "sketch: create metaball");
  const Eigen::Vector3d second = tool_.session().model.balls[1].centre;
  const double second_influence = tool_.session().model.balls[1].influence;

  const std::uint64_t before_undo = tool_.model_revision();
  ASSERT_TRUE(history_.undo());
  EXPECT_EQ(tool_.session().model.balls.size(), 1U);
  EXPECT_NE(tool_.model_revision(), before_undo);
  ASSERT_TRUE(history_.redo());
  ASSERT_EQ(tool_.session().model.balls.size(), 2U);
  EXPECT_EQ(tool_.session().model.balls[1].centre, second);
  // The radius that followed the creation is part of what redo brings back.
  EXPECT_EQ(tool_.session().model.balls[1].influence, second_influence);

  ASSERT_TRUE(history_.undo());
  EXPECT_EQ(history_.redo_depth(), 1U);
  make_ball({0.2, -0.1, 0.2});  // a new command drops the redo branch
  EXPECT_EQ(history_.redo_depth(), 0U);
  EXPECT_FALSE(history_.redo());
  ASSERT_EQ(tool_.session().model.balls.size(), 2U);
  EXPECT_NE(tool_.session().model.balls[1].centre, second);
  ASSERT_TRUE(history_.undo());
  ASSERT_TRUE(history_.undo());
  EXPECT_EQ(tool_.session().model.balls.size(), 0U);
  EXPECT_FALSE(history_.undo());
}

TEST_F(SketchHistory, RestoreRebuildsTheSkeletonAndPickView) {
  MetaballSession s;
  s.unit_m = tool_.session().unit_m;
  s.model.iso_level = 1.0;
  s.model.balls.push_back({Eigen::Vector3d(0.0, 0.0, 4.0), 2.0});
  s.model.balls.push_back({Eigen::Vector3d(0.0, 3.0, 4.0), 2.0});
  modeling::metaballs::Joint root;
  root.name = "j0";
  root.anchor = {modeling::metaballs::Anchor::Kind::kBallCentre, 0};
  modeling::metaballs::Joint tip;
  tip.name = "j1";
  tip.parent = 0;
  tip.anchor = {modeling::metaballs::Anchor::Kind::kBallCentre, 1};
  s.joints = {root, tip};
  tool_.restore(s);
  EXPECT_EQ(tool_.session().joints.size(), 2U);
  EXPECT_EQ(tool_.current_model().balls.size(), 2U);
  // The pick view now holds the restored ball: pointing at it selects it instead of previewing a
  // new ball.
  hold(Posture::kPointing, Eigen::Vector3d(0.0, 0.0, 4.0) * s.unit_m, 100);
  EXPECT_STREQ(tool_.machine().state_name(), "select_point");

  // A session whose skeleton is invalid is refused and leaves the tool as it was.
  MetaballSession bad = s;
  bad.joints[1].anchor = bad.joints[0].anchor;
  EXPECT_THROW(tool_.restore(bad), std::invalid_argument);
  EXPECT_EQ(tool_.session().joints.size(), 2U);
}

}  // namespace
}  // namespace sb::app
