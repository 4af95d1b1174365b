// Tracker registration: from samples a person (or a script) takes by touching known points and
// joining both hands, find where each tracker's base frame sits in the workbench (world) frame and
// where the touching point sits on each tracker.
//
// Model. A tracker reports T_base_tracker_i, the pose of its sensor in its own base frame. A point
// rigidly attached to the sensor (the palm centre a wrist tracker's hand touches with, or the
// marker on the HMD a hand touches) sits at p_tracker (unknown) in the sensor frame, so in the
// world frame it is
//     p_world_i = T_world_base * T_base_tracker_i * p_tracker.
// Touching a known world point q_i gives p_world_i = q_i; joining both hands gives
// p_world_left_i = p_world_right_i. Both are solved by Gauss-Newton (Levenberg-Marquardt damping)
// over the rotation (left-multiplied exponential map), the translation and the offsets.
//
// Orientation: T_world_base is a full rigid transform (rotation included); the offset is a point,
// since touching determines where the touching point is but not how a hand frame is turned
// around it. The sensor's own orientation is reported through T_world_base * T_base_tracker.
//
// Threading: pure functions, any thread.
#pragma once

#include <Eigen/Geometry>
#include <optional>
#include <string>
#include <vector>

namespace sb::calibration {

// A touch of a known world point with the point on a tracker.
struct TouchSample {
  Eigen::Isometry3d T_base_tracker = Eigen::Isometry3d::Identity();
  Eigen::Vector3d p_world = Eigen::Vector3d::Zero();
};

// Both hands joined at one place.
struct JoinSample {
  Eigen::Isometry3d T_left_base_tracker = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d T_right_base_tracker = Eigen::Isometry3d::Identity();
};

struct TrackerRegistration {
  Eigen::Isometry3d T_world_base = Eigen::Isometry3d::Identity();
  Eigen::Vector3d p_tracker = Eigen::Vector3d::Zero();  // the touching point on the sensor
};

struct RegistrationResult {
  TrackerRegistration left;
  TrackerRegistration right;
  std::vector<double> touch_residuals_left_m;
  std::vector<double> touch_residuals_right_m;
  std::vector<double> join_residuals_m;
  double rms_m = 0.0;
  double max_m = 0.0;
  int iterations = 0;
};

struct SingleRegistrationResult {
  TrackerRegistration tracker;
  std::vector<double> residuals_m;
  double rms_m = 0.0;
  double max_m = 0.0;
  int iterations = 0;
};

struct RegistrationError {
  std::string reason;  // what was wrong and what to do differently
};

struct RegistrationOptions {
  int min_touches = 4;
  // Touch samples must turn the sensor by at least this much, or the offset cannot be separated
  // from the base translation.
  double min_rotation_spread_deg = 15.0;
  // Touched points must span at least this fraction of their largest extent in a second
  // direction (not all on one line).
  double min_spread_ratio = 0.05;
  int max_iterations = 50;
};

// One tracker from touches of known points (screen corners, a marked point for the head).
std::optional<RegistrationError> register_tracker(const std::vector<TouchSample>& touches,
                                                  SingleRegistrationResult& out,
                                                  const RegistrationOptions& options = {});

// Both wrist trackers at once, from each hand's touches and from joined hands.
std::optional<RegistrationError> register_two_hands(const std::vector<TouchSample>& left,
                                                    const std::vector<TouchSample>& right,
                                                    const std::vector<JoinSample>& joins,
                                                    RegistrationResult& out,
                                                    const RegistrationOptions& options = {});

// A hand touching the marker on the head tracker's mount: the two points coincide.
struct HeadTouchSample {
  Eigen::Isometry3d T_head_base_tracker = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d T_hand_base_tracker = Eigen::Isometry3d::Identity();
  int hand = 1;  // 0 left, 1 right
};

struct WorkstationRegistrationResult {
  RegistrationResult hands;
  TrackerRegistration head;
  std::vector<double> head_residuals_m;  // marker vs. touching hand, per sample
};

// Both wrist trackers and the head tracker in one least-squares problem: the hands' touches and
// joins as in register_two_hands, and the head's marker touched by a hand at several head
// poses. Solving jointly keeps the hands' registration error from passing to the head as if it
// were truth.
std::optional<RegistrationError> register_workstation(const std::vector<TouchSample>& left,
                                                      const std::vector<TouchSample>& right,
                                                      const std::vector<JoinSample>& joins,
                                                      const std::vector<HeadTouchSample>& head,
                                                      WorkstationRegistrationResult& out,
                                                      const RegistrationOptions& options = {});

// The physical screen of a workbench from its four touched corners, in order lower-left,
// lower-right, upper-right, upper-left (as seen by the user). The fitted rectangle is the closest
// exact rectangle (right angles by construction) in the least-squares plane.
struct ScreenRectangle {
  Eigen::Vector3d lower_left, lower_right, upper_right, upper_left;
  double width_m = 0.0;
  double height_m = 0.0;
  double planarity_error_m = 0.0;  // largest distance of a touched corner from the fitted plane
  double corner_angle_error_deg = 0.0;  // largest deviation of a touched corner angle from 90
  double fit_error_m = 0.0;  // largest distance of a touched corner from the fitted rectangle
};

struct ScreenOptions {
  double max_planarity_error_m = 0.005;
  double max_angle_error_deg = 2.0;
  double min_side_m = 0.05;
};

std::optional<RegistrationError> register_screen(const std::vector<Eigen::Vector3d>& corners,
                                                 ScreenRectangle& out,
                                                 const ScreenOptions& options = {});

}  // namespace sb::calibration
