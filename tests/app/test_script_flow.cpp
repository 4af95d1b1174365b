// `sculptbench script` with the surface-flow tools (script version 2): the `flow.tool` event
// switches between grab, emboss, engrave, blend and drill; bad tool parameters exit 2 naming the
// field; every example script runs through the force guard and leaves a valid manifold with the
// genus it implies.
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "cli_runner.h"

namespace sb::testing {
namespace {
namespace fs = std::filesystem;
using nlohmann::json;

json flow_script(const json& events) {
  return {{"format", "sculptbench-script"},
          {"version", 2},
          {"duration_s", 1.0},
          {"flow", {{"model", {{"sphere", {{"radius_m", 0.05}, {"subdivisions", 2}}}}}}},
          {"hands", {{"right", {{{"t_s", 0.0}, {"position_m", {0.0, 0.05, 0.2}}, {"posture", "open"}}}}}},
          {"events", events}};
}

std::pair<int, std::string> run(const json& script, const std::string& name) {
  const std::string dir = fresh_dir(name);
  const std::string path = (fs::path(dir) / "script.json").string();
  std::ofstream(path) << script.dump();
  const auto r = run_sculptbench({"script", path, "--out", (fs::path(dir) / "out").string()});
  return {r.exit_code, r.err};
}

json tool_event(const json& params) {
  return json::array({{{"t_s", 0.1}, {"name", "flow.tool"}, {"params", params}}});
}

TEST(ScriptFlowTool, BadToolParametersExit2NamingTheField) {
  const std::pair<json, std::string> cases[] = {
      {tool_event({{"tool", "chisel"}}), ".events[0].params.tool"},
      {tool_event(json::object()), ".events[0].params.tool"},
      {tool_event({{"tool", "emboss"}, {"blob_radius_m", -1}}), ".events[0].params.blob_radius_m"},
      {tool_event({{"tool", "emboss"}, {"radius_m", 0.01}}), ".events[0].params.radius_m"},
      {tool_event({{"tool", "engrave"}, {"friction", 5}}), ".events[0].params.friction"},
      {tool_event({{"tool", "drill"}}), ".events[0].params.primitive"},
      {tool_event({{"tool", "drill"}, {"primitive", "cone"}}), ".events[0].params.primitive"},
      {tool_event({{"tool", "drill"}, {"primitive", "cylinder"}, {"radius_m", 0.01}}),
       ".events[0].params.half_length_m"},
      {tool_event({{"tool", "blend"}, {"primitive", "torus"}, {"radius_m", 0.01},
                   {"minor_radius_m", 0.02}}),
       ".events[0].params.minor_radius_m"},
      {tool_event({{"tool", "blend"}, {"primitive", "box"}}), ".events[0].params.half_extent_m"},
      {tool_event({{"tool", "drill"}, {"primitive", "box"}, {"half_extent_m", {0.01, 0.01, 0.01}},
                   {"axis", {0, 0, 0}}}),
       ".events[0].params.axis"},
      {tool_event({{"tool", "blend"}, {"primitive", "sphere"}, {"radius_m", 0.01},
                   {"axis", "hand_w"}}),
       ".events[0].params.axis"},
      {tool_event({{"tool", "drill"}, {"primitive", "sphere"}, {"radius_m", 0.01},
                   {"merge", "yes"}}),
       ".events[0].params.merge"},
      {tool_event({{"tool", "grab"}, {"stiffness_n_per_m", 0}}),
       ".events[0].params.stiffness_n_per_m"},
  };
  int i = 0;
  for (const auto& [events, field] : cases) {
    const auto [code, err] = run(flow_script(events), "flow_tool_bad_" + std::to_string(i++));
    EXPECT_EQ(code, 2) << events.dump();
    EXPECT_NE(err.find(field), std::string::npos) << field << ": " << err;
  }
  // A flow.tool event without a flow object.
  json s = flow_script(tool_event({{"tool", "grab"}}));
  s.erase("flow");
  const auto [code, err] = run(s, "flow_tool_no_flow");
  EXPECT_EQ(code, 2);
  EXPECT_NE(err.find(".events[0].name"), std::string::npos) << err;
}

TEST(ScriptFlowTool, AValidToolSwitchRuns) {
  const auto [code, err] = run(
      flow_script(tool_event({{"tool", "drill"}, {"primitive", "cylinder"}, {"radius_m", 0.01},
                              {"half_length_m", 0.1}, {"axis", "hand_z"}})),
      "flow_tool_ok");
  EXPECT_EQ(code, 0) << err;
}

struct Example {
  const char* file;
  long genus;
  const char* count;  // the summary's count of the example's main operation
  int operations;
};

class ScriptFlowExample : public ::testing::TestWithParam<Example> {};

TEST_P(ScriptFlowExample, RunsThroughTheGuardToAValidManifoldOfItsGenus) {
  const Example& ex = GetParam();
  const std::string out = fresh_dir(std::string("flow_example_") + ex.file);
  const std::string path = (fs::path(SB_SOURCE_DIR) / "examples" / "scripts" / ex.file).string();
  // With the demo's calibration, for which the examples are authored.
  const auto r = run_sculptbench({"script", path, "--calibration", demo_calibration(), "--out", out, "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json summary = json::parse(r.out);
  const json& flow = summary.at("flow");
  EXPECT_TRUE(flow.at("manifold").get<bool>()) << flow.dump();
  EXPECT_TRUE(flow.at("closed").get<bool>()) << flow.dump();
  EXPECT_EQ(flow.at("components").get<int>(), 1) << flow.dump();
  EXPECT_EQ(flow.at("genus").get<long>(), ex.genus) << flow.dump();
  EXPECT_EQ(flow.at(ex.count).get<int>(), ex.operations) << flow.dump();
  const json& right = summary.at("hands").at("right");
  EXPECT_EQ(right.at("trip_faults").get<std::string>(), "none") << right.dump();
  EXPECT_LE(right.at("max_force_n").get<double>(), 40.0);
  EXPECT_TRUE(fs::exists(fs::path(out) / "flow_mesh.ply"));
}

INSTANTIATE_TEST_SUITE_P(
    Examples, ScriptFlowExample,
    ::testing::Values(Example{"flow-head.json", 0, "grabs", 3},
                      Example{"flow-cup.json", 1, "blends", 2},
                      Example{"flow-head-eyes.json", 2, "drills", 2},
                      Example{"flow-starfish.json", 0, "embosses", 5},
                      Example{"flow-bunny-bank.json", 0, "drills", 1}),
    [](const ::testing::TestParamInfo<Example>& p) {
      std::string n = p.param.file;
      n = n.substr(5, n.size() - 10);  // flow-NAME.json
      for (char& ch : n) {
        if (ch == '-') ch = '_';
      }
      return n;
    });

}  // namespace
}  // namespace sb::testing
