#include "app/live_session.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <iterator>
#include <limits>
#include <memory>
#include <optional>
#include <string>

#include <glm/gtc/type_ptr.hpp>
#include <spdlog/spdlog.h>

#include "app/calibration_support.h"
#include "app/command.h"
#include "app/device_config.h"
#include "app/flow_tool.h"
#include "app/history.h"
#include "app/json_input.h"
#include "app/rake_tool.h"
#include "app/render_support.h"
#include "app/script_session.h"
#include "app/session_haptics.h"
#include "app/session_store.h"
#include "app/sketch_session.h"
#include "app/sketch_view.h"
#include "calibration/sim_procedures.h"
#include "haptics/sim/hand_postures.h"
#include "haptics/sim/sim_workstation.h"
#include "modeling/metaballs/polygonise.h"
#include "modeling/shown.h"
#include "render/glyphs.h"

namespace sb::app {
namespace mb = modeling::metaballs;
namespace sim = haptics::sim;
using haptics::HapticLoop;
using haptics::HapticLoopConfig;
using haptics::kLeftHand;
using haptics::kRightHand;
using haptics::LoopConfig;
using haptics::LoopRunner;
using haptics::SnapshotExchange;
using haptics::TickInfo;

namespace {

// Keys 1..5 in this order.
constexpr const char* kPostureKeys[] = {"open", "point", "two", "fist", "relaxed"};

// What the virtual user wants: written by the main thread between loop ticks, read by the sim's
// physics inside them, on the same thread (see the header).
class LivePlan final : public sim::UserPlan {
 public:
  LivePlan() : targets_(sim::rest_targets()) {
    for (int h = 0; h < kHands; ++h) {
      targets_.hands[h].T_world_hand.translation() = Eigen::Vector3d(
          h == kLeftHand ? -kLiveStartXM : kLiveStartXM, kLiveStartYM, kLiveStartZM);
    }
  }
  void targets_at(std::int64_t /*t_ns*/, sim::UserTargets& out) const noexcept override {
    out = targets_;
  }
  sim::UserTargets& targets() { return targets_; }

 private:
  sim::UserTargets targets_;
};

// The simulated workstation and the haptic loop on a virtual clock that the frames step (no
// calibration: the workstation's nominal frames), with the session's observer and scene slot.
struct LiveRig {
  explicit LiveRig(double loop_rate_hz)
      : config(default_device_config().sim),
        workstation(clock, config),
        loop(clock, workstation.devices(),
             HapticLoopConfig{.rate_hz = loop_rate_hz, .arm_on_start = true}),
        observer(0),  // no force rows kept: live mode writes no CSVs
        runner(clock, LoopConfig{.rate_hz = loop_rate_hz}) {
    workstation.set_plan(&plan);
    // The simulated workstation as mounted: its nominal frames are its true ones.
    const AppliedCalibration calib =
        load_calibration_for("", calibration::sim_identities(config), /*nominal_wanted=*/true);
    const Eigen::Isometry3d nominal[kHands] = {nominal_T_world_base(0), nominal_T_world_base(1)};
    apply_calibration(calib, loop, nominal, nominal_T_world_head_ref());
    loop.set_scenes(&scenes);
    loop.set_observer(&observer);
  }
  haptics::VirtualClock clock{0};
  sim::SimConfig config;
  LivePlan plan;
  sim::SimWorkstation workstation;
  HapticLoop loop;
  SnapshotExchange<HapticScene> scenes;
  SessionObserver observer;
  LoopRunner runner;
};

// Session time in step with wall time (or fixed per frame), as whole loop ticks, stopping at
// exit_after_s exactly.
class FrameClock {
 public:
  explicit FrameClock(const LiveOptions& o)
      : o_(o),
        exit_ticks_(o.exit_after_s > 0.0
                        ? std::max<std::uint64_t>(1, static_cast<std::uint64_t>(std::llround(
                                                         o.exit_after_s * o.loop_rate_hz)))
                        : 0) {}
  // The ticks this frame runs, given the ticks run so far.
  std::uint64_t ticks_for_frame(std::uint64_t done) {
    const auto now = std::chrono::steady_clock::now();
    const double dt_s =
        o_.frame_s > 0.0 ? o_.frame_s
                         : std::min(std::chrono::duration<double>(now - last_).count(), o_.max_frame_s);
    last_ = now;
    carry_ += dt_s * o_.loop_rate_hz;
    auto ticks = static_cast<std::uint64_t>(std::floor(carry_ + 1e-9));
    if (exit_ticks_ > 0) {
      ticks = std::min(ticks, exit_ticks_ - done);
    }
    carry_ -= static_cast<double>(ticks);
    return ticks;
  }
  bool done(std::uint64_t ticks) const { return exit_ticks_ > 0 && ticks >= exit_ticks_; }

 private:
  const LiveOptions& o_;
  std::uint64_t exit_ticks_;
  double carry_ = 0.0;
  std::chrono::steady_clock::time_point last_ = std::chrono::steady_clock::now();
};

// request_live_stop's flag (lock-free, so a signal handler may set it).
std::atomic<bool> g_live_stop{false};
static_assert(std::atomic<bool>::is_always_lock_free);

// The start of every frame: the hook, the window's events and input; nullopt (with the exit
// reason set) when the window was closed or a stop was requested.
std::optional<render::WindowInput> next_input(render::StereoWindow& window, const LiveFrameHook& hook,
                                              double session_s, LiveResult& result) {
  if (hook) {
    hook(window, result.frames, session_s);
  }
  window.poll_events();
  render::WindowInput in = window.take_input();
  if (window.should_close()) {
    result.exit_reason = "closed";
    return std::nullopt;
  }
  if (g_live_stop.load()) {
    result.exit_reason = "signal";
    return std::nullopt;
  }
  return in;
}

// The frames of a live session: each starts with the hook and the window's input, runs the
// loop ticks that session time advanced by, and ends drawing the scene with its overlay.
class LiveFrames {
 public:
  LiveFrames(render::StereoWindow& window, const LiveOptions& options, const LiveFrameHook& hook,
             LiveResult& result)
      : window_(window), options_(options), hook_(hook), result_(result), clock_(options) {}

