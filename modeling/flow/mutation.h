// The mutation layer: the one place through which every change of a flow-edited mesh goes
// (vertex moves, edge split, edge collapse, edge flip, tangential relaxation, face deletion and
// addition for topology merging), so that the
// per-vertex tool state (active and frozen flags, and any property a tool registers), the spatial
// index (a uniform grid hash of the vertices) and the change log stay consistent with the mesh.
// Surface flow (flow.h), grab, strokes, implicit primitives and clay scraping all edit through it.
//
// Change log and undo. Mutations happen inside a change (begin_change ... commit_change). The
// first time a change touches an element (vertex, halfedge, edge, face) the element's complete
// state is copied into the change (copy-on-write at element granularity: position, normal,
// colour, status bits, connectivity handles, tracked properties); elements created during the
// change are the tail of the arrays. undo() swaps the recorded states back and truncates the
// arrays to their old sizes, which returns the mesh to the exact previous state: every array
// entry, handle and status bit equal (tests/flow/test_mutation.cpp checks it element by
// element). redo() is the same swap in the other direction. Committing a new change drops the
// redo stack. Cost: proportional to what the change touched, never to the mesh size.
//
// Deleted elements stay in the arrays (status deleted) until collect_garbage(), which compacts
// the mesh, invalidates all handles and clears the history. compact_tail() removes those a
// change created and deleted again, keeping the history: a long session's remeshing otherwise
// leaves ever more of them (64 deepening rake strokes: 2.48 million vertex slots for 56 thousand
// live vertices; 238 thousand with the clay tools compacting, the rest kept for undo).
//
// Normals: the mesh's normal attributes are not maintained during editing (tools compute
// normals from geometry, curvature.h); call mesh.update_normals() before export.
//
// Threading: a MeshEditor and its mesh belong to the simulation thread. Other threads read
// snapshots a tool publishes (grab.h), never the live mesh.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cstdint>
#include <cstring>
#include <functional>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

#include "modeling/flow/vertex_grid.h"
#include "modeling/mesh/mesh.h"

namespace sb::modeling::flow {

using VertexHandle = TriMesh::VertexHandle;
using HalfedgeHandle = TriMesh::HalfedgeHandle;
using EdgeHandle = TriMesh::EdgeHandle;
using FaceHandle = TriMesh::FaceHandle;

struct EditorParams {
  // Cell size of the spatial index; <= 0 picks twice the mean edge length of the mesh.
  double grid_cell_m = 0.0;
  // Record changes for undo. Off only for throw-away processing (the benchmark's baseline).
  bool record_history = true;
  // Committed changes kept; the oldest is dropped beyond this.
  std::size_t max_history = 64;
  // Extra capacity reserved in the mesh's arrays up front (fraction of the current size, at
  // least 4096 vertices), so that the first splits of an edit do not reallocate and copy a
  // million-vertex mesh in the middle of an interaction.
  double reserve_fraction = 0.125;
};

// Why a collapse or flip was refused (kOk when it is allowed).
enum class MutationCheck {
  kOk,
  kDeleted,
  kFrozen,
  kBoundary,       // would change or pinch a boundary
  kLinkCondition,  // would make the mesh non-manifold (or degenerate: valence < 3)
  kFoldOver,       // a surviving face would flip or turn more than allowed
  kTooLong,        // a resulting edge would exceed the limit given
};
const char* to_string(MutationCheck c);

// Number of edges at v, walking the halfedge ring (no circulator objects).
inline std::size_t fast_valence(const TriMesh& mesh, VertexHandle v) {
  const HalfedgeHandle h0 = mesh.halfedge_handle(v);
  if (!h0.is_valid()) {
    return 0;
  }
  std::size_t n = 0;
  HalfedgeHandle h = h0;
  do {
    ++n;
    h = mesh.next_halfedge_handle(mesh.opposite_halfedge_handle(h));
  } while (h != h0 && n < 1024);
  return n;
}

// Per-vertex scratch of the passes over the moving region (marks, cached normals and valences),
// indexed by vertex index but stored in pages of 128 entries, each allocated and zeroed when
// first written: a pass over a few thousand vertices of a million-vertex mesh touches a few
// hundred small pages, where one array of a million entries costs its whole size in zeroing and
// page faults on first use (the first step of an edit). Small pages because a region's indices
// come in short runs (a row of a scanned grid, a patch of a remeshed one) spread over the whole
// range: pages of 4096 entries made the first step of the 1M drag zero and fault in megabytes of
// cached normals. Pages are kept, so a pass allocates nothing once its region has been seen.
template <class T>
class PagedArray {
 public:
  static constexpr std::size_t kShift = 7;
  static constexpr std::size_t kPage = std::size_t{1} << kShift;

