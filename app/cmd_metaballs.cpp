// `sculptbench metaballs FILE.json --out MESH [--resolution N] [--time T]`: polygonises a metaball
// session (app/metaball_session.h) at a time of its animation and writes the mesh.
#include <chrono>
#include <cstdio>
#include <iostream>
#include <memory>
#include <optional>

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "app/cli_checks.h"
#include "app/command.h"
#include "app/metaball_session.h"
#include "modeling/mesh/mesh_info.h"
#include "modeling/mesh/mesh_io.h"
#include "modeling/metaballs/polygonise.h"

namespace sb::app {

void add_metaballs_command(CLI::App& app, CommandContext ctx) {
  auto* sub = app.add_subcommand(
      "metaballs", "Polygonise a metaball session file (primitives, skeleton, key frames)");
  struct Options {
    std::string file;
    std::string out;
    std::optional<int> resolution;
    double time_s = 0.0;
    int threads = 2;
    bool brute_force = false;
    bool model_units = false;
    std::string save_session;
  };
  auto o = std::make_shared<Options>();
  sub->add_option("FILE", o->file, "Session file (format sculptbench-metaballs)")->required();
  sub->add_option("--out", o->out, "Mesh to write (.obj .ply .stl .off .om), atomically")
      ->required();
  sub->add_option("--resolution", o->resolution,
                  "Grid cells along the longest side (default: the session's)")
      ->check(finite_range(2, 1024));
  sub->add_option("--time", o->time_s, "Animation time in seconds (key frames interpolated)")
      ->capture_default_str();
  sub->add_option("--threads", o->threads, "Polygoniser threads")
      ->check(finite_range(1, 64))
      ->capture_default_str();
  sub->add_flag("--brute-force", o->brute_force,
                "Evaluate every grid point against every primitive (the reference)");
  sub->add_flag("--model-units", o->model_units,
                "Write the mesh in model units instead of metres (unit_m)");
  sub->add_option("--save-session", o->save_session,
                  "Also write the session back (normalised JSON, atomically)");
  on_chosen(sub, ctx, [ctx, o]() {
    modeling::format_from_path(o->out);  // reject a bad output name before working
    require_output_path("--out", o->out);
    if (!o->save_session.empty()) {
      require_output_path("--save-session", o->save_session);
    }
    if (!std::isfinite(o->time_s)) {
      throw UsageError("--time: expected a finite number of seconds");
    }
    const MetaballSession session = load_metaball_session(o->file);
    const auto model = session.model_at(o->time_s);
    modeling::metaballs::PolygoniseOptions po;
    po.resolution = o->resolution.value_or(session.resolution);
    po.threads = o->threads;
    modeling::metaballs::PolygoniseStats stats;
    const auto t0 = std::chrono::steady_clock::now();
    modeling::metaballs::IsoSurface surface;
    try {
      surface = o->brute_force ? modeling::metaballs::polygonise_brute_force(model, po, &stats)
                               : modeling::metaballs::polygonise(model, po, &stats);
    } catch (const std::invalid_argument& e) {
      // The model as posed at that time (a key frame's root far out, say): name the file.
      char at[48];
      std::snprintf(at, sizeof at, "%g", o->time_s);
      throw UsageError(o->file + ": the model at t = " + at + " s: " + e.what());
    }
    const double ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    if (surface.triangles.empty()) {
      // Not an error (a model may be all below its iso level at some time), but never silent.
      spdlog::warn(
          "metaballs: {} at {} s: the surface is empty (the field reaches iso_level {} "
          "at no grid point of {} x {} x {} cells of {:g}); writing an empty mesh",
          o->file, o->time_s, model.iso_level, stats.grid.cells.x(), stats.grid.cells.y(),
          stats.grid.cells.z(), stats.grid.cell_size);
    }
    auto mesh = modeling::metaballs::to_trimesh(surface);
    const double scale = o->model_units ? 1.0 : session.unit_m;
    for (const auto v : mesh.vertices()) {
      mesh.set_point(v, mesh.point(v) * scale);
    }
    modeling::write_mesh(mesh, o->out, {.vertex_normals = true});  // the field's gradient
    if (!o->save_session.empty()) {
      save_metaball_session(session, o->save_session);
    }
    const auto info = modeling::compute_mesh_info(mesh);
    if (ctx.global->json) {
      nlohmann::json j{{"file", o->file},
                       {"out", o->out},
                       {"time_s", o->time_s},
                       {"resolution", po.resolution},
                       {"cells", {stats.grid.cells.x(), stats.grid.cells.y(), stats.grid.cells.z()}},
                       {"cell_size", stats.grid.cell_size},
                       {"vertices", info.vertices},
                       {"faces", info.faces},
                       {"components", info.components},
                       {"genus", info.genus ? nlohmann::json(*info.genus) : nlohmann::json()},
                       {"closed", info.closed},
                       {"manifold", info.manifold},
                       {"polygonise_ms", ms},
                       {"brute_force", o->brute_force},
                       {"field_tolerance", stats.field_tolerance},
                       {"max_displacement_bound_cells", stats.max_displacement_bound_cells},
                       {"blocks_evaluated", stats.blocks_evaluated},
                       {"blocks_sign_only", stats.blocks_sign_only},
                       {"blocks_total", stats.blocks_total}};
      std::cout << j.dump(2) << "\n";
    } else {
      std::cout << o->file << " @ " << o->time_s << " s -> " << o->out << " (" << info.vertices
                << " vertices, " << info.faces << " faces, " << info.components
                << " components, " << (info.closed && info.manifold ? "closed manifold" : "open")
                << ", " << ms << " ms)\n";
    }
    return 0;
  });
}

}  // namespace sb::app
