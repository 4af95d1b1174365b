// The point of a triangle closest to a point (Ericson, Real-Time Collision Detection, 5.1.5: the
// regions of the triangle's Voronoi diagram, its three vertices, three edges and interior), with
// its barycentric coordinates when asked: closest = u a + v b + w c.
//
// Threading: a pure function, noexcept and allocation-free (haptic-loop safe).
#pragma once

#include <Eigen/Core>

namespace sb::modeling {

inline Eigen::Vector3d closest_point_on_triangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                                 const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                                                 Eigen::Vector3d* barycentric = nullptr) noexcept {
  using V3 = Eigen::Vector3d;
  const auto done = [barycentric](const V3& q, double u, double v, double w) {
    if (barycentric != nullptr) {
      *barycentric = V3(u, v, w);
    }
    return q;
  };
  const V3 ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0.0 && d2 <= 0.0) {
    return done(a, 1.0, 0.0, 0.0);
  }
  const V3 bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0.0 && d4 <= d3) {
    return done(b, 0.0, 1.0, 0.0);
  }
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) {
    const double v = d1 / (d1 - d3);
    return done(a + v * ab, 1.0 - v, v, 0.0);
  }
  const V3 cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0.0 && d5 <= d6) {
    return done(c, 0.0, 0.0, 1.0);
  }
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) {
    const double w = d2 / (d2 - d6);
    return done(a + w * ac, 1.0 - w, 0.0, w);
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return done(b + w * (c - b), 0.0, 1.0 - w, w);
  }
  const double inv = 1.0 / (va + vb + vc);
  const double v = vb * inv, w = vc * inv;
  return done(a + v * ab + w * ac, 1.0 - v - w, v, w);
}

}  // namespace sb::modeling
