// Force-based editing (seed 004, section 0.4): grab a surface point, pull it toward the cursor
// with a Hooke spring f = k (p_cursor - p_surface), spread f over the surface with a
// finite-support Gaussian S(d) of a chosen radius, and evolve the surface by eq. 1 with speed
// F = mobility * S(|q - p_surface|) |f| in direction f / |f|. Each step activates the surface patch
// connected to the grabbed point within the radius (not vertices of other parts that happen to
// lie inside the ball). A large radius deforms the model
// globally; a small one raises a bump (pull) or a dent (push). The user feels -f.
//
// The haptic side never sees the mesh: GrabTool publishes a GrabSnapshot (a small value type)
// after every step, and grab_reaction_force is a pure function of a snapshot and the cursor.
//
// Threading: GrabTool and the editor on the simulation thread; GrabSnapshot is immutable data
// any thread may read once published (through the app's snapshot exchange), and
// grab_reaction_force is noexcept, allocation-free and lock-free for the haptic loop.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "modeling/flow/flow.h"

namespace sb::modeling::flow {

// Hooke force on the surface point: k (p_cursor - p_surface), newtons.
Eigen::Vector3d hooke_force(double stiffness_n_per_m, const Eigen::Vector3d& p_cursor_m,
                            const Eigen::Vector3d& p_surface_m) noexcept;

// Finite-support Gaussian S(d) = (exp(-4.5 (d/R)^2) - exp(-4.5)) / (1 - exp(-4.5)) for d < R,
// 0 beyond: 1 at the grabbed point, continuous and 0 at the support's edge (slope there
// -0.1 / R), monotone decreasing.
double finite_gaussian(double distance_m, double radius_m) noexcept;

struct GrabParams {
  double stiffness_n_per_m = 100.0;       // k
  double radius_m = 0.05;                 // support of S
  double mobility_m_per_s_per_n = 0.1;    // surface speed per newton of spread force
};

// Throws std::invalid_argument naming the field.
void validate(const GrabParams& params);

// What the haptic loop needs of a grab: immutable once published.
struct GrabSnapshot {
  bool engaged = false;
  Eigen::Vector3d p_surface_m = Eigen::Vector3d::Zero();  // the grabbed point, now
  Eigen::Vector3d normal = Eigen::Vector3d::UnitY();      // surface normal there
  double stiffness_n_per_m = 0.0;
  std::uint64_t version = 0;  // increments with every published state
};

// The force on the user's hand: -f = -k (p_cursor - p_surface); zero when not engaged.
Eigen::Vector3d grab_reaction_force(const GrabSnapshot& snapshot,
                                    const Eigen::Vector3d& p_cursor_m) noexcept;

// The velocity field of a grab at the current anchor.
VelocityFn grab_velocity(const GrabParams& params, const Eigen::Vector3d& p_surface_m,
                         const Eigen::Vector3d& force_n);

// One grab interaction: begin picks the surface point and opens a change on the editor; step
// advances the flow toward the cursor; end commits (one undoable change per grab).
class GrabTool {
 public:
  // Throws std::invalid_argument for bad parameters. The flow's max_dt_s is lowered to
  // 0.5 / (mobility k), the stability limit of the spring relaxation, so that the grabbed point
  // never overshoots the cursor.
  GrabTool(const GrabParams& grab, const FlowParams& flow);

  // Grabs the mesh vertex nearest to p_pick_m. Throws std::logic_error if already engaged.
  void begin(MeshEditor& editor, const Eigen::Vector3d& p_pick_m);
  FlowStepReport step(MeshEditor& editor, const Eigen::Vector3d& p_cursor_m);
  // Commits the change; the region is left inactive.
  void end(MeshEditor& editor);

  bool engaged() const { return snapshot_.engaged; }
  const GrabSnapshot& snapshot() const { return snapshot_; }
  // Current spring force on the surface for a cursor position.
  Eigen::Vector3d force(const Eigen::Vector3d& p_cursor_m) const;

 private:
  void update_anchor(MeshEditor& editor);

  GrabParams grab_;
  FlowParams flow_;
  VertexHandle anchor_;
  GrabSnapshot snapshot_;
  std::vector<VertexHandle> support_;  // scratch of step: the patch within the radius
};

}  // namespace sb::modeling::flow
