#include "render/stereo_renderer.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdint>
#include <cstring>
#include <stdexcept>

#include "render/text_overlay.h"
#include "shaders/sb_spv_scene_frag.h"
#include "shaders/sb_spv_scene_vert_multiview.h"
#include "shaders/sb_spv_scene_vert_twopass.h"

namespace sb::render {
namespace {

constexpr int kSlots = 2;  // frames in flight, each with its own ring buffers
constexpr VkFormat kColourFormat = VK_FORMAT_R8G8B8A8_UNORM;

struct GpuVertex {
  float position[3];
  float normal[3];
  float color[3];
  float scalar;
  float crease;  // MeshData::creases: how far the shading follows the facet's own normal
};
static_assert(sizeof(GpuVertex) == 44);

struct PushConstants {
  glm::mat4 model{1.0F};
  glm::ivec4 mode{0};    // shading, eye, overlay, unused
  glm::vec4 params{0.0F};  // scalar min, max (overlay: disparity NDC), zebra stripes, point size
  glm::vec4 color{0.0F};
};
static_assert(sizeof(PushConstants) == 112);

struct FrameUniforms {
  glm::mat4 view_proj[2];
  glm::vec4 eye_position[2];
  glm::vec4 light_direction;
};

enum Pipe { kFill = 0, kWire, kLines, kPoints, kOverlay, kPipeCount };

struct Draw {
  Pipe pipe = kFill;
  std::uint32_t first_index = 0;
  std::uint32_t index_count = 0;  // 0: non-indexed
  std::int32_t vertex_offset = 0;
  std::uint32_t vertex_count = 0;
  PushConstants push;
};

struct Buffer {
  VkBuffer buffer = VK_NULL_HANDLE;
  VkDeviceMemory memory = VK_NULL_HANDLE;
  void* mapped = nullptr;
  VkDeviceSize size = 0;
};

struct Slot {
  VkCommandBuffer cmd = VK_NULL_HANDLE;
  VkFence fence = VK_NULL_HANDLE;
  Buffer vertices;
  Buffer indices;
  Buffer uniforms;
  VkDescriptorSet set = VK_NULL_HANDLE;
  // What each mesh instance's part of the ring buffers holds (by instance position in the
  // scene), so that an unchanged mesh is not copied again and an edited one only in part.
  struct Cached {
    std::uint64_t revision = 0;  // 0: nothing reusable
    std::size_t vertex_offset = 0;
    std::size_t index_offset = 0;
    std::size_t vertex_count = 0;
    std::size_t index_count = 0;
  };
  std::vector<Cached> cache;
};

struct Target {
  VkImage colour = VK_NULL_HANDLE;
  VkDeviceMemory colour_memory = VK_NULL_HANDLE;
  VkImage depth = VK_NULL_HANDLE;
  VkDeviceMemory depth_memory = VK_NULL_HANDLE;
  VkImageView colour_all = VK_NULL_HANDLE;
  VkImageView depth_all = VK_NULL_HANDLE;
  std::array<VkImageView, 2> colour_layer{};
  std::array<VkImageView, 2> depth_layer{};
  VkFramebuffer multiview_fb = VK_NULL_HANDLE;
  std::array<VkFramebuffer, 2> layer_fb{};
  Buffer readback;
};

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

std::shared_ptr<VulkanContext> make_offscreen_context(bool validation, const std::string& gpu) {
  ContextOptions o;
  o.validation = validation;
  o.gpu_name = gpu;
  return std::make_shared<VulkanContext>(o);
}

struct StereoRenderer::Impl {
  std::shared_ptr<VulkanContext> ctx;
  VkDevice dev = VK_NULL_HANDLE;
  int width = 0;
  int height = 0;
  bool multiview = false;
  VkFormat depth_format = VK_FORMAT_D32_SFLOAT;
  VkRenderPass pass = VK_NULL_HANDLE;
  VkDescriptorSetLayout set_layout = VK_NULL_HANDLE;
  VkDescriptorPool pool = VK_NULL_HANDLE;
  VkPipelineLayout layout = VK_NULL_HANDLE;
  std::array<VkPipeline, kPipeCount> pipes{};
  VkCommandPool cmd_pool = VK_NULL_HANDLE;
  std::array<Slot, kSlots> slots;
  int slot_index = 0;
  Target target;
  FrameStats stats;
  int reallocations = 0;
  std::vector<Draw> draws;

  Impl(std::shared_ptr<VulkanContext> c, const RendererOptions& o) : ctx(std::move(c)) {
    dev = ctx->device();
    check_size(o.width, o.height);
    width = o.width;
    height = o.height;
    if (o.path == StereoPath::kMultiview && !ctx->features().multiview) {
      throw VulkanError(ctx->device_name() + " does not support VK_KHR_multiview");
    }
    const DeviceFeatures& f = ctx->features();
    multiview = o.path == StereoPath::kMultiview ||
                (o.path == StereoPath::kAuto && f.multiview && !f.multiview_drops_clipped_draws);
    choose_depth_format();
    create_render_pass();
    create_layouts();
    create_pipelines();
    create_slots();
    create_target();
  }

  ~Impl() {
    if (dev == VK_NULL_HANDLE) {
      return;
    }
    vkDeviceWaitIdle(dev);
    destroy_target();
    for (auto& s : slots) {
      destroy_buffer(s.vertices);
      destroy_buffer(s.indices);
      destroy_buffer(s.uniforms);
      vkDestroyFence(dev, s.fence, nullptr);
    }
    vkDestroyCommandPool(dev, cmd_pool, nullptr);
    for (VkPipeline p : pipes) {
      vkDestroyPipeline(dev, p, nullptr);
    }
    vkDestroyPipelineLayout(dev, layout, nullptr);
    vkDestroyDescriptorPool(dev, pool, nullptr);
    vkDestroyDescriptorSetLayout(dev, set_layout, nullptr);
    vkDestroyRenderPass(dev, pass, nullptr);
  }

  void wait_all() {
    for (auto& s : slots) {
      vk_check(vkWaitForFences(dev, 1, &s.fence, VK_TRUE, UINT64_MAX), "vkWaitForFences");
    }
  }

  static void check_size(int w, int h) {
    if (w < 1 || h < 1 || w > 8192 || h > 8192) {
      throw std::invalid_argument("size: expected 1..8192 x 1..8192 pixels per eye, got " +
                                  std::to_string(w) + "x" + std::to_string(h));
    }
  }

