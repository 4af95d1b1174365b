// The app's one boundary to render/: modeling meshes into render::MeshData, and the stereo set-up
// (workbench, hmd, monitor) from command-line values and an optional --view JSON file.
//
// View file (JSON, all fields optional except format/version; metres and radians):
//   {"format": "sculptbench-view", "version": 1,
//    "setup": "workbench" | "hmd" | "monitor",
//    "head": {"position": [x, y, z], "orientation_wxyz": [w, x, y, z]},
//    "ipd_m": 0.064, "near_m": 0.01, "far_m": 10,
//    "screen": {"lower_left": [..], "lower_right": [..], "upper_left": [..]},      (workbench)
//    "eyes": {"offsets": [[..], [..]],                                             (hmd)
//             "fov_rad": [{"left": -0.8, "right": 0.8, "up": 0.8, "down": -0.8}, {..}]},
//    "monitor": {"target": [..], "up": [..], "vertical_fov_rad": 0.7,
//                "convergence_m": 0.6}}
// Command-line --head and --ipd override the file.
//
// Threading: main thread.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "haptics/devices/glove.h"
#include "modeling/mesh/mesh.h"
#include "render/glyphs.h"
#include "render/scene.h"
#include "render/stereo_math.h"

namespace sb::app {

inline constexpr glm::vec3 kClayColor{0.80F, 0.62F, 0.48F};
enum class RenderNormals { kFromFaces, kMesh };

// Positions, normals and a clay colour per vertex; one triangle per face. The normals are
// area-weighted from the faces, with the vertices of sharp edges marked as creases
// (render::compute_creases), or the mesh's own vertex normals (kMesh: a polygonised field's
// gradient, or those a file came with; no creases).
render::MeshData to_render_mesh(const modeling::TriMesh& mesh,
                                const glm::vec3& color = kClayColor,
                                RenderNormals normals = RenderNormals::kFromFaces);

// A render copy of a mesh that an editor changes in place (modeling/flow/mutation.h): vertex slot
// i is the mesh's vertex i and triangle slot j its face j (a deleted face is a degenerate
// triangle), so that an edit is taken by rewriting only the vertices and faces the editor's touch
// log lists and what was added, with the normals and creases around them, and the renderer is
// told those runs (render::mark_changed) instead of copying the whole mesh. Normals are
// area-weighted as in render::compute_vertex_normals, creases as render::compute_creases marks
// them. Threading: the mesh's owner.
class RenderMeshSync {
 public:
  explicit RenderMeshSync(const glm::vec3& color = {0.80F, 0.62F, 0.48F}) : color_(color) {}
  // Takes the whole mesh (the first time, and after anything the touch log does not cover:
  // garbage collection, a new mesh; undo, redo and aborts are logged).
  void rebuild(const modeling::TriMesh& mesh);
  // Takes the listed vertices (positions) and faces (indices), the vertices and faces added
  // since the last call, and the normals and creases of every vertex around them; drops the slots
  // past the mesh's sizes when it has fewer (an undo, MeshEditor::compact_tail: what moved into a
  // lower slot is in the log); rebuilds instead when nothing was taken yet. Out-of-range entries
  // are ignored.
  void update(const modeling::TriMesh& mesh, const std::vector<int>& vertices,
              const std::vector<int>& faces);
  const render::MeshData& data() const { return data_; }
  // Vertices whose position or normal the last call rewrote.
  std::size_t vertices_written() const { return vertices_written_; }

 private:
  void write_face(const modeling::TriMesh& mesh, std::size_t f);
  glm::vec3 color_;
  render::MeshData data_;
  bool built_ = false;
  std::vector<std::uint32_t> stamp_;  // per vertex: the call that last queued its normal
  std::uint32_t epoch_ = 0;
  std::vector<int> renormal_;
  struct FanFace {
    int face;
    glm::vec3 normal;
  };
  std::vector<FanFace> fan_;  // scratch: the faces around one vertex
  std::size_t vertices_written_ = 0;
};

// The hand glyph of a glove reading at a tracked hand pose (hand frame of render/glyphs.h):
// flexion from the MCP/PIP/DIP (thumb: roll, MCP, IP) angles, abduction from the spreads between
// neighbouring fingers (the little finger's adds to the ring finger's).
render::HandGlyph hand_glyph_from_glove(const Eigen::Isometry3d& T_world_hand,
                                        const haptics::GloveAngles& angles_rad, bool left);

struct ViewOptions {
  std::string setup;                 // empty: from the view file, else workbench
  std::optional<glm::vec3> head;     // --head
  std::optional<float> ipd_m;        // --ipd
  std::string view_file;             // --view
  // The world box of what is drawn: the near and far planes a view file does not set are
  // fitted to it (far at least 10 m, past its farthest corner; near at least 0.01 m, up to half
  // its distance), so that a model far from the head is drawn, not cut by a 10 m far plane. A
  // view file's own planes are kept, with a warning when the box lies outside them.
  std::optional<std::array<glm::vec3, 2>> depth_of;
};

// The rake glyph (render/glyphs.h) where a blade frame (modeling/scraping/rake.h: edge along x,
// the blade rising along y) puts it: the glyph's blade rises along its own +z from the edge
// on its x axis, so its y and z are the blade's -z and y.
render::MeshData rake_glyph_mesh(const Eigen::Isometry3d& T_world_blade, double width_m, double height_m);

// Builds both eyes' views for an image of aspect width/height. Throws UsageError naming the file,
// field and value for bad input. The workbench's default screen (no view file, or one without a
// "screen") is 0.6 m high and as wide as the image's aspect makes it, so that pixels are square;
// a screen from the file is the physical one and is kept (a warning says when the image's aspect
// differs from it by more than 2%: the picture is then stretched as that screen would show it).
render::StereoViews make_views(const ViewOptions& options, float aspect);

// "X,Y,Z" -> vector; "WxH" -> size. Throw UsageError naming the option.
glm::vec3 parse_vec3(const std::string& text, const std::string& option);
std::pair<int, int> parse_size(const std::string& text, const std::string& option);

}  // namespace sb::app
