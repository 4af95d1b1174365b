// `sculptbench flow`: every operation end to end through the real executable, and bad
// parameters exit with code 2.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "modeling/mesh/mesh_info.h"
#include "modeling/mesh/mesh_io.h"
#include "modeling/mesh/primitives.h"
#include "tests/app/cli_runner.h"

namespace sb::modeling {
namespace {

using sb::testing::fresh_dir;
using sb::testing::run_sculptbench;

std::string sphere_file(const std::string& dir) {
  const std::string path = dir + "/sphere.obj";
  write_mesh(make_icosphere(1.0, 3), path);
  return path;
}

TEST(FlowCommand, EveryOperationWritesAValidMesh) {
  const std::string dir = fresh_dir("flow_cmd_ops");
  const std::string in = sphere_file(dir);
  const double volume0 = compute_mesh_info(read_mesh(in)).volume.value();
  struct Case {
    std::vector<std::string> args;
    int volume_sign;  // +1 grows, -1 shrinks
  };
  const std::vector<Case> cases = {
      {{"--op", "grab", "--at", "0,1,0", "--to", "0,1.2,0", "--radius", "0.4"}, +1},
      {{"--op", "grab", "--at", "0,1,0", "--to", "0,0.85,0", "--radius", "0.4"}, -1},
      {{"--op", "emboss", "--stroke", "-0.2,1,0;0.2,1,0", "--blob-radius", "0.15"}, +1},
      {{"--op", "engrave", "--stroke", "-0.2,1,0;0.2,1,0", "--blob-radius", "0.15"}, -1},
      {{"--op", "blend", "--primitive", "sphere", "--centre", "0,1,0", "--radius", "0.4"}, +1},
      {{"--op", "drill", "--primitive", "cylinder", "--centre", "0,1,0", "--radius", "0.25",
        "--half-length", "0.4"}, -1},
      {{"--op", "smooth", "--at", "0,1,0", "--radius", "0.5", "--time", "0.01"}, -1},
  };
  int i = 0;
  for (const auto& c : cases) {
    const std::string out = dir + "/out" + std::to_string(i++) + ".ply";
    std::vector<std::string> args = {"--json", "flow", in, out};
    args.insert(args.end(), c.args.begin(), c.args.end());
    const auto r = run_sculptbench(args);
    ASSERT_EQ(r.exit_code, 0) << c.args[1] << ": " << r.err;
    EXPECT_NE(r.out.find("\"manifold\": true"), std::string::npos) << r.out;
    const auto info = compute_mesh_info(read_mesh(out));
    EXPECT_TRUE(info.closed && info.manifold) << c.args[1];
    EXPECT_EQ(info.genus.value_or(-1), 0) << c.args[1];
    const double dv = info.volume.value() - volume0;
    EXPECT_GT(c.volume_sign * dv, 1e-4) << c.args[1] << " volume change " << dv;
  }
}

TEST(FlowCommand, BadParametersExitWithTwo) {
  const std::string dir = fresh_dir("flow_cmd_bad");
  const std::string in = sphere_file(dir);
  const std::string out = dir + "/out.obj";
  const std::vector<std::vector<std::string>> bad = {
      {"flow", in, out, "--op", "twist"},
      {"flow", in, out, "--op", "grab", "--at", "0,1,0"},                 // no --to
      {"flow", in, out, "--op", "grab", "--at", "0,1", "--to", "0,1,0"},  // two numbers
      {"flow", in, out, "--op", "grab", "--at", "0,1,0", "--to", "0,x,0"},
      {"flow", in, out, "--op", "grab", "--at", "0,1,0", "--to", "0,2,0", "--radius", "-1"},
      {"flow", in, out, "--op", "emboss"},
      {"flow", in, out, "--op", "drill", "--primitive", "cone", "--centre", "0,1,0"},
      {"flow", in, out, "--op", "blend", "--primitive", "sphere", "--centre", "0,1,0"},
      {"flow", in, out, "--op", "smooth", "--at", "0,1,0"},
      {"flow", in, out, "--op", "smooth", "--at", "0,1,0", "--radius", "1", "--time", "1",
       "--edge-min", "0.2", "--edge-max", "0.3"},
      {"flow", in, dir + "/out.xyz", "--op", "grab", "--at", "0,1,0", "--to", "0,2,0"},
      {"flow", dir + "/missing.obj", out, "--op", "grab", "--at", "0,1,0", "--to", "0,2,0"},
  };
  for (const auto& args : bad) {
    const auto r = run_sculptbench(args);
    std::string joined;
    for (const auto& a : args) joined += a + " ";
    EXPECT_EQ(r.exit_code, 2) << joined << "\n" << r.err;
    EXPECT_FALSE(r.err.empty()) << joined;
  }
}

}  // namespace
}  // namespace sb::modeling
