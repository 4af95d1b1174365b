#include "render/window.h"

#define GLFW_INCLUDE_VULKAN
#include <GLFW/glfw3.h>

#include <algorithm>
#include <cstring>
#include <utility>
#include <stdexcept>
#include <vector>

#include "render/stereo_renderer.h"

namespace sb::render {

namespace {

// The key codes of window.h are GLFW's.
static_assert(kKeyEscape == GLFW_KEY_ESCAPE && kKeyEnter == GLFW_KEY_ENTER &&
              kKeyTab == GLFW_KEY_TAB && kKeyBackspace == GLFW_KEY_BACKSPACE &&
              kKeyRight == GLFW_KEY_RIGHT && kKeyLeft == GLFW_KEY_LEFT &&
              kKeyDown == GLFW_KEY_DOWN && kKeyUp == GLFW_KEY_UP && GLFW_KEY_A == 'A' &&
              GLFW_KEY_0 == '0' && GLFW_KEY_SPACE == ' ');

// A host-visible, coherent, persistently mapped buffer.
struct HostBuffer {
  VkBuffer buffer = VK_NULL_HANDLE;
  VkDeviceMemory memory = VK_NULL_HANDLE;
  void* mapped = nullptr;
  VkDeviceSize size = 0;
};

void destroy_host_buffer(VkDevice dev, HostBuffer& b) {
  if (b.buffer != VK_NULL_HANDLE) {
    vkDestroyBuffer(dev, b.buffer, nullptr);
    vkFreeMemory(dev, b.memory, nullptr);
  }
  b = {};
}

void ensure_host_buffer(const VulkanContext& ctx, HostBuffer& b, VkDeviceSize size,
                        VkBufferUsageFlags usage) {
  if (b.size >= size) {
    return;
  }
  destroy_host_buffer(ctx.device(), b);
  VkBufferCreateInfo bi{};
  bi.sType = VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO;
  bi.size = size;
  bi.usage = usage;
  bi.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
  vk_check(vkCreateBuffer(ctx.device(), &bi, nullptr, &b.buffer), "vkCreateBuffer (window)");
  VkMemoryRequirements req{};
  vkGetBufferMemoryRequirements(ctx.device(), b.buffer, &req);
  VkMemoryAllocateInfo ai{};
  ai.sType = VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO;
  ai.allocationSize = req.size;
  ai.memoryTypeIndex = ctx.memory_type(
      req.memoryTypeBits, VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT);
  const VkResult r = vkAllocateMemory(ctx.device(), &ai, nullptr, &b.memory);
  if (r != VK_SUCCESS) {
    vkDestroyBuffer(ctx.device(), b.buffer, nullptr);
    b = {};
    vk_check(r, "vkAllocateMemory (window)");
  }
  vk_check(vkBindBufferMemory(ctx.device(), b.buffer, b.memory, 0), "vkBindBufferMemory (window)");
  vk_check(vkMapMemory(ctx.device(), b.memory, 0, VK_WHOLE_SIZE, 0, &b.mapped), "vkMapMemory (window)");
  b.size = size;
}

bool is_bgra(VkFormat f) { return f == VK_FORMAT_B8G8R8A8_UNORM || f == VK_FORMAT_B8G8R8A8_SRGB; }
bool is_rgba(VkFormat f) { return f == VK_FORMAT_R8G8B8A8_UNORM || f == VK_FORMAT_R8G8B8A8_SRGB; }

// One layout transition of a single-layer colour image.
void image_barrier(VkCommandBuffer cmd, VkImage image, VkAccessFlags src_access,
                   VkAccessFlags dst_access, VkImageLayout old_layout, VkImageLayout new_layout,
                   VkPipelineStageFlags src_stage, VkPipelineStageFlags dst_stage) {
  VkImageMemoryBarrier b{};
  b.sType = VK_STRUCTURE_TYPE_IMAGE_MEMORY_BARRIER;
  b.srcQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
  b.dstQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
  b.image = image;
  b.subresourceRange = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 1, 0, 1};
  b.srcAccessMask = src_access;
  b.dstAccessMask = dst_access;
  b.oldLayout = old_layout;
  b.newLayout = new_layout;
  vkCmdPipelineBarrier(cmd, src_stage, dst_stage, 0, 0, nullptr, 0, nullptr, 1, &b);
}

}  // namespace

