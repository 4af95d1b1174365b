// Sampled volumes: the file round trip, interpolation, depth, bad files named, and blending and
// drilling with a sampled sphere giving what the analytic sphere primitive gives.
#include "modeling/flow/sampled_volume.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <fstream>

#include "modeling/mesh/mesh_info.h"
#include "modeling/mesh/primitives.h"

namespace sb::modeling::flow {
namespace {
namespace fs = std::filesystem;

fs::path fresh_dir(const std::string& name) {
  const fs::path d =
      fs::temp_directory_path() / ("sb_volume_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

ImplicitPrimitive ball(const Eigen::Vector3d& c, double r) {
  ImplicitPrimitive p;
  p.kind = ImplicitPrimitive::Kind::kSphere;
  p.centre_m = c;
  p.radius_m = r;
  return p;
}

SampledVolume sampled(const ImplicitPrimitive& p, double h) {
  const Eigen::Vector3d margin = Eigen::Vector3d::Constant(bounding_radius(p) + 3 * h);
  return sample_volume([p](const Eigen::Vector3d& x) { return signed_distance(p, x); },
                       p.centre_m - margin, p.centre_m + margin, h);
}

TEST(SampledVolume, DepthFollowsTheSampledDistanceAndTheFileRoundTrips) {
  const ImplicitPrimitive p = ball({0.1, 0.0, -0.05}, 0.2);
  const SampledVolume v = sampled(p, 0.01);
  // Near the surface (where the flow stops) the depth is the distance; deep inside it is only
  // positive (the centre of a distance field has no gradient to divide by).
  for (const Eigen::Vector3d& x : {Eigen::Vector3d(0.28, 0.0, -0.05), Eigen::Vector3d(0.2, 0.15, -0.05),
                                   Eigen::Vector3d(0.1, -0.215, -0.05), Eigen::Vector3d(0.1, 0.0, 0.17)}) {
    EXPECT_NEAR(v.depth_m(x), -signed_distance(p, x), 0.002) << x.transpose();
  }
  EXPECT_GT(v.depth_m(p.centre_m), 0.1);
  EXPECT_LT(v.depth_m({5.0, 0.0, 0.0}), 0.0);  // outside the grid is outside
  const fs::path dir = fresh_dir("roundtrip");
  save_volume(v, dir / "ball.json");
  const SampledVolume back = load_volume(dir / "ball.json");
  EXPECT_EQ(back.dims, v.dims);
  EXPECT_EQ(back.values, v.values);
  EXPECT_EQ(back.origin_m, v.origin_m);
  // "above" flips the inside: a density that is high inside.
  SampledVolume density = v;
  for (float& s : density.values) s = -s;
  density.inside_below = false;
  EXPECT_NEAR(density.depth_m({0.2, 0.05, 0.0}), v.depth_m({0.2, 0.05, 0.0}), 1e-9);
  fs::remove_all(dir);
}

TEST(SampledVolume, BadFilesAreRefusedNamingTheField) {
  const fs::path dir = fresh_dir("bad");
  const auto expect_error = [&](const std::string& text, const std::string& want) {
    std::ofstream(dir / "v.json") << text;
    try {
      load_volume(dir / "v.json");
      FAIL() << "expected an error for " << text;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(want), std::string::npos) << e.what();
    }
  };
  const std::string head =
      R"({"format": "sculptbench-volume", "version": 1, "origin_m": [0, 0, 0], "spacing_m": 0.1, )";
  expect_error(R"({"format": "other"})", "format");
  expect_error(head + R"("dims": [2, 2], "values": []})", "dims");
  expect_error(head + R"("dims": [2, 2, 1], "values": []})", "dims[2]");
  expect_error(head + R"("dims": [2, 2, 2], "values": [1, 2, 3]})", "values");
  expect_error(head + R"("dims": [2, 2, 2], "values": [1, 2, 3, 4, 5, 6, 7, "x"]})", "values[7]");
  expect_error(head + R"("dims": [2, 2, 2], "data": "missing.raw"})", "data");
  std::ofstream(dir / "short.raw") << "abcd";
  expect_error(head + R"("dims": [2, 2, 2], "data": "short.raw"})", "32 bytes");
  expect_error(head + R"("dims": [2, 2, 2], "inside": "left", "values": [1,1,1,1,1,1,1,1]})",
               "inside");
  expect_error(R"({"format": "sculptbench-volume", "version": 1, "dims": [2, 2, 2],
                   "origin_m": [0, 0, 0], "spacing_m": -1, "values": [1,1,1,1,1,1,1,1]})",
               "spacing_m");
  fs::remove_all(dir);
}

// The sampled sphere (1 cm samples) changes the mesh as the analytic sphere does.
TEST(SampledVolume, BlendAndDrillMatchTheAnalyticPrimitive) {
  const TriMesh start = make_icosphere(0.3, 4);
  const double v0 = compute_mesh_info(start).volume.value();
  const ImplicitPrimitive p = ball({0.0, 0.3, 0.0}, 0.12);
  const SampledVolume v = sampled(p, 0.01);
  FlowParams fp;
  double mean_edge = 0.0;
  for (auto e : start.edges()) mean_edge += start.calc_edge_length(e);
  mean_edge /= static_cast<double>(start.n_edges());
  fp.remesh.min_edge_m = 0.5 * mean_edge;
  fp.remesh.max_edge_m = 1.5 * mean_edge;
  fp.rest_speed_m_per_s = 1e-6 * mean_edge;
  ShapeFlowParams sf;
  sf.speed_m_per_s = 5.0 * mean_edge;
  for (const PrimitiveOp op : {PrimitiveOp::kBlend, PrimitiveOp::kDrill}) {
    TriMesh a = start;
    TriMesh b = start;
    MeshEditor ea(a);
    MeshEditor eb(b);
    ea.begin_change("analytic");
    apply_primitive(ea, p, op, sf, fp);
    ea.commit_change();
    eb.begin_change("sampled");
    const FlowRunReport r = apply_volume(eb, v, op, sf, fp);
    eb.commit_change();
    EXPECT_TRUE(r.at_rest);
    ea.collect_garbage();
    eb.collect_garbage();
    const auto ia = compute_mesh_info(a);
    const auto ib = compute_mesh_info(b);
    EXPECT_TRUE(ib.closed && ib.manifold);
    const double da = ia.volume.value() - v0;
    const double db = ib.volume.value() - v0;
    EXPECT_GT(op == PrimitiveOp::kBlend ? db : -db, 0.2 * std::abs(da));
    EXPECT_NEAR(db, da, 0.1 * std::abs(da)) << (op == PrimitiveOp::kBlend ? "blend" : "drill");
  }
}

}  // namespace
}  // namespace sb::modeling::flow
