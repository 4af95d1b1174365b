// `sculptbench nurbs`: a scraped-like patch to STEP and IGES through the real executable, the
// file's own deviation within the tolerance, and bad requests exit 2.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "modeling/mesh/mesh_io.h"
#include "modeling/mesh/primitives.h"
#include "tests/app/cli_runner.h"

namespace sb::modeling {
namespace {

using sb::testing::fresh_dir;
using sb::testing::run_sculptbench;

std::string patch_file(const std::string& dir) {
  TriMesh m = make_grid(-0.2, 0.2, -0.15, 0.15, 40, 30, 0.0);
  for (auto v : m.vertices()) {
    auto p = m.point(v);
    p[1] = 0.04 * std::cos(3.0 * p[2]) - 0.03 * p[0] * p[0];
    m.point(v) = p;
  }
  const std::string path = dir + "/patch.ply";
  write_mesh(m, path);
  return path;
}

TEST(NurbsCommand, WritesStepAndIgesWithinTheTolerance) {
  const std::string dir = fresh_dir("nurbs_cli");
  const std::string in = patch_file(dir);
  for (const std::string name : {"patch.step", "patch.igs"}) {
    const auto r = run_sculptbench(
        {"--json", "nurbs", in, "--out", dir + "/" + name, "--tolerance", "5e-5"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const auto j = nlohmann::json::parse(r.out);
    EXPECT_LE(j["max_deviation_m"].get<double>(), 5e-5);
    EXPECT_LE(j["file_max_deviation_m"].get<double>(), 5.05e-5);
    EXPECT_GT(j["checked_vertices"].get<int>(), 900);
    EXPECT_TRUE(std::filesystem::exists(dir + "/" + name));
  }
}

TEST(NurbsCommand, BadRequestsExitWithTwo) {
  const std::string dir = fresh_dir("nurbs_cli_bad");
  const std::string in = patch_file(dir);
  const std::vector<std::vector<std::string>> bad = {
      {"nurbs", in, "--out", dir + "/x.dxf"},
      {"nurbs", in, "--out", dir + "/x.step", "--tolerance", "0"},
      {"nurbs", in, "--out", dir + "/x.step", "--at", "0,0"},
      {"nurbs", in, "--out", dir + "/x.step", "--at", "0,0,0"},  // no --radius
      {"nurbs", in, "--out", dir + "/x.step", "--at", "9,9,9", "--radius", "0.01"},
      {"nurbs", dir + "/missing.ply", "--out", dir + "/x.step"},
  };
  for (const auto& args : bad) {
    const auto r = run_sculptbench(args);
    EXPECT_EQ(r.exit_code, 2) << args[3] << ": " << r.err;
    EXPECT_FALSE(r.err.empty());
  }
}

}  // namespace
}  // namespace sb::modeling
