#include "render/vk_context.h"

#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <cstring>
#include <sstream>

namespace sb::render {

const char* vk_result_name(VkResult r) {
  switch (r) {
    case VK_SUCCESS: return "VK_SUCCESS";
    case VK_NOT_READY: return "VK_NOT_READY";
    case VK_TIMEOUT: return "VK_TIMEOUT";
    case VK_INCOMPLETE: return "VK_INCOMPLETE";
    case VK_SUBOPTIMAL_KHR: return "VK_SUBOPTIMAL_KHR";
    case VK_ERROR_OUT_OF_HOST_MEMORY: return "VK_ERROR_OUT_OF_HOST_MEMORY";
    case VK_ERROR_OUT_OF_DEVICE_MEMORY: return "VK_ERROR_OUT_OF_DEVICE_MEMORY";
    case VK_ERROR_INITIALIZATION_FAILED: return "VK_ERROR_INITIALIZATION_FAILED";
    case VK_ERROR_DEVICE_LOST: return "VK_ERROR_DEVICE_LOST";
    case VK_ERROR_LAYER_NOT_PRESENT: return "VK_ERROR_LAYER_NOT_PRESENT";
    case VK_ERROR_EXTENSION_NOT_PRESENT: return "VK_ERROR_EXTENSION_NOT_PRESENT";
    case VK_ERROR_FEATURE_NOT_PRESENT: return "VK_ERROR_FEATURE_NOT_PRESENT";
    case VK_ERROR_INCOMPATIBLE_DRIVER: return "VK_ERROR_INCOMPATIBLE_DRIVER";
    case VK_ERROR_SURFACE_LOST_KHR: return "VK_ERROR_SURFACE_LOST_KHR";
    case VK_ERROR_OUT_OF_DATE_KHR: return "VK_ERROR_OUT_OF_DATE_KHR";
    case VK_ERROR_NATIVE_WINDOW_IN_USE_KHR: return "VK_ERROR_NATIVE_WINDOW_IN_USE_KHR";
    default: return "VkResult(other)";
  }
}

void vk_check(VkResult result, const char* what) {
  if (result != VK_SUCCESS) {
    throw VulkanError(std::string(what) + ": " + vk_result_name(result));
  }
}

void ValidationCounter::record(VkDebugUtilsMessageSeverityFlagBitsEXT severity,
                               const char* message) {
  std::lock_guard<std::mutex> lock(mutex_);
  if ((severity & VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT) != 0) {
    ++counts_.errors;
  } else if ((severity & VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT) != 0) {
    ++counts_.warnings;
  } else {
    ++counts_.infos;
    return;
  }
  if (counts_.messages.size() < 16) {
    counts_.messages.emplace_back(message != nullptr ? message : "");
  }
}

ValidationCounts ValidationCounter::counts() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return counts_;
}

void ValidationCounter::reset() {
  std::lock_guard<std::mutex> lock(mutex_);
  counts_ = {};
}

const char* device_type_name(VkPhysicalDeviceType type) {
  switch (type) {
    case VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU: return "discrete GPU";
    case VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU: return "integrated GPU";
    case VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU: return "virtual GPU";
    case VK_PHYSICAL_DEVICE_TYPE_CPU: return "CPU (software)";
    default: return "other";
  }
}

std::string DeviceSelection::explain() const {
  std::ostringstream s;
  if (candidates.empty()) {
    s << "no Vulkan physical devices were found (is a Vulkan driver such as mesa-vulkan-drivers "
         "installed?)";
  }
  for (std::size_t i = 0; i < candidates.size(); ++i) {
    const auto& c = candidates[i];
    s << (i > 0 ? "; " : "") << c.name << " (" << device_type_name(c.type) << ", Vulkan "
      << VK_API_VERSION_MAJOR(c.api_version) << "." << VK_API_VERSION_MINOR(c.api_version)
      << "): ";
    if (static_cast<int>(i) == chosen) {
      s << "chosen";
    } else if (c.accepted) {
      s << "usable, less preferred";
    } else {
      s << "rejected: " << c.rejected_because;
    }
  }
  return s.str();
}

