// Stereo paths, shading modes, output packings, overlays, lines and points, each against a
// reference built in code (a CPU ray-cast of the same sphere with the same shading formulas, or
// the exact property a packing must have), with explicit tolerances.
#include <algorithm>
#include <array>
#include <cstring>
#include <limits>
#include <map>

#include <glm/gtc/matrix_transform.hpp>

#include "render/scene.h"
#include "render/stereo_math.h"
#include "render/text_overlay.h"
#include "tests/render/render_fixture.h"

namespace sb::render::testing {
namespace {

const glm::vec3 kCentre(0.0F, 0.0F, 0.0F);
constexpr float kRadius = 0.2F;

WorkbenchSetup centred_head() {
  WorkbenchSetup s;
  s.head_position = {0.03F, 0.04F, 0.7F};
  return s;
}

Scene sphere_scene(const MeshData& sphere, Shading shading) {
  Scene scene;
  MeshInstance m;
  m.mesh = &sphere;
  m.style.shading = shading;
  m.style.scalar_min = -1.0F;
  m.style.scalar_max = 1.0F;
  scene.meshes.push_back(m);
  scene.clear_color = {0.1F, 0.1F, 0.1F, 1.0F};
  return scene;
}

glm::vec3 pseudo_colour(float t) {
  t = std::clamp(t, 0.0F, 1.0F);
  return glm::clamp(glm::vec3(1.5F - std::abs(4.0F * t - 3.0F), 1.5F - std::abs(4.0F * t - 2.0F),
                              1.5F - std::abs(4.0F * t - 1.0F)),
                    0.0F, 1.0F);
}

// The same formulas as shaders/scene.frag, on the exact sphere.
glm::vec3 shade(Shading mode, glm::vec3 n, const glm::vec3& v, const glm::vec3& light,
                const glm::vec3& colour, float scalar, const MeshStyle& style) {
  if (mode == Shading::kUnlit) return colour;
  if (glm::dot(n, v) < 0.0F) n = -n;
  if (mode == Shading::kNormals) return n * 0.5F + 0.5F;
  if (mode == Shading::kZebra) {
    const glm::vec3 r = glm::reflect(-v, n);
    const float t = std::acos(std::clamp(r.y, -1.0F, 1.0F)) / 3.14159265F * style.zebra_stripes;
    return glm::vec3(t - std::floor(t) >= 0.5F ? 1.0F : 0.0F);
  }
  glm::vec3 base = colour;
  if (mode == Shading::kScalar) {
    base = pseudo_colour((scalar - style.scalar_min) / (style.scalar_max - style.scalar_min));
  }
  const glm::vec3 l = glm::normalize(light);
  const float diffuse = std::max(glm::dot(n, l), 0.0F);
  const glm::vec3 h = glm::normalize(l + v);
  const float specular = std::pow(std::max(glm::dot(n, h), 0.0F), 48.0F);
  return glm::clamp(base * (0.25F + 0.75F * diffuse) + glm::vec3(0.25F * specular), 0.0F, 1.0F);
}

Image ray_cast_reference(const EyeView& eye, const Scene& scene, const glm::vec3& colour) {
  Image img(kW, kH);
  const glm::mat4 inv = glm::inverse(eye.view_proj());
  const MeshStyle& style = scene.meshes[0].style;
  for (int y = 0; y < kH; ++y) {
    for (int x = 0; x < kW; ++x) {
      const float nx = 2.0F * (x + 0.5F) / kW - 1.0F;
      const float ny = 2.0F * (y + 0.5F) / kH - 1.0F;
      glm::vec4 a = inv * glm::vec4(nx, ny, 0.0F, 1.0F);
      glm::vec4 b = inv * glm::vec4(nx, ny, 1.0F, 1.0F);
      const glm::vec3 o = glm::vec3(a) / a.w;
      const glm::vec3 d = glm::normalize(glm::vec3(b) / b.w - o);
      const glm::vec3 oc = o - kCentre;
      const float bb = glm::dot(oc, d);
      const float disc = bb * bb - (glm::dot(oc, oc) - kRadius * kRadius);
      glm::vec3 c = glm::vec3(scene.clear_color);
      if (disc >= 0.0F) {
        const glm::vec3 p = o + d * (-bb - std::sqrt(disc));
        const glm::vec3 n = (p - kCentre) / kRadius;
        c = shade(style.shading, n, glm::normalize(eye.position - p), scene.light_direction,
                  colour, n.y, style);
      }
      std::uint8_t* px = img.pixel(x, y);
      for (int k = 0; k < 3; ++k) px[k] = static_cast<std::uint8_t>(std::lround(c[k] * 255.0F));
      px[3] = 255;
    }
  }
  return img;
}

struct ShadingCase {
  Shading shading;
  const char* name;
  int tolerance;             // per-channel, out of 255
  double max_fraction;       // of pixels beyond tolerance (silhouette, tessellation, stripe edges)
};

TEST_F(RenderTest, EachShadingModeMatchesARayCastReference) {
  StereoRenderer& r = renderer();
  const glm::vec3 colour(0.9F, 0.55F, 0.2F);
  const MeshData sphere = make_sphere(kRadius, kCentre, colour, 128, 64);
  const StereoViews views = workbench_views(centred_head());
  for (const ShadingCase c : {ShadingCase{Shading::kPhong, "phong", 10, 0.02},
                              ShadingCase{Shading::kNormals, "normals", 6, 0.02},
                              ShadingCase{Shading::kScalar, "scalar", 10, 0.02},
                              ShadingCase{Shading::kZebra, "zebra", 10, 0.06},
                              ShadingCase{Shading::kUnlit, "unlit", 2, 0.02}}) {
    const Scene scene = sphere_scene(sphere, c.shading);
    const StereoImages img = r.render(scene, views);
    for (int e = 0; e < 2; ++e) {
      const Image& got = e == 0 ? img.left : img.right;
      const Image want = ray_cast_reference(views.eye[e], scene, colour);
      const Difference d = difference(got, want, c.tolerance);
      EXPECT_LT(d.fraction_differing, c.max_fraction) << c.name << " eye " << e;
      if (e == 0) {
        keep(side_by_side(got, want), std::string("shading_") + c.name);
      }
    }
  }
  // The modes really differ from one another (a broken mode switch would make them equal).
  const Image phong = r.render(sphere_scene(sphere, Shading::kPhong), views).left;
  const Image zebra = r.render(sphere_scene(sphere, Shading::kZebra), views).left;
  EXPECT_GT(difference(phong, zebra, 30).fraction_differing, 0.2);
}

TEST_F(RenderTest, MultiviewAndTwoPassGiveTheSameImages) {
  ASSERT_TRUE(context_->features().multiview) << "lavapipe offers VK_KHR_multiview";
  StereoRenderer& mv = renderer(StereoPath::kMultiview);
  StereoRenderer& tp = renderer(StereoPath::kTwoPass);
  EXPECT_TRUE(mv.multiview());
  EXPECT_FALSE(tp.multiview());
  const MeshData sphere = make_sphere(kRadius, kCentre, {0.3F, 0.8F, 0.4F}, 64, 32);
  const MeshData box = make_box({0.1F, 0.05F, 0.08F}, {0.25F, -0.1F, 0.1F}, {0.8F, 0.3F, 0.3F});
  Scene scene = sphere_scene(sphere, Shading::kPhong);
  scene.meshes[0].style.wireframe = true;
  scene.meshes.push_back({&box, glm::mat4(1.0F), {Shading::kZebra}});
  scene.texts.push_back({"MODE: PUSH", {10, 10}, 2.0F, {1, 1, 0}, 4.0F});
  const StereoViews views = workbench_views(centred_head());
  const StereoImages a = mv.render(scene, views);
  const StereoImages b = tp.render(scene, views);
  EXPECT_EQ(mv.last_frame().passes, 1);
  EXPECT_EQ(tp.last_frame().passes, 2);
  for (int e = 0; e < 2; ++e) {
    const Difference d = difference(e == 0 ? a.left : a.right, e == 0 ? b.left : b.right, 2);
    EXPECT_LE(d.fraction_differing, 0.001) << "eye " << e;
  }
  // The eyes themselves differ (the scene is not at zero parallax everywhere).
  EXPECT_GT(difference(a.left, a.right, 10).fraction_differing, 0.01);
}

// Seen from above and close, the sphere runs past the bottom of the image, so its draw clips.
// lavapipe's multiview pass then loses the draw's first triangles (the top cap) in the second
// eye, which showed the inside of the sphere there (1208 pixels differed from two passes, and 617
// in the first eye). The automatic path takes two passes on that driver and draws what the
// two-pass path draws.
TEST_F(RenderTest, TheAutomaticPathDrawsAClippedModelAsTwoPassesDo) {
  StereoRenderer& automatic = renderer(StereoPath::kAuto);
  StereoRenderer& tp = renderer(StereoPath::kTwoPass);
  if (context_->features().multiview_drops_clipped_draws) {
    EXPECT_FALSE(automatic.multiview());
  }
  MeshData sphere = make_sphere(kRadius, kCentre, {0.3F, 0.8F, 0.4F}, 12, 6);
  // Without the cap's zero-area triangles the first triangle drawn is a visible one.
  const auto position = [&](std::uint32_t i) {
    return glm::vec3(sphere.positions[3 * i], sphere.positions[3 * i + 1],
                     sphere.positions[3 * i + 2]);
  };
  std::vector<std::uint32_t> kept;
  for (std::size_t t = 0; t < sphere.triangle_count(); ++t) {
    const std::uint32_t* q = &sphere.indices[3 * t];
    const glm::vec3 p0 = position(q[0]);
    if (glm::length(glm::cross(position(q[1]) - p0, position(q[2]) - p0)) > 1e-9F) {
      kept.insert(kept.end(), q, q + 3);
    }
  }
  ASSERT_EQ(kept.size(), 3U * 120U);
  sphere.indices = kept;
  const Scene scene = sphere_scene(sphere, Shading::kNormals);
  WorkbenchSetup setup;
  setup.head_position = {0.0F, 0.45F, 0.4F};
  const StereoViews views = workbench_views(setup);
  const StereoImages a = automatic.render(scene, views);
  const StereoImages b = tp.render(scene, views);
  keep(side_by_side(a.right, b.right), "clipped_draw_right_eye");
  for (int e = 0; e < 2; ++e) {
    const Difference d = difference(e == 0 ? a.left : a.right, e == 0 ? b.left : b.right, 2);
    EXPECT_EQ(d.fraction_differing, 0.0) << "eye " << e;
  }
}

// An overlay line longer than the image is cut on the CPU: in the multiview pass its first glyph
// had vanished from the second eye whenever the GPU had to clip it (lavapipe), 44 pixels of a
// "p" in a 480 pixel wide image. Both eyes show the same text, on both paths.
TEST_F(RenderTest, AnOverlayLineRunningPastTheEdgeIsTheSameInBothEyes) {
  const MeshData sphere = make_sphere(kRadius, kCentre, {0.3F, 0.8F, 0.4F}, 32, 16);
  Scene scene = sphere_scene(sphere, Shading::kPhong);
  scene.meshes.clear();  // the text alone: the eyes' images must be equal
  scene.texts.push_back(
      {"pull a nose, push eye sockets and drill the eyes; and some more words past the edge",
       {8, 8},
       1.5F,
       {1, 0.9F, 0.3F},
       0.0F});
  const StereoViews views = workbench_views(centred_head());
  for (const StereoPath path : {StereoPath::kMultiview, StereoPath::kTwoPass}) {
    const StereoImages img = renderer(path).render(scene, views);
    EXPECT_EQ(difference(img.left, img.right, 0).fraction_differing, 0.0)
        << (path == StereoPath::kMultiview ? "multiview" : "two passes");
    EXPECT_GT(difference(img.left, Image(img.left.width, img.left.height), 10).fraction_differing,
              0.01);  // the text is drawn
  }
}

// Text the font cannot draw: a tab is spaces, a letter beyond ASCII a question mark (they drew
// fragments of other glyphs, or nothing at all); quads are cut to the image.
TEST(TextQuads, TabsAndLettersBeyondAsciiAndClipping) {
  const auto quads = [](const char* s) { return text_quads({s, {0, 0}, 1.0F, {1, 1, 1}, 0.0F}); };
  EXPECT_EQ(quads("a\tb").positions, quads("a   b").positions);
  EXPECT_EQ(quads("Gr\xc3\xb6\xc3\x9f"
                  "e")
                .positions,
            quads("Gr??e").positions);
  EXPECT_EQ(quads("a\x01"
                  "b")
                .positions,
            quads("ab").positions);
  const TextQuads long_line = quads("mmmmmmmmmmmmmmmmmmmm");
  const TextQuads cut = clip_to_image(long_line, 2.0F, 40.0F, 100.0F);
  ASSERT_FALSE(cut.positions.empty());
  EXPECT_LT(cut.positions.size(), long_line.positions.size());
  for (std::size_t i = 0; i < cut.positions.size(); i += 2) {
    EXPECT_GE(cut.positions[i], 2.0F);
    EXPECT_LE(cut.positions[i], 38.0F);
  }
}

TEST_F(RenderTest, OutputPackingsKeepEachEyeWhereItBelongs) {
  StereoRenderer& r = renderer();
  const MeshData sphere = make_sphere(0.1F, {0.0F, 0.0F, -0.2F}, {1, 1, 1}, 64, 32);
  Scene scene = sphere_scene(sphere, Shading::kUnlit);
  scene.clear_color = {0, 0, 0, 1};
  const StereoImages img = r.render(scene, workbench_views(centred_head()));
  const Image sbs = side_by_side(img.left, img.right);
  const Image tb = top_bottom(img.left, img.right);
  const Image ana = anaglyph_red_cyan(img.left, img.right);
  ASSERT_EQ(sbs.width, 2 * kW);
  ASSERT_EQ(tb.height, 2 * kH);
  for (int y = 0; y < kH; y += 7) {
    for (int x = 0; x < kW; x += 5) {
      EXPECT_EQ(std::memcmp(sbs.pixel(x, y), img.left.pixel(x, y), 4), 0);
      EXPECT_EQ(std::memcmp(sbs.pixel(x + kW, y), img.right.pixel(x, y), 4), 0);
      EXPECT_EQ(std::memcmp(tb.pixel(x, y), img.left.pixel(x, y), 4), 0);
      EXPECT_EQ(std::memcmp(tb.pixel(x, y + kH), img.right.pixel(x, y), 4), 0);
      EXPECT_EQ(ana.pixel(x, y)[1], img.right.pixel(x, y)[1]);
      EXPECT_EQ(ana.pixel(x, y)[2], img.right.pixel(x, y)[2]);
    }
  }
  // Anaglyph: the red channel shows the left eye's sphere, green/blue the right eye's.
  Image red(kW, kH);
  Image cyan(kW, kH);
  for (int y = 0; y < kH; ++y) {
    for (int x = 0; x < kW; ++x) {
      red.pixel(x, y)[0] = ana.pixel(x, y)[0];
      cyan.pixel(x, y)[1] = ana.pixel(x, y)[1];
    }
  }
  const Blob lb = lit_blob(img.left);
  const Blob rb = lit_blob(img.right);
  EXPECT_NEAR(lit_blob(red).cx, lb.cx, 0.01);
  EXPECT_NEAR(lit_blob(cyan).cx, rb.cx, 0.01);
  EXPECT_GT(rb.cx - lb.cx, 2.0);  // behind the screen: uncrossed
  // Mono: one cyclopean image, the sphere between the two eyes' images.
  const Image mono = r.render_mono(scene, workbench_views(centred_head()).mono);
  EXPECT_NEAR(lit_blob(mono).cx, 0.5 * (lb.cx + rb.cx), 0.5);
  // Separate files and the packings written as PNG.
  const auto dir = std::filesystem::temp_directory_path() / "sb_render_tests" / "outputs";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const auto sep = write_stereo(img, OutputMode::kSeparate, dir / "frame.png");
  ASSERT_EQ(sep.size(), 2U);
  EXPECT_EQ(sep[0].filename(), "frame_left.png");
  EXPECT_EQ(sep[1].filename(), "frame_right.png");
  for (const OutputMode m : {OutputMode::kSideBySide, OutputMode::kTopBottom, OutputMode::kAnaglyph}) {
    write_stereo(img, m, dir / (std::string(output_mode_name(m)) + ".png"));
  }
  for (const auto& f : {"frame_left.png", "frame_right.png", "sbs.png", "tb.png", "anaglyph.png"}) {
    EXPECT_GT(std::filesystem::file_size(dir / f), 100U) << f;
  }
  EXPECT_EQ(parse_output_mode("tb"), OutputMode::kTopBottom);
  EXPECT_FALSE(parse_output_mode("interlaced").has_value());
}

TEST_F(RenderTest, TextOverlayIsDrawnOnTopInBothEyesWithItsDisparity) {
  StereoRenderer& r = renderer();
  const MeshData sphere = make_sphere(0.25F, {0.0F, 0.0F, 0.0F}, {0.0F, 0.0F, 1.0F}, 64, 32);
  Scene scene = sphere_scene(sphere, Shading::kUnlit);
  scene.clear_color = {0, 0, 0, 1};
  scene.texts.push_back({"HAPTIC 1000 HZ", {60, 70}, 2.0F, {1.0F, 0.0F, 0.0F}, 6.0F});
  const StereoImages img = r.render(scene, workbench_views(centred_head()));
  keep(side_by_side(img.left, img.right), "text_overlay");
  // The text is pure red, over the blue sphere: count red pixels only.
  auto red_blob = [](const Image& im) {
    Image red(im.width, im.height);
    for (int y = 0; y < im.height; ++y) {
      for (int x = 0; x < im.width; ++x) {
        if (im.pixel(x, y)[0] > 200 && im.pixel(x, y)[2] < 50) red.pixel(x, y)[0] = 255;
      }
    }
    return lit_blob(red);
  };
  const Blob l = red_blob(img.left);
  const Blob rr = red_blob(img.right);
  EXPECT_GT(l.count, 200.0);
  EXPECT_DOUBLE_EQ(l.count, rr.count);
  EXPECT_NEAR(l.cx - rr.cx, 6.0, 0.01);  // crossed by 6 px: in front of the screen
  EXPECT_NEAR(l.cy, rr.cy, 0.01);
  EXPECT_GT(l.cy, 70.0);
  EXPECT_LT(l.cy, 90.0);
}

TEST_F(RenderTest, LinesAndPointsLandOnTheirProjections) {
  StereoRenderer& r = renderer();
  WorkbenchSetup s;
  s.head_position = {0.0F, 0.0F, 0.6F};
  const StereoViews views = workbench_views(s);
  Scene scene;
  PolylineSet line;  // on the screen plane: no disparity, row y = 0.1 m -> pixel row 53.33
  line.positions = {-0.3F, 0.1F, 0.0F, 0.3F, 0.1F, 0.0F};
  scene.lines.push_back(line);
  PointSet points;
  points.positions = {-0.2F, -0.15F, 0.0F, 0.25F, -0.15F, 0.0F};
  points.colors = {0, 1, 0, 0, 1, 0};
  points.size_px = 5.0F;
  scene.points.push_back(points);
  const StereoImages img = r.render(scene, views);
  keep(side_by_side(img.left, img.right), "lines_points");
  for (const Image* im : {&img.left, &img.right}) {
    Image white(kW, kH);
    Image green(kW, kH);
    for (int y = 0; y < kH; ++y) {
      for (int x = 0; x < kW; ++x) {
        const std::uint8_t* p = im->pixel(x, y);
        if (p[0] > 200 && p[1] > 200) white.pixel(x, y)[0] = 255;
        if (p[1] > 200 && p[0] < 50) green.pixel(x, y)[1] = 255;
      }
    }
    const Blob wl = lit_blob(white);
    EXPECT_NEAR(wl.cy, (0.3 - 0.1) / 0.6 * kH, 1.0);
    EXPECT_NEAR(wl.cx, 0.5 * kW, 1.0);
    EXPECT_NEAR(wl.count, 0.6 * kW, 2.0);  // one pixel thick, 0.6 m long
    const Blob left_point = lit_blob(green, 60, 0, kW / 2);
    const Blob right_point = lit_blob(green, 60, kW / 2, kW);
    EXPECT_NEAR(left_point.cx, 0.3 * kW, 1.0);
    EXPECT_NEAR(right_point.cx, 0.75 * kW, 1.0);
    EXPECT_NEAR(left_point.cy, (0.3 + 0.15) / 0.6 * kH, 1.0);
    EXPECT_NEAR(left_point.count, 25.0, 6.0);  // 5 x 5 px
  }
}

// The ray through pixel (x, y)'s centre, from the near plane to the far one, in the frame that
// `unproject` (an inverse view-projection, perhaps followed by a world-to-object map) leads to.
void pixel_ray(const glm::mat4& unproject, int x, int y, glm::vec3& origin, glm::vec3& dir) {
  const float nx = 2.0F * (static_cast<float>(x) + 0.5F) / kW - 1.0F;
  const float ny = 2.0F * (static_cast<float>(y) + 0.5F) / kH - 1.0F;
  const glm::vec4 a = unproject * glm::vec4(nx, ny, 0.0F, 1.0F);
  const glm::vec4 b = unproject * glm::vec4(nx, ny, 1.0F, 1.0F);
  origin = glm::vec3(a) / a.w;
  dir = glm::normalize(glm::vec3(b) / b.w - origin);
}

// The interpolated normal where a ray first meets a mesh (Moller-Trumbore over every triangle),
// and that triangle's own unit normal in *facet; false where it misses.
bool first_hit_normal(const MeshData& mesh, const glm::vec3& o, const glm::vec3& d, glm::vec3& n,
                      glm::vec3* facet = nullptr) {
  float best = std::numeric_limits<float>::max();
  auto vertex = [&](const std::vector<float>& a, std::uint32_t i) {
    return glm::vec3(a[3 * i], a[3 * i + 1], a[3 * i + 2]);
  };
  for (std::size_t t = 0; t < mesh.triangle_count(); ++t) {
    const std::uint32_t i0 = mesh.indices[3 * t];
    const std::uint32_t i1 = mesh.indices[3 * t + 1];
    const std::uint32_t i2 = mesh.indices[3 * t + 2];
    const glm::vec3 p0 = vertex(mesh.positions, i0);
    const glm::vec3 e1 = vertex(mesh.positions, i1) - p0;
    const glm::vec3 e2 = vertex(mesh.positions, i2) - p0;
    const glm::vec3 q = glm::cross(d, e2);
    const float det = glm::dot(e1, q);
    if (std::abs(det) < 1e-12F)
      continue;
    const glm::vec3 s = o - p0;
    const float u = glm::dot(s, q) / det;
    const glm::vec3 r = glm::cross(s, e1);
    const float v = glm::dot(d, r) / det;
    const float dist = glm::dot(e2, r) / det;
    if (u < 0.0F || v < 0.0F || u + v > 1.0F || dist <= 0.0F || dist >= best)
      continue;
    best = dist;
    n = glm::normalize((1.0F - u - v) * vertex(mesh.normals, i0) + u * vertex(mesh.normals, i1) +
                       v * vertex(mesh.normals, i2));
    if (facet != nullptr) {
      *facet = glm::normalize(glm::cross(e1, e2));
    }
  }
  return best < std::numeric_limits<float>::max();
}

// Along the outline of a closed mesh a front facet and a back one meet at nearly the same depth;
// the front one must win every pixel. A depth bias that grew with each facet's slope let the back
// facet win single pixels there: its normal, turned toward the eye, points into the model, and
// those pixels drew as dark dots along the outline.
TEST_F(RenderTest, TheOutlineOfAClosedMeshShowsOnlyItsFrontFacets) {
  StereoRenderer& r = renderer();
  const MeshData sphere = make_sphere(kRadius, kCentre, {1, 1, 1}, 12, 6);
  const Scene scene = sphere_scene(sphere, Shading::kNormals);
  int compared = 0;
  int from_behind = 0;
  for (const glm::vec3 head : {glm::vec3(0.03F, 0.04F, 0.7F), glm::vec3(0.3F, 0.2F, 0.5F),
                               glm::vec3(-0.4F, -0.1F, 0.45F), glm::vec3(0.0F, 0.45F, 0.4F)}) {
    WorkbenchSetup setup;
    setup.head_position = head;
    const StereoViews views = workbench_views(setup);
    const StereoImages img = r.render(scene, views);
    for (int e = 0; e < 2; ++e) {
      const Image& got = e == 0 ? img.left : img.right;
      const glm::mat4 inv = glm::inverse(views.eye[e].view_proj());
      for (int y = 0; y < kH; ++y) {
        for (int x = 0; x < kW; ++x) {
          const std::uint8_t* px = got.pixel(x, y);
          if (px[0] == px[1] && px[1] == px[2] && px[0] < 40)
            continue;  // the clear colour
          glm::vec3 o;
          glm::vec3 d;
          pixel_ray(inv, x, y, o, d);
          glm::vec3 front;
          if (!first_hit_normal(sphere, o, d, front)) {
            continue;  // the ray just misses at the edge: rasterisation and this cast round apart
          }
          ++compared;
          // The normals mode shows the normal as colour, 1/255 steps: a pixel of the first facet
          // the ray meets agrees closely; one of the facet behind it points nearly the other way.
          const glm::vec3 n = glm::vec3(px[0], px[1], px[2]) / 127.5F - 1.0F;
          from_behind += glm::dot(n, front) < 0.5F ? 1 : 0;
        }
      }
    }
  }
  EXPECT_GT(compared, 8 * 4000);
  EXPECT_EQ(from_behind, 0);
}

// A cube of side 0.3 m, each face a grid of k x k quads, its vertices shared between faces (as
// a modelled mesh has them): the vertices of its edges average the normals of two faces.
MeshData shared_vertex_cube(int k) {
  MeshData m;
  std::map<std::array<int, 3>, std::uint32_t> ids;
  const auto vertex = [&](std::array<int, 3> g) {
    const auto [it, fresh] = ids.emplace(g, static_cast<std::uint32_t>(ids.size()));
    if (fresh) {
      for (const int c : g) {
        m.positions.push_back(0.3F * (static_cast<float>(c) / static_cast<float>(k) - 0.5F));
      }
    }
    return it->second;
  };
  for (int axis = 0; axis < 3; ++axis) {
    for (const int side : {0, k}) {
      const int u = (axis + 1) % 3;
      const int w = (axis + 2) % 3;
      for (int i = 0; i < k; ++i) {
        for (int j = 0; j < k; ++j) {
          std::array<std::uint32_t, 4> q{};
          const std::array<std::array<int, 2>, 4> corners = {
              {{i, j}, {i + 1, j}, {i + 1, j + 1}, {i, j + 1}}};
          for (std::size_t c = 0; c < 4; ++c) {
            std::array<int, 3> g{};
            g[static_cast<std::size_t>(axis)] = side;
            g[static_cast<std::size_t>(u)] = corners[c][0];
            g[static_cast<std::size_t>(w)] = corners[c][1];
            q[c] = vertex(g);
          }
          if (side == k) {  // outward: u x w is +axis
            m.indices.insert(m.indices.end(), {q[0], q[1], q[2], q[0], q[2], q[3]});
          } else {
            m.indices.insert(m.indices.end(), {q[0], q[2], q[1], q[0], q[3], q[2]});
          }
        }
      }
    }
  }
  m.colors.assign(m.positions.size(), 1.0F);
  compute_vertex_normals(m);
  return m;
}

TEST(Creases, AreTheVerticesOfSharpEdgesOnly) {
  MeshData cube = shared_vertex_cube(6);
  compute_creases(cube);
  ASSERT_EQ(cube.creases.size(), cube.vertex_count());
  int marked = 0;
  for (std::size_t i = 0; i < cube.vertex_count(); ++i) {
    // On an edge of the cube: at least two coordinates at +-0.15.
    int at_side = 0;
    for (int c = 0; c < 3; ++c) {
      at_side +=
          std::abs(std::abs(cube.positions[3 * i + static_cast<std::size_t>(c)]) - 0.15F) < 1e-6F
              ? 1
              : 0;
    }
    EXPECT_EQ(cube.creases[i], at_side >= 2 ? 1.0F : 0.0F) << i;
    marked += cube.creases[i] > 0.0F ? 1 : 0;
  }
  EXPECT_EQ(marked, 12 * 5 + 8);  // 5 inner vertices on each of 12 edges, and the 8 corners
  // A finely tessellated sphere has none (its poles' fans of slivers included); a 16-segment one
  // (22.5 degrees between faces) neither.
  for (const int segments : {128, 16}) {
    MeshData sphere = make_sphere(0.2F, {0, 0, 0}, {1, 1, 1}, segments, segments / 2);
    compute_creases(sphere);
    EXPECT_EQ(std::count(sphere.creases.begin(), sphere.creases.end(), 1.0F), 0) << segments;
  }
  // An open surface's boundary, a degenerate triangle and a fold: only the fold is a crease.
  MeshData strip;
  strip.positions = {0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0, 2, 1, 1, 2, 0, 1};
  strip.indices = {0, 1, 2, 1, 3, 2, 1, 5, 3, 5, 4, 3, 0, 0, 1};
  compute_creases(strip);
  EXPECT_EQ(strip.creases, (std::vector<float>{0, 1, 0, 1, 0, 0}));
  // Wrong sizes are refused, naming the array.
  strip.creases.pop_back();
  try {
    validate(strip);
    FAIL() << "a short creases array was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("creases"), std::string::npos) << e.what();
  }
}

// Each pixel of a cube whose edges' vertices are shared shows the normal of the face it belongs
// to: without creases every edge drew as a rounded band one quad wide on each side, its normals
// blended between the two faces (52% of the cube's pixels more than 5 degrees off; none with).
TEST_F(RenderTest, ACreaseIsDrawnSharpWhereItsVerticesAreShared) {
  StereoRenderer& r = renderer();
  MeshData cube = shared_vertex_cube(6);
  compute_creases(cube);
  MeshData soft = cube;
  soft.creases.clear();
  const auto off_by_more_than_5_degrees = [&](const MeshData& mesh, const std::string& name) {
    Scene scene;
    MeshInstance inst;
    inst.mesh = &mesh;
    inst.style.shading = Shading::kNormals;
    inst.model = glm::rotate(glm::rotate(glm::mat4(1.0F), 0.6F, glm::vec3(1, 0, 0)), 0.7F,
                             glm::vec3(0, 1, 0));
    scene.meshes.push_back(inst);
    scene.clear_color = {0.0F, 0.0F, 0.0F, 1.0F};
    WorkbenchSetup setup;
    setup.head_position = {0.03F, 0.04F, 0.7F};
    const StereoViews views = workbench_views(setup);
    const StereoImages img = r.render(scene, views);
    keep(img.left, "crease_" + name);
    const glm::mat4 to_object = glm::inverse(inst.model);
    int compared = 0;
    int off = 0;
    for (int e = 0; e < 2; ++e) {
      const Image& got = e == 0 ? img.left : img.right;
      const glm::mat4 inv = glm::inverse(views.eye[e].view_proj());
      for (int y = 0; y < kH; ++y) {
        for (int x = 0; x < kW; ++x) {
          const std::uint8_t* px = got.pixel(x, y);
          if (px[0] == 0 && px[1] == 0 && px[2] == 0)
            continue;
          glm::vec3 o;
          glm::vec3 d;
          pixel_ray(to_object * inv, x, y, o, d);
          glm::vec3 smooth;
          glm::vec3 facet;
          if (!first_hit_normal(mesh, o, d, smooth, &facet)) {
            continue;
          }
          ++compared;
          const glm::vec3 toward_eye = glm::dot(facet, d) > 0.0F ? -facet : facet;
          const glm::vec3 world_facet = glm::normalize(glm::mat3(inst.model) * toward_eye);
          const glm::vec3 n = glm::normalize(glm::vec3(px[0], px[1], px[2]) / 127.5F - 1.0F);
          off += glm::dot(n, world_facet) < std::cos(glm::radians(5.0F)) ? 1 : 0;
        }
      }
    }
    EXPECT_GT(compared, 2 * 5000) << name;
    return static_cast<double>(off) / std::max(compared, 1);
  };
  const double sharp = off_by_more_than_5_degrees(cube, "sharp");
  const double blended = off_by_more_than_5_degrees(soft, "soft");
  EXPECT_LT(sharp, 0.002) << blended;  // a pixel here and there where two faces meet
  EXPECT_GT(blended, 0.3) << sharp;
}

TEST_F(RenderTest, WireframeOverlayDrawsEdgesOverTheSurface) {
  StereoRenderer& r = renderer();
  const MeshData sphere = make_sphere(kRadius, kCentre, {1, 1, 1}, 24, 12);
  Scene scene = sphere_scene(sphere, Shading::kUnlit);
  const StereoImages plain = r.render(scene, workbench_views(centred_head()));
  scene.meshes[0].style.wireframe = true;
  scene.meshes[0].style.wire_color = {1.0F, 0.0F, 0.0F};
  const StereoImages wired = r.render(scene, workbench_views(centred_head()));
  keep(wired.left, "wireframe");
  auto red_pixels = [](const Image& im) {
    int n = 0;
    for (std::size_t i = 0; i < im.rgba.size(); i += 4) {
      n += im.rgba[i] > 200 && im.rgba[i + 1] < 50 ? 1 : 0;
    }
    return n;
  };
  EXPECT_EQ(red_pixels(plain.left), 0);
  const double sphere_px = lit_blob(plain.left).count;
  EXPECT_GT(red_pixels(wired.left), 0.05 * sphere_px);
  EXPECT_LT(red_pixels(wired.left), 0.6 * sphere_px);  // edges, not a filled surface
}

}  // namespace
}  // namespace sb::render::testing
