// The window path under Xvfb: open a GLFW window with a swapchain, draw, resize, minimise and
// restore, close, with the validation layer counting nothing; each output mode shows (read back
// from the swapchain) what the file output holds. The test starts its own Xvfb on a
// free display number and skips only when the Xvfb binary is not installed.
#include <gtest/gtest.h>
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>
#include <thread>

#include "render/stereo_renderer.h"
#include "render/window.h"
#include "../xvfb_server.h"

namespace sb::render {
namespace {

using sb::testing::DisplayGuard;
using sb::testing::find_xvfb;
using sb::testing::XvfbServer;

// Each test gets its own Xvfb (skipped only when Xvfb is not installed) and DISPLAY pointing at
// it for the test's duration.
class StereoWindowXvfb : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::string xvfb = find_xvfb();
    if (xvfb.empty()) {
      GTEST_SKIP() << "Xvfb is not installed (apt-get install xvfb)";
    }
    server_ = std::make_unique<XvfbServer>(xvfb);
    ASSERT_TRUE(server_->ready()) << "could not start " << xvfb;
    display_ = std::make_unique<DisplayGuard>(server_->display());
  }
  void TearDown() override {
    display_.reset();
    server_.reset();
  }

 private:
  std::unique_ptr<XvfbServer> server_;
  std::unique_ptr<DisplayGuard> display_;
};

Scene test_scene(const MeshData& sphere) {
  Scene scene;
  scene.meshes.push_back({&sphere, glm::mat4(1.0F), {}});
  scene.texts.push_back({"WINDOW", {8, 8}, 2.0F, {1, 1, 0}, 0.0F});
  return scene;
}

TEST_F(StereoWindowXvfb, OpensDrawsResizesMinimisesAndCloses) {
  {
    WindowOptions o;
    o.width = 320;
    o.height = 200;
    o.validation = true;
    o.output = OutputMode::kSideBySide;
    StereoWindow window(o);
    const MeshData sphere = make_sphere(0.15F, {0, 0, 0}, {0.8F, 0.5F, 0.3F}, 48, 24);
    const Scene scene = test_scene(sphere);
    const StereoViews views = workbench_views(WorkbenchSetup{});

    int presented = 0;
    for (int i = 0; i < 3; ++i) {
      window.poll_events();
      presented += window.draw(scene, views) ? 1 : 0;
    }
    EXPECT_GE(presented, 2);
    EXPECT_EQ(window.swapchain_width(), 320);
    EXPECT_EQ(window.swapchain_height(), 200);

    // Resize: the swapchain follows (recreated on the size change or on out-of-date).
    window.set_size(400, 260);
    for (int i = 0; i < 50 && window.swapchain_width() != 400; ++i) {
      window.poll_events();
      window.draw(scene, views);
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    EXPECT_EQ(window.swapchain_width(), 400);
    EXPECT_EQ(window.swapchain_height(), 260);
    EXPECT_GE(window.swapchain_recreations(), 1);
    const int before = window.frames_presented();
    window.poll_events();
    EXPECT_TRUE(window.draw(scene, views));
    EXPECT_EQ(window.frames_presented(), before + 1);

    // Minimise and restore (without a window manager Xvfb may ignore the request: drawing must
    // simply keep working either way).
    window.iconify();
    window.poll_events();
    window.draw(scene, views);
    window.restore();
    for (int i = 0; i < 5; ++i) {
      window.poll_events();
      window.draw(scene, views);
    }
    EXPECT_GT(window.frames_presented(), before + 1);

    // Input: what was injected comes out of take_input once (presses and scroll consumed).
    window.inject_key('U');
    window.inject_key(kKeyTab);
    window.inject_cursor(120.0, 80.0);
    window.inject_button(0, true);
    window.inject_scroll(2.0);
    window.poll_events();
    WindowInput in = window.take_input();
    EXPECT_EQ(in.keys_pressed, (std::vector<int>{'U', kKeyTab}));
    EXPECT_EQ(in.cursor_x, 120.0);
    EXPECT_EQ(in.cursor_y, 80.0);
    EXPECT_TRUE(in.buttons_down[0]);
    EXPECT_EQ(in.scroll, 2.0);
    in = window.take_input();
    EXPECT_TRUE(in.keys_pressed.empty());
    EXPECT_EQ(in.scroll, 0.0);
    EXPECT_TRUE(in.buttons_down[0]);  // still held

    EXPECT_FALSE(window.should_close());
    window.request_close();
    EXPECT_TRUE(window.should_close());
    const ValidationCounts counts = window.context().validation().counts();
    EXPECT_EQ(counts.problems(), 0) << (counts.messages.empty() ? "" : counts.messages[0]);
  }
}

TEST(StereoWindowOptions, SeparateOutputIsRejectedWithAdvice) {
  WindowOptions o;
  o.output = OutputMode::kSeparate;
  try {
    StereoWindow w(o);
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("sbs"), std::string::npos) << e.what();
  }
}

