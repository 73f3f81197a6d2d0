// The high-water mark of this process's own memory (VmHWM from /proc/self/status): the CLI's
// summaries and the benchmark programs' JSON (tests/bench, header only: the peers link no sokudo
// code). Not getrusage's ru_maxrss: Linux carries that across execve, so a process started by a
// large parent (a Python benchmark script) would report the parent's size.
#pragma once

#include <sys/resource.h>

#include <cstdint>
#include <cstdio>

inline uint64_t process_peak_rss_bytes() {
  if (std::FILE* f = std::fopen("/proc/self/status", "r")) {
    char line[256];
    unsigned long long kib = 0;
    bool found = false;
    while (!found && std::fgets(line, sizeof line, f)) found = std::sscanf(line, "VmHWM: %llu kB", &kib) == 1;
    std::fclose(f);
    if (found) return uint64_t(kib) * 1024;
  }
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return uint64_t(u.ru_maxrss) * 1024;
}
