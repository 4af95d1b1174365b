// Metaball session files: JSON round trip, validation errors, and `sculptbench metaballs`.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "app/metaball_session.h"
#include "modeling/mesh/mesh_info.h"
#include "modeling/mesh/mesh_io.h"
#include "modeling/metaballs/polygonise.h"
#include "tests/app/cli_runner.h"

namespace fs = std::filesystem;
namespace mb = sb::modeling::metaballs;
using sb::testing::fresh_dir;
using sb::testing::run_sculptbench;

namespace {

const std::string kTeddy = std::string(SB_SOURCE_DIR) + "/examples/metaballs/teddy.json";

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void write(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

}  // namespace

TEST(MetaballSession, JsonRoundTripRebuildsTheSameSurface) {
  const auto s = sb::app::load_metaball_session(kTeddy);
  EXPECT_EQ(s.model.balls.size(), 7u);
  EXPECT_EQ(s.model.lines.size(), 4u);
  EXPECT_EQ(s.joints.size(), 10u);
  EXPECT_EQ(s.timeline.keys().size(), 5u);
  const auto dir = fresh_dir("metaball_session_round_trip");
  const std::string copy = dir + "/copy.json";
  sb::app::save_metaball_session(s, copy);
  const auto t = sb::app::load_metaball_session(copy);
  mb::PolygoniseOptions o;
  o.resolution = 48;
  for (const double time : {0.0, 0.75, 1.5}) {
    const auto a = mb::polygonise(s.model_at(time), o);
    const auto b = mb::polygonise(t.model_at(time), o);
    EXPECT_EQ(a.positions, b.positions) << time;
    EXPECT_EQ(a.triangles, b.triangles) << time;
  }
  // Saving the reloaded session gives the same bytes (nothing is lost or reformatted).
  const std::string copy2 = dir + "/copy2.json";
  sb::app::save_metaball_session(t, copy2);
  EXPECT_EQ(slurp(copy), slurp(copy2));
  // No temporary file is left behind.
  std::size_t files = 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    (void)e;
    ++files;
  }
  EXPECT_EQ(files, 2u);
}

TEST(MetaballSession, TheAnimationMovesTheLimbsAndKeepsBoneLengths) {
  const auto s = sb::app::load_metaball_session(kTeddy);
  const auto sk = s.skeleton();
  const auto rest = s.model_at(0.0);
  const auto wave = s.model_at(0.5);
  const auto paw = *sk.find("right_paw");
  // The right paw (metaline 0, end b) is raised at 0.5 s.
  EXPECT_GT(wave.lines[0].b.y(), rest.lines[0].b.y() + 2.0);
  EXPECT_NEAR((wave.lines[0].b - wave.lines[0].a).norm(), sk.bone_length(paw), 1e-9);
  const auto p = sk.joint_positions(s.timeline.sample(1.25));
  for (std::size_t j = 0; j < sk.joint_count(); ++j) {
    if (const auto parent = sk.joints()[j].parent) {
      EXPECT_NEAR((p[j] - p[*parent]).norm(), sk.bone_length(j), 1e-9);
    }
  }
}

