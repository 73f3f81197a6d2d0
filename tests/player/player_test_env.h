// Sets the player tests' environment (SOKUDO_PLAY, SOKUDO_PYTHON, SOKUDO_TEST_SCRIPTS, ...) from
// the compile definition SOKUDO_PLAYER_TEST_ENV ("A=x|B=y") where ctest did not set it.
// SOKUDO_PLAYER_PRELOAD (sanitizer builds only) is a library preloaded into every child process.
// Also the helpers every player test uses: play() runs the built sokudo-play on the suite's
// Vulkan driver (play_on() on a named one), read_json() its stats.
#pragma once

#include <nlohmann/json.hpp>

#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

#include "tests/support/test_support.h"

namespace sokudo::test {

inline bool apply_player_test_env() {
#ifdef SOKUDO_PLAYER_TEST_ENV
  std::string all = SOKUDO_PLAYER_TEST_ENV;
  size_t pos = 0;
  while (pos <= all.size()) {
    size_t end = all.find('|', pos);
    if (end == std::string::npos) end = all.size();
    const std::string kv = all.substr(pos, end - pos);
    if (auto eq = kv.find('='); eq != std::string::npos) setenv(kv.substr(0, eq).c_str(), kv.substr(eq + 1).c_str(), 0);
    pos = end + 1;
  }
  // Sanitizer builds: the Vulkan driver is preloaded into sokudo-play (driver_env) so
  // player/lsan.supp can name its leaks; ASan must then accept not being first in the list.
  if (const char* preload = std::getenv("SOKUDO_PLAYER_PRELOAD"); preload && *preload) {
    const char* asan = std::getenv("ASAN_OPTIONS");
    setenv("ASAN_OPTIONS", ((asan && *asan ? std::string(asan) + ":" : std::string()) + "verify_asan_link_order=0").c_str(), 1);
  }
#endif
  return true;
}
inline const bool kPlayerTestEnvApplied = apply_player_test_env();

// The Vulkan drivers the player tests run on: the system's (Debian 12: Mesa 22.3 lavapipe, no
// sparse binding, no mesh shaders) and Mesa 25.0's lavapipe, which scripts/setup-mesa25 unpacks
// into SOKUDO_MESA25_PREFIX (sparse residency and VK_EXT_mesh_shader), used without touching
// the system's driver. ctest runs every player suite on both: the copies named mesa25.* set
// SOKUDO_VK_DRIVER=mesa25, which makes it the suite's driver.
enum class Driver { kSystem, kMesa25 };

inline Driver suite_driver() { return env_or("SOKUDO_VK_DRIVER", "") == "mesa25" ? Driver::kMesa25 : Driver::kSystem; }

inline std::string mesa25_lib_dir() { return env_or("SOKUDO_MESA25_PREFIX", "") + "/usr/lib/x86_64-linux-gnu"; }

// Environment assignments that put `d` under a sokudo-play command line ("" for the system's
// driver outside sanitizer builds). A missing Mesa 25 prefix fails the calling test.
inline std::string driver_env(Driver d) {
  std::string preload = env_or("SOKUDO_PLAYER_PRELOAD", ""), env;
  if (d == Driver::kMesa25) {
    const std::string icd = env_or("SOKUDO_MESA25_PREFIX", "") + "/lvp_icd.json", lib = mesa25_lib_dir();
    if (!file_exists(icd) || !file_exists(lib + "/libvulkan_lvp.so"))
      ADD_FAILURE() << "Mesa 25 lavapipe missing (" << icd << "): run scripts/setup";
    // VK_DRIVER_FILES too: newer loaders prefer it to VK_ICD_FILENAMES when both are set.
    env = "VK_ICD_FILENAMES=" + shell_quote(icd) + " VK_DRIVER_FILES=" + shell_quote(icd) + " LD_LIBRARY_PATH=" +
          shell_quote(lib) + " ";
    if (!preload.empty()) preload = lib + "/libvulkan_lvp.so";
  }
  if (!preload.empty()) {
    const std::string ld = env_or("LD_PRELOAD", "");
    env += "LD_PRELOAD=" + shell_quote(preload + (ld.empty() ? "" : ":" + ld)) + " ";
  }
  return env;
}

// Runs sokudo-play (SOKUDO_PLAY) with args on driver `d`; `fault` sets SOKUDO_PLAY_FAULT for
// that run only.
inline RunResult play_on(Driver d, const std::vector<std::string>& args, const std::string& fault = "") {
  std::string cmd = driver_env(d) + shell_quote(env_or("SOKUDO_PLAY", "sokudo-play"));
  if (!fault.empty()) cmd = "SOKUDO_PLAY_FAULT=" + shell_quote(fault) + " " + cmd;
  for (const auto& a : args) cmd += " " + shell_quote(a);
  return run_command(cmd);
}

// The same on the suite's driver.
inline RunResult play(const std::vector<std::string>& args, const std::string& fault = "") {
  return play_on(suite_driver(), args, fault);
}

inline nlohmann::json read_json(const std::string& path) {
  std::ifstream f(path);
  return nlohmann::json::parse(f);
}

}  // namespace sokudo::test
