#include "app/flow_tool.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include <spdlog/spdlog.h>

#include "app/editor_operation.h"
#include "modeling/flow/merge.h"
#include "modeling/mesh/closest_point.h"
#include "modeling/mesh/mesh_info.h"
#include "modeling/mesh/mesh_io.h"
#include "modeling/mesh/primitives.h"

namespace sb::app {

namespace flow = modeling::flow;
using V3 = Eigen::Vector3d;

namespace {

int kind_index(FlowToolKind k) { return static_cast<int>(k); }

}  // namespace

const char* flow_tool_name(FlowToolKind kind) {
  switch (kind) {
    case FlowToolKind::kGrab: return "grab";
    case FlowToolKind::kEmboss: return "emboss";
    case FlowToolKind::kEngrave: return "engrave";
    case FlowToolKind::kBlend: return "blend";
    case FlowToolKind::kDrill: return "drill";
  }
  return "?";
}

bool FlowContact::closest(const V3& q, V3& p, V3& n) const noexcept {
  double best = std::numeric_limits<double>::infinity();
  for (int i = 0; i < count; ++i) {
    const Triangle& t = triangles[static_cast<std::size_t>(i)];
    const V3 x = modeling::closest_point_on_triangle(q, t.a, t.b, t.c);
    const double d2 = (x - q).squaredNorm();
    if (d2 < best) {
      best = d2;
      p = x;
      n = t.normal;
    }
  }
  return count > 0;
}

V3 FlowSnapshot::force_at(const V3& p_hand_m, const V3& v_hand_m_per_s) const noexcept {
  V3 f = flow::grab_reaction_force(grab, p_hand_m);
  V3 p, n;
  if (contact.count > 0 && contact.closest(p_hand_m, p, n)) {
    // The compressive force points into the surface (strokes.h); the hand feels its opposite
    // and the friction of its tangential motion.
    const V3 fc = flow::compressive_force(contact.stiffness_n_per_m, p_hand_m, p, n);
    if (fc.squaredNorm() > 0.0) {
      f += -fc + flow::friction_force(contact.friction, fc, v_hand_m_per_s, n);
    }
  }
  return f;
}

// A stroke's or primitive's flow in progress: the incremental form of run_flow_merging
// (merge.h), advanced a geometry update at a time.
struct FlowTool::ShapeRun {
  FlowToolKind kind = FlowToolKind::kEmboss;
  flow::ShapeField field;
  flow::PreparedShapeFlow prepared;
  std::unique_ptr<flow::CollisionTracker> tracker;  // null without merging
  flow::MergeParams merge;
  int max_merges = 4;
  int steps = 0;
  int quiet = 0;  // steps since the last new colliding pair
  int merges = 0;
  double time_s = 0.0;  // flow time so far
  bool done = false;
};

FlowTool::FlowTool(const FlowToolSpec& spec) : spec_(spec) {
  if (!(spec_.geometry_rate_hz >= 1.0 && spec_.geometry_rate_hz <= 1000.0) ||
      !(spec_.grab_distance_m > 0.0) || spec_.max_steps_per_update < 1 ||
      spec_.max_operation_steps < 1 || !(spec_.max_operation_time_s > 0.0)) {
    throw std::invalid_argument(
        "flow tool: geometry_rate_hz within [1, 1000], grab_distance_m > 0, "
        "max_steps_per_update >= 1 and max_operation_steps >= 1 expected");
  }
  flow::validate(spec_.grab);
  if (spec_.mesh) {
    mesh_ = *spec_.mesh;
    spec_.mesh.reset();  // (the spec is kept; the tool's mesh_ is the model from here on)
  } else if (spec_.mesh_path.empty()) {
    if (!(spec_.sphere_radius_m > 0.0) || spec_.sphere_subdivisions < 0 ||
        spec_.sphere_subdivisions > 7) {
      throw std::invalid_argument("flow tool: sphere radius > 0 and 0..7 subdivisions expected");
    }
    mesh_ = modeling::make_icosphere(spec_.sphere_radius_m, spec_.sphere_subdivisions,
                                     spec_.sphere_centre_m);
  } else {
    mesh_ = modeling::read_mesh(spec_.mesh_path);
  }
  mean_edge_ = modeling::mean_edge_length(mesh_);
  flow_params_.remesh.min_edge_m = 0.5 * mean_edge_;
  flow_params_.remesh.max_edge_m = 1.5 * mean_edge_;
  flow_params_.rest_speed_m_per_s = 1e-6 * mean_edge_;
  editor_ = std::make_unique<flow::MeshEditor>(mesh_);
  tool_ = std::make_unique<flow::GrabTool>(spec_.grab, flow_params_);
  period_ns_ = static_cast<std::int64_t>(1e9 / spec_.geometry_rate_hz);
  publish();
}

FlowTool::~FlowTool() = default;

void FlowTool::set_history(History* history) {
  history_ = history;
  follow_history(*editor_, history);
}

void FlowTool::set_tool(const FlowToolChoice& choice) {
  FlowToolChoice c = choice;
  if (c.stroke.radius_m <= 0.0) {
    c.stroke.radius_m = 3.0 * mean_edge_;
  }
  if (c.kind == FlowToolKind::kEmboss || c.kind == FlowToolKind::kEngrave) {
    flow::validate(c.stroke);
  }
  if (c.kind == FlowToolKind::kBlend || c.kind == FlowToolKind::kDrill) {
    flow::validate(c.primitive);
  }
  flow::GrabParams g = spec_.grab;
  if (c.kind == FlowToolKind::kGrab) {
    g.radius_m = c.grab_radius_m.value_or(g.radius_m);
    g.stiffness_n_per_m = c.grab_stiffness_n_per_m.value_or(g.stiffness_n_per_m);
    g.mobility_m_per_s_per_n = c.grab_mobility.value_or(g.mobility_m_per_s_per_n);
    flow::validate(g);
  }
  finish();
  choice_ = c;
  if (c.kind == FlowToolKind::kGrab) {
    tool_ = std::make_unique<flow::GrabTool>(g, flow_params_);
  }
  publish();
}

void FlowTool::publish() {
  auto s = std::make_shared<FlowSnapshot>();
  s->grab = tool_->snapshot();
  s->hand = spec_.hand;
  snapshot_ = std::move(s);
}

void FlowTool::release() {
  if (grab_tracker_) {
    // Lazy merging on release: the grab pushed or pulled parts of the surface into each other.
    // A grab moves one region, so it makes one join: pushing the front of a head through its
    // back makes one hole (merging every colliding patch it left made several tubes side by
    // side, genus 4 for one push).
    for (int i = 0; i < 1; ++i) {
      const auto pending = grab_tracker_->pending(*editor_);
      if (pending.empty()) {
        break;
      }
      const auto m = flow::merge_collision(*editor_, pending, {}, &flow_params_.remesh);
      if (m.status != flow::MergeStatus::kMerged) {
        break;
      }
      ++merges_;
    }
    collisions_ += grab_tracker_->total_pairs();
    grab_tracker_->release(*editor_);
    grab_tracker_.reset();
  }
  tool_->end(*editor_);
  editor_->compact_tail();  // what the grab's remeshing made and removed again
  ++grabs_;
  ++counts_[kind_index(FlowToolKind::kGrab)];
  const std::string label = "flow: grab " + std::to_string(grabs_);
  if (history_ != nullptr) {
    history_->record(editor_operation(label, *editor_));
  }
}

flow::ShapeFlowParams FlowTool::shape_params() const {
  flow::ShapeFlowParams sf;
  sf.speed_m_per_s = choice_.speed_m_per_s > 0.0 ? choice_.speed_m_per_s : 5.0 * mean_edge_;
  sf.smoothing_m2_per_s = choice_.smoothing_m2_per_s;
  return sf;
}

void FlowTool::start_run(std::string label, flow::ShapeField field,
                         flow::ShapeDirection direction) {
  auto run = std::make_unique<ShapeRun>();
  run->kind = choice_.kind;
  flow::FlowParams fp = flow_params_;
  // A front settling on the shape approaches it exponentially: it is at rest once it moves
  // slower than 2e-4 mean edges per second (the grab's 1e-6 would keep it creeping for
  // thousands of steps).
  fp.rest_speed_m_per_s = std::max(fp.rest_speed_m_per_s, 2e-4 * mean_edge_);
  run->prepared = flow::prepare_shape_flow(field, direction, shape_params(), fp);
  if (direction == flow::ShapeDirection::kInward) {
    flow::confine_inward(run->prepared, *editor_);  // engrave, drill: see advance_run
  }
  run->field = std::move(field);
  run->max_merges = choice_.max_merges;
  editor_->begin_change(std::move(label));
  if (flow::activate_inside(*editor_, run->field) == 0) {
    // The shape does not reach the surface: nothing to flow, nothing to record.
    editor_->abort_change();
    return;
  }
  if (choice_.merge) {
    run->tracker = std::make_unique<flow::CollisionTracker>(
        flow::resolve(flow::CollisionParams{}, run->prepared.flow.remesh));
  }
  run_ = std::move(run);
}

void FlowTool::advance_run(bool to_rest) {
  if (!run_) {
    return;
  }
  ShapeRun& r = *run_;
  const double budget_s =
      to_rest ? std::numeric_limits<double>::infinity() : 1.0 / spec_.geometry_rate_hz;
  const int max_steps = to_rest ? spec_.max_operation_steps : spec_.max_steps_per_update;
  double t_s = 0.0;
  for (int i = 0; i < max_steps && t_s < budget_s && !r.done; ++i) {
    const flow::FlowStepReport step = flow::flow_step(*editor_, r.prepared.velocity, r.prepared.flow);
    ++steps_;
    if (r.prepared.fronts_crossed()) {
      // The carving turned inside out (shape_flow.h): the operation is taken back whole.
      spdlog::warn("flow: {} not done: {}", flow_tool_name(r.kind), flow::FrontsCrossed().what());
      if (r.tracker) {
        r.tracker->release(*editor_);
      }
      editor_->clear_active();
      editor_->abort_change();
      ++refused_;
      run_.reset();
      return;
    }
    if (++r.steps >= spec_.max_operation_steps) {
      r.done = true;
    }
    if (!step.at_rest) {
      t_s += step.dt_s;
      r.time_s += step.dt_s;
      if (r.time_s >= spec_.max_operation_time_s) {
        r.done = true;
      }
      if (!r.tracker) {
        continue;
      }
      r.quiet = r.tracker->detect_and_freeze(*editor_, editor_->active_vertices()) > 0 ? 0
                                                                                       : r.quiet + 1;
      if (r.merges >= r.max_merges || r.quiet < r.merge.settle_steps ||
          r.tracker->total_pairs() == 0 || r.tracker->pending(*editor_).empty()) {
        continue;
      }
    }
    if (!r.tracker) {
      r.done = true;  // at rest
      break;
    }
    const auto pending = r.tracker->pending(*editor_);
    if (pending.empty() || r.merges >= r.max_merges) {
      r.done = r.done || step.at_rest;
      continue;
    }
    const flow::MergeReport m =
        flow::merge_collision(*editor_, pending, r.merge, &r.prepared.flow.remesh);
    r.quiet = 0;
    if (m.status != flow::MergeStatus::kMerged) {
      r.done = r.done || step.at_rest;
      continue;
    }
    ++r.merges;
    ++merges_;
    r.tracker->release(*editor_);
    flow::activate_inside(*editor_, r.field);
  }
  if (!r.done) {
    return;
  }
  if (r.tracker && r.merges < r.max_merges) {
    // Stopped by the step or time limit with parts still colliding: merge them now.
    const auto pending = r.tracker->pending(*editor_);
    if (!pending.empty() &&
        flow::merge_collision(*editor_, pending, r.merge, &r.prepared.flow.remesh).status ==
            flow::MergeStatus::kMerged) {
      ++r.merges;
      ++merges_;
    }
  }
  if (r.tracker) {
    collisions_ += r.tracker->total_pairs();
    r.tracker->release(*editor_);
  }
  editor_->clear_active();
  editor_->commit_change();
  const int k = kind_index(r.kind);
  ++counts_[k];
  const std::string label =
      std::string("flow: ") + flow_tool_name(r.kind) + " " + std::to_string(counts_[k]);
  run_.reset();
  editor_->compact_tail();  // the run (its collision tracker) held handles until here
  if (history_ != nullptr) {
    history_->record(editor_operation(label, *editor_));
  }
}

void FlowTool::fill_contact(const V3& p_hand_m, FlowContact& contact) const {
  contact.count = 0;
  contact.stiffness_n_per_m = choice_.contact_stiffness_n_per_m;
  contact.friction = choice_.friction;
  const auto v = editor_->nearest_vertex(p_hand_m);
  if (!v.is_valid() ||
      (editor_->point(v) - p_hand_m).norm() > 4.0 * choice_.stroke.radius_m + 2.0 * mean_edge_) {
    return;  // far in the air: nothing to touch
  }
  std::vector<flow::FaceHandle> faces;
  const auto add_fan = [&](flow::VertexHandle c) {
    for (const auto f : mesh_.vf_range(c)) {
      if (std::find(faces.begin(), faces.end(), f) == faces.end()) {
        faces.push_back(f);
      }
    }
  };
  add_fan(v);
  for (const auto w : mesh_.vv_range(v)) {
    add_fan(w);
  }
  for (const auto f : faces) {
    if (contact.count >= FlowContact::kMaxTriangles) {
      break;
    }
    auto it = mesh_.cfv_iter(f);
    FlowContact::Triangle& t = contact.triangles[static_cast<std::size_t>(contact.count)];
    t.a = editor_->point(*it);
    t.b = editor_->point(*++it);
    t.c = editor_->point(*++it);
    const V3 n = (t.b - t.a).cross(t.c - t.a);
    if (!(n.norm() > 0.0)) {
      continue;
    }
    t.normal = n.normalized();
    ++contact.count;
  }
}

void FlowTool::add_stroke_point(const V3& p_hand_m) {
  const double spacing = choice_.min_point_spacing_m > 0.0 ? choice_.min_point_spacing_m
                                                           : 0.25 * choice_.stroke.radius_m;
  const double step = stroke_points_.empty() ? 0.0 : (stroke_points_.back() - p_hand_m).norm();
  if (!stroke_points_.empty() && step < spacing) {
    return;
  }
  // A stroke holds at most kMaxStrokeBlobs blobs (sample_stroke): past that its last point
  // stays where it was until the stroke ends.
  if (!(flow::stroke_blob_count(stroke_length_m_ + step, stroke_points_.size() + 1,
                                choice_.stroke) <= static_cast<double>(flow::kMaxStrokeBlobs))) {
    return;
  }
  stroke_length_m_ += step;
  // The pressure: the compressive force's magnitude at this point of the current surface.
  double pressure = 0.0;
  const flow::SurfacePoint sp = flow::closest_surface_point(*editor_, p_hand_m);
  if (sp.face.is_valid()) {
    pressure = flow::compressive_force(choice_.contact_stiffness_n_per_m, p_hand_m, sp.p_m,
                                       sp.normal)
                   .norm();
  }
  max_pressure_n_ = std::max(max_pressure_n_, pressure);
  stroke_points_.push_back(p_hand_m);
  stroke_pressure_.push_back(pressure);
  ++stroke_points_total_;
}

void FlowTool::set_touch_log(flow::MeshEditor::TouchLog* log) { editor_->set_touch_log(log); }

std::optional<double> FlowTool::nearest_vertex_distance_m(const V3& p, double max_m) const {
  double best2 = max_m * max_m;
  bool found = false;
  editor_->grid().for_each_candidate(p, max_m, [&](int i) {
    const double d2 = (editor_->point(flow::VertexHandle(i)) - p).squaredNorm();
    if (d2 <= best2) {
      best2 = d2;
      found = true;
    }
  });
  if (!found) {
    return std::nullopt;
  }
  return std::sqrt(best2);
}

void FlowTool::end_stroke() {
  drawing_ = false;
  if (stroke_points_.empty()) {
    return;
  }
  const flow::BlobField field(flow::sample_stroke(stroke_points_, stroke_pressure_, choice_.stroke),
                              choice_.stroke.iso);
  stroke_points_.clear();
  stroke_pressure_.clear();
  stroke_length_m_ = 0.0;
  start_run(std::string("flow: ") + flow_tool_name(choice_.kind), field.shape(),
            choice_.kind == FlowToolKind::kEmboss ? flow::ShapeDirection::kOutward
                                                  : flow::ShapeDirection::kInward);
}

void FlowTool::place_primitive(const V3& p_hand_m, const Eigen::Matrix3d& R_world_hand) {
  flow::ImplicitPrimitive prim = choice_.primitive;
  prim.centre_m = choice_.centre_m ? *choice_.centre_m : p_hand_m + choice_.offset_m;
  if (choice_.axis_from_hand >= 0 && choice_.axis_from_hand < 3) {
    const int ax = choice_.axis_from_hand;
    const V3 a = R_world_hand.col(ax);
    if (a.norm() > 0.0) {
      prim.axis = a.normalized();
    }
    if (prim.kind == flow::ImplicitPrimitive::Kind::kBox) {
      // The box turns with the hand: its y axis is the chosen hand axis, its z and x the next
      // two hand axes in cyclic order (a rotation).
      Eigen::Matrix3d frame;
      frame.col(0) = R_world_hand.col((ax + 2) % 3).normalized();
      frame.col(1) = R_world_hand.col(ax).normalized();
      frame.col(2) = R_world_hand.col((ax + 1) % 3).normalized();
      if (frame.allFinite() && frame.determinant() > 0.5) {
        prim.box_frame = frame;
      }
    }
  }
  start_run(std::string("flow: ") + flow_tool_name(choice_.kind), flow::primitive_shape(prim),
            choice_.kind == FlowToolKind::kBlend ? flow::ShapeDirection::kOutward
                                                 : flow::ShapeDirection::kInward);
}

bool FlowTool::step(std::int64_t t_ns, bool tracked, bool closed, const V3& p_hand_m,
                    const Eigen::Matrix3d& R_world_hand) {
  if (t_ns < next_update_ns_) {
    return false;
  }
  next_update_ns_ = t_ns + period_ns_;
  const bool fist = tracked && closed;
  const bool was_closed = was_closed_;
  was_closed_ = fist;
  const FlowToolKind kind = choice_.kind;
  if (kind != FlowToolKind::kGrab) {
    const bool was_busy = run_ != nullptr || drawing_;
    advance_run(false);
    const bool stroke_tool = kind == FlowToolKind::kEmboss || kind == FlowToolKind::kEngrave;
    if (stroke_tool && drawing_ && !fist) {
      end_stroke();  // the hand opened: the surface flows onto the stroke's shape
    } else if (fist && !was_closed && !drawing_) {
      advance_run(true);  // a new operation: the previous one comes to rest first
      if (stroke_tool) {
        drawing_ = true;
      } else {
        place_primitive(p_hand_m, R_world_hand);
      }
    }
    if (drawing_) {
      add_stroke_point(p_hand_m);
      auto s = std::make_shared<FlowSnapshot>();
      s->hand = spec_.hand;
      fill_contact(p_hand_m, s->contact);
      snapshot_ = std::move(s);
      return true;
    }
    if (was_busy || run_) {
      publish();
      return true;
    }
    return false;
  }
  const bool was_engaged = tool_->engaged();
  if (tool_->engaged() && !fist) {
    release();
  } else if (!tool_->engaged() && fist) {
    // Grab only when the closed hand is at the surface (its nearest vertex within reach).
    const auto v = editor_->nearest_vertex(p_hand_m);
    if (v.is_valid() && (editor_->point(v) - p_hand_m).norm() <= spec_.grab_distance_m) {
      tool_->begin(*editor_, p_hand_m);
      if (spec_.grab_merging) {
        grab_tracker_ = std::make_unique<flow::CollisionTracker>(
            flow::resolve(flow::CollisionParams{}, flow_params_.remesh));
      }
    }
  }
  if (tool_->engaged()) {
    // Advance the flow by the time since the last update, in CFL-limited steps.
    double t_s = 0.0;
    for (int i = 0; i < spec_.max_steps_per_update && t_s < 1.0 / spec_.geometry_rate_hz; ++i) {
      const flow::FlowStepReport r = tool_->step(*editor_, p_hand_m);
      ++steps_;
      if (grab_tracker_) {
        grab_tracker_->detect_and_freeze(*editor_, editor_->active_vertices());
      }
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
  }
  if (drawing_) {
    end_stroke();
  }
  advance_run(true);
  publish();
}

nlohmann::json FlowTool::write_outputs(const std::filesystem::path& dir) const {
  modeling::TriMesh compact = mesh_;
  compact.garbage_collection();
  if (compact.n_faces() == 0) {
    // (A cut that takes the whole surface away, say: written as it is, never silently.)
    spdlog::warn("flow: the surface has no faces left; {} is an empty mesh",
                 (dir / "flow_mesh.ply").string());
  }
  modeling::write_mesh(compact, dir / "flow_mesh.ply", {.binary = true});
  const auto info = modeling::compute_mesh_info(compact);
  nlohmann::json j;
  j["mesh"] = "flow_mesh.ply";
  j["grabs"] = grabs_;
  j["embosses"] = counts_[kind_index(FlowToolKind::kEmboss)];
  j["engraves"] = counts_[kind_index(FlowToolKind::kEngrave)];
  j["blends"] = counts_[kind_index(FlowToolKind::kBlend)];
  j["drills"] = counts_[kind_index(FlowToolKind::kDrill)];
  j["merges"] = merges_;
  j["collisions"] = collisions_;
  j["refused"] = refused_;
  j["stroke_points"] = stroke_points_total_;
  j["max_stroke_pressure_n"] = max_pressure_n_;
  j["flow_steps"] = steps_;
  j["vertices"] = info.vertices;
  j["faces"] = info.faces;
  j["closed"] = info.closed;
  j["manifold"] = info.manifold;
  j["components"] = info.components;
  j["boundary_loops"] = info.boundary_loops;
  j["genus"] = info.genus ? nlohmann::json(*info.genus) : nlohmann::json(nullptr);
  j["volume_m3"] = info.volume.value_or(0.0);
  j["max_spring_stretch_m"] = max_pull_m_;
  return j;
}

}  // namespace sb::app
