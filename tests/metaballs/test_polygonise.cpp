// Marching-cubes polygonisation of metaball fields: shape, topology, fast vs brute force,
// incremental updates and determinism.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <thread>
#include <unordered_map>

#include "modeling/mesh/mesh_info.h"
#include "modeling/metaballs/expansion.h"
#include "modeling/metaballs/field.h"
#include "modeling/metaballs/polygonise.h"

namespace mb = sb::modeling::metaballs;
using sb::modeling::compute_mesh_info;
using sb::modeling::MeshInfo;

namespace {

MeshInfo info_of(const mb::IsoSurface& s) { return compute_mesh_info(mb::to_trimesh(s)); }

void expect_clean(const MeshInfo& info) {
  EXPECT_TRUE(info.closed);
  EXPECT_TRUE(info.manifold);
  EXPECT_EQ(info.nonmanifold_vertices, 0u);
  EXPECT_EQ(info.isolated_vertices, 0u);
  EXPECT_EQ(info.boundary_loops, 0u);
  EXPECT_TRUE(info.outward_oriented);
  EXPECT_TRUE(info.genus.has_value());
}

// The fast surface is clean and has the brute force's components, genus and volume (within 0.1%).
void expect_same_surface(const mb::IsoSurface& fast, const mb::IsoSurface& brute) {
  const auto fi = info_of(fast);
  const auto bi = info_of(brute);
  expect_clean(fi);
  EXPECT_EQ(fi.components, bi.components);
  EXPECT_EQ(fi.genus, bi.genus);
  ASSERT_TRUE(fi.volume && bi.volume);
  EXPECT_NEAR(*fi.volume, *bi.volume, 1e-3 * *bi.volume);
}

mb::FieldModel random_model(unsigned seed, int balls, int lines, double extent) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> pos(-extent, extent);
  std::uniform_real_distribution<double> infl(1.5, 4.0);
  mb::FieldModel m;
  m.iso_level = 1.0;
  for (int i = 0; i < balls; ++i) {
    m.balls.push_back({Eigen::Vector3d(pos(rng), pos(rng), pos(rng)), infl(rng)});
  }
  for (int i = 0; i < lines; ++i) {
    const Eigen::Vector3d a(pos(rng), pos(rng), pos(rng));
    const Eigen::Vector3d d(pos(rng), pos(rng), pos(rng));
    m.lines.push_back({a, a + 0.3 * d, infl(rng)});
  }
  return m;
}

// Options for updates that must equal fresh runs exactly (no drift allowed), on the bounds
// [lo, hi]^3.
mb::PolygoniseOptions exact_update_options(int resolution, double lo, double hi) {
  mb::PolygoniseOptions o;
  o.resolution = resolution;
  o.incremental_fraction = 0.0;
  o.bounds = Eigen::AlignedBox3d(Eigen::Vector3d::Constant(lo), Eigen::Vector3d::Constant(hi));
  return o;
}

}  // namespace

TEST(MetaballField, GradientMatchesFiniteDifferences) {
  auto m = random_model(3, 5, 3, 2.0);
  for (const auto kernel : {mb::Kernel::kInverseSquare, mb::Kernel::kBounded}) {
    m.kernel = kernel;
    m.support_radius = 3.0;
    const Eigen::Vector3d p(0.3, -0.2, 0.7);
    const Eigen::Vector3d g = mb::field_gradient(m, p);
    for (int a = 0; a < 3; ++a) {
      Eigen::Vector3d e = Eigen::Vector3d::Zero();
      e[a] = 1e-6;
      const double fd = (mb::field_value(m, p + e) - mb::field_value(m, p - e)) / 2e-6;
      EXPECT_NEAR(g[a], fd, 1e-5 * (1.0 + std::abs(fd)));
    }
  }
}

TEST(MetaballField, LoneIsoRadiusIsWhereTheFieldEqualsK) {
  mb::FieldModel m;
  m.iso_level = 0.8;
  m.balls.push_back({Eigen::Vector3d(1, 2, 3), 3.0});
  for (const auto kernel : {mb::Kernel::kInverseSquare, mb::Kernel::kBounded}) {
    m.kernel = kernel;
    m.support_radius = 4.0;
    const double r = mb::lone_iso_radius(kernel, 3.0, 0.8, 4.0);
    EXPECT_NEAR(mb::field_value(m, Eigen::Vector3d(1 + r, 2, 3)), 0.8, 1e-12);
  }
  EXPECT_DOUBLE_EQ(mb::lone_iso_radius(mb::Kernel::kInverseSquare, 5.0, 1.0, 1.0), 2.0);
}

TEST(MetaballField, RejectsBadModels) {
  mb::FieldModel m;
  m.balls.push_back({Eigen::Vector3d::Zero(), -1.0});
  EXPECT_THROW(mb::validate(m), std::invalid_argument);
  m.balls[0].influence = 1.0;
  m.iso_level = 0.0;
  EXPECT_THROW(mb::validate(m), std::invalid_argument);
  m.iso_level = 1.0;
  m.balls[0].centre.x() = std::nan("");
  EXPECT_THROW(mb::validate(m), std::invalid_argument);
  m.balls[0].centre.x() = 0.0;
  m.iso_level = 1e-40;  // an influence 1e40 times the iso level
  try {
    mb::validate(m);
    ADD_FAILURE() << "accepted influence / iso_level = 1e40";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("metaball 0 influence = 1, expected at most 1e30"),
              std::string::npos)
        << e.what();
  }
}

TEST(MetaballPolygonise, SingleMetaballIsTheSphereOfRadiusSqrtTOverKMinusOne) {
  mb::FieldModel m;
  m.iso_level = 1.0;
  m.balls.push_back({Eigen::Vector3d(0.5, -1.0, 2.0), 5.0});  // radius sqrt(5 - 1) = 2
  const double r = 2.0;
  mb::PolygoniseOptions o;
  o.resolution = 64;
  for (const bool brute : {false, true}) {
    mb::PolygoniseStats st;
    const auto s = brute ? mb::polygonise_brute_force(m, o, &st) : mb::polygonise(m, o, &st);
    const auto info = info_of(s);
    expect_clean(info);
    EXPECT_EQ(info.components, 1u);
    EXPECT_EQ(info.genus.value_or(-1), 0);
    ASSERT_TRUE(info.volume.has_value());
    const double exact = 4.0 / 3.0 * std::numbers::pi * r * r * r;
    EXPECT_NEAR(*info.volume, exact, 0.01 * exact) << (brute ? "brute" : "fast");
    double worst = 0.0;
    for (std::size_t v = 0; v < s.positions.size(); ++v) {
      const Eigen::Vector3d d = s.positions[v] - m.balls[0].centre;
      worst = std::max(worst, std::abs(d.norm() - r));
      EXPECT_GT(s.normals[v].dot(d.normalized()), 0.99);  // outward, from the gradient
    }
    EXPECT_LT(worst, 0.1 * st.grid.cell_size);
    EXPECT_EQ(st.clipped_points, 0u);
  }
}

TEST(MetaballPolygonise, TwoMetaballsJoinWhenTheMidpointFieldExceedsK) {
  // T = 2, K = 1: each alone is a unit sphere; the midpoint field 2T / (1 + (s/2)^2) equals K at
  // s = 2 sqrt(3) = 3.46. 3.0 and 4.0 are many cells (~0.08) from it.
  for (const double s : {3.0, 4.0}) {
    mb::FieldModel m;
    m.iso_level = 1.0;
    m.balls.push_back({Eigen::Vector3d(-s / 2, 0, 0), 2.0});
    m.balls.push_back({Eigen::Vector3d(s / 2, 0, 0), 2.0});
    const double mid = mb::field_value(m, Eigen::Vector3d::Zero());
    mb::PolygoniseOptions o;
    o.resolution = 96;
    for (const bool brute : {false, true}) {
      const auto surf = brute ? mb::polygonise_brute_force(m, o) : mb::polygonise(m, o);
      const auto info = info_of(surf);
      expect_clean(info);
      EXPECT_EQ(info.genus.value_or(-1), 0);
      EXPECT_EQ(info.components, mid > 1.0 ? 1u : 2u) << "separation " << s << " mid " << mid;
    }
  }
}

TEST(MetaballPolygonise, RandomScenesAreWatertightManifoldAndOutward) {
  for (unsigned seed = 1; seed <= 6; ++seed) {
    auto m = random_model(seed, 20, 6, 3.0);
    m.iso_level = 1.0 + 0.2 * seed;
    if (seed % 2 == 0) {
      m.kernel = mb::Kernel::kBounded;
      m.support_radius = 2.5;
    }
    mb::PolygoniseOptions o;
    o.resolution = 40 + 4 * static_cast<int>(seed);
    const auto s = mb::polygonise(m, o);
    ASSERT_FALSE(s.triangles.empty());
    expect_clean(info_of(s));
  }
}

TEST(MetaballPolygonise, BoundsThatCutTheSurfaceStillGiveAClosedMesh) {
  mb::FieldModel m;
  m.balls.push_back({Eigen::Vector3d::Zero(), 5.0});
  mb::PolygoniseOptions o;
  o.resolution = 32;
  o.bounds = Eigen::AlignedBox3d(Eigen::Vector3d(-3, -3, -3), Eigen::Vector3d(3, 3, 1));
  mb::PolygoniseStats st;
  const auto s = mb::polygonise(m, o, &st);
  expect_clean(info_of(s));
  EXPECT_GT(st.clipped_points, 0u);
}

