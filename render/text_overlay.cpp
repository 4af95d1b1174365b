#include "render/text_overlay.h"

#include <algorithm>
#include <cstring>
#include <string>
#include <vector>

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
  // What the font can draw: printable ASCII and newlines. A tab becomes spaces to the next
  // multiple of four columns (the font drew fragments of other glyphs for it), another control
  // character nothing, and each character beyond ASCII (a UTF-8 sequence) a '?', so that a
  // missing letter shows (they vanished without a trace).
  std::string text;
  text.reserve(item.text.size() + 16);
  std::size_t column = 0;
  for (std::size_t i = 0; i < item.text.size(); ++i) {
    const auto c = static_cast<unsigned char>(item.text[i]);
    if (c == '\n') {
      text += '\n';
      column = 0;
    } else if (c == '\t') {
      do {
        text += ' ';
        ++column;
      } while (column % 4 != 0);
    } else if (c >= 0x20 && c < 0x7f) {
      text += static_cast<char>(c);
      ++column;
    } else if (c >= 0xc0 ||
               (c >= 0x80 && (i == 0 || static_cast<unsigned char>(item.text[i - 1]) < 0x80))) {
      text += '?';  // a sequence's lead byte (or a stray continuation byte)
      ++column;
    }
  }
  std::vector<char> buffer(text.size() * 4 * 16 * 60 + 1024);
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

TextQuads clip_to_image(const TextQuads& quads, float margin_px, float width, float height) {
  TextQuads out;
  out.positions.reserve(quads.positions.size());
  const float x_lo = margin_px;
  const float x_hi = width - margin_px;
  for (std::size_t q = 0; q + 8 <= quads.positions.size(); q += 8) {
    float x0 = quads.positions[q];
    float x1 = x0;
    float y0 = quads.positions[q + 1];
    float y1 = y0;
    for (std::size_t v = 1; v < 4; ++v) {
      x0 = std::min(x0, quads.positions[q + 2 * v]);
      x1 = std::max(x1, quads.positions[q + 2 * v]);
      y0 = std::min(y0, quads.positions[q + 2 * v + 1]);
      y1 = std::max(y1, quads.positions[q + 2 * v + 1]);
    }
    x0 = std::max(x0, x_lo);
    x1 = std::min(x1, x_hi);
    y0 = std::max(y0, 0.0F);
    y1 = std::min(y1, height);
    if (!(x0 < x1) || !(y0 < y1)) {
      continue;
    }
    out.positions.insert(out.positions.end(), {x0, y0, x1, y0, x1, y1, x0, y1});
  }
  return out;
}

}  // namespace sb::render
