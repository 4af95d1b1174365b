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

// A binary OFF file's content, whichever dialect it came in.
struct BinaryOff {
  int vertex_floats = 3;  // x y z [nx ny nz] per vertex
  std::vector<float> vertices;
  std::vector<std::int32_t> faces;  // per face its vertex count, then its indices
};

struct ScanResult {
  bool binary = false;
  std::size_t vertices = 0;
  std::size_t triangles = 0;        // after fanning polygons
  std::size_t degenerate_faces = 0;  // a vertex repeated within a face
  // Whether the file gives every vertex a normal (OpenMesh leaves the others' uninitialised).
  bool every_vertex_normal = false;
  // Binary OFF only, which read_mesh adds through OpenMesh's importer itself (OpenMesh's reader
  // takes only its own little-endian variant; mesh_scan.cpp, scan_binary_off).
  std::optional<BinaryOff> binary_off;
};

// Each throws MeshFileError naming `file`, the field and what was expected.
ScanResult scan_obj(std::string_view data, const std::string& file);
ScanResult scan_off(std::string_view data, const std::string& file);
ScanResult scan_ply(std::string_view data, const std::string& file);
ScanResult scan_stl(std::string_view data, const std::string& file);
ScanResult scan_om(std::string_view data, const std::string& file);

}  // namespace sb::modeling::detail