TEST(MetaballPolygonise, NeighbourBlocksHoldOnlySignsUntilAnEdgeIntoThemCrosses) {
  // Bounds cutting the sphere on the + sides, 32 cells a side: the last block along each axis
  // holds only the border layer (outside), and the surface's edges into it cross, so those
  // sign-only blocks are evaluated; the other neighbours of active blocks never are.
  for (const auto kernel : {mb::Kernel::kInverseSquare, mb::Kernel::kBounded}) {
    mb::FieldModel m;
    m.kernel = kernel;
    m.support_radius = 4.0;
    m.balls.push_back({Eigen::Vector3d::Zero(), 5.0});
    m.balls.push_back({Eigen::Vector3d(-1.2, 0.4, 0.3), 2.0});
    for (int i = 0; i < 6; ++i) {  // faint ones, so that moving one is an incremental update
      m.balls.push_back({Eigen::Vector3d(-3.0 + 0.4 * i, -3.0, -2.5 + 0.3 * i), 0.2});
    }
    mb::PolygoniseOptions o;
    o.resolution = 32;
    o.bounds = Eigen::AlignedBox3d(Eigen::Vector3d::Constant(-3.5), Eigen::Vector3d::Constant(1.5));
    mb::PolygoniseStats st;
    mb::PolygoniseStats brute_stats;
    mb::IsoSurface s;
    // On a fresh thread, so that no value buffer another call left holds these values already.
    std::thread([&] { s = mb::polygonise(m, o, &st); }).join();
    const auto brute = mb::polygonise_brute_force(m, o, &brute_stats);
    EXPECT_GT(st.blocks_sign_only, 0u);
    EXPECT_GT(st.blocks_evaluated, st.blocks_active);  // some evaluated for their crossings
    EXPECT_GT(st.clipped_points, 0u);
    expect_same_surface(s, brute);
    // Vertex by vertex (the same signs give the same vertices in the same order) within the
    // stated bound of the brute force's (clipped: not the exact field's surface at the border).
    ASSERT_EQ(s.positions.size(), brute.positions.size());
    double worst = 0.0;
    for (std::size_t v = 0; v < s.positions.size(); ++v) {
      worst = std::max(worst, (s.positions[v] - brute.positions[v]).norm() / st.grid.cell_size);
    }
    EXPECT_LE(worst, 1.5 * st.max_displacement_bound_cells + 1e-4);
    // Updates that move the surface across those blocks, and back inside the bounds, equal
    // fresh runs.
    o.incremental_fraction = 0.0;
    mb::Polygoniser inc(o);
    inc.update(m);
    for (const Eigen::Vector3d& step : {Eigen::Vector3d(0.35, 0.2, -0.15),
                                        Eigen::Vector3d(-1.5, -1.0, -1.0)}) {
      m.balls[0].centre += step;
      const auto& updated = inc.update(m);
      EXPECT_FALSE(inc.stats().full_rebuild);
      const auto fresh = mb::polygonise(m, o);
      EXPECT_EQ(updated.positions, fresh.positions);
      EXPECT_EQ(updated.triangles, fresh.triangles);
    }
  }
}

TEST(MetaballPolygonise, FastMatchesBruteForceWithinItsStatedError) {
  auto m = random_model(11, 40, 8, 4.0);
  m.iso_level = 1.5;
  mb::PolygoniseOptions o;
  o.resolution = 64;
  mb::PolygoniseStats fast_stats;
  mb::PolygoniseStats brute_stats;
  const auto fast = mb::polygonise(m, o, &fast_stats);
  const auto brute = mb::polygonise_brute_force(m, o, &brute_stats);
  ASSERT_EQ(fast_stats.grid, brute_stats.grid);
  EXPECT_GT(fast_stats.field_tolerance, 0.0);
  EXPECT_LE(fast_stats.max_field_error_bound, fast_stats.field_tolerance);
  // Fewer evaluations than every point against every primitive.
  EXPECT_LT(fast_stats.kernel_evaluations, brute_stats.kernel_evaluations / 2);
  const auto dev = mb::deviation_from_exact(m, fast_stats.grid, fast, 2);
  EXPECT_LE(dev.max_distance_cells, 1.5 * fast_stats.max_displacement_bound_cells + 1e-4);
  EXPECT_LT(dev.max_distance_cells, 0.01);
  const auto brute_dev = mb::deviation_from_exact(m, brute_stats.grid, brute, 2);
  EXPECT_LT(brute_dev.max_distance_cells, 1e-4);
  expect_same_surface(fast, brute);
}

TEST(MetaballPolygonise, IncrementalUpdateEqualsAFullPolygonisation) {
  // Bounded kernel, no drift allowed: the update must equal a fresh run exactly, while
  // re-evaluating only the blocks the moved primitive reaches.
  auto m = random_model(5, 60, 10, 6.0);
  m.kernel = mb::Kernel::kBounded;
  m.support_radius = 2.0;
  const auto o = exact_update_options(64, -9.0, 9.0);
  mb::Polygoniser inc(o);
  inc.update(m);
  const std::size_t evaluated = inc.stats().blocks_evaluated;
  m.balls[7].centre += Eigen::Vector3d(0.4, -0.3, 0.2);
  m.lines[2].b += Eigen::Vector3d(-0.5, 0.1, 0.0);
  const auto& s1 = inc.update(m);
  EXPECT_FALSE(inc.stats().full_rebuild);
  EXPECT_GT(inc.stats().blocks_recomputed, 0u);
  EXPECT_LT(inc.stats().blocks_recomputed, evaluated / 2);
  const auto s2 = mb::polygonise(m, o);
  EXPECT_EQ(s1.positions, s2.positions);
  EXPECT_EQ(s1.normals, s2.normals);
  EXPECT_EQ(s1.triangles, s2.triangles);
}

TEST(MetaballPolygonise, RandomUpdatesEqualFreshRunsWritingOnlyTheSurfaceAfterTheirChange) {
  // Several primitives moved at a time, both kernels, bounds that cut the surface, no drift
  // allowed: every update equals a fresh run exactly, the vertex ids and edges included, while
  // an update writes only the vertices from the first block its change reaches (the surface's
  // arrays are in block order: the triangles of the blocks before that which use vertices after
  // it are written again too). With the paper's kernel and no drift allowed every block is
  // evaluated again, and the whole surface written.
  for (const auto kernel : {mb::Kernel::kInverseSquare, mb::Kernel::kBounded}) {
    auto m = random_model(21, 80, 4, 5.0);
    m.kernel = kernel;
    m.support_radius = 3.0;
    const auto o = exact_update_options(40, -5.5, 4.0);
    mb::Polygoniser inc(o);
    inc.update(m);
    std::mt19937 rng(7);
    std::uniform_int_distribution<int> pick(0, 79);
    std::uniform_real_distribution<double> step(-0.6, 0.6);
    std::size_t partial = 0;
    for (int u = 0; u < 12; ++u) {
      for (int q = 0; q <= u % 3; ++q) {
        m.balls[static_cast<std::size_t>(pick(rng))].centre +=
            Eigen::Vector3d(step(rng), step(rng), step(rng));
      }
      if (u % 4 == 1) {
        m.lines[1].b += Eigen::Vector3d(0.3, -0.2, 0.1);
      }
      const auto& s = inc.update(m);
      ASSERT_FALSE(inc.stats().full_rebuild);
      partial += inc.stats().vertices_written < s.positions.size() ? 1 : 0;
      const auto fresh = mb::polygonise(m, o);
      ASSERT_EQ(s.positions, fresh.positions) << "update " << u;
      ASSERT_EQ(s.normals, fresh.normals) << "update " << u;
      ASSERT_EQ(s.edge_keys, fresh.edge_keys) << "update " << u;
      ASSERT_EQ(s.triangles, fresh.triangles) << "update " << u;
    }
    if (kernel == mb::Kernel::kBounded) {
      EXPECT_GT(partial, 3u);
    }
  }
}

TEST(MetaballPolygonise, IncrementalUpdateOfThePaperFieldStaysWithinTheTolerance) {
  auto m = random_model(9, 80, 0, 8.0);
  m.iso_level = 1.2;
  mb::PolygoniseOptions o;
  o.resolution = 64;
  mb::Polygoniser inc(o);
  inc.update(m);
  for (int step = 0; step < 4; ++step) {
    m.balls[3].centre += Eigen::Vector3d(0.15, 0.1, -0.05);
    const auto& s = inc.update(m);
    const auto st = inc.stats();
    if (st.full_rebuild) {
      continue;  // the automatic bounds changed
    }
    EXPECT_LE(st.max_field_error_bound, st.field_tolerance * (1.0 + 1e-9));
    const auto dev = mb::deviation_from_exact(m, st.grid, s, 2);
    EXPECT_LE(dev.max_distance_cells, 1.5 * st.max_displacement_bound_cells + 1e-4);
    expect_clean(info_of(s));
    const auto full = mb::polygonise(m, o);
    const auto a = info_of(s);
    const auto b = info_of(full);
    EXPECT_EQ(a.components, b.components);
    EXPECT_EQ(a.genus, b.genus);
    EXPECT_NEAR(*a.volume, *b.volume, 1e-3 * *b.volume);
  }
}

TEST(MetaballPolygonise, SameInputGivesTheSameSurfaceWithOneOrTwoThreads) {
  auto m = random_model(21, 50, 10, 5.0);
  mb::PolygoniseOptions o;
  o.resolution = 56;
  o.threads = 1;
  const auto a = mb::polygonise(m, o);
  o.threads = 2;
  const auto b = mb::polygonise(m, o);
  const auto c = mb::polygonise(m, o);
  EXPECT_EQ(a.positions, b.positions);
  EXPECT_EQ(a.normals, b.normals);
  EXPECT_EQ(a.triangles, b.triangles);
  EXPECT_EQ(b.positions, c.positions);
  EXPECT_EQ(b.triangles, c.triangles);
}

