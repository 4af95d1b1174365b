// `sculptbench bench`: end-to-end figures, each beside a baseline measured in the same run.
//
// Output (DESIGN.md, "Benchmark output"): {"machine": {...}, "figures": [{"name", "value",
// "unit", "baseline", "ratio", "goal"}]}. For times ratio = baseline / value, for fractions and
// rates ratio = value / baseline, so that bigger is always better. Each area is one function;
// later capabilities add theirs to the table in bench.cpp.
#pragma once

#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace sb::app {

struct Figure {
  std::string name;
  double value = 0.0;
  std::string unit;
  std::optional<double> baseline;
  std::optional<double> ratio;
  std::optional<double> goal;
};

// A figure where smaller is better (times, latencies): ratio = baseline / value.
Figure lower_is_better(std::string name, double value, std::string unit,
                       std::optional<double> baseline, std::optional<double> goal = {});
// A figure where bigger is better (fractions, throughput): ratio = value / baseline.
Figure higher_is_better(std::string name, double value, std::string unit,
                        std::optional<double> baseline, std::optional<double> goal = {});

struct BenchOptions {
  double duration_s = 2.0;  // per measured loop configuration
};

using BenchAreaFn = std::function<std::vector<Figure>(const BenchOptions&)>;

struct BenchArea {
  std::string name;
  std::string what;
  BenchAreaFn run;
};

const std::vector<BenchArea>& bench_areas();

// CPU time of the calling thread, ms: what the shared, noisy machine's other load does not add.
double thread_cpu_ms();

std::vector<Figure> bench_runtime(const BenchOptions& options);
std::vector<Figure> bench_calibration(const BenchOptions& options);
std::vector<Figure> bench_haptics(const BenchOptions& options);
std::vector<Figure> bench_metaballs(const BenchOptions& options);
std::vector<Figure> bench_flow(const BenchOptions& options);
std::vector<Figure> bench_render(const BenchOptions& options);
std::vector<Figure> bench_scraping(const BenchOptions& options);

}  // namespace sb::app