struct StereoWindow::Impl {
  WindowOptions options;
  GLFWwindow* window = nullptr;
  std::shared_ptr<VulkanContext> ctx;
  std::unique_ptr<StereoRenderer> renderer;
  VkSwapchainKHR swapchain = VK_NULL_HANDLE;
  VkFormat format = VK_FORMAT_UNDEFINED;
  VkExtent2D extent{0, 0};
  std::vector<VkImage> images;
  std::vector<VkSemaphore> render_done;  // one per swapchain image
  VkSemaphore acquired = VK_NULL_HANDLE;
  WindowInput input;
  bool dirty = false;
  int recreations = -1;
  int presented = 0;
  // Anaglyph: the eyes are read back, combined on the CPU by the same function as the PNG output
  // (anaglyph_red_cyan), and copied into the swapchain image from a host-visible staging buffer
  // with the window's own command buffer.
  VkCommandPool pool = VK_NULL_HANDLE;
  VkCommandBuffer cmd = VK_NULL_HANDLE;
  VkFence fence = VK_NULL_HANDLE;
  HostBuffer staging;
  // Capture: the next frame's swapchain image is also copied here before it is presented.
  bool capture_requested = false;
  bool can_capture = false;
  HostBuffer capture_buffer;
  Image captured;

  explicit Impl(const WindowOptions& o) : options(o) {
    if (o.output == OutputMode::kSeparate) {
      throw std::invalid_argument(
          "window: output 'separate' cannot be shown in one window; expected sbs, tb, anaglyph "
          "or mono (for two projectors, show sbs on a desktop that spans both)");
    }
    if (glfwInit() != GLFW_TRUE) {
      throw std::runtime_error("window: GLFW cannot open a display (is DISPLAY set?)");
    }
    try {
      if (glfwVulkanSupported() != GLFW_TRUE) {
        throw std::runtime_error("window: GLFW found no Vulkan loader");
      }
      glfwWindowHint(GLFW_CLIENT_API, GLFW_NO_API);
      glfwWindowHint(GLFW_RESIZABLE, GLFW_TRUE);
      window = glfwCreateWindow(o.width, o.height, o.title.c_str(), nullptr, nullptr);
      if (window == nullptr) {
        throw std::runtime_error("window: glfwCreateWindow failed");
      }
      glfwSetWindowUserPointer(window, this);
      glfwSetFramebufferSizeCallback(window, [](GLFWwindow* w, int, int) {
        static_cast<Impl*>(glfwGetWindowUserPointer(w))->dirty = true;
      });
      glfwSetKeyCallback(window, [](GLFWwindow* w, int key, int, int action, int mods) {
        if (action == GLFW_PRESS || action == GLFW_REPEAT) {
          Impl* self = static_cast<Impl*>(glfwGetWindowUserPointer(w));
          self->input.keys_pressed.push_back(key);
          self->input.shift = (mods & GLFW_MOD_SHIFT) != 0;
          self->input.control = (mods & GLFW_MOD_CONTROL) != 0;
        }
      });
      glfwSetCursorPosCallback(window, [](GLFWwindow* w, double x, double y) {
        Impl* self = static_cast<Impl*>(glfwGetWindowUserPointer(w));
        self->input.cursor_x = x;
        self->input.cursor_y = y;
      });
      glfwSetCursorEnterCallback(window, [](GLFWwindow* w, int entered) {
        static_cast<Impl*>(glfwGetWindowUserPointer(w))->input.inside = entered == GLFW_TRUE;
      });
      glfwSetMouseButtonCallback(window, [](GLFWwindow* w, int button, int action, int) {
        if (button >= 0 && button < 3) {
          static_cast<Impl*>(glfwGetWindowUserPointer(w))
              ->input.buttons_down[static_cast<std::size_t>(button)] = action == GLFW_PRESS;
        }
      });
      glfwSetScrollCallback(window, [](GLFWwindow* w, double, double dy) {
        static_cast<Impl*>(glfwGetWindowUserPointer(w))->input.scroll += dy;
      });
      ContextOptions co;
      co.validation = o.validation;
      co.gpu_name = o.gpu_name;
      std::uint32_t n = 0;
      const char** ext = glfwGetRequiredInstanceExtensions(&n);
      for (std::uint32_t i = 0; i < n; ++i) {
        co.instance_extensions.emplace_back(ext[i]);
      }
      GLFWwindow* win = window;
      co.make_surface = [win](VkInstance instance) {
        VkSurfaceKHR s = VK_NULL_HANDLE;
        vk_check(glfwCreateWindowSurface(instance, win, nullptr, &s), "glfwCreateWindowSurface");
        return s;
      };
      ctx = std::make_shared<VulkanContext>(co);
      VkSemaphoreCreateInfo si{};
      si.sType = VK_STRUCTURE_TYPE_SEMAPHORE_CREATE_INFO;
      vk_check(vkCreateSemaphore(ctx->device(), &si, nullptr, &acquired), "vkCreateSemaphore");
      VkCommandPoolCreateInfo cp{};
      cp.sType = VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO;
      cp.flags = VK_COMMAND_POOL_CREATE_RESET_COMMAND_BUFFER_BIT;
      cp.queueFamilyIndex = ctx->queue_family();
      vk_check(vkCreateCommandPool(ctx->device(), &cp, nullptr, &pool), "vkCreateCommandPool");
      VkCommandBufferAllocateInfo ca{};
      ca.sType = VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO;
      ca.commandPool = pool;
      ca.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
      ca.commandBufferCount = 1;
      vk_check(vkAllocateCommandBuffers(ctx->device(), &ca, &cmd), "vkAllocateCommandBuffers");
      VkFenceCreateInfo fi{};
      fi.sType = VK_STRUCTURE_TYPE_FENCE_CREATE_INFO;
      fi.flags = VK_FENCE_CREATE_SIGNALED_BIT;
      vk_check(vkCreateFence(ctx->device(), &fi, nullptr, &fence), "vkCreateFence");
      create_swapchain();
      RendererOptions ro;
      const VkExtent2D eye = eye_size();
      ro.width = static_cast<int>(std::max(1U, eye.width));
      ro.height = static_cast<int>(std::max(1U, eye.height));
      renderer = std::make_unique<StereoRenderer>(ctx, ro);
    } catch (...) {
      destroy();
      throw;
    }
  }