TEST(MetaballPolygonise, ACallAfterOthersOnTheSameThreadGivesTheSameSurfaceAsAFreshThread) {
  // A polygoniser takes over the value buffer and the blocks (with their lists' storage) that the
  // last one on its thread left: nothing of their contents may carry over.
  const auto a_model = random_model(31, 40, 6, 5.0);
  mb::PolygoniseOptions a_opts;
  a_opts.resolution = 48;
  a_opts.bounds =
      Eigen::AlignedBox3d(Eigen::Vector3d::Constant(-8.0), Eigen::Vector3d::Constant(8.0));
  mb::IsoSurface fresh;
  std::thread([&] { fresh = mb::polygonise(a_model, a_opts); }).join();
  ASSERT_FALSE(fresh.triangles.empty());

  // Larger and smaller grids, another kernel, an incremental update and the brute force first.
  mb::PolygoniseOptions big;
  big.resolution = 96;
  (void)mb::polygonise(random_model(32, 120, 0, 9.0), big);
  auto bounded = random_model(33, 30, 4, 4.0);
  bounded.kernel = mb::Kernel::kBounded;
  bounded.support_radius = 2.5;
  bounded.iso_level = 0.3;
  mb::PolygoniseOptions small;
  small.resolution = 20;
  (void)mb::polygonise(bounded, small);
  {
    mb::Polygoniser p(a_opts);
    auto moved = a_model;
    p.update(moved);
    moved.balls[3].centre.x() += 0.4;
    p.update(moved);
  }
  (void)mb::polygonise_brute_force(a_model, small);
  // Last, another model on the same grid: the same number of blocks, all of them reused.
  (void)mb::polygonise(random_model(34, 60, 8, 6.0), a_opts);

  const auto again = mb::polygonise(a_model, a_opts);
  EXPECT_EQ(again.positions, fresh.positions);
  EXPECT_EQ(again.normals, fresh.normals);
  EXPECT_EQ(again.triangles, fresh.triangles);
  EXPECT_EQ(again.edge_keys, fresh.edge_keys);
}

TEST(MetaballPolygonise, APolygoniserThatOutlivesItsThreadsSpareEndsCleanly) {
  // A static polygoniser is destroyed at exit, after the thread's spare storage: it must not hand
  // its storage to the spare then (a crash or a double free at the end of this test program).
  const auto m = random_model(35, 20, 2, 4.0);
  mb::PolygoniseOptions o;
  o.resolution = 32;
  (void)mb::polygonise(m, o);  // leaves the spare holding blocks and a value buffer
  static mb::Polygoniser kept_until_exit(o);
  EXPECT_FALSE(kept_until_exit.update(m).triangles.empty());
  (void)mb::polygonise(m, o);  // the spare again holds storage when the program ends
}

TEST(MetaballPolygonise, FastMatchesBruteForceOnRandomModelsOfBothKernels) {
  // Metaballs and metalines, the paper's kernel and the bounded one: every fast vertex is within
  // its reported bound of the brute-force surface, and that is under max_error_cells.
  for (unsigned seed = 31; seed <= 34; ++seed) {
    auto m = random_model(seed, 30, 8, 4.0);
    m.iso_level = 1.2 + 0.1 * static_cast<double>(seed % 3);
    if (seed % 2 == 0) {
      m.kernel = mb::Kernel::kBounded;
      m.support_radius = 2.5;
    }
    mb::PolygoniseOptions o;
    o.resolution = 48;
    mb::PolygoniseStats st;
    const auto fast = mb::polygonise(m, o, &st);
    ASSERT_FALSE(fast.triangles.empty());
    EXPECT_LE(st.max_displacement_bound_cells, o.max_error_cells);
    const auto dev = mb::deviation_from_exact(m, st.grid, fast, 2);
    EXPECT_LE(dev.max_distance_cells, 1.5 * st.max_displacement_bound_cells + 1e-4) << seed;
    EXPECT_LT(dev.max_distance_cells, o.max_error_cells) << seed;
    const auto brute = mb::polygonise_brute_force(m, o);
    const auto fi = info_of(fast);
    const auto bi = info_of(brute);
    expect_clean(fi);
    EXPECT_EQ(fi.components, bi.components) << seed;
    EXPECT_EQ(fi.genus, bi.genus) << seed;
  }
}

TEST(MetaballPolygonise, VerticesWhoseBoundIsTooLargeArePlacedFromExactValues) {
  // A field tolerance twice the default: vertices on edges whose two values differ little (edges
  // nearly tangent to the surface, necks where the gradient is small) could move by more than
  // max_error_cells / 2 and are placed again from exact values; the rest stay within it.
  auto m = random_model(41, 100, 0, 9.0);
  m.iso_level = 1.6;
  mb::PolygoniseOptions o;
  o.resolution = 64;
  o.field_tolerance = 2.0 * mb::default_field_tolerance(m, mb::make_grid(m, o).cell_size,
                                                        o.max_error_cells);
  mb::PolygoniseStats st;
  const auto fast = mb::polygonise(m, o, &st);
  ASSERT_FALSE(fast.triangles.empty());
  EXPECT_GT(st.refined_vertices, 0u);
  EXPECT_LT(st.refined_vertices, fast.positions.size() / 2);
  EXPECT_LE(st.max_displacement_bound_cells, o.max_error_cells);
  const auto dev = mb::deviation_from_exact(m, st.grid, fast, 2);
  EXPECT_LE(dev.max_distance_cells, st.max_displacement_bound_cells + 1e-9);
  expect_clean(info_of(fast));
}

TEST(MetaballPolygonise, MetalinesAndTheBoundedKernelDoNotDependOnTheThreadCount) {
  auto m = random_model(23, 40, 12, 5.0);
  m.kernel = mb::Kernel::kBounded;
  m.support_radius = 2.2;
  mb::PolygoniseOptions o;
  o.resolution = 52;
  o.threads = 1;
  const auto a = mb::polygonise(m, o);
  o.threads = 2;
  const auto b = mb::polygonise(m, o);
  o.threads = 3;
  const auto c = mb::polygonise(m, o);
  ASSERT_FALSE(a.triangles.empty());
  EXPECT_EQ(a.positions, b.positions);
  EXPECT_EQ(a.normals, b.normals);
  EXPECT_EQ(a.triangles, b.triangles);
  EXPECT_EQ(a.positions, c.positions);
  EXPECT_EQ(a.triangles, c.triangles);
}

TEST(MetaballPolygonise, MovingOnePrimitiveAddsItsExactChangeToTheBlocksItReaches) {
  // The paper's kernel reaches every block; the blocks where the moved metaball is near get its
  // exact change added (two kernel evaluations per point), instead of all primitives again.
  auto m = random_model(13, 200, 0, 12.0);
  m.iso_level = 1.3;
  mb::PolygoniseOptions o;
  o.resolution = 64;
  mb::Polygoniser inc(o);
  inc.update(m);
  const std::uint64_t full_evaluations = inc.stats().kernel_evaluations;
  int updates = 0;
  for (int step = 0; step < 10; ++step) {
    const double sign = step % 2 == 0 ? 1.0 : -1.0;
    m.balls[17].centre += sign * Eigen::Vector3d(0.2, -0.1, 0.15);
    const auto& s = inc.update(m);
    const auto st = inc.stats();
    if (st.full_rebuild) {
      continue;  // the automatic bounds changed
    }
    ++updates;
    EXPECT_GT(st.blocks_delta_updated, 0u);
    EXPECT_LT(st.kernel_evaluations, full_evaluations / 5);
    const auto dev = mb::deviation_from_exact(m, st.grid, s, 2);
    EXPECT_LT(dev.max_distance_cells, o.max_error_cells);
    EXPECT_LE(dev.max_distance_cells, 1.5 * st.max_displacement_bound_cells + 1e-4);
  }
  EXPECT_GT(updates, 5);
  const auto a = info_of(inc.surface());
  const auto b = info_of(mb::polygonise(m, o));
  expect_clean(a);
  EXPECT_EQ(a.components, b.components);
  EXPECT_EQ(a.genus, b.genus);
  EXPECT_NEAR(*a.volume, *b.volume, 1e-3 * *b.volume);
}

TEST(MetaballPolygonise, ThousandPrimitivesOnASmallGridMatchBruteForce) {
  // The benchmark's regime (many infinite tails adding up to a background, the iso level just
  // above it) on a grid small enough for the brute force: the fast surface is within its stated
  // bound of the brute-force one, under max_error_cells, with the same topology and volume, and it
  // does not depend on the thread count.
  std::mt19937 rng(77);
  std::uniform_real_distribution<double> pos(0.0, 60.0);
  std::uniform_real_distribution<double> infl(1.5, 3.0);
  mb::FieldModel m;
  for (int i = 0; i < 1000; ++i) {
    m.balls.push_back({Eigen::Vector3d(pos(rng), pos(rng), pos(rng)), infl(rng)});
  }
  m.iso_level = 1.0 + mb::field_value(m, Eigen::Vector3d(30.0, 30.0, 30.0));
  mb::PolygoniseOptions o;
  o.resolution = 40;
  o.threads = 2;
  mb::PolygoniseStats st;
  const auto fast = mb::polygonise(m, o, &st);
  ASSERT_FALSE(fast.triangles.empty());
  EXPECT_LE(st.max_field_error_bound, st.field_tolerance);
  EXPECT_LE(st.max_displacement_bound_cells, o.max_error_cells);
  const auto dev = mb::deviation_from_exact(m, st.grid, fast, 2);
  EXPECT_LE(dev.max_distance_cells, 1.5 * st.max_displacement_bound_cells + 1e-4);
  EXPECT_LT(dev.max_distance_cells, o.max_error_cells);
  const auto brute = mb::polygonise_brute_force(m, o);
  expect_same_surface(fast, brute);
  o.threads = 1;
  const auto one = mb::polygonise(m, o);
  EXPECT_EQ(one.positions, fast.positions);
  EXPECT_EQ(one.triangles, fast.triangles);
}

