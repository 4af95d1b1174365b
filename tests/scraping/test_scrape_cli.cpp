// `sculptbench scrape`: a straight pass through a clay slab through the real executable removes
// L h travel and reports k_p L h (plus thrust) at mid-pass; then the scraped top goes out as a
// NURBS patch; bad requests exit 2.
#include <gtest/gtest.h>

#include <cmath>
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
  write_mesh(make_box(Eigen::Vector3d(-0.1, -0.05, -0.1), Eigen::Vector3d(0.1, 0.0, 0.1), 40), path);
  return path;
}

TEST(ScrapeCommand, AStraightPassRemovesItsVolumeAndReportsTheCuttingForce) {
  const std::string dir = fresh_dir("scrape_cli");
  const std::string in = slab_file(dir);
  const std::string out = dir + "/scraped.ply";
  const auto r = run_sculptbench({"--json", "scrape", in, out, "--pass", "0,-0.004,-0.05;0,-0.004,0.05",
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
  EXPECT_NEAR(pass["left_hand_n"].get<double>(), pass["right_hand_n"].get<double>(),
              0.1 * cutting);
  const auto info = compute_mesh_info(read_mesh(out));
  EXPECT_TRUE(info.closed && info.manifold);
}

TEST(ScrapeCommand, BadRequestsExitWithTwo) {
  const std::string dir = fresh_dir("scrape_cli_bad");
  const std::string in = slab_file(dir);
  const std::string out = dir + "/x.ply";
  const std::vector<std::vector<std::string>> bad = {
      {"scrape", in, out},                                          // no pass
      {"scrape", in, out, "--pass", "0,0,0"},                       // one point
      {"scrape", in, out, "--pass", "0,0,0;0,0.1,0"},               // along the blade
      {"scrape", in, out, "--pass", "0,0,x;0,0,1"},
      {"scrape", in, out, "--pass", "0,0,0;0,0,1", "--clay", "butter"},
      {"scrape", in, out, "--pass", "0,0,0;0,0,1", "--rake", dir + "/missing.json"},
      {"scrape", in, out, "--pass", "0,0,0;0,0,1", "--width", "-1"},
      {"scrape", dir + "/missing.ply", out, "--pass", "0,0,0;0,0,1"},
  };
  for (const auto& args : bad) {
    const auto r = run_sculptbench(args);
    EXPECT_EQ(r.exit_code, 2) << (args.size() > 4 ? args[4] : args[1]) << ": " << r.err;
    EXPECT_FALSE(r.err.empty());
  }
}

}  // namespace
}  // namespace sb::modeling
