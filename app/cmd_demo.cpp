// `sculptbench demo --out DIR`: the main job, on the simulated workstation. It grows with every
// capability; today it
//   1. calibrates the simulated workstation (trackers, screen, gravity compensation), unless
//      --calibration names a calibration to use,
//   2. runs a scripted session (the virtual user presses an implicit sphere) through the haptic
//      loop with that calibration,
//   3. builds the starting models (a subdivided icosphere and a torus), writes them as mesh
//      files, reads them back through the validating loader, reports their mesh-info and writes
//      a stereo frame of them,
//   4. polygonises the metaball teddy in mid-animation and renders it in stereo,
//   5. embosses a stroke onto the icosphere by surface flow,
//   6. sketches a teddy bear with both hands, rigs it and records a wave (stereo frames of the
//      sketch and of the animation),
//   7. fits B-spline surfaces and writes STEP and IGES,
//   8. scrapes a clay buck with a curved rake,
//   9. scrapes a car-body section with a rake held in both hands (a scripted session),
//  10. pulls a nose out of a head by surface flow (a scripted session),
//  11. drills both eyes through that head, makes a cup with a torus handle, grows a starfish
//      by strokes in the air and embosses and drills a bank by surface flow (scripted sessions:
//      the flow.tool event's drill, blend and emboss).
// Steps 1, 2, 4 and 5 run the same subcommands a user would (this executable, spawned), each
// writing its JSON report to DIR/reports/. Every scripted session runs with the calibration of
// step 1 (or --calibration), as a person calibrates first and then works.
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>

#include <fcntl.h>
#include <nlohmann/json.hpp>
#include <spawn.h>
#include <spdlog/spdlog.h>
#include <sys/wait.h>
#include <unistd.h>

#include "app/calibration_support.h"
#include "app/cli_checks.h"
#include "app/command.h"
#include "app/demo_stereo.h"
#include "app/json_input.h"
#include "app/mesh_report.h"
#include "calibration/calibration_file.h"
#include "modeling/mesh/mesh_io.h"
#include "modeling/mesh/primitives.h"

namespace sb::app {
namespace fs = std::filesystem;

extern "C" char** environ;

namespace {

struct DemoOptions {
  std::string out = "out/demo";
  int sphere_subdivisions = 4;
  std::string calibration;  // use this instead of calibrating
  std::string examples = SB_EXAMPLES_DIR;
};

// Runs this executable with `args`, its stdout into `report` (JSON), its stderr to ours.
void run_step(const std::string& name, std::vector<std::string> args, const fs::path& report) {
  std::vector<std::string> argv_s = {"/proc/self/exe", "--json"};
  argv_s.insert(argv_s.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& a : argv_s) {
    argv.push_back(a.data());
  }
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 1, report.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, "/proc/self/exe", &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0) {
    throw std::runtime_error("demo step " + name + ": cannot start: " + std::strerror(rc));
  }
  int status = 0;
  waitpid(pid, &status, 0);
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    throw std::runtime_error("demo step " + name + " failed (exit " +
                             std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status)) +
                             "); its report is " + report.string());
  }
}

