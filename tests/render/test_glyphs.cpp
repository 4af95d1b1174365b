// Glyph meshes for hands, cursor and tools: where their parts are (fingertips, tool tips), that
// they stay outward-oriented when mirrored, that bad input is refused, and that a hand glyph
// renders where its fingertips project.
#include "render/glyphs.h"

#include <glm/gtc/matrix_transform.hpp>

#include "tests/render/render_fixture.h"

namespace sb::render::testing {
namespace {

// Signed volume by the divergence theorem: positive when every closed part faces outward.
double signed_volume(const MeshData& m) {
  double v = 0.0;
  for (std::size_t k = 0; k < m.indices.size(); k += 3) {
    const auto p = [&](std::size_t i) {
      const std::uint32_t j = m.indices[k + i];
      return glm::dvec3(m.positions[3 * j], m.positions[3 * j + 1], m.positions[3 * j + 2]);
    };
    v += glm::dot(p(0), glm::cross(p(1), p(2))) / 6.0;
  }
  return v;
}

glm::vec3 min_corner(const MeshData& m) {
  glm::vec3 lo(1e9F);
  for (std::size_t i = 0; i < m.vertex_count(); ++i) {
    lo = glm::min(lo, glm::vec3(m.positions[3 * i], m.positions[3 * i + 1], m.positions[3 * i + 2]));
  }
  return lo;
}
glm::vec3 max_corner(const MeshData& m) {
  glm::vec3 hi(-1e9F);
  for (std::size_t i = 0; i < m.vertex_count(); ++i) {
    hi = glm::max(hi, glm::vec3(m.positions[3 * i], m.positions[3 * i + 1], m.positions[3 * i + 2]));
  }
  return hi;
}

TEST(Glyphs, OpenRightHandHasItsFingertipsWhereTheHandFrameSays) {
  HandGlyph h;
  const auto tips = hand_glyph_fingertips(h);
  // The middle finger reaches the hand's length along +y.
  EXPECT_NEAR(tips[2].y, kHandGlyphLengthM, 1e-5F);
  EXPECT_NEAR(tips[2].z, 0.0F, 1e-6F);
  // Right hand: thumb on -x, little finger on +x, fingers ordered across the palm.
  EXPECT_LT(tips[0].x, -0.05F);
  for (int f = 1; f < 4; ++f) {
    EXPECT_LT(tips[static_cast<std::size_t>(f)].x, tips[static_cast<std::size_t>(f + 1)].x);
  }
  for (int f = 1; f < kGlyphFingers; ++f) {
    EXPECT_GT(tips[static_cast<std::size_t>(f)].y, 0.15F) << "finger " << f;
  }
  const MeshData m = make_hand_glyph(h);
  validate(m);
  // The mesh reaches (nearly) each fingertip: the phalanges stop just short of the joints.
  EXPECT_NEAR(max_corner(m).y, kHandGlyphLengthM, 0.003F);
  EXPECT_GT(signed_volume(m), 0.0);
}

TEST(Glyphs, LeftHandIsTheMirrorImageAndStaysOutwardOriented) {
  HandGlyph right;
  right.flexion_rad[1] = {0.4F, 0.6F, 0.3F};
  right.abduction_rad[4] = 0.2F;
  HandGlyph left = right;
  left.left = true;
  const auto tr = hand_glyph_fingertips(right);
  const auto tl = hand_glyph_fingertips(left);
  for (std::size_t f = 0; f < tr.size(); ++f) {
    EXPECT_NEAR(tl[f].x, -tr[f].x, 1e-6F);
    EXPECT_NEAR(tl[f].y, tr[f].y, 1e-6F);
    EXPECT_NEAR(tl[f].z, tr[f].z, 1e-6F);
  }
  const double vr = signed_volume(make_hand_glyph(right));
  const double vl = signed_volume(make_hand_glyph(left));
  EXPECT_GT(vl, 0.0);  // a mirror without flipped triangles would turn inside out
  EXPECT_NEAR(vl, vr, 1e-9);
}

TEST(Glyphs, CurlingAFingerBringsItsTipToThePalmSide) {
  HandGlyph h;
  const glm::vec3 open = hand_glyph_fingertips(h)[1];
  h.flexion_rad[1] = {1.2F, 1.4F, 1.0F};  // a closed index finger
  const glm::vec3 closed = hand_glyph_fingertips(h)[1];
  EXPECT_LT(closed.z, -0.03F);  // the palm faces -z
  EXPECT_LT(closed.y, open.y - 0.05F);
  // Other fingers do not move.
  HandGlyph o;
  EXPECT_EQ(hand_glyph_fingertips(h)[2], hand_glyph_fingertips(o)[2]);
  // Spreading the index moves it toward the thumb (-x for a right hand).
  h = HandGlyph{};
  h.abduction_rad[1] = 0.3F;
  EXPECT_LT(hand_glyph_fingertips(h)[1].x, open.x - 0.02F);
}

TEST(Glyphs, HandFollowsItsPoseAndScale) {
  HandGlyph h;
  const auto local = hand_glyph_fingertips(h);
  h.T_world_hand = glm::rotate(glm::translate(glm::mat4(1.0F), glm::vec3(0.1F, -0.2F, 0.3F)), 0.7F,
                               glm::normalize(glm::vec3(1, 2, 3)));
  h.scale = 1.1F;
  const auto world = hand_glyph_fingertips(h);
  for (std::size_t f = 0; f < local.size(); ++f) {
    const glm::vec3 want(h.T_world_hand * glm::vec4(1.1F * local[f], 1.0F));
    EXPECT_NEAR(glm::length(world[f] - want), 0.0F, 1e-5F) << "finger " << f;
  }
}

TEST(Glyphs, BadValuesAreRefusedWithTheValueNamed) {
  HandGlyph h;
  h.flexion_rad[3][1] = std::nanf("");
  EXPECT_THROW(make_hand_glyph(h), std::invalid_argument);
  h = HandGlyph{};
  h.scale = 0.0F;
  try {
    make_hand_glyph(h);
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("scale"), std::string::npos) << e.what();
  }
  ToolGlyph t;
  t.radius_m = -1.0F;
  EXPECT_THROW(make_tool_glyph(t), std::invalid_argument);
  EXPECT_THROW(make_cursor_glyph({0, 0, 0}, 0.0F, {1, 1, 1}), std::invalid_argument);
}

TEST(Glyphs, ToolsHaveTheirWorkingPointAtTheOrigin) {
  ToolGlyph stylus;
  const MeshData s = make_tool_glyph(stylus);
  validate(s);
  EXPECT_NEAR(min_corner(s).z, 0.0F, 1e-7F);
  EXPECT_NEAR(max_corner(s).z, stylus.length_m, 1e-6F);
  // Only the apex touches z = 0.
  for (std::size_t i = 0; i < s.vertex_count(); ++i) {
    if (s.positions[3 * i + 2] < 1e-7F) {
      EXPECT_NEAR(std::hypot(s.positions[3 * i], s.positions[3 * i + 1]), 0.0F, 1e-7F);
    }
  }
  EXPECT_GT(signed_volume(s), 0.0);

  ToolGlyph drill;
  drill.kind = ToolKind::kDrill;
  drill.radius_m = 0.01F;
  drill.length_m = 0.1F;
  const double pi = 3.14159265358979;
  // A 24-gon has 98.9% of its circle's area.
  EXPECT_NEAR(signed_volume(make_tool_glyph(drill)), pi * 0.01 * 0.01 * 0.1, 0.02 * pi * 1e-5);

  ToolGlyph rake;
  rake.kind = ToolKind::kRake;
  rake.width_m = 0.2F;
  rake.T_world_tool = glm::translate(glm::mat4(1.0F), glm::vec3(0.0F, 0.05F, 0.0F));
  const MeshData r = make_tool_glyph(rake);
  EXPECT_NEAR(max_corner(r).x - min_corner(r).x, rake.width_m + 2.0F * rake.radius_m, 1e-5F);
  EXPECT_NEAR(min_corner(r).z, 0.0F, 1e-6F);  // the cutting edge
  EXPECT_GT(signed_volume(r), 0.0);

  const MeshData cursor = make_cursor_glyph({0.1F, 0.2F, 0.3F}, 0.01F, {1, 1, 0});
  EXPECT_NEAR(max_corner(cursor).x, 0.12F, 1e-6F);
  EXPECT_NEAR(min_corner(cursor).y, 0.18F, 1e-6F);
}

TEST_F(RenderTest, HandGlyphRendersWhereItsFingertipsProject) {
  StereoRenderer& r = renderer();
  WorkbenchSetup s;
  s.head_position = {0.0F, 0.0F, 0.6F};
  const StereoViews views = workbench_views(s);
  HandGlyph h;
  // Facing the viewer, palm toward the screen, 0.1 m in front of it.
  h.T_world_hand = glm::translate(glm::mat4(1.0F), glm::vec3(0.05F, -0.12F, 0.1F));
  const MeshData hand = make_hand_glyph(h);
  Scene scene;
  MeshInstance inst;
  inst.mesh = &hand;
  inst.style.shading = Shading::kUnlit;
  scene.meshes.push_back(inst);
  const StereoImages img = r.render(scene, views);
  const glm::vec3 half(0.5F * s.ipd_m, 0, 0);
  const auto tips = hand_glyph_fingertips(h);
  for (int e = 0; e < 2; ++e) {
    const Image& im = e == 0 ? img.left : img.right;
    const glm::vec3 eye = s.head_position + (e == 0 ? -half : half);
    const Projector project = workbench_projector(eye);
    // The middle fingertip is the topmost lit point: its row is the image's first lit row.
    int top = -1;
    for (int y = 0; y < im.height && top < 0; ++y) {
      for (int x = 0; x < im.width; ++x) {
        const std::uint8_t* p = im.pixel(x, y);
        if (p[0] + p[1] + p[2] > 60) {
          top = y;
          break;
        }
      }
    }
    const glm::vec2 want = project(tips[2]);
    EXPECT_NEAR(top + 0.5, want.y, 1.5) << "eye " << e;
    // Each fingertip lies on the glyph (a lit pixel within a pixel of its projection).
    for (std::size_t f = 0; f < tips.size(); ++f) {
      const glm::vec2 q = project(tips[f] - glm::vec3(0.0F, 0.004F, 0.0F));
      bool lit = false;
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
          const int x = static_cast<int>(q.x) + dx;
          const int y = static_cast<int>(q.y) + dy;
          if (x >= 0 && y >= 0 && x < im.width && y < im.height) {
            const std::uint8_t* p = im.pixel(x, y);
            lit = lit || p[0] + p[1] + p[2] > 60;
          }
        }
      }
      EXPECT_TRUE(lit) << "finger " << f << " eye " << e;
    }
  }
}

}  // namespace
}  // namespace sb::render::testing