TEST(MetaballPolygonise, MetaballsFarFromTheGridStillGiveTheBruteForceSurface) {
  // Metaballs 20000 units away whose influence adds a background of about 2 make every
  // superblock's coordinates too large for the intervals' single-precision sums (their widening
  // grows with the coordinates): those are then summed in double, and the surface is still the
  // brute force's. (Such a metaball's lone surface has a tiny gradient, so the default tolerance
  // falls below the float sums' rounding; the vertices' own bounds keep them within the target.)
  auto m = random_model(23, 40, 0, 4.0);
  mb::FieldModel far;
  for (int i = 0; i < 8; ++i) {
    far.balls.push_back({Eigen::Vector3d(2e4 * (i % 2 == 0 ? 1 : -1), 1e3 * i, -5e3), 1e8});
  }
  m.iso_level = 1.5 + mb::field_value(far, Eigen::Vector3d::Zero());
  m.balls.insert(m.balls.end(), far.balls.begin(), far.balls.end());
  mb::PolygoniseOptions o;
  o.resolution = 48;
  o.bounds = Eigen::AlignedBox3d(Eigen::Vector3d::Constant(-10.0), Eigen::Vector3d::Constant(10.0));
  mb::PolygoniseStats st;
  const auto fast = mb::polygonise(m, o, &st);
  ASSERT_FALSE(fast.triangles.empty());
  EXPECT_EQ(st.clipped_points, 0u);
  EXPECT_LE(st.max_displacement_bound_cells, o.max_error_cells);
  const auto dev = mb::deviation_from_exact(m, st.grid, fast, 2);
  EXPECT_LT(dev.max_distance_cells, o.max_error_cells);
  expect_same_surface(fast, mb::polygonise_brute_force(m, o));
}

TEST(MetaballPolygonise, InfluencesAndIsoLevelScaledTogetherGiveTheSameSurface) {
  // The field is linear in the influences: scaling them and K together changes nothing, even
  // where the values would overflow (1e39) or vanish (1e-45) in single precision; a ratio of
  // influence to K beyond 1e30 is refused. (Before the polygoniser divided the model by the power
  // of two nearest below K, 1e39 aborted and 1e-45 lost the surface.) Scaled by a power of two,
  // the surface is the same to the bit.
  auto m = random_model(5, 30, 4, 3.0);
  m.iso_level = 1.5;
  mb::PolygoniseOptions o;
  o.resolution = 40;
  mb::PolygoniseStats ref_stats;
  const auto ref = mb::polygonise(m, o, &ref_stats);
  ASSERT_FALSE(ref.triangles.empty());
  for (const double f : {1e39, 1e-45, 1e200}) {
    auto scaled = m;
    scaled.iso_level *= f;
    for (auto& b : scaled.balls) {
      b.influence *= f;
    }
    for (auto& l : scaled.lines) {
      l.influence *= f;
    }
    mb::PolygoniseStats st;
    const auto s = mb::polygonise(scaled, o, &st);
    EXPECT_EQ(s.triangles, ref.triangles) << f;
    ASSERT_EQ(s.positions.size(), ref.positions.size()) << f;
    for (std::size_t v = 0; v < s.positions.size(); ++v) {
      // (The scaled influences round differently, and so do the float sums.)
      EXPECT_LT((s.positions[v] - ref.positions[v]).norm(), 1e-4 * ref_stats.grid.cell_size) << f;
    }
    // The reported bounds are in the model's own units.
    EXPECT_NEAR(st.field_tolerance / f, ref_stats.field_tolerance,
                1e-9 * ref_stats.field_tolerance);
    expect_same_surface(s, mb::polygonise_brute_force(scaled, o));
  }
  {
    auto scaled = m;
    scaled.iso_level *= 0x1p100;
    for (auto& b : scaled.balls) {
      b.influence *= 0x1p100;
    }
    for (auto& l : scaled.lines) {
      l.influence *= 0x1p100;
    }
    const auto s = mb::polygonise(scaled, o);
    EXPECT_EQ(s.positions, ref.positions);
    EXPECT_EQ(s.normals, ref.normals);
    EXPECT_EQ(s.triangles, ref.triangles);
  }
  auto extreme = m;
  extreme.balls[0].influence = 1e31 * m.iso_level;
  EXPECT_THROW(mb::polygonise(extreme, o), std::invalid_argument);
}

TEST(MetaballPolygonise, AMetaballMovedBackAndForthDoesNotAccumulateDrift) {
  // Each block that keeps its values bounds its change from the state the moved metaball had when
  // they were computed, so moving one metaball away and back does not add up: the thirtieth
  // update brings as few blocks up to date as the first ones, and stays within the tolerance.
  auto m = random_model(13, 200, 0, 12.0);
  m.iso_level = 1.3;
  // The metaball nearest the centre: the automatic bounds do not depend on it.
  std::size_t moved = 0;
  for (std::size_t i = 1; i < m.balls.size(); ++i) {
    if (m.balls[i].centre.norm() < m.balls[moved].centre.norm()) {
      moved = i;
    }
  }
  mb::PolygoniseOptions o;
  o.resolution = 64;
  mb::Polygoniser inc(o);
  inc.update(m);
  std::size_t early = 0;
  for (int step = 0; step < 30; ++step) {
    const double sign = step % 2 == 0 ? 1.0 : -1.0;
    m.balls[moved].centre += sign * Eigen::Vector3d(0.2, -0.1, 0.15);
    const auto& s = inc.update(m);
    const auto st = inc.stats();
    ASSERT_FALSE(st.full_rebuild);  // the automatic bounds do not depend on this metaball
    EXPECT_LE(st.max_field_error_bound, st.field_tolerance * (1.0 + 1e-9));
    if (step < 4) {
      early = std::max(early, st.blocks_recomputed);
    } else {
      EXPECT_LE(st.blocks_recomputed, early) << step;
    }
    if (step == 29) {
      const auto dev = mb::deviation_from_exact(m, st.grid, s, 2);
      EXPECT_LT(dev.max_distance_cells, o.max_error_cells);
      EXPECT_LE(dev.max_distance_cells, 1.5 * st.max_displacement_bound_cells + 1e-4);
    }
  }
  const auto a = info_of(inc.surface());
  const auto b = info_of(mb::polygonise(m, o));
  expect_clean(a);
  EXPECT_EQ(a.components, b.components);
  EXPECT_EQ(a.genus, b.genus);
  EXPECT_NEAR(*a.volume, *b.volume, 1e-3 * *b.volume);
}

namespace {

// The benchmark's regime on a grid small enough for the brute force: `balls` metaballs in a cube of
// side 60, `lines` metalines, the iso level 1 above the field at the centre.
mb::FieldModel dense_model(unsigned seed, int balls, int lines) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> pos(0.0, 60.0);
  std::uniform_real_distribution<double> off(-3.0, 3.0);
  std::uniform_real_distribution<double> infl(1.5, 3.0);
  mb::FieldModel m;
  for (int i = 0; i < balls; ++i) {
    m.balls.push_back({Eigen::Vector3d(pos(rng), pos(rng), pos(rng)), infl(rng)});
  }
  for (int i = 0; i < lines; ++i) {
    const Eigen::Vector3d a(pos(rng), pos(rng), pos(rng));
    m.lines.push_back({a, a + Eigen::Vector3d(off(rng), off(rng), off(rng)), infl(rng)});
  }
  m.iso_level = 1.0 + mb::field_value(m, Eigen::Vector3d(30.0, 30.0, 30.0));
  return m;
}

// Fast (two passes, or one with loose_factor 1) against brute force: same topology and volume,
// every vertex within its stated bound of the brute-force surface and that under max_error_cells.
void expect_matches_brute_force(const mb::FieldModel& m, const mb::PolygoniseOptions& o,
                                const mb::IsoSurface& fast, const mb::PolygoniseStats& st,
                                const mb::IsoSurface& brute) {
  ASSERT_FALSE(fast.triangles.empty());
  EXPECT_LE(st.max_field_error_bound, st.field_tolerance);
  EXPECT_LE(st.max_displacement_bound_cells, o.max_error_cells);
  const auto dev = mb::deviation_from_exact(m, st.grid, fast, 2);
  EXPECT_LE(dev.max_distance_cells, 1.5 * st.max_displacement_bound_cells + 1e-4);
  EXPECT_LT(dev.max_distance_cells, o.max_error_cells);
  expect_same_surface(fast, brute);
}

}  // namespace

