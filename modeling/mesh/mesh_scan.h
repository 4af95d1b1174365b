// Internal to modeling/mesh: structural validation of mesh files before OpenMesh reads them.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "modeling/mesh/mesh_io.h"

namespace sb::modeling::detail {

// An OFF file's content (text or binary, either dialect), which read_mesh adds through OpenMesh's
// importer itself: OpenMesh's OFF reader takes only its own little-endian binary variant, and
// its text reader neither skips comments nor finds counts on the "OFF" line.
struct OffContent {
  int vertex_values = 3;  // x y z [nx ny nz] per vertex
  std::vector<double> vertices;
  std::vector<std::int32_t> faces;  // per face its vertex count, then its indices
};

struct ScanResult {
  bool binary = false;
  std::size_t vertices = 0;
  std::size_t triangles = 0;        // after fanning polygons
  std::size_t degenerate_faces = 0;  // a vertex repeated within a face
  // Whether the file gives every vertex a normal (OpenMesh leaves the others' uninitialised).
  bool every_vertex_normal = false;
  // OFF only (see OffContent).
  std::optional<OffContent> off;
  // OBJ only: x y z of every vertex in file order, in double precision (OpenMesh's OBJ reader
  // parses floats: a mesh a kilometre from its origin lost millimetres, and its shape).
  std::vector<double> obj_points;
};

// Each throws MeshFileError naming `file`, the field and what was expected.
ScanResult scan_obj(std::string_view data, const std::string& file);
ScanResult scan_off(std::string_view data, const std::string& file);
ScanResult scan_ply(std::string_view data, const std::string& file);
ScanResult scan_stl(std::string_view data, const std::string& file);
ScanResult scan_om(std::string_view data, const std::string& file);

}  // namespace sb::modeling::detail