  ~Impl() { destroy(); }

  void destroy() {
    if (ctx) {
      vkDeviceWaitIdle(ctx->device());
      renderer.reset();
      destroy_swapchain(swapchain);
      swapchain = VK_NULL_HANDLE;
      if (acquired != VK_NULL_HANDLE) {
        vkDestroySemaphore(ctx->device(), acquired, nullptr);
        acquired = VK_NULL_HANDLE;
      }
      destroy_host_buffer(ctx->device(), staging);
      destroy_host_buffer(ctx->device(), capture_buffer);
      if (fence != VK_NULL_HANDLE) {
        vkDestroyFence(ctx->device(), fence, nullptr);
        fence = VK_NULL_HANDLE;
      }
      if (pool != VK_NULL_HANDLE) {
        vkDestroyCommandPool(ctx->device(), pool, nullptr);  // frees cmd
        pool = VK_NULL_HANDLE;
        cmd = VK_NULL_HANDLE;
      }
      ctx.reset();
    }
    if (window != nullptr) {
      glfwDestroyWindow(window);
      window = nullptr;
    }
    glfwTerminate();
  }

  VkExtent2D eye_size() const {
    switch (options.output) {
      case OutputMode::kSideBySide: return {std::max(1U, extent.width / 2), extent.height};
      case OutputMode::kTopBottom: return {extent.width, std::max(1U, extent.height / 2)};
      default: return extent;
    }
  }

  void destroy_swapchain(VkSwapchainKHR old) {
    for (VkSemaphore s : render_done) {
      vkDestroySemaphore(ctx->device(), s, nullptr);
    }
    render_done.clear();
    if (old != VK_NULL_HANDLE) {
      vkDestroySwapchainKHR(ctx->device(), old, nullptr);
    }
  }

