#include "player/vk_pipeline_cache.h"

#include <stdlib.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include "player/vk_check.h"

namespace sokudo::vk {

namespace {

constexpr char kMagic[8] = {'S', 'O', 'K', 'P', 'I', 'P', 'E', '1'};
constexpr size_t kWrapBytes = 24;          // magic, payload size, FNV-1a 64 of the payload
constexpr size_t kVulkanHeaderBytes = 32;  // VkPipelineCacheHeaderVersionOne

uint64_t fnv1a64(const uint8_t* p, size_t n) {
  uint64_t h = 0xcbf29ce484222325ull;
  for (size_t i = 0; i < n; ++i) h = (h ^ p[i]) * 0x100000001b3ull;
  return h;
}

uint32_t load_u32(const uint8_t* p) {
  uint32_t v;
  std::memcpy(&v, p, 4);
  return v;
}

constexpr uint64_t kMaxFileBytes = 256ull << 20;  // larger is not a cache this program wrote

// The file's bytes; false when it is missing, not a regular file, too large or unreadable (a
// directory in its place or an I/O error must not end the session).
bool read_whole_file(const std::string& path, std::vector<uint8_t>* out) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) return false;
  const uint64_t size = std::filesystem::file_size(path, ec);
  if (ec || size > kMaxFileBytes) return false;
  FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) return false;
  out->resize(size_t(size));
  const bool ok = std::fread(out->data(), 1, out->size(), f) == out->size() && std::fgetc(f) == EOF;
  std::fclose(f);
  return ok;
}

// Writes `bytes` next to `path`, then renames it into place. Returns "" or the reason.
std::string write_atomically(const std::string& path, const std::vector<uint8_t>& bytes) {
  std::error_code ec;
  std::filesystem::create_directories(std::filesystem::path(path).parent_path(), ec);
  if (ec) return "cannot create its directory: " + ec.message();
  // A unique name next to the file (mkstemp), so concurrent writers never share one.
  std::string tmp = path + ".tmp.XXXXXX";
  const int fd = mkstemp(tmp.data());
  if (fd < 0) return "cannot create a temporary file next to it";
  size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = write(fd, bytes.data() + done, bytes.size() - done);
    if (n <= 0) break;
    done += size_t(n);
  }
  if (close(fd) != 0 || done != bytes.size()) {
    std::filesystem::remove(tmp, ec);
    return "cannot write " + tmp;
  }
  std::filesystem::rename(tmp, path, ec);
  if (!ec) return "";
  std::filesystem::remove(tmp, ec);
  return "cannot rename into place";
}

std::string hex(const uint8_t* p, size_t n) {
  std::string s;
  char b[3];
  for (size_t i = 0; i < n; ++i) std::snprintf(b, sizeof b, "%02x", p[i]), s += b;
  return s;
}

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

std::string pipeline_cache_dir(const char* xdg_cache_home, const char* home) {
  // XDG Base Directory: a relative XDG_CACHE_HOME is invalid and ignored.
  if (xdg_cache_home && xdg_cache_home[0] == '/') return std::string(xdg_cache_home) + "/sokudo";
  if (home && *home) return std::string(home) + "/.cache/sokudo";
  return "";
}

std::string pipeline_cache_file_name(const VkPhysicalDeviceProperties& props) {
  char b[64];
  std::snprintf(b, sizeof b, "pipelines-%04x-%04x-%08x-", props.vendorID, props.deviceID, props.driverVersion);
  return b + hex(props.pipelineCacheUUID, VK_UUID_SIZE) + ".bin";
}

std::vector<uint8_t> wrap_pipeline_cache(const std::vector<uint8_t>& payload) {
  std::vector<uint8_t> out(kWrapBytes + payload.size());
  const uint64_t size = payload.size(), hash = fnv1a64(payload.data(), payload.size());
  std::memcpy(out.data(), kMagic, 8);
  std::memcpy(out.data() + 8, &size, 8);
  std::memcpy(out.data() + 16, &hash, 8);
  if (!payload.empty()) std::memcpy(out.data() + kWrapBytes, payload.data(), payload.size());
  return out;
}

