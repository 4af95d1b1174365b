// Implicit primitives: signed distances, blending a sphere onto a sphere (union), drilling a
// blind hole with a cylinder (subtraction), locality and undo.
#include <gtest/gtest.h>

#include <cmath>

#include "modeling/flow/implicit.h"
#include "modeling/flow/merge.h"
#include "modeling/mesh/mesh_info.h"
#include "modeling/mesh/primitives.h"
#include "tests/flow/flow_test_util.h"

namespace sb::modeling::flow {
namespace {

using testing::capture;
using testing::compacted_info;
using testing::connectivity_consistent;

TEST(Implicit, SignedDistances) {
  ImplicitPrimitive s;
  s.radius_m = 0.5;
  EXPECT_DOUBLE_EQ(signed_distance(s, {1, 0, 0}), 0.5);
  EXPECT_DOUBLE_EQ(signed_distance(s, {0, 0, 0}), -0.5);
  ImplicitPrimitive c;
  c.kind = ImplicitPrimitive::Kind::kCylinder;
  c.radius_m = 0.2;
  c.half_length_m = 1.0;
  EXPECT_NEAR(signed_distance(c, {0.5, 0.3, 0}), 0.3, 1e-12);
  EXPECT_NEAR(signed_distance(c, {0, 1.5, 0}), 0.5, 1e-12);
  EXPECT_NEAR(signed_distance(c, {0.1, 0, 0}), -0.1, 1e-12);
  ImplicitPrimitive t;
  t.kind = ImplicitPrimitive::Kind::kTorus;
  t.radius_m = 1.0;
  t.minor_radius_m = 0.25;
  EXPECT_NEAR(signed_distance(t, {1, 0, 0}), -0.25, 1e-12);
  EXPECT_NEAR(signed_distance(t, {0, 0, 0}), 0.75, 1e-12);
  ImplicitPrimitive b;
  b.kind = ImplicitPrimitive::Kind::kBox;
  b.half_extent_m = {1, 2, 3};
  EXPECT_NEAR(signed_distance(b, {2, 0, 0}), 1.0, 1e-12);
  EXPECT_NEAR(signed_distance(b, {0, 0, 0}), -1.0, 1e-12);
  EXPECT_EQ(parse_primitive_kind("torus"), ImplicitPrimitive::Kind::kTorus);
  EXPECT_THROW(parse_primitive_kind("cone"), std::invalid_argument);
  t.minor_radius_m = 2.0;
  EXPECT_THROW(validate(t), std::invalid_argument);
}

TEST(Implicit, ABoxTurnsWithItsFrame) {
  ImplicitPrimitive b;
  b.kind = ImplicitPrimitive::Kind::kBox;
  b.centre_m = {0.5, 0, 0};
  b.half_extent_m = {0.1, 1.0, 0.2};
  // Its y axis along the world's x: the long side now lies along x.
  b.box_frame = box_frame_along({1, 0, 0});
  EXPECT_NEAR((b.box_frame.col(1) - Eigen::Vector3d::UnitX()).norm(), 0.0, 1e-12);
  EXPECT_NEAR(b.box_frame.determinant(), 1.0, 1e-12);
  EXPECT_NO_THROW(validate(b));
  EXPECT_NEAR(signed_distance(b, {1.2, 0, 0}), -0.1, 1e-12);   // inside, 0.1 from its long faces
  EXPECT_NEAR(signed_distance(b, {2.0, 0, 0}), 0.5, 1e-12);    // beyond its end
  // The two short sides: 0.1 and 0.2 along the frame's x and z, whichever world axes they are.
  const Eigen::Vector3d side_x = b.box_frame.col(0);
  const Eigen::Vector3d side_z = b.box_frame.col(2);
  EXPECT_NEAR(signed_distance(b, b.centre_m + 0.5 * side_x), 0.4, 1e-12);
  EXPECT_NEAR(signed_distance(b, b.centre_m + 0.5 * side_z), 0.3, 1e-12);
  // Turned 45 degrees about z: a point on the diagonal is on its axis.
  b.box_frame = box_frame_along({1, 1, 0});
  EXPECT_NEAR(signed_distance(b, b.centre_m + 0.9 * Eigen::Vector3d(1, 1, 0).normalized()), -0.1,
              1e-12);
  EXPECT_EQ(box_frame_along({0, 1, 0}), Eigen::Matrix3d::Identity());
  EXPECT_NEAR((box_frame_along({0, -1, 0}).col(1) + Eigen::Vector3d::UnitY()).norm(), 0.0, 1e-12);
  // A frame that is not a rotation is refused.
  b.box_frame = Eigen::Matrix3d::Identity() * 2.0;
  EXPECT_THROW(validate(b), std::invalid_argument);
  b.box_frame = Eigen::Vector3d(1, 1, -1).asDiagonal();
  EXPECT_THROW(validate(b), std::invalid_argument);
  EXPECT_THROW(box_frame_along(Eigen::Vector3d::Zero()), std::invalid_argument);
}

FlowParams primitive_flow() {
  FlowParams p;
  p.remesh.max_edge_m = 0.1;
  p.remesh.min_edge_m = 0.03;
  p.rest_speed_m_per_s = 1e-5;
  return p;
}

TEST(Implicit, BlendingASphereGrowsTheMeshOntoTheUnion) {
  TriMesh mesh = make_icosphere(1.0, 4);
  const TriMesh original = mesh;
  const double volume0 = compute_mesh_info(mesh).volume.value();
  MeshEditor ed(mesh);
  ImplicitPrimitive prim;
  prim.centre_m = {0, 1.0, 0};
  prim.radius_m = 0.4;
  ShapeFlowParams sf;
  sf.speed_m_per_s = 0.5;
  const auto before = capture(mesh);
  ed.begin_change("blend");
  const auto run = apply_primitive(ed, prim, PrimitiveOp::kBlend, sf, primitive_flow());
  ed.commit_change();
  EXPECT_TRUE(run.at_rest);
  double max_y = -1;
  for (auto v : mesh.vertices()) {
    const Eigen::Vector3d p = ed.point(v);
    max_y = std::max(max_y, p.y());
    // No vertex is left inside the primitive (beyond the ramp residual).
    EXPECT_GT(signed_distance(prim, p), -2e-3);
  }
  EXPECT_NEAR(max_y, 1.4, 0.01);
  for (auto v : original.vertices()) {
    if (signed_distance(prim, to_eigen(original.point(v))) > 0.15) {
      ASSERT_EQ(mesh.point(v), original.point(v));
    }
  }
  EXPECT_TRUE(connectivity_consistent(mesh));
  const auto info = compacted_info(mesh);
  EXPECT_TRUE(info.closed && info.manifold);
  EXPECT_EQ(info.genus.value_or(-1), 0);
  EXPECT_GT(info.volume.value(), volume0);
  ASSERT_TRUE(ed.undo());
  EXPECT_EQ(capture(mesh), before);
}

TEST(Implicit, DrillingWithACylinderCarvesABlindHole) {
  TriMesh mesh = make_icosphere(1.0, 4);
  const double volume0 = compute_mesh_info(mesh).volume.value();
  MeshEditor ed(mesh);
  ImplicitPrimitive drill;
  drill.kind = ImplicitPrimitive::Kind::kCylinder;
  drill.centre_m = {0, 1.0, 0};
  drill.radius_m = 0.25;
  drill.half_length_m = 0.4;  // from y = 0.6 to 1.4
  ShapeFlowParams sf;
  sf.speed_m_per_s = 0.5;
  ed.begin_change("drill");
  const auto run = apply_primitive(ed, drill, PrimitiveOp::kDrill, sf, primitive_flow());
  ed.commit_change();
  EXPECT_TRUE(run.at_rest);
  double min_axis_y = 10;
  for (auto v : mesh.vertices()) {
    const Eigen::Vector3d p = ed.point(v);
    EXPECT_GT(signed_distance(drill, p), -2e-3);
    if (std::hypot(p.x(), p.z()) < 0.1 && p.y() > 0) min_axis_y = std::min(min_axis_y, p.y());
  }
  EXPECT_NEAR(min_axis_y, 0.6, 0.01);  // the hole's floor is the cylinder's bottom cap
  EXPECT_TRUE(connectivity_consistent(mesh));
  const auto info = compacted_info(mesh);
  EXPECT_TRUE(info.closed && info.manifold);
  EXPECT_EQ(info.genus.value_or(-1), 0);  // blind hole: no topology change without merging
  EXPECT_LT(info.volume.value(), volume0);
}

// A cylinder wider than the sphere through its middle: the band it covers shrinks toward the
// axis from all sides, its fronts pass through each other, turn inside out and would grow out
// to the cylinder's surface (a slab of the cylinder's radius). The drill stops that at once,
// throws FrontsCrossed, and the aborted change leaves the mesh as it was; with merging too.
TEST(Implicit, ADrillCoveringTheWholeCrossSectionIsRefusedNotTurnedInsideOut) {
  for (const bool merging : {false, true}) {
    SCOPED_TRACE(merging ? "merging" : "plain");
    TriMesh mesh = make_icosphere(1.0, 3);
    mesh.update_normals();
    const auto before = capture(mesh);
    MeshEditor ed(mesh);
    ImplicitPrimitive drill;
    drill.kind = ImplicitPrimitive::Kind::kCylinder;
    drill.centre_m = {0, 0, 0};
    drill.radius_m = 2.5;
    drill.half_length_m = 0.4;  // a band from y = -0.4 to 0.4
    ShapeFlowParams sf;
    sf.speed_m_per_s = 0.5;
    ed.begin_change("drill");
    if (merging) {
      EXPECT_THROW(apply_primitive_merging(ed, drill, PrimitiveOp::kDrill, sf, primitive_flow()),
                   FrontsCrossed);
    } else {
      EXPECT_THROW(apply_primitive(ed, drill, PrimitiveOp::kDrill, sf, primitive_flow()),
                   FrontsCrossed);
    }
    // Nothing went farther than the confinement's margin out of the sphere's box.
    for (auto v : mesh.vertices()) {
      EXPECT_LT(ed.point(v).cwiseAbs().maxCoeff(), 1.0 + 2.0 * primitive_flow().remesh.max_edge_m + 0.1);
    }
    ed.clear_active();
    ed.abort_change();
    EXPECT_EQ(capture(mesh), before);
  }
}

}  // namespace
}  // namespace sb::modeling::flow
