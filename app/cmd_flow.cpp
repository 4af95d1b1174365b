// `sculptbench flow IN OUT --op grab|emboss|engrave|drill|blend|smooth|sharpen|merge|cut|stitch|
// paste ...`: applies one surface-flow operation (modeling/flow/) to a mesh file from
// parameters, so that every tool is reachable end to end without a haptic device. cut removes
// the part of the mesh inside (--keep outside) or outside (--keep inside) a primitive; stitch
// joins the two boundary loops nearest --at and --to by a band with a smoothed seam; paste
// pastes the open patch --source onto the mesh (cut_paste.h). Bad parameters exit with code 2.
#include <chrono>
#include <cmath>
#include <iostream>
#include <limits>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "app/cli_checks.h"
#include "app/command.h"
#include "modeling/flow/cut_paste.h"
#include "modeling/flow/grab.h"
#include "modeling/flow/implicit.h"
#include "modeling/flow/merge.h"
#include "modeling/flow/normal_diffusion.h"
#include "modeling/flow/sampled_volume.h"
#include "modeling/flow/strokes.h"
#include "modeling/mesh/mesh_info.h"
#include "modeling/mesh/mesh_io.h"
#include "modeling/shown.h"

namespace sb::app {
namespace {

// How often a long flow reports its progress on stderr (not with --json).
constexpr auto kProgressInterval = std::chrono::seconds(5);

namespace flow = modeling::flow;

std::vector<double> parse_numbers(const std::string& option, const std::string& text) {
  std::vector<double> out;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    try {
      std::size_t used = 0;
      const double v = std::stod(item, &used);
      if (used != item.size() || !std::isfinite(v)) {
        throw std::invalid_argument(item);
      }
      out.push_back(v);
    } catch (const std::exception&) {
      throw UsageError("flow " + option + " '" + text + "': expected comma-separated numbers");
    }
  }
  return out;
}

Eigen::Vector3d parse_point(const std::string& option, const std::string& text) {
  const auto v = parse_numbers(option, text);
  if (v.size() != 3) {
    throw UsageError("flow " + option + " '" + text + "': expected X,Y,Z");
  }
  return {v[0], v[1], v[2]};
}

// "x,y,z;x,y,z;..."
std::vector<Eigen::Vector3d> parse_polyline(const std::string& option, const std::string& text) {
  std::vector<Eigen::Vector3d> out;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ';')) {
    out.push_back(parse_point(option, item));
  }
  if (out.empty()) {
    throw UsageError("flow " + option + " '" + text + "': expected X,Y,Z;X,Y,Z;...");
  }
  return out;
}

void require_set(const std::string& op, const std::string& option, const std::string& value) {
  if (value.empty()) {
    throw UsageError("flow --op " + op + ": " + option + " is required");
  }
}

struct Options {
  std::string in, out, op;
  double edge_min = 0.0, edge_max = 0.0;  // 0: from the mesh's mean edge length
  std::string boundary = "fixed";
  int max_steps = 5000;
  // grab and smooth
  std::string at, to;
  double radius = 0.0;
  double stiffness = 100.0;
  double mobility = 0.1;
  double time = 0.0;  // smooth: flow time (s)
  // strokes
  std::string stroke, pressure;
  double blob_radius = 0.0;
  double speed = 0.0;  // 0: 5 mean edges per second
  double smoothing = 0.0;
  // primitives
  std::string primitive, centre, axis = "0,1,0", half_extent;
  double minor_radius = 0.0, half_length = 0.0;
  // drill/blend --merge: lazy merging of meeting fronts; merge: merge colliding parts now
  bool merge = false;
  int max_merges = 4;
  bool sharpen = false;
  std::string volume;  // drill/blend: a sampled volume file instead of a primitive
  // cut, stitch, paste
  std::string keep = "outside";
  std::string source;
  std::string detail = "preserve";
  int rings = 0;   // 0: the operation's default
  int steps = -1;  // < 0: the operation's default
};