namespace {

int preference_of(VkPhysicalDeviceType type) {
  switch (type) {
    case VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU: return 4;
    case VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU: return 3;
    case VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU: return 2;
    case VK_PHYSICAL_DEVICE_TYPE_CPU: return 1;
    default: return 0;
  }
}

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

bool has_device_extension(VkPhysicalDevice pd, const char* name) {
  std::uint32_t n = 0;
  vkEnumerateDeviceExtensionProperties(pd, nullptr, &n, nullptr);
  std::vector<VkExtensionProperties> ext(n);
  vkEnumerateDeviceExtensionProperties(pd, nullptr, &n, ext.data());
  return std::any_of(ext.begin(), ext.end(),
                     [&](const VkExtensionProperties& e) { return std::strcmp(e.extensionName, name) == 0; });
}

}  // namespace

DeviceSelection select_physical_device(VkInstance instance, const DeviceCriteria& criteria) {
  DeviceSelection sel;
  std::uint32_t n = 0;
  vkEnumeratePhysicalDevices(instance, &n, nullptr);
  std::vector<VkPhysicalDevice> devices(n);
  vkEnumeratePhysicalDevices(instance, &n, devices.data());
  std::vector<std::uint32_t> families(n, 0);
  for (std::uint32_t i = 0; i < n; ++i) {
    VkPhysicalDeviceProperties props{};
    vkGetPhysicalDeviceProperties(devices[i], &props);
    DeviceCandidate c;
    c.name = props.deviceName;
    c.type = props.deviceType;
    c.api_version = props.apiVersion;
    c.preference = preference_of(props.deviceType);

    std::uint32_t qn = 0;
    vkGetPhysicalDeviceQueueFamilyProperties(devices[i], &qn, nullptr);
    std::vector<VkQueueFamilyProperties> qf(qn);
    vkGetPhysicalDeviceQueueFamilyProperties(devices[i], &qn, qf.data());
    int family = -1;
    for (std::uint32_t q = 0; q < qn && family < 0; ++q) {
      if ((qf[q].queueFlags & VK_QUEUE_GRAPHICS_BIT) == 0) {
        continue;
      }
      if (criteria.present_surface != VK_NULL_HANDLE) {
        VkBool32 ok = VK_FALSE;
        vkGetPhysicalDeviceSurfaceSupportKHR(devices[i], q, criteria.present_surface, &ok);
        if (ok == VK_FALSE) {
          continue;
        }
      }
      family = static_cast<int>(q);
    }

    if (!criteria.name_contains.empty() &&
        lower(c.name).find(lower(criteria.name_contains)) == std::string::npos) {
      c.rejected_because = "name does not contain '" + criteria.name_contains + "' (--gpu)";
    } else if (props.apiVersion < criteria.min_api_version) {
      c.rejected_because = "supports Vulkan " + std::to_string(VK_API_VERSION_MAJOR(props.apiVersion)) +
                           "." + std::to_string(VK_API_VERSION_MINOR(props.apiVersion)) +
                           ", needs 1.2";
    } else if (family < 0) {
      c.rejected_because = criteria.present_surface != VK_NULL_HANDLE
                               ? "no graphics queue that can present to the window"
                               : "no graphics queue";
    } else if (criteria.present_surface != VK_NULL_HANDLE &&
               !has_device_extension(devices[i], VK_KHR_SWAPCHAIN_EXTENSION_NAME)) {
      c.rejected_because = "no VK_KHR_swapchain";
    } else {
      c.accepted = true;
      families[i] = static_cast<std::uint32_t>(family);
    }
    sel.candidates.push_back(c);
  }
  for (std::uint32_t i = 0; i < n; ++i) {
    const auto& c = sel.candidates[i];
    if (c.accepted && (sel.chosen < 0 || c.preference > sel.candidates[static_cast<std::size_t>(sel.chosen)].preference)) {
      sel.chosen = static_cast<int>(i);
    }
  }
  if (sel.chosen >= 0) {
    sel.device = devices[static_cast<std::size_t>(sel.chosen)];
    sel.queue_family = families[static_cast<std::size_t>(sel.chosen)];
  }
  return sel;
}

