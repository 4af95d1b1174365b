// Discrete curvature against known answers: sphere, plane, cylinder; Gauss-Bonnet; area tiling.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "modeling/flow/curvature.h"
#include "modeling/mesh/mesh_info.h"
#include "modeling/mesh/primitives.h"

namespace sb::modeling::flow {
namespace {

TEST(Curvature, SphereMeanCurvatureIsOneOverRadius) {
  const double r = 2.0;
  const TriMesh mesh = make_icosphere(r, 4);
  double worst = 0.0;
  for (auto v : mesh.vertices()) {
    worst = std::max(worst, std::abs(mean_curvature(mesh, v) * r - 1.0));
    const Eigen::Vector3d p = to_eigen(mesh.point(v));
    EXPECT_GT(vertex_normal(mesh, v).dot(p.normalized()), 0.9999);
    // The mean-curvature vector points inward with magnitude 2/r.
    EXPECT_GT(-laplace_beltrami(mesh, v).dot(p.normalized()), 0.0);
  }
  EXPECT_LT(worst, 0.02);  // within 2 % on every vertex of a level-4 icosphere
}

TEST(Curvature, MixedAreasTileTheSurfaceAndGaussBonnetHolds) {
  const TriMesh mesh = make_icosphere(1.5, 3);
  double area = 0.0;
  double total_k = 0.0;
  for (auto v : mesh.vertices()) {
    const double a = mixed_area(mesh, v);
    EXPECT_GT(a, 0.0);
    area += a;
    total_k += gaussian_curvature(mesh, v) * a;
  }
  EXPECT_NEAR(area, compute_mesh_info(mesh).area, 1e-9 * area);
  EXPECT_NEAR(total_k, 4.0 * std::numbers::pi, 1e-9);  // 2 pi chi, chi = 2
  for (auto v : mesh.vertices()) {
    EXPECT_NEAR(gaussian_curvature(mesh, v), 1.0 / (1.5 * 1.5), 0.1 / (1.5 * 1.5));
  }
}

TEST(Curvature, PlaneIsFlatAndCylinderHasHalfCurvature) {
  const TriMesh grid = make_grid(-1, 1, -1, 1, 10, 10);
  for (auto v : grid.vertices()) {
    if (grid.is_boundary(v)) continue;
    EXPECT_LT(laplace_beltrami(grid, v).norm(), 1e-9);
    EXPECT_NEAR(gaussian_curvature(grid, v), 0.0, 1e-9);
  }
  const double r = 0.5;
  const TriMesh cyl = make_open_cylinder(r, 2.0, 64, 40);
  for (auto v : cyl.vertices()) {
    if (cyl.is_boundary(v)) continue;
    EXPECT_NEAR(mean_curvature(cyl, v), 1.0 / (2.0 * r), 0.03 / (2.0 * r));
    EXPECT_NEAR(gaussian_curvature(cyl, v), 0.0, 1e-6);
  }
}

}  // namespace
}  // namespace sb::modeling::flow
