// Sanding (seed 000, sections 3-4: "surface finishing using sandpaper", a sandpaper tool whose
// user feels the curvature achieved): a pad, a disc of a radius pressed along its normal, that
// smooths the surface where it is pressed, in proportion to pressure and travel, and the force
// the hand feels from it.
//
// Pad frame. Origin at the centre of the abrasive face, z the pad's normal pointing away from
// the material (the pad is pressed along -z), x and y in the face. A point q of the surface, at
// q_pad = T_pad_world q, is under the pad when rho = |(q_pad.x, q_pad.y)| <= radius; its
// compression is z = q_pad.z (> 0: the material pushes into the pad's foam backing). Falloff
// over the face: phi(rho) = (1 - (rho / radius)^2)^2, 1 at the centre, 0 at the rim, so that
// neither the smoothing nor the force steps as the rim passes over a point.
//
// Smoothing (sand). The motion T_a -> T_b is cut into sub-steps of at most max_substep_m of the
// centre's travel across the pad's face (motion along z presses, it does not sand). In a
// sub-step of travel ds, with the pressing force F (N), each vertex v under the pad, within
// contact_band_m below the face (or above it) and facing the pad (vertex normal . z > 0), moves
//   p_v += w_v min(0, U_v . n_v) n_v,   w_v = min(max_weight, rate * F * ds * phi(rho_v)),
// U_v the umbrella vector (mean of the one-ring minus p_v), n_v the area-weighted vertex normal,
// all displacements computed from the sub-step's start and then applied (Jacobi order). Choice:
// only the inward (removing) part of the umbrella is applied, along the normal: high points come
// down, pits are left until their surroundings are sanded down to them, as with real paper.
// Hence sanding only removes material: every vertex moves against its own normal, which lowers
// the enclosed volume to first order (the gradient of the volume with respect to p_v is
// (1/3) sum_f A_f n_f, parallel to n_v); a flat region stays exactly flat (its umbrella is
// tangential). Stability: uniform-umbrella smoothing with a weight in [0, 1] is a convex
// combination and cannot overshoot; max_weight (default 0.5) keeps each sub-step well inside.
// After the stroke the touched region is remeshed locally (flow.h remesh_active: split, collapse,
// flip; no tangential relaxation by default, since relaxing in the tangent plane of a convex
// region pushes vertices outward by a second-order amount). Everything goes through the mutation
// layer: a stroke is one undoable change and the mesh stays a 2-manifold.
//
// Force (sanding_force). From an immutable SandingSnapshot (points of the surface near the pad
// with their normals and areas, built at geometry time), per haptic tick and without
// allocating. Points under the pad, facing it, with compression z_i in (0, reach_m]:
//   normal magnitude  |f_n| = stiffness * sum_i a_i phi_i z_i / (pi radius^2 / 3)
// (a foam-backed pad: each area element pushes with its own compression; the denominator is the
// falloff's integral over the face, so a uniform compression delta over the whole face gives
// stiffness * delta). Direction: the normal of a weighted least-squares plane
//   h(x, y) = c0 + c1 x + c2 y        (pad frame, weights a_i phi_i, ramping from 0 at
//                                       contact_band_m below the face to 1 at the face)
// fitted to the points under the pad: n = normalize(-c1, -c2, 1). On a flat surface the pad is
// pushed straight back along its normal; a bump under one side of the pad raises that side of
// the fit and tilts the force away from it (bumps push back), and a pad resting off the top of a
// dome is pushed down the dome's side: the shape under the pad is felt in the force's
// direction, and its compression in the magnitude. A weighted quadric
//   h = c0 + c1 x + c2 y + c3 x^2 + c4 x y + c5 y^2
// through the same points gives the mean curvature under the pad (reported, 1/m, positive on a
// dome). With fewer than 3 (6) well-spread points the plane (quadric) is not fitted and the
// pad's own normal is used (curvature 0).
//   friction  f_t = -mu |f_n| v_t / |v_t| * min(1, |v_t| / velocity_regularisation)
// with v_t the pad's velocity in the contact plane (normal to n): opposite to the sliding, and
// fading to zero at rest instead of switching sign (a stable stand-in for static friction).
// Out of contact (no point compressed) every term is zero.
//
// Units: SI (metres, newtons, seconds); rate in 1 / (N m).
//
// Threading: sand and build_sanding_snapshot on the simulation thread (the editor's owner).
// sanding_force is a pure function: noexcept, allocation-free and lock-free, for the haptic loop;
// its force must still pass the device's force guard.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "modeling/flow/flow.h"
#include "modeling/flow/mutation.h"

