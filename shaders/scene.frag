// Shading modes of the stereo renderer (render/scene.h Shading, same numbers):
// 0 phong, 1 zebra (reflection lines), 2 normals, 3 scalar pseudo-colour, 4 vertex colour unlit,
// 5 uniform colour (wireframe overlay).
#version 450

layout(location = 0) in vec3 v_world;
layout(location = 1) in vec3 v_normal;
layout(location = 2) in vec3 v_color;
layout(location = 3) in float v_scalar;
layout(location = 4) flat in vec3 v_eye;
layout(location = 5) in float v_crease;  // render/scene.h MeshData::creases

layout(set = 0, binding = 0) uniform Frame {
  mat4 view_proj[2];
  vec4 eye_position[2];
  vec4 light_direction;
} frame;

layout(push_constant) uniform Push {
  mat4 model;
  ivec4 mode;
  vec4 params;
  vec4 color;
} pc;

layout(location = 0) out vec4 out_color;

// Blue -> cyan -> green -> yellow -> red over t in [0, 1].
vec3 pseudo_colour(float t) {
  t = clamp(t, 0.0, 1.0);
  return clamp(vec3(1.5 - abs(4.0 * t - 3.0), 1.5 - abs(4.0 * t - 2.0), 1.5 - abs(4.0 * t - 1.0)),
               0.0, 1.0);
}

void main() {
  int mode = pc.mode.x;
  if (mode == 4) {
    out_color = vec4(v_color, 1.0);
    return;
  }
  if (mode == 5) {
    out_color = vec4(pc.color.rgb, 1.0);
    return;
  }
  // v_normal is the interpolation of the vertices' unit normals where a vertex on a crease
  // (render/scene.h MeshData::creases) gave its share, v_crease, to this facet's own normal
  // instead: that vertex's normal averages the faces of both sides.
  vec3 n = v_normal;
  vec3 v = normalize(v_eye - v_world);
  // Two-sided: the back of an open surface is lit like its front. The side is the facet's (its
  // geometric normal turned toward the eye), not the interpolated normal's: near a silhouette a
  // smooth normal leans away from the eye on a facet that faces it, and flipping it there left
  // dark pinholes along every outline.
  vec3 facet = cross(dFdx(v_world), dFdy(v_world));
  if (dot(facet, v) < 0.0) {
    facet = -facet;
  }
  bool has_facet = dot(facet, facet) > 0.0;
  if (has_facet ? dot(n, facet) < 0.0 : dot(n, v) < 0.0) {
    n = -n;
  }
  if (v_crease > 0.0 && has_facet) {
    n += clamp(v_crease, 0.0, 1.0) * normalize(facet);
  }
  n = dot(n, n) > 0.0 ? normalize(n) : (has_facet ? normalize(facet) : v);
  if (mode == 2) {
    out_color = vec4(n * 0.5 + 0.5, 1.0);
    return;
  }
  if (mode == 1) {
    // Reflection lines: the reflected view ray looks up an environment of horizontal stripes at
    // infinity, so the stripes follow the surface's curvature and break at normal kinks.
    vec3 r = reflect(-v, n);
    float t = acos(clamp(r.y, -1.0, 1.0)) / 3.14159265 * pc.params.z;
    out_color = vec4(vec3(step(0.5, fract(t))), 1.0);
    return;
  }
  vec3 base = v_color;
  if (mode == 3) {
    float range = pc.params.y - pc.params.x;
    base = pseudo_colour(range > 0.0 ? (v_scalar - pc.params.x) / range : 0.5);
  }
  vec3 l = normalize(frame.light_direction.xyz);
  float diffuse = max(dot(n, l), 0.0);
  vec3 h = normalize(l + v);
  float specular = pow(max(dot(n, h), 0.0), 48.0);
  out_color = vec4(clamp(base * (0.25 + 0.75 * diffuse) + vec3(0.25 * specular), 0.0, 1.0), 1.0);
}
