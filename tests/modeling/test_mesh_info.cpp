// mesh-info figures on meshes built in code, with known answers.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "modeling/mesh/mesh_info.h"
#include "modeling/mesh/primitives.h"

namespace sb::modeling {
namespace {

TEST(MeshInfo, UnitCube) {
  const auto info = compute_mesh_info(make_box({0, 0, 0}, {1, 1, 1}, 3));
  EXPECT_TRUE(info.closed);
  EXPECT_TRUE(info.manifold);
  EXPECT_EQ(info.components, 1U);
  EXPECT_EQ(info.boundary_loops, 0U);
  EXPECT_EQ(info.euler_characteristic, 2);
  ASSERT_TRUE(info.genus.has_value());
  EXPECT_EQ(*info.genus, 0);
  EXPECT_NEAR(info.area, 6.0, 1e-12);
  ASSERT_TRUE(info.volume.has_value());
  EXPECT_NEAR(*info.volume, 1.0, 1e-12);
  EXPECT_TRUE(info.outward_oriented);
  EXPECT_EQ(info.bbox_min, Eigen::Vector3d(0, 0, 0));
  EXPECT_EQ(info.bbox_max, Eigen::Vector3d(1, 1, 1));
  EXPECT_NEAR(info.edge_length_min, 1.0 / 3.0, 1e-12);
  EXPECT_NEAR(info.edge_length_max, std::sqrt(2.0) / 3.0, 1e-12);
  EXPECT_EQ(info.degenerate_faces, 0U);
}

// A 1 x 1 x 1 box of 3 x 3 squares per face, each cut by one diagonal: 108 sides of 1/3 (24 per
// face, the 12 x 3 on the cube's edges shared by two faces) and 54 diagonals of sqrt(2)/3.
TEST(MeshInfo, MeanEdgeLengthOfTheCubeAndOfNothing) {
  const TriMesh cube = make_box({0, 0, 0}, {1, 1, 1}, 3);
  ASSERT_EQ(cube.n_edges(), 162U);
  const double mean = (108.0 / 3.0 + 54.0 * std::sqrt(2.0) / 3.0) / 162.0;
  EXPECT_NEAR(mean_edge_length(cube), mean, 1e-12);
  EXPECT_NEAR(compute_mesh_info(cube).edge_length_mean, mean, 1e-12);
  EXPECT_EQ(mean_edge_length(TriMesh{}), 0.0);
}

TEST(MeshInfo, FineIcosphereIsWithinOnePercentOfTheSphere) {
  const double r = 0.5;
  const auto info = compute_mesh_info(make_icosphere(r, 5));
  const double area = 4.0 * std::numbers::pi * r * r;
  const double volume = 4.0 / 3.0 * std::numbers::pi * r * r * r;
  EXPECT_NEAR(info.area, area, 0.01 * area);
  ASSERT_TRUE(info.volume.has_value());
  EXPECT_NEAR(*info.volume, volume, 0.01 * volume);
  EXPECT_LT(info.area, area);  // inscribed: always a little less
  EXPECT_EQ(*info.genus, 0);
  EXPECT_EQ(info.faces, 20U * 1024U);
  EXPECT_TRUE(info.outward_oriented);
}

TEST(MeshInfo, TorusHasGenusOne) {
  const auto info = compute_mesh_info(make_torus(1.0, 0.3, 48, 24));
  EXPECT_TRUE(info.closed);
  EXPECT_TRUE(info.manifold);
  EXPECT_EQ(info.euler_characteristic, 0);
  ASSERT_TRUE(info.genus.has_value());
  EXPECT_EQ(*info.genus, 1);
  EXPECT_TRUE(info.outward_oriented);
  const double volume = 2.0 * std::numbers::pi * std::numbers::pi * 1.0 * 0.3 * 0.3;
  EXPECT_NEAR(*info.volume, volume, 0.02 * volume);
}

TEST(MeshInfo, OpenCylinderHasTwoBoundaryLoopsAndNoVolume) {
  const auto info = compute_mesh_info(make_open_cylinder(0.5, 2.0, 32, 4));
  EXPECT_FALSE(info.closed);
  EXPECT_EQ(info.boundary_loops, 2U);
  EXPECT_FALSE(info.volume.has_value());
  EXPECT_FALSE(info.genus.has_value());
  EXPECT_TRUE(info.manifold);
  EXPECT_EQ(info.euler_characteristic, 0);
  EXPECT_EQ(info.components, 1U);
}

TEST(MeshInfo, TwoDisjointSpheresAreTwoComponents) {
  TriMesh m = make_icosphere(1.0, 2, {-3, 0, 0});
  append_mesh(m, make_icosphere(1.0, 2, {3, 0, 0}));
  const auto info = compute_mesh_info(m);
  EXPECT_EQ(info.components, 2U);
  EXPECT_EQ(info.euler_characteristic, 4);
  EXPECT_EQ(*info.genus, 0);  // genus sums over components: 0 + 0
  EXPECT_TRUE(info.closed);
}

TEST(MeshInfo, SphereAndTorusSumTheirGenus) {
  TriMesh m = make_torus(1.0, 0.3, 32, 16);
  append_mesh(m, make_torus(1.0, 0.3, 32, 16));
  append_mesh(m, make_icosphere(0.5, 1, {5, 0, 0}));
  const auto info = compute_mesh_info(m);
  EXPECT_EQ(info.components, 3U);
  EXPECT_EQ(*info.genus, 2);
}

TEST(MeshInfo, DroppedFacesMakeTheMeshNonManifold) {
  const auto info = compute_mesh_info(make_icosphere(1.0, 1), 3);
  EXPECT_FALSE(info.manifold);
  EXPECT_FALSE(info.genus.has_value());
}

TEST(MeshInfo, FlatGridIsOpenWithOneLoop) {
  const auto info = compute_mesh_info(make_grid(0, 2, 0, 1, 4, 2));
  EXPECT_EQ(info.boundary_loops, 1U);
  EXPECT_NEAR(info.area, 2.0, 1e-12);
  EXPECT_EQ(info.euler_characteristic, 1);
}

// A triangle folded back over its neighbour (a spike a scraping pass could leave): the box's
// 90-degree edges and a flat grid's are not folds; one vertex of a grid pushed through the
// plane past its neighbours turns some of its faces over.
TEST(MeshInfo, FoldedEdgesAreFacesTurnedBackOnEachOther) {
  EXPECT_EQ(compute_mesh_info(make_box({0, 0, 0}, {1, 1, 1}, 3)).folded_edges, 0U);
  TriMesh grid = make_grid(0, 4, 0, 4, 4, 4);
  EXPECT_EQ(compute_mesh_info(grid).folded_edges, 0U);
  // The interior vertex at x = z = 1 moved past its neighbour at x = 2: faces between them flip.
  for (const auto v : grid.vertices()) {
    const auto p = grid.point(v);
    if (p[0] == 1.0 && p[2] == 1.0) {
      grid.set_point(v, TriMesh::Point(2.6, p[1], 1.0));
    }
  }
  const MeshInfo folded = compute_mesh_info(grid);
  EXPECT_GT(folded.folded_edges, 0U);
  EXPECT_LT(folded.folded_edges, 8U);
}

}  // namespace
}  // namespace sb::modeling
