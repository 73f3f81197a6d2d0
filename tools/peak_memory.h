// Memory figures: the machine's physical memory, and the high-water mark of this process's own
// memory (VmHWM from /proc/self/status) for the CLI's summaries and the benchmark programs' JSON
// (tests/bench, header only: the peers link no sokudo code). Not getrusage's ru_maxrss: Linux
// carries that across execve, so a process started by a large parent (a Python benchmark
// script) would report the parent's size.
#pragma once

#include <sys/resource.h>
#include <unistd.h>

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

// The machine's physical memory in bytes, 0 when the system does not say.
inline uint64_t physical_memory_bytes() {
  const long pages = sysconf(_SC_PHYS_PAGES), page = sysconf(_SC_PAGESIZE);
  return pages > 0 && page > 0 ? uint64_t(pages) * uint64_t(page) : 0;
}
