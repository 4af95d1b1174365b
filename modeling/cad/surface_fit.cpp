#include "modeling/cad/surface_fit.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <mutex>
#include <stdexcept>
#include <string>
#include <vector>

#include <BRepBuilderAPI_MakeFace.hxx>
#include <BRep_Tool.hxx>
#include <Eigen/Eigenvalues>
#include <GeomAPI_PointsToBSplineSurface.hxx>
#include <GeomAPI_ProjectPointOnSurf.hxx>
#include <Geom_BSplineSurface.hxx>
#include <IFSelect_ReturnStatus.hxx>
#include <IGESControl_Controller.hxx>
#include <IGESControl_Reader.hxx>
#include <IGESControl_Writer.hxx>
#include <Message.hxx>
#include <Message_Messenger.hxx>
#include <Message_PrinterOStream.hxx>
#include <STEPControl_Reader.hxx>
#include <STEPControl_Writer.hxx>
#include <Standard_Failure.hxx>
#include <TColStd_Array2OfReal.hxx>
#include <TopExp_Explorer.hxx>
#include <TopoDS.hxx>
#include <TopoDS_Face.hxx>
#include <TopoDS_Shape.hxx>
#include <gp_Ax3.hxx>
#include <gp_Trsf.hxx>
#include <unistd.h>

#include "modeling/shown.h"

