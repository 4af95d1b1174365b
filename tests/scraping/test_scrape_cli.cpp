// `sculptbench scrape`: a straight pass through a clay slab through the real executable removes
// L h travel and reports k_p L h (plus thrust) at mid-pass; then the scraped top goes out as a
// NURBS patch; `--tool sand` smooths a noisy slab and reports the pad's force; `--tool sweep`
// makes a cylinder from a circle and an open strip over a surface; bad requests exit 2.
#include <cmath>
#include <fstream>
#include <random>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "modeling/mesh/mesh_info.h"
#include "modeling/mesh/mesh_io.h"
#include "modeling/mesh/primitives.h"
#include "tests/app/cli_runner.h"

namespace sb::modeling {
namespace {

using sb::testing::fresh_dir;
using sb::testing::run_sculptbench;

std::string slab_file(const std::string& dir) {
  const std::string path = dir + "/slab.ply";
  write_mesh(make_box(Eigen::Vector3d(-0.1, -0.05, -0.1), Eigen::Vector3d(0.1, 0.0, 0.1), 40),
             path);
  return path;
}

TEST(ScrapeCommand, AStraightPassRemovesItsVolumeAndReportsTheCuttingForce) {
  const std::string dir = fresh_dir("scrape_cli");
  const std::string in = slab_file(dir);
  const std::string out = dir + "/scraped.ply";
  const auto r =
      run_sculptbench({"--json", "scrape", in, out, "--pass", "0,-0.004,-0.05;0,-0.004,0.05",
                       "--width", "0.04", "--clay", "medium_oil_clay"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_TRUE(j["closed"].get<bool>() && j["manifold"].get<bool>());
  const auto& pass = j["passes"][0];
  const double want_volume = 0.04 * 0.004 * 0.1;
  EXPECT_NEAR(pass["removed_m3"].get<double>(), want_volume, 0.15 * want_volume);
  // Medium oil clay: k_p = 1.5e5 Pa, thrust 0.3 of the cutting force (cutting_force.cpp presets).
  const double cutting = 1.5e5 * 0.04 * 0.004;
  EXPECT_NEAR(pass["force_n"].get<double>(), cutting * std::sqrt(1.0 + 0.3 * 0.3), 0.15 * cutting);
  // A centred cut: the hands share it.
  EXPECT_NEAR(pass["left_hand_n"].get<double>(), pass["right_hand_n"].get<double>(), 0.1 * cutting);
  const auto info = compute_mesh_info(read_mesh(out));
  EXPECT_TRUE(info.closed && info.manifold);
}

// An arc rake right through the buck, in at one end face and out at the other, as the demo
// scrapes it: no zero-area face is left. Where the cut met the end faces the remover left pairs
// of coincident vertices (210 zero-area needles after one pass), whose collapse the mutation
// layer refused for the degenerate faces around them.
TEST(ScrapeCommand, APassThroughTheEndFacesLeavesNoDegenerateFace) {
  const std::string dir = fresh_dir("scrape_cli_ends");
  const std::string in = dir + "/buck.ply";
  write_mesh(make_box(Eigen::Vector3d(-0.1, -0.05, -0.1), Eigen::Vector3d(0.1, 0.0, 0.1), 48), in,
             {.binary = true});
  const std::string out = dir + "/scraped.om";
  const auto r = run_sculptbench({"--json", "scrape", in, out, "--width", "0.05", "--sagitta",
                                  "0.006", "--pass", "0,-0.002,-0.12;0,-0.002,0.12"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_TRUE(j["closed"].get<bool>() && j["manifold"].get<bool>());
  EXPECT_EQ(j["degenerate_faces"].get<int>(), 0);
  EXPECT_EQ(j["passes"][0]["degenerate_faces_left"].get<int>(), 0);
  const auto info = compute_mesh_info(read_mesh(out));
  EXPECT_EQ(info.degenerate_faces, 0U);
  EXPECT_TRUE(info.closed && info.manifold);
  EXPECT_EQ(info.genus.value_or(-1), 0);
}

TEST(ScrapeCommand, BadRequestsExitWithTwo) {
  const std::string dir = fresh_dir("scrape_cli_bad");
  const std::string in = slab_file(dir);
  const std::string out = dir + "/x.ply";
  const std::vector<std::vector<std::string>> bad = {
      {"scrape", in, out},                             // no pass
      {"scrape", in, out, "--pass", "0,0,0"},          // one point
      {"scrape", in, out, "--pass", "0,0,0;0,0.1,0"},  // along the blade
      {"scrape", in, out, "--pass", "0,0,x;0,0,1"},
      {"scrape", in, out, "--pass", "0,0,0;0,0,1", "--clay", "butter"},
      {"scrape", in, out, "--pass", "0,0,0;0,0,1", "--rake", dir + "/missing.json"},
      {"scrape", in, out, "--pass", "0,0,0;0,0,1", "--width", "-1"},
      {"scrape", dir + "/missing.ply", out, "--pass", "0,0,0;0,0,1"},
      // Requests that hung or ate memory without end: a pass 2e30 m long (more sub-steps than
      // a pass may have; each of the capped ones walked its ball's cells, 2^21 a side), edges a
      // billionth of a metre, a rake template that is a folder or nested 100000 deep.
      {"scrape", in, out, "--pass", "0,-0.002,-1e30;0,-0.002,1e30"},
      {"scrape", in, out, "--pass", "0,0,0;0,0,1", "--max-edge", "1e-9"},
      {"scrape", in, out, "--pass", "0,0,0;0,0,1", "--rake", dir},
      {"scrape", in, out, "--pass", "0,0,0;0,0,1", "--rake", dir + "/deep.json"},
      // A pass whose length overflows to infinity slipped past the sub-step check as a no-op
      // with exit code 0, and a negative --max-edge was taken as the default.
      {"scrape", in, out, "--pass", "1e308,0,0;-1e308,0,0"},
      {"scrape", in, out, "--pass", "0,0,0;0,0,1", "--max-edge", "-1"},
  };
  std::ofstream(dir + "/deep.json") << std::string(100000, '[') << std::string(100000, ']');
  for (const auto& args : bad) {
    const auto r = run_sculptbench(args);
    EXPECT_EQ(r.exit_code, 2) << (args.size() > 4 ? args[4] : args[1]) << ": " << r.err;
    EXPECT_FALSE(r.err.empty());
  }
}

std::string noisy_slab_file(const std::string& dir) {
  TriMesh mesh =
      make_box(Eigen::Vector3d(-0.05, -0.02, -0.05), Eigen::Vector3d(0.05, 0.0, 0.05), 50);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> uni(-0.0005, 0.0005);
  for (auto v : mesh.vertices()) {
    auto p = mesh.point(v);
    if (p[1] == 0.0 && std::abs(p[0]) < 0.049 && std::abs(p[2]) < 0.049) {
      p[1] += uni(rng);
      mesh.set_point(v, p);
    }
  }
  const std::string path = dir + "/noisy.ply";
  write_mesh(mesh, path);
  return path;
}

TEST(ScrapeCommand, SandingSmoothsANoisySlabAndReportsThePadsForce) {
  const std::string dir = fresh_dir("scrape_cli_sand");
  const std::string in = noisy_slab_file(dir);
  const std::string out = dir + "/sanded.ply";
  const auto r = run_sculptbench({"--json", "scrape", in, out, "--tool", "sand", "--pass",
                                  "-0.02,0,0;0.02,0,0", "--pass", "0.02,0,0;-0.02,0,0", "--force",
                                  "10", "--pad-radius", "0.02"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["tool"], "sand");
  EXPECT_TRUE(j["closed"].get<bool>() && j["manifold"].get<bool>());
  ASSERT_EQ(j["passes"].size(), 2u);
  for (const auto& pass : j["passes"]) {
    EXPECT_LT(pass["roughness_after_m"].get<double>(),
              0.9 * pass["roughness_before_m"].get<double>());
    EXPECT_GE(pass["removed_m3"].get<double>(), 0.0);
    EXPECT_TRUE(pass["in_contact"].get<bool>());
    // Sliding well above the regularisation speed: mu = 0.6 of the normal force.
    EXPECT_NEAR(pass["friction_n"].get<double>(), 0.6 * pass["normal_force_n"].get<double>(),
                1e-6 * pass["normal_force_n"].get<double>());
  }
  EXPECT_GT(j["passes"][0]["removed_m3"].get<double>(), 0.0);
  const auto info = compute_mesh_info(read_mesh(out));
  EXPECT_TRUE(info.closed && info.manifold);
}

TEST(ScrapeCommand, SweepsMakeACylinderAndAStripOverASurface) {
  const std::string dir = fresh_dir("scrape_cli_sweep");
  const std::string in = slab_file(dir);
  const std::string out = dir + "/cylinder.ply";
  auto r = run_sculptbench({"--json", "scrape", in, out, "--tool", "sweep", "--pass",
                            "0,0,0;0,0,0.05;0,0,0.1", "--profile", "circle:0.01:64", "--rule",
                            "constant"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["rule"], "constant");
  EXPECT_TRUE(j["closed"].get<bool>() && j["manifold"].get<bool>());
  const double polygon = 0.5 * 64 * 0.01 * 0.01 * std::sin(2.0 * 3.14159265358979323846 / 64);
  EXPECT_NEAR(j["volume_m3"].get<double>(), polygon * 0.1, 1e-12);
  const auto cylinder = compute_mesh_info(read_mesh(out));
  EXPECT_TRUE(cylinder.closed && cylinder.manifold && cylinder.outward_oriented);

  // An open blade profile riding over a sphere, its up axis the surface's normal.
  const std::string sphere = dir + "/sphere.ply";
  write_mesh(make_icosphere(0.05, 3), sphere);
  std::string path;
  for (int i = 0; i <= 20; ++i) {
    const double t = -0.6 + 1.2 * i / 20.0;
    path += (i ? ";" : "") + std::to_string(0.051 * std::sin(t)) + "," +
            std::to_string(0.051 * std::cos(t)) + ",0";
  }
  const std::string strip = dir + "/strip.obj";
  r = run_sculptbench({"--json", "scrape", sphere, strip, "--tool", "sweep", "--pass", path,
                       "--profile", "-0.01,0;0,0.002;0.01,0", "--rule", "surface", "--up",
                       "0,1,0"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  j = nlohmann::json::parse(r.out);
  EXPECT_TRUE(j["manifold"].get<bool>());
  EXPECT_FALSE(j["closed"].get<bool>());
  EXPECT_EQ(j["boundary_loops"].get<int>(), 1);
  EXPECT_EQ(compute_mesh_info(read_mesh(strip)).faces, 20u * 2u * 2u);
}

TEST(ScrapeCommand, BadSandAndSweepRequestsExitWithTwo) {
  const std::string dir = fresh_dir("scrape_cli_bad_tools");
  const std::string in = slab_file(dir);
  const std::string out = dir + "/x.ply";
  const std::string line = "0,0,0;0,0,0.1";
  const std::vector<std::vector<std::string>> bad = {
      {"scrape", in, out, "--pass", line, "--tool", "chisel"},
      {"scrape", in, out, "--pass", line, "--tool", "sand", "--force", "-1"},
      {"scrape", in, out, "--pass", line, "--tool", "sand", "--pad-radius", "0"},
      {"scrape", in, out, "--pass", "0,0,0;0,0.1,0", "--tool", "sand"},
      {"scrape", in, out, "--pass", line, "--tool", "sweep", "--rule", "spiral"},
      {"scrape", in, out, "--pass", line, "--tool", "sweep", "--profile", "circle:-1"},
      {"scrape", in, out, "--pass", line, "--tool", "sweep", "--profile", "circle:x"},
      {"scrape", in, out, "--pass", line, "--tool", "sweep", "--profile", "0,0"},
      {"scrape", in, out, "--pass", line, "--tool", "sweep", "--profile", "0,0;1,0;2,0",
       "--closed"},
      {"scrape", in, out, "--pass", "0,0,0", "--tool", "sweep"},
      {"scrape", in, out, "--pass", line, "--pass", line, "--tool", "sweep"},
      {"scrape", in, out, "--pass", line, "--tool", "sweep", "--rule", "constant_axis", "--axis",
       "0,0,0"},
      {"scrape", in, out, "--pass", "0,0,0;0,0.1,0", "--tool", "sweep"},
      {"scrape", in, out, "--pass", line, "--tool", "sweep", "--profile", "circle:0.01:100000000"},
  };
  for (const auto& args : bad) {
    const auto r = run_sculptbench(args);
    std::string cmd;
    for (const auto& a : args)
      cmd += a + " ";
    EXPECT_EQ(r.exit_code, 2) << cmd << ": " << r.err;
    EXPECT_FALSE(r.err.empty()) << cmd;
  }
}

}  // namespace
}  // namespace sb::modeling
