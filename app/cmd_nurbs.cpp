// `sculptbench nurbs MESH --out FILE.step|.iges`: fits a B-spline surface to a region of a mesh
// (a scraped or swept patch) within a tolerance and exports it for CAD (modeling/cad/).
#include <iostream>
#include <memory>
#include <sstream>

#include <nlohmann/json.hpp>

#include "app/cli_checks.h"
#include "app/command.h"
#include "modeling/cad/surface_fit.h"
#include "modeling/mesh/mesh_io.h"

namespace sb::app {
namespace {

Eigen::Vector3d parse_xyz(const std::string& option, const std::string& text) {
  std::stringstream ss(text);
  std::string item;
  Eigen::Vector3d v;
  int n = 0;
  while (std::getline(ss, item, ',')) {
    try {
      std::size_t used = 0;
      const double x = std::stod(item, &used);
      if (used != item.size() || !std::isfinite(x) || n >= 3) {
        throw std::invalid_argument(item);
      }
      v[n++] = x;
    } catch (const std::exception&) {
      n = -1;
      break;
    }
  }
  if (n != 3) {
    throw UsageError("nurbs " + option + " '" + text + "': expected X,Y,Z");
  }
  return v;
}

}  // namespace

void add_nurbs_command(CLI::App& app, CommandContext ctx) {
  auto* sub = app.add_subcommand(
      "nurbs", "Fit a B-spline surface to a mesh region within a tolerance; write STEP or IGES");
  struct Options {
    std::string mesh, out, at;
    double radius_m = 0.0;
    double tolerance_m = 1e-4;
    int max_grid = 160;
  };
  auto o = std::make_shared<Options>();
  sub->add_option("MESH", o->mesh, "Mesh file (.obj .ply .stl .off .om)")->required();
  sub->add_option("--out", o->out, "Output: FILE.step, .stp, .iges or .igs (in millimetres)")
      ->required();
  sub->add_option("--at", o->at, "Centre of the region (X,Y,Z, the mesh's units: metres)");
  sub->add_option("--radius", o->radius_m, "Radius of the region around --at (m)");
  sub->add_option("--tolerance", o->tolerance_m,
                  "Largest distance from a region vertex to the surface (m)")
      ->capture_default_str();
  sub->add_option("--max-grid", o->max_grid, "Finest sample grid per side")->capture_default_str();
  on_chosen(sub, ctx, [ctx, o]() {
    modeling::cad::cad_format_for(o->out);  // a bad extension fails before any work
    require_output_path("--out", o->out);
    modeling::cad::SurfaceFitOptions fit;
    if (!o->at.empty()) {
      fit.centre_m = parse_xyz("--at", o->at);
      if (!(o->radius_m > 0.0)) {
        throw UsageError("nurbs --radius: expected a value > 0 with --at");
      }
      fit.radius_m = o->radius_m;
    } else if (o->radius_m != 0.0) {
      throw UsageError("nurbs --radius: needs --at");
    }
    fit.tolerance_m = o->tolerance_m;
    fit.max_grid = o->max_grid;
    fit.initial_grid = std::min(16, std::max(4, o->max_grid));
    const modeling::TriMesh mesh = modeling::read_mesh(o->mesh);
    // (Its errors name the mesh: "surface fit: ..." alone left a script's reader guessing.)
    const modeling::cad::FittedSurface surface = [&] {
      try {
        return modeling::cad::fit_bspline_surface(mesh, fit);
      } catch (const std::invalid_argument& e) {
        throw UsageError(o->mesh + ": " + e.what());
      } catch (const std::runtime_error& e) {
        throw std::runtime_error(o->mesh + ": " + e.what());
      }
    }();
    modeling::cad::export_surface(surface, o->out);
    // Read the file back and measure it again: what a CAD system will see.
    const double back_m = modeling::cad::read_back_max_distance(
        o->out, modeling::cad::checked_points(mesh, fit, surface));
    const auto& r = surface.report();
    if (ctx.global->json) {
      std::cout << nlohmann::json{{"mesh", o->mesh},
                                  {"out", o->out},
                                  {"tolerance_m", fit.tolerance_m},
                                  {"max_deviation_m", r.max_deviation_m},
                                  {"rms_deviation_m", r.rms_deviation_m},
                                  {"file_max_deviation_m", back_m},
                                  {"region_vertices", r.region_vertices},
                                  {"checked_vertices", r.checked_vertices},
                                  {"poles", {r.poles_u, r.poles_v}},
                                  {"degree", {r.degree_u, r.degree_v}},
                                  {"grid", {r.grid_u, r.grid_v}},
                                  {"size_m", {r.width_m, r.height_m}}}
                       .dump(2)
                << "\n";
    } else {
      std::cout << o->mesh << " -> " << o->out << ": " << r.poles_u << "x" << r.poles_v
                << " poles, degree " << r.degree_u << "x" << r.degree_v << ", "
                << r.checked_vertices << " vertices within " << r.max_deviation_m * 1e3
                << " mm (file: " << back_m * 1e3 << " mm; tolerance " << fit.tolerance_m * 1e3
                << " mm)\n";
    }
    return 0;
  });
}

}  // namespace sb::app