  // The entry at i, T{} where never written.
  T get(std::size_t i) const {
    const std::size_t p = i >> kShift;
    return p < pages_.size() && pages_[p] ? pages_[p][i & (kPage - 1)] : T{};
  }
  // The entry at i for writing (its page allocated, zeroed, on first use).
  T& at(std::size_t i) {
    const std::size_t p = i >> kShift;
    if (p >= pages_.size()) {
      pages_.resize(p + 1);
    }
    if (!pages_[p]) {
      pages_[p] = std::make_unique<T[]>(kPage);
    }
    return pages_[p][i & (kPage - 1)];
  }
  // Every entry back to T{} (an epoch counter that wrapped).
  void reset() {
    for (auto& page : pages_) {
      if (page) {
        std::fill(page.get(), page.get() + kPage, T{});
      }
    }
  }

 private:
  std::vector<std::unique_ptr<T[]>> pages_;
};

struct CollapseLimits {
  double max_result_edge_m = std::numeric_limits<double>::infinity();
  // Minimum cosine between a surviving face's normal before and after (0.5: at most 60 deg).
  double min_normal_cos = 0.5;
};

class MeshEditor {
 public:
  // Adds the editor's properties to mesh (which must outlive the editor), builds the spatial
  // index over all non-deleted vertices. Throws std::invalid_argument for an empty mesh.
  explicit MeshEditor(TriMesh& mesh, EditorParams params = {});
  ~MeshEditor();
  MeshEditor(const MeshEditor&) = delete;
  MeshEditor& operator=(const MeshEditor&) = delete;

  TriMesh& mesh() { return mesh_; }
  const TriMesh& mesh() const { return mesh_; }
  Eigen::Vector3d point(VertexHandle v) const { return to_eigen(mesh_.point(v)); }

  // --- per-vertex tool state ---------------------------------------------------------------
  bool is_active(VertexHandle v) const { return mesh_.property(active_prop_, v) != 0; }
  bool is_frozen(VertexHandle v) const { return mesh_.property(frozen_prop_, v) != 0; }
  // Recorded like any other change (inside a change when history is on).
  void set_active(VertexHandle v, bool on);
  void set_frozen(VertexHandle v, bool on);
  // The active vertices, unordered, no duplicates, none deleted.
  const std::vector<VertexHandle>& active_vertices() const { return active_; }
  void clear_active();

  // What a view of the mesh (a renderer's copy) must take again: from set_touch_log(log) on,
  // every vertex and face index the editor records before writing it is appended to the log,
  // again each time (unlike the open change, which records each element once); elements created
  // since (past the counts the view last saw) need not be listed. Undo, redo and abort_change
  // are logged too (they write through the same records); one that drops elements leaves the
  // mesh with fewer than the view saw. nullptr stops logging.
  struct TouchLog {
    std::vector<int> vertices;
    std::vector<int> faces;
    void clear() {
      vertices.clear();
      faces.clear();
    }
  };
  void set_touch_log(TouchLog* log) { touch_log_ = log; }

  // Registers a tool's own vertex property (trivially copyable T) so that undo restores it and
  // new vertices from a split get the value of the split edge's first endpoint.
  template <class T>
  void track_vertex_property(OpenMesh::VPropHandleT<T> prop);