  // The frame's input; nullopt (the exit reason set) when the window was closed.
  std::optional<render::WindowInput> begin() {
    std::optional<render::WindowInput> in = next_input(window_, hook_, session_s_, result_);
    fb_w_ = std::max(window_.framebuffer_width(), 1);
    fb_h_ = std::max(window_.framebuffer_height(), 1);
    return in;
  }
  int fb_w() const { return fb_w_; }
  int fb_h() const { return fb_h_; }

  // Runs the ticks this frame's session time holds; returns how many.
  template <class Tick>
  std::uint64_t advance(LoopRunner& runner, Tick& tick) {
    const std::uint64_t ticks = clock_.ticks_for_frame(result_.ticks);
    if (ticks > 0) {
      runner.run(tick, ticks);
      result_.ticks += ticks;
      session_s_ = static_cast<double>(result_.ticks) / options_.loop_rate_hz;
    }
    return ticks;
  }
  double session_s() const { return session_s_; }

  // Draws the frame (the overlay's lines kept as the result's text); true when the session has
  // run for exit_after_s.
  bool end(const render::Scene& scene, const std::vector<std::string>& lines, const ViewOptions& vo = {}) {
    result_.overlay.clear();
    for (const std::string& l : lines) {
      result_.overlay += l + "\n";
    }
    window_.draw(scene, make_views(vo, 0.5F * static_cast<float>(fb_w_) / static_cast<float>(fb_h_)));
    ++result_.frames;
    if (clock_.done(result_.ticks)) {
      result_.exit_reason = "exit-after";
      return true;
    }
    return false;
  }

 private:
  render::StereoWindow& window_;
  const LiveOptions& options_;
  const LiveFrameHook& hook_;
  LiveResult& result_;
  FrameClock clock_;
  double session_s_ = 0.0;
  int fb_w_ = 1;
  int fb_h_ = 1;
};

// The tool's output file beside the session (rake_mesh.ply, flow_mesh.ply), written on S and
// on exit. A failed write (a full disk, a folder in the file's place) is a warning on S: the
// session goes on, and the session save next to it still runs. On exit the session is saved
// first and the failure is then the run's (exit code 1, naming the file and the reason), as the
// model is safe in the session folder.
class LiveOutputs {
 public:
  using Write = std::function<nlohmann::json()>;
  LiveOutputs(std::filesystem::path dir, Write write)
      : dir_(std::move(dir)), write_(std::move(write)) {}

  // The tool's report, or nullopt after a warning.
  std::optional<nlohmann::json> write_now() {
    try {
      error_.clear();
      return write_();
    } catch (const std::runtime_error& e) {
      error_ = e.what();
    } catch (const std::invalid_argument& e) {
      error_ = e.what();
    }
    spdlog::warn("run: writing the tool's output into {} failed ({}); the session goes on",
                 dir_.string(), error_);
    return std::nullopt;
  }
  // After the save on exit: throws std::runtime_error when the last write failed.
  void check_exit_write() const {
    if (!error_.empty()) {
      throw std::runtime_error("run: writing the tool's output on exit failed (" + error_ +
                               "); the session in " + dir_.string() + " holds the model");
    }
  }

 private:
  std::filesystem::path dir_;
  Write write_;
  std::string error_;
};

// The session document of a live run and its saving (DESIGN.md, "Sessions and history"). What
// --recover loaded (nothing for a new session) is kept whole and written back with the tool's
// own parts replaced, the history's labels after the recovered ones, the clock going on from the
// saved time. Autosaves come at the interval when the history changed, S saves at once, the exit
// always saves. A failed autosave or S is a warning (the folder keeps the last good save) tried
// again an interval later; a failed exit save is a runtime failure. The folder is locked for the
// run: a second session in it is refused.
class LiveSaver {
 public:
  // The tool's parts of the document (its model, its settings) written into doc.
  using Fill = std::function<void(SessionDocument& doc)>;

  explicit LiveSaver(const LiveOptions& options)
      : dir_(recoverable(options)),
        lock_(lock(options.session_dir)),
        autosaver_(options.session_dir, options.autosave_s) {
    if (options.recover) {
      try {
        loaded_ = load_session(dir_);
      } catch (const std::invalid_argument& e) {
        throw UsageError(std::string("--recover: ") + e.what());
      }
      recovered_ = true;
    }
  }

  const SessionDocument& loaded() const { return loaded_; }
  bool recovered() const { return recovered_; }
  void set_fill(Fill fill) { fill_ = std::move(fill); }
  // The recovered document is what the folder holds: nothing to autosave until it changes.
  void started(const History& history) {
    if (recovered_) {
      autosaver_.mark_saved(history.revision(), 0.0);
    }
  }

  void tick(double session_s, const History& history) {
    if (autosaver_.due(session_s, history.revision())) {
      report(autosaver_.tick(session_s, history.revision(), document(session_s, history)),
             "autosaved", session_s);
    }
  }
  bool save_now(double session_s, const History& history) {
    return report(autosaver_.save_now(session_s, history.revision(), document(session_s, history)),
                  "saved", session_s);
  }
  void finish(double session_s, const History& history) {
    try {
      save_session(document(session_s, history), dir_);
    } catch (const std::runtime_error& e) {
      throw std::runtime_error("run: the save on exit failed (" + std::string(e.what()) + "); " +
                               dir_.string() + " holds the last save that succeeded");
    }
    ++saves_;
  }
  int saves() const { return saves_ + autosaver_.saves(); }

