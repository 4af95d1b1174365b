// The rake: profiles, template files (and their errors), blade poses from wrists and joints.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include "modeling/scraping/rake.h"

namespace sb::modeling::scraping {
namespace {

using V3 = Eigen::Vector3d;
constexpr double kDeg = 3.14159265358979323846 / 180.0;

TEST(RakeProfile, StraightArcAndPolylineReach) {
  const RakeProfile s = RakeProfile::straight(0.04);
  EXPECT_DOUBLE_EQ(s.width_m(), 0.04);
  EXPECT_EQ(s.reach_m(0.01), 0.0);

  const RakeProfile a = RakeProfile::arc(0.04, 0.005);
  EXPECT_NEAR(a.reach_m(0.0), 0.005, 1e-12);
  EXPECT_NEAR(a.reach_m(-0.02), 0.0, 1e-12);
  EXPECT_NEAR(a.reach_m(0.02), 0.0, 1e-12);
  EXPECT_NEAR(a.reach_m(0.01), a.reach_m(-0.01), 1e-15);
  // On the circle: (u, R - s + reach) has distance R from the centre (0, R - s) below the chord.
  const double r = (0.02 * 0.02 + 0.005 * 0.005) / (2 * 0.005);
  const double u = 0.013;
  EXPECT_NEAR(std::hypot(u, (r - 0.005) + a.reach_m(u)), r, 1e-12);

  // Polyline given off-centre: re-centred onto [-w/2, w/2], linear between points.
  const RakeProfile p = RakeProfile::polyline({{0.0, 0.0}, {0.01, 0.004}, {0.03, 0.0}});
  EXPECT_DOUBLE_EQ(p.width_m(), 0.03);
  EXPECT_NEAR(p.reach_m(-0.005), 0.004, 1e-15);  // the middle point, now at u = -0.005
  EXPECT_NEAR(p.reach_m(0.005), 0.002, 1e-15);
  EXPECT_NEAR(p.reach_m(-0.01), 0.002, 1e-15);
  EXPECT_DOUBLE_EQ(p.max_reach_m(), 0.004);
}

TEST(RakeProfile, RejectsBadShapes) {
  EXPECT_THROW(RakeProfile::straight(0.0), std::invalid_argument);
  EXPECT_THROW(RakeProfile::arc(0.04, 0.03), std::invalid_argument);
  EXPECT_THROW(RakeProfile::polyline({{0.0, 0.0}}), std::invalid_argument);
  EXPECT_THROW(RakeProfile::polyline({{0.0, 0.0}, {0.0, 0.001}}), std::invalid_argument);
  EXPECT_THROW(RakeProfile::polyline({{0.0, 0.0}, {0.01, -0.001}}), std::invalid_argument);
  Rake rake;
  rake.rake_angle_rad = 60 * kDeg;
  rake.clearance_angle_rad = 40 * kDeg;
  EXPECT_THROW(validate(rake), std::invalid_argument);
}

class RakeFile : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("sb_rake_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string write(const std::string& name, const std::string& text) {
    const auto path = (dir_ / name).string();
    std::ofstream(path) << text;
    return path;
  }
  // Loads and returns the error message; fails the test when no RakeFileError is thrown.
  std::string error_of(const std::string& path) {
    try {
      load_rake(path);
    } catch (const RakeFileError& e) {
      return e.what();
    }
    ADD_FAILURE() << "no RakeFileError for " << path;
    return {};
  }
  std::filesystem::path dir_;
};

TEST_F(RakeFile, LoadsEachProfileKind) {
  const Rake s = load_rake(write("s.json", R"({"format": "sculptbench.rake", "version": 1,
      "profile": {"kind": "straight", "width_m": 0.05}, "height_m": 0.02,
      "rake_angle_rad": 0.2, "clearance_angle_rad": 0.1})"));
  EXPECT_EQ(s.profile.kind(), ProfileKind::kStraight);
  EXPECT_DOUBLE_EQ(s.width_m(), 0.05);
  EXPECT_DOUBLE_EQ(s.height_m, 0.02);
  EXPECT_DOUBLE_EQ(s.rake_angle_rad, 0.2);
  EXPECT_DOUBLE_EQ(s.clearance_angle_rad, 0.1);

  const Rake a = load_rake(write("a.json", R"({"format": "sculptbench.rake", "version": 1,
      "profile": {"kind": "arc", "width_m": 0.04, "sagitta_m": 0.01}})"));
  EXPECT_EQ(a.profile.kind(), ProfileKind::kArc);
  EXPECT_NEAR(a.profile.reach_m(0.0), 0.01, 1e-12);

  const Rake p = load_rake(write("p.json", R"({"format": "sculptbench.rake", "version": 1,
      "profile": {"kind": "polyline", "points": [[-0.02, 0], [0, 0.003], [0.02, 0]]}})"));
  EXPECT_EQ(p.profile.kind(), ProfileKind::kTemplate);
  EXPECT_NEAR(p.profile.reach_m(0.01), 0.0015, 1e-12);
}

TEST_F(RakeFile, BadTemplateNamesFileFieldValueAndExpectation) {
  const std::string missing = (dir_ / "nope.json").string();
  std::string e = error_of(missing);
  EXPECT_NE(e.find(missing), std::string::npos) << e;
  EXPECT_NE(e.find("cannot be opened"), std::string::npos) << e;

  e = error_of(write("trunc.json", R"({"format": "sculptbench.rake", "ver)"));
  EXPECT_NE(e.find("not valid JSON"), std::string::npos) << e;

  e = error_of(write("fmt.json", R"({"format": "rake", "version": 1, "profile": {}})"));
  EXPECT_NE(e.find("fmt.json: format: found \"rake\"; expected \"sculptbench.rake\""),
            std::string::npos)
      << e;

  e = error_of(write("kind.json", R"({"format": "sculptbench.rake", "version": 1,
      "profile": {"kind": "spoon", "width_m": 0.04}})"));
  EXPECT_NE(e.find("profile.kind: found \"spoon\"; expected \"straight\", \"arc\" or"),
            std::string::npos)
      << e;

  e = error_of(write("order.json", R"({"format": "sculptbench.rake", "version": 1,
      "profile": {"kind": "polyline", "points": [[0, 0], [0.02, 0.001], [0.01, 0]]}})"));
  EXPECT_NE(e.find("order.json: profile.points[2][0]: found 0.01; expected u greater than the "
                   "previous point's 0.02"),
            std::string::npos)
      << e;

  e = error_of(write("neg.json", R"({"format": "sculptbench.rake", "version": 1,
      "profile": {"kind": "polyline", "points": [[0, 0], [0.02, -0.001]]}})"));
  EXPECT_NE(e.find("profile.points[1][1]: found -0.001; expected a reach in metres, >= 0"),
            std::string::npos)
      << e;

  e = error_of(write("sag.json", R"({"format": "sculptbench.rake", "version": 1,
      "profile": {"kind": "arc", "width_m": 0.04, "sagitta_m": 0.5}})"));
  EXPECT_NE(e.find("profile.sagitta_m: found 0.5; expected a sagitta in (0, width/2]"),
            std::string::npos)
      << e;

  e = error_of(write("width.json", R"({"format": "sculptbench.rake", "version": 1,
      "profile": {"kind": "straight"}})"));
  EXPECT_NE(e.find("profile.width_m: missing"), std::string::npos) << e;

  e = error_of(write("angle.json", R"({"format": "sculptbench.rake", "version": 1,
      "profile": {"kind": "straight", "width_m": 0.04}, "rake_angle_rad": "ten"})"));
  EXPECT_NE(e.find("rake_angle_rad: found \"ten\"; expected an angle in [0, pi/2) rad"),
            std::string::npos)
      << e;

  // A value that each field accepts but the rake as a whole does not: still names the file.
  e = error_of(write("wedge.json", R"({"format": "sculptbench.rake", "version": 1,
      "profile": {"kind": "straight", "width_m": 0.04}, "rake_angle_rad": 1.0,
      "clearance_angle_rad": 1.0})"));
  EXPECT_NE(e.find("wedge.json: rake clearance_angle_rad = 1: expected rake + clearance"),
            std::string::npos)
      << e;

  e = error_of(write("version.json", R"({"format": "sculptbench.rake", "version": 2,
      "profile": {"kind": "straight", "width_m": 0.04}})"));
  EXPECT_NE(e.find("version: found 2; expected 1"), std::string::npos) << e;
}

Eigen::Isometry3d pose(const V3& t, const Eigen::AngleAxisd& r) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = r.toRotationMatrix();
  T.translation() = t;
  return T;
}

TEST(BladePose, FromTwoWrists) {
  const Eigen::AngleAxisd level(0.0, V3::UnitX());
  Eigen::Isometry3d T;
  WristGrip grip;
  grip.grip_in_wrist_m = V3(0.0, -0.05, 0.0);  // the grip is 5 cm below each wrist
  ASSERT_TRUE(blade_pose_from_wrists(pose(V3(-0.1, 0.3, 0.2), level),
                                     pose(V3(0.1, 0.3, 0.2), level), grip, T));
  EXPECT_TRUE(T.translation().isApprox(V3(0.0, 0.25, 0.2), 1e-12));
  EXPECT_TRUE(T.linear().col(0).isApprox(V3::UnitX(), 1e-12));
  EXPECT_TRUE(T.linear().col(1).isApprox(V3::UnitY(), 1e-12));

  // Both wrists pitched back 20 deg about the edge: the blade leans with them.
  const Eigen::AngleAxisd back(-20 * kDeg, V3::UnitX());
  ASSERT_TRUE(blade_pose_from_wrists(pose(V3(-0.1, 0.3, 0.2), back),
                                     pose(V3(0.1, 0.3, 0.2), back), WristGrip{}, T));
  EXPECT_NEAR(std::acos(T.linear().col(1).dot(V3::UnitY())), 20 * kDeg, 1e-12);
  EXPECT_NEAR(effective_rake_angle(T, V3(0, 0, 1)), 20 * kDeg, 1e-12);  // pulled toward +z

  // One hand higher: the edge tilts, y stays orthogonal to it.
  ASSERT_TRUE(blade_pose_from_wrists(pose(V3(-0.1, 0.3, 0.2), level),
                                     pose(V3(0.1, 0.35, 0.2), level), WristGrip{}, T));
  EXPECT_NEAR(T.linear().col(0).dot(T.linear().col(1)), 0.0, 1e-12);
  EXPECT_NEAR(T.linear().determinant(), 1.0, 1e-12);

  const Eigen::Isometry3d before = T;
  EXPECT_FALSE(blade_pose_from_wrists(pose(V3(0, 0.3, 0), level), pose(V3(0, 0.3, 0), level),
                                      WristGrip{}, T));
  EXPECT_TRUE(T.isApprox(before));
}

TEST(BladePose, FromTwoJointsResolvesTheFreeRollByTheRakeAngle) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  const double gamma = 12 * kDeg;
  ASSERT_TRUE(blade_pose_from_joints(V3(-0.03, 0.1, 0), V3(0.03, 0.1, 0), V3(0, 0, 0.2),
                                     V3::UnitY(), gamma, Eigen::Isometry3d::Identity(), T));
  EXPECT_TRUE(T.translation().isApprox(V3(0, 0.1, 0), 1e-12));
  EXPECT_NEAR(effective_rake_angle(T, V3(0, 0, 0.2)), gamma, 1e-12);
  // The handle leans away from the cutting direction.
  EXPECT_LT(T.linear().col(1).z(), 0.0);

