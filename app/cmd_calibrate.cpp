// `sculptbench calibrate --config DEVICES --procedure registration|screen|gravity|all --out CALIB`:
// runs the calibration procedures (calibration/sim_procedures.h) with console guidance and
// writes the calibration file atomically. On the simulated workstation it also scores the
// result against the simulator's truth, which no other part of the system sees.
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <numbers>

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "app/cli_checks.h"
#include "app/command.h"
#include "app/device_config.h"
#include "calibration/calibration_file.h"
#include "calibration/sim_procedures.h"

namespace sb::app {
namespace {

struct CalibrateOptions {
  std::string config;
  std::string procedure = "all";
  std::string out;
  std::string in;
  double user_arm_share = 0.0;
  double user_arm_weight_n = 35.0;
  int comfort_points = 8;
};

double angle_deg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return std::abs(Eigen::AngleAxisd(a.transpose() * b).angle()) * 180.0 / std::numbers::pi;
}

nlohmann::json truth_errors(const calibration::Calibration& c, const haptics::sim::SimConfig& sim) {
  nlohmann::json j = nlohmann::json::object();
  for (int h = 0; h < haptics::kHands; ++h) {
    const std::string key = haptics::hand_name(h);
    const auto it = c.trackers.find(key);
    if (it == c.trackers.end()) continue;
    const auto& m = sim.mounts[static_cast<std::size_t>(h)];
    j[key] = {{"translation_mm", (it->second.T_world_base.translation() - m.T_world_base.translation()).norm() * 1e3},
              {"rotation_deg", angle_deg(it->second.T_world_base.linear(), m.T_world_base.linear())},
              {"hand_offset_mm", (it->second.p_tracker - m.T_wrist_tracker.inverse().translation()).norm() * 1e3}};
  }
  if (const auto it = c.trackers.find("head"); it != c.trackers.end()) {
    j["head"] = {{"translation_mm", (it->second.T_world_base.translation() - sim.T_world_head_ref.translation()).norm() * 1e3},
                 {"rotation_deg", angle_deg(it->second.T_world_base.linear(), sim.T_world_head_ref.linear())}};
  }
  return j;
}

nlohmann::json effort_json(const calibration::ComfortReport& r) {
  return {{"points", r.points},
          {"mean_without_n", r.effort.mean_without_n},
          {"mean_with_n", r.effort.mean_with_n},
          {"max_without_n", r.effort.max_without_n},
          {"max_with_n", r.effort.max_with_n},
          {"reduction", r.effort.reduction()},
          {"min_reduction", r.effort.min_reduction}};
}

int run_calibrate(const CalibrateOptions& o, const GlobalOptions& g) {
  const DeviceConfig devices = o.config.empty() ? default_device_config() : load_device_config(o.config);
  const bool want_reg = o.procedure == "registration" || o.procedure == "all";
  const bool want_screen = o.procedure == "screen" || o.procedure == "all";
  const bool want_gravity = o.procedure == "gravity" || o.procedure == "all";

  calibration::Calibration c;
  if (!o.in.empty()) {
    c = calibration::load_calibration(o.in);
    for (const auto& w : calibration::check_devices(c, calibration::sim_identities(devices.sim))) {
      spdlog::warn("{}: {}", o.in, w);
    }
  }
  if (o.procedure == "screen" && !c.trackers.count("right")) {
    throw UsageError("--procedure screen: needs a registered right hand; pass --in CALIB from a registration, or use --procedure all");
  }
  require_output_path("--out", o.out);

  // Guidance goes to the console: stdout, or stderr when stdout carries JSON.
  FILE* guide_to = g.json ? stderr : stdout;
  calibration::SimCalibrationSession session(devices.sim, calibration::ProcedureOptions{},
                                             [guide_to](const std::string& line) {
                                               std::fprintf(guide_to, ">> %s\n", line.c_str());
                                             });
  nlohmann::json report = {{"out", o.out}, {"procedure", o.procedure}, {"workstation", devices.workstation}};
  if (want_reg) {
    calibration::RegistrationReport r;
    if (auto err = session.registration(c, &r)) {
      throw std::runtime_error("registration failed: " + err->reason);
    }
    report["registration"] = {{"rms_mm", r.hands.rms_m * 1e3},
                              {"max_mm", r.hands.max_m * 1e3},
                              {"touch_residuals_left_mm", nlohmann::json::array()},
                              {"touch_residuals_right_mm", nlohmann::json::array()},
                              {"join_residuals_mm", nlohmann::json::array()},
                              {"head_residuals_mm", nlohmann::json::array()},
                              {"retaken_samples", r.retaken_samples},
                              {"rest_windows", r.rest_windows}};
    for (double v : r.hands.touch_residuals_left_m) report["registration"]["touch_residuals_left_mm"].push_back(v * 1e3);
    for (double v : r.hands.touch_residuals_right_m) report["registration"]["touch_residuals_right_mm"].push_back(v * 1e3);
    for (double v : r.hands.join_residuals_m) report["registration"]["join_residuals_mm"].push_back(v * 1e3);
    for (double v : r.head_residuals_m) report["registration"]["head_residuals_mm"].push_back(v * 1e3);
  }
  if (want_screen) {
    if (auto err = session.screen(c)) {
      throw std::runtime_error("screen registration failed: " + err->reason);
    }
    report["screen"] = {{"width_m", c.screen->width_m},
                        {"height_m", c.screen->height_m},
                        {"planarity_error_mm", c.screen->planarity_error_m * 1e3},
                        {"corner_angle_error_deg", c.screen->corner_angle_error_deg}};
  }
  if (want_gravity) {
    session.gravity(c);
    c.user_arm_share = o.user_arm_share;
    c.user_arm_weight_n = o.user_arm_weight_n;
    apply_user_arm_share(c);
    report["comfort"] = {{"left", effort_json(session.comfort(c, 0, o.comfort_points))},
                         {"right", effort_json(session.comfort(c, 1, o.comfort_points))}};
  }
  if (c.devices.empty()) {
    c.devices = calibration::sim_identities(devices.sim);
  }
  calibration::save_calibration(c, o.out);
  report["error_vs_simulator_truth"] = truth_errors(c, devices.sim);
  if (g.json) {
    std::cout << report.dump(2) << "\n";
  } else {
    if (report.contains("registration")) {
      std::printf("registration: rms %.3f mm, max %.3f mm\n", report["registration"]["rms_mm"].get<double>(),
                  report["registration"]["max_mm"].get<double>());
    }
    if (report.contains("comfort")) {
      for (const char* h : {"left", "right"}) {
        const auto& e = report["comfort"][h];
        std::printf("comfort %s: holding effort %.2f N -> %.2f N (%.1f%% less)\n", h,
                    e["mean_without_n"].get<double>(), e["mean_with_n"].get<double>(),
                    100.0 * e["reduction"].get<double>());
      }
    }
    std::printf("wrote %s\n", o.out.c_str());
  }
  return 0;
}

}  // namespace

