// A private X server for tests that open windows: starts Xvfb on a free display number and
// stops it again; DisplayGuard points DISPLAY at it for a scope. Tests skip (GTEST_SKIP) only
// when find_xvfb() finds no Xvfb binary.
//
// Threading: the test's thread; DisplayGuard changes the process environment.
#pragma once

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

extern char** environ;

namespace sb::testing {

inline std::string find_xvfb() {
  for (const char* dir : {"/usr/bin", "/usr/local/bin", "/bin"}) {
    const std::filesystem::path p = std::filesystem::path(dir) / "Xvfb";
    if (std::filesystem::exists(p)) return p.string();
  }
  return {};
}

// Whether the X server listening on `socket` answers a connection set-up (X11 protocol: a
// 12-byte request without authorisation; the reply's first byte is 1 on success): a socket file
// can be there before the server serves it, or be a stale one.
inline bool x_server_answers(const std::string& socket) {
  const int fd = ::socket(AF_UNIX, SOCK_STREAM, 0);
  if (fd < 0) return false;
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  if (socket.size() >= sizeof addr.sun_path) {
    ::close(fd);
    return false;
  }
  std::copy(socket.begin(), socket.end(), addr.sun_path);
  timeval timeout{2, 0};
  setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &timeout, sizeof timeout);
  bool ok = false;
  if (::connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) == 0) {
    const unsigned char request[12] = {'l', 0, 11, 0, 0, 0, 0, 0, 0, 0, 0, 0};
    unsigned char reply = 0;
    ok = ::write(fd, request, sizeof request) == static_cast<ssize_t>(sizeof request) &&
         ::read(fd, &reply, 1) == 1 && reply == 1;
  }
  ::close(fd);
  return ok;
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
      // -noreset: by default the server resets when its last client leaves, and a connection
      // made during the reset fails (a test that opens the display twice, or after the probe).
      std::vector<std::string> args = {binary, display_, "-screen", "0", screen,
                                       "-nolisten", "tcp", "-noreset"};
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
      // Ready when the display's lock names our server and its socket answers an X connection
      // set-up: another test process may have started a server on the same number at the same
      // moment (then ours exits while the socket, the other's, is there), and a socket can
      // exist before the server serves it.
      const std::string socket = "/tmp/.X11-unix/X" + std::to_string(n);
      const std::string lock = "/tmp/.X" + std::to_string(n) + "-lock";
      bool ours = false;
      for (int i = 0; i < 100; ++i) {
        int status = 0;
        if (waitpid(pid_, &status, WNOHANG) == pid_) {  // died: display taken meanwhile
          pid_ = -1;
          break;
        }
        if (std::filesystem::exists(socket)) {
          long owner = -1;
          std::ifstream(lock) >> owner;
          if (owner == static_cast<long>(pid_) && x_server_answers(socket)) {
            ours = true;
            break;
          }
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
      }
      if (ours) {
        ready_ = true;
        return;
      }
      if (pid_ > 0) {  // not ours after 5 s: give up on this number
        kill(pid_, SIGTERM);
        int status = 0;
        waitpid(pid_, &status, 0);
        pid_ = -1;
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

// Points DISPLAY at the test's server for the guard's lifetime.
class DisplayGuard {
 public:
  explicit DisplayGuard(const std::string& display) {
    const char* old = std::getenv("DISPLAY");
    had_ = old != nullptr;
    saved_ = had_ ? old : "";
    setenv("DISPLAY", display.c_str(), 1);
  }
  ~DisplayGuard() {
    if (had_) {
      setenv("DISPLAY", saved_.c_str(), 1);
    } else {
      unsetenv("DISPLAY");
    }
  }
  DisplayGuard(const DisplayGuard&) = delete;
  DisplayGuard& operator=(const DisplayGuard&) = delete;

 private:
  bool had_ = false;
  std::string saved_;
};

}  // namespace sb::testing
