#include "app/rake_tool.h"

#include <algorithm>
#include <stdexcept>

namespace sb::app {

namespace sc = modeling::scraping;

bool rake_blade_pose(const sc::Rake& rake, const sc::WristGrip& grip, bool spherical_joints,
                     const Eigen::Isometry3d& T_world_left, const Eigen::Isometry3d& T_world_right,
                     const Eigen::Vector3d& velocity_m_per_s, const Eigen::Isometry3d& previous,
                     Eigen::Isometry3d& T_world_blade) noexcept {
  if (!spherical_joints) {
    return sc::blade_pose_from_wrists(T_world_left, T_world_right, grip, T_world_blade);
  }
  return sc::blade_pose_from_joints(T_world_left.translation(), T_world_right.translation(),
                                    velocity_m_per_s, Eigen::Vector3d::UnitY(),
                                    rake.rake_angle_rad, previous, T_world_blade);
}

sc::RakeForce RakeSnapshot::force_at(std::int64_t t_ns, const Eigen::Isometry3d& T_world_left,
                                     const Eigen::Isometry3d& T_world_right,
                                     const Eigen::Vector3d& velocity_m_per_s) const noexcept {
  Eigen::Isometry3d T_now = Eigen::Isometry3d::Identity();
  if (!rake_blade_pose(rake, grip, spherical_joints, T_world_left, T_world_right,
                       velocity_m_per_s, T_world_blade, T_now)) {
    return {};
  }
  const double lambda = sc::snapshot_blend(t_ns, published_ns, period_ns);
  return sc::rake_force_blended(previous, latest, lambda, rake, force, T_now, velocity_m_per_s);
}

RakeTool::RakeTool(const RakeToolSpec& spec) : spec_(spec), clay_(spec.clay, "rake") {
  if (!(spec_.geometry_rate_hz >= 1.0 && spec_.geometry_rate_hz <= 1000.0)) {
    throw std::invalid_argument("rake tool: geometry_rate_hz " +
                                std::to_string(spec_.geometry_rate_hz) + ": expected [1, 1000]");
  }
  sc::validate(spec_.rake);
  sc::validate(spec_.force);
  // Resolution near the cut follows the clay's own unless the spec sets it.
  if (spec_.removal.max_edge_m <= 0.0) {
    spec_.removal.max_edge_m = std::max(1e-4, 0.6 * clay_.mean_edge_m());
    spec_.removal.min_edge_m = 0.4 * spec_.removal.max_edge_m;
    spec_.removal.max_substep_m = 0.5 * spec_.removal.max_edge_m;
  }
  sc::validate(spec_.removal);
  period_ns_ = static_cast<std::int64_t>(1e9 / spec_.geometry_rate_hz);
}

void RakeTool::set_history(History* history) {
  clay_.set_history(history, [this] {
    if (last_blade_ && snapshot_) {
      publish(snapshot_->published_ns, *last_blade_);
    }
  });
}

void RakeTool::publish(std::int64_t t_ns, const Eigen::Isometry3d& T_world_blade) {
  sc::PatchExtent extent;
  const double half = 0.5 * spec_.rake.width_m() + 4.0 * spec_.removal.max_edge_m;
  extent.x_min_m = -half;
  extent.x_max_m = half;
  // Across the blade: what the blade can reach before the next patch, and then some.
  extent.z_min_m = -0.03;
  extent.z_max_m = 0.03;
  extent.y_min_m = -(spec_.rake.height_m + spec_.rake.profile.max_reach_m() + 0.03);
  extent.y_max_m = spec_.rake.height_m + 0.03;
  extent.cell_m = std::clamp(spec_.removal.max_edge_m / 2.0, 2e-4, 1e-3);
  auto s = std::make_shared<RakeSnapshot>();
  s->published_ns = t_ns;
  s->period_ns = period_ns_;
  s->latest =
      sc::build_height_patch(clay_.editor(), T_world_blade, extent, 4.0 * spec_.removal.max_edge_m);
  s->previous = snapshot_ ? snapshot_->latest : s->latest;
  s->rake = spec_.rake;
  s->force = spec_.force;
  s->grip = spec_.grip;
  s->spherical_joints = spec_.spherical_joints;
  s->T_world_blade = T_world_blade;
  snapshot_ = std::move(s);
}

bool RakeTool::step(std::int64_t t_ns, bool tracked, const Eigen::Isometry3d& T_world_left,
                    const Eigen::Isometry3d& T_world_right, const Eigen::Vector3d& velocity_m_per_s) {
  if (t_ns < next_update_ns_) {
    return false;
  }
  next_update_ns_ = t_ns + period_ns_;
  Eigen::Isometry3d T_world_blade = Eigen::Isometry3d::Identity();
  const Eigen::Isometry3d previous = last_blade_.value_or(Eigen::Isometry3d::Identity());
  if (!tracked || !rake_blade_pose(spec_.rake, spec_.grip, spec_.spherical_joints, T_world_left,
                                   T_world_right, velocity_m_per_s, previous, T_world_blade)) {
    last_blade_.reset();  // the sweep restarts from where tracking resumes
    return false;
  }
  ++updates_;
  if (last_blade_) {
    clay_.begin_edit();
    const sc::RemovalReport r =
        sc::remove_material(clay_.editor(), spec_.rake, *last_blade_, T_world_blade, spec_.removal);
    degenerate_left_ += r.degenerate_left;
    clay_.end_edit(r.moved);
  }
  last_blade_ = T_world_blade;
  publish(t_ns, T_world_blade);
  return true;
}

void RakeTool::finish() { clay_.finish(); }

nlohmann::json RakeTool::write_outputs(const std::filesystem::path& dir) const {
  nlohmann::json j = clay_.write(dir / "rake_mesh.ply");
  j["geometry_updates"] = updates_;
  j["degenerate_faces_left"] = degenerate_left_;
  j["geometry_rate_hz"] = spec_.geometry_rate_hz;
  j["material"] = std::string(spec_.force.material.name);
  return j;
}

}  // namespace sb::app
