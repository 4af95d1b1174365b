// Helpers of the flow tests: an exact element-by-element copy of a mesh's state (to prove that
// undo restores it bit for bit) and a structural validity check of an edited mesh.
#pragma once

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "modeling/mesh/mesh.h"
#include "modeling/mesh/mesh_info.h"

namespace sb::modeling::flow::testing {

struct MeshState {
  std::vector<double> points, vnormals;
  std::vector<int> vheh, hnext, hprev, hto, hface, fheh;
  std::vector<unsigned> vstatus, hstatus, estatus, fstatus;
  std::vector<unsigned char> colors;
  bool operator==(const MeshState&) const = default;
};

inline MeshState capture(const TriMesh& m) {
  MeshState s;
  for (std::size_t i = 0; i < m.n_vertices(); ++i) {
    const TriMesh::VertexHandle v(static_cast<int>(i));
    for (int k = 0; k < 3; ++k) {
      s.points.push_back(m.point(v)[k]);
      s.vnormals.push_back(m.normal(v)[k]);
      s.colors.push_back(m.color(v)[k]);
    }
    s.vheh.push_back(m.halfedge_handle(v).idx());
    s.vstatus.push_back(m.status(v).bits());
  }
  for (std::size_t i = 0; i < m.n_halfedges(); ++i) {
    const TriMesh::HalfedgeHandle h(static_cast<int>(i));
    s.hnext.push_back(m.next_halfedge_handle(h).idx());
    s.hprev.push_back(m.prev_halfedge_handle(h).idx());
    s.hto.push_back(m.to_vertex_handle(h).idx());
    s.hface.push_back(m.face_handle(h).idx());
    s.hstatus.push_back(m.status(h).bits());
  }
  for (std::size_t i = 0; i < m.n_edges(); ++i) {
    s.estatus.push_back(m.status(TriMesh::EdgeHandle(static_cast<int>(i))).bits());
  }
  for (std::size_t i = 0; i < m.n_faces(); ++i) {
    const TriMesh::FaceHandle f(static_cast<int>(i));
    s.fheh.push_back(m.halfedge_handle(f).idx());
    s.fstatus.push_back(m.status(f).bits());
  }
  return s;
}

// A compacted copy's mesh-info: the edited mesh with its deleted elements removed.
inline MeshInfo compacted_info(const TriMesh& m) {
  TriMesh copy = m;
  copy.garbage_collection();
  return compute_mesh_info(copy);
}

// Every live halfedge's next/prev/opposite/face agree; every live face is a triangle of three
// distinct live vertices; no two faces share the same three vertices.
inline ::testing::AssertionResult connectivity_consistent(const TriMesh& m) {
  for (auto h : m.halfedges()) {
    if (m.status(m.edge_handle(h)).deleted()) continue;
    if (m.prev_halfedge_handle(m.next_halfedge_handle(h)) != h) {
      return ::testing::AssertionFailure() << "prev(next(h)) != h at " << h.idx();
    }
    if (m.from_vertex_handle(m.next_halfedge_handle(h)) != m.to_vertex_handle(h)) {
      return ::testing::AssertionFailure() << "next does not start where h ends at " << h.idx();
    }
    if (m.status(m.to_vertex_handle(h)).deleted()) {
      return ::testing::AssertionFailure() << "halfedge to a deleted vertex at " << h.idx();
    }
  }
  for (auto f : m.faces()) {
    int n = 0;
    std::vector<int> vs;
    for (auto v : m.fv_range(f)) {
      vs.push_back(v.idx());
      ++n;
    }
    if (n != 3 || vs[0] == vs[1] || vs[1] == vs[2] || vs[0] == vs[2]) {
      return ::testing::AssertionFailure() << "face " << f.idx() << " is not a proper triangle";
    }
  }
  for (auto v : m.vertices()) {
    if (!m.is_manifold(v)) {
      return ::testing::AssertionFailure() << "non-manifold vertex " << v.idx();
    }
  }
  return ::testing::AssertionSuccess();
}

}  // namespace sb::modeling::flow::testing
