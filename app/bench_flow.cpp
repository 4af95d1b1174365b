// Figures of surface-flow editing: the time of one flow step (velocity, explicit update, region
// update, local remeshing, change recording, snapshot publication, collision detection over the
// moving region: collision.h) of a local grab-and-drag on
// flat grids of about 100k and 1M vertices (316^2 and 1000^2 quads over the unit square) with
// an active region of about 5k vertices; the baseline is the same step processing the whole mesh
// (FlowParams::whole_mesh: every vertex evaluated, every edge considered for remeshing, every
// vertex probed for collisions by the same cell-wise query), measured in the same run on a copy
// of the same mesh. The collision detection's own share is a figure of its own
// (flow.collision_*.ms): every step it computes the normal of every vertex in the cells around
// the probed ones and tests each pair of neighbouring cells by their normal cones; on this
// smooth bump no pair of cells can face, so no distance is measured (a pair that could collide
// is measured as before: collision.h). Both the step and the query reuse their scratch from
// step to step, and their per-vertex scratch is paged (only the pages of the region's vertices
// are ever allocated), so the local figures measure work, not allocation; the first step of
// each drag also records the undo state of every vertex it touches, and is counted.
// Every step does the whole of its work: remeshing keeps from step to step only what it can
// prove unchanged (flow.cpp: the flip pass's quiet set, valid while the connectivity is the
// one it saw or changed itself; it then visits only the vertices where a flip can happen, in
// the whole pass's order), and the result is the same mesh, bit for bit, as without it: the
// log line (--log-level info) gives a hash of each drag's mesh to check a change against.
// On this drag splits start about two thirds of the way (the bump's edges stretch); from
// there most steps split a few edges and flip a few.
//
// Times are the simulation thread's CPU time (CLOCK_THREAD_CPUTIME_ID) per step, for both the
// figure and its baseline: on a shared machine wall time mostly measures the other processes.
#include <spdlog/spdlog.h>


#include <chrono>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <string>

#include "app/bench.h"
#include "modeling/flow/collision.h"
#include "modeling/flow/grab.h"
#include "modeling/mesh/primitives.h"

