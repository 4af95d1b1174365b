#include "render/stereo_math.h"

#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>

#include <glm/gtc/matrix_transform.hpp>

namespace sb::render {
namespace {

void require(bool ok, const std::string& what) {
  if (!ok) {
    throw std::invalid_argument(what);
  }
}

bool finite(const glm::vec3& v) {
  return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
}

void validate_depth_range(float near_m, float far_m, const char* who) {
  const auto shown = [](float v) {  // (std::to_string showed 1e-30 as 0.000000)
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.6g", static_cast<double>(v));
    return std::string(buf);
  };
  require(std::isfinite(near_m) && near_m > 0.0F,
          std::string(who) + ": near_m must be > 0 (got " + shown(near_m) + ")");
  require(std::isfinite(far_m) && far_m > near_m,
          std::string(who) + ": far_m must be > near_m (got " + shown(far_m) + ")");
}

glm::vec3 eye_axis(const glm::quat& orientation) { return orientation * glm::vec3(1, 0, 0); }

}  // namespace

glm::mat4 vulkan_frustum(float left, float right, float bottom, float top, float near_m,
                         float far_m) {
  glm::mat4 p = glm::frustumRH_ZO(left, right, bottom, top, near_m, far_m);
  // Vulkan's NDC +y points down the image; negate the clip-space y row.
  p[0][1] = -p[0][1];
  p[1][1] = -p[1][1];
  p[2][1] = -p[2][1];
  p[3][1] = -p[3][1];
  return p;
}

EyeView off_axis_view(const ScreenRect& screen, const glm::vec3& eye, float near_m, float far_m) {
  const glm::vec3 pa = screen.lower_left;
  const glm::vec3 pb = screen.lower_right;
  const glm::vec3 pc = screen.upper_left;
  const float w = glm::length(pb - pa);
  const float h = glm::length(pc - pa);
  require(w > 1e-6F && h > 1e-6F, "screen: corners must span a rectangle of non-zero size");
  const glm::vec3 vr = (pb - pa) / w;
  const glm::vec3 vu = (pc - pa) / h;
  require(std::abs(glm::dot(vr, vu)) < 1e-3F,
          "screen: lower_right - lower_left must be perpendicular to upper_left - lower_left");
  const glm::vec3 vn = glm::normalize(glm::cross(vr, vu));
  const glm::vec3 va = pa - eye;
  const glm::vec3 vb = pb - eye;
  const glm::vec3 vc = pc - eye;
  const float d = -glm::dot(va, vn);  // eye's distance from the screen plane
  require(d > 1e-6F, "head: the eye must be in front of the screen (distance " +
                         std::to_string(d) + " m along the screen normal)");
  const float s = near_m / d;
  const float left = glm::dot(vr, va) * s;
  const float right = glm::dot(vr, vb) * s;
  const float bottom = glm::dot(vu, va) * s;
  const float top = glm::dot(vu, vc) * s;

  glm::mat4 rotation(1.0F);  // world -> screen-aligned axes (rows vr, vu, vn)
  rotation[0] = glm::vec4(vr.x, vu.x, vn.x, 0);
  rotation[1] = glm::vec4(vr.y, vu.y, vn.y, 0);
  rotation[2] = glm::vec4(vr.z, vu.z, vn.z, 0);
  EyeView v;
  v.view = rotation * glm::translate(glm::mat4(1.0F), -eye);
  v.proj = vulkan_frustum(left, right, bottom, top, near_m, far_m);
  v.position = eye;
  return v;
}

void validate(const WorkbenchSetup& s) {
  require(finite(s.screen.lower_left) && finite(s.screen.lower_right) &&
              finite(s.screen.upper_left),
          "screen: corners must be finite");
  require(finite(s.head_position), "head: position must be finite");
  require(std::isfinite(s.ipd_m) && s.ipd_m >= 0.0F && s.ipd_m < 0.5F,
          "ipd: expected 0 <= ipd < 0.5 m, got " + std::to_string(s.ipd_m));
  validate_depth_range(s.near_m, s.far_m, "workbench");
}

StereoViews workbench_views(const WorkbenchSetup& s) {
  validate(s);
  const glm::vec3 half = eye_axis(s.head_orientation) * (0.5F * s.ipd_m);
  StereoViews out;
  out.eye[0] = off_axis_view(s.screen, s.head_position - half, s.near_m, s.far_m);
  out.eye[1] = off_axis_view(s.screen, s.head_position + half, s.near_m, s.far_m);
  out.mono = off_axis_view(s.screen, s.head_position, s.near_m, s.far_m);
  return out;
}

namespace {

EyeView fov_view(const glm::vec3& position, const glm::quat& orientation, const Fov& fov,
                 float near_m, float far_m) {
  EyeView v;
  const glm::mat4 eye_to_world =
      glm::translate(glm::mat4(1.0F), position) * glm::mat4_cast(orientation);
  v.view = glm::inverse(eye_to_world);
  v.proj = vulkan_frustum(near_m * std::tan(fov.angle_left), near_m * std::tan(fov.angle_right),
                          near_m * std::tan(fov.angle_down), near_m * std::tan(fov.angle_up),
                          near_m, far_m);
  v.position = position;
  return v;
}

void validate_fov(const Fov& f, int eye) {
  const std::string who = "hmd: fov[" + std::to_string(eye) + "]";
  const float lim = 1.55F;  // just under 90 degrees
  require(std::isfinite(f.angle_left) && std::isfinite(f.angle_right) &&
              std::isfinite(f.angle_up) && std::isfinite(f.angle_down),
          who + ": angles must be finite");
  require(f.angle_left > -lim && f.angle_right < lim && f.angle_left < f.angle_right,
          who + ": expected -pi/2 < angle_left < angle_right < pi/2");
  require(f.angle_down > -lim && f.angle_up < lim && f.angle_down < f.angle_up,
          who + ": expected -pi/2 < angle_down < angle_up < pi/2");
}

}  // namespace

void validate(const HmdSetup& s) {
  require(finite(s.head_position), "hmd: head position must be finite");
  require(finite(s.eye_offset[0]) && finite(s.eye_offset[1]), "hmd: eye offsets must be finite");
  validate_fov(s.fov[0], 0);
  validate_fov(s.fov[1], 1);
  validate_depth_range(s.near_m, s.far_m, "hmd");
}

StereoViews hmd_views(const HmdSetup& s) {
  validate(s);
  const glm::quat q = glm::normalize(s.head_orientation);
  StereoViews out;
  for (int i = 0; i < 2; ++i) {
    out.eye[i] = fov_view(s.head_position + q * s.eye_offset[i], q, s.fov[i], s.near_m, s.far_m);
  }
  Fov mono;
  mono.angle_left = 0.5F * (s.fov[0].angle_left + s.fov[1].angle_left);
  mono.angle_right = 0.5F * (s.fov[0].angle_right + s.fov[1].angle_right);
  mono.angle_up = 0.5F * (s.fov[0].angle_up + s.fov[1].angle_up);
  mono.angle_down = 0.5F * (s.fov[0].angle_down + s.fov[1].angle_down);
  out.mono = fov_view(s.head_position + q * (0.5F * (s.eye_offset[0] + s.eye_offset[1])), q, mono,
                      s.near_m, s.far_m);
  return out;
}

void validate(const MonitorSetup& s) {
  require(finite(s.camera_position) && finite(s.target) && finite(s.up),
          "monitor: camera, target and up must be finite");
  require(glm::length(s.target - s.camera_position) > 1e-6F,
          "monitor: target must differ from the camera position");
  require(glm::length(glm::cross(s.target - s.camera_position, s.up)) > 1e-6F,
          "monitor: up must not be parallel to the viewing direction");
  require(s.vertical_fov_rad > 0.01F && s.vertical_fov_rad < 3.0F,
          "monitor: vertical_fov_rad expected in (0.01, 3.0), got " +
              std::to_string(s.vertical_fov_rad));
  require(s.aspect > 0.0F && std::isfinite(s.aspect), "monitor: aspect must be > 0");
  require(s.eye_separation_m >= 0.0F && s.eye_separation_m < 0.5F,
          "monitor: eye separation expected in [0, 0.5) m");
  require(s.convergence_m > s.near_m && std::isfinite(s.convergence_m),
          "monitor: convergence_m must be beyond near_m");
  validate_depth_range(s.near_m, s.far_m, "monitor");
}

StereoViews monitor_views(const MonitorSetup& s) {
  validate(s);
  // The convergence plane is a virtual screen in front of the camera; each eye sees it off-axis,
  // which is the workbench projection with a screen that moves with the camera.
  const glm::vec3 forward = glm::normalize(s.target - s.camera_position);
  const glm::vec3 right = glm::normalize(glm::cross(forward, s.up));
  const glm::vec3 up = glm::cross(right, forward);
  const float half_h = s.convergence_m * std::tan(0.5F * s.vertical_fov_rad);
  const float half_w = half_h * s.aspect;
  const glm::vec3 centre = s.camera_position + forward * s.convergence_m;
  ScreenRect screen;
  screen.lower_left = centre - right * half_w - up * half_h;
  screen.lower_right = centre + right * half_w - up * half_h;
  screen.upper_left = centre - right * half_w + up * half_h;
  const glm::vec3 half = right * (0.5F * s.eye_separation_m);
  StereoViews out;
  out.eye[0] = off_axis_view(screen, s.camera_position - half, s.near_m, s.far_m);
  out.eye[1] = off_axis_view(screen, s.camera_position + half, s.near_m, s.far_m);
  out.mono = off_axis_view(screen, s.camera_position, s.near_m, s.far_m);
  return out;
}

glm::vec3 project_to_pixel(const EyeView& view, const glm::vec3& world, int width, int height) {
  const glm::vec4 clip = view.view_proj() * glm::vec4(world, 1.0F);
  if (clip.w <= 0.0F) {
    const float nan = std::numeric_limits<float>::quiet_NaN();
    return {nan, nan, nan};
  }
  const glm::vec3 ndc = glm::vec3(clip) / clip.w;
  return {(ndc.x * 0.5F + 0.5F) * static_cast<float>(width),
          (ndc.y * 0.5F + 0.5F) * static_cast<float>(height), ndc.z};
}

}  // namespace sb::render
