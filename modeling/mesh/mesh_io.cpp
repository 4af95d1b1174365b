#include "modeling/mesh/mesh_io.h"

#include <algorithm>
#include <bit>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <sstream>
#include <system_error>

#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/IO/importer/ImporterT.hh>
#include <OpenMesh/Core/System/omstream.hh>
#include <fcntl.h>
#include <unistd.h>

#include "modeling/mesh/mesh_scan.h"

namespace sb::modeling {
namespace fs = std::filesystem;
namespace {

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

std::string read_all(const fs::path& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) {
    throw MeshFileError(path.string() + ": file: does not exist");
  }
  if (fs::is_directory(path, ec)) {
    throw MeshFileError(path.string() + ": file: is a directory; expected a mesh file");
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    throw std::runtime_error(path.string() + ": cannot open for reading");
  }
  std::ostringstream ss;
  ss << in.rdbuf();
  return std::move(ss).str();
}

// OpenMesh reports through its own streams; Sculptbench reports through MeshLoadReport.
void quiet_openmesh() {
  omerr().disable();
  omlog().disable();
  omout().disable();
}

// fsync of a file or folder; false (errno set) when it cannot be opened or the data did not
// reach the disk (a full disk may first say so here).
bool fsync_path(const fs::path& path, int flags) {
  const int fd = ::open(path.c_str(), flags);
  if (fd < 0) {
    return false;
  }
  const bool ok = ::fsync(fd) == 0;
  const int saved = errno;
  ::close(fd);
  errno = saved;
  return ok;
}

// Binary OFF as Geomview defines it (OpenMesh writes a little-endian variant without the faces'
// colour counts, which Geomview and CGAL misread): "[N]OFF BINARY", then big-endian 32-bit
// words: the counts, x y z [nx ny nz] per vertex, per face 3, its indices and 0 colours.
bool write_geomview_off(const TriMesh& mesh, const fs::path& path, bool normals) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) {
    return false;
  }
  out << (normals ? "NOFF BINARY\n" : "OFF BINARY\n");
  auto word = [&out](auto value) {
    static_assert(sizeof(value) == 4);
    const auto bits = std::bit_cast<std::uint32_t>(value);
    const char b[4] = {static_cast<char>(bits >> 24), static_cast<char>(bits >> 16),
                       static_cast<char>(bits >> 8), static_cast<char>(bits)};
    out.write(b, 4);
  };
  // Live elements only, numbered in order (a mesh may hold deleted ones).
  std::vector<std::int32_t> id(mesh.n_vertices(), -1);
  std::int32_t vertices = 0;
  for (const auto v : mesh.vertices()) {
    id[static_cast<std::size_t>(v.idx())] = vertices++;
  }
  word(vertices);
  word(static_cast<std::int32_t>(std::distance(mesh.faces().begin(), mesh.faces().end())));
  word(std::int32_t{0});
  for (const auto v : mesh.vertices()) {
    const auto& p = mesh.point(v);
    for (int k = 0; k < 3; ++k) {
      word(static_cast<float>(p[k]));
    }
    if (normals) {
      const auto& n = mesh.normal(v);
      for (int k = 0; k < 3; ++k) {
        word(static_cast<float>(n[k]));
      }
    }
  }
  for (const auto f : mesh.faces()) {
    word(std::int32_t{3});
    for (const auto v : mesh.fv_range(f)) {
      word(id[static_cast<std::size_t>(v.idx())]);
    }
    word(std::int32_t{0});
  }
  out.flush();
  return static_cast<bool>(out);
}

// The vertex normals a file gave, made unit length, when every one is finite and not zero; false,
// changing nothing, otherwise.
bool keep_file_normals(TriMesh& mesh) {
  for (const auto v : mesh.vertices()) {
    const auto& n = mesh.normal(v);
    const double len = n.norm();
    if (!std::isfinite(len) || !(len > 1e-12)) {
      return false;
    }
  }
  for (const auto v : mesh.vertices()) {
    mesh.set_normal(v, mesh.normal(v) / mesh.normal(v).norm());
  }
  return true;
}

}  // namespace

