#include "app/demo_stereo.h"

#include <spdlog/spdlog.h>

#include "app/render_support.h"
#include "haptics/sim/hand_postures.h"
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
  // Both hands over the bench, palms down, reaching toward the screen: the right one pointing
  // (the metaball preview posture) with the 3-D cursor at its index tip, the left one open.
  Eigen::Isometry3d palm_down = Eigen::Isometry3d::Identity();
  palm_down.linear() << 1, 0, 0,  //  hand x -> world x
      0, 0, 1,                     //  hand z (back of the hand) -> world +y
      0, -1, 0;                    //  hand y (fingers) -> world -z
  std::vector<render::MeshData> hands;
  glm::vec3 cursor_at{0.0F};
  for (const bool left : {false, true}) {
    haptics::sim::PostureShape shape;
    haptics::sim::named_posture(left ? "open" : "point", shape);
    Eigen::Isometry3d pose = palm_down;
    pose.translation() = Eigen::Vector3d(left ? -0.3 : 0.26, -0.1, 0.16);
    const render::HandGlyph glyph =
        hand_glyph_from_glove(pose, haptics::sim::posture_angles(shape), left);
    hands.push_back(render::make_hand_glyph(glyph));
    if (!left) {
      cursor_at = render::hand_glyph_fingertips(glyph)[1];
    }
  }
  hands.push_back(render::make_cursor_glyph(cursor_at, 0.008F, {1.0F, 0.85F, 0.2F}));
  for (const auto& d : hands) {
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
