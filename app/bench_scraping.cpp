// Figures of clay scraping on flat clay models of about 100k and 1M triangles (open grids of
// 224^2 and 707^2 quads over a 1 m square, top face at y = 0): a 4 cm straight rake pulled 2 mm
// deep across the middle at 0.3 m/s.
//
//   scraping.force_*.us     one haptic tick: the rake's cross-section and force (64 slices)
//                           against the height patch the geometry loop published. Baseline: the
//                           same force where each tick first looks at every triangle of the
//                           model (a brute-force height patch of just the blade's strip).
//   scraping.geometry_*.ms  one geometry update at 60 Hz (5 mm of travel): material removal with
//                           local remeshing, recorded for undo, plus the height patch for the
//                           haptic loop. Baseline: the same update testing every vertex against
//                           the sweep and rasterising every face for the patch.
//   scraping.sanding_1m.ms  one geometry update at 60 Hz of a 2 cm sanding pad pressed with 10 N
//                           and moving 5 mm over the 1M-triangle grid roughened by 0.2 spacing of
//                           noise: the one-sided smoothing with local remeshing, recorded for undo,
//                           plus the snapshot the haptic loop's pad force reads. Baseline: the
//                           same update examining every vertex in each sub-step.
//   scraping.sanding_force_1m.us  one haptic tick of the pad's force (contact, plane and quadric
//                           fits, friction) against the snapshot the sanding update published,
//                           the pad moving on between updates. Baseline: the same force where
//                           each tick first gathers the points under the pad from every vertex.
//
// Times are the thread's CPU time (CLOCK_THREAD_CPUTIME_ID), as in the flow area: on a shared
// machine wall time mostly measures the other processes.
#include <algorithm>
#include <cmath>
#include <string>

#include <spdlog/spdlog.h>

#include "app/bench.h"
#include "modeling/flow/curvature.h"
#include "modeling/flow/mutation.h"
#include "modeling/mesh/primitives.h"
#include "modeling/scraping/cutting_force.h"
#include "modeling/scraping/removal.h"
#include "modeling/scraping/sanding.h"

namespace sb::app {
namespace {

namespace scraping = modeling::scraping;
using V3 = Eigen::Vector3d;

constexpr double kDepthM = 0.002;
constexpr double kSpeedMPerS = 0.3;
constexpr double kGeometryHz = 60.0;
constexpr double kHapticHz = 1000.0;

Eigen::Isometry3d blade_at(double z) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = V3(0.5, -kDepthM, z);
  return T;
}

// The snapshot the geometry loop publishes: the blade's neighbourhood, reaching as far ahead as
// the blade travels before the next update (and then some).
scraping::PatchExtent patch_extent(const scraping::Rake& rake) {
  scraping::PatchExtent e;
  e.x_min_m = -0.5 * rake.width_m() - 0.01;
  e.x_max_m = 0.5 * rake.width_m() + 0.01;
  e.z_min_m = -0.02;
  e.z_max_m = 0.02;
  e.y_min_m = -0.05;
  e.y_max_m = rake.height_m + 0.01;
  e.cell_m = 0.0005;
  return e;
}

struct GeometryTiming {
  double ms_per_update = 0.0;
  std::size_t moved = 0;
};

GeometryTiming time_geometry(modeling::TriMesh& mesh, const scraping::Rake& rake, double spacing,
                             int updates, bool baseline) {
  modeling::flow::MeshEditor editor(mesh);
  scraping::RemovalParams params;
  params.max_edge_m = 2.0 * spacing;
  params.min_edge_m = 0.5 * spacing;
  params.whole_mesh = baseline;
  const double step_m = kSpeedMPerS / kGeometryHz;
  const scraping::PatchExtent extent = patch_extent(rake);
  double total_ms = 0.0;
  GeometryTiming t;
  std::size_t cells = 0;
  for (int k = 0; k < updates; ++k) {
    const auto a = blade_at(0.3 + k * step_m);
    const auto b = blade_at(0.3 + (k + 1) * step_m);
    const double t0 = thread_cpu_ms();
    editor.begin_change("scrape");
    t.moved += scraping::remove_material(editor, rake, a, b, params).moved;
    editor.commit_change();
    const scraping::HeightPatch patch =
        baseline ? scraping::build_height_patch_brute_force(mesh, b, extent)
                 : scraping::build_height_patch(editor, b, extent, 4.0 * spacing);
    total_ms += thread_cpu_ms() - t0;
    cells += patch.top_m.size();
  }
  t.ms_per_update = total_ms / updates;
  if (cells == 0) {
    spdlog::warn("bench scraping: no height patch was built");
  }
  return t;
}

// A grid roughened by a deterministic pattern of +-0.1 spacing (no random state: the same mesh
// in every run).
modeling::TriMesh rough(const modeling::TriMesh& grid, double spacing) {
  modeling::TriMesh mesh = grid;
  for (auto v : mesh.vertices()) {
    auto p = mesh.point(v);
    p[1] = 0.1 * spacing * std::sin(7919.0 * p[0] + 104729.0 * p[2]);
    mesh.set_point(v, p);
  }
  return mesh;
}

double time_sanding(modeling::TriMesh& mesh, double spacing, int updates, bool baseline,
                    std::size_t& moved) {
  modeling::flow::MeshEditor editor(mesh);
  scraping::SandingParams params;
  params.max_edge_m = 2.0 * spacing;
  params.min_edge_m = 0.5 * spacing;
  params.whole_mesh = baseline;
  const scraping::SandingPad pad{0.02};
  const double step_m = kSpeedMPerS / kGeometryHz;
  const auto pad_at = [](double x) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() << 1, 0, 0, 0, 0, 1, 0, -1, 0;  // normal +y, x along the stroke
    T.translation() = V3(x, 0.0, 0.5);
    return T;
  };
  double total_ms = 0.0;
  std::size_t points = 0;
  for (int k = 0; k < updates; ++k) {
    const auto a = pad_at(0.3 + k * step_m);
    const auto b = pad_at(0.3 + (k + 1) * step_m);
    const double t0 = thread_cpu_ms();
    editor.begin_change("sand");
    moved += scraping::sand(editor, pad, a, b, 10.0, params).moved;
    editor.commit_change();
    points += scraping::build_sanding_snapshot(editor, pad, b, step_m).points_m.size();
    total_ms += thread_cpu_ms() - t0;
  }
  if (points == 0) {
    spdlog::warn("bench scraping: the sanding snapshot was empty");
  }
  return total_ms / updates;
}

