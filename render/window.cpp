#include "render/window.h"

#define GLFW_INCLUDE_VULKAN
#include <GLFW/glfw3.h>

#include <algorithm>
#include <stdexcept>
#include <vector>

#include "render/stereo_renderer.h"

namespace sb::render {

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
  bool dirty = false;
  int recreations = -1;
  int presented = 0;

  explicit Impl(const WindowOptions& o) : options(o) {
    if (o.output != OutputMode::kSideBySide && o.output != OutputMode::kTopBottom &&
        o.output != OutputMode::kMono) {
      throw std::invalid_argument(std::string("window: output '") + output_mode_name(o.output) +
                                  "' cannot be shown in a window; expected sbs, tb or mono");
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

  void blit(VkCommandBuffer cmd, VkImage dst) {
    VkImageMemoryBarrier b{};
    b.sType = VK_STRUCTURE_TYPE_IMAGE_MEMORY_BARRIER;
    b.srcQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
    b.dstQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
    b.image = dst;
    b.subresourceRange = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 1, 0, 1};
    b.srcAccessMask = 0;
    b.dstAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
    b.oldLayout = VK_IMAGE_LAYOUT_UNDEFINED;
    b.newLayout = VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL;
    vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT, 0, 0,
                         nullptr, 0, nullptr, 1, &b);
    VkClearColorValue black{};
    const VkImageSubresourceRange range{VK_IMAGE_ASPECT_COLOR_BIT, 0, 1, 0, 1};
    vkCmdClearColorImage(cmd, dst, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, &black, 1, &range);
    VkMemoryBarrier mb{};
    mb.sType = VK_STRUCTURE_TYPE_MEMORY_BARRIER;
    mb.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
    mb.dstAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
    vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT, 0, 1,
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
      vkCmdBlitImage(cmd, renderer->colour_image(), VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, dst,
                     VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, 1, &region, VK_FILTER_NEAREST);
    }
    b.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
    b.dstAccessMask = 0;
    b.oldLayout = VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL;
    b.newLayout = VK_IMAGE_LAYOUT_PRESENT_SRC_KHR;
    vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_BOTTOM_OF_PIPE_BIT,
                         0, 0, nullptr, 0, nullptr, 1, &b);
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
    renderer->wait_idle();  // one frame in flight: the acquire semaphore is free again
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
    renderer->submit(scene, views, options.output != OutputMode::kMono,
                     [this, dst](VkCommandBuffer cmd) { blit(cmd, dst); }, acquired,
                     render_done[index]);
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

}  // namespace sb::render
