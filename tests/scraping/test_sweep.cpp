// Sweep operators: a straight sweep of a circle is a cylinder; each of the six motion rules'
// frames has its defining property; the surfaces are consistently oriented manifolds; bad input
// throws naming the value.
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <string>

#include <gtest/gtest.h>

#include "modeling/mesh/mesh_info.h"
#include "modeling/mesh/primitives.h"
#include "modeling/scraping/sweep.h"

namespace sb::modeling::scraping {
namespace {

using V2 = Eigen::Vector2d;
using V3 = Eigen::Vector3d;
using M3 = Eigen::Matrix3d;
constexpr double kPi = 3.14159265358979323846;

Eigen::Isometry3d pose(const V3& p, const M3& R = M3::Identity()) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = R;
  T.translation() = p;
  return T;
}

std::vector<Eigen::Isometry3d> line(const V3& a, const V3& b, int n, const M3& R = M3::Identity()) {
  std::vector<Eigen::Isometry3d> out;
  for (int i = 0; i < n; ++i) {
    out.push_back(pose(a + (b - a) * i / (n - 1.0), R));
  }
  return out;
}

// Helix r(t) = (a cos t, a sin t, b t) about z.
std::vector<Eigen::Isometry3d> helix(double a, double b, double turns, int n) {
  std::vector<Eigen::Isometry3d> out;
  for (int i = 0; i < n; ++i) {
    const double t = 2.0 * kPi * turns * i / (n - 1.0);
    out.push_back(pose(V3(a * std::cos(t), a * std::sin(t), b * t)));
  }
  return out;
}

double polygon_area(const SweepProfile& p) {
  double a = 0.0;
  for (std::size_t i = 0; i < p.points_m.size(); ++i) {
    const V2& u = p.points_m[i];
    const V2& v = p.points_m[(i + 1) % p.points_m.size()];
    a += u.x() * v.y() - v.x() * u.y();
  }
  return 0.5 * std::abs(a);
}

::testing::AssertionResult closed_outward(const TriMesh& mesh) {
  const MeshInfo info = compute_mesh_info(mesh);
  if (!info.closed || !info.manifold || info.nonmanifold_vertices != 0 || !info.outward_oriented ||
      info.degenerate_faces != 0 || info.components != 1 || info.genus != 0) {
    return ::testing::AssertionFailure()
           << "closed " << info.closed << " manifold " << info.manifold << " outward "
           << info.outward_oriented << " degenerate " << info.degenerate_faces << " components "
           << info.components << " genus " << info.genus.value_or(-1);
  }
  return ::testing::AssertionSuccess();
}

// Whether some edge of the mesh passes through a face it does not touch (Moeller-Trumbore): two
// triangle surfaces that cross each other always have such an edge.
bool self_intersects(const TriMesh& mesh) {
  std::vector<std::array<V3, 3>> tri;
  std::vector<std::array<int, 3>> ids;
  for (auto f : mesh.faces()) {
    std::array<V3, 3> t;
    std::array<int, 3> id{};
    int i = 0;
    for (auto v : mesh.fv_range(f)) {
      t[static_cast<std::size_t>(i)] = to_eigen(mesh.point(v));
      id[static_cast<std::size_t>(i)] = v.idx();
      ++i;
    }
    tri.push_back(t);
    ids.push_back(id);
  }
  for (auto e : mesh.edges()) {
    const auto h = mesh.halfedge_handle(e, 0);
    const int ia = mesh.from_vertex_handle(h).idx(), ib = mesh.to_vertex_handle(h).idx();
    const V3 a = to_eigen(mesh.point(mesh.from_vertex_handle(h)));
    const V3 b = to_eigen(mesh.point(mesh.to_vertex_handle(h)));
    const V3 lo = a.cwiseMin(b), hi = a.cwiseMax(b);
    for (std::size_t k = 0; k < tri.size(); ++k) {
      const auto& id = ids[k];
      if (std::find(id.begin(), id.end(), ia) != id.end() ||
          std::find(id.begin(), id.end(), ib) != id.end()) {
        continue;
      }
      const auto& t = tri[k];
      if ((t[0].cwiseMax(t[1]).cwiseMax(t[2]).array() < lo.array()).any() ||
          (t[0].cwiseMin(t[1]).cwiseMin(t[2]).array() > hi.array()).any()) {
        continue;
      }
      const V3 d = b - a, e1 = t[1] - t[0], e2 = t[2] - t[0];
      const V3 pv = d.cross(e2);
      const double det = e1.dot(pv);
      if (std::abs(det) < 1e-18) {
        continue;
      }
      const V3 tv = a - t[0];
      const double u = tv.dot(pv) / det;
      const V3 qv = tv.cross(e1);
      const double v = d.dot(qv) / det;
      const double s = e2.dot(qv) / det;
      if (u > 1e-9 && v > 1e-9 && u + v < 1.0 - 1e-9 && s > 1e-9 && s < 1.0 - 1e-9) {
        return true;
      }
    }
  }
  return false;
}

std::string message_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "(no std::invalid_argument)";
}

