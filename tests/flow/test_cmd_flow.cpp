// `sculptbench flow`: every operation end to end through the real executable (cut, stitch and
// paste included), and bad parameters exit with code 2.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "modeling/flow/sampled_volume.h"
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
      {{"--op", "drill", "--primitive", "cylinder", "--centre", "0,1,0", "--radius", "0.25",
        "--half-length", "0.4", "--sharpen"}, -1},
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

// Drilling rounds the rim of the hole; --sharpen gives the crease back: the rim's faces meet
// the top at a steeper angle than without it.
TEST(FlowCommand, SharpenRecoversTheRimOfADrilledHole) {
  const std::string dir = fresh_dir("flow_cmd_sharpen");
  const std::string in = dir + "/box.obj";
  write_mesh(make_box(Eigen::Vector3d(-1, -1, -1), Eigen::Vector3d(1, 1, 1), 16), in);
  const auto sharpest = [](const TriMesh& m) {
    double worst = 0.0;
    for (auto e : m.edges()) {
      if (m.is_boundary(e)) continue;
      const auto n0 = m.calc_face_normal(m.face_handle(m.halfedge_handle(e, 0)));
      const auto n1 = m.calc_face_normal(m.face_handle(m.halfedge_handle(e, 1)));
      const auto mid = 0.5 * (m.point(m.from_vertex_handle(m.halfedge_handle(e, 0))) +
                              m.point(m.to_vertex_handle(m.halfedge_handle(e, 0))));
      if (mid[1] < 0.7 || std::abs(mid[0]) > 0.6 || std::abs(mid[2]) > 0.6) continue;  // the rim
      worst = std::max(worst, std::acos(std::clamp(double(OpenMesh::dot(n0, n1)), -1.0, 1.0)));
    }
    return worst * 180.0 / 3.14159265358979;
  };
  double angle[2] = {0.0, 0.0};
  for (int k = 0; k < 2; ++k) {
    const std::string out = dir + "/drilled" + std::to_string(k) + ".ply";
    std::vector<std::string> args = {"--json", "flow", in, out, "--op", "drill",
                                     "--primitive", "cylinder", "--centre", "0,1,0",
                                     "--radius", "0.35", "--half-length", "0.3"};
    if (k == 1) args.push_back("--sharpen");
    const auto r = run_sculptbench(args);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const TriMesh m = read_mesh(out);
    const auto info = compute_mesh_info(m);
    EXPECT_TRUE(info.closed && info.manifold);
    angle[k] = sharpest(m);
    if (k == 1) {
      EXPECT_EQ(r.out.find("\"sharpened_vertices\": null"), std::string::npos) << r.out;
    }
  }
  EXPECT_GT(angle[1], angle[0] + 5.0) << "without " << angle[0] << " with " << angle[1];
}

