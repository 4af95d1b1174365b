// Reading and writing mesh files through OpenMesh: OBJ, PLY (ASCII and binary), STL (ASCII and
// binary), OFF (ASCII and binary), OM. OFF is the exception to "through OpenMesh": OpenMesh's
// OFF reader knows only its own little-endian binary variant and reads neither comments nor
// counts on the "OFF" line, so the scan's own reading of an OFF file (mesh_scan.h, OffContent)
// goes into the mesh through OpenMesh's importer, and binary OFF is written as Geomview defines
// it (big-endian, colour counts).
//
// Reading validates the file before OpenMesh sees it (counts against the file's size, every
// coordinate and vertex normal finite, every face index and OBJ normal reference in range, an OM
// file's chunks and half-edge connectivity consistent, nothing truncated), so that a bad file is a
// clear error and never a crash or a silently wrong mesh. Vertex normals are the file's where it
// gives every vertex one (OpenMesh leaves the others uninitialised), the faces' area-weighted
// average otherwise. Writing is atomic: a temporary file in the same folder, flushed to disk,
// renamed over the target, so a crash never leaves a broken file behind.
//
// Threading: any thread; OpenMesh's reader registry is process-global, so the app calls these
// from one thread at a time.
#pragma once

#include <cstddef>
#include <filesystem>
#include <stdexcept>
#include <string>

#include "modeling/mesh/mesh.h"

namespace sb::modeling {

enum class MeshFormat { kObj, kPly, kStl, kOff, kOm };

// Bad input: the message reads "FILE: FIELD: what was found; what was expected".
class MeshFileError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

// Chooses the format from the extension (case-insensitive). Throws MeshFileError otherwise.
MeshFormat format_from_path(const std::filesystem::path& path);
const char* format_name(MeshFormat format);

struct MeshLoadReport {
  MeshFormat format = MeshFormat::kObj;
  bool binary = false;
  std::size_t expected_faces = 0;    // triangles the file describes (polygons fanned)
  std::size_t expected_vertices = 0;  // distinct vertices the file describes
  std::size_t faces_dropped = 0;     // could not be added at all
  std::size_t vertices_split = 0;    // duplicated by OpenMesh to add a face at a non-manifold edge
  std::size_t degenerate_input_faces = 0;  // repeated vertex within one face in the file
  // Whether the vertex normals are the file's (made unit length: every vertex had a finite,
  // non-zero one) rather than computed from the faces (area-weighted), as they are otherwise.
  bool normals_from_file = false;

  std::size_t repairs() const { return faces_dropped + vertices_split; }
};

// Reads and validates. Throws MeshFileError for bad input (exit code 2 in the app) and
// std::runtime_error when the file cannot be opened for another reason.
TriMesh read_mesh(const std::filesystem::path& path, MeshLoadReport* report = nullptr);

struct MeshWriteOptions {
  bool binary = false;  // PLY, STL and OFF; OM is always binary, OBJ always text
  int precision = 10;   // significant digits in text formats
  // The mesh's vertex normals too (OBJ vn, PLY nx ny nz, OFF as NOFF, OM), for meshes whose
  // normals are worth more than the faces' average: a polygonised field's gradient, or normals a
  // file came with. STL holds only facet normals (from the faces) and ignores this.
  bool vertex_normals = false;
};

// Atomic write. Throws MeshFileError for an unknown extension or a folder at path,
// std::runtime_error on I/O failure.
void write_mesh(const TriMesh& mesh, const std::filesystem::path& path,
                const MeshWriteOptions& options = {});

}  // namespace sb::modeling