MeshFormat format_from_path(const fs::path& path) {
  const std::string ext = lower(path.extension().string());
  if (ext == ".obj") return MeshFormat::kObj;
  if (ext == ".ply") return MeshFormat::kPly;
  if (ext == ".stl") return MeshFormat::kStl;
  if (ext == ".off") return MeshFormat::kOff;
  if (ext == ".om") return MeshFormat::kOm;
  throw MeshFileError(path.string() + ": extension: '" + path.extension().string() +
                      "' is not a mesh format; expected .obj, .ply, .stl, .off or .om");
}

const char* format_name(MeshFormat format) {
  switch (format) {
    case MeshFormat::kObj: return "obj";
    case MeshFormat::kPly: return "ply";
    case MeshFormat::kStl: return "stl";
    case MeshFormat::kOff: return "off";
    case MeshFormat::kOm: return "om";
  }
  return "?";
}

TriMesh read_mesh(const fs::path& path, MeshLoadReport* report) {
  const MeshFormat format = format_from_path(path);
  const std::string data = read_all(path);
  const std::string file = path.string();

  detail::ScanResult scan;
  switch (format) {
    case MeshFormat::kObj: scan = detail::scan_obj(data, file); break;
    case MeshFormat::kPly: scan = detail::scan_ply(data, file); break;
    case MeshFormat::kStl: scan = detail::scan_stl(data, file); break;
    case MeshFormat::kOff: scan = detail::scan_off(data, file); break;
    case MeshFormat::kOm: scan = detail::scan_om(data, file); break;
  }

  quiet_openmesh();
  TriMesh mesh;
  OpenMesh::IO::Options opt;
  if (scan.binary) {
    opt += OpenMesh::IO::Options::Binary;
  }
  opt += OpenMesh::IO::Options::VertexNormal;  // on return: whether the file had them
  bool read_ok = true;
  if (scan.off) {
    // OFF, text or binary in either dialect: through the importer OpenMesh's readers use, so
    // that faces are added (or split at non-manifold vertices, or dropped) as for every other
    // format (mesh_scan.h, OffContent).
    const detail::OffContent& off = *scan.off;
    const auto values = static_cast<std::size_t>(off.vertex_values);
    const bool normals = values == 6;
    OpenMesh::IO::ImporterT<TriMesh> importer(mesh);
    importer.prepare();
    const std::size_t nv = off.vertices.size() / values;
    importer.reserve(static_cast<unsigned>(nv), static_cast<unsigned>(3 * nv),
                     static_cast<unsigned>(scan.triangles));
    for (std::size_t v = 0; v < nv; ++v) {
      const double* w = &off.vertices[v * values];
      const auto vh = importer.add_vertex(OpenMesh::Vec3d(w[0], w[1], w[2]));
      if (normals) {
        importer.set_normal(vh, OpenMesh::Vec3d(w[3], w[4], w[5]));
      }
    }
    OpenMesh::IO::BaseImporter::VHandles face;
    for (std::size_t k = 0; k < off.faces.size();) {
      const auto n = static_cast<std::size_t>(off.faces[k++]);
      face.clear();
      for (std::size_t q = 0; q < n; ++q) {
        face.emplace_back(off.faces[k++]);
      }
      importer.add_face(face);
    }
    importer.finish();
    opt = OpenMesh::IO::Options();
    if (normals) {
      opt += OpenMesh::IO::Options::VertexNormal;
    }
  } else {
    read_ok = OpenMesh::IO::read_mesh(mesh, file, opt);
  }
  if (!read_ok) {
    throw MeshFileError(file + ": " + format_name(format) +
                        ": OpenMesh could not read the file although its structure checked out; "
                        "expected a well-formed file");
  }
  if (format == MeshFormat::kOm &&
      (mesh.n_vertices() != scan.vertices || mesh.n_faces() != scan.triangles)) {
    throw MeshFileError(file + ": om: read " + std::to_string(mesh.n_vertices()) + " vertices and " +
                        std::to_string(mesh.n_faces()) + " faces, the header promised " +
                        std::to_string(scan.vertices) + " and " + std::to_string(scan.triangles) +
                        "; the file is truncated or corrupt");
  }
  if (format == MeshFormat::kObj && scan.obj_points.size() == 3 * mesh.n_vertices()) {
    // The coordinates as the scan read them, in double (OpenMesh adds OBJ vertices in order).
    for (const auto v : mesh.vertices()) {
      const auto i = static_cast<std::size_t>(v.idx());
      mesh.set_point(v, TriMesh::Point(scan.obj_points[3 * i], scan.obj_points[3 * i + 1],
                                       scan.obj_points[3 * i + 2]));
    }
  }
  for (const auto v : mesh.vertices()) {
    const auto& p = mesh.point(v);
    if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2])) {
      throw MeshFileError(file + ": vertex " + std::to_string(v.idx()) +
                          ": coordinate is not finite; expected finite numbers");
    }
  }
  mesh.update_face_normals();
  // Only where the file gave every vertex its normal and OpenMesh added every face as it came.
  const bool normals_from_file = opt.vertex_has_normal() && scan.every_vertex_normal &&
                                 mesh.n_vertices() == scan.vertices &&
                                 mesh.n_faces() == scan.triangles && keep_file_normals(mesh);
  if (!normals_from_file) {
    mesh.update_vertex_normals();
  }

  if (report) {
    report->normals_from_file = normals_from_file;
    report->format = format;
    report->binary = scan.binary;
    report->expected_faces = scan.triangles;
    report->expected_vertices = scan.vertices;
    report->faces_dropped = scan.triangles > mesh.n_faces() ? scan.triangles - mesh.n_faces() : 0;
    report->vertices_split =
        mesh.n_vertices() > scan.vertices ? mesh.n_vertices() - scan.vertices : 0;
    report->degenerate_input_faces = scan.degenerate_faces;
  }
  return mesh;
}

