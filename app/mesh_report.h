// mesh-info output: the JSON object of `sculptbench mesh-info --json` and its text form.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "modeling/mesh/mesh_info.h"
#include "modeling/mesh/mesh_io.h"

namespace sb::app {

nlohmann::json mesh_info_json(const modeling::MeshInfo& info);
std::string mesh_info_text(const std::string& name, const modeling::MeshInfo& info);

// Warnings about what the loader found (dropped non-manifold faces, degenerate faces), one line
// each, empty when the file was clean.
std::vector<std::string> load_warnings(const std::string& file, const modeling::MeshLoadReport& r,
                                       const modeling::MeshInfo& info);

}  // namespace sb::app
