// The surface-flow tools of a session driven directly (app/flow_tool.h): tool choice, emboss and
// engrave strokes drawn by a closed hand, the contact force a drawing hand feels (compressive
// only when inside, friction opposite the tangential motion), blend and drill with a primitive
// placed at the hand (with topology change), and exact undo of each operation through the
// session's History.
#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

#include "app/flow_tool.h"
#include "app/history.h"
#include "app/render_support.h"
#include "modeling/mesh/mesh_info.h"

namespace sb::app {
namespace {
namespace fs = std::filesystem;
using V3 = Eigen::Vector3d;

constexpr double kR = 0.05;
constexpr std::int64_t kTick = 16'666'667;

FlowToolSpec sphere_spec(int subdivisions = 4) {
  FlowToolSpec s;
  s.sphere_centre_m = V3::Zero();
  s.sphere_radius_m = kR;
  s.sphere_subdivisions = subdivisions;
  return s;
}

// Drives the tool like the session: one call per geometry update.
struct Driver {
  FlowTool& tool;
  std::int64_t t_ns = 0;
  void step(bool closed, const V3& p, int n = 1) {
    for (int i = 0; i < n; ++i) {
      tool.step(t_ns, true, closed, p);
      t_ns += kTick;
    }
  }
  void settle() {
    for (int i = 0; i < 2000 && tool.flowing(); ++i) {
      step(false, V3(0.0, 0.0, 0.3));
    }
  }
  // Closes the hand at p for a few ticks (placing a primitive there), opens it, and lets the
  // surface come to rest.
  void close_once_at(const V3& p) {
    step(false, p, 2);
    step(true, p, 3);
    step(false, p, 2);
    settle();
  }
};

// On the sphere at angle a (radians) from +z toward +x, at radius r.
V3 at(double a, double r) { return {r * std::sin(a), 0.0, r * std::cos(a)}; }

// A folder of its own for one test's outputs.
fs::path outputs_dir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("sb_flow_tool_" + name);
  fs::create_directories(dir);
  return dir;
}

std::string mesh_bytes(const FlowTool& tool, const std::string& name) {
  const fs::path dir = outputs_dir(name);
  tool.write_outputs(dir);
  std::ifstream f(dir / "flow_mesh.ply", std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// Largest and smallest distance from the centre of the vertices within `radius` of p.
std::pair<double, double> radial_range(const FlowTool& tool, const V3& p, double radius) {
  double lo = 1e9, hi = 0.0;
  const auto& mesh = tool.mesh();
  for (const auto v : mesh.vertices()) {
    if (mesh.status(v).deleted()) continue;
    const V3 x(mesh.point(v)[0], mesh.point(v)[1], mesh.point(v)[2]);
    if ((x - p).norm() < radius) {
      lo = std::min(lo, x.norm());
      hi = std::max(hi, x.norm());
    }
  }
  return {lo, hi};
}

// The mesh's checks, on a compacted copy (merges and collapses leave deleted elements).
modeling::MeshInfo info_of(const FlowTool& tool) {
  modeling::TriMesh m = tool.mesh();
  m.garbage_collection();
  return modeling::compute_mesh_info(m);
}

FlowToolChoice stroke_tool(FlowToolKind kind) {
  FlowToolChoice c;
  c.kind = kind;
  c.stroke.radius_m = 0.006;
  c.speed_m_per_s = 0.03;
  return c;
}

// A drill along z whose cylinder (radius r, 16 cm long) runs through the sphere from a hand
// closing 6 cm in front of it.
FlowToolChoice through_drill(double r) {
  FlowToolChoice c;
  c.kind = FlowToolKind::kDrill;
  c.primitive.kind = modeling::flow::ImplicitPrimitive::Kind::kCylinder;
  c.primitive.radius_m = r;
  c.primitive.half_length_m = 0.08;
  c.primitive.axis = V3::UnitZ();
  c.offset_m = V3(0.0, 0.0, -0.06);
  c.speed_m_per_s = 0.04;
  return c;
}

// Draws a stroke along the surface at +z, pressing `press_m` in, then opens the hand.
void draw_on_surface(Driver& d, double press_m) {
  d.step(false, at(-0.3, kR + 0.02), 3);
  for (int i = 0; i <= 20; ++i) {
    d.step(true, at(-0.3 + 0.03 * i, kR - press_m), 2);
  }
  d.step(false, at(0.3, kR + 0.02), 2);
  d.settle();
}

TEST(FlowTool, EmbossRaisesTheSurfaceWhereTheStrokeWasAndUndoRestoresIt) {
  FlowTool tool(sphere_spec());
  History history;
  tool.set_history(&history);
  const std::string before = mesh_bytes(tool, "emboss_before");
  tool.set_tool(stroke_tool(FlowToolKind::kEmboss));
  EXPECT_EQ(tool.tool(), FlowToolKind::kEmboss);
  Driver d{tool};
  draw_on_surface(d, 0.002);
  ASSERT_FALSE(tool.flowing());
  ASSERT_EQ(history.undo_depth(), 1U);
  EXPECT_EQ(history.labels().back(), "flow: emboss 1");
  const auto [lo, hi] = radial_range(tool, at(0.0, kR), 0.01);
  EXPECT_GT(hi, kR + 0.003) << "the stroke's ridge";
  const auto [blo, bhi] = radial_range(tool, at(M_PI, kR), 0.01);
  EXPECT_NEAR(blo, kR, 1e-3) << "the far side stays";
  EXPECT_NEAR(bhi, kR, 1e-3);
  const auto info = info_of(tool);
  EXPECT_TRUE(info.manifold);
  EXPECT_EQ(info.genus.value_or(-1), 0);
  ASSERT_TRUE(history.undo());
  EXPECT_EQ(mesh_bytes(tool, "emboss_undone"), before);
  ASSERT_TRUE(history.redo());
  EXPECT_NE(mesh_bytes(tool, "emboss_redone"), before);
  history.clear();
}

TEST(FlowTool, EngraveLowersTheSurfaceWhereTheStrokeWas) {
  FlowTool tool(sphere_spec());
  History history;
  tool.set_history(&history);
  tool.set_tool(stroke_tool(FlowToolKind::kEngrave));
  Driver d{tool};
  draw_on_surface(d, 0.002);
  ASSERT_EQ(history.undo_depth(), 1U);
  EXPECT_EQ(history.labels().back(), "flow: engrave 1");
  const auto [lo, hi] = radial_range(tool, at(0.0, kR), 0.015);
  EXPECT_LT(lo, kR - 0.003) << "the stroke's groove";
  EXPECT_LE(hi, kR + 1e-3);
  history.clear();
}

TEST(FlowTool, ADrawingHandFeelsCompressionOnlyInsideAndFrictionAgainstItsMotion) {
  FlowTool tool(sphere_spec());
  FlowToolChoice c = stroke_tool(FlowToolKind::kEmboss);
  c.contact_stiffness_n_per_m = 400.0;
  c.friction = 0.5;
  tool.set_tool(c);
  Driver d{tool};
  EXPECT_EQ(tool.snapshot()->contact.count, 0);
  EXPECT_EQ(tool.snapshot()->force_at(at(0.0, kR - 0.003)).norm(), 0.0) << "not drawing";
  d.step(true, at(0.0, kR - 0.003), 2);  // the hand closes 3 mm inside: drawing
  const auto s = tool.snapshot();
  ASSERT_GT(s->contact.count, 0);
  const V3 n = at(0.0, 1.0);
  // Inside: the opposite of the compressive force pushes the hand out, lambda times the depth.
  const V3 f_in = s->force_at(at(0.0, kR - 0.003));
  EXPECT_GT(f_in.dot(n), 0.0);
  EXPECT_NEAR(f_in.norm(), 400.0 * 0.003, 0.25 * 400.0 * 0.003);
  // Outside: nothing, whatever the motion.
  EXPECT_EQ(s->force_at(at(0.0, kR + 0.003), V3(0.1, 0.0, 0.0)).norm(), 0.0);
  // Moving along +x inside: friction opposes the motion, mu |f_n|.
  const V3 f_move = s->force_at(at(0.0, kR - 0.003), V3(0.1, 0.0, 0.0));
  const V3 friction = f_move - f_in;
  EXPECT_LT(friction.x(), 0.0);
  EXPECT_NEAR(friction.norm(), 0.5 * f_in.norm(), 0.05 * f_in.norm());
  EXPECT_NEAR(friction.dot(n), 0.0, 0.1 * friction.norm()) << "tangential";
  // Pressing harder makes a stronger blob (the brush rule): the pressure is recorded.
  d.step(true, at(0.05, kR - 0.006), 2);
  EXPECT_GT(tool.snapshot()->force_at(at(0.05, kR - 0.006)).norm(), f_in.norm());
  d.step(false, at(0.05, kR + 0.02), 2);
  EXPECT_EQ(tool.snapshot()->contact.count, 0) << "the hand opened: no contact";
}

TEST(FlowTool, DrillingACylinderThroughTheSphereMakesAHoleAndUndoRestoresIt) {
  FlowTool tool(sphere_spec());
  History history;
  tool.set_history(&history);
  const std::string before = mesh_bytes(tool, "drill_before");
  tool.set_tool(through_drill(0.015));
  Driver d{tool};
  d.close_once_at(V3(0.0, 0.0, 0.06));
  ASSERT_FALSE(tool.flowing());
  const auto info = info_of(tool);
  EXPECT_TRUE(info.manifold);
  EXPECT_TRUE(info.closed);
  EXPECT_EQ(info.genus.value_or(-1), 1) << tool.write_outputs(outputs_dir("drill_outputs")).dump();
  EXPECT_EQ(history.labels().back(), "flow: drill 1");
  ASSERT_TRUE(history.undo());
  EXPECT_EQ(mesh_bytes(tool, "drill_undone"), before);
  history.clear();
}

// A drill wider than the sphere (a 20 cm cylinder through its middle) cannot part it by
// carving: the operation is refused when its fronts cross, the mesh is as before, nothing is in
// the history, and the summary counts it.
TEST(FlowTool, ADrillWiderThanTheSphereIsRefusedAndLeavesTheMesh) {
  FlowTool tool(sphere_spec());
  History history;
  tool.set_history(&history);
  const std::string before = mesh_bytes(tool, "wide_drill_before");
  FlowToolChoice c = through_drill(0.2);
  c.primitive.half_length_m = 0.02;  // a band around the equator, not the whole sphere
  c.offset_m = V3(0.0, 0.0, -0.06);
  tool.set_tool(c);
  Driver d{tool};
  d.close_once_at(V3(0.0, 0.0, 0.06));
  ASSERT_FALSE(tool.flowing());
  EXPECT_EQ(mesh_bytes(tool, "wide_drill_after"), before);
  EXPECT_TRUE(history.labels().empty());
  const auto summary = tool.write_outputs(outputs_dir("wide_drill_outputs"));
  EXPECT_EQ(summary["refused"], 1) << summary.dump();
  EXPECT_EQ(summary["drills"], 0);
  history.clear();
}

TEST(FlowTool, BlendingATorusRingThroughTheSphereAddsAHandle) {
  FlowTool tool(sphere_spec());
  History history;
  tool.set_history(&history);
  const std::string before = mesh_bytes(tool, "blend_before");
  FlowToolChoice c;
  c.kind = FlowToolKind::kBlend;
  c.primitive.kind = modeling::flow::ImplicitPrimitive::Kind::kTorus;
  c.primitive.radius_m = 0.035;
  c.primitive.minor_radius_m = 0.008;
  c.primitive.axis = V3::UnitZ();
  c.offset_m = V3(-0.05, 0.0, 0.0);  // the ring's centre at x = 0.03: half of it outside
  c.speed_m_per_s = 0.04;
  tool.set_tool(c);
  Driver d{tool};
  d.step(true, V3(0.08, 0.0, 0.0), 3);
  d.step(false, V3(0.08, 0.0, 0.0), 2);
  d.settle();
  const auto info = info_of(tool);
  EXPECT_TRUE(info.manifold);
  EXPECT_EQ(info.genus.value_or(-1), 1) << tool.write_outputs(outputs_dir("blend_outputs")).dump();
  EXPECT_EQ(history.labels().back(), "flow: blend 1");
  ASSERT_TRUE(history.undo());
  EXPECT_EQ(mesh_bytes(tool, "blend_undone"), before);
  history.clear();
}

TEST(FlowTool, ABoxHeldInTheHandTurnsWithIt) {
  // A slot 4 cm long, 1.2 cm wide and 2 cm deep, sunk into the sphere's top (+z): the hand is
  // turned a quarter about z, so the slot's length (the box's x) runs along the world's y.
  FlowTool tool(sphere_spec());
  FlowToolChoice c;
  c.kind = FlowToolKind::kDrill;
  c.primitive.kind = modeling::flow::ImplicitPrimitive::Kind::kBox;
  c.primitive.half_extent_m = V3(0.02, 0.006, 0.02);
  c.primitive.radius_m = c.primitive.half_extent_m.norm();
  c.axis_from_hand = 1;  // "hand_y": the box takes the hand's frame
  c.centre_m = V3(0.0, 0.0, kR);
  c.speed_m_per_s = 0.04;
  tool.set_tool(c);
  const Eigen::Matrix3d turned =
      Eigen::AngleAxisd(0.5 * 3.14159265358979, V3::UnitZ()).toRotationMatrix();
  std::int64_t t = 0;
  for (int i = 0; i < 6; ++i, t += kTick) {
    tool.step(t, true, i >= 2 && i < 4, V3(0.0, 0.0, 0.1), turned);
  }
  Driver d{tool, t};
  d.settle();
  ASSERT_FALSE(tool.flowing());
  // The lowest point of the top within 3 mm of (x, y) on the plan.
  const auto floor_at = [&tool](double x, double y) {
    double z_min = 1.0;
    const auto& mesh = tool.mesh();
    for (const auto v : mesh.vertices()) {
      const auto& p = mesh.point(v);
      if (!mesh.status(v).deleted() && p[2] > 0.0 && std::hypot(p[0] - x, p[1] - y) < 0.003) {
        z_min = std::min(z_min, static_cast<double>(p[2]));
      }
    }
    return z_min;
  };
  // Along y the top is carved down to the box's floor (kR - 0.02); across (along x) it is not.
  EXPECT_NEAR(floor_at(0.0, 0.012), kR - 0.02, 0.002);
  EXPECT_GT(floor_at(0.012, 0.0), 0.046);
  const auto info = info_of(tool);
  EXPECT_TRUE(info.manifold);
  EXPECT_TRUE(info.closed);
  EXPECT_EQ(info.genus.value_or(-1), 0);
}

// The render copy a live session keeps (RenderMeshSync) against one built from scratch.
void expect_same_view(const render::MeshData& got, const modeling::TriMesh& mesh, int step) {
  RenderMeshSync fresh;
  fresh.rebuild(mesh);
  const render::MeshData& want = fresh.data();
  ASSERT_EQ(got.positions, want.positions) << "step " << step;
  ASSERT_EQ(got.indices, want.indices) << "step " << step;
  ASSERT_EQ(got.colors, want.colors) << "step " << step;
  ASSERT_EQ(got.creases, want.creases) << "step " << step;
  ASSERT_EQ(got.normals.size(), want.normals.size()) << "step " << step;
  for (std::size_t i = 0; i < got.normals.size(); ++i) {
    ASSERT_NEAR(got.normals[i], want.normals[i], 1e-5F) << "step " << step << " float " << i;
  }
}

TEST(FlowTool, AViewTakesOnlyWhatTheEditsWroteAndStaysTheMesh) {
  // A drill right through (splits, collapses, flips, a merge: vertices and faces added and
  // deleted, the operation's garbage compacted at its end), then undo and redo: after every
  // geometry update the view updated from the touch log equals one converted whole, and an update
  // writes a small part of the mesh.
  FlowTool tool(sphere_spec(5));
  History history;
  tool.set_history(&history);
  modeling::flow::MeshEditor::TouchLog log;
  tool.set_touch_log(&log);
  RenderMeshSync view;
  view.rebuild(tool.mesh());
  const std::size_t nv0 = tool.mesh().n_vertices();
  tool.set_tool(through_drill(0.012));
  std::int64_t t = 0;
  std::size_t largest_update = 0;
  int updates = 0;
  const auto tick = [&](bool closed) {
    tool.step(t, true, closed, V3(0.0, 0.0, 0.06));
    t += kTick;
    if (!log.vertices.empty() || !log.faces.empty()) {
      view.update(tool.mesh(), log.vertices, log.faces);
      log.clear();
      largest_update = std::max(largest_update, view.vertices_written());
      ++updates;
      expect_same_view(view.data(), tool.mesh(), updates);
    }
  };
  for (int i = 0; i < 2; ++i) tick(false);
  for (int i = 0; i < 3; ++i) tick(true);
  for (int i = 0; i < 2000 && (i < 2 || tool.flowing()); ++i) tick(false);
  ASSERT_FALSE(tool.flowing());
  EXPECT_EQ(info_of(tool).genus.value_or(-1), 1);
  EXPECT_GT(updates, 10);
  EXPECT_LT(largest_update, tool.mesh().n_vertices() / 3);
  // The operation's garbage was compacted when it ended (MeshEditor::compact_tail), and the
  // view took that from the log too: what the drill made and removed again is gone.
  for (std::size_t i = nv0; i < tool.mesh().n_vertices(); ++i) {
    ASSERT_FALSE(tool.mesh().status(modeling::TriMesh::VertexHandle(static_cast<int>(i))).deleted())
        << i;
  }
  ASSERT_TRUE(history.undo());  // logged too; the mesh drops the drill's new elements
  view.update(tool.mesh(), log.vertices, log.faces);
  log.clear();
  expect_same_view(view.data(), tool.mesh(), -1);
  ASSERT_TRUE(history.redo());
  view.update(tool.mesh(), log.vertices, log.faces);
  log.clear();
  expect_same_view(view.data(), tool.mesh(), -2);
  tool.set_touch_log(nullptr);
  history.clear();
}

TEST(FlowTool, TheNearestVertexIsFoundAroundTheHandOnly) {
  FlowTool tool(sphere_spec(4));
  // 1 cm out from a vertex: the distance is the offset.
  const auto& q0 = tool.mesh().point(modeling::TriMesh::VertexHandle(0));
  const V3 v0(q0[0], q0[1], q0[2]);
  const auto near = tool.nearest_vertex_distance_m(v0 + 0.01 * v0.normalized(), 0.05);
  ASSERT_TRUE(near.has_value());
  EXPECT_NEAR(*near, 0.01, 1e-9);
  // The same as a scan of the mesh, from a point between vertices.
  const V3 p(0.013, -0.007, kR + 0.004);
  double best = 1e9;
  for (const auto v : tool.mesh().vertices()) {
    const auto& q = tool.mesh().point(v);
    best = std::min(best, (V3(q[0], q[1], q[2]) - p).norm());
  }
  const auto got = tool.nearest_vertex_distance_m(p, 0.05);
  ASSERT_TRUE(got.has_value());
  EXPECT_DOUBLE_EQ(*got, best);
  EXPECT_FALSE(tool.nearest_vertex_distance_m(1.1 * v0 + 0.06 * v0.normalized(), 0.05).has_value());
}

TEST(FlowTool, BadToolParametersNameTheField) {
  FlowTool tool(sphere_spec(2));
  FlowToolChoice c = stroke_tool(FlowToolKind::kEmboss);
  c.stroke.iso = 2.0;  // above the base strength
  try {
    tool.set_tool(c);
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("iso"), std::string::npos) << e.what();
  }
  EXPECT_EQ(tool.tool(), FlowToolKind::kGrab);
}

}  // namespace
}  // namespace sb::app
