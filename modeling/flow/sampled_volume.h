// A volume sampled on a regular grid, read from a file, used like an implicit primitive to blend
// onto a mesh or drill into it (seed 002, section 5.1: a distance field "directly defined by
// volumetric datasets", such as a scanned spring placed on a head).
//
// File (JSON, docs in README.md, "Surface flow"):
//   {"format": "sculptbench-volume", "version": 1,
//    "dims": [nx, ny, nz],            samples per axis, each >= 2
//    "origin_m": [x, y, z],           position of sample (0, 0, 0) in the world frame
//    "spacing_m": h,                  distance between samples, > 0
//    "iso": 0.0,                      the surface is where the sampled value equals iso
//    "inside": "below" | "above",     which side of iso is inside (a signed distance: "below")
//    "data": "values.raw"             float32 little-endian, x fastest, then y, then z, in a file
//                                     beside the JSON (or "values": [...] inline)}
// The value is interpolated trilinearly; outside the grid the volume is outside. How deep a
// point is inside is estimated as (iso - v) / |grad v| (sign by `inside`), which is the distance
// for a signed distance field and a first-order distance estimate for any other scalar (a CT
// density, a metaball field).
//
// Threading: a loaded volume is immutable; any thread may read it.
#pragma once

#include <Eigen/Core>
#include <filesystem>
#include <vector>

#include "modeling/flow/implicit.h"
#include "modeling/flow/shape_flow.h"

namespace sb::modeling::flow {

inline constexpr const char* kVolumeFormat = "sculptbench-volume";
inline constexpr int kVolumeVersion = 1;

struct SampledVolume {
  Eigen::Vector3i dims = Eigen::Vector3i::Zero();
  Eigen::Vector3d origin_m = Eigen::Vector3d::Zero();
  double spacing_m = 1.0;
  double iso = 0.0;
  bool inside_below = true;
  std::vector<float> values;  // dims.prod() samples, x fastest

  // Trilinear value; points outside the grid get the value of "far outside".
  double value(const Eigen::Vector3d& x_m) const;
  // Central-difference gradient of the interpolated value, per metre.
  Eigen::Vector3d gradient(const Eigen::Vector3d& x_m) const;
  // Estimated depth inside the volume's surface, m (> 0 inside, <= 0 outside).
  double depth_m(const Eigen::Vector3d& x_m) const;
  Eigen::Vector3d centre_m() const;
  double bounding_radius_m() const;  // of the sampled box around centre_m()
};

// Throws std::invalid_argument "<file>: <field> = <value>, expected <what>" for anything that does
// not fit the format (and for a raw file of the wrong size or non-finite samples).
SampledVolume load_volume(const std::filesystem::path& path);
// Writes the JSON and the raw file (NAME.raw beside it), each atomically.
void save_volume(const SampledVolume& volume, const std::filesystem::path& path);

// Samples a signed distance function on a grid covering the box [lo, hi] (tests, examples).
SampledVolume sample_volume(const std::function<double(const Eigen::Vector3d&)>& signed_distance,
                            const Eigen::Vector3d& lo_m, const Eigen::Vector3d& hi_m,
                            double spacing_m);

ShapeField volume_shape(const SampledVolume& volume);

// Blend (grow out to cover the volume where they overlap) or drill (carve the volume out), as
// apply_primitive; requires an open change on the editor.
FlowRunReport apply_volume(MeshEditor& editor, const SampledVolume& volume, PrimitiveOp op,
                           const ShapeFlowParams& params, const FlowParams& flow,
                           int max_steps = 5000);

}  // namespace sb::modeling::flow
