// Vulkan start-up in one place (in the manner of vk-bootstrap): the instance with an optional
// Khronos validation layer and a debug messenger that counts what it reports, physical-device
// selection that says why each device was rejected, and the logical device with one graphics
// queue. Every other file of render/ gets its Vulkan objects from a VulkanContext.
//
// Threading: create and destroy on one thread; the ValidationCounter may be read from any thread.
#pragma once

#include <vulkan/vulkan.h>

#include <functional>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace sb::render {

// A Vulkan call failed, or no device fits. The message says which step and why.
class VulkanError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Throws VulkanError("<what>: <VkResult name>") unless result is VK_SUCCESS.
void vk_check(VkResult result, const char* what);
const char* vk_result_name(VkResult result);

struct ValidationCounts {
  int errors = 0;
  int warnings = 0;
  int infos = 0;  // info and verbose messages (not problems)
  std::vector<std::string> messages;  // the first few errors and warnings, for test output

  int problems() const { return errors + warnings; }
};

// Counts what the debug messenger reports.
class ValidationCounter {
 public:
  void record(VkDebugUtilsMessageSeverityFlagBitsEXT severity, const char* message);
  ValidationCounts counts() const;
  void reset();

 private:
  mutable std::mutex mutex_;
  ValidationCounts counts_;
};

struct DeviceCandidate {
  std::string name;
  VkPhysicalDeviceType type = VK_PHYSICAL_DEVICE_TYPE_OTHER;
  std::uint32_t api_version = 0;
  bool accepted = false;
  std::string rejected_because;  // empty when accepted
  int preference = 0;            // larger is preferred: discrete > integrated > virtual > cpu
};

// The outcome of device selection: every device seen, and which one was chosen.
struct DeviceSelection {
  VkPhysicalDevice device = VK_NULL_HANDLE;
  int chosen = -1;  // index into candidates
  std::uint32_t queue_family = 0;
  std::vector<DeviceCandidate> candidates;

  explicit operator bool() const { return device != VK_NULL_HANDLE; }
  // One line per device: "name (type, Vulkan x.y): chosen | rejected: why".
  std::string explain() const;
};

struct DeviceCriteria {
  std::string name_contains;  // --gpu NAME: case-insensitive substring of the device name
  VkSurfaceKHR present_surface = VK_NULL_HANDLE;  // require presentation to this surface
  std::uint32_t min_api_version = VK_API_VERSION_1_2;
};

// Ranks every physical device of instance against criteria. Never throws for "nothing fits":
// the result is then false and explain() says why.
DeviceSelection select_physical_device(VkInstance instance, const DeviceCriteria& criteria);

const char* device_type_name(VkPhysicalDeviceType type);

struct ContextOptions {
  bool validation = false;  // Khronos validation layer + counting debug messenger
  std::string gpu_name;     // see DeviceCriteria::name_contains
  std::vector<std::string> instance_extensions;  // e.g. what GLFW needs for a window surface
  // Creates the window surface once the instance exists (window path only); the context then
  // requires presentation support and the swapchain extension, and owns the surface.
  std::function<VkSurfaceKHR(VkInstance)> make_surface;
};

struct DeviceFeatures {
  bool multiview = false;
  // Mesa's lavapipe (llvmpipe driver; seen with Mesa 22.3.6): in a multiview pass, a draw that
  // has to clip a primitive against the view loses its first primitives in the second view (the
  // second eye showed the back of a sphere through its missing top, and the first glyph of a text
  // line). StereoPath::kAuto draws two passes there; on that driver they cost the same.
  bool multiview_drops_clipped_draws = false;
  bool fill_mode_non_solid = false;
  bool large_points = false;
  float max_point_size = 1.0F;
};

class VulkanContext {
 public:
  // Throws VulkanError: the validation layer requested but missing, no device fits (with
  // DeviceSelection::explain()), or a Vulkan call failed.
  explicit VulkanContext(const ContextOptions& options);
  ~VulkanContext();
  VulkanContext(const VulkanContext&) = delete;
  VulkanContext& operator=(const VulkanContext&) = delete;

  VkInstance instance() const { return instance_; }
  VkPhysicalDevice physical_device() const { return physical_; }
  VkDevice device() const { return device_; }
  VkQueue queue() const { return queue_; }
  std::uint32_t queue_family() const { return queue_family_; }
  VkSurfaceKHR surface() const { return surface_; }
  const DeviceSelection& selection() const { return selection_; }
  const std::string& device_name() const;
  const DeviceFeatures& features() const { return features_; }
  bool validation_enabled() const { return messenger_ != VK_NULL_HANDLE; }
  const ValidationCounter& validation() const { return counter_; }
  ValidationCounter& validation() { return counter_; }

  // A memory type index with all of flags among type_bits; throws VulkanError when none.
  std::uint32_t memory_type(std::uint32_t type_bits, VkMemoryPropertyFlags flags) const;

 private:
  ValidationCounter counter_;  // first: the messenger points at it until the instance is gone
  VkInstance instance_ = VK_NULL_HANDLE;
  VkDebugUtilsMessengerEXT messenger_ = VK_NULL_HANDLE;
  VkSurfaceKHR surface_ = VK_NULL_HANDLE;
  VkPhysicalDevice physical_ = VK_NULL_HANDLE;
  VkDevice device_ = VK_NULL_HANDLE;
  VkQueue queue_ = VK_NULL_HANDLE;
  std::uint32_t queue_family_ = 0;
  DeviceSelection selection_;
  DeviceFeatures features_;
  VkPhysicalDeviceMemoryProperties memory_{};

  void destroy();
};

// True when a window system is reachable (DISPLAY or WAYLAND_DISPLAY set): offscreen otherwise.
bool display_available();

}  // namespace sb::render
