#include "app/render_support.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <sstream>

#include <glm/gtc/type_ptr.hpp>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "app/command.h"
#include "app/json_input.h"

namespace sb::app {

render::HandGlyph hand_glyph_from_glove(const Eigen::Isometry3d& T_world_hand,
                                        const haptics::GloveAngles& a, bool left) {
  using namespace haptics;
  render::HandGlyph h;
  h.left = left;
  const Eigen::Matrix4f m = T_world_hand.matrix().cast<float>();
  for (int c = 0; c < 4; ++c) {
    for (int r = 0; r < 4; ++r) {
      h.T_world_hand[c][r] = m(r, c);  // glm is column-major
    }
  }
  const auto f = [&](int joint) { return static_cast<float>(a[static_cast<std::size_t>(joint)]); };
  h.flexion_rad[0] = {f(kThumbRoll), f(kThumbMcp), f(kThumbIp)};
  h.flexion_rad[1] = {f(kIndexMcp), f(kIndexPip), f(kIndexDip)};
  h.flexion_rad[2] = {f(kMiddleMcp), f(kMiddlePip), f(kMiddleDip)};
  h.flexion_rad[3] = {f(kRingMcp), f(kRingPip), f(kRingDip)};
  h.flexion_rad[4] = {f(kLittleMcp), f(kLittlePip), f(kLittleDip)};
  h.abduction_rad = {f(kThumbAbduction), f(kMiddleIndexAbduction), 0.0F, f(kRingMiddleAbduction),
                     f(kRingMiddleAbduction) + f(kLittleRingAbduction)};
  return h;
}

namespace {
// Sizes colors for `end` vertices and gives vertices [begin, end) the colour.
void fill_colors(std::vector<float>& colors, std::size_t begin, std::size_t end,
                 const glm::vec3& color) {
  colors.resize(3 * end);
  for (std::size_t i = begin; i < end; ++i) {
    colors[3 * i] = color.r;
    colors[3 * i + 1] = color.g;
    colors[3 * i + 2] = color.b;
  }
}
}  // namespace

render::MeshData to_render_mesh(const modeling::TriMesh& mesh, const glm::vec3& color,
                                RenderNormals normals) {
  render::MeshData out;
  out.positions.reserve(mesh.n_vertices() * 3);
  // Every vertex slot, deleted ones included (unreferenced), so that indices stay the mesh's own:
  // an editor's mesh keeps deleted elements until garbage collection.
  for (std::size_t i = 0; i < mesh.n_vertices(); ++i) {
    const auto& p = mesh.point(modeling::TriMesh::VertexHandle(static_cast<int>(i)));
    out.positions.push_back(static_cast<float>(p[0]));
    out.positions.push_back(static_cast<float>(p[1]));
    out.positions.push_back(static_cast<float>(p[2]));
  }
  out.indices.reserve(mesh.n_faces() * 3);
  for (const auto f : mesh.faces()) {
    if (mesh.status(f).deleted()) {
      continue;
    }
    for (const auto v : mesh.fv_range(f)) {
      out.indices.push_back(static_cast<std::uint32_t>(v.idx()));
    }
  }
  fill_colors(out.colors, 0, out.vertex_count(), color);
  if (normals == RenderNormals::kMesh) {
    out.normals.reserve(mesh.n_vertices() * 3);
    for (std::size_t i = 0; i < mesh.n_vertices(); ++i) {
      const auto& n = mesh.normal(modeling::TriMesh::VertexHandle(static_cast<int>(i)));
      for (int c = 0; c < 3; ++c) {
        out.normals.push_back(static_cast<float>(n[c]));
      }
    }
  } else {
    render::compute_vertex_normals(out);
    render::compute_creases(out);
  }
  return out;
}

namespace {
constexpr std::uint32_t kJoinGap = 16;  // elements between two runs that join them
}  // namespace

void RenderMeshSync::write_face(const modeling::TriMesh& mesh, std::size_t f) {
  const modeling::TriMesh::FaceHandle fh(static_cast<int>(f));
  std::uint32_t* out = &data_.indices[3 * f];
  if (mesh.status(fh).deleted()) {
    out[0] = out[1] = out[2] = 0;  // degenerate: draws nothing, adds nothing to any normal
    return;
  }
  int k = 0;
  for (const auto v : mesh.fv_range(fh)) {
    if (k < 3) {
      out[k++] = static_cast<std::uint32_t>(v.idx());
    }
  }
}

void RenderMeshSync::rebuild(const modeling::TriMesh& mesh) {
  data_.positions.resize(3 * mesh.n_vertices());
  for (std::size_t i = 0; i < mesh.n_vertices(); ++i) {
    const auto& p = mesh.point(modeling::TriMesh::VertexHandle(static_cast<int>(i)));
    for (int c = 0; c < 3; ++c) {
      data_.positions[3 * i + static_cast<std::size_t>(c)] = static_cast<float>(p[c]);
    }
  }
  data_.indices.assign(3 * mesh.n_faces(), 0);
  for (std::size_t f = 0; f < mesh.n_faces(); ++f) {
    write_face(mesh, f);
  }
  fill_colors(data_.colors, 0, data_.vertex_count(), color_);
  render::compute_vertex_normals(data_);
  render::compute_creases(data_);
  render::mark_changed(data_);
  built_ = true;
  vertices_written_ = mesh.n_vertices();
}

void RenderMeshSync::update(const modeling::TriMesh& mesh, const std::vector<int>& vertices,
                            const std::vector<int>& faces) {
  const std::size_t nv_old = data_.vertex_count();
  const std::size_t nf_old = data_.indices.size() / 3;
  const std::size_t nv = mesh.n_vertices();
  const std::size_t nf = mesh.n_faces();
  if (!built_) {
    rebuild(mesh);
    return;
  }
  using VH = modeling::TriMesh::VertexHandle;
  if (stamp_.size() < nv) {
    stamp_.resize(nv, 0);
  }
  if (++epoch_ == 0) {  // wrapped: forget every mark
    std::fill(stamp_.begin(), stamp_.end(), 0);
    epoch_ = 1;
  }
  renormal_.clear();
  const auto queue = [&](std::size_t v) {
    if (v < nv && stamp_[v] != epoch_) {
      stamp_[v] = epoch_;
      renormal_.push_back(static_cast<int>(v));
    }
  };
  // Face slots the mesh dropped (an undo, a compaction): their triangles leave their corners'
  // normals. Dropped vertex slots go with their data; what moved into a slot below is logged.
  for (std::size_t f = nf; f < nf_old; ++f) {
    for (int k = 0; k < 3; ++k) {
      queue(data_.indices[3 * f + static_cast<std::size_t>(k)]);
    }
  }
  data_.positions.resize(3 * nv);
  data_.normals.resize(3 * nv);
  data_.creases.resize(nv, 0.0F);
  fill_colors(data_.colors, std::min(nv_old, nv), nv, color_);
  data_.indices.resize(3 * nf);
  // Positions: the logged vertices and the new ones; their one-rings' normals change too.
  const auto take_vertex = [&](std::size_t i) {
    const VH vh(static_cast<int>(i));
    const auto& p = mesh.point(vh);
    for (int c = 0; c < 3; ++c) {
      data_.positions[3 * i + static_cast<std::size_t>(c)] = static_cast<float>(p[c]);
    }
    queue(i);
    if (!mesh.status(vh).deleted()) {
      for (const auto w : mesh.vv_range(vh)) {
        queue(static_cast<std::size_t>(w.idx()));
      }
    }
  };
  for (const int v : vertices) {
    if (v >= 0 && static_cast<std::size_t>(v) < nv) {
      take_vertex(static_cast<std::size_t>(v));
    }
  }
  for (std::size_t i = nv_old; i < nv; ++i) {
    take_vertex(i);
  }
  // Faces: the logged ones and the new ones; their corners' normals, before (the slot's old
  // triangle) and after.
  std::vector<render::ElementRange> index_runs;
  const auto take_face = [&](std::size_t f) {
    for (int k = 0; k < 3; ++k) {
      queue(data_.indices[3 * f + static_cast<std::size_t>(k)]);
    }
    write_face(mesh, f);
    for (int k = 0; k < 3; ++k) {
      queue(data_.indices[3 * f + static_cast<std::size_t>(k)]);
    }
    const auto first = static_cast<std::uint32_t>(3 * f);
    if (!index_runs.empty() &&
        first <= index_runs.back().first + index_runs.back().count + 3 * kJoinGap) {
      index_runs.back().count = first + 3 - index_runs.back().first;
    } else {
      index_runs.push_back({first, 3});
    }
  };
  std::vector<int> sorted_faces;
  sorted_faces.reserve(faces.size());
  for (const int f : faces) {
    if (f >= 0 && static_cast<std::size_t>(f) < std::min(nf_old, nf)) {
      sorted_faces.push_back(f);
    }
  }
  std::sort(sorted_faces.begin(), sorted_faces.end());
  sorted_faces.erase(std::unique(sorted_faces.begin(), sorted_faces.end()), sorted_faces.end());
  for (const int f : sorted_faces) {
    take_face(static_cast<std::size_t>(f));
  }
  for (std::size_t f = nf_old; f < nf; ++f) {
    for (int k = 0; k < 3; ++k) {
      data_.indices[3 * f + static_cast<std::size_t>(k)] = 0;  // no old triangle to account for
    }
    take_face(f);
  }
  // Normals, area-weighted over the current faces, from the copied positions (as
  // render::compute_vertex_normals computes them).
  auto pos = [&](int i) {
    const auto u = static_cast<std::size_t>(i);
    return glm::vec3(data_.positions[3 * u], data_.positions[3 * u + 1],
                     data_.positions[3 * u + 2]);
  };
  std::sort(renormal_.begin(), renormal_.end());
  std::vector<render::ElementRange> vertex_runs;
  const float crease_cos = std::cos(render::kCreaseAngleRad);
  for (const int i : renormal_) {
    const VH vh(i);
    glm::vec3 acc(0.0F);
    // A queued vertex's faces are what changed around it, so whether an edge of it is a crease
    // may have changed too (as render::compute_creases decides, from the copied triangles).
    bool crease = false;
    if (!mesh.status(vh).deleted()) {
      // Each face around the vertex once (a fan of a few): the normal of face(h) for each
      // outgoing halfedge h, the face across h found among them.
      fan_.clear();
      for (const auto h : mesh.voh_range(vh)) {
        const auto f = mesh.face_handle(h);
        fan_.push_back(
            {f.idx(), f.is_valid() ? render::facet_normal(data_, static_cast<std::size_t>(f.idx()))
                                   : glm::vec3(0.0F)});
      }
      std::size_t at = 0;
      for (const auto h : mesh.voh_range(vh)) {
        const int across = mesh.opposite_face_handle(h).idx();
        for (std::size_t j = 0; !crease && across >= 0 && fan_[at].face >= 0 && j < fan_.size();
             ++j) {
          crease = fan_[j].face == across &&
                   render::is_crease(fan_[at].normal, fan_[j].normal, crease_cos);
        }
        ++at;
      }
      for (const auto f : mesh.vf_range(vh)) {
        std::array<int, 3> c{};
        int k = 0;
        for (const auto w : mesh.fv_range(f)) {
          if (k < 3) {
            c[static_cast<std::size_t>(k++)] = w.idx();
          }
        }
        acc += glm::cross(pos(c[1]) - pos(c[0]), pos(c[2]) - pos(c[0]));
      }
    }
    const float len = glm::length(acc);
    const glm::vec3 nn = len > 0.0F ? acc / len : glm::vec3(0, 0, 1);
    const auto u = static_cast<std::size_t>(i);
    data_.normals[3 * u] = nn.x;
    data_.normals[3 * u + 1] = nn.y;
    data_.normals[3 * u + 2] = nn.z;
    data_.creases[u] = crease ? 1.0F : 0.0F;
    const auto ui = static_cast<std::uint32_t>(i);
    // Runs a few vertices apart are joined (the ones between are current too): fewer, longer
    // copies for the renderer.
    if (!vertex_runs.empty() &&
        ui <= vertex_runs.back().first + vertex_runs.back().count + kJoinGap) {
      vertex_runs.back().count = ui + 1 - vertex_runs.back().first;
    } else {
      vertex_runs.push_back({ui, 1});
    }
  }
  vertices_written_ = renormal_.size();
  render::mark_changed(data_, std::move(vertex_runs), std::move(index_runs));
}

glm::vec3 parse_vec3(const std::string& text, const std::string& option) {
  std::stringstream s(text);
  std::string part;
  std::vector<float> v;
  while (std::getline(s, part, ',')) {
    try {
      std::size_t used = 0;
      const float f = std::stof(part, &used);
      if (used != part.size() || !std::isfinite(f)) {
        throw std::invalid_argument(part);
      }
      v.push_back(f);
    } catch (const std::exception&) {
      throw UsageError(option + ": '" + text + "' is not three numbers X,Y,Z (metres)");
    }
  }
  if (v.size() != 3) {
    throw UsageError(option + ": '" + text + "' is not three numbers X,Y,Z (metres)");
  }
  return {v[0], v[1], v[2]};
}

std::pair<int, int> parse_size(const std::string& text, const std::string& option) {
  const auto x = text.find('x');
  try {
    if (x == std::string::npos) {
      throw std::invalid_argument(text);
    }
    std::size_t uw = 0;
    std::size_t uh = 0;
    const int w = std::stoi(text.substr(0, x), &uw);
    const int h = std::stoi(text.substr(x + 1), &uh);
    if (uw != x || uh != text.size() - x - 1 || w < 16 || h < 16 || w > 8192 || h > 8192) {
      throw std::invalid_argument(text);
    }
    return {w, h};
  } catch (const std::exception&) {
    throw UsageError(option + ": '" + text + "' is not WIDTHxHEIGHT with 16..8192 pixels each");
  }
}

namespace {

using nlohmann::json;

struct ViewFile {
  std::string path;
  json j;

