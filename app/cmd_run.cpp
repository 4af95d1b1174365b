// `sculptbench run [--tool sketch|rake|flow] [--mesh FILE] [--session DIR] [--autosave-s S] [--recover]
// [--exit-after S]`: live mode, the simulated workstation driven by mouse and keyboard in a
// stereo window (app/live_session.h has the keys and the threading). Without a display it exits 2 and points at `sculptbench script`.
#include <csignal>
#include <filesystem>
#include <iostream>
#include <memory>

#include <nlohmann/json.hpp>

#include "app/cli_checks.h"
#include "app/command.h"
#include "app/live_session.h"
#include "render/image.h"
#include "render/vk_context.h"
#include "render/window.h"

namespace sb::app {

namespace {

// SIGINT and SIGTERM handlers for the time a live session runs: the first asks it to stop
// (request_live_stop, async-signal-safe), a second one takes the default action. The handlers
// before are restored when it ends.
class StopSignals {
 public:
  StopSignals() {
    clear_live_stop();
    struct sigaction sa {};
    sa.sa_handler = &StopSignals::handle;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = SA_RESETHAND;  // the next one of the same signal: the default action
    ::sigaction(SIGINT, &sa, &old_int_);
    ::sigaction(SIGTERM, &sa, &old_term_);
  }
  ~StopSignals() {
    ::sigaction(SIGINT, &old_int_, nullptr);
    ::sigaction(SIGTERM, &old_term_, nullptr);
    clear_live_stop();
  }
  StopSignals(const StopSignals&) = delete;
  StopSignals& operator=(const StopSignals&) = delete;