  void choose_depth_format() {
    for (VkFormat f : {VK_FORMAT_D32_SFLOAT, VK_FORMAT_D24_UNORM_S8_UINT, VK_FORMAT_D16_UNORM}) {
      VkFormatProperties p{};
      vkGetPhysicalDeviceFormatProperties(ctx->physical_device(), f, &p);
      if ((p.optimalTilingFeatures & VK_FORMAT_FEATURE_DEPTH_STENCIL_ATTACHMENT_BIT) != 0) {
        depth_format = f;
        return;
      }
    }
    throw VulkanError("no depth format usable as an attachment");
  }

  void create_render_pass() {
    std::array<VkAttachmentDescription, 2> att{};
    att[0].format = kColourFormat;
    att[0].samples = VK_SAMPLE_COUNT_1_BIT;
    att[0].loadOp = VK_ATTACHMENT_LOAD_OP_CLEAR;
    att[0].storeOp = VK_ATTACHMENT_STORE_OP_STORE;
    att[0].stencilLoadOp = VK_ATTACHMENT_LOAD_OP_DONT_CARE;
    att[0].stencilStoreOp = VK_ATTACHMENT_STORE_OP_DONT_CARE;
    att[0].initialLayout = VK_IMAGE_LAYOUT_UNDEFINED;
    att[0].finalLayout = VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL;
    att[1] = att[0];
    att[1].format = depth_format;
    att[1].storeOp = VK_ATTACHMENT_STORE_OP_DONT_CARE;
    att[1].finalLayout = VK_IMAGE_LAYOUT_DEPTH_STENCIL_ATTACHMENT_OPTIMAL;
    VkAttachmentReference colour_ref{0, VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL};
    VkAttachmentReference depth_ref{1, VK_IMAGE_LAYOUT_DEPTH_STENCIL_ATTACHMENT_OPTIMAL};
    VkSubpassDescription sub{};
    sub.pipelineBindPoint = VK_PIPELINE_BIND_POINT_GRAPHICS;
    sub.colorAttachmentCount = 1;
    sub.pColorAttachments = &colour_ref;
    sub.pDepthStencilAttachment = &depth_ref;
    std::array<VkSubpassDependency, 2> deps{};
    deps[0].srcSubpass = VK_SUBPASS_EXTERNAL;
    deps[0].dstSubpass = 0;
    deps[0].srcStageMask = VK_PIPELINE_STAGE_TRANSFER_BIT | VK_PIPELINE_STAGE_LATE_FRAGMENT_TESTS_BIT;
    deps[0].srcAccessMask = VK_ACCESS_DEPTH_STENCIL_ATTACHMENT_WRITE_BIT;
    deps[0].dstStageMask = VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT |
                           VK_PIPELINE_STAGE_EARLY_FRAGMENT_TESTS_BIT;
    deps[0].dstAccessMask = VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT |
                            VK_ACCESS_DEPTH_STENCIL_ATTACHMENT_WRITE_BIT |
                            VK_ACCESS_DEPTH_STENCIL_ATTACHMENT_READ_BIT;
    deps[1].srcSubpass = 0;
    deps[1].dstSubpass = VK_SUBPASS_EXTERNAL;
    deps[1].srcStageMask = VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT;
    deps[1].srcAccessMask = VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT;
    deps[1].dstStageMask = VK_PIPELINE_STAGE_TRANSFER_BIT;
    deps[1].dstAccessMask = VK_ACCESS_TRANSFER_READ_BIT;
    VkRenderPassCreateInfo rp{};
    rp.sType = VK_STRUCTURE_TYPE_RENDER_PASS_CREATE_INFO;
    rp.attachmentCount = static_cast<std::uint32_t>(att.size());
    rp.pAttachments = att.data();
    rp.subpassCount = 1;
    rp.pSubpasses = &sub;
    rp.dependencyCount = static_cast<std::uint32_t>(deps.size());
    rp.pDependencies = deps.data();
    const std::uint32_t view_mask = 0b11;
    const std::uint32_t correlation = 0b11;  // both eyes see nearly the same scene
    VkRenderPassMultiviewCreateInfo mv{};
    mv.sType = VK_STRUCTURE_TYPE_RENDER_PASS_MULTIVIEW_CREATE_INFO;
    mv.subpassCount = 1;
    mv.pViewMasks = &view_mask;
    mv.correlationMaskCount = 1;
    mv.pCorrelationMasks = &correlation;
    if (multiview) {
      rp.pNext = &mv;
    }
    vk_check(vkCreateRenderPass(dev, &rp, nullptr, &pass), "vkCreateRenderPass");
  }

  void create_layouts() {
    VkDescriptorSetLayoutBinding b{};
    b.binding = 0;
    b.descriptorType = VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER;
    b.descriptorCount = 1;
    b.stageFlags = VK_SHADER_STAGE_VERTEX_BIT | VK_SHADER_STAGE_FRAGMENT_BIT;
    VkDescriptorSetLayoutCreateInfo sl{};
    sl.sType = VK_STRUCTURE_TYPE_DESCRIPTOR_SET_LAYOUT_CREATE_INFO;
    sl.bindingCount = 1;
    sl.pBindings = &b;
    vk_check(vkCreateDescriptorSetLayout(dev, &sl, nullptr, &set_layout),
             "vkCreateDescriptorSetLayout");
    VkPushConstantRange range{};
    range.stageFlags = VK_SHADER_STAGE_VERTEX_BIT | VK_SHADER_STAGE_FRAGMENT_BIT;
    range.size = sizeof(PushConstants);
    VkPipelineLayoutCreateInfo pl{};
    pl.sType = VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO;
    pl.setLayoutCount = 1;
    pl.pSetLayouts = &set_layout;
    pl.pushConstantRangeCount = 1;
    pl.pPushConstantRanges = &range;
    vk_check(vkCreatePipelineLayout(dev, &pl, nullptr, &layout), "vkCreatePipelineLayout");
    VkDescriptorPoolSize ps{VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER, kSlots};
    VkDescriptorPoolCreateInfo dp{};
    dp.sType = VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO;
    dp.maxSets = kSlots;
    dp.poolSizeCount = 1;
    dp.pPoolSizes = &ps;
    vk_check(vkCreateDescriptorPool(dev, &dp, nullptr, &pool), "vkCreateDescriptorPool");
  }

  VkShaderModule module(const std::uint32_t* code, std::size_t bytes) {
    VkShaderModuleCreateInfo ci{};
    ci.sType = VK_STRUCTURE_TYPE_SHADER_MODULE_CREATE_INFO;
    ci.codeSize = bytes;
    ci.pCode = code;
    VkShaderModule m = VK_NULL_HANDLE;
    vk_check(vkCreateShaderModule(dev, &ci, nullptr, &m), "vkCreateShaderModule");
    return m;
  }

