// `sculptbench script` with the one-shot surface-flow edits of seed 002 section 5.4: `flow.cut`
// (an implicit primitive cuts the mesh), `flow.stitch` (the two boundary loops joined, the seam
// smoothed), `flow.paste` (a disc patch pasted onto the surface); each is one History operation
// that session.undo takes back; bad params exit 2 naming the field. And the grab pushing the front
// of a sphere through its back: the surface collides with itself and the release merges it into
// one hole (genus 1), the hand feeling the spring through its guard.
#include <cmath>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "cli_runner.h"

namespace sb::testing {
namespace {
namespace fs = std::filesystem;
using nlohmann::json;

json edit_script(const json& events) {
  return {{"format", "sculptbench-script"},
          {"version", 2},
          {"duration_s", 1.0},
          {"flow",
           {{"model", {{"sphere", {{"centre_m", {0.0, 0.0, 0.0}}, {"radius_m", 0.05}, {"subdivisions", 3}}}}}}},
          {"hands", {{"right", {{{"t_s", 0.0}, {"position_m", {0.2, 0.05, 0.2}}, {"posture", "open"}}}}}},
          {"events", events}};
}

struct EditRun {
  int code = -1;
  std::string err;
  json summary;
};

EditRun run(const json& script, const std::string& name, const std::string& extra_file = {},
        const std::string& extra_text = {}) {
  const std::string dir = fresh_dir(name);
  if (!extra_file.empty()) {
    std::ofstream(fs::path(dir) / extra_file) << extra_text;
  }
  const std::string path = (fs::path(dir) / "script.json").string();
  std::ofstream(path) << script.dump();
  const fs::path out = fs::path(dir) / "out";
  const auto r = run_sculptbench({"script", path, "--out", out.string()});
  EditRun result{r.exit_code, r.err, {}};
  if (r.exit_code == 0) {
    std::ifstream in(out / "summary.json");
    in >> result.summary;
  }
  return result;
}

json event(double t, const std::string& name, const json& params = json::object()) {
  return {{"t_s", t}, {"name", name}, {"params", params}};
}

// A slab through the sphere's middle: the caps stay, each with one boundary loop.
json slab_cut(double t) {
  return event(t, "flow.cut",
               {{"primitive", "box"}, {"half_extent_m", {0.1, 0.006, 0.1}}, {"centre_m", {0.0, 0.0, 0.0}}});
}

TEST(ScriptFlowEdits, ACutOpensTheSphereAndAStitchClosesItAgain) {
  const EditRun cut = run(edit_script(json::array({slab_cut(0.2)})), "flow_edit_cut");
  ASSERT_EQ(cut.code, 0) << cut.err;
  const json& f = cut.summary.at("flow");
  ASSERT_EQ(f.at("edits").size(), 1U) << f.dump();
  EXPECT_TRUE(f["edits"][0].at("changed").get<bool>());
  EXPECT_EQ(f["edits"][0].at("boundary_loops").get<int>(), 2) << f.dump();
  EXPECT_LT(f["edits"][0].at("max_contour_distance_m").get<double>(), 1e-6);
  EXPECT_FALSE(f.at("closed").get<bool>());

  const EditRun stitched =
      run(edit_script(json::array({slab_cut(0.2), event(0.4, "flow.stitch")})), "flow_edit_stitch");
  ASSERT_EQ(stitched.code, 0) << stitched.err;
  const json& g = stitched.summary.at("flow");
  ASSERT_EQ(g.at("edits").size(), 2U) << g.dump();
  EXPECT_EQ(g["edits"][1].at("boundary_loops").get<int>(), 0) << g.dump();
  EXPECT_TRUE(g.at("closed").get<bool>());
  EXPECT_TRUE(g.at("manifold").get<bool>());
  EXPECT_EQ(g.at("genus").get<int>(), 0);
  // The waist is narrower than the sphere was: less volume than the sphere, more than the caps.
  const EditRun plain = run(edit_script(json::array()), "flow_edit_plain");
  ASSERT_EQ(plain.code, 0) << plain.err;
  EXPECT_LT(g.at("volume_m3").get<double>(), plain.summary["flow"].at("volume_m3").get<double>());
  EXPECT_GT(g.at("volume_m3").get<double>(), 0.5 * plain.summary["flow"].at("volume_m3").get<double>());

  // Both undone: the sphere again.
  const EditRun undone = run(edit_script(json::array({slab_cut(0.2), event(0.4, "flow.stitch"),
                                                  event(0.6, "session.undo", {{"steps", 2}})})),
                         "flow_edit_undo");
  ASSERT_EQ(undone.code, 0) << undone.err;
  const json& u = undone.summary.at("flow");
  EXPECT_TRUE(u.at("closed").get<bool>());
  EXPECT_EQ(u.at("faces"), plain.summary["flow"].at("faces"));
  EXPECT_DOUBLE_EQ(u.at("volume_m3").get<double>(), plain.summary["flow"].at("volume_m3").get<double>());
}

// A 2 cm square patch with a bump, 1 mm above the sphere's top: pasted, the sphere stays closed
// and genus 0, and the operation is in the history.
std::string bump_patch_obj() {
  std::string obj;
  const int n = 8;
  for (int j = 0; j <= n; ++j) {
    for (int i = 0; i <= n; ++i) {
      const double x = -0.01 + 0.02 * i / n, z = -0.01 + 0.02 * j / n;
      const double r2 = (x * x + z * z) / (0.006 * 0.006);
      const double y = 0.051 - (x * x + z * z) / (2 * 0.05) + 0.004 * std::exp(-r2);
      obj += "v " + std::to_string(x) + " " + std::to_string(y) + " " + std::to_string(z) + "\n";
    }
  }
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      const int a = j * (n + 1) + i + 1, b = a + 1, c = a + n + 1, d = c + 1;
      obj += "f " + std::to_string(a) + " " + std::to_string(c) + " " + std::to_string(b) + "\n";
      obj += "f " + std::to_string(b) + " " + std::to_string(c) + " " + std::to_string(d) + "\n";
    }
  }
  return obj;
}