void write_mesh(const TriMesh& mesh, const fs::path& path, const MeshWriteOptions& options) {
  const MeshFormat format = format_from_path(path);
  quiet_openmesh();
  const fs::path dir = path.has_parent_path() ? path.parent_path() : fs::path(".");
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    throw std::runtime_error(path.string() + ": folder " + dir.string() + " does not exist");
  }
  if (fs::is_directory(path, ec)) {
    throw MeshFileError(path.string() + ": is a folder; expected the path of a mesh file to write");
  }
  // Same folder (so rename is atomic), same extension (so OpenMesh picks the writer).
  std::string tmp_name = ".";
  tmp_name += path.stem().string();
  tmp_name += ".tmp-";
  tmp_name += std::to_string(::getpid());
  tmp_name += path.extension().string();
  const fs::path tmp = dir / tmp_name;
  OpenMesh::IO::Options opt;
  if (options.binary || format == MeshFormat::kOm) {
    opt += OpenMesh::IO::Options::Binary;
  }
  if (options.vertex_normals && format != MeshFormat::kStl) {
    opt += OpenMesh::IO::Options::VertexNormal;
  }
  // Written through a stream of our own, whose every write and the close are checked: OpenMesh's
  // writers do not check theirs, and on a full disk wrote a truncated file and said it was
  // written (a session then named a truncated mesh and removed the good one).
  bool ok = false;
  int error = 0;
  errno = 0;
  if (format == MeshFormat::kOff && options.binary) {
    ok = write_geomview_off(mesh, tmp, options.vertex_normals);
    error = errno;
  } else {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (out) {
      ok = OpenMesh::IO::write_mesh(mesh, out, path.extension().string(), opt,
                                    static_cast<std::streamsize>(options.precision));
      out.close();
      ok = ok && !out.fail();
    }
    error = errno;
  }
  if (ok && !fsync_path(tmp, O_RDWR)) {
    ok = false;
    error = errno;
  }
  if (!ok) {
    fs::remove(tmp, ec);
    throw std::runtime_error(path.string() + ": writing " + format_name(format) + " failed" +
                             (error != 0 ? std::string(" (") + std::strerror(error) + ")" : ""));
  }
  fs::rename(tmp, path, ec);
  if (ec) {
    const std::string why = ec.message();  // (before remove() sets ec again)
    fs::remove(tmp, ec);
    throw std::runtime_error(path.string() + ": rename of the temporary file failed: " + why);
  }
  fsync_path(dir, O_RDONLY | O_DIRECTORY);
}

}  // namespace sb::modeling
