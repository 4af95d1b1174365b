#include "modeling/scraping/sweep.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <memory>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>

#include "modeling/mesh/closest_point.h"

namespace sb::modeling::scraping {

namespace {

using V2 = Eigen::Vector2d;
using V3 = Eigen::Vector3d;
using M3 = Eigen::Matrix3d;

constexpr double kPi = 3.14159265358979323846;
// Below this (relative to 1) a projected direction counts as zero: the rule's frame is undefined.
constexpr double kDegenerate = 1e-9;

[[noreturn]] void bad(const std::string& what) {
  throw std::invalid_argument("sweep " + what);
}

std::string str(const V3& v) {
  std::ostringstream s;
  s << "(" << v.x() << ", " << v.y() << ", " << v.z() << ")";
  return s.str();
}
std::string str(const V2& v) {
  std::ostringstream s;
  s << "(" << v.x() << ", " << v.y() << ")";
  return s.str();
}

struct Path {
  std::vector<V3> p;      // distinct consecutive positions
  std::vector<int> pose;  // index of the pose each came from (for messages)
  std::vector<V3> t;      // unit tangents
  std::vector<V3> k;      // curvature vectors (normal part of r'' / |r'|^2), 1/m
  M3 R0 = M3::Identity();
  double length_m = 0.0;
};

Path make_path(const std::vector<Eigen::Isometry3d>& poses) {
  if (poses.size() < 2) {
    bad("poses: " + std::to_string(poses.size()) + " given, expected at least 2");
  }
  Path path;
  for (std::size_t i = 0; i < poses.size(); ++i) {
    const V3 p = poses[i].translation();
    const M3 R = poses[i].linear();
    const std::string name = "poses[" + std::to_string(i) + "]";
    if (!p.allFinite()) {
      bad(name + ".translation = " + str(p) + ": expected finite coordinates");
    }
    if (!R.allFinite() || !(R.transpose() * R).isApprox(M3::Identity(), 1e-6) ||
        !(R.determinant() > 0.0)) {
      bad(name + ".rotation (determinant " + std::to_string(R.determinant()) +
          "): expected a rotation matrix (orthonormal, determinant +1)");
    }
    if (i == 0) {
      path.R0 = R;
    }
    if (!path.p.empty() && (p - path.p.back()).norm() <= 1e-12 * (1.0 + p.norm())) {
      continue;  // a hand at rest
    }
    if (!path.p.empty()) {
      path.length_m += (p - path.p.back()).norm();
    }
    path.p.push_back(p);
    path.pose.push_back(static_cast<int>(i));
  }
  const std::size_t n = path.p.size();
  if (n < 2) {
    bad("poses: " + std::to_string(n) + " distinct position of " + std::to_string(poses.size()) +
        ", expected at least 2");
  }
  path.t.resize(n);
  path.k.assign(n, V3::Zero());
  if (n == 2) {
    path.t[0] = path.t[1] = (path.p[1] - path.p[0]).normalized();
    return path;
  }
  for (std::size_t k = 0; k < n; ++k) {
    // The parabola through the triple centred at i, chord-length parameter s (0 at i).
    const std::size_t i = std::clamp<std::size_t>(k, 1, n - 2);
    const V3& a = path.p[i - 1];
    const V3& b = path.p[i];
    const V3& c = path.p[i + 1];
    const double h0 = (b - a).norm(), h1 = (c - b).norm();
    const double s = k < i ? -h0 : (k > i ? h1 : 0.0);
    const V3 d1 = (2 * s - h1) / (h0 * (h0 + h1)) * a - (2 * s + h0 - h1) / (h0 * h1) * b +
                  (2 * s + h0) / (h1 * (h0 + h1)) * c;
    const V3 d2 = 2.0 / (h0 * (h0 + h1)) * a - 2.0 / (h0 * h1) * b + 2.0 / (h1 * (h0 + h1)) * c;
    const double speed = d1.norm();
    path.t[k] = d1 / speed;
    path.k[k] = (d2 - d2.dot(path.t[k]) * path.t[k]) / (speed * speed);
  }
  return path;
}

// u projected normal to t and normalised; nullopt when (nearly) parallel.
std::optional<V3> normal_part(const V3& u, const V3& t) {
  const V3 w = u - u.dot(t) * t;
  const double n = w.norm();
  if (!(n > kDegenerate * std::max(1.0, u.norm()))) {
    return std::nullopt;
  }
  return V3(w / n);
}

// X from R0's x (else its y) normal to t.
V3 start_x(const M3& R0, const V3& t) {
  if (auto x = normal_part(R0.col(0), t)) {
    return *x;
  }
  return *normal_part(R0.col(1), t);
}

M3 from_xz(const V3& x, const V3& z) {
  M3 F;
  F.col(0) = x;
  F.col(1) = z.cross(x);
  F.col(2) = z;
  return F;
}

M3 from_yz(const V3& y, const V3& z) {
  M3 F;
  F.col(0) = y.cross(z);
  F.col(1) = y;
  F.col(2) = z;
  return F;
}

V3 unit_or_throw(const V3& v, const std::string& name) {
  if (!v.allFinite() || !(v.norm() > 0.0)) {
    bad(name + " = " + str(v) + ": expected a finite non-zero direction");
  }
  return v.normalized();
}

// Frames whose rule is undefined at some points: those take the previous defined frame (leading
// ones the first defined). Throws when none is defined.
std::vector<M3> fill_undefined(const std::vector<std::optional<M3>>& frames,
                               const std::string& why) {
  std::optional<M3> last;
  for (const auto& f : frames) {
    if (f) {
      last = f;
      break;
    }
  }
  if (!last) {
    bad(why);
  }
  std::vector<M3> out;
  out.reserve(frames.size());
  for (const auto& f : frames) {
    if (f) {
      last = f;
    }
    out.push_back(*last);
  }
  return out;
}

std::vector<M3> frames_for(const Path& path, const SweepParams& params) {
  const std::size_t n = path.p.size();
  std::vector<M3> F(n, path.R0);
  switch (params.rule) {
    case SweepRule::kConstant:
      break;
    case SweepRule::kConstantAxis: {
      const V3 a = unit_or_throw(params.axis, "axis");
      std::optional<V3> ref;
      double theta = 0.0;
      for (std::size_t k = 0; k < n; ++k) {
        const auto tp = normal_part(path.t[k], a);
        if (!tp) {
          F[k] = Eigen::AngleAxisd(theta, a).toRotationMatrix() * path.R0;
          continue;  // tangent along the axis: keep the angle
        }
        if (!ref) {
          ref = tp;
        }
        const double angle = std::atan2(a.dot(ref->cross(*tp)), ref->dot(*tp));
        // Unwrapped: the representative nearest the previous angle, so the turn is continuous.
        theta = angle + 2.0 * kPi * std::round((theta - angle) / (2.0 * kPi));
        F[k] = Eigen::AngleAxisd(theta, a).toRotationMatrix() * path.R0;
      }
      break;
    }
    case SweepRule::kFrenet: {
      const double min_curvature = 1e-6 / path.length_m;
      std::vector<std::optional<V3>> N(n);
      for (std::size_t k = 0; k < n; ++k) {
        if (path.k[k].norm() > min_curvature) {
          N[k] = path.k[k].normalized();
        }
      }
      std::optional<V3> carried;
      for (std::size_t k = 0; k < n && !carried; ++k) {
        carried = N[k];
      }
      V3 x = carried ? *carried : start_x(path.R0, path.t[0]);
      for (std::size_t k = 0; k < n; ++k) {
        if (N[k]) {
          x = *N[k];
        } else if (auto xp = normal_part(x, path.t[k])) {
          x = *xp;  // straight part: carry the last normal on
        } else {
          x = start_x(path.R0, path.t[k]);
        }
        F[k] = from_xz(x, path.t[k]);
      }
      break;
    }
    case SweepRule::kEnhancedFrenet: {
      // Double reflection (Wang et al. 2008, algorithm 1).
      V3 r = start_x(path.R0, path.t[0]);
      F[0] = from_xz(r, path.t[0]);
      for (std::size_t k = 0; k + 1 < n; ++k) {
        const V3 v1 = path.p[k + 1] - path.p[k];
        const double c1 = v1.dot(v1);
        const V3 rl = r - (2.0 / c1) * v1.dot(r) * v1;
        const V3 tl = path.t[k] - (2.0 / c1) * v1.dot(path.t[k]) * v1;
        const V3 v2 = path.t[k + 1] - tl;
        const double c2 = v2.dot(v2);
        r = c2 > 1e-300 ? V3(rl - (2.0 / c2) * v2.dot(rl) * v2) : rl;
        if (auto rp = normal_part(r, path.t[k + 1])) {
          r = *rp;
        } else {
          r = start_x(path.R0, path.t[k + 1]);
        }
        F[k + 1] = from_xz(r, path.t[k + 1]);
      }
      break;
    }
    case SweepRule::kAlongPlane: {
      const V3 pn = unit_or_throw(params.plane_normal, "plane_normal");
      std::vector<std::optional<M3>> f(n);
      for (std::size_t k = 0; k < n; ++k) {
        if (auto z = normal_part(path.t[k], pn)) {
          f[k] = from_yz(pn, *z);
        }
      }
      F = fill_undefined(f, "plane_normal = " + str(pn) +
                                ": the trajectory runs along it everywhere (no direction in the "
                                "plane)");
      break;
    }
    case SweepRule::kSurfaceBased: {
      if (!params.surface_normal) {
        bad("surface_normal: not given, expected a normal function for the surface rule");
      }
      std::vector<std::optional<M3>> f(n);
      for (std::size_t k = 0; k < n; ++k) {
        const V3 sn = unit_or_throw(
            params.surface_normal(path.p[k]),
            "surface normal at poses[" + std::to_string(path.pose[k]) + "] " + str(path.p[k]));
        if (auto z = normal_part(path.t[k], sn)) {
          f[k] = from_yz(sn, *z);
        }
      }
      F = fill_undefined(f,
                         "trajectory: along the surface normal everywhere, expected a path "
                         "across the surface");
      break;
    }
  }
  return F;
}

double signed_area(const std::vector<V2>& p) {
  double a = 0.0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    const V2& u = p[i];
    const V2& v = p[(i + 1) % p.size()];
    a += u.x() * v.y() - v.x() * u.y();
  }
  return 0.5 * a;
}

double cross2(const V2& o, const V2& a, const V2& b) {
  return (a - o).x() * (b - o).y() - (a - o).y() * (b - o).x();
}

// Ear clipping of a simple counter-clockwise polygon: triangles counter-clockwise.
std::vector<std::array<int, 3>> ear_clip(const std::vector<V2>& p) {
  std::vector<int> idx(p.size());
  for (std::size_t i = 0; i < p.size(); ++i) {
    idx[i] = static_cast<int>(i);
  }
  std::vector<std::array<int, 3>> out;
  while (idx.size() > 3) {
    const std::size_t m = idx.size();
    std::size_t ear = m;
    double best_cross = -std::numeric_limits<double>::infinity();
    std::size_t best = 0;
    for (std::size_t i = 0; i < m && ear == m; ++i) {
      const V2& a = p[static_cast<std::size_t>(idx[(i + m - 1) % m])];
      const V2& b = p[static_cast<std::size_t>(idx[i])];
      const V2& c = p[static_cast<std::size_t>(idx[(i + 1) % m])];
      const double cr = cross2(a, b, c);
      if (cr > best_cross) {
        best_cross = cr;
        best = i;
      }
      if (!(cr > 0.0)) {
        continue;
      }
      bool empty = true;
      for (std::size_t j = 0; j < m && empty; ++j) {
        if (j == i || j == (i + m - 1) % m || j == (i + 1) % m) {
          continue;
        }
        const V2& q = p[static_cast<std::size_t>(idx[j])];
        empty = !(cross2(a, b, q) >= 0.0 && cross2(b, c, q) >= 0.0 && cross2(c, a, q) >= 0.0);
      }
      if (empty) {
        ear = i;
      }
    }
    if (ear == m) {
      ear = best;  // numerically no clean ear left: clip the most convex corner
    }
    out.push_back({idx[(ear + m - 1) % m], idx[ear], idx[(ear + 1) % m]});
    idx.erase(idx.begin() + static_cast<std::ptrdiff_t>(ear));
  }
  out.push_back({idx[0], idx[1], idx[2]});
  return out;
}

void validate_profile(const SweepProfile& profile) {
  const std::size_t n = profile.points_m.size();
  const std::size_t need = profile.closed ? 3 : 2;
  if (n < need) {
    bad("profile: " + std::to_string(n) + " points, expected at least " + std::to_string(need) +
        (profile.closed ? " for a closed profile" : " for an open profile"));
  }
  if (n > kMaxProfilePoints) {
    bad("profile: " + std::to_string(n) + " points, expected at most " +
        std::to_string(kMaxProfilePoints));
  }
  double extent = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const V2& q = profile.points_m[i];
    if (!q.allFinite()) {
      bad("profile.points_m[" + std::to_string(i) + "] = " + str(q) +
          ": expected finite coordinates");
    }
    extent = std::max(extent, q.norm());
  }
  for (std::size_t i = profile.closed ? 0 : 1; i < n; ++i) {
    const std::size_t j = (i + n - 1) % n;
    if ((profile.points_m[i] - profile.points_m[j]).norm() <= 1e-12 * std::max(1e-3, extent)) {
      bad("profile.points_m[" + std::to_string(i) + "] = " + str(profile.points_m[i]) +
          ": coincides with points_m[" + std::to_string(j) + "], expected distinct neighbours");
    }
  }
  if (profile.closed) {
    const double area = signed_area(profile.points_m);
    if (!(std::abs(area) > 1e-12 * extent * extent)) {
      bad("profile area = " + std::to_string(area) +
          " m^2: a closed profile must enclose an area (its points are collinear)");
    }
  }
}

}  // namespace

