#include "app/script_session.h"

#include <cerrno>
#include <cinttypes>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <utility>

#include <glm/gtc/type_ptr.hpp>

#include "app/calibration_support.h"
#include "app/device_config.h"
#include "app/json_input.h"
#include "app/render_support.h"
#include "app/script_frames.h"
#include "app/session_haptics.h"
#include "app/sketch_view.h"
#include "calibration/sim_procedures.h"
#include "haptics/haptic_loop.h"
#include "haptics/posture.h"
#include "haptics/recording/recording.h"
#include "haptics/render/proxy.h"
#include "modeling/metaballs/polygonise.h"
#include "modeling/shown.h"
#include "render/glyphs.h"

namespace sb::app {
namespace fs = std::filesystem;
using namespace sb::haptics;
namespace mb = modeling::metaballs;

namespace {

// A CSV field (RFC 4180): quoted, its quotes doubled, when it holds a comma, a quote or a line
// break (the events' parameters are JSON, full of both).
std::string csv_field(const std::string& text) {
  if (text.find_first_of(",\"\r\n") == std::string::npos) {
    return text;
  }
  std::string out = "\"";
  for (const char c : text) {
    out += c;
    if (c == '"') {
      out += '"';
    }
  }
  return out + "\"";
}

// "<file>: .events[i].params.<key>", as the script's other fields are named in messages.
std::string param_path(const ScriptEvent& e, const char* key, const std::string& file) {
  return file + ": .events[" + std::to_string(e.index) + "].params." + key;
}

Eigen::Vector3d vec3_param(const ScriptEvent& e, const char* key, const Eigen::Vector3d& dflt,
                           const std::string& file) {
  if (!e.params.contains(key)) {
    return dflt;
  }
  const auto& v = e.params[key];
  if (!v.is_array() || v.size() != 3 || !v[0].is_number() || !v[1].is_number() || !v[2].is_number()) {
    throw ScriptError(param_path(e, key, file) + ": " + json_excerpt(v) +
                      ": expected an array of 3 numbers (metres)");
  }
  return {v[0].get<double>(), v[1].get<double>(), v[2].get<double>()};
}

double num_param(const ScriptEvent& e, const char* key, double dflt, double lo, double hi,
                 const std::string& file) {
  if (!e.params.contains(key)) {
    return dflt;
  }
  const auto& v = e.params[key];
  if (!v.is_number() || v.get<double>() < lo || v.get<double>() > hi) {
    throw ScriptError(param_path(e, key, file) + ": " + json_excerpt(v) +
                      ": expected a number within [" + modeling::shown(lo) + ", " +
                      modeling::shown(hi) + "] (" + e.name + ")");
  }
  return v.get<double>();
}

int hand_param(const ScriptEvent& e, const std::string& file) {
  const nlohmann::json h = e.params.value("hand", nlohmann::json("both"));
  if (h == "left") {
    return kLeftHand;
  }
  if (h == "right") {
    return kRightHand;
  }
  if (h == "both") {
    return -1;
  }
  throw ScriptError(param_path(e, "hand", file) + ": " + json_excerpt(h) +
                    ": expected \"left\", \"right\" or \"both\"");
}

// Applies a haptics.* event to the scene; false for events of other capabilities.
bool apply_event(const ScriptEvent& e, SceneSpec& spec, HapticLoop& loop, const std::string& file) {
  if (e.name == "haptics.sphere") {
    spec.sphere = true;
    spec.surface.center_m = vec3_param(e, "center_m", {0.2, 0.0, 0.2}, file);
    spec.surface.radius_m = num_param(e, "radius_m", 0.08, 0.005, 1.0, file);
    spec.coupling.stiffness_n_per_m = num_param(e, "stiffness_n_per_m", 800.0, 0.0, 5000.0, file);
    spec.coupling.damping_n_s_per_m = num_param(e, "damping_n_s_per_m", 2.0, 0.0, 100.0, file);
    spec.coupling.max_force_n = num_param(e, "max_force_n", 40.0, 0.0, 250.0, file);
    spec.friction.static_friction = num_param(e, "static_friction", 0.0, 0.0, 2.0, file);
    spec.friction.dynamic_friction =
        num_param(e, "dynamic_friction", spec.friction.static_friction * 0.7, 0.0, 2.0, file);
    const double pull = num_param(e, "finger_pull_n", 0.0, 0.0, 10.0, file);
    spec.finger_pull_n = {pull, pull};
    return true;
  }
  if (e.name == "haptics.clear") {
    spec = SceneSpec{};
    return true;
  }
  if (e.name == "haptics.attractor") {
    const int h = hand_param(e, file);
    for (int i = 0; i < kHands; ++i) {
      if (h < 0 || h == i) {
        spec.attract[i] = true;
        spec.attractors[i].target_m = vec3_param(e, "target_m", {0.0, 0.0, 0.2}, file);
        spec.attractors[i].stiffness_n_per_m = num_param(e, "stiffness_n_per_m", 200.0, 0.0, 5000.0, file);
        spec.attractors[i].capture_radius_m = num_param(e, "capture_radius_m", 0.05, 0.001, 1.0, file);
        spec.attractors[i].max_force_n = num_param(e, "max_force_n", 10.0, 0.0, 80.0, file);
      }
    }
    return true;
  }
  if (e.name == "haptics.arm") {
    loop.request_arm(hand_param(e, file));
    return true;
  }
  return false;
}

std::string g17(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

// A text output written as it is made, not held whole (a long session's CSVs come to hundreds
// of megabytes): a temporary file beside the target, renamed into place by commit(); removed
// when it is not committed. Throws std::runtime_error when the file cannot be written.
class OutputFile {
 public:
  explicit OutputFile(fs::path path)
      : path_(std::move(path)),
        tmp_(path_.string() + ".tmp"),
        f_(tmp_, std::ios::binary | std::ios::trunc) {
    if (!f_) {
      throw std::runtime_error(tmp_.string() + ": cannot write");
    }
  }
  OutputFile(const OutputFile&) = delete;
  OutputFile& operator=(const OutputFile&) = delete;
  ~OutputFile() {
    if (!committed_) {
      f_.close();
      std::error_code ec;
      fs::remove(tmp_, ec);
    }
  }
  OutputFile& operator+=(std::string_view text) {
    f_.write(text.data(), static_cast<std::streamsize>(text.size()));
    return *this;
  }
  void commit() {
    f_.close();
    if (f_.fail()) {  // removed by the destructor
      throw std::runtime_error(tmp_.string() + ": cannot write (" + std::strerror(errno) + ")");
    }
    fs::rename(tmp_, path_);
    committed_ = true;
  }

 private:
  fs::path path_, tmp_;
  std::ofstream f_;
  bool committed_ = false;
};

void write_file(const fs::path& path, const std::string& text) {
  OutputFile f(path);
  f += text;
  f.commit();
}

// The recorded samples as CSVs, decoded one record at a time.
void write_samples(const recording::RecordingSession& rec, const fs::path& dir) {
  OutputFile tr(dir / "samples_trackers.csv");
  tr += "t_ns,device,sample_t_ns,sequence,valid,x_m,y_m,z_m,qw,qx,qy,qz\n";
  OutputFile gl(dir / "samples_gloves.csv");
  gl += "t_ns,device,sample_t_ns,sequence,valid";
  for (int j = 0; j < kGloveAngles; ++j) {
    gl += std::string(",") + glove_joint_name(j) + "_rad";
  }
  gl += "\n";
  OutputFile bt(dir / "samples_buttons.csv");
  bt += "t_ns,device,sample_t_ns,sequence,valid,pressed\n";
  rec.for_each([&](const recording::Record& r) {
    const std::string head = std::to_string(r.t_ns) + "," + recording::slot_name(r.slot) + ",";
    if (r.type == recording::RecordType::kTracker) {
      const auto& s = r.tracker;
      const Eigen::Quaterniond q(s.T_ref_tracker.linear());
      const auto& p = s.T_ref_tracker.translation();
      tr += head + std::to_string(s.t_ns) + "," + std::to_string(s.sequence) + "," +
            (s.valid ? "1" : "0") + "," + g17(p.x()) + "," + g17(p.y()) + "," + g17(p.z()) + "," +
            g17(q.w()) + "," + g17(q.x()) + "," + g17(q.y()) + "," + g17(q.z()) + "\n";
    } else if (r.type == recording::RecordType::kGlove) {
      gl += head + std::to_string(r.glove.t_ns) + "," + std::to_string(r.glove.sequence) + "," +
            (r.glove.valid ? "1" : "0");
      for (double a : r.glove.angles_rad) {
        gl += "," + g17(a);
      }
      gl += "\n";
    } else if (r.type == recording::RecordType::kButtons) {
      bt += head + std::to_string(r.buttons.t_ns) + "," + std::to_string(r.buttons.sequence) +
            "," + (r.buttons.valid ? "1" : "0") + "," + std::to_string(r.buttons.pressed) + "\n";
    }
  });
  tr.commit();
  gl.commit();
  bt.commit();
}

Eigen::Isometry3d pose(const Eigen::Vector3d& t, double yaw_rad) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitY()).toRotationMatrix();
  T.translation() = t;
  return T;
}

}  // namespace