namespace sb::app {
namespace {

namespace flow = modeling::flow;

struct DragTiming {
  double ms_per_step = 0.0;
  std::size_t active = 0;  // mean active-region size
  double collision_ms_per_step = 0.0;  // part of ms_per_step
  std::size_t collisions = 0;  // pairs found over the drag (a smooth bump has none)
  std::uint64_t mesh_hash = 0;  // of the mesh after the drag (positions and faces' vertices)
};

// FNV-1a over the bits of every position and every face's vertex indices: equal before and
// after a change of the step's code when that change is meant to leave the result alone.
std::uint64_t mesh_hash(const modeling::TriMesh& mesh) {
  std::uint64_t h = 1469598103934665603ull;
  const auto mix = [&h](const void* data, std::size_t n) {
    const auto* b = static_cast<const unsigned char*>(data);
    for (std::size_t i = 0; i < n; ++i) {
      h = (h ^ b[i]) * 1099511628211ull;
    }
  };
  for (auto v : mesh.vertices()) {
    mix(mesh.point(v).data(), 3 * sizeof(double));
  }
  for (auto f : mesh.faces()) {
    for (auto v : mesh.fv_range(f)) {
      const int i = v.idx();
      mix(&i, sizeof(i));
    }
  }
  return h;
}

// Grabs the middle of the grid and drags it up and sideways for `steps` steps.
DragTiming time_drag(modeling::TriMesh& mesh, double spacing, double radius, int steps,
                     bool whole_mesh) {
  flow::MeshEditor editor(mesh);
  flow::FlowParams params;
  params.remesh.max_edge_m = 2.0 * spacing;
  params.remesh.min_edge_m = 0.5 * spacing;
  params.rest_speed_m_per_s = 1e-9;
  params.whole_mesh = whole_mesh;
  flow::GrabParams grab;
  grab.radius_m = radius;
  flow::GrabTool tool(grab, params);
  const Eigen::Vector3d centre(0.5, 0.0, 0.5);
  tool.begin(editor, centre);
  const flow::CollisionParams collision = flow::resolve({}, params.remesh);
  flow::GrabSnapshot published;
  double total_ms = 0.0;
  double collision_ms = 0.0;
  std::size_t collisions = 0;
  std::size_t active = 0;
  std::vector<flow::VertexHandle> all;  // the baseline's probe: every vertex
  std::vector<flow::CollisionPair> pairs;
  for (int k = 1; k <= steps; ++k) {
    const double s = static_cast<double>(k) / steps;
    const Eigen::Vector3d cursor =
        centre + Eigen::Vector3d(0.3 * radius * s, 0.3 * radius * std::min(1.0, 4.0 * s), 0.0);
    const double t0 = thread_cpu_ms();
    const auto report = tool.step(editor, cursor);
    published = tool.snapshot();  // what the app hands to the haptic loop
    const double t1 = thread_cpu_ms();
    if (whole_mesh) {
      all.clear();
      for (auto v : editor.mesh().vertices()) {
        all.push_back(v);
      }
    }
    flow::find_collisions(editor, whole_mesh ? all : editor.active_vertices(), collision, pairs);
    const double t2 = thread_cpu_ms();
    collisions += pairs.size();
    collision_ms += t2 - t1;
    total_ms += t2 - t0;
    active += report.evaluated;
  }
  tool.end(editor);
  DragTiming t;
  t.ms_per_step = total_ms / steps;
  t.active = active / static_cast<std::size_t>(steps);
  t.collision_ms_per_step = collision_ms / steps;
  t.collisions = collisions;
  t.mesh_hash = mesh_hash(editor.mesh());
  if (published.version == 0) {
    spdlog::warn("bench flow: no snapshot was published");
  }
  return t;
}

}  // namespace

std::vector<Figure> bench_flow(const BenchOptions& options) {
  std::vector<Figure> out;
  struct Size {
    const char* name;
    int n;
    int baseline_steps;
  };
  const int local_steps = std::max(50, static_cast<int>(100.0 * options.duration_s));
  for (const Size size : {Size{"100k", 316, 5}, Size{"1m", 1000, 2}}) {
    const double spacing = 1.0 / size.n;
    // An active region of about 5k vertices: pi r^2 / spacing^2 = 5000.
    const double radius = spacing * std::sqrt(5000.0 / std::numbers::pi);
    const auto t_build0 = std::chrono::steady_clock::now();
    const modeling::TriMesh grid = modeling::make_grid(0, 1, 0, 1, size.n, size.n);
    const auto t_build1 = std::chrono::steady_clock::now();
    modeling::TriMesh local = grid;
    const DragTiming fast = time_drag(local, spacing, radius, local_steps, false);
    modeling::TriMesh whole = grid;
    const DragTiming slow = time_drag(whole, spacing, radius, size.baseline_steps, true);
    spdlog::info("bench flow {}: {} vertices (built in {:.0f} ms), {} active on average, "
                 "{:.3f} ms/step local vs {:.1f} ms/step whole-mesh; collision detection "
                 "{:.3f} vs {:.1f} ms/step, {} pairs; mesh after the drag {:016x}",
                 size.name, grid.n_vertices(),
                 std::chrono::duration<double, std::milli>(t_build1 - t_build0).count(),
                 fast.active, fast.ms_per_step, slow.ms_per_step, fast.collision_ms_per_step,
                 slow.collision_ms_per_step, fast.collisions + slow.collisions, fast.mesh_hash);
    out.push_back(lower_is_better(std::string("flow.step_") + size.name + ".ms", fast.ms_per_step,
                                  "ms", slow.ms_per_step,
                                  std::string(size.name) == "1m" ? std::optional<double>(2.0)
                                                                 : std::nullopt));
    out.push_back(lower_is_better(std::string("flow.collision_") + size.name + ".ms",
                                  fast.collision_ms_per_step, "ms", slow.collision_ms_per_step));
    out.push_back(lower_is_better(std::string("flow.step_") + size.name + ".active_vertices",
                                  static_cast<double>(fast.active), "vertices", std::nullopt));
  }
  return out;
}

}  // namespace sb::app