  // Cutting the other way leans the other way, same rake angle.
  ASSERT_TRUE(blade_pose_from_joints(V3(-0.03, 0.1, 0), V3(0.03, 0.1, 0), V3(0, 0, -0.2),
                                     V3::UnitY(), gamma, Eigen::Isometry3d::Identity(), T));
  EXPECT_NEAR(effective_rake_angle(T, V3(0, 0, -0.2)), gamma, 1e-12);
  EXPECT_GT(T.linear().col(1).z(), 0.0);

  // Sliding along the edge: the previous roll is kept.
  const Eigen::Isometry3d previous = T;
  ASSERT_TRUE(blade_pose_from_joints(V3(-0.03, 0.1, 0.01), V3(0.03, 0.1, 0.01), V3(0.1, 0, 0),
                                     V3::UnitY(), gamma, previous, T));
  EXPECT_TRUE(T.linear().isApprox(previous.linear(), 1e-12));

  EXPECT_FALSE(blade_pose_from_joints(V3(0, 0.1, 0), V3(0, 0.1, 0), V3(0, 0, 1), V3::UnitY(),
                                      gamma, previous, T));
}

TEST(BladePose, InterpolatesTranslationAndRotation) {
  const Eigen::Isometry3d a = pose(V3(0, 0, 0), Eigen::AngleAxisd(0.0, V3::UnitY()));
  const Eigen::Isometry3d b = pose(V3(0.2, 0, 0), Eigen::AngleAxisd(0.6, V3::UnitY()));
  const Eigen::Isometry3d m = interpolate_pose(a, b, 0.5);
  EXPECT_TRUE(m.translation().isApprox(V3(0.1, 0, 0), 1e-12));
  EXPECT_NEAR(Eigen::AngleAxisd(m.linear()).angle(), 0.3, 1e-12);
}

}  // namespace
}  // namespace sb::modeling::scraping
