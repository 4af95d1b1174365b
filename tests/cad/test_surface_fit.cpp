// The B-spline surface fit of a mesh region and its STEP/IGES export: within the stated tolerance
// of the mesh, read back by OpenCASCADE within the same tolerance, and clear errors otherwise.
#include "modeling/cad/surface_fit.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>

#include "modeling/mesh/primitives.h"

namespace sb::modeling::cad {
namespace {
namespace fs = std::filesystem;

fs::path fresh_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("sb_cad_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

// A car-body-like section: a slab top 0.4 m x 0.3 m, crowned across and swept along.
TriMesh body_section(int n) {
  TriMesh m = make_grid(-0.2, 0.2, -0.15, 0.15, n, n, 0.0);
  for (auto v : m.vertices()) {
    auto p = m.point(v);
    p[1] = 0.05 * std::cos(3.0 * p[2]) + 0.02 * std::sin(4.0 * p[0]) + 0.01 * p[0] * p[2] * 10.0;
    m.point(v) = p;
  }
  return m;
}

TEST(SurfaceFit, ACurvedPatchIsFittedWithinToleranceAndReadsBackFromStepAndIges) {
  const TriMesh mesh = body_section(60);
  SurfaceFitOptions o;
  o.tolerance_m = 1e-4;
  const FittedSurface s = fit_bspline_surface(mesh, o);
  const SurfaceFitReport& r = s.report();
  EXPECT_LE(r.max_deviation_m, o.tolerance_m);
  EXPECT_GT(r.checked_vertices, 0.9 * static_cast<double>(mesh.n_vertices()));
  EXPECT_GE(r.degree_u, 3);
  EXPECT_NEAR(r.width_m, 0.4, 0.02);  // the patch's plane is the slab's (u along x)
  EXPECT_NEAR(r.height_m, 0.3, 0.02);
  // The surface passes through the middle of the slab where the mesh does.
  const Eigen::Vector3d mid = s.evaluate(0.5, 0.5);
  EXPECT_NEAR(mid.y(), 0.05 * std::cos(3.0 * mid.z()) + 0.02 * std::sin(4.0 * mid.x()) +
                           0.1 * mid.x() * mid.z(),
              2e-4);

  const fs::path dir = fresh_dir("fit");
  const auto points = checked_points(mesh, o, s);
  ASSERT_EQ(points.size(), r.checked_vertices);
  for (const char* name : {"patch.step", "patch.igs"}) {
    export_surface(s, dir / name);
    ASSERT_TRUE(fs::exists(dir / name));
    const double back = read_back_max_distance(dir / name, points);
    EXPECT_LE(back, o.tolerance_m * 1.01) << name;
  }
  fs::remove_all(dir);
}

TEST(SurfaceFit, APatchOfAClosedMeshIsChosenByCentreAndRadius) {
  const TriMesh sphere = make_icosphere(0.1, 5);
  SurfaceFitOptions o;
  EXPECT_THROW(fit_bspline_surface(sphere, o), std::invalid_argument);  // normals cancel out
  o.centre_m = Eigen::Vector3d(0.0, 0.1, 0.0);
  o.radius_m = 0.06;
  o.tolerance_m = 2e-4;
  const FittedSurface s = fit_bspline_surface(sphere, o);
  EXPECT_LE(s.report().max_deviation_m, o.tolerance_m);
  // On the sphere's cap the surface is about 0.1 m from the centre.
  EXPECT_NEAR(s.evaluate(0.5, 0.5).norm(), 0.1, 1e-3);
}

TEST(SurfaceFit, BadRequestsAreRefusedWithTheReason) {
  const TriMesh mesh = body_section(20);
  SurfaceFitOptions o;
  o.tolerance_m = 0.0;
  EXPECT_THROW(fit_bspline_surface(mesh, o), std::invalid_argument);
  o = {};
  o.centre_m = Eigen::Vector3d(5, 5, 5);
  o.radius_m = 0.01;
  try {
    fit_bspline_surface(mesh, o);
    FAIL() << "expected an empty region";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("vertices"), std::string::npos) << e.what();
  }
  // Below 0.1 um, finer than the approximation works to: refused before any fit (it used to try
  // every grid first, and print the tolerance as 0.000000 m).
  o = {};
  o.tolerance_m = 1e-9;
  try {
    fit_bspline_surface(body_section(60), o);
    FAIL() << "expected a tolerance below 1e-7 m to be refused";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(
                  "tolerance = 1e-09 m, expected a finite value of at least 1e-7 m"),
              std::string::npos)
        << e.what();
  }
  // A tolerance the finest grid cannot reach says how close it got.
  o = {};
  o.tolerance_m = 1e-7;
  o.max_grid = 20;
  try {
    fit_bspline_surface(body_section(60), o);
    FAIL() << "expected the tolerance to be out of reach";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("not within the tolerance of 1e-07 m"), std::string::npos)
        << e.what();
  }
  EXPECT_THROW(cad_format_for("x.dxf"), std::invalid_argument);
}

}  // namespace
}  // namespace sb::modeling::cad
