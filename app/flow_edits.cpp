// FlowTool::apply_edit: the one-shot edits of seed 002 section 5.4 (cut, stitch, paste) in a
// session, each one change of the mutation layer and one operation of the session's History.
#include <stdexcept>
#include <string>

#include "app/editor_operation.h"
#include "app/flow_tool.h"
#include "modeling/flow/cut_paste.h"
#include "modeling/mesh/mesh_info.h"
#include "modeling/mesh/mesh_io.h"

namespace sb::app {

namespace flow = modeling::flow;

const char* flow_edit_name(FlowEdit::Kind kind) {
  switch (kind) {
    case FlowEdit::Kind::kCut: return "cut";
    case FlowEdit::Kind::kStitch: return "stitch";
    case FlowEdit::Kind::kPaste: return "paste";
  }
  return "?";
}

nlohmann::json FlowTool::apply_edit(const FlowEdit& edit) {
  finish();  // what the current tool was doing becomes an operation first
  const std::uint64_t commits_before = editor_->commits();
  nlohmann::json report;
  report["edit"] = flow_edit_name(edit.kind);
  switch (edit.kind) {
    case FlowEdit::Kind::kCut: {
      flow::validate(edit.primitive);
      flow::CutParams params;
      params.keep = edit.keep_inside ? flow::CutKeep::kInside : flow::CutKeep::kOutside;
      const flow::CutReport r = flow::cut_with_primitive(*editor_, edit.primitive, params);
      report["removed_faces"] = r.removed_faces;
      report["new_loops"] = r.loops.size();
      report["max_contour_distance_m"] = r.max_contour_distance_m;
      break;
    }
    case FlowEdit::Kind::kStitch: {
      auto loops = flow::boundary_loops(mesh_);
      if (loops.size() != 2) {
        throw std::invalid_argument("stitch: the mesh has " + std::to_string(loops.size()) +
                                    " boundary loops, expected exactly two to join");
      }
      const flow::StitchReport r = flow::stitch_loops(*editor_, loops[0], loops[1]);
      report["added_faces"] = r.added_faces;
      report["loop_vertices"] = r.loop_vertices;
      report["band_vertices"] = r.band_vertices;
      break;
    }
    case FlowEdit::Kind::kPaste: {
      modeling::TriMesh patch = modeling::read_mesh(edit.patch_path);
      for (const auto v : patch.vertices()) {
        const auto p = patch.point(v);
        patch.set_point(v, {p[0] + edit.offset_m.x(), p[1] + edit.offset_m.y(),
                            p[2] + edit.offset_m.z()});
      }
      flow::PasteParams params;
      params.detail_preserving = edit.detail_preserving;
      const flow::PasteReport r = flow::paste_patch(*editor_, patch, params);
      report["removed_faces"] = r.removed_faces;
      report["patch_vertices"] = r.patch_vertices.size();
      report["max_boundary_projection_m"] = r.max_boundary_projection_m;
      break;
    }
  }
  const bool changed = editor_->commits() != commits_before;
  if (changed) {
    ++edits_;
    const std::string label = std::string("flow: ") + flow_edit_name(edit.kind) + " " +
                              std::to_string(edits_);
    if (history_ != nullptr) {
      history_->record(editor_operation(label, *editor_));
    }
    report["operation"] = label;
  }
  report["changed"] = changed;
  modeling::TriMesh compact = mesh_;  // without the deleted elements
  compact.garbage_collection();
  const modeling::MeshInfo info = modeling::compute_mesh_info(compact);
  report["faces"] = info.faces;
  report["boundary_loops"] = info.boundary_loops;
  report["genus"] = info.genus ? nlohmann::json(*info.genus) : nlohmann::json(nullptr);
  publish();
  return report;
}

}  // namespace sb::app