  // --- mutations (each requires an open change when history is on, else std::logic_error) ----
  // Records v's state before a tool writes one of its tracked properties directly.
  void will_modify(VertexHandle v);
  void move_vertex(VertexHandle v, const Eigen::Vector3d& p);
  // Splits e at p; the new vertex copies the tracked properties of e's first endpoint, is active
  // when either endpoint is, never frozen. Always succeeds on a live edge.
  VertexHandle split_edge(EdgeHandle e, const Eigen::Vector3d& p);
  // Removes from_vertex(h), keeps to_vertex(h) and moves it to p.
  MutationCheck check_collapse(HalfedgeHandle h, const Eigen::Vector3d& p,
                               const CollapseLimits& limits = {}) const;
  MutationCheck collapse_edge(HalfedgeHandle h, const Eigen::Vector3d& p,
                              const CollapseLimits& limits = {});
  MutationCheck check_flip(EdgeHandle e, double min_normal_cos = 0.5) const;
  MutationCheck flip_edge(EdgeHandle e, double min_normal_cos = 0.5);
  // Tangential Laplacian relaxation (seed 004 eq. 6): p += C (U - (U.n) n), U the umbrella
  // vector (mean of the neighbours minus p), n the vertex normal. Boundary and frozen vertices
  // do not move. Returns whether the vertex moved.
  bool relax_vertex(VertexHandle v, double weight_c);
  // Topology primitives of merging (collision.h). delete_face removes f, the edges left with no
  // face and the vertices left with no edge (those leave the index and the active set); the
  // mesh may get a boundary. add_face adds the triangle (a, b, c) in that orientation with the
  // edges it needs; each vertex must be on a boundary (or isolated) and an existing edge must
  // have its free side where the face goes, else it returns an invalid handle and leaves the
  // mesh unchanged. Both record exactly what they write, so undo restores the previous mesh.
  void delete_face(FaceHandle f);
  FaceHandle add_face(VertexHandle a, VertexHandle b, VertexHandle c);
  // Adds an isolated vertex at p (joins the index; not active, not frozen; other tracked
  // properties zeroed), for add_face to build new surface from (pasting, cut_paste.h).
  VertexHandle add_vertex(const Eigen::Vector3d& p);

  // --- spatial index -----------------------------------------------------------------------
  std::vector<VertexHandle> vertices_in_ball(const Eigen::Vector3d& c, double r) const;
  // The vertices reachable from seed along edges without leaving the ball (c, r): a surface
  // patch, cost proportional to its size (a grid query's cost grows with the ball's volume).
  // Empty when seed is outside the ball.
  std::vector<VertexHandle> connected_in_ball(VertexHandle seed, const Eigen::Vector3d& c,
                                              double r) const;
  // The same into out (cleared first), in the same order: a tool calling it every step reuses
  // the vector and allocates nothing once the patch's size has been seen.
  void connected_in_ball(VertexHandle seed, const Eigen::Vector3d& c, double r,
                         std::vector<VertexHandle>& out) const;
  // Nearest live vertex to p (searches outward through the grid); invalid when the mesh is empty.
  VertexHandle nearest_vertex(const Eigen::Vector3d& p) const;
  const VertexGrid& grid() const { return grid_; }

  // --- change log --------------------------------------------------------------------------
  void begin_change(std::string label);
  void commit_change();
  // Undoes the open change's mutations and discards it (no redo entry): an operation that finds
  // half-way that it cannot finish leaves the mesh exactly as it was. Throws std::logic_error
  // when no change is open (with history on; with history off there is nothing to undo).
  void abort_change();
  bool change_open() const { return open_ != nullptr; }
  bool undo();
  bool redo();
  std::size_t undo_depth() const { return undo_.size(); }
  std::size_t redo_depth() const { return redo_.size(); }
  const std::string& undo_label() const;
  // Committed changes since construction (a change made, whatever the log's depth limit kept).
  std::uint64_t commits() const { return commits_; }
  // Sets EditorParams::max_history (dropping the oldest committed changes beyond it now). An
  // editor whose changes an app History records takes no limit of its own: the history's limits
  // decide, and drop_oldest_change follows them.
  void set_max_history(std::size_t n);
  // Memory the newest committed change holds, bytes (0 when there is none).
  std::size_t last_change_bytes() const;
  // Forgets the oldest committed change (it can no longer be undone); false when there is none.
  bool drop_oldest_change();

  // Compacts deleted elements (handles change), rebuilds the index and active list, clears the
  // history. Throws std::logic_error inside a change.
  void collect_garbage();

  // Removes the deleted elements of the newest change's tail (what it created, then deleted
  // again: the vertices, edges and faces remeshing splits off and collapses away while a stroke
  // goes on) and keeps the history whole. The newest change is the open one, or with none open
  // the newest committed one while nothing can be redone (a redo record may hold its tail's
  // indices). The tail's live elements move down in their order, and every reference to them is
  // rewritten: in the tail itself and in the older elements the change wrote, which its record
  // lists (nothing else can point into the tail). Undo still returns the exact mesh before the
  // change, and redo the compacted one. Handles to the tail's elements change (older ones do
  // not): call it where the tool holds none, as an update ends. It does nothing, and returns 0,
  // when the tail holds fewer than min_deleted deleted elements (vertices, edges and faces
  // together; at least one), when there is no such change, or with history off. Returns the
  // elements removed. Cost: proportional to the tail and the record, never to the mesh.
  // Deleted elements older than the change stay: undo needs them.
  std::size_t compact_tail(std::size_t min_deleted = 1);
  // Deleted elements in the newest change's tail (what compact_tail would remove).
  std::size_t tail_garbage() const;

