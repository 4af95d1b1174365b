// Streaming: a mesh that changes size and topology every frame (one sphere, two, a smaller one,
// none) renders each frame correctly through the ring buffers, with no stale geometry from an
// earlier, larger frame and without rebuilding the renderer.
#include "render/scene.h"
#include "tests/render/render_fixture.h"

namespace sb::render::testing {
namespace {

struct Ball {
  glm::vec3 centre;
  float radius;
  int segments;
};

MeshData merge(const std::vector<Ball>& balls) {
  MeshData out;
  for (const Ball& b : balls) {
    const MeshData s = make_sphere(b.radius, b.centre, {1, 1, 1}, b.segments, b.segments / 2);
    const auto base = static_cast<std::uint32_t>(out.vertex_count());
    out.positions.insert(out.positions.end(), s.positions.begin(), s.positions.end());
    out.normals.insert(out.normals.end(), s.normals.begin(), s.normals.end());
    out.colors.insert(out.colors.end(), s.colors.begin(), s.colors.end());
    for (const std::uint32_t i : s.indices) out.indices.push_back(base + i);
  }
  return out;
}

TEST_F(RenderTest, MeshChangingSizeAndTopologyEveryFrameRendersEachFrameCorrectly) {
  StereoRenderer& r = renderer();
  WorkbenchSetup s;
  s.head_position = {0.0F, 0.0F, 0.6F};
  const StereoViews views = workbench_views(s);
  const glm::vec3 half(0.5F * s.ipd_m, 0, 0);
  const std::vector<std::vector<Ball>> frames = {
      {{{-0.25F, 0.0F, 0.0F}, 0.05F, 48}},
      {{{-0.25F, 0.02F, -0.05F}, 0.09F, 200}, {{0.22F, 0.05F, -0.1F}, 0.04F, 32}},
      {{{0.2F, -0.05F, 0.1F}, 0.03F, 24}},
      {{{-0.22F, 0.0F, 0.05F}, 0.06F, 64}, {{0.25F, -0.05F, 0.0F}, 0.07F, 96}},
      {},
      {{{-0.2F, 0.1F, 0.0F}, 0.05F, 48}},
  };
  int reallocations_seen = 0;
  for (std::size_t f = 0; f < frames.size(); ++f) {
    const MeshData mesh = merge(frames[f]);
    Scene scene;
    if (!frames[f].empty()) {
      MeshInstance m;
      m.mesh = &mesh;
      m.style.shading = Shading::kUnlit;
      scene.meshes.push_back(m);
    }
    const StereoImages img = r.render(scene, views);
    EXPECT_EQ(r.last_frame().triangles, mesh.triangle_count()) << "frame " << f;
    reallocations_seen = r.last_frame().buffer_reallocations;
    for (int e = 0; e < 2; ++e) {
      const Image& im = e == 0 ? img.left : img.right;
      const glm::vec3 eye = s.head_position + (e == 0 ? -half : half);
      // Each ball in its own half of the image; a half without a ball must be empty.
      Blob halves[2] = {lit_blob(im, 60, 0, kW / 2), lit_blob(im, 60, kW / 2, kW)};
      bool used[2] = {false, false};
      for (const Ball& b : frames[f]) {
        const int side = b.centre.x < 0 ? 0 : 1;
        used[side] = true;
        const Blob want = analytic_sphere(eye, b.centre, b.radius, workbench_projector(eye));
        EXPECT_NEAR(halves[side].cx, want.cx, 1.0) << "frame " << f << " eye " << e;
        EXPECT_NEAR(halves[side].cy, want.cy, 1.0) << "frame " << f << " eye " << e;
        EXPECT_NEAR(halves[side].radius(), want.radius(), 1.0) << "frame " << f << " eye " << e;
      }
      for (int side = 0; side < 2; ++side) {
        if (!used[side]) {
          EXPECT_EQ(halves[side].count, 0.0) << "stale geometry in frame " << f << " eye " << e;
        }
      }
    }
  }
  // The 200-segment frame outgrew the initial ring buffers: they grew instead of failing.
  EXPECT_GT(reallocations_seen, 0);
}

TEST_F(RenderTest, InvalidMeshIsRejectedWithTheArrayNamed) {
  StereoRenderer& r = renderer();
  MeshData bad = make_sphere(0.1F, {0, 0, 0}, {1, 1, 1}, 16, 8);
  bad.indices.push_back(100000);
  bad.indices.push_back(0);
  bad.indices.push_back(1);
  Scene scene;
  scene.meshes.push_back({&bad, glm::mat4(1.0F), {}});
  try {
    r.render(scene, workbench_views(WorkbenchSetup{}));
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("indices"), std::string::npos) << e.what();
  }
  // The renderer is still usable afterwards.
  const MeshData good = make_sphere(0.1F, {0, 0, 0}, {1, 1, 1}, 32, 16);
  scene.meshes[0].mesh = &good;
  EXPECT_GT(lit_blob(r.render(scene, workbench_views(WorkbenchSetup{})).left).count, 100.0);
}

}  // namespace
}  // namespace sb::render::testing
