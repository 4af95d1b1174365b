// Runs a scripted session on the virtual clock: the simulated workstation's virtual user follows
// the script, the haptic loop runs on it (or on a recording, for replay), the script's haptics.*
// events build the haptic scene, and everything the loop saw and did is written to a folder:
// recording.sbrec (docs/recording-format.md), samples_trackers.csv, samples_gloves.csv,
// samples_buttons.csv, forces.csv, events.csv, postures.csv and summary.json.
//
// With a calibration (ScriptRunOptions::calibration_path) measured on the same devices, the loop
// uses its tracker frames and gravity compensation; without one, or with one from other devices
// or mountings (warned about), it uses the workstation's nominal frames (the drawing's arm and
// head-tracker placement, which differ from the simulated mounts by a few millimetres and
// degrees on purpose) and no compensation.
//
// Threading: the calling thread runs everything (single-threaded in virtual time).
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "app/script.h"

namespace sb::app {

struct ScriptRunOptions {
  std::string out_dir;
  std::string replay_path;  // non-empty: devices come from this recording instead of the sim
  std::string devices_path;      // device configuration (docs/devices.md); "" for the default
  std::string calibration_path;  // calibration file (docs/calibration.md); "" for none
  bool nominal = false;  // no calibration on purpose (`--nominal`): no warning about it
};

struct ScriptRunResult {
  std::uint64_t ticks = 0;
  nlohmann::json summary;  // also written to summary.json
};

// The drawing's arm base placement (what the loop uses before calibration).
Eigen::Isometry3d nominal_T_world_base(int hand);
Eigen::Isometry3d nominal_T_world_head_ref();

// Throws UsageError for an unusable output folder or recording; std::runtime_error on I/O.
ScriptRunResult run_script(const Script& script, const ScriptRunOptions& options);

}  // namespace sb::app