  void create_pipelines() {
    VkShaderModule vert = multiview
                              ? module(sb_spv_scene_vert_multiview, sizeof(sb_spv_scene_vert_multiview))
                              : module(sb_spv_scene_vert_twopass, sizeof(sb_spv_scene_vert_twopass));
    VkShaderModule frag = module(sb_spv_scene_frag, sizeof(sb_spv_scene_frag));
    std::array<VkPipelineShaderStageCreateInfo, 2> stages{};
    for (auto& s : stages) {
      s.sType = VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO;
      s.pName = "main";
    }
    stages[0].stage = VK_SHADER_STAGE_VERTEX_BIT;
    stages[0].module = vert;
    stages[1].stage = VK_SHADER_STAGE_FRAGMENT_BIT;
    stages[1].module = frag;

    VkVertexInputBindingDescription binding{0, sizeof(GpuVertex), VK_VERTEX_INPUT_RATE_VERTEX};
    const std::array<VkVertexInputAttributeDescription, 5> attrs = {{
        {0, 0, VK_FORMAT_R32G32B32_SFLOAT, offsetof(GpuVertex, position)},
        {1, 0, VK_FORMAT_R32G32B32_SFLOAT, offsetof(GpuVertex, normal)},
        {2, 0, VK_FORMAT_R32G32B32_SFLOAT, offsetof(GpuVertex, color)},
        {3, 0, VK_FORMAT_R32_SFLOAT, offsetof(GpuVertex, scalar)},
        {4, 0, VK_FORMAT_R32_SFLOAT, offsetof(GpuVertex, crease)},
    }};
    VkPipelineVertexInputStateCreateInfo vi{};
    vi.sType = VK_STRUCTURE_TYPE_PIPELINE_VERTEX_INPUT_STATE_CREATE_INFO;
    vi.vertexBindingDescriptionCount = 1;
    vi.pVertexBindingDescriptions = &binding;
    vi.vertexAttributeDescriptionCount = static_cast<std::uint32_t>(attrs.size());
    vi.pVertexAttributeDescriptions = attrs.data();
    VkPipelineViewportStateCreateInfo vp{};
    vp.sType = VK_STRUCTURE_TYPE_PIPELINE_VIEWPORT_STATE_CREATE_INFO;
    vp.viewportCount = 1;
    vp.scissorCount = 1;
    VkPipelineMultisampleStateCreateInfo ms{};
    ms.sType = VK_STRUCTURE_TYPE_PIPELINE_MULTISAMPLE_STATE_CREATE_INFO;
    ms.rasterizationSamples = VK_SAMPLE_COUNT_1_BIT;
    VkPipelineColorBlendAttachmentState blend_att{};
    blend_att.colorWriteMask = VK_COLOR_COMPONENT_R_BIT | VK_COLOR_COMPONENT_G_BIT |
                               VK_COLOR_COMPONENT_B_BIT | VK_COLOR_COMPONENT_A_BIT;
    VkPipelineColorBlendStateCreateInfo blend{};
    blend.sType = VK_STRUCTURE_TYPE_PIPELINE_COLOR_BLEND_STATE_CREATE_INFO;
    blend.attachmentCount = 1;
    blend.pAttachments = &blend_att;
    const std::array<VkDynamicState, 2> dyn_states = {VK_DYNAMIC_STATE_VIEWPORT,
                                                      VK_DYNAMIC_STATE_SCISSOR};
    VkPipelineDynamicStateCreateInfo dyn{};
    dyn.sType = VK_STRUCTURE_TYPE_PIPELINE_DYNAMIC_STATE_CREATE_INFO;
    dyn.dynamicStateCount = static_cast<std::uint32_t>(dyn_states.size());
    dyn.pDynamicStates = dyn_states.data();

    for (int p = 0; p < kPipeCount; ++p) {
      if (p == kWire && !ctx->features().fill_mode_non_solid) {
        continue;  // no wireframe overlay on this device (logged at draw time)
      }
      VkPipelineInputAssemblyStateCreateInfo ia{};
      ia.sType = VK_STRUCTURE_TYPE_PIPELINE_INPUT_ASSEMBLY_STATE_CREATE_INFO;
      ia.topology = p == kLines    ? VK_PRIMITIVE_TOPOLOGY_LINE_LIST
                    : p == kPoints ? VK_PRIMITIVE_TOPOLOGY_POINT_LIST
                                   : VK_PRIMITIVE_TOPOLOGY_TRIANGLE_LIST;
      VkPipelineRasterizationStateCreateInfo rs{};
      rs.sType = VK_STRUCTURE_TYPE_PIPELINE_RASTERIZATION_STATE_CREATE_INFO;
      rs.polygonMode = p == kWire ? VK_POLYGON_MODE_LINE : VK_POLYGON_MODE_FILL;
      rs.cullMode = VK_CULL_MODE_NONE;
      rs.frontFace = VK_FRONT_FACE_COUNTER_CLOCKWISE;
      rs.lineWidth = 1.0F;
      if (p == kFill) {
        // Push filled surfaces back by a constant only, so that lines on them win. A bias that
        // grows with the depth slope would push each of the two facets that meet along an outline
        // back by its own slope, and there the back facet often won: dark pixels along outlines.
        rs.depthBiasEnable = VK_TRUE;
        rs.depthBiasConstantFactor = 1.0F;
      } else if (p == kWire) {
        // The wireframe's edges are the facets' own: pull them forward by the slope instead, so
        // that an edge on a steep facet is not lost in the facet's rounding.
        rs.depthBiasEnable = VK_TRUE;
        rs.depthBiasSlopeFactor = -1.0F;
      }
      VkPipelineDepthStencilStateCreateInfo ds{};
      ds.sType = VK_STRUCTURE_TYPE_PIPELINE_DEPTH_STENCIL_STATE_CREATE_INFO;
      ds.depthTestEnable = p == kOverlay ? VK_FALSE : VK_TRUE;
      ds.depthWriteEnable = p == kOverlay ? VK_FALSE : VK_TRUE;
      ds.depthCompareOp = p == kFill ? VK_COMPARE_OP_LESS : VK_COMPARE_OP_LESS_OR_EQUAL;
      VkGraphicsPipelineCreateInfo gp{};
      gp.sType = VK_STRUCTURE_TYPE_GRAPHICS_PIPELINE_CREATE_INFO;
      gp.stageCount = static_cast<std::uint32_t>(stages.size());
      gp.pStages = stages.data();
      gp.pVertexInputState = &vi;
      gp.pInputAssemblyState = &ia;
      gp.pViewportState = &vp;
      gp.pRasterizationState = &rs;
      gp.pMultisampleState = &ms;
      gp.pDepthStencilState = &ds;
      gp.pColorBlendState = &blend;
      gp.pDynamicState = &dyn;
      gp.layout = layout;
      gp.renderPass = pass;
      gp.subpass = 0;
      const VkResult r = vkCreateGraphicsPipelines(dev, VK_NULL_HANDLE, 1, &gp, nullptr,
                                                   &pipes[static_cast<std::size_t>(p)]);
      if (r != VK_SUCCESS) {
        vkDestroyShaderModule(dev, vert, nullptr);
        vkDestroyShaderModule(dev, frag, nullptr);
        vk_check(r, "vkCreateGraphicsPipelines");
      }
    }
    vkDestroyShaderModule(dev, vert, nullptr);
    vkDestroyShaderModule(dev, frag, nullptr);
  }

