// Bench area `metaballs`: marching-cubes polygonisation of metaball fields (the paper's
// T / (1 + d^2) kernel), fast path against brute force measured in the same run.
//
// Scenes: n metaballs at uniformly random centres (fixed seed) in a cube of side 6 n^(1/3) model
// units, influences in [1.5, 3]; the iso level is 1 + the median field of 64 random points, so
// that about half the primitives show as blobs above the background the infinite tails add up to.
#include <algorithm>
#include <chrono>
#include <random>

#include "app/bench.h"
#include "modeling/metaballs/polygonise.h"

namespace sb::app {

namespace {

namespace mb = modeling::metaballs;

mb::FieldModel bench_scene(int n) {
  std::mt19937 rng(12345);
  const double side = 6.0 * std::cbrt(static_cast<double>(n));
  std::uniform_real_distribution<double> pos(0.0, side);
  std::uniform_real_distribution<double> influence(1.5, 3.0);
  mb::FieldModel m;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d c(pos(rng), pos(rng), pos(rng));
    m.balls.push_back({c, influence(rng)});
  }
  std::vector<double> f;
  for (int i = 0; i < 64; ++i) {
    const Eigen::Vector3d p(pos(rng), pos(rng), pos(rng));
    f.push_back(mb::field_value(m, p));
  }
  std::nth_element(f.begin(), f.begin() + 32, f.end());
  m.iso_level = 1.0 + f[32];
  return m;
}

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

// Median of repeated runs of fn (at least `min_runs`, until `budget_s` is spent).
template <class Fn>
double median_ms(Fn&& fn, int min_runs, double budget_s) {
  std::vector<double> t;
  const auto start = std::chrono::steady_clock::now();
  while (static_cast<int>(t.size()) < min_runs || ms_since(start) < 1e3 * budget_s) {
    const auto t0 = std::chrono::steady_clock::now();
    fn();
    t.push_back(ms_since(t0));
    if (t.size() >= 200) {
      break;
    }
  }
  std::nth_element(t.begin(), t.begin() + static_cast<std::ptrdiff_t>(t.size() / 2), t.end());
  return t[t.size() / 2];
}

// Whether two surfaces on the same grid have their edge vertices on the same grid edges and as
// many triangles (the same cube configurations, loop centres aside).
bool same_crossings(const mb::IsoSurface& a, const mb::IsoSurface& b) {
  return a.triangles.size() == b.triangles.size() && mb::crossed_edges(a) == mb::crossed_edges(b);
}

}  // namespace

std::vector<Figure> bench_metaballs(const BenchOptions& options) {
  std::vector<Figure> out;
  const double budget = std::max(0.05, options.duration_s / 4.0);
  mb::PolygoniseOptions o;
  o.threads = 2;

  // 100 primitives at 64^3: the brute force is affordable in full.
  {
    const auto scene = bench_scene(100);
    o.resolution = 64;
    mb::PolygoniseStats stats;
    mb::IsoSurface surface;
    const double fast =
        median_ms([&] { surface = mb::polygonise(scene, o, &stats); }, 3, budget);
    mb::IsoSurface brute_surface;
    const double brute =
        median_ms([&] { brute_surface = mb::polygonise_brute_force(scene, o); }, 1, 0.0);
    out.push_back(lower_is_better("metaballs.mc_100_64.ms", fast,
                                  "ms (2 threads; baseline: brute force, same grid)", brute, 2.0));
    const auto dev = mb::deviation_from_exact(scene, stats.grid, surface, 2);
    out.push_back(lower_is_better(
        "metaballs.mc_100_64.max_error_cells", dev.max_distance_cells,
        "cells (largest offset of a fast vertex from the brute-force surface; stated bound " +
            std::to_string(stats.max_displacement_bound_cells) + ", " +
            std::to_string(stats.refined_vertices) + " of " +
            std::to_string(surface.positions.size()) + " vertices placed from exact values; " +
            std::to_string(stats.exact_sign_points) + " grid points near K computed exactly; " +
            (same_crossings(surface, brute_surface) ? "the" : "NOT the") +
            " brute force's crossed edges and triangles)",
        std::nullopt, 0.01));
  }

  // 1000 primitives at 128^3.
  const auto scene = bench_scene(1000);
  o.resolution = 128;
  mb::PolygoniseStats stats;
  mb::IsoSurface surface;
  const double fast = median_ms([&] { surface = mb::polygonise(scene, o, &stats); }, 3, budget);
  // Brute force: 129^2 x 1000 evaluations per z-slice; time 8 of the grid's slices, scale to all.
  const int slices = 8;
  const int k0 = stats.grid.cells.z() / 2 - slices / 2;
  const auto t0 = std::chrono::steady_clock::now();
  const auto values = mb::brute_force_slices(scene, stats.grid, k0, k0 + slices, 2);
  const double brute_slices_ms = ms_since(t0);
  const double brute =
      brute_slices_ms * static_cast<double>(stats.grid.cells.z() + 1) / slices;
  (void)values;
  out.push_back(lower_is_better(
      "metaballs.mc_1000_128.ms", fast,
      "ms (2 threads; baseline: brute-force field, 8 z-slices timed and scaled to the grid's " +
          std::to_string(stats.grid.cells.z() + 1) + ")",
      brute, 16.0));
  const auto dev = mb::deviation_from_exact(scene, stats.grid, surface, 2);
  out.push_back(lower_is_better(
      "metaballs.mc_1000_128.max_error_cells", dev.max_distance_cells,
      "cells (largest offset of a fast vertex from the brute-force surface; stated bound " +
          std::to_string(stats.max_displacement_bound_cells) + ", " +
          std::to_string(stats.refined_vertices) + " of " +
          std::to_string(surface.positions.size()) + " vertices placed from exact values; " +
          std::to_string(stats.strict_points) + " of " +
          std::to_string(stats.strict_points + stats.loose_points) +
          " grid points with strict values, the others' signs settled by loose ones; " +
          std::to_string(stats.exact_sign_points) + " near K computed exactly)",
      std::nullopt, 0.01));

  // Moving one primitive: incremental update against a full polygonisation (same run).
  mb::Polygoniser p(o);
  p.update(scene);
  auto moving = scene;
  int step = 0;
  const std::size_t which = moving.balls.size() / 2;
  const double move = median_ms(
      [&] {
        moving.balls[which].centre.x() += (step++ % 2 == 0) ? 0.25 : -0.25;
        p.update(moving);
      },
      5, budget);
  out.push_back(lower_is_better("metaballs.move_one_1000_128.ms", move,
                                "ms (incremental update; baseline: full fast polygonisation)",
                                fast));
  return out;
}

}  // namespace sb::app
