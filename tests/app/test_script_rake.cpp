// `sculptbench script` with the rake tool (script version 2): a rake held in both hands scrapes a
// clay buck through the haptic loop, the force guards and the session's history; the examples
// scrape a car-body section and a C-pillar-like surface; undo returns the exact mesh. The
// sanding pad (`sander`) smooths a roughly shaped buck; the surface-flow grab (`flow`) pulls and
// pushes a sphere into a head.
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "cli_runner.h"

namespace sb::testing {
namespace {
namespace fs = std::filesystem;
using nlohmann::json;

// A script whose hands pull a straight rake through a small clay box `passes` times (each pass
// 1 cm further right), then idle until 2.5 s per pass; `events` are appended.
json pass_script(int passes, int total_passes, const json& events) {
  json hands = {{"left", json::array()}, {"right", json::array()}};
  double t = 0.0;
  auto key = [&](double x, double y, double z) {
    hands["left"].push_back({{"t_s", t}, {"position_m", {x - 0.1, y, z}}, {"posture", "fist"}});
    hands["right"].push_back({{"t_s", t}, {"position_m", {x + 0.1, y, z}}, {"posture", "fist"}});
  };
  key(0.0, 0.03, 0.1);
  for (int i = 0; i < passes; ++i) {
    const double x = 0.01 * i;
    t += 0.4;
    key(x, 0.03, -0.06);
    t += 0.3;
    key(x, -0.006, -0.06);
    t += 1.0;
    key(x, -0.006, 0.08);
    t += 0.3;
    key(x, 0.03, 0.08);
  }
  t += 0.3;
  key(0.0, 0.03, 0.1);
  json e = json::array({{{"t_s", 0.05}, {"name", "haptics.arm"}}});
  for (const auto& x : events) {
    e.push_back(x);
  }
  return {{"format", "sculptbench-script"},
          {"version", 2},
          {"duration_s", 2.0 * total_passes + 1.0},
          {"rake",
           {{"clay", {{"box", {{"min_m", {-0.05, -0.03, -0.03}}, {"max_m", {0.05, 0.0, 0.05}}, {"cells", 20}}}}},
            {"material", "soft_oil_clay"},
            {"blade", {{"width_m", 0.04}}},
            {"geometry_rate_hz", 30},
            {"max_edge_m", 0.004}}},
          {"hands", hands},
          {"events", e}};
}

json run_script_json(const json& script, const std::string& name, std::string* out_dir = nullptr) {
  const std::string in = fresh_dir(name + "_in");
  const std::string out = fresh_dir(name);
  const std::string path = (fs::path(in) / "script.json").string();
  std::ofstream(path) << script.dump();
  const auto r = run_sculptbench({"script", path, "--out", out, "--json"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  if (out_dir != nullptr) {
    *out_dir = out;
  }
  return r.exit_code == 0 ? json::parse(r.out) : json();
}

TEST(ScriptRake, PassesScrapeTheClayAndTheHandsFeelItThroughTheGuards) {
  std::string out;
  const json summary = run_script_json(pass_script(2, 2, json::array()), "rake_two", &out);
  ASSERT_TRUE(summary.contains("rake")) << summary.dump();
  const json& rake = summary["rake"];
  EXPECT_EQ(rake.at("strokes").get<int>(), 2) << rake.dump();
  EXPECT_TRUE(rake.at("closed").get<bool>());
  EXPECT_TRUE(rake.at("manifold").get<bool>());
  EXPECT_EQ(rake.at("genus").get<int>(), 0);
  // Two passes of a 4 cm blade about 6 mm deep (less what the arms give) over 8 cm of clay.
  EXPECT_GT(rake.at("removed_m3").get<double>(), 2 * 0.04 * 0.002 * 0.08);
  EXPECT_LT(rake.at("removed_m3").get<double>(), 2 * 0.04 * 0.02 * 0.08);
  EXPECT_TRUE(fs::exists(fs::path(out) / "rake_mesh.ply"));
  // Both hands felt the clay, within the guards' limits.
  for (const char* h : {"left", "right"}) {
    const double f = summary.at("hands").at(h).at("max_force_n").get<double>();
    EXPECT_GT(f, 1.0) << h;
    EXPECT_LE(f, 40.0) << h;
    EXPECT_EQ(summary.at("hands").at(h).at("trip_faults").get<std::string>(), "none") << h;
  }
  EXPECT_EQ(summary.at("history").at("operations").size(), 2U);
}

TEST(ScriptRake, TheSeedsSphericalJointSetUpScrapesToo) {
  json script = pass_script(2, 2, json::array());
  script["rake"]["hold"] = "joints";
  const json summary = run_script_json(script, "rake_joints");
  ASSERT_TRUE(summary.contains("rake")) << summary.dump();
  const json& rake = summary["rake"];
  EXPECT_EQ(rake.at("strokes").get<int>(), 2) << rake.dump();
  EXPECT_TRUE(rake.at("closed").get<bool>());
  EXPECT_TRUE(rake.at("manifold").get<bool>());
  EXPECT_GT(rake.at("removed_m3").get<double>(), 2 * 0.04 * 0.002 * 0.08);
  for (const char* h : {"left", "right"}) {
    EXPECT_GT(summary.at("hands").at(h).at("max_force_n").get<double>(), 1.0) << h;
  }
}

TEST(ScriptRake, UndoReturnsTheExactMeshBeforeTheLastStrokeAndRedoBringsItBack) {
  std::string one, undone, redone, two;
  run_script_json(pass_script(1, 2, json::array()), "rake_one", &one);
  run_script_json(pass_script(2, 2, json::array()), "rake_two_again", &two);
  const json undo = {{{"t_s", 4.6}, {"name", "session.undo"}}};
  const json s_undone = run_script_json(pass_script(2, 2, undo), "rake_undone", &undone);
  const json undo_redo = {{{"t_s", 4.6}, {"name", "session.undo"}},
                          {{"t_s", 4.8}, {"name", "session.redo"}}};
  run_script_json(pass_script(2, 2, undo_redo), "rake_redone", &redone);
  ASSERT_EQ(s_undone.at("history").at("undo_redo").size(), 1U) << s_undone.dump();
  EXPECT_EQ(s_undone["history"]["undo_redo"][0]["operation"].get<std::string>(), "rake: stroke 2");
  const std::string mesh_one = read_file(fs::path(one) / "rake_mesh.ply");
  const std::string mesh_two = read_file(fs::path(two) / "rake_mesh.ply");
  ASSERT_FALSE(mesh_one.empty());
  EXPECT_NE(mesh_one, mesh_two);
  EXPECT_EQ(read_file(fs::path(undone) / "rake_mesh.ply"), mesh_one);
  EXPECT_EQ(read_file(fs::path(redone) / "rake_mesh.ply"), mesh_two);
}

TEST(ScriptRake, TheExamplesScrapeACarBodySectionAndACPillar) {
  for (const char* name : {"rake-car-body.json", "rake-c-pillar.json"}) {
    const std::string out = fresh_dir(std::string("rake_example_") + name);
    const std::string path = (fs::path(SB_SOURCE_DIR) / "examples" / "scripts" / name).string();
    // With the demo's calibration, for which the examples are authored (the demo runs them so).
    const auto r = run_sculptbench({"script", path, "--calibration", demo_calibration(), "--out", out, "--json"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const json summary = json::parse(r.out);
    const json& rake = summary.at("rake");
    EXPECT_GE(rake.at("strokes").get<int>(), 3) << name << rake.dump();
    EXPECT_TRUE(rake.at("closed").get<bool>()) << name;
    EXPECT_TRUE(rake.at("manifold").get<bool>()) << name;
    EXPECT_GT(rake.at("removed_m3").get<double>(), 1e-6) << name;
    for (const auto& f : summary.at("frames")) {
      ASSERT_FALSE(f.contains("error")) << f.dump();
      EXPECT_TRUE(fs::exists(fs::path(out) / f.at("files")[0].get<std::string>())) << f.dump();
    }
  }
}

TEST(ScriptRake, BadRakeSettingsAreRefusedNamingTheField) {
  const std::string dir = fresh_dir("rake_bad");
  const std::pair<json, std::string> cases[] = {
      {{{"material", "play_doh"}}, ".rake.material"},
      {{{"blade", {{"profile", "zigzag"}}}}, ".rake.blade.profile"},
      {{{"blade", {{"profile", "arc"}, {"width_m", 0.04}, {"sagitta_m", 0.05}}}}, ".rake.blade.sagitta_m"},
      {{{"clay", {{"box", {{"min_m", {0, 0, 0}}, {"max_m", {0.1, -0.1, 0.1}}}}}}}, ".rake.clay.box.max_m"},
      {{{"clay", {{"mesh", "no-such-file.ply"}}}}, ".rake.clay.mesh"},
      {{{"geometry_rate_hz", 0}}, ".rake.geometry_rate_hz"},
      {{{"blades", 1}}, ".rake.blades"},
      {{{"hold", "teeth"}}, ".rake.hold"},
  };
  for (const auto& [rake, field] : cases) {
    json s = {{"format", "sculptbench-script"}, {"version", 2}, {"duration_s", 1.0}, {"rake", rake}};
    const std::string path = (fs::path(dir) / "bad.json").string();
    std::ofstream(path) << s.dump();
    const auto r = run_sculptbench({"script", path, "--out", (fs::path(dir) / "out").string()});
    EXPECT_EQ(r.exit_code, 2) << s.dump();
    EXPECT_NE(r.err.find(field), std::string::npos) << r.err;
  }
  json v1 = {{"format", "sculptbench-script"}, {"version", 1}, {"duration_s", 1.0}, {"rake", json::object()}};
  const std::string path = (fs::path(dir) / "v1.json").string();
  std::ofstream(path) << v1.dump();
  const auto r = run_sculptbench({"script", path, "--out", (fs::path(dir) / "out").string()});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find(".rake"), std::string::npos) << r.err;
}

TEST(ScriptSander, TheSandedFinishExampleSmoothsTheTopAndOnlyRemovesClay) {
  const std::string out = fresh_dir("sander_example");
  const std::string path =
      (fs::path(SB_SOURCE_DIR) / "examples" / "scripts" / "sand-finish.json").string();
  const auto r = run_sculptbench({"script", path, "--calibration", demo_calibration(), "--out", out, "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json summary = json::parse(r.out);
  const json& sander = summary.at("sander");
  EXPECT_GE(sander.at("strokes").get<int>(), 5) << sander.dump();
  EXPECT_TRUE(sander.at("closed").get<bool>());
  EXPECT_TRUE(sander.at("manifold").get<bool>());
  // The roughly shaped top (+-1.2 mm) comes out at less than half its roughness, and sanding
  // took clay away without adding any.
  EXPECT_LT(sander.at("top_roughness_after_m").get<double>(),
            0.5 * sander.at("top_roughness_before_m").get<double>())
      << sander.dump();
  EXPECT_GT(sander.at("removed_m3").get<double>(), 0.0);
  // The pad pressed on the clay, felt through the right hand's guard (beside the gravity
  // compensation, about 15 N: the arm's weight); the left hand felt only its compensation.
  EXPECT_GT(sander.at("max_pressing_force_n").get<double>(), 2.0) << sander.dump();
  EXPECT_GT(summary.at("hands").at("right").at("max_force_n").get<double>(), 2.0);
  EXPECT_LE(summary.at("hands").at("right").at("max_force_n").get<double>(), 40.0);
  EXPECT_LT(summary.at("hands").at("left").at("max_force_n").get<double>(), 17.0);
  EXPECT_EQ(summary.at("history").at("operations").size(),
            static_cast<std::size_t>(sander.at("strokes").get<int>()));
}

TEST(ScriptSander, BadSanderSettingsAreRefusedNamingTheField) {
  const std::string dir = fresh_dir("sander_bad");
  const std::pair<json, std::string> cases[] = {
      {{{"sander", {{"hand", "middle"}}}}, ".sander.hand"},
      {{{"sander", {{"pad_radius_m", 0.5}}}}, ".sander.pad_radius_m"},
      {{{"sander", {{"clay", {{"box", {{"min_m", {0, 0, 0}}, {"max_m", {1, 1, 1}}, {"roughness_m", 0.5}}}}}}}},
       ".sander.clay.box.roughness_m"},
      {{{"sander", json::object()}, {"rake", json::object()}}, ".sander"},
  };
  for (const auto& [tools, field] : cases) {
    json s = {{"format", "sculptbench-script"}, {"version", 2}, {"duration_s", 1.0}};
    s.update(tools);
    const std::string path = (fs::path(dir) / "bad.json").string();
    std::ofstream(path) << s.dump();
    const auto r = run_sculptbench({"script", path, "--out", (fs::path(dir) / "out").string()});
    EXPECT_EQ(r.exit_code, 2) << s.dump();
    EXPECT_NE(r.err.find(field), std::string::npos) << r.err;
  }
}

// The surface-flow grab tool (`flow`): the head example's three grabs, the spring felt through
// the guard, the history's undo and redo, a closed genus-0 manifold.
TEST(ScriptFlow, TheHeadExamplePullsANoseAndPushesEyesThroughTheGuard) {
  const std::string out = fresh_dir("flow_head");
  const std::string path =
      (fs::path(SB_SOURCE_DIR) / "examples" / "scripts" / "flow-head.json").string();
  const auto r = run_sculptbench({"script", path, "--calibration", demo_calibration(), "--out", out, "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json summary = json::parse(r.out);
  const json& flow = summary.at("flow");
  EXPECT_EQ(flow.at("grabs").get<int>(), 3) << flow.dump();
  EXPECT_TRUE(flow.at("closed").get<bool>());
  EXPECT_TRUE(flow.at("manifold").get<bool>());
  EXPECT_EQ(flow.at("genus").get<int>(), 0);
  // The sphere of radius 8 cm holds 2.145e-3 m^3: the nose adds, the sockets take away.
  const double sphere = 4.0 / 3.0 * M_PI * 0.08 * 0.08 * 0.08;
  EXPECT_NE(flow.at("volume_m3").get<double>(), sphere);
  EXPECT_NEAR(flow.at("volume_m3").get<double>(), sphere, 0.05 * sphere);
  // The spring was felt through the right hand's guard; the undo and redo of the last grab.
  EXPECT_GT(summary.at("hands").at("right").at("max_force_n").get<double>(), 0.05);
  EXPECT_LE(summary.at("hands").at("right").at("max_force_n").get<double>(), 40.0);
  const json& log = summary.at("history").at("undo_redo");
  ASSERT_EQ(log.size(), 2U) << log.dump();
  EXPECT_EQ(log[0].at("operation").get<std::string>(), "flow: grab 3");
  EXPECT_EQ(summary.at("history").at("undo_depth").get<int>(), 3);
}

TEST(ScriptFlow, AGrabUndoneLeavesTheExactSphere) {
  // One grab on a sphere, then undone: the mesh written is the untouched sphere's, byte for byte.
  auto script = [](bool grab, bool undo) {
    json hands = {{"right", json::array()}};
    const double t[] = {0.0, 0.5, 0.7, 0.8, 1.8, 2.0, 2.5};
    const double z[] = {0.2, 0.085, 0.085, 0.085, 0.12, 0.12, 0.2};
    const char* posture[] = {"open", "open", "fist", "fist", "fist", "open", "open"};
    for (int i = 0; i < 7; ++i) {
      hands["right"].push_back({{"t_s", t[i]},
                                {"position_m", {0.0, 0.05, z[i]}},
                                {"posture", grab ? posture[i] : "open"}});
    }
    json events = json::array();
    if (undo) {
      events.push_back({{"t_s", 2.8}, {"name", "session.undo"}});
    }
    return json{{"format", "sculptbench-script"},
                {"version", 2},
                {"duration_s", 3.0},
                {"flow", {{"model", {{"sphere", {{"radius_m", 0.08}, {"subdivisions", 3}}}}}, {"mobility", 0.5}}},
                {"hands", hands},
                {"events", events}};
  };
  std::string untouched, grabbed, undone;
  const json s_grabbed = run_script_json(script(true, false), "flow_grab", &grabbed);
  run_script_json(script(false, false), "flow_untouched", &untouched);
  run_script_json(script(true, true), "flow_undone", &undone);
  ASSERT_EQ(s_grabbed.at("flow").at("grabs").get<int>(), 1) << s_grabbed.dump();
  const std::string sphere = read_file(fs::path(untouched) / "flow_mesh.ply");
  ASSERT_FALSE(sphere.empty());
  EXPECT_NE(read_file(fs::path(grabbed) / "flow_mesh.ply"), sphere);
  EXPECT_EQ(read_file(fs::path(undone) / "flow_mesh.ply"), sphere);
}

}  // namespace
}  // namespace sb::testing
