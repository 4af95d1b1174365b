// Mesh files: round trips through every format, atomic writes, and every kind of bad input
// rejected with a message that names the file and the problem.
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "modeling/mesh/mesh_info.h"
#include "modeling/mesh/mesh_io.h"
#include "modeling/mesh/primitives.h"

namespace sb::modeling {
namespace {
namespace fs = std::filesystem;

class MeshIo : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(::testing::TempDir()) /
           ("sb_mesh_io_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  fs::path write_text(const std::string& name, const std::string& text) {
    const fs::path p = dir_ / name;
    std::ofstream(p, std::ios::binary) << text;
    return p;
  }
  fs::path write_bytes(const std::string& name, const std::string& bytes) {
    return write_text(name, bytes);
  }
  // Expects read_mesh to throw MeshFileError whose message names the file and holds `needle`.
  void expect_rejected(const fs::path& p, const std::string& needle) {
    try {
      read_mesh(p);
      ADD_FAILURE() << p << " was accepted";
    } catch (const MeshFileError& e) {
      const std::string msg = e.what();
      EXPECT_NE(msg.find(p.string()), std::string::npos) << msg;
      EXPECT_NE(msg.find(needle), std::string::npos) << "'" << needle << "' not in: " << msg;
      EXPECT_EQ(msg.find('\n'), std::string::npos) << "message must be one line: " << msg;
    }
  }

  fs::path dir_;
};

// A little-endian binary PLY of 3 vertices with the given float properties (values: 3 times as many
// as properties) and one triangle.
std::string binary_ply_triangle(const std::vector<std::string>& properties, const std::vector<float>& values) {
  std::string ply = "ply\nformat binary_little_endian 1.0\nelement vertex 3\n";
  for (const auto& p : properties) {
    ply += "property float " + p + "\n";
  }
  ply += "element face 1\nproperty list uchar int vertex_indices\nend_header\n";
  ply.append(reinterpret_cast<const char*>(values.data()), values.size() * sizeof(float));
  const unsigned char count = 3;
  const std::int32_t idx[3] = {0, 1, 2};
  ply.append(reinterpret_cast<const char*>(&count), 1);
  ply.append(reinterpret_cast<const char*>(idx), sizeof(idx));
  return ply;
}

// 32-bit words of a binary OFF file, in either byte order.
class OffWords {
 public:
  explicit OffWords(bool big_endian) : big_(big_endian) {}
  OffWords& i(std::int32_t v) { return put(std::bit_cast<std::uint32_t>(v)); }
  OffWords& f(float v) { return put(std::bit_cast<std::uint32_t>(v)); }
  const std::string& bytes() const { return s_; }

