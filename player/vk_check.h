// VK_CHECK: an always-on check of a Vulkan call that names the call, the file and the line.
// Any result other than VK_SUCCESS throws VulkanError (caught at the top of sokudo-play, which
// exits with code 5). Calls with expected non-success codes (VK_SUBOPTIMAL_KHR,
// VK_ERROR_OUT_OF_DATE_KHR, VK_NOT_READY, VK_TIMEOUT) never go through VK_CHECK: their callers
// switch on the result explicitly.
#pragma once

#include <vulkan/vulkan.h>

#include <stdexcept>
#include <string>

namespace sokudo::vk {

const char* result_name(VkResult r);

class VulkanError : public std::runtime_error {
 public:
  VulkanError(const std::string& what, VkResult r) : std::runtime_error(what), result(r) {}
  VkResult result;
};

[[noreturn]] void fail(const char* call, VkResult r, const char* file, int line);

}  // namespace sokudo::vk

#define VK_CHECK(call)                                                                                   \
  do {                                                                                                   \
    VkResult vk_check_result_ = (call);                                                                  \
    if (vk_check_result_ != VK_SUCCESS) ::sokudo::vk::fail(#call, vk_check_result_, __FILE__, __LINE__); \
  } while (0)
