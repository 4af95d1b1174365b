// Skeletons (fixed bone lengths, primitives follow the bones) and key-frame interpolation.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "modeling/metaballs/skeleton.h"

namespace mb = sb::modeling::metaballs;

namespace {

// A body ball (root), a head ball, an arm metaline from shoulder to hand, an ear ball.
struct Figure {
  mb::FieldModel model;
  mb::Skeleton skeleton;
};

Figure make_figure() {
  Figure f;
  f.model.balls = {{Eigen::Vector3d(0, 0, 0), 3.0},
                   {Eigen::Vector3d(0, 2, 0), 2.0},
                   {Eigen::Vector3d(0.5, 2.8, 0), 1.3}};
  f.model.lines = {{Eigen::Vector3d(1, 0.5, 0), Eigen::Vector3d(3, 0.5, 0), 1.5}};
  using K = mb::Anchor::Kind;
  f.skeleton = mb::Skeleton(f.model, {{"body", std::nullopt, {K::kBallCentre, 0}},
                                      {"head", 0, {K::kBallCentre, 1}},
                                      {"shoulder", 0, {K::kLineA, 0}},
                                      {"hand", 2, {K::kLineB, 0}}});
  return f;
}

}  // namespace

TEST(MetaballSkeleton, BoneLengthsAreKeptWhenExtremitiesMove) {
  auto f = make_figure();
  auto pose = f.skeleton.rest_pose();
  const auto& s = f.skeleton;
  s.move_joint(pose, 3, Eigen::Vector3d(1, 4, 2));       // hand up
  s.move_joint(pose, 2, Eigen::Vector3d(2, -1, 1));      // shoulder: the hand follows
  s.move_joint(pose, 1, Eigen::Vector3d(-5, 1, 0));      // head
  s.move_joint(pose, 0, Eigen::Vector3d(0.5, 0.5, 0.5));  // root translates everything
  const auto p = s.joint_positions(pose);
  for (std::size_t j = 0; j < s.joint_count(); ++j) {
    if (const auto parent = s.joints()[j].parent) {
      EXPECT_NEAR((p[j] - p[*parent]).norm(), s.bone_length(j), 1e-12) << j;
    }
  }
  EXPECT_NEAR(s.bone_length(3), 2.0, 1e-15);
  // The extremity points where it was asked to, on its sphere.
  s.move_joint(pose, 3, Eigen::Vector3d(7, 7, 7));
  const auto q = s.joint_positions(pose);
  EXPECT_NEAR(((q[3] - q[2]).normalized() - (Eigen::Vector3d(7, 7, 7) - q[2]).normalized()).norm(),
              0.0, 1e-12);
  EXPECT_NEAR((q[0] - Eigen::Vector3d(0.5, 0.5, 0.5)).norm(), 0.0, 1e-12);
}

TEST(MetaballSkeleton, PrimitivesFollowTheirBones) {
  auto f = make_figure();
  auto pose = f.skeleton.rest_pose();
  // Turn the head bone 90 degrees about z: the head ball and the ear (bound to the head) turn.
  pose.rotations[1] = Eigen::Quaterniond(Eigen::AngleAxisd(std::numbers::pi / 2,
                                                           Eigen::Vector3d::UnitZ()));
  const auto posed = f.skeleton.apply(f.model, pose);
  EXPECT_NEAR((posed.balls[1].centre - Eigen::Vector3d(-2, 0, 0)).norm(), 0.0, 1e-12);
  EXPECT_NEAR((posed.balls[2].centre - Eigen::Vector3d(-2.8, 0.5, 0)).norm(), 0.0, 1e-12);
  EXPECT_NEAR((posed.balls[0].centre - f.model.balls[0].centre).norm(), 0.0, 1e-12);
  EXPECT_EQ(posed.balls[2].influence, f.model.balls[2].influence);
  // Metaline ends are joints: they follow the shoulder and hand.
  f.skeleton.move_joint(pose, 3, Eigen::Vector3d(1, 5, 0));
  const auto posed2 = f.skeleton.apply(f.model, pose);
  const auto p = f.skeleton.joint_positions(pose);
  EXPECT_NEAR((posed2.lines[0].b - p[3]).norm(), 0.0, 1e-12);
  EXPECT_NEAR((posed2.lines[0].b - posed2.lines[0].a).norm(), 2.0, 1e-12);
}

TEST(MetaballSkeleton, RejectsBadHierarchies) {
  auto f = make_figure();
  using K = mb::Anchor::Kind;
  EXPECT_THROW(mb::Skeleton(f.model, {{"a", std::nullopt, {K::kBallCentre, 0}},
                                      {"b", std::nullopt, {K::kBallCentre, 1}}}),
               std::invalid_argument);  // two roots
  EXPECT_THROW(mb::Skeleton(f.model, {{"a", std::nullopt, {K::kBallCentre, 0}},
                                      {"b", 2, {K::kBallCentre, 1}},
                                      {"c", 1, {K::kLineA, 0}}}),
               std::invalid_argument);  // cycle b <-> c
  EXPECT_THROW(mb::Skeleton(f.model, {{"a", std::nullopt, {K::kBallCentre, 9}}}),
               std::invalid_argument);  // no such primitive
  EXPECT_THROW(mb::Skeleton(f.model, {{"a", std::nullopt, {K::kBallCentre, 0}},
                                      {"b", 0, {K::kBallCentre, 0}}}),
               std::invalid_argument);  // anchor used twice
}

TEST(MetaballTimeline, InterpolatesKeyFramesWithSlerp) {
  auto f = make_figure();
  mb::Timeline tl;
  auto a = f.skeleton.rest_pose();
  auto b = a;
  b.root_translation = Eigen::Vector3d(2, 0, 0);
  b.rotations[3] = Eigen::Quaterniond(Eigen::AngleAxisd(std::numbers::pi / 2,
                                                        Eigen::Vector3d::UnitY()));
  tl.set_key({2.0, b});
  tl.set_key({0.0, a});
  ASSERT_EQ(tl.keys().size(), 2u);
  EXPECT_EQ(tl.keys()[0].time_s, 0.0);
  EXPECT_EQ(tl.duration_s(), 2.0);
  const auto mid = tl.sample(1.0);
  EXPECT_NEAR((mid.root_translation - Eigen::Vector3d(1, 0, 0)).norm(), 0.0, 1e-12);
  const Eigen::AngleAxisd aa(mid.rotations[3]);
  EXPECT_NEAR(std::abs(aa.angle()), std::numbers::pi / 4, 1e-12);
  EXPECT_NEAR(std::abs(aa.axis().y()), 1.0, 1e-12);
  // Clamped outside the keys; a key at an existing time replaces it.
  EXPECT_NEAR((tl.sample(-1.0).root_translation).norm(), 0.0, 1e-15);
  EXPECT_NEAR((tl.sample(5.0).root_translation - b.root_translation).norm(), 0.0, 1e-15);
  tl.set_key({2.0, a});
  EXPECT_EQ(tl.keys().size(), 2u);
  EXPECT_NEAR(tl.sample(1.0).root_translation.norm(), 0.0, 1e-15);
  // Bones keep their lengths through interpolation.
  tl.set_key({2.0, b});
  const auto p = f.skeleton.joint_positions(tl.sample(0.7));
  EXPECT_NEAR((p[3] - p[2]).norm(), 2.0, 1e-12);
}
