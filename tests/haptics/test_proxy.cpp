// Haptic rendering primitives: the BVH, the mesh and implicit proxies (never through a closed
// surface however fast the hand moves, friction, starting inside), coupling and attractor.
#include <gtest/gtest.h>

#include <map>
#include <random>

#include "haptics/render/proxy.h"

namespace sb::haptics::render {
namespace {

// A closed sphere mesh (subdivided octahedron), counter-clockwise seen from outside.
struct Mesh {
  std::vector<double> v;
  std::vector<std::uint32_t> t;
};

Mesh sphere_mesh(double r, int subdivisions, Eigen::Vector3d c = Eigen::Vector3d::Zero()) {
  std::vector<Eigen::Vector3d> p = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  std::vector<std::array<std::uint32_t, 3>> f = {{0, 2, 4}, {2, 1, 4}, {1, 3, 4}, {3, 0, 4},
                                                 {2, 0, 5}, {1, 2, 5}, {3, 1, 5}, {0, 3, 5}};
  for (int s = 0; s < subdivisions; ++s) {
    std::map<std::pair<std::uint32_t, std::uint32_t>, std::uint32_t> mid;
    auto m = [&](std::uint32_t a, std::uint32_t b) {
      const auto key = std::minmax(a, b);
      auto it = mid.find(key);
      if (it != mid.end()) {
        return it->second;
      }
      p.push_back((p[a] + p[b]).normalized());
      return mid[key] = static_cast<std::uint32_t>(p.size() - 1);
    };
    std::vector<std::array<std::uint32_t, 3>> g;
    for (const auto& tri : f) {
      const auto ab = m(tri[0], tri[1]);
      const auto bc = m(tri[1], tri[2]);
      const auto ca = m(tri[2], tri[0]);
      g.push_back({tri[0], ab, ca});
      g.push_back({tri[1], bc, ab});
      g.push_back({tri[2], ca, bc});
      g.push_back({ab, bc, ca});
    }
    f = g;
  }
  Mesh out;
  for (const auto& q : p) {
    const Eigen::Vector3d x = c + q.normalized() * r;
    out.v.insert(out.v.end(), {x.x(), x.y(), x.z()});
  }
  for (const auto& tri : f) {
    out.t.insert(out.t.end(), tri.begin(), tri.end());
  }
  return out;
}

TEST(TriangleBvh, FindsTheFirstFrontFaceAndIgnoresBackFaces) {
  const Mesh m = sphere_mesh(0.1, 3);
  const TriangleBvh bvh(m.v, m.t);
  const SegmentHit in = bvh.first_front_hit({0.3, 0.01, 0.02}, {-0.3, 0.01, 0.02});
  ASSERT_TRUE(in.hit);
  EXPECT_NEAR(in.point.x(), 0.1, 0.005);  // flat faces sit inside the sphere
  EXPECT_GT(in.normal.x(), 0.9);
  // From inside out: only back faces, no hit.
  EXPECT_FALSE(bvh.first_front_hit({0, 0, 0}, {0.5, 0.1, 0}).hit);
  EXPECT_TRUE(bvh.inside({0.01, 0.02, -0.03}));
  EXPECT_FALSE(bvh.inside({0.2, 0, 0}));
}

TEST(TriangleBvh, AQueryVisitsFarFewerNodesThanTheMeshHasTriangles) {
  const Mesh m = sphere_mesh(0.1, 7);  // 131072 triangles
  const TriangleBvh bvh(m.v, m.t);
  ASSERT_EQ(bvh.triangle_count(), 131072U);
  bvh.first_front_hit({0.3, 0.013, 0.021}, {0.05, 0.013, 0.021});
  EXPECT_LT(TriangleBvh::last_visits(), 400U);
}

TEST(TriangleBvh, RejectsBadArrays) {
  const std::vector<double> v = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  EXPECT_THROW(TriangleBvh(v, std::vector<std::uint32_t>{0, 1, 3}), std::invalid_argument);
  EXPECT_THROW(TriangleBvh(v, std::vector<std::uint32_t>{0, 1}), std::invalid_argument);
  EXPECT_THROW(TriangleBvh(std::vector<double>{0, 0}, std::vector<std::uint32_t>{0, 0, 0}),
               std::invalid_argument);
  const std::vector<float> vf = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  EXPECT_NO_THROW(TriangleBvh(vf, std::vector<std::uint32_t>{0, 1, 2}));
}

TEST(MeshProxy, NeverPassesThroughAClosedMeshHoweverFastTheHandMoves) {
  const Mesh m = sphere_mesh(0.1, 4);
  const TriangleBvh bvh(m.v, m.t);
  const MeshProxy proxy(bvh, {.static_friction = 0.3, .dynamic_friction = 0.2});
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  ProxyState s;
  proxy.update(s, {0.4, 0.0, 0.0});
  int contacts = 0;
  for (int i = 0; i < 20000; ++i) {
    // Jumps of up to a metre per tick (1000 m/s at 1 kHz) straight through the sphere.
    const Eigen::Vector3d device(u(rng), u(rng), u(rng));
    const Eigen::Vector3d& p = proxy.update(s, device);
    ASSERT_FALSE(bvh.inside(p)) << "tick " << i;
    contacts += s.in_contact ? 1 : 0;
  }
  EXPECT_GT(contacts, 1000);
}

TEST(MeshProxy, SlidesOnTheSurfaceAndTheCouplingPushesOut) {
  const Mesh m = sphere_mesh(0.1, 5);
  const TriangleBvh bvh(m.v, m.t);
  const MeshProxy proxy(bvh);
  ProxyState s;
  proxy.update(s, {0.0, 0.2, 0.0});
  const Eigen::Vector3d device(0.01, 0.07, 0.0);  // 3 cm deep
  for (int i = 0; i < 5; ++i) {
    proxy.update(s, device);
  }
  EXPECT_TRUE(s.in_contact);
  EXPECT_NEAR(s.position_m.norm(), 0.1, 0.001);
  const VirtualCoupling coupling{.stiffness_n_per_m = 500.0, .damping_n_s_per_m = 0.0};
  const Eigen::Vector3d f = coupling.force_n(s.position_m, device, {}, {});
  EXPECT_NEAR(f.norm(), 500.0 * (s.position_m - device).norm(), 1e-9);
  EXPECT_GT(f.normalized().dot(s.position_m.normalized()), 0.95);  // along the normal: frictionless
}

TEST(MeshProxy, StaticFrictionHoldsTheProxyDynamicFrictionLetsItSlideBehind) {
  // A flat floor (two big triangles facing +y) at y = 0.
  const std::vector<double> v = {-1, 0, -1, 1, 0, -1, 1, 0, 1, -1, 0, 1};
  const std::vector<std::uint32_t> t = {0, 2, 1, 0, 3, 2};
  const TriangleBvh bvh(v, t);
  const MeshProxy sticky(bvh, {.static_friction = 0.5, .dynamic_friction = 0.3});
  ProxyState s;
  sticky.update(s, {0, 0.05, 0});
  sticky.update(s, {0, -0.02, 0});  // press 2 cm
  const Eigen::Vector3d held = s.position_m;
  sticky.update(s, {0.005, -0.02, 0});  // 5 mm sideways < 0.5 * 2 cm: sticks
  EXPECT_NEAR((s.position_m - held).norm(), 0.0, 1e-12);
  sticky.update(s, {0.05, -0.02, 0});  // 5 cm: slides, 0.3 * 2 cm behind
  EXPECT_NEAR(s.position_m.x(), 0.05 - 0.3 * 0.02, 1e-4);
  EXPECT_GE(s.position_m.y(), 0.0);
}

TEST(MeshProxy, StartingInsideFollowsTheHandOutWithoutForce) {
  const Mesh m = sphere_mesh(0.1, 4);
  const TriangleBvh bvh(m.v, m.t);
  const MeshProxy proxy(bvh);
  ProxyState s;
  for (double x = 0.0; x < 0.2; x += 0.001) {
    const Eigen::Vector3d d(x, 0.01, 0.0);
    EXPECT_NEAR((proxy.update(s, d) - d).norm(), 0.0, 1e-12);  // zero coupling force
  }
  EXPECT_FALSE(s.started_inside);
  // Now outside: pushing back in is resisted.
  proxy.update(s, {0.05, 0.01, 0.0});
  EXPECT_TRUE(s.in_contact);
  EXPECT_GT(s.position_m.norm(), 0.099);
}

struct Sphere {
  Eigen::Vector3d c;
  double r;
  static double field(const void* ctx, const Eigen::Vector3d& p) {
    const auto* s = static_cast<const Sphere*>(ctx);
    return (p - s->c).norm() - s->r;
  }
  static Eigen::Vector3d gradient(const void* ctx, const Eigen::Vector3d& p) {
    const auto* s = static_cast<const Sphere*>(ctx);
    const Eigen::Vector3d d = p - s->c;
    return d.norm() > 0 ? Eigen::Vector3d(d.normalized()) : Eigen::Vector3d::UnitY();
  }
};

TEST(ImplicitProxy, NeverPassesThroughTheSurfaceHoweverFastTheHandMoves) {
  const Sphere sphere{{0.0, 0.1, 0.0}, 0.08};
  const ImplicitProxy proxy({&Sphere::field, &Sphere::gradient, &sphere, 1.0},
                            {.static_friction = 0.2, .dynamic_friction = 0.1});
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-0.4, 0.4);
  ProxyState s;
  proxy.update(s, {0.3, 0.3, 0.3});
  int contacts = 0;
  for (int i = 0; i < 20000; ++i) {
    const Eigen::Vector3d device(u(rng), 0.1 + u(rng), u(rng));
    proxy.update(s, device);
    ASSERT_GE(Sphere::field(&sphere, s.position_m), -1e-9) << "tick " << i;
    contacts += s.in_contact ? 1 : 0;
  }
  EXPECT_GT(contacts, 1000);
}

TEST(ImplicitProxy, RestsOnTheSurfaceAboveAPressingHand) {
  const Sphere sphere{{0.0, 0.0, 0.0}, 0.1};
  const ImplicitProxy proxy({&Sphere::field, &Sphere::gradient, &sphere, 1.0});
  ProxyState s;
  proxy.update(s, {0.0, 0.3, 0.0});
  proxy.update(s, {0.0, 0.06, 0.0});
  EXPECT_TRUE(s.in_contact);
  EXPECT_NEAR(s.position_m.y(), 0.1, 1e-4);
  EXPECT_NEAR(s.position_m.x(), 0.0, 1e-6);
}

// A hand pressed into a sphere that slides across it while it rises out: the force stays in the
// friction cone (tangential at most mu_s times normal) and fades out with the depth, with no
// step at the release. (Each slide was checked as a chord, and a chord between two points of a
// convex surface cuts inside it: the proxy barely slid, the tangential pull grew to 13 times the
// normal one, and the force fell by 14 N in one tick when the hand left the surface.)
TEST(ImplicitProxy, ASlidingHandFeelsForceInsideTheFrictionConeAndNoStepAtRelease) {
  const Sphere sphere{{0.0, 0.0, 0.0}, 0.1};
  const double mu_s = 0.3;
  const ImplicitProxy proxy({&Sphere::field, &Sphere::gradient, &sphere, 1.0},
                            {.static_friction = mu_s, .dynamic_friction = 0.7 * mu_s});
  const double k = 800.0;
  ProxyState s;
  proxy.update(s, {0.0, 0.2, 0.0});
  Eigen::Vector3d prev_force = Eigen::Vector3d::Zero();
  double max_step = 0.0;
  double max_ratio = 0.0;
  int contacts = 0;
  const double dt = 1e-3;
  for (int i = 0; i <= 1500; ++i) {
    const double t = i * dt;
    // Down to 2.5 cm deep in 0.3 s, then 1 m/s across while rising 2 cm/s... out at about 1.4 s.
    const double depth = t < 0.3 ? 0.025 * t / 0.3 : 0.025 - 0.025 * (t - 0.3) / 1.0;
    const double angle = t < 0.3 ? 0.0 : 0.6 * (t - 0.3) / 1.2;
    const double r = 0.1 - depth;
    const Eigen::Vector3d device(r * std::sin(angle), r * std::cos(angle), 0.0);
    proxy.update(s, device);
    ASSERT_GE(Sphere::field(&sphere, s.position_m), -1e-9) << "t " << t;
    const Eigen::Vector3d force =
        s.in_contact ? Eigen::Vector3d(k * (s.position_m - device)) : Eigen::Vector3d::Zero();
    if (s.in_contact) {
      ++contacts;
      const Eigen::Vector3d n = s.position_m.normalized();
      const double fn = force.dot(n);
      const double ft = (force - fn * n).norm();
      if (fn > 0.5) {
        max_ratio = std::max(max_ratio, ft / fn);
      }
    }
    max_step = std::max(max_step, (force - prev_force).norm());
    prev_force = force;
  }
  EXPECT_GT(contacts, 1000);
  EXPECT_LE(max_ratio, 1.05 * mu_s);
  EXPECT_LT(max_step, 2.0);  // N per tick: the stick-slip of mu_s - mu_d at 20 N, no more
  EXPECT_FALSE(s.in_contact);
}

TEST(Coupling, ClampsAndRejectsNonFinite) {
  const VirtualCoupling c{.stiffness_n_per_m = 1000.0, .damping_n_s_per_m = 1.0, .max_force_n = 10.0};
  EXPECT_NEAR(c.force_n({0, 1, 0}, {0, 0, 0}, {}, {}).norm(), 10.0, 1e-12);
  EXPECT_EQ(c.force_n({NAN, 0, 0}, {0, 0, 0}, {}, {}).norm(), 0.0);
  EXPECT_NEAR(c.force_n({0, 0.001, 0}, {0, 0, 0}, {0, 1, 0}, {}).y(), 2.0, 1e-12);
}

TEST(Attractor, PullsInsideTheCaptureRadiusAndFadesOut) {
  const Attractor a{.target_m = {0, 0, 0}, .stiffness_n_per_m = 100.0, .capture_radius_m = 0.05, .max_force_n = 100.0};
  EXPECT_NEAR(attractor_force(a, {0.02, 0, 0}).x(), -2.0, 1e-12);
  EXPECT_NEAR(attractor_force(a, {0.075, 0, 0}).x(), -100.0 * 0.075 * 0.5, 1e-12);
  EXPECT_EQ(attractor_force(a, {0.2, 0, 0}).norm(), 0.0);
  // Continuous at the capture radius.
  EXPECT_NEAR(attractor_force(a, {0.0499999, 0, 0}).x(), attractor_force(a, {0.0500001, 0, 0}).x(), 1e-4);
}

}  // namespace
}  // namespace sb::haptics::render