  Buffer create_buffer(VkDeviceSize size, VkBufferUsageFlags usage) {
    Buffer b;
    b.size = size;
    VkBufferCreateInfo bi{};
    bi.sType = VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO;
    bi.size = size;
    bi.usage = usage;
    bi.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
    vk_check(vkCreateBuffer(dev, &bi, nullptr, &b.buffer), "vkCreateBuffer");
    VkMemoryRequirements req{};
    vkGetBufferMemoryRequirements(dev, b.buffer, &req);
    VkMemoryAllocateInfo ai{};
    ai.sType = VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO;
    ai.allocationSize = req.size;
    ai.memoryTypeIndex = ctx->memory_type(
        req.memoryTypeBits, VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT);
    const VkResult r = vkAllocateMemory(dev, &ai, nullptr, &b.memory);
    if (r != VK_SUCCESS) {
      vkDestroyBuffer(dev, b.buffer, nullptr);
      vk_check(r, "vkAllocateMemory (buffer)");
    }
    vk_check(vkBindBufferMemory(dev, b.buffer, b.memory, 0), "vkBindBufferMemory");
    vk_check(vkMapMemory(dev, b.memory, 0, VK_WHOLE_SIZE, 0, &b.mapped), "vkMapMemory");
    return b;
  }

  void destroy_buffer(Buffer& b) {
    if (b.buffer != VK_NULL_HANDLE) {
      vkDestroyBuffer(dev, b.buffer, nullptr);
      vkFreeMemory(dev, b.memory, nullptr);
    }
    b = {};
  }

  void create_slots() {
    VkCommandPoolCreateInfo cp{};
    cp.sType = VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO;
    cp.flags = VK_COMMAND_POOL_CREATE_RESET_COMMAND_BUFFER_BIT;
    cp.queueFamilyIndex = ctx->queue_family();
    vk_check(vkCreateCommandPool(dev, &cp, nullptr, &cmd_pool), "vkCreateCommandPool");
    for (auto& s : slots) {
      VkCommandBufferAllocateInfo ai{};
      ai.sType = VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO;
      ai.commandPool = cmd_pool;
      ai.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
      ai.commandBufferCount = 1;
      vk_check(vkAllocateCommandBuffers(dev, &ai, &s.cmd), "vkAllocateCommandBuffers");
      VkFenceCreateInfo fi{};
      fi.sType = VK_STRUCTURE_TYPE_FENCE_CREATE_INFO;
      fi.flags = VK_FENCE_CREATE_SIGNALED_BIT;
      vk_check(vkCreateFence(dev, &fi, nullptr, &s.fence), "vkCreateFence");
      s.vertices = create_buffer(1 << 16, VK_BUFFER_USAGE_VERTEX_BUFFER_BIT);
      s.indices = create_buffer(1 << 16, VK_BUFFER_USAGE_INDEX_BUFFER_BIT);
      s.uniforms = create_buffer(sizeof(FrameUniforms), VK_BUFFER_USAGE_UNIFORM_BUFFER_BIT);
      VkDescriptorSetAllocateInfo da{};
      da.sType = VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO;
      da.descriptorPool = pool;
      da.descriptorSetCount = 1;
      da.pSetLayouts = &set_layout;
      vk_check(vkAllocateDescriptorSets(dev, &da, &s.set), "vkAllocateDescriptorSets");
      VkDescriptorBufferInfo bi{s.uniforms.buffer, 0, sizeof(FrameUniforms)};
      VkWriteDescriptorSet w{};
      w.sType = VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET;
      w.dstSet = s.set;
      w.descriptorCount = 1;
      w.descriptorType = VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER;
      w.pBufferInfo = &bi;
      vkUpdateDescriptorSets(dev, 1, &w, 0, nullptr);
    }
  }

  void create_image(VkFormat format, VkImageUsageFlags usage, VkImage& image,
                    VkDeviceMemory& memory) {
    VkImageCreateInfo ii{};
    ii.sType = VK_STRUCTURE_TYPE_IMAGE_CREATE_INFO;
    ii.imageType = VK_IMAGE_TYPE_2D;
    ii.format = format;
    ii.extent = {static_cast<std::uint32_t>(width), static_cast<std::uint32_t>(height), 1};
    ii.mipLevels = 1;
    ii.arrayLayers = 2;
    ii.samples = VK_SAMPLE_COUNT_1_BIT;
    ii.tiling = VK_IMAGE_TILING_OPTIMAL;
    ii.usage = usage;
    ii.initialLayout = VK_IMAGE_LAYOUT_UNDEFINED;
    vk_check(vkCreateImage(dev, &ii, nullptr, &image), "vkCreateImage");
    VkMemoryRequirements req{};
    vkGetImageMemoryRequirements(dev, image, &req);
    VkMemoryAllocateInfo ai{};
    ai.sType = VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO;
    ai.allocationSize = req.size;
    ai.memoryTypeIndex = ctx->memory_type(req.memoryTypeBits, VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT);
    vk_check(vkAllocateMemory(dev, &ai, nullptr, &memory), "vkAllocateMemory (image)");
    vk_check(vkBindImageMemory(dev, image, memory, 0), "vkBindImageMemory");
  }

  VkImageView view(VkImage image, VkFormat format, VkImageAspectFlags aspect,
                   std::uint32_t first_layer, std::uint32_t layers) {
    VkImageViewCreateInfo vi{};
    vi.sType = VK_STRUCTURE_TYPE_IMAGE_VIEW_CREATE_INFO;
    vi.image = image;
    vi.viewType = layers > 1 ? VK_IMAGE_VIEW_TYPE_2D_ARRAY : VK_IMAGE_VIEW_TYPE_2D;
    vi.format = format;
    vi.subresourceRange = {aspect, 0, 1, first_layer, layers};
    VkImageView v = VK_NULL_HANDLE;
    vk_check(vkCreateImageView(dev, &vi, nullptr, &v), "vkCreateImageView");
    return v;
  }

