#include "modeling/flow/normal_diffusion.h"

#include <cmath>
#include <stdexcept>
#include <unordered_map>

namespace sb::modeling::flow {
namespace {

struct FaceData {
  FaceHandle f;
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();
  double offset_m = 0.0;  // the face's plane: normal . x = offset
  double area = 0.0;
  bool in_region = false;
  std::array<int, 3> neighbours{-1, -1, -1};  // local indices of the edge neighbours, -1 none
};

void face_geometry(const MeshEditor& editor, FaceHandle f, Eigen::Vector3d& normal, double& area,
                   Eigen::Vector3d& centroid) {
  const TriMesh& mesh = editor.mesh();
  Eigen::Vector3d p[3];
  int k = 0;
  for (auto h : mesh.fh_range(f)) {
    if (k < 3) {
      p[k++] = editor.point(mesh.to_vertex_handle(h));
    }
  }
  const Eigen::Vector3d c = (p[1] - p[0]).cross(p[2] - p[0]);
  const double len = c.norm();
  area = 0.5 * len;
  normal = len > 0.0 ? Eigen::Vector3d(c / len) : Eigen::Vector3d::Zero();
  centroid = (p[0] + p[1] + p[2]) / 3.0;
}

// Would moving v by `move` turn one of its faces over (or make it degenerate)?
bool flips_a_face(const MeshEditor& editor, VertexHandle v, const Eigen::Vector3d& move) {
  const TriMesh& mesh = editor.mesh();
  for (auto f : mesh.vf_range(v)) {
    Eigen::Vector3d p[3];
    Eigen::Vector3d q[3];
    int k = 0;
    for (auto h : mesh.fh_range(f)) {
      if (k >= 3) break;
      const VertexHandle w = mesh.to_vertex_handle(h);
      p[k] = editor.point(w);
      q[k] = w == v ? Eigen::Vector3d(p[k] + move) : p[k];
      ++k;
    }
    const Eigen::Vector3d before = (p[1] - p[0]).cross(p[2] - p[0]);
    const Eigen::Vector3d after = (q[1] - q[0]).cross(q[2] - q[0]);
    if (before.dot(after) <= 0.05 * before.squaredNorm()) {
      return true;
    }
  }
  return false;
}

}  // namespace

NormalDiffusionReport diffuse_normals(MeshEditor& editor, const std::vector<VertexHandle>& region_in,
                                      const NormalDiffusionParams& params) {
  if (params.normal_iterations < 0 || params.vertex_iterations < 0) {
    throw std::invalid_argument("normal diffusion: iterations < 0, expected >= 0");
  }
  if (!(params.sigma > 0.0) || !std::isfinite(params.sigma)) {
    throw std::invalid_argument("normal diffusion: sigma = " + std::to_string(params.sigma) +
                                ", expected a finite value > 0");
  }
  if (!(params.step > 0.0 && params.step <= 1.0)) {
    throw std::invalid_argument("normal diffusion: step = " + std::to_string(params.step) +
                                ", expected a value in (0, 1]");
  }
  const TriMesh& mesh = editor.mesh();
  const std::vector<VertexHandle>& region = region_in.empty() ? editor.active_vertices() : region_in;
  NormalDiffusionReport report;

  // The region's vertices that may move, and the faces around them (diffused), plus the faces
  // edge-adjacent to those (fixed data).
  std::vector<VertexHandle> movable;
  std::unordered_map<int, int> local;  // face idx -> index into faces
  std::vector<FaceData> faces;
  auto add_face = [&](FaceHandle f, bool in_region) {
    const auto [it, fresh] = local.emplace(f.idx(), static_cast<int>(faces.size()));
    if (fresh) {
      FaceData d;
      d.f = f;
      d.in_region = in_region;
      faces.push_back(d);
    } else if (in_region) {
      faces[static_cast<std::size_t>(it->second)].in_region = true;
    }
  };
  for (const VertexHandle v : region) {
    if (!v.is_valid() || static_cast<std::size_t>(v.idx()) >= mesh.n_vertices() ||
        mesh.status(v).deleted()) {
      continue;
    }
    for (auto f : mesh.vf_range(v)) {
      add_face(f, true);
    }
    if (editor.is_frozen(v) || (mesh.is_boundary(v) && !params.move_boundary)) {
      continue;
    }
    movable.push_back(v);
  }
  const std::size_t region_faces = faces.size();
  for (std::size_t i = 0; i < region_faces; ++i) {
    for (auto g : mesh.ff_range(faces[i].f)) {
      add_face(g, false);
    }
  }
  for (std::size_t i = 0; i < region_faces; ++i) {
    int k = 0;
    for (auto g : mesh.ff_range(faces[i].f)) {
      if (k < 3) {
        faces[i].neighbours[static_cast<std::size_t>(k++)] = local.at(g.idx());
      }
    }
  }
  report.faces = region_faces;
  report.vertices = movable.size();
  if (faces.empty()) {
    return report;
  }

  // Stage 1: anisotropic diffusion of the region's face planes (normal and offset together, so
  // a face drawn to one side of a crease also takes that side's plane).
  Eigen::Vector3d centroid;
  for (FaceData& d : faces) {
    face_geometry(editor, d.f, d.normal, d.area, centroid);
    d.offset_m = d.normal.dot(centroid);
  }
  const double inv_sigma2 = 1.0 / (params.sigma * params.sigma);
  std::vector<Eigen::Vector3d> next(faces.size());
  std::vector<double> next_offset(faces.size());
  for (int it = 0; it < params.normal_iterations; ++it) {
    for (std::size_t i = 0; i < faces.size(); ++i) {
      const FaceData& d = faces[i];
      next[i] = d.normal;
      next_offset[i] = d.offset_m;
      if (!d.in_region) {
        continue;
      }
      Eigen::Vector3d sum = d.area * d.normal;
      double offset_sum = d.area * d.offset_m;
      double weight_sum = d.area;
      for (const int j : d.neighbours) {
        if (j < 0) continue;
        const FaceData& g = faces[static_cast<std::size_t>(j)];
        const double w = g.area * std::exp(-(d.normal - g.normal).squaredNorm() * inv_sigma2);
        sum += w * g.normal;
        offset_sum += w * g.offset_m;
        weight_sum += w;
      }
      const double len = sum.norm();
      if (len > 0.0 && weight_sum > 0.0) {
        next[i] = sum / len;
        next_offset[i] = offset_sum / weight_sum;
      }
    }
    for (std::size_t i = 0; i < faces.size(); ++i) {
      faces[i].normal = next[i];
      faces[i].offset_m = next_offset[i];
    }
  }

  // Stage 2: each movable vertex goes to the point nearest (in the area-weighted least-squares
  // sense) to its faces' planes; a small pull toward where it is fixes the directions the planes
  // leave free (along a crease, within a flat region).
  std::vector<Eigen::Vector3d> start(movable.size());
  for (std::size_t i = 0; i < movable.size(); ++i) {
    start[i] = editor.point(movable[i]);
  }
  std::vector<Eigen::Vector3d> moves(movable.size());
  for (int it = 0; it < params.vertex_iterations; ++it) {
    for (std::size_t i = 0; i < movable.size(); ++i) {
      const Eigen::Vector3d x = editor.point(movable[i]);
      Eigen::Matrix3d a = Eigen::Matrix3d::Zero();
      Eigen::Vector3d b = Eigen::Vector3d::Zero();
      double weight = 0.0;
      for (auto f : mesh.vf_range(movable[i])) {
        const FaceData& d = faces[static_cast<std::size_t>(local.at(f.idx()))];
        a += d.area * d.normal * d.normal.transpose();
        b += d.area * d.normal * d.offset_m;
        weight += d.area;
      }
      if (!(weight > 0.0)) {
        moves[i].setZero();
        continue;
      }
      const double eps = 1e-3 * weight;
      a += eps * Eigen::Matrix3d::Identity();
      b += eps * x;
      const Eigen::Vector3d target = a.ldlt().solve(b);
      moves[i] = target.allFinite() ? Eigen::Vector3d(params.step * (target - x))
                                    : Eigen::Vector3d::Zero();
    }
    for (std::size_t i = 0; i < movable.size(); ++i) {
      if (moves[i].squaredNorm() > 0.0 && !flips_a_face(editor, movable[i], moves[i])) {
        editor.move_vertex(movable[i], editor.point(movable[i]) + moves[i]);
      }
    }
  }
  for (std::size_t i = 0; i < movable.size(); ++i) {
    report.max_move_m = std::max(report.max_move_m, (editor.point(movable[i]) - start[i]).norm());
  }
  return report;
}

}  // namespace sb::modeling::flow