namespace sb::modeling::scraping {

struct SandingPad {
  double radius_m = 0.02;
};

struct SandingParams {
  double rate_per_n_m = 5.0;      // smoothing weight per newton of pressing force per metre
  double max_weight = 0.5;        // per sub-step, in (0, 1]
  double max_substep_m = 0.001;   // centre travel per sub-step
  double contact_band_m = 0.001;  // vertices this far below the face are still sanded
  double reach_m = 0.01;          // and at most this far above it (deeper is not this side)
  bool remesh = true;
  double max_edge_m = 0.004;
  double min_edge_m = 0.0015;  // 0 < min <= max / 2
  double relax_weight = 0.0;   // tangential relaxation of the sanded vertices, [0, 1]
  // Baseline for benchmarks: examine every vertex of the mesh in each sub-step instead of those
  // the editor's spatial index returns near the pad (same result, cost proportional to the mesh).
  bool whole_mesh = false;
};

// Throws std::invalid_argument naming the field and value.
void validate(const SandingPad& pad);
void validate(const SandingParams& params);

struct SandingReport {
  int substeps = 0;
  double travel_m = 0.0;  // across the face
  std::size_t moved = 0;  // vertex displacements applied (a vertex may count more than once)
  double max_displacement_m = 0.0;
  flow::RemeshReport remesh;
};

// One stroke of the pad from T_world_pad_a to T_world_pad_b pressed with normal_force_n (>= 0,
// finite). Requires an open change on the editor when it records history (std::logic_error
// otherwise, from the layer); validates its arguments (std::invalid_argument). Leaves the
// editor's active region empty.
SandingReport sand(flow::MeshEditor& editor, const SandingPad& pad,
                   const Eigen::Isometry3d& T_world_pad_a, const Eigen::Isometry3d& T_world_pad_b,
                   double normal_force_n, const SandingParams& params = {});

// The haptic loop's view of the surface near the pad: its vertices with area-weighted unit
// normals and their share of the area (a third of the incident faces' area). Immutable once
// built.
struct SandingSnapshot {
  std::vector<Eigen::Vector3d> points_m;
  std::vector<Eigen::Vector3d> normals;
  std::vector<double> areas_m2;
  std::uint64_t version = 0;  // the caller's edit count when built
};

// The vertices within radius + margin_m of the pad's centre (margin >= 0, std::invalid_argument
// otherwise); a margin of the distance the pad may travel before the next geometry update keeps
// the snapshot valid until then.
SandingSnapshot build_sanding_snapshot(const flow::MeshEditor& editor, const SandingPad& pad,
                                       const Eigen::Isometry3d& T_world_pad, double margin_m);

struct SandingForceParams {
  double stiffness_n_per_m = 2000.0;  // pad against the surface
  double friction_coefficient = 0.6;  // mu, paper on clay
  double velocity_regularisation_m_per_s = 0.005;
  double contact_band_m = 0.001;  // points this far below the face shape the fit
  double reach_m = 0.01;          // compression beyond this is ignored
};

struct SandingForce {
  Eigen::Vector3d total_n = Eigen::Vector3d::Zero();  // on the pad (what the hand feels)
  Eigen::Vector3d normal_n = Eigen::Vector3d::Zero();
  Eigen::Vector3d friction_n = Eigen::Vector3d::Zero();
  Eigen::Vector3d contact_normal = Eigen::Vector3d::Zero();  // unit, world; zero out of contact
  Eigen::Vector3d centre_of_pressure_m = Eigen::Vector3d::Zero();
  double mean_curvature_1_per_m = 0.0;  // of the fitted quadric at the pad's centre, 1/m
  int points_in_contact = 0;
  bool plane_fitted = false;    // false: the pad's own normal was used
  bool quadric_fitted = false;  // false: curvature not measured (0)
  bool in_contact = false;
};

// Pure function of its arguments (see the header comment); never throws, never allocates.
// Parameters out of range (non-finite, negative) give no force.
SandingForce sanding_force(const SandingSnapshot& snapshot, const SandingPad& pad,
                           const SandingForceParams& params, const Eigen::Isometry3d& T_world_pad,
                           const Eigen::Vector3d& velocity_world_m_per_s) noexcept;

}  // namespace sb::modeling::scraping
