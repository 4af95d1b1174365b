#include "app/demo_stereo.h"

#include <spdlog/spdlog.h>

#include "app/render_support.h"
#include "render/image.h"
#include "render/stereo_renderer.h"

namespace sb::app {

nlohmann::json write_demo_stereo(const std::vector<const modeling::TriMesh*>& meshes,
                                 const std::filesystem::path& dir) {
  const glm::vec3 palette[] = {{0.85F, 0.60F, 0.45F}, {0.45F, 0.62F, 0.85F},
                               {0.55F, 0.80F, 0.50F}};
  std::vector<render::MeshData> data;
  for (std::size_t i = 0; i < meshes.size(); ++i) {
    data.push_back(to_render_mesh(*meshes[i], palette[i % 3]));
  }
  render::Scene scene;
  for (const auto& d : data) {
    render::MeshInstance m;
    m.mesh = &d;
    scene.meshes.push_back(m);
  }
  scene.clear_color = {0.07F, 0.08F, 0.10F, 1.0F};
  scene.texts.push_back({"SCULPTBENCH DEMO - WORKBENCH STEREO", {10.0F, 10.0F}, 2.0F,
                         {1.0F, 0.9F, 0.3F}, 0.0F});
  render::WorkbenchSetup setup;
  setup.head_position = {0.0F, 0.25F, 0.6F};  // standing at the bench, looking down a little
  try {
    auto ctx = render::make_offscreen_context(false);
    render::RendererOptions o;
    o.width = 640;
    o.height = 384;
    render::StereoRenderer renderer(ctx, o);
    const render::StereoImages eyes = renderer.render(scene, render::workbench_views(setup));
    nlohmann::json files = nlohmann::json::array();
    for (const auto& [mode, name] :
         {std::pair{render::OutputMode::kSideBySide, "stereo_sbs.png"},
          std::pair{render::OutputMode::kAnaglyph, "stereo_anaglyph.png"}}) {
      for (const auto& p : render::write_stereo(eyes, mode, dir / name)) {
        files.push_back(p.string());
      }
    }
    return {{"device", ctx->device_name()},
            {"multiview", renderer.multiview()},
            {"triangles", renderer.last_frame().triangles},
            {"files", files}};
  } catch (const render::VulkanError& e) {
    spdlog::warn("demo: no stereo frame: {}", e.what());
    return {{"error", e.what()}};
  }
}

}  // namespace sb::app
