// The window path: a GLFW window with a Vulkan swapchain that survives resize, minimise and
// out-of-date or suboptimal presents. Each frame the StereoRenderer draws both eyes offscreen and
// the window blits them into the swapchain image in the chosen frame packing (side-by-side,
// top-bottom, or mono). Red-cyan anaglyph reads both eyes back and combines them with the same
// function as the PNG output (so the window shows exactly what the file holds), then copies the
// result into the swapchain image: one read-back per frame, which on lavapipe costs little next to
// drawing (everything is host memory there) and on a discrete GPU adds a copy over the bus. Offscreen rendering never needs this: a headless machine uses
// StereoRenderer alone (see display_available()).
//
// Threading: GLFW requires the main thread for everything here.
#pragma once

#include <memory>
#include <string>

#include "render/image.h"
#include "render/scene.h"
#include "render/stereo_math.h"
#include "render/vk_context.h"

namespace sb::render {

struct WindowOptions {
  int width = 640;   // window size, screen coordinates
  int height = 400;
  std::string title = "Sculptbench";
  bool validation = false;
  std::string gpu_name;
  OutputMode output = OutputMode::kSideBySide;  // kSideBySide, kTopBottom, kAnaglyph or kMono
};

class StereoWindow {
 public:
  // Throws std::runtime_error when no display can be opened, std::invalid_argument for an
  // output mode a window cannot show (separate: use sbs on a desktop spanning two projectors),
  // VulkanError for Vulkan failures.
  explicit StereoWindow(const WindowOptions& options);
  ~StereoWindow();
  StereoWindow(const StereoWindow&) = delete;
  StereoWindow& operator=(const StereoWindow&) = delete;

  // Draws and presents one frame. Returns false when nothing was presented: the window is
  // minimised (zero-sized framebuffer) or the swapchain was out of date and has been recreated.
  bool draw(const Scene& scene, const StereoViews& views);

  void poll_events();
  bool should_close() const;
  void request_close();
  void set_size(int width, int height);
  void iconify();
  void restore();

  int framebuffer_width() const;
  int framebuffer_height() const;
  int swapchain_width() const;
  int swapchain_height() const;
  int swapchain_recreations() const;  // after the first creation
  int frames_presented() const;
  VulkanContext& context();

  // Asks for the next presented frame to be copied back as well (what the window shows, for
  // tests and screenshots). Returns false where the swapchain cannot be read (then nothing is
  // captured). The copy is in captured() after the next draw() that presents.
  bool request_capture();
  const Image& captured() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace sb::render
