#include "app/sander_tool.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "modeling/flow/curvature.h"

namespace sb::app {

namespace sc = modeling::scraping;

namespace {

// RMS of the umbrella's normal part (a vertex's offset from its neighbours' mean along its
// normal) over the vertices facing up (+y within 25 deg): the finish of the clay's top.
double top_roughness_m(const modeling::TriMesh& mesh) {
  double sum2 = 0.0;
  std::size_t n = 0;
  for (const auto v : mesh.vertices()) {
    if (mesh.is_boundary(v)) {
      continue;
    }
    const Eigen::Vector3d normal = modeling::flow::vertex_normal(mesh, v);
    if (!(normal.y() > std::cos(25.0 * M_PI / 180.0))) {
      continue;
    }
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    int k = 0;
    for (const auto w : mesh.vv_range(v)) {
      mean += modeling::to_eigen(mesh.point(w));
      ++k;
    }
    if (k == 0) {
      continue;
    }
    const double d = (modeling::to_eigen(mesh.point(v)) - mean / k).dot(normal);
    sum2 += d * d;
    ++n;
  }
  return n > 0 ? std::sqrt(sum2 / static_cast<double>(n)) : 0.0;
}

}  // namespace

Eigen::Isometry3d pad_pose_from_wrist(const Eigen::Isometry3d& T_world_wrist) noexcept {
  // Pad axes in the wrist's frame: x = wrist x, y = -wrist z, z = wrist y (a right-handed turn
  // of -90 degrees about x).
  Eigen::Matrix3d R;
  R << 1.0, 0.0, 0.0,  //
      0.0, 0.0, 1.0,   //
      0.0, -1.0, 0.0;
  Eigen::Isometry3d T = T_world_wrist;
  T.linear() = T_world_wrist.linear() * R;
  return T;
}

sc::SandingForce SanderSnapshot::force_at(const Eigen::Isometry3d& T_world_wrist,
                                          const Eigen::Vector3d& velocity_m_per_s) const noexcept {
  return sc::sanding_force(surface, pad, force, pad_pose_from_wrist(T_world_wrist),
                           velocity_m_per_s);
}

SanderTool::SanderTool(const SanderToolSpec& spec) : spec_(spec), clay_(spec.clay, "sander") {
  if (!(spec_.geometry_rate_hz >= 1.0 && spec_.geometry_rate_hz <= 1000.0)) {
    throw std::invalid_argument("sander tool: geometry_rate_hz " +
                                std::to_string(spec_.geometry_rate_hz) + ": expected [1, 1000]");
  }
  sc::validate(spec_.pad);
  sc::validate(spec_.sanding);
  period_ns_ = static_cast<std::int64_t>(1e9 / spec_.geometry_rate_hz);
  roughness_before_m_ = top_roughness_m(clay_.mesh());
}

void SanderTool::set_history(History* history) {
  clay_.set_history(history, [this] {
    if (last_pad_) {
      publish(*last_pad_);
    }
  });
}

void SanderTool::publish(const Eigen::Isometry3d& T_world_pad) {
  auto s = std::make_shared<SanderSnapshot>();
  // The pad may travel this far before the next update and still find its surface.
  const double margin_m = 0.02 + spec_.pad.radius_m;
  s->surface = sc::build_sanding_snapshot(clay_.editor(), spec_.pad, T_world_pad, margin_m);
  s->surface.version = updates_;
  s->pad = spec_.pad;
  s->force = spec_.force;
  s->hand = spec_.hand;
  snapshot_ = std::move(s);
}

bool SanderTool::step(std::int64_t t_ns, bool tracked, const Eigen::Isometry3d& T_world_wrist,
                      const Eigen::Vector3d& velocity_m_per_s) {
  if (t_ns < next_update_ns_) {
    return false;
  }
  next_update_ns_ = t_ns + period_ns_;
  if (!tracked) {
    last_pad_.reset();
    return false;
  }
  ++updates_;
  const Eigen::Isometry3d T_world_pad = pad_pose_from_wrist(T_world_wrist);
  if (last_pad_ && snapshot_) {
    // Pressed with the force the hand feels now (the pad's normal force on the newest surface).
    const sc::SandingForce f = snapshot_->force_at(T_world_wrist, velocity_m_per_s);
    const double pressing_n = f.in_contact ? f.normal_n.norm() : 0.0;
    max_pressing_n_ = std::max(max_pressing_n_, pressing_n);
    clay_.begin_edit();
    const sc::SandingReport r =
        pressing_n > 0.0 ? sc::sand(clay_.editor(), spec_.pad, *last_pad_, T_world_pad, pressing_n,
                                    spec_.sanding)
                         : sc::SandingReport{};
    clay_.end_edit(r.moved);
  }
  last_pad_ = T_world_pad;
  publish(T_world_pad);
  return true;
}

nlohmann::json SanderTool::write_outputs(const std::filesystem::path& dir) const {
  nlohmann::json j = clay_.write(dir / "sander_mesh.ply");
  j["geometry_updates"] = updates_;
  j["geometry_rate_hz"] = spec_.geometry_rate_hz;
  j["max_pressing_force_n"] = max_pressing_n_;
  j["top_roughness_before_m"] = roughness_before_m_;
  j["top_roughness_after_m"] = top_roughness_m(clay_.mesh());
  return j;
}

}  // namespace sb::app
