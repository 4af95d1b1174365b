#include "app/device_config.h"

#include <cmath>
#include <numbers>
#include <random>

#include <nlohmann/json.hpp>

#include "app/command.h"
#include "app/json_input.h"

namespace sb::app {
namespace {

Eigen::Isometry3d jitter(const Eigen::Isometry3d& t, std::mt19937_64& rng, double metres, double degrees) {
  std::normal_distribution<double> n(0.0, 1.0);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Eigen::Isometry3d out = t;
  out.translation() += Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized() * metres * u(rng);
  out.linear() = Eigen::AngleAxisd(degrees * std::numbers::pi / 180.0 * u(rng),
                                   Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized())
                     .toRotationMatrix() *
                 out.linear();
  return out;
}

[[noreturn]] void fail(const std::string& file, const std::string& field, const std::string& what) {
  throw UsageError(file + ": " + field + ": " + what);
}

double number(const nlohmann::json& j, const std::string& file, const std::string& field, double lo, double hi) {
  if (!j.is_number()) {
    fail(file, field, "found " + json_excerpt(j) + "; expected a number");
  }
  const double v = j.get<double>();
  if (!std::isfinite(v) || v < lo || v > hi) {
    fail(file, field,
         "found " + json_excerpt(j) + "; expected a number in [" + std::to_string(lo) + ", " +
             std::to_string(hi) + "]");
  }
  return v;
}

}  // namespace

void randomise_mounting(haptics::sim::SimConfig& c, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  for (auto& m : c.mounts) {
    m.T_world_base = jitter(m.T_world_base, rng, 0.03, 3.0);
    m.T_wrist_tracker = jitter(m.T_wrist_tracker, rng, 0.015, 8.0);
  }
  c.T_world_head_ref = jitter(c.T_world_head_ref, rng, 0.05, 5.0);
  c.T_head_tracker = jitter(c.T_head_tracker, rng, 0.02, 5.0);
}

DeviceConfig default_device_config() { return DeviceConfig{}; }

DeviceConfig load_device_config(const std::string& path) {
  DeviceConfig cfg;
  cfg.file = path;
  const nlohmann::json j = read_json_file(path, "a device configuration (docs/devices.md)");
  if (!j.is_object() || j.value("format", nlohmann::json()) != "sculptbench-devices") {
    fail(path, "format",
         "found " +
             (j.is_object() ? json_excerpt(j.value("format", nlohmann::json())) : json_excerpt(j)) +
             "; expected \"sculptbench-devices\"");
  }
  if (!j.contains("version") || !j["version"].is_number_integer() ||
      j["version"].get<long long>() != 1) {
    fail(path, "version",
         "found " + (j.contains("version") ? json_excerpt(j["version"]) : std::string("nothing")) +
             "; expected 1");
  }
  const nlohmann::json workstation = j.value("workstation", nlohmann::json("sim"));
  if (workstation != "sim") {
    fail(path, "workstation",
         "found " + json_excerpt(workstation) +
             "; this build drives \"sim\" (the simulated workstation); hardware "
             "drivers are configured per device under \"devices\"");
  }
  if (j.contains("sim")) {
    const auto& s = j["sim"];
    if (!s.is_object()) fail(path, "sim", "expected an object");
    if (s.contains("seed")) cfg.sim.seed = static_cast<std::uint64_t>(number(s["seed"], path, "sim.seed", 0, 1e15));
    if (s.contains("tracker_noise_m")) cfg.sim.tracker_noise_m = number(s["tracker_noise_m"], path, "sim.tracker_noise_m", 0, 0.01);
    if (s.contains("tracker_noise_rad")) cfg.sim.tracker_noise_rad = number(s["tracker_noise_rad"], path, "sim.tracker_noise_rad", 0, 0.1);
    if (s.contains("wrist_mass_kg")) {
      const double m = number(s["wrist_mass_kg"], path, "sim.wrist_mass_kg", 0.05, 5.0);
      for (auto& a : cfg.sim.arms) a.wrist_mass_kg = m;
    }
    if (s.contains("mounting")) {
      if (!s["mounting"].is_string()) fail(path, "sim.mounting", "expected \"default\" or \"random\"");
      cfg.mounting = s["mounting"].get<std::string>();
      if (cfg.mounting != "default" && cfg.mounting != "random") {
        fail(path, "sim.mounting", "found \"" + cfg.mounting + "\"; expected \"default\" or \"random\"");
      }
    }
    if (s.contains("mounting_seed")) {
      cfg.mounting_seed = static_cast<std::uint64_t>(number(s["mounting_seed"], path, "sim.mounting_seed", 0, 1e15));
    }
  }
  if (cfg.mounting == "random") {
    randomise_mounting(cfg.sim, cfg.mounting_seed);
  }
  return cfg;
}

}  // namespace sb::app
