#include "haptics/render/proxy.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

namespace sb::haptics::render {
namespace {

// Projects p onto the intersection of the planes (point q_i, normal n_i) that it lies below.
Eigen::Vector3d constrain(const Eigen::Vector3d& goal, const Eigen::Vector3d& on, int planes,
                          const Eigen::Vector3d* n) noexcept {
  if (planes == 1) {
    return goal - n[0] * n[0].dot(goal - on);
  }
  if (planes == 2) {
    Eigen::Vector3d dir = n[0].cross(n[1]);
    const double len = dir.norm();
    if (len < 1e-9) {
      return goal - n[0] * n[0].dot(goal - on);
    }
    dir /= len;
    return on + dir * dir.dot(goal - on);
  }
  return on;
}

}  // namespace

Eigen::Vector3d MeshProxy::move(const Eigen::Vector3d& from, const Eigen::Vector3d& to, int& planes,
                                Eigen::Vector3d* normals) const noexcept {
  Eigen::Vector3d x = from;
  Eigen::Vector3d goal = to;
  planes = 0;
  for (int iter = 0; iter < 4; ++iter) {
    if ((goal - x).squaredNorm() < 1e-24) {
      break;
    }
    const SegmentHit h = mesh_->first_front_hit(x, goal);
    if (!h.hit) {
      x = goal;
      break;
    }
    // Stop just before the hit along the segment (never crossed), then rest on the surface
    // backed off along the face normal when that step is clear too.
    const Eigen::Vector3d seg = goal - x;
    const double len = seg.norm();
    const Eigen::Vector3d before = x + seg * std::max(0.0, h.t - params_.surface_offset_m / len);
    const Eigen::Vector3d rest = h.point + h.normal * params_.surface_offset_m;
    x = mesh_->first_front_hit(before, rest).hit ? before : rest;
    if (planes < 3) {
      normals[planes++] = h.normal;
    }
    if (planes == 3) {
      break;
    }
    goal = constrain(to, x, planes, normals);
  }
  return x;
}

const Eigen::Vector3d& MeshProxy::update(ProxyState& s, const Eigen::Vector3d& device) const noexcept {
  if (!device.allFinite()) {
    return s.position_m;
  }
  if (!s.initialized) {
    s.initialized = true;
    s.position_m = device;
    s.started_inside = mesh_->inside(device);
    s.in_contact = false;
    return s.position_m;
  }
  if (s.started_inside) {
    s.position_m = device;
    s.started_inside = mesh_->inside(device);
    s.in_contact = false;
    return s.position_m;
  }
  int planes = 0;
  Eigen::Vector3d normals[3];
  const Eigen::Vector3d prev = s.position_m;
  Eigen::Vector3d next = move(prev, device, planes, normals);
  s.in_contact = planes > 0;
  if (s.in_contact) {
    s.normal = normals[0];
    // Friction cone: depth = how far the device is below the proxy along the normal.
    const double depth = std::max(0.0, normals[0].dot(next - device));
    const Eigen::Vector3d slide = next - prev;
    const double tangential = slide.norm();
    if (tangential <= params_.static_friction * depth) {
      next = prev;
    } else if (params_.dynamic_friction > 0.0 && tangential > 0.0) {
      const double lag = std::min(tangential, params_.dynamic_friction * depth);
      const Eigen::Vector3d held = next - slide * (lag / tangential);
      if (!mesh_->first_front_hit(prev, held).hit) {
        next = held;
      }
    }
  }
  s.position_m = next;
  return s.position_m;
}

bool ImplicitProxy::first_crossing(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                   double& t_out) const noexcept {
  return crossing_below(a, b, 0.0, t_out);
}

bool ImplicitProxy::crossing_below(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                   double depth_m, double& t_out) const noexcept {
  const double len = (b - a).norm();
  const double below = surface_.lipschitz * depth_m;  // f < -below: deeper than depth_m
  if (!(len > 0.0)) {
    return f(b) < -below;
  }
  double t = 0.0;
  double fa = f(a);
  for (int i = 0; i < 100000 && t < 1.0; ++i) {
    const double step_m = std::max((std::abs(fa) + below) / surface_.lipschitz, min_step_m_);
    const double t_next = std::min(1.0, t + step_m / len);
    const double fn = f(a + (b - a) * t_next);
    if (fn < -below) {
      // Bisect [t, t_next] to the surface.
      double lo = t;
      double hi = t_next;
      for (int k = 0; k < 50; ++k) {
        const double mid = 0.5 * (lo + hi);
        (f(a + (b - a) * mid) < -below ? hi : lo) = mid;
      }
      t_out = lo;
      return true;
    }
    t = t_next;
    fa = fn;
  }
  return false;
}

Eigen::Vector3d ImplicitProxy::project(Eigen::Vector3d p) const noexcept {
  for (int i = 0; i < 8; ++i) {
    const Eigen::Vector3d g = surface_.gradient(surface_.context, p);
    const double g2 = g.squaredNorm();
    if (!(g2 > 1e-20)) {
      break;
    }
    const double v = f(p);
    p -= g * (v / g2);
    if (std::abs(v) < 1e-10) {
      break;
    }
  }
  const Eigen::Vector3d n = surface_.gradient(surface_.context, p).normalized();
  p += n * params_.surface_offset_m;
  for (int i = 0; i < 8 && f(p) < 0.0; ++i) {
    p += n * params_.surface_offset_m;
  }
  return p;
}

// The point of the device's tangent plane at x nearest the device, and the depth of the device
// below that plane.
void ImplicitProxy::tangent_goal(const Eigen::Vector3d& x, const Eigen::Vector3d& device,
                                 Eigen::Vector3d& goal, double& depth) const noexcept {
  const Eigen::Vector3d n = surface_.gradient(surface_.context, x).normalized();
  depth = n.dot(x - device);
  goal = device + n * depth;
}

Eigen::Vector3d ImplicitProxy::slide(Eigen::Vector3d x, const Eigen::Vector3d& device,
                                     double keep_m) const noexcept {
  for (int i = 0; i < kMaxSlideSteps; ++i) {
    Eigen::Vector3d goal;
    double depth = 0.0;
    tangent_goal(x, device, goal, depth);
    const Eigen::Vector3d d = goal - x;
    const double len = d.norm();
    if (!(len > keep_m + 1e-9)) {
      break;
    }
    const double step = std::min(kSlideStepM, len - keep_m);
    Eigen::Vector3d next = project(x + d * (step / len));
    double tc = 0.0;
    if (crossing_below(x, next, kSlideDepthM, tc)) {
      // Something else is in the way (a thin or concave feature): stop where it begins.
      x = project(x + (next - x) * tc);
      break;
    }
    if ((next - x).norm() < 1e-12) {
      break;
    }
    x = next;
  }
  return x;
}

const Eigen::Vector3d& ImplicitProxy::update(ProxyState& s, const Eigen::Vector3d& device) const noexcept {
  if (!device.allFinite()) {
    return s.position_m;
  }
  if (!s.initialized || s.started_inside) {
    s.initialized = true;
    s.position_m = device;
    s.started_inside = f(device) < 0.0;
    s.in_contact = false;
    return s.position_m;
  }
  const Eigen::Vector3d prev = s.position_m;
  if (f(prev) < 0.0) {
    // The surface changed under the proxy (a new snapshot): follow the hand out, no jolt.
    s.started_inside = f(device) < 0.0;
    s.position_m = device;
    s.in_contact = false;
    return s.position_m;
  }
  double t = 0.0;
  if (!first_crossing(prev, device, t)) {
    s.position_m = device;
    s.in_contact = false;
    return s.position_m;
  }
  // Contact where the motion met the surface; then along the surface toward the device's
  // nearest tangent point, in steps of at most kSlideStepM each projected back onto the surface
  // (a straight chord between two points of a convex surface passes inside it), as far as the
  // friction cone allows: a proxy held within mu_s of the depth stays; one that slides stops
  // where the tangential pull is mu_d times the depth, so the force stays in the cone.
  Eigen::Vector3d x = project(prev + (device - prev) * t);
  Eigen::Vector3d goal;
  double depth = 0.0;
  tangent_goal(x, device, goal, depth);
  depth = std::max(0.0, depth);
  const double pull = (goal - x).norm();
  if (!(pull <= params_.static_friction * depth)) {
    x = slide(x, device, params_.dynamic_friction * depth);
  }
  s.normal = surface_.gradient(surface_.context, x).normalized();
  s.in_contact = true;
  s.position_m = x;
  return s.position_m;
}

Eigen::Vector3d VirtualCoupling::force_n(const Eigen::Vector3d& proxy, const Eigen::Vector3d& device,
                                         const Eigen::Vector3d& vp, const Eigen::Vector3d& vd) const noexcept {
  Eigen::Vector3d f = stiffness_n_per_m * (proxy - device) + damping_n_s_per_m * (vp - vd);
  const double n = f.norm();
  if (!(n <= max_force_n)) {
    f = n > 0.0 && std::isfinite(n) ? Eigen::Vector3d(f * (max_force_n / n)) : Eigen::Vector3d::Zero();
  }
  return f;
}

Eigen::Vector3d attractor_force(const Attractor& a, const Eigen::Vector3d& device) noexcept {
  const Eigen::Vector3d d = a.target_m - device;
  const double r = d.norm();
  if (!(r < 2.0 * a.capture_radius_m) || !(a.capture_radius_m > 0.0)) {
    return Eigen::Vector3d::Zero();
  }
  const double fade = r <= a.capture_radius_m ? 1.0 : (2.0 - r / a.capture_radius_m);
  Eigen::Vector3d f = a.stiffness_n_per_m * d * fade;
  const double n = f.norm();
  if (n > a.max_force_n) {
    f *= a.max_force_n / n;
  }
  return f;
}

}  // namespace sb::haptics::render
