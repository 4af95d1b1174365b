// The sketching tool's view of the model: the bounded kernel's radius law, and the workspace
// rotation turning what is seen and picked (not the saved model).
#include <gtest/gtest.h>

#include <cmath>

#include "app/sketch_session.h"
#include "modeling/metaballs/field.h"

namespace sb::app {
namespace {

namespace mb = modeling::metaballs;
using haptics::Posture;

TEST(MetaballRadius, InfluenceForRadiusInvertsTheLoneSurfaceRadius) {
  for (const mb::Kernel k : {mb::Kernel::kInverseSquare, mb::Kernel::kBounded}) {
    for (const double r : {0.0, 0.3, 1.0, 1.7}) {
      const double t = mb::influence_for_radius(k, r, 0.8, 2.0);
      EXPECT_NEAR(mb::lone_iso_radius(k, t, 0.8, 2.0), r, 1e-9) << static_cast<int>(k) << " " << r;
    }
  }
  EXPECT_DOUBLE_EQ(mb::influence_for_radius(mb::Kernel::kInverseSquare, 2.0, 1.0, 1.0), 5.0);
  EXPECT_THROW(mb::influence_for_radius(mb::Kernel::kBounded, 2.0, 1.0, 2.0), std::invalid_argument);
  EXPECT_THROW(mb::influence_for_radius(mb::Kernel::kInverseSquare, -1.0, 1.0, 2.0),
               std::invalid_argument);
  EXPECT_THROW(mb::influence_for_radius(mb::Kernel::kInverseSquare, NAN, 1.0, 2.0),
               std::invalid_argument);
}

class SketchToolView : public ::testing::Test {
 protected:
  static SketchToolSpec spec() {
    SketchToolSpec s;
    s.workspace.present = true;
    s.workspace.centre_m = {0.0, 0.0, 0.1};
    s.workspace.handle_m = {0.1, 0.0, 0.1};
    return s;
  }
  // Holds the right hand in a posture at a position for `ticks` ticks (the left rests open).
  void hold(Posture posture, const Eigen::Vector3d& at_m, int ticks) {
    for (int i = 0; i < ticks; ++i) {
      sketch::SketchInput in;
      for (int h = 0; h < haptics::kHands; ++h) {
        in.hands[h].tracked = true;
        in.hands[h].confidence = 1.0;
        in.hands[h].posture = h == haptics::kRightHand ? posture : Posture::kOpen;
        in.hands[h].point_world_m =
            h == haptics::kRightHand ? at_m : Eigen::Vector3d(-0.3, 0.0, 0.3);
      }
      t_ns_ += 1'000'000;
      tool_->step(t_ns_, in);
    }
  }
  // Point, close (created at the finger), draw the radius along +x, open.
  void make_ball(const Eigen::Vector3d& at_m, double radius_m) {
    hold(Posture::kPointing, at_m, 100);
    hold(Posture::kFist, at_m, 100);
    hold(Posture::kFist, at_m + Eigen::Vector3d(radius_m, 0.0, 0.0), 100);
    hold(Posture::kOpen, at_m + Eigen::Vector3d(radius_m, 0.0, 0.0), 100);
  }

  std::optional<SketchTool> tool_;
  std::int64_t t_ns_ = 0;
};

TEST_F(SketchToolView, BoundedKernelBallsHaveTheDrawnRadiusUpToTheirSupport) {
  SketchToolSpec s = spec();
  s.kernel = mb::Kernel::kBounded;
  s.support_radius = 2.0;
  tool_.emplace(s);
  make_ball({-0.1, 0.1, 0.2}, 0.04);  // 0.8 model units
  make_ball({0.1, 0.1, 0.2}, 0.2);    // 4 units: beyond the support, kept at 0.9 R
  const mb::FieldModel& m = tool_->session().model;
  ASSERT_EQ(m.balls.size(), 2U);
  EXPECT_EQ(m.kernel, mb::Kernel::kBounded);
  EXPECT_NEAR(mb::lone_iso_radius(m.kernel, m.balls[0].influence, m.iso_level, 2.0), 0.8, 1e-3);
  EXPECT_NEAR(mb::lone_iso_radius(m.kernel, m.balls[1].influence, m.iso_level, 2.0),
              kMaxBoundedRadiusFraction * 2.0, 1e-9);
}

TEST_F(SketchToolView, WorkspaceRotationTurnsWhatIsSeenAndPickedNotTheModel) {
  tool_.emplace(spec());
  const Eigen::Vector3d p1(0.05, 0.0, 0.1);
  make_ball(p1, 0.02);
  ASSERT_EQ(tool_->session().model.balls.size(), 1U);
  const Eigen::Vector3d model_centre = tool_->session().model.balls[0].centre;

  // Grab the handle and carry it a quarter turn about +y around the centre.
  const Eigen::Vector3d c = spec().workspace.centre_m;
  hold(Posture::kFist, spec().workspace.handle_m, 100);
  ASSERT_STREQ(tool_->machine().state_name(), "rotate_workspace");
  for (int i = 1; i <= 90; ++i) {
    const double a = M_PI / 2.0 * i / 90.0;
    hold(Posture::kFist, c + 0.1 * Eigen::Vector3d(std::cos(a), 0.0, -std::sin(a)), 5);
  }
  hold(Posture::kOpen, c + Eigen::Vector3d(0.0, 0.0, -0.1), 100);
  const Eigen::AngleAxisd turned(tool_->workspace_rotation());
  EXPECT_NEAR(turned.angle(), M_PI / 2.0, 0.02);
  EXPECT_NEAR(std::abs(turned.axis().y()), 1.0, 1e-6);

  // The model is as it was drawn; it is seen (and picked) turned about the centre.
  EXPECT_EQ(tool_->session().model.balls[0].centre, model_centre);
  const Eigen::Vector3d seen = tool_->to_world_m(model_centre);
  EXPECT_NEAR((seen - (c + tool_->workspace_rotation() * (p1 - c))).norm(), 0.0, 1e-3);
  EXPECT_GT((seen - p1).norm(), 0.05);
  hold(Posture::kOpen, seen + Eigen::Vector3d(0.0, 0.1, 0.0), 50);
  hold(Posture::kPointing, seen, 100);
  EXPECT_STREQ(tool_->machine().state_name(), "select_point");
  hold(Posture::kOpen, seen + Eigen::Vector3d(0.0, 0.1, 0.0), 100);

  // A ball drawn now lands in the model where the hand put it in the turned view.
  const Eigen::Vector3d p2(0.0, 0.05, 0.15);
  make_ball(p2, 0.02);
  ASSERT_EQ(tool_->session().model.balls.size(), 2U);
  EXPECT_NEAR((tool_->to_world_m(tool_->session().model.balls[1].centre) - p2).norm(), 0.0, 1e-9);
  EXPECT_GT((tool_->session().model.balls[1].centre * tool_->session().unit_m - p2).norm(), 0.01);
}

}  // namespace
}  // namespace sb::app
