// app/render_support.h make_views: the workbench's default screen takes the image's aspect (a
// circle on the screen is a circle in the image at any image size); a screen from a view file is
// the physical one and is kept.
#include <filesystem>
#include <fstream>
#include <optional>

#include <gtest/gtest.h>

#include "app/live_session.h"
#include "app/render_support.h"
#include "app/sketch_session.h"
#include "app/sketch_view.h"
#include "cli_runner.h"
#include "haptics/sim/hand_postures.h"
#include "modeling/mesh/primitives.h"

namespace sb::app {
namespace {

// Clip-space position (x, y after the perspective divide) of a world point.
glm::vec2 ndc(const render::EyeView& eye, const glm::vec3& p) {
  const glm::vec4 c = eye.view_proj() * glm::vec4(p, 1.0F);
  return {c.x / c.w, c.y / c.w};
}

TEST(MakeViews, TheDefaultWorkbenchScreenHasTheImagesAspect) {
  for (const float aspect : {1.0F, 4.0F / 3.0F, 16.0F / 9.0F, 2.0F}) {
    const render::StereoViews v = make_views(ViewOptions{}, aspect);
    // Points 10 cm right of and above the screen's centre (on the screen plane, so every eye
    // sees them where they are on the screen).
    const glm::vec2 o = ndc(v.mono, {0.0F, 0.0F, 0.0F});
    const glm::vec2 r = ndc(v.mono, {0.1F, 0.0F, 0.0F});
    const glm::vec2 u = ndc(v.mono, {0.0F, 0.1F, 0.0F});
    // In pixels of an image H high and aspect * H wide: dx = ndc_x * aspect * H / 2.
    const float dx_px = std::abs(r.x - o.x) * aspect;
    const float dy_px = std::abs(u.y - o.y);
    EXPECT_NEAR(dx_px / dy_px, 1.0F, 1e-4F) << "aspect " << aspect;
  }
}

TEST(MakeViews, AScreenFromAViewFileIsKept) {
  const std::string dir = sb::testing::fresh_dir("make_views_screen");
  const std::string path = dir + "/view.json";
  std::ofstream(path) << R"({"format": "sculptbench-view", "version": 1, "setup": "workbench", "screen": {"lower_left": [-0.5, -0.3, 0],
      "lower_right": [0.5, -0.3, 0], "upper_left": [-0.5, 0.3, 0]}})";
  ViewOptions o;
  o.view_file = path;
  const render::StereoViews v = make_views(o, 2.0F);  // not the screen's 5:3: stretched, kept
  EXPECT_NEAR(ndc(v.mono, {0.5F, 0.0F, 0.0F}).x, 1.0F, 1e-4F);   // the right edge at the image's
  EXPECT_NEAR(std::abs(ndc(v.mono, {0.0F, 0.3F, 0.0F}).y), 1.0F, 1e-4F);  // and top edge
}

// Live mode: both hands at their start pose (relaxed, index fingertips at the kLiveStart* points)
// lie inside both eyes' views of the window `sculptbench run` opens (1280 x 480, side by side).
// The simulated workstation's own rest pose (fingertips 0.2 m to each side, 0.2 m out) does not.
TEST(LiveStart, BothHandsAreInsideTheView) {
  const render::StereoViews views = make_views(ViewOptions{}, 640.0F / 480.0F);
  haptics::sim::PostureShape relaxed;
  ASSERT_TRUE(haptics::sim::named_posture("relaxed", relaxed));
  auto outside = [&](double x, double y, double z) {
    SketchViewHands hands;
    for (int h = 0; h < haptics::kHands; ++h) {
      hands.tracked[h] = true;
      hands.T_world_hand[h].translation() =
          Eigen::Vector3d(h == haptics::kLeftHand ? -x : x, y, z);
      hands.angles_rad[h] = haptics::sim::posture_angles(relaxed);
    }
    SketchView view;
    const render::Scene& scene = view.scene(nullptr, hands, {});
    std::size_t out = 0;
    std::size_t vertices = 0;
    for (const auto& m : scene.meshes) {
      for (std::size_t i = 0; i < m.mesh->vertex_count(); ++i) {
        const glm::vec3 p(m.mesh->positions[3 * i], m.mesh->positions[3 * i + 1],
                          m.mesh->positions[3 * i + 2]);
        const glm::vec3 w = glm::vec3(m.model * glm::vec4(p, 1.0F));
        for (const render::EyeView* eye : {&views.eye[0], &views.eye[1]}) {
          const glm::vec2 q = ndc(*eye, w);
          out += std::abs(q.x) > 1.0F || std::abs(q.y) > 1.0F ? 1 : 0;
        }
        ++vertices;
      }
    }
    EXPECT_GT(vertices, 100U);
    return out;
  };
  EXPECT_EQ(outside(kLiveStartXM, kLiveStartYM, kLiveStartZM), 0U);
  EXPECT_GT(outside(0.2, 0.0, 0.2), 0U);  // the workstation's rest pose
}

// A frame of the animation at another time shows the timeline's marker at that time, not at the
// tool's own (the marker of every frame of the teddy's wave sat at its end, 1.8 s).
TEST(SketchViewTimeline, TheMarkerShowsTheFramesTime) {
  SketchToolSpec spec;
  spec.timeline.present = true;
  spec.timeline.start_m = {0.0, 0.0, 0.0};
  spec.timeline.end_m = {0.2, 0.0, 0.0};
  spec.timeline.duration_s = 2.0;
  const SketchTool tool(spec);
  const auto marker_x = [&](std::optional<double> t) {
    SketchView view;
    view.timeline_s = t;
    const render::Scene& scene = view.scene(&tool, SketchViewHands{}, {});
    EXPECT_EQ(scene.points.size(), 1U);
    EXPECT_EQ(scene.points.empty() ? 0U : scene.points[0].positions.size(), 3U);  // the marker
    return scene.points.empty() || scene.points[0].positions.empty() ? -1.0F
                                                                     : scene.points[0].positions[0];
  };
  EXPECT_NEAR(marker_x(std::nullopt), 0.2F * static_cast<float>(tool.timeline_time_s() / 2.0),
              1e-6F);
  EXPECT_NEAR(marker_x(0.5), 0.05F, 1e-6F);
  EXPECT_NEAR(marker_x(1.5), 0.15F, 1e-6F);
  EXPECT_NEAR(marker_x(9.0), 0.2F, 1e-6F);  // clamped to the bar's end
}

// The mesh's own normals when asked (a field's gradient, a file's), else the faces' average.
TEST(ToRenderMesh, TakesTheMeshsNormalsOnlyWhenAsked) {
  auto mesh = modeling::make_icosphere(0.2, 1);
  for (const auto v : mesh.vertices()) {
    mesh.set_normal(v, OpenMesh::Vec3d(0.0, 0.0, 1.0));
  }
  const render::MeshData own = to_render_mesh(mesh, kClayColor, RenderNormals::kMesh);
  const render::MeshData faces = to_render_mesh(mesh);
  ASSERT_EQ(own.normals.size(), 3 * mesh.n_vertices());
  ASSERT_EQ(faces.normals.size(), own.normals.size());
  int differ = 0;
  for (std::size_t i = 0; i < mesh.n_vertices(); ++i) {
    EXPECT_EQ(own.normals[3 * i + 2], 1.0F);
    differ += faces.normals[3 * i + 2] < 0.9F ? 1 : 0;
  }
  EXPECT_GT(differ, 0);  // the sphere's faces point every way
}

}  // namespace
}  // namespace sb::app
