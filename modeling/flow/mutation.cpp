#include "modeling/flow/mutation.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <utility>

#include "modeling/flow/curvature.h"
#include "modeling/mesh/mesh_info.h"

namespace sb::modeling::flow {

namespace {

using V3 = Eigen::Vector3d;

struct VRec {
  int idx;
  OpenMesh::Vec3d p, n;
  OpenMesh::Vec3uc c;
  unsigned status;
  int heh;
};
struct HRec {
  int idx;
  int next, prev, to, face;
  unsigned status;
};
struct ERec {
  int idx;
  unsigned status;
};
struct FRec {
  int idx;
  int heh;
  OpenMesh::Vec3d n;
  unsigned status;
};

V3 tri_normal_raw(const V3& a, const V3& b, const V3& c) { return (b - a).cross(c - a); }

}  // namespace

struct MeshEditor::Change {
  std::string label;
  std::size_t nv = 0, ne = 0, nf = 0;  // array sizes of the state this change holds
  std::vector<VRec> v;
  std::vector<unsigned char> vextra;  // tracked properties, tracked_bytes_ per entry of v
  std::vector<HRec> h;
  std::vector<ERec> e;
  std::vector<FRec> f;
};

const char* to_string(MutationCheck c) {
  switch (c) {
    case MutationCheck::kOk: return "ok";
    case MutationCheck::kDeleted: return "deleted element";
    case MutationCheck::kFrozen: return "frozen vertex";
    case MutationCheck::kBoundary: return "boundary";
    case MutationCheck::kLinkCondition: return "link condition";
    case MutationCheck::kFoldOver: return "fold-over";
    case MutationCheck::kTooLong: return "resulting edge too long";
  }
  return "?";
}

namespace {
double initial_cell(const TriMesh& mesh, double requested) {
  if (requested > 0.0) {
    return requested;
  }
  const double mean = mean_edge_length(mesh);  // 0 without edges
  return mean > 0.0 ? 2.0 * mean : 1.0;
}
}  // namespace

MeshEditor::MeshEditor(TriMesh& mesh, EditorParams params)
    : mesh_(mesh), params_(params), grid_(initial_cell(mesh, params.grid_cell_m)) {
  if (mesh_.n_vertices() == 0) {
    throw std::invalid_argument("MeshEditor: the mesh has no vertices");
  }
  {
    const auto extra = [&](std::size_t n) {
      return n + std::max<std::size_t>(4096, static_cast<std::size_t>(
                                                  params_.reserve_fraction *
                                                  static_cast<double>(n)));
    };
    const std::size_t nv = extra(mesh_.n_vertices());
    const std::size_t ne = extra(mesh_.n_edges());
    const std::size_t nf = extra(mesh_.n_faces());
    mesh_.reserve(nv, ne, nf);
    // Scratch arrays sized up front too: growing them would fault in fresh pages mid-edit.
    vstamp_.assign(nv, 0);
    hstamp_.assign(2 * ne, 0);
    estamp_.assign(ne, 0);
    fstamp_.assign(nf, 0);
    visit_.assign(nv, 0);
    grid_.reserve(nv);
  }
  mesh_.add_property(active_prop_, "sb:flow:active");
  mesh_.add_property(frozen_prop_, "sb:flow:frozen");
  for (auto v : mesh_.vertices()) {
    mesh_.property(active_prop_, v) = 0;
    mesh_.property(frozen_prop_, v) = 0;
  }
  track_vertex_property(active_prop_);
  track_vertex_property(frozen_prop_);
  active_pos_.assign(vstamp_.size(), -1);
  rebuild_index();
  topology_changed();
}

void MeshEditor::topology_changed() {
  static std::atomic<std::uint64_t> next{1};
  topology_version_ = next.fetch_add(1, std::memory_order_relaxed);
}

MeshEditor::~MeshEditor() {
  mesh_.remove_property(active_prop_);
  mesh_.remove_property(frozen_prop_);
}

// --- tool state ------------------------------------------------------------------------------


void MeshEditor::set_active(VertexHandle v, bool on) {
  if (is_active(v) == on) {
    return;
  }
  require_change("set_active");
  touch_vertex(v);
  mesh_.property(active_prop_, v) = on ? 1 : 0;
  if (on && !mesh_.status(v).deleted()) {
    active_insert(v);
  } else {
    active_erase(v);
  }
}

void MeshEditor::set_frozen(VertexHandle v, bool on) {
  if (is_frozen(v) == on) {
    return;
  }
  require_change("set_frozen");
  touch_vertex(v);
  mesh_.property(frozen_prop_, v) = on ? 1 : 0;
}

void MeshEditor::clear_active() {
  while (!active_.empty()) {
    set_active(active_.back(), false);
  }
}

void MeshEditor::active_insert(VertexHandle v) {
  const auto i = static_cast<std::size_t>(v.idx());
  if (i >= active_pos_.size()) {
    active_pos_.resize(std::max(i + 1, active_pos_.size() + active_pos_.size() / 4 + 1024), -1);
  }
  if (active_pos_[i] >= 0) {
    return;
  }
  active_pos_[i] = static_cast<int>(active_.size());
  active_.push_back(v);
}

void MeshEditor::active_erase(VertexHandle v) {
  const auto i = static_cast<std::size_t>(v.idx());
  if (i >= active_pos_.size() || active_pos_[i] < 0) {
    return;
  }
  const auto pos = static_cast<std::size_t>(active_pos_[i]);
  const VertexHandle last = active_.back();
  active_[pos] = last;
  active_pos_[static_cast<std::size_t>(last.idx())] = static_cast<int>(pos);
  active_.pop_back();
  active_pos_[i] = -1;
}

// --- recording -------------------------------------------------------------------------------

void MeshEditor::require_change(const char* what) const {
  if (params_.record_history && !open_) {
    throw std::logic_error(std::string("MeshEditor::") + what +
                           ": mutation outside begin_change()/commit_change()");
  }
}

namespace {
inline bool first_touch(std::vector<std::uint32_t>& stamps, std::size_t i, std::uint32_t stamp) {
  if (i >= stamps.size()) {
    stamps.resize(std::max(i + 1, stamps.size() + stamps.size() / 4 + 1024), 0);
  }
  if (stamps[i] == stamp) {
    return false;
  }
  stamps[i] = stamp;
  return true;
}
}  // namespace

void MeshEditor::touch_vertex(VertexHandle v) {
  if (touch_log_ != nullptr) {
    touch_log_->vertices.push_back(v.idx());
  }
  if (!open_) {
    return;
  }
  const auto i = static_cast<std::size_t>(v.idx());
  if (i >= open_->nv || !first_touch(vstamp_, i, stamp_)) {
    return;  // created in this change (the tail), or already recorded
  }
  open_->v.push_back({v.idx(), mesh_.point(v), mesh_.normal(v), mesh_.color(v),
                      mesh_.status(v).bits(), mesh_.halfedge_handle(v).idx()});
  const std::size_t off = open_->vextra.size();
  open_->vextra.resize(off + tracked_bytes_);
  unsigned char* out = open_->vextra.data() + off;
  for (const auto& t : tracked_) {
    t.save(v.idx(), out);
    out += t.bytes;
  }
}

void MeshEditor::touch_edge(EdgeHandle e) {
  if (!open_) {
    return;
  }
  const auto i = static_cast<std::size_t>(e.idx());
  if (i >= open_->ne || !first_touch(estamp_, i, stamp_)) {
    return;
  }
  open_->e.push_back({e.idx(), mesh_.status(e).bits()});
  for (int k = 0; k < 2; ++k) {
    const auto h = mesh_.halfedge_handle(e, static_cast<unsigned>(k));
    if (first_touch(hstamp_, static_cast<std::size_t>(h.idx()), stamp_)) {
      open_->h.push_back({h.idx(), mesh_.next_halfedge_handle(h).idx(),
                          mesh_.prev_halfedge_handle(h).idx(), mesh_.to_vertex_handle(h).idx(),
                          mesh_.face_handle(h).idx(), mesh_.status(h).bits()});
    }
  }
}

void MeshEditor::touch_face(FaceHandle f) {
  if (touch_log_ != nullptr) {
    touch_log_->faces.push_back(f.idx());
  }
  if (!open_) {
    return;
  }
  const auto i = static_cast<std::size_t>(f.idx());
  if (i >= open_->nf || !first_touch(fstamp_, i, stamp_)) {
    return;
  }
  open_->f.push_back({f.idx(), mesh_.halfedge_handle(f).idx(), mesh_.normal(f),
                      mesh_.status(f).bits()});
}

// Everything a split, collapse or flip of the edge (a, b) can write: both vertices, their
// one-ring vertices, the faces around a and b and all edges (both halfedges) of those faces and
// of the fans. OpenMesh's operations write only inside this closure.
void MeshEditor::touch_closure(VertexHandle a, VertexHandle b) {
  if (!open_ && touch_log_ == nullptr) {
    return;
  }
  for (const VertexHandle v : {a, b}) {
    touch_vertex(v);
    for (auto h : mesh_.voh_range(v)) {
      touch_vertex(mesh_.to_vertex_handle(h));
      touch_edge(mesh_.edge_handle(h));
      const auto f = mesh_.face_handle(h);
      if (f.is_valid()) {
        touch_face(f);
        touch_edge(mesh_.edge_handle(mesh_.next_halfedge_handle(h)));
      }
    }
  }
}

void MeshEditor::begin_change(std::string label) {
  if (open_) {
    throw std::logic_error("MeshEditor::begin_change: a change is already open (" + open_->label +
                           ")");
  }
  if (!params_.record_history) {
    return;
  }
  open_ = std::make_unique<Change>();
  open_->label = std::move(label);
  open_->nv = mesh_.n_vertices();
  open_->ne = mesh_.n_edges();
  open_->nf = mesh_.n_faces();
  ++stamp_;
  if (stamp_ == 0) {  // wrapped: forget all stamps
    std::fill(vstamp_.begin(), vstamp_.end(), 0);
    std::fill(hstamp_.begin(), hstamp_.end(), 0);
    std::fill(estamp_.begin(), estamp_.end(), 0);
    std::fill(fstamp_.begin(), fstamp_.end(), 0);
    stamp_ = 1;
  }
}

void MeshEditor::commit_change() {
  if (!params_.record_history) {
    return;
  }
  if (!open_) {
    throw std::logic_error("MeshEditor::commit_change: no change is open");
  }
  undo_.push_back(std::move(open_));
  redo_.clear();
  ++commits_;
  if (undo_.size() > params_.max_history) {
    undo_.erase(undo_.begin());
  }
}

void MeshEditor::set_max_history(std::size_t n) {
  params_.max_history = n;
  if (undo_.size() > n) {
    undo_.erase(undo_.begin(), undo_.begin() + static_cast<std::ptrdiff_t>(undo_.size() - n));
  }
}

std::size_t MeshEditor::last_change_bytes() const {
  if (undo_.empty()) {
    return 0;
  }
  const Change& c = *undo_.back();
  return sizeof(Change) + c.label.capacity() + c.v.capacity() * sizeof(VRec) + c.vextra.capacity() +
         c.h.capacity() * sizeof(HRec) + c.e.capacity() * sizeof(ERec) +
         c.f.capacity() * sizeof(FRec);
}

bool MeshEditor::drop_oldest_change() {
  if (undo_.empty()) {
    return false;
  }
  undo_.erase(undo_.begin());
  return true;
}

void MeshEditor::abort_change() {
  if (!params_.record_history) {
    return;
  }
  if (!open_) {
    throw std::logic_error("MeshEditor::abort_change: no change is open");
  }
  const std::unique_ptr<Change> c = std::move(open_);
  apply_swap(*c);
}

const std::string& MeshEditor::undo_label() const {
  static const std::string kNone;
  return undo_.empty() ? kNone : undo_.back()->label;
}

bool MeshEditor::undo() {
  if (open_) {
    throw std::logic_error("MeshEditor::undo: a change is open (" + open_->label + ")");
  }
  if (undo_.empty()) {
    return false;
  }
  apply_swap(*undo_.back());
  redo_.push_back(std::move(undo_.back()));
  undo_.pop_back();
  return true;
}

bool MeshEditor::redo() {
  if (open_) {
    throw std::logic_error("MeshEditor::redo: a change is open (" + open_->label + ")");
  }
  if (redo_.empty()) {
    return false;
  }
  apply_swap(*redo_.back());
  undo_.push_back(std::move(redo_.back()));
  redo_.pop_back();
  return true;
}

// Replaces the mesh's state by the one c holds and leaves the replaced state in c, so that
// applying c again goes back. Elements beyond c's sizes are captured (they are the tail the
// change created) before the arrays are truncated.
void MeshEditor::apply_swap(Change& c) {
  Change cur;
  cur.label = c.label;
  cur.nv = mesh_.n_vertices();
  cur.ne = mesh_.n_edges();
  cur.nf = mesh_.n_faces();

  ++stamp_;  // capture each element once, through the touch functions
  open_ = std::make_unique<Change>();
  open_->nv = cur.nv;
  open_->ne = cur.ne;
  open_->nf = cur.nf;
  for (const auto& r : c.v) {
    if (static_cast<std::size_t>(r.idx) < cur.nv) touch_vertex(VertexHandle(r.idx));
  }
  for (std::size_t i = c.nv; i < cur.nv; ++i) touch_vertex(VertexHandle(static_cast<int>(i)));
  for (const auto& r : c.e) {
    if (static_cast<std::size_t>(r.idx) < cur.ne) touch_edge(EdgeHandle(r.idx));
  }
  for (std::size_t i = c.ne; i < cur.ne; ++i) touch_edge(EdgeHandle(static_cast<int>(i)));
  for (const auto& r : c.f) {
    if (static_cast<std::size_t>(r.idx) < cur.nf) touch_face(FaceHandle(r.idx));
  }
  for (std::size_t i = c.nf; i < cur.nf; ++i) touch_face(FaceHandle(static_cast<int>(i)));
  cur.v = std::move(open_->v);
  cur.vextra = std::move(open_->vextra);
  cur.h = std::move(open_->h);
  cur.e = std::move(open_->e);
  cur.f = std::move(open_->f);
  open_.reset();

  for (std::size_t i = c.nv; i < cur.nv; ++i) {
    grid_.remove(static_cast<int>(i));
    active_erase(VertexHandle(static_cast<int>(i)));
  }
  mesh_.resize(c.nv, c.ne, c.nf);

  const unsigned char* in = c.vextra.data();
  for (const auto& r : c.v) {
    const VertexHandle v(r.idx);
    mesh_.set_point(v, r.p);
    mesh_.set_normal(v, r.n);
    mesh_.set_color(v, r.c);
    mesh_.status(v).set_bits(r.status);
    mesh_.set_halfedge_handle(v, HalfedgeHandle(r.heh));
    for (const auto& t : tracked_) {
      t.load(r.idx, in);
      in += t.bytes;
    }
  }
  for (const auto& r : c.h) {
    const HalfedgeHandle h(r.idx);
    mesh_.set_next_halfedge_handle(h, HalfedgeHandle(r.next));
    mesh_.set_vertex_handle(h, VertexHandle(r.to));
    mesh_.set_face_handle(h, FaceHandle(r.face));
    mesh_.status(h).set_bits(r.status);
  }
  for (const auto& r : c.h) {
    mesh_.set_prev_halfedge_handle(HalfedgeHandle(r.idx), HalfedgeHandle(r.prev));
  }
  for (const auto& r : c.e) {
    mesh_.status(EdgeHandle(r.idx)).set_bits(r.status);
  }
  for (const auto& r : c.f) {
    const FaceHandle f(r.idx);
    mesh_.set_halfedge_handle(f, HalfedgeHandle(r.heh));
    mesh_.set_normal(f, r.n);
    mesh_.status(f).set_bits(r.status);
  }
  for (const auto& r : c.v) {
    reconcile_vertex(r.idx);
  }
  topology_changed();  // the swapped states may hold connectivity
  c = std::move(cur);
}

void MeshEditor::reconcile_vertex(int i) {
  const VertexHandle v(i);
  const bool live = !mesh_.status(v).deleted();
  if (live) {
    grid_.move(i, point(v));
  } else {
    grid_.remove(i);
  }
  if (live && is_active(v)) {
    active_insert(v);
  } else {
    active_erase(v);
  }
}

void MeshEditor::rebuild_index() {
  grid_.clear();
  active_.clear();
  active_pos_.assign(std::max(active_pos_.size(), mesh_.n_vertices()), -1);
  for (auto v : mesh_.vertices()) {
    if (mesh_.status(v).deleted()) {
      continue;
    }
    grid_.insert(v.idx(), point(v));
    if (is_active(v)) {
      active_insert(v);
    }
  }
}

void MeshEditor::collect_garbage() {
  if (open_) {
    throw std::logic_error("MeshEditor::collect_garbage: a change is open (" + open_->label + ")");
  }
  mesh_.garbage_collection();
  topology_changed();
  undo_.clear();
  redo_.clear();
  vstamp_.clear();
  hstamp_.clear();
  estamp_.clear();
  fstamp_.clear();
  rebuild_index();
}

MeshEditor::Change* MeshEditor::tail_change() const {
  if (open_) {
    return open_.get();
  }
  return !undo_.empty() && redo_.empty() ? undo_.back().get() : nullptr;
}

std::size_t MeshEditor::tail_garbage() const {
  const Change* c = tail_change();
  if (c == nullptr) {
    return 0;
  }
  std::size_t n = 0;
  for (std::size_t i = c->nv; i < mesh_.n_vertices(); ++i) {
    n += mesh_.status(VertexHandle(static_cast<int>(i))).deleted() ? 1 : 0;
  }
  for (std::size_t i = c->ne; i < mesh_.n_edges(); ++i) {
    n += mesh_.status(EdgeHandle(static_cast<int>(i))).deleted() ? 1 : 0;
  }
  for (std::size_t i = c->nf; i < mesh_.n_faces(); ++i) {
    n += mesh_.status(FaceHandle(static_cast<int>(i))).deleted() ? 1 : 0;
  }
  return n;
}

namespace {
// New indices of a tail [n0, n): consecutive from n0 for the live elements, -1 for the deleted
// ones. Returns the compacted size.
template <class Deleted>
std::size_t tail_map(std::size_t n0, std::size_t n, Deleted deleted, std::vector<int>& map) {
  map.assign(n - n0, -1);
  std::size_t next = n0;
  for (std::size_t i = n0; i < n; ++i) {
    if (!deleted(static_cast<int>(i))) {
      map[i - n0] = static_cast<int>(next++);
    }
  }
  return next;
}
}  // namespace

std::size_t MeshEditor::compact_tail(std::size_t min_deleted) {
  Change* c = tail_change();
  if (c == nullptr) {
    return 0;
  }
  const std::size_t nv0 = c->nv, ne0 = c->ne, nf0 = c->nf;
  const std::size_t nv = mesh_.n_vertices(), ne = mesh_.n_edges(), nf = mesh_.n_faces();
  std::vector<int> vmap, emap, fmap;
  const std::size_t nv1 = tail_map(
      nv0, nv, [&](int i) { return mesh_.status(VertexHandle(i)).deleted(); }, vmap);
  const std::size_t ne1 = tail_map(
      ne0, ne, [&](int i) { return mesh_.status(EdgeHandle(i)).deleted(); }, emap);
  const std::size_t nf1 = tail_map(
      nf0, nf, [&](int i) { return mesh_.status(FaceHandle(i)).deleted(); }, fmap);
  const std::size_t removed = (nv - nv1) + (ne - ne1) + (nf - nf1);
  if (removed == 0 || removed < min_deleted) {
    return 0;
  }
  // Index maps: older elements keep theirs, as does an invalid handle (-1).
  const int v0 = static_cast<int>(nv0), h0 = static_cast<int>(2 * ne0), f0 = static_cast<int>(nf0);
  const auto mv = [&](int i) { return i < v0 ? i : vmap[static_cast<std::size_t>(i - v0)]; };
  const auto mf = [&](int i) { return i < f0 ? i : fmap[static_cast<std::size_t>(i - f0)]; };
  const auto mh = [&](int i) {
    if (i < h0) {
      return i;
    }
    const int e = emap[static_cast<std::size_t>(i / 2) - ne0];
    return e < 0 ? -1 : 2 * e + (i & 1);
  };

  // The connectivity the compacted mesh has where it can differ: the tail's live elements and
  // the live older ones the change wrote (the record lists them). Read before anything moves.
  // A deleted older element is left alone: its stale fields, which nothing reads (undo restores
  // it from the record), may point anywhere, past the arrays after an earlier compaction too;
  // and rewriting them would be wrong, as setting a halfedge's next sets the next's prev, and a
  // deleted halfedge's next may be a live one.
  struct VConn {
    int idx, heh;
  };
  struct HConn {
    int idx, next, prev, to, face;
  };
  std::vector<VConn> vconn;
  std::vector<HConn> hconn;
  std::vector<VConn> fconn;  // a face's halfedge
  vconn.reserve(c->v.size() + (nv1 - nv0));
  hconn.reserve(c->h.size() + 2 * (ne1 - ne0));
  fconn.reserve(c->f.size() + (nf1 - nf0));
  const auto take_h = [&](int from, int to) {
    const HalfedgeHandle h(from);
    hconn.push_back({to, mh(mesh_.next_halfedge_handle(h).idx()),
                     mh(mesh_.prev_halfedge_handle(h).idx()), mv(mesh_.to_vertex_handle(h).idx()),
                     mf(mesh_.face_handle(h).idx())});
  };
  for (const auto& r : c->v) {
    if (const VertexHandle v(r.idx); !mesh_.status(v).deleted()) {
      vconn.push_back({r.idx, mh(mesh_.halfedge_handle(v).idx())});
    }
  }
  for (const auto& r : c->h) {
    if (!mesh_.status(EdgeHandle(r.idx / 2)).deleted()) {
      take_h(r.idx, r.idx);
    }
  }
  for (const auto& r : c->f) {
    if (const FaceHandle f(r.idx); !mesh_.status(f).deleted()) {
      fconn.push_back({r.idx, mh(mesh_.halfedge_handle(f).idx())});
    }
  }
  for (std::size_t i = nv0; i < nv; ++i) {
    if (const int j = vmap[i - nv0]; j >= 0) {
      vconn.push_back({j, mh(mesh_.halfedge_handle(VertexHandle(static_cast<int>(i))).idx())});
    }
  }
  for (std::size_t i = ne0; i < ne; ++i) {
    if (const int j = emap[i - ne0]; j >= 0) {
      take_h(2 * static_cast<int>(i), 2 * j);
      take_h(2 * static_cast<int>(i) + 1, 2 * j + 1);
    }
  }
  for (std::size_t i = nf0; i < nf; ++i) {
    if (const int j = fmap[i - nf0]; j >= 0) {
      fconn.push_back({j, mh(mesh_.halfedge_handle(FaceHandle(static_cast<int>(i))).idx())});
    }
  }

  // Properties (position, normal, colour, status and every added one, the editor's and the
  // tools' included) move down in order: a slot written is deleted or already moved away.
  std::vector<int> moved;  // the vertex slots that now hold another vertex
  for (std::size_t i = nv0; i < nv; ++i) {
    const int j = vmap[i - nv0];
    const int old = static_cast<int>(i);
    if (j < 0) {
      grid_.remove(old);
      active_erase(VertexHandle(old));
      continue;
    }
    if (j == old) {
      continue;
    }
    mesh_.copy_all_properties(VertexHandle(old), VertexHandle(j), true);
    grid_.remove(old);
    grid_.insert(j, point(VertexHandle(j)));
    const auto pos = static_cast<std::size_t>(old) < active_pos_.size()
                         ? active_pos_[static_cast<std::size_t>(old)]
                         : -1;
    if (pos >= 0) {
      active_[static_cast<std::size_t>(pos)] = VertexHandle(j);
      active_pos_[static_cast<std::size_t>(j)] = pos;
      active_pos_[static_cast<std::size_t>(old)] = -1;
    }
    moved.push_back(j);
  }
  for (std::size_t i = ne0; i < ne; ++i) {
    const int j = emap[i - ne0];
    const int old = static_cast<int>(i);
    if (j >= 0 && j != old) {
      mesh_.copy_all_properties(EdgeHandle(old), EdgeHandle(j), true);
      mesh_.copy_all_properties(HalfedgeHandle(2 * old), HalfedgeHandle(2 * j), true);
      mesh_.copy_all_properties(HalfedgeHandle(2 * old + 1), HalfedgeHandle(2 * j + 1), true);
    }
  }
  for (std::size_t i = nf0; i < nf; ++i) {
    const int j = fmap[i - nf0];
    const int old = static_cast<int>(i);
    if (j >= 0 && j != old) {
      mesh_.copy_all_properties(FaceHandle(old), FaceHandle(j), true);
      if (touch_log_ != nullptr) {
        touch_log_->faces.push_back(j);
      }
    }
  }
  mesh_.resize(nv1, ne1, nf1);

  // The connectivity, rewritten (every entry is live).
  for (const VConn& r : vconn) {
    mesh_.set_halfedge_handle(VertexHandle(r.idx), HalfedgeHandle(r.heh));
  }
  for (const HConn& r : hconn) {
    const HalfedgeHandle h(r.idx);
    mesh_.set_next_halfedge_handle(h, HalfedgeHandle(r.next));
    mesh_.set_vertex_handle(h, VertexHandle(r.to));
    mesh_.set_face_handle(h, FaceHandle(r.face));
  }
  for (const HConn& r : hconn) {  // after every next: setting a next also sets its prev
    mesh_.set_prev_halfedge_handle(HalfedgeHandle(r.idx), HalfedgeHandle(r.prev));
  }
  for (const VConn& r : fconn) {
    mesh_.set_halfedge_handle(FaceHandle(r.idx), HalfedgeHandle(r.heh));
  }
  // A view of the mesh takes the renumbered vertices and every face whose corners they are (the
  // faces that moved are logged above).
  if (touch_log_ != nullptr) {
    for (const int j : moved) {
      touch_log_->vertices.push_back(j);
      for (const auto f : mesh_.vf_range(VertexHandle(j))) {
        touch_log_->faces.push_back(f.idx());
      }
    }
  }
  topology_changed();
  return removed;
}

// --- mutations -------------------------------------------------------------------------------

void MeshEditor::will_modify(VertexHandle v) {
  require_change("will_modify");
  touch_vertex(v);
}

void MeshEditor::move_vertex(VertexHandle v, const Eigen::Vector3d& p) {
  require_change("move_vertex");
  touch_vertex(v);
  mesh_.set_point(v, to_om(p));
  grid_.move(v.idx(), p);
}

VertexHandle MeshEditor::split_edge(EdgeHandle e, const Eigen::Vector3d& p) {
  require_change("split_edge");
  if (mesh_.status(e).deleted()) {
    throw std::logic_error("MeshEditor::split_edge: deleted edge");
  }
  const auto h = mesh_.halfedge_handle(e, 0);
  const VertexHandle a = mesh_.from_vertex_handle(h);
  const VertexHandle b = mesh_.to_vertex_handle(h);
  touch_closure(a, b);
  const bool active = is_active(a) || is_active(b);
  std::vector<unsigned char> props(tracked_bytes_);
  {
    unsigned char* out = props.data();
    for (const auto& t : tracked_) {
      t.save(a.idx(), out);
      out += t.bytes;
    }
  }
  const VertexHandle v = mesh_.split(e, to_om(p));
  // OpenMesh leaves a new element's colour unset (whatever the reused memory held): the new
  // vertex takes its first end's, so a mesh never depends on the thread's earlier meshes.
  mesh_.set_color(v, mesh_.color(a));
  topology_changed();
  {
    const unsigned char* in = props.data();
    for (const auto& t : tracked_) {
      t.load(v.idx(), in);
      in += t.bytes;
    }
  }
  mesh_.property(active_prop_, v) = active ? 1 : 0;
  mesh_.property(frozen_prop_, v) = 0;
  grid_.insert(v.idx(), p);
  if (active) {
    active_insert(v);
  }
  ++splits_;
  return v;
}

MutationCheck MeshEditor::check_collapse(HalfedgeHandle h, const Eigen::Vector3d& p,
                                         const CollapseLimits& limits) const {
  const auto e = mesh_.edge_handle(h);
  if (mesh_.status(e).deleted()) {
    return MutationCheck::kDeleted;
  }
  const VertexHandle v0 = mesh_.from_vertex_handle(h);
  const VertexHandle v1 = mesh_.to_vertex_handle(h);
  if (mesh_.status(v0).deleted() || mesh_.status(v1).deleted()) {
    return MutationCheck::kDeleted;
  }
  if (is_frozen(v0) || is_frozen(v1)) {
    return MutationCheck::kFrozen;
  }
  const bool b0 = mesh_.is_boundary(v0);
  const bool b1 = mesh_.is_boundary(v1);
  const bool be = mesh_.is_boundary(e);
  if (b0 && !be) {
    return MutationCheck::kBoundary;  // would pull a boundary vertex inside or pinch two loops
  }
  if (be) {
    // A boundary loop of three edges would close up.
    const auto hb = mesh_.is_boundary(h) ? h : mesh_.opposite_halfedge_handle(h);
    if (mesh_.next_halfedge_handle(mesh_.next_halfedge_handle(mesh_.next_halfedge_handle(hb))) ==
        hb) {
      return MutationCheck::kBoundary;
    }
  }
  (void)b1;
  const auto o = mesh_.opposite_halfedge_handle(h);
  VertexHandle vl, vr;
  if (!mesh_.is_boundary(h)) {
    vl = mesh_.to_vertex_handle(mesh_.next_halfedge_handle(h));
    if (mesh_.is_boundary(mesh_.edge_handle(mesh_.next_halfedge_handle(h))) &&
        mesh_.is_boundary(mesh_.edge_handle(mesh_.prev_halfedge_handle(h)))) {
      return MutationCheck::kLinkCondition;
    }
  }
  if (!mesh_.is_boundary(o)) {
    vr = mesh_.to_vertex_handle(mesh_.next_halfedge_handle(o));
    if (mesh_.is_boundary(mesh_.edge_handle(mesh_.next_halfedge_handle(o))) &&
        mesh_.is_boundary(mesh_.edge_handle(mesh_.prev_halfedge_handle(o)))) {
      return MutationCheck::kLinkCondition;
    }
  }
  if (vl.is_valid() && vl == vr) {
    return MutationCheck::kLinkCondition;
  }
  for (const VertexHandle w : {vl, vr}) {
    if (w.is_valid() && fast_valence(mesh_, w) <= (mesh_.is_boundary(w) ? 2u : 3u)) {
      return MutationCheck::kLinkCondition;
    }
  }
  // Link condition: the common neighbours of v0 and v1 are exactly the tips vl and vr.
  thread_local std::vector<int> ring0;
  ring0.clear();
  for (auto w : mesh_.vv_range(v0)) {
    ring0.push_back(w.idx());
  }
  std::size_t common = 0;
  for (auto w : mesh_.vv_range(v1)) {
    if (w == v0) {
      continue;
    }
    if (std::find(ring0.begin(), ring0.end(), w.idx()) != ring0.end()) {
      if (w != vl && w != vr) {
        return MutationCheck::kLinkCondition;
      }
      ++common;
    }
  }
  const std::size_t tips = (vl.is_valid() ? 1u : 0u) + (vr.is_valid() ? 1u : 0u);
  if (common != tips) {
    return MutationCheck::kLinkCondition;
  }
  const std::size_t new_valence = fast_valence(mesh_, v0) + fast_valence(mesh_, v1) - 2 - tips;
  if (new_valence < 3) {
    return MutationCheck::kLinkCondition;
  }
  // Geometry: surviving faces keep their orientation; resulting edges stay short enough.
  // (The area-weighted normal around the edge, for faces that had none of their own: made when
  // one is met.)
  bool have_around = false;
  V3 around = V3::Zero();
  const auto around_normal = [&]() -> const V3& {
    if (!have_around) {
      for (const VertexHandle v : {v0, v1}) {
        for (auto f : mesh_.vf_range(v)) {
          auto it = mesh_.cfv_iter(f);
          const V3 a = point(*it);
          const V3 b = point(*++it);
          const V3 c = point(*++it);
          around += tri_normal_raw(a, b, c);
        }
      }
      have_around = true;
    }
    return around;
  };
  for (const VertexHandle v : {v0, v1}) {
    for (auto f : mesh_.vf_range(v)) {
      std::array<V3, 3> q;
      std::array<V3, 3> q_new;
      bool has0 = false, has1 = false;
      int k = 0;
      for (auto w : mesh_.fv_range(f)) {
        q[static_cast<std::size_t>(k)] = point(w);
        q_new[static_cast<std::size_t>(k)] = (w == v0 || w == v1) ? p : point(w);
        has0 = has0 || w == v0;
        has1 = has1 || w == v1;
        ++k;
      }
      if (has0 && has1) {
        continue;  // removed by the collapse
      }
      const V3 n_old = tri_normal_raw(q[0], q[1], q[2]);
      const V3 n_new = tri_normal_raw(q_new[0], q_new[1], q_new[2]);
      const double l_old = n_old.norm();
      const double l_new = n_new.norm();
      // A face that is already degenerate has no direction to keep: it may stay degenerate (the
      // collapses that remove degenerate faces, two coincident vertices among slivers, were all
      // refused for it), and where it gains area it must face the way the surface around does.
      const double longest_old = std::max(
          {(q[1] - q[0]).squaredNorm(), (q[2] - q[1]).squaredNorm(), (q[0] - q[2]).squaredNorm()});
      if (l_old <= 1e-10 * longest_old) {
        const double longest_new =
            std::max({(q_new[1] - q_new[0]).squaredNorm(), (q_new[2] - q_new[1]).squaredNorm(),
                      (q_new[0] - q_new[2]).squaredNorm()});
        if (l_new > 1e-10 * longest_new &&
            !(n_new.dot(around_normal()) >=
              limits.min_normal_cos * l_new * around_normal().norm())) {
          return MutationCheck::kFoldOver;
        }
        continue;
      }
      if (l_new <= 1e-14 * (q_new[1] - q_new[0]).squaredNorm() || l_new == 0.0) {
        return MutationCheck::kFoldOver;
      }
      if (l_old > 0.0 && n_old.dot(n_new) < limits.min_normal_cos * l_old * l_new) {
        return MutationCheck::kFoldOver;
      }
    }
    if (std::isfinite(limits.max_result_edge_m)) {
      for (auto w : mesh_.vv_range(v)) {
        if (w != v0 && w != v1 && (point(w) - p).norm() > limits.max_result_edge_m) {
          return MutationCheck::kTooLong;
        }
      }
    }
  }
  return MutationCheck::kOk;
}

MutationCheck MeshEditor::collapse_edge(HalfedgeHandle h, const Eigen::Vector3d& p,
                                        const CollapseLimits& limits) {
  require_change("collapse_edge");
  const MutationCheck check = check_collapse(h, p, limits);
  if (check != MutationCheck::kOk) {
    return check;
  }
  const VertexHandle v0 = mesh_.from_vertex_handle(h);
  const VertexHandle v1 = mesh_.to_vertex_handle(h);
  touch_closure(v0, v1);
  grid_.remove(v0.idx());
  active_erase(v0);
  mesh_.collapse(h);
  topology_changed();
  mesh_.set_point(v1, to_om(p));
  grid_.move(v1.idx(), p);
  ++collapses_;
  return MutationCheck::kOk;
}

MutationCheck MeshEditor::check_flip(EdgeHandle e, double min_normal_cos) const {
  if (mesh_.status(e).deleted()) {
    return MutationCheck::kDeleted;
  }
  if (mesh_.is_boundary(e)) {
    return MutationCheck::kBoundary;
  }
  const auto h0 = mesh_.halfedge_handle(e, 0);
  const auto h1 = mesh_.halfedge_handle(e, 1);
  const VertexHandle a = mesh_.to_vertex_handle(h0);
  const VertexHandle b = mesh_.to_vertex_handle(h1);
  const VertexHandle c = mesh_.to_vertex_handle(mesh_.next_halfedge_handle(h0));
  const VertexHandle d = mesh_.to_vertex_handle(mesh_.next_halfedge_handle(h1));
  if (is_frozen(a) || is_frozen(b)) {
    return MutationCheck::kFrozen;
  }
  if (c == d) {
    return MutationCheck::kLinkCondition;
  }
  for (const VertexHandle v : {a, b}) {
    if (fast_valence(mesh_, v) <= (mesh_.is_boundary(v) ? 2u : 3u)) {
      return MutationCheck::kLinkCondition;
    }
  }
  for (auto w : mesh_.vv_range(c)) {
    if (w == d) {
      return MutationCheck::kLinkCondition;  // c-d already an edge
    }
  }
  // Faces b->a->c and a->b->d become a->c->d and c->b->d.
  const V3 pa = point(a), pb = point(b), pc = point(c), pd = point(d);
  const V3 o1 = tri_normal_raw(pb, pa, pc), o2 = tri_normal_raw(pa, pb, pd);
  const V3 n1 = tri_normal_raw(pa, pc, pd), n2 = tri_normal_raw(pc, pb, pd);
  const double l1 = n1.norm(), l2 = n2.norm();
  const double scale = (pc - pd).squaredNorm();
  if (l1 <= 1e-12 * scale || l2 <= 1e-12 * scale) {
    return MutationCheck::kFoldOver;
  }
  for (const V3& o : {o1, o2}) {
    const double lo = o.norm();
    if (lo > 0.0 &&
        (o.dot(n1) < min_normal_cos * lo * l1 || o.dot(n2) < min_normal_cos * lo * l2)) {
      return MutationCheck::kFoldOver;
    }
  }
  return MutationCheck::kOk;
}

MutationCheck MeshEditor::flip_edge(EdgeHandle e, double min_normal_cos) {
  require_change("flip_edge");
  const MutationCheck check = check_flip(e, min_normal_cos);
  if (check != MutationCheck::kOk) {
    return check;
  }
  const auto h0 = mesh_.halfedge_handle(e, 0);
  touch_closure(mesh_.from_vertex_handle(h0), mesh_.to_vertex_handle(h0));
  mesh_.flip(e);
  topology_changed();
  ++flips_;
  return MutationCheck::kOk;
}

void MeshEditor::delete_face(FaceHandle f) {
  require_change("delete_face");
  if (!f.is_valid() || mesh_.status(f).deleted()) {
    throw std::logic_error("MeshEditor::delete_face: deleted or invalid face");
  }
  std::array<VertexHandle, 3> vs;
  std::size_t k = 0;
  for (auto v : mesh_.fv_range(f)) {
    vs[k++] = v;
  }
  // OpenMesh writes the face, its halfedges, the boundary halfedges linked around its corners
  // and the corners' outgoing halfedges: all inside the fans of the three corners.
  touch_closure(vs[0], vs[1]);
  touch_closure(vs[2], vs[2]);
  mesh_.delete_face(f, true);
  topology_changed();
  for (const VertexHandle v : vs) {
    if (mesh_.status(v).deleted()) {
      grid_.remove(v.idx());
      active_erase(v);
    }
  }
  ++faces_deleted_;
}

FaceHandle MeshEditor::add_face(VertexHandle a, VertexHandle b, VertexHandle c) {
  require_change("add_face");
  const std::array<VertexHandle, 3> vs = {a, b, c};
  if (a == b || b == c || a == c) {
    return FaceHandle();
  }
  for (std::size_t i = 0; i < 3; ++i) {
    const VertexHandle v = vs[i];
    if (!v.is_valid() || mesh_.status(v).deleted() || !mesh_.is_boundary(v)) {
      return FaceHandle();  // is_boundary is also true for an isolated vertex
    }
    const HalfedgeHandle h = mesh_.find_halfedge(v, vs[(i + 1) % 3]);
    if (h.is_valid() && !mesh_.is_boundary(h)) {
      return FaceHandle();
    }
  }
  touch_closure(a, b);
  touch_closure(c, c);
  const FaceHandle f = mesh_.add_face(a, b, c);
  topology_changed();
  if (f.is_valid()) {
    ++faces_added_;
  }
  return f;
}

VertexHandle MeshEditor::add_vertex(const Eigen::Vector3d& p) {
  require_change("add_vertex");
  const VertexHandle v = mesh_.add_vertex(to_om(p));
  mesh_.set_color(v, TriMesh::Color(255, 255, 255));  // set, not left to the reused memory
  topology_changed();
  for (const auto& t : tracked_) {
    const std::vector<unsigned char> zero(t.bytes, 0);
    t.load(v.idx(), zero.data());
  }
  grid_.insert(v.idx(), p);
  return v;
}

bool MeshEditor::relax_vertex(VertexHandle v, double weight_c) {
  if (mesh_.status(v).deleted() || is_frozen(v) || mesh_.is_boundary(v)) {
    return false;
  }
  const V3 p = point(v);
  V3 mean = V3::Zero();
  int n = 0;
  for (auto w : mesh_.vv_range(v)) {
    mean += point(w);
    ++n;
  }
  if (n == 0) {
    return false;
  }
  const V3 u = mean / n - p;
  const V3 nrm = vertex_normal(mesh_, v);
  const V3 t = u - u.dot(nrm) * nrm;
  if (t.squaredNorm() == 0.0) {
    return false;
  }
  move_vertex(v, p + weight_c * t);
  return true;
}

// --- spatial queries -------------------------------------------------------------------------

std::vector<VertexHandle> MeshEditor::vertices_in_ball(const Eigen::Vector3d& c, double r) const {
  std::vector<VertexHandle> out;
  const double r2 = r * r;
  grid_.for_each_candidate(c, r, [&](int i) {
    const VertexHandle v(i);
    if ((point(v) - c).squaredNorm() <= r2) {
      out.push_back(v);
    }
  });
  return out;
}

std::vector<VertexHandle> MeshEditor::connected_in_ball(VertexHandle seed,
                                                       const Eigen::Vector3d& c, double r) const {
  std::vector<VertexHandle> out;
  connected_in_ball(seed, c, r, out);
  return out;
}

void MeshEditor::connected_in_ball(VertexHandle seed, const Eigen::Vector3d& c, double r,
                                   std::vector<VertexHandle>& out) const {
  out.clear();
  const double r2 = r * r;
  if (!seed.is_valid() || mesh_.status(seed).deleted() || (point(seed) - c).squaredNorm() > r2) {
    return;
  }
  if (visit_.size() < mesh_.n_vertices()) {
    visit_.resize(mesh_.n_vertices() + mesh_.n_vertices() / 4, 0);
  }
  if (++visit_epoch_ == 0) {
    std::fill(visit_.begin(), visit_.end(), 0);
    visit_epoch_ = 1;
  }
  visit_[static_cast<std::size_t>(seed.idx())] = visit_epoch_;
  out.push_back(seed);
  // The one-rings walked by hand in vv_range's order (the same patch in the same order): a grab
  // walks its whole support every step.
  const OpenMesh::Vec3d* pts = mesh_.points();
  for (std::size_t i = 0; i < out.size(); ++i) {
    const HalfedgeHandle h0 = mesh_.halfedge_handle(out[i]);
    if (!h0.is_valid()) {
      continue;
    }
    HalfedgeHandle h = h0;
    int guard = 0;
    do {
      const VertexHandle w = mesh_.to_vertex_handle(h);
      auto& mark = visit_[static_cast<std::size_t>(w.idx())];
      if (mark != visit_epoch_ && (to_eigen(pts[w.idx()]) - c).squaredNorm() <= r2) {
        mark = visit_epoch_;
        out.push_back(w);
      }
      h = mesh_.next_halfedge_handle(mesh_.opposite_halfedge_handle(h));
    } while (h != h0 && ++guard < 1024);
  }
}

VertexHandle MeshEditor::nearest_vertex(const Eigen::Vector3d& p) const {
  if (grid_.size() == 0) {
    return VertexHandle();
  }
  double r = grid_.cell_size();
  for (int round = 0; round < 24; ++round, r *= 2.0) {
    VertexHandle best;
    double best_d2 = r * r;
    grid_.for_each_candidate(p, r, [&](int i) {
      const double d2 = (point(VertexHandle(i)) - p).squaredNorm();
      if (d2 <= best_d2) {
        best_d2 = d2;
        best = VertexHandle(i);
      }
    });
    if (best.is_valid()) {
      return best;  // nearest within the ball of radius r, and every closer one is in it
    }
  }
  VertexHandle best;
  double best_d2 = std::numeric_limits<double>::infinity();
  for (auto v : mesh_.vertices()) {
    const double d2 = (point(v) - p).squaredNorm();
    if (d2 < best_d2) {
      best_d2 = d2;
      best = v;
    }
  }
  return best;
}

}  // namespace sb::modeling::flow