  VkFramebuffer framebuffer(VkImageView colour, VkImageView depth) {
    const std::array<VkImageView, 2> views = {colour, depth};
    VkFramebufferCreateInfo fi{};
    fi.sType = VK_STRUCTURE_TYPE_FRAMEBUFFER_CREATE_INFO;
    fi.renderPass = pass;
    fi.attachmentCount = 2;
    fi.pAttachments = views.data();
    fi.width = static_cast<std::uint32_t>(width);
    fi.height = static_cast<std::uint32_t>(height);
    fi.layers = 1;  // with multiview the view mask selects the layers
    VkFramebuffer f = VK_NULL_HANDLE;
    vk_check(vkCreateFramebuffer(dev, &fi, nullptr, &f), "vkCreateFramebuffer");
    return f;
  }

  void create_target() {
    Target& t = target;
    create_image(kColourFormat,
                 VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT | VK_IMAGE_USAGE_TRANSFER_SRC_BIT, t.colour,
                 t.colour_memory);
    create_image(depth_format, VK_IMAGE_USAGE_DEPTH_STENCIL_ATTACHMENT_BIT, t.depth,
                 t.depth_memory);
    const VkImageAspectFlags depth_aspect =
        depth_format == VK_FORMAT_D24_UNORM_S8_UINT
            ? VK_IMAGE_ASPECT_DEPTH_BIT | VK_IMAGE_ASPECT_STENCIL_BIT
            : VK_IMAGE_ASPECT_DEPTH_BIT;
    if (multiview) {
      t.colour_all = view(t.colour, kColourFormat, VK_IMAGE_ASPECT_COLOR_BIT, 0, 2);
      t.depth_all = view(t.depth, depth_format, depth_aspect, 0, 2);
      t.multiview_fb = framebuffer(t.colour_all, t.depth_all);
    } else {
      for (std::uint32_t i = 0; i < 2; ++i) {
        t.colour_layer[i] = view(t.colour, kColourFormat, VK_IMAGE_ASPECT_COLOR_BIT, i, 1);
        t.depth_layer[i] = view(t.depth, depth_format, depth_aspect, i, 1);
        t.layer_fb[i] = framebuffer(t.colour_layer[i], t.depth_layer[i]);
      }
    }
    t.readback = create_buffer(static_cast<VkDeviceSize>(width) * height * 4 * 2,
                               VK_BUFFER_USAGE_TRANSFER_DST_BIT);
  }

  void destroy_target() {
    Target& t = target;
    vkDestroyFramebuffer(dev, t.multiview_fb, nullptr);
    vkDestroyImageView(dev, t.colour_all, nullptr);
    vkDestroyImageView(dev, t.depth_all, nullptr);
    for (std::size_t i = 0; i < 2; ++i) {
      vkDestroyFramebuffer(dev, t.layer_fb[i], nullptr);
      vkDestroyImageView(dev, t.colour_layer[i], nullptr);
      vkDestroyImageView(dev, t.depth_layer[i], nullptr);
    }
    vkDestroyImage(dev, t.colour, nullptr);
    vkFreeMemory(dev, t.colour_memory, nullptr);
    vkDestroyImage(dev, t.depth, nullptr);
    vkFreeMemory(dev, t.depth_memory, nullptr);
    destroy_buffer(t.readback);
    t = {};
  }

  void ensure_capacity(Buffer& b, VkDeviceSize needed, VkBufferUsageFlags usage) {
    if (needed <= b.size) {
      return;
    }
    // The slot's fence has been waited on, so nothing in flight reads this buffer. Its contents
    // are lost: the caller forgets what the slot held.
    destroy_buffer(b);
    b = create_buffer(std::max<VkDeviceSize>(needed + needed / 2, 1 << 16), usage);
    ++reallocations;
  }

  struct Run {  // elements [begin, end)
    std::size_t begin = 0;
    std::size_t end = 0;
  };
  struct CopyPlan {
    bool full = true;
    std::vector<Run> vertices;  // when not full: these vertices
    bool all_indices = true;    // when not full: the whole index array, else
    std::vector<Run> indices;   // these index-array elements
    bool nothing() const {
      return !full && vertices.empty() && !all_indices && indices.empty();
    }
  };
  std::vector<CopyPlan> plans;

  // Sorted, merged, clipped to [0, n), empty runs dropped.
  static void normalise(std::vector<Run>& runs, std::size_t n) {
    for (Run& r : runs) {
      r.end = std::min(r.end, n);
    }
    std::erase_if(runs, [](const Run& r) { return r.end <= r.begin; });
    std::sort(runs.begin(), runs.end(), [](const Run& a, const Run& b) { return a.begin < b.begin; });
    std::size_t out = 0;
    for (const Run& r : runs) {
      if (out > 0 && r.begin <= runs[out - 1].end) {
        runs[out - 1].end = std::max(runs[out - 1].end, r.end);
      } else {
        runs[out++] = r;
      }
    }
    runs.resize(out);
  }

  // What of mesh d must be copied into a slot whose part at (vo, io) holds `held`.
  static CopyPlan plan_copy(const MeshData& d, const Slot::Cached& held, std::size_t vo,
                            std::size_t io) {
    CopyPlan p;
    if (d.revision == 0 || held.revision == 0 || held.vertex_offset != vo ||
        held.index_offset != io) {
      return p;  // untracked, or the slot holds nothing of it, or the layout moved
    }
    const std::size_t n = d.vertex_count();
    const std::size_t ni = d.indices.size();
    // Walk the recorded edits back from the current revision to the one the slot holds.
    std::uint64_t at = d.revision;
    CopyPlan q;
    q.full = false;
    q.all_indices = false;
    for (auto c = d.changes.rbegin(); at != held.revision; ++c) {
      if (c == d.changes.rend() || c->to_revision != at) {
        return p;  // the chain is broken (too many edits since, or an untracked one)
      }
      for (const ElementRange& r : c->vertices) {
        q.vertices.push_back({r.first, std::size_t{r.first} + r.count});
      }
      for (const ElementRange& r : c->indices) {
        q.indices.push_back({r.first, std::size_t{r.first} + r.count});
      }
      q.all_indices = q.all_indices || c->indices_changed;
      at = c->from_revision;
    }
    if (n != held.vertex_count) {  // appended (or dropped) vertices: copy the tail
      q.vertices.push_back({std::min(n, held.vertex_count), n});
    }
    if (ni < held.index_count) {
      q.all_indices = true;
    } else if (ni > held.index_count) {  // appended indices
      q.indices.push_back({held.index_count, ni});
    }
    normalise(q.vertices, n);
    if (q.all_indices) {
      q.indices.clear();
    } else {
      normalise(q.indices, ni);
    }
    return q;
  }

