// Replays fuzz inputs without libFuzzer: `fuzz_X FILE|DIR...` runs LLVMFuzzerTestOneInput over
// every file (directories: their files, sorted by name). Linked into each fuzz target in builds
// without SOKUDO_FUZZ, so the seed corpora and every crash reproducer committed beside them run
// as ordinary tests under the normal compiler (and under ASan+UBSan with SOKUDO_SANITIZE).
// Memory is bounded as libFuzzer bounds it (-rss_limit_mb=2048 by default): after each input the
// process's peak RSS is checked, and the first input that takes it past the limit fails the run
// (SOKUDO_FUZZ_RSS_LIMIT_MB overrides 2048), so an oom-* reproducer fails if its fix regresses.
// Sanitizer builds also cap single allocations (max_allocation_size_mb, tests/fuzz/CMakeLists.txt).
#include <sys/resource.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "tests/fuzz/fuzz_support.h"

int main(int argc, char** argv) {
  std::vector<std::string> files;
  for (int i = 1; i < argc; ++i) {
    std::error_code ec;
    if (std::filesystem::is_directory(argv[i], ec)) {
      std::vector<std::string> in_dir;
      for (const auto& e : std::filesystem::directory_iterator(argv[i])) {
        if (e.is_regular_file()) in_dir.push_back(e.path().string());
      }
      std::sort(in_dir.begin(), in_dir.end());
      files.insert(files.end(), in_dir.begin(), in_dir.end());
    } else {
      files.push_back(argv[i]);
    }
  }
  if (files.empty()) {
    std::fprintf(stderr, "usage: %s FILE|DIR...  (no input files found)\n", argv[0]);
    return 2;
  }
  const char* env = std::getenv("SOKUDO_FUZZ_RSS_LIMIT_MB");
  const long limit_mb = env && std::atol(env) > 0 ? std::atol(env) : 2048;
  for (const auto& f : files) {
    std::ifstream in(f, std::ios::binary);
    if (!in) {
      std::fprintf(stderr, "%s: cannot read\n", f.c_str());
      return 2;
    }
    const std::vector<unsigned char> data{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
    LLVMFuzzerTestOneInput(data.data(), data.size());
    rusage u{};
    getrusage(RUSAGE_SELF, &u);
    const long peak_mb = u.ru_maxrss / 1024;
    if (peak_mb > limit_mb) {
      std::fprintf(stderr,
                   "%s: peak RSS reached %ld MB, over the %ld MB limit (out of memory, as libFuzzer reports it)\n",
                   f.c_str(), peak_mb, limit_mb);
      return 1;
    }
  }
  std::printf("replayed %zu input%s\n", files.size(), files.size() == 1 ? "" : "s");
  return 0;
}