// What the window shows, read back from the swapchain, is what the offscreen path writes to a
// file for the same output mode: side-by-side, top-bottom, mono and red-cyan anaglyph.
TEST_F(StereoWindowXvfb, EachOutputModeShowsWhatTheFileOutputHolds) {
  const MeshData sphere = make_sphere(0.15F, {0.05F, 0, 0.05F}, {0.8F, 0.5F, 0.3F}, 48, 24);
  const Scene scene = test_scene(sphere);
  WorkbenchSetup setup;
  setup.head_position = {0.08F, 0.05F, 0.6F};
  const StereoViews views = workbench_views(setup);
  auto offscreen = make_offscreen_context(true);
  for (const OutputMode mode : {OutputMode::kSideBySide, OutputMode::kTopBottom,
                                OutputMode::kMono, OutputMode::kAnaglyph}) {
    SCOPED_TRACE(output_mode_name(mode));
    WindowOptions o;
    o.width = 320;
    o.height = 200;
    o.validation = true;
    o.output = mode;
    StereoWindow window(o);
    window.poll_events();
    window.draw(scene, views);  // the first frame may go to a swapchain rebuild
    if (!window.request_capture()) {
      GTEST_SKIP() << "this swapchain cannot be read back";
    }
    bool shown = false;
    for (int i = 0; i < 10 && !shown; ++i) {
      window.poll_events();
      shown = window.draw(scene, views);
      if (shown) break;
      window.request_capture();
    }
    ASSERT_TRUE(shown);
    const Image& got = window.captured();
    ASSERT_EQ(got.width, window.swapchain_width());
    ASSERT_EQ(got.height, window.swapchain_height());

    RendererOptions ro;
    ro.width = mode == OutputMode::kSideBySide ? got.width / 2 : got.width;
    ro.height = mode == OutputMode::kTopBottom ? got.height / 2 : got.height;
    StereoRenderer r(offscreen, ro);
    Image want;
    switch (mode) {
      case OutputMode::kSideBySide: {
        const StereoImages e = r.render(scene, views);
        want = side_by_side(e.left, e.right);
        break;
      }
      case OutputMode::kTopBottom: {
        const StereoImages e = r.render(scene, views);
        want = top_bottom(e.left, e.right);
        break;
      }
      case OutputMode::kAnaglyph: {
        const StereoImages e = r.render(scene, views);
        want = anaglyph_red_cyan(e.left, e.right);
        break;
      }
      default: want = r.render_mono(scene, views.mono); break;
    }
    ASSERT_EQ(want.width, got.width);
    ASSERT_EQ(want.height, got.height);
    int max_diff = 0;
    std::size_t differing = 0;
    std::size_t lit = 0;
    for (std::size_t i = 0; i < got.rgba.size(); i += 4) {
      int m = 0;
      for (int c = 0; c < 3; ++c) {
        m = std::max(m, std::abs(int(got.rgba[i + c]) - int(want.rgba[i + c])));
      }
      max_diff = std::max(max_diff, m);
      differing += m > 2 ? 1 : 0;
      lit += want.rgba[i] + want.rgba[i + 1] + want.rgba[i + 2] > 60 ? 1 : 0;
    }
    EXPECT_GT(lit, got.rgba.size() / 4 / 20);  // the sphere is there to compare
    EXPECT_LE(max_diff, 2);
    EXPECT_EQ(differing, 0U);
    const ValidationCounts counts = window.context().validation().counts();
    EXPECT_EQ(counts.problems(), 0) << (counts.messages.empty() ? "" : counts.messages[0]);
  }
  EXPECT_EQ(offscreen->validation().counts().problems(), 0);
}

}  // namespace
}  // namespace sb::render
