// The `sculptbench` executable: parses the command line and runs one subcommand.
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <cstdio>
#include <exception>
#include <iostream>

#if defined(__GLIBC__)
#include <malloc.h>
#endif

#include "app/cli_checks.h"
#include "app/command.h"
#include "app/version.h"

namespace {

void set_up_logging(const std::string& level) {
  // Logs go to stderr so that --json output on stdout stays machine-readable.
  auto logger = spdlog::stderr_color_mt("sculptbench");
  logger->set_pattern("[%H:%M:%S.%e] [%^%l%$] %v");
  spdlog::set_default_logger(logger);
  spdlog::set_level(spdlog::level::from_str(level));
}

// glibc gives freed blocks above 128 KiB back to the system (and moves its threshold only up to
// the sizes it has seen freed), so a loop that polygonises, flows or renders every frame maps
// fresh pages for its buffers and faults on each of them every time. Measured on the metaballs
// benchmark (two threads, 2026-12-23): the median polygonisation of 1000 primitives at 128^3
// took 54 ms against a best run of 44; keeping freed memory in the process, 43.6 ms against
// 43.3 (100 at 64^3: 3.8 to 4.0 ms against 2.7). The process keeps up to 128 MiB freed.
void keep_freed_memory() {
#if defined(__GLIBC__)
  mallopt(M_MMAP_THRESHOLD, 64 << 20);
  mallopt(M_TRIM_THRESHOLD, 128 << 20);
#endif
}

}  // namespace

int main(int argc, char** argv) {
  using namespace sb::app;
  keep_freed_memory();
  CLI::App app{"Sculptbench: a haptic, stereoscopic shape-modeling workbench", "sculptbench"};
  app.set_version_flag("--version", std::string("sculptbench ") + kVersion);
  app.require_subcommand(1);
  app.fallthrough();

  GlobalOptions global;
  CommandFn chosen;
  const CommandContext ctx{&global, &chosen};
  app.add_flag("--json", global.json, "Machine-readable JSON output on stdout");
  app.add_option("--log-level", global.log_level, "Log level on stderr")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "off"}))
      ->capture_default_str();

  add_demo_command(app, ctx);
  add_mesh_info_command(app, ctx);
  add_convert_command(app, ctx);
  add_bench_command(app, ctx);
  add_flow_command(app, ctx);
  add_metaballs_command(app, ctx);
  add_script_command(app, ctx);
  add_devices_command(app, ctx);
  add_render_command(app, ctx);
  add_calibrate_command(app, ctx);
  add_run_command(app, ctx);
  add_nurbs_command(app, ctx);
  add_scrape_command(app, ctx);
  // No option takes NaN or an infinity for a number (app/cli_checks.h).
  for (CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; })) {
    for (CLI::Option* opt : sub->get_options()) {
      if (opt->get_items_expected_max() > 0) {
        opt->check(no_non_finite_numbers());
      }
    }
  }

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    // A word where a command should be is named, with the commands there are (CLI11 only says
    // that one is required).
    const auto rest = app.remaining();
    if (app.get_subcommands().empty() && !rest.empty() && !rest.front().empty() &&
        rest.front()[0] != '-') {
      std::string names;
      for (const CLI::App* sub : app.get_subcommands([](const CLI::App*) { return true; })) {
        names += (names.empty() ? "" : ", ") + sub->get_name();
      }
      std::fprintf(stderr, "sculptbench: usage error: unknown command '%s'; expected one of %s\n",
                   rest.front().c_str(), names.c_str());
      return 2;
    }
    std::fprintf(stderr, "sculptbench: usage error: %s (see --help)\n", e.what());
    return 2;
  }

  set_up_logging(global.log_level);
  try {
    return chosen ? chosen() : 2;
  } catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "sculptbench: error: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "sculptbench: failed: %s\n", e.what());
    return 1;
  }
}