namespace {

VKAPI_ATTR VkBool32 VKAPI_CALL debug_callback(VkDebugUtilsMessageSeverityFlagBitsEXT severity,
                                              VkDebugUtilsMessageTypeFlagsEXT /*types*/,
                                              const VkDebugUtilsMessengerCallbackDataEXT* data,
                                              void* user) {
  static_cast<ValidationCounter*>(user)->record(severity, data != nullptr ? data->pMessage : "");
  return VK_FALSE;
}

VkDebugUtilsMessengerCreateInfoEXT messenger_info(ValidationCounter* counter) {
  VkDebugUtilsMessengerCreateInfoEXT info{};
  info.sType = VK_STRUCTURE_TYPE_DEBUG_UTILS_MESSENGER_CREATE_INFO_EXT;
  info.messageSeverity = VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT |
                         VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT;
  info.messageType = VK_DEBUG_UTILS_MESSAGE_TYPE_GENERAL_BIT_EXT |
                     VK_DEBUG_UTILS_MESSAGE_TYPE_VALIDATION_BIT_EXT |
                     VK_DEBUG_UTILS_MESSAGE_TYPE_PERFORMANCE_BIT_EXT;
  info.pfnUserCallback = debug_callback;
  info.pUserData = counter;
  return info;
}

bool layer_available(const char* name) {
  std::uint32_t n = 0;
  vkEnumerateInstanceLayerProperties(&n, nullptr);
  std::vector<VkLayerProperties> layers(n);
  vkEnumerateInstanceLayerProperties(&n, layers.data());
  return std::any_of(layers.begin(), layers.end(),
                     [&](const VkLayerProperties& l) { return std::strcmp(l.layerName, name) == 0; });
}

}  // namespace

VulkanContext::VulkanContext(const ContextOptions& options) {
  try {
    const char* kLayer = "VK_LAYER_KHRONOS_validation";
    std::vector<const char*> layers;
    std::vector<const char*> extensions;
    for (const auto& e : options.instance_extensions) {
      extensions.push_back(e.c_str());
    }
    if (options.validation) {
      if (!layer_available(kLayer)) {
        throw VulkanError(
            "--vk-validation: the Khronos validation layer is not installed (apt-get install "
            "vulkan-validationlayers)");
      }
      layers.push_back(kLayer);
      extensions.push_back(VK_EXT_DEBUG_UTILS_EXTENSION_NAME);
    }
    VkApplicationInfo app{};
    app.sType = VK_STRUCTURE_TYPE_APPLICATION_INFO;
    app.pApplicationName = "sculptbench";
    app.pEngineName = "sculptbench";
    app.apiVersion = VK_API_VERSION_1_2;
    const VkDebugUtilsMessengerCreateInfoEXT dbg = messenger_info(&counter_);
    VkInstanceCreateInfo ici{};
    ici.sType = VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO;
    ici.pNext = options.validation ? &dbg : nullptr;
    ici.pApplicationInfo = &app;
    ici.enabledLayerCount = static_cast<std::uint32_t>(layers.size());
    ici.ppEnabledLayerNames = layers.data();
    ici.enabledExtensionCount = static_cast<std::uint32_t>(extensions.size());
    ici.ppEnabledExtensionNames = extensions.data();
    vk_check(vkCreateInstance(&ici, nullptr, &instance_), "vkCreateInstance");
    if (options.validation) {
      auto create = reinterpret_cast<PFN_vkCreateDebugUtilsMessengerEXT>(
          vkGetInstanceProcAddr(instance_, "vkCreateDebugUtilsMessengerEXT"));
      if (create == nullptr) {
        throw VulkanError("vkCreateDebugUtilsMessengerEXT is not available");
      }
      vk_check(create(instance_, &dbg, nullptr, &messenger_), "vkCreateDebugUtilsMessengerEXT");
    }
    if (options.make_surface) {
      surface_ = options.make_surface(instance_);
    }

    DeviceCriteria criteria;
    criteria.name_contains = options.gpu_name;
    criteria.present_surface = surface_;
    selection_ = select_physical_device(instance_, criteria);
    if (!selection_) {
      throw VulkanError("no Vulkan device fits: " + selection_.explain());
    }
    physical_ = selection_.device;
    queue_family_ = selection_.queue_family;
    vkGetPhysicalDeviceMemoryProperties(physical_, &memory_);

    VkPhysicalDeviceVulkan11Features f11{};
    f11.sType = VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_VULKAN_1_1_FEATURES;
    VkPhysicalDeviceFeatures2 f2{};
    f2.sType = VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_FEATURES_2;
    f2.pNext = &f11;
    vkGetPhysicalDeviceFeatures2(physical_, &f2);
    VkPhysicalDeviceDriverProperties driver{};
    driver.sType = VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_DRIVER_PROPERTIES;
    VkPhysicalDeviceProperties2 props2{};
    props2.sType = VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_PROPERTIES_2;
    props2.pNext = &driver;
    vkGetPhysicalDeviceProperties2(physical_, &props2);
    const VkPhysicalDeviceProperties& props = props2.properties;
    features_.multiview = f11.multiview == VK_TRUE;
    features_.multiview_drops_clipped_draws = driver.driverID == VK_DRIVER_ID_MESA_LLVMPIPE;
    features_.fill_mode_non_solid = f2.features.fillModeNonSolid == VK_TRUE;
    features_.large_points = f2.features.largePoints == VK_TRUE;
    features_.max_point_size = features_.large_points ? props.limits.pointSizeRange[1] : 1.0F;

    VkPhysicalDeviceVulkan11Features enable11{};
    enable11.sType = VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_VULKAN_1_1_FEATURES;
    enable11.multiview = f11.multiview;
    VkPhysicalDeviceFeatures2 enable{};
    enable.sType = VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_FEATURES_2;
    enable.pNext = &enable11;
    enable.features.fillModeNonSolid = f2.features.fillModeNonSolid;
    enable.features.largePoints = f2.features.largePoints;

    const float priority = 1.0F;
    VkDeviceQueueCreateInfo qci{};
    qci.sType = VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO;
    qci.queueFamilyIndex = queue_family_;
    qci.queueCount = 1;
    qci.pQueuePriorities = &priority;
    std::vector<const char*> dev_ext;
    if (surface_ != VK_NULL_HANDLE) {
      dev_ext.push_back(VK_KHR_SWAPCHAIN_EXTENSION_NAME);
    }
    VkDeviceCreateInfo dci{};
    dci.sType = VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO;
    dci.pNext = &enable;
    dci.queueCreateInfoCount = 1;
    dci.pQueueCreateInfos = &qci;
    dci.enabledExtensionCount = static_cast<std::uint32_t>(dev_ext.size());
    dci.ppEnabledExtensionNames = dev_ext.data();
    vk_check(vkCreateDevice(physical_, &dci, nullptr, &device_), "vkCreateDevice");
    vkGetDeviceQueue(device_, queue_family_, 0, &queue_);
  } catch (...) {
    destroy();
    throw;
  }
}

