// Per-eye view and projection for the three stereo set-ups, as pure math (no Vulkan), all in the
// workbench frame of DESIGN.md: metres, right-handed, +y up, +z toward the user.
//
// Matrices follow Vulkan's clip conventions: depth in [0, 1] and +y of NDC pointing down the
// image, so that an EyeView's proj * view maps a world point straight to what the rasteriser
// sees. Pixel coordinates (project_to_pixel) have their origin at the top-left corner of the
// image, x right, y down, pixel centres at half-integers.
//
// Threading: pure functions, any thread.
#pragma once

#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>
#include <string>

namespace sb::render {

struct EyeView {
  glm::mat4 view{1.0F};  // world -> eye
  glm::mat4 proj{1.0F};  // eye -> Vulkan clip
  glm::vec3 position{0.0F};  // eye in the world frame (metres)

  glm::mat4 view_proj() const { return proj * view; }
};

// Index 0 is the left eye, 1 the right eye; mono is the cyclopean eye between them.
struct StereoViews {
  EyeView eye[2];
  EyeView mono;
};

// A planar display rectangle given by three corners in the world frame (metres). The fourth corner
// is lower_left + (lower_right - lower_left) + (upper_left - lower_left). Must be a rectangle.
struct ScreenRect {
  glm::vec3 lower_left{-0.5F, -0.3F, 0.0F};
  glm::vec3 lower_right{0.5F, -0.3F, 0.0F};
  glm::vec3 upper_left{-0.5F, 0.3F, 0.0F};

  glm::vec3 upper_right() const { return lower_right + (upper_left - lower_left); }
  float width_m() const { return glm::length(lower_right - lower_left); }
  float height_m() const { return glm::length(upper_left - lower_left); }
};

// Head-tracked workbench: the default screen is 1.0 m x 0.6 m in z = 0, centred on the origin.
// The eyes sit at head_position -/+ ipd/2 along the head's x axis (head_orientation applied to
// +x); with the identity orientation that is the world x axis.
struct WorkbenchSetup {
  ScreenRect screen;
  glm::vec3 head_position{0.0F, 0.0F, 0.6F};
  glm::quat head_orientation{1.0F, 0.0F, 0.0F, 0.0F};
  float ipd_m = 0.064F;
  float near_m = 0.01F;
  float far_m = 10.0F;
};

// Field of view as four angles from the eye's forward axis (radians, OpenXR convention: left and
// down are negative for a symmetric view).
struct Fov {
  float angle_left = -0.785398F;
  float angle_right = 0.785398F;
  float angle_up = 0.785398F;
  float angle_down = -0.785398F;
};

// Head-mounted display: each eye's pose is the head pose composed with a per-eye offset in the
// head frame (the eyes look along the head's -z), each with its own asymmetric field of view.
struct HmdSetup {
  glm::vec3 head_position{0.0F, 0.0F, 0.6F};
  glm::quat head_orientation{1.0F, 0.0F, 0.0F, 0.0F};
  glm::vec3 eye_offset[2] = {{-0.032F, 0.0F, 0.0F}, {0.032F, 0.0F, 0.0F}};
  Fov fov[2];
  float near_m = 0.01F;
  float far_m = 10.0F;
};

// Desktop stereo camera: parallel eye axes, off-axis frusta that converge at convergence_m in
// front of the camera (points there have zero disparity). vertical_fov_rad and aspect describe
// the cyclopean view.
struct MonitorSetup {
  glm::vec3 camera_position{0.0F, 0.0F, 0.6F};
  glm::vec3 target{0.0F, 0.0F, 0.0F};
  glm::vec3 up{0.0F, 1.0F, 0.0F};
  float vertical_fov_rad = 0.7F;
  float aspect = 16.0F / 9.0F;
  float eye_separation_m = 0.064F;
  float convergence_m = 0.6F;
  float near_m = 0.01F;
  float far_m = 10.0F;
};

// Vulkan clip space from a GL-style right-handed frustum: flips y (and uses depth in [0, 1]).
glm::mat4 vulkan_frustum(float left, float right, float bottom, float top, float near_m,
                         float far_m);

// Generalised perspective projection (Kooima): the view of the screen rectangle from eye, so that
// the screen's corners map onto the image corners and the view stays correct as the eye moves.
// Throws std::invalid_argument when the eye lies in the screen's plane or the corners are
// degenerate.
EyeView off_axis_view(const ScreenRect& screen, const glm::vec3& eye, float near_m, float far_m);

StereoViews workbench_views(const WorkbenchSetup& setup);
StereoViews hmd_views(const HmdSetup& setup);
StereoViews monitor_views(const MonitorSetup& setup);

// World point -> (pixel x, pixel y, depth in [0, 1]) for an image of width x height pixels.
// w <= 0 (behind the eye) gives NaN coordinates.
glm::vec3 project_to_pixel(const EyeView& view, const glm::vec3& world, int width, int height);

// Checks a setup and throws std::invalid_argument naming the field that is wrong.
void validate(const WorkbenchSetup& setup);
void validate(const HmdSetup& setup);
void validate(const MonitorSetup& setup);

}  // namespace sb::render
