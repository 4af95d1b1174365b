// High-quality surface out (seed 000, "high-quality (NURBS) surface output"): a B-spline surface
// fitted to a region of a mesh (a scraped or swept patch) within a stated tolerance, exported as
// STEP and IGES through OpenCASCADE's data-exchange library, and read back to check it.
//
// The region is the set of mesh vertices within radius_m of centre (or the whole mesh) whose
// normals lie within max_normal_angle_rad of the region's mean normal: a patch that is a height
// field over its least-squares plane. Its heights are sampled on a regular (u, v) grid over the
// largest rectangle of that plane the patch covers (triangles rasterised onto the grid, the
// topmost along the mean normal where several overlap), and OpenCASCADE's approximation
// (GeomAPI_PointsToBSplineSurface, degree 3..8, C2) fits the samples. The fit is then measured
// against the region's vertices inside the rectangle (distance to the surface by projection);
// the grid is refined until the largest distance is within tolerance, or the fit fails with the
// best distance reached.
//
// OpenCASCADE's types stay in the .cpp: a FittedSurface is an opaque handle.
//
// Threading: pure functions of their arguments; OpenCASCADE's data-exchange writers keep global
// state, so export and read-back belong to one thread at a time.
#pragma once

#include <Eigen/Core>
#include <filesystem>
#include <memory>
#include <optional>

#include "modeling/mesh/mesh.h"

namespace sb::modeling::cad {

struct SurfaceFitOptions {
  std::optional<Eigen::Vector3d> centre_m;  // region centre; none: the whole mesh
  double radius_m = 0.0;                    // region radius (with a centre), > 0
  double tolerance_m = 1e-4;                // largest distance from a region vertex, > 0
  double max_normal_angle_rad = 1.2;        // region: normals within this of the mean normal
  int initial_grid = 16;                    // samples per side of the first fit
  int max_grid = 160;                       // samples per side at most
};

struct SurfaceFitReport {
  int grid_u = 0;  // samples of the fit that was kept
  int grid_v = 0;
  int poles_u = 0;
  int poles_v = 0;
  int degree_u = 0;
  int degree_v = 0;
  std::size_t region_vertices = 0;   // selected
  std::size_t checked_vertices = 0;  // inside the fitted rectangle, measured
  double max_deviation_m = 0.0;      // over the checked vertices
  double rms_deviation_m = 0.0;
  double width_m = 0.0;   // the rectangle's sides
  double height_m = 0.0;
  int fits = 0;  // refinements tried
};

class FittedSurface {
 public:
  FittedSurface();
  ~FittedSurface();
  FittedSurface(FittedSurface&&) noexcept;
  FittedSurface& operator=(FittedSurface&&) noexcept;

  const SurfaceFitReport& report() const;
  // Point of the surface at normalised parameters (u, v) in [0, 1]^2.
  Eigen::Vector3d evaluate(double u, double v) const;
  // Distance from p to the surface.
  double distance(const Eigen::Vector3d& p) const;

  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Throws std::invalid_argument for bad options or a region that is empty, too small or not a
// height field; std::runtime_error when the tolerance is not reached on the finest grid (the
// message says the best distance) or OpenCASCADE fails.
FittedSurface fit_bspline_surface(const TriMesh& mesh, const SurfaceFitOptions& options);

enum class CadFormat { kStep, kIges };
// From the file name: .step/.stp or .iges/.igs (std::invalid_argument otherwise).
CadFormat cad_format_for(const std::filesystem::path& path);

// Writes the surface as one face (the B-spline over its parameter bounds), atomically, in
// millimetres (the unit CAD systems and OpenCASCADE default to; the file says so).
// Throws std::runtime_error when the file cannot be written.
void export_surface(const FittedSurface& surface, const std::filesystem::path& path);

// Reads a STEP or IGES file back with OpenCASCADE and returns the largest distance from the
// given points to its faces (std::runtime_error when the file holds no face).
double read_back_max_distance(const std::filesystem::path& path,
                              const std::vector<Eigen::Vector3d>& points);

// The region vertices the report's deviation was measured on (inside the rectangle).
std::vector<Eigen::Vector3d> checked_points(const TriMesh& mesh, const SurfaceFitOptions& options,
                                            const FittedSurface& surface);

}  // namespace sb::modeling::cad
