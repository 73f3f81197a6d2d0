// Sets the player tests' environment (SOKUDO_PLAY, SOKUDO_PYTHON, SOKUDO_TEST_SCRIPTS, ...) from
// the compile definition SOKUDO_PLAYER_TEST_ENV ("A=x|B=y") where ctest did not set it.
// SOKUDO_PLAYER_PRELOAD (sanitizer builds only) is a library preloaded into every child process.
// Also the helpers every player test uses: play() runs the built sokudo-play, read_json() its stats.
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
  // Sanitizer builds (tests/CMakeLists.txt): the Vulkan driver is preloaded into the processes
  // the tests start so player/lsan.supp can name its leaks; ASan must then accept not being
  // first in the library list.
  if (const char* preload = std::getenv("SOKUDO_PLAYER_PRELOAD"); preload && *preload) {
    const char* ld = std::getenv("LD_PRELOAD");
    setenv("LD_PRELOAD", (std::string(preload) + (ld && *ld ? std::string(":") + ld : std::string())).c_str(), 1);
    const char* asan = std::getenv("ASAN_OPTIONS");
    setenv("ASAN_OPTIONS", ((asan && *asan ? std::string(asan) + ":" : std::string()) + "verify_asan_link_order=0").c_str(), 1);
  }
#endif
  return true;
}
inline const bool kPlayerTestEnvApplied = apply_player_test_env();

// Runs sokudo-play (SOKUDO_PLAY) with args; `fault` sets SOKUDO_PLAY_FAULT for that run only.
inline RunResult play(const std::vector<std::string>& args, const std::string& fault = "") {
  std::string cmd = shell_quote(env_or("SOKUDO_PLAY", "sokudo-play"));
  if (!fault.empty()) cmd = "SOKUDO_PLAY_FAULT=" + shell_quote(fault) + " " + cmd;
  for (const auto& a : args) cmd += " " + shell_quote(a);
  return run_command(cmd);
}

inline nlohmann::json read_json(const std::string& path) {
  std::ifstream f(path);
  return nlohmann::json::parse(f);
}

}  // namespace sokudo::test
