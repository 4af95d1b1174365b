// Every draw of the stereo renderer: meshes, lines, points and the text overlay.
// Compiled twice: with SB_MULTIVIEW the eye is gl_ViewIndex (one pass, two layers), without it the
// eye comes from the push constants (two passes).
#version 450
#ifdef SB_MULTIVIEW
#extension GL_EXT_multiview : require
#endif

layout(location = 0) in vec3 in_position;
layout(location = 1) in vec3 in_normal;
layout(location = 2) in vec3 in_color;
layout(location = 3) in float in_scalar;
layout(location = 4) in float in_crease;

layout(set = 0, binding = 0) uniform Frame {
  mat4 view_proj[2];  // per eye, world -> Vulkan clip space
  vec4 eye_position[2];  // per eye, world frame (metres)
  vec4 light_direction;  // world frame, towards the light
} frame;

layout(push_constant) uniform Push {
  mat4 model;     // object -> world
  ivec4 mode;     // x: shading, y: eye (two-pass), z: 1 = overlay in NDC, w: unused
  vec4 params;    // x,y: scalar range (overlay: x = disparity in NDC), z: zebra stripes, w: point size
  vec4 color;     // uniform colour (wireframe)
} pc;

layout(location = 0) out vec3 v_world;
layout(location = 1) out vec3 v_normal;
layout(location = 2) out vec3 v_color;
layout(location = 3) out float v_scalar;
layout(location = 4) flat out vec3 v_eye;
layout(location = 5) out float v_crease;

void main() {
#ifdef SB_MULTIVIEW
  int eye = int(gl_ViewIndex);
#else
  int eye = pc.mode.y;
#endif
  v_color = in_color;
  v_scalar = in_scalar;
  v_crease = in_crease;
  v_eye = frame.eye_position[eye].xyz;
  gl_PointSize = pc.params.w;
  if (pc.mode.z != 0) {
    // Overlay: positions are already NDC. Positive disparity shifts the left eye right and the
    // right eye left (crossed: in front of the zero-parallax plane).
    float shift = (eye == 0 ? 0.5 : -0.5) * pc.params.x;
    gl_Position = vec4(in_position.x + shift, in_position.y, in_position.z, 1.0);
    v_world = vec3(0.0);
    v_normal = vec3(0.0, 0.0, 1.0);
    return;
  }
  vec4 world = pc.model * vec4(in_position, 1.0);
  v_world = world.xyz;
  // Unit length, so that the fragment's sum with the facet normal weighs each vertex by its
  // barycentric share; a crease vertex's share goes to the facet's normal (scene.frag).
  vec3 n = mat3(transpose(inverse(pc.model))) * in_normal;
  float len = length(n);
  v_normal = (len > 0.0 ? n / len : n) * (1.0 - clamp(in_crease, 0.0, 1.0));
  gl_Position = frame.view_proj[eye] * world;
}