 private:
  static void handle(int /*signal*/) { request_live_stop(); }
  struct sigaction old_int_ {};
  struct sigaction old_term_ {};
};

}  // namespace

void add_run_command(CLI::App& app, CommandContext ctx) {
  auto* sub = app.add_subcommand(
      "run", "Live mode: sketch with the simulated workstation driven by mouse and keyboard");
  struct Options {
    std::string session_dir = "sculptbench-session";
    LiveOptions live;
    bool validation = false;
    std::string gpu;
    std::string screenshot;  // PNG of the last frame, as the window showed it
    bool fresh = false;      // --new: start over in a folder that holds a saved session
  };
  auto o = std::make_shared<Options>();
  sub->add_option("--session", o->session_dir, "Session folder for autosaves and --recover")
      ->capture_default_str();
  sub->add_option("--autosave-s", o->live.autosave_s,
                  "Session seconds between autosaves (when the history changed)")
      ->capture_default_str();
  auto* recover = sub->add_flag("--recover", o->live.recover,
                                "Load the session folder's session before starting");
  sub->add_flag("--new", o->fresh,
                "Start a new session in a folder that holds a saved one (the first save replaces "
                "it)")
      ->excludes(recover);
  sub->add_option("--exit-after", o->live.exit_after_s,
                  "Stop after this many seconds of session time (0: until Esc)")
      ->capture_default_str();
  sub->add_option("--tool", o->live.tool,
                  "sketch (metaballs, both hands' postures), rake (scrape a clay buck) or flow "
                  "(grab and pull a surface)")
      ->check(CLI::IsMember({"sketch", "rake", "flow"}))
      ->capture_default_str();
  sub->add_option("--mesh", o->live.mesh_path,
                  "--tool flow: the surface to edit, in metres (default: an icosphere)");
  sub->add_flag("--validation", o->validation, "Enable the Vulkan validation layer");
  sub->add_option("--screenshot", o->screenshot,
                  "Write the last frame the window showed to this PNG on exit");
  sub->add_option("--gpu", o->gpu, "Vulkan device name (substring)");
  sub->footer(
      "Keys: mouse moves the active hand in the plane facing you, wheel moves it in depth;\n"
      "1-5 postures open, point, two, fist, relaxed; Tab switches hands; Z undo; Y redo;\n"
      "S saves now; Esc quits.\n"
      "--tool rake: mouse moves both hands (down pulls the rake toward you), wheel raises and\n"
      "lowers the blade, Q/E tilt it, Z/Y undo/redo strokes, S writes the clay, Esc quits.\n"
      "--tool flow: mouse and wheel move the right hand, holding the left button closes it;\n"
      "G grab, E emboss, R engrave, B blend, D drill; [ ] size; Z/Y undo/redo, S writes the\n"
      "surface, Esc quits.");
  on_chosen(sub, ctx, [o, ctx]() {
    if (!o->live.mesh_path.empty() && o->live.tool != "flow") {
      throw UsageError("run --mesh: only --tool flow edits a mesh (got --tool " + o->live.tool + ")");
    }
    if (!o->live.mesh_path.empty() && !std::filesystem::is_regular_file(o->live.mesh_path)) {
      throw UsageError("run --mesh " + o->live.mesh_path.string() +
                       ": no such file, expected a mesh (OBJ, PLY, STL, OFF, OM) in metres");
    }
    // The session folder before anything else: a file there, or a saved session that this one's
    // first save would replace, is refused before any work is done.
    const std::filesystem::path dir = o->session_dir;
    std::error_code ec;
    if (std::filesystem::exists(dir, ec) && !std::filesystem::is_directory(dir, ec)) {
      throw UsageError("run --session " + o->session_dir +
                       ": is a file, not a folder; expected a session folder (made if missing)");
    }
    if (!o->live.recover && !o->fresh && std::filesystem::exists(dir / "session.json", ec)) {
      throw UsageError("run --session " + o->session_dir +
                       ": holds a saved session (session.json); expected --recover to go on with "
                       "it, --new to start over (the first save replaces it), or another folder");
    }
    if (!render::display_available()) {
      throw UsageError(
          "run: no display (DISPLAY is not set); live mode needs a window, use `sculptbench "
          "script FILE --out DIR` for a session without one");
    }
    if (!o->screenshot.empty()) {
      require_output_path("--screenshot", o->screenshot);
      require_png_name("--screenshot", o->screenshot);
    }
    o->live.session_dir = o->session_dir;
    render::WindowOptions wo;
    wo.width = 1280;
    wo.height = 480;
    wo.title = o->live.tool == "rake"   ? "Sculptbench: live scraping"
               : o->live.tool == "flow" ? "Sculptbench: live surface flow"
                                        : "Sculptbench: live sketching";
    wo.validation = o->validation;
    wo.gpu_name = o->gpu;
    render::StereoWindow window(wo);
    // For a screenshot every frame is also read back from the swapchain, so the last one is
    // there when the session ends.
    LiveFrameHook hook;
    if (!o->screenshot.empty()) {
      hook = [](render::StereoWindow& w, int, double) { w.request_capture(); };
    }
    // Ctrl-C and SIGTERM end the session as Esc does, with its save on exit (they killed the
    // process, losing everything since the last autosave); a second one kills it at once.
    const StopSignals stop_signals;
    const LiveResult r = run_live(window, o->live, hook);
    if (!o->screenshot.empty()) {
      if (window.captured().width == 0) {
        throw std::runtime_error("run --screenshot: this window's swapchain cannot be read back");
      }
      render::write_png(window.captured(), o->screenshot);
    }
    if (ctx.global->json) {
      nlohmann::json j;
      j["exit_reason"] = r.exit_reason;
      j["session_s"] = r.session_s;
      j["ticks"] = r.ticks;
      j["frames"] = r.frames;
      j["saves"] = r.saves;
      j["metaballs"] = r.metaballs;
      j["metalines"] = r.metalines;
      if (o->live.tool == "rake") {
        j["rake_strokes"] = r.rake_strokes;
        j["removed_m3"] = r.removed_m3;
      }
      if (o->live.tool == "flow") {
        j["flow_operations"] = r.flow_operations;
      }
      j["undo_depth"] = r.undo_depth;
      j["state"] = r.state;
      j["session"] = o->session_dir;
      std::cout << j.dump(2) << "\n";
    } else {
      std::cout << "run: " << r.exit_reason << " after " << r.session_s << " s (" << r.frames
                << " frames); ";
      if (o->live.tool == "rake") {
        std::cout << r.rake_strokes << " strokes, " << r.removed_m3 * 1e6 << " cm^3 removed; clay in "
                  << o->session_dir << "/rake_mesh.ply\n";
      } else if (o->live.tool == "flow") {
        std::cout << r.flow_operations << " operations; surface in " << o->session_dir << "/flow_mesh.ply\n";
      } else {
        std::cout << r.metaballs << " metaballs, " << r.metalines << " metalines; session in "
                  << o->session_dir << "\n";
      }
    }
    return 0;
  });
}

}  // namespace sb::app