Eigen::Isometry3d nominal_T_world_base(int hand) {
  return pose({hand == kLeftHand ? -0.2 : 0.2, 0.3, 0.55}, M_PI);
}

Eigen::Isometry3d nominal_T_world_head_ref() { return pose({0.0, 1.2, -0.3}, 0.0); }

ScriptRunResult run_script(const Script& script, const ScriptRunOptions& options) {
  std::error_code ec;
  fs::create_directories(options.out_dir, ec);
  if (ec || !fs::is_directory(options.out_dir)) {
    throw UsageError("--out " + options.out_dir + ": cannot create the folder");
  }
  const fs::path dir(options.out_dir);
  VirtualClock clock(0);
  sim::SimConfig config =
      options.devices_path.empty() ? default_device_config().sim : load_device_config(options.devices_path).sim;
  config.seed = script.seed;
  config.faults = script.faults;
  const ScriptPlan plan(script);

  std::unique_ptr<sim::SimWorkstation> sim;
  std::unique_ptr<recording::RecordingSession> recorder;
  std::unique_ptr<recording::ReplaySession> replay;
  WorkstationDevices devices;
  const auto ticks = static_cast<std::uint64_t>(std::llround(script.duration_s * script.loop_rate_hz));
  if (options.replay_path.empty()) {
    // The virtual user starts at the script's first key frames, not at rest elsewhere (the head
    // would leap there faster than any tracker sample is plausible).
    sim = std::make_unique<sim::SimWorkstation>(clock, config, &plan);
    // Room for every sample and force of the session (about 300 bytes per millisecond).
    const auto capacity = static_cast<std::size_t>(script.duration_s * 2000.0 * 700.0) + (1 << 20);
    recorder = std::make_unique<recording::RecordingSession>(clock, sim->devices(), capacity);
    devices = recorder->devices();
  } else {
    recording::Recording rec;
    try {
      rec = recording::load_recording(options.replay_path);
    } catch (const std::invalid_argument& e) {
      throw UsageError(e.what());
    }
    replay = std::make_unique<recording::ReplaySession>(clock, std::move(rec));
    devices = replay->devices();
  }

  HapticLoop loop(clock, devices, HapticLoopConfig{.rate_hz = script.loop_rate_hz});
  const AppliedCalibration calib =
      load_calibration_for(options.calibration_path, calibration::sim_identities(config), options.nominal);
  const Eigen::Isometry3d nominal[kHands] = {nominal_T_world_base(0), nominal_T_world_base(1)};
  apply_calibration(calib, loop, nominal, nominal_T_world_head_ref());
  SnapshotExchange<HapticScene> scenes;
  loop.set_scenes(&scenes);
  SessionObserver observer(static_cast<std::size_t>(ticks));
  loop.set_observer(&observer);

  SceneSpec spec;
  std::optional<SketchTool> sketch_tool;
  if (script.sketch) {
    try {
      sketch_tool.emplace(*script.sketch);
    } catch (const std::invalid_argument& e) {
      throw ScriptError(script.file + ": .sketch: " + e.what());
    }
  }
  std::optional<RakeTool> rake_tool;
  if (script.rake) {
    try {
      rake_tool.emplace(*script.rake);
    } catch (const std::invalid_argument& e) {
      throw ScriptError(script.file + ": .rake: " + e.what());
    }
  }
  std::optional<SanderTool> sander_tool;
  if (script.sander) {
    try {
      sander_tool.emplace(*script.sander);
    } catch (const std::invalid_argument& e) {
      throw ScriptError(script.file + ": .sander: " + e.what());
    }
  }
  std::optional<FlowTool> flow_tool;
  if (script.flow) {
    try {
      flow_tool.emplace(*script.flow);
    } catch (const std::invalid_argument& e) {
      throw ScriptError(script.file + ": .flow: " + e.what());
    }
    spec.flow = flow_tool->snapshot();
  }
  // The session's one history: every tool's operations, undone and redone by the script's
  // session.undo and session.redo events.
  History history;
  if (sketch_tool) {
    sketch_tool->set_history(&history);
  }
  if (rake_tool) {
    rake_tool->set_history(&history);
  }
  if (sander_tool) {
    sander_tool->set_history(&history);
  }
  if (flow_tool) {
    flow_tool->set_history(&history);
  }
  nlohmann::json history_log = nlohmann::json::array();
  nlohmann::json flow_edits = nlohmann::json::array();  // reports of flow.cut/stitch/paste
  bool sketch_fired = false;
  sketch::SketchInput sketch_in;
  // Stereo frames at the script's chosen times: the scene as the session shows it then.
  std::size_t next_frame = 0;
  std::optional<ScriptFrames> frame_writer;
  SketchView frame_view;
  nlohmann::json frames_json = nlohmann::json::array();
  auto render_frame = [&](const FrameSpec& f, std::int64_t t_ns) {
    if (!frame_writer) {
      frame_writer.emplace(dir);
    }
    sb::render::MeshData sphere;
    SketchViewHands hands;
    for (int h = 0; h < kHands; ++h) {
      hands.tracked[h] = observer.hand_tracked[h];
      hands.T_world_hand[h] = observer.hand_T_world[h];
      hands.angles_rad[h] = observer.hand_angles_rad[h];
    }
    char clock_text[64];
    std::snprintf(clock_text, sizeof clock_text, "t %.2f s", static_cast<double>(t_ns) * 1e-9);
    std::vector<std::string> overlay = {script.name.empty() ? script.file : script.name,
                                        clock_text};
    if (sketch_tool) {
      hands.active = sketch_tool->machine().active_hand();
      const mb::FieldModel model = f.timeline_s ? sketch_tool->session().model_at(*f.timeline_s)
                                                : sketch_tool->current_model();
      mb::PolygoniseOptions po;
      po.resolution = sketch_tool->session().resolution;
      frame_view.set_surface(model.primitive_count() > 0 ? mb::polygonise(model, po)
                                                         : mb::IsoSurface{},
                             sketch_tool->session().unit_m);
      char timeline_text[96];
      std::snprintf(timeline_text, sizeof timeline_text, "timeline %.2f s   balls %zu  lines %zu  joints %zu",
                    f.timeline_s.value_or(sketch_tool->timeline_time_s()),
                    sketch_tool->session().model.balls.size(),
                    sketch_tool->session().model.lines.size(), sketch_tool->session().joints.size());
      overlay.push_back(std::string("sketch: ") + sketch_tool->machine().state_name());
      overlay.push_back(timeline_text);
    } else {
      frame_view.set_surface({}, 1.0);
    }
    frame_view.show_tool_state = !f.timeline_s;
    frame_view.timeline_s = f.timeline_s;
    frame_view.show_hands = !rake_tool;
    sb::render::Scene s = frame_view.scene(sketch_tool ? &*sketch_tool : nullptr, hands, overlay);
    sb::render::MeshData clay;
    sb::render::MeshData rake_glyph;
    if (flow_tool) {
      clay = to_render_mesh(flow_tool->mesh());
      s.meshes.push_back({&clay, glm::mat4(1.0F), {}});
    }
    if (sander_tool) {
      clay = to_render_mesh(sander_tool->mesh());
      s.meshes.push_back({&clay, glm::mat4(1.0F), {}});
    }
    if (rake_tool) {
      clay = to_render_mesh(rake_tool->mesh());
      s.meshes.push_back({&clay, glm::mat4(1.0F), {}});
      if (rake_tool->snapshot()) {
        rake_glyph = rake_glyph_mesh(rake_tool->snapshot()->T_world_blade,
                                     script.rake->rake.width_m(), script.rake->rake.height_m);
        s.meshes.push_back({&rake_glyph, glm::mat4(1.0F), {}});
      }
    }
    if (spec.sphere) {
      sphere = sb::render::make_sphere(static_cast<float>(spec.surface.radius_m),
                                   {static_cast<float>(spec.surface.center_m.x()),
                                    static_cast<float>(spec.surface.center_m.y()),
                                    static_cast<float>(spec.surface.center_m.z())},
                                   {0.55F, 0.62F, 0.85F});
      s.meshes.push_back({&sphere, glm::mat4(1.0F), {}});
    }
    sim::UserTargets targets;
    plan.targets_at(t_ns, targets);
    frames_json.push_back(frame_writer->render(f, s, targets.T_world_head));
  };
  std::size_t next_event = 0;
  nlohmann::json passed = nlohmann::json::array();
  std::string events_csv = "t_ns,name,handled_by,params\n";
  const std::int64_t geometry_period_ns = 10'000'000;  // the "simulation" publishes at 100 Hz
  std::int64_t last_publish_ns = -geometry_period_ns;

  // The session ends at the script's duration on the clock: a stall makes the runner drop the
  // slots it missed, and running a fixed number of ticks instead went on past the end (faults.json
  // ran to 3.019 s of its 3).
  const std::int64_t end_ns = std::llround(script.duration_s * 1e9);
  LoopRunner runner(clock, LoopConfig{.rate_hz = script.loop_rate_hz});
  runner.run(
      [&](const TickInfo& info) {
        if (info.scheduled_ns > end_ns) {
          return false;
        }
        // The simulation's share of the tick (single-threaded in virtual time): events, then a
        // fresh snapshot at the geometry rate.
        bool changed = sketch_fired;  // a new sketch state's forces go out at once
        sketch_fired = false;
        while (next_event < script.events.size() &&
               static_cast<std::int64_t>(std::llround(script.events[next_event].t_s * 1e9)) <=
                   info.start_ns) {
          const ScriptEvent& e = script.events[next_event++];
          bool mine = apply_event(e, spec, loop, script.file);
          if (e.name == "session.undo" || e.name == "session.redo") {
            if (rake_tool) {
              rake_tool->finish();  // an open stroke becomes an operation first
            }
            if (sander_tool) {
              sander_tool->finish();
            }
            if (flow_tool) {
              flow_tool->finish();
              spec.flow = flow_tool->snapshot();
            }
            const int steps = static_cast<int>(num_param(e, "steps", 1, 1, 1000, script.file));
            int done = 0;
            for (int i = 0; i < steps; ++i) {
              const std::string label =
                  e.name == "session.undo" ? history.next_undo_label() : history.next_redo_label();
              if (!(e.name == "session.undo" ? history.undo() : history.redo())) {
                break;
              }
              history_log.push_back({{"t_s", static_cast<double>(info.start_ns) * 1e-9},
                                     {"event", e.name}, {"operation", label}});
              ++done;
            }
            if (rake_tool && rake_tool->snapshot()) {
              spec.rake = rake_tool->snapshot();
            }
            if (sander_tool && sander_tool->snapshot()) {
              spec.sander = sander_tool->snapshot();
            }
            mine = true;
          }
          if (e.name == "flow.tool" && flow_tool && e.flow_tool) {
            try {
              flow_tool->set_tool(*e.flow_tool);  // what the previous tool did is recorded first
            } catch (const std::invalid_argument& err) {
              throw ScriptError(script.file + ": .events[" + std::to_string(e.index) +
                                "].params (flow.tool at " + modeling::shown(e.t_s) +
                                " s): " + err.what());
            }
            spec.flow = flow_tool->snapshot();
            mine = true;
          }
          if (e.flow_edit && flow_tool) {
            try {
              nlohmann::json r = flow_tool->apply_edit(*e.flow_edit);
              r["t_s"] = e.t_s;
              flow_edits.push_back(std::move(r));
            } catch (const std::invalid_argument& err) {
              throw ScriptError(script.file + ": .events[" + std::to_string(e.index) + "] (" +
                                e.name + " at " + modeling::shown(e.t_s) + " s): " + err.what());
            }
            spec.flow = flow_tool->snapshot();
            mine = true;
          }
          changed = changed || mine;
          events_csv += std::to_string(info.start_ns) + "," + csv_field(e.name) + "," +
                        (mine ? (e.name.rfind("session.", 0) == 0 ? "session"
                                 : e.name.rfind("flow.", 0) == 0  ? "flow"
                                                                  : "haptics")
                              : "later capability") +
                        "," + csv_field(e.params.dump()) + "\n";
          if (!mine) {
            passed.push_back({{"t_s", e.t_s}, {"name", e.name}});
          }
        }
        if (changed || info.start_ns - last_publish_ns >= geometry_period_ns) {
          auto s = std::make_shared<ScriptScene>(spec);
          s->published_ns = info.start_ns;
          scenes.publish(std::move(s));
          last_publish_ns = info.start_ns;
        }
        loop.tick(info);
        if (sketch_tool) {
          // The simulation's sketching step: the postures the runtime recognised this tick.
          fill_sketch_input(observer, sketch_in);
          sketch_tool->step(info.start_ns, sketch_in);
          spec.sketch_force = sketch_tool->output().forces;
          sketch_fired = sketch_tool->output().fired_row >= 0;
        }
        if (rake_tool &&
            rake_tool->step(info.start_ns,
                            observer.hand_tracked[kLeftHand] && observer.hand_tracked[kRightHand],
                            observer.hand_T_world[kLeftHand], observer.hand_T_world[kRightHand],
                            0.5 * (observer.hand_velocity_m_per_s[kLeftHand] +
                                   observer.hand_velocity_m_per_s[kRightHand]))) {
          spec.rake = rake_tool->snapshot();
          sketch_fired = true;  // the new geometry goes out with the next tick's snapshot
        }
        if (flow_tool) {
          const int h = flow_tool->hand();
          const bool closed = observer.recognizers[h].current().posture == Posture::kFist;
          if (flow_tool->step(info.start_ns, observer.hand_tracked[h], closed,
                              observer.hand_position_m[h], observer.hand_T_world[h].linear())) {
            spec.flow = flow_tool->snapshot();
            sketch_fired = true;
          }
        }
        if (sander_tool) {
          const int h = sander_tool->hand();
          if (sander_tool->step(info.start_ns, observer.hand_tracked[h], observer.hand_T_world[h],
                                observer.hand_velocity_m_per_s[h])) {
            spec.sander = sander_tool->snapshot();
            sketch_fired = true;
          }
        }
        while (next_frame < script.frames.size() &&
               static_cast<std::int64_t>(std::llround(script.frames[next_frame].t_s * 1e9)) <=
                   info.start_ns) {
          render_frame(script.frames[next_frame++], info.start_ns);
        }
        return true;
      },
      ticks);
  // The session is over: every actuator is sent zero and disarmed (so the recording ends at
  // zero force too); the summary reports the guards as the session left them.
  std::array<GuardState, kHands> guard_at_end{};
  for (int h = 0; h < kHands; ++h) {
    guard_at_end[h] = loop.wrist_guard(h).state();
  }
  loop.shutdown();

  // Outputs.
  if (recorder) {
    recorder->save((dir / "recording.sbrec").string());
    write_samples(*recorder, dir);
  }
  OutputFile forces(dir / "forces.csv");
  forces +=
      "t_ns,hand,guard,faults,cmd_x_n,cmd_y_n,cmd_z_n,sent_x_n,sent_y_n,sent_z_n,"
      "thumb_n,index_n,middle_n,ring_n,little_n,finger_faults\n";
  for (const ForceRow& r : observer.rows) {
    forces += std::to_string(r.t_ns) + "," + hand_name(r.hand) + "," + guard_state_name(r.state) +
              "," + std::to_string(r.faults);
    for (int i = 0; i < 3; ++i) {
      forces += "," + g17(r.commanded_n[i]);
    }
    for (int i = 0; i < 3; ++i) {
      forces += "," + g17(r.sent_n[i]);
    }
    for (double f : r.fingers_n) {
      forces += "," + g17(f);
    }
    forces += "," + std::to_string(r.finger_faults) + "\n";
  }
  forces.commit();
  // The hands in the world frame with the force each was sent (magnitudes: the vectors, in each
  // actuator's frame, are in forces.csv).
  OutputFile hands_csv(dir / "hands.csv");
  hands_csv += "t_ns,hand,tracked,x_m,y_m,z_m,commanded_n,sent_n,fingers_sent_n\n";
  for (const ForceRow& r : observer.rows) {
    double fingers = 0.0;
    for (double f : r.fingers_n) {
      fingers += f;
    }
    hands_csv += std::to_string(r.t_ns) + "," + hand_name(r.hand) + "," + (r.tracked ? "1" : "0");
    for (int i = 0; i < 3; ++i) {
      hands_csv += "," + g17(r.position_m[i]);
    }
    hands_csv += "," + g17(r.commanded_n.norm()) + "," + g17(r.sent_n.norm()) + "," + g17(fingers) + "\n";
  }
  hands_csv.commit();
  write_file(dir / "events.csv", events_csv);
  std::string postures = "t_ns,hand,posture,confidence\n";
  nlohmann::json posture_json = nlohmann::json::array();
  for (const PostureRow& p : observer.postures) {
    postures += std::to_string(p.t_ns) + "," + hand_name(p.hand) + "," + posture_name(p.posture) +
                "," + g17(p.confidence) + "\n";
    posture_json.push_back({{"t_s", static_cast<double>(p.t_ns) * 1e-9},
                            {"hand", hand_name(p.hand)},
                            {"posture", posture_name(p.posture)}});
  }
  write_file(dir / "postures.csv", postures);

  nlohmann::json summary;
  summary["format"] = "sculptbench-script-summary";
  summary["version"] = 1;
  summary["script"] = script.file;
  summary["name"] = script.name;
  summary["mode"] = options.replay_path.empty() ? "simulated" : "replay";
  summary["ticks"] = observer.rows.size() / kHands;
  summary["skipped_ticks"] = runner.summary().skipped_ticks;
  summary["loop_rate_hz"] = script.loop_rate_hz;
  summary["overruns"] = observer.overruns;
  summary["stale_snapshots"] = observer.stale;
  summary["faulty_samples"] = loop.faulty_samples();
  summary["calibration"] = calib.source.empty() ? nlohmann::json(nullptr) : nlohmann::json(calib.source);
  summary["calibration_warnings"] = calib.warnings;
  for (int h = 0; h < kHands; ++h) {
    nlohmann::json hj;
    hj["max_force_n"] = observer.max_force_n[h];
    hj["guard"] = guard_state_name(guard_at_end[h]);
    hj["trip_faults"] = guard_faults_text(loop.wrist_guard(h).trip_faults());
    // The fingers' guards trip apart from the wrist's (a glove's fault stops the finger pulls
    // only): what tripped any of them.
    std::uint32_t finger_trips = 0;
    for (int f = 0; f < kFingers; ++f) {
      finger_trips |= loop.finger_guard(h, f).trip_faults();
    }
    hj["finger_trip_faults"] = guard_faults_text(finger_trips);
    summary["hands"][hand_name(h)] = hj;
  }
  summary["postures"] = posture_json;
  summary["events_for_later_capabilities"] = passed;
  if (sketch_tool) {
    summary["sketch"] = sketch_tool->write_outputs(dir);
    sketch_tool->set_history(nullptr);
  }
  if (rake_tool) {
    rake_tool->finish();
    summary["rake"] = rake_tool->write_outputs(dir);
  }
  if (sander_tool) {
    sander_tool->finish();
    summary["sander"] = sander_tool->write_outputs(dir);
  }
  if (flow_tool) {
    flow_tool->finish();
    summary["flow"] = flow_tool->write_outputs(dir);
    summary["flow"]["edits"] = flow_edits;
  }
  summary["history"] = {{"undo_depth", history.undo_depth()},
                        {"redo_depth", history.redo_depth()},
                        {"bytes", history.bytes()},
                        {"dropped", history.dropped()},
                        {"operations", history.labels()},
                        {"undo_redo", history_log}};
  history.clear();  // its operations point at the tools
  summary["frames"] = frames_json;
  if (recorder) {
    summary["recording"] = {{"file", "recording.sbrec"},
                            {"records", recorder->records()},
                            {"dropped_records", recorder->dropped_records()}};
  }
  write_file(dir / "summary.json", summary.dump(2) + "\n");
  return {observer.rows.size() / kHands, summary};
}

}  // namespace sb::app