TEST(Sweep, StraightSweepOfACircleIsACylinderUnderEveryRule) {
  const double r = 0.01, length = 0.1;
  const SweepProfile circle = circle_profile(r, 64);
  for (const SweepRule rule :
       {SweepRule::kConstant, SweepRule::kConstantAxis, SweepRule::kFrenet,
        SweepRule::kEnhancedFrenet, SweepRule::kAlongPlane, SweepRule::kSurfaceBased}) {
    SweepParams params;
    params.rule = rule;
    params.surface_normal = [](const V3&) { return V3::UnitY(); };
    const TriMesh mesh = sweep_profile(circle, line(V3::Zero(), V3(0, 0, length), 11), params);
    ASSERT_TRUE(closed_outward(mesh)) << to_string(rule);
    const MeshInfo info = compute_mesh_info(mesh);
    // A prism over the 64-gon: exactly its area times the length; within 0.2 % of pi r^2 L.
    EXPECT_NEAR(*info.volume, polygon_area(circle) * length, 1e-12) << to_string(rule);
    EXPECT_NEAR(*info.volume, kPi * r * r * length, 0.002 * kPi * r * r * length);
    EXPECT_NEAR(info.bbox_min.z(), 0.0, 1e-15);
    EXPECT_NEAR(info.bbox_max.z(), length, 1e-15);
    for (auto v : mesh.vertices()) {
      const V3 p = to_eigen(mesh.point(v));
      EXPECT_NEAR(std::hypot(p.x(), p.y()), r, 1e-12) << to_string(rule);
    }
  }
  // Travelling the other way, or with a clockwise profile: still facing outward.
  SweepProfile cw = circle;
  std::reverse(cw.points_m.begin(), cw.points_m.end());
  SweepParams constant;
  constant.rule = SweepRule::kConstant;
  EXPECT_TRUE(
      closed_outward(sweep_profile(circle, line(V3(0, 0, length), V3::Zero(), 5), constant)));
  EXPECT_TRUE(closed_outward(sweep_profile(cw, line(V3::Zero(), V3(0, 0, length), 5), constant)));
  // Uncapped: a tube with two boundary loops.
  constant.cap_ends = false;
  const MeshInfo tube =
      compute_mesh_info(sweep_profile(circle, line(V3::Zero(), V3(0, 0, length), 5), constant));
  EXPECT_TRUE(tube.manifold);
  EXPECT_EQ(tube.boundary_loops, 2u);
}

