// Integration tests: the real `sculptbench` binary, its exit codes and its output.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "cli_runner.h"
#include "modeling/mesh/mesh_io.h"
#include "modeling/mesh/primitives.h"

namespace sb::testing {
namespace {
namespace fs = std::filesystem;
using modeling::make_box;
using modeling::make_icosphere;
using modeling::write_mesh;

std::size_t line_count(const std::string& s) {
  return static_cast<std::size_t>(std::count(s.begin(), s.end(), '\n'));
}

nlohmann::json mesh_info(const std::string& file) {
  const auto r = run_sculptbench({"mesh-info", file, "--json"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  return nlohmann::json::parse(r.out);
}

TEST(Cli, VersionAndHelp) {
  auto r = run_sculptbench({"--version"});
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find("sculptbench 0."), std::string::npos) << r.out;
  r = run_sculptbench({"--help"});
  EXPECT_EQ(r.exit_code, 0);
  for (const char* sub : {"demo", "mesh-info", "convert", "bench"}) {
    EXPECT_NE(r.out.find(sub), std::string::npos) << sub;
    const auto h = run_sculptbench({sub, "--help"});
    EXPECT_EQ(h.exit_code, 0) << sub;
    EXPECT_NE(h.out.find("Usage"), std::string::npos) << sub << ": " << h.out;
  }
}

TEST(Cli, BadUsageIsExitCodeTwoWithOneLine) {
  for (const auto& args : std::vector<std::vector<std::string>>{
           {}, {"frobnicate"}, {"mesh-info"}, {"--log-level", "loud", "mesh-info", "x.obj"},
           {"bench", "--only", "nothing"}, {"convert", "a.obj"}}) {
    const auto r = run_sculptbench(args);
    EXPECT_EQ(r.exit_code, 2) << (args.empty() ? "" : args[0]) << ": " << r.err;
    EXPECT_EQ(line_count(r.err), 1U) << r.err;
  }
  const auto unknown = run_sculptbench({"frobnicate"});
  EXPECT_NE(unknown.err.find("unknown command 'frobnicate'; expected one of demo"),
            std::string::npos)
      << unknown.err;
}

TEST(Cli, MeshInfoKnownAnswers) {
  const std::string dir = fresh_dir("mesh_info");
  write_mesh(make_box({0, 0, 0}, {1, 1, 1}, 2), dir + "/cube.obj");
  auto j = mesh_info(dir + "/cube.obj");
  EXPECT_NEAR(j["volume"].get<double>(), 1.0, 1e-9);
  EXPECT_NEAR(j["area"].get<double>(), 6.0, 1e-9);
  EXPECT_EQ(j["genus"], 0);
  EXPECT_EQ(j["closed"], true);
  EXPECT_EQ(j["manifold"], true);
  EXPECT_EQ(j["euler_characteristic"], 2);
  for (const char* key : {"vertices", "faces", "edges", "boundary_loops", "components", "closed",
                          "manifold", "euler_characteristic", "genus", "area", "volume",
                          "bbox_min", "bbox_max", "edge_length_min", "edge_length_mean",
                          "edge_length_max"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }

  write_mesh(make_icosphere(1.0, 5), dir + "/sphere.ply", {.binary = true});
  j = mesh_info(dir + "/sphere.ply");
  EXPECT_NEAR(j["area"].get<double>(), 4.0 * M_PI, 0.01 * 4.0 * M_PI);
  EXPECT_NEAR(j["volume"].get<double>(), 4.0 / 3.0 * M_PI, 0.01 * 4.0 / 3.0 * M_PI);

  write_mesh(modeling::make_torus(1.0, 0.25, 40, 20), dir + "/torus.off");
  j = mesh_info(dir + "/torus.off");
  EXPECT_EQ(j["genus"], 1);
  EXPECT_EQ(j["euler_characteristic"], 0);

  write_mesh(modeling::make_open_cylinder(0.5, 1.0, 24, 3), dir + "/tube.stl", {.binary = true});
  j = mesh_info(dir + "/tube.stl");
  EXPECT_EQ(j["boundary_loops"], 2);
  EXPECT_EQ(j["closed"], false);
  EXPECT_TRUE(j["volume"].is_null());
  EXPECT_TRUE(j["genus"].is_null());

  auto two = make_icosphere(1.0, 2, {-2, 0, 0});
  modeling::append_mesh(two, make_icosphere(1.0, 2, {2, 0, 0}));
  write_mesh(two, dir + "/two.om");
  j = mesh_info(dir + "/two.om");
  EXPECT_EQ(j["components"], 2);

  // Text output too.
  const auto r = run_sculptbench({"mesh-info", dir + "/cube.obj"});
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find("genus 0"), std::string::npos) << r.out;
}

TEST(Cli, EveryBadInputIsExitCodeTwoWithAOneLineReason) {
  const std::string dir = fresh_dir("bad_input");
  auto put = [&](const std::string& name, const std::string& bytes) {
    std::ofstream(dir + "/" + name, std::ios::binary) << bytes;
    return dir + "/" + name;
  };
  std::string short_stl(84 + 50, '\0');
  const std::uint32_t n = 7;
  std::memcpy(short_stl.data() + 80, &n, 4);
  const std::vector<std::string> bad = {
      put("nan.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n"),
      put("inf.off", "OFF\n3 1 0\n0 0 0\ninf 0 0\n0 1 0\n3 0 1 2\n"),
      put("range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n"),
      put("count.off", "OFF\n99999999 99999999 0\n0 0 0\n"),
      put("count.ply", "ply\nformat binary_little_endian 1.0\nelement vertex 99999999\n"
                       "property float x\nproperty float y\nproperty float z\nend_header\n"),
      put("short.stl", short_stl),
      put("empty.obj", ""),
      put("empty.stl", ""),
      put("truncated.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"),
      put("truncated.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n"),
      put("garbage.om", "this is not an om file at all"),
      put("unknown.xyz", "1 2 3"),
      dir + "/missing.obj",
  };
  for (const auto& f : bad) {
    const auto r = run_sculptbench({"mesh-info", f});
    EXPECT_EQ(r.exit_code, 2) << f << ": " << r.err;
    EXPECT_EQ(line_count(r.err), 1U) << f << ": " << r.err;
    EXPECT_NE(r.err.find(f), std::string::npos) << "reason must name the file: " << r.err;
    const auto c = run_sculptbench({"convert", f, dir + "/out.obj"});
    EXPECT_EQ(c.exit_code, 2) << f << ": " << c.err;
  }
  EXPECT_FALSE(fs::exists(dir + "/out.obj"));
}

// The JSON documents a user hands the program, broken in every way a file can be: each is exit
// code 2 with a one-line reason naming the file, never a crash (a 100000-deep document crashed
// the message that showed it), a hang, or exit code 1. Also numbers that are not finite on the
// command line, and a folder where a file is to be written.
TEST(Cli, BrokenJsonInputsNonFiniteOptionsAndFolderOutputsAreExitCodeTwo) {
  const std::string dir = fresh_dir("bad_json");
  auto put = [&](const std::string& name, const std::string& text) {
    std::ofstream(dir + "/" + name, std::ios::binary) << text;
    return dir + "/" + name;
  };
  const std::string deep = put("deep.json", std::string(100000, '[') + std::string(100000, ']'));
  const std::string huge = put("huge.json", R"({"format": "sculptbench-metaballs", "version": 1,
      "iso_level": 1e400, "metaballs": [], "metalines": []})");
  const std::string cut = put("cut.json", R"({"format": "sculptbench-metaballs", "vers)");
  const std::string empty = put("empty.json", "");
  fs::create_directories(dir + "/folder.json");
  const std::string folder = dir + "/folder.json";
  const std::string missing = dir + "/missing.json";
  const std::string mesh = dir + "/box.obj";
  write_mesh(make_icosphere(0.1, 2), mesh);
  for (const auto& f : {deep, huge, cut, empty, folder, missing}) {
    for (const auto& args : std::vector<std::vector<std::string>>{
             {"metaballs", f, "--out", dir + "/m.obj"},
             {"script", f, "--out", dir + "/s"},
             {"render", mesh, "--size", "32x24", "--view", f, "--out", dir + "/r.png"},
             {"devices", "--map", f},
             {"calibrate", "--procedure", "screen", "--in", f, "--out", dir + "/c.json"},
             {"flow", mesh, dir + "/f.obj", "--op", "blend", "--volume", f}}) {
      const auto r = run_sculptbench(args);
      EXPECT_EQ(r.exit_code, 2) << args[0] << " " << f << ": " << r.err;
      EXPECT_EQ(line_count(r.err), 1U) << args[0] << " " << f << ": " << r.err;
      EXPECT_NE(r.err.find(f), std::string::npos) << "reason must name the file: " << r.err;
    }
  }
  for (const auto& args : std::vector<std::vector<std::string>>{
           {"bench", "--only", "runtime", "--duration", "nan"},
           {"flow", mesh, dir + "/f.obj", "--op", "grab", "--radius", "nan"},
           {"flow", mesh, dir + "/f.obj", "--op", "grab", "--mobility", "inf"},
           {"flow", mesh, dir + "/f.obj", "--op", "grab", "--at", "0,nan,0", "--to", "0,0,1"},
           {"calibrate", "--procedure", "gravity", "--user-arm-share", "nan", "--out",
            dir + "/c.json"}}) {
    const auto r = run_sculptbench(args);
    EXPECT_EQ(r.exit_code, 2) << args[0] << ": " << r.err;
    EXPECT_NE(r.err.find("not a finite number"), std::string::npos) << r.err;
    EXPECT_LT(r.err.size(), 200U) << r.err;  // (CLI11's ranges printed 309 digits)
  }
  EXPECT_FALSE(fs::exists(dir + "/c.json"));
  const auto demo = run_sculptbench({"demo", "--out", dir + "/demo", "--calibration", missing});
  EXPECT_EQ(demo.exit_code, 2) << demo.err;  // before any step (each would fail on it)
  EXPECT_NE(demo.err.find(missing), std::string::npos) << demo.err;
  EXPECT_FALSE(fs::exists(dir + "/demo/reports/calibrate.json"));
  // A calibration that is a file but not a calibration: refused before any step too (the demo
  // used to run its first step on it and fail with exit code 1).
  const auto demo_bad = run_sculptbench({"demo", "--out", dir + "/demo", "--calibration", mesh});
  EXPECT_EQ(demo_bad.exit_code, 2) << demo_bad.err;
  EXPECT_NE(demo_bad.err.find("--calibration: " + mesh), std::string::npos) << demo_bad.err;
  EXPECT_FALSE(fs::exists(dir + "/demo/reports/script.json"));
  // Outputs that cannot be written: a folder in the file's place, or a missing folder. Exit
  // code 2 before any work, the same for every command (some gave 1 after minutes of fitting,
  // and metaballs wrote its mesh before failing on --save-session's folder).
  fs::create_directories(dir + "/folder.obj");
  fs::create_directories(dir + "/folder.png");
  const std::string nowhere = dir + "/no/such/folder";
  const std::string session =
      (fs::path(SB_SOURCE_DIR) / "examples" / "metaballs" / "two_balls.json").string();
  for (const auto& [args, needle] : std::vector<std::pair<std::vector<std::string>, std::string>>{
           {{"convert", mesh, dir + "/folder.obj"}, "is a folder"},
           {{"calibrate", "--procedure", "registration", "--out", folder}, "is a folder"},
           {{"render", mesh, "--size", "32x24", "--out", dir + "/folder.png"}, "is a folder"},
           {{"convert", mesh, nowhere + "/x.ply"}, "OUT " + nowhere + "/x.ply: folder"},
           {{"flow", mesh, nowhere + "/x.ply", "--op", "grab", "--at", "0,0.1,0", "--to",
             "0,0.12,0"},
            "OUT " + nowhere + "/x.ply: folder"},
           {{"scrape", mesh, nowhere + "/x.ply", "--pass", "0,0,-0.2;0,0,0.2"}, "does not exist"},
           {{"nurbs", mesh, "--out", nowhere + "/x.step", "--at", "0,0.1,0", "--radius", "0.05"},
            "--out " + nowhere + "/x.step: folder"},
           {{"metaballs", session, "--out", nowhere + "/m.obj"}, "--out " + nowhere},
           {{"metaballs", session, "--out", dir + "/m.obj", "--save-session", nowhere + "/s.json"},
            "--save-session " + nowhere + "/s.json: folder"}}) {
    const auto r = run_sculptbench(args);
    EXPECT_EQ(r.exit_code, 2) << args[0] << ": " << r.err;
    EXPECT_NE(r.err.find(needle), std::string::npos) << needle << " not in: " << r.err;
    EXPECT_EQ(line_count(r.err), 1U) << r.err;
  }
  EXPECT_FALSE(fs::exists(dir + "/m.obj"));  // nothing written when one output cannot be
}

TEST(Cli, ConvertPicksFormatsByExtension) {
  const std::string dir = fresh_dir("convert");
  write_mesh(make_icosphere(0.5, 3), dir + "/a.obj");
  for (const auto& [out, binary] : std::vector<std::pair<std::string, bool>>{
           {"b.ply", true}, {"c.stl", false}, {"d.off", false}, {"e.om", false}}) {
    std::vector<std::string> args = {"convert", dir + "/a.obj", dir + "/" + out};
    if (binary) {
      args.push_back("--binary");
    }
    const auto r = run_sculptbench(args);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const auto j = mesh_info(dir + "/" + out);
    EXPECT_EQ(j["vertices"], 642);
    EXPECT_EQ(j["faces"], 1280);
    EXPECT_EQ(j["genus"], 0);
  }
  const auto r = run_sculptbench({"convert", dir + "/a.obj", dir + "/a.dat"});
  EXPECT_EQ(r.exit_code, 2);
}

// A write that cannot finish (a full disk; here a file size limit, which fails the same way)
// is exit code 1 naming the file and the reason, leaves no partial or temporary file, and
// keeps the file that was there. (OpenMesh's writers and stb's PNG writer checked no write:
// on a full disk they left truncated meshes and empty images and reported them written, and a
// live session then named a truncated mesh and removed its last good save.)
TEST(Cli, AWriteThatCannotFinishFailsAndLeavesTheOldFile) {
  const std::string dir = fresh_dir("full_disk");
  write_mesh(make_icosphere(0.5, 5), dir + "/a.ply");  // 10242 vertices: over 300 KB in any format
  const std::size_t limit = 64 * 1024;
  for (const auto& [out, binary] : std::vector<std::pair<std::string, bool>>{{"b.om", false},
                                                                             {"b.ply", true},
                                                                             {"b.ply", false},
                                                                             {"b.obj", false},
                                                                             {"b.stl", true},
                                                                             {"b.off", false},
                                                                             {"b.off", true}}) {
    SCOPED_TRACE(out + (binary ? " binary" : ""));
    const std::string path = dir + "/" + out;
    std::ofstream(path) << "the old file";
    std::vector<std::string> args = {"convert", dir + "/a.ply", path};
    if (binary) {
      args.push_back("--binary");
    }
    const auto r = run_sculptbench_with_file_limit(args, limit);
    EXPECT_EQ(r.exit_code, 1) << r.err;
    EXPECT_NE(r.err.find(path + ": writing"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("File too large"), std::string::npos) << r.err;
    EXPECT_EQ(read_file(path), "the old file");
  }
  const std::string png = dir + "/r.png";
  const auto r = run_sculptbench_with_file_limit(
      {"render", dir + "/a.ply", "--fit", "--size", "1200x900", "--out", png}, limit);
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find(png + ": cannot write the PNG file (File too large)"), std::string::npos)
      << r.err;
  EXPECT_FALSE(fs::exists(png));
  // Nothing but what was there: no temporary file left behind.
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) {
    names.push_back(e.path().filename().string());
  }
  std::sort(names.begin(), names.end());
  EXPECT_EQ(names, (std::vector<std::string>{"a.ply", "b.obj", "b.off", "b.om", "b.ply", "b.stl"}));
}

// Vertex normals a file has (here, not the faces' average) survive a conversion to a format that
// holds them; a file without them converts to one without them.
TEST(Cli, ConvertKeepsTheVertexNormalsTheInputHas) {
  const std::string dir = fresh_dir("convert_normals");
  auto sphere = make_icosphere(0.5, 2);
  for (const auto v : sphere.vertices()) {
    sphere.set_normal(v, (sphere.normal(v) + OpenMesh::Vec3d(0.3, 0.0, 0.0)).normalized());
  }
  write_mesh(sphere, dir + "/with.obj", {.vertex_normals = true});
  write_mesh(sphere, dir + "/without.obj");
  for (const std::string name : {"with", "without"}) {
    const auto r = run_sculptbench({"convert", dir + "/" + name + ".obj", dir + "/" + name + ".ply"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    sb::modeling::MeshLoadReport report;
    const auto back = sb::modeling::read_mesh(dir + "/" + name + ".ply", &report);
    EXPECT_EQ(report.normals_from_file, name == "with");
    EXPECT_EQ(mesh_info(dir + "/" + name + ".ply")["vertex_normals"], name == "with" ? "file" : "faces");
    if (report.normals_from_file) {
      for (const auto v : back.vertices()) {
        EXPECT_LT((back.normal(v) - sphere.normal(v)).norm(), 1e-6);
      }
    }
  }
}

TEST(Cli, DemoWritesItsModelsAndReportsThem) {
  const std::string dir = fresh_dir("demo");
  const auto r = run_sculptbench({"demo", "--out", dir, "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  ASSERT_GE(j["models"].size(), 2U);
  bool saw_torus = false;
  for (const auto& m : j["models"]) {
    EXPECT_TRUE(fs::exists(m["file"].get<std::string>()));
    EXPECT_EQ(m["closed"], true);
    EXPECT_EQ(m["manifold"], true);
    saw_torus |= m["genus"] == 1;
  }
  EXPECT_TRUE(saw_torus);
}

TEST(Cli, BenchPrintsTheDesignedJsonShape) {
  const auto r = run_sculptbench({"bench", "--only", "runtime", "--duration", "0.05", "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  ASSERT_TRUE(j.contains("machine"));
  ASSERT_TRUE(j["figures"].is_array());
  std::vector<std::string> names;
  for (const auto& f : j["figures"]) {
    for (const char* key : {"name", "value", "unit", "baseline", "ratio", "goal"}) {
      EXPECT_TRUE(f.contains(key)) << key;
    }
    names.push_back(f["name"]);
  }
  for (const char* want : {"runtime.loop_1000hz.lateness_p99_us", "runtime.loop_1000hz.on_time_fraction",
                           "runtime.loop_4000hz.lateness_p99_us"}) {
    EXPECT_NE(std::find(names.begin(), names.end(), want), names.end()) << want;
  }
}

}  // namespace
}  // namespace sb::testing