 private:
  OffWords& put(std::uint32_t u) {
    for (int k = 0; k < 4; ++k) {
      const int shift = big_ ? 24 - 8 * k : 8 * k;
      s_.push_back(static_cast<char>((u >> shift) & 0xFFu));
    }
    return *this;
  }
  bool big_;
  std::string s_;
};

// The largest distance from a vertex of a to the nearest vertex of b.
double max_vertex_distance(const TriMesh& a, const TriMesh& b) {
  double worst = 0.0;
  for (const auto va : a.vertices()) {
    double best = std::numeric_limits<double>::infinity();
    for (const auto vb : b.vertices()) {
      best = std::min(best, (a.point(va) - b.point(vb)).norm());
    }
    worst = std::max(worst, best);
  }
  return worst;
}

struct Format {
  const char* ext;
  bool binary;
};

class MeshRoundTrip : public MeshIo, public ::testing::WithParamInterface<Format> {};

TEST_P(MeshRoundTrip, KeepsCountsAndGeometry) {
  const auto [ext, binary] = GetParam();
  const TriMesh original = make_icosphere(0.25, 3, {0.1, -0.2, 0.3});
  const fs::path p = dir_ / (std::string("sphere") + ext);
  write_mesh(original, p, {.binary = binary});
  MeshLoadReport report;
  const TriMesh back = read_mesh(p, &report);
  EXPECT_EQ(back.n_vertices(), original.n_vertices());
  EXPECT_EQ(back.n_faces(), original.n_faces());
  EXPECT_EQ(report.faces_dropped, 0U);
  EXPECT_EQ(report.binary, binary || std::string(ext) == ".om");
  // Binary PLY and STL store float32: allow for that, relative to the 0.25 m radius.
  EXPECT_LT(max_vertex_distance(back, original), 1e-6);
  const auto a = compute_mesh_info(original);
  const auto b = compute_mesh_info(back);
  EXPECT_NEAR(b.area, a.area, 1e-6 * a.area);
  EXPECT_NEAR(*b.volume, *a.volume, 1e-6 * *a.volume);
  EXPECT_EQ(*b.genus, 0);
  EXPECT_TRUE(b.outward_oriented);
}

INSTANTIATE_TEST_SUITE_P(AllFormats, MeshRoundTrip,
                         ::testing::Values(Format{".obj", false}, Format{".ply", false},
                                           Format{".ply", true}, Format{".stl", false},
                                           Format{".stl", true}, Format{".off", false},
                                           Format{".off", true}, Format{".om", true}),
                         [](const auto& p) {
                           return std::string(p.param.ext + 1) +
                                  (p.param.binary ? "_binary" : "_ascii");
                         });

// Vertex normals that are not the faces' average (each vertex's turned 0.3 rad about z) survive
// a round trip where the format holds them; elsewhere, and by default, the normals read back are
// the faces' (area-weighted).
TEST_P(MeshRoundTrip, KeepsVertexNormalsWhenAskedAndTheFormatHoldsThem) {
  const auto [ext, binary] = GetParam();
  TriMesh original = make_icosphere(0.25, 2, {0.1, -0.2, 0.3});
  const Eigen::AngleAxisd turn(0.3, Eigen::Vector3d::UnitZ());
  for (const auto v : original.vertices()) {
    const auto& n = original.normal(v);
    const Eigen::Vector3d t = turn * Eigen::Vector3d(n[0], n[1], n[2]);
    original.set_normal(v, OpenMesh::Vec3d(t.x(), t.y(), t.z()));
  }
  const bool holds = std::string(ext) != ".stl";
  for (const bool ask : {false, true}) {
    const fs::path p = dir_ / (std::string(ask ? "with" : "without") + ext);
    write_mesh(original, p, {.binary = binary, .vertex_normals = ask});
    MeshLoadReport report;
    const TriMesh back = read_mesh(p, &report);
    ASSERT_EQ(back.n_vertices(), original.n_vertices());
    EXPECT_EQ(report.normals_from_file, ask && holds) << p;
    TriMesh faces_average = back;
    faces_average.update_vertex_normals();
    double from_original = 0.0;
    double from_faces = 0.0;
    for (const auto v : back.vertices()) {
      // Formats that hold normals keep the vertex order.
      from_original = std::max(from_original, (back.normal(v) - original.normal(v)).norm());
      from_faces = std::max(from_faces, (back.normal(v) - faces_average.normal(v)).norm());
      EXPECT_NEAR(back.normal(v).norm(), 1.0, 1e-9);
    }
    if (ask && holds) {
      EXPECT_LT(from_original, 1e-6) << p;  // float32 in binary PLY
    } else {
      EXPECT_EQ(from_faces, 0.0) << p;
    }
  }
}

TEST_F(MeshIo, BadVertexNormalsAreRejectedAndMissingOnesComputed) {
  const std::string tet_v = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n";
  const std::string tet_f = "f 1//1 3//1 2//1\nf 1//1 2//1 4//1\nf 1//1 4//1 3//1\nf 2//1 3//1 4//1\n";
  expect_rejected(write_text("nan_vn.obj", tet_v + "vn nan 0 1\n" + tet_f), "normal 'nan' is not finite");
  expect_rejected(write_text("short_vn.obj", tet_v + "vn 0 1\n" + tet_f), "missing normal");
  expect_rejected(write_text("ref_vn.obj", tet_v + "vn 0 0 1\nf 1//2 3//1 2//1\n"),
                  "normal reference in '1//2' is not one of the 1 normals");
  expect_rejected(
      write_text("nan_n.off", "NOFF\n3 1 0\n0 0 0 0 0 1\n1 0 0 nan 0 1\n0 1 0 0 0 1\n3 0 1 2\n"),
      "vertex 1 (line 4): normal 'nan' is not finite");
  const std::string ply_head =
      "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
      "property float nx\nproperty float ny\nproperty float nz\nelement face 1\n"
      "property list uchar int vertex_indices\nend_header\n";
  expect_rejected(write_text("nan_n.ply", "ply\nformat ascii 1.0\n" + ply_head +
                                              "0 0 0 0 0 1\n1 0 0 0 0 1\n0 1 0 0 inf 1\n3 0 1 2\n"),
                  "vertex 2: normal ny is not finite");
  const float nan = std::numeric_limits<float>::quiet_NaN();
  expect_rejected(write_bytes("nan_n_binary.ply",
                              binary_ply_triangle({"x", "y", "z", "nx", "ny", "nz"},
                                                  {0, 0, 0, 0, 0, 1, 1, 0, 0, nan, 0, 1, 0, 1, 0, 0, 0, 1})),
                  "vertex 1: normal nx is not finite");
  // A zero normal, or a vertex no face gives one: the faces' normals for every vertex.
  for (const std::string& obj :
       {tet_v + "vn 0 0 0\n" + tet_f,
        tet_v + "vn 0 0 1\nf 1//1 3//1 2//1\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"}) {
    MeshLoadReport report;
    const TriMesh m = read_mesh(write_text("computed.obj", obj), &report);
    EXPECT_FALSE(report.normals_from_file);
    TriMesh expected = m;
    expected.update_vertex_normals();
    for (const auto vh : m.vertices()) {
      EXPECT_EQ(m.normal(vh), expected.normal(vh));
    }
  }
}

// OpenMesh's OM reader aborts on chunk shapes it does not expect and builds whatever connectivity
// the indices say: a damaged OM file must be an error, never a crash. The icosphere's file (OM 2.2):
// header, positions (float64), halfedge topology (next, to-vertex, face per halfedge, int16),
// vertex and face topology, end marker.
TEST_F(MeshIo, DamagedOmFilesAreRejected) {
  const fs::path good = dir_ / "good.om";
  write_mesh(make_icosphere(1.0, 1), good);  // 42 vertices, 80 faces, 120 edges
  std::string bytes;
  {
    std::ifstream in(good, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  ASSERT_EQ(read_mesh(good).n_faces(), 80U);
  const std::size_t pos = 16 + 2 + 42 * 24;  // the halfedge chunk's header
  ASSERT_EQ(static_cast<unsigned char>(bytes[pos]) >> 2 & 7, 6);  // entity: halfedge
  const std::size_t he = pos + 2;                                   // its first halfedge
  auto put16 = [](std::string b, std::size_t at, std::int16_t v) {
    std::memcpy(b.data() + at, &v, 2);
    return b;
  };
  expect_rejected(write_bytes("next_range.om", put16(bytes, he, 240)), "index out of range");
  expect_rejected(write_bytes("vertex_range.om", put16(bytes, he + 2, 42)), "index out of range");
  expect_rejected(write_bytes("face_range.om", put16(bytes, he + 4, 80)), "index out of range");
  // In range but wrong: the first halfedge's next is itself, or it changes face.
  expect_rejected(write_bytes("next_wrong.om", put16(bytes, he, 0)), "connectivity is corrupt");
  std::int16_t f0 = 0;
  std::memcpy(&f0, bytes.data() + he + 4, 2);
  expect_rejected(write_bytes("face_wrong.om", put16(bytes, he + 4, static_cast<std::int16_t>((f0 + 1) % 80))),
                  "corrupt");
  // A vertex's halfedge that does not start at it (the vertex chunk follows the halfedges).
  const std::size_t vtopo = he + 120 * 12 + 2;
  std::int16_t h0 = 0;
  std::memcpy(&h0, bytes.data() + vtopo, 2);
  expect_rejected(write_bytes("vertex_he.om", put16(bytes, vtopo, static_cast<std::int16_t>(h0 ^ 1))),
                  "does not start at it");
  // A chunk OpenMesh would assert on (positions of dimension 2), a custom property, an unknown
  // version, no end marker, bytes after it.
  std::string dim2 = bytes;
  dim2[17] = static_cast<char>((static_cast<unsigned char>(dim2[17]) & ~0x38) | 0x08);
  expect_rejected(write_bytes("dim2.om", dim2), "expected only positions, normals and topology");
  std::string named = bytes;
  named[16] = static_cast<char>(named[16] | 0x02);
  expect_rejected(write_bytes("named.om", named), "custom");
  std::string v1 = bytes;
  v1[3] = 0x20;
  expect_rejected(write_bytes("v1.om", v1), "expected version 2");
  expect_rejected(write_bytes("no_end.om", bytes.substr(0, bytes.size() - 2)), "truncated");
  expect_rejected(write_bytes("trailing.om", bytes + "xyz"), "after the end-of-chunks marker");
}

TEST_F(MeshIo, OpenMeshesAndNormalsRoundTripThroughOm) {
  // A cube with its top missing: boundary halfedges (no face) and a boundary loop.
  TriMesh open = make_box({0, 0, 0}, {1, 1, 1}, 2);
  std::vector<TriMesh::FaceHandle> top;
  for (const auto f : open.faces()) {
    bool up = true;
    for (const auto v : open.fv_range(f)) {
      up = up && open.point(v)[2] > 0.999;
    }
    if (up) {
      top.push_back(f);
    }
  }
  ASSERT_FALSE(top.empty());
  open.request_face_status();
  for (const auto f : top) {
    open.delete_face(f, true);
  }
  open.garbage_collection();
  const fs::path p = dir_ / "open.om";
  write_mesh(open, p, {.vertex_normals = true});
  MeshLoadReport report;
  const TriMesh back = read_mesh(p, &report);
  EXPECT_EQ(back.n_faces(), open.n_faces());
  EXPECT_EQ(compute_mesh_info(back).boundary_loops, 1U);
  EXPECT_TRUE(report.normals_from_file);
}

TEST_F(MeshIo, TorusRoundTripKeepsGenus) {
  const fs::path p = dir_ / "torus.ply";
  write_mesh(make_torus(1.0, 0.4, 24, 12), p, {.binary = true});
  EXPECT_EQ(*compute_mesh_info(read_mesh(p)).genus, 1);
}

TEST_F(MeshIo, WriteIsAtomicAndLeavesNoTemporaryFiles) {
  const fs::path p = dir_ / "model.obj";
  write_text("model.obj", "previous content");
  write_mesh(make_icosphere(1.0, 1), p);
  EXPECT_EQ(read_mesh(p).n_faces(), 80U);
  std::size_t files = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir_)) {
    ++files;
  }
  EXPECT_EQ(files, 1U);
}

TEST_F(MeshIo, WriteToAMissingFolderFailsWithoutTouchingAnything) {
  EXPECT_THROW(write_mesh(make_icosphere(1.0, 0), dir_ / "nope" / "a.obj"), std::runtime_error);
  EXPECT_THROW(write_mesh(make_icosphere(1.0, 0), dir_ / "a.xyz"), MeshFileError);
}

TEST_F(MeshIo, UnknownExtensionAndMissingFile) {
  expect_rejected(write_text("a.xyz", "v 0 0 0"), "expected .obj, .ply, .stl, .off or .om");
  expect_rejected(dir_ / "missing.obj", "does not exist");
}

TEST_F(MeshIo, EmptyFilesAreRejectedInEveryFormat) {
  for (const char* ext : {".obj", ".ply", ".stl", ".off", ".om"}) {
    expect_rejected(write_text(std::string("empty") + ext, ""), "empty");
  }
}

TEST_F(MeshIo, NonFiniteCoordinatesAreRejected) {
  expect_rejected(write_text("nan.obj", "v 0 0 0\nv 1 nan 0\nv 0 1 0\nf 1 2 3\n"), "not finite");
  expect_rejected(write_text("inf.obj", "v 0 0 0\nv 1 0 0\nv 0 inf 0\nf 1 2 3\n"), "not finite");
  expect_rejected(write_text("nan.off", "OFF\n3 1 0\n0 0 0\n1 0 0\nnan 1 0\n3 0 1 2\n"), "not finite");
  expect_rejected(write_text("nan.ply",
                             "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                             "property float y\nproperty float z\nelement face 1\n"
                             "property list uchar int vertex_indices\nend_header\n"
                             "0 0 0\n1 0 0\n0 -inf 0\n3 0 1 2\n"),
                  "not finite");
  expect_rejected(write_text("nan.stl",
                             "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\n"
                             "vertex 1 0 0\nvertex 0 NaN 0\nendloop\nendfacet\nendsolid x\n"),
                  "not finite");
  // Binary STL with a NaN coordinate.
  std::string stl(84 + 50, '\0');
  const std::uint32_t n = 1;
  std::memcpy(stl.data() + 80, &n, 4);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  std::memcpy(stl.data() + 84 + 12 + 4, &nan, 4);
  expect_rejected(write_bytes("nan_binary.stl", stl), "not finite");
  // Binary PLY with an infinite coordinate.
  expect_rejected(write_bytes("inf_binary.ply",
                              binary_ply_triangle({"x", "y", "z"}, {0, 0, 0, 1, 0, 0, 0,
                                                                    std::numeric_limits<float>::infinity(), 0})),
                  "not finite");
}

// Finite but huge coordinates: past float's range OpenMesh's readers made them infinite and
// dropped the vertex's faces without a word (a tetrahedron with one at 1e39 read as 1 face).
TEST_F(MeshIo, CoordinatesBeyondTheirRangeAreRejected) {
  const std::string tet_f = "f 1 2 3\nf 1 3 4\nf 1 4 2\nf 2 4 3\n";
  expect_rejected(write_text("big.obj", "v 0 0 0\nv 1e39 0 0\nv 0 1 0\nv 0 0 1\n" + tet_f),
                  "coordinate 1e+39 is out of range");
  expect_rejected(write_text("big.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 -2e12 0\n3 0 1 2\n"),
                  "out of range");
  expect_rejected(write_text("big.stl",
                             "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\n"
                             "vertex 1 0 0\nvertex 0 1e300 0\nendloop\nendfacet\nendsolid x\n"),
                  "out of range");
  expect_rejected(
      write_bytes("big_binary.ply",
                  binary_ply_triangle({"x", "y", "z"}, {0, 0, 0, 1, 0, 0, 0, 3e38F, 0})),
      "coordinate y 3e+38 is out of range");
  OffWords w(true);
  w.i(3).i(1).i(0).f(0).f(0).f(0).f(1).f(0).f(0).f(0).f(0).f(-1e20F).i(3).i(0).i(1).i(2).i(0);
  expect_rejected(write_bytes("big_binary.off", "OFF BINARY\n" + w.bytes()), "out of range");
  // At the limit itself, accepted.
  EXPECT_EQ(read_mesh(write_text("edge.obj", "v 0 0 0\nv 1e12 0 0\nv 0 1 0\nf 1 2 3\n")).n_faces(),
            1U);
}

// Text OFF as files come: comments anywhere, the counts on the "OFF" line, coordinates in
// double precision. OpenMesh's own reader read the first two as no mesh at all (0 faces, rc 0)
// and a NOFF file without normals as garbage; the scan's reading is now the mesh's.
TEST_F(MeshIo, TextOffIsReadAsTheScanReadsIt) {
  const std::string body = "3 1 0\n# a comment\n0 0 0\n1.000000000001 0 0  # x\n0 1 0\n3 0 1 2\n";
  for (const std::string& text : {"OFF\n# made by hand\n" + body, "OFF " + body}) {
    const TriMesh m = read_mesh(write_text("t.off", text));
    ASSERT_EQ(m.n_vertices(), 3U) << text;
    ASSERT_EQ(m.n_faces(), 1U) << text;
    EXPECT_EQ(m.point(TriMesh::VertexHandle(1))[0], 1.000000000001) << text;  // not float's 1
  }
  expect_rejected(write_text("noff.off", "NOFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"),
                  "vertex 0 (line 3): missing normal");
  MeshLoadReport report;
  const TriMesh n = read_mesh(
      write_text("n.off", "NOFF\n3 1 0\n0 0 0 0 0 2\n1 0 0 0 0 1\n0 1 0 0 1 1\n3 0 1 2\n"),
      &report);
  EXPECT_TRUE(report.normals_from_file);
  EXPECT_NEAR(n.normal(TriMesh::VertexHandle(2))[1], std::sqrt(0.5), 1e-12);
}

TEST_F(MeshIo, FaceIndicesOutOfRangeAreRejected) {
  expect_rejected(write_text("range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n"), "out of range");
  expect_rejected(write_text("zero.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n"), "out of range");
  expect_rejected(write_text("neg.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -4\n"), "out of range");
  expect_rejected(write_text("range.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n"), "out of range");
  expect_rejected(write_text("range.ply",
                             "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                             "property float y\nproperty float z\nelement face 1\n"
                             "property list uchar int vertex_indices\nend_header\n"
                             "0 0 0\n1 0 0\n0 1 0\n3 0 1 -1\n"),
                  "out of range");
}

TEST_F(MeshIo, CountsTheFileCannotHoldAreRejected) {
  expect_rejected(write_text("huge.off", "OFF\n4000000000 1 0\n0 0 0\n"), "can hold");
  expect_rejected(write_text("huge.ply",
                             "ply\nformat binary_little_endian 1.0\nelement vertex 999999999\n"
                             "property float x\nproperty float y\nproperty float z\nend_header\n"),
                  "the file holds");
  std::string om(16, '\0');
  om[0] = 'O';
  om[1] = 'M';
  om[2] = 'T';
  om[3] = 0x42;  // version 2.2
  const std::uint32_t counts[3] = {100000000, 200000000, 300000000};
  std::memcpy(om.data() + 4, counts, sizeof(counts));
  expect_rejected(write_bytes("huge.om", om), "the file holds");
}

TEST_F(MeshIo, BinaryStlWhoseSizeDoesNotMatchItsTriangleCount) {
  std::string stl(84 + 50 * 2, '\0');
  const std::uint32_t n = 3;  // says 3, holds 2
  std::memcpy(stl.data() + 80, &n, 4);
  expect_rejected(write_bytes("short.stl", stl), "the header says 3 triangles");
  expect_rejected(write_bytes("tiny.stl", std::string(40, '\1')), "at least 84");
}

TEST_F(MeshIo, TruncatedFilesAreRejected) {
  const fs::path good_ply = dir_ / "good.ply";
  write_mesh(make_icosphere(1.0, 2), good_ply, {.binary = true});
  std::ifstream in(good_ply, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  expect_rejected(write_bytes("cut.ply", bytes.substr(0, bytes.size() - 100)), "truncated");
  expect_rejected(write_text("cut_header.ply", "ply\nformat ascii 1.0\nelement vertex 3\n"), "end_header");
  expect_rejected(write_text("cut.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n"), "truncated");
  expect_rejected(write_text("cut.stl",
                             "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\n"
                             "vertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nfacet normal 0 0 1\n"),
                  "truncated");
  expect_rejected(write_text("cut.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\n"), "at least 3");
  expect_rejected(write_text("cut2.obj", "v 0 0 0\nv 1 0\n"), "missing coordinate");

  const fs::path good_om = dir_ / "good.om";
  write_mesh(make_icosphere(1.0, 2), good_om);
  std::ifstream om_in(good_om, std::ios::binary);
  std::string om((std::istreambuf_iterator<char>(om_in)), std::istreambuf_iterator<char>());
  const fs::path cut_om = write_bytes("cut.om", om.substr(0, om.size() / 2));
  EXPECT_THROW(read_mesh(cut_om), MeshFileError);
}

TEST_F(MeshIo, GarbageIsRejected) {
  expect_rejected(write_text("garbage.ply", "not a ply file\n"), "expected 'ply'");
  expect_rejected(write_text("garbage.off", "hello world\n"), "expected OFF");
  expect_rejected(write_text("garbage.om", "nonsense bytes, not a mesh"), "not an OpenMesh OM file");
  expect_rejected(write_text("words.obj", "v a b c\n"), "not a number");
}

TEST_F(MeshIo, NonManifoldInputIsReportedNotFatal) {
  // Three triangles sharing one edge: a halfedge mesh cannot hold the third as it is; OpenMesh
  // splits its vertices, and the load report says so.
  const fs::path p = write_text("fin.obj",
                                "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 -1 0\nv 0 0 1\n"
                                "f 1 2 3\nf 2 1 4\nf 1 2 5\n");
  MeshLoadReport report;
  const TriMesh m = read_mesh(p, &report);
  EXPECT_EQ(report.expected_faces, 3U);
  EXPECT_EQ(report.expected_vertices, 5U);
  EXPECT_GT(report.repairs(), 0U);
  EXPECT_EQ(m.n_faces() + report.faces_dropped, 3U);
  EXPECT_FALSE(compute_mesh_info(m, report.repairs()).manifold);
  EXPECT_TRUE(compute_mesh_info(m).manifold);  // what was loaded is a valid halfedge mesh
}

TEST_F(MeshIo, DegenerateFacesAreCounted) {
  const fs::path p = write_text("degenerate.obj",
                                "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 2 0 0\nf 1 2 3\nf 1 2 4\n");
  MeshLoadReport report;
  const TriMesh m = read_mesh(p, &report);
  EXPECT_EQ(compute_mesh_info(m, report.repairs()).degenerate_faces, 1U);
}

TEST_F(MeshIo, PolygonsAreFannedIntoTriangles) {
  const fs::path p = write_text("quad.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n");
  MeshLoadReport report;
  EXPECT_EQ(read_mesh(p, &report).n_faces(), 2U);
  EXPECT_EQ(report.expected_faces, 2U);
  EXPECT_EQ(report.faces_dropped, 0U);
}

// A square pyramid (apex up, base as one quad) in binary OFF: Geomview's dialect (big-endian, a
// colour count after each face: here 0, 3 and 4 colours), OpenMesh's (little-endian, none) or a
// hybrid; with unit vertex normals pointing away from (0, 0, 0.25) when `normals`.
std::string binary_pyramid(bool big_endian, bool colour_counts, bool normals) {
  const float p[5][3] = {{0, 0, 1}, {-1, -1, 0}, {1, -1, 0}, {1, 1, 0}, {-1, 1, 0}};
  OffWords w(big_endian);
  w.i(5).i(5).i(0);
  for (const auto& v : p) {
    w.f(v[0]).f(v[1]).f(v[2]);
    if (normals) {
      const Eigen::Vector3f n = Eigen::Vector3f(v[0], v[1], v[2] - 0.25F).normalized();
      w.f(n.x()).f(n.y()).f(n.z());
    }
  }
  const std::vector<std::vector<int>> faces = {
      {0, 1, 2}, {0, 2, 3}, {0, 3, 4}, {0, 4, 1}, {1, 4, 3, 2}};
  for (std::size_t k = 0; k < faces.size(); ++k) {
    w.i(static_cast<std::int32_t>(faces[k].size()));
    for (const int v : faces[k]) {
      w.i(v);
    }
    if (colour_counts) {
      const int colours = k == 1 ? 3 : k == 3 ? 4 : 0;
      w.i(colours);
      for (int c = 0; c < colours; ++c) {
        w.f(0.5F);
      }
    }
  }
  return std::string(normals ? "NOFF" : "OFF") + " BINARY\n" + w.bytes();
}

TEST_F(MeshIo, BinaryOffIsReadInBothDialectsAndWrittenAsGeomviewDefinesIt) {
  for (const auto& [big_endian, colour_counts] : {std::pair{true, true}, std::pair{false, false},
                                                  std::pair{false, true}, std::pair{true, false}}) {
    for (const bool normals : {false, true}) {
      const std::string name = std::string(big_endian ? "big" : "little") +
                               (colour_counts ? "_colours" : "") + (normals ? "_n.off" : ".off");
      const fs::path p = write_bytes(name, binary_pyramid(big_endian, colour_counts, normals));
      MeshLoadReport report;
      const TriMesh m = read_mesh(p, &report);
      ASSERT_EQ(m.n_vertices(), 5U) << p;
      ASSERT_EQ(m.n_faces(), 6U) << p;  // the quad fanned
      EXPECT_TRUE(report.binary);
      EXPECT_EQ(report.repairs(), 0U);
      EXPECT_EQ(report.normals_from_file, normals) << p;
      const auto info = compute_mesh_info(m);
      EXPECT_EQ(info.boundary_loops, 0U) << p;
      ASSERT_TRUE(info.volume.has_value());
      EXPECT_NEAR(*info.volume, 4.0 / 3.0, 1e-12) << p;  // base 4, height 1
      EXPECT_TRUE(info.outward_oriented) << p;
      EXPECT_NEAR(m.point(TriMesh::VertexHandle(3))[1], 1.0, 0.0) << p;
      if (normals) {
        const auto& n = m.normal(TriMesh::VertexHandle(0));
        EXPECT_NEAR(n[2], 1.0, 1e-6) << p;
      }
    }
  }
  // Written in Geomview's dialect: big-endian counts, a colour count per face; read back whole.
  const TriMesh pyramid = read_mesh(dir_ / "big_colours.off");
  for (const bool normals : {false, true}) {
    const fs::path out = dir_ / (normals ? "written_n.off" : "written.off");
    write_mesh(pyramid, out, {.binary = true, .vertex_normals = normals});
    std::ifstream in(out, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const std::string header = normals ? "NOFF BINARY\n" : "OFF BINARY\n";
    ASSERT_EQ(bytes.substr(0, header.size()), header);
    EXPECT_EQ(bytes.substr(header.size(), 12), OffWords(true).i(5).i(6).i(0).bytes());
    const std::size_t per_vertex = normals ? 24 : 12;
    EXPECT_EQ(bytes.size(), header.size() + 12 + 5 * per_vertex + 6 * 20);
    MeshLoadReport report;
    const TriMesh back = read_mesh(out, &report);
    EXPECT_EQ(back.n_faces(), 6U);
    EXPECT_EQ(report.normals_from_file, normals);
    EXPECT_LT(max_vertex_distance(back, pyramid), 1e-7);
  }
  // Neither dialect: both readings' reasons; a word after the last face; homogeneous vertices.
  std::string cut = binary_pyramid(true, true, false);
  cut.resize(cut.size() - 6);
  expect_rejected(write_bytes("cut.off", cut), "little-endian variant");
  expect_rejected(write_bytes("tail.off", binary_pyramid(false, false, false) + "\x01\x02\x03\x04"),
                  "bytes after the last face");
  expect_rejected(write_bytes("hom.off", "4OFF BINARY\n" + OffWords(true).i(1).i(1).i(0).bytes()),
                  "expected [ST][C][N]OFF BINARY");
}

}  // namespace
}  // namespace sb::modeling
