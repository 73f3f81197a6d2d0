#include "player/vk_device.h"

#include <cstdio>
#include <cstring>

#include "player/vk_check.h"

namespace sokudo::vk {

const char* result_name(VkResult r) {
  switch (r) {
#define SOKUDO_VK_NAME(x) case x: return #x;
    SOKUDO_VK_NAME(VK_SUCCESS) SOKUDO_VK_NAME(VK_NOT_READY) SOKUDO_VK_NAME(VK_TIMEOUT)
    SOKUDO_VK_NAME(VK_INCOMPLETE) SOKUDO_VK_NAME(VK_ERROR_OUT_OF_HOST_MEMORY)
    SOKUDO_VK_NAME(VK_ERROR_OUT_OF_DEVICE_MEMORY) SOKUDO_VK_NAME(VK_ERROR_INITIALIZATION_FAILED)
    SOKUDO_VK_NAME(VK_ERROR_DEVICE_LOST) SOKUDO_VK_NAME(VK_ERROR_MEMORY_MAP_FAILED)
    SOKUDO_VK_NAME(VK_ERROR_LAYER_NOT_PRESENT) SOKUDO_VK_NAME(VK_ERROR_EXTENSION_NOT_PRESENT)
    SOKUDO_VK_NAME(VK_ERROR_FEATURE_NOT_PRESENT) SOKUDO_VK_NAME(VK_ERROR_INCOMPATIBLE_DRIVER)
    SOKUDO_VK_NAME(VK_ERROR_TOO_MANY_OBJECTS) SOKUDO_VK_NAME(VK_ERROR_FORMAT_NOT_SUPPORTED)
    SOKUDO_VK_NAME(VK_ERROR_SURFACE_LOST_KHR) SOKUDO_VK_NAME(VK_SUBOPTIMAL_KHR)
    SOKUDO_VK_NAME(VK_ERROR_OUT_OF_DATE_KHR)
#undef SOKUDO_VK_NAME
    default: return "VK_RESULT_UNKNOWN";
  }
}

void fail(const char* call, VkResult r, const char* file, int line) {
  throw VulkanError(std::string(call) + " failed: " + result_name(r) + " (" + std::to_string(int(r)) + ") at " +
                        file + ":" + std::to_string(line),
                    r);
}

static bool has_layer(const char* name) {
  uint32_t n = 0;
  vkEnumerateInstanceLayerProperties(&n, nullptr);
  std::vector<VkLayerProperties> layers(n);
  vkEnumerateInstanceLayerProperties(&n, layers.data());
  for (auto& l : layers)
    if (std::strcmp(l.layerName, name) == 0) return true;
  return false;
}

Result<Device> create_device(const DeviceOptions& o) {
  Device d;
  VkApplicationInfo app{VK_STRUCTURE_TYPE_APPLICATION_INFO};
  app.pApplicationName = "sokudo-play";
  app.apiVersion = VK_API_VERSION_1_3;  // the device's own version still limits what is used
  VkInstanceCreateInfo ici{VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO};
  ici.pApplicationInfo = &app;
  ici.enabledExtensionCount = uint32_t(o.instance_extensions.size());
  ici.ppEnabledExtensionNames = o.instance_extensions.data();
  const char* validation = "VK_LAYER_KHRONOS_validation";
  if (o.validation && has_layer(validation)) {
    ici.enabledLayerCount = 1;
    ici.ppEnabledLayerNames = &validation;
  } else if (o.validation) {
    std::fprintf(stderr, "sokudo-play: --validation: %s is not installed (Debian: vulkan-validationlayers); "
                         "running without it\n", validation);
  }
  VkResult r = vkCreateInstance(&ici, nullptr, &d.instance);
  if (r != VK_SUCCESS) return error(ErrorCode::kUnsupported, std::string("vkCreateInstance: ") + result_name(r));

  uint32_t n = 0;
  vkEnumeratePhysicalDevices(d.instance, &n, nullptr);
  std::vector<VkPhysicalDevice> phys(n);
  vkEnumeratePhysicalDevices(d.instance, &n, phys.data());
  std::string rejected;
  int best_score = -1;
  for (VkPhysicalDevice p : phys) {
    VkPhysicalDeviceProperties props;
    vkGetPhysicalDeviceProperties(p, &props);
    VkPhysicalDeviceFeatures feats;
    vkGetPhysicalDeviceFeatures(p, &feats);
    uint32_t qn = 0;
    vkGetPhysicalDeviceQueueFamilyProperties(p, &qn, nullptr);
    std::vector<VkQueueFamilyProperties> qs(qn);
    vkGetPhysicalDeviceQueueFamilyProperties(p, &qn, qs.data());
    // A graphics+compute family, preferring one that can also bind sparse memory.
    int family = -1;
    for (uint32_t i = 0; i < qn; ++i) {
      const bool ok = (qs[i].queueFlags & VK_QUEUE_COMPUTE_BIT) && (qs[i].queueFlags & VK_QUEUE_GRAPHICS_BIT);
      if (!ok) continue;
      if (family < 0 || (qs[i].queueFlags & VK_QUEUE_SPARSE_BINDING_BIT)) family = int(i);
      if (qs[i].queueFlags & VK_QUEUE_SPARSE_BINDING_BIT) break;
    }
    std::string why;
    if (family < 0) why = "no graphics+compute queue";
    if (!why.empty()) {
      rejected += std::string("\n  ") + props.deviceName + ": " + why;
      continue;
    }
    int score = props.deviceType == VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU ? 3
                : props.deviceType == VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU ? 2 : 1;
    if (score > best_score) {
      best_score = score;
      d.physical = p;
      d.props = props;
      d.features = feats;
      d.queue_family = uint32_t(family);
      d.queue_sparse = (qs[uint32_t(family)].queueFlags & VK_QUEUE_SPARSE_BINDING_BIT) != 0;
    }
  }
  if (!d.physical) {
    destroy_device(d);
    return error(ErrorCode::kUnsupported, "no usable Vulkan device" + (rejected.empty() ? std::string(" (none found)") : rejected));
  }
  vkGetPhysicalDeviceMemoryProperties(d.physical, &d.memory);

  float prio = 1.0f;
  VkDeviceQueueCreateInfo qci{VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO};
  qci.queueFamilyIndex = d.queue_family;
  qci.queueCount = 1;
  qci.pQueuePriorities = &prio;
  VkPhysicalDeviceFeatures enable{};
  const bool sparse = o.sparse && d.features.sparseBinding && d.features.sparseResidencyImage3D && d.queue_sparse;
  if (sparse) {
    enable.sparseBinding = VK_TRUE;
    enable.sparseResidencyImage3D = VK_TRUE;
    enable.shaderResourceResidency = d.features.shaderResourceResidency;
  }
  // The mesh paths: indirect draws of surviving meshlets (first instance = meshlet index).
  d.multi_draw_indirect = d.features.multiDrawIndirect && d.features.drawIndirectFirstInstance;
  enable.multiDrawIndirect = d.features.multiDrawIndirect;
  enable.drawIndirectFirstInstance = d.features.drawIndirectFirstInstance;
  enable.fragmentStoresAndAtomics = d.features.fragmentStoresAndAtomics;
  enable.vertexPipelineStoresAndAtomics = d.features.vertexPipelineStoresAndAtomics;
  d.api_version = d.props.apiVersion;
  if (d.api_version >= VK_API_VERSION_1_2) {  // the driver's own name and version, for reports
    VkPhysicalDeviceDriverProperties drv{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_DRIVER_PROPERTIES};
    VkPhysicalDeviceProperties2 p2{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_PROPERTIES_2};
    p2.pNext = &drv;
    vkGetPhysicalDeviceProperties2(d.physical, &p2);
    d.driver = std::string(drv.driverName) + " " + drv.driverInfo;
  }
  uint32_t ne = 0;
  vkEnumerateDeviceExtensionProperties(d.physical, nullptr, &ne, nullptr);
  std::vector<VkExtensionProperties> dev_exts(ne);
  vkEnumerateDeviceExtensionProperties(d.physical, nullptr, &ne, dev_exts.data());
  auto has_ext = [&](const char* name) {
    for (auto& e : dev_exts)
      if (std::strcmp(e.extensionName, name) == 0) return true;
    return false;
  };
  VkPhysicalDeviceMultiviewFeatures mv{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_MULTIVIEW_FEATURES};
  VkPhysicalDeviceVulkan12Features v12{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_VULKAN_1_2_FEATURES};
  VkPhysicalDeviceMeshShaderFeaturesEXT ms{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_MESH_SHADER_FEATURES_EXT};
  VkPhysicalDeviceFeatures2 f2{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_FEATURES_2};
  const bool is12 = d.api_version >= VK_API_VERSION_1_2;
  const bool has_mesh = is12 && has_ext(VK_EXT_MESH_SHADER_EXTENSION_NAME);
  f2.pNext = &mv;
  if (is12) mv.pNext = &v12;
  if (has_mesh) v12.pNext = &ms;
  vkGetPhysicalDeviceFeatures2(d.physical, &f2);
  // Enable exactly what is used, where present.
  VkPhysicalDeviceMultiviewFeatures mv_on{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_MULTIVIEW_FEATURES};
  VkPhysicalDeviceVulkan12Features v12_on{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_VULKAN_1_2_FEATURES};
  VkPhysicalDeviceMeshShaderFeaturesEXT ms_on{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_MESH_SHADER_FEATURES_EXT};
  VkPhysicalDeviceFeatures2 f2_on{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_FEATURES_2};
  f2_on.features = enable;
  f2_on.pNext = &mv_on;
  mv_on.multiview = mv.multiview;
  d.multiview = mv.multiview;
  if (is12) {
    mv_on.pNext = &v12_on;
    v12_on.drawIndirectCount = v12.drawIndirectCount;
    d.draw_indirect_count = v12.drawIndirectCount;
  }
  std::vector<const char*> exts;
  if (o.swapchain) exts.push_back(VK_KHR_SWAPCHAIN_EXTENSION_NAME);
  if (has_mesh && ms.taskShader && ms.meshShader) {
    v12_on.pNext = &ms_on;
    ms_on.taskShader = ms_on.meshShader = VK_TRUE;
    ms_on.multiviewMeshShader = ms.multiviewMeshShader;
    d.mesh_shader = true;
    d.mesh_shader_multiview = ms.multiviewMeshShader && mv.multiview;
    exts.push_back(VK_EXT_MESH_SHADER_EXTENSION_NAME);
  }
  VkDeviceCreateInfo dci{VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO};
  dci.pNext = &f2_on;
  dci.queueCreateInfoCount = 1;
  dci.pQueueCreateInfos = &qci;
  dci.enabledExtensionCount = uint32_t(exts.size());
  dci.ppEnabledExtensionNames = exts.data();
  dci.pEnabledFeatures = nullptr;
  r = vkCreateDevice(d.physical, &dci, nullptr, &d.device);
  if (r != VK_SUCCESS) {
    destroy_device(d);
    return error(ErrorCode::kUnsupported, std::string("vkCreateDevice: ") + result_name(r));
  }
  vkGetDeviceQueue(d.device, d.queue_family, 0, &d.queue);
  d.sparse_enabled = sparse;
  return d;
}

void destroy_device(Device& d) {
  if (d.device) vkDestroyDevice(d.device, nullptr);
  if (d.instance) vkDestroyInstance(d.instance, nullptr);
  d = Device{};
}

}  // namespace sokudo::vk