  // Copies the scene's geometry into the slot's ring buffers and builds the draw list.
  void stream(Slot& s, const Scene& scene) {
    const auto t0 = std::chrono::steady_clock::now();
    draws.clear();
    std::size_t nv = 0;
    std::size_t ni = 0;
    // What each mesh needs copied: everything, nothing (unchanged since this slot last held
    // it, at the same place), or the union of its recorded edits since then.
    plans.assign(scene.meshes.size(), CopyPlan{});
    s.cache.resize(scene.meshes.size());
    for (std::size_t k = 0; k < scene.meshes.size(); ++k) {
      const MeshInstance& m = scene.meshes[k];
      if (m.mesh == nullptr) {
        throw std::invalid_argument("scene: mesh instance without a mesh");
      }
      plans[k] = plan_copy(*m.mesh, s.cache[k], nv, ni);
      const CopyPlan& plan = plans[k];
      if (plan.full) {
        validate(*m.mesh);
      } else {
        validate_part(*m.mesh, 0, 0, plan.all_indices);  // sizes, and the whole index array
        for (const Run& r : plan.vertices) {
          validate_part(*m.mesh, r.begin, r.end - r.begin, false);
        }
        for (const Run& r : plan.indices) {
          validate_indices(*m.mesh, r.begin, r.end - r.begin);
        }
      }
      nv += m.mesh->vertex_count();
      ni += m.mesh->indices.size();
    }
    for (const auto& l : scene.lines) {
      nv += l.positions.size() / 3;
    }
    for (const auto& p : scene.points) {
      nv += p.positions.size() / 3;
    }
    std::vector<TextQuads> texts;
    for (const auto& t : scene.texts) {
      texts.push_back(clip_to_image(text_quads(t), std::abs(t.disparity_px) * 0.5F,
                                    static_cast<float>(width), static_cast<float>(height)));
      nv += texts.back().positions.size() / 2;
      ni += texts.back().positions.size() / 8 * 6;
    }
    const int grown = reallocations;
    ensure_capacity(s.vertices, std::max<std::size_t>(nv, 1) * sizeof(GpuVertex),
                    VK_BUFFER_USAGE_VERTEX_BUFFER_BIT);
    ensure_capacity(s.indices, std::max<std::size_t>(ni, 1) * sizeof(std::uint32_t),
                    VK_BUFFER_USAGE_INDEX_BUFFER_BIT);
    if (reallocations != grown) {
      for (CopyPlan& p : plans) {
        p = CopyPlan{};  // fresh buffers: copy everything
      }
    }
    auto* v = static_cast<GpuVertex*>(s.vertices.mapped);
    auto* idx = static_cast<std::uint32_t*>(s.indices.mapped);
    std::size_t vo = 0;
    std::size_t io = 0;
    std::size_t triangles = 0;

    auto put_points = [&](const std::vector<float>& pos, const std::vector<float>& col) {
      const std::size_t n = pos.size() / 3;
      for (std::size_t i = 0; i < n; ++i) {
        GpuVertex& g = v[vo + i];
        std::memcpy(g.position, &pos[3 * i], sizeof(g.position));
        g.normal[0] = g.normal[1] = 0.0F;
        g.normal[2] = 1.0F;
        if (col.size() == pos.size()) {
          std::memcpy(g.color, &col[3 * i], sizeof(g.color));
        } else {
          g.color[0] = g.color[1] = g.color[2] = 1.0F;
        }
        g.scalar = 0.0F;
        g.crease = 0.0F;
      }
    };

    std::size_t copied_vertices = 0;
    std::size_t copied_indices = 0;
    std::vector<Draw> wires;
    for (std::size_t k = 0; k < scene.meshes.size(); ++k) {
      const MeshInstance& m = scene.meshes[k];
      const MeshData& d = *m.mesh;
      const std::size_t n = d.vertex_count();
      const bool has_n = !d.normals.empty();
      const bool has_c = !d.colors.empty();
      const bool has_s = !d.scalars.empty();
      const bool has_k = !d.creases.empty();
      const CopyPlan& plan = plans[k];
      const auto copy_vertices = [&](std::size_t first, std::size_t end) {
        copied_vertices += end > first ? end - first : 0;
        for (std::size_t i = first; i < end; ++i) {
          GpuVertex& g = v[vo + i];
          std::memcpy(g.position, &d.positions[3 * i], sizeof(g.position));
          if (has_n) {
            std::memcpy(g.normal, &d.normals[3 * i], sizeof(g.normal));
          } else {
            g.normal[0] = g.normal[1] = 0.0F;
            g.normal[2] = 1.0F;
          }
          if (has_c) {
            std::memcpy(g.color, &d.colors[3 * i], sizeof(g.color));
          } else {
            g.color[0] = g.color[1] = g.color[2] = 0.8F;
          }
          g.scalar = has_s ? d.scalars[i] : 0.0F;
          g.crease = has_k ? d.creases[i] : 0.0F;
        }
      };
      const auto copy_indices = [&](std::size_t first, std::size_t end) {
        if (end > first) {
          std::memcpy(idx + io + first, d.indices.data() + first,
                      (end - first) * sizeof(std::uint32_t));
          copied_indices += end - first;
        }
      };
      if (plan.full) {
        copy_vertices(0, n);
      } else {
        for (const Run& r : plan.vertices) {
          copy_vertices(r.begin, std::min(r.end, n));
        }
      }
      if (plan.full || plan.all_indices) {
        copy_indices(0, d.indices.size());
      } else {
        for (const Run& r : plan.indices) {
          copy_indices(r.begin, std::min(r.end, d.indices.size()));
        }
      }
      s.cache[k] = {d.revision, vo, io, n, d.indices.size()};
      Draw dr;
      dr.pipe = kFill;
      dr.first_index = static_cast<std::uint32_t>(io);
      dr.index_count = static_cast<std::uint32_t>(d.indices.size());
      dr.vertex_offset = static_cast<std::int32_t>(vo);
      dr.push.model = m.model;
      dr.push.mode = glm::ivec4(static_cast<int>(m.style.shading), 0, 0, 0);
      dr.push.params = glm::vec4(m.style.scalar_min, m.style.scalar_max, m.style.zebra_stripes, 1.0F);
      if (dr.index_count > 0) {
        draws.push_back(dr);
        if (m.style.wireframe && pipes[kWire] != VK_NULL_HANDLE) {
          Draw w = dr;
          w.pipe = kWire;
          w.push.mode.x = 5;
          w.push.color = glm::vec4(m.style.wire_color, 1.0F);
          wires.push_back(w);
        }
      }
      triangles += d.triangle_count();
      vo += n;
      io += d.indices.size();
    }
    draws.insert(draws.end(), wires.begin(), wires.end());
    const std::size_t mesh_vertices = vo;
    const std::size_t mesh_indices = io;
    for (const auto& l : scene.lines) {
      put_points(l.positions, l.colors);
      Draw dr;
      dr.pipe = kLines;
      dr.vertex_offset = static_cast<std::int32_t>(vo);
      dr.vertex_count = static_cast<std::uint32_t>(l.positions.size() / 6 * 2);
      dr.push.mode = glm::ivec4(4, 0, 0, 0);
      dr.push.params.w = 1.0F;
      if (dr.vertex_count > 0) draws.push_back(dr);
      vo += l.positions.size() / 3;
    }
    for (const auto& p : scene.points) {
      put_points(p.positions, p.colors);
      Draw dr;
      dr.pipe = kPoints;
      dr.vertex_offset = static_cast<std::int32_t>(vo);
      dr.vertex_count = static_cast<std::uint32_t>(p.positions.size() / 3);
      dr.push.mode = glm::ivec4(4, 0, 0, 0);
      dr.push.params.w = std::clamp(p.size_px, 1.0F, ctx->features().max_point_size);
      if (dr.vertex_count > 0) draws.push_back(dr);
      vo += p.positions.size() / 3;
    }
    const float sx = 2.0F / static_cast<float>(width);
    const float sy = 2.0F / static_cast<float>(height);
    for (std::size_t t = 0; t < texts.size(); ++t) {
      const TextQuads& q = texts[t];
      const glm::vec3 c = scene.texts[t].color;
      const std::size_t n = q.positions.size() / 2;
      for (std::size_t i = 0; i < n; ++i) {
        GpuVertex& g = v[vo + i];
        g.position[0] = q.positions[2 * i] * sx - 1.0F;
        g.position[1] = q.positions[2 * i + 1] * sy - 1.0F;
        g.position[2] = 0.0F;
        g.normal[0] = g.normal[1] = 0.0F;
        g.normal[2] = 1.0F;
        g.color[0] = c.r;
        g.color[1] = c.g;
        g.color[2] = c.b;
        g.scalar = 0.0F;
        g.crease = 0.0F;
      }
      const std::size_t quads = n / 4;
      for (std::size_t k = 0; k < quads; ++k) {
        const auto b = static_cast<std::uint32_t>(4 * k);
        const std::uint32_t tri[6] = {b, b + 1, b + 2, b, b + 2, b + 3};
        std::memcpy(idx + io + 6 * k, tri, sizeof(tri));
      }
      Draw dr;
      dr.pipe = kOverlay;
      dr.first_index = static_cast<std::uint32_t>(io);
      dr.index_count = static_cast<std::uint32_t>(6 * quads);
      dr.vertex_offset = static_cast<std::int32_t>(vo);
      dr.push.mode = glm::ivec4(4, 0, 1, 0);
      dr.push.params.x = scene.texts[t].disparity_px * sx;
      dr.push.params.w = 1.0F;
      if (dr.index_count > 0) draws.push_back(dr);
      vo += n;
      io += 6 * quads;
    }
    stats.vertices = vo;
    stats.triangles = triangles;
    // Lines, points and text are small and copied every frame.
    copied_vertices += vo - mesh_vertices;
    copied_indices += io - mesh_indices;
    stats.vertices_copied = copied_vertices;
    stats.indices_copied = copied_indices;
    stats.bytes_streamed =
        copied_vertices * sizeof(GpuVertex) + copied_indices * sizeof(std::uint32_t);
    stats.meshes_reused = static_cast<int>(
        std::count_if(plans.begin(), plans.end(), [](const CopyPlan& p) { return p.nothing(); }));
    stats.stream_ms = ms_since(t0);
  }

