// The calibration procedures, run on the simulated workstation by a virtual user who follows the
// same guidance a person gets (DESIGN.md: a script exercises the same path as a person).
//
// Each procedure prints its guidance through a callback ("Touch reference point 3 with your LEFT
// hand, wrist turned ..."), moves the virtual user accordingly, runs the real haptic loop on a
// virtual clock, waits for the hand to be still, and averages the tracker samples over a window.
// A person takes a moment to come to rest on a mark: for up to rest_wait_s the procedure keeps
// sampling without a word until a window's positions scatter less than max_still_std_m and its
// second half's mean has moved less than max_still_drift_m from its first half's (an arm still
// settling onto its mark drifts slowly yet scatters little). After that a sample that moves more
// is retaken (the person is told to hold still); after three such tries the procedure fails with
// that advice.
//
//   registration: each hand touches every reference point touches_per_point times with the wrist
//     turned differently, then both hands join at `joins` places, then the right hand touches the
//     HMD's marker while the head takes head_touches poses. Solved by register_two_hands and
//     register_tracker.
//   screen: with the hands registered, the right hand touches the four screen corners.
//   gravity: the user relaxes; for each node of a grid over each arm's workspace a hold controller
//     (through the force guard) keeps the tracker at the node, and the force it settles to is the
//     node's value.
//   comfort: the user holds the hand still at random points, with and without the field, and the
//     force the user exerts is the effort.
//
// Threading: a session owns its simulated workstation, clock and loop; call it from one thread.
#pragma once

#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "calibration/calibration_file.h"
#include "haptics/sim/sim_workstation.h"

namespace sb::calibration {

struct ProcedureOptions {
  // Known world points the hands touch: on a workbench the screen corners; on the two-arm
  // workstation the marks of its calibration plate. The default is a 0.3 m x 0.2 m plate in
  // front of the user plus two raised marks.
  std::vector<Eigen::Vector3d> reference_points_m = default_reference_points();
  int touches_per_point = 3;
  int joins = 10;
  int head_touches = 20;
  double wrist_turn_deg = 35.0;  // the largest wrist turn between touches
  double head_turn_deg = 30.0;
  double move_s = 0.4;
  double settle_s = 0.8;
  double window_s = 0.25;
  double max_still_std_m = 0.0005;
  // Largest move of a window's second half from its first (mean positions): a hand drifting
  // slowly onto the mark scatters little within a window yet would bias the sample.
  double max_still_drift_m = 0.0001;
  double rest_wait_s = 2.0;  // silent waiting for rest after settle_s (above)
  // The point on the HMD a hand touches, in the head frame (front of the visor).
  Eigen::Vector3d head_marker_m = Eigen::Vector3d(0.0, 0.04, -0.11);
  // The screen whose corners the screen procedure touches (world frame truth of the simulator).
  std::array<Eigen::Vector3d, 4> screen_corners_m = default_screen_corners();
  // Gravity grid per arm, in the arm's own frame (tracker positions).
  GridSpec gravity_grid = default_gravity_grid();
  double gravity_settle_s = 0.7;
  double gravity_window_s = 0.1;
  std::uint64_t seed = 1;

  static std::vector<Eigen::Vector3d> default_reference_points();
  static std::array<Eigen::Vector3d, 4> default_screen_corners();
  static GridSpec default_gravity_grid();
};

using Guidance = std::function<void(const std::string&)>;

struct RegistrationReport {
  RegistrationResult hands;  // rms and max cover every residual, the head's too
  std::vector<double> head_residuals_m;
  int retaken_samples = 0;  // samples the person was asked to hold still for
  int rest_windows = 0;     // windows sampled while waiting for a hand to come to rest
};

struct ComfortReport {
  EffortFigure effort;  // mean/max of the user's holding force, without and with the field
  int points = 0;
};

class SimCalibrationSession {
 public:
  // Throws std::invalid_argument for a bad configuration.
  SimCalibrationSession(const haptics::sim::SimConfig& config, const ProcedureOptions& options,
                        Guidance guidance = {});
  ~SimCalibrationSession();
  SimCalibrationSession(const SimCalibrationSession&) = delete;
  SimCalibrationSession& operator=(const SimCalibrationSession&) = delete;

  // Fills c.trackers ("left", "right", "head") and the residual figures.
  std::optional<RegistrationError> registration(Calibration& c, RegistrationReport* report = nullptr);
  // Needs c.trackers["right"]; fills c.screen.
  std::optional<RegistrationError> screen(Calibration& c);
  // Fills c.gravity ("left", "right").
  void gravity(Calibration& c);
  // The comfort figure for one hand over `points` random places inside the gravity grid.
  ComfortReport comfort(const Calibration& c, int hand, int points);

  // The devices this session calibrates, as the calibration file records them.
  std::map<std::string, DeviceIdentity> identities() const;
  const haptics::sim::SimWorkstation& workstation() const;

  class Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

// The identities of a simulated workstation's trackers: its device names, fixed serials, and a
// mounting id derived from the mounting offsets (a real device would report
// its mounting profile), so that a calibration taken with other mountings is detected.
std::map<std::string, DeviceIdentity> sim_identities(const haptics::sim::SimConfig& config);

}  // namespace sb::calibration