  // Returns false when the window is minimised (nothing to create yet).
  bool create_swapchain() {
    int fw = 0;
    int fh = 0;
    glfwGetFramebufferSize(window, &fw, &fh);
    if (fw == 0 || fh == 0) {
      return false;
    }
    VkPhysicalDevice pd = ctx->physical_device();
    VkSurfaceKHR surface = ctx->surface();
    VkSurfaceCapabilitiesKHR caps{};
    vk_check(vkGetPhysicalDeviceSurfaceCapabilitiesKHR(pd, surface, &caps),
             "vkGetPhysicalDeviceSurfaceCapabilitiesKHR");
    if ((caps.supportedUsageFlags & VK_IMAGE_USAGE_TRANSFER_DST_BIT) == 0) {
      throw VulkanError("window: the swapchain images cannot be transfer destinations");
    }
    std::uint32_t nf = 0;
    vkGetPhysicalDeviceSurfaceFormatsKHR(pd, surface, &nf, nullptr);
    std::vector<VkSurfaceFormatKHR> formats(nf);
    vkGetPhysicalDeviceSurfaceFormatsKHR(pd, surface, &nf, formats.data());
    if (formats.empty()) {
      throw VulkanError("window: the surface offers no formats");
    }
    VkSurfaceFormatKHR chosen = formats[0];
    for (const auto& f : formats) {
      if (f.format == VK_FORMAT_B8G8R8A8_UNORM || f.format == VK_FORMAT_R8G8B8A8_UNORM) {
        chosen = f;
        break;
      }
    }
    VkExtent2D e = caps.currentExtent;
    if (e.width == UINT32_MAX) {
      e.width = std::clamp(static_cast<std::uint32_t>(fw), caps.minImageExtent.width,
                           caps.maxImageExtent.width);
      e.height = std::clamp(static_cast<std::uint32_t>(fh), caps.minImageExtent.height,
                            caps.maxImageExtent.height);
    }
    if (e.width == 0 || e.height == 0) {
      return false;
    }
    std::uint32_t count = std::max(caps.minImageCount, 2U);
    if (caps.maxImageCount > 0) {
      count = std::min(count, caps.maxImageCount);
    }
    VkSwapchainCreateInfoKHR ci{};
    ci.sType = VK_STRUCTURE_TYPE_SWAPCHAIN_CREATE_INFO_KHR;
    ci.surface = surface;
    ci.minImageCount = count;
    ci.imageFormat = chosen.format;
    ci.imageColorSpace = chosen.colorSpace;
    ci.imageExtent = e;
    ci.imageArrayLayers = 1;
    ci.imageUsage = VK_IMAGE_USAGE_TRANSFER_DST_BIT;
    can_capture = (caps.supportedUsageFlags & VK_IMAGE_USAGE_TRANSFER_SRC_BIT) != 0 &&
                  (is_bgra(chosen.format) || is_rgba(chosen.format));
    if (can_capture) {
      ci.imageUsage |= VK_IMAGE_USAGE_TRANSFER_SRC_BIT;
    }
    ci.imageSharingMode = VK_SHARING_MODE_EXCLUSIVE;
    ci.preTransform = caps.currentTransform;
    ci.compositeAlpha = VK_COMPOSITE_ALPHA_OPAQUE_BIT_KHR;
    ci.presentMode = VK_PRESENT_MODE_FIFO_KHR;  // always available
    ci.clipped = VK_TRUE;
    ci.oldSwapchain = swapchain;
    VkSwapchainKHR fresh = VK_NULL_HANDLE;
    vk_check(vkCreateSwapchainKHR(ctx->device(), &ci, nullptr, &fresh), "vkCreateSwapchainKHR");
    destroy_swapchain(swapchain);
    swapchain = fresh;
    format = chosen.format;
    extent = e;
    std::uint32_t ni = 0;
    vkGetSwapchainImagesKHR(ctx->device(), swapchain, &ni, nullptr);
    images.resize(ni);
    vkGetSwapchainImagesKHR(ctx->device(), swapchain, &ni, images.data());
    VkSemaphoreCreateInfo si{};
    si.sType = VK_STRUCTURE_TYPE_SEMAPHORE_CREATE_INFO;
    render_done.resize(ni, VK_NULL_HANDLE);
    for (auto& s : render_done) {
      vk_check(vkCreateSemaphore(ctx->device(), &si, nullptr, &s), "vkCreateSemaphore");
    }
    ++recreations;
    dirty = false;
    return true;
  }

