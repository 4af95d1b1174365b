// Haptic rendering primitives for the modeling tools (the tools supply geometry, never types):
//
// - MeshProxy: god-object (proxy) contact with friction against a triangle mesh (TriangleBvh).
//   The proxy moves toward the device point but never crosses a front face: every move is a
//   segment tested against the mesh, so it cannot pass through however fast the hand moves. Up
//   to three constraint planes (faces, edges, corners); static and dynamic friction via the
//   friction cone (the proxy sticks while the tangential pull is within mu_s of the depth).
// - ImplicitProxy: the same against an implicit surface given by a field (negative inside) and
//   its gradient, as plain callbacks; segments are sphere-traced with the field's Lipschitz
//   bound. In contact the proxy slides along the surface (projected steps, not chords, which
//   cut inside a curved surface) and stops on the friction cone: the tangential pull is at most
//   mu_s times the depth while it sticks and mu_d times the depth while it slides.
// - VirtualCoupling: spring-damper between device and proxy, F = k (x_p - x_d) + b (v_p - v_d),
//   clamped.
// - attractor_force: a spring toward a point inside a capture radius, fading to zero at twice
//   the radius.
//
// A proxy that starts inside (the hand already in the surface) follows the device freely until
// it is out, so starting inside never produces a jolt.
//
// Threading: proxies hold per-hand state and belong to the haptic loop thread; update() never
// allocates, locks or throws. The geometry they reference must outlive them (an immutable
// snapshot).
#pragma once

#include <Eigen/Core>

#include "haptics/render/triangle_bvh.h"

namespace sb::haptics::render {

struct ProxyParameters {
  double static_friction = 0.0;   // mu_s
  double dynamic_friction = 0.0;  // mu_d <= mu_s
  double surface_offset_m = 1e-5;  // the proxy rests this far outside the surface
};

struct ProxyState {
  Eigen::Vector3d position_m = Eigen::Vector3d::Zero();
  bool initialized = false;
  bool started_inside = false;  // following the device out of the surface
  bool in_contact = false;
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();  // of the nearest active constraint
};

class MeshProxy {
 public:
  MeshProxy(const TriangleBvh& mesh, const ProxyParameters& params = {}) noexcept
      : mesh_(&mesh), params_(params) {}
  // Moves the proxy toward the device point; returns the new proxy position.
  const Eigen::Vector3d& update(ProxyState& s, const Eigen::Vector3d& device_m) const noexcept;

 private:
  Eigen::Vector3d move(const Eigen::Vector3d& from, const Eigen::Vector3d& to, int& planes,
                       Eigen::Vector3d* normals) const noexcept;
  const TriangleBvh* mesh_;
  ProxyParameters params_;
};

struct ImplicitSurface {
  // Field value at p: negative inside, positive outside, zero on the surface (metres for a
  // signed distance).
  double (*field)(const void* context, const Eigen::Vector3d& p) = nullptr;
  Eigen::Vector3d (*gradient)(const void* context, const Eigen::Vector3d& p) = nullptr;
  const void* context = nullptr;
  // |field(a) - field(b)| <= lipschitz * |a - b|; 1 for a signed distance.
  double lipschitz = 1.0;
};

class ImplicitProxy {
 public:
  // Sphere tracing takes at least min_step_m per step (features thinner than that may be missed).
  ImplicitProxy(const ImplicitSurface& surface, const ProxyParameters& params = {},
                double min_step_m = 1e-5) noexcept
      : surface_(surface), params_(params), min_step_m_(min_step_m) {}
  const Eigen::Vector3d& update(ProxyState& s, const Eigen::Vector3d& device_m) const noexcept;
  // First point on a -> b where the field becomes negative (t in [0, 1]); false when none.
  bool first_crossing(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double& t) const noexcept;

  // Sliding in contact moves the proxy along the surface in steps of at most this, each
  // projected back onto it, and at most this many a tick (0.1 m: beyond any hand's motion).
  static constexpr double kSlideStepM = 1e-3;
  static constexpr int kMaxSlideSteps = 100;
  // A step is stopped by the surface only where its chord goes deeper than this (the chord of a
  // step dips below a surface curved at radius R by step^2 / 8R: 0.1 mm down to R = 1.25 mm).
  static constexpr double kSlideDepthM = 1e-4;

 private:
  double f(const Eigen::Vector3d& p) const noexcept { return surface_.field(surface_.context, p); }
  Eigen::Vector3d project(Eigen::Vector3d p) const noexcept;
  // first_crossing of the field below -lipschitz * depth_m (a point deeper than depth_m).
  bool crossing_below(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double depth_m,
                      double& t) const noexcept;
  void tangent_goal(const Eigen::Vector3d& x, const Eigen::Vector3d& device, Eigen::Vector3d& goal,
                    double& depth) const noexcept;
  // x moved along the surface toward the device's tangent point until it is keep_m from it.
  Eigen::Vector3d slide(Eigen::Vector3d x, const Eigen::Vector3d& device,
                        double keep_m) const noexcept;
  ImplicitSurface surface_;
  ProxyParameters params_;
  double min_step_m_;
};

struct VirtualCoupling {
  double stiffness_n_per_m = 800.0;
  double damping_n_s_per_m = 2.0;
  double max_force_n = 40.0;
  Eigen::Vector3d force_n(const Eigen::Vector3d& proxy_m, const Eigen::Vector3d& device_m,
                          const Eigen::Vector3d& proxy_velocity_m_per_s,
                          const Eigen::Vector3d& device_velocity_m_per_s) const noexcept;
};

struct Attractor {
  Eigen::Vector3d target_m = Eigen::Vector3d::Zero();
  double stiffness_n_per_m = 200.0;
  double capture_radius_m = 0.05;
  double max_force_n = 10.0;
};
Eigen::Vector3d attractor_force(const Attractor& a, const Eigen::Vector3d& device_m) noexcept;

}  // namespace sb::haptics::render