const char* to_string(SweepRule rule) {
  switch (rule) {
    case SweepRule::kConstant:
      return "constant";
    case SweepRule::kConstantAxis:
      return "constant_axis";
    case SweepRule::kFrenet:
      return "frenet";
    case SweepRule::kEnhancedFrenet:
      return "enhanced_frenet";
    case SweepRule::kAlongPlane:
      return "along_plane";
    case SweepRule::kSurfaceBased:
      return "surface";
  }
  return "?";
}

bool parse_sweep_rule(const std::string& name, SweepRule& out) {
  for (const SweepRule r :
       {SweepRule::kConstant, SweepRule::kConstantAxis, SweepRule::kFrenet,
        SweepRule::kEnhancedFrenet, SweepRule::kAlongPlane, SweepRule::kSurfaceBased}) {
    if (name == to_string(r)) {
      out = r;
      return true;
    }
  }
  return false;
}

SweepProfile circle_profile(double radius_m, int segments) {
  if (!(std::isfinite(radius_m) && radius_m > 0.0)) {
    bad("circle radius_m = " + std::to_string(radius_m) + ": expected a finite length > 0");
  }
  if (segments < 3 || static_cast<std::size_t>(segments) > kMaxProfilePoints) {
    bad("circle segments = " + std::to_string(segments) + ": expected 3 to " +
        std::to_string(kMaxProfilePoints));
  }
  SweepProfile p;
  p.closed = true;
  for (int i = 0; i < segments; ++i) {
    const double a = 2.0 * kPi * i / segments;
    p.points_m.emplace_back(radius_m * std::cos(a), radius_m * std::sin(a));
  }
  return p;
}