double time_sanding_force(const modeling::TriMesh& mesh, int ticks, bool baseline,
                          double& mean_force_n) {
  modeling::TriMesh copy = mesh;
  modeling::flow::MeshEditor editor(copy);
  const scraping::SandingPad pad{0.02};
  const scraping::SandingForceParams params;
  const double step_m = kSpeedMPerS / kGeometryHz;
  const auto pad_at = [](double x) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() << 1, 0, 0, 0, 0, 1, 0, -1, 0;
    T.translation() = V3(x, -0.0001, 0.5);  // pressed 0.1 mm into the mean surface
    return T;
  };
  const scraping::SandingSnapshot published =
      scraping::build_sanding_snapshot(editor, pad, pad_at(0.5), step_m);
  const V3 v(kSpeedMPerS, 0.0, 0.0);
  const int ticks_per_update = static_cast<int>(kHapticHz / kGeometryHz);
  double sum_n = 0.0;
  const double t0 = thread_cpu_ms();
  for (int k = 0; k < ticks; ++k) {
    const auto T = pad_at(0.5 + (k % ticks_per_update) * kSpeedMPerS / kHapticHz);
    if (baseline) {
      scraping::SandingSnapshot fresh;
      for (auto vh : mesh.vertices()) {
        const V3 p = modeling::to_eigen(mesh.point(vh));
        if ((p - T.translation()).norm() > pad.radius_m)
          continue;
        double area = 0.0;
        for (auto f : mesh.vf_range(vh))
          area += modeling::flow::face_area(mesh, f) / 3.0;
        fresh.points_m.push_back(p);
        fresh.normals.push_back(modeling::flow::vertex_normal(mesh, vh));
        fresh.areas_m2.push_back(area);
      }
      sum_n += scraping::sanding_force(fresh, pad, params, T, v).total_n.norm();
    } else {
      sum_n += scraping::sanding_force(published, pad, params, T, v).total_n.norm();
    }
  }
  mean_force_n = sum_n / ticks;
  return 1e3 * (thread_cpu_ms() - t0) / ticks;
}

struct ForceTiming {
  double us_per_tick = 0.0;
  double mean_force_n = 0.0;
};