// The boundary loop of `loops` with a vertex nearest p.
std::size_t nearest_loop(const modeling::TriMesh& mesh,
                         const std::vector<std::vector<flow::VertexHandle>>& loops,
                         const Eigen::Vector3d& p) {
  std::size_t best = 0;
  double best_d = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < loops.size(); ++i) {
    for (const auto v : loops[i]) {
      const double d = (modeling::to_eigen(mesh.point(v)) - p).squaredNorm();
      if (d < best_d) {
        best_d = d;
        best = i;
      }
    }
  }
  return best;
}

}  // namespace

void add_flow_command(CLI::App& app, CommandContext ctx) {
  auto* sub = app.add_subcommand(
      "flow",
      "Apply a surface-flow edit (grab, emboss, engrave, drill, blend, smooth, cut, stitch, "
      "paste, ...) to a mesh");
  auto o = std::make_shared<Options>();
  sub->add_option("IN", o->in, "Input mesh file")->required();
  sub->add_option("OUT", o->out, "Output mesh file (written atomically)")->required();
  sub->add_option("--op", o->op, "Operation")
      ->required()
      ->check(CLI::IsMember({"grab", "emboss", "engrave", "drill", "blend", "smooth", "sharpen",
                             "merge", "cut", "stitch", "paste"}));
  sub->add_option("--edge-min", o->edge_min, "Remeshing: collapse below (m; default 0.5 mean)")
      ->check(finite_non_negative());
  sub->add_option("--edge-max", o->edge_max, "Remeshing: split above (m; default 1.5 mean)")
      ->check(finite_non_negative());
  sub->add_option("--boundary", o->boundary, "Boundary vertices: fixed or sliding")
      ->check(CLI::IsMember({"fixed", "sliding"}))
      ->capture_default_str();
  sub->add_option("--max-steps", o->max_steps, "Most flow steps")
      ->check(finite_range(1, 1000000))
      ->capture_default_str();
  sub->add_option("--at", o->at,
                  "grab: point to pick; smooth: centre of the region; stitch: near the first "
                  "loop (X,Y,Z)");
  sub->add_option("--to", o->to,
                  "grab: cursor target (X,Y,Z), push, pull and drag alike; stitch: near the "
                  "second loop");
  sub->add_option("--radius", o->radius,
                  "grab: support radius; smooth: region radius; drill/blend: primitive radius")
      ->check(finite_non_negative());
  sub->add_option("--stiffness", o->stiffness, "grab: spring constant (N/m)")
      ->capture_default_str()
      ->check(finite_positive());
  sub->add_option("--mobility", o->mobility, "grab: surface speed per newton (m/s/N)")
      ->capture_default_str()
      ->check(finite_range(1e-9, 1e3));
  sub->add_option("--time", o->time,
                  "smooth: mean-curvature flow time (s); stitch/paste: seam smoothing time (s, "
                  "default from the band width)")
      ->check(finite_non_negative());
  sub->add_option("--stroke", o->stroke, "emboss/engrave: polyline X,Y,Z;X,Y,Z;...");
  sub->add_option("--pressure", o->pressure, "emboss/engrave: pressure per point (N), P1,P2,...");
  sub->add_option("--blob-radius", o->blob_radius, "emboss/engrave: blob radius (m)")
      ->check(finite_non_negative());
  sub->add_option("--speed", o->speed, "emboss/engrave/drill/blend: front speed (m/s)")
      ->check(finite_non_negative());
  sub->add_option("--smoothing", o->smoothing, "emboss/engrave/drill/blend: curvature term (m^2/s)")
      ->check(finite_non_negative());
  sub->add_option("--primitive", o->primitive, "drill/blend/cut: sphere, cylinder, torus or box");
  sub->add_option("--centre", o->centre, "drill/blend/cut: primitive centre (X,Y,Z)");
  sub->add_option("--axis", o->axis, "drill/blend/cut: cylinder/torus axis, the box's y axis (X,Y,Z)")
      ->capture_default_str();
  sub->add_option("--minor-radius", o->minor_radius, "drill/blend: torus tube radius (m)")
      ->check(finite_non_negative());
  sub->add_option("--half-length", o->half_length, "drill/blend: cylinder half length (m)")
      ->check(finite_non_negative());
  sub->add_option("--half-extent", o->half_extent, "drill/blend: box half extents (X,Y,Z)");
  sub->add_flag("--merge", o->merge,
                "drill/blend: detect collisions and merge the fronts that meet (a hole, a handle)");
  sub->add_option("--max-merges", o->max_merges, "drill/blend --merge, merge: most merges")
      ->check(finite_range(1, 64))
      ->capture_default_str();
  sub->add_option("--volume", o->volume,
                  "drill/blend: a sampled volume (sculptbench-volume JSON) instead of --primitive");
  sub->add_flag("--sharpen", o->sharpen,
                "drill/blend: recover sharp edges by normal diffusion over the affected region");
  sub->add_option("--keep", o->keep, "cut: the part kept, outside or inside the primitive")
      ->check(CLI::IsMember({"outside", "inside"}))
      ->capture_default_str();
  sub->add_option("--source", o->source, "paste: the patch to paste (a mesh file, one open disc)");
  sub->add_option("--detail", o->detail,
                  "paste: preserve (base plus heights re-added along the target's normals) or "
                  "off (the patch stays where it is)")
      ->check(CLI::IsMember({"preserve", "off"}))
      ->capture_default_str();
  sub->add_option("--rings", o->rings,
                  "stitch/paste: width of the smoothed seam band, in edges (default 3, paste 2)")
      ->check(finite_range(1, 64));
  sub->add_option("--steps", o->steps,
                  "stitch/paste: implicit smoothing steps of the seam, 0 for none (default 4)")
      ->check(finite_range(0, 1000));

  on_chosen(sub, ctx, [ctx, o]() {
    modeling::format_from_path(o->out);  // reject a bad output name before any work
    require_output_path("OUT", o->out);
    modeling::TriMesh mesh = modeling::read_mesh(o->in);
    const double mean_edge = modeling::mean_edge_length(mesh);
    if (!(mean_edge > 0.0)) {
      throw UsageError("flow " + o->in + ": the mesh has no edges");
    }
    flow::FlowParams fp;
    fp.remesh.min_edge_m = o->edge_min > 0.0 ? o->edge_min : 0.5 * mean_edge;
    fp.remesh.max_edge_m = o->edge_max > 0.0 ? o->edge_max : 1.5 * mean_edge;
    fp.boundary = o->boundary == "sliding" ? flow::BoundaryMode::kSliding
                                           : flow::BoundaryMode::kFixed;
    fp.rest_speed_m_per_s = 1e-6 * mean_edge;
    try {
      flow::validate(fp);
    } catch (const std::invalid_argument& e) {
      throw UsageError(std::string("flow --edge-min/--edge-max: ") + e.what());
    }
    const double speed = o->speed > 0.0 ? o->speed : 5.0 * mean_edge;
    flow::ShapeFlowParams sf;
    sf.speed_m_per_s = speed;
    sf.smoothing_m2_per_s = o->smoothing;

    // Lengths far beyond the model's own size are typos (a blob or primitive that swallows the
    // model, and a flow that runs for hours growing it): bad input.
    Eigen::AlignedBox3d bounds;
    for (const auto v : mesh.vertices()) {
      const auto& p = mesh.point(v);
      bounds.extend(Eigen::Vector3d(p[0], p[1], p[2]));
    }
    const double model_size = bounds.diagonal().norm();
    const auto check_length = [model_size](const std::string& option, double value, double times) {
      if (value > times * model_size) {
        throw UsageError("flow " + option + " " + modeling::shown(value) + ": expected at most " +
                         modeling::shown(times * model_size) + " m (" + modeling::shown(times) +
                         " times the mesh's size)");
      }
    };
    check_length("--blob-radius", o->blob_radius, 1.0);
    check_length("--radius", o->radius, 10.0);
    check_length("--minor-radius", o->minor_radius, 10.0);
    check_length("--half-length", o->half_length, 10.0);
    const auto primitive = [&o, &check_length]() {
      const std::string& op = o->op;
      require_set(op, "--primitive", o->primitive);
      require_set(op, "--centre", o->centre);
      flow::ImplicitPrimitive prim;
      prim.kind = flow::parse_primitive_kind(o->primitive);
      prim.centre_m = parse_point("--centre", o->centre);
      prim.axis = parse_point("--axis", o->axis);
      prim.radius_m = o->radius;
      prim.minor_radius_m = o->minor_radius;
      prim.half_length_m = o->half_length;
      if (!o->half_extent.empty()) {
        prim.half_extent_m = parse_point("--half-extent", o->half_extent);
        if (!(prim.half_extent_m.minCoeff() > 0.0)) {
          throw UsageError("flow --half-extent " + o->half_extent +
                           ": expected three positive half extents");
        }
        check_length("--half-extent", prim.half_extent_m.maxCoeff(), 10.0);
      }
      if (prim.kind == flow::ImplicitPrimitive::Kind::kBox) {
        require_set(op, "--half-extent", o->half_extent);
        prim.radius_m = prim.half_extent_m.norm();
        if (!(prim.axis.norm() > 0.0)) {
          throw UsageError("flow --axis " + o->axis + ": expected a non-zero direction");
        }
        prim.box_frame = flow::box_frame_along(prim.axis);  // its y axis along --axis
      }
      flow::validate(prim);
      return prim;
    };
    const auto seam_smoothing = [&o](flow::StitchParams p) {
      if (o->rings > 0) p.smooth_rings = o->rings;
      if (o->steps >= 0) p.smooth_steps = o->steps;
      p.smooth_time_s = o->time;
      return p;
    };

    flow::MeshEditor editor(mesh);
    // Progress on stderr while a flow runs long (a blend onto a primitive much larger than the
    // mesh grows it for minutes): after the first few seconds, a line every few seconds.
    const std::size_t vertices0 = mesh.n_vertices();
    const std::size_t splits0 = editor.splits();
    const std::size_t collapses0 = editor.collapses();
    const auto started = std::chrono::steady_clock::now();
    auto next_report = started + kProgressInterval;
    const auto progress = [&](const flow::FlowRunReport& so_far, const flow::FlowStepReport& step) {
      const auto now = std::chrono::steady_clock::now();
      if (now < next_report) {
        return;
      }
      next_report = now + kProgressInterval;
      // Each split adds a vertex, each collapse removes one.
      const std::size_t vertices =
          vertices0 + (editor.splits() - splits0) - (editor.collapses() - collapses0);
      std::cerr << "flow " << o->op << ": " << so_far.steps << " of at most " << o->max_steps
                << " steps, " << vertices
                << " vertices (" << step.active_after << " moving), "
                << static_cast<long>(std::chrono::duration<double>(now - started).count())
                << " s\n";
    };
    if (!ctx.global->json) {
      fp.on_step = progress;
    }
    flow::FlowRunReport run;
    std::optional<flow::CutReport> cut;
    std::optional<flow::StitchReport> stitched;
    std::optional<flow::PasteReport> pasted;
    std::optional<flow::NormalDiffusionReport> sharpened;
    std::optional<flow::MergingRunReport> merged;
    const std::string& op = o->op;
    if (op == "grab") {
      require_set(op, "--at", o->at);
      require_set(op, "--to", o->to);
      flow::GrabParams g;
      g.radius_m = o->radius > 0.0 ? o->radius : 10.0 * mean_edge;
      g.stiffness_n_per_m = o->stiffness;
      g.mobility_m_per_s_per_n = o->mobility;
      flow::GrabTool tool(g, fp);
      const Eigen::Vector3d to = parse_point("--to", o->to);
      tool.begin(editor, parse_point("--at", o->at));
      for (; run.steps < o->max_steps; ++run.steps) {
        const auto step = tool.step(editor, to);
        run.time_s += step.dt_s;
        run.max_active = std::max(run.max_active, step.evaluated);
        if (fp.on_step) {
          fp.on_step(run, step);
        }
        if ((tool.snapshot().p_surface_m - to).norm() < 1e-3 * mean_edge) {
          run.at_rest = true;
          break;
        }
      }
      tool.end(editor);
    } else if (op == "emboss" || op == "engrave") {
      require_set(op, "--stroke", o->stroke);
      flow::StrokeParams sp;
      sp.radius_m = o->blob_radius > 0.0 ? o->blob_radius : 3.0 * mean_edge;
      const auto points = parse_polyline("--stroke", o->stroke);
      const auto pressure =
          o->pressure.empty() ? std::vector<double>{} : parse_numbers("--pressure", o->pressure);
      std::vector<flow::Blob> blobs;
      try {
        blobs = flow::sample_stroke(points, pressure, sp);
      } catch (const std::invalid_argument& e) {
        throw UsageError(std::string("flow --stroke/--blob-radius: ") + e.what());
      }
      const flow::BlobField field(std::move(blobs), sp.iso);
      editor.begin_change(op);
      run = flow::apply_stroke(editor, field,
                               op == "emboss" ? flow::StrokeMode::kEmboss
                                              : flow::StrokeMode::kEngrave,
                               sf, fp, o->max_steps);
      editor.commit_change();
    } else if ((op == "drill" || op == "blend") && !o->volume.empty()) {
      flow::SampledVolume volume;
      try {
        volume = flow::load_volume(o->volume);
      } catch (const std::invalid_argument& e) {
        throw UsageError(e.what());
      }
      editor.begin_change(op);
      run = flow::apply_volume(editor, volume,
                               op == "blend" ? flow::PrimitiveOp::kBlend : flow::PrimitiveOp::kDrill,
                               sf, fp, o->max_steps);
      if (o->sharpen) {
        sharpened = flow::diffuse_normals(
            editor, editor.vertices_in_ball(volume.centre_m(),
                                            volume.bounding_radius_m() + 3.0 * mean_edge));
      }
      editor.commit_change();
    } else if (op == "drill" || op == "blend") {
      const flow::ImplicitPrimitive prim = primitive();
      editor.begin_change(op);
      const auto prim_op = op == "blend" ? flow::PrimitiveOp::kBlend : flow::PrimitiveOp::kDrill;
      if (o->merge) {
        merged = flow::apply_primitive_merging(editor, prim, prim_op, sf, fp, {}, {},
                                               o->max_steps, o->max_merges);
        run = merged->flow;
      } else {
        run = flow::apply_primitive(editor, prim, prim_op, sf, fp, o->max_steps);
      }
      if (o->sharpen) {
        // The region the primitive touched, and a few edges around it.
        sharpened = flow::diffuse_normals(
            editor, editor.vertices_in_ball(prim.centre_m,
                                            flow::bounding_radius(prim) + 3.0 * mean_edge));
      }
      editor.commit_change();
    } else if (op == "merge") {  // merge on request: the colliding parts of the input mesh
      flow::CollisionParams cp;
      cp.radius_m = o->radius;  // 0: the remeshing maximum edge length
      flow::CollisionTracker tracker(flow::resolve(cp, fp.remesh));
      merged.emplace();
      editor.begin_change(op);
      for (int i = 0; i < o->max_merges; ++i) {
        tracker.add(editor, flow::find_all_collisions(editor, tracker.params()));
        const auto m = flow::merge_collision(editor, tracker.pending(editor), {}, &fp.remesh);
        merged->last_merge = m.status;
        if (m.status != flow::MergeStatus::kMerged) {
          break;
        }
        ++merged->merges;
        tracker.release(editor);
      }
      merged->collisions = tracker.total_pairs();
      tracker.release(editor);
      editor.commit_change();
    } else if (op == "cut") {
      flow::CutParams cp;
      cp.keep = o->keep == "inside" ? flow::CutKeep::kInside : flow::CutKeep::kOutside;
      cut = flow::cut_with_primitive(editor, primitive(), cp);
      if (cut->loops.empty()) {
        throw UsageError("flow --op cut: the primitive removes nothing of " + o->in);
      }
    } else if (op == "stitch") {
      require_set(op, "--at", o->at);
      require_set(op, "--to", o->to);
      const auto loops = flow::boundary_loops(mesh);
      if (loops.size() < 2) {
        throw UsageError("flow --op stitch: " + o->in + " has " + std::to_string(loops.size()) +
                         " boundary loops: expected at least 2");
      }
      const std::size_t a = nearest_loop(mesh, loops, parse_point("--at", o->at));
      const std::size_t b = nearest_loop(mesh, loops, parse_point("--to", o->to));
      if (a == b) {
        throw UsageError("flow --op stitch: --at " + o->at + " and --to " + o->to +
                         " pick the same boundary loop: expected points near two loops");
      }
      stitched = flow::stitch_loops(editor, loops[a], loops[b], seam_smoothing({}));
    } else if (op == "paste") {
      require_set(op, "--source", o->source);
      const modeling::TriMesh source = modeling::read_mesh(o->source);
      flow::PasteParams pp;
      pp.detail_preserving = o->detail == "preserve";
      pp.smooth = seam_smoothing(pp.smooth);
      try {
        pasted = flow::paste_patch(editor, source, pp);
      } catch (const std::invalid_argument& e) {
        throw UsageError("flow --op paste --source " + o->source + ": " + e.what());
      }
    } else if (op == "sharpen") {  // normal diffusion of the vertices within --radius of --at
      require_set(op, "--at", o->at);
      if (!(o->radius > 0.0)) {
        throw UsageError("flow --op sharpen: --radius must be > 0");
      }
      editor.begin_change(op);
      sharpened = flow::diffuse_normals(
          editor, editor.vertices_in_ball(parse_point("--at", o->at), o->radius));
      editor.commit_change();
    } else {  // smooth: mean-curvature flow of the vertices within --radius of --at
      require_set(op, "--at", o->at);
      if (!(o->radius > 0.0) || !(o->time > 0.0)) {
        throw UsageError("flow --op smooth: --radius and --time must be > 0");
      }
      fp.diffusion_coefficient = 1.0;
      fp.grow_region = false;
      editor.begin_change(op);
      for (const auto v : editor.vertices_in_ball(parse_point("--at", o->at), o->radius)) {
        editor.set_active(v, true);
      }
      run = flow::run_flow(editor, flow::mean_curvature_velocity(), fp, o->max_steps, o->time);
      editor.commit_change();
    }

    // A flow that a step limit stopped is written as it is, but never silently: what a user
    // expected (the surface at --to, on the stroke, on the primitive) is not there yet.
    if ((op == "grab" || op == "emboss" || op == "engrave" || op == "drill" || op == "blend") &&
        !run.at_rest && run.steps >= o->max_steps) {
      spdlog::warn(
          "flow --op {}: stopped by --max-steps {} before the surface came to rest; "
          "the result is partway (raise --max-steps)",
          op, o->max_steps);
    }
    editor.collect_garbage();
    mesh.update_normals();
    const auto info = modeling::compute_mesh_info(mesh);
    modeling::write_mesh(mesh, o->out);
    if (ctx.global->json) {
      std::cout << nlohmann::json{{"op", op},
                                  {"in", o->in},
                                  {"out", o->out},
                                  {"steps", run.steps},
                                  {"flow_time_s", run.time_s},
                                  {"at_rest", run.at_rest},
                                  {"max_active", run.max_active},
                                  {"vertices", info.vertices},
                                  {"faces", info.faces},
                                  {"manifold", info.manifold},
                                  {"boundary_loops", info.boundary_loops},
                                  {"components", info.components},
                                  {"genus", info.genus ? nlohmann::json(*info.genus) : nlohmann::json()},
                                  {"merges", merged ? nlohmann::json(merged->merges) : nlohmann::json()},
                                  {"collisions",
                                   merged ? nlohmann::json(merged->collisions) : nlohmann::json()},
                                  {"sharpened_vertices",
                                   sharpened ? nlohmann::json(sharpened->vertices) : nlohmann::json()},
                                  {"sharpen_max_move_m",
                                   sharpened ? nlohmann::json(sharpened->max_move_m) : nlohmann::json()},
                                  {"cut_loops", cut ? nlohmann::json(cut->loops.size()) : nlohmann::json()},
                                  {"cut_max_contour_distance_m",
                                   cut ? nlohmann::json(cut->max_contour_distance_m) : nlohmann::json()},
                                  {"seam_vertices",
                                   stitched ? nlohmann::json(stitched->loop_vertices)
                                            : pasted ? nlohmann::json(pasted->loop_vertices)
                                                     : nlohmann::json()},
                                  {"pasted_vertices",
                                   pasted ? nlohmann::json(pasted->patch_vertices.size())
                                          : nlohmann::json()}}
                       .dump(2)
                << "\n";
    } else {
      std::cout << o->in << " -> " << o->out << ": " << op << ", " << run.steps << " steps"
                << (run.at_rest ? " (at rest)" : "") << ", " << info.vertices << " vertices, "
                << info.faces << " faces\n";
    }
    return 0;
  });
}

}  // namespace sb::app
