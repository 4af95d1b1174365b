#include "app/sketch_view.h"

#include <algorithm>

#include <glm/gtc/type_ptr.hpp>

#include "app/render_support.h"
#include "render/glyphs.h"

namespace sb::app {

namespace {

glm::vec3 to_glm(const Eigen::Vector3d& v) {
  return {static_cast<float>(v.x()), static_cast<float>(v.y()), static_cast<float>(v.z())};
}

glm::mat4 to_glm(const Eigen::Isometry3d& T) {
  const Eigen::Matrix4f m = T.matrix().cast<float>();
  return glm::make_mat4(m.data());  // both column-major
}

void add_segment(render::PolylineSet& set, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                 const glm::vec3& color) {
  for (const auto& p : {a, b}) {
    for (int i = 0; i < 3; ++i) {
      set.positions.push_back(static_cast<float>(p[i]));
    }
    set.colors.insert(set.colors.end(), {color.r, color.g, color.b});
  }
}

constexpr glm::vec3 kClay{0.80F, 0.62F, 0.48F};
constexpr glm::vec3 kActive{0.98F, 0.86F, 0.45F};
constexpr glm::vec3 kPreview{0.35F, 0.85F, 0.95F};
constexpr glm::vec3 kSkeleton{0.95F, 0.45F, 0.35F};
constexpr glm::vec3 kWidget{0.55F, 0.75F, 0.55F};

}  // namespace

void SketchView::set_surface(const modeling::metaballs::IsoSurface& s, double unit_m) {
  surface_.positions.resize(s.positions.size() * 3);
  surface_.normals.resize(s.normals.size() * 3);
  surface_.colors.resize(s.positions.size() * 3);
  for (std::size_t i = 0; i < s.positions.size(); ++i) {
    for (int a = 0; a < 3; ++a) {
      surface_.positions[3 * i + a] = static_cast<float>(s.positions[i][a] * unit_m);
      surface_.normals[3 * i + a] = static_cast<float>(s.normals[i][a]);
      surface_.colors[3 * i + a] = kClay[a];
    }
  }
  surface_.indices.resize(s.triangles.size() * 3);
  for (std::size_t t = 0; t < s.triangles.size(); ++t) {
    for (int c = 0; c < 3; ++c) {
      surface_.indices[3 * t + c] = s.triangles[t][c];
    }
  }
  render::mark_changed(surface_);
}

const render::Scene& SketchView::scene(const SketchTool* tool, const SketchViewHands& hands,
                                       const std::vector<std::string>& overlay) {
  scene_ = render::Scene{};
  scene_.clear_color = {0.07F, 0.08F, 0.10F, 1.0F};
  if (tool != nullptr && !surface_.indices.empty()) {
    scene_.meshes.push_back({&surface_, to_glm(tool->T_world_view()), {}});
  }
  for (int h = 0; h < haptics::kHands; ++h) {
    if (!hands.tracked[h] || !show_hands) {
      continue;
    }
    // The machine's finger point is the tracked point: the glyph is drawn with its index
    // fingertip there, so that what the hand appears to touch is what it picks.
    render::HandGlyph glyph =
        hand_glyph_from_glove(hands.T_world_hand[h], hands.angles_rad[h], h == haptics::kLeftHand);
    const glm::vec3 finger = to_glm(Eigen::Vector3d(hands.T_world_hand[h].translation()));
    const glm::vec3 tip = render::hand_glyph_fingertips(glyph)[1];
    glyph.T_world_hand[3] += glm::vec4(finger - tip, 0.0F);
    if (h == hands.active) {
      glyph.color = kActive;
      cursor_ = render::make_cursor_glyph(finger, 0.004F, kActive);
      render::mark_changed(cursor_);
      scene_.meshes.push_back({&cursor_, glm::mat4(1.0F), {}});
    }
    hands_[h] = render::make_hand_glyph(glyph);
    render::mark_changed(hands_[h]);
    scene_.meshes.push_back({&hands_[h], glm::mat4(1.0F), {}});
  }

  render::PolylineSet lines;
  render::PointSet points;
  points.size_px = 7.0F;
  auto add_point = [&points](const Eigen::Vector3d& p, const glm::vec3& color) {
    points.positions.insert(points.positions.end(),
                            {static_cast<float>(p.x()), static_cast<float>(p.y()),
                             static_cast<float>(p.z())});
    points.colors.insert(points.colors.end(), {color.r, color.g, color.b});
  };
  if (tool != nullptr) {
    for (const sketch::JointView& j : show_tool_state ? tool->joint_views()
                                                      : std::vector<sketch::JointView>{}) {
      add_point(j.position_m, kSkeleton);
      if (j.has_parent) {
        add_segment(lines, j.parent_m, j.position_m, kSkeleton);
      }
    }
    const SketchToolSpec& spec = tool->spec();
    if (spec.timeline.present) {
      add_segment(lines, spec.timeline.start_m, spec.timeline.end_m, kWidget);
      const double f =
          spec.timeline.duration_s > 0.0
              ? std::clamp(timeline_s.value_or(tool->timeline_time_s()) / spec.timeline.duration_s,
                           0.0, 1.0)
              : 0.0;
      add_point(spec.timeline.start_m + f * (spec.timeline.end_m - spec.timeline.start_m), kWidget);
    }
    if (spec.workspace.present) {
      add_segment(lines, spec.workspace.centre_m, spec.workspace.handle_m, kWidget);
      add_point(spec.workspace.handle_m, kWidget);
    }
    const sketch::Preview& preview =
        show_tool_state ? tool->output().preview : sketch::Preview{};
    switch (preview.kind) {
      case sketch::PreviewKind::kNone:
        break;
      case sketch::PreviewKind::kBall:
        preview_ = render::make_sphere(0.01F, to_glm(preview.a_m), kPreview, 24, 12);
        render::mark_changed(preview_);
        scene_.meshes.push_back({&preview_, glm::mat4(1.0F), {}});
        break;
      case sketch::PreviewKind::kSegment:
      case sketch::PreviewKind::kBone:
        add_segment(lines, preview.a_m, preview.b_m, kPreview);
        add_point(preview.a_m, kPreview);
        add_point(preview.b_m, kPreview);
        break;
      case sketch::PreviewKind::kHighlight:
        add_point(preview.a_m, kPreview);
        break;
    }
  }
  if (!lines.positions.empty()) {
    scene_.lines.push_back(std::move(lines));
  }
  if (!points.positions.empty()) {
    scene_.points.push_back(std::move(points));
  }
  for (std::size_t i = 0; i < overlay.size(); ++i) {
    scene_.texts.push_back(
        {overlay[i], {8.0F, 8.0F + 18.0F * static_cast<float>(i)}, 1.5F, {1.0F, 0.9F, 0.3F}, 0.0F});
  }
  return scene_;
}

}  // namespace sb::app
