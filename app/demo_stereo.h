// The demo's stereo frame: its models on the default workbench with both hands (glyphs posed from
// the simulated gloves' postures) and the 3-D cursor, rendered offscreen and written as
// DIR/stereo_sbs.png (side-by-side) and DIR/stereo_anaglyph.png (red-cyan).
//
// Threading: main thread.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <vector>

#include "modeling/mesh/mesh.h"

namespace sb::app {

// Returns {"device", "files": [...], "triangles"} or, where no Vulkan device can render at all,
// {"error": why} after logging a warning: the demo's other outputs do not depend on a GPU.
nlohmann::json write_demo_stereo(const std::vector<const modeling::TriMesh*>& meshes,
                                 const std::filesystem::path& dir);

}  // namespace sb::app
