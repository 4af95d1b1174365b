#include "app/sketch_session.h"

#include <algorithm>
#include <cstdio>
#include <optional>
#include <stdexcept>

#include "app/atomic_file.h"
#include "modeling/mesh/mesh_io.h"
#include "modeling/metaballs/polygonise.h"

namespace sb::app {

namespace mb = modeling::metaballs;
using sketch::CommandKind;

namespace {

sketch::SketchParams params_for(const SketchToolSpec& spec) {
  sketch::SketchParams p;
  p.dwell_ticks = spec.dwell_ticks;
  p.dominant_hand = spec.dominant_hand;
  return p;
}

std::string g17(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

}  // namespace

SketchTool::SketchTool(const SketchToolSpec& spec) : spec_(spec), sm_(params_for(spec)) {
  if (!(spec_.unit_m > 0.0) || !(spec_.iso_level > 0.0) || spec_.resolution < 2 ||
      !(spec_.support_radius > 0.0)) {
    throw std::invalid_argument(
        "sketch tool: unit_m, iso_level, support_radius must be > 0 and resolution >= 2");
  }
  session_.unit_m = spec_.unit_m;
  session_.model.iso_level = spec_.iso_level;
  session_.model.kernel = spec_.kernel;
  session_.model.support_radius = spec_.support_radius;
  session_.resolution = spec_.resolution;
  points_.reserve(256);
  joints_.reserve(128);
}

Eigen::Vector3d SketchTool::anchor_world_m(const mb::FieldModel& m, const mb::Anchor& a) const {
  switch (a.kind) {
    case mb::Anchor::Kind::kBallCentre:
      return to_world_m(m.balls[a.primitive].centre);
    case mb::Anchor::Kind::kLineA:
      return to_world_m(m.lines[a.primitive].a);
    case mb::Anchor::Kind::kLineB:
      return to_world_m(m.lines[a.primitive].b);
  }
  return Eigen::Vector3d::Zero();
}

Eigen::Isometry3d SketchTool::T_world_view() const {
  const Eigen::Vector3d& c = spec_.workspace.centre_m;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = workspace_rotation_.toRotationMatrix();
  T.translation() = c - T.linear() * c;
  return T;
}

Eigen::Vector3d SketchTool::to_world_m(const Eigen::Vector3d& model) const {
  return T_world_view() * (model * spec_.unit_m);
}

Eigen::Vector3d SketchTool::to_model(const Eigen::Vector3d& world_m) const {
  return (T_world_view().inverse() * world_m) / spec_.unit_m;
}

void SketchTool::rebuild_world() {
  points_.clear();
  joints_.clear();
  const bool posed = !session_.joints.empty();
  // The posed model only where a skeleton moves things (allocates: only with a skeleton).
  const mb::FieldModel posed_model =
      posed ? skeleton_.apply(session_.model, pose_) : mb::FieldModel{};
  const mb::FieldModel& m = posed ? posed_model : session_.model;
  auto joint_of = [&](const mb::Anchor& a) {
    for (std::size_t j = 0; j < session_.joints.size(); ++j) {
      if (session_.joints[j].anchor == a) {
        return static_cast<int>(j);
      }
    }
    return -1;
  };
  for (std::size_t i = 0; i < m.balls.size(); ++i) {
    const mb::Anchor a{mb::Anchor::Kind::kBallCentre, i};
    points_.push_back({a, anchor_world_m(m, a), joint_of(a)});
  }
  for (std::size_t i = 0; i < m.lines.size(); ++i) {
    for (const auto kind : {mb::Anchor::Kind::kLineA, mb::Anchor::Kind::kLineB}) {
      const mb::Anchor a{kind, i};
      points_.push_back({a, anchor_world_m(m, a), joint_of(a)});
    }
  }
  if (posed) {
    const auto p = skeleton_.joint_positions(pose_);
    for (std::size_t j = 0; j < session_.joints.size(); ++j) {
      sketch::JointView v;
      v.joint = j;
      v.position_m = to_world_m(p[j]);
      if (const auto parent = session_.joints[j].parent) {
        v.has_parent = true;
        v.parent_m = to_world_m(p[*parent]);
      }
      joints_.push_back(v);
    }
  }
}

void SketchTool::log_command(std::int64_t t_ns, const sketch::Command& c, const std::string& note) {
  commands_csv_ += std::to_string(t_ns) + "," + sketch::command_name(c.kind) + "," +
                   haptics::hand_name(c.hand) + "," + g17(c.a_m.x()) + "," + g17(c.a_m.y()) + "," +
                   g17(c.a_m.z()) + "," + g17(c.radius_m) + "," + std::to_string(c.joint) + "," +
                   note + "\n";
}

void SketchTool::add_joint(const mb::Anchor& anchor, std::optional<std::size_t> parent) {
  mb::Joint joint;
  joint.name = "j" + std::to_string(session_.joints.size());
  joint.parent = parent;
  joint.anchor = anchor;
  session_.joints.push_back(joint);
  try {
    skeleton_ = session_.skeleton();
  } catch (const std::invalid_argument&) {
    session_.joints.pop_back();
    if (!session_.joints.empty()) {
      skeleton_ = session_.skeleton();
    }
    throw;
  }
  pose_.rotations.push_back(Eigen::Quaterniond::Identity());
  // Key frames recorded before this joint existed hold it at rest.
  mb::Timeline extended;
  for (mb::KeyFrame k : session_.timeline.keys()) {
    k.pose.rotations.push_back(Eigen::Quaterniond::Identity());
    extended.set_key(std::move(k));
  }
  session_.timeline = std::move(extended);
}

void SketchTool::apply(std::int64_t t_ns, const sketch::Command& c) {
  const double u = spec_.unit_m;
  const double k = spec_.iso_level;
  // What moves pick points or joints in the world (influences do not; turning the workspace
  // turns every point about its centre).
  world_dirty_ = world_dirty_ || (c.kind != CommandKind::kSetRadius &&
                                  c.kind != CommandKind::kSelect &&
                                  c.kind != CommandKind::kClearSelection);
  switch (c.kind) {
    case CommandKind::kCreateMetaball:
      session_.model.balls.push_back({to_model(c.a_m), k});
      last_created_ = LastCreated::kBall;
      if (!session_.joints.empty()) {
        skeleton_ = session_.skeleton();  // the new ball follows its nearest joint
      }
      log_command(t_ns, c, "ball " + std::to_string(session_.model.balls.size() - 1));
      note_change("sketch: create metaball");
      break;
    case CommandKind::kCreateMetaline:
      session_.model.lines.push_back({to_model(c.a_m), to_model(c.b_m), k});
      last_created_ = LastCreated::kLine;
      if (!session_.joints.empty()) {
        skeleton_ = session_.skeleton();
      }
      log_command(t_ns, c, "line " + std::to_string(session_.model.lines.size() - 1));
      note_change("sketch: create metaline");
      break;
    case CommandKind::kSetRadius: {
      // The lone surface at r (field.h); the bounded kernel's radius stays inside its support.
      const double r = spec_.kernel == mb::Kernel::kBounded
                           ? std::min(c.radius_m / u, kMaxBoundedRadiusFraction * spec_.support_radius)
                           : c.radius_m / u;
      const double influence = mb::influence_for_radius(spec_.kernel, r, k, spec_.support_radius);
      if (last_created_ == LastCreated::kBall) {
        session_.model.balls.back().influence = influence;
        if (pending_after_ && !pending_after_->model.balls.empty()) {
          pending_after_->model.balls.back().influence = influence;
        }
        ++model_revision_;
      } else if (last_created_ == LastCreated::kLine) {
        session_.model.lines.back().influence = influence;
        if (pending_after_ && !pending_after_->model.lines.empty()) {
          pending_after_->model.lines.back().influence = influence;
        }
        ++model_revision_;
      }
      return;  // continuous: not logged
    }
    case CommandKind::kSelect:
    case CommandKind::kClearSelection:
      log_command(t_ns, c, "");
      break;
    case CommandKind::kCreateRoot:
      if (!session_.joints.empty()) {
        ++commands_rejected_;
        log_command(t_ns, c, "rejected: a root exists");
        return;
      }
      try {
        add_joint(c.anchor, std::nullopt);
        pose_ = skeleton_.rest_pose();
        log_command(t_ns, c, "joint 0");
        note_change("sketch: create root");
      } catch (const std::invalid_argument& e) {
        ++commands_rejected_;
        log_command(t_ns, c, std::string("rejected: ") + e.what());
        return;
      }
      break;
    case CommandKind::kCreateBone:
      try {
        add_joint(c.anchor, c.parent_joint);
        log_command(t_ns, c, "joint " + std::to_string(session_.joints.size() - 1));
        note_change("sketch: create bone");
      } catch (const std::invalid_argument& e) {
        ++commands_rejected_;
        log_command(t_ns, c, std::string("rejected: ") + e.what());
        return;
      }
      break;
    case CommandKind::kMoveExtremity:
      if (c.joint < session_.joints.size()) {
        skeleton_.move_joint(pose_, c.joint, to_model(c.a_m));
        ++model_revision_;  // the posed surface moves
      }
      return;
    case CommandKind::kRecordKey:
      if (!session_.joints.empty()) {
        session_.timeline.set_key({time_s_, pose_});
        log_command(t_ns, c, "key at " + g17(time_s_) + " s");
        note_change("sketch: record key frame");
      }
      break;
    case CommandKind::kTimelineTime:
      time_s_ = c.time_s;
      if (!session_.timeline.empty()) {
        pose_ = session_.timeline.sample(time_s_);
        ++model_revision_;
      }
      return;
    case CommandKind::kRotateWorkspace:
      workspace_rotation_ = (c.rotation * workspace_rotation_).normalized();
      return;
  }
  ++commands_applied_;
}

void SketchTool::step(std::int64_t t_ns, const sketch::SketchInput& in) {
  if (world_dirty_) {
    rebuild_world();
    world_dirty_ = false;
  }
  sketch::SketchWorld world;
  world.points = points_;
  world.joints = joints_;
  world.has_root = !session_.joints.empty();
  world.timeline = spec_.timeline;
  world.workspace = spec_.workspace;
  const sketch::State before = sm_.state();
  sm_.step(in, world, out_);
  if (out_.fired_row >= 0) {
    states_csv_ += std::to_string(t_ns) + "," + sketch::state_name(before) + "," +
                   sm_.state_name() + "," + std::to_string(out_.fired_row) + "\n";
  }
  const auto commands = out_.command_list();
  if (commands.empty()) {
    return;
  }
  // The session before this tick's commands, only when one of them may change it (a copy of a
  // small document, on a tick that already allocates to log the command).
  std::optional<MetaballSession> session_before;
  if (history_ != nullptr) {
    for (const auto& c : commands) {
      if (changes_session(c.kind)) {
        session_before = session_;
        break;
      }
    }
  }
  session_changed_ = false;
  change_label_.clear();
  for (const auto& c : commands) {
    apply(t_ns, c);
  }
  if (session_changed_) {
    ++model_revision_;
    if (history_ != nullptr && session_before) {
      record_change(std::move(*session_before));
    }
  }
}

bool SketchTool::changes_session(CommandKind kind) {
  return kind == CommandKind::kCreateMetaball || kind == CommandKind::kCreateMetaline ||
         kind == CommandKind::kCreateRoot || kind == CommandKind::kCreateBone ||
         kind == CommandKind::kRecordKey;
}

void SketchTool::note_change(const char* label) {
  session_changed_ = true;
  if (!change_label_.empty()) {
    change_label_ += ", ";
  }
  change_label_ += label;
}

void SketchTool::record_change(MetaballSession before) {
  auto after = std::make_shared<MetaballSession>(session_);
  auto old = std::make_shared<MetaballSession>(std::move(before));
  const std::size_t bytes = approximate_bytes(*after) + approximate_bytes(*old);
  const bool creation = last_created_ != LastCreated::kNone &&
                        change_label_.find("create meta") != std::string::npos;
  pending_after_ = creation ? after : nullptr;
  history_->record(make_operation(
      change_label_, [this, after] { restore(*after); }, [this, old] { restore(*old); }, bytes));
}

std::size_t SketchTool::approximate_bytes(const MetaballSession& s) {
  return sizeof(MetaballSession) + s.model.balls.size() * sizeof(mb::Metaball) +
         s.model.lines.size() * sizeof(mb::Metaline) + s.joints.size() * sizeof(mb::Joint) +
         s.timeline.keys().size() *
             (sizeof(mb::KeyFrame) + s.joints.size() * sizeof(Eigen::Quaterniond));
}

mb::FieldModel SketchTool::current_model() const {
  return session_.joints.empty() ? session_.model : skeleton_.apply(session_.model, pose_);
}

void SketchTool::restore(const MetaballSession& session) {
  mb::Skeleton skeleton;
  if (!session.joints.empty()) {
    skeleton = session.skeleton();  // throws before anything changed
  }
  session_ = session;
  skeleton_ = std::move(skeleton);
  if (session_.joints.empty()) {
    pose_ = mb::Pose{};
  } else if (!session_.timeline.empty()) {
    pose_ = session_.timeline.sample(time_s_);
  } else {
    pose_ = skeleton_.rest_pose();
  }
  last_created_ = LastCreated::kNone;
  pending_after_.reset();
  world_dirty_ = true;
  ++model_revision_;
}

nlohmann::json SketchTool::write_outputs(const std::filesystem::path& dir) const {
  save_metaball_session(session_, dir / "sketch_session.json");
  write_file_atomically(dir / "sketch_states.csv", states_csv_);
  write_file_atomically(dir / "sketch_commands.csv", commands_csv_);
  nlohmann::json j;
  j["state"] = sm_.state_name();
  j["metaballs"] = session_.model.balls.size();
  j["metalines"] = session_.model.lines.size();
  j["joints"] = session_.joints.size();
  j["keyframes"] = session_.timeline.keys().size();
  j["commands_applied"] = commands_applied_;
  j["commands_rejected"] = commands_rejected_;
  j["timeline_time_s"] = time_s_;
  j["workspace_rotation_wxyz"] = {workspace_rotation_.w(), workspace_rotation_.x(),
                                  workspace_rotation_.y(), workspace_rotation_.z()};
  j["session"] = "sketch_session.json";
  if (session_.model.primitive_count() > 0) {
    mb::PolygoniseOptions po;
    po.resolution = session_.resolution;
    const auto surface = mb::polygonise(session_.model_at(time_s_), po);
    auto mesh = mb::to_trimesh(surface);
    for (const auto v : mesh.vertices()) {
      mesh.set_point(v, mesh.point(v) * session_.unit_m);
    }
    modeling::write_mesh(mesh, dir / "sketch_mesh.obj", {.vertex_normals = true});  // the field's
    j["mesh"] = "sketch_mesh.obj";
    j["mesh_triangles"] = surface.triangles.size();
  } else {
    j["mesh"] = nullptr;
  }
  return j;
}

}  // namespace sb::app
