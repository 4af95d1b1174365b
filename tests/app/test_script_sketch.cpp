// `sculptbench script` with the sketching tool (script version 2): the example sketches a
// snowman with the recognised postures (two balls, a root, a bone, two key frames), writes the
// model as a mesh and a session, and the same script gives the same mesh byte for byte; the
// teddy example sketches a figure with limbs, rigs it and records a wave, with stereo frames at
// the script's chosen times.
#include <algorithm>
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

// The highest vertex of an OBJ mesh among those with x above x_min_m.
double highest_beyond(const std::string& obj, double x_min_m) {
  std::istringstream in(obj);
  std::string line;
  double top = -1e9;
  while (std::getline(in, line)) {
    if (line.rfind("v ", 0) == 0) {
      std::istringstream v(line.substr(2));
      double x = 0.0, y = 0.0, z = 0.0;
      v >> x >> y >> z;
      if (x > x_min_m) {
        top = std::max(top, y);
      }
    }
  }
  return top;
}

TEST(ScriptSketch, TheTeddyIsSketchedRiggedAndWavesWithFramesAtChosenTimes) {
  const std::string out = fresh_dir("script_teddy");
  const std::string teddy =
      (fs::path(SB_SOURCE_DIR) / "examples" / "scripts" / "sketch-teddy.json").string();
  // With the demo's calibration (gravity compensation on, the virtual user carries nothing), as
  // the demo runs it and as the script's targets are authored.
  const auto r = run_sculptbench({"script", teddy, "--calibration", demo_calibration(), "--out", out, "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto summary = nlohmann::json::parse(r.out);
  EXPECT_FALSE(summary.at("calibration").is_null());
  const auto& sk = summary.at("sketch");
  // Body, belly, head, two ears and a snout; two arms and two legs as metalines; the root, head,
  // ears, snout and two joints per limb; four key frames of the wave; nothing refused.
  EXPECT_EQ(sk.at("metaballs").get<int>(), 6) << sk.dump();
  EXPECT_EQ(sk.at("metalines").get<int>(), 4) << sk.dump();
  EXPECT_EQ(sk.at("joints").get<int>(), 13) << sk.dump();
  EXPECT_EQ(sk.at("keyframes").get<int>(), 4) << sk.dump();
  EXPECT_EQ(sk.at("commands_rejected").get<int>(), 0) << sk.dump();
  const std::string states = read_file(fs::path(out) / "sketch_states.csv");
  for (const char* s : {"metaline_one_hand", "preview_metaline", "metaline_radius"}) {
    EXPECT_NE(states.find(s), std::string::npos) << s;
  }
  const auto session = nlohmann::json::parse(read_file(fs::path(out) / "sketch_session.json"));
  EXPECT_EQ(session.at("kernel").get<std::string>(), "bounded");

  // The animation: at 0.6 s the right paw is raised well above where it hangs at 0 s.
  const std::string session_file = (fs::path(out) / "sketch_session.json").string();
  std::string meshes[2];
  for (int i = 0; i < 2; ++i) {
    const std::string mesh = (fs::path(out) / ("at_" + std::to_string(i) + ".obj")).string();
    const auto m = run_sculptbench(
        {"metaballs", session_file, "--out", mesh, "--time", i == 0 ? "0" : "0.6"});
    ASSERT_EQ(m.exit_code, 0) << m.err;
    meshes[i] = read_file(mesh);
  }
  EXPECT_GT(highest_beyond(meshes[1], 0.05) - highest_beyond(meshes[0], 0.05), 0.03);

  // Stereo frames at the chosen times: during the sketch, the sketched figure (anaglyph) and the
  // wave at seven timeline times, each a PNG.
  const auto& frames = summary.at("frames");
  ASSERT_EQ(frames.size(), 10U) << frames.dump();
  for (const auto& f : frames) {
    ASSERT_FALSE(f.contains("error")) << f.dump();
    ASSERT_EQ(f.at("files").size(), 1U) << f.dump();
    const std::string png = read_file(fs::path(out) / f.at("files")[0].get<std::string>());
    ASSERT_GT(png.size(), 1000U) << f.dump();
    EXPECT_EQ(png.substr(1, 3), "PNG") << f.dump();
    EXPECT_GT(f.at("triangles").get<int>(), 1000) << f.dump();
  }
  EXPECT_EQ(frames[2].at("name").get<std::string>(), "sketched");
  EXPECT_DOUBLE_EQ(frames[9].at("timeline_s").get<double>(), 1.8);
  // The CSV of hand positions and forces.
  const std::string hands = read_file(fs::path(out) / "hands.csv");
  EXPECT_EQ(hands.rfind("t_ns,hand,tracked,x_m,y_m,z_m,commanded_n,sent_n,fingers_sent_n\n", 0), 0U);
  EXPECT_GT(std::count(hands.begin(), hands.end(), '\n'), 2 * 80000);
}

TEST(ScriptSketch, BadFramesAndSketchKernelsAreRefusedNamingTheField) {
  const std::string dir = fresh_dir("script_frames_bad");
  const std::string base =
      R"("format": "sculptbench-script", "duration_s": 1.0, )";
  const std::pair<std::string, std::string> cases[] = {
      {R"({"version": 1, )" + base + R"("frames": [{"t_s": 0.5}]})", ".frames"},
      {R"({"version": 2, )" + base + R"("frames": [{"t_s": 0.5, "output": "hdmi"}]})",
       ".frames[0].output"},
      {R"({"version": 2, )" + base + R"("frames": [{"t_s": 0.5}, {"t_s": 0.2}]})",
       ".frames[1].t_s"},
      {R"({"version": 2, )" + base + R"("frames": [{"t_s": 2.5}]})", ".frames[0].t_s"},
      {R"({"version": 2, )" + base + R"("frames": [{"t_s": 0.5, "size": [8, 8]}]})",
       ".frames[0].size"},
      {R"({"version": 2, )" + base + R"("frames": [{"t_s": 0.5, "name": "../x"}]})",
       ".frames[0].name"},
      // One name twice: the second frame would overwrite the first's file.
      {R"({"version": 2, )" + base +
           R"("frames": [{"t_s": 0.2, "name": "a"}, {"t_s": 0.5, "name": "a"}]})",
       ".frames[1].name"},
      {R"({"version": 2, )" + base +
           R"("frames": [{"t_s": 0.2, "name": "frame_01"}, {"t_s": 0.5}]})",
       ".frames[1].name"},
      {R"({"version": 2, )" + base + R"("sketch": {"kernel": "gauss"}})", ".sketch.kernel"},
      {R"({"version": 2, )" + base + R"("sketch": {"support_radius": 2}})",
       ".sketch.support_radius"},
  };
  for (const auto& [text, field] : cases) {
    const std::string path = (fs::path(dir) / "bad.json").string();
    std::ofstream(path) << text;
    const auto r = run_sculptbench({"script", path, "--out", (fs::path(dir) / "out").string()});
    EXPECT_EQ(r.exit_code, 2) << text;
    EXPECT_NE(r.err.find(field), std::string::npos) << r.err;
  }
}

TEST(ScriptSketch, FramesWithoutASketchShowTheHandsAndTheSphere) {
  const std::string out = fresh_dir("script_frames_sphere");
  const std::string press =
      (fs::path(SB_SOURCE_DIR) / "examples" / "scripts" / "press-sphere.json").string();
  const std::string dir = fresh_dir("script_frames_sphere_in");
  auto script = nlohmann::json::parse(read_file(press));
  script["version"] = 2;
  script["frames"] = {{{"t_s", 1.0}, {"output", "separate"}, {"size", {64, 48}}, {"name", "press"}}};
  const std::string path = (fs::path(dir) / "press.json").string();
  std::ofstream(path) << script.dump();
  const auto r = run_sculptbench({"script", path, "--out", out, "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto frames = nlohmann::json::parse(r.out).at("frames");
  ASSERT_EQ(frames.size(), 1U);
  ASSERT_EQ(frames[0].at("files").size(), 2U) << frames.dump();  // one per eye
  for (const auto& f : frames[0].at("files")) {
    EXPECT_TRUE(fs::exists(fs::path(out) / f.get<std::string>())) << f;
  }
  EXPECT_GT(frames[0].at("triangles").get<int>(), 1000);  // the sphere and two hands
}

}  // namespace
}  // namespace sb::testing
