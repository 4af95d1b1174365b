// `sculptbench script FILE --out DIR [--replay RECORDING]`: runs a scripted session
// (docs/scripted-sessions.md) on the virtual clock through the simulated workstation and the
// haptic loop, and writes what the devices reported and what the loop sent (app/script_session.h).
// With --replay the devices are the recording's instead of the simulated workstation's.
#include <iostream>
#include <memory>

#include "app/command.h"
#include "app/script.h"
#include "app/script_session.h"

namespace sb::app {

void add_script_command(CLI::App& app, CommandContext ctx) {
  auto* sub = app.add_subcommand("script", "Run a scripted session on the virtual clock");
  struct Options {
    std::string file;
    ScriptRunOptions run;
  };
  auto o = std::make_shared<Options>();
  sub->add_option("FILE", o->file, "Script (format sculptbench-script, version 1 or 2)")->required();
  sub->add_option("--out", o->run.out_dir, "Folder for the recording, CSVs and summary")->required();
  sub->add_option("--replay", o->run.replay_path,
                  "Replay this recording (recording.sbrec) instead of simulating the devices");
  sub->add_option("--config", o->run.devices_path,
                  "Device configuration (docs/devices.md); default: the simulated workstation");
  auto* calibration = sub->add_option("--calibration", o->run.calibration_path,
                                      "Calibration from `sculptbench calibrate` (tracker frames, gravity compensation)");
  sub->add_flag("--nominal", o->run.nominal,
                "No calibration, on purpose: the workstation's nominal tracker frames and no gravity "
                "compensation, without the warning (scripts authored for the workstation as mounted)")
      ->excludes(calibration);
  on_chosen(sub, ctx, [o, ctx]() {
    const Script script = load_script(o->file);
    const ScriptRunResult r = run_script(script, o->run);
    if (ctx.global->json) {
      std::cout << r.summary.dump(2) << "\n";
    } else {
      std::cout << o->file << ": " << r.ticks << " ticks at " << script.loop_rate_hz
                << " Hz, max force right " << r.summary["hands"]["right"]["max_force_n"].get<double>()
                << " N, left " << r.summary["hands"]["left"]["max_force_n"].get<double>()
                << " N; wrote " << o->run.out_dir << "\n";
    }
    return 0;
  });
}

}  // namespace sb::app
