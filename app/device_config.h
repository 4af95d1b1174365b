// The device configuration (`--config DEVICES`): which workstation the commands talk to, as a
// versioned JSON file (format "sculptbench-devices", version 1; docs/devices.md). Without a file
// the simulated workstation with its default mounting is used.
//
// Threading: main thread.
#pragma once

#include <optional>
#include <string>

#include "haptics/sim/sim_workstation.h"

namespace sb::app {

struct DeviceConfig {
  std::string file;  // "" for the built-in default
  std::string workstation = "sim";
  haptics::sim::SimConfig sim;
  std::string mounting = "default";  // "default" or "random"
  std::uint64_t mounting_seed = 0;
};

// Throws UsageError (exit code 2) naming the file, the field, the value and what was expected.
DeviceConfig load_device_config(const std::string& path);
DeviceConfig default_device_config();

// Moves every tracker mounting by a seeded random amount (arm bases up to 3 cm and 3 degrees,
// trackers on the wrists 1.5 cm and 8 degrees, the head tracker's reference 5 cm and 5 degrees
// and its mount 2 cm and 5 degrees): a workstation assembled slightly differently each time.
void randomise_mounting(haptics::sim::SimConfig& config, std::uint64_t seed);

}  // namespace sb::app
