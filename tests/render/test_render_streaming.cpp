// Streaming: a mesh that changes size and topology every frame (one sphere, two, a smaller one,
// none) renders each frame correctly through the ring buffers, with no stale geometry from an
// earlier, larger frame and without rebuilding the renderer; a tracked mesh (MeshData::revision)
// is copied only where it changed and renders exactly as if it had been copied whole.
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

// Moves vertices [first, first + count) of a lat-long sphere (whose vertices are stored ring by
// ring, so a contiguous range is a band) outward by `push_m`.
void push_band(MeshData& m, std::uint32_t first, std::uint32_t count, float push_m) {
  for (std::uint32_t v = first; v < first + count && v < m.vertex_count(); ++v) {
    for (int c = 0; c < 3; ++c) {
      m.positions[3 * v + c] += push_m * m.normals[3 * v + c];
    }
  }
}

// Renders the same mesh untracked (revision 0, copied whole) in a second renderer.
StereoImages reference(StereoRenderer& fresh, const MeshData& mesh, const StereoViews& views) {
  MeshData copy = mesh;
  copy.revision = 0;
  copy.changes.clear();
  Scene scene;
  scene.meshes.push_back({&copy, glm::mat4(1.0F), {}});
  return fresh.render(scene, views);
}

void expect_same(const StereoImages& a, const StereoImages& b, int frame) {
  for (int e = 0; e < 2; ++e) {
    const Difference d = difference(e == 0 ? a.left : a.right, e == 0 ? b.left : b.right, 0);
    EXPECT_EQ(d.max_channel, 0) << "frame " << frame << " eye " << e;
  }
}

// A tracked sphere of 96 x 48 segments (rings of 97 vertices), marked changed, alone in a scene.
struct TrackedSphere {
  MeshData mesh = make_sphere(0.12F, {0, 0, 0}, {0.8F, 0.7F, 0.6F}, 96, 48);
  Scene scene;
  TrackedSphere() {
    mark_changed(mesh);
    scene.meshes.push_back({&mesh, glm::mat4(1.0F), {}});
  }
  TrackedSphere(const TrackedSphere&) = delete;  // the scene points at the mesh
  TrackedSphere& operator=(const TrackedSphere&) = delete;
};

TEST_F(RenderTest, TrackedMeshIsCopiedOnlyWhereItChangedAndStillRendersExactly) {
  StereoRenderer& r = renderer();
  StereoRenderer& fresh = renderer();
  const StereoViews views = workbench_views(WorkbenchSetup{});
  TrackedSphere sphere;
  MeshData& mesh = sphere.mesh;
  const Scene& scene = sphere.scene;
  const std::size_t n = mesh.vertex_count();
  const std::size_t index_bytes = mesh.indices.size() * sizeof(std::uint32_t);

  // First use of each of the two frame slots: everything is copied.
  expect_same(r.render(scene, views), reference(fresh, mesh, views), 0);
  const std::size_t full = r.last_frame().bytes_streamed;
  ASSERT_GT(full, index_bytes);
  const std::size_t vertex_bytes = (full - index_bytes) / n;
  r.render(scene, views);
  EXPECT_EQ(r.last_frame().bytes_streamed, full);

  // Unchanged: nothing copied, same image.
  expect_same(r.render(scene, views), reference(fresh, mesh, views), 1);
  EXPECT_EQ(r.last_frame().bytes_streamed, 0U);
  EXPECT_EQ(r.last_frame().meshes_reused, 1);

  // A different band edited every frame: each slot copies the edits since it last held the mesh
  // (its own frame's and the one before, which went to the other slot), nothing else.
  const std::uint32_t band = 97 * 3;  // three rings of 97 vertices
  std::uint32_t previous_first = 0;
  for (int f = 0; f < 6; ++f) {
    const auto first = static_cast<std::uint32_t>(97 * (6 + 5 * f));
    push_band(mesh, first, band, 0.01F);
    mark_changed(mesh, first, band, /*indices_changed=*/false);
    expect_same(r.render(scene, views), reference(fresh, mesh, views), 2 + f);
    const std::size_t bytes = r.last_frame().bytes_streamed;
    if (f == 0) {
      EXPECT_EQ(bytes, band * vertex_bytes) << "frame " << f;
    } else {
      // Two bands 5 rings apart: each band, not the rings between them.
      EXPECT_EQ(bytes, 2 * band * vertex_bytes) << "frame " << f;
      EXPECT_LT(bytes, (first + band - previous_first) * vertex_bytes) << "frame " << f;
    }
    EXPECT_LT(bytes, full / 5) << "frame " << f;
    previous_first = first;
  }
}