  [[noreturn]] void fail(const std::string& field, const std::string& what) const {
    throw UsageError(path + ": " + field + ": " + what);
  }
  const json* find(const json& parent, const char* key) const {
    const auto it = parent.find(key);
    return it == parent.end() ? nullptr : &*it;
  }
  float number(const json& v, const std::string& field) const {
    if (!v.is_number() || !std::isfinite(v.get<double>())) {
      fail(field, "found " + json_excerpt(v) + "; expected a finite number");
    }
    return v.get<float>();
  }
  glm::vec3 vec3(const json& v, const std::string& field) const {
    if (!v.is_array() || v.size() != 3) {
      fail(field, "found " + json_excerpt(v) + "; expected [x, y, z]");
    }
    return {number(v[0], field), number(v[1], field), number(v[2], field)};
  }
  void maybe(const json& parent, const char* key, const std::string& field, float& out) const {
    if (const json* v = find(parent, key)) out = number(*v, field);
  }
  void maybe(const json& parent, const char* key, const std::string& field, glm::vec3& out) const {
    if (const json* v = find(parent, key)) out = vec3(*v, field);
  }
};

ViewFile load_view_file(const std::string& path) {
  ViewFile f{path, read_json_file(path, "a view file (sculptbench render --help)")};
  if (!f.j.is_object()) {
    f.fail("(top level)", "expected a JSON object");
  }
  if (f.j.value("format", json()) != "sculptbench-view") {
    f.fail("format", "expected \"sculptbench-view\"");
  }
  if (!f.j.contains("version") || f.j["version"] != 1) {
    f.fail("version", "expected 1");
  }
  return f;
}

}  // namespace

render::MeshData rake_glyph_mesh(const Eigen::Isometry3d& T_world_blade, double width_m, double height_m) {
  Eigen::Isometry3d T_glyph = T_world_blade;
  T_glyph.linear().col(1) = -T_world_blade.linear().col(2);
  T_glyph.linear().col(2) = T_world_blade.linear().col(1);
  const Eigen::Matrix4f m = T_glyph.matrix().cast<float>();
  render::ToolGlyph g;
  g.kind = render::ToolKind::kRake;
  g.T_world_tool = glm::make_mat4(m.data());
  g.width_m = static_cast<float>(width_m);
  g.length_m = static_cast<float>(height_m);
  return render::make_tool_glyph(g);
}

render::StereoViews make_views(const ViewOptions& o, float aspect) {
  std::optional<ViewFile> file;
  if (!o.view_file.empty()) {
    file = load_view_file(o.view_file);
  }
  std::string setup = o.setup;
  if (setup.empty() && file && file->j.contains("setup")) {
    setup = file->j["setup"].is_string() ? file->j["setup"].get<std::string>() : "?";
    if (setup != "workbench" && setup != "hmd" && setup != "monitor") {
      file->fail("setup", "found " + json_excerpt(file->j["setup"]) +
                              "; expected \"workbench\", \"hmd\" or \"monitor\"");
    }
  }
  if (setup.empty()) {
    setup = "workbench";
  }
  glm::vec3 head(0.0F, 0.0F, 0.6F);
  glm::quat orientation(1.0F, 0.0F, 0.0F, 0.0F);
  float ipd = 0.064F;
  float near_m = 0.01F;
  float far_m = 10.0F;
  if (file) {
    const json& j = file->j;
    if (const json* h = file->find(j, "head")) {
      file->maybe(*h, "position", "head.position", head);
      if (const json* q = file->find(*h, "orientation_wxyz")) {
        if (!q->is_array() || q->size() != 4) {
          file->fail("head.orientation_wxyz", "found " + q->dump() + "; expected [w, x, y, z]");
        }
        orientation = glm::quat(file->number((*q)[0], "head.orientation_wxyz"),
                                file->number((*q)[1], "head.orientation_wxyz"),
                                file->number((*q)[2], "head.orientation_wxyz"),
                                file->number((*q)[3], "head.orientation_wxyz"));
        if (glm::length(orientation) < 1e-6F) {
          file->fail("head.orientation_wxyz", "expected a non-zero quaternion");
        }
        orientation = glm::normalize(orientation);
      }
    }
    file->maybe(j, "ipd_m", "ipd_m", ipd);
    file->maybe(j, "near_m", "near_m", near_m);
    file->maybe(j, "far_m", "far_m", far_m);
  }
  if (o.head) head = *o.head;
  if (o.ipd_m) ipd = *o.ipd_m;
  if (o.depth_of) {
    const glm::vec3 lo = (*o.depth_of)[0];
    const glm::vec3 hi = (*o.depth_of)[1];
    const float nearest = glm::length(glm::max(glm::max(lo - head, head - hi), glm::vec3(0.0F)));
    float farthest = 0.0F;
    for (int c = 0; c < 8; ++c) {
      const glm::vec3 corner((c & 1) != 0 ? hi.x : lo.x, (c & 2) != 0 ? hi.y : lo.y,
                             (c & 4) != 0 ? hi.z : lo.z);
      farthest = std::max(farthest, glm::length(corner - head));
    }
    const bool file_near = file && file->j.contains("near_m");
    const bool file_far = file && file->j.contains("far_m");
    if (!file_far) {
      far_m = std::max(far_m, 1.25F * farthest + 0.1F);
    }
    if (!file_near) {
      near_m = std::max(near_m, std::min(0.5F * nearest, far_m * 1e-3F));
    }
    if (farthest < near_m || nearest > far_m) {
      spdlog::warn(
          "{}: the model lies {:.3g} to {:.3g} m from the head, outside the view's "
          "near and far planes ({:.3g} and {:.3g} m): nothing of it is drawn",
          o.view_file.empty() ? "render" : o.view_file, nearest, farthest, near_m, far_m);
    } else if (farthest > far_m || nearest < near_m) {
      spdlog::warn(
          "{}: the model lies {:.3g} to {:.3g} m from the head; the view's near and far "
          "planes ({:.3g} and {:.3g} m) cut it",
          o.view_file.empty() ? "render" : o.view_file, nearest, farthest, near_m, far_m);
    }
  }
  try {
    if (setup == "workbench") {
      render::WorkbenchSetup s;
      const json* sc = file ? file->find(file->j, "screen") : nullptr;
      if (sc != nullptr) {
        file->maybe(*sc, "lower_left", "screen.lower_left", s.screen.lower_left);
        file->maybe(*sc, "lower_right", "screen.lower_right", s.screen.lower_right);
        file->maybe(*sc, "upper_left", "screen.upper_left", s.screen.upper_left);
        const float screen_aspect = s.screen.width_m() / s.screen.height_m();
        // (A degenerate screen is refused below, without a warning about its aspect first.)
        if (aspect > 0.0F && s.screen.width_m() > 0.0F && s.screen.height_m() > 0.0F &&
            std::isfinite(screen_aspect) && std::abs(screen_aspect / aspect - 1.0F) > 0.02F) {
          spdlog::warn("{}: the screen's aspect is {:.3f} but the image's is {:.3f}: the picture is "
                       "stretched as that screen shows it (size the image like the screen)",
                       o.view_file, screen_aspect, aspect);
        }
      } else if (aspect > 0.0F) {
        // The default screen, as wide as the image's aspect makes it (square pixels).
        const glm::vec3 up = s.screen.upper_left - s.screen.lower_left;
        const glm::vec3 mid = 0.5F * (s.screen.lower_left + s.screen.lower_right);
        const glm::vec3 x = glm::normalize(s.screen.lower_right - s.screen.lower_left);
        const float half_w = 0.5F * glm::length(up) * aspect;
        s.screen.lower_left = mid - half_w * x;
        s.screen.lower_right = mid + half_w * x;
        s.screen.upper_left = s.screen.lower_left + up;
      }
      s.head_position = head;
      s.head_orientation = orientation;
      s.ipd_m = ipd;
      s.near_m = near_m;
      s.far_m = far_m;
      return render::workbench_views(s);
    }
    if (setup == "hmd") {
      render::HmdSetup s;
      s.head_position = head;
      s.head_orientation = orientation;
      s.eye_offset[0] = {-0.5F * ipd, 0.0F, 0.0F};
      s.eye_offset[1] = {0.5F * ipd, 0.0F, 0.0F};
      // Without a file: a symmetric 90-degree-wide view matching the image aspect.
      const float half_h = std::atan(std::tan(0.785398F) / aspect);
      for (auto& f : s.fov) {
        f = {-0.785398F, 0.785398F, half_h, -half_h};
      }
      if (file) {
        if (const json* eyes = file->find(file->j, "eyes")) {
          if (const json* off = file->find(*eyes, "offsets")) {
            if (!off->is_array() || off->size() != 2) {
              file->fail("eyes.offsets", "expected two [x, y, z] offsets (left, right)");
            }
            s.eye_offset[0] = file->vec3((*off)[0], "eyes.offsets[0]");
            s.eye_offset[1] = file->vec3((*off)[1], "eyes.offsets[1]");
          }
          if (const json* fov = file->find(*eyes, "fov_rad")) {
            if (!fov->is_array() || fov->size() != 2) {
              file->fail("eyes.fov_rad", "expected two {left, right, up, down} objects");
            }
            for (std::size_t e = 0; e < 2; ++e) {
              const std::string field = "eyes.fov_rad[" + std::to_string(e) + "]";
              file->maybe((*fov)[e], "left", field + ".left", s.fov[e].angle_left);
              file->maybe((*fov)[e], "right", field + ".right", s.fov[e].angle_right);
              file->maybe((*fov)[e], "up", field + ".up", s.fov[e].angle_up);
              file->maybe((*fov)[e], "down", field + ".down", s.fov[e].angle_down);
            }
          }
        }
      }
      s.near_m = near_m;
      s.far_m = far_m;
      return render::hmd_views(s);
    }
    render::MonitorSetup s;
    s.camera_position = head;
    s.eye_separation_m = ipd;
    s.aspect = aspect;
    s.convergence_m = glm::length(head - s.target);
    s.near_m = near_m;
    s.far_m = far_m;
    if (file) {
      if (const json* m = file->find(file->j, "monitor")) {
        file->maybe(*m, "target", "monitor.target", s.target);
        file->maybe(*m, "up", "monitor.up", s.up);
        file->maybe(*m, "vertical_fov_rad", "monitor.vertical_fov_rad", s.vertical_fov_rad);
        s.convergence_m = glm::length(head - s.target);
        file->maybe(*m, "convergence_m", "monitor.convergence_m", s.convergence_m);
      }
    }
    return render::monitor_views(s);
  } catch (const UsageError&) {
    throw;
  } catch (const std::invalid_argument& e) {
    throw UsageError((o.view_file.empty() ? std::string("--setup ") + setup : o.view_file) + ": " +
                     e.what());
  }
}

}  // namespace sb::app