VulkanContext::~VulkanContext() { destroy(); }

void VulkanContext::destroy() {
  if (device_ != VK_NULL_HANDLE) {
    vkDeviceWaitIdle(device_);
    vkDestroyDevice(device_, nullptr);
    device_ = VK_NULL_HANDLE;
  }
  if (surface_ != VK_NULL_HANDLE) {
    vkDestroySurfaceKHR(instance_, surface_, nullptr);
    surface_ = VK_NULL_HANDLE;
  }
  if (messenger_ != VK_NULL_HANDLE) {
    auto destroy_fn = reinterpret_cast<PFN_vkDestroyDebugUtilsMessengerEXT>(
        vkGetInstanceProcAddr(instance_, "vkDestroyDebugUtilsMessengerEXT"));
    if (destroy_fn != nullptr) {
      destroy_fn(instance_, messenger_, nullptr);
    }
    messenger_ = VK_NULL_HANDLE;
  }
  if (instance_ != VK_NULL_HANDLE) {
    vkDestroyInstance(instance_, nullptr);
    instance_ = VK_NULL_HANDLE;
  }
}

const std::string& VulkanContext::device_name() const {
  return selection_.candidates.at(static_cast<std::size_t>(selection_.chosen)).name;
}

std::uint32_t VulkanContext::memory_type(std::uint32_t type_bits,
                                         VkMemoryPropertyFlags flags) const {
  for (std::uint32_t i = 0; i < memory_.memoryTypeCount; ++i) {
    if ((type_bits & (1U << i)) != 0 && (memory_.memoryTypes[i].propertyFlags & flags) == flags) {
      return i;
    }
  }
  throw VulkanError("no Vulkan memory type with the required properties");
}

bool display_available() {
  const char* x = std::getenv("DISPLAY");
  const char* w = std::getenv("WAYLAND_DISPLAY");
  return (x != nullptr && *x != '\0') || (w != nullptr && *w != '\0');
}

}  // namespace sb::render