 private:
  // The folder, refused before the lock would create it when --recover names none.
  static std::filesystem::path recoverable(const LiveOptions& options) {
    std::error_code ec;
    if (options.recover && !std::filesystem::is_directory(options.session_dir, ec)) {
      throw UsageError("--recover: " + options.session_dir.string() +
                       ": no such folder, so no session.json to recover; expected the folder of a "
                       "saved session");
    }
    return options.session_dir;
  }
  static SessionLock lock(const std::filesystem::path& dir) {
    try {
      return SessionLock(dir);
    } catch (const std::invalid_argument& e) {
      throw UsageError(std::string("--session ") + e.what());
    }
  }
  SessionDocument document(double session_s, const History& history) const {
    SessionDocument doc = loaded_;
    doc.time_s = loaded_.time_s + session_s;
    const std::vector<std::string> labels = history.labels();
    doc.history.insert(doc.history.end(), labels.begin(), labels.end());
    if (fill_) {
      fill_(doc);
    }
    return doc;
  }
  bool report(bool saved, const char* what, double session_s) {
    if (saved) {
      spdlog::info("run: {} {} at {:.1f} s", what, dir_.string(), session_s);
    } else if (autosaver_.failures() != failures_seen_) {
      failures_seen_ = autosaver_.failures();
      spdlog::warn(
          "run: saving into {} failed ({}); the folder keeps the last good save, the "
          "session goes on and saves again later",
          dir_.string(), autosaver_.last_error());
    }
    return saved;
  }

  std::filesystem::path dir_;
  SessionLock lock_;
  Autosaver autosaver_;
  SessionDocument loaded_;
  bool recovered_ = false;
  Fill fill_;
  int saves_ = 0;
  int failures_seen_ = 0;
};

// A tool's mesh into the document, without the deleted elements the editor keeps.
void put_mesh(SessionDocument& doc, const char* name, const modeling::TriMesh& mesh) {
  modeling::TriMesh compact = mesh;
  compact.garbage_collection();
  doc.meshes[name] = std::move(compact);
}

// The keys every live tool shares: Z / Y undo and redo (undo_redo(true) undoes), S saves now,
// Esc quits (quit set). Returns whether key was one of them.
template <class UndoRedo, class Save>
bool shared_key(int key, UndoRedo&& undo_redo, Save&& save, LiveResult& result, bool& quit) {
  if (key == 'Z' || key == 'Y') {
    undo_redo(key == 'Z');
  } else if (key == 'S') {
    save();
  } else if (key == render::kKeyEscape) {
    quit = true;
    result.exit_reason = "escape";
  } else {
    return false;
  }
  return true;
}

// The haptic scene the loop reads, published every 10 ms of session time (as scripted) and at
// the next tick when asked.
class ScenePublisher {
 public:
  explicit ScenePublisher(SnapshotExchange<HapticScene>& scenes) : scenes_(scenes) {}
  void request() { requested_ = true; }
  void tick(const SceneSpec& spec, std::int64_t t_ns) {
    if (requested_ || t_ns - last_ns_ >= kPeriodNs) {
      auto s = std::make_shared<ScriptScene>(spec);
      s->published_ns = t_ns;
      scenes_.publish(std::move(s));
      last_ns_ = t_ns;
      requested_ = false;
    }
  }