  void record_pass(VkCommandBuffer cmd, VkFramebuffer fb, const Scene& scene, const Slot& s,
                   int eye) {
    std::array<VkClearValue, 2> clear{};
    clear[0].color = {{scene.clear_color.r, scene.clear_color.g, scene.clear_color.b,
                       scene.clear_color.a}};
    clear[1].depthStencil = {1.0F, 0};
    VkRenderPassBeginInfo rb{};
    rb.sType = VK_STRUCTURE_TYPE_RENDER_PASS_BEGIN_INFO;
    rb.renderPass = pass;
    rb.framebuffer = fb;
    rb.renderArea.extent = {static_cast<std::uint32_t>(width), static_cast<std::uint32_t>(height)};
    rb.clearValueCount = static_cast<std::uint32_t>(clear.size());
    rb.pClearValues = clear.data();
    vkCmdBeginRenderPass(cmd, &rb, VK_SUBPASS_CONTENTS_INLINE);
    const VkViewport viewport{0.0F, 0.0F, static_cast<float>(width), static_cast<float>(height),
                              0.0F, 1.0F};
    vkCmdSetViewport(cmd, 0, 1, &viewport);
    vkCmdSetScissor(cmd, 0, 1, &rb.renderArea);
    vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, layout, 0, 1, &s.set, 0, nullptr);
    const VkDeviceSize zero = 0;
    vkCmdBindVertexBuffers(cmd, 0, 1, &s.vertices.buffer, &zero);
    vkCmdBindIndexBuffer(cmd, s.indices.buffer, 0, VK_INDEX_TYPE_UINT32);
    VkPipeline bound = VK_NULL_HANDLE;
    for (const Draw& d : draws) {
      const VkPipeline p = pipes[static_cast<std::size_t>(d.pipe)];
      if (p != bound) {
        vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, p);
        bound = p;
      }
      PushConstants push = d.push;
      push.mode.y = eye;
      vkCmdPushConstants(cmd, layout, VK_SHADER_STAGE_VERTEX_BIT | VK_SHADER_STAGE_FRAGMENT_BIT,
                         0, sizeof(PushConstants), &push);
      if (d.index_count > 0) {
        vkCmdDrawIndexed(cmd, d.index_count, 1, d.first_index, d.vertex_offset, 0);
      } else {
        vkCmdDraw(cmd, d.vertex_count, 1, static_cast<std::uint32_t>(d.vertex_offset), 0);
      }
    }
    vkCmdEndRenderPass(cmd);
  }

