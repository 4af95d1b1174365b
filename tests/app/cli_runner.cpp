#include "cli_runner.h"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <gtest/gtest.h>
#include <sstream>

extern char** environ;

namespace sb::testing {

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string fresh_dir(const std::string& name) {
  const auto dir = std::filesystem::path(::testing::TempDir()) / ("sb_cli_" + name);
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir.string();
}

std::string demo_calibration() {
  // Made once per process (ctest runs test processes side by side), removed when it exits.
  struct Made {
    std::string dir = fresh_dir("demo_calibration_" + std::to_string(::getpid()));
    std::string path;  // the file, or why it could not be made
    Made() {
      const std::string file = dir + "/calibration.json";
      const CliResult r = run_sculptbench(
          {"calibrate", "--procedure", "all", "--out", file, "--comfort-points", "4"});
      path = r.exit_code == 0 ? file : std::string("demo calibration failed: ") + r.err;
    }
    Made(const Made&) = delete;
    Made& operator=(const Made&) = delete;
    ~Made() {
      std::error_code ec;
      std::filesystem::remove_all(dir, ec);
    }
  };
  static const Made made;
  return made.path;
}

namespace {

CliResult spawn_capturing(std::vector<std::string> argv_s) {
  const std::string tmp = fresh_dir("capture_" + std::to_string(::getpid()));
  const std::string out_path = tmp + "/out.txt";
  const std::string err_path = tmp + "/err.txt";
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 1, out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_addopen(&actions, 2, err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
  std::vector<char*> argv;
  for (auto& a : argv_s) {
    argv.push_back(a.data());
  }
  argv.push_back(nullptr);
  pid_t pid = 0;
  CliResult r;
  if (posix_spawn(&pid, argv[0], &actions, nullptr, argv.data(), environ) != 0) {
    posix_spawn_file_actions_destroy(&actions);
    return r;
  }
  posix_spawn_file_actions_destroy(&actions);
  int status = 0;
  waitpid(pid, &status, 0);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  r.out = read_file(out_path);
  r.err = read_file(err_path);
  std::filesystem::remove_all(tmp);
  return r;
}

}  // namespace

CliResult run_sculptbench(const std::vector<std::string>& args) {
  std::vector<std::string> argv = {SB_SCULPTBENCH_EXE};
  argv.insert(argv.end(), args.begin(), args.end());
  return spawn_capturing(std::move(argv));
}

CliResult run_sculptbench_with_file_limit(const std::vector<std::string>& args,
                                          std::size_t max_file_bytes) {
  std::vector<std::string> argv = {
      "/bin/sh", "-c",
      "trap '' XFSZ; ulimit -f " + std::to_string(max_file_bytes / 512) + " && exec \"$0\" \"$@\"",
      SB_SCULPTBENCH_EXE};
  argv.insert(argv.end(), args.begin(), args.end());
  return spawn_capturing(std::move(argv));
}

}  // namespace sb::testing