// A sampled volume file blends and drills like a primitive; a bad one is exit code 2.
TEST(FlowCommand, SampledVolumeFromAFileBlendsAndDrills) {
  const std::string dir = fresh_dir("flow_cmd_volume");
  const std::string in = sphere_file(dir);
  const double volume0 = compute_mesh_info(read_mesh(in)).volume.value();
  flow::ImplicitPrimitive ball;
  ball.centre_m = Eigen::Vector3d(0, 1, 0);
  ball.radius_m = 0.4;
  const auto v = flow::sample_volume(
      [&](const Eigen::Vector3d& x) { return flow::signed_distance(ball, x); },
      Eigen::Vector3d(-0.6, 0.4, -0.6), Eigen::Vector3d(0.6, 1.6, 0.6), 0.04);
  flow::save_volume(v, dir + "/ball.json");
  for (const std::string op : {"blend", "drill"}) {
    const std::string out = dir + "/" + op + ".ply";
    const auto r = run_sculptbench({"flow", in, out, "--op", op, "--volume", dir + "/ball.json"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const auto info = compute_mesh_info(read_mesh(out));
    EXPECT_TRUE(info.closed && info.manifold);
    const double dv = info.volume.value() - volume0;
    EXPECT_GT(op == "blend" ? dv : -dv, 1e-3) << op;
  }
  {
    std::ofstream(dir + "/bad.json") << R"({"format": "sculptbench-volume", "version": 1,
      "dims": [2, 2, 2], "origin_m": [0, 0, 0], "spacing_m": 0, "values": [0,0,0,0,0,0,0,0]})";
  }
  const auto r = run_sculptbench(
      {"flow", in, dir + "/x.ply", "--op", "blend", "--volume", dir + "/bad.json"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("spacing_m"), std::string::npos) << r.err;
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
      {"flow", in, out, "--op", "sharpen", "--at", "0,1,0"},  // no --radius
      {"flow", in, out, "--op", "smooth", "--at", "0,1,0", "--radius", "1", "--time", "1",
       "--edge-min", "0.2", "--edge-max", "0.3"},
      {"flow", in, dir + "/out.xyz", "--op", "grab", "--at", "0,1,0", "--to", "0,2,0"},
      {"flow", dir + "/missing.obj", out, "--op", "grab", "--at", "0,1,0", "--to", "0,2,0"},
      // Strokes needing millions of blobs (a coordinate off, a radius in nanometres) and lengths
      // far beyond the mesh's size: refused at once, not hours of flow and gigabytes of blobs.
      {"flow", in, out, "--op", "emboss", "--stroke", "1e6,0,0;0,1,0", "--blob-radius", "0.01"},
      {"flow", in, out, "--op", "emboss", "--stroke", "0,1,0;0.02,1,0", "--blob-radius", "1e-9"},
      {"flow", in, out, "--op", "engrave", "--stroke", "0,1,0;0.02,1,0", "--blob-radius", "1e308"},
      {"flow", in, out, "--op", "blend", "--primitive", "sphere", "--centre", "0,1,0", "--radius",
       "1e308"},
      {"flow", in, out, "--op", "blend", "--primitive", "box", "--centre", "0,1,0", "--half-extent",
       "0,0,0"},
  };
  for (const auto& args : bad) {
    const auto r = run_sculptbench(args);
    std::string joined;
    for (const auto& a : args) joined += a + " ";
    EXPECT_EQ(r.exit_code, 2) << joined << "\n" << r.err;
    EXPECT_FALSE(r.err.empty()) << joined;
  }
  // A drill wider than the sphere through its middle cannot part it by carving (its fronts
  // would cross and turn inside out): refused, nothing written, with or without merging.
  for (const char* merge : {"", "--merge"}) {
    std::vector<std::string> args = {"flow", in, out, "--op", "drill", "--primitive", "cylinder",
                                     "--centre", "0,0,0", "--radius", "2.5", "--half-length", "0.4"};
    if (*merge != 0) args.push_back(merge);
    const auto r = run_sculptbench(args);
    EXPECT_EQ(r.exit_code, 2) << merge << "\n" << r.err;
    EXPECT_NE(r.err.find("fronts crossed"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("cut the mesh in two"), std::string::npos) << r.err;
    EXPECT_FALSE(std::filesystem::exists(out));
  }
}

TEST(FlowCommand, MergeDrillsThroughAndJoinsParts) {
  const std::string dir = fresh_dir("flow_cmd_merge");
  const std::string in = dir + "/sphere4.obj";
  write_mesh(make_icosphere(1.0, 4), in);
  // Drilling right through with --merge: the fronts meet and merge into a hole (genus 1).
  const std::vector<std::string> drill = {"--op", "drill", "--primitive", "cylinder",
                                          "--centre", "0,0,0", "--radius", "0.25",
                                          "--half-length", "1.5", "--edge-min", "0.03",
                                          "--edge-max", "0.1", "--speed", "0.5",
                                          "--max-steps", "2000"};
  {
    std::vector<std::string> args = {"--json", "flow", in, dir + "/hole.ply", "--merge"};
    args.insert(args.end(), drill.begin(), drill.end());
    const auto r = run_sculptbench(args);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_NE(r.out.find("\"merges\": 1"), std::string::npos) << r.out;
    const auto info = compute_mesh_info(read_mesh(dir + "/hole.ply"));
    EXPECT_TRUE(info.closed && info.manifold);
    EXPECT_EQ(info.genus.value_or(-1), 1);
    EXPECT_EQ(info.components, 1u);
  }
  // Merge on request: two spheres 0.05 apart become one component.
  TriMesh two = make_icosphere(1.0, 3);
  TriMesh b = make_icosphere(1.0, 3);
  for (auto v : two.vertices()) two.set_point(v, two.point(v) + OpenMesh::Vec3d(-1.025, 0, 0));
  for (auto v : b.vertices()) b.set_point(v, b.point(v) + OpenMesh::Vec3d(1.025, 0, 0));
  append_mesh(two, b);
  const std::string pair = dir + "/pair.obj";
  write_mesh(two, pair);
  const auto r = run_sculptbench({"--json", "flow", pair, dir + "/joined.ply", "--op", "merge"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("\"components\": 1"), std::string::npos) << r.out;
  const auto info = compute_mesh_info(read_mesh(dir + "/joined.ply"));
  EXPECT_TRUE(info.closed && info.manifold);
  EXPECT_EQ(info.components, 1u);
  EXPECT_EQ(info.genus.value_or(-1), 0);
  // Bad merge parameters exit with code 2.
  EXPECT_EQ(run_sculptbench({"flow", pair, dir + "/x.ply", "--op", "merge", "--max-merges", "0"})
                .exit_code,
            2);
}


TEST(FlowCommand, CutStitchAndPaste) {
  const std::string dir = fresh_dir("flow_cmd_cut_paste");
  // Cut: the cap above y = 0.3 goes, one loop on the plane.
  const std::string sphere = dir + "/sphere4.obj";
  write_mesh(make_icosphere(1.0, 4), sphere);
  {
    const auto r = run_sculptbench({"--json", "flow", sphere, dir + "/cut.ply", "--op", "cut",
                                    "--primitive", "box", "--centre", "0,2.3,0", "--half-extent",
                                    "3,2,3"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_NE(r.out.find("\"cut_loops\": 1"), std::string::npos) << r.out;
    const auto info = compute_mesh_info(read_mesh(dir + "/cut.ply"));
    EXPECT_TRUE(info.manifold);
    EXPECT_EQ(info.boundary_loops, 1u);
    EXPECT_LE(info.bbox_max.y(), 0.3 + 1e-6);
  }
  // Cut a tube in two, then stitch the two cut loops back: one component, its two ends left.
  const std::string tube = dir + "/tube.obj";
  write_mesh(make_open_cylinder(0.5, 2.0, 32, 40), tube);
  {
    const auto r = run_sculptbench({"flow", tube, dir + "/halves.obj", "--op", "cut",
                                    "--primitive", "box", "--centre", "0,1.02,0",
                                    "--half-extent", "1,0.13,1"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const auto halves = compute_mesh_info(read_mesh(dir + "/halves.obj"));
    EXPECT_EQ(halves.components, 2u);
    EXPECT_EQ(halves.boundary_loops, 4u);
    const auto s = run_sculptbench({"--json", "flow", dir + "/halves.obj", dir + "/joined.ply",
                                    "--op", "stitch", "--at", "0.5,0.9,0", "--to", "0.5,1.15,0"});
    ASSERT_EQ(s.exit_code, 0) << s.err;
    const auto info = compute_mesh_info(read_mesh(dir + "/joined.ply"));
    EXPECT_TRUE(info.manifold);
    EXPECT_EQ(info.components, 1u);
    EXPECT_EQ(info.boundary_loops, 2u);
    EXPECT_EQ(info.euler_characteristic, 0);
  }
  // Paste a bumpy sheet onto the sphere: closed, genus 0, the bump standing out.
  TriMesh sheet = make_grid(-0.3, 0.3, -0.3, 0.3, 24, 24, 1.03);
  for (auto v : sheet.vertices()) {
    auto p = sheet.point(v);
    p[1] += 0.08 * std::exp(-(p[0] * p[0] + p[2] * p[2]) / (0.05 * 0.05));
    sheet.set_point(v, p);
  }
  const std::string patch = dir + "/sheet.obj";
  write_mesh(sheet, patch);
  {
    const auto r = run_sculptbench({"--json", "flow", sphere, dir + "/pasted.ply", "--op",
                                    "paste", "--source", patch});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const auto info = compute_mesh_info(read_mesh(dir + "/pasted.ply"));
    EXPECT_TRUE(info.closed && info.manifold);
    EXPECT_EQ(info.genus.value_or(-1), 0);
    EXPECT_NEAR(info.bbox_max.y(), 1.08, 0.005);
  }
  // Bad input: exit code 2 with the file, field or value named.
  struct Bad {
    std::vector<std::string> args;
    std::string named;
  };
  const std::vector<Bad> bad = {
      {{"flow", sphere, dir + "/x.ply", "--op", "cut", "--primitive", "sphere", "--centre",
        "5,0,0", "--radius", "0.5"},
       "removes nothing"},
      {{"flow", sphere, dir + "/x.ply", "--op", "cut", "--primitive", "sphere", "--centre",
        "0,1,0", "--radius", "0.5", "--keep", "sideways"},
       "sideways"},
      {{"flow", sphere, dir + "/x.ply", "--op", "stitch", "--at", "0,1,0", "--to", "0,-1,0"},
       "0 boundary loops"},
      {{"flow", dir + "/halves.obj", dir + "/x.ply", "--op", "stitch", "--at", "0.5,0.9,0",
        "--to", "0.5,0.91,0"},
       "same boundary loop"},
      {{"flow", sphere, dir + "/x.ply", "--op", "paste", "--source", sphere},
       "source boundary_loops = 0"},
      {{"flow", sphere, dir + "/x.ply", "--op", "paste"}, "--source"},
  };
  for (const auto& b : bad) {
    const auto r = run_sculptbench(b.args);
    EXPECT_EQ(r.exit_code, 2) << b.named << "\n" << r.err;
    EXPECT_NE(r.err.find(b.named), std::string::npos) << r.err;
  }
}

}  // namespace
}  // namespace sb::modeling