namespace sb::modeling::cad {
namespace fs = std::filesystem;
using V3 = Eigen::Vector3d;

namespace {

V3 pos(const TriMesh& m, TriMesh::VertexHandle v) {
  const auto p = m.point(v);
  return {p[0], p[1], p[2]};
}

// OpenCASCADE prints transfer statistics to stdout; a library must not.
void quiet_opencascade() {
  static std::once_flag once;
  std::call_once(once, [] {
    Message::DefaultMessenger()->RemovePrinters(STANDARD_TYPE(Message_PrinterOStream));
  });
}

struct Frame {
  V3 origin = V3::Zero();
  V3 u = V3::UnitX();
  V3 v = V3::UnitY();
  V3 n = V3::UnitZ();
  V3 local(const V3& p) const {
    const V3 d = p - origin;
    return {d.dot(u), d.dot(v), d.dot(n)};
  }
};

struct Region {
  std::vector<char> selected;  // per vertex
  std::vector<std::array<V3, 3>> triangles;  // local (u, v, h) of the region's faces
  std::vector<V3> points;                    // local (u, v, h) of the region's vertices
  Frame frame;
};

Region select_region(const TriMesh& mesh, const SurfaceFitOptions& o) {
  Region r;
  const std::size_t nv = mesh.n_vertices();
  std::vector<V3> normal(nv, V3::Zero());
  std::vector<double> area(nv, 0.0);
  for (auto f : mesh.faces()) {
    V3 p[3];
    TriMesh::VertexHandle h[3];
    int k = 0;
    for (auto v : mesh.fv_range(f)) {
      if (k < 3) {
        h[k] = v;
        p[k++] = pos(mesh, v);
      }
    }
    const V3 c = (p[1] - p[0]).cross(p[2] - p[0]);
    for (int i = 0; i < 3; ++i) {
      normal[static_cast<std::size_t>(h[i].idx())] += c;  // area-weighted (|c| = 2 area)
      area[static_cast<std::size_t>(h[i].idx())] += c.norm() / 6.0;
    }
  }
  std::vector<char> near(nv, 0);
  V3 mean = V3::Zero();
  std::size_t candidates = 0;
  for (auto v : mesh.vertices()) {
    const auto i = static_cast<std::size_t>(v.idx());
    if (o.centre_m && (pos(mesh, v) - *o.centre_m).norm() > o.radius_m) continue;
    near[i] = 1;
    ++candidates;
    mean += normal[i];
  }
  if (candidates < 16) {
    throw std::invalid_argument("surface fit: the region holds " + std::to_string(candidates) +
                                " vertices, expected at least 16 (a larger --radius?)");
  }
  double total_area = 0.0;
  for (std::size_t i = 0; i < nv; ++i) total_area += near[i] ? area[i] : 0.0;
  if (mean.norm() < 0.3 * 2.0 * total_area) {
    throw std::invalid_argument(
        "surface fit: the region's normals cancel out (a closed or folded surface), expected a "
        "patch that is a height field: choose one with a centre and radius");
  }
  mean.normalize();
  r.selected.assign(nv, 0);
  const double cos_max = std::cos(o.max_normal_angle_rad);
  std::vector<V3> chosen;
  for (std::size_t i = 0; i < nv; ++i) {
    if (!near[i] || normal[i].norm() == 0.0) continue;
    if (normal[i].normalized().dot(mean) >= cos_max) {
      r.selected[i] = 1;
      chosen.push_back(pos(mesh, TriMesh::VertexHandle(static_cast<int>(i))));
    }
  }
  if (chosen.size() < 16) {
    throw std::invalid_argument("surface fit: only " + std::to_string(chosen.size()) +
                                " vertices face the region's way, expected at least 16");
  }
  // Least-squares plane: the smallest principal axis, turned toward the mean normal.
  V3 c = V3::Zero();
  for (const V3& p : chosen) c += p;
  c /= static_cast<double>(chosen.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const V3& p : chosen) cov += (p - c) * (p - c).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
  r.frame.origin = c;
  r.frame.n = eig.eigenvectors().col(0);
  if (r.frame.n.dot(mean) < 0) r.frame.n = -r.frame.n;
  r.frame.u = eig.eigenvectors().col(2);
  r.frame.v = r.frame.n.cross(r.frame.u);
  for (const V3& p : chosen) r.points.push_back(r.frame.local(p));
  for (auto f : mesh.faces()) {
    std::array<V3, 3> t;
    int k = 0;
    bool all = true;
    for (auto v : mesh.fv_range(f)) {
      if (k >= 3) break;
      all = all && r.selected[static_cast<std::size_t>(v.idx())];
      t[static_cast<std::size_t>(k++)] = r.frame.local(pos(mesh, v));
    }
    if (!all) continue;
    // Faces turned away from the plane's normal are not part of the height field.
    const double z = (t[1] - t[0]).cross(t[2] - t[0]).z();
    if (z > 0.0) r.triangles.push_back(t);
  }
  return r;
}

struct Grid {
  double u0 = 0, u1 = 0, v0 = 0, v1 = 0;
  int nu = 0, nv = 0;
  std::vector<double> h;  // nu * nv, NaN where no triangle covers the sample
  double u(int i) const { return u0 + (u1 - u0) * i / (nu - 1); }
  double v(int j) const { return v0 + (v1 - v0) * j / (nv - 1); }
  double& at(int i, int j) { return h[static_cast<std::size_t>(i + nu * j)]; }
};

void rasterise(const Region& r, Grid& g) {
  g.h.assign(static_cast<std::size_t>(g.nu * g.nv), std::numeric_limits<double>::quiet_NaN());
  const double du = (g.u1 - g.u0) / (g.nu - 1);
  const double dv = (g.v1 - g.v0) / (g.nv - 1);
  for (const auto& t : r.triangles) {
    const double umin = std::min({t[0].x(), t[1].x(), t[2].x()});
    const double umax = std::max({t[0].x(), t[1].x(), t[2].x()});
    const double vmin = std::min({t[0].y(), t[1].y(), t[2].y()});
    const double vmax = std::max({t[0].y(), t[1].y(), t[2].y()});
    const int i0 = std::max(0, static_cast<int>(std::floor((umin - g.u0) / du)));
    const int i1 = std::min(g.nu - 1, static_cast<int>(std::ceil((umax - g.u0) / du)));
    const int j0 = std::max(0, static_cast<int>(std::floor((vmin - g.v0) / dv)));
    const int j1 = std::min(g.nv - 1, static_cast<int>(std::ceil((vmax - g.v0) / dv)));
    const double det = (t[1].x() - t[0].x()) * (t[2].y() - t[0].y()) -
                       (t[2].x() - t[0].x()) * (t[1].y() - t[0].y());
    if (std::abs(det) < 1e-30) continue;
    for (int j = j0; j <= j1; ++j) {
      for (int i = i0; i <= i1; ++i) {
        const double x = g.u(i) - t[0].x();
        const double y = g.v(j) - t[0].y();
        const double b1 = (x * (t[2].y() - t[0].y()) - y * (t[2].x() - t[0].x())) / det;
        const double b2 = (y * (t[1].x() - t[0].x()) - x * (t[1].y() - t[0].y())) / det;
        const double b0 = 1.0 - b1 - b2;
        constexpr double kEps = -1e-9;
        if (b0 < kEps || b1 < kEps || b2 < kEps) continue;
        const double h = b0 * t[0].z() + b1 * t[1].z() + b2 * t[2].z();
        double& cell = g.at(i, j);
        if (std::isnan(cell) || h > cell) cell = h;
      }
    }
  }
}

// The largest rectangle (shrinking the region's bounds side by side) whose border samples are all
// covered, then checks the inside. Returns false when the region has holes.
bool cover(const Region& r, Grid& g) {
  g.u0 = g.v0 = std::numeric_limits<double>::max();
  g.u1 = g.v1 = std::numeric_limits<double>::lowest();
  for (const V3& p : r.points) {
    g.u0 = std::min(g.u0, p.x());
    g.u1 = std::max(g.u1, p.x());
    g.v0 = std::min(g.v0, p.y());
    g.v1 = std::max(g.v1, p.y());
  }
  for (int it = 0; it < 200; ++it) {
    if (!(g.u1 - g.u0 > 0.0) || !(g.v1 - g.v0 > 0.0)) return false;
    rasterise(r, g);
    bool side[4] = {false, false, false, false};  // u0, u1, v0, v1 rows have holes
    for (int j = 0; j < g.nv; ++j) {
      side[0] = side[0] || std::isnan(g.at(0, j));
      side[1] = side[1] || std::isnan(g.at(g.nu - 1, j));
    }
    for (int i = 0; i < g.nu; ++i) {
      side[2] = side[2] || std::isnan(g.at(i, 0));
      side[3] = side[3] || std::isnan(g.at(i, g.nv - 1));
    }
    if (!side[0] && !side[1] && !side[2] && !side[3]) {
      return std::none_of(g.h.begin(), g.h.end(), [](double h) { return std::isnan(h); });
    }
    const double su = 0.01 * (g.u1 - g.u0);
    const double sv = 0.01 * (g.v1 - g.v0);
    if (side[0]) g.u0 += su;
    if (side[1]) g.u1 -= su;
    if (side[2]) g.v0 += sv;
    if (side[3]) g.v1 -= sv;
  }
  return false;
}

}  // namespace

struct FittedSurface::Impl {
  Handle(Geom_BSplineSurface) surface;
  Frame frame;
  double u0 = 0, u1 = 0, v0 = 0, v1 = 0;  // parameter range of the surface
  SurfaceFitReport report;
};

FittedSurface::FittedSurface() : impl_(std::make_unique<Impl>()) {}
FittedSurface::~FittedSurface() = default;
FittedSurface::FittedSurface(FittedSurface&&) noexcept = default;
FittedSurface& FittedSurface::operator=(FittedSurface&&) noexcept = default;
const SurfaceFitReport& FittedSurface::report() const { return impl_->report; }

Eigen::Vector3d FittedSurface::evaluate(double u, double v) const {
  const gp_Pnt p = impl_->surface->Value(impl_->u0 + u * (impl_->u1 - impl_->u0),
                                         impl_->v0 + v * (impl_->v1 - impl_->v0));
  return {p.X(), p.Y(), p.Z()};
}

double FittedSurface::distance(const Eigen::Vector3d& p) const {
  GeomAPI_ProjectPointOnSurf proj(gp_Pnt(p.x(), p.y(), p.z()), impl_->surface, impl_->u0,
                                  impl_->u1, impl_->v0, impl_->v1);
  if (proj.NbPoints() == 0) {
    return std::numeric_limits<double>::infinity();
  }
  return proj.LowerDistance();
}

FittedSurface fit_bspline_surface(const TriMesh& mesh, const SurfaceFitOptions& o) {
  // At least 0.1 um: the approximation works to no finer (see below), so a tighter tolerance
  // could only fail after every fit had been tried.
  if (!(o.tolerance_m >= 1e-7) || !std::isfinite(o.tolerance_m)) {
    throw std::invalid_argument("surface fit: tolerance = " + modeling::shown(o.tolerance_m) +
                                " m, expected a finite value of at least 1e-7 m");
  }
  if (o.centre_m && !(o.radius_m > 0.0)) {
    throw std::invalid_argument("surface fit: radius = " + modeling::shown(o.radius_m) +
                                " m with a centre, expected > 0");
  }
  if (o.initial_grid < 4 || o.max_grid < o.initial_grid || o.max_grid > 1000) {
    throw std::invalid_argument("surface fit: grid sizes expected 4 <= initial <= max <= 1000");
  }
  quiet_opencascade();
  const Region region = select_region(mesh, o);
  if (region.triangles.size() < 8) {
    throw std::invalid_argument("surface fit: the region has " +
                                std::to_string(region.triangles.size()) +
                                " faces facing its plane, expected at least 8");
  }
  FittedSurface best;
  double best_dev = std::numeric_limits<double>::infinity();
  int fits = 0;
  for (int n = o.initial_grid;; n = std::min(o.max_grid, static_cast<int>(std::lround(n * 1.6)))) {
    Grid g;
    g.nu = g.nv = n;
    if (!cover(region, g)) {
      throw std::invalid_argument(
          "surface fit: the region has holes or is too thin to cover a rectangle of its plane");
    }
    TColStd_Array2OfReal z(1, g.nu, 1, g.nv);
    for (int j = 0; j < g.nv; ++j) {
      for (int i = 0; i < g.nu; ++i) {
        z.SetValue(i + 1, j + 1, g.at(i, j));
      }
    }
    FittedSurface fit;
    try {
      const double du = (g.u1 - g.u0) / (g.nu - 1);
      const double dv = (g.v1 - g.v0) / (g.nv - 1);
      GeomAPI_PointsToBSplineSurface approx;
      // A quarter of the tolerance, but no finer than 0.1 um (below any machining, and where
      // OpenCASCADE's approximation starts to take seconds).
      approx.Init(z, g.u0, du, g.v0, dv, 3, 8, GeomAbs_C2, std::max(0.25 * o.tolerance_m, 1e-7));
      if (!approx.IsDone()) {
        throw std::runtime_error("surface fit: OpenCASCADE's approximation did not converge");
      }
      fit.impl_->surface = approx.Surface();
      // The fit is in the plane's frame: move it into the mesh's.
      const Frame& f = region.frame;
      gp_Trsf to_world;
      to_world.SetTransformation(
          gp_Ax3(gp_Pnt(f.origin.x(), f.origin.y(), f.origin.z()), gp_Dir(f.n.x(), f.n.y(), f.n.z()),
                 gp_Dir(f.u.x(), f.u.y(), f.u.z())),
          gp_Ax3(gp::Origin(), gp::DZ(), gp::DX()));
      fit.impl_->surface->Transform(to_world);
    } catch (const Standard_Failure& e) {
      throw std::runtime_error(std::string("surface fit: OpenCASCADE: ") + e.GetMessageString());
    }
    fit.impl_->surface->Bounds(fit.impl_->u0, fit.impl_->u1, fit.impl_->v0, fit.impl_->v1);
    fit.impl_->frame = region.frame;
    SurfaceFitReport& rep = fit.impl_->report;
    rep.grid_u = g.nu;
    rep.grid_v = g.nv;
    rep.poles_u = fit.impl_->surface->NbUPoles();
    rep.poles_v = fit.impl_->surface->NbVPoles();
    rep.degree_u = fit.impl_->surface->UDegree();
    rep.degree_v = fit.impl_->surface->VDegree();
    rep.region_vertices = region.points.size();
    rep.width_m = g.u1 - g.u0;
    rep.height_m = g.v1 - g.v0;
    double sum2 = 0.0;
    // One projector for all the points: building one samples the surface, which costs far more
    // than a projection.
    GeomAPI_ProjectPointOnSurf proj;
    proj.Init(fit.impl_->surface, fit.impl_->u0, fit.impl_->u1, fit.impl_->v0, fit.impl_->v1);
    for (const V3& l : region.points) {
      if (l.x() < g.u0 || l.x() > g.u1 || l.y() < g.v0 || l.y() > g.v1) continue;
      const V3 p = region.frame.origin + l.x() * region.frame.u + l.y() * region.frame.v +
                   l.z() * region.frame.n;
      proj.Perform(gp_Pnt(p.x(), p.y(), p.z()));
      const double d = proj.NbPoints() > 0 ? proj.LowerDistance()
                                           : std::numeric_limits<double>::infinity();
      rep.max_deviation_m = std::max(rep.max_deviation_m, d);
      sum2 += d * d;
      ++rep.checked_vertices;
    }
    rep.rms_deviation_m =
        rep.checked_vertices > 0 ? std::sqrt(sum2 / static_cast<double>(rep.checked_vertices)) : 0.0;
    rep.fits = ++fits;
    if (rep.max_deviation_m < best_dev) {
      best_dev = rep.max_deviation_m;
      best = std::move(fit);
    }
    if (best_dev <= o.tolerance_m) {
      return best;
    }
    if (n >= o.max_grid) {
      // (Each fit approximates its samples to a quarter of the tolerance: on a region with
      // creases a tighter one can overshoot them more, so a looser tolerance may be met where a
      // tighter one's closest fit is farther.)
      throw std::runtime_error("surface fit: the closest of the " + std::to_string(fits) +
                               " fits tried (grids " + std::to_string(o.initial_grid) + " to " +
                               std::to_string(n) + ") is " + modeling::shown(best_dev) +
                               " m from the mesh, not within the tolerance of " +
                               modeling::shown(o.tolerance_m) +
                               " m (a finer --max-grid, a looser tolerance, or a smoother or "
                               "smaller region)");
    }
  }
}

CadFormat cad_format_for(const fs::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (ext == ".step" || ext == ".stp") return CadFormat::kStep;
  if (ext == ".iges" || ext == ".igs") return CadFormat::kIges;
  throw std::invalid_argument(path.string() + ": extension '" + ext +
                              "', expected .step, .stp, .iges or .igs");
}

void export_surface(const FittedSurface& s, const fs::path& path) {
  quiet_opencascade();
  const CadFormat format = cad_format_for(path);
  const fs::path dir = path.has_parent_path() ? path.parent_path() : fs::path(".");
  const fs::path tmp =
      dir / ("." + path.stem().string() + ".tmp-" + std::to_string(::getpid()) +
             path.extension().string());
  try {
    // Files are written in millimetres, OpenCASCADE's own unit and what CAD users expect: the
    // surface is scaled from metres on the way out (and back in read_back_max_distance).
    Handle(Geom_BSplineSurface) mm = Handle(Geom_BSplineSurface)::DownCast(s.impl_->surface->Copy());
    gp_Trsf to_mm;
    to_mm.SetScale(gp::Origin(), 1000.0);
    mm->Transform(to_mm);
    double u0 = 0, u1 = 0, v0 = 0, v1 = 0;
    mm->Bounds(u0, u1, v0, v1);
    const TopoDS_Face face = BRepBuilderAPI_MakeFace(mm, u0, u1, v0, v1, 1e-4);
    bool ok = false;
    if (format == CadFormat::kStep) {
      STEPControl_Writer w;
      ok = w.Transfer(face, STEPControl_AsIs) == IFSelect_RetDone &&
           w.Write(tmp.c_str()) == IFSelect_RetDone;
    } else {
      IGESControl_Controller::Init();
      IGESControl_Writer w("MM", 0);
      ok = w.AddShape(face);
      w.ComputeModel();
      ok = ok && w.Write(tmp.c_str());
    }
    if (!ok) {
      throw std::runtime_error(path.string() + ": OpenCASCADE could not write the file");
    }
  } catch (const Standard_Failure& e) {
    std::error_code ec;
    fs::remove(tmp, ec);
    throw std::runtime_error(path.string() + ": OpenCASCADE: " + e.GetMessageString());
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw std::runtime_error(path.string() + ": cannot rename the temporary file into place");
  }
}

double read_back_max_distance(const fs::path& path, const std::vector<Eigen::Vector3d>& points) {
  quiet_opencascade();
  TopoDS_Shape shape;
  if (cad_format_for(path) == CadFormat::kStep) {
    STEPControl_Reader r;
    if (r.ReadFile(path.c_str()) != IFSelect_RetDone) {
      throw std::runtime_error(path.string() + ": OpenCASCADE cannot read the STEP file");
    }
    r.TransferRoots();
    shape = r.OneShape();
  } else {
    IGESControl_Controller::Init();
    IGESControl_Reader r;
    if (r.ReadFile(path.c_str()) != IFSelect_RetDone) {
      throw std::runtime_error(path.string() + ": OpenCASCADE cannot read the IGES file");
    }
    r.TransferRoots();
    shape = r.OneShape();
  }
  std::vector<Handle(Geom_Surface)> faces;
  for (TopExp_Explorer e(shape, TopAbs_FACE); e.More(); e.Next()) {
    faces.push_back(BRep_Tool::Surface(TopoDS::Face(e.Current())));
  }
  if (faces.empty()) {
    throw std::runtime_error(path.string() + ": no face in the file");
  }
  std::vector<GeomAPI_ProjectPointOnSurf> projectors(faces.size());
  for (std::size_t i = 0; i < faces.size(); ++i) {
    double u0 = 0, u1 = 0, v0 = 0, v1 = 0;
    faces[i]->Bounds(u0, u1, v0, v1);
    projectors[i].Init(faces[i], u0, u1, v0, v1);
  }
  double worst = 0.0;
  for (const V3& p : points) {
    double best = std::numeric_limits<double>::infinity();
    const V3 q = 1000.0 * p;  // the file is in millimetres
    for (auto& proj : projectors) {
      proj.Perform(gp_Pnt(q.x(), q.y(), q.z()));
      if (proj.NbPoints() > 0) best = std::min(best, 1e-3 * proj.LowerDistance());
    }
    worst = std::max(worst, best);
  }
  return worst;
}

std::vector<Eigen::Vector3d> checked_points(const TriMesh& mesh, const SurfaceFitOptions& o,
                                            const FittedSurface& s) {
  const Region region = select_region(mesh, o);
  std::vector<Eigen::Vector3d> out;
  // The fitted rectangle in the plane's frame: the surface's own parameter bounds there.
  const Frame& f = s.impl_->frame;
  const V3 a = f.local(s.evaluate(0.0, 0.0));
  const V3 b = f.local(s.evaluate(1.0, 1.0));
  const double u0 = std::min(a.x(), b.x()) - 1e-12;
  const double u1 = std::max(a.x(), b.x()) + 1e-12;
  const double v0 = std::min(a.y(), b.y()) - 1e-12;
  const double v1 = std::max(a.y(), b.y()) + 1e-12;
  for (const V3& l : region.points) {
    if (l.x() < u0 || l.x() > u1 || l.y() < v0 || l.y() > v1) continue;
    out.push_back(f.origin + l.x() * f.u + l.y() * f.v + l.z() * f.n);
  }
  return out;
}

}  // namespace sb::modeling::cad
