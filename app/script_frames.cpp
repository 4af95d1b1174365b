#include "app/script_frames.h"

#include <spdlog/spdlog.h>

#include "render/image.h"
#include "render/stereo_math.h"
#include "render/stereo_renderer.h"

namespace sb::app {

ScriptFrames::ScriptFrames(std::filesystem::path dir) : dir_(std::move(dir)) {}
ScriptFrames::~ScriptFrames() = default;

nlohmann::json ScriptFrames::render(const FrameSpec& frame, const render::Scene& scene,
                                    const Eigen::Isometry3d& T_world_head) {
  nlohmann::json entry = {{"name", frame.name}, {"t_s", frame.t_s}};
  if (frame.timeline_s) {
    entry["timeline_s"] = *frame.timeline_s;
  }
  if (error_.empty()) {
    try {
      if (!context_) {
        context_ = render::make_offscreen_context(false);
      }
      if (!renderer_) {
        render::RendererOptions o;
        o.width = frame.width;
        o.height = frame.height;
        renderer_ = std::make_unique<render::StereoRenderer>(context_, o);
      } else if (renderer_->width() != frame.width || renderer_->height() != frame.height) {
        renderer_->resize(frame.width, frame.height);
      }
    } catch (const render::VulkanError& e) {
      error_ = e.what();
      spdlog::warn("script: no stereo frames: {}", error_);
    }
  }
  if (!error_.empty()) {
    entry["error"] = error_;
    return entry;
  }
  render::WorkbenchSetup setup;
  const Eigen::Vector3f p = T_world_head.translation().cast<float>();
  const Eigen::Quaternionf q(T_world_head.linear().cast<float>());
  setup.head_position = {p.x(), p.y(), p.z()};
  setup.head_orientation = glm::quat(q.w(), q.x(), q.y(), q.z());
  const render::StereoImages eyes = renderer_->render(scene, render::workbench_views(setup));
  nlohmann::json files = nlohmann::json::array();
  for (const auto& path : render::write_stereo(eyes, frame.output, dir_ / (frame.name + ".png"))) {
    files.push_back(path.filename().string());
  }
  entry["files"] = files;
  entry["triangles"] = renderer_->last_frame().triangles;
  return entry;
}

}  // namespace sb::app
