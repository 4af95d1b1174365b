// Live mode (`sculptbench run`): a person without hardware sketches with the metaball tool (or
// scrapes clay with a rake, below) on the simulated workstation, driving its virtual user with
// mouse and keyboard in a stereo window.
//
// Input (render::WindowInput), for the active hand:
//   mouse           moves the hand in the plane facing the viewer (the world x-y plane at the
//                   hand's depth; the window spans kLiveReachXM by kLiveReachYM around the
//                   workspace centre)
//   wheel           moves it in depth (world z, kLiveDepthStepM per step, up is toward the user)
//   1 2 3 4 5       postures open, point, two, fist, relaxed
//   Tab             switches the active hand
//   Z / Y           undo / redo through the session's one History
//   S               saves the session now;  Esc (or closing the window, or SIGINT / SIGTERM:
//                   request_live_stop) quits, saving
// The virtual user follows these targets as it follows a script (haptics/sim/sim_workstation.h);
// the haptic loop, its force guards, posture recognition, the sketch state machine and tool are
// the same code as in a scripted run (app/session_haptics.h, app/sketch_session.h).
//
// Clocks and threads: everything runs on the main thread (GLFW requires it for the window). The
// haptic loop, the simulated devices and the sketch tool run on a VirtualClock that the main
// thread steps in step with wall time: each frame advances session time by the wall time the
// frame took (at most LiveOptions::max_frame_s, so a stalled frame slows the session rather than
// bursting), as that many loop ticks. The live UserPlan is written by the main thread between
// those ticks and read by the simulated physics inside them, on the same thread, so the hand-off
// needs no synchronisation at all; the loop's tick code is unchanged (it neither blocks nor
// allocates). The cost: the loop's ticks are bunched per frame in wall time, which a simulated
// device cannot feel; real hardware would use the threaded runtime instead.
//
// Sessions (every tool): every autosave_s seconds of session time, when the history changed, on
// S and on exit the session document is saved atomically into session_dir (app/session_store.h):
// the sketch's metaball session, the rake's clay (mesh kLiveClayMesh), the flow tool's surface
// (mesh kLiveFlowMesh), each with its settings under "tools" (the flow tool's: which tool and
// each tool's size, which --recover restores). With recover, that folder's
// session is loaded first and the tool goes on from its part; everything else the document holds
// (the other tools' models and settings, the calibration, the history's labels, the clock) is
// written back as it was. The folder is locked while the session runs; an autosave that fails is
// a warning and is tried again at the next interval. The rake's and the flow tool's output file
// is written on S and on exit: a failed write on S is a warning; on exit the session is saved
// first and the run then throws std::runtime_error naming the file.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>

#include "render/window.h"

