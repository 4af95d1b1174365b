#include "render/image.h"

#include <cerrno>
#include <cstring>
#include <fstream>
#include <stdexcept>
#include <string>
#include <system_error>
#include <vector>

#include <unistd.h>

#define STB_IMAGE_WRITE_IMPLEMENTATION
#define STB_IMAGE_WRITE_STATIC
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wold-style-cast"
#pragma GCC diagnostic ignored "-Wcast-align"
#pragma GCC diagnostic ignored "-Wdouble-promotion"
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#pragma GCC diagnostic ignored "-Wsign-compare"
#pragma GCC diagnostic ignored "-Wunused-parameter"
#pragma GCC diagnostic ignored "-Wimplicit-fallthrough"
#include <stb_image_write.h>
#define STB_IMAGE_IMPLEMENTATION
#define STB_IMAGE_STATIC
#define STBI_ONLY_PNG
#include <stb_image.h>
#pragma GCC diagnostic pop

namespace sb::render {
namespace {

void require_same_size(const Image& a, const Image& b) {
  if (a.width != b.width || a.height != b.height || a.width <= 0 || a.height <= 0) {
    throw std::invalid_argument("stereo images: left and right must have the same, non-zero size");
  }
}

std::uint8_t luminance(const std::uint8_t* p) {
  const int y = (77 * p[0] + 150 * p[1] + 29 * p[2] + 128) >> 8;
  return static_cast<std::uint8_t>(y > 255 ? 255 : y);
}

}  // namespace

std::optional<OutputMode> parse_output_mode(const std::string& name) {
  if (name == "separate") return OutputMode::kSeparate;
  if (name == "sbs") return OutputMode::kSideBySide;
  if (name == "tb") return OutputMode::kTopBottom;
  if (name == "anaglyph") return OutputMode::kAnaglyph;
  if (name == "mono") return OutputMode::kMono;
  return std::nullopt;
}

const char* output_mode_name(OutputMode mode) {
  switch (mode) {
    case OutputMode::kSeparate: return "separate";
    case OutputMode::kSideBySide: return "sbs";
    case OutputMode::kTopBottom: return "tb";
    case OutputMode::kAnaglyph: return "anaglyph";
    case OutputMode::kMono: return "mono";
  }
  return "?";
}

Image side_by_side(const Image& left, const Image& right) {
  require_same_size(left, right);
  Image out(2 * left.width, left.height);
  const std::size_t row = static_cast<std::size_t>(left.width) * 4;
  for (int y = 0; y < left.height; ++y) {
    std::memcpy(out.pixel(0, y), left.pixel(0, y), row);
    std::memcpy(out.pixel(left.width, y), right.pixel(0, y), row);
  }
  return out;
}

Image top_bottom(const Image& left, const Image& right) {
  require_same_size(left, right);
  Image out(left.width, 2 * left.height);
  std::memcpy(out.rgba.data(), left.rgba.data(), left.rgba.size());
  std::memcpy(out.rgba.data() + left.rgba.size(), right.rgba.data(), right.rgba.size());
  return out;
}

Image anaglyph_red_cyan(const Image& left, const Image& right) {
  require_same_size(left, right);
  Image out(left.width, left.height);
  for (std::size_t i = 0; i < out.rgba.size(); i += 4) {
    out.rgba[i] = luminance(&left.rgba[i]);
    out.rgba[i + 1] = right.rgba[i + 1];
    out.rgba[i + 2] = right.rgba[i + 2];
    out.rgba[i + 3] = 255;
  }
  return out;
}

Image read_png(const std::filesystem::path& path) {
  int w = 0;
  int h = 0;
  int channels = 0;
  unsigned char* data = stbi_load(path.c_str(), &w, &h, &channels, 4);
  if (data == nullptr) {
    throw std::invalid_argument(path.string() + ": not a readable PNG (" + stbi_failure_reason() +
                                ")");
  }
  Image img(w, h);
  std::memcpy(img.rgba.data(), data, img.rgba.size());
  stbi_image_free(data);
  return img;
}

void write_png(const Image& image, const std::filesystem::path& path) {
  if (image.width <= 0 || image.height <= 0 ||
      image.rgba.size() != static_cast<std::size_t>(image.width) * image.height * 4) {
    throw std::invalid_argument(path.string() + ": image has no pixels or a wrong buffer size");
  }
  // Encoded in memory, then written to a temporary file beside it whose writes and close are
  // checked, and renamed into place: stb's own file writer checks none (on a full disk it wrote
  // an empty file and said it was written).
  std::vector<unsigned char> png;
  const auto append = [](void* context, void* data, int size) {
    auto* out = static_cast<std::vector<unsigned char>*>(context);
    const auto* bytes = static_cast<const unsigned char*>(data);
    out->insert(out->end(), bytes, bytes + size);
  };
  if (stbi_write_png_to_func(append, &png, image.width, image.height, 4, image.rgba.data(),
                             image.width * 4) == 0) {
    throw std::runtime_error(path.string() + ": cannot encode the PNG file");
  }
  const std::filesystem::path tmp =
      path.parent_path() / ("." + path.filename().string() + ".tmp-" + std::to_string(::getpid()));
  errno = 0;
  std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(png.data()), static_cast<std::streamsize>(png.size()));
  out.close();
  std::error_code ec;
  if (out.fail()) {
    const int error = errno;
    std::filesystem::remove(tmp, ec);
    throw std::runtime_error(path.string() + ": cannot write the PNG file" +
                             (error != 0 ? std::string(" (") + std::strerror(error) + ")" : ""));
  }
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    const std::string why = ec.message();
    std::filesystem::remove(tmp, ec);
    throw std::runtime_error(path.string() + ": cannot write the PNG file (" + why + ")");
  }
}

std::vector<std::filesystem::path> output_paths(OutputMode mode,
                                                const std::filesystem::path& path) {
  if (mode != OutputMode::kSeparate) {
    return {path};
  }
  const std::filesystem::path dir = path.parent_path();
  const std::string stem = path.stem().string();
  const std::string ext = path.has_extension() ? path.extension().string() : ".png";
  return {dir / (stem + "_left" + ext), dir / (stem + "_right" + ext)};
}

std::vector<std::filesystem::path> write_stereo(const StereoImages& images, OutputMode mode,
                                                const std::filesystem::path& path) {
  const auto paths = output_paths(mode, path);
  switch (mode) {
    case OutputMode::kSeparate:
      write_png(images.left, paths[0]);
      write_png(images.right, paths[1]);
      break;
    case OutputMode::kSideBySide: write_png(side_by_side(images.left, images.right), path); break;
    case OutputMode::kTopBottom: write_png(top_bottom(images.left, images.right), path); break;
    case OutputMode::kAnaglyph:
      write_png(anaglyph_red_cyan(images.left, images.right), path);
      break;
    case OutputMode::kMono: write_png(images.left, path); break;
  }
  return paths;
}

}  // namespace sb::render
