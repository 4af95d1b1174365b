// Distance-field editing: force laws, stroke sampling, emboss and engrave onto a stroke's shape,
// pressure widening the stroke, locality.
#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include "modeling/flow/strokes.h"
#include "modeling/mesh/primitives.h"
#include "tests/flow/flow_test_util.h"

namespace sb::modeling::flow {
namespace {

using testing::compacted_info;
using testing::connectivity_consistent;

TEST(StrokeForces, CompressiveForceOnlyWhenInside) {
  const Eigen::Vector3d p(0, 0, 0), n(0, 1, 0);
  EXPECT_EQ(compressive_force(1000.0, {0, 0.01, 0}, p, n), Eigen::Vector3d::Zero());
  EXPECT_EQ(compressive_force(1000.0, {0.3, 0.0, 0}, p, n), Eigen::Vector3d::Zero());
  const Eigen::Vector3d f = compressive_force(1000.0, {0.2, -0.01, 0}, p, n);
  EXPECT_TRUE(f.isApprox(Eigen::Vector3d(0, -10.0, 0)));  // into the surface; the user feels +10
}

TEST(StrokeForces, FrictionOpposesTangentialMotion) {
  const Eigen::Vector3d n(0, 1, 0), fn(0, -10, 0);
  const Eigen::Vector3d v(0.3, -0.2, 0.4);
  const Eigen::Vector3d f = friction_force(0.5, fn, v, n);
  EXPECT_NEAR(f.norm(), 5.0, 1e-12);   // mu |f_n|
  EXPECT_NEAR(f.dot(n), 0.0, 1e-12);   // tangential
  EXPECT_LT(f.dot(Eigen::Vector3d(0.3, 0, 0.4)), 0.0);
  EXPECT_TRUE(f.normalized().isApprox(-Eigen::Vector3d(0.3, 0, 0.4).normalized()));
  EXPECT_EQ(friction_force(0.5, fn, {0, -1, 0}, n), Eigen::Vector3d::Zero());  // no tangential
  EXPECT_EQ(friction_force(0.5, Eigen::Vector3d::Zero(), v, n).norm(), 0.0);   // no contact
}

TEST(Strokes, SamplingSpacingAndPressure) {
  StrokeParams p;
  p.radius_m = 0.02;
  p.spacing_fraction = 0.5;
  const auto blobs = sample_stroke({{0, 0, 0}, {0.1, 0, 0}}, {0.0, 4.0}, p);
  ASSERT_EQ(blobs.size(), 11U);  // every 0.01 m over 0.1 m, both ends
  for (std::size_t i = 1; i < blobs.size(); ++i) {
    EXPECT_NEAR((blobs[i].centre_m - blobs[i - 1].centre_m).norm(), 0.01, 1e-12);
    EXPECT_GT(blobs[i].strength, blobs[i - 1].strength);  // pressure rises along the stroke
  }
  EXPECT_DOUBLE_EQ(blobs.front().strength, 1.0);
  EXPECT_DOUBLE_EQ(blobs.back().strength, 5.0);
  EXPECT_THROW(sample_stroke({{0, 0, 0}, {1, 0, 0}}, {1.0}, p), std::invalid_argument);
  EXPECT_THROW(sample_stroke({}, {}, p), std::invalid_argument);
  p.iso = 2.0;
  EXPECT_THROW(sample_stroke({{0, 0, 0}}, {}, p), std::invalid_argument);
}

struct StrokeResult {
  double max_height = 0, min_height = 0;
  std::size_t raised = 0;
  bool at_rest = false;
  double shape_height = 0;
  double width = 0;        // across the stroke's middle: the raised (or lowered) band
  double shape_width = 0;  // the stroke shape's own width there, in the plane
};

StrokeResult stroke_on_grid(StrokeMode mode, double pressure_n, double smoothing) {
  TriMesh mesh = make_grid(0, 1, 0, 1, 40, 40);
  const TriMesh original = mesh;
  MeshEditor ed(mesh);
  StrokeParams sp;
  sp.radius_m = 0.05;
  const auto blobs = sample_stroke({{0.35, 0, 0.5}, {0.65, 0, 0.5}},
                                   {pressure_n, pressure_n}, sp);
  const BlobField field(blobs, sp.iso);
  FlowParams fp;
  fp.remesh.max_edge_m = 0.04;
  fp.remesh.min_edge_m = 0.012;
  fp.rest_speed_m_per_s = 1e-5;
  ShapeFlowParams sf;
  sf.speed_m_per_s = 0.2;
  sf.smoothing_m2_per_s = smoothing;
  ed.begin_change("stroke");
  const auto run = apply_stroke(ed, field, mode, sf, fp, 20000);
  ed.commit_change();
  StrokeResult r;
  r.at_rest = run.at_rest;
  for (auto v : mesh.vertices()) {
    const Eigen::Vector3d p = ed.point(v);
    r.max_height = std::max(r.max_height, p.y());
    r.min_height = std::min(r.min_height, p.y());
    r.raised += std::abs(p.y()) > 1e-3 ? 1 : 0;
    if (std::abs(p.x() - 0.5) < 0.03 && std::abs(p.y()) > 1e-3) {
      r.width = std::max(r.width, 2.0 * std::abs(p.z() - 0.5));
    }
    // The front reached the stroke's shape: no vertex is left inside it (emboss: above the
    // plane; engrave: below it) beyond the ramp's residual.
    if (smoothing == 0.0) {
      EXPECT_LT(field.value(p), sp.iso + 0.02) << p.transpose();
    }
  }
  // The top (bottom) of the shape over the stroke's middle: where I(0.5, y, 0.5) = iso.
  double lo = 0.0, hi = 0.5;
  for (int i = 0; i < 60; ++i) {
    const double mid = 0.5 * (lo + hi);
    (field.value({0.5, mid, 0.5}) > sp.iso ? lo : hi) = mid;
  }
  r.shape_height = lo;
  lo = 0.0;
  hi = 0.5;
  for (int i = 0; i < 60; ++i) {  // where I(0.5, 0, z) = iso, across the stroke
    const double mid = 0.5 * (lo + hi);
    (field.value({0.5, 0.0, 0.5 + mid}) > sp.iso ? lo : hi) = mid;
  }
  r.shape_width = 2.0 * lo;
  for (auto v : original.vertices()) {
    const Eigen::Vector3d p = to_eigen(original.point(v));
    if (field.value(p) < 1e-6) {
      EXPECT_EQ(mesh.point(v), original.point(v));
    }
  }
  EXPECT_TRUE(connectivity_consistent(mesh));
  const auto info = compacted_info(mesh);
  EXPECT_TRUE(info.manifold);
  EXPECT_EQ(info.boundary_loops, 1U);
  return r;
}

// A stroke needing more than kMaxStrokeBlobs blobs is refused with its length and spacing, and
// the count is exact enough that a stroke just within it samples.
TEST(Strokes, AStrokeOfTooManyBlobsIsRefused) {
  StrokeParams p;
  p.radius_m = 0.01;  // a blob every 5 mm
  const double fits = 0.005 * static_cast<double>(kMaxStrokeBlobs - 10);
  EXPECT_LE(sample_stroke({Eigen::Vector3d::Zero(), Eigen::Vector3d(fits, 0, 0)}, {}, p).size(),
            kMaxStrokeBlobs);
  try {
    sample_stroke({Eigen::Vector3d::Zero(), Eigen::Vector3d(2.0 * fits, 0, 0),
                   Eigen::Vector3d(2.0 * fits, 1e6, 0)},
                  {}, p);
    ADD_FAILURE() << "accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("1.0002e+06 m long with a blob every 0.005 m"),
              std::string::npos)
        << e.what();
  }
  EXPECT_THROW(sample_stroke({Eigen::Vector3d::Zero(),
                              Eigen::Vector3d(std::numeric_limits<double>::max(), 0, 0),
                              Eigen::Vector3d(-std::numeric_limits<double>::max(), 0, 0)},
                             {}, p),
               std::invalid_argument);
}

TEST(Strokes, EmbossGrowsOutwardOntoTheStrokeShape) {
  const auto r = stroke_on_grid(StrokeMode::kEmboss, 0.0, 0.0);
  EXPECT_TRUE(r.at_rest);
  EXPECT_NEAR(r.max_height, r.shape_height, 0.02 * r.shape_height);
  EXPECT_GT(r.max_height, 0.05);
  EXPECT_GE(r.min_height, 0.0);
  EXPECT_GT(r.raised, 20U);
}

TEST(Strokes, EngraveCutsInward) {
  const auto r = stroke_on_grid(StrokeMode::kEngrave, 0.0, 0.0);
  EXPECT_TRUE(r.at_rest);
  EXPECT_NEAR(r.min_height, -r.shape_height, 0.02 * r.shape_height);
  EXPECT_LT(r.min_height, -0.05);
  EXPECT_LE(r.max_height, 0.0);
}

TEST(Strokes, PressingHarderMakesAWiderTallerStrokeAndSmoothingKeepsItValid) {
  const auto light = stroke_on_grid(StrokeMode::kEmboss, 0.0, 0.0);
  const auto hard = stroke_on_grid(StrokeMode::kEmboss, 3.0, 0.0);
  EXPECT_GT(hard.max_height, light.max_height * 1.2);
  EXPECT_GT(hard.raised, light.raised);
  // The brush rule, measured across the stroke: the raised band is as wide as the stroke's
  // shape within half the longest edge (edges 0.012-0.04 m; the band's rim is where the last
  // raised vertex sits: measured 0.132 against 0.140 m light, 0.178 against 0.183 m hard), and
  // pressing harder (3 N: blobs 4x as strong) widens both by about 4.5 cm.
  EXPECT_GT(hard.shape_width, light.shape_width + 0.03);
  EXPECT_NEAR(light.width, light.shape_width, 0.02);
  EXPECT_NEAR(hard.width, hard.shape_width, 0.02);
  EXPECT_GT(hard.width, light.width + 0.03);
  const auto smooth = stroke_on_grid(StrokeMode::kEmboss, 0.0, 1e-4);
  EXPECT_TRUE(smooth.at_rest);
  EXPECT_GT(smooth.max_height, 0.04);
}

TEST(Strokes, ClosestSurfacePoint) {
  TriMesh mesh = make_grid(0, 1, 0, 1, 10, 10);
  MeshEditor ed(mesh);
  const auto sp = closest_surface_point(ed, {0.43, -0.2, 0.61});
  EXPECT_TRUE(sp.p_m.isApprox(Eigen::Vector3d(0.43, 0, 0.61), 1e-12));
  EXPECT_GT(sp.normal.y(), 0.999);
}

}  // namespace
}  // namespace sb::modeling::flow
