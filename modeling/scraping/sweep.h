// Sweep operators (seed 000, section 4.4): a 2-D profile (a template's outline, open or closed)
// swept along the hand's trajectory makes new surface. How the profile turns as it travels is
// one of the six motion rules modelers use on the shop floor; each gives a frame per trajectory
// point,
//   F_k = [X_k Y_k Z_k] (orthonormal, right-handed) at the point P_k,
// and the profile point (a, b) (metres) lands at P_k + a X_k + b Y_k. Z_k is the profile plane's
// normal. R_0 is the first pose's rotation (the hand's orientation at the start of the sweep).
//
//   kConstant        F_k = R_0: the profile keeps its orientation (a translational sweep).
//   kConstantAxis    F_k = Rot(a, theta_k) R_0: rotates only about the fixed unit axis a, by the
//                    angle theta_k (continuous, theta_0 = 0) between the tangent's projections
//                    onto the plane normal to a at P_0 and at P_k (a lathe-like turn).
//   kFrenet          Z = T (unit tangent), X = N (principal normal), Y = B = T x N, from the
//                    curve's derivatives; N flips at inflections and is undefined on straight
//                    parts (there the last defined N is carried on, transported along T; a
//                    wholly straight path takes X from R_0).
//   kEnhancedFrenet  rotation-minimising frame (Wang, Juettler, Zheng, Liu 2008, double
//                    reflection): Z = T, X transported with no rotation about T, starting from
//                    R_0's x projected normal to T_0; no flips at inflections or straight parts,
//                    minimal twist (on a helix it turns against the Frenet frame at the rate of
//                    the torsion).
//   kAlongPlane      Y = the plane's unit normal p (the template rides on a guide plane),
//                    Z = T projected onto the plane, X = Y x Z.
//   kSurfaceBased    Y = the surface's unit normal at P_k (a callable: an implicit function's
//                    gradient or a mesh's closest-point normal, below), Z = T projected normal to
//                    it, X = Y x Z.
// Where a rule's frame is undefined at a point (T along a, along p or along the surface normal)
// the previous frame is kept.
//
// Tangent and curvature from the trajectory: at each point the parabola through it and its two
// neighbours (chord-length parameter) gives r' and r''; the end points use their neighbouring
// triple. Consecutive coincident positions (a hand at rest) are skipped.
//
// Output (sweep_profile): a TriMesh with one ring of profile points per frame, consecutive rings
// joined by two triangles per profile segment. A closed profile gives a tube (two boundary loops)
// or, with cap_ends, a closed solid whose caps are the profile polygon triangulated by ear
// clipping; its faces face outward whatever the profile's winding or the travel's direction. An
// open profile's faces face to the left of the profile's direction in its plane (+Y for a profile
// running along +X) when the sweep travels along +Z. The result is a consistently oriented
// 2-manifold (with boundary unless capped) with normals computed. It does not intersect itself
// as long as the profile's extent stays below the path's radius of curvature (for the turning
// rules) and the path does not come back on itself; that is not checked.
//
// Errors: std::invalid_argument naming the value: fewer than 2 distinct poses, non-finite
// positions, rotations that are not rotations, a profile with fewer than 2 (open) or 3 (closed)
// points, non-finite or coincident consecutive profile points, a closed profile of zero area, a
// zero or non-finite axis or plane normal, a surface rule without a normal function or one that
// returns a zero or non-finite normal, a path that runs in the profile's plane (no surface).
//
// Units: metres. Threading: pure functions, any thread (a surface-normal callable must be safe to
// call from the caller's thread).
#pragma once

#include <functional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "modeling/mesh/mesh.h"

namespace sb::modeling::scraping {

enum class SweepRule {
  kConstant,
  kConstantAxis,
  kFrenet,
  kEnhancedFrenet,
  kAlongPlane,
  kSurfaceBased,
};
const char* to_string(SweepRule rule);
// "constant", "constant_axis", "frenet", "enhanced_frenet", "along_plane", "surface"; false when
// the name is none of them.
bool parse_sweep_rule(const std::string& name, SweepRule& out);

struct SweepProfile {
  std::vector<Eigen::Vector2d> points_m;  // (a, b): along X and Y of the frame
  bool closed = false;
};

// Most points a profile may have (a sweep's surface has a row of faces per profile segment and
// pose; more than this is no smoother on screen, only slower and larger).
inline constexpr std::size_t kMaxProfilePoints = 4096;

// A closed circle of `segments` points (3 to kMaxProfilePoints), counter-clockwise.
SweepProfile circle_profile(double radius_m, int segments);

using SurfaceNormalFn = std::function<Eigen::Vector3d(const Eigen::Vector3d&)>;

struct SweepParams {
  SweepRule rule = SweepRule::kEnhancedFrenet;
  Eigen::Vector3d axis = Eigen::Vector3d::UnitY();          // kConstantAxis
  Eigen::Vector3d plane_normal = Eigen::Vector3d::UnitY();  // kAlongPlane
  SurfaceNormalFn surface_normal;                           // kSurfaceBased
  bool cap_ends = true;                                     // closed profiles only
};

// The frames of the rule along the trajectory, one per distinct position (translation P_k,
// linear part [X Y Z]). Throws as described above.
std::vector<Eigen::Isometry3d> sweep_frames(const std::vector<Eigen::Isometry3d>& poses,
                                            const SweepParams& params);

// The swept surface. Throws as described above.
TriMesh sweep_profile(const SweepProfile& profile, const std::vector<Eigen::Isometry3d>& poses,
                      const SweepParams& params);

// Surface normals for kSurfaceBased. Implicit: the normalised central-difference gradient of f
// (step_m > 0, std::invalid_argument otherwise) at p, pointing toward increasing f. Mesh: the
// normal of the face closest to p (the function holds a copy of the mesh's triangles and tests
// every one: O(faces) per call; std::invalid_argument for a mesh without faces).
SurfaceNormalFn implicit_surface_normal(std::function<double(const Eigen::Vector3d&)> f,
                                        double step_m);
SurfaceNormalFn mesh_surface_normal(const TriMesh& mesh);

}  // namespace sb::modeling::scraping