  // Streams, records and submits one frame into the next slot; returns that slot.
  Slot& submit(const Scene& scene, const StereoViews& views, bool both_eyes,
               const std::function<void(VkCommandBuffer)>& after, VkSemaphore wait,
               VkSemaphore signal) {
    Slot& s = slots[static_cast<std::size_t>(slot_index)];
    slot_index = (slot_index + 1) % kSlots;
    vk_check(vkWaitForFences(dev, 1, &s.fence, VK_TRUE, UINT64_MAX), "vkWaitForFences");
    stream(s, scene);
    FrameUniforms u{};
    for (int e = 0; e < 2; ++e) {
      const EyeView& ev = both_eyes ? views.eye[e] : views.mono;
      u.view_proj[e] = ev.view_proj();
      u.eye_position[e] = glm::vec4(ev.position, 1.0F);
    }
    u.light_direction = glm::vec4(scene.light_direction, 0.0F);
    std::memcpy(s.uniforms.mapped, &u, sizeof(u));

    vk_check(vkResetCommandBuffer(s.cmd, 0), "vkResetCommandBuffer");
    VkCommandBufferBeginInfo bi{};
    bi.sType = VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO;
    bi.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
    vk_check(vkBeginCommandBuffer(s.cmd, &bi), "vkBeginCommandBuffer");
    if (multiview) {
      record_pass(s.cmd, target.multiview_fb, scene, s, 0);
      stats.passes = 1;
    } else {
      record_pass(s.cmd, target.layer_fb[0], scene, s, 0);
      stats.passes = 1;
      if (both_eyes) {
        record_pass(s.cmd, target.layer_fb[1], scene, s, 1);
        stats.passes = 2;
      }
    }
    if (after) {
      after(s.cmd);
    }
    vk_check(vkEndCommandBuffer(s.cmd), "vkEndCommandBuffer");
    vk_check(vkResetFences(dev, 1, &s.fence), "vkResetFences");
    const VkPipelineStageFlags wait_stage = VK_PIPELINE_STAGE_TRANSFER_BIT;
    VkSubmitInfo si{};
    si.sType = VK_STRUCTURE_TYPE_SUBMIT_INFO;
    si.waitSemaphoreCount = wait != VK_NULL_HANDLE ? 1 : 0;
    si.pWaitSemaphores = &wait;
    si.pWaitDstStageMask = &wait_stage;
    si.commandBufferCount = 1;
    si.pCommandBuffers = &s.cmd;
    si.signalSemaphoreCount = signal != VK_NULL_HANDLE ? 1 : 0;
    si.pSignalSemaphores = &signal;
    vk_check(vkQueueSubmit(ctx->queue(), 1, &si, s.fence), "vkQueueSubmit");
    stats.buffer_reallocations = reallocations;
    return s;
  }

  std::vector<Image> render_and_read(const Scene& scene, const StereoViews& views, bool both) {
    const std::uint32_t layers = both ? 2 : 1;
    const auto copy = [&](VkCommandBuffer cmd) {
      VkBufferImageCopy region{};
      region.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, layers};
      region.imageExtent = {static_cast<std::uint32_t>(width), static_cast<std::uint32_t>(height), 1};
      vkCmdCopyImageToBuffer(cmd, target.colour, VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL,
                             target.readback.buffer, 1, &region);
      VkBufferMemoryBarrier b{};
      b.sType = VK_STRUCTURE_TYPE_BUFFER_MEMORY_BARRIER;
      b.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
      b.dstAccessMask = VK_ACCESS_HOST_READ_BIT;
      b.srcQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
      b.dstQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
      b.buffer = target.readback.buffer;
      b.size = VK_WHOLE_SIZE;
      vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_HOST_BIT, 0, 0,
                           nullptr, 1, &b, 0, nullptr);
    };
    const auto t0 = std::chrono::steady_clock::now();
    Slot& s = submit(scene, views, both, copy, VK_NULL_HANDLE, VK_NULL_HANDLE);
    vk_check(vkWaitForFences(dev, 1, &s.fence, VK_TRUE, UINT64_MAX), "vkWaitForFences (read-back)");
    stats.gpu_wait_ms = ms_since(t0) - stats.stream_ms;
    std::vector<Image> out;
    const std::size_t bytes = static_cast<std::size_t>(width) * height * 4;
    for (std::uint32_t l = 0; l < layers; ++l) {
      Image img(width, height);
      std::memcpy(img.rgba.data(), static_cast<const std::uint8_t*>(target.readback.mapped) + l * bytes,
                  bytes);
      out.push_back(std::move(img));
    }
    return out;
  }
};

StereoRenderer::StereoRenderer(std::shared_ptr<VulkanContext> context,
                               const RendererOptions& options)
    : impl_(std::make_unique<Impl>(std::move(context), options)) {}

StereoRenderer::~StereoRenderer() = default;

StereoImages StereoRenderer::render(const Scene& scene, const StereoViews& views) {
  auto images = impl_->render_and_read(scene, views, true);
  return {std::move(images[0]), std::move(images[1])};
}

Image StereoRenderer::render_mono(const Scene& scene, const EyeView& view) {
  StereoViews views;
  views.eye[0] = views.eye[1] = views.mono = view;
  return std::move(impl_->render_and_read(scene, views, false)[0]);
}

const FrameStats& StereoRenderer::stream_only(const Scene& scene) {
  Slot& s = impl_->slots[static_cast<std::size_t>(impl_->slot_index)];
  impl_->slot_index = (impl_->slot_index + 1) % kSlots;
  vk_check(vkWaitForFences(impl_->dev, 1, &s.fence, VK_TRUE, UINT64_MAX), "vkWaitForFences");
  impl_->stream(s, scene);
  impl_->stats.passes = 0;
  return impl_->stats;
}

void StereoRenderer::resize(int w, int h) {
  Impl::check_size(w, h);
  if (w == impl_->width && h == impl_->height) {
    return;
  }
  impl_->wait_all();
  impl_->destroy_target();
  impl_->width = w;
  impl_->height = h;
  impl_->create_target();
}

int StereoRenderer::width() const { return impl_->width; }
int StereoRenderer::height() const { return impl_->height; }
bool StereoRenderer::multiview() const { return impl_->multiview; }
const FrameStats& StereoRenderer::last_frame() const { return impl_->stats; }
VulkanContext& StereoRenderer::context() { return *impl_->ctx; }
VkImage StereoRenderer::colour_image() const { return impl_->target.colour; }

void StereoRenderer::submit(const Scene& scene, const StereoViews& views, bool both_eyes,
                            const std::function<void(VkCommandBuffer)>& after, VkSemaphore wait,
                            VkSemaphore signal) {
  impl_->submit(scene, views, both_eyes, after, wait, signal);
}

void StereoRenderer::wait_idle() { impl_->wait_all(); }

}  // namespace sb::render