TEST(SweepFrames, ConstantKeepsTheProfileNormal) {
  const M3 R0 = Eigen::AngleAxisd(0.4, V3(1, 2, 3).normalized()).toRotationMatrix();
  auto poses = helix(0.05, 0.02, 1.0, 50);
  poses[0].linear() = R0;
  SweepParams params;
  params.rule = SweepRule::kConstant;
  for (const auto& F : sweep_frames(poses, params)) {
    EXPECT_TRUE(F.linear().isApprox(R0, 1e-15));
  }
}

TEST(SweepFrames, ConstantAxisRotatesOnlyAboutTheAxisFollowingThePath) {
  // Two turns of a helix about y: the frame turns about y by the heading angle, continuously.
  std::vector<Eigen::Isometry3d> poses;
  const int n = 200;
  const M3 R0 = Eigen::AngleAxisd(0.3, V3::UnitX()).toRotationMatrix();
  for (int i = 0; i < n; ++i) {
    const double t = 4.0 * kPi * i / (n - 1.0);
    poses.push_back(pose(V3(0.05 * std::sin(t), 0.01 * t, 0.05 * std::cos(t)), R0));
  }
  SweepParams params;
  params.rule = SweepRule::kConstantAxis;
  params.axis = V3(0, 2, 0);  // normalised by the rule
  const auto frames = sweep_frames(poses, params);
  ASSERT_EQ(frames.size(), poses.size());
  double last = 0.0;
  for (int i = 0; i < n; ++i) {
    const M3 Q = frames[static_cast<std::size_t>(i)].linear() * R0.transpose();
    EXPECT_TRUE((Q * V3::UnitY()).isApprox(V3::UnitY(), 1e-12)) << i;
    // Tangent heading (dx, dz) = (cos t, -sin t) = R_y(t) x: a turn by +t about y.
    const double t = 4.0 * kPi * i / (n - 1.0);
    double angle = std::atan2(Q(0, 2), Q(0, 0));
    angle += 2.0 * kPi * std::round((last - angle) / (2.0 * kPi));
    last = angle;
    EXPECT_NEAR(angle, t, 2e-3) << i;
  }
}

TEST(SweepFrames, FrenetOnAHelixMatchesTheAnalyticFrame) {
  const double a = 0.05, b = 0.02;
  const int n = 400;
  const auto poses = helix(a, b, 2.0, n);
  SweepParams params;
  params.rule = SweepRule::kFrenet;
  const auto frames = sweep_frames(poses, params);
  const double c = std::hypot(a, b);
  for (int i = 0; i < n; ++i) {
    const double t = 4.0 * kPi * i / (n - 1.0);
    const V3 T(-a * std::sin(t) / c, a * std::cos(t) / c, b / c);
    const V3 N(-std::cos(t), -std::sin(t), 0.0);
    const M3 F = frames[static_cast<std::size_t>(i)].linear();
    EXPECT_GT(F.col(2).dot(T), 1.0 - 1e-4) << i;
    EXPECT_GT(F.col(0).dot(N), 1.0 - 1e-4) << i;
    EXPECT_TRUE(F.col(1).isApprox(T.cross(N), 2e-2)) << i;
    EXPECT_TRUE((F.transpose() * F).isApprox(M3::Identity(), 1e-12));
    EXPECT_NEAR(F.determinant(), 1.0, 1e-12);
  }
}

std::vector<Eigen::Isometry3d> s_curve(int n) {
  // y = 0.02 sin(2 pi x / 0.2) in the xy plane: an inflection at x = 0.1.
  std::vector<Eigen::Isometry3d> out;
  const M3 R0 = Eigen::AngleAxisd(kPi / 2, V3::UnitY()).toRotationMatrix();  // x -> -z
  for (int i = 0; i < n; ++i) {
    const double x = 0.02 + 0.16 * i / (n - 1.0);
    out.push_back(pose(V3(x, 0.02 * std::sin(2.0 * kPi * x / 0.2), 0.0), R0));
  }
  return out;
}

