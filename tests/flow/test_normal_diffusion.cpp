// Normal diffusion (seed 002, section 5.1): a box whose edges were rounded gets its creases back,
// flat regions do not move, nothing outside the region moves, undo is exact.
#include "modeling/flow/normal_diffusion.h"

#include <gtest/gtest.h>

#include <cmath>

#include "modeling/mesh/primitives.h"

namespace sb::modeling::flow {
namespace {

constexpr double kHalf = 0.1;

// Distance of p from the surface of the cube [-kHalf, kHalf]^3.
double box_distance(const Eigen::Vector3d& p) {
  const Eigen::Vector3d q = p.cwiseAbs() - Eigen::Vector3d::Constant(kHalf);
  const double outside = q.cwiseMax(0.0).norm();
  const double inside = std::min(q.maxCoeff(), 0.0);
  return std::abs(outside + inside);
}

// Umbrella smoothing of every vertex: rounds the cube's edges and corners.
void round_off(TriMesh& mesh, int iterations) {
  for (int it = 0; it < iterations; ++it) {
    std::vector<TriMesh::Point> next(mesh.n_vertices());
    for (auto v : mesh.vertices()) {
      TriMesh::Point sum(0, 0, 0);
      int n = 0;
      for (auto w : mesh.vv_range(v)) {
        sum += mesh.point(w);
        ++n;
      }
      next[static_cast<std::size_t>(v.idx())] = 0.5 * mesh.point(v) + 0.5 * sum / n;
    }
    for (auto v : mesh.vertices()) {
      mesh.point(v) = next[static_cast<std::size_t>(v.idx())];
    }
  }
}

// The largest angle between the normals of two faces sharing an edge, degrees.
double sharpest_dihedral_deg(const TriMesh& mesh) {
  double worst = 0.0;
  for (auto e : mesh.edges()) {
    if (mesh.is_boundary(e)) continue;
    const auto n0 = mesh.calc_face_normal(mesh.face_handle(mesh.halfedge_handle(e, 0)));
    const auto n1 = mesh.calc_face_normal(mesh.face_handle(mesh.halfedge_handle(e, 1)));
    const double c = std::clamp(static_cast<double>(OpenMesh::dot(n0, n1)), -1.0, 1.0);
    worst = std::max(worst, std::acos(c) * 180.0 / M_PI);
  }
  return worst;
}

double rms_box_error(const TriMesh& mesh) {
  double sum = 0.0;
  for (auto v : mesh.vertices()) {
    const auto p = mesh.point(v);
    const double d = box_distance(Eigen::Vector3d(p[0], p[1], p[2]));
    sum += d * d;
  }
  return std::sqrt(sum / static_cast<double>(mesh.n_vertices()));
}

TEST(NormalDiffusion, RecoversTheCreasesOfARoundedBox) {
  TriMesh mesh = make_box(Eigen::Vector3d::Constant(-kHalf), Eigen::Vector3d::Constant(kHalf), 12);
  round_off(mesh, 3);
  std::vector<TriMesh::Normal> rounded_normals;
  for (auto f : mesh.faces()) rounded_normals.push_back(mesh.calc_face_normal(f));
  const double rounded_error = rms_box_error(mesh);
  const double rounded_sharpness = sharpest_dihedral_deg(mesh);
  MeshEditor editor(mesh);
  std::vector<VertexHandle> all(mesh.vertices().begin(), mesh.vertices().end());
  editor.begin_change("sharpen");
  const NormalDiffusionReport r = diffuse_normals(editor, all);
  editor.commit_change();
  EXPECT_EQ(r.vertices, mesh.n_vertices());
  const double error = rms_box_error(mesh);
  const double sharpness = sharpest_dihedral_deg(mesh);
  RecordProperty("rounded_error_m", std::to_string(rounded_error));
  RecordProperty("sharpened_error_m", std::to_string(error));
  // The rounded strip turns back into a crease: some neighbouring faces meet at nearly the
  // cube's right angle again, and the surface is closer to the cube than before.
  EXPECT_GT(sharpness, rounded_sharpness + 15.0);
  EXPECT_GT(sharpness, 75.0) << "rounded " << rounded_sharpness;
  EXPECT_LT(error, 0.8 * rounded_error) << "rounded " << rounded_error;
  // No face turned over.
  for (auto f : mesh.faces()) {
    EXPECT_GT(OpenMesh::dot(mesh.calc_face_normal(f),
                            rounded_normals[static_cast<std::size_t>(f.idx())]),
              0.0);
  }
  // Undo is exact.
  ASSERT_TRUE(editor.undo());
  EXPECT_NEAR(rms_box_error(mesh), rounded_error, 0.0);
}

TEST(NormalDiffusion, FlatRegionsStayPutAndOutsideTheRegionNothingMoves) {
  TriMesh mesh = make_grid(-0.1, 0.1, -0.1, 0.1, 20, 20, 0.0);
  // A ridge across the middle of the plane, outside the region; the region is one flat corner.
  for (auto v : mesh.vertices()) {
    auto p = mesh.point(v);
    p[1] = std::max(0.0, 0.01 - 2.0 * std::abs(p[0]));
    mesh.point(v) = p;
  }
  const TriMesh before = mesh;
  MeshEditor editor(mesh);
  std::vector<VertexHandle> region;
  for (auto v : mesh.vertices()) {
    const auto p = mesh.point(v);
    if (p[0] > 0.04 && p[2] > 0.04) region.push_back(v);
  }
  ASSERT_GT(region.size(), 10U);
  editor.begin_change("sharpen");
  const NormalDiffusionReport r = diffuse_normals(editor, region);
  editor.commit_change();
  EXPECT_LT(r.max_move_m, 1e-12);
  std::vector<bool> in_region(mesh.n_vertices(), false);
  for (auto v : region) in_region[static_cast<std::size_t>(v.idx())] = true;
  for (auto v : mesh.vertices()) {
    if (in_region[static_cast<std::size_t>(v.idx())]) {
      EXPECT_LT((mesh.point(v) - before.point(v)).norm(), 1e-12);
    } else {
      EXPECT_EQ(mesh.point(v), before.point(v));  // bit-identical
    }
  }
}

TEST(NormalDiffusion, BadParametersAreRefused) {
  TriMesh mesh = make_icosphere(0.1, 1);
  MeshEditor editor(mesh);
  editor.begin_change("x");
  NormalDiffusionParams p;
  p.sigma = 0.0;
  EXPECT_THROW(diffuse_normals(editor, {}, p), std::invalid_argument);
  p = {};
  p.step = 1.5;
  EXPECT_THROW(diffuse_normals(editor, {}, p), std::invalid_argument);
  editor.commit_change();
}

}  // namespace
}  // namespace sb::modeling::flow