TEST(ScriptFlowEdits, APastedPatchJoinsTheSurfaceAndKeepsItClosed) {
  const EditRun r = run(edit_script(json::array({event(0.2, "flow.paste", {{"mesh", "bump.obj"}})})),
                    "flow_edit_paste", "bump.obj", bump_patch_obj());
  ASSERT_EQ(r.code, 0) << r.err;
  const json& f = r.summary.at("flow");
  ASSERT_EQ(f.at("edits").size(), 1U) << f.dump();
  EXPECT_TRUE(f["edits"][0].at("changed").get<bool>());
  EXPECT_GT(f["edits"][0].at("patch_vertices").get<int>(), 0);
  EXPECT_TRUE(f.at("closed").get<bool>());
  EXPECT_TRUE(f.at("manifold").get<bool>());
  EXPECT_EQ(f.at("genus").get<int>(), 0);
  EXPECT_NE(r.summary.dump().find("flow: paste 1"), std::string::npos) << r.summary.dump();
}

TEST(ScriptFlowGrab, PushingTheFrontThroughTheBackMakesOneHole) {
  json script = edit_script(json::array({event(0.05, "haptics.arm", {{"hand", "both"}})}));
  script["duration_s"] = 9.0;
  script["flow"] = {{"model", {{"sphere", {{"centre_m", {0.0, 0.05, 0.0}}, {"radius_m", 0.05}, {"subdivisions", 4}}}}},
                    {"radius_m", 0.02},
                    {"stiffness_n_per_m", 200},
                    {"mobility", 0.5}};
  // Grab the front (z 0.05), push it 14 cm back through the sphere, let go.
  script["hands"] = {{"right",
                      {{{"t_s", 0.0}, {"position_m", {0.0, 0.05, 0.2}}, {"posture", "open"}},
                       {{"t_s", 1.5}, {"position_m", {0.0, 0.05, 0.055}}, {"posture", "open"}},
                       {{"t_s", 2.0}, {"position_m", {0.0, 0.05, 0.055}}, {"posture", "fist"}},
                       {{"t_s", 6.0}, {"position_m", {0.0, 0.05, -0.09}}, {"posture", "fist"}},
                       {{"t_s", 7.0}, {"position_m", {0.0, 0.05, -0.09}}, {"posture", "open"}}}}};
  const EditRun r = run(script, "flow_grab_push_through");
  ASSERT_EQ(r.code, 0) << r.err;
  const json& f = r.summary.at("flow");
  EXPECT_EQ(f.at("grabs").get<int>(), 1) << f.dump();
  EXPECT_EQ(f.at("merges").get<int>(), 1) << f.dump();
  EXPECT_TRUE(f.at("closed").get<bool>()) << f.dump();
  EXPECT_TRUE(f.at("manifold").get<bool>()) << f.dump();
  EXPECT_EQ(f.at("components").get<int>(), 1) << f.dump();
  EXPECT_EQ(f.at("genus").get<int>(), 1) << f.dump();
  const json& right = r.summary.at("hands").at("right");
  EXPECT_EQ(right.at("trip_faults").get<std::string>(), "none") << right.dump();
  // The spring, felt: k times the grabbed point's lag behind the hand, about 0.5 N at the grab
  // (the hand 5 mm out, through the guard's ramp-in) and far less while the surface follows
  // (mobility 0.5 m/s/N). (Over 1 N while the grab followed a vertex that slid off the peak.)
  EXPECT_GT(right.at("max_force_n").get<double>(), 0.3) << right.dump();
}

TEST(ScriptFlowEdits, BadEditsExit2NamingTheProblem) {
  const std::pair<json, std::string> cases[] = {
      {json::array({event(0.2, "flow.cut", {{"primitive", "sphere"}, {"radius_m", 0.02}})}),
       ".events[0].params.centre_m"},
      {json::array({event(0.2, "flow.cut", {{"primitive", "cone"}, {"centre_m", {0, 0, 0}}})}),
       ".events[0].params.primitive"},
      {json::array({event(0.2, "flow.cut", {{"primitive", "sphere"}, {"radius_m", 0.02},
                                            {"centre_m", {0, 0, 0}}, {"keep", "left"}})}),
       ".events[0].params.keep"},
      {json::array({event(0.2, "flow.paste", {{"mesh", "missing.obj"}})}), ".events[0].params.mesh"},
      {json::array({event(0.2, "flow.stitch", {{"loops", 2}})}), ".events[0].params"},
      // A closed sphere has no loops to stitch: refused when the event runs.
      {json::array({event(0.2, "flow.stitch")}), "0 boundary loops, expected exactly two"},
  };
  int i = 0;
  for (const auto& [events, expected] : cases) {
    const EditRun r = run(edit_script(events), "flow_edit_bad_" + std::to_string(i++));
    EXPECT_EQ(r.code, 2) << expected << "\n" << r.err;
    EXPECT_NE(r.err.find(expected), std::string::npos) << r.err;
  }
}

}  // namespace
}  // namespace sb::testing
