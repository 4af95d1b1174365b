// The stereo renderer: draws a Scene for both eyes into a two-layer colour + depth target, either
// in one pass with VK_KHR_multiview (the eye is gl_ViewIndex) or in two passes (one per layer)
// behind the same interface, and reads the layers back as images.
//
// Geometry is streamed: every frame copies what the Scene holds into that frame slot's ring
// buffers (host-visible vertex, index and uniform buffers that grow when a frame needs more), so
// meshes may change size and topology every frame and pipelines are never rebuilt for it. A mesh
// with change tracking (MeshData::revision, scene.h) is copied only where it changed since the
// slot last held it; an untracked one is copied whole.
//
// Threading: one thread owns a StereoRenderer (the render thread); its calls block until the GPU
// has finished what they read back.
#pragma once

#include <functional>
#include <memory>

#include "render/image.h"
#include "render/scene.h"
#include "render/stereo_math.h"
#include "render/vk_context.h"

namespace sb::render {

enum class StereoPath {
  kAuto,       // multiview where the device has it and draws it right
               // (DeviceFeatures::multiview_drops_clipped_draws), otherwise two passes
  kMultiview,  // throws VulkanError where the device lacks multiview
  kTwoPass,
};

struct RendererOptions {
  int width = 256;   // per eye, pixels
  int height = 160;  // per eye, pixels
  StereoPath path = StereoPath::kAuto;
};

struct FrameStats {
  std::size_t vertices = 0;
  std::size_t triangles = 0;
  std::size_t bytes_streamed = 0;  // copied into the ring buffers this frame
  std::size_t vertices_copied = 0;  // of all vertices (meshes, lines, points, text) this frame
  std::size_t indices_copied = 0;
  int meshes_reused = 0;           // meshes not copied at all (unchanged since the slot held them)
  double stream_ms = 0.0;          // CPU time spent copying geometry into the ring buffers
  double gpu_wait_ms = 0.0;        // submission to fence (drawing, read-back included)
  int passes = 0;                  // render passes this frame (1 multiview, 2 two-pass)
  int buffer_reallocations = 0;    // ring buffers grown since the renderer was created
};

// An instance and device for offscreen work (no window, no surface).
std::shared_ptr<VulkanContext> make_offscreen_context(bool validation, const std::string& gpu_name = {});

class StereoRenderer {
 public:
  // Throws VulkanError (StereoPath::kMultiview without device support, or Vulkan failures) and
  // std::invalid_argument for a size outside 1..8192.
  StereoRenderer(std::shared_ptr<VulkanContext> context, const RendererOptions& options);
  ~StereoRenderer();
  StereoRenderer(const StereoRenderer&) = delete;
  StereoRenderer& operator=(const StereoRenderer&) = delete;

  // Both eyes, read back. Throws std::invalid_argument for an invalid mesh in scene.
  StereoImages render(const Scene& scene, const StereoViews& views);
  // One eye (the cyclopean view for mono output), read back.
  Image render_mono(const Scene& scene, const EyeView& view);

  // Copies the scene's geometry into the next ring slot exactly as a frame does, without drawing
  // (measures streaming alone). Returns that frame's statistics.
  const FrameStats& stream_only(const Scene& scene);

  // Changes the per-eye size; recreates the targets, not the pipelines.
  void resize(int width, int height);
  int width() const;
  int height() const;
  bool multiview() const;
  const FrameStats& last_frame() const;
  VulkanContext& context();

  // For the window: draws into the colour target (both layers, or layer 0 only when both_eyes is
  // false) and then lets `after` record commands that read colour_image() (each layer is in
  // VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL), submits waiting on `wait` (at the transfer stage, may
  // be null) and signalling `signal` (may be null). Returns without waiting for the GPU.
  void submit(const Scene& scene, const StereoViews& views, bool both_eyes,
              const std::function<void(VkCommandBuffer)>& after, VkSemaphore wait,
              VkSemaphore signal);
  // Blocks until every submission of this renderer has finished.
  void wait_idle();
  VkImage colour_image() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace sb::render
