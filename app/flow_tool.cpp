#include "app/flow_tool.h"

#include <algorithm>
#include <stdexcept>

#include "modeling/mesh/mesh_info.h"
#include "modeling/mesh/mesh_io.h"
#include "modeling/mesh/primitives.h"

namespace sb::app {

namespace flow = modeling::flow;

FlowTool::FlowTool(const FlowToolSpec& spec) : spec_(spec) {
  if (!(spec_.geometry_rate_hz >= 1.0 && spec_.geometry_rate_hz <= 1000.0) ||
      !(spec_.grab_distance_m > 0.0) || spec_.max_steps_per_update < 1) {
    throw std::invalid_argument(
        "flow tool: geometry_rate_hz within [1, 1000], grab_distance_m > 0 and "
        "max_steps_per_update >= 1 expected");
  }
  flow::validate(spec_.grab);
  if (spec_.mesh_path.empty()) {
    if (!(spec_.sphere_radius_m > 0.0) || spec_.sphere_subdivisions < 0 ||
        spec_.sphere_subdivisions > 7) {
      throw std::invalid_argument("flow tool: sphere radius > 0 and 0..7 subdivisions expected");
    }
    mesh_ = modeling::make_icosphere(spec_.sphere_radius_m, spec_.sphere_subdivisions,
                                     spec_.sphere_centre_m);
  } else {
    mesh_ = modeling::read_mesh(spec_.mesh_path);
  }
  double sum = 0.0;
  std::size_t n = 0;
  for (const auto e : mesh_.edges()) {
    sum += mesh_.calc_edge_length(e);
    ++n;
  }
  const double mean_edge = n > 0 ? sum / static_cast<double>(n) : 0.0;
  flow::FlowParams fp;
  fp.remesh.min_edge_m = 0.5 * mean_edge;
  fp.remesh.max_edge_m = 1.5 * mean_edge;
  fp.rest_speed_m_per_s = 1e-6 * mean_edge;
  editor_ = std::make_unique<flow::MeshEditor>(mesh_);
  tool_ = std::make_unique<flow::GrabTool>(spec_.grab, fp);
  period_ns_ = static_cast<std::int64_t>(1e9 / spec_.geometry_rate_hz);
  publish();
}

void FlowTool::publish() {
  auto s = std::make_shared<FlowSnapshot>();
  s->grab = tool_->snapshot();
  s->hand = spec_.hand;
  snapshot_ = std::move(s);
}

void FlowTool::release() {
  tool_->end(*editor_);
  ++grabs_;
  if (history_ != nullptr) {
    history_->record(make_operation(
        "flow: grab " + std::to_string(grabs_), [this] { editor_->redo(); },
        [this] { editor_->undo(); }));
  }
}

bool FlowTool::step(std::int64_t t_ns, bool tracked, bool closed, const Eigen::Vector3d& p_hand_m) {
  if (t_ns < next_update_ns_) {
    return false;
  }
  next_update_ns_ = t_ns + period_ns_;
  const bool was_engaged = tool_->engaged();
  if (tool_->engaged() && (!tracked || !closed)) {
    release();
  } else if (!tool_->engaged() && tracked && closed) {
    // Grab only when the closed hand is at the surface (its nearest vertex within reach).
    const auto v = editor_->nearest_vertex(p_hand_m);
    if (v.is_valid() && (editor_->point(v) - p_hand_m).norm() <= spec_.grab_distance_m) {
      tool_->begin(*editor_, p_hand_m);
    }
  }
  if (tool_->engaged()) {
    // Advance the flow by the time since the last update, in CFL-limited steps.
    double t_s = 0.0;
    for (int i = 0; i < spec_.max_steps_per_update && t_s < 1.0 / spec_.geometry_rate_hz; ++i) {
      const flow::FlowStepReport r = tool_->step(*editor_, p_hand_m);
      ++steps_;
      if (!(r.dt_s > 0.0)) {
        break;
      }
      t_s += r.dt_s;
    }
    max_pull_m_ = std::max(max_pull_m_, (tool_->snapshot().p_surface_m - p_hand_m).norm());
  }
  if (tool_->engaged() || was_engaged) {
    publish();
    return true;
  }
  return false;
}

void FlowTool::finish() {
  if (tool_->engaged()) {
    release();
    publish();
  }
}

nlohmann::json FlowTool::write_outputs(const std::filesystem::path& dir) const {
  modeling::TriMesh compact = mesh_;
  compact.garbage_collection();
  modeling::write_mesh(compact, dir / "flow_mesh.ply", {.binary = true});
  const auto info = modeling::compute_mesh_info(compact);
  nlohmann::json j;
  j["mesh"] = "flow_mesh.ply";
  j["grabs"] = grabs_;
  j["flow_steps"] = steps_;
  j["faces"] = info.faces;
  j["closed"] = info.closed;
  j["manifold"] = info.manifold;
  j["genus"] = info.genus ? nlohmann::json(*info.genus) : nlohmann::json(nullptr);
  j["volume_m3"] = info.volume.value_or(0.0);
  j["max_spring_stretch_m"] = max_pull_m_;
  return j;
}

}  // namespace sb::app
