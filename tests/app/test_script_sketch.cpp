// `sculptbench script` with the sketching tool (script version 2): the example sketches a
// snowman with the recognised postures (two balls, a root, a bone, two key frames), writes the
// model as a mesh and a session, and the same script gives the same mesh byte for byte.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "cli_runner.h"

namespace sb::testing {
namespace {
namespace fs = std::filesystem;

const std::string kSnowman =
    (fs::path(SB_SOURCE_DIR) / "examples" / "scripts" / "sketch-snowman.json").string();

TEST(ScriptSketch, TheSnowmanIsSketchedFromPosturesAndWrittenAsMeshAndSession) {
  const std::string out = fresh_dir("script_sketch");
  const auto r = run_sculptbench({"script", kSnowman, "--out", out, "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto summary = nlohmann::json::parse(r.out);
  const auto& sk = summary.at("sketch");
  EXPECT_EQ(sk.at("metaballs").get<int>(), 2) << sk.dump();
  EXPECT_EQ(sk.at("joints").get<int>(), 2) << sk.dump();
  EXPECT_EQ(sk.at("keyframes").get<int>(), 2) << sk.dump();
  EXPECT_EQ(sk.at("commands_rejected").get<int>(), 0) << sk.dump();
  EXPECT_EQ(sk.at("state").get<std::string>(), "rest");
  EXPECT_GT(sk.at("mesh_triangles").get<int>(), 500);
  for (const char* f :
       {"sketch_mesh.obj", "sketch_session.json", "sketch_states.csv", "sketch_commands.csv"}) {
    EXPECT_TRUE(fs::exists(fs::path(out) / f)) << f;
  }

  // The session: two balls where the hand closed, with the radii the hand drew against the
  // attractor (the virtual user's 500 N/m arm gives way by about 4 %; the arms also sag).
  const auto session = nlohmann::json::parse(read_file(fs::path(out) / "sketch_session.json"));
  const double unit_m = session.at("unit_m").get<double>();
  const double k = session.at("iso_level").get<double>();
  const auto& balls = session.at("metaballs");
  ASSERT_EQ(balls.size(), 2U);
  const double want_radius_m[2] = {0.06, 0.04};
  for (int i = 0; i < 2; ++i) {
    const double t = balls[i].at("influence").get<double>();
    const double radius_m = std::sqrt(t / k - 1.0) * unit_m;
    EXPECT_NEAR(radius_m, want_radius_m[i], 0.01) << i;
  }
  const auto& c0 = balls[0].at("centre");
  const auto& c1 = balls[1].at("centre");
  const double dy_m = (c1[1].get<double>() - c0[1].get<double>()) * unit_m;
  EXPECT_NEAR(dy_m, 0.09, 0.01);  // the head above the body

  // The machine went through the paper's states on the way.
  const std::string states = read_file(fs::path(out) / "sketch_states.csv");
  for (const char* s : {"preview_metaball", "metaball_radius", "select_point", "point_selected",
                        "create_bone", "move_extremity", "timeline"}) {
    EXPECT_NE(states.find(s), std::string::npos) << s;
  }
  // The attractor went out through the force guards: some wrist force was sent.
  EXPECT_GT(summary.at("hands").at("right").at("max_force_n").get<double>(), 0.5);
  EXPECT_LE(summary.at("hands").at("right").at("max_force_n").get<double>(), 16.0 + 1e-9);

  // The written session rebuilds a surface with the metaballs command.
  const std::string again = (fs::path(out) / "from_session.obj").string();
  const auto m = run_sculptbench({"metaballs", (fs::path(out) / "sketch_session.json").string(),
                                  "--out", again, "--time", sk.at("timeline_time_s").dump()});
  EXPECT_EQ(m.exit_code, 0) << m.err;
  EXPECT_EQ(read_file(again), read_file(fs::path(out) / "sketch_mesh.obj"));
}

TEST(ScriptSketch, TheSameScriptGivesTheSameMeshTwice) {
  const std::string a = fresh_dir("script_sketch_a");
  const std::string b = fresh_dir("script_sketch_b");
  ASSERT_EQ(run_sculptbench({"script", kSnowman, "--out", a}).exit_code, 0);
  ASSERT_EQ(run_sculptbench({"script", kSnowman, "--out", b}).exit_code, 0);
  const std::string mesh_a = read_file(fs::path(a) / "sketch_mesh.obj");
  ASSERT_FALSE(mesh_a.empty());
  EXPECT_EQ(mesh_a, read_file(fs::path(b) / "sketch_mesh.obj"));
  EXPECT_EQ(read_file(fs::path(a) / "sketch_session.json"),
            read_file(fs::path(b) / "sketch_session.json"));
}

}  // namespace
}  // namespace sb::testing
