// RGBA8 images read back from the renderer, the stereo frame packings built from a pair of eye
// images, and PNG output (stb_image_write).
//
// Threading: pure functions, any thread.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace sb::render {

struct Image {
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> rgba;  // row-major from the top-left, 4 bytes per pixel

  Image() = default;
  Image(int w, int h) : width(w), height(h), rgba(static_cast<std::size_t>(w) * h * 4, 0) {}
  std::uint8_t* pixel(int x, int y) { return &rgba[(static_cast<std::size_t>(y) * width + x) * 4]; }
  const std::uint8_t* pixel(int x, int y) const {
    return &rgba[(static_cast<std::size_t>(y) * width + x) * 4];
  }
};

struct StereoImages {
  Image left;
  Image right;
};

enum class OutputMode { kSeparate, kSideBySide, kTopBottom, kAnaglyph, kMono };

// "separate", "sbs", "tb", "anaglyph", "mono".
std::optional<OutputMode> parse_output_mode(const std::string& name);
const char* output_mode_name(OutputMode mode);

// Full-resolution frame packings: left | right (2W x H) and left over right (W x 2H).
Image side_by_side(const Image& left, const Image& right);
Image top_bottom(const Image& left, const Image& right);
// Red-cyan: red from the left eye's luminance, green and blue from the right eye (half-colour
// anaglyph, which keeps retinal rivalry low for the red channel).
Image anaglyph_red_cyan(const Image& left, const Image& right);

// Writes a PNG; throws std::runtime_error naming the path when it cannot.
void write_png(const Image& image, const std::filesystem::path& path);
// Throws std::invalid_argument naming the file when it is not a readable PNG.
Image read_png(const std::filesystem::path& path);

// The files an output mode writes for PATH: separate gives PATH_left.png and PATH_right.png
// (stem plus suffix), every other mode PATH itself.
std::vector<std::filesystem::path> output_paths(OutputMode mode, const std::filesystem::path& path);

// Writes stereo in the given packing (mono is not a packing of two eyes: pass its one image as
// both). Returns the paths written.
std::vector<std::filesystem::path> write_stereo(const StereoImages& images, OutputMode mode,
                                                const std::filesystem::path& path);

}  // namespace sb::render
