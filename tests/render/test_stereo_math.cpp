// The per-eye view and projection math, without Vulkan: each set-up against geometry computed
// independently here (ray-plane intersections and tangent ratios).
#include <gtest/gtest.h>

#include <cmath>
#include <glm/gtc/quaternion.hpp>

#include "render/stereo_math.h"

namespace sb::render {
namespace {

constexpr int kW = 1000;
constexpr int kH = 600;

void expect_pixel(const glm::vec3& got, float x, float y, float tol = 1e-2F) {
  EXPECT_NEAR(got.x, x, tol);
  EXPECT_NEAR(got.y, y, tol);
}

TEST(WorkbenchProjection, ScreenCornersMapToImageCornersForAnyHeadPosition) {
  for (const glm::vec3 head : {glm::vec3(0, 0, 0.6F), glm::vec3(0.3F, -0.2F, 0.4F),
                               glm::vec3(-0.7F, 0.5F, 1.5F)}) {
    WorkbenchSetup s;
    s.head_position = head;
    const StereoViews v = workbench_views(s);
    for (const EyeView& e : {v.eye[0], v.eye[1], v.mono}) {
      expect_pixel(project_to_pixel(e, s.screen.upper_left, kW, kH), 0, 0);
      expect_pixel(project_to_pixel(e, s.screen.upper_right(), kW, kH), kW, 0);
      expect_pixel(project_to_pixel(e, s.screen.lower_left, kW, kH), 0, kH);
      expect_pixel(project_to_pixel(e, s.screen.lower_right, kW, kH), kW, kH);
    }
  }
}

TEST(WorkbenchProjection, TiltedAndHorizontalScreensMapCornersToImageCorners) {
  WorkbenchSetup s;
  // A horizontal table: the screen lies in y = 0, its "up" edge away from the user (-z).
  s.screen.lower_left = {-0.5F, 0.0F, 0.3F};
  s.screen.lower_right = {0.5F, 0.0F, 0.3F};
  s.screen.upper_left = {-0.5F, 0.0F, -0.3F};
  s.head_position = {0.1F, 0.5F, 0.5F};
  StereoViews v = workbench_views(s);
  expect_pixel(project_to_pixel(v.eye[0], s.screen.upper_left, kW, kH), 0, 0);
  expect_pixel(project_to_pixel(v.eye[1], s.screen.lower_right, kW, kH), kW, kH);
  // Tilted 30 degrees back.
  const float c = std::cos(0.5236F);
  const float sn = std::sin(0.5236F);
  s.screen.lower_left = {-0.5F, -0.3F * c, 0.3F * sn};
  s.screen.lower_right = {0.5F, -0.3F * c, 0.3F * sn};
  s.screen.upper_left = {-0.5F, 0.3F * c, -0.3F * sn};
  s.head_position = {0.0F, 0.2F, 0.7F};
  v = workbench_views(s);
  expect_pixel(project_to_pixel(v.eye[0], s.screen.upper_right(), kW, kH), kW, 0);
  expect_pixel(project_to_pixel(v.eye[1], s.screen.lower_left, kW, kH), 0, kH);
}

// Where the ray from eye through p meets the default screen (z = 0), in image pixels.
glm::vec2 screen_hit_px(const glm::vec3& eye, const glm::vec3& p) {
  const float t = eye.z / (eye.z - p.z);
  const glm::vec3 hit = eye + t * (p - eye);
  return {(hit.x + 0.5F) / 1.0F * kW, (0.3F - hit.y) / 0.6F * kH};
}

TEST(WorkbenchProjection, MatchesRayScreenIntersectionAndDepthOrder) {
  WorkbenchSetup s;
  s.head_position = {0.12F, 0.05F, 0.55F};
  const StereoViews v = workbench_views(s);
  const glm::vec3 half(0.032F, 0, 0);
  for (const glm::vec3 p : {glm::vec3(0.1F, 0.1F, -0.2F), glm::vec3(-0.2F, 0.05F, 0.15F),
                            glm::vec3(0.3F, -0.2F, 0.0F)}) {
    const glm::vec2 l = screen_hit_px(s.head_position - half, p);
    const glm::vec2 r = screen_hit_px(s.head_position + half, p);
    expect_pixel(project_to_pixel(v.eye[0], p, kW, kH), l.x, l.y);
    expect_pixel(project_to_pixel(v.eye[1], p, kW, kH), r.x, r.y);
  }
  const float z_near = project_to_pixel(v.eye[0], {0, 0, 0.2F}, kW, kH).z;
  const float z_far = project_to_pixel(v.eye[0], {0, 0, -0.2F}, kW, kH).z;
  EXPECT_LT(z_near, z_far);
  EXPECT_GT(z_near, 0.0F);
  EXPECT_LT(z_far, 1.0F);
}

TEST(WorkbenchProjection, DisparityIsZeroOnTheScreenUncrossedBehindCrossedInFront) {
  WorkbenchSetup s;
  s.head_position = {0.0F, 0.0F, 0.6F};
  const StereoViews v = workbench_views(s);
  auto disparity_px = [&](const glm::vec3& p) {
    return project_to_pixel(v.eye[1], p, kW, kH).x - project_to_pixel(v.eye[0], p, kW, kH).x;
  };
  EXPECT_NEAR(disparity_px({0.2F, 0.1F, 0.0F}), 0.0F, 1e-3F);
  // Similar triangles: disparity on the screen = ipd * depth_behind / (head distance + depth).
  const float px_per_m = kW / 1.0F;
  EXPECT_NEAR(disparity_px({0.0F, 0.0F, -0.3F}), 0.064F * 0.3F / 0.9F * px_per_m, 1e-2F);
  EXPECT_NEAR(disparity_px({0.0F, 0.0F, 0.2F}), -0.064F * 0.2F / 0.4F * px_per_m, 1e-2F);
  EXPECT_GT(disparity_px({0.0F, 0.0F, -0.3F}), 0.0F);  // uncrossed
  EXPECT_LT(disparity_px({0.0F, 0.0F, 0.2F}), 0.0F);   // crossed
}

TEST(WorkbenchProjection, EyeInOrBehindTheScreenPlaneIsRejected) {
  WorkbenchSetup s;
  s.head_position = {0.0F, 0.0F, -0.1F};
  EXPECT_THROW(workbench_views(s), std::invalid_argument);
  s.head_position = {0.0F, 0.0F, 0.6F};
  s.ipd_m = -0.01F;
  EXPECT_THROW(workbench_views(s), std::invalid_argument);
}

TEST(HmdProjection, AsymmetricFovMatchesTangentRatios) {
  HmdSetup s;
  s.head_position = {0.05F, 0.1F, 0.8F};
  s.fov[0] = {-0.9F, 0.7F, 0.8F, -0.75F};
  s.fov[1] = {-0.7F, 0.9F, 0.8F, -0.75F};
  const StereoViews v = hmd_views(s);
  for (int e = 0; e < 2; ++e) {
    const Fov& f = s.fov[e];
    const glm::vec3 eye = s.head_position + s.eye_offset[e];
    const glm::vec3 p(0.1F, -0.05F, 0.2F);
    const glm::vec3 q = p - eye;  // eye frame = world axes (identity orientation), looking -z
    const float tx = q.x / -q.z;
    const float ty = q.y / -q.z;
    const float px = (tx - std::tan(f.angle_left)) / (std::tan(f.angle_right) - std::tan(f.angle_left)) * kW;
    const float py = (std::tan(f.angle_up) - ty) / (std::tan(f.angle_up) - std::tan(f.angle_down)) * kH;
    expect_pixel(project_to_pixel(v.eye[e], p, kW, kH), px, py);
    EXPECT_NEAR(v.eye[e].position.x, eye.x, 1e-6F);
  }
}

TEST(HmdProjection, HeadRotationTurnsBothEyes) {
  HmdSetup s;
  s.head_position = {0, 0, 0};
  s.head_orientation = glm::angleAxis(1.5707963F, glm::vec3(0, 1, 0));  // look toward -x
  const StereoViews v = hmd_views(s);
  // A point straight ahead of the turned head lands in the middle of the cyclopean image.
  expect_pixel(project_to_pixel(v.mono, {-1.0F, 0.0F, 0.0F}, kW, kH), kW / 2.0F, kH / 2.0F);
  // The eyes are separated along the turned head's x axis (world -z .. +z).
  EXPECT_NEAR(v.eye[0].position.z, 0.032F, 1e-5F);
  EXPECT_NEAR(v.eye[1].position.z, -0.032F, 1e-5F);
}

TEST(MonitorProjection, ConvergencePlaneHasZeroDisparityAndFillsTheImage) {
  MonitorSetup s;
  s.camera_position = {0.0F, 0.0F, 1.0F};
  s.target = {0.0F, 0.0F, 0.0F};
  s.convergence_m = 0.8F;
  s.aspect = static_cast<float>(kW) / kH;
  const StereoViews v = monitor_views(s);
  const glm::vec3 on_plane(0.1F, 0.05F, 0.2F);  // 0.8 m in front of the camera
  EXPECT_NEAR(project_to_pixel(v.eye[0], on_plane, kW, kH).x,
              project_to_pixel(v.eye[1], on_plane, kW, kH).x, 1e-3F);
  const float half_h = 0.8F * std::tan(0.35F);
  const float half_w = half_h * s.aspect;
  expect_pixel(project_to_pixel(v.eye[0], {-half_w, half_h, 0.2F}, kW, kH), 0, 0);
  expect_pixel(project_to_pixel(v.eye[1], {half_w, -half_h, 0.2F}, kW, kH), kW, kH);
  // Beyond the convergence plane: uncrossed.
  EXPECT_GT(project_to_pixel(v.eye[1], {0, 0, -0.5F}, kW, kH).x,
            project_to_pixel(v.eye[0], {0, 0, -0.5F}, kW, kH).x);
}

TEST(MonitorProjection, InvalidSetupsNameTheField) {
  MonitorSetup s;
  s.convergence_m = 0.0F;
  try {
    monitor_views(s);
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("convergence"), std::string::npos);
  }
}

}  // namespace
}  // namespace sb::render