 private:
  static constexpr std::int64_t kPeriodNs = 10'000'000;
  SnapshotExchange<HapticScene>& scenes_;
  bool requested_ = false;
  std::int64_t last_ns_ = -kPeriodNs;
};

// At the end of a session: the history's depths into the result, then the history emptied
// (its operations point at the tool).
template <class Tool>
void close_history(Tool& tool, History& history, LiveResult& result) {
  result.undo_depth = history.undo_depth();
  result.redo_depth = history.redo_depth();
  tool.set_history(nullptr);
  history.clear();
}

// Both hands as the observer last saw them, for the view.
SketchViewHands view_hands(const SessionObserver& observer, int active) {
  SketchViewHands hands;
  for (int h = 0; h < kHands; ++h) {
    hands.tracked[h] = observer.hand_tracked[h];
    hands.T_world_hand[h] = observer.hand_T_world[h];
    hands.angles_rad[h] = observer.hand_angles_rad[h];
  }
  hands.active = active;
  return hands;
}

// A hand target in the plane facing the viewer: the cursor (when it moved) sets x and y across
// kLiveReachXM by kLiveReachYM, the wheel moves z by kLiveDepthStepM per step.
void move_in_view_plane(const render::WindowInput& in, int fb_w, int fb_h,
                        std::optional<std::pair<double, double>>& last_cursor,
                        Eigen::Isometry3d& T_world_target) {
  auto p = T_world_target.translation();
  if (in.inside && (!last_cursor || last_cursor->first != in.cursor_x ||
                    last_cursor->second != in.cursor_y)) {
    p.x() = (in.cursor_x / fb_w - 0.5) * kLiveReachXM;
    p.y() = (0.5 - in.cursor_y / fb_h) * kLiveReachYM;
    last_cursor = std::make_pair(in.cursor_x, in.cursor_y);
  }
  p.z() = std::clamp(p.z() + in.scroll * kLiveDepthStepM, -0.2, 0.5);
}

// --tool flow: the tool and the sizes a recovered session saved under tools.flow (absent in
// sessions of other tools and of earlier versions: the defaults stay). A value that is there must
// be right: a UsageError names the file and the field.
void restore_flow_choice(const SessionDocument& doc, const std::filesystem::path& dir,
                         FlowToolKind& kind, std::array<double, kFlowToolKinds>& size_m) {
  const auto it = doc.tools.find("flow");
  if (it == doc.tools.end()) {
    return;
  }
  const std::string file = (dir / kSessionFile).string();
  const auto bad = [&](const std::string& field, const nlohmann::json& value,
                       const std::string& expected) {
    throw UsageError("--recover: " + file + ": tools.flow." + field + ": " +
                     json_excerpt(value, 40) + ": expected " + expected);
  };
  if (!it->is_object()) {
    throw UsageError("--recover: " + file + ": tools.flow: " + json_excerpt(*it, 40) +
                     ": expected an object");
  }
  std::string names;
  for (std::size_t k = 0; k < kFlowToolKinds; ++k) {
    names += std::string(k == 0                    ? ""
                         : k + 1 == kFlowToolKinds ? " or "
                                                   : ", ") +
             "\"" + flow_tool_name(static_cast<FlowToolKind>(k)) + "\"";
  }
  const auto kind_of = [&](const std::string& name) -> std::optional<FlowToolKind> {
    for (std::size_t k = 0; k < kFlowToolKinds; ++k) {
      if (name == flow_tool_name(static_cast<FlowToolKind>(k))) {
        return static_cast<FlowToolKind>(k);
      }
    }
    return std::nullopt;
  };
  if (it->contains("tool")) {
    const nlohmann::json& t = (*it)["tool"];
    const auto k = t.is_string() ? kind_of(t.get<std::string>()) : std::nullopt;
    if (!k) {
      bad("tool", t, names);
    }
    kind = *k;
  }
  if (it->contains("sizes_m")) {
    const nlohmann::json& sizes = (*it)["sizes_m"];
    if (!sizes.is_object()) {
      bad("sizes_m", sizes, "an object of sizes by tool");
    }
    for (const auto& [name, value] : sizes.items()) {
      const auto k = kind_of(name);
      if (!k) {
        bad("sizes_m." + name, value, "sizes for " + names);
      }
      const double v = value.is_number() ? value.get<double>() : -1.0;
      if (!(v >= kLiveFlowMinSizeM && v <= kLiveFlowMaxSizeM)) {
        bad("sizes_m." + name, value,
            "a size in metres from " + modeling::shown(kLiveFlowMinSizeM) + " to " +
                modeling::shown(kLiveFlowMaxSizeM));
      }
      size_m[static_cast<std::size_t>(*k)] = v;
    }
  }
}

// --tool flow: the tool a key chooses.
std::optional<FlowToolKind> flow_tool_for_key(int key) {
  switch (key) {
    case 'G': return FlowToolKind::kGrab;
    case 'E': return FlowToolKind::kEmboss;
    case 'R': return FlowToolKind::kEngrave;
    case 'B': return FlowToolKind::kBlend;
    case 'D': return FlowToolKind::kDrill;
    default: return std::nullopt;
  }
}

SketchToolSpec spec_for(const std::optional<MetaballSession>& recovered) {
  SketchToolSpec spec;
  if (recovered) {
    spec.unit_m = recovered->unit_m;
    spec.iso_level = recovered->model.iso_level;
    spec.resolution = recovered->resolution;
  }
  return spec;
}

}  // namespace

LiveResult run_live_rake(render::StereoWindow& window, const LiveOptions& options,
                         const LiveFrameHook& hook) {
  LiveRig rig(options.loop_rate_hz);
  LivePlan& plan = rig.plan;
  HapticLoop& loop = rig.loop;
  SnapshotExchange<HapticScene>& scenes = rig.scenes;
  SessionObserver& observer = rig.observer;
  LoopRunner& runner = rig.runner;

  // A buck of medium clay, a straight 5 cm rake tilted back 10 degrees, held 0.2 m apart.
  RakeToolSpec rs;
  rs.clay.box_min_m = {-0.08, -0.05, -0.06};
  rs.clay.box_max_m = {0.08, 0.0, 0.06};
  rs.clay.box_cells = 40;
  rs.rake.profile = modeling::scraping::RakeProfile::straight(0.05);
  rs.rake.grip_half_span_m = 0.1;
  rs.grip.up_in_wrist = Eigen::Vector3d(0.0, std::cos(rs.rake.rake_angle_rad),
                                        -std::sin(rs.rake.rake_angle_rad));
  rs.force.material = *modeling::scraping::find_clay("medium_oil_clay");
  rs.removal.max_edge_m = 0.004;
  rs.removal.min_edge_m = 0.0016;
  rs.removal.max_substep_m = 0.002;
  rs.geometry_rate_hz = 30.0;
  LiveSaver saver(options);
  if (const auto it = saver.loaded().meshes.find(kLiveClayMesh);
      it != saver.loaded().meshes.end()) {
    rs.clay.mesh = it->second;  // go on scraping the recovered clay
  }
  RakeTool tool(rs);
  History history;
  tool.set_history(&history);
  saver.set_fill([&](SessionDocument& doc) {
    put_mesh(doc, kLiveClayMesh, tool.mesh());
    doc.tools["rake"] = {{"material", std::string(rs.force.material.name)},
                         {"width_m", rs.rake.width_m()}};
  });
  saver.started(history);

  SceneSpec spec;
  ScenePublisher publisher(scenes);
  auto tick = [&](const TickInfo& info) {
    publisher.tick(spec, info.start_ns);
    loop.tick(info);
    if (tool.step(info.start_ns, observer.hand_tracked[kLeftHand] && observer.hand_tracked[kRightHand],
                  observer.hand_T_world[kLeftHand], observer.hand_T_world[kRightHand],
                            0.5 * (observer.hand_velocity_m_per_s[kLeftHand] +
                                   observer.hand_velocity_m_per_s[kRightHand]))) {
      spec.rake = tool.snapshot();
      publisher.request();
    }
    return true;
  };

  // Both hands closed on the handles, the blade above the clay's far end.
  sim::PostureShape fist;
  sim::named_posture("fist", fist);
  for (int h = 0; h < kHands; ++h) {
    plan.targets().hands[h].angles_rad = sim::posture_angles(fist);
  }
  double centre_x = 0.0, depth_z = kLiveRakeFarZM, height_y = 0.03, tilt = 0.0;
  auto place_hands = [&] {
    for (int h = 0; h < kHands; ++h) {
      const double side = h == kLeftHand ? -1.0 : 1.0;
      plan.targets().hands[h].T_world_hand.translation() =
          Eigen::Vector3d(centre_x + side * rs.rake.grip_half_span_m, height_y + side * tilt, depth_z);
    }
  };
  place_hands();

  LiveResult result;
  SketchView view;  // hands and overlay; the clay and the rake are added below
  view.show_hands = false;
  render::MeshData clay;
  render::MeshData rake_glyph;
  std::uint64_t drawn_revision = ~std::uint64_t{0};
  std::optional<std::pair<double, double>> last_cursor;
  LiveFrames frames(window, options, hook, result);
  LiveOutputs outputs(options.session_dir, [&] { return tool.write_outputs(options.session_dir); });
  auto save_now = [&] {
    outputs.write_now();
    saver.save_now(frames.session_s(), history);
  };
  auto undo_redo = [&](bool undo) {
    tool.finish();  // an open stroke becomes an operation first
    undo ? history.undo() : history.redo();
    spec.rake = tool.snapshot();
    publisher.request();
  };

  for (;;) {
    const std::optional<render::WindowInput> input = frames.begin();
    if (!input) {
      break;
    }
    const render::WindowInput& in = *input;
    bool quit = false;
    for (const int key : in.keys_pressed) {
      if (key == 'Q' || key == 'E') {
        tilt += key == 'Q' ? kLiveRakeTiltStepM : -kLiveRakeTiltStepM;
      } else {
        shared_key(key, undo_redo, save_now, result, quit);
      }
    }
    if (quit) {
      break;
    }
    const int fb_w = frames.fb_w();
    const int fb_h = frames.fb_h();
    if (in.inside && (!last_cursor || last_cursor->first != in.cursor_x ||
                      last_cursor->second != in.cursor_y)) {
      centre_x = (in.cursor_x / fb_w - 0.5) * kLiveRakeReachXM;
      depth_z = kLiveRakeFarZM + std::clamp(in.cursor_y / fb_h, 0.0, 1.0) * (kLiveRakeNearZM - kLiveRakeFarZM);
      last_cursor = std::make_pair(in.cursor_x, in.cursor_y);
    }
    height_y = std::clamp(height_y + in.scroll * kLiveRakeHeightStepM, -0.08, 0.12);
    place_hands();
    frames.advance(runner, tick);
    saver.tick(frames.session_s(), history);

    // The frame: the clay (converted again only when it changed), the rake where the hands hold
    // it, and the overlay.
    const std::uint64_t revision = tool.snapshot() ? static_cast<std::uint64_t>(tool.snapshot()->published_ns) : 0;
    if (revision != drawn_revision) {
      clay = to_render_mesh(tool.mesh());
      render::mark_changed(clay);
      drawn_revision = revision;
    }
    SketchViewHands hands;
    char line[160];
    std::snprintf(line, sizeof line, "rake: height %.0f mm  tilt %.0f mm  strokes %zu  undo %zu  redo %zu",
                  height_y * 1e3, tilt * 1e3, history.undo_depth() + history.redo_depth(),
                  history.undo_depth(), history.redo_depth());
    char forces[128];
    std::snprintf(forces, sizeof forces,
                  "hands feel  left %.1f N  right %.1f N  (at most %.1f, %.1f)",
                  observer.last_force_n[kLeftHand], observer.last_force_n[kRightHand],
                  observer.max_force_n[kLeftHand], observer.max_force_n[kRightHand]);
    const std::vector<std::string> lines = {
        line, forces, "mouse: move and pull (down = toward you)  wheel: height",
        "Q/E: tilt  Z/Y: undo/redo  S: write the clay  Esc: quit"};
    render::Scene scene = view.scene(nullptr, hands, lines);
    scene.meshes.push_back({&clay, glm::mat4(1.0F), {}});
    Eigen::Isometry3d T_blade = Eigen::Isometry3d::Identity();
    if (modeling::scraping::blade_pose_from_wrists(observer.hand_T_world[kLeftHand],
                                                   observer.hand_T_world[kRightHand], rs.grip,
                                                   T_blade)) {
      rake_glyph = rake_glyph_mesh(T_blade, rs.rake.width_m(), rs.rake.height_m);
      render::mark_changed(rake_glyph);
      scene.meshes.push_back({&rake_glyph, glm::mat4(1.0F), {}});
    }
    ViewOptions vo;
    vo.head = glm::vec3(0.0F, 0.35F, 0.45F);  // over the bench, looking down at the clay
    if (frames.end(scene, lines, vo)) {
      break;
    }
  }

  tool.finish();
  const nlohmann::json clay_report = outputs.write_now().value_or(nlohmann::json::object());
  saver.finish(frames.session_s(), history);
  outputs.check_exit_write();
  result.saves = saver.saves();
  result.session_s = frames.session_s();
  result.rake_strokes = static_cast<int>(history.undo_depth() + history.redo_depth());
  result.removed_m3 = clay_report.value("removed_m3", 0.0);
  result.state = "rake";
  close_history(tool, history, result);
  return result;
}

LiveResult run_live_flow(render::StereoWindow& window, const LiveOptions& options,
                         const LiveFrameHook& hook) {
  LiveRig rig(options.loop_rate_hz);
  LivePlan& plan = rig.plan;
  HapticLoop& loop = rig.loop;
  SnapshotExchange<HapticScene>& scenes = rig.scenes;
  SessionObserver& observer = rig.observer;
  LoopRunner& runner = rig.runner;

  // The surface: the file asked for, or a sphere in front of the user at the sketching height.
  FlowToolSpec fs;
  fs.hand = kRightHand;
  fs.sphere_centre_m = {0.0, 0.05, 0.0};
  fs.sphere_radius_m = 0.08;
  fs.sphere_subdivisions = 5;
  fs.mesh_path = options.mesh_path.string();
  if (!fs.mesh_path.empty() && !std::filesystem::is_regular_file(options.mesh_path)) {
    throw UsageError("--mesh " + fs.mesh_path + ": no such file, expected a mesh (OBJ, PLY, STL, OFF, OM)");
  }
  LiveSaver saver(options);
  if (const auto it = saver.loaded().meshes.find(kLiveFlowMesh);
      it != saver.loaded().meshes.end()) {
    if (!fs.mesh_path.empty()) {
      throw UsageError("--mesh " + fs.mesh_path +
                       " with --recover: the recovered session already "
                       "holds the surface; expected one or the other");
    }
    fs.mesh = it->second;  // go on editing the recovered surface
  }
  std::optional<FlowTool> made;
  try {
    made.emplace(fs);
  } catch (const std::invalid_argument& e) {
    throw UsageError("--mesh " + fs.mesh_path + ": " + e.what());
  }
  FlowTool& tool = *made;
  History history;
  tool.set_history(&history);
  // The tool and each tool's size (header): the grab's spread, the strokes' blob radius, the
  // blended sphere's and the drilled cylinder's radius; a recovered session's, as it saved them.
  FlowToolKind kind = FlowToolKind::kGrab;
  std::array<double, kFlowToolKinds> size_m{0.05, 0.008, 0.008, 0.02, 0.01};
  if (saver.recovered()) {
    restore_flow_choice(saver.loaded(), options.session_dir, kind, size_m);
  }
  saver.set_fill([&](SessionDocument& doc) {
    put_mesh(doc, kLiveFlowMesh, tool.mesh());
    nlohmann::json sizes = nlohmann::json::object();
    for (std::size_t k = 0; k < kFlowToolKinds; ++k) {
      sizes[flow_tool_name(static_cast<FlowToolKind>(k))] = size_m[k];
    }
    doc.tools["flow"] = {{"hand", haptics::hand_name(tool.hand())},
                         {"tool", flow_tool_name(kind)},
                         {"sizes_m", sizes}};
  });
  saver.started(history);

  SceneSpec spec;
  spec.flow = tool.snapshot();
  ScenePublisher publisher(scenes);
  auto tick = [&](const TickInfo& info) {
    publisher.tick(spec, info.start_ns);
    loop.tick(info);
    const int h = tool.hand();
    const bool closed = observer.recognizers[h].current().posture == haptics::Posture::kFist;
    if (tool.step(info.start_ns, observer.hand_tracked[h], closed, observer.hand_position_m[h])) {
      spec.flow = tool.snapshot();
      publisher.request();
    }
    return true;
  };

  // The right hand pointing, in front of the sphere; the left one at rest.
  auto set_posture = [&](const char* name) {
    sim::PostureShape shape;
    if (sim::named_posture(name, shape)) {
      plan.targets().hands[fs.hand].angles_rad = sim::posture_angles(shape);
    }
  };
  set_posture("point");
  auto& target = plan.targets().hands[fs.hand].T_world_hand;
  target.translation() = Eigen::Vector3d(0.0, 0.05, 0.15);
  bool button_fist = false;

  auto choose = [&](FlowToolKind k) {
    FlowToolChoice c;
    c.kind = k;
    const double size = size_m[static_cast<std::size_t>(k)];
    if (k == FlowToolKind::kGrab) {
      c.grab_radius_m = size;
    } else if (k == FlowToolKind::kEmboss || k == FlowToolKind::kEngrave) {
      c.stroke.radius_m = size;
    } else if (k == FlowToolKind::kBlend) {
      c.primitive.kind = modeling::flow::ImplicitPrimitive::Kind::kSphere;
      c.primitive.radius_m = size;
    } else {
      c.primitive.kind = modeling::flow::ImplicitPrimitive::Kind::kCylinder;
      c.primitive.axis = Eigen::Vector3d::UnitZ();  // along the view: from the hand away
      c.primitive.radius_m = size;
      c.primitive.half_length_m = 0.15;
      c.offset_m = Eigen::Vector3d(0.0, 0.0, -c.primitive.half_length_m);
    }
    if (k != FlowToolKind::kGrab) {
      c.speed_m_per_s = 0.04;  // the surface moves at 4 cm/s toward the stroke or primitive
    }
    tool.set_tool(c);  // finishes (and records) what the current tool was doing
    kind = k;
    spec.flow = tool.snapshot();
    publisher.request();
  };
  choose(kind);  // the grab with its default spread, or what the recovered session chose

  LiveResult result;
  SketchView view;  // the hands and the overlay; the surface is added below
  // The surface's render copy takes only what the edits wrote (the editor's touch log).
  RenderMeshSync surface;
  modeling::flow::MeshEditor::TouchLog touched;
  tool.set_touch_log(&touched);
  bool drawn_once = false;
  std::optional<std::pair<double, double>> last_cursor;
  LiveFrames frames(window, options, hook, result);
  LiveOutputs outputs(options.session_dir, [&] { return tool.write_outputs(options.session_dir); });
  auto save_now = [&] {
    outputs.write_now();
    saver.save_now(frames.session_s(), history);
  };
  auto undo_redo = [&](bool undo) {
    tool.finish();  // an engaged grab, a stroke or a primitive becomes an operation first
    undo ? history.undo() : history.redo();
    spec.flow = tool.snapshot();
    publisher.request();
  };
  const auto& mesh = tool.mesh();

  for (;;) {
    const std::optional<render::WindowInput> input = frames.begin();
    if (!input) {
      break;
    }
    const render::WindowInput& in = *input;
    bool quit = false;
    for (const int key : in.keys_pressed) {
      if (key >= '1' && key <= '5') {
        set_posture(kPostureKeys[key - '1']);
      } else if (const auto k = flow_tool_for_key(key)) {
        choose(*k);
      } else if (key == '[' || key == ']') {
        double& size = size_m[static_cast<std::size_t>(kind)];
        size = std::clamp(key == ']' ? size * kLiveFlowSizeStep : size / kLiveFlowSizeStep,
                          kLiveFlowMinSizeM, kLiveFlowMaxSizeM);
        choose(kind);
      } else {
        shared_key(key, undo_redo, save_now, result, quit);
      }
    }
    if (quit) {
      break;
    }
    // The left button closes the hand while it is held.
    if (in.buttons_down[0] != button_fist) {
      button_fist = in.buttons_down[0];
      set_posture(button_fist ? "fist" : "point");
    }
    move_in_view_plane(in, frames.fb_w(), frames.fb_h(), last_cursor, target);
    frames.advance(runner, tick);
    saver.tick(frames.session_s(), history);

    // The frame: the surface (what the edits since the last frame wrote, undo and redo
    // included), both hands, the overlay.
    if (!drawn_once) {
      surface.rebuild(mesh);
      drawn_once = true;
    } else if (!touched.vertices.empty() || !touched.faces.empty() ||
               mesh.n_vertices() != surface.data().vertex_count() ||
               3 * mesh.n_faces() != surface.data().indices.size()) {
      surface.update(mesh, touched.vertices, touched.faces);
    }
    touched.clear();
    // How far the hand is from the surface (its nearest vertex), so that a user can tell when
    // closing it will grab.
    const Eigen::Vector3d hand = observer.hand_position_m[fs.hand];
    const std::optional<double> nearest = tool.nearest_vertex_distance_m(hand, kLiveFlowNearM);
    char away[48];
    if (nearest) {
      std::snprintf(away, sizeof away, "%.0f mm", *nearest * 1e3);
    } else {
      std::snprintf(away, sizeof away, "over %.0f mm", kLiveFlowNearM * 1e3);
    }
    const bool engaged = tool.snapshot() && tool.snapshot()->grab.engaged;
    const bool drawing = tool.snapshot() && tool.snapshot()->contact.count > 0;
    const SketchViewHands hands = view_hands(observer, fs.hand);
    const char* doing = tool.flowing() ? "flowing"
                        : engaged      ? "pulling"
                        : drawing      ? "drawing"
                        : button_fist  ? "closed"
                                       : "open";
    char line[160];
    std::snprintf(line, sizeof line, "flow %s %.0f mm: %s  surface %s away  undo %zu  redo %zu",
                  flow_tool_name(kind), size_m[static_cast<std::size_t>(kind)] * 1e3, doing,
                  away, history.undo_depth(), history.redo_depth());
    char forces[96];
    std::snprintf(forces, sizeof forces, "hand feels %.1f N (largest so far %.1f N)",
                  tool.snapshot() ? tool.snapshot()->force_at(hand, observer.hand_velocity_m_per_s[fs.hand]).norm() : 0.0,
                  observer.max_force_n[fs.hand]);
    const std::vector<std::string> lines = {
        line, forces, "G grab  E emboss  R engrave  B blend  D drill  [ ] size",
        "mouse, wheel: move  left button: close  Z/Y: undo/redo  S: save"};
    render::Scene scene = view.scene(nullptr, hands, lines);
    scene.meshes.push_back({&surface.data(), glm::mat4(1.0F), {}});
    if (frames.end(scene, lines)) {
      break;
    }
  }

  tool.set_touch_log(nullptr);
  tool.finish();
  outputs.write_now();
  saver.finish(frames.session_s(), history);
  outputs.check_exit_write();
  result.saves = saver.saves();
  result.session_s = frames.session_s();
  result.flow_operations = static_cast<int>(history.undo_depth() + history.redo_depth());
  result.state = "flow";
  close_history(tool, history, result);
  return result;
}

void request_live_stop() noexcept {
  g_live_stop.store(true);
}
void clear_live_stop() noexcept {
  g_live_stop.store(false);
}

LiveResult run_live(render::StereoWindow& window, const LiveOptions& options,
                    const LiveFrameHook& hook) {
  if (!(options.autosave_s > 0.0) || !std::isfinite(options.autosave_s)) {
    throw UsageError("--autosave-s " + modeling::shown(options.autosave_s) +
                     ": expected a number of seconds > 0");
  }
  if (!(options.exit_after_s >= 0.0) || !std::isfinite(options.exit_after_s)) {
    throw UsageError("--exit-after " + modeling::shown(options.exit_after_s) +
                     ": expected a number of seconds >= 0 (0: until Esc)");
  }
  if (!(options.loop_rate_hz > 0.0) || options.frame_s < 0.0 || !(options.max_frame_s > 0.0)) {
    throw UsageError("live mode: loop_rate_hz and max_frame_s must be > 0, frame_s >= 0");
  }

  if (options.tool == "rake") {
    return run_live_rake(window, options, hook);
  }
  if (options.tool == "flow") {
    return run_live_flow(window, options, hook);
  }
  if (options.tool != "sketch") {
    throw UsageError("--tool " + options.tool + ": expected sketch, rake or flow");
  }
  LiveSaver saver(options);
  std::optional<MetaballSession> recovered = saver.loaded().metaballs;
  if (saver.recovered() && !recovered) {
    spdlog::info(
        "run: {} holds no metaball model; sketching starts with none (the rest of the "
        "session is kept)",
        options.session_dir.string());
  }

  // The simulated workstation and the haptic loop, on the virtual clock the frames step.
  LiveRig rig(options.loop_rate_hz);
  LivePlan& plan = rig.plan;
  HapticLoop& loop = rig.loop;
  SnapshotExchange<HapticScene>& scenes = rig.scenes;
  SessionObserver& observer = rig.observer;
  LoopRunner& runner = rig.runner;

  // The document: the sketch tool's session, its one history, the saver.
  SketchTool tool(spec_for(recovered));
  if (recovered) {
    tool.restore(*recovered);
  }
  History history;
  tool.set_history(&history);
  LiveResult result;
  saver.set_fill([&](SessionDocument& doc) {
    doc.metaballs = tool.session();
    doc.tools["sketch"] = {{"unit_m", tool.session().unit_m},
                           {"iso_level", tool.session().model.iso_level},
                           {"resolution", tool.session().resolution}};
  });
  saver.started(history);

  SceneSpec spec;
  sketch::SketchInput sketch_in;
  ScenePublisher publisher(scenes);  // and at the next tick after a transition fired
  auto tick = [&](const TickInfo& info) {
    publisher.tick(spec, info.start_ns);
    loop.tick(info);
    fill_sketch_input(observer, sketch_in);
    tool.step(info.start_ns, sketch_in);
    spec.sketch_force = tool.output().forces;
    if (tool.output().fired_row >= 0) {
      publisher.request();
    }
    return true;
  };

  // The view: the sketch surface (re-polygonised incrementally when the model changed), both
  // hands, the overlay.
  mb::PolygoniseOptions po;
  po.resolution = tool.session().resolution;
  mb::Polygoniser polygoniser(po);
  SketchView view;
  std::uint64_t drawn_revision = ~std::uint64_t{0};
  int active = kRightHand;
  std::array<std::string, kHands> requested{"relaxed", "relaxed"};
  std::optional<std::pair<double, double>> last_cursor;

  using WallClock = std::chrono::steady_clock;
  auto rate_since = WallClock::now();
  std::uint64_t rate_ticks = 0;
  double loop_rate_hz = 0.0;
  LiveFrames frames(window, options, hook, result);

  auto set_posture = [&](int hand, const char* name) {
    sim::PostureShape shape;
    if (sim::named_posture(name, shape)) {
      plan.targets().hands[hand].angles_rad = sim::posture_angles(shape);
      requested[hand] = name;
    }
  };

  auto undo_redo = [&](bool undo) { undo ? history.undo() : history.redo(); };
  auto save_now = [&] { saver.save_now(frames.session_s(), history); };

  for (;;) {
    const std::optional<render::WindowInput> input = frames.begin();
    if (!input) {
      break;
    }
    const render::WindowInput& in = *input;
    bool quit = false;
    for (const int key : in.keys_pressed) {
      if (key >= '1' && key <= '5') {
        set_posture(active, kPostureKeys[key - '1']);
      } else if (key == render::kKeyTab) {
        active = active == kRightHand ? kLeftHand : kRightHand;
        last_cursor.reset();  // the new hand stays put until the mouse moves
      } else {
        shared_key(key, undo_redo, save_now, result, quit);
      }
    }
    if (quit) {
      break;
    }
    move_in_view_plane(in, frames.fb_w(), frames.fb_h(), last_cursor,
                       plan.targets().hands[active].T_world_hand);

    // Session time: in step with wall time (or fixed per frame), as whole loop ticks.
    const auto now = WallClock::now();
    rate_ticks += frames.advance(runner, tick);
    const double session_s = frames.session_s();
    const double rate_window_s = std::chrono::duration<double>(now - rate_since).count();
    if (rate_window_s >= 0.5) {
      loop_rate_hz = static_cast<double>(rate_ticks) / rate_window_s;
      rate_ticks = 0;
      rate_since = now;
    }

    saver.tick(session_s, history);

    // The frame.
    if (tool.model_revision() != drawn_revision) {
      const mb::FieldModel model = tool.current_model();
      if (model.primitive_count() > 0) {
        view.set_surface(polygoniser.update(model), tool.session().unit_m);
      } else {
        polygoniser.reset();
        view.set_surface({}, tool.session().unit_m);
      }
      drawn_revision = tool.model_revision();
    }
    const SketchViewHands hands = view_hands(observer, active);
    char rate_text[64];
    std::snprintf(rate_text, sizeof rate_text, "haptic loop %.0f Hz", loop_rate_hz);
    const std::vector<std::string> lines = {
        std::string("sketch: ") + tool.machine().state_name() + "   active: " +
            haptics::hand_name(active),
        std::string("right: ") + haptics::posture_name(observer.recognizers[kRightHand].current().posture) +
            " (key " + requested[kRightHand] + ")   left: " +
            haptics::posture_name(observer.recognizers[kLeftHand].current().posture) + " (key " +
            requested[kLeftHand] + ")",
        std::string(rate_text) + "   balls " + std::to_string(tool.session().model.balls.size()) +
            "  lines " + std::to_string(tool.session().model.lines.size()) + "  undo " +
            std::to_string(history.undo_depth()) + "  redo " +
            std::to_string(history.redo_depth()),
    };
    if (frames.end(view.scene(&tool, hands, lines), lines)) {
      break;
    }
  }

  const double session_s = frames.session_s();
  saver.finish(session_s, history);
  result.saves = saver.saves();
  close_history(tool, history, result);
  result.session_s = session_s;
  result.metaballs = tool.session().model.balls.size();
  result.metalines = tool.session().model.lines.size();
  result.state = tool.machine().state_name();
  return result;
}

}  // namespace sb::app
