// The stereo frames of a scripted session (Script::frames): each one renders the scene the
// session shows at that moment, from the head's pose then, on the workbench set-up, offscreen
// (lavapipe where there is no GPU), and writes it in the frame's output mode.
//
// Where no Vulkan device can render at all, the first frame logs a warning and every frame's
// entry says why; the session's other outputs do not depend on a GPU.
//
// Threading: the session's thread (virtual time).
#pragma once

#include <filesystem>
#include <memory>
#include <string>

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "app/script.h"
#include "render/scene.h"

namespace sb::render {
class VulkanContext;
class StereoRenderer;
}  // namespace sb::render

namespace sb::app {

class ScriptFrames {
 public:
  explicit ScriptFrames(std::filesystem::path dir);
  ~ScriptFrames();
  ScriptFrames(const ScriptFrames&) = delete;
  ScriptFrames& operator=(const ScriptFrames&) = delete;

  // Renders `scene` seen from T_world_head and writes the frame; returns its summary entry:
  // {"name", "t_s", "files", "triangles"} or {"name", "t_s", "error"}.
  nlohmann::json render(const FrameSpec& frame, const render::Scene& scene,
                        const Eigen::Isometry3d& T_world_head);

 private:
  std::filesystem::path dir_;
  std::shared_ptr<render::VulkanContext> context_;
  std::unique_ptr<render::StereoRenderer> renderer_;
  std::string error_;  // set once no device could render
};

}  // namespace sb::app
