#include "player/vk_device.h"

#include <cstdio>
#include <cstring>

#include "player/vk_check.h"
#include "player/vk_pipeline_cache.h"

namespace sokudo::vk {

const char* result_name(VkResult r) {
  // One case per name, listed densely.
  // clang-format off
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
  // clang-format on
}

void fail(const char* call, VkResult r, const char* file, int line) {
  throw VulkanError(std::string(call) + " failed: " + result_name(r) + " (" + std::to_string(int(r)) + ") at " + file +
                        ":" + std::to_string(line),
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

namespace {

// The Vulkan 1.1+ feature structs vkCreateDevice reads through pNext. Each starts zeroed with its
// sType; they point at one another once chained, so the set is built in place and never copied.
struct FeatureChain {
  VkPhysicalDeviceFeatures2 f2{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_FEATURES_2};
  VkPhysicalDeviceMultiviewFeatures mv{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_MULTIVIEW_FEATURES};
  VkPhysicalDeviceVulkan12Features v12{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_VULKAN_1_2_FEATURES};
  VkPhysicalDeviceMeshShaderFeaturesEXT ms{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_MESH_SHADER_FEATURES_EXT};

  FeatureChain() = default;
  FeatureChain(const FeatureChain&) = delete;
  FeatureChain& operator=(const FeatureChain&) = delete;
};

}  // namespace

// The instance, with the extensions asked for and, under --validation, the Khronos validation
// layer when it is installed (a note on stderr and none when not).
static VkResult create_instance(const DeviceOptions& o, VkInstance* instance) {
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
    std::fprintf(stderr,
                 "sokudo-play: --validation: %s is not installed (Debian: vulkan-validationlayers); "
                 "running without it\n",
                 validation);
  }
  return vkCreateInstance(&ici, nullptr, instance);
}

// A graphics+compute family, preferring one that can also bind sparse memory; -1 when there is
// none. qs receives the device's queue families.
static int queue_family(VkPhysicalDevice p, std::vector<VkQueueFamilyProperties>& qs) {
  uint32_t qn = 0;
  vkGetPhysicalDeviceQueueFamilyProperties(p, &qn, nullptr);
  qs.resize(qn);
  vkGetPhysicalDeviceQueueFamilyProperties(p, &qn, qs.data());
  int family = -1;
  for (uint32_t i = 0; i < qn; ++i) {
    const bool ok = (qs[i].queueFlags & VK_QUEUE_COMPUTE_BIT) && (qs[i].queueFlags & VK_QUEUE_GRAPHICS_BIT);
    if (!ok) continue;
    if (family < 0 || (qs[i].queueFlags & VK_QUEUE_SPARSE_BINDING_BIT)) family = int(i);
    if (qs[i].queueFlags & VK_QUEUE_SPARSE_BINDING_BIT) break;
  }
  return family;
}

// Picks the physical device (discrete over integrated over the rest, the first of equals) and
// its queue family into d; d.physical stays null when none is usable. Returns each rejected
// device with its reason, one "\n  name: why" line apiece.
static std::string choose_physical_device(Device& d) {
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
    std::vector<VkQueueFamilyProperties> qs;
    const int family = queue_family(p, qs);
    std::string why;
    if (family < 0) why = "no graphics+compute queue";
    if (!why.empty()) {
      rejected += std::string("\n  ") + props.deviceName + ": " + why;
      continue;
    }
    int score = props.deviceType == VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU     ? 3
                : props.deviceType == VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU ? 2
                                                                             : 1;
    if (score > best_score) {
      best_score = score;
      d.physical = p;
      d.props = props;
      d.features = feats;
      d.queue_family = uint32_t(family);
      d.queue_sparse = (qs[uint32_t(family)].queueFlags & VK_QUEUE_SPARSE_BINDING_BIT) != 0;
    }
  }
  return rejected;
}

// The Vulkan 1.0 features to enable: sparse binding and residency when `sparse`, and what the
// mesh paths' indirect draws (first instance = meshlet index) and shader stores use, where
// supported. Records in d whether multi-draw indirect is usable.
static VkPhysicalDeviceFeatures core_features(Device& d, bool sparse) {
  VkPhysicalDeviceFeatures enable{};
  if (sparse) {
    enable.sparseBinding = VK_TRUE;
    enable.sparseResidencyImage3D = VK_TRUE;
    enable.shaderResourceResidency = d.features.shaderResourceResidency;
  }
  d.multi_draw_indirect = d.features.multiDrawIndirect && d.features.drawIndirectFirstInstance;
  enable.multiDrawIndirect = d.features.multiDrawIndirect;
  enable.drawIndirectFirstInstance = d.features.drawIndirectFirstInstance;
  enable.fragmentStoresAndAtomics = d.features.fragmentStoresAndAtomics;
  enable.vertexPipelineStoresAndAtomics = d.features.vertexPipelineStoresAndAtomics;
  return enable;
}

// The driver's own name and version, for reports (VkPhysicalDeviceDriverProperties: Vulkan 1.2+).
static std::string driver_name(VkPhysicalDevice p) {
  VkPhysicalDeviceDriverProperties drv{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_DRIVER_PROPERTIES};
  VkPhysicalDeviceProperties2 p2{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_PROPERTIES_2};
  p2.pNext = &drv;
  vkGetPhysicalDeviceProperties2(p, &p2);
  return std::string(drv.driverName) + " " + drv.driverInfo;
}

static std::vector<VkExtensionProperties> device_extensions(VkPhysicalDevice p) {
  uint32_t ne = 0;
  vkEnumerateDeviceExtensionProperties(p, nullptr, &ne, nullptr);
  std::vector<VkExtensionProperties> dev_exts(ne);
  vkEnumerateDeviceExtensionProperties(p, nullptr, &ne, dev_exts.data());
  return dev_exts;
}

static bool has_extension(const std::vector<VkExtensionProperties>& dev_exts, const char* name) {
  for (auto& e : dev_exts)
    if (std::strcmp(e.extensionName, name) == 0) return true;
  return false;
}

// Asks the device for its multiview, Vulkan 1.2 and mesh shader features (each struct only where
// it can exist), then chains into `on` exactly the ones used, recording them in d; the mesh shader
// extension joins exts when task and mesh shaders are both there. on.f2.features is left alone.
static void enable_optional_features(Device& d, FeatureChain& on, std::vector<const char*>& exts) {
  const std::vector<VkExtensionProperties> dev_exts = device_extensions(d.physical);
  FeatureChain has;
  const bool is12 = d.api_version >= VK_API_VERSION_1_2;
  const bool has_mesh = is12 && has_extension(dev_exts, VK_EXT_MESH_SHADER_EXTENSION_NAME);
  has.f2.pNext = &has.mv;
  if (is12) has.mv.pNext = &has.v12;
  if (has_mesh) has.v12.pNext = &has.ms;
  vkGetPhysicalDeviceFeatures2(d.physical, &has.f2);
  // Enable exactly what is used, where present.
  on.f2.pNext = &on.mv;
  on.mv.multiview = has.mv.multiview;
  d.multiview = has.mv.multiview;
  if (is12) {
    on.mv.pNext = &on.v12;
    on.v12.drawIndirectCount = has.v12.drawIndirectCount;
    d.draw_indirect_count = has.v12.drawIndirectCount;
  }
  if (has_mesh && has.ms.taskShader && has.ms.meshShader) {
    on.v12.pNext = &on.ms;
    on.ms.taskShader = on.ms.meshShader = VK_TRUE;
    on.ms.multiviewMeshShader = has.ms.multiviewMeshShader;
    d.mesh_shader = true;
    d.mesh_shader_multiview = has.ms.multiviewMeshShader && has.mv.multiview;
    exts.push_back(VK_EXT_MESH_SHADER_EXTENSION_NAME);
  }
}

Result<Device> create_device(const DeviceOptions& o) {
  Device d;
  VkResult r = create_instance(o, &d.instance);
  if (r != VK_SUCCESS) return error(ErrorCode::kUnsupported, std::string("vkCreateInstance: ") + result_name(r));

  const std::string rejected = choose_physical_device(d);
  if (!d.physical) {
    destroy_device(d);
    return error(ErrorCode::kUnsupported,
                 "no usable Vulkan device" + (rejected.empty() ? std::string(" (none found)") : rejected));
  }
  vkGetPhysicalDeviceMemoryProperties(d.physical, &d.memory);

  float prio = 1.0f;
  VkDeviceQueueCreateInfo qci{VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO};
  qci.queueFamilyIndex = d.queue_family;
  qci.queueCount = 1;
  qci.pQueuePriorities = &prio;
  const bool sparse = o.sparse && d.features.sparseBinding && d.features.sparseResidencyImage3D && d.queue_sparse;
  FeatureChain on;
  on.f2.features = core_features(d, sparse);
  d.api_version = d.props.apiVersion;
  if (d.api_version >= VK_API_VERSION_1_2) d.driver = driver_name(d.physical);
  std::vector<const char*> exts;
  if (o.swapchain) exts.push_back(VK_KHR_SWAPCHAIN_EXTENSION_NAME);
  enable_optional_features(d, on, exts);
  VkDeviceCreateInfo dci{VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO};
  dci.pNext = &on.f2;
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
  open_pipeline_cache(d, o.pipeline_cache_dir);
  return d;
}

void destroy_device(Device& d) {
  if (d.device) close_pipeline_cache(d);
  if (d.device) vkDestroyDevice(d.device, nullptr);
  if (d.instance) vkDestroyInstance(d.instance, nullptr);
  d = Device{};
}

}  // namespace sokudo::vk
