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

#include <array>
#include <memory>
#include <string>
#include <vector>

#include "render/image.h"
#include "render/scene.h"
#include "render/stereo_math.h"
#include "render/vk_context.h"

namespace sb::render {

// What the user did in the window since the last take_input(): for the live mode, where the
// mouse and keyboard drive the simulated workstation. Keys are reported as codes: printable keys
// by their upper-case ASCII code ('A', '1', ' '), others by the constants below.
inline constexpr int kKeyEscape = 256;
inline constexpr int kKeyEnter = 257;
inline constexpr int kKeyTab = 258;
inline constexpr int kKeyBackspace = 259;
inline constexpr int kKeyRight = 262;
inline constexpr int kKeyLeft = 263;
inline constexpr int kKeyDown = 264;
inline constexpr int kKeyUp = 265;

struct WindowInput {
  double cursor_x = 0.0;  // window coordinates from the top-left corner; the latest position
  double cursor_y = 0.0;
  bool inside = false;    // the cursor is over the window
  std::array<bool, 3> buttons_down{};  // left, right, middle: held now
  double scroll = 0.0;                 // wheel steps since the last take (up positive)
  std::vector<int> keys_pressed;       // key presses since the last take, in order
  bool shift = false;                  // modifier held at the latest key event
  bool control = false;
};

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
  // The input gathered by poll_events() since the last call (the cursor and held buttons are the
  // current state; scroll and key presses are consumed).
  WindowInput take_input();
  // Feeds input as if the user had given it (tests, demos): a key press, a cursor position, a
  // button state, wheel steps.
  void inject_key(int key);
  void inject_cursor(double x, double y);
  void inject_button(int button, bool down);
  void inject_scroll(double steps);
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