namespace sb::app {

inline constexpr double kLiveReachXM = 0.6;      // window width maps to this much world x
inline constexpr double kLiveReachYM = 0.4;      // window height maps to this much world y
inline constexpr double kLiveDepthStepM = 0.01;  // per wheel step
// Where each hand's index fingertip starts (world metres; the left hand at -x): in front of the
// screen and well inside the window's view. The simulated workstation's rest pose (0.2 m to each
// side, 0.2 m out) leaves the hands cut by the window's edges.
inline constexpr double kLiveStartXM = 0.14;
inline constexpr double kLiveStartYM = 0.05;
inline constexpr double kLiveStartZM = 0.15;

// Live scraping (`sculptbench run --tool rake`): both hands hold a rake over a clay buck
// (app/rake_tool.h). The mouse moves the pair of hands over the bench (window x: world x across
// kLiveRakeReachXM; window y: depth, from kLiveRakeFarZM at the top to kLiveRakeNearZM at the
// bottom, so pulling the mouse down pulls the rake toward you), the wheel raises and lowers the
// blade (kLiveRakeHeightStepM per step), Q / E tilt it (one hand lower than the other by
// kLiveRakeTiltStepM per press), Z / Y undo and redo strokes, S writes the clay now, Esc quits.
// The clay is written to <session>/rake_mesh.ply on exit.
inline constexpr double kLiveRakeReachXM = 0.3;
inline constexpr const char* kLiveClayMesh = "clay";     // the rake's clay in the session
inline constexpr const char* kLiveFlowMesh = "surface";  // the flow tool's surface
inline constexpr double kLiveRakeFarZM = -0.12;
inline constexpr double kLiveRakeNearZM = 0.2;
inline constexpr double kLiveRakeHeightStepM = 0.002;
inline constexpr double kLiveRakeTiltStepM = 0.005;

// Live surface flow (`sculptbench run --tool flow`): the right hand edits a surface with the
// flow tools of app/flow_tool.h (seeds 004 and 002). The mouse moves the hand as in sketching
// (wheel: depth); holding the left button (or key 4) closes the hand, releasing it opens it.
// G grab: closing near the surface grabs it, the surface flows toward the hand and the spring
// pulls the hand back. E emboss, R engrave: while closed the hand draws a stroke (on the surface
// it feels the compressive force and friction); opening it makes the surface flow out onto (or
// in under) the stroke. B blend, D drill: closing places a sphere (blend) at the hand or a cylinder
// from the hand away along the view (drill) and the surface flows onto the union or the difference, a drill
// through making a hole. [ and ] shrink and grow the current tool's size (the grab's spread,
// the blob radius, the primitive's radius) by kLiveFlowSizeStep. Z / Y undo and redo
// operations; S writes the surface now; Esc quits. The model is LiveOptions::mesh_path (metres)
// or an icosphere; the surface is written to <session>/flow_mesh.ply on exit.
inline constexpr double kLiveFlowSizeStep = 1.25;
// How far from the hand the overlay looks for the surface (beyond: "over 50 mm away").
inline constexpr double kLiveFlowNearM = 0.05;
inline constexpr double kLiveFlowMinSizeM = 0.002;
inline constexpr double kLiveFlowMaxSizeM = 0.3;

struct LiveOptions {
  std::string tool = "sketch";  // "sketch", "rake" or "flow"
  std::filesystem::path mesh_path;  // --tool flow: the surface to edit (empty: an icosphere)
  std::filesystem::path session_dir = "sculptbench-session";
  double autosave_s = 30.0;  // session seconds between autosaves (only when changed)
  bool recover = false;      // load session_dir's session before starting
  double exit_after_s = 0.0;  // > 0: stop after this much session time
  double loop_rate_hz = 1000.0;
  // > 0: every frame advances exactly this much session time (deterministic tests); 0: the
  // wall time the frame took, capped at max_frame_s.
  double frame_s = 0.0;
  double max_frame_s = 0.1;
};

struct LiveResult {
  double session_s = 0.0;
  std::uint64_t ticks = 0;
  int frames = 0;
  int saves = 0;  // autosaves, saves on S and the save on exit
  std::size_t metaballs = 0;
  std::size_t metalines = 0;
  std::size_t undo_depth = 0;
  std::size_t redo_depth = 0;
  std::string state;        // the sketch state at exit
  std::string exit_reason;  // "escape", "closed", "exit-after", "signal"
  std::string overlay;      // the overlay's text at the last frame
  int rake_strokes = 0;     // --tool rake: strokes made (as the history holds them at exit)
  double removed_m3 = 0.0;  // --tool rake: clay removed
  int flow_operations = 0;  // --tool flow: grabs, strokes, primitives (the history at exit)
};

// Asks the running live session to end as Esc does, the save on exit included (exit reason
// "signal"): async-signal-safe, for the SIGINT and SIGTERM handlers of `sculptbench run`. A
// request made before run_live starts ends it at its first frame; clear_live_stop() forgets it.
void request_live_stop() noexcept;
void clear_live_stop() noexcept;

// Called at the start of every frame, before the window's input is taken: a test or demo injects
// keys, cursor moves and wheel steps here (render::StereoWindow::inject_*).
using LiveFrameHook = std::function<void(render::StereoWindow& window, int frame, double session_s)>;

// Runs the live session in window until Esc, the window closes, or exit_after_s. Throws
// std::invalid_argument (UsageError) for bad options or a --recover folder that holds no valid
// session, std::runtime_error for I/O failures.
LiveResult run_live(render::StereoWindow& window, const LiveOptions& options,
                    const LiveFrameHook& hook = {});
// The rake of --tool rake (run_live calls it for options.tool == "rake").
LiveResult run_live_rake(render::StereoWindow& window, const LiveOptions& options,
                         const LiveFrameHook& hook = {});

// The surface flow of --tool flow (run_live calls it for options.tool == "flow").
LiveResult run_live_flow(render::StereoWindow& window, const LiveOptions& options,
                         const LiveFrameHook& hook = {});

}  // namespace sb::app