TEST(MetaballPolygonise, TwoPassesMatchBruteForceOnAThousandMetaballsAndMetalines) {
  // Loose values settle the signs of most points; the uncertain ones and every end of a crossing
  // edge get strict values. The surface matches the brute force as the one-pass path does, and the
  // loose values really are looser (their bound) while their signs are certain (a positive margin).
  for (const int lines : {0, 40}) {
    const auto m = dense_model(101 + static_cast<unsigned>(lines), 1000, lines);
    mb::PolygoniseOptions o;
    o.resolution = 40;
    const auto brute = mb::polygonise_brute_force(m, o);
    mb::PolygoniseStats st;
    const auto fast = mb::polygonise(m, o, &st);
    expect_matches_brute_force(m, o, fast, st, brute);
    EXPECT_GT(st.loose_points, st.strict_points) << lines;
    EXPECT_GT(st.strict_points, 0u);
    EXPECT_GT(st.max_loose_error_bound, 10.0 * st.max_field_error_bound);
    EXPECT_GT(st.min_sign_margin, 0.0);
    mb::PolygoniseOptions one = o;
    one.loose_factor = 1.0;
    mb::PolygoniseStats st1;
    const auto single = mb::polygonise(m, one, &st1);
    expect_matches_brute_force(m, one, single, st1, brute);
    EXPECT_EQ(st1.loose_points, 0u);
    EXPECT_LT(st.kernel_evaluations, st1.kernel_evaluations);
    // Not the thread count either.
    o.threads = 1;
    const auto a = mb::polygonise(m, o);
    o.threads = 3;
    const auto c = mb::polygonise(m, o);
    EXPECT_EQ(a.positions, fast.positions);
    EXPECT_EQ(a.triangles, fast.triangles);
    EXPECT_EQ(c.positions, fast.positions);
    EXPECT_EQ(c.triangles, fast.triangles);
  }
}

TEST(MetaballPolygonise, ManyPointsNearKGetStrictValues) {
  // A shell of far metaballs makes a nearly flat background and the iso level sits just above it,
  // around three central metaballs: the field is within the loose bound of K over much of the
  // grid, so many points need strict values, and the surface still matches the brute force.
  std::mt19937 rng(5);
  std::normal_distribution<double> dir(0.0, 1.0);
  std::uniform_real_distribution<double> radius(30.0, 40.0);
  std::uniform_real_distribution<double> infl(1.5, 3.0);
  mb::FieldModel m;
  for (int i = 0; i < 600; ++i) {
    const Eigen::Vector3d d(dir(rng), dir(rng), dir(rng));
    m.balls.push_back({radius(rng) * d.normalized(), infl(rng)});
  }
  m.balls.push_back({Eigen::Vector3d(-1.5, 0.0, 0.0), 4.0});
  m.balls.push_back({Eigen::Vector3d(1.5, 0.5, 0.0), 3.0});
  m.balls.push_back({Eigen::Vector3d(0.0, -1.0, 1.0), 5.0});
  m.iso_level = mb::field_value(m, Eigen::Vector3d(6.5, 0.0, 0.0));
  mb::PolygoniseOptions o;
  o.resolution = 40;
  o.bounds = Eigen::AlignedBox3d(Eigen::Vector3d::Constant(-8.0), Eigen::Vector3d::Constant(8.0));
  mb::PolygoniseStats st;
  const auto fast = mb::polygonise(m, o, &st);
  const auto brute = mb::polygonise_brute_force(m, o);
  expect_matches_brute_force(m, o, fast, st, brute);
  EXPECT_GT(st.strict_points, (st.strict_points + st.loose_points) / 5);
  EXPECT_GT(st.min_sign_margin, 0.0);
}

TEST(MetaballPolygonise, TwoPassUpdatesOfAThousandMetaballsMatchBruteForce) {
  // Moving metaballs of the dense scene: kept blocks stay within both the strict tolerance and
  // their loose points' sign margin, blocks brought up to date give their new crossing ends strict
  // values, and the result matches the brute force of the moved scene.
  auto m = dense_model(7, 1000, 10);
  mb::PolygoniseOptions o;
  o.resolution = 40;
  mb::Polygoniser inc(o);
  inc.update(m);
  std::mt19937 rng(3);
  std::uniform_int_distribution<std::size_t> pick(0, m.balls.size() - 1);
  int updates = 0;
  for (int step = 0; step < 6; ++step) {
    m.balls[pick(rng)].centre += Eigen::Vector3d(0.6, -0.4, 0.5);
    if (step == 3) {
      m.lines[4].b += Eigen::Vector3d(0.5, 0.5, 0.0);
    }
    const auto& s = inc.update(m);
    const auto st = inc.stats();
    if (st.full_rebuild) {
      continue;
    }
    ++updates;
    EXPECT_LE(st.max_field_error_bound, st.field_tolerance * (1.0 + 1e-9));
    EXPECT_GT(st.min_sign_margin, 0.0);
    expect_matches_brute_force(m, o, s, st, mb::polygonise_brute_force(m, o));
  }
  EXPECT_GT(updates, 3);
}

// dense_model with the iso level at the median field of random points, as in the benchmark: much
// of the grid is near K, so that blocks hold many strict points.
mb::FieldModel median_level_model(unsigned seed, int balls, int lines) {
  auto m = dense_model(seed, balls, lines);
  std::mt19937 rng(seed + 1);
  std::uniform_real_distribution<double> pos(0.0, 60.0);
  std::vector<double> f;
  for (int i = 0; i < 64; ++i) {
    f.push_back(mb::field_value(m, Eigen::Vector3d(pos(rng), pos(rng), pos(rng))));
  }
  std::nth_element(f.begin(), f.begin() + 32, f.end());
  m.iso_level = 1.0 + f[32];
  return m;
}

TEST(MetaballPolygonise, LocalExpansionsMatchBruteForceAndTheDirectSums) {
  // A thousand metaballs at 64^3: blocks with many strict points sum most mid metaballs through a
  // local expansion. The surface still matches the brute force within the stated bound, as it
  // does with expansions turned off, and does not depend on the thread count.
  for (const int lines : {0, 30}) {
    const auto m = median_level_model(1001 + static_cast<unsigned>(lines), 1000, lines);
    mb::PolygoniseOptions o;
    o.resolution = 64;
    const auto brute = mb::polygonise_brute_force(m, o);
    mb::PolygoniseStats st;
    const auto fast = mb::polygonise(m, o, &st);
    if (mb::LocalExpansion::vectorised()) {
      EXPECT_GT(st.blocks_expanded, 40u) << lines;
    }
    expect_matches_brute_force(m, o, fast, st, brute);
    mb::PolygoniseOptions off = o;
    off.local_expansions = false;
    mb::PolygoniseStats st_off;
    const auto direct = mb::polygonise(m, off, &st_off);
    EXPECT_EQ(st_off.blocks_expanded, 0u);
    expect_matches_brute_force(m, off, direct, st_off, brute);
    if (st.blocks_expanded > 0) {
      EXPECT_LT(st.kernel_evaluations, st_off.kernel_evaluations);
    }
    o.threads = 1;
    const auto one = mb::polygonise(m, o);
    EXPECT_EQ(one.positions, fast.positions);
    EXPECT_EQ(one.normals, fast.normals);
    EXPECT_EQ(one.triangles, fast.triangles);
  }
}

TEST(MetaballPolygonise, UpdatesWithLocalExpansionsMatchAFreshRun) {
  // Moving metaballs that blocks hold in their expansions (an update adds their change or evaluates
  // the block again, which makes its expansion anew): with incremental_fraction 0 an update
  // equals a fresh polygonisation exactly; with the default it stays within the bound.
  auto m = median_level_model(23, 1000, 0);
  mb::PolygoniseOptions o;
  o.resolution = 64;
  o.incremental_fraction = 0.0;
  mb::Polygoniser p(o);
  p.update(m);
  if (mb::LocalExpansion::vectorised()) {
    EXPECT_GT(p.stats().blocks_expanded, 40u);
  }
  for (const std::size_t i : {std::size_t{10}, std::size_t{500}, std::size_t{999}}) {
    m.balls[i].centre += Eigen::Vector3d(0.7, -0.4, 0.3);
  }
  const auto& updated = p.update(m);
  const auto fresh = mb::polygonise(m, o);
  EXPECT_FALSE(p.stats().full_rebuild);
  EXPECT_EQ(updated.positions, fresh.positions);
  EXPECT_EQ(updated.normals, fresh.normals);
  EXPECT_EQ(updated.triangles, fresh.triangles);
  mb::PolygoniseOptions d;
  d.resolution = 64;
  mb::Polygoniser q(d);
  q.update(m);
  m.balls[321].centre += Eigen::Vector3d(0.05, 0.02, -0.03);
  const auto& kept = q.update(m);
  EXPECT_FALSE(q.stats().full_rebuild);
  EXPECT_GT(q.stats().blocks_total, q.stats().blocks_recomputed);
  // The stated bound holds after the update too: vertices on edges nearly tangent to the
  // surface, whose bound the kept blocks' drift would push past max_error_cells, are placed
  // again (with or without expansions).
  expect_matches_brute_force(m, d, kept, q.stats(), mb::polygonise_brute_force(m, d));
  d.local_expansions = false;
  mb::Polygoniser r(d);
  m.balls[321].centre -= Eigen::Vector3d(0.05, 0.02, -0.03);
  r.update(m);
  m.balls[321].centre += Eigen::Vector3d(0.05, 0.02, -0.03);
  const auto& direct = r.update(m);
  EXPECT_FALSE(r.stats().full_rebuild);
  expect_matches_brute_force(m, d, direct, r.stats(), mb::polygonise_brute_force(m, d));
}