  bool recreate() {
    vkDeviceWaitIdle(ctx->device());
    return create_swapchain();
  }

  // Copies the swapchain image (in TRANSFER_DST layout, just written) into the capture buffer
  // and leaves it in TRANSFER_SRC layout.
  void record_capture(VkCommandBuffer c, VkImage dst) {
    ensure_host_buffer(*ctx, capture_buffer,
                       static_cast<VkDeviceSize>(extent.width) * extent.height * 4,
                       VK_BUFFER_USAGE_TRANSFER_DST_BIT);
    image_barrier(c, dst, VK_ACCESS_TRANSFER_WRITE_BIT, VK_ACCESS_TRANSFER_READ_BIT, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT);
    VkBufferImageCopy region{};
    region.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
    region.imageExtent = {extent.width, extent.height, 1};
    vkCmdCopyImageToBuffer(c, dst, VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, capture_buffer.buffer, 1,
                           &region);
  }

  // Moves the written swapchain image to the present layout (capturing it first if asked).
  void finish_image(VkCommandBuffer c, VkImage dst, bool capture) {
    VkImageLayout layout = VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL;
    VkAccessFlags access = VK_ACCESS_TRANSFER_WRITE_BIT;
    if (capture) {
      record_capture(c, dst);
      layout = VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL;
      access = VK_ACCESS_TRANSFER_READ_BIT;
    }
    image_barrier(c, dst, access, 0, layout, VK_IMAGE_LAYOUT_PRESENT_SRC_KHR, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_BOTTOM_OF_PIPE_BIT);
  }

  // The capture buffer (swapchain bytes) as an RGBA image.
  void read_capture() {
    captured = Image(static_cast<int>(extent.width), static_cast<int>(extent.height));
    std::memcpy(captured.rgba.data(), capture_buffer.mapped, captured.rgba.size());
    if (is_bgra(format)) {
      for (std::size_t i = 0; i < captured.rgba.size(); i += 4) {
        std::swap(captured.rgba[i], captured.rgba[i + 2]);
      }
    }
  }

