#include "player/vk_swapchain.h"

#include <algorithm>

#include "player/vk_check.h"

namespace sokudo::vk {

Swapchain create_swapchain(const Device& d, VkSurfaceKHR surface, uint32_t w, uint32_t h, VkSwapchainKHR old) {
  Swapchain s;
  VkBool32 supported = VK_FALSE;
  VK_CHECK(vkGetPhysicalDeviceSurfaceSupportKHR(d.physical, d.queue_family, surface, &supported));
  if (!supported)
    fail("vkGetPhysicalDeviceSurfaceSupportKHR (queue cannot present)", VK_ERROR_FEATURE_NOT_PRESENT, __FILE__,
         __LINE__);
  VkSurfaceCapabilitiesKHR caps;
  VK_CHECK(vkGetPhysicalDeviceSurfaceCapabilitiesKHR(d.physical, surface, &caps));
  uint32_t n = 0;
  VK_CHECK(vkGetPhysicalDeviceSurfaceFormatsKHR(d.physical, surface, &n, nullptr));
  std::vector<VkSurfaceFormatKHR> formats(n);
  VK_CHECK(vkGetPhysicalDeviceSurfaceFormatsKHR(d.physical, surface, &n, formats.data()));
  VkSurfaceFormatKHR f = formats[0];
  for (auto& x : formats)
    if (x.format == VK_FORMAT_B8G8R8A8_UNORM || x.format == VK_FORMAT_R8G8B8A8_UNORM) f = x;
  s.format = f.format;
  s.extent = caps.currentExtent.width != UINT32_MAX ? caps.currentExtent : VkExtent2D{w, h};
  s.extent.width = std::clamp(s.extent.width, caps.minImageExtent.width, caps.maxImageExtent.width);
  s.extent.height = std::clamp(s.extent.height, caps.minImageExtent.height, caps.maxImageExtent.height);
  VkSwapchainCreateInfoKHR ci{VK_STRUCTURE_TYPE_SWAPCHAIN_CREATE_INFO_KHR};
  ci.surface = surface;
  ci.minImageCount = std::max(caps.minImageCount, 2u);
  if (caps.maxImageCount) ci.minImageCount = std::min(ci.minImageCount, caps.maxImageCount);
  ci.imageFormat = f.format;
  ci.imageColorSpace = f.colorSpace;
  ci.imageExtent = s.extent;
  ci.imageArrayLayers = 1;
  ci.imageUsage = VK_IMAGE_USAGE_TRANSFER_DST_BIT;
  ci.imageSharingMode = VK_SHARING_MODE_EXCLUSIVE;
  ci.preTransform = caps.currentTransform;
  ci.compositeAlpha = (caps.supportedCompositeAlpha & VK_COMPOSITE_ALPHA_OPAQUE_BIT_KHR)
                          ? VK_COMPOSITE_ALPHA_OPAQUE_BIT_KHR
                          : VkCompositeAlphaFlagBitsKHR(caps.supportedCompositeAlpha & -caps.supportedCompositeAlpha);
  ci.presentMode = VK_PRESENT_MODE_FIFO_KHR;
  ci.clipped = VK_TRUE;
  ci.oldSwapchain = old;
  VK_CHECK(vkCreateSwapchainKHR(d.device, &ci, nullptr, &s.swapchain));
  VK_CHECK(vkGetSwapchainImagesKHR(d.device, s.swapchain, &n, nullptr));
  s.images.resize(n);
  VK_CHECK(vkGetSwapchainImagesKHR(d.device, s.swapchain, &n, s.images.data()));
  s.layouts.assign(n, VK_IMAGE_LAYOUT_UNDEFINED);
  return s;
}

void destroy_swapchain(const Device& d, Swapchain& s) {
  if (s.swapchain) vkDestroySwapchainKHR(d.device, s.swapchain, nullptr);
  s = Swapchain{};
}

VkResult acquire(const Device& d, Swapchain& s, VkSemaphore signal, uint32_t* index) {
  return vkAcquireNextImageKHR(d.device, s.swapchain, UINT64_MAX, signal, VK_NULL_HANDLE, index);
}

VkResult present(const Device& d, Swapchain& s, VkSemaphore wait, uint32_t index) {
  VkPresentInfoKHR pi{VK_STRUCTURE_TYPE_PRESENT_INFO_KHR};
  pi.waitSemaphoreCount = 1;
  pi.pWaitSemaphores = &wait;
  pi.swapchainCount = 1;
  pi.pSwapchains = &s.swapchain;
  pi.pImageIndices = &index;
  return vkQueuePresentKHR(d.queue, &pi);
}

}  // namespace sokudo::vk
