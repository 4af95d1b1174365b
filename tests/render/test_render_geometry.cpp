// Geometry of rendered images: spheres land where the analytic projection puts them, in each eye
// and each set-up; disparity has the analytic sign and size; the workbench screen fills the image.
// The expected positions come from projections written out here (ray-plane intersection, tangent
// ratios), independent of render/stereo_math.
#include "render/scene.h"
#include "render/stereo_math.h"
#include "tests/render/render_fixture.h"

namespace sb::render::testing {
namespace {

Scene white_sphere_scene(const MeshData& sphere) {
  Scene scene;
  MeshInstance m;
  m.mesh = &sphere;
  m.style.shading = Shading::kUnlit;
  scene.meshes.push_back(m);
  return scene;
}

void expect_blob(const Blob& got, const Blob& want, const char* what) {
  EXPECT_NEAR(got.cx, want.cx, 1.0) << what;
  EXPECT_NEAR(got.cy, want.cy, 1.0) << what;
  EXPECT_NEAR(got.radius(), want.radius(), 1.0) << what;
}

TEST_F(RenderTest, WorkbenchSphereAppearsAtItsAnalyticProjectionInEachEye) {
  for (const StereoPath path : {StereoPath::kMultiview, StereoPath::kTwoPass}) {
    StereoRenderer& r = renderer(path);
    WorkbenchSetup s;
    s.head_position = {0.08F, 0.06F, 0.55F};
    const glm::vec3 centre(-0.12F, 0.04F, -0.08F);
    const MeshData sphere = make_sphere(0.07F, centre, {1, 1, 1}, 96, 48);
    const StereoImages img = r.render(white_sphere_scene(sphere), workbench_views(s));
    keep(side_by_side(img.left, img.right), "workbench_sphere");
    const glm::vec3 half(0.5F * s.ipd_m, 0, 0);
    const glm::vec3 le = s.head_position - half;
    const glm::vec3 re = s.head_position + half;
    expect_blob(lit_blob(img.left), analytic_sphere(le, centre, 0.07F, workbench_projector(le)),
                "left eye");
    expect_blob(lit_blob(img.right), analytic_sphere(re, centre, 0.07F, workbench_projector(re)),
                "right eye");
  }
}

TEST_F(RenderTest, HmdSphereAppearsAtItsAnalyticProjectionInEachEye) {
  StereoRenderer& r = renderer();
  HmdSetup s;
  s.head_position = {0.0F, 0.05F, 0.7F};
  s.fov[0] = {-0.85F, 0.65F, 0.6F, -0.7F};
  s.fov[1] = {-0.65F, 0.85F, 0.6F, -0.7F};
  const glm::vec3 centre(0.05F, 0.0F, 0.1F);
  const MeshData sphere = make_sphere(0.08F, centre, {1, 1, 1}, 96, 48);
  const StereoImages img = r.render(white_sphere_scene(sphere), hmd_views(s));
  keep(side_by_side(img.left, img.right), "hmd_sphere");
  for (int e = 0; e < 2; ++e) {
    const glm::vec3 eye = s.head_position + s.eye_offset[e];
    const Fov f = s.fov[e];
    const Projector project = [eye, f](const glm::vec3& p) {
      const glm::vec3 q = p - eye;
      const float tx = q.x / -q.z;
      const float ty = q.y / -q.z;
      return glm::vec2(
          (tx - std::tan(f.angle_left)) / (std::tan(f.angle_right) - std::tan(f.angle_left)) * kW,
          (std::tan(f.angle_up) - ty) / (std::tan(f.angle_up) - std::tan(f.angle_down)) * kH);
    };
    expect_blob(lit_blob(e == 0 ? img.left : img.right), analytic_sphere(eye, centre, 0.08F, project),
                e == 0 ? "left eye" : "right eye");
  }
}

TEST_F(RenderTest, MonitorSphereAppearsAtItsAnalyticProjectionInEachEye) {
  StereoRenderer& r = renderer();
  MonitorSetup s;
  s.camera_position = {0.0F, 0.0F, 0.9F};
  s.target = {0.0F, 0.0F, 0.0F};
  s.convergence_m = 0.9F;
  s.aspect = static_cast<float>(kW) / kH;
  const glm::vec3 centre(0.1F, -0.05F, -0.1F);
  const MeshData sphere = make_sphere(0.06F, centre, {1, 1, 1}, 96, 48);
  const StereoImages img = r.render(white_sphere_scene(sphere), monitor_views(s));
  keep(side_by_side(img.left, img.right), "monitor_sphere");
  // The convergence plane is z = 0 here: a virtual screen of the field of view's size.
  const float half_h = 0.9F * std::tan(0.5F * s.vertical_fov_rad);
  const float half_w = half_h * s.aspect;
  for (int e = 0; e < 2; ++e) {
    const glm::vec3 eye = s.camera_position + glm::vec3((e == 0 ? -0.5F : 0.5F) * s.eye_separation_m, 0, 0);
    const Projector project = [eye, half_w, half_h](const glm::vec3& p) {
      const float t = eye.z / (eye.z - p.z);
      const glm::vec3 hit = eye + t * (p - eye);
      return glm::vec2((hit.x + half_w) / (2 * half_w) * kW, (half_h - hit.y) / (2 * half_h) * kH);
    };
    expect_blob(lit_blob(e == 0 ? img.left : img.right), analytic_sphere(eye, centre, 0.06F, project),
                e == 0 ? "left eye" : "right eye");
  }
}

TEST_F(RenderTest, WorkbenchDisparityIsZeroOnScreenUncrossedBehindCrossedInFront) {
  StereoRenderer& r = renderer();
  WorkbenchSetup s;
  s.head_position = {0.0F, 0.0F, 0.6F};
  const StereoViews views = workbench_views(s);
  const float px_per_m = kW / 1.0F;
  struct Case {
    float z;
    const char* what;
  };
  for (const Case c : {Case{0.0F, "on the screen"}, Case{-0.3F, "behind"}, Case{0.2F, "in front"}}) {
    const glm::vec3 centre(0.0F, 0.0F, c.z);
    const MeshData sphere = make_sphere(0.03F, centre, {1, 1, 1}, 64, 32);
    const StereoImages img = r.render(white_sphere_scene(sphere), views);
    const Blob l = lit_blob(img.left);
    const Blob rr = lit_blob(img.right);
    // Similar triangles: on the screen, disparity = ipd * depth behind / (head distance + depth).
    const float depth = -c.z;
    const double want = s.ipd_m * depth / (0.6F + depth) * px_per_m;
    EXPECT_NEAR(rr.cx - l.cx, want, 1.0) << c.what;
    if (c.z < 0) {
      EXPECT_GT(rr.cx - l.cx, 2.0) << "uncrossed " << c.what;
    }
    if (c.z > 0) {
      EXPECT_LT(rr.cx - l.cx, -2.0) << "crossed " << c.what;
    }
    // Size: the sphere's image radius is about r * (head distance / eye distance) on the screen.
    const double size_want = 0.03 * 0.6 / (0.6 - double(c.z)) * double(px_per_m);
    EXPECT_NEAR(l.radius(), size_want, 1.0) << c.what;
    EXPECT_NEAR(rr.radius(), size_want, 1.0) << c.what;
  }
}

TEST_F(RenderTest, WorkbenchScreenRectangleFillsTheImageExactly) {
  StereoRenderer& r = renderer();
  WorkbenchSetup s;
  s.head_position = {0.25F, -0.1F, 0.45F};  // far off-centre: a strongly asymmetric frustum
  MeshData quad;
  auto add = [&](const glm::vec3& p) {
    quad.positions.push_back(p.x);
    quad.positions.push_back(p.y);
    quad.positions.push_back(p.z);
  };
  add(s.screen.lower_left);
  add(s.screen.lower_right);
  add(s.screen.upper_right());
  add(s.screen.upper_left);
  quad.indices = {0, 1, 2, 0, 2, 3};
  quad.colors.assign(12, 1.0F);
  compute_vertex_normals(quad);
  Scene scene;
  scene.meshes.push_back({&quad, glm::mat4(1.0F), {Shading::kUnlit}});
  const StereoImages img = r.render(scene, workbench_views(s));
  EXPECT_EQ(lit_blob(img.left).count, kW * kH);
  EXPECT_EQ(lit_blob(img.right).count, kW * kH);
  // Shrunk by 5% about its centre it leaves a dark border in every eye.
  const glm::mat4 shrink = glm::scale(glm::mat4(1.0F), glm::vec3(0.95F, 0.95F, 1.0F));
  scene.meshes[0].model = shrink;
  const StereoImages img2 = r.render(scene, workbench_views(s));
  for (const Image* im : {&img2.left, &img2.right}) {
    EXPECT_LT(lit_blob(*im).count, 0.95 * kW * kH);
    EXPECT_EQ(im->pixel(0, 0)[0], 0);
    EXPECT_EQ(im->pixel(kW - 1, kH - 1)[0], 0);
    EXPECT_EQ(im->pixel(kW / 2, kH / 2)[0], 255);
  }
}

}  // namespace
}  // namespace sb::render::testing