TEST_F(RenderTest, RunsOfVerticesAndIndicesAreCopiedAloneAndTheImageIsExact) {
  StereoRenderer& r = renderer();
  StereoRenderer& fresh = renderer();
  const StereoViews views = workbench_views(WorkbenchSetup{});
  TrackedSphere sphere;
  MeshData& mesh = sphere.mesh;
  const Scene& scene = sphere.scene;
  r.render(scene, views);
  r.render(scene, views);
  // Two bands pushed out and, in two runs of the index array, triangles turned into degenerate
  // ones (holes), as an editor that rewrites a few faces in place reports them.
  for (int f = 0; f < 2; ++f) {
    const auto a = static_cast<std::uint32_t>(97 * (8 + 20 * f));
    push_band(mesh, a, 97, 0.01F);
    push_band(mesh, a + 97 * 10, 97, -0.01F);
    const auto t0 = static_cast<std::uint32_t>(3 * (96 * 2 * (10 + 15 * f)));
    for (std::uint32_t k = t0; k < t0 + 3 * 40; ++k) {
      mesh.indices[k] = mesh.indices[t0];
    }
    const std::uint32_t t1 = t0 + 3 * 96 * 2 * 5;
    for (std::uint32_t k = t1; k < t1 + 3 * 12; ++k) {
      mesh.indices[k] = mesh.indices[t1];
    }
    mark_changed(mesh, {{a, 97}, {a + 97 * 10, 97}}, {{t0, 3 * 40}, {t1, 3 * 12}});
    expect_same(r.render(scene, views), reference(fresh, mesh, views), f);
    if (f == 1) {  // the slot last saw frame 0's state before its edits: both frames' runs
      EXPECT_EQ(r.last_frame().vertices_copied, 4U * 97U);
      EXPECT_EQ(r.last_frame().indices_copied, 2U * 3U * (40U + 12U));
    } else {
      EXPECT_EQ(r.last_frame().vertices_copied, 2U * 97U);
      EXPECT_EQ(r.last_frame().indices_copied, 3U * (40U + 12U));
    }
  }
  // A run naming an index out of range is refused with the array named.
  mesh.indices[5] = static_cast<std::uint32_t>(mesh.vertex_count());
  mark_changed(mesh, {}, {{3, 3}});
  try {
    r.render(scene, views);
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("indices"), std::string::npos) << e.what();
  }
}

TEST_F(RenderTest, TrackedMeshGrowingOrEditedTooOftenIsStillCopiedCorrectly) {
  StereoRenderer& r = renderer();
  StereoRenderer& fresh = renderer();
  const StereoViews views = workbench_views(WorkbenchSetup{});
  MeshData mesh = make_sphere(0.1F, {-0.15F, 0, 0}, {0.8F, 0.7F, 0.6F}, 64, 32);
  mark_changed(mesh);
  const MeshData glyph = make_box({0.02F, 0.02F, 0.02F}, {0.3F, 0.1F, 0}, {0.2F, 0.9F, 0.3F});
  Scene scene;
  scene.meshes.push_back({&mesh, glm::mat4(1.0F), {}});
  scene.meshes.push_back({&glyph, glm::mat4(1.0F), {}});  // untracked, after the mesh in the ring
  r.render(scene, views);
  r.render(scene, views);

  // Topology change: a second ball appended (new vertices and indices), recorded as such.
  const MeshData extra = make_sphere(0.05F, {0.15F, 0.05F, 0.02F}, {0.3F, 0.4F, 0.9F}, 32, 16);
  const auto base = static_cast<std::uint32_t>(mesh.vertex_count());
  mesh.positions.insert(mesh.positions.end(), extra.positions.begin(), extra.positions.end());
  mesh.normals.insert(mesh.normals.end(), extra.normals.begin(), extra.normals.end());
  mesh.colors.insert(mesh.colors.end(), extra.colors.begin(), extra.colors.end());
  mesh.scalars.insert(mesh.scalars.end(), extra.scalars.begin(), extra.scalars.end());
  for (const std::uint32_t i : extra.indices) mesh.indices.push_back(base + i);
  mark_changed(mesh, base, static_cast<std::uint32_t>(extra.vertex_count()), true);
  for (int f = 0; f < 2; ++f) {  // both slots
    const StereoImages got = r.render(scene, views);
    // The original vertices stay where they were; the new ones and the indices are copied
    // (and the untracked glyph).
    EXPECT_EQ(r.last_frame().vertices_copied, extra.vertex_count() + glyph.vertex_count());
    EXPECT_EQ(r.last_frame().indices_copied, mesh.indices.size() + glyph.indices.size());
    MeshData copy = mesh;
    copy.revision = 0;
    Scene ref;
    ref.meshes.push_back({&copy, glm::mat4(1.0F), {}});
    ref.meshes.push_back({&glyph, glm::mat4(1.0F), {}});
    expect_same(got, fresh.render(ref, views), f);
  }

  // More edits between two frames than the mesh remembers: the chain back to what the slot
  // holds is gone, so the whole mesh is copied, and the image is still exact.
  for (std::size_t k = 0; k < kMaxMeshChanges + 2; ++k) {
    const auto first = static_cast<std::uint32_t>(65 * (4 + 2 * k));
    push_band(mesh, first, 65, 0.004F);
    mark_changed(mesh, first, 65, false);
  }
  const StereoImages got = r.render(scene, views);
  EXPECT_EQ(r.last_frame().vertices_copied, mesh.vertex_count() + glyph.vertex_count());
  MeshData copy = mesh;
  copy.revision = 0;
  Scene ref;
  ref.meshes.push_back({&copy, glm::mat4(1.0F), {}});
  ref.meshes.push_back({&glyph, glm::mat4(1.0F), {}});
  expect_same(got, fresh.render(ref, views), 9);
}

}  // namespace
}  // namespace sb::render::testing