TEST(SweepFrames, EnhancedFrenetHasNoFlipAtAnInflection) {
  const auto poses = s_curve(300);
  SweepParams frenet;
  frenet.rule = SweepRule::kFrenet;
  SweepParams rmf;
  rmf.rule = SweepRule::kEnhancedFrenet;
  const auto f = sweep_frames(poses, frenet);
  const auto e = sweep_frames(poses, rmf);
  double frenet_worst = 1.0, rmf_worst = 1.0;
  for (std::size_t k = 0; k + 1 < f.size(); ++k) {
    frenet_worst = std::min(frenet_worst, f[k].linear().col(0).dot(f[k + 1].linear().col(0)));
    rmf_worst = std::min(rmf_worst, e[k].linear().col(0).dot(e[k + 1].linear().col(0)));
  }
  EXPECT_LT(frenet_worst, 0.0);  // the Frenet normal flips side at the inflection
  EXPECT_GT(rmf_worst, 0.999);
  // Its tube is a clean surface; the tight coil below is not (the check can fail).
  SweepParams capped = rmf;
  EXPECT_FALSE(self_intersects(sweep_profile(circle_profile(0.005, 16), poses, capped)));
  EXPECT_TRUE(self_intersects(
      sweep_profile(circle_profile(0.03, 16), helix(0.01, 0.004, 2.0, 80), capped)));
  // A planar curve: the transported axis that starts on the plane's normal stays on it.
  for (const auto& F : e) {
    EXPECT_GT(std::abs(F.linear().col(0).dot(V3::UnitZ())), 1.0 - 1e-9);
    EXPECT_NEAR(F.linear().col(2).dot(V3::UnitZ()), 0.0, 1e-12);
  }
}

TEST(SweepFrames, EnhancedFrenetTwistsAgainstFrenetAtTheTorsionRate) {
  // Minimal twist: on a helix the rotation-minimising frame turns relative to the Frenet frame
  // by -tau per unit length, tau = b / (a^2 + b^2).
  const double a = 0.05, b = 0.02, turns = 1.5;
  const auto poses = helix(a, b, turns, 600);
  SweepParams frenet;
  frenet.rule = SweepRule::kFrenet;
  SweepParams rmf;
  rmf.rule = SweepRule::kEnhancedFrenet;
  const auto f = sweep_frames(poses, frenet);
  const auto e = sweep_frames(poses, rmf);
  double phi = 0.0, first = 0.0;
  for (std::size_t k = 0; k < f.size(); ++k) {
    const V3 x = e[k].linear().col(0);
    double angle = std::atan2(x.dot(f[k].linear().col(1)), x.dot(f[k].linear().col(0)));
    if (k == 0) {
      first = angle;
    }
    angle += 2.0 * kPi * std::round((phi - angle) / (2.0 * kPi));
    phi = angle;
  }
  const double tau = b / (a * a + b * b);
  const double s = std::hypot(a, b) * 2.0 * kPi * turns;
  EXPECT_NEAR(phi - first, -tau * s, 0.01 * tau * s);
}

TEST(SweepFrames, AlongAPlaneKeepsThePlaneNormalAsAnAxis) {
  const V3 normal = V3(0.0, 1.0, 0.3).normalized();
  std::vector<Eigen::Isometry3d> poses;
  for (int i = 0; i < 100; ++i) {
    const double t = i / 99.0;
    poses.push_back(pose(V3(0.1 * t, 0.03 * std::sin(6 * t), 0.05 * std::cos(4 * t))));
  }
  SweepParams params;
  params.rule = SweepRule::kAlongPlane;
  params.plane_normal = 5.0 * normal;
  for (const auto& F : sweep_frames(poses, params)) {
    EXPECT_TRUE(F.linear().col(1).isApprox(normal, 1e-12));
    EXPECT_TRUE((F.linear().transpose() * F.linear()).isApprox(M3::Identity(), 1e-12));
  }
}

