// Device selection and the validation messenger.
#include <gtest/gtest.h>

#include "render/stereo_renderer.h"
#include "render/vk_context.h"

namespace sb::render {
namespace {

TEST(DeviceSelection, FallsBackToLavapipeAndExplainsRejections) {
  const auto ctx = make_offscreen_context(true);
  EXPECT_FALSE(ctx->device_name().empty());
  const DeviceSelection& sel = ctx->selection();
  ASSERT_GE(sel.chosen, 0);
  EXPECT_NE(sel.explain().find("chosen"), std::string::npos);

  DeviceCriteria criteria;
  criteria.name_contains = "no-such-gpu-name";
  const DeviceSelection none = select_physical_device(ctx->instance(), criteria);
  EXPECT_FALSE(none);
  EXPECT_NE(none.explain().find("rejected: name does not contain 'no-such-gpu-name'"),
            std::string::npos)
      << none.explain();
  EXPECT_NE(none.explain().find(ctx->device_name()), std::string::npos);

  criteria.name_contains = ctx->device_name().substr(0, 4);  // case-insensitive substring
  for (auto& c : criteria.name_contains) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  EXPECT_TRUE(select_physical_device(ctx->instance(), criteria));
  EXPECT_EQ(ctx->validation().counts().problems(), 0);
}

TEST(DeviceSelection, NoMatchingGpuThrowsWithEveryDeviceListed) {
  try {
    ContextOptions o;
    o.gpu_name = "no-such-gpu-name";
    VulkanContext ctx(o);
    FAIL() << "expected VulkanError";
  } catch (const VulkanError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("no Vulkan device fits"), std::string::npos) << what;
    EXPECT_NE(what.find("rejected"), std::string::npos) << what;
  }
}

TEST(ValidationMessenger, CountsErrorsFromInvalidUsage) {
  const auto ctx = make_offscreen_context(true);
  ASSERT_TRUE(ctx->validation_enabled());
  EXPECT_EQ(ctx->validation().counts().problems(), 0);
  // A zero-sized buffer violates VUID-VkBufferCreateInfo-size-00912.
  VkBufferCreateInfo bi{};
  bi.sType = VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO;
  bi.size = 0;
  bi.usage = VK_BUFFER_USAGE_VERTEX_BUFFER_BIT;
  VkBuffer b = VK_NULL_HANDLE;
  if (vkCreateBuffer(ctx->device(), &bi, nullptr, &b) == VK_SUCCESS && b != VK_NULL_HANDLE) {
    vkDestroyBuffer(ctx->device(), b, nullptr);
  }
  EXPECT_GE(ctx->validation().counts().errors, 1);
  EXPECT_FALSE(ctx->validation().counts().messages.empty());
  ctx->validation().reset();
  EXPECT_EQ(ctx->validation().counts().problems(), 0);
}

TEST(ValidationMessenger, OffWhenNotRequested) {
  const auto ctx = make_offscreen_context(false);
  EXPECT_FALSE(ctx->validation_enabled());
}

}  // namespace
}  // namespace sb::render