std::vector<Eigen::Isometry3d> sweep_frames(const std::vector<Eigen::Isometry3d>& poses,
                                            const SweepParams& params) {
  const Path path = make_path(poses);
  const std::vector<M3> F = frames_for(path, params);
  std::vector<Eigen::Isometry3d> out(F.size(), Eigen::Isometry3d::Identity());
  for (std::size_t k = 0; k < F.size(); ++k) {
    out[k].linear() = F[k];
    out[k].translation() = path.p[k];
  }
  return out;
}

TriMesh sweep_profile(const SweepProfile& profile, const std::vector<Eigen::Isometry3d>& poses,
                      const SweepParams& params) {
  validate_profile(profile);
  const std::vector<Eigen::Isometry3d> frames = sweep_frames(poses, params);
  const std::size_t n = frames.size();

  // Which way the rings advance through the profile's plane: it decides the faces' winding.
  double advance = 0.0, travel = 0.0;
  for (std::size_t k = 0; k + 1 < n; ++k) {
    const V3 d = frames[k + 1].translation() - frames[k].translation();
    advance += d.dot(0.5 * (frames[k].linear().col(2) + frames[k + 1].linear().col(2)));
    travel += d.norm();
  }
  if (!(std::abs(advance) > 1e-9 * travel)) {
    bad("trajectory: runs in the profile's plane (advance " + std::to_string(advance) +
        " m along its normal over " + std::to_string(travel) + " m), expected it to cross it");
  }
  const bool forward = advance > 0.0;

  std::vector<V2> pts = profile.points_m;
  if (profile.closed && signed_area(pts) < 0.0) {
    std::reverse(pts.begin(), pts.end());
  }
  const std::size_t m = pts.size();
  TriMesh mesh;
  std::vector<TriMesh::VertexHandle> vh(n * m);
  for (std::size_t k = 0; k < n; ++k) {
    const M3 R = frames[k].linear();
    const V3 P = frames[k].translation();
    for (std::size_t j = 0; j < m; ++j) {
      vh[k * m + j] = mesh.add_vertex(to_om(P + pts[j].x() * R.col(0) + pts[j].y() * R.col(1)));
    }
  }
  // (A, B, C) faces right of the profile's direction when the rings advance along +Z: outward
  // for a counter-clockwise closed profile; open profiles face left, hence the flip.
  const bool flip = profile.closed != forward;
  const auto face = [&](std::size_t a, std::size_t b, std::size_t c) {
    const auto f = flip ? mesh.add_face(vh[a], vh[c], vh[b]) : mesh.add_face(vh[a], vh[b], vh[c]);
    if (!f.is_valid()) {
      throw std::logic_error(
          "sweep: a face could not be added (a bug: the sweep's faces are "
          "manifold by construction)");
    }
  };
  const std::size_t segments = profile.closed ? m : m - 1;
  for (std::size_t k = 0; k + 1 < n; ++k) {
    for (std::size_t j = 0; j < segments; ++j) {
      const std::size_t jn = (j + 1) % m;
      const std::size_t A = k * m + j, B = k * m + jn, C = (k + 1) * m + jn, D = (k + 1) * m + j;
      face(A, B, C);
      face(A, C, D);
    }
  }
  if (profile.closed && params.cap_ends) {
    // Counter-clockwise in the profile plane: facing +Z, the end cap's outside when the sweep
    // goes forward; the start cap faces the other way.
    for (const auto& t : ear_clip(pts)) {
      const auto i = [&](int j) { return static_cast<std::size_t>(j); };
      face((n - 1) * m + i(t[0]), (n - 1) * m + i(t[1]), (n - 1) * m + i(t[2]));
      face(i(t[0]), i(t[2]), i(t[1]));
    }
  }
  mesh.update_normals();
  return mesh;
}

