// bench_core_scaling: what running on every core costs this machine, the ceiling of any thread
// speedup here. Each kind of work is timed on one thread and then on N threads at once, each
// thread doing the same amount (so perfect scaling is the same time, a speedup of N):
//   alu     a multiply-add chain in registers (no memory traffic)
//   stream  memcpy of 256 MiB buffers, 8 passes per thread (memory bandwidth)
//   touch   writing fresh pages of a 512 MiB allocation (the kernel's page zeroing and faults)
// Prints a Markdown table: seconds on 1 and N threads, and the speedup N * t1 / tN. Best of 3.
//   bench_core_scaling [THREADS]
#include <sys/mman.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <thread>
#include <vector>

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

volatile uint64_t g_sink = 0;

void alu() {
  uint64_t x = 1;
  for (uint64_t i = 0; i < 1000000000ull; ++i) x = x * 6364136223846793005ull + 1442695040888963407ull;
  g_sink = g_sink + x;
}

void stream() {
  const size_t n = size_t(256) << 20;
  std::vector<unsigned char> a(n, 1), b(n, 0);
  for (int pass = 0; pass < 8; ++pass) {
    a[size_t(pass)] = uint8_t(pass);
    std::memcpy(b.data(), a.data(), n);
  }
  g_sink = g_sink + b[n / 2];
}

void touch() {
  const size_t n = size_t(512) << 20;
  void* p = mmap(nullptr, n, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (p == MAP_FAILED) std::abort();
  for (size_t i = 0; i < n; i += 4096) static_cast<unsigned char*>(p)[i] = 1;
  munmap(p, n);
}

double timed(void (*work)(), unsigned threads) {
  double best = 1e30;
  for (int rep = 0; rep < 3; ++rep) {
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<std::thread> pool;
    for (unsigned i = 0; i < threads; ++i) pool.emplace_back(work);
    for (auto& t : pool) t.join();
    best = std::min(best, seconds_since(t0));
  }
  return best;
}

}  // namespace

int main(int argc, char** argv) {
  const unsigned n = argc > 1 ? unsigned(std::atoi(argv[1])) : std::max(1u, std::thread::hardware_concurrency());
  std::printf("| work | 1 thread s | %u threads s | speedup (ideal %u) |\n|---|---:|---:|---:|\n", n, n);
  const struct {
    const char* name;
    void (*fn)();
  } kinds[] = {{"alu: a multiply-add chain in registers", alu},
               {"stream: memcpy of 256 MiB buffers", stream},
               {"touch: first writes to fresh pages (kernel page zeroing)", touch}};
  for (const auto& k : kinds) {
    const double t1 = timed(k.fn, 1), tn = timed(k.fn, n);
    std::printf("| %s | %.3f | %.3f | %.2fx |\n", k.name, t1, tn, n * t1 / tn);
  }
  return 0;
}