TEST(MetaballCommand, PolygonisesTheTeddyIntoOneClosedManifold) {
  const auto dir = fresh_dir("metaball_command_teddy");
  for (const char* time : {"0", "0.5", "1.5"}) {
    const std::string out = dir + "/teddy_" + time + ".ply";
    const auto r = run_sculptbench({"metaballs", kTeddy, "--out", out, "--time", time,
                                    "--resolution", "64"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    sb::modeling::MeshLoadReport report;
    const auto mesh = sb::modeling::read_mesh(out, &report);
    const auto info = sb::modeling::compute_mesh_info(mesh, report.repairs());
    EXPECT_TRUE(info.closed);
    EXPECT_TRUE(info.manifold);
    EXPECT_EQ(info.components, 1u) << time;
    EXPECT_EQ(info.genus.value_or(-1), 0) << time;
    EXPECT_TRUE(info.outward_oriented);
    // Metres: the teddy is about 10 model units (0.02 m each) wide.
    EXPECT_GT(info.bbox_max.x() - info.bbox_min.x(), 0.1);
    EXPECT_LT(info.bbox_max.x() - info.bbox_min.x(), 0.4);
    // The file carries the field's normals (its gradient), which the faces' average is not.
    ASSERT_TRUE(report.normals_from_file) << time;
    const auto session = sb::app::load_metaball_session(kTeddy);
    mb::PolygoniseOptions po;
    po.resolution = 64;
    const auto surface = mb::polygonise(session.model_at(std::stod(time)), po);
    ASSERT_EQ(mesh.n_vertices(), surface.normals.size());
    auto faces_average = mesh;
    faces_average.update_vertex_normals();
    double worst = 0.0;
    double off_faces = 0.0;
    for (const auto v : mesh.vertices()) {
      const auto& n = mesh.normal(v);
      const Eigen::Vector3d field = surface.normals[static_cast<std::size_t>(v.idx())];
      worst = std::max(worst, (Eigen::Vector3d(n[0], n[1], n[2]) - field).norm());
      off_faces = std::max(off_faces, (n - faces_average.normal(v)).norm());
    }
    EXPECT_LT(worst, 1e-6) << time;  // PLY stores float32
    EXPECT_GT(off_faces, 1e-3) << time;
  }
}

TEST(MetaballCommand, SameInputGivesByteIdenticalMeshes) {
  const auto dir = fresh_dir("metaball_command_determinism");
  const auto a = run_sculptbench(
      {"metaballs", kTeddy, "--out", dir + "/a.obj", "--time", "0.8", "--resolution", "56"});
  const auto b = run_sculptbench({"metaballs", kTeddy, "--out", dir + "/b.obj", "--time", "0.8",
                                  "--resolution", "56", "--threads", "1"});
  ASSERT_EQ(a.exit_code, 0) << a.err;
  ASSERT_EQ(b.exit_code, 0) << b.err;
  const std::string ta = slurp(dir + "/a.obj");
  EXPECT_FALSE(ta.empty());
  EXPECT_EQ(ta, slurp(dir + "/b.obj"));
}

TEST(MetaballCommand, SavedSessionRebuildsTheSameMesh) {
  const auto dir = fresh_dir("metaball_command_round_trip");
  const auto a = run_sculptbench({"metaballs", kTeddy, "--out", dir + "/a.off", "--time", "1.2",
                                  "--resolution", "40", "--save-session", dir + "/s.json"});
  ASSERT_EQ(a.exit_code, 0) << a.err;
  const auto b = run_sculptbench({"metaballs", dir + "/s.json", "--out", dir + "/b.off",
                                  "--time", "1.2", "--resolution", "40"});
  ASSERT_EQ(b.exit_code, 0) << b.err;
  EXPECT_EQ(slurp(dir + "/a.off"), slurp(dir + "/b.off"));
}

TEST(MetaballCommand, BadSessionFilesExitWithCode2) {
  const auto dir = fresh_dir("metaball_command_bad");
  const std::string head = R"({"format": "sculptbench-metaballs", "version": 1, "iso_level": 1.0, )";
  struct Case {
    std::string name;
    std::string text;
    std::string expect;  // in the message
  };
  const std::vector<Case> cases = {
      {"not_json", "{ nope", "not valid JSON"},
      {"format", R"({"format": "other", "version": 1, "iso_level": 1})", "format"},
      {"version", R"({"format": "sculptbench-metaballs", "version": 2, "iso_level": 1})",
       "version = 2"},
      {"iso", R"({"format": "sculptbench-metaballs", "version": 1, "iso_level": -1})",
       "iso_level = -1"},
      {"influence", head + R"("metaballs": [{"centre": [0, 0, 0], "influence": 0}]})",
       "metaballs[0].influence = 0"},
      {"centre", head + R"("metaballs": [{"centre": [0, 0], "influence": 2}]})",
       "metaballs[0].centre"},
      {"kernel", head + R"("kernel": "gaussian"})", "kernel"},
      {"parent",
       head +
           R"("metaballs": [{"centre": [0, 0, 0], "influence": 2}, {"centre": [1, 0, 0], "influence": 2}],
        "skeleton": {"joints": [{"name": "a", "parent": null, "metaball": 0},
                                {"name": "b", "parent": "zz", "metaball": 1}]}})",
       "skeleton.joints[1].parent"},
      {"anchor", head + R"("metaballs": [{"centre": [0, 0, 0], "influence": 2}],
        "skeleton": {"joints": [{"name": "a", "parent": null, "metaball": 3}]}})",
       "skeleton.joints[0].metaball = 3"},
      {"keyjoint",
       head +
           R"("metaballs": [{"centre": [0, 0, 0], "influence": 2}, {"centre": [1, 0, 0], "influence": 2}],
        "skeleton": {"joints": [{"name": "a", "parent": null, "metaball": 0},
                                {"name": "b", "parent": "a", "metaball": 1}]},
        "animation": {"keyframes": [{"time_s": 0, "rotations": {"q": {"axis": [0, 0, 1], "angle_deg": 3}}}]}})",
       "rotations.q"},
      // Metres per unit past a kilometre: the mesh in metres overflowed to -inf, written as
      // such with exit code 0.
      {"unit", head + R"("unit_m": 1e300, "metaballs": [{"centre": [0, 0, 0], "influence": 2}]})",
       "unit_m = 1e+300"},
      // Huge but finite values: the grid's cells became infinite and the surface vanished, rc 0.
      {"far_centre",
       head +
           R"("metaballs": [{"centre": [1e308, 0, 0], "influence": 2}, {"centre": [0, 0, 0], "influence": 2}]})",
       "metaballs[0].centre = [1e+308,0,0], expected an array of 3 numbers within +-1e6"},
      {"strong", head + R"("metaballs": [{"centre": [0, 0, 0], "influence": 1e300}]})",
       "metaballs[0].influence = 1e+300, expected a number > 0 and at most 1e+09"},
      {"far_line", head + R"("metalines": [{"a": [0, 0, 0], "b": [0, -2e6, 0], "influence": 2}]})",
       "metalines[0].b"},
      {"support", head + R"("kernel": "bounded", "support_radius": 1e308})",
       "support_radius = 1e+308"},
      // A typo read as nothing: "metaball" as no metaballs at all, "centr" as a missing centre.
      {"typo", head + R"("metaball": [{"centre": [0, 0, 0], "influence": 2}]})", "metaball = [{"},
      {"typo_inner", head + R"("metaballs": [{"centre": [0, 0, 0], "influence": 2, "colour": 1}]})",
       "metaballs[0].colour = 1, expected a known field (centre, influence)"},
      // Integers beyond an int used to wrap: version 2^32 + 1 read as 1, resolution 2^32 + 2 as 2.
      {"version_wrap",
       R"({"format": "sculptbench-metaballs", "version": 4294967297, "iso_level": 1})",
       "version = 4294967297"},
      {"resolution_wrap", head + R"("resolution": 4294967298})", "resolution = 4294967298"},
      // Rotations whose length overflows used to normalise to zero, no rotation at all; an angle
      // whose radians overflow, to a rotation by infinity.
      {"quaternion_huge",
       head +
           R"("metaballs": [{"centre": [0, 0, 0], "influence": 2}, {"centre": [1, 0, 0], "influence": 2}],
        "skeleton": {"joints": [{"name": "a", "parent": null, "metaball": 0},
                                {"name": "b", "parent": "a", "metaball": 1}]},
        "animation": {"keyframes": [{"time_s": 0, "rotations": {"b": {"quaternion": [1e300, 1e300, 0, 0]}}}]}})",
       "rotations.b.quaternion"},
      {"angle_huge",
       head +
           R"("metaballs": [{"centre": [0, 0, 0], "influence": 2}, {"centre": [1, 0, 0], "influence": 2}],
        "skeleton": {"joints": [{"name": "a", "parent": null, "metaball": 0},
                                {"name": "b", "parent": "a", "metaball": 1}]},
        "animation": {"keyframes": [{"time_s": 0, "rotations": {"b": {"axis": [0, 0, 1], "angle_deg": 1e308}}}]}})",
       "rotations.b.angle_deg"},
  };
  for (const auto& c : cases) {
    const std::string path = dir + "/" + c.name + ".json";
    write(path, c.text);
    const auto r = run_sculptbench({"metaballs", path, "--out", dir + "/x.obj"});
    EXPECT_EQ(r.exit_code, 2) << c.name << ": " << r.err;
    EXPECT_NE(r.err.find(path), std::string::npos) << c.name << ": " << r.err;
    EXPECT_NE(r.err.find(c.expect), std::string::npos) << c.name << ": " << r.err;
    EXPECT_FALSE(fs::exists(dir + "/x.obj")) << c.name;
  }
  const auto missing = run_sculptbench({"metaballs", dir + "/none.json", "--out", dir + "/x.obj"});
  EXPECT_EQ(missing.exit_code, 2);
  const auto bad_out = run_sculptbench({"metaballs", kTeddy, "--out", dir + "/x.xyz"});
  EXPECT_EQ(bad_out.exit_code, 2);
}
