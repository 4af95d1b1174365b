#include "modeling/scraping/height_patch.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "modeling/shown.h"

namespace sb::modeling::scraping {

namespace {

using V3 = Eigen::Vector3d;
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

void require(bool ok, const std::string& field, double value, const std::string& expected) {
  if (!ok) {
    throw std::invalid_argument("height patch " + field + " = " + modeling::shown(value) +
                                ": expected " + expected);
  }
}

HeightPatch empty_patch(const Eigen::Isometry3d& T_world_patch, const PatchExtent& e) {
  validate(e);
  HeightPatch p;
  p.T_world_patch = T_world_patch;
  p.T_patch_world = T_world_patch.inverse();
  p.extent = e;
  p.nx = static_cast<int>(std::ceil((e.x_max_m - e.x_min_m) / e.cell_m));
  p.nz = static_cast<int>(std::ceil((e.z_max_m - e.z_min_m) / e.cell_m));
  const auto n = static_cast<std::size_t>(p.nx) * static_cast<std::size_t>(p.nz);
  p.top_m.assign(n, kNaN);
  p.bottom_m.assign(n, kNaN);
  return p;
}

// Samples the face (a, b, c), in patch coordinates, at the cell centres its x/z projection
// covers; records the heights in the band as top (normal up) or bottom (normal down).
void rasterise(HeightPatch& p, const V3& a, const V3& b, const V3& c) {
  const V3 n = (b - a).cross(c - a);
  const double len = n.norm();
  if (!(len > 0.0) || std::abs(n.y()) < 1e-6 * len) {
    return;
  }
  const bool up = n.y() > 0.0;
  const PatchExtent& e = p.extent;
  const double lo_x = std::min({a.x(), b.x(), c.x()});
  const double hi_x = std::max({a.x(), b.x(), c.x()});
  const double lo_z = std::min({a.z(), b.z(), c.z()});
  const double hi_z = std::max({a.z(), b.z(), c.z()});
  const int i0 = std::max(0, static_cast<int>(std::ceil((lo_x - e.x_min_m) / e.cell_m - 0.5)));
  const int i1 =
      std::min(p.nx - 1, static_cast<int>(std::floor((hi_x - e.x_min_m) / e.cell_m - 0.5)));
  const int k0 = std::max(0, static_cast<int>(std::ceil((lo_z - e.z_min_m) / e.cell_m - 0.5)));
  const int k1 =
      std::min(p.nz - 1, static_cast<int>(std::floor((hi_z - e.z_min_m) / e.cell_m - 0.5)));
  if (i0 > i1 || k0 > k1) {
    return;
  }
  // Barycentric coordinates in the x/z projection; area2 = twice the signed projected area.
  const double area2 = (b.x() - a.x()) * (c.z() - a.z()) - (c.x() - a.x()) * (b.z() - a.z());
  if (area2 == 0.0) {
    return;
  }
  const double tol = 1e-9;  // include centres on shared edges (both faces agree there)
  ++p.faces_rasterised;
  for (int k = k0; k <= k1; ++k) {
    const double z = e.z_min_m + (k + 0.5) * e.cell_m;
    for (int i = i0; i <= i1; ++i) {
      const double x = e.x_min_m + (i + 0.5) * e.cell_m;
      const double wb = ((x - a.x()) * (c.z() - a.z()) - (c.x() - a.x()) * (z - a.z())) / area2;
      const double wc = ((b.x() - a.x()) * (z - a.z()) - (x - a.x()) * (b.z() - a.z())) / area2;
      const double wa = 1.0 - wb - wc;
      if (wa < -tol || wb < -tol || wc < -tol) {
        continue;
      }
      const double y = wa * a.y() + wb * b.y() + wc * c.y();
      if (y < e.y_min_m || y > e.y_max_m) {
        continue;
      }
      const auto idx = static_cast<std::size_t>(i) + static_cast<std::size_t>(p.nx) *
                                                         static_cast<std::size_t>(k);
      const auto yf = static_cast<float>(y);
      if (up) {
        float& t = p.top_m[idx];
        t = std::isnan(t) ? yf : std::max(t, yf);
      } else {
        float& bt = p.bottom_m[idx];
        bt = std::isnan(bt) ? yf : std::min(bt, yf);
      }
    }
  }
}

void rasterise_face(HeightPatch& p, const TriMesh& mesh, TriMesh::FaceHandle f) {
  V3 q[3];
  int k = 0;
  for (auto v : mesh.fv_range(f)) {
    if (k < 3) {
      q[k] = p.T_patch_world * to_eigen(mesh.point(v));
    }
    ++k;
  }
  if (k == 3) {
    rasterise(p, q[0], q[1], q[2]);
  }
}

}  // namespace

void validate(const PatchExtent& e) {
  require(e.cell_m > 0.0 && std::isfinite(e.cell_m), "cell_m", e.cell_m, "a finite size > 0");
  require(e.x_max_m > e.x_min_m, "x_max_m", e.x_max_m, "> x_min_m");
  require(e.z_max_m > e.z_min_m, "z_max_m", e.z_max_m, "> z_min_m");
  require(e.y_max_m > e.y_min_m, "y_max_m", e.y_max_m, "> y_min_m");
  require((e.x_max_m - e.x_min_m) / e.cell_m <= 4096.0, "cell_m", e.cell_m,
          "at most 4096 cells along x");
  require((e.z_max_m - e.z_min_m) / e.cell_m <= 4096.0, "cell_m", e.cell_m,
          "at most 4096 cells along z");
}

ColumnSample HeightPatch::sample(double x_m, double z_m) const noexcept {
  ColumnSample s;
  if (nx <= 0 || nz <= 0 || !(x_m >= extent.x_min_m && x_m <= extent.x_max_m &&
                              z_m >= extent.z_min_m && z_m <= extent.z_max_m)) {
    return s;
  }
  s.inside = true;
  const double fx = (x_m - extent.x_min_m) / extent.cell_m - 0.5;
  const double fz = (z_m - extent.z_min_m) / extent.cell_m - 0.5;
  const int i0 = std::clamp(static_cast<int>(std::floor(fx)), 0, nx - 1);
  const int k0 = std::clamp(static_cast<int>(std::floor(fz)), 0, nz - 1);
  const int i1 = std::min(i0 + 1, nx - 1);
  const int k1 = std::min(k0 + 1, nz - 1);
  const double tx = std::clamp(fx - i0, 0.0, 1.0);
  const double tz = std::clamp(fz - k0, 0.0, 1.0);
  const auto at = [&](const std::vector<float>& v, int i, int k) {
    return static_cast<double>(
        v[static_cast<std::size_t>(i) + static_cast<std::size_t>(nx) * static_cast<std::size_t>(k)]);
  };
  const int in = std::clamp(static_cast<int>(std::lround(fx)), 0, nx - 1);
  const int kn = std::clamp(static_cast<int>(std::lround(fz)), 0, nz - 1);
  const auto interp = [&](const std::vector<float>& v, double& out) {
    const double a = at(v, i0, k0), b = at(v, i1, k0), c = at(v, i0, k1), d = at(v, i1, k1);
    if (!std::isnan(a) && !std::isnan(b) && !std::isnan(c) && !std::isnan(d)) {
      out = (1.0 - tz) * ((1.0 - tx) * a + tx * b) + tz * ((1.0 - tx) * c + tx * d);
      return true;
    }
    const double nearest = at(v, in, kn);
    if (std::isnan(nearest)) {
      return false;
    }
    out = nearest;
    return true;
  };
  double top = 0.0;
  if (!interp(top_m, top)) {
    return s;
  }
  s.material = true;
  s.top_m = top;
  double bottom = 0.0;
  if (interp(bottom_m, bottom) && bottom < top) {
    s.bottom_m = bottom;
  }
  return s;
}

HeightPatch build_height_patch(const flow::MeshEditor& editor,
                               const Eigen::Isometry3d& T_world_patch, const PatchExtent& extent,
                               double margin_m) {
  HeightPatch p = empty_patch(T_world_patch, extent);
  const TriMesh& mesh = editor.mesh();
  const V3 lo(extent.x_min_m, extent.y_min_m, extent.z_min_m);
  const V3 hi(extent.x_max_m, extent.y_max_m, extent.z_max_m);
  const V3 centre = T_world_patch * (0.5 * (lo + hi));
  const double radius = 0.5 * (hi - lo).norm() + std::max(0.0, margin_m);
  thread_local std::vector<std::uint32_t> mark;
  thread_local std::uint32_t epoch = 0;
  if (mark.size() < mesh.n_faces()) {
    mark.resize(mesh.n_faces() + mesh.n_faces() / 4 + 16, 0);
  }
  if (++epoch == 0) {
    std::fill(mark.begin(), mark.end(), 0);
    epoch = 1;
  }
  for (const auto v : editor.vertices_in_ball(centre, radius)) {
    for (auto f : mesh.vf_range(v)) {
      auto& m = mark[static_cast<std::size_t>(f.idx())];
      if (m == epoch || mesh.status(f).deleted()) {
        continue;
      }
      m = epoch;
      rasterise_face(p, mesh, f);
    }
  }
  return p;
}

HeightPatch build_height_patch_brute_force(const TriMesh& mesh,
                                           const Eigen::Isometry3d& T_world_patch,
                                           const PatchExtent& extent) {
  HeightPatch p = empty_patch(T_world_patch, extent);
  for (auto f : mesh.faces()) {
    rasterise_face(p, mesh, f);
  }
  return p;
}

}  // namespace sb::modeling::scraping
