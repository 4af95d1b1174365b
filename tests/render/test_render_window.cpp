// The window path under Xvfb: open a GLFW window with a swapchain, draw, resize, minimise and
// restore, close, with the validation layer counting nothing. The test starts its own Xvfb on a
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
#include <string>
#include <thread>

#include "render/window.h"

extern char** environ;

namespace sb::render {
namespace {

std::string find_xvfb() {
  for (const char* dir : {"/usr/bin", "/usr/local/bin", "/bin"}) {
    const std::filesystem::path p = std::filesystem::path(dir) / "Xvfb";
    if (std::filesystem::exists(p)) return p.string();
  }
  return {};
}

class XvfbServer {
 public:
  explicit XvfbServer(const std::string& binary) {
    for (int n = 90 + static_cast<int>(getpid() % 50); n < 400; ++n) {
      if (std::filesystem::exists("/tmp/.X" + std::to_string(n) + "-lock") ||
          std::filesystem::exists("/tmp/.X11-unix/X" + std::to_string(n))) {
        continue;
      }
      display_ = ":" + std::to_string(n);
      std::string screen = "640x480x24";
      std::vector<std::string> args = {binary, display_, "-screen", "0", screen, "-nolisten", "tcp"};
      std::vector<char*> argv;
      for (auto& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      posix_spawn_file_actions_t actions;
      posix_spawn_file_actions_init(&actions);
      posix_spawn_file_actions_addopen(&actions, 1, "/dev/null", O_WRONLY, 0);
      posix_spawn_file_actions_addopen(&actions, 2, "/dev/null", O_WRONLY, 0);
      const int rc = posix_spawn(&pid_, binary.c_str(), &actions, nullptr, argv.data(), environ);
      posix_spawn_file_actions_destroy(&actions);
      if (rc != 0) {
        pid_ = -1;
        return;
      }
      const std::string socket = "/tmp/.X11-unix/X" + std::to_string(n);
      for (int i = 0; i < 100 && !std::filesystem::exists(socket); ++i) {
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
        int status = 0;
        if (waitpid(pid_, &status, WNOHANG) == pid_) {  // died: display taken meanwhile
          pid_ = -1;
          break;
        }
      }
      if (pid_ > 0 && std::filesystem::exists(socket)) {
        ready_ = true;
        return;
      }
    }
  }
  ~XvfbServer() {
    if (pid_ > 0) {
      kill(pid_, SIGTERM);
      int status = 0;
      waitpid(pid_, &status, 0);
    }
  }
  bool ready() const { return ready_; }
  const std::string& display() const { return display_; }

 private:
  pid_t pid_ = -1;
  bool ready_ = false;
  std::string display_;
};

Scene test_scene(const MeshData& sphere) {
  Scene scene;
  scene.meshes.push_back({&sphere, glm::mat4(1.0F), {}});
  scene.texts.push_back({"WINDOW", {8, 8}, 2.0F, {1, 1, 0}, 0.0F});
  return scene;
}

TEST(StereoWindowXvfb, OpensDrawsResizesMinimisesAndCloses) {
  const std::string xvfb = find_xvfb();
  if (xvfb.empty()) {
    GTEST_SKIP() << "Xvfb is not installed (apt-get install xvfb)";
  }
  XvfbServer server(xvfb);
  ASSERT_TRUE(server.ready()) << "could not start " << xvfb;
  const char* old_display = std::getenv("DISPLAY");
  const std::string saved = old_display != nullptr ? old_display : "";
  setenv("DISPLAY", server.display().c_str(), 1);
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

    EXPECT_FALSE(window.should_close());
    window.request_close();
    EXPECT_TRUE(window.should_close());
    const ValidationCounts counts = window.context().validation().counts();
    EXPECT_EQ(counts.problems(), 0) << (counts.messages.empty() ? "" : counts.messages[0]);
  }
  if (saved.empty()) {
    unsetenv("DISPLAY");
  } else {
    setenv("DISPLAY", saved.c_str(), 1);
  }
}

TEST(StereoWindowXvfb, OutputsAWindowCannotShowAreRejected) {
  WindowOptions o;
  o.output = OutputMode::kAnaglyph;
  EXPECT_THROW(StereoWindow w(o), std::invalid_argument);
}

}  // namespace
}  // namespace sb::render