ForceTiming time_force(const modeling::TriMesh& mesh, const scraping::Rake& rake, double spacing,
                       int ticks, bool baseline) {
  // The editor is only the spatial index here: the haptic side never touches the mesh.
  modeling::TriMesh copy = mesh;
  modeling::flow::MeshEditor editor(copy);
  scraping::ForceParams params;
  params.material = *scraping::find_clay("medium_oil_clay");
  const V3 v(0.0, 0.0, kSpeedMPerS);
  const double z0 = 0.5;
  const scraping::HeightPatch published =
      scraping::build_height_patch(editor, blade_at(z0), patch_extent(rake), 4.0 * spacing);
  // Baseline strip: the blade's own footprint, rebuilt from every face at each tick.
  scraping::PatchExtent strip;
  strip.x_min_m = -0.5 * rake.width_m() - 0.001;
  strip.x_max_m = 0.5 * rake.width_m() + 0.001;
  strip.z_min_m = -0.002;
  strip.z_max_m = 0.002;
  strip.y_min_m = -0.05;
  strip.y_max_m = rake.height_m;
  strip.cell_m = 0.0005;
  const int ticks_per_update = static_cast<int>(kHapticHz / kGeometryHz);
  double sum_n = 0.0;
  const double t0 = thread_cpu_ms();
  for (int k = 0; k < ticks; ++k) {
    // The blade moves on between geometry updates; the published patch stays the same.
    const auto T = blade_at(z0 + (k % ticks_per_update) * kSpeedMPerS / kHapticHz);
    if (baseline) {
      const scraping::HeightPatch fresh = scraping::build_height_patch_brute_force(mesh, T, strip);
      sum_n += scraping::rake_force(fresh, rake, params, T, v).total_n.norm();
    } else {
      sum_n += scraping::rake_force(published, rake, params, T, v).total_n.norm();
    }
  }
  const double ms = thread_cpu_ms() - t0;
  ForceTiming t;
  t.us_per_tick = 1e3 * ms / ticks;
  t.mean_force_n = sum_n / ticks;
  return t;
}

}  // namespace

std::vector<Figure> bench_scraping(const BenchOptions& options) {
  std::vector<Figure> out;
  scraping::Rake rake;
  rake.profile = scraping::RakeProfile::straight(0.04);
  rake.height_m = 0.03;
  struct Size {
    const char* name;
    int n;
  };
  const int ticks = std::max(20000, static_cast<int>(100000.0 * options.duration_s));
  const int updates = std::max(30, static_cast<int>(60.0 * options.duration_s));
  for (const Size size : {Size{"100k", 224}, Size{"1m", 707}}) {
    const double spacing = 1.0 / size.n;
    const modeling::TriMesh grid = modeling::make_grid(0, 1, 0, 1, size.n, size.n);
    const ForceTiming fast = time_force(grid, rake, spacing, ticks, false);
    const ForceTiming slow = time_force(grid, rake, spacing, 5, true);
    modeling::TriMesh local = grid;
    const GeometryTiming geo = time_geometry(local, rake, spacing, updates, false);
    modeling::TriMesh whole = grid;
    const GeometryTiming geo_slow = time_geometry(whole, rake, spacing, 3, true);
    spdlog::info(
        "bench scraping {}: {} triangles; force {:.2f} us/tick ({:.1f} N) vs {:.0f} us "
        "brute force ({:.1f} N); geometry {:.2f} ms/update ({} vertices cut) vs {:.1f} "
        "ms whole mesh",
        size.name, grid.n_faces(), fast.us_per_tick, fast.mean_force_n, slow.us_per_tick,
        slow.mean_force_n, geo.ms_per_update, geo.moved, geo_slow.ms_per_update);
    const bool big = std::string(size.name) == "1m";
    out.push_back(lower_is_better(std::string("scraping.force_") + size.name + ".us",
                                  fast.us_per_tick, "us", slow.us_per_tick,
                                  big ? std::optional<double>(1e6 / kHapticHz) : std::nullopt));
    out.push_back(lower_is_better(std::string("scraping.geometry_") + size.name + ".ms",
                                  geo.ms_per_update, "ms", geo_slow.ms_per_update,
                                  big ? std::optional<double>(1e3 / kGeometryHz) : std::nullopt));
    if (big) {
      std::size_t moved = 0, moved_slow = 0;
      modeling::TriMesh sanded = rough(grid, spacing);
      const double sand_ms = time_sanding(sanded, spacing, updates, false, moved);
      modeling::TriMesh sanded_slow = rough(grid, spacing);
      const double sand_slow_ms = time_sanding(sanded_slow, spacing, 3, true, moved_slow);
      spdlog::info(
          "bench scraping {}: sanding {:.2f} ms/update ({} displacements) vs {:.1f} ms "
          "examining every vertex",
          size.name, sand_ms, moved, sand_slow_ms);
      out.push_back(lower_is_better(std::string("scraping.sanding_") + size.name + ".ms", sand_ms,
                                    "ms", sand_slow_ms, 1e3 / kGeometryHz));
      const modeling::TriMesh roughened = rough(grid, spacing);
      double force_n = 0.0, force_slow_n = 0.0;
      const double pad_us = time_sanding_force(roughened, ticks, false, force_n);
      const double pad_slow_us = time_sanding_force(roughened, 5, true, force_slow_n);
      spdlog::info(
          "bench scraping {}: pad force {:.2f} us/tick ({:.2f} N) vs {:.0f} us gathering "
          "from every vertex ({:.2f} N)",
          size.name, pad_us, force_n, pad_slow_us, force_slow_n);
      out.push_back(lower_is_better(std::string("scraping.sanding_force_") + size.name + ".us",
                                    pad_us, "us", pad_slow_us, 1e6 / kHapticHz));
    }
  }
  return out;
}

}  // namespace sb::app
