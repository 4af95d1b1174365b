// Glyph meshes: what stands in the scene for the user's hands, the 3-D cursor and the tools, built
// from plain values (poses as glm matrices, joint angles in radians) so that render/ knows nothing
// of the devices; app/ converts glove and tracker samples into these values.
//
// Frames. A hand glyph is built in the hand frame: origin at the centre of the wrist, +y along the
// middle finger toward the fingertips, +z out of the back of the hand (the palm faces -z). For a
// right hand the thumb is on the -x side; a left hand is the mirror image (thumb on +x). Flexion
// curls a finger toward the palm; abduction spreads it away from the middle finger. A tool glyph
// is built in the tool frame: the working point (tip, blade edge centre) at the origin, the handle
// along +z.
//
// Every glyph is a union of closed, outward-oriented parts (boxes, cylinders, cones, spheres).
//
// Threading: pure functions.
#pragma once

#include <array>
#include <glm/glm.hpp>

#include "render/scene.h"

namespace sb::render {

inline constexpr int kGlyphFingers = 5;  // thumb, index, middle, ring, little

struct HandGlyph {
  glm::mat4 T_world_hand{1.0F};
  bool left = false;
  // Per finger (thumb, index, middle, ring, little), the three joints from the palm outward
  // (MCP, PIP, DIP; for the thumb: CMC roll, MCP, IP), radians, positive curls.
  std::array<std::array<float, 3>, kGlyphFingers> flexion_rad{};
  // Spread of each finger from its rest direction, radians, positive away from the middle finger
  // (the middle finger's own entry is ignored).
  std::array<float, kGlyphFingers> abduction_rad{};
  float scale = 1.0F;  // 1: a hand 0.19 m from wrist to middle fingertip
  glm::vec3 color{0.93F, 0.78F, 0.66F};
};

// Wrist-to-middle-fingertip length of the unscaled hand glyph, metres.
inline constexpr float kHandGlyphLengthM = 0.19F;

// Throws std::invalid_argument for a non-finite angle or a scale outside (0, 10].
MeshData make_hand_glyph(const HandGlyph& hand);
// Where the glyph's fingertips are (world frame), in finger order: what the hand's contact points
// and the tests use.
std::array<glm::vec3, kGlyphFingers> hand_glyph_fingertips(const HandGlyph& hand);

// A sphere with three short axis bars through it, so that its depth reads in stereo.
MeshData make_cursor_glyph(const glm::vec3& position, float radius_m, const glm::vec3& color);

enum class ToolKind {
  kStylus,  // a pen: cylinder with a cone tip at the origin
  kDrill,   // a cylinder of radius_m whose end face is at the origin
  kSphere,  // a ball of radius_m centred at the origin, on a short handle
  kRake,    // a blade: width_m along x, its lower edge on the x axis, rising along +z, with
            // handles at both ends
};

struct ToolGlyph {
  ToolKind kind = ToolKind::kStylus;
  glm::mat4 T_world_tool{1.0F};
  float length_m = 0.12F;  // along +z
  float radius_m = 0.006F;
  float width_m = 0.10F;  // rake only
  glm::vec3 color{0.55F, 0.6F, 0.7F};
};

// Throws std::invalid_argument for non-positive sizes.
MeshData make_tool_glyph(const ToolGlyph& tool);

// A closed cylinder along +z from z = 0 to z = length_m.
MeshData make_cylinder(float radius_m, float length_m, const glm::vec3& color, int segments = 24);
// A closed cone along +z, apex at the origin, base of radius_m at z = length_m.
MeshData make_cone(float radius_m, float length_m, const glm::vec3& color, int segments = 24);

// Appends part, transformed (normals by the inverse transpose; a mirroring transform flips the
// triangles so they stay outward). Tracked change state of `into` is left to the caller.
void append_transformed(MeshData& into, const MeshData& part, const glm::mat4& transform);

}  // namespace sb::render