SurfaceNormalFn implicit_surface_normal(std::function<double(const Eigen::Vector3d&)> f,
                                        double step_m) {
  if (!f) {
    bad("implicit function: not given");
  }
  if (!(std::isfinite(step_m) && step_m > 0.0)) {
    bad("implicit step_m = " + std::to_string(step_m) + ": expected a finite length > 0");
  }
  return [f = std::move(f), step_m](const V3& p) {
    V3 g;
    for (int i = 0; i < 3; ++i) {
      V3 e = V3::Zero();
      e[i] = step_m;
      g[i] = (f(p + e) - f(p - e)) / (2.0 * step_m);
    }
    const double n = g.norm();
    return n > 0.0 ? V3(g / n) : g;
  };
}

SurfaceNormalFn mesh_surface_normal(const TriMesh& mesh) {
  auto tris = std::make_shared<std::vector<std::array<V3, 3>>>();
  for (auto f : mesh.faces()) {
    std::array<V3, 3> t;
    int i = 0;
    for (auto v : mesh.fv_range(f)) {
      if (i < 3) {
        t[static_cast<std::size_t>(i)] = to_eigen(mesh.point(v));
      }
      ++i;
    }
    if (i == 3 && (t[1] - t[0]).cross(t[2] - t[0]).norm() > 0.0) {
      tris->push_back(t);
    }
  }
  if (tris->empty()) {
    bad("surface mesh: no faces with area, expected a triangle mesh");
  }
  return [tris](const V3& p) {
    // The face whose closest point is nearest.
    double best = std::numeric_limits<double>::infinity();
    V3 normal = V3::Zero();
    for (const auto& t : *tris) {
      const V3 &a = t[0], &b = t[1], &c = t[2];
      const V3 q = closest_point_on_triangle(p, a, b, c);
      const double d = (p - q).squaredNorm();
      if (d < best) {
        best = d;
        normal = (b - a).cross(c - a).normalized();
      }
    }
    return normal;
  };
}

}  // namespace sb::modeling::scraping