  // Elements touched by topology changes since construction (splits, collapses, flips): for
  // tests and benchmarks.
  std::size_t splits() const { return splits_; }
  std::size_t collapses() const { return collapses_; }
  std::size_t flips() const { return flips_; }
  std::size_t faces_deleted() const { return faces_deleted_; }
  std::size_t faces_added() const { return faces_added_; }

  // A value that changes with every change of the connectivity (split, collapse, flip, face
  // deletion or addition, vertex addition, undo, redo, abort, garbage collection) and is never
  // shared by two editors or two connectivities of one (a process-wide counter): a pass over the
  // region may keep what depends on connectivity alone (valences, one-rings, the boundary)
  // while it is unchanged, as the flip pass does (flow.cpp).
  std::uint64_t topology_version() const { return topology_version_; }

  struct Change;  // recorded element states (mutation.cpp)

 private:
  struct TrackedProperty {
    std::size_t bytes;
    std::function<void(int v, unsigned char* out)> save;
    std::function<void(int v, const unsigned char* in)> load;
  };

  void require_change(const char* what) const;
  void touch_vertex(VertexHandle v);
  void touch_edge(EdgeHandle e);
  void touch_face(FaceHandle f);
  void touch_closure(VertexHandle a, VertexHandle b);
  void apply_swap(Change& c);
  Change* tail_change() const;
  void rebuild_index();
  void reconcile_vertex(int v);
  void active_insert(VertexHandle v);
  void active_erase(VertexHandle v);
  void topology_changed();

  TriMesh& mesh_;
  EditorParams params_;
  VertexGrid grid_;
  OpenMesh::VPropHandleT<std::uint8_t> active_prop_;
  OpenMesh::VPropHandleT<std::uint8_t> frozen_prop_;
  std::vector<TrackedProperty> tracked_;
  std::size_t tracked_bytes_ = 0;

  std::vector<VertexHandle> active_;
  std::vector<int> active_pos_;  // per vertex index: position in active_, -1 when not active

  std::unique_ptr<Change> open_;
  std::vector<std::unique_ptr<Change>> undo_;
  std::vector<std::unique_ptr<Change>> redo_;
  std::uint64_t commits_ = 0;
  std::uint32_t stamp_ = 0;  // id of the open change; element stamps equal to it are recorded
  std::vector<std::uint32_t> vstamp_, hstamp_, estamp_, fstamp_;

  std::size_t splits_ = 0, collapses_ = 0, flips_ = 0;
  std::size_t faces_deleted_ = 0, faces_added_ = 0;
  TouchLog* touch_log_ = nullptr;
  std::uint64_t topology_version_ = 0;
  mutable std::vector<std::uint32_t> visit_;  // scratch marks of connected_in_ball
  mutable std::uint32_t visit_epoch_ = 0;
};

template <class T>
void MeshEditor::track_vertex_property(OpenMesh::VPropHandleT<T> prop) {
  static_assert(std::is_trivially_copyable_v<T>, "tracked properties must be trivially copyable");
  if (open_ || !undo_.empty() || !redo_.empty()) {
    throw std::logic_error("MeshEditor::track_vertex_property: register before the first change");
  }
  TrackedProperty t;
  t.bytes = sizeof(T);
  t.save = [this, prop](int v, unsigned char* out) {
    const T value = mesh_.property(prop, VertexHandle(v));
    std::memcpy(out, &value, sizeof(T));
  };
  t.load = [this, prop](int v, const unsigned char* in) {
    T value;
    std::memcpy(&value, in, sizeof(T));
    mesh_.property(prop, VertexHandle(v)) = value;
  };
  tracked_bytes_ += t.bytes;
  tracked_.push_back(std::move(t));
  // The property was added after the mesh's arrays were reserved (the constructor): reserve it
  // too, so that the first split of an edit does not reallocate and copy it (the editor's own
  // two byte flags cost the 1M drag's first split about 5.6 ms that way).
  mesh_.reserve(vstamp_.size(), estamp_.size(), fstamp_.size());
}

}  // namespace sb::modeling::flow
