// Sanding: a noisy plane gets smoother (more with more pressure and travel), a flat one stays
// flat, nothing is added, the mesh stays a closed manifold and undo is exact; the force: friction
// against the sliding, nothing out of contact, the shape under the pad in the force's direction.
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "modeling/flow/curvature.h"
#include "modeling/flow/mutation.h"
#include "modeling/mesh/mesh_info.h"
#include "modeling/mesh/primitives.h"
#include "modeling/scraping/sanding.h"
#include "tests/flow/flow_test_util.h"

namespace sb::modeling::scraping {
namespace {

using V3 = Eigen::Vector3d;
using flow::testing::capture;
using flow::testing::compacted_info;
using flow::testing::connectivity_consistent;

// A pad lying face down (its normal +y) with its centre at p.
Eigen::Isometry3d pad_at(const V3& p, const V3& normal = V3::UnitY()) {
  const V3 z = normal.normalized();
  const V3 x = (std::abs(z.x()) < 0.9 ? V3::UnitX() : V3::UnitZ());
  const V3 xo = (x - x.dot(z) * z).normalized();
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear().col(0) = xo;
  T.linear().col(1) = z.cross(xo);
  T.linear().col(2) = z;
  T.translation() = p;
  return T;
}

double volume(const TriMesh& mesh) {
  return compacted_info(mesh).volume.value_or(0.0);
}

::testing::AssertionResult closed_manifold(const TriMesh& mesh) {
  const auto c = connectivity_consistent(mesh);
  if (!c) {
    return c;
  }
  const MeshInfo info = compacted_info(mesh);
  if (!info.manifold || !info.closed || info.nonmanifold_vertices != 0) {
    return ::testing::AssertionFailure()
           << "manifold " << info.manifold << " closed " << info.closed;
  }
  return ::testing::AssertionSuccess();
}

// A 10 x 10 cm slab, 2 cm thick, top at y = 0 on a 2 mm grid; `noise_m` of uniform noise on the
// top's inner vertices.
TriMesh noisy_slab(double noise_m, unsigned seed = 3) {
  TriMesh mesh = make_box(V3(-0.05, -0.02, -0.05), V3(0.05, 0.0, 0.05), 50);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uni(-0.5, 0.5);
  for (auto v : mesh.vertices()) {
    auto p = mesh.point(v);
    if (p[1] == 0.0 && std::abs(p[0]) < 0.049 && std::abs(p[2]) < 0.049) {
      p[1] += noise_m * uni(rng);
      mesh.set_point(v, p);
    }
  }
  return mesh;
}

// Roughness: RMS over the top's vertices inside |x|, |z| < half of their height above the mean of
// their neighbours (the umbrella's normal part), which measures the noise and not the gentle
// dish a stroke leaves.
double roughness(const TriMesh& mesh, double half = 0.012) {
  double sum2 = 0.0;
  int n = 0;
  for (auto v : mesh.vertices()) {
    const V3 p = to_eigen(mesh.point(v));
    if (p.y() > -0.01 && std::abs(p.x()) < half && std::abs(p.z()) < half) {
      double mean = 0.0;
      int k = 0;
      for (auto w : mesh.vv_range(v)) {
        mean += mesh.point(w)[1];
        ++k;
      }
      const double d = p.y() - mean / k;
      sum2 += d * d;
      ++n;
    }
  }
  return std::sqrt(sum2 / n);
}

// Back-and-forth strokes along x at z = 0 with the face at the slab's nominal top.
void strokes(flow::MeshEditor& editor, int count, double force_n,
             const SandingParams& params = {}) {
  SandingPad pad;
  for (int i = 0; i < count; ++i) {
    const double s = (i % 2 == 0) ? 1.0 : -1.0;
    editor.begin_change("sand");
    sand(editor, pad, pad_at(V3(-0.02 * s, 0.0, 0.0)), pad_at(V3(0.02 * s, 0.0, 0.0)), force_n,
         params);
    editor.commit_change();
  }
}

TEST(Sanding, NoisyPlaneGetsSmootherMoreWithPressureAndTravel) {
  const double r0 = roughness(noisy_slab(0.001));
  const auto sanded = [](int count, double force_n) {
    TriMesh mesh = noisy_slab(0.001);
    flow::MeshEditor editor(mesh);
    strokes(editor, count, force_n);
    return roughness(mesh);
  };
  const double light = sanded(1, 4.0);
  const double heavy = sanded(1, 16.0);
  const double longer = sanded(4, 4.0);
  RecordProperty("roughness_um", std::to_string(r0 * 1e6) + " -> light " +
                                     std::to_string(light * 1e6) + ", heavy " +
                                     std::to_string(heavy * 1e6) + ", longer " +
                                     std::to_string(longer * 1e6));
  EXPECT_LT(light, 0.9 * r0);
  EXPECT_LT(heavy, 0.9 * light);
  EXPECT_LT(longer, 0.9 * light);
  // No pressure or no travel: nothing happens.
  TriMesh mesh = noisy_slab(0.001);
  flow::MeshEditor editor(mesh);
  const auto before = capture(mesh);
  strokes(editor, 1, 0.0);
  editor.begin_change("press");
  const SandingReport r =
      sand(editor, SandingPad{}, pad_at(V3(0, 0.0, 0)), pad_at(V3(0, -0.001, 0)), 10.0);
  editor.commit_change();
  EXPECT_EQ(r.moved, 0u);
  EXPECT_TRUE(capture(mesh) == before);
}

TEST(Sanding, FlatPlaneStaysFlat) {
  TriMesh mesh = noisy_slab(0.0);
  flow::MeshEditor editor(mesh);
  const double v0 = volume(mesh);
  strokes(editor, 6, 20.0);
  for (auto v : mesh.vertices()) {
    const V3 p = to_eigen(mesh.point(v));
    if (std::abs(p.x()) < 0.049 && std::abs(p.z()) < 0.049 && p.y() > -0.01) {
      EXPECT_EQ(p.y(), 0.0) << p.transpose();
    }
  }
  EXPECT_NEAR(volume(mesh), v0, 1e-15);
  EXPECT_TRUE(closed_manifold(mesh));
}

TEST(Sanding, OnlyRemovesMaterial) {
  TriMesh mesh = noisy_slab(0.001);
  flow::MeshEditor editor(mesh);
  std::vector<V3> start, normal;
  for (auto v : mesh.vertices()) {
    start.push_back(to_eigen(mesh.point(v)));
    normal.push_back(flow::vertex_normal(mesh, v));
  }
  double v_prev = volume(mesh);
  for (int i = 0; i < 6; ++i) {
    strokes(editor, 1, 10.0);
    const double v_now = volume(mesh);
    EXPECT_LE(v_now, v_prev + 1e-15) << "stroke " << i;
    v_prev = v_now;
  }
  EXPECT_LT(v_prev, volume(noisy_slab(0.001)));
  // No original vertex has moved outward along its original normal, nor up.
  for (std::size_t i = 0; i < start.size(); ++i) {
    const TriMesh::VertexHandle v(static_cast<int>(i));
    if (mesh.status(v).deleted()) {
      continue;
    }
    const V3 d = to_eigen(mesh.point(v)) - start[i];
    EXPECT_LE(d.dot(normal[i]), 1e-12) << start[i].transpose();
    EXPECT_LE(d.y(), 1e-12) << start[i].transpose();
  }
}

TEST(Sanding, RandomStrokesKeepAClosedManifoldAndUndoIsExact) {
  TriMesh mesh = make_icosphere(0.05, 4);
  for (auto v : mesh.vertices()) {  // a rough sphere
    const V3 p = to_eigen(mesh.point(v));
    mesh.set_point(v, to_om(p * (1.0 + 0.02 * std::sin(97.0 * p.x() + 61.0 * p.y()))));
  }
  flow::MeshEditor editor(mesh);
  const auto initial = capture(mesh);
  SandingParams params;
  params.max_edge_m = 0.006;
  params.min_edge_m = 0.002;
  params.relax_weight = 0.2;
  std::mt19937 rng(11);
  std::normal_distribution<double> g;
  double v_prev = volume(mesh);
  std::size_t moved = 0;
  const int count = 30;
  for (int i = 0; i < count; ++i) {
    const V3 d = V3(g(rng), g(rng), g(rng)).normalized();
    V3 t = d.cross(V3(g(rng), g(rng), g(rng))).normalized();
    const V3 c = 0.049 * d;
    editor.begin_change("sand");
    const SandingReport r = sand(editor, SandingPad{0.015}, pad_at(c - 0.015 * t, d),
                                 pad_at(c + 0.015 * t, d), 5.0 + 20.0 * (i % 3), params);
    editor.commit_change();
    moved += r.moved;
    ASSERT_TRUE(closed_manifold(mesh)) << "after stroke " << i;
    const double v_now = volume(mesh);
    // Relaxation and remeshing may lift by second-order amounts; the strokes only remove.
    EXPECT_LE(v_now, v_prev * (1.0 + 1e-6)) << "stroke " << i;
    v_prev = v_now;
  }
  EXPECT_GT(moved, 500u);
  const auto after = capture(mesh);
  for (int i = 0; i < count; ++i) {
    ASSERT_TRUE(editor.undo());
  }
  EXPECT_TRUE(capture(mesh) == initial);
  for (int i = 0; i < count; ++i) {
    ASSERT_TRUE(editor.redo());
  }
  EXPECT_TRUE(capture(mesh) == after);
}

TEST(Sanding, WholeMeshBaselineSandsTheSame) {
  // The benchmark's baseline examines every vertex; it must sand exactly what the index finds.
  TriMesh a = noisy_slab(0.001), b = noisy_slab(0.001);
  flow::MeshEditor ea(a), eb(b);
  SandingParams params;
  strokes(ea, 2, 8.0, params);
  params.whole_mesh = true;
  strokes(eb, 2, 8.0, params);
  auto sa = capture(a), sb = capture(b);
  // Split-created vertices' colours and normals are uninitialised (test_removal.cpp).
  sa.colors.clear();
  sb.colors.clear();
  sa.vnormals.clear();
  sb.vnormals.clear();
  EXPECT_TRUE(sa == sb);
  EXPECT_NE(sa.points, capture(noisy_slab(0.001)).points);
}

TEST(Sanding, BadArgumentsThrowNamingTheValue) {
  TriMesh mesh = noisy_slab(0.0);
  flow::MeshEditor editor(mesh);
  editor.begin_change("bad");
  try {
    sand(editor, SandingPad{}, pad_at(V3::Zero()), pad_at(V3(0.01, 0, 0)), -1.0);
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("normal_force_n"), std::string::npos) << e.what();
  }
  SandingParams p;
  p.max_weight = 2.0;
  EXPECT_THROW(sand(editor, SandingPad{}, pad_at(V3::Zero()), pad_at(V3(0.01, 0, 0)), 1.0, p),
               std::invalid_argument);
  EXPECT_THROW(sand(editor, SandingPad{-0.01}, pad_at(V3::Zero()), pad_at(V3(0.01, 0, 0)), 1.0),
               std::invalid_argument);
  editor.commit_change();
}

// --- force --------------------------------------------------------------------------------

class PadForce : public ::testing::Test {
 protected:
  PadForce() : mesh_(noisy_slab(0.0)), editor_(mesh_) {}
  SandingForce at(const V3& centre, const V3& velocity, const V3& normal = V3::UnitY()) {
    const auto T = pad_at(centre, normal);
    const SandingSnapshot snap = build_sanding_snapshot(editor_, pad_, T, 0.005);
    return sanding_force(snap, pad_, params_, T, velocity);
  }
  TriMesh mesh_;
  flow::MeshEditor editor_;
  SandingPad pad_;
  SandingForceParams params_;
};

TEST_F(PadForce, StiffContactAlongTheNormalFromPenetration) {
  const double depth = 0.0005;
  const SandingForce f = at(V3(0, -depth, 0), V3::Zero());
  ASSERT_TRUE(f.in_contact);
  EXPECT_TRUE(f.plane_fitted);
  EXPECT_TRUE(f.contact_normal.isApprox(V3::UnitY(), 1e-9));
  EXPECT_NEAR(f.normal_n.y(), params_.stiffness_n_per_m * depth,
              0.05 * params_.stiffness_n_per_m * depth);
  EXPECT_TRUE(f.friction_n.isZero(0.0));  // at rest
  EXPECT_NEAR(f.mean_curvature_1_per_m, 0.0, 1e-6);
  // Deeper: stiffer push.
  EXPECT_GT(at(V3(0, -2 * depth, 0), V3::Zero()).normal_n.y(), 1.9 * f.normal_n.y());
}

TEST_F(PadForce, FrictionOpposesTheTangentialVelocity) {
  const V3 v(0.08, -0.03, 0.05);  // sliding across x and z, pressing down
  const SandingForce f = at(V3(0.01, -0.0005, 0.0), v);
  ASSERT_TRUE(f.in_contact);
  const V3 v_t(v.x(), 0.0, v.z());
  EXPECT_TRUE(f.friction_n.normalized().isApprox(-v_t.normalized(), 1e-9));
  EXPECT_NEAR(f.friction_n.norm(), params_.friction_coefficient * f.normal_n.norm(), 1e-9);
  EXPECT_LT(f.friction_n.dot(v), 0.0);
  EXPECT_TRUE(f.total_n.isApprox(f.normal_n + f.friction_n, 1e-12));
  // Slow sliding fades in rather than switching on.
  const SandingForce slow =
      at(V3(0.01, -0.0005, 0.0), 0.1 * params_.velocity_regularisation_m_per_s * V3::UnitX());
  EXPECT_NEAR(slow.friction_n.norm(), 0.1 * params_.friction_coefficient * slow.normal_n.norm(),
              1e-9);
}

TEST_F(PadForce, NoForceOutOfContact) {
  const V3 v(0.1, 0.0, 0.0);
  for (const V3& c : {V3(0, 0.0005, 0), V3(0.2, -0.0005, 0), V3(0, 0.02, 0)}) {
    const SandingForce f = at(c, v);
    EXPECT_FALSE(f.in_contact) << c.transpose();
    EXPECT_TRUE(f.total_n.isZero(0.0)) << c.transpose();
  }
  // Facing away from the surface (the pad's back against the clay): no force either.
  const SandingForce back = at(V3(0, -0.0005, 0), v, -V3::UnitY());
  EXPECT_FALSE(back.in_contact);
  // Parameters out of range: no force, no throw.
  params_.stiffness_n_per_m = std::nan("");
  EXPECT_TRUE(at(V3(0, -0.0005, 0), v).total_n.isZero(0.0));
}

TEST(PadForceShape, TheShapeUnderThePadTurnsTheForce) {
  const SandingPad pad_;
  const SandingForceParams params_;
  // A bump under the pad's +x side pushes the pad toward -x.
  TriMesh mesh_ = noisy_slab(0.0);
  for (auto v : mesh_.vertices()) {
    auto p = mesh_.point(v);
    if (p[1] == 0.0 && std::abs(p[0]) < 0.049 && std::abs(p[2]) < 0.049) {
      const double r2 = (p[0] - 0.01) * (p[0] - 0.01) + p[2] * p[2];
      p[1] = 0.002 * std::exp(-r2 / (2.0 * 0.004 * 0.004));
      mesh_.set_point(v, p);
    }
  }
  flow::MeshEditor editor(mesh_);
  const auto T = pad_at(V3(0, -0.0003, 0));
  const SandingForce f =
      sanding_force(build_sanding_snapshot(editor, pad_, T, 0.005), pad_, params_, T, V3::Zero());
  ASSERT_TRUE(f.in_contact);
  EXPECT_LT(f.contact_normal.x(), -0.02);
  EXPECT_NEAR(f.contact_normal.z(), 0.0, 0.05 * std::abs(f.contact_normal.x()));
  EXPECT_LT(f.total_n.x(), 0.0);
  EXPECT_GT(f.mean_curvature_1_per_m, 0.0);  // a bump bulges toward the pad

  // A pad held level off the top of a dome is pushed down the dome's side; the curvature of the
  // sphere is felt (about 1 / r).
  TriMesh sphere = make_icosphere(0.05, 5);
  flow::MeshEditor se(sphere);
  const double x = 0.02, top = std::sqrt(0.05 * 0.05 - x * x);
  const auto Ts = pad_at(V3(x, top - 0.0002, 0.0));
  SandingForceParams sp = params_;
  sp.contact_band_m = 0.005;
  const SandingForce fs =
      sanding_force(build_sanding_snapshot(se, pad_, Ts, 0.005), pad_, sp, Ts, V3::Zero());
  ASSERT_TRUE(fs.in_contact);
  EXPECT_GT(fs.contact_normal.x(), 0.2);
  EXPECT_NEAR(fs.mean_curvature_1_per_m, 1.0 / 0.05, 0.3 / 0.05);
}

}  // namespace
}  // namespace sb::modeling::scraping
