// A metaball session document: the primitives (rest pose), the skeleton and the key frames, and
// their JSON file (format "sculptbench-metaballs", version 1; docs in README.md, "metaballs").
//
// Lengths in the file are model units; the paper's field T / (1 + d^2) has its length scale at one
// unit, so the file also says how many metres one unit is (`unit_m`), which the mesh written by
// `sculptbench metaballs` is scaled by.
//
// Threading: values and pure functions; load and save do file I/O on the calling thread.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "modeling/metaballs/field.h"
#include "modeling/metaballs/skeleton.h"

namespace sb::app {

inline constexpr const char* kMetaballSessionFormat = "sculptbench-metaballs";
inline constexpr int kMetaballSessionVersion = 1;
// The largest unit_m a file may give (a model unit of a kilometre: a mesh in metres stays far
// from overflow whatever the model's own coordinates).
inline constexpr double kMaxUnitM = 1000.0;

struct MetaballSession {
  modeling::metaballs::FieldModel model;  // the rest pose
  std::vector<modeling::metaballs::Joint> joints;
  modeling::metaballs::Timeline timeline;
  double unit_m = 0.05;  // metres per model unit
  int resolution = 64;   // default grid resolution for polygonisation

  // The skeleton of the joints over the rest model (throws std::invalid_argument as Skeleton).
  modeling::metaballs::Skeleton skeleton() const;
  // The model at time_s: the rest model when there are no joints or key frames, else the
  // timeline's pose applied by the skeleton.
  modeling::metaballs::FieldModel model_at(double time_s) const;
};

// Throws std::invalid_argument "<file>: <field> = <value>, expected <what>" on anything that does
// not fit the format (wrong format or version, missing or mistyped fields, bad numbers, unknown
// joint names, a skeleton that is not a tree, key frames with unknown joints).
MetaballSession metaball_session_from_json(const nlohmann::json& j, const std::string& file);
nlohmann::json metaball_session_to_json(const MetaballSession& s);

// Reads and validates a session file (std::invalid_argument on a missing, unreadable or invalid
// file).
MetaballSession load_metaball_session(const std::filesystem::path& path);
// Writes atomically: a temporary file in the same folder, flushed, then renamed over path.
void save_metaball_session(const MetaballSession& s, const std::filesystem::path& path);

}  // namespace sb::app
