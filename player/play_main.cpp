// sokudo-play: entry point. Parses the command line, then runs the headless or the window
// presenter. Exit codes (formats/archive/exit_codes.h): 0 ok, 1 usage, 2 input (archive),
// 3 missing device feature, 4 output, 5 Vulkan failure, 6 headless frame never complete.
#include <cstdio>

#include "formats/archive/exit_codes.h"

#include "player/play_options.h"
#include "player/presenter_headless.h"
#include "player/presenter_window.h"
#include "player/renderer_registry.h"
#include "player/vk_check.h"

int main(int argc, char** argv) {
  const auto start = sokudo::PlayerSession::Clock::now();
  sokudo::PlayOptions o;
  if (int rc = sokudo::parse_play_options(argc, argv, o); rc >= 0) return rc;
  try {
    if (o.list_renderers) {
      sokudo::vk::DeviceOptions d;
      d.sparse = true;
      auto dev = sokudo::vk::create_device(d);
      if (!dev) {
        std::fprintf(stderr, "sokudo-play: %s\n", dev.status().to_string().c_str());
        return sokudo::kExitNoDevice;
      }
      std::fputs(sokudo::describe_renderers(dev.value()).c_str(), stdout);
      sokudo::vk::destroy_device(dev.value());
      return sokudo::kExitOk;
    }
    if (o.headless_mode) return sokudo::run_headless(o.settings, o.headless, start);
    return sokudo::run_window(o.settings, start);
  } catch (const sokudo::vk::VulkanError& e) {
    std::fprintf(stderr, "sokudo-play: Vulkan: %s\n", e.what());
    if (e.result == VK_ERROR_OUT_OF_DEVICE_MEMORY || e.result == VK_ERROR_OUT_OF_HOST_MEMORY) {
      std::fprintf(stderr, "sokudo-play: out of GPU memory; try a smaller --budget or --size\n");
    } else if (e.result == VK_ERROR_DEVICE_LOST) {
      std::fprintf(stderr, "sokudo-play: the GPU device was lost (driver reset, hang or removal); stopping\n");
    }
    return sokudo::kExitInternal;
  }
}
