#include "render/text_overlay.h"

#include <cstring>

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wold-style-cast"
#pragma GCC diagnostic ignored "-Wsign-compare"
#pragma GCC diagnostic ignored "-Wunused-function"
#pragma GCC diagnostic ignored "-Wdouble-promotion"
#pragma GCC diagnostic ignored "-Wshadow"
#pragma GCC diagnostic ignored "-Wcast-align"
#pragma GCC diagnostic ignored "-Wconversion"
#include <stb_easy_font.h>
#pragma GCC diagnostic pop

namespace sb::render {

TextQuads text_quads(const TextItem& item) {
  TextQuads out;
  if (item.text.empty()) {
    return out;
  }
  // stb_easy_font writes 16 bytes per vertex (x, y, z floats and a colour); ~270 bytes per
  // character on average, at most 4 * 16 * 7 * 8 for a fully lit glyph.
  std::vector<char> buffer(item.text.size() * 4 * 16 * 60 + 1024);
  std::string text = item.text;
  const int quads = stb_easy_font_print(0.0F, 0.0F, text.data(), nullptr, buffer.data(),
                                        static_cast<int>(buffer.size()));
  out.positions.reserve(static_cast<std::size_t>(quads) * 8);
  for (int q = 0; q < quads * 4; ++q) {
    float xy[2];
    std::memcpy(xy, buffer.data() + static_cast<std::size_t>(q) * 16, sizeof(xy));
    out.positions.push_back(item.origin_px.x + item.scale * xy[0]);
    out.positions.push_back(item.origin_px.y + item.scale * xy[1]);
  }
  return out;
}

}  // namespace sb::render