int run_demo(const DemoOptions& o, const GlobalOptions& global) {
  std::error_code ec;
  // Before any step: every step after the first would fail on it.
  if (!o.calibration.empty()) {
    require_input_file(o.calibration, kCalibrationExpected);
    try {
      calibration::load_calibration(o.calibration);  // its every field, as the steps will read it
    } catch (const calibration::CalibrationFileError& e) {
      throw UsageError(std::string("--calibration: ") + e.what());
    }
  }
  fs::create_directories(fs::path(o.out) / "reports", ec);
  if (ec) {
    throw UsageError("--out " + o.out + ": cannot create the folder: " + ec.message());
  }
  const fs::path examples(o.examples);
  if (!fs::is_directory(examples / "scripts") || !fs::is_directory(examples / "metaballs")) {
    throw UsageError("--examples " + o.examples + ": expected the repository's examples folder (scripts/, metaballs/)");
  }
  const fs::path out(o.out);
  const fs::path reports = out / "reports";
  auto say = [&](const std::string& line) {
    if (!global.json) std::cout << "demo: " << line << std::endl;
  };

  // 1. Calibration.
  std::string calib = o.calibration;
  if (calib.empty()) {
    calib = (out / "calibration.json").string();
    say("calibrating the simulated workstation (registration, screen, gravity compensation)");
    run_step("calibrate", {"calibrate", "--procedure", "all", "--out", calib, "--comfort-points", "4"},
             reports / "calibrate.json");
  }
  // 2. A scripted session through the haptic loop, with that calibration.
  say("running the scripted session examples/scripts/press-sphere.json with " + calib);
  run_step("script", {"script", (examples / "scripts" / "press-sphere.json").string(), "--calibration", calib,
                      "--out", (out / "session").string()},
           reports / "script.json");
  struct Model {
    std::string file;
    modeling::TriMesh mesh;
    modeling::MeshWriteOptions write;
  };
  // The workbench frame is in metres: models sized to sit on a 1 m x 0.6 m screen.
  std::vector<Model> models;
  models.push_back({"icosphere.ply",
                    modeling::make_icosphere(0.12, o.sphere_subdivisions, {-0.16, 0.0, 0.0}),
                    {.binary = true}});
  modeling::TriMesh torus = modeling::make_torus(0.1, 0.035, 96, 48);
  for (const auto v : torus.vertices()) {
    torus.point(v) += OpenMesh::Vec3d(0.16, 0.0, 0.0);
  }
  models.push_back({"torus.obj", std::move(torus), {}});

  nlohmann::json report = nlohmann::json::array();
  for (const auto& m : models) {
    const fs::path path = fs::path(o.out) / m.file;
    modeling::write_mesh(m.mesh, path, m.write);
    modeling::MeshLoadReport load;
    const auto back = modeling::read_mesh(path, &load);
    const auto info = modeling::compute_mesh_info(back, load.repairs());
    if (global.json) {
      auto j = mesh_info_json(info);
      j["file"] = path.string();
      report.push_back(j);
    } else {
      std::cout << mesh_info_text(path.string(), info);
    }
  }
  std::vector<const modeling::TriMesh*> stereo_meshes;
  for (const auto& m : models) {
    stereo_meshes.push_back(&m.mesh);
  }
  const nlohmann::json stereo = write_demo_stereo(stereo_meshes, o.out);

  // 4. The metaball teddy in mid-wave, in stereo.
  say("polygonising the metaball teddy at t = 0.5 s and rendering it");
  run_step("metaballs", {"metaballs", (examples / "metaballs" / "teddy.json").string(), "--out",
                         (out / "teddy.ply").string(), "--time", "0.5"},
           reports / "metaballs.json");
  run_step("render teddy", {"render", (out / "teddy.ply").string(), "--fit", "--output", "sbs", "--size", "640x400",
                            "--out", (out / "teddy_sbs.png").string()},
           reports / "render_teddy.json");
  // 5. Surface flow: emboss a stroke over the icosphere.
  say("embossing a stroke onto the icosphere by surface flow");
  run_step("flow", {"flow", (out / "icosphere.ply").string(), (out / "icosphere_embossed.ply").string(), "--op",
                    "emboss", "--stroke", "-0.22,0.1,0.05;-0.16,0.12,0.05;-0.1,0.1,0.05", "--blob-radius", "0.025"},
           reports / "flow.json");
  run_step("render embossed", {"render", (out / "icosphere_embossed.ply").string(), "--fit", "--output", "sbs",
                               "--size", "640x400", "--out", (out / "embossed_sbs.png").string()},
           reports / "render_embossed.json");
  // 6. Sketching with both hands: the teddy script drives the two-hand posture state machine
  //    (docs/sketching.md) on the simulated workstation: six balls and four metalines, a
  //    skeleton of thirteen joints, a wave of the right paw in four key frames; the script
  //    renders stereo frames while sketching and of the wave, and its model is shown again.
  //    Like every scripted session below it runs with the calibration of step 1, as a person
  //    calibrates first and then works (the virtual user carries its arms' weight where the
  //    compensation does not).
  say("sketching a teddy bear with both hands and making it wave (examples/scripts/sketch-teddy.json)");
  run_step("sketch", {"script", (examples / "scripts" / "sketch-teddy.json").string(), "--calibration", calib, "--out",
                      (out / "sketch").string()},
           reports / "sketch.json");
  run_step("render sketch", {"render", (out / "sketch" / "sketch_mesh.obj").string(), "--fit",
                             "--output", "sbs", "--size", "640x400", "--out",
                             (out / "sketch_sbs.png").string()},
           reports / "render_sketch.json");
  // 7. High-quality surface out: the embossed region of the icosphere as a B-spline, in STEP.
  say("fitting a B-spline surface to the embossed region and writing it as STEP");
  run_step("nurbs", {"nurbs", (out / "icosphere_embossed.ply").string(), "--out",
                     (out / "embossed_region.step").string(), "--at", "-0.16,0.12,0.0", "--radius",
                     "0.06", "--tolerance", "2e-4"},
           reports / "nurbs.json");
  // 8. Clay scraping: a buck of clay scraped with a curved rake in three passes (the groove's
  //    floor is the swept arc), then the middle groove's floor out as a B-spline surface.
  say("scraping a clay buck with a curved rake, and the scraped floor out as IGES");
  modeling::write_mesh(modeling::make_box({-0.1, -0.05, -0.1}, {0.1, 0.0, 0.1}, 48),
                       out / "clay_buck.ply", {.binary = true});
  run_step("scrape", {"scrape", (out / "clay_buck.ply").string(), (out / "clay_scraped.ply").string(),
                      "--width", "0.05", "--sagitta", "0.006",
                      "--pass", "-0.045,-0.002,-0.12;-0.045,-0.002,0.12",
                      "--pass", "0,-0.002,-0.12;0,-0.002,0.12",
                      "--pass", "0.045,-0.002,-0.12;0.045,-0.002,0.12"},
           reports / "scrape.json");
  run_step("render scraped", {"render", (out / "clay_scraped.ply").string(), "--fit", "--output",
                              "sbs", "--size", "640x400", "--head", "0,0.45,0.55",
                              "--model-scale", "0.85", "--out",  // the whole buck in view
                              (out / "scraped_sbs.png").string()},
           reports / "render_scraped.json");
  run_step("nurbs scraped", {"nurbs", (out / "clay_scraped.ply").string(), "--out",
                             (out / "scraped_groove.igs").string(), "--at", "0,-0.007,0",
                             "--radius", "0.018", "--tolerance", "1e-4"},
           reports / "nurbs_scraped.json");
  // 9. The same tool held in both hands: a rake pulled through a clay buck by the virtual user
  //    through the haptic loop and the force guards, seven passes into a rounded car-body
  //    section, with an undo and a redo of the last stroke.
  say("scraping a car-body section with a rake held in both hands (examples/scripts/rake-car-body.json)");
  run_step("rake", {"script", (examples / "scripts" / "rake-car-body.json").string(), "--calibration", calib, "--out",
                    (out / "rake").string()},
           reports / "rake.json");
  // 10. Surface flow by hand: the virtual user's right hand grabs a sphere and pulls a nose out
  //     of it, then pushes two eye sockets in, feeling the spring through its force guard.
  say("pulling a nose out of a head by surface flow (examples/scripts/flow-head.json)");
  run_step("flow head", {"script", (examples / "scripts" / "flow-head.json").string(), "--calibration", calib, "--out",
                         (out / "flow_head").string()},
           reports / "flow_head.json");
  // 11. The other flow tools by hand: cylinders drilled right through the head (genus 2), and a
  //     cup blended, hollowed and given a torus handle (genus 1).
  say("drilling the eyes through the head (examples/scripts/flow-head-eyes.json)");
  run_step("flow head eyes",
           {"script", (examples / "scripts" / "flow-head-eyes.json").string(), "--calibration", calib, "--out",
            (out / "flow_head_eyes").string()},
           reports / "flow_head_eyes.json");
  say("blending and drilling a cup with a handle (examples/scripts/flow-cup.json)");
  run_step("flow cup", {"script", (examples / "scripts" / "flow-cup.json").string(), "--calibration", calib, "--out",
                        (out / "flow_cup").string()},
           reports / "flow_cup.json");
  say("embossing a starfish out of a sphere (examples/scripts/flow-starfish.json)");
  run_step("flow starfish",
           {"script", (examples / "scripts" / "flow-starfish.json").string(), "--calibration", calib, "--out",
            (out / "flow_starfish").string()},
           reports / "flow_starfish.json");
  say("embossing a sign and drilling a coin slot (examples/scripts/flow-bunny-bank.json)");
  run_step("flow bunny bank",
           {"script", (examples / "scripts" / "flow-bunny-bank.json").string(), "--calibration", calib, "--out",
            (out / "flow_bunny_bank").string()},
           reports / "flow_bunny_bank.json");
  if (global.json) {
    nlohmann::json steps = nlohmann::json::object();
    for (const auto& e : fs::directory_iterator(reports)) {
      std::ifstream in(e.path());
      try {
        steps[e.path().stem().string()] = nlohmann::json::parse(in);
      } catch (const nlohmann::json::exception&) {
        steps[e.path().stem().string()] = nullptr;
      }
    }
    std::cout << nlohmann::json{{"out", o.out}, {"calibration", calib}, {"models", report},
                                {"stereo", stereo}, {"steps", steps}}
                     .dump(2)
              << "\n";
  } else {
    std::cout << "demo: wrote " << models.size() << " models to " << o.out << "\n";
    for (const auto& f : stereo.value("files", nlohmann::json::array())) {
      std::cout << "demo: wrote stereo frame " << f.get<std::string>() << "\n";
    }
  }
  return 0;
}

}  // namespace

void add_demo_command(CLI::App& app, CommandContext ctx) {
  auto* sub = app.add_subcommand("demo", "Run the demonstration session on the simulated workstation");
  auto o = std::make_shared<DemoOptions>();
  sub->add_option("--out", o->out, "Folder for everything the demo writes")->capture_default_str();
  sub->add_option("--sphere-subdivisions", o->sphere_subdivisions, "Icosphere subdivision level")
      ->check(finite_range(0, 7))
      ->capture_default_str();
  sub->add_option("--calibration", o->calibration,
                  "Use this calibration instead of calibrating the simulated workstation first");
  sub->add_option("--examples", o->examples, "The examples folder (scripts, metaballs)")->capture_default_str();
  on_chosen(sub, ctx, [ctx, o]() { return run_demo(*o, *ctx.global); });
}

}  // namespace sb::app
