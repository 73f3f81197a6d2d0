// Finding and loading libsokudo_vdb.so (formats/io/vdb_module.h), and the forwarders the
// reader registry and the extract writers call.
#include "formats/io/vdb_module.h"

#include <dlfcn.h>
#include <unistd.h>

#include <climits>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <string>
#include <vector>

namespace sokudo {

namespace {

constexpr const char* kModuleName = "libsokudo_vdb.so";

std::string executable_dir() {
  char buf[PATH_MAX];
  const ssize_t n = ::readlink("/proc/self/exe", buf, sizeof buf - 1);
  if (n <= 0) return {};
  const std::string exe(buf, size_t(n));
  return exe.substr(0, exe.rfind('/') + 1);
}

// Where the module is looked for, in order; $SOKUDO_VDB_MODULE, when set, alone.
std::vector<std::string> candidates() {
  if (const char* env = std::getenv("SOKUDO_VDB_MODULE"); env && *env) return {env};
  std::vector<std::string> out;
  if (const std::string dir = executable_dir(); !dir.empty()) out.push_back(dir + kModuleName);
#ifdef SOKUDO_VDB_MODULE_BUILT
  out.push_back(SOKUDO_VDB_MODULE_BUILT);
#endif
  return out;
}

struct Loaded {
  const VdbModuleApi* api = nullptr;
  std::string why;  // when api is null: every place tried and what each said
};

Loaded load() {
  Loaded l;
  for (const std::string& path : candidates()) {
    void* h = ::dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);  // never closed: its readers live on
    if (!h) {
      l.why += std::string("\n  ") + ::dlerror();
      continue;
    }
    auto entry = reinterpret_cast<const VdbModuleApi* (*)()>(::dlsym(h, "sokudo_vdb_module"));
    const VdbModuleApi* api = entry ? entry() : nullptr;
    if (api && api->abi == VdbModuleAbi{}) {
      l.api = api;
      return l;
    }
    l.why += "\n  " + path + ": " + (api ? "built from another version of sokudo" : "no sokudo_vdb_module entry");
    ::dlclose(h);
  }
  return l;
}

Result<const VdbModuleApi*> module_for(const std::string& file) {
  static std::once_flag once;
  static Loaded loaded;
  std::call_once(once, [] { loaded = load(); });
  if (loaded.api) return loaded.api;
  return error(ErrorCode::kUnsupported,
               file + ": OpenVDB support (" + kModuleName +
                   ") cannot be loaded; set SOKUDO_VDB_MODULE to its path. Tried:" + loaded.why);
}

}  // namespace

bool probe_vdb(const unsigned char* head, size_t n) {
  // io::File magic: the 64-bit little-endian integer 0x56444220 ("VDB " in the low word).
  static const unsigned char magic[8] = {0x20, 0x42, 0x44, 0x56, 0, 0, 0, 0};
  return n >= 8 && std::memcmp(head, magic, 8) == 0;
}

Result<std::unique_ptr<VolumeReader>> open_vdb_volume(const PathList& paths, const ReaderOptions& options) {
  auto m = module_for(paths.empty() ? std::string("OpenVDB input") : paths[0]);
  if (!m) return m.status();
  return (*m)->open_volume(paths, options);
}

Status write_vdb_volume(const VolumeWriteRequest& request) {
  auto m = module_for(request.path);
  if (!m) return m.status();
  return (*m)->write_volume(request);
}

}  // namespace sokudo
