// `sculptbench run` (live mode): the real binary under a private Xvfb exits after --exit-after
// and autosaves its session, --recover loads a session, no display exits 2; and the live loop,
// run in-process with injected keys and cursor moves, sketches a metaball and undoes it.
// Skipped only when Xvfb is not installed.
#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <tuple>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "../xvfb_server.h"
#include "app/command.h"
#include "app/live_session.h"
#include "app/session_store.h"
#include "cli_runner.h"
#include "modeling/mesh/mesh_info.h"
#include "modeling/mesh/mesh_io.h"
#include "modeling/mesh/primitives.h"
#include "render/image.h"
#include "render/window.h"

namespace sb::app {
namespace {

namespace fs = std::filesystem;
using sb::testing::fresh_dir;
using sb::testing::run_sculptbench;

class LiveRun : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::string xvfb = sb::testing::find_xvfb();
    if (xvfb.empty()) {
      GTEST_SKIP() << "Xvfb is not installed (apt-get install xvfb)";
    }
    server_ = std::make_unique<sb::testing::XvfbServer>(xvfb);
    ASSERT_TRUE(server_->ready()) << "could not start " << xvfb;
    display_ = std::make_unique<sb::testing::DisplayGuard>(server_->display());
  }
  void TearDown() override {
    display_.reset();
    server_.reset();
  }
  std::unique_ptr<sb::testing::XvfbServer> server_;
  std::unique_ptr<sb::testing::DisplayGuard> display_;
};

