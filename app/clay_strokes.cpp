#include "app/clay_strokes.h"

#include <random>
#include <stdexcept>

#include "app/editor_operation.h"
#include "modeling/mesh/mesh_info.h"
#include "modeling/mesh/mesh_io.h"
#include "modeling/mesh/primitives.h"

namespace sb::app {

ClayStrokes::ClayStrokes(const ClaySpec& spec, std::string tool) : tool_(std::move(tool)) {
  if (spec.mesh) {
    mesh_ = *spec.mesh;
  } else if (spec.mesh_path.empty()) {
    if (!((spec.box_max_m - spec.box_min_m).array() > 0.0).all() || spec.box_cells < 1 ||
        !(spec.roughness_m >= 0.0)) {
      throw std::invalid_argument(
          "clay: the box needs max > min on every axis, cells >= 1 and roughness >= 0");
    }
    mesh_ = modeling::make_box(spec.box_min_m, spec.box_max_m, spec.box_cells);
    if (spec.roughness_m > 0.0) {
      std::mt19937_64 rng(spec.seed);
      std::uniform_real_distribution<double> dy(-spec.roughness_m, spec.roughness_m);
      const double top = spec.box_max_m.y();
      const double eps = 1e-9 * (spec.box_max_m - spec.box_min_m).norm();
      for (const auto v : mesh_.vertices()) {
        auto p = mesh_.point(v);
        // The top face's inner vertices only: the box's edges stay where they are.
        if (std::abs(p[1] - top) < eps && p[0] > spec.box_min_m.x() + eps &&
            p[0] < spec.box_max_m.x() - eps && p[2] > spec.box_min_m.z() + eps &&
            p[2] < spec.box_max_m.z() - eps) {
          p[1] += dy(rng);
          mesh_.set_point(v, p);
        }
      }
      mesh_.update_normals();
    }
  } else {
    mesh_ = modeling::read_mesh(spec.mesh_path);
  }
  mean_edge_m_ = modeling::mean_edge_length(mesh_);
  initial_volume_m3_ = modeling::compute_mesh_info(mesh_).volume.value_or(0.0);
  editor_ = std::make_unique<modeling::flow::MeshEditor>(mesh_);
}

void ClayStrokes::begin_edit() {
  if (!stroke_open_) {
    editor_->begin_change(tool_ + " stroke");
  }
}

void ClayStrokes::end_edit(std::size_t moved_vertices) {
  moved_vertices_ += moved_vertices;
  if (moved_vertices > 0) {
    stroke_open_ = true;
    idle_updates_ = 0;
    // What the update's remeshing split off and collapsed away, once there is enough of it
    // (the tools hold no handle between updates).
    editor_->compact_tail(kStrokeCompactElements);
  } else if (stroke_open_) {
    if (++idle_updates_ >= kStrokeEndUpdates) {
      end_stroke();
    }
  } else {
    editor_->abort_change();
  }
}

void ClayStrokes::end_stroke() {
  editor_->commit_change();
  editor_->compact_tail();
  stroke_open_ = false;
  idle_updates_ = 0;
  ++strokes_;
  if (history_ != nullptr) {
    history_->record(
        editor_operation(tool_ + ": stroke " + std::to_string(strokes_), *editor_, on_change_));
  }
}

void ClayStrokes::set_history(History* history, std::function<void()> on_change) {
  history_ = history;
  on_change_ = std::move(on_change);
  follow_history(*editor_, history);
}

void ClayStrokes::finish() {
  if (stroke_open_) {
    end_stroke();
  }
}

nlohmann::json ClayStrokes::write(const std::filesystem::path& path) const {
  modeling::TriMesh compact = mesh_;
  compact.garbage_collection();
  modeling::write_mesh(compact, path, {.binary = true});
  const auto info = modeling::compute_mesh_info(compact);
  nlohmann::json j;
  j["mesh"] = path.filename().string();
  j["faces"] = info.faces;
  j["closed"] = info.closed;
  j["manifold"] = info.manifold;
  j["genus"] = info.genus ? nlohmann::json(*info.genus) : nlohmann::json(nullptr);
  j["volume_m3"] = info.volume.value_or(0.0);
  j["removed_m3"] = initial_volume_m3_ - info.volume.value_or(0.0);
  j["strokes"] = strokes_;
  j["moved_vertices"] = moved_vertices_;
  return j;
}

}  // namespace sb::app
