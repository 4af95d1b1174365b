#include "app/mesh_report.h"

#include <cstdio>

namespace sb::app {
namespace {

nlohmann::json vec(const Eigen::Vector3d& v) { return nlohmann::json::array({v.x(), v.y(), v.z()}); }

}  // namespace

nlohmann::json mesh_info_json(const modeling::MeshInfo& info) {
  nlohmann::json j;
  j["vertices"] = info.vertices;
  j["faces"] = info.faces;
  j["edges"] = info.edges;
  j["boundary_loops"] = info.boundary_loops;
  j["components"] = info.components;
  j["closed"] = info.closed;
  j["manifold"] = info.manifold;
  j["euler_characteristic"] = info.euler_characteristic;
  j["genus"] = info.genus ? nlohmann::json(*info.genus) : nlohmann::json(nullptr);
  j["area"] = info.area;
  j["volume"] = info.volume ? nlohmann::json(*info.volume) : nlohmann::json(nullptr);
  j["bbox_min"] = vec(info.bbox_min);
  j["bbox_max"] = vec(info.bbox_max);
  j["edge_length_min"] = info.edge_length_min;
  j["edge_length_mean"] = info.edge_length_mean;
  j["edge_length_max"] = info.edge_length_max;
  j["isolated_vertices"] = info.isolated_vertices;
  j["degenerate_faces"] = info.degenerate_faces;
  j["nonmanifold_vertices"] = info.nonmanifold_vertices;
  j["folded_edges"] = info.folded_edges;
  j["outward_oriented"] = info.outward_oriented;
  return j;
}

std::string mesh_info_text(const std::string& name, const modeling::MeshInfo& i) {
  char buf[1024];
  std::snprintf(buf, sizeof(buf),
                "%s\n"
                "  vertices %zu, faces %zu, edges %zu\n"
                "  components %zu, boundary loops %zu, closed %s, manifold %s\n"
                "  euler characteristic %ld, genus %s\n"
                "  area %.6g, volume %s\n"
                "  bbox [%.6g %.6g %.6g] .. [%.6g %.6g %.6g]\n"
                "  edge length min %.6g, mean %.6g, max %.6g\n"
                "  folded edges %zu (faces turned back more than 120 degrees)\n",
                name.c_str(), i.vertices, i.faces, i.edges, i.components, i.boundary_loops,
                i.closed ? "yes" : "no", i.manifold ? "yes" : "no", i.euler_characteristic,
                i.genus ? std::to_string(*i.genus).c_str() : "n/a (not closed and manifold)",
                i.area, i.volume ? std::to_string(*i.volume).c_str() : "n/a (not closed)",
                i.bbox_min.x(), i.bbox_min.y(), i.bbox_min.z(), i.bbox_max.x(), i.bbox_max.y(),
                i.bbox_max.z(), i.edge_length_min, i.edge_length_mean, i.edge_length_max,
                i.folded_edges);
  return buf;
}

std::vector<std::string> load_warnings(const std::string& file, const modeling::MeshLoadReport& r,
                                       const modeling::MeshInfo& info) {
  std::vector<std::string> out;
  if (r.faces_dropped > 0) {
    out.push_back(file + ": " + std::to_string(r.faces_dropped) + " of " +
                  std::to_string(r.expected_faces) +
                  " faces could not be added (non-manifold edge or vertex, or inconsistent "
                  "orientation); the mesh is reported as non-manifold");
  }
  if (r.vertices_split > 0) {
    out.push_back(file + ": " + std::to_string(r.vertices_split) +
                  " vertices had to be split to hold faces at non-manifold edges or vertices; "
                  "the mesh is reported as non-manifold");
  }
  if (r.degenerate_input_faces > 0) {
    out.push_back(file + ": " + std::to_string(r.degenerate_input_faces) +
                  " faces repeat a vertex (degenerate)");
  }
  if (info.degenerate_faces > 0) {
    out.push_back(file + ": " + std::to_string(info.degenerate_faces) + " faces have zero area");
  }
  if (info.nonmanifold_vertices > 0) {
    out.push_back(file + ": " + std::to_string(info.nonmanifold_vertices) +
                  " vertices are non-manifold (more than one fan of faces)");
  }
  return out;
}

}  // namespace sb::app
