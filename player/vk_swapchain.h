// Swapchain for the window presenter: FIFO presentation, images used as blit destinations.
// acquire()/present() return the raw VkResult so callers handle VK_SUBOPTIMAL_KHR and
// VK_ERROR_OUT_OF_DATE_KHR explicitly (by recreating the swapchain).
#pragma once

#include <vulkan/vulkan.h>

#include <vector>

#include "player/vk_device.h"

namespace sokudo::vk {

struct Swapchain {
  VkSwapchainKHR swapchain = VK_NULL_HANDLE;
  VkFormat format = VK_FORMAT_UNDEFINED;
  VkExtent2D extent{};
  std::vector<VkImage> images;
  std::vector<VkImageLayout> layouts;
};

// Creates (or recreates, passing the old one) a swapchain for the surface at the given size.
Swapchain create_swapchain(const Device& d, VkSurfaceKHR surface, uint32_t width, uint32_t height,
                           VkSwapchainKHR old = VK_NULL_HANDLE);
void destroy_swapchain(const Device& d, Swapchain& s);
VkResult acquire(const Device& d, Swapchain& s, VkSemaphore signal, uint32_t* index);
VkResult present(const Device& d, Swapchain& s, VkSemaphore wait, uint32_t index);

}  // namespace sokudo::vk
