// The rake of clay scraping (seed 000, sections 4.3 and 4.5.1, Fig. 6): a thin blade whose lower
// edge has a profile (straight, a circular arc, or a polyline template read from a file), with a
// width, a height, a rake angle and a clearance angle; and the blade's pose from what holds it.
//
// Blade frame B (T_world_blade maps blade coordinates into the world):
//   origin  the middle of the joint line (the line through the two hands' grips, or the two
//           devices' spherical joints, seed Fig. 4c), which is the lower edge of a straight blade;
//   x       along the edge, from the left grip to the right grip;
//   y       in the blade plane, from the edge toward the handle ("up");
//   z       x cross y: the normal of the rake face, the side the blade cuts toward when it moves.
// The edge is the curve (u, -reach(u), 0) for u in [-width/2, width/2]; reach >= 0 is how far the
// edge dips below the joint line (0 everywhere for a straight blade). The blade plate covers
// y in [-reach(u), height - reach(u)] above each edge point.
//
// Angles (seed Fig. 6) are measured in the plane through the cutting direction c and the local
// surface normal n: the rake angle gamma is between the rake face (the blade plane) and n,
// positive when the face leans back from c; the clearance angle theta is between the flank and
// the finished surface. A thin strip is ground so that the wedge is 90 deg - gamma - theta.
//
// Threading: RakeProfile and Rake are immutable values after construction; their const functions
// are noexcept and allocation-free, safe on any thread (the haptic loop included). Loading a
// template reads a file: simulation or UI thread only.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <stdexcept>
#include <string>
#include <vector>

namespace sb::modeling::scraping {

// A problem in a rake template file; what() names the file, the field, the value found and what
// was expected.
class RakeFileError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

enum class ProfileKind { kStraight, kArc, kTemplate };
const char* to_string(ProfileKind kind);

// The shape of the cutting edge: reach(u) below the joint line along the blade's width.
class RakeProfile {
 public:
  // Straight edge of width_m (> 0, finite; else std::invalid_argument).
  static RakeProfile straight(double width_m);
  // Circular arc through the two ends (reach 0) and the middle (reach sagitta_m); a loop tool.
  // 0 < sagitta_m <= width_m / 2.
  static RakeProfile arc(double width_m, double sagitta_m);
  // Polyline (u_m, reach_m): at least 2 points, u strictly increasing, all finite, reach >= 0;
  // the width is u_back - u_front and the points are re-centred so that u spans
  // [-width/2, width/2]. Throws std::invalid_argument naming the point.
  static RakeProfile polyline(std::vector<Eigen::Vector2d> points);

  ProfileKind kind() const { return kind_; }
  double width_m() const { return width_m_; }
  double max_reach_m() const { return max_reach_m_; }
  // reach(u) for u in [-width/2, width/2], clamped outside; allocation-free.
  double reach_m(double u_m) const noexcept;
  const std::vector<Eigen::Vector2d>& points() const { return points_; }  // kTemplate only

 private:
  ProfileKind kind_ = ProfileKind::kStraight;
  double width_m_ = 0.0;
  double sagitta_m_ = 0.0;
  double arc_radius_m_ = 0.0;
  double max_reach_m_ = 0.0;
  std::vector<Eigen::Vector2d> points_;
};

struct Rake {
  RakeProfile profile = RakeProfile::straight(0.04);
  double height_m = 0.03;                     // blade plate above the edge
  double rake_angle_rad = 0.1745329251994330;  // gamma, design value: 10 deg
  double clearance_angle_rad = 0.0872664625997165;  // theta: 5 deg
  // Half the distance between the two grips (or spherical joints) along x; <= 0 means the blade's
  // ends (width / 2). Used for the lever-rule split between the hands.
  double grip_half_span_m = 0.0;

  double width_m() const { return profile.width_m(); }
  double grip_half_span() const {
    return grip_half_span_m > 0.0 ? grip_half_span_m : 0.5 * profile.width_m();
  }
  // Edge point at u, in blade coordinates.
  Eigen::Vector3d edge_point_blade(double u_m) const noexcept {
    return {u_m, -profile.reach_m(u_m), 0.0};
  }
};

// Throws std::invalid_argument naming the field: height > 0, 0 <= rake < 90 deg,
// 0 <= clearance, rake + clearance < 90 deg.
void validate(const Rake& rake);

// Loads a rake template (JSON):
//   {"format": "sculptbench.rake", "version": 1,
//    "profile": {"kind": "straight" | "arc" | "polyline",
//                "width_m": W,                 (straight, arc)
//                "sagitta_m": S,               (arc)
//                "points": [[u_m, reach_m], ...]},   (polyline)
//    "height_m": H, "rake_angle_rad": G, "clearance_angle_rad": T}   (last three optional)
// Throws RakeFileError ("FILE: FIELD: found VALUE; expected WHAT") on any problem.
Rake load_rake(const std::string& path);

// --- blade pose ------------------------------------------------------------------------------

// Two-arm workstation: each wrist holds the blade at a grip. grip_in_wrist is the grip point in
// the wrist's frame; up_in_wrist is the blade's y axis as seen in each wrist's frame (the
// exoskeleton measures wrist orientation). The edge runs from the left grip to the right grip;
// y is the mean of the two wrists' up directions, made orthogonal to the edge. Returns false
// (and leaves T_world_blade alone) when the grips coincide or up is parallel to the edge.
struct WristGrip {
  Eigen::Vector3d grip_in_wrist_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d up_in_wrist = Eigen::Vector3d::UnitY();
};
bool blade_pose_from_wrists(const Eigen::Isometry3d& T_world_left_wrist,
                            const Eigen::Isometry3d& T_world_right_wrist, const WristGrip& grip,
                            Eigen::Isometry3d& T_world_blade) noexcept;

// The seed's set-up: two 3-DOF devices joined to the blade's lower edge by spherical joints
// (5 + 1 DOF). Positions give the edge; the roll about the edge is not sensed, so it is resolved
// as a real rake settles: the blade plane leans back from the cutting direction by the design
// rake angle, about the surface normal `up` (world). cutting_dir: the blade's velocity (any
// length); when it is (nearly) parallel to the edge or zero, `previous` keeps its roll.
// Returns false when the joints coincide or up is parallel to the edge.
bool blade_pose_from_joints(const Eigen::Vector3d& p_left_joint_m,
                            const Eigen::Vector3d& p_right_joint_m,
                            const Eigen::Vector3d& cutting_dir, const Eigen::Vector3d& up,
                            double rake_angle_rad, const Eigen::Isometry3d& previous,
                            Eigen::Isometry3d& T_world_blade) noexcept;

// Rake angle in use (rad) for a blade pose moving with velocity v. With c the cutting direction
// (v made orthogonal to the edge) and m the direction orthogonal to c and to the edge on the
// handle's side (the local surface normal of orthogonal cutting), gamma = atan2(-y.c, y.m):
// positive when the blade plane leans back from c, whichever way the blade cuts. 0 when v has
// no component across the edge.
double effective_rake_angle(const Eigen::Isometry3d& T_world_blade,
                            const Eigen::Vector3d& velocity_m_per_s) noexcept;

// Pose between a and b (s in [0, 1]): translation linear, rotation slerp.
Eigen::Isometry3d interpolate_pose(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b,
                                   double s) noexcept;

}  // namespace sb::modeling::scraping