TEST(MetaballLocalExpansion, StaysWithinItsBoundOfTheDirectSum) {
  // Metaballs around a box of targets expanded within a budget: the nearest are left out, and at
  // points within the radius the expansion is within its bound of the sum of the others (and
  // within the smaller bound of a point nearer the centre), its gradient close to the exact one;
  // the portable code makes the same choices and gives the same values to rounding.
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> pos(0.0, 60.0);
  std::uniform_real_distribution<double> infl(1.5, 3.0);
  const std::size_t n = 1000;
  std::vector<double> soa(4 * n);
  for (std::size_t i = 0; i < n; ++i) {
    soa[i] = pos(rng);
    soa[n + i] = pos(rng);
    soa[2 * n + i] = pos(rng);
    soa[3 * n + i] = infl(rng);
  }
  const double* x = soa.data();
  const double* y = x + n;
  const double* z = y + n;
  const double* t = z + n;
  const Eigen::Vector3d centre(31.0, 29.0, 30.5);
  const double radius = 3.9;
  const int max_degree = 6;
  const std::size_t words = (n + 63) / 64;
  std::vector<std::uint64_t> all(words, ~std::uint64_t{0});
  all.back() = (std::uint64_t{1} << (n % 64)) - 1;
  all[3] &= ~std::uint64_t{0xF0};  // four metaballs not taking part at all
  const double budget = 1e-4;
  std::vector<std::uint64_t> direct(words);
  std::vector<std::uint64_t> direct_portable(words);
  std::array<double, max_degree> part{};
  std::array<double, max_degree> part_portable{};
  const bool cpu = mb::LocalExpansion::vectorised();
  mb::LocalExpansion fast;
  mb::LocalExpansion::set_vectorised(true);
  const std::size_t left = fast.expand(x, y, z, t, all.data(), n, centre, radius, budget,
                                       max_degree, direct.data(), part.data());
  mb::LocalExpansion portable;
  mb::LocalExpansion::set_vectorised(false);
  const std::size_t left_portable =
      portable.expand(x, y, z, t, all.data(), n, centre, radius, budget, max_degree,
                      direct_portable.data(), part_portable.data());
  mb::LocalExpansion::set_vectorised(cpu);
  EXPECT_EQ(left, left_portable);
  EXPECT_EQ(direct, direct_portable);
  double bound = 0.0;
  for (const double p : part) {
    bound += p;
  }
  EXPECT_LE(bound, budget * (1.0 + 1e-9));
  EXPECT_GT(bound, 0.0);
  // Left out: the nearest (rho > kMaxRho among them), only metaballs that take part.
  std::size_t counted = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const bool out = ((direct[i >> 6] >> (i & 63u)) & 1u) != 0;
    const bool in = ((all[i >> 6] >> (i & 63u)) & 1u) != 0;
    EXPECT_TRUE(in || !out) << i;
    counted += out ? 1 : 0;
    const double d2 = (centre - Eigen::Vector3d(x[i], y[i], z[i])).squaredNorm();
    if (in && radius * radius > 0.64 * (1.0 + d2)) {
      EXPECT_TRUE(out) << i;
    }
  }
  EXPECT_EQ(counted, left);
  EXPECT_GT(left, 0u);
  EXPECT_LT(left, n / 2);
  const auto expanded = [&](std::size_t i) {
    return ((all[i >> 6] >> (i & 63u)) & 1u) != 0 && ((direct[i >> 6] >> (i & 63u)) & 1u) == 0;
  };
  std::normal_distribution<double> dir(0.0, 1.0);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const std::size_t points = 300;
  std::vector<double> px(points);
  std::vector<double> py(points);
  std::vector<double> pz(points);
  for (std::size_t k = 0; k < points; ++k) {
    const Eigen::Vector3d d = Eigen::Vector3d(dir(rng), dir(rng), dir(rng)).normalized() *
                              radius * (k < 50 ? 1.0 : unit(rng));
    px[k] = centre.x() + d.x();
    py[k] = centre.y() + d.y();
    pz[k] = centre.z() + d.z();
  }
  std::vector<double> value(points, 0.0);
  std::vector<double> value_portable(points, 0.0);
  std::vector<double> grad(3 * points, 0.0);
  fast.add_values(points, px.data(), py.data(), pz.data(), value.data());
  portable.add_values(points, px.data(), py.data(), pz.data(), value_portable.data());
  fast.add_gradients(points, px.data(), py.data(), pz.data(), grad.data());
  for (std::size_t k = 0; k < points; ++k) {
    const Eigen::Vector3d q(px[k], py[k], pz[k]);
    double exact = 0.0;
    Eigen::Vector3d g = Eigen::Vector3d::Zero();
    for (std::size_t i = 0; i < n; ++i) {
      if (!expanded(i)) {
        continue;
      }
      const Eigen::Vector3d dd = q - Eigen::Vector3d(x[i], y[i], z[i]);
      const double qq = 1.0 + dd.squaredNorm();
      exact += t[i] / qq;
      g += -2.0 * t[i] / (qq * qq) * dd;
    }
    const double ratio = (q - centre).norm() / radius;
    double near_bound = fast.rounding_bound();
    for (int p = 1; p <= max_degree; ++p) {
      near_bound += part[static_cast<std::size_t>(p - 1)] * mb::remainder_scale(ratio, p);
    }
    EXPECT_LE(std::abs(value[k] - exact), bound + fast.rounding_bound()) << k;
    EXPECT_LE(std::abs(value[k] - exact), near_bound) << k;
    EXPECT_NEAR(value_portable[k], value[k], 1e-12 * exact) << k;
    const Eigen::Vector3d ge(grad[3 * k], grad[3 * k + 1], grad[3 * k + 2]);
    EXPECT_LT((ge - g).norm(), 1e-3 * g.norm() + 1e-4) << k;
  }
}

namespace {

// How far the fast surface's vertices are from the brute force's, in cells: an edge vertex from
// the brute-force vertex on the same grid edge, a loop-centre vertex from the nearest brute-force
// loop centre; also the largest angle between the two edge vertices' normals (radians).
struct BruteOffsets {
  double edge_cells = 0.0;
  double centre_cells = 0.0;
  double normal_angle = 0.0;
  std::size_t matched_edges = 0;
  std::size_t centres = 0;
};
BruteOffsets offsets_from_brute(const mb::IsoSurface& fast, const mb::IsoSurface& brute, double h) {
  BruteOffsets r;
  std::unordered_map<std::uint64_t, std::size_t> on_edge;
  std::vector<std::size_t> centres;
  for (std::size_t v = 0; v < brute.edge_keys.size(); ++v) {
    if (brute.edge_keys[v] == mb::kNoEdge) {
      centres.push_back(v);
    } else {
      on_edge[brute.edge_keys[v]] = v;
    }
  }
  for (std::size_t v = 0; v < fast.edge_keys.size(); ++v) {
    if (fast.edge_keys[v] == mb::kNoEdge) {
      double nearest = std::numeric_limits<double>::infinity();
      for (const auto u : centres) {
        nearest = std::min(nearest, (fast.positions[v] - brute.positions[u]).norm() / h);
      }
      r.centre_cells = std::max(r.centre_cells, nearest);
      ++r.centres;
      continue;
    }
    const auto it = on_edge.find(fast.edge_keys[v]);
    if (it == on_edge.end()) {
      continue;  // (the tests below expect the same edges)
    }
    ++r.matched_edges;
    r.edge_cells =
        std::max(r.edge_cells, (fast.positions[v] - brute.positions[it->second]).norm() / h);
    const double c = std::clamp(fast.normals[v].dot(brute.normals[it->second]), -1.0, 1.0);
    r.normal_angle = std::max(r.normal_angle, std::acos(c));
  }
  return r;
}

}  // namespace

TEST(MetaballPolygonise, FarFromTheOriginTheSurfaceKeepsItsStatedError) {
  // The same small scenes at the origin and thousands of units away: the fast surface stays within
  // its bound of the brute force's. (The AVX-512 gathering's coordinates relative to each block
  // lost the low part of the block's origin, which GCC 12 folded away: 0.07 cells at 4000 units,
  // 0.8 at 20000, against a bound of 0.003.)
  for (const double offset : {0.0, 4000.0, 20000.0}) {
    for (const int balls : {1, 30}) {
      mb::FieldModel m;
      m.iso_level = balls == 1 ? 0.6 : 3.0;
      for (int i = 0; i < balls; ++i) {
        m.balls.push_back({Eigen::Vector3d(offset + 0.37 * i, 0.5 * offset + 0.21 * (i % 5),
                                           -offset + 0.13 * (i % 7)),
                           1.0 + 0.05 * i});
      }
      mb::PolygoniseOptions o;
      o.resolution = 77;
      mb::PolygoniseStats st;
      const auto fast = mb::polygonise(m, o, &st);
      const auto brute = mb::polygonise_brute_force(m, o);
      ASSERT_FALSE(fast.triangles.empty());
      EXPECT_GT(st.loose_points, 0u);  // two passes: the metaballs are mid for most blocks
      const auto off = offsets_from_brute(fast, brute, st.grid.cell_size);
      EXPECT_GT(off.matched_edges, fast.positions.size() * 9 / 10);
      EXPECT_LE(off.edge_cells, 1.5 * st.max_displacement_bound_cells + 1e-4)
          << offset << " " << balls;
      EXPECT_LT(off.edge_cells, o.max_error_cells) << offset << " " << balls;
    }
  }
}

