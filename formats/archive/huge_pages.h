// HugePageAllocator: an allocator for the converter's large buffers (slabs, layers, the writer's
// tail) that maps them with transparent huge pages where the kernel offers them on request
// (madvise(MADV_HUGEPAGE); Debian's default THP mode is "madvise"). A fresh 4 KiB page costs a
// fault each on first touch, and these machines fault slowly: measured on a 1024^3 u16 volume
// (2 GiB), 2 MiB pages cut a raw -> u8 conversion from 2.5 to 1.9 s and system time by 3x.
// Blocks under kHugeBufferMin bytes come from the default allocator; where madvise is refused
// the mapping still works with normal pages.
#pragma once

#include <sys/mman.h>

#include <cstddef>
#include <memory>
#include <new>
#include <vector>

namespace sokudo {

#if defined(__SANITIZE_ADDRESS__)
#define SOKUDO_ASAN_BUILD 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define SOKUDO_ASAN_BUILD 1
#endif
#endif

// Under AddressSanitizer every block comes from the default allocator, so ASan keeps its
// redzones around the large buffers too.
#ifdef SOKUDO_ASAN_BUILD
inline constexpr size_t kHugeBufferMin = ~size_t(0);
#else
inline constexpr size_t kHugeBufferMin = size_t(4) << 20;
#endif

template <typename T>
struct HugePageAllocator {
  using value_type = T;
  HugePageAllocator() = default;
  template <typename U>
  HugePageAllocator(const HugePageAllocator<U>&) noexcept {}  // NOLINT: allocators convert implicitly

  T* allocate(size_t n) {
    const size_t bytes = n * sizeof(T);
    if (bytes < kHugeBufferMin) return std::allocator<T>().allocate(n);
    void* p = ::mmap(nullptr, bytes, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (p == MAP_FAILED) throw std::bad_alloc();
#ifdef MADV_HUGEPAGE
    ::madvise(p, bytes, MADV_HUGEPAGE);
#endif
    return static_cast<T*>(p);
  }
  void deallocate(T* p, size_t n) noexcept {
    const size_t bytes = n * sizeof(T);
    if (bytes < kHugeBufferMin) return std::allocator<T>().deallocate(p, n);
    ::munmap(p, bytes);
  }
  template <typename U>
  bool operator==(const HugePageAllocator<U>&) const noexcept {
    return true;
  }
  template <typename U>
  bool operator!=(const HugePageAllocator<U>&) const noexcept {
    return false;
  }
};

// A byte buffer whose large allocations use huge pages.
using PageBuffer = std::vector<unsigned char, HugePageAllocator<unsigned char>>;

}  // namespace sokudo
