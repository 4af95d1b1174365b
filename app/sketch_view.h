// The sketch as the user sees it, one scene for the live window (app/live_session.cpp) and the
// scripted session's stereo frames (app/script_session.cpp), so both show the same thing:
//   - the metaball surface, turned by the workspace view (SketchTool::T_world_view): after a
//     workspace rotation the model is seen, and picked, turned about the workspace centre;
//   - both hands' glyphs posed from the glove angles the loop read, each drawn with its index
//     fingertip at the tracked point (the state machine's finger point), the active one
//     highlighted with the 3-D cursor there;
//   - the state machine's preview: the ball about to be created at the finger, the segment
//     between the fingers, the bone from the selection to the finger, the highlighted point;
//   - the joints of the skeleton with their bones, and the timeline and workspace widgets;
//   - the text overlay lines the caller gives (the state, postures, counts).
//
// Threading: the simulation (or window) thread; scene() returns pointers into this object,
// valid until its next call.
#pragma once

#include <array>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "app/sketch_session.h"
#include "haptics/devices/glove.h"
#include "modeling/metaballs/polygonise.h"
#include "render/scene.h"

namespace sb::app {

struct SketchViewHands {
  std::array<bool, haptics::kHands> tracked{};
  std::array<Eigen::Isometry3d, haptics::kHands> T_world_hand{Eigen::Isometry3d::Identity(),
                                                              Eigen::Isometry3d::Identity()};
  std::array<haptics::GloveAngles, haptics::kHands> angles_rad{};
  int active = haptics::kRightHand;
};

class SketchView {
 public:
  // The polygonised surface (model units) as the mesh drawn, scaled by unit_m; call when the
  // model changed. An empty surface draws nothing.
  void set_surface(const modeling::metaballs::IsoSurface& surface, double unit_m);

  // The scene of the tool (none: only the hands and the overlay), the hands and the overlay
  // (one line per entry, top left).
  const render::Scene& scene(const SketchTool* tool, const SketchViewHands& hands,
                             const std::vector<std::string>& overlay);

  // Draw the skeleton's joints and bones and the machine's preview (off for a frame of the
  // animation at another time than the tool's own).
  bool show_tool_state = true;
  // Draw the hands' glyphs (off where a held tool stands for them, as the rake does).
  bool show_hands = true;
  // The time the timeline widget's marker shows: a frame of the animation at another time than
  // the tool's own sets it (unset: the tool's timeline time).
  std::optional<double> timeline_s;

 private:
  render::MeshData surface_;
  std::array<render::MeshData, haptics::kHands> hands_;
  render::MeshData cursor_;
  render::MeshData preview_;
  render::Scene scene_;
};

}  // namespace sb::app
