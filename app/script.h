// Scripted sessions (docs/scripted-sessions.md): format "sculptbench-script", versions 1 and 2. A
// timeline of hand targets (pose, posture or glove angles, buttons), head pose, named tool events
// with parameters, and injected device faults, validated on load. Version 2 adds an optional
// `sketch` tool (app/sketch_session.h) that the session drives with the recognised postures.
//
// load_script() throws ScriptError (a UsageError: exit code 2) naming the file, the field (a
// JSON path), the value and what was expected. ScriptPlan turns a script into the virtual
// user's targets for the simulated workstation; it never allocates while the loop runs.
//
// Threading: load on any thread; a ScriptPlan is immutable after construction and is read from
// the haptic loop's thread.
#pragma once

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "app/command.h"
#include "app/flow_tool.h"
#include "app/rake_tool.h"
#include "app/sander_tool.h"
#include "app/sketch_session.h"
#include "haptics/sim/sim_workstation.h"
#include "render/image.h"

namespace sb::app {

inline constexpr int kScriptVersion = 2;  // the newest; 1 is still read

class ScriptError : public UsageError {
 public:
  using UsageError::UsageError;
};

struct HandKey {
  double t_s = 0.0;
  Eigen::Vector3d position_m = Eigen::Vector3d::Zero();
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();
  haptics::GloveAngles angles_rad{};
  std::string posture;  // the named posture the angles came from, or "" for explicit angles
  std::uint32_t buttons = 0;
};

struct HeadKey {
  double t_s = 0.0;
  Eigen::Vector3d position_m = Eigen::Vector3d::Zero();
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();
};

struct ScriptEvent {
  double t_s = 0.0;
  std::string name;       // "haptics.sphere", "metaballs.add", ...
  nlohmann::json params;  // interpreted by the capability that owns the name
  std::size_t index = 0;  // in the script's events array (messages name .events[index])
  std::optional<FlowToolChoice> flow_tool;  // a `flow.tool` event's validated choice
  std::optional<FlowEdit> flow_edit;  // a `flow.cut` / `.stitch` / `.paste` event's edit
};

// A stereo frame the session renders at t_s (version 2): the scene as it stands then (the
// sketch's surface, both hands, the overlay), or with timeline_s, the sketch's animation at that
// timeline time. Written as DIR/<name>.png (DIR/<name>_left.png, _right.png for separate).
struct FrameSpec {
  double t_s = 0.0;
  std::optional<double> timeline_s;
  render::OutputMode output = render::OutputMode::kSideBySide;
  int width = 480;  // one eye, pixels
  int height = 360;
  std::string name;
};

struct Script {
  std::string file;
  std::string name;
  std::uint64_t seed = 1;
  double duration_s = 0.0;
  double loop_rate_hz = 1000.0;
  std::array<std::vector<HandKey>, haptics::kHands> hands;
  std::vector<HeadKey> head;
  std::vector<ScriptEvent> events;
  std::vector<haptics::sim::SimFault> faults;
  std::optional<SketchToolSpec> sketch;  // version 2: the sketching tool runs
  std::vector<FrameSpec> frames;         // version 2: stereo frames, in time order
  std::optional<RakeToolSpec> rake;      // version 2: the clay-scraping tool runs
  std::optional<SanderToolSpec> sander;  // version 2: the sanding tool runs (not with a rake)
  std::optional<FlowToolSpec> flow;      // version 2: the surface-flow grab tool runs
};

Script load_script(const std::string& path);
Script parse_script(const nlohmann::json& j, const std::string& file);

class ScriptPlan final : public haptics::sim::UserPlan {
 public:
  explicit ScriptPlan(const Script& script);
  void targets_at(std::int64_t t_ns, haptics::sim::UserTargets& out) const noexcept override;

 private:
  std::array<std::vector<HandKey>, haptics::kHands> hands_;
  std::vector<HeadKey> head_;
};

}  // namespace sb::app
