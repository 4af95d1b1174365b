// Text for the overlay (mode, hand posture, haptic rate): built from quads with stb_easy_font, in
// image pixels from the top-left corner. The renderer turns them into two triangles each and draws
// them on top of everything in both eyes.
//
// Threading: pure functions, any thread.
#pragma once

#include <vector>

#include "render/scene.h"

namespace sb::render {

struct TextQuads {
  std::vector<float> positions;  // x, y in image pixels; four vertices per quad
};

// The quads of item.text placed at item.origin_px and scaled by item.scale. Newlines start a new
// line; characters outside printable ASCII draw nothing.
TextQuads text_quads(const TextItem& item);

}  // namespace sb::render