TEST(MetaballPolygonise, TheBoundedKernelOnACoarseGridMatchesBruteForceEverywhere) {
  // Supports of one or two cells: a block's loop centres and vertex gradients in its last layer
  // of cells (between its own points and its + neighbours') see the metaballs that reach only that
  // layer. (They were classified against the block's own points and dropped: loop centres a cell
  // off the surface, wrong normals, an infinite reported bound.)
  std::size_t centres = 0;
  for (unsigned seed = 1; seed <= 12; ++seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> pos(0.0, 14.0);
    std::uniform_real_distribution<double> infl(45.0, 90.0);
    mb::FieldModel m;
    m.kernel = mb::Kernel::kBounded;
    m.support_radius = 3.9;
    for (int i = 0; i < 44; ++i) {
      m.balls.push_back({Eigen::Vector3d(pos(rng), pos(rng), pos(rng)), infl(rng)});
    }
    m.iso_level = 24.5;
    mb::PolygoniseOptions o;
    o.resolution = 14;
    mb::PolygoniseStats st;
    const auto fast = mb::polygonise(m, o, &st);
    const auto brute = mb::polygonise_brute_force(m, o);
    ASSERT_FALSE(fast.triangles.empty()) << seed;
    EXPECT_LE(st.max_displacement_bound_cells, o.max_error_cells) << seed;
    const auto off = offsets_from_brute(fast, brute, st.grid.cell_size);
    EXPECT_LT(off.edge_cells, o.max_error_cells) << seed;
    EXPECT_LT(off.centre_cells, o.max_error_cells) << seed;
    EXPECT_LT(off.normal_angle, 1e-3) << seed;
    for (std::size_t v = 0; v < fast.positions.size(); ++v) {
      if (fast.edge_keys[v] == mb::kNoEdge) {
        EXPECT_NEAR(mb::field_value(m, fast.positions[v]), m.iso_level, 1e-6) << seed;
      }
    }
    centres += off.centres;
    expect_same_surface(fast, brute);
  }
  EXPECT_GT(centres, 50u);  // the scenes do have loop centres
}

TEST(MetaballPolygonise, BoundsThatCutTheSurfaceGiveTheBruteForceVerticesThere) {
  // A vertex on an edge into the clipped border, placed again from exact values, takes the
  // border end's clipped value as the brute force does. (It took the field there, so that the
  // exact values did not cross and the vertex sat at the other end: up to a cell away.)
  {
    // Found by a randomised comparison with the brute force: 0.59 cells off before the fix.
    mb::FieldModel m;
    m.iso_level = 2.4702054311700463;
    m.balls = {{{3.5818270404650878, 2.4085471097553657, 2.5629025514955495}, 1.3774698679658171},
               {{4.0791703031013853, 4.0452128482236311, 0.45692505717530485}, 2.4377835450538843},
               {{0.44315148417934347, 2.7472221249689999, 4.688583363513537}, 2.5628932191594895},
               {{4.1275360217823787, 3.3520236611623857, 2.3364365712650335}, 2.1040629690758252},
               {{3.3814643669085092, 1.8018108980653118, 2.7562780375573679}, 2.3456907378627161},
               {{3.526467665678509, 0.028067780057261509, 4.5301623154959261}, 2.1655854933481837},
               {{2.8161139026003155, 3.4095256677575754, 0.97766550393431595}, 2.0600919873791774},
               {{1.671456820812798, 0.86745462828399478, 0.31570115292768924}, 2.0950977834914477}};
    mb::PolygoniseOptions o;
    o.resolution = 25;
    o.threads = 1;
    o.bounds = Eigen::AlignedBox3d(
        Eigen::Vector3d(0.900670414119352, 0.10268289894217553, 0.58336446306081147),
        Eigen::Vector3d(4.0199482673448736, 1.2239054835489387, 2.5251801003870331));
    mb::PolygoniseStats st;
    const auto fast = mb::polygonise(m, o, &st);
    const auto brute = mb::polygonise_brute_force(m, o);
    EXPECT_GT(st.clipped_points, 0u);
    EXPECT_GT(st.refined_vertices, 0u);
    const auto off = offsets_from_brute(fast, brute, st.grid.cell_size);
    EXPECT_LT(off.edge_cells, o.max_error_cells);
    expect_same_surface(fast, brute);
  }
  std::size_t clipped = 0;
  for (unsigned seed = 1; seed <= 16; ++seed) {
    auto m = random_model(100 + seed, 8, seed % 4 == 0 ? 3 : 0, 1.5);
    m.iso_level = 2.0 + 0.1 * static_cast<double>(seed % 5);
    if (seed % 3 == 0) {
      m.kernel = mb::Kernel::kBounded;
      m.support_radius = 2.0;
      m.iso_level = 0.8;
    }
    mb::PolygoniseOptions o;
    o.resolution = 20 + static_cast<int>(seed);
    o.bounds =
        Eigen::AlignedBox3d(Eigen::Vector3d(-1.6, -1.4, -1.5), Eigen::Vector3d(0.6, 0.3, 0.5));
    mb::PolygoniseStats st;
    const auto fast = mb::polygonise(m, o, &st);
    const auto brute = mb::polygonise_brute_force(m, o);
    if (fast.triangles.empty()) {
      continue;
    }
    clipped += st.clipped_points;
    const auto off = offsets_from_brute(fast, brute, st.grid.cell_size);
    EXPECT_LT(off.edge_cells, o.max_error_cells) << seed;
    expect_same_surface(fast, brute);
  }
  EXPECT_GT(clipped, 100u);
}

TEST(MetaballPolygonise, AnUpdateChoosesTheGridAFreshRunWould) {
  // Bounds that follow the primitives grow until the field on their border is below K. After a
  // change that keeps the primitives' box, a fresh polygonisation may grow them more (the surface
  // now reaches the border: an update that kept the grid cut it there) or less (the face that made
  // them grow is clear now: an update that kept the grid was coarser than asked). An update
  // follows (seeds 23, 148: more; 53, 299: less; found by comparing updates with fresh runs).
  int more = 0;
  int less = 0;
  for (const unsigned seed : {23u, 53u, 148u, 213u, 299u, 353u}) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    mb::FieldModel m;
    const int n = 8 + static_cast<int>(seed % 6);
    for (int i = 0; i < n; ++i) {
      m.balls.push_back({Eigen::Vector3d(4 * u(rng), 4 * u(rng), 4 * u(rng)), 1.0 + 2 * u(rng)});
    }
    m.iso_level = 0.6 + 1.5 * u(rng);
    mb::PolygoniseOptions o;
    o.resolution = 24;
    o.incremental_fraction = 0.0;  // an update must then equal a fresh run exactly
    o.threads = 1;
    mb::Polygoniser p(o);
    p.update(m);
    const int grown = p.stats().bounds_expansions;
    auto moved = m;
    auto& ball = moved.balls[seed % static_cast<unsigned>(n)];
    ball.centre += Eigen::Vector3d(u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5) * 0.6;
    ball.influence *= 0.7 + 0.6 * u(rng);
    const auto& updated = p.update(moved);
    mb::PolygoniseStats fresh_stats;
    const auto fresh = mb::polygonise(moved, o, &fresh_stats);
    EXPECT_EQ(p.stats().grid, fresh_stats.grid) << seed;
    EXPECT_EQ(p.stats().bounds_expansions, fresh_stats.bounds_expansions) << seed;
    EXPECT_EQ(updated.positions, fresh.positions) << seed;
    EXPECT_EQ(updated.triangles, fresh.triangles) << seed;
    more += fresh_stats.bounds_expansions > grown ? 1 : 0;
    less += fresh_stats.bounds_expansions < grown ? 1 : 0;
  }
  EXPECT_GE(more, 2);
  EXPECT_GE(less, 2);
}

TEST(MetaballPolygonise, UpdatesPlaceVerticesAgainBeforeTheirDriftPassesTheBound) {
  // An update that keeps drifted values counts the drift in the bound of every vertex resting on
  // them and places it again before that passes max_error_cells. Loop centres did not count it
  // (0.0144 and 0.0129 cells reported after a few small moves in seeds 270 and 356); a vertex
  // placed from exact values counted the drift since as the difference of the block's drift
  // bounds then and now, which a metaball moved back lowers (seed 271: 0.016 cells off the brute
  // force, 0.009 reported); each update's change now adds to a total that only grows.
  for (const unsigned seed : {270u, 356u, 271u, 357u}) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    const bool bounded = seed % 2 == 0;
    mb::FieldModel m;
    for (int i = 0; i < 40; ++i) {
      m.balls.push_back({Eigen::Vector3d(12 * u(rng), 12 * u(rng), 12 * u(rng)),
                         bounded ? 45 + 45 * u(rng) : 1.5 + 1.5 * u(rng)});
    }
    if (bounded) {
      m.kernel = mb::Kernel::kBounded;
      m.support_radius = 3.9;
      m.iso_level = 24.5;
    } else {
      m.iso_level = 0.9;
    }
    mb::PolygoniseOptions o;
    o.resolution = bounded ? 14 : 30;
    o.threads = 1;
    mb::Polygoniser p(o);
    p.update(m);
    for (int round = 0; round < 6; ++round) {
      m.balls[(seed + static_cast<unsigned>(round)) % 40].centre +=
          Eigen::Vector3d(u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5) * 0.2;
      const auto& s = p.update(m);
      EXPECT_LE(p.stats().max_displacement_bound_cells, o.max_error_cells) << seed << " " << round;
      mb::PolygoniseStats bst;
      const auto brute = mb::polygonise_brute_force(m, o, &bst);
      ASSERT_EQ(bst.grid, p.stats().grid);
      const double off = offsets_from_brute(s, brute, bst.grid.cell_size).edge_cells;
      EXPECT_LT(off, o.max_error_cells) << seed << " " << round;
      EXPECT_LE(off, 1.5 * p.stats().max_displacement_bound_cells + 1e-4) << seed << " " << round;
    }
  }
}

