// The clay of a session's clay tools (the rake, app/rake_tool.h; the sander, app/sander_tool.h)
// and the strokes they make on it.
//
// The clay: a box meshed with `cells` cells along its longest side (optionally roughened: every
// vertex of the top face raised or lowered by a seeded uniform amount within +-roughness_m, as a
// buck roughly shaped by hand), or a mesh file. It is edited through one MeshEditor (the mutation
// layer: exact undo, manifold kept).
//
// Strokes: a tool calls begin_edit() before each geometry update's edit and end_edit(moved)
// after it, holding no mesh handle from one update to the next (end_edit may compact the
// stroke's garbage, which renumbers the elements the stroke made). A stroke runs from the
// first update that moves the surface until kStrokeEndUpdates updates in a row move nothing;
// it is then one operation in the session's History ("<tool>: stroke N"): undo restores the
// exact mesh before the stroke, redo brings it back, and either calls the tool's on_change (to
// republish its snapshot).
//
// Threading: the simulation thread.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "app/history.h"
#include "modeling/flow/mutation.h"
#include "modeling/mesh/mesh.h"

namespace sb::app {

struct ClaySpec {
  Eigen::Vector3d box_min_m{-0.08, -0.06, -0.06};
  Eigen::Vector3d box_max_m{0.08, 0.0, 0.06};
  int box_cells = 48;
  double roughness_m = 0.0;   // top face of the box only
  std::uint64_t seed = 1;     // of the roughness
  std::string mesh_path;      // non-empty: the clay is this mesh file instead of the box
  std::optional<modeling::TriMesh> mesh;  // set: the clay is this mesh (a recovered session)
};

inline constexpr int kStrokeEndUpdates = 6;  // 0.1 s at 60 Hz
// Deleted elements a stroke's remeshing leaves before an update compacts them
// (MeshEditor::compact_tail), and every one at the stroke's end: a deep stroke's tail is
// mostly garbage, which would otherwise stay in the mesh for the whole session.
inline constexpr std::size_t kStrokeCompactElements = 16384;

class ClayStrokes {
 public:
  // Throws std::invalid_argument (bad box) or the mesh reader's errors.
  ClayStrokes(const ClaySpec& spec, std::string tool);
  ClayStrokes(const ClayStrokes&) = delete;
  ClayStrokes& operator=(const ClayStrokes&) = delete;

  modeling::flow::MeshEditor& editor() { return *editor_; }
  const modeling::flow::MeshEditor& editor() const { return *editor_; }
  const modeling::TriMesh& mesh() const { return mesh_; }
  double mean_edge_m() const { return mean_edge_m_; }

  void begin_edit();
  void end_edit(std::size_t moved_vertices);
  // Ends an open stroke (records it).
  void finish();

  // The history every stroke is recorded in (null: none); the editor then keeps what it limits.
  void set_history(History* history, std::function<void()> on_change);

  // Writes the clay (a compact copy: the editor keeps deleted elements) as a binary PLY and
  // returns its report: faces, closed, manifold, genus, volume, removed volume, strokes.
  nlohmann::json write(const std::filesystem::path& path) const;

 private:
  void end_stroke();

  std::string tool_;
  modeling::TriMesh mesh_;
  std::unique_ptr<modeling::flow::MeshEditor> editor_;
  History* history_ = nullptr;
  std::function<void()> on_change_;
  double mean_edge_m_ = 0.0;
  double initial_volume_m3_ = 0.0;
  bool stroke_open_ = false;
  int idle_updates_ = 0;
  int strokes_ = 0;
  std::uint64_t moved_vertices_ = 0;
};

}  // namespace sb::app