  void blit(VkCommandBuffer c, VkImage dst, bool capture) {
    image_barrier(c, dst, 0, VK_ACCESS_TRANSFER_WRITE_BIT, VK_IMAGE_LAYOUT_UNDEFINED, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT);
    VkClearColorValue black{};
    const VkImageSubresourceRange range{VK_IMAGE_ASPECT_COLOR_BIT, 0, 1, 0, 1};
    vkCmdClearColorImage(c, dst, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, &black, 1, &range);
    VkMemoryBarrier mb{};
    mb.sType = VK_STRUCTURE_TYPE_MEMORY_BARRIER;
    mb.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
    mb.dstAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
    vkCmdPipelineBarrier(c, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT, 0, 1,
                         &mb, 0, nullptr, 0, nullptr);
    const auto ew = static_cast<std::int32_t>(renderer->width());
    const auto eh = static_cast<std::int32_t>(renderer->height());
    const int eyes = options.output == OutputMode::kMono ? 1 : 2;
    for (int e = 0; e < eyes; ++e) {
      VkImageBlit region{};
      region.srcSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, static_cast<std::uint32_t>(e), 1};
      region.srcOffsets[1] = {ew, eh, 1};
      region.dstSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
      const std::int32_t ox = options.output == OutputMode::kSideBySide ? e * ew : 0;
      const std::int32_t oy = options.output == OutputMode::kTopBottom ? e * eh : 0;
      region.dstOffsets[0] = {ox, oy, 0};
      region.dstOffsets[1] = {ox + ew, oy + eh, 1};
      vkCmdBlitImage(c, renderer->colour_image(), VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, dst,
                     VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, 1, &region, VK_FILTER_NEAREST);
    }
    finish_image(c, dst, capture);
  }

  // Anaglyph: render and read back both eyes, combine them, copy into the swapchain image.
  // Returns with `cmd` submitted (waiting on `acquired`, signalling render_done[index]).
  void draw_anaglyph(const Scene& scene, const StereoViews& views, std::uint32_t index,
                     bool capture) {
    if (!is_bgra(format) && !is_rgba(format)) {
      throw VulkanError("window: anaglyph needs an 8-bit RGBA or BGRA swapchain");
    }
    const StereoImages eyes = renderer->render(scene, views);
    Image a = anaglyph_red_cyan(eyes.left, eyes.right);
    const VkDeviceSize bytes = static_cast<VkDeviceSize>(a.rgba.size());
    vk_check(vkWaitForFences(ctx->device(), 1, &fence, VK_TRUE, UINT64_MAX), "vkWaitForFences");
    ensure_host_buffer(*ctx, staging, bytes, VK_BUFFER_USAGE_TRANSFER_SRC_BIT);
    auto* out = static_cast<std::uint8_t*>(staging.mapped);
    std::memcpy(out, a.rgba.data(), a.rgba.size());
    if (is_bgra(format)) {
      for (VkDeviceSize i = 0; i < bytes; i += 4) {
        std::swap(out[i], out[i + 2]);
      }
    }
    const VkImage dst = images[index];
    vk_check(vkResetFences(ctx->device(), 1, &fence), "vkResetFences");
    vk_check(vkResetCommandBuffer(cmd, 0), "vkResetCommandBuffer");
    VkCommandBufferBeginInfo bi{};
    bi.sType = VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO;
    bi.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
    vk_check(vkBeginCommandBuffer(cmd, &bi), "vkBeginCommandBuffer");
    image_barrier(cmd, dst, 0, VK_ACCESS_TRANSFER_WRITE_BIT, VK_IMAGE_LAYOUT_UNDEFINED, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT);
    VkBufferImageCopy region{};
    region.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
    region.imageExtent = {static_cast<std::uint32_t>(a.width), static_cast<std::uint32_t>(a.height),
                          1};
    vkCmdCopyBufferToImage(cmd, staging.buffer, dst, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, 1,
                           &region);
    finish_image(cmd, dst, capture);
    vk_check(vkEndCommandBuffer(cmd), "vkEndCommandBuffer");
    const VkPipelineStageFlags stage = VK_PIPELINE_STAGE_TRANSFER_BIT;
    VkSubmitInfo si{};
    si.sType = VK_STRUCTURE_TYPE_SUBMIT_INFO;
    si.waitSemaphoreCount = 1;
    si.pWaitSemaphores = &acquired;
    si.pWaitDstStageMask = &stage;
    si.commandBufferCount = 1;
    si.pCommandBuffers = &cmd;
    si.signalSemaphoreCount = 1;
    si.pSignalSemaphores = &render_done[index];
    vk_check(vkQueueSubmit(ctx->queue(), 1, &si, fence), "vkQueueSubmit (window)");
  }

  bool draw(const Scene& scene, const StereoViews& views) {
    int fw = 0;
    int fh = 0;
    glfwGetFramebufferSize(window, &fw, &fh);
    if (fw == 0 || fh == 0) {
      return false;  // minimised: keep the old swapchain until there is something to show
    }
    if (dirty || swapchain == VK_NULL_HANDLE) {
      if (!recreate()) {
        return false;
      }
    }
    // One frame in flight: the acquire semaphore is free again.
    renderer->wait_idle();
    vk_check(vkWaitForFences(ctx->device(), 1, &fence, VK_TRUE, UINT64_MAX), "vkWaitForFences");
    std::uint32_t index = 0;
    const VkResult acq = vkAcquireNextImageKHR(ctx->device(), swapchain, UINT64_MAX, acquired,
                                               VK_NULL_HANDLE, &index);
    if (acq == VK_ERROR_OUT_OF_DATE_KHR) {
      recreate();
      return false;
    }
    if (acq == VK_SUBOPTIMAL_KHR) {
      dirty = true;  // present this one, rebuild before the next
    } else {
      vk_check(acq, "vkAcquireNextImageKHR");
    }
    const VkExtent2D eye = eye_size();
    renderer->resize(static_cast<int>(eye.width), static_cast<int>(eye.height));
    const VkImage dst = images[index];
    const bool capture = capture_requested && can_capture;
    if (options.output == OutputMode::kAnaglyph) {
      draw_anaglyph(scene, views, index, capture);
    } else {
      renderer->submit(scene, views, options.output != OutputMode::kMono,
                       [this, dst, capture](VkCommandBuffer c) { blit(c, dst, capture); },
                       acquired, render_done[index]);
    }
    VkPresentInfoKHR pi{};
    pi.sType = VK_STRUCTURE_TYPE_PRESENT_INFO_KHR;
    pi.waitSemaphoreCount = 1;
    pi.pWaitSemaphores = &render_done[index];
    pi.swapchainCount = 1;
    pi.pSwapchains = &swapchain;
    pi.pImageIndices = &index;
    const VkResult pr = vkQueuePresentKHR(ctx->queue(), &pi);
    if (pr == VK_ERROR_OUT_OF_DATE_KHR || pr == VK_SUBOPTIMAL_KHR) {
      dirty = true;
    } else {
      vk_check(pr, "vkQueuePresentKHR");
    }
    ++presented;
    if (capture) {
      renderer->wait_idle();
      vk_check(vkWaitForFences(ctx->device(), 1, &fence, VK_TRUE, UINT64_MAX), "vkWaitForFences");
      read_capture();
      capture_requested = false;
    }
    return true;
  }
};

