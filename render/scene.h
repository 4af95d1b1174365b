// What the stereo renderer draws: plain value types with float arrays, no Vulkan and no modeling
// types (app/ converts modeling meshes into MeshData at its one boundary).
//
// Threading: plain data; a Scene only points at meshes, which must outlive the render call.
#pragma once

#include <cstdint>
#include <glm/glm.hpp>
#include <string>
#include <vector>

namespace sb::render {

// A triangle mesh in object coordinates (metres). positions: xyz per vertex; normals: xyz per
// vertex (unit length) or empty (then compute_vertex_normals fills them); colors: rgb in [0, 1]
// per vertex or empty (light grey); scalars: one per vertex or empty (the scalar shading then
// sees 0); creases: one per vertex in [0, 1] or empty (none); indices: three per triangle.
//
// Creases. A vertex has one normal, so a sharp edge (a box's, a scraped groove's rim) whose
// vertices average the faces of both sides was drawn as a soft, bright band one triangle wide.
// Where creases[i] is 1 the shading near vertex i follows each facet's own normal instead of the
// interpolated one, blending back to the interpolated normal toward the triangle's other
// corners (the weight is interpolated like any attribute); compute_creases marks the vertices of
// edges whose two faces meet at more than kCreaseAngleRad. A vertex off every crease has all its
// faces on one side, so its normal is already that side's.
//
// Change tracking. The renderer copies a mesh into its ring buffers only when it changed, and
// only the part that changed, if the owner says what changed:
// - revision 0 (the default) means "unknown": the mesh is copied whole every frame;
// - otherwise revision names the contents, unique in the process (mark_changed hands out the
//   numbers), and `changes` lists the most recent edits, each saying which runs of vertices and
//   of the index array (or the whole index array) differ from the contents at an earlier
//   revision.
// A renderer slot that last saw revision R copies the union of the edits from R to the current
// revision; when R is no longer in the list, or the layout moved, it copies the whole mesh. Edit
// a tracked mesh without calling mark_changed and the renderer may keep showing the old contents.
struct ElementRange {  // array elements [first, first + count)
  std::uint32_t first = 0;
  std::uint32_t count = 0;
};
struct MeshChange {
  std::uint64_t from_revision = 0;
  std::uint64_t to_revision = 0;
  // Vertices that differ (vertices appended past the old count are always copied).
  std::vector<ElementRange> vertices;
  // Index-array elements that differ (indices appended past the old size are always copied).
  std::vector<ElementRange> indices;
  bool indices_changed = false;  // the whole index array may differ
};

struct MeshData {
  std::vector<float> positions;
  std::vector<float> normals;
  std::vector<float> colors;
  std::vector<float> scalars;
  std::vector<float> creases;
  std::vector<std::uint32_t> indices;
  std::uint64_t revision = 0;
  std::vector<MeshChange> changes;  // oldest first, at most kMaxMeshChanges

