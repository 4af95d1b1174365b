#include "app/bench.h"

#include <fstream>
#include <iostream>
#include <memory>
#include <thread>

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>
#include <sys/utsname.h>
#include <time.h>

#include "app/cli_checks.h"
#include "app/command.h"
#include "app/version.h"

namespace sb::app {

Figure lower_is_better(std::string name, double value, std::string unit,
                       std::optional<double> baseline, std::optional<double> goal) {
  Figure f{std::move(name), value, std::move(unit), baseline, std::nullopt, goal};
  if (baseline && value > 0.0) {
    f.ratio = *baseline / value;
  }
  return f;
}

Figure higher_is_better(std::string name, double value, std::string unit,
                        std::optional<double> baseline, std::optional<double> goal) {
  Figure f{std::move(name), value, std::move(unit), baseline, std::nullopt, goal};
  if (baseline && *baseline > 0.0) {
    f.ratio = value / *baseline;
  }
  return f;
}

const std::vector<BenchArea>& bench_areas() {
  static const std::vector<BenchArea> areas = {
      {"metaballs", "marching-cubes polygonisation of metaballs, fast path vs brute force",
       bench_metaballs},
      {"flow", "surface-flow step of a local drag (~5k active) on 100k/1M-vertex grids vs whole mesh",
       bench_flow},
      {"runtime", "loop runner timing (sleep vs sleep-then-spin) and snapshot exchange cost",
       bench_runtime},
      {"calibration", "registration error vs simulator truth over random mountings, gravity-compensation effort",
       bench_calibration},
      {"haptics", "haptic loop at 1 kHz / 4 kHz beside a CPU-heavy thread (spin vs sleep), proxy on a 1M-triangle mesh (BVH vs brute force)",
       bench_haptics},
      {"render", "stereo frame 2x1280x720 (multiview vs two-pass) and 1M-triangle streaming",
       bench_render},
      {"scraping", "rake force per haptic tick and material removal per 60 Hz update on 100k/1M-triangle clay vs brute force",
       bench_scraping},
  };
  return areas;
}

namespace {

nlohmann::json opt(const std::optional<double>& v) {
  return v ? nlohmann::json(*v) : nlohmann::json(nullptr);
}

nlohmann::json machine_json() {
  nlohmann::json m;
  std::ifstream cpu("/proc/cpuinfo");
  std::string line;
  while (std::getline(cpu, line)) {
    if (line.rfind("model name", 0) == 0) {
      m["cpu"] = line.substr(line.find(':') + 2);
      break;
    }
  }
  m["hardware_threads"] = std::thread::hardware_concurrency();
  utsname u{};
  if (uname(&u) == 0) {
    m["kernel"] = std::string(u.sysname) + " " + u.release;
  }
  m["compiler"] = std::string("g++ ") + __VERSION__;
  m["sculptbench"] = kVersion;
  return m;
}

}  // namespace

void add_bench_command(CLI::App& app, CommandContext ctx) {
  auto* sub = app.add_subcommand("bench", "End-to-end benchmark figures with same-run baselines");
  struct Options {
    std::vector<std::string> only;
    BenchOptions bench;
  };
  auto o = std::make_shared<Options>();
  std::vector<std::string> names;
  for (const auto& a : bench_areas()) {
    names.push_back(a.name);
  }
  sub->add_option("--only", o->only, "Areas to run (default: all)")
      ->check(CLI::IsMember(names))
      ->delimiter(',');
  sub->add_option("--duration", o->bench.duration_s, "Seconds per measured loop configuration")
      ->check(finite_range(0.05, 120.0))
      ->capture_default_str();
  on_chosen(sub, ctx, [ctx, o]() {
    nlohmann::json out;
    out["machine"] = machine_json();
    out["figures"] = nlohmann::json::array();
    for (const auto& area : bench_areas()) {
      if (!o->only.empty() &&
          std::find(o->only.begin(), o->only.end(), area.name) == o->only.end()) {
        continue;
      }
      spdlog::info("bench: {} ({})", area.name, area.what);
      for (const auto& f : area.run(o->bench)) {
        out["figures"].push_back({{"name", f.name}, {"value", f.value}, {"unit", f.unit},
                                  {"baseline", opt(f.baseline)}, {"ratio", opt(f.ratio)},
                                  {"goal", opt(f.goal)}});
      }
    }
    if (ctx.global->json) {
      std::cout << out.dump(2) << "\n";
    } else {
      for (const auto& f : out["figures"]) {
        std::cout << f["name"].get<std::string>() << " = " << f["value"].dump() << " "
                  << f["unit"].get<std::string>();
        if (!f["baseline"].is_null()) {
          std::cout << " (baseline " << f["baseline"].dump() << ", ratio " << f["ratio"].dump()
                    << ")";
        }
        if (!f["goal"].is_null()) {
          std::cout << " goal " << f["goal"].dump();
        }
        std::cout << "\n";
      }
    }
    return 0;
  });
}

double thread_cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
}

}  // namespace sb::app