StereoWindow::StereoWindow(const WindowOptions& options)
    : impl_(std::make_unique<Impl>(options)) {}
StereoWindow::~StereoWindow() = default;

bool StereoWindow::draw(const Scene& scene, const StereoViews& views) {
  return impl_->draw(scene, views);
}
void StereoWindow::poll_events() { glfwPollEvents(); }
WindowInput StereoWindow::take_input() {
  WindowInput out = impl_->input;
  impl_->input.keys_pressed.clear();
  impl_->input.scroll = 0.0;
  return out;
}
void StereoWindow::inject_key(int key) { impl_->input.keys_pressed.push_back(key); }
void StereoWindow::inject_cursor(double x, double y) {
  impl_->input.cursor_x = x;
  impl_->input.cursor_y = y;
  impl_->input.inside = true;
}
void StereoWindow::inject_button(int button, bool down) {
  if (button >= 0 && button < 3) {
    impl_->input.buttons_down[static_cast<std::size_t>(button)] = down;
  }
}
void StereoWindow::inject_scroll(double steps) { impl_->input.scroll += steps; }
bool StereoWindow::should_close() const { return glfwWindowShouldClose(impl_->window) == GLFW_TRUE; }
void StereoWindow::request_close() { glfwSetWindowShouldClose(impl_->window, GLFW_TRUE); }
void StereoWindow::set_size(int width, int height) {
  glfwSetWindowSize(impl_->window, width, height);
  impl_->dirty = true;
}
void StereoWindow::iconify() { glfwIconifyWindow(impl_->window); }
void StereoWindow::restore() {
  glfwRestoreWindow(impl_->window);
  impl_->dirty = true;
}
int StereoWindow::framebuffer_width() const {
  int w = 0;
  int h = 0;
  glfwGetFramebufferSize(impl_->window, &w, &h);
  return w;
}
int StereoWindow::framebuffer_height() const {
  int w = 0;
  int h = 0;
  glfwGetFramebufferSize(impl_->window, &w, &h);
  return h;
}
int StereoWindow::swapchain_width() const { return static_cast<int>(impl_->extent.width); }
int StereoWindow::swapchain_height() const { return static_cast<int>(impl_->extent.height); }
int StereoWindow::swapchain_recreations() const { return impl_->recreations; }
int StereoWindow::frames_presented() const { return impl_->presented; }
VulkanContext& StereoWindow::context() { return *impl_->ctx; }
bool StereoWindow::request_capture() {
  impl_->capture_requested = true;
  return impl_->can_capture;
}
const Image& StereoWindow::captured() const { return impl_->captured; }

}  // namespace sb::render
