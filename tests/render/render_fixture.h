// Shared helpers for the offscreen render tests: one validated lavapipe context per test, a
// check that the debug messenger counted no validation errors or warnings, and image measures
// (mask centroid and equivalent radius, pixel differences).
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>

#include "render/image.h"
#include "render/stereo_renderer.h"

namespace sb::render::testing {

constexpr int kW = 256;
constexpr int kH = 160;

// Every test renders with the validation layer on; TearDown fails the test if the messenger
// counted any error or warning.
class RenderTest : public ::testing::Test {
 protected:
  void SetUp() override { context_ = make_offscreen_context(/*validation=*/true); }
  void TearDown() override {
    if (context_) {
      const ValidationCounts before = context_->validation().counts();
      EXPECT_EQ(before.problems(), 0) << first_messages(before);
    }
    renderers_.clear();
    if (context_) {
      const ValidationCounts after = context_->validation().counts();
      EXPECT_EQ(after.problems(), 0) << first_messages(after);
    }
  }
  static std::string first_messages(const ValidationCounts& c) {
    std::string s;
    for (const auto& m : c.messages) {
      s += m + "\n";
    }
    return s;
  }
  StereoRenderer& renderer(StereoPath path = StereoPath::kAuto, int w = kW, int h = kH) {
    RendererOptions o;
    o.width = w;
    o.height = h;
    o.path = path;
    renderers_.push_back(std::make_unique<StereoRenderer>(context_, o));
    return *renderers_.back();
  }
  // Writes an image under the build folder so that a failing test can be looked at.
  static void keep(const Image& img, const std::string& name) {
    const std::filesystem::path dir = std::filesystem::temp_directory_path() / "sb_render_tests";
    std::filesystem::create_directories(dir);
    write_png(img, dir / (name + ".png"));
  }

  std::shared_ptr<VulkanContext> context_;
  std::vector<std::unique_ptr<StereoRenderer>> renderers_;
};

struct Blob {
  double count = 0.0;
  double cx = 0.0;  // centroid, pixel coordinates (pixel centres at +0.5)
  double cy = 0.0;
  double radius() const { return std::sqrt(count / 3.14159265358979); }
};

// Pixels whose channel sum exceeds threshold count as lit.
inline Blob lit_blob(const Image& img, int threshold = 60, int x0 = 0, int x1 = -1) {
  Blob b;
  if (x1 < 0) x1 = img.width;
  for (int y = 0; y < img.height; ++y) {
    for (int x = x0; x < x1; ++x) {
      const std::uint8_t* p = img.pixel(x, y);
      if (p[0] + p[1] + p[2] > threshold) {
        b.count += 1.0;
        b.cx += x + 0.5;
        b.cy += y + 0.5;
      }
    }
  }
  if (b.count > 0) {
    b.cx /= b.count;
    b.cy /= b.count;
  }
  return b;
}

struct Difference {
  int max_channel = 0;
  double fraction_differing = 0.0;  // pixels with any channel differing by more than tolerance
};

inline Difference difference(const Image& a, const Image& b, int tolerance) {
  Difference d;
  if (a.width != b.width || a.height != b.height) {
    d.max_channel = 255;
    d.fraction_differing = 1.0;
    return d;
  }
  std::size_t differing = 0;
  for (std::size_t i = 0; i < a.rgba.size(); i += 4) {
    int m = 0;
    for (int c = 0; c < 3; ++c) {
      m = std::max(m, std::abs(int(a.rgba[i + c]) - int(b.rgba[i + c])));
    }
    d.max_channel = std::max(d.max_channel, m);
    if (m > tolerance) ++differing;
  }
  d.fraction_differing = double(differing) / double(a.rgba.size() / 4);
  return d;
}

}  // namespace sb::render::testing