bool unwrap_pipeline_cache(const std::vector<uint8_t>& file, const VkPhysicalDeviceProperties& props,
                           std::vector<uint8_t>* payload, std::string* why) {
  uint64_t size = 0, hash = 0;
  if (file.size() >= kWrapBytes) std::memcpy(&size, file.data() + 8, 8), std::memcpy(&hash, file.data() + 16, 8);
  if (file.size() < kWrapBytes || std::memcmp(file.data(), kMagic, 8) != 0) return *why = "not a sokudo cache", false;
  if (size != file.size() - kWrapBytes) return *why = "truncated or padded", false;
  const uint8_t* p = file.data() + kWrapBytes;
  if (fnv1a64(p, size_t(size)) != hash) return *why = "checksum mismatch", false;
  // The driver's own header (Vulkan spec, VkPipelineCacheHeaderVersionOne), checked here so that
  // a driver never parses a cache another device or build wrote.
  if (size < kVulkanHeaderBytes || load_u32(p) < kVulkanHeaderBytes || load_u32(p) > size)
    return *why = "no Vulkan cache header", false;
  if (load_u32(p + 4) != VK_PIPELINE_CACHE_HEADER_VERSION_ONE) return *why = "unknown header version", false;
  if (load_u32(p + 8) != props.vendorID || load_u32(p + 12) != props.deviceID ||
      std::memcmp(p + 16, props.pipelineCacheUUID, VK_UUID_SIZE) != 0)
    return *why = "written by another device or driver", false;
  payload->assign(p, p + size);
  return true;
}

void open_pipeline_cache(Device& d, const std::string& dir) {
  PipelineCacheState& pc = d.pipelines;
  std::vector<uint8_t> seed;
  pc.state = "memory";
  if (!dir.empty()) {
    pc.path = dir + "/" + pipeline_cache_file_name(d.props);
    std::vector<uint8_t> file;
    std::string why;
    if (!read_whole_file(pc.path, &file))
      pc.state = "new";
    else if (unwrap_pipeline_cache(file, d.props, &seed, &why))
      pc.state = "loaded";
    else
      pc.state = "rejected: " + why;
  }
  VkPipelineCacheCreateInfo ci{VK_STRUCTURE_TYPE_PIPELINE_CACHE_CREATE_INFO};
  ci.initialDataSize = seed.size();
  ci.pInitialData = seed.data();
  VkResult r = vkCreatePipelineCache(d.device, &ci, nullptr, &pc.handle);
  if (r != VK_SUCCESS && !seed.empty()) {
    pc.state = "rejected: the driver refused it";
    seed.clear();
    ci.initialDataSize = 0;
    r = vkCreatePipelineCache(d.device, &ci, nullptr, &pc.handle);
  }
  if (r != VK_SUCCESS) {  // no cache at all: pipelines are still created, only not kept
    pc.handle = VK_NULL_HANDLE;
    pc.path.clear();
    pc.state = std::string("off: vkCreatePipelineCache: ") + result_name(r);
  }
  pc.loaded_bytes = seed.size();
}

void close_pipeline_cache(Device& d) {
  PipelineCacheState& pc = d.pipelines;
  if (!pc.handle) return;
  size_t size = 0;
  std::vector<uint8_t> data;
  // Nothing new without a pipeline created; a loaded cache is rewritten only when it grew.
  if (!pc.path.empty() && pc.created > 0 && vkGetPipelineCacheData(d.device, pc.handle, &size, nullptr) == VK_SUCCESS &&
      (pc.state != "loaded" || size > pc.loaded_bytes)) {
    data.resize(size);
    if (vkGetPipelineCacheData(d.device, pc.handle, &size, data.data()) != VK_SUCCESS) data.clear();
    data.resize(std::min(size, data.size()));
  }
  if (!data.empty())
    if (std::string err = write_atomically(pc.path, wrap_pipeline_cache(data)); !err.empty())
      std::fprintf(stderr, "sokudo-play: pipeline cache not saved (%s): %s\n", pc.path.c_str(), err.c_str());
  vkDestroyPipelineCache(d.device, pc.handle, nullptr);
  pc.handle = VK_NULL_HANDLE;
}

// One pipeline created since t0: counted and timed.
static VkPipeline counted(const Device& d, std::chrono::steady_clock::time_point t0, VkPipeline p) {
  d.pipelines.create_ms += ms_since(t0);
  d.pipelines.created += 1;
  return p;
}

VkPipeline create_compute_pipeline_cached(const Device& d, const VkComputePipelineCreateInfo& ci) {
  const auto t0 = std::chrono::steady_clock::now();
  VkPipeline p;
  VK_CHECK(vkCreateComputePipelines(d.device, d.pipelines.handle, 1, &ci, nullptr, &p));
  return counted(d, t0, p);
}

VkPipeline create_graphics_pipeline_cached(const Device& d, const VkGraphicsPipelineCreateInfo& ci) {
  const auto t0 = std::chrono::steady_clock::now();
  VkPipeline p;
  VK_CHECK(vkCreateGraphicsPipelines(d.device, d.pipelines.handle, 1, &ci, nullptr, &p));
  return counted(d, t0, p);
}

}  // namespace sokudo::vk
