// Runs the real `sculptbench` executable for integration tests and captures what it printed.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

namespace sb::testing {

struct CliResult {
  int exit_code = -1;
  std::string out;
  std::string err;
};

// Runs sculptbench with args (no shell involved), returns its exit code, stdout and stderr.
CliResult run_sculptbench(const std::vector<std::string>& args);

// The same with every file it writes limited to max_file_bytes (rounded down to 512-byte blocks):
// a write past it fails as on a full disk (EFBIG; SIGXFSZ ignored), through /bin/sh's ulimit.
CliResult run_sculptbench_with_file_limit(const std::vector<std::string>& args,
                                          std::size_t max_file_bytes);

// The whole file as bytes ("" when it cannot be read).
std::string read_file(const std::string& path);

// A fresh, empty folder for one test.
std::string fresh_dir(const std::string& name);

// The calibration the demo makes (`calibrate --procedure all --comfort-points 4` on the default
// simulated workstation), made once per test process; the example scripts are authored for it.
std::string demo_calibration();

}  // namespace sb::testing
