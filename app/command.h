// How subcommands plug into the `sculptbench` command line.
//
// Each subcommand lives in its own file and exposes one add_*_command function that declares its
// options with CLI11 and, when the subcommand is chosen, stores the function that runs it. main()
// parses, then runs what was chosen and maps exceptions to exit codes:
//   0 success, 1 runtime failure (std::exception), 2 bad usage or bad input (UsageError,
//   std::invalid_argument and its subclasses, CLI11 parse errors), each with a one-line reason
//   on stderr.
//
// Threading: the main thread only.
#pragma once

#include <CLI/CLI.hpp>
#include <functional>
#include <stdexcept>
#include <string>

namespace sb::app {

struct GlobalOptions {
  bool json = false;              // machine-readable output on stdout
  std::string log_level = "warn";  // trace, debug, info, warn, error, off
};

// Bad usage or bad input that CLI11 cannot see: exit code 2.
class UsageError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

using CommandFn = std::function<int()>;

struct CommandContext {
  GlobalOptions* global = nullptr;
  CommandFn* chosen = nullptr;
};

// Registers fn as the action of sub, to run after parsing succeeds.
inline void on_chosen(CLI::App* sub, CommandContext ctx, CommandFn fn) {
  sub->callback([ctx, fn = std::move(fn)]() { *ctx.chosen = fn; });
}

void add_demo_command(CLI::App& app, CommandContext ctx);
void add_mesh_info_command(CLI::App& app, CommandContext ctx);
void add_convert_command(CLI::App& app, CommandContext ctx);
void add_bench_command(CLI::App& app, CommandContext ctx);
void add_flow_command(CLI::App& app, CommandContext ctx);
void add_metaballs_command(CLI::App& app, CommandContext ctx);
void add_script_command(CLI::App& app, CommandContext ctx);
void add_devices_command(CLI::App& app, CommandContext ctx);
void add_render_command(CLI::App& app, CommandContext ctx);
void add_calibrate_command(CLI::App& app, CommandContext ctx);
void add_run_command(CLI::App& app, CommandContext ctx);
void add_nurbs_command(CLI::App& app, CommandContext ctx);
void add_scrape_command(CLI::App& app, CommandContext ctx);

}  // namespace sb::app