namespace {

// A random scene of the kinds that found the faults above: a few to 1500 metaballs, some
// metalines, spread or in clusters, near the origin or thousands of units away, either kernel,
// the iso level a percentile of the field, coarse to fine grids, and sometimes bounds that cut.
void random_scene(unsigned seed, mb::FieldModel& m, mb::PolygoniseOptions& o) {
  std::mt19937 rng(seed);
  const auto uniform = [&](double a, double b) {
    return std::uniform_real_distribution<double>(a, b)(rng);
  };
  const auto integer = [&](int a, int b) { return std::uniform_int_distribution<int>(a, b)(rng); };
  const int kind = integer(0, 4);
  const int balls = kind == 0   ? integer(1, 5)
                    : kind == 1 ? integer(5, 60)
                    : kind == 2 ? integer(60, 400)
                    : kind == 3 ? integer(400, 1500)
                                : integer(1, 30);
  const int lines = integer(0, 3) == 0 ? integer(1, 40) : 0;
  const double extent = uniform(1.0, 8.0) * std::cbrt(static_cast<double>(balls + lines));
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
  if (integer(0, 3) == 0) {
    offset = Eigen::Vector3d(uniform(-1, 1), uniform(-1, 1), uniform(-1, 1)) *
             std::pow(10.0, uniform(1, 4.5));
  }
  const bool clustered = integer(0, 2) == 0;
  std::vector<Eigen::Vector3d> centres;
  for (int c = 0; c < 4; ++c) {
    centres.emplace_back(uniform(0, extent), uniform(0, extent), uniform(0, extent));
  }
  double t_lo = uniform(0.2, 3.0);
  double t_hi = t_lo * uniform(1.0, 4.0);
  if (integer(0, 4) == 0) {
    t_lo *= 30;
    t_hi *= 30;
  }
  std::normal_distribution<double> spread(0.0, 0.1 * extent);
  const auto point = [&]() -> Eigen::Vector3d {
    if (clustered) {
      return centres[static_cast<std::size_t>(integer(0, 3))] +
             Eigen::Vector3d(spread(rng), spread(rng), spread(rng)) + offset;
    }
    return Eigen::Vector3d(uniform(0, extent), uniform(0, extent), uniform(0, extent)) + offset;
  };
  m = mb::FieldModel{};
  for (int i = 0; i < balls; ++i) {
    m.balls.push_back({point(), uniform(t_lo, t_hi)});
  }
  for (int i = 0; i < lines; ++i) {
    const Eigen::Vector3d a = point();
    Eigen::Vector3d d(uniform(-3, 3), uniform(-3, 3), uniform(-3, 3));
    if (integer(0, 5) == 0) {
      d.setZero();
    }
    m.lines.push_back({a, a + d, uniform(t_lo, t_hi)});
  }
  if (integer(0, 3) == 0) {
    m.kernel = mb::Kernel::kBounded;
    m.support_radius = uniform(1.0, 6.0);
  }
  std::vector<double> f;
  for (int i = 0; i < 32; ++i) {
    f.push_back(mb::field_value(m, point()));
  }
  std::sort(f.begin(), f.end());
  m.iso_level = f[static_cast<std::size_t>(integer(8, 30))] * uniform(0.8, 1.3);
  m.iso_level = std::max(m.iso_level, m.kernel == mb::Kernel::kBounded ? 0.05 * t_lo : 1e-3);
  o = mb::PolygoniseOptions{};
  o.resolution = integer(0, 2) == 0 ? integer(4, 24) : integer(24, balls > 400 ? 56 : 80);
  o.max_error_cells = integer(0, 2) == 0 ? std::pow(10.0, uniform(-3, -1)) : 0.01;
  o.threads = integer(1, 3);
  if (integer(0, 3) == 0) {
    o.loose_factor = std::pow(10.0, uniform(0, 4));
  }
  if (integer(0, 5) == 0) {
    o.local_expansions = false;
  }
  if (integer(0, 4) == 0) {
    const Eigen::Vector3d lo =
        offset + Eigen::Vector3d(uniform(-2, 0.5 * extent), uniform(-2, 0.5 * extent),
                                 uniform(-2, 0.5 * extent));
    o.bounds = Eigen::AlignedBox3d(
        lo, lo + Eigen::Vector3d(uniform(1, extent), uniform(1, extent), uniform(1, extent)));
  }
}

}  // namespace

TEST(MetaballPolygonise, RandomScenesAndUpdatesKeepTheirReportedBoundOfTheBruteForce) {
  // On the grid the brute force uses, for a fresh polygonisation and after each of a few random
  // changes (moves, an influence, a metaline): every grid point has the brute force's sign and
  // every ambiguous face its decision, so the surface crosses the same edges with the same
  // triangles, and every edge vertex is within its reported bound of the brute-force vertex on
  // the same edge. (Loop centres, which both put on the exact surface but not always at the same
  // point of it in the cell, are not compared.)
  for (unsigned seed = 1; seed <= 60; ++seed) {
    mb::FieldModel m;
    mb::PolygoniseOptions o;
    random_scene(seed, m, o);
    mb::Polygoniser p(o);
    std::mt19937 rng(1000 + seed);
    std::uniform_real_distribution<double> unit(-1.0, 1.0);
    for (int round = 0; round < (seed % 2 == 0 ? 4 : 1); ++round) {
      if (round > 0) {
        auto& ball = m.balls[rng() % m.balls.size()];
        ball.centre += 0.05 * Eigen::Vector3d(unit(rng), unit(rng), unit(rng)) *
                       (1.0 + std::sqrt(ball.influence));
        if (round == 2) {
          m.balls[rng() % m.balls.size()].influence *= 1.0 + 0.2 * unit(rng);
        }
        if (round == 3 && !m.lines.empty()) {
          m.lines[rng() % m.lines.size()].b += 0.2 * Eigen::Vector3d(unit(rng), unit(rng), 0.0);
        }
      }
      const auto& s = p.update(m);
      mb::PolygoniseStats bst;
      const auto brute = mb::polygonise_brute_force(m, o, &bst);
      ASSERT_EQ(p.stats().grid, bst.grid) << seed << " " << round;
      EXPECT_TRUE(mb::crossed_edges(s) == mb::crossed_edges(brute)) << seed << " " << round;
      EXPECT_EQ(s.triangles.size(), brute.triangles.size()) << seed << " " << round;
      const auto off = offsets_from_brute(s, brute, bst.grid.cell_size);
      EXPECT_LE(off.edge_cells, 1.5 * p.stats().max_displacement_bound_cells + 1e-4)
          << seed << " " << round;
      if (!s.triangles.empty()) {
        const auto info = info_of(s);
        EXPECT_TRUE(info.closed && info.manifold) << seed << " " << round;
      }
    }
  }
}

TEST(MetaballPolygonise, GridPointsAtTheIsoLevelTakeTheBruteForceSign) {
  // The iso level set to the exact field at a grid point on the surface (to within 1e-9): its
  // strict value is nearer K than its error bound, so that only the exact field (as the brute
  // force stores it, in float) can give it the brute force's sign. Eight scenes, each crossing
  // the same edges as the brute force with the same triangles, and so do updates of four of them.
  for (unsigned seed = 1; seed <= 8; ++seed) {
    mb::FieldModel m = median_level_model(seed, 300, 2);
    mb::PolygoniseOptions o;
    o.resolution = 48;
    o.bounds =
        Eigen::AlignedBox3d(Eigen::Vector3d::Constant(-12.0), Eigen::Vector3d::Constant(72.0));
    const mb::GridSpec g = mb::make_grid(m, o);
    // A grid point at an end of a crossing edge of the brute-force surface, well inside the grid.
    const auto brute0 = mb::polygonise_brute_force(m, o);
    const auto keys = mb::crossed_edges(brute0);
    ASSERT_FALSE(keys.empty());
    const std::uint64_t point = keys[keys.size() / 2] / 3;
    const auto nx = static_cast<std::uint64_t>(g.cells.x() + 1);
    const auto ny = static_cast<std::uint64_t>(g.cells.y() + 1);
    const Eigen::Vector3d p =
        g.point(static_cast<int>(point % nx), static_cast<int>((point / nx) % ny),
                static_cast<int>(point / (nx * ny)));
    m.iso_level = mb::field_value(m, p) * (1.0 + (seed % 2 == 0 ? 1e-9 : -1e-9));
    mb::PolygoniseStats st;
    const auto fast = mb::polygonise(m, o, &st);
    const auto brute = mb::polygonise_brute_force(m, o);
    ASSERT_EQ(st.clipped_points, 0u) << seed;  // the surface lies inside the bounds
    EXPECT_GE(st.exact_sign_points, 1u) << seed;
    EXPECT_TRUE(mb::crossed_edges(fast) == mb::crossed_edges(brute)) << seed;
    EXPECT_EQ(fast.triangles.size(), brute.triangles.size()) << seed;
    expect_matches_brute_force(m, o, fast, st, brute);
    if (seed > 4) {
      continue;
    }
    // Updates: a metaball moved back and forth changes the field at that point by far more than
    // its distance from K, to one side and then the other; the kept blocks' values must follow.
    mb::Polygoniser pz(o);
    pz.update(m);
    auto& moving = m.balls[seed * 37 % m.balls.size()];
    for (int round = 0; round < 4; ++round) {
      moving.centre.x() += round % 2 == 0 ? 0.3 : -0.2;
      const auto& up = pz.update(m);
      const auto b2 = mb::polygonise_brute_force(m, o);
      EXPECT_FALSE(pz.stats().full_rebuild) << seed << " " << round;
      EXPECT_TRUE(mb::crossed_edges(up) == mb::crossed_edges(b2)) << seed << " " << round;
      EXPECT_EQ(up.triangles.size(), b2.triangles.size()) << seed << " " << round;
    }
  }
}