TEST(SweepFrames, SurfaceBasedKeepsTheSurfaceNormalAsAnAxis) {
  // A wavy path over a sphere of radius 0.1: the implicit function's gradient, and a mesh's
  // closest-face normal.
  std::vector<Eigen::Isometry3d> poses;
  for (int i = 0; i < 80; ++i) {
    const double t = 1.5 * i / 79.0;
    const V3 d(std::cos(t) * std::cos(0.3 + 0.2 * std::sin(5 * t)),
               std::sin(0.3 + 0.2 * std::sin(5 * t)),
               std::sin(t) * std::cos(0.3 + 0.2 * std::sin(5 * t)));
    poses.push_back(pose(0.1 * d.normalized()));
  }
  SweepParams params;
  params.rule = SweepRule::kSurfaceBased;
  params.surface_normal =
      implicit_surface_normal([](const V3& p) { return p.squaredNorm() - 0.01; }, 1e-5);
  for (const auto& F : sweep_frames(poses, params)) {
    EXPECT_TRUE(F.linear().col(1).isApprox(F.translation().normalized(), 1e-8));
  }
  const TriMesh sphere = make_icosphere(0.1, 4);
  params.surface_normal = mesh_surface_normal(sphere);
  for (const auto& F : sweep_frames(poses, params)) {
    const V3 n = params.surface_normal(F.translation());
    EXPECT_TRUE(F.linear().col(1).isApprox(n, 1e-12));
    EXPECT_GT(n.dot(F.translation().normalized()), 0.99);  // the sphere's face there
  }
  // The swept surface over the sphere: an open profile riding on it.
  SweepProfile blade;
  for (int i = 0; i <= 10; ++i) {
    const double x = -0.01 + 0.002 * i;
    blade.points_m.emplace_back(x, 0.002 + 20.0 * x * x);
  }
  const TriMesh mesh = sweep_profile(blade, poses, params);
  const MeshInfo info = compute_mesh_info(mesh);
  EXPECT_TRUE(info.manifold);
  EXPECT_EQ(info.boundary_loops, 1u);
  EXPECT_EQ(info.degenerate_faces, 0u);
  // Faces to the left of the profile's direction: away from the sphere.
  for (auto f : mesh.faces()) {
    const V3 c = to_eigen(mesh.calc_face_centroid(f));
    EXPECT_GT(to_eigen(mesh.normal(f)).dot(c.normalized()), 0.5);
  }
}

TEST(Sweep, CurvedSweepsAreClosedOutwardManifoldsOfTheRightVolume) {
  // A non-convex (star) profile along a helix with the rotation-minimising frame: Pappus, the
  // volume is the profile's area times the path's length when the centroid rides on the path.
  SweepProfile star;
  star.closed = true;
  for (int i = 0; i < 20; ++i) {
    const double a = 2.0 * kPi * i / 20.0;
    const double r = (i % 2 == 0) ? 0.01 : 0.005;
    star.points_m.emplace_back(r * std::cos(a), r * std::sin(a));
  }
  const double a = 0.05, b = 0.02, turns = 1.0;
  for (const SweepRule rule : {SweepRule::kEnhancedFrenet, SweepRule::kFrenet}) {
    SweepParams params;
    params.rule = rule;
    const TriMesh mesh = sweep_profile(star, helix(a, b, turns, 150), params);
    ASSERT_TRUE(closed_outward(mesh)) << to_string(rule);
    EXPECT_FALSE(self_intersects(mesh)) << to_string(rule);
    const double length = std::hypot(a, b) * 2.0 * kPi * turns;
    EXPECT_NEAR(*compute_mesh_info(mesh).volume, polygon_area(star) * length,
                0.01 * polygon_area(star) * length)
        << to_string(rule);
  }
}

