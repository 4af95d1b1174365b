// Distance-field editing with strokes (seed 004, section 0.5): a stroke drawn with the hand, on
// the surface or in the air, is sampled densely as Gaussian blobs; their field
//   I(x) = sum_i s_i exp(-|x - c_i|^2 / r_i^2)
// defines the stroke's shape {I >= iso}. The surface near the stroke flows onto that shape by the
// weighted minimal-surface flow (g v + g H) N of eq. 3 with the stopping weight of eq. 4,
// g = 1 / (1 + |L grad I|^2) (L = the blob radius makes it independent of units), outward to
// emboss and inward to engrave (shape_flow.h). Pressing harder makes stronger blobs:
// s = base_strength (1 + pressure_gain |f_n|), so the stroke widens like a brush.
//
// The contact forces a hand feels while drawing on the surface are pure functions here:
// compressive_force (eq. 8) and friction_force (eq. 9).
//
// Threading: the force laws are pure, noexcept, allocation-free (haptic loop safe); the rest
// runs on the simulation thread.
#pragma once

#include <cstddef>
#include <vector>

#include <Eigen/Core>

#include "modeling/flow/shape_flow.h"

namespace sb::modeling::flow {

struct Blob {
  Eigen::Vector3d centre_m = Eigen::Vector3d::Zero();
  double radius_m = 0.01;
  double strength = 1.0;
};

struct StrokeParams {
  double radius_m = 0.01;          // r of every blob
  double spacing_fraction = 0.5;   // blob spacing along the stroke, in blob radii
  double base_strength = 1.0;      // s at zero pressure
  double pressure_gain_per_n = 1.0;
  double iso = 0.5;                // the stroke's shape is {I >= iso}
};

// Throws std::invalid_argument naming the field.
void validate(const StrokeParams& params);

// Blob strength for a contact force magnitude (the brush rule).
double blob_strength(const StrokeParams& params, double pressure_n) noexcept;

// The most blobs a stroke may have: every evaluation of its field sums them all, so a stroke
// far longer than its blobs (a typo in a coordinate, a blob radius in micrometres) would take
// gigabytes and hours instead of failing.
inline constexpr std::size_t kMaxStrokeBlobs = 20000;

// How many blobs sample_stroke makes of `length_m` of stroke (its polyline's length) with one
// more point than segments; +infinity-safe (a non-finite length counts as too many).
double stroke_blob_count(double length_m, std::size_t points, const StrokeParams& params) noexcept;

// Samples the polyline `points` (one or more points) with blobs every spacing_fraction * radius;
// pressure_n (empty, or one value per point) is interpolated along the stroke. Throws
// std::invalid_argument when that needs more than kMaxStrokeBlobs blobs (the message gives the
// stroke's length and the blob spacing).
std::vector<Blob> sample_stroke(const std::vector<Eigen::Vector3d>& points,
                                const std::vector<double>& pressure_n,
                                const StrokeParams& params);

class BlobField {
 public:
  BlobField(std::vector<Blob> blobs, double iso);
  double value(const Eigen::Vector3d& x) const;        // I(x)
  Eigen::Vector3d gradient(const Eigen::Vector3d& x) const;
  // Depth inside the shape, about a distance: (I - iso) / |grad I| (first order), capped.
  double depth(const Eigen::Vector3d& x) const;
  double weight(const Eigen::Vector3d& x) const;       // g of eq. 4 with length scale r
  double iso() const { return iso_; }
  const std::vector<Blob>& blobs() const { return blobs_; }
  // The field as a ShapeField (copies the blobs).
  ShapeField shape() const;

 private:
  std::vector<Blob> blobs_;
  double iso_;
  double max_radius_ = 0.0;
};

enum class StrokeMode { kEmboss, kEngrave };

// Flows the surface onto the stroke's shape; requires an open change on the editor.
FlowRunReport apply_stroke(MeshEditor& editor, const BlobField& field, StrokeMode mode,
                           const ShapeFlowParams& params, const FlowParams& flow,
                           int max_steps = 5000);

// Eq. 8: the compressive force lambda ((q - p) . n) n when the cursor q is inside (below the
// surface point p with outward normal n), else zero. It points into the surface; the user
// feels its opposite.
Eigen::Vector3d compressive_force(double lambda_n_per_m, const Eigen::Vector3d& q_cursor_m,
                                  const Eigen::Vector3d& p_surface_m,
                                  const Eigen::Vector3d& normal) noexcept;

// Eq. 9: friction -mu |f_n| v_t / |v_t| with v_t the cursor velocity projected onto the tangent
// plane; zero when the tangential speed is below 1e-9 m/s (no direction).
Eigen::Vector3d friction_force(double mu, const Eigen::Vector3d& f_normal_n,
                               const Eigen::Vector3d& v_cursor_m_per_s,
                               const Eigen::Vector3d& normal) noexcept;

// Closest point on the surface near the nearest vertex to q (searched over the faces around
// the nearest vertex and its neighbours), with the face's normal.
struct SurfacePoint {
  Eigen::Vector3d p_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::UnitY();
  FaceHandle face;
};
SurfacePoint closest_surface_point(const MeshEditor& editor, const Eigen::Vector3d& q_m);

}  // namespace sb::modeling::flow
