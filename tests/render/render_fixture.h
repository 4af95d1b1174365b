// Shared helpers for the offscreen render tests: one validated lavapipe context per test, a
// check that the debug messenger counted no validation errors or warnings, and image measures
// (mask centroid and equivalent radius, pixel differences).
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <vector>
#include <memory>
#include <string>

#include "render/image.h"
#include "render/stereo_math.h"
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

using Projector = std::function<glm::vec2(const glm::vec3&)>;

// The silhouette of a sphere seen from eye is the circle where the tangent cone touches it; its
// image is an ellipse. Returns its area centroid and equivalent radius sqrt(area / pi) in pixels.
inline Blob analytic_sphere(const glm::vec3& eye, const glm::vec3& centre, float radius,
                     const Projector& project) {
  const glm::dvec3 e(eye);
  const glm::dvec3 c(centre);
  const double d = glm::length(c - e);
  const glm::dvec3 u = (c - e) / d;
  const double r = radius;
  const glm::dvec3 q = e + u * ((d * d - r * r) / d);
  const double rho = r * std::sqrt(d * d - r * r) / d;
  const glm::dvec3 a = glm::normalize(glm::cross(u, std::abs(u.y) < 0.9 ? glm::dvec3(0, 1, 0)
                                                                          : glm::dvec3(1, 0, 0)));
  const glm::dvec3 b = glm::cross(u, a);
  constexpr int kN = 720;
  std::vector<glm::dvec2> poly;
  for (int i = 0; i < kN; ++i) {
    const double t = 2.0 * 3.14159265358979 * i / kN;
    poly.push_back(glm::dvec2(project(glm::vec3(q + rho * (std::cos(t) * a + std::sin(t) * b)))));
  }
  double area = 0.0;
  double cx = 0.0;
  double cy = 0.0;
  for (int i = 0; i < kN; ++i) {
    const glm::dvec2 p0 = poly[static_cast<std::size_t>(i)];
    const glm::dvec2 p1 = poly[static_cast<std::size_t>((i + 1) % kN)];
    const double cr = p0.x * p1.y - p1.x * p0.y;
    area += cr;
    cx += (p0.x + p1.x) * cr;
    cy += (p0.y + p1.y) * cr;
  }
  area *= 0.5;
  Blob blob;
  blob.count = std::abs(area);
  blob.cx = cx / (6.0 * area);
  blob.cy = cy / (6.0 * area);
  return blob;
}

// Default workbench screen (1.0 x 0.6 m, z = 0) to kW x kH pixels.
inline Projector workbench_projector(const glm::vec3& eye) {
  return [eye](const glm::vec3& p) {
    const float t = eye.z / (eye.z - p.z);
    const glm::vec3 hit = eye + t * (p - eye);
    return glm::vec2((hit.x + 0.5F) * kW, (0.3F - hit.y) / 0.6F * kH);
  };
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