TEST(LiveRunNoDisplay, ExitsTwoAndPointsAtScript) {
  std::string saved[2];
  bool had[2] = {false, false};
  const char* names[2] = {"DISPLAY", "WAYLAND_DISPLAY"};
  for (int i = 0; i < 2; ++i) {
    if (const char* v = std::getenv(names[i])) {
      had[i] = true;
      saved[i] = v;
    }
    unsetenv(names[i]);
  }
  const auto r = run_sculptbench({"run", "--exit-after", "0.1"});
  for (int i = 0; i < 2; ++i) {
    if (had[i]) setenv(names[i], saved[i].c_str(), 1);
  }
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("no display"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("sculptbench script"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;  // one line
}

// The session folder is checked before any work (and before the display): a file in its place,
// or a saved session that the new one's first save would replace, is bad input, and the saved
// files stay as they were. (A run on such a folder without --recover used to replace the saved
// model with an empty one at exit.)
TEST(LiveRunSessionFolder, ASavedSessionIsKeptUnlessRecoveredOrStartedAnew) {
  const std::string dir = fresh_dir("run_saved") + "/session";
  SessionDocument doc;
  doc.metaballs.emplace();
  doc.metaballs->model.balls.push_back({Eigen::Vector3d(0.0, 0.0, 4.0), 2.0});
  save_session(doc, dir);
  const auto before = fs::last_write_time(fs::path(dir) / "session.json");
  const auto r = run_sculptbench({"run", "--session", dir, "--exit-after", "0.1"});
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("holds a saved session"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("--recover"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("--new"), std::string::npos) << r.err;
  EXPECT_EQ(fs::last_write_time(fs::path(dir) / "session.json"), before);
  ASSERT_TRUE(load_session(dir).metaballs.has_value());
  EXPECT_EQ(load_session(dir).metaballs->model.balls.size(), 1U);

  const auto both = run_sculptbench({"run", "--session", dir, "--recover", "--new"});
  EXPECT_EQ(both.exit_code, 2) << both.err;  // one or the other

  const std::string file = fresh_dir("run_file") + "/not-a-folder";
  std::ofstream(file) << "x";
  const auto f = run_sculptbench({"run", "--session", file, "--exit-after", "0.1"});
  EXPECT_EQ(f.exit_code, 2) << f.err;
  EXPECT_NE(f.err.find("is a file, not a folder"), std::string::npos) << f.err;
}

TEST_F(LiveRun, ExitsAfterAndAutosavesThenRecovers) {
  const std::string dir = fresh_dir("run_session") + "/session";
  const auto r = run_sculptbench({"--json", "run", "--session", dir, "--exit-after", "0.5"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["exit_reason"], "exit-after");
  EXPECT_NEAR(j["session_s"].get<double>(), 0.5, 1e-9);
  EXPECT_EQ(j["ticks"], 500);
  EXPECT_GE(j["saves"].get<int>(), 1);
  ASSERT_TRUE(fs::exists(fs::path(dir) / "session.json"));
  const SessionDocument saved = load_session(dir);
  ASSERT_TRUE(saved.metaballs.has_value());
  EXPECT_EQ(saved.metaballs->model.primitive_count(), 0U);

  // A session with two balls, as an earlier run would have left it; --recover starts from it.
  SessionDocument doc = saved;
  doc.metaballs->model.balls.push_back({Eigen::Vector3d(0.0, 0.0, 4.0), 2.0});
  doc.metaballs->model.balls.push_back({Eigen::Vector3d(3.0, 0.0, 4.0), 2.0});
  save_session(doc, dir);
  const auto rec =
      run_sculptbench({"--json", "run", "--session", dir, "--recover", "--exit-after", "0.2"});
  ASSERT_EQ(rec.exit_code, 0) << rec.err;
  EXPECT_EQ(nlohmann::json::parse(rec.out)["metaballs"], 2);
  EXPECT_EQ(load_session(dir).metaballs->model.balls.size(), 2U);  // saved again on exit
}

// The screenshot is what the window showed: both hands and the overlay, on both halves.
TEST_F(LiveRun, ScreenshotIsTheLastFrameTheWindowShowed) {
  const std::string dir = fresh_dir("run_shot");
  const std::string png = dir + "/live.png";
  const auto r = run_sculptbench(
      {"run", "--session", dir + "/s", "--exit-after", "0.3", "--screenshot", png});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const render::Image img = render::read_png(png);
  ASSERT_GT(img.width, 0);
  // Something is lit in each eye's half (the hand glyphs and the overlay text).
  for (int half = 0; half < 2; ++half) {
    std::size_t lit = 0;
    for (int y = 0; y < img.height; ++y) {
      for (int x = half * img.width / 2; x < (half + 1) * img.width / 2; ++x) {
        const std::uint8_t* p = img.pixel(x, y);
        lit += p[0] + p[1] + p[2] > 150 ? 1 : 0;
      }
    }
    EXPECT_GT(lit, 1000U) << "half " << half;
  }
}

TEST_F(LiveRun, RecoverWithoutASessionIsBadInput) {
  const std::string dir = fresh_dir("run_nothing") + "/none";
  const auto r = run_sculptbench({"run", "--session", dir, "--recover", "--exit-after", "0.1"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--recover"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("session.json"), std::string::npos) << r.err;
}

TEST_F(LiveRun, InjectedInputSketchesABallAndUndoesIt) {
  render::WindowOptions wo;
  wo.width = 320;
  wo.height = 200;
  render::StereoWindow window(wo);
  LiveOptions o;
  o.session_dir = fresh_dir("run_inprocess") + "/session";
  o.frame_s = 0.02;  // 50 frames per session second, whatever the machine
  o.exit_after_s = 2.4;
  const LiveResult r = run_live(window, o, [&](render::StereoWindow& w, int frame, double) {
    // Frames of 20 ms: move the right hand to the centre, point, close, open, undo, redo.
    if (frame == 1) {
      w.inject_cursor(0.5 * w.framebuffer_width(), 0.5 * w.framebuffer_height());
    }
    if (frame == 5) w.inject_key('2');    // point: preview a metaball
    if (frame == 30) w.inject_key('4');   // fist: create it
    if (frame == 55) w.inject_key('1');   // open: back to rest
    if (frame == 80) w.inject_key('Z');   // undo the creation
    if (frame == 100) w.inject_key('Y');  // and redo it
  });
  EXPECT_EQ(r.exit_reason, "exit-after");
  EXPECT_EQ(r.frames, 120);
  EXPECT_EQ(r.metaballs, 1U) << r.overlay;
  EXPECT_EQ(r.undo_depth, 1U);
  EXPECT_EQ(r.redo_depth, 0U);
  EXPECT_NE(r.overlay.find("balls 1"), std::string::npos) << r.overlay;
  EXPECT_NE(r.overlay.find("haptic loop"), std::string::npos) << r.overlay;
  // Saved on exit: the session on disk holds the ball.
  EXPECT_EQ(load_session(o.session_dir).metaballs->model.balls.size(), 1U);
}

// --tool rake: the mouse pulls the rake held in both hands through the clay buck; Z undoes the
// stroke and the clay written on exit is the untouched buck again.
LiveResult scrape_live_in(const fs::path& session, bool undo, double autosave_s = 30.0,
                          const LiveFrameHook& also = {}) {
  render::WindowOptions wo;
  wo.width = 320;
  wo.height = 200;
  render::StereoWindow window(wo);
  LiveOptions o;
  o.tool = "rake";
  o.session_dir = session;
  o.frame_s = 0.02;
  o.exit_after_s = 3.0;
  o.autosave_s = autosave_s;
  return run_live(window, o, [&](render::StereoWindow& w, int frame, double session_s) {
    const double h = w.framebuffer_height();
    if (frame == 1)
      w.inject_cursor(0.5 * w.framebuffer_width(), 0.0);  // far end, above the clay
    if (frame == 10)
      w.inject_scroll(-20);  // lower the blade 40 mm
    // Pull toward the user over 1.2 s, through the clay.
    if (frame >= 40 && frame <= 100) {
      w.inject_cursor(0.5 * w.framebuffer_width(), h * (frame - 40) / 60.0);
    }
    if (frame == 105)
      w.inject_scroll(30);  // lift it out
    if (undo && frame == 140)
      w.inject_key('Z');
    if (also)
      also(w, frame, session_s);
  });
}
LiveResult scrape_live(const std::string& dir, bool undo) {
  return scrape_live_in(fresh_dir(dir) + "/session", undo);
}

TEST_F(LiveRun, TheRakeScrapesTheClayAndUndoTakesTheStrokeBack) {
  const LiveResult scraped = scrape_live("run_rake", false);
  EXPECT_EQ(scraped.exit_reason, "exit-after");
  EXPECT_GE(scraped.rake_strokes, 1) << scraped.overlay;
  EXPECT_EQ(scraped.redo_depth, 0U);
  EXPECT_GT(scraped.removed_m3, 1e-6) << scraped.overlay;
  EXPECT_NE(scraped.overlay.find("rake: height"), std::string::npos) << scraped.overlay;

  const LiveResult undone = scrape_live("run_rake_undo", true);
  EXPECT_EQ(undone.undo_depth + 1, static_cast<std::size_t>(undone.rake_strokes));
  EXPECT_EQ(undone.redo_depth, 1U);
  // The same pull (the session is deterministic), its stroke undone: when it was the only one,
  // the clay written on exit is the untouched buck.
  EXPECT_EQ(undone.rake_strokes, scraped.rake_strokes);
  if (undone.rake_strokes == 1) {
    EXPECT_NEAR(undone.removed_m3, 0.0, 1e-12);
  } else {
    EXPECT_LT(undone.removed_m3, scraped.removed_m3);
  }
}

TEST_F(LiveRun, UndoInTheWindowTakesBackTheBall) {
  render::WindowOptions wo;
  wo.width = 320;
  wo.height = 200;
  render::StereoWindow window(wo);
  LiveOptions o;
  o.session_dir = fresh_dir("run_undo") + "/session";
  o.frame_s = 0.02;
  o.exit_after_s = 2.0;
  const LiveResult r = run_live(window, o, [&](render::StereoWindow& w, int frame, double) {
    if (frame == 1) w.inject_cursor(0.3 * w.framebuffer_width(), 0.4 * w.framebuffer_height());
    if (frame == 5) w.inject_key('2');
    if (frame == 30) w.inject_key('4');
    if (frame == 55) w.inject_key('1');
    if (frame == 80) w.inject_key('Z');
  });
  EXPECT_EQ(r.metaballs, 0U) << r.overlay;
  EXPECT_EQ(r.undo_depth, 0U);
  EXPECT_EQ(r.redo_depth, 1U);  // the creation is there to redo
}

// --tool flow: the hand is brought to the front of the sphere, the left button closes it (a
// grab), the wheel pulls it toward the user and the surface follows; Z undoes the grab and the
// surface written on exit is the untouched sphere again.
struct FlowLive {
  LiveResult result;
  double max_z_m = 0.0;
  std::size_t vertices = 0;
};
double max_z_m(const modeling::TriMesh& m) {
  double z = 0.0;
  for (const auto v : m.vertices()) {
    z = std::max(z, static_cast<double>(m.point(v)[2]));
  }
  return z;
}
FlowLive read_flow_output(const fs::path& session) {
  FlowLive out;
  const modeling::TriMesh m = modeling::read_mesh(session / "flow_mesh.ply");
  out.vertices = m.n_vertices();
  out.max_z_m = max_z_m(m);
  return out;
}
// A session of tool in session, 20 ms frames, ending after exit_after_s.
LiveOptions brief_options(const char* tool, const fs::path& session, double exit_after_s) {
  LiveOptions o;
  o.tool = tool;
  o.session_dir = session;
  o.frame_s = 0.02;
  o.exit_after_s = exit_after_s;
  return o;
}
// run_live in a small window of its own.
LiveResult run_in_small_window(const LiveOptions& o, const LiveFrameHook& hook = {}) {
  render::WindowOptions wo;
  wo.width = 320;
  wo.height = 200;
  render::StereoWindow window(wo);
  return run_live(window, o, hook);
}
// A 0.2 s session of tool that recovers session and does nothing.
LiveResult recover_briefly(const fs::path& session, const char* tool, double autosave_s = 30.0) {
  LiveOptions o = brief_options(tool, session, 0.2);
  o.recover = true;
  o.autosave_s = autosave_s;
  return run_in_small_window(o);
}
FlowLive pull_live_in(const fs::path& session, bool undo, double autosave_s = 30.0,
                      const LiveFrameHook& also = {}) {
  render::WindowOptions wo;
  wo.width = 320;
  wo.height = 200;
  render::StereoWindow window(wo);
  LiveOptions o;
  o.tool = "flow";
  o.session_dir = session;
  o.frame_s = 0.02;
  o.exit_after_s = 4.0;
  o.autosave_s = autosave_s;
  LiveResult result;
  result = run_live(window, o, [&](render::StereoWindow& w, int frame, double t) {
    if (also)
      also(w, frame, t);
    // In front of the sphere's centre (x 0, y 0.05), then 8 wheel steps in: z 0.15 -> 0.07, on
    // the surface (z 0.08) as the hand's tracker is seen on the nominal frames (about 7 mm
    // nearer the user than its target).
    if (frame == 1)
      w.inject_cursor(0.5 * w.framebuffer_width(), 0.375 * w.framebuffer_height());
    if (frame == 2)
      w.inject_scroll(-8);
    if (frame == 40)
      w.inject_button(0, true);
    if (frame >= 70 && frame < 120 && frame % 10 == 0)
      w.inject_scroll(1);  // pull 5 cm
    if (frame == 160)
      w.inject_button(0, false);
    if (undo && frame == 180)
      w.inject_key('Z');
  });
  FlowLive out = read_flow_output(session);
  out.result = result;
  return out;
}
FlowLive pull_live(const std::string& dir, bool undo) {
  return pull_live_in(fresh_dir(dir) + "/session", undo);
}

TEST_F(LiveRun, TheFlowGrabPullsTheSurfaceAndUndoTakesItBack) {
  const modeling::TriMesh sphere = modeling::make_icosphere(0.08, 5, {0.0, 0.05, 0.0});
  double sphere_max_z = 0.0;
  for (const auto v : sphere.vertices()) {
    sphere_max_z = std::max(sphere_max_z, static_cast<double>(sphere.point(v)[2]));
  }
  const FlowLive pulled = pull_live("run_flow", false);
  EXPECT_EQ(pulled.result.exit_reason, "exit-after");
  EXPECT_EQ(pulled.result.flow_operations, 1) << pulled.result.overlay;
  EXPECT_GT(pulled.max_z_m, sphere_max_z + 0.01) << pulled.result.overlay;  // pulled out 1+ cm
  EXPECT_NE(pulled.result.overlay.find("flow grab"), std::string::npos) << pulled.result.overlay;

  const FlowLive undone = pull_live("run_flow_undo", true);
  EXPECT_EQ(undone.result.flow_operations, 1);
  EXPECT_EQ(undone.result.undo_depth, 0U);
  EXPECT_EQ(undone.result.redo_depth, 1U);
  EXPECT_EQ(undone.vertices, sphere.n_vertices());
  EXPECT_EQ(undone.max_z_m, static_cast<double>(static_cast<float>(sphere_max_z)));  // PLY holds floats
}

// --tool flow, D: a cylinder along the view placed at the hand in front of the sphere's centre
// drills it through (genus 1); [ grows nothing here, ] is checked through the overlay's size.
TEST_F(LiveRun, TheDrillMakesAHoleThroughTheSphere) {
  render::WindowOptions wo;
  wo.width = 320;
  wo.height = 200;
  render::StereoWindow window(wo);
  LiveOptions o;
  o.tool = "flow";
  o.session_dir = fresh_dir("run_flow_drill") + "/session";
  o.frame_s = 0.02;
  o.exit_after_s = 3.0;
  const LiveResult r = run_live(window, o, [&](render::StereoWindow& w, int frame, double) {
    if (frame == 1) w.inject_cursor(0.5 * w.framebuffer_width(), 0.375 * w.framebuffer_height());
    if (frame == 2) w.inject_key('D');
    if (frame == 3) w.inject_key(']');  // 10 mm -> 12.5 mm
    if (frame == 40) w.inject_button(0, true);
    if (frame == 60) w.inject_button(0, false);
  });
  EXPECT_EQ(r.flow_operations, 1) << r.overlay;
  EXPECT_NE(r.overlay.find("flow drill 12 mm"), std::string::npos) << r.overlay;  // "%.0f" of 12.5
  const modeling::TriMesh m = modeling::read_mesh(o.session_dir / "flow_mesh.ply");
  const modeling::MeshInfo info = modeling::compute_mesh_info(m);
  EXPECT_TRUE(info.closed);
  EXPECT_TRUE(info.manifold);
  ASSERT_TRUE(info.genus.has_value());
  EXPECT_EQ(*info.genus, 1);
}

// --recover goes on with the flow tool and the sizes the session saved (it used to start again
// with the grab at its default spread); a damaged choice is bad input naming file and field.
TEST_F(LiveRun, ARecoveredFlowSessionGoesOnWithItsToolAndSizes) {
  const fs::path dir = fresh_dir("run_flow_choice") + "/session";
  {
    const LiveResult r = run_in_small_window(brief_options("flow", dir, 0.2),
                                             [&](render::StereoWindow& w, int frame, double) {
                                               if (frame == 2)
                                                 w.inject_key('D');
                                               if (frame == 3)
                                                 w.inject_key(']');  // 10 mm -> 12.5 mm
                                             });
    ASSERT_NE(r.overlay.find("flow drill 12 mm"), std::string::npos) << r.overlay;
  }
  const SessionDocument saved = load_session(dir);
  ASSERT_TRUE(saved.tools.contains("flow"));
  EXPECT_EQ(saved.tools["flow"]["tool"], "drill");
  EXPECT_DOUBLE_EQ(saved.tools["flow"]["sizes_m"]["drill"].get<double>(), 0.0125);
  const LiveResult again = recover_briefly(dir, "flow");
  EXPECT_NE(again.overlay.find("flow drill 12 mm"), std::string::npos) << again.overlay;

  for (const auto& [field, value, needle] :
       {std::tuple<const char*, nlohmann::json, const char*>{"tool", "dril",
                                                             "tools.flow.tool: \"dril\""},
        {"sizes_m", {{"drill", 5.0}}, "tools.flow.sizes_m.drill: 5.0: expected a size in metres"},
        {"sizes_m", {{"blob", 0.01}}, "tools.flow.sizes_m.blob"}}) {
    SessionDocument doc = saved;
    doc.tools["flow"][field] = value;
    save_session(doc, dir);
    try {
      recover_briefly(dir, "flow");
      ADD_FAILURE() << "recovered with tools.flow." << field << " = " << value.dump();
    } catch (const UsageError& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find((dir / "session.json").string()), std::string::npos) << what;
      EXPECT_NE(what.find(needle), std::string::npos) << "wanted " << needle << " in " << what;
    }
  }
}

// A session folder that cannot be made is bad input with the reason, and --recover of a folder
// that does not exist leaves nothing behind (it was exit code 1 "cannot create the session
// folder", and the lock made the missing folder). (A folder that is not writable is refused the
// same way; as root, which these tests may run as, every folder is writable.)
TEST_F(LiveRun, ASessionFolderThatCannotBeMadeOrRecoveredIsBadInput) {
  const fs::path dir = fresh_dir("run_bad_folder");
  std::ofstream(dir / "a_file") << "not a folder";
  LiveOptions o = brief_options("sketch", dir / "a_file" / "session", 0.1);
  try {
    run_in_small_window(o);
    ADD_FAILURE() << "ran in " << o.session_dir;
  } catch (const UsageError& e) {
    EXPECT_NE(std::string(e.what()).find("cannot create the session folder (Not a directory)"),
              std::string::npos)
        << e.what();
  }
  o.session_dir = dir / "missing";
  o.recover = true;
  try {
    run_in_small_window(o);
    ADD_FAILURE() << "recovered " << o.session_dir;
  } catch (const UsageError& e) {
    EXPECT_NE(std::string(e.what()).find("missing: no such folder"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(o.session_dir));
}

// A stop request (what Ctrl-C and SIGTERM make in `sculptbench run`) ends every tool's session
// as Esc does, with the save on exit (the signals killed the process: everything since the last
// autosave, or the whole session, was lost).
TEST_F(LiveRun, AStopRequestEndsTheSessionWithItsSave) {
  for (const char* tool : {"sketch", "rake", "flow"}) {
    SCOPED_TRACE(tool);
    const LiveOptions o =
        brief_options(tool, fresh_dir(std::string("run_stop_") + tool) + "/session", 30.0);
    const LiveResult r = run_in_small_window(o, [&](render::StereoWindow&, int frame, double) {
      if (frame == 4)
        request_live_stop();
    });
    clear_live_stop();
    EXPECT_EQ(r.exit_reason, "signal");
    EXPECT_EQ(r.frames, 4);
    EXPECT_EQ(r.saves, 1);  // the save on exit
    EXPECT_TRUE(fs::exists(o.session_dir / "session.json"));
    EXPECT_NEAR(load_session(o.session_dir).time_s, 0.08, 1e-9);
  }
}

// Every tool shares S (save now: the session folder holds the tool's file before the session
// ends) and Esc (quit at once, long before exit_after_s).
TEST_F(LiveRun, EveryToolSavesOnSAndQuitsOnEscape) {
  const std::pair<const char*, const char*> tools[] = {
      {"sketch", "session.json"}, {"rake", "rake_mesh.ply"}, {"flow", "flow_mesh.ply"}};
  for (const auto& [tool, file] : tools) {
    SCOPED_TRACE(tool);
    render::WindowOptions wo;
    wo.width = 320;
    wo.height = 200;
    render::StereoWindow window(wo);
    LiveOptions o;
    o.tool = tool;
    o.session_dir = fresh_dir(std::string("run_keys_") + tool) + "/session";
    o.frame_s = 0.02;
    o.exit_after_s = 30.0;
    bool saved_before_exit = false;
    const LiveResult r = run_live(window, o, [&](render::StereoWindow& w, int frame, double) {
      if (frame == 3) w.inject_key('S');
      if (frame == 5) saved_before_exit = fs::exists(o.session_dir / file);
      if (frame == 6) w.inject_key(render::kKeyEscape);
    });
    EXPECT_TRUE(saved_before_exit);
    EXPECT_EQ(r.exit_reason, "escape");
    EXPECT_EQ(r.frames, 6);  // the Esc frame draws nothing
    EXPECT_LT(r.session_s, 1.0);
    EXPECT_GE(r.saves, 2);  // S, and the save on exit
  }
}

// The rake and the flow tool keep their model in the session as the sketch does: autosaved
// while the session runs (a crash loses at most an interval), saved on exit, and --recover goes
// on from it. (They used to write only their output file at exit and ignore --recover: the
// saved surface was replaced by a fresh sphere.)
TEST_F(LiveRun, RakeAndFlowSessionsAutosaveAndRecoverGoesOnFromTheirModel) {
  const fs::path flow_dir = fresh_dir("run_flow_recover") + "/session";
  bool autosaved_pull = false;
  const FlowLive pulled =
      pull_live_in(flow_dir, false, 0.5, [&](render::StereoWindow&, int frame, double) {
        if (frame == 199) {  // 0.76 s after the grab ended, before the save on exit
          const SessionDocument doc = load_session(flow_dir);
          autosaved_pull =
              doc.meshes.count(kLiveFlowMesh) != 0 && max_z_m(doc.meshes.at(kLiveFlowMesh)) > 0.09;
        }
      });
  EXPECT_TRUE(autosaved_pull);
  ASSERT_EQ(pulled.result.flow_operations, 1);
  recover_briefly(flow_dir, "flow");
  const FlowLive again = read_flow_output(flow_dir);
  EXPECT_EQ(again.vertices, pulled.vertices);
  EXPECT_EQ(again.max_z_m, pulled.max_z_m);
  const SessionDocument flow_doc = load_session(flow_dir);
  EXPECT_NEAR(flow_doc.time_s, 4.2, 1e-9);  // the clock goes on
  ASSERT_FALSE(flow_doc.history.empty());
  EXPECT_EQ(flow_doc.history.front(), "flow: grab 1");

  const fs::path rake_dir = fresh_dir("run_rake_recover") + "/session";
  const LiveResult scraped = scrape_live_in(rake_dir, false);
  ASSERT_GT(scraped.removed_m3, 1e-6);
  const auto volume = [](const modeling::TriMesh& m) {
    return modeling::compute_mesh_info(m).volume.value_or(0.0);
  };
  const double scraped_volume = volume(load_session(rake_dir).meshes.at(kLiveClayMesh));
  EXPECT_NEAR(recover_briefly(rake_dir, "rake").removed_m3, 0.0, 1e-12);  // none in this run
  EXPECT_NEAR(volume(modeling::read_mesh(rake_dir / "rake_mesh.ply")), scraped_volume, 1e-9);
  EXPECT_NEAR(volume(load_session(rake_dir).meshes.at(kLiveClayMesh)), scraped_volume, 1e-15);
}

// The tool's output file cannot be written (a folder stands where rake_mesh.ply goes): S warns
// and the session goes on, its save beside it still made; on exit the session is saved first,
// with the stroke, and the run then fails naming the file. (S ended the session with exit code
// 1, and the exit's failure came before the save, losing what followed the last autosave.)
TEST_F(LiveRun, AnOutputFileThatCannotBeWrittenWarnsOnSAndFailsOnlyAfterTheSaveOnExit) {
  const fs::path dir = fresh_dir("run_rake_output") + "/session";
  fs::create_directories(dir / "rake_mesh.ply" / "in_the_way");
  bool saved_on_s = false;
  try {
    // The stroke of scrape_live_in, then S.
    scrape_live_in(dir, false, 30.0, [&](render::StereoWindow& w, int frame, double) {
      if (frame == 120)
        w.inject_key('S');
      if (frame == 125) {
        saved_on_s = fs::exists(dir / "session.json") && !load_session(dir).history.empty();
      }
    });
    ADD_FAILURE() << "the run should fail on exit";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("rake_mesh.ply"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("holds the model"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(saved_on_s);
  const SessionDocument doc = load_session(dir);
  EXPECT_NEAR(doc.time_s, 3.0, 1e-9);  // saved on exit: the session ran to its end
  ASSERT_EQ(doc.meshes.count(kLiveClayMesh), 1U);
  ASSERT_FALSE(doc.history.empty());
  EXPECT_EQ(doc.history.front(), "rake: stroke 1");
}

// --recover keeps the whole document: the sketch writes back its metaballs with everything else
// the session held (a clay mesh, the calibration, other tools' settings, the history's labels,
// the clock). It used to keep only the metaballs, and its first save removed the clay's file.
TEST_F(LiveRun, RecoverKeepsWhatTheSessionHeldBesideTheSketch) {
  const fs::path dir = fresh_dir("run_recover_all") + "/session";
  SessionDocument doc;
  doc.metaballs.emplace();
  doc.metaballs->model.balls.push_back({Eigen::Vector3d(0.0, 0.0, 4.0), 2.0});
  doc.meshes.emplace("clay", modeling::make_icosphere(0.1, 1));
  doc.calibration_file = "calibration.json";
  doc.tools = {{"rake", {{"material", "medium_oil_clay"}}}};
  doc.history = {"rake: stroke 1", "rake: stroke 2"};
  doc.time_s = 42.0;
  save_session(doc, dir);
  const LiveResult r = recover_briefly(dir, "sketch", 0.05);
  EXPECT_EQ(r.metaballs, 1U);
  EXPECT_EQ(r.saves, 1);  // unchanged: only the save on exit
  const SessionDocument back = load_session(dir);
  ASSERT_EQ(back.meshes.count("clay"), 1U);
  EXPECT_EQ(back.meshes.at("clay").n_vertices(), doc.meshes.at("clay").n_vertices());
  EXPECT_EQ(back.calibration_file, "calibration.json");
  EXPECT_TRUE(back.tools.contains("rake"));
  EXPECT_TRUE(back.tools.contains("sketch"));
  EXPECT_EQ(back.history, doc.history);
  EXPECT_NEAR(back.time_s, 42.2, 1e-9);
  ASSERT_TRUE(back.metaballs.has_value());
  EXPECT_EQ(back.metaballs->model.balls.size(), 1U);
}

// Two sessions in one folder would remove each other's files: the second is refused (exit code
// 2) while the first holds the folder.
TEST_F(LiveRun, ASecondSessionInAFolderInUseIsRefused) {
  const fs::path dir = fresh_dir("run_locked") + "/session";
  const SessionLock held(dir);
  for (const char* tool : {"sketch", "rake", "flow"}) {
    const auto r =
        run_sculptbench({"run", "--tool", tool, "--session", dir.string(), "--exit-after", "0.1"});
    EXPECT_EQ(r.exit_code, 2) << tool << ": " << r.err;
    EXPECT_NE(r.err.find("in use by another sculptbench session"), std::string::npos) << r.err;
  }
  EXPECT_FALSE(fs::exists(dir / "session.json"));
}

TEST(LiveRunFlow, AMissingMeshIsBadInput) {
  const auto r = run_sculptbench({"run", "--tool", "flow", "--mesh", "/nonexistent/scan.ply"});
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("/nonexistent/scan.ply"), std::string::npos) << r.err;
  const auto r2 = run_sculptbench({"run", "--tool", "sketch", "--mesh", "x.ply"});
  EXPECT_EQ(r2.exit_code, 2) << r2.err;
  EXPECT_NE(r2.err.find("--mesh"), std::string::npos) << r2.err;
}

}  // namespace
}  // namespace sb::app