  std::size_t vertex_count() const { return positions.size() / 3; }
  std::size_t triangle_count() const { return indices.size() / 3; }
};

inline constexpr std::size_t kMaxMeshChanges = 8;

// Gives the mesh a new revision and records that everything may have changed (use after
// replacing the arrays, or to start tracking a mesh).
void mark_changed(MeshData& mesh);
// Gives the mesh a new revision and records that only vertices [first, first + count) changed,
// and the indices if indices_changed. Thread: the mesh's owner.
void mark_changed(MeshData& mesh, std::uint32_t first_vertex, std::uint32_t vertex_count,
                  bool indices_changed);
// Gives the mesh a new revision and records that only these runs of vertices and of the index
// array changed (besides what was appended).
void mark_changed(MeshData& mesh, std::vector<ElementRange> vertices,
                  std::vector<ElementRange> indices);

// Throws std::invalid_argument naming the array that is inconsistent (sizes, indices in range,
// finite positions).
void validate(const MeshData& mesh);
// The same checks, with positions checked only in vertices [first, first + count) and indices
// only when check_indices (what changed since a validated revision).
void validate_part(const MeshData& mesh, std::size_t first_vertex, std::size_t vertex_count,
                   bool check_indices);
// Whether index-array elements [first, first + count) name vertices in range (throws as above).
void validate_indices(const MeshData& mesh, std::size_t first, std::size_t count);

// Area-weighted vertex normals from the triangles (replaces mesh.normals).
void compute_vertex_normals(MeshData& mesh);

// The angle between two faces' normals above which their shared edge is drawn as a crease (the
// usual "auto smooth" angle of modelling tools): a box's edges, the 48-degree crest between two
// scraped grooves, a groove's rim; not the faces of a sphere of 16 segments (22.5 degrees).
inline constexpr float kCreaseAngleRad = 0.5235988F;  // 30 degrees
// Triangle t's unit normal from the positions (zero for a degenerate one, and for a sliver
// whose height is under 1/1000 of its longest side: its normal is noise): the one computation
// compute_creases and any incremental update of the creases share, so that both mark the same
// vertices to the bit.
glm::vec3 facet_normal(const MeshData& mesh, std::size_t triangle);
// Whether two faces with these unit normals (zero: degenerate, never a crease) meet at a crease:
// cos_angle is the cosine of the crease angle.
inline bool is_crease(const glm::vec3& n0, const glm::vec3& n1, float cos_angle) {
  const bool degenerate = glm::dot(n0, n0) == 0.0F || glm::dot(n1, n1) == 0.0F;
  return !degenerate && glm::dot(n0, n1) < cos_angle;
}
// creases[i] = 1 for each vertex of an edge that two triangles share and is_crease says of their
// normals (an edge of more than two triangles: of any two of them), else 0 (replaces
// mesh.creases). Boundary edges are not creases.
void compute_creases(MeshData& mesh, float angle_rad = kCreaseAngleRad);

// A latitude-longitude sphere with exact normals and one colour: test targets, cursor glyphs.
MeshData make_sphere(float radius_m, const glm::vec3& centre, const glm::vec3& color,
                     int segments = 64, int rings = 32);
// An axis-aligned box with flat faces (24 vertices): tool and hand glyphs.
MeshData make_box(const glm::vec3& half_extent_m, const glm::vec3& centre,
                  const glm::vec3& color);

enum class Shading : std::int32_t {
  kPhong = 0,     // diffuse + specular headlight-independent directional light
  kZebra = 1,     // reflection lines
  kNormals = 2,   // world normal as colour
  kScalar = 3,    // per-vertex scalar through a pseudo-colour scale, lit
  kUnlit = 4,     // vertex colour as is
};

struct MeshStyle {
  Shading shading = Shading::kPhong;
  bool wireframe = false;                 // edges drawn over the surface
  glm::vec3 wire_color{0.05F, 0.05F, 0.05F};
  float scalar_min = 0.0F;                // maps to blue
  float scalar_max = 1.0F;                // maps to red
  float zebra_stripes = 10.0F;            // stripe pairs over the reflected polar angle
};

struct MeshInstance {
  const MeshData* mesh = nullptr;
  glm::mat4 model{1.0F};  // object -> world
  MeshStyle style;
};

// Line segments (pairs of points) or points, in world coordinates, one rgb colour per point.
struct PolylineSet {
  std::vector<float> positions;
  std::vector<float> colors;  // empty: white
};
struct PointSet {
  std::vector<float> positions;
  std::vector<float> colors;  // empty: white
  float size_px = 4.0F;       // clamped to what the device supports
};

// Text drawn on top of everything, in image pixels from the top-left corner, in both eyes at a
// fixed depth: disparity_px > 0 shifts the left eye's copy right and the right eye's left, so the
// text floats in front of the zero-parallax plane (the screen on the workbench).
struct TextItem {
  std::string text;
  glm::vec2 origin_px{8.0F, 8.0F};
  float scale = 2.0F;  // image pixels per font pixel
  glm::vec3 color{1.0F, 1.0F, 1.0F};
  float disparity_px = 0.0F;
};

struct Scene {
  std::vector<MeshInstance> meshes;
  std::vector<PolylineSet> lines;
  std::vector<PointSet> points;
  std::vector<TextItem> texts;
  glm::vec4 clear_color{0.0F, 0.0F, 0.0F, 1.0F};
  glm::vec3 light_direction{0.3F, 0.6F, 1.0F};  // world frame, towards the light
};

}  // namespace sb::render