TEST(Sweep, BadInputThrowsNamingTheValue) {
  const SweepProfile circle = circle_profile(0.01, 16);
  const SweepParams params;
  const auto two = line(V3::Zero(), V3(0, 0, 0.1), 2);
  const auto has = [](const std::string& what, const std::string& part) {
    return what.find(part) != std::string::npos;
  };
  std::string m = message_of([&] { sweep_profile(circle, {pose(V3::Zero())}, params); });
  EXPECT_TRUE(has(m, "poses: 1 given")) << m;
  m = message_of([&] { sweep_profile(circle, {pose(V3::Zero()), pose(V3::Zero())}, params); });
  EXPECT_TRUE(has(m, "distinct")) << m;
  auto nan_poses = two;
  nan_poses[1].translation().y() = std::numeric_limits<double>::quiet_NaN();
  m = message_of([&] { sweep_profile(circle, nan_poses, params); });
  EXPECT_TRUE(has(m, "poses[1].translation")) << m;
  EXPECT_TRUE(has(m, "nan")) << m;
  auto sheared = two;
  sheared[0].linear()(0, 1) = 0.5;
  m = message_of([&] { sweep_profile(circle, sheared, params); });
  EXPECT_TRUE(has(m, "poses[0].rotation")) << m;

  SweepProfile one;
  one.points_m = {V2(0, 0)};
  m = message_of([&] { sweep_profile(one, two, params); });
  EXPECT_TRUE(has(m, "profile: 1 points")) << m;
  SweepProfile flat;
  flat.closed = true;
  flat.points_m = {V2(0, 0), V2(0.01, 0), V2(0.02, 0)};
  m = message_of([&] { sweep_profile(flat, two, params); });
  EXPECT_TRUE(has(m, "profile area")) << m;
  SweepProfile nan_profile = circle;
  nan_profile.points_m[3].x() = std::numeric_limits<double>::quiet_NaN();
  m = message_of([&] { sweep_profile(nan_profile, two, params); });
  EXPECT_TRUE(has(m, "points_m[3]")) << m;
  SweepProfile repeated = circle;
  repeated.points_m[5] = repeated.points_m[4];
  m = message_of([&] { sweep_profile(repeated, two, params); });
  EXPECT_TRUE(has(m, "points_m[5]")) << m;

  SweepParams axis;
  axis.rule = SweepRule::kConstantAxis;
  axis.axis = V3::Zero();
  m = message_of([&] { sweep_profile(circle, two, axis); });
  EXPECT_TRUE(has(m, "axis = (0, 0, 0)")) << m;
  SweepParams surface;
  surface.rule = SweepRule::kSurfaceBased;
  m = message_of([&] { sweep_profile(circle, two, surface); });
  EXPECT_TRUE(has(m, "surface_normal")) << m;
  surface.surface_normal = [](const V3&) { return V3(std::nan(""), 0, 0); };
  m = message_of([&] { sweep_profile(circle, two, surface); });
  EXPECT_TRUE(has(m, "surface normal at poses[0]")) << m;
  SweepParams constant;
  constant.rule = SweepRule::kConstant;
  m = message_of([&] { sweep_profile(circle, line(V3::Zero(), V3(0.1, 0, 0), 3), constant); });
  EXPECT_TRUE(has(m, "profile's plane")) << m;
  EXPECT_TRUE(has(message_of([] { circle_profile(0.0, 8); }), "radius_m = 0"));
}

TEST(Sweep, RuleNamesRoundTrip) {
  for (const SweepRule rule :
       {SweepRule::kConstant, SweepRule::kConstantAxis, SweepRule::kFrenet,
        SweepRule::kEnhancedFrenet, SweepRule::kAlongPlane, SweepRule::kSurfaceBased}) {
    SweepRule back = SweepRule::kConstant;
    ASSERT_TRUE(parse_sweep_rule(to_string(rule), back));
    EXPECT_EQ(back, rule);
  }
  SweepRule r;
  EXPECT_FALSE(parse_sweep_rule("spiral", r));
}

}  // namespace
}  // namespace sb::modeling::scraping