void add_calibrate_command(CLI::App& app, CommandContext ctx) {
  auto* sub = app.add_subcommand("calibrate", "Register the trackers, the screen and gravity compensation");
  auto o = std::make_shared<CalibrateOptions>();
  sub->add_option("--config", o->config, "Device configuration (docs/devices.md); default: the simulated workstation");
  sub->add_option("--procedure", o->procedure, "What to calibrate")
      ->check(CLI::IsMember({"registration", "screen", "gravity", "all"}))
      ->capture_default_str();
  sub->add_option("--out", o->out, "Calibration file to write (atomically)")->required();
  sub->add_option("--in", o->in, "Start from this calibration (keeps what is not re-measured)");
  sub->add_option("--user-arm-share", o->user_arm_share,
                  "Share of the user's own arm weight to carry")
      ->check(finite_range(0.0, 1.0))
      ->capture_default_str();
  sub->add_option("--user-arm-weight", o->user_arm_weight_n,
                  "The user's forearm-and-hand weight, N")
      ->check(finite_range(0.0, 100.0))
      ->capture_default_str();
  sub->add_option("--comfort-points", o->comfort_points,
                  "Places at which the comfort figure is measured")
      ->check(finite_range(1, 200))
      ->capture_default_str();
  on_chosen(sub, ctx, [ctx, o]() { return run_calibrate(*o, *ctx.global); });
}

}  // namespace sb::app
