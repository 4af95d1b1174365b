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
// line; a tab moves to the next multiple of four columns, other control characters draw
// nothing, and each character beyond ASCII draws as a question mark.
TextQuads text_quads(const TextItem& item);

// The quads cut to the image, [margin_px, width - margin_px] by [0, height] (margin: how far the
// eyes' disparity shifts them), those wholly outside left out. Lavapipe's multiview pass lost
// the first glyph of a line in the second eye when the line ran past the image's edge and the
// GPU clipped it; cut here, nothing reaches the GPU's clipping.
TextQuads clip_to_image(const TextQuads& quads, float margin_px, float width, float height);

}  // namespace sb::render
