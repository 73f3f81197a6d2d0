/* Write-fault injection for tests: an LD_PRELOAD library that makes write(), pwrite(), fsync()
 * and fdatasync() on chosen files fail or write short, so tests can drive ENOSPC, EFBIG, EIO
 * and short writes through the real binary (tests/tools/test_write_faults.cpp).
 *
 * Controlled by environment variables (all optional):
 *   SOKUDO_FAULT_MATCH   only files whose path contains this string are affected
 *                        (default ".tmp.": the temporaries every sokudo writer publishes from)
 *   SOKUDO_FAULT_AFTER   bytes the matching files may receive in all; the write that crosses the
 *                        limit is cut short at it and later ones fail with SOKUDO_FAULT_ERRNO
 *   SOKUDO_FAULT_ERRNO   ENOSPC (default), EFBIG, EIO or EDQUOT
 *   SOKUDO_FAULT_SHORT   every matching write transfers at most this many bytes (no error)
 *   SOKUDO_FAULT_FSYNC   fsync / fdatasync of a matching file fails with this errno name
 * Calls that the C library makes internally (stdio's buffered writes) bypass the shim.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <limits.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/types.h>
#include <unistd.h>

static uint64_t g_written; /* bytes sent to matching files so far (all threads) */

static int errno_named(const char* s, int fallback) {
  if (!s || !*s) return fallback;
  if (!strcmp(s, "ENOSPC")) return ENOSPC;
  if (!strcmp(s, "EFBIG")) return EFBIG;
  if (!strcmp(s, "EIO")) return EIO;
  if (!strcmp(s, "EDQUOT")) return EDQUOT;
  return fallback;
}

static int matches(int fd) {
  const char* want = getenv("SOKUDO_FAULT_MATCH");
  if (!want) want = ".tmp.";
  char link[64], path[PATH_MAX];
  snprintf(link, sizeof link, "/proc/self/fd/%d", fd);
  const ssize_t n = readlink(link, path, sizeof path - 1);
  if (n <= 0) return 0;
  path[n] = 0;
  return strstr(path, want) != NULL;
}

/* How many of `count` bytes this write may transfer; 0 with errno set means fail. */
static size_t allowed(int fd, size_t count, int* fail) {
  *fail = 0;
  if (count == 0 || !matches(fd)) return count;
  const char* shortv = getenv("SOKUDO_FAULT_SHORT");
  if (shortv) {
    const size_t k = (size_t)strtoull(shortv, NULL, 10);
    if (k > 0 && count > k) count = k;
  }
  const char* after = getenv("SOKUDO_FAULT_AFTER");
  if (after) {
    const uint64_t limit = strtoull(after, NULL, 10);
    const uint64_t done = __atomic_load_n(&g_written, __ATOMIC_SEQ_CST);
    if (done >= limit) {
      *fail = errno_named(getenv("SOKUDO_FAULT_ERRNO"), ENOSPC);
      return 0;
    }
    if (count > limit - done) count = (size_t)(limit - done);
  }
  __atomic_add_fetch(&g_written, count, __ATOMIC_SEQ_CST);
  return count;
}

ssize_t write(int fd, const void* buf, size_t count) {
  static ssize_t (*next)(int, const void*, size_t);
  if (!next) next = (ssize_t(*)(int, const void*, size_t))dlsym(RTLD_NEXT, "write");
  int fail;
  const size_t n = allowed(fd, count, &fail);
  if (fail) {
    errno = fail;
    return -1;
  }
  return next(fd, buf, n);
}

ssize_t pwrite(int fd, const void* buf, size_t count, off_t offset) {
  static ssize_t (*next)(int, const void*, size_t, off_t);
  if (!next) next = (ssize_t(*)(int, const void*, size_t, off_t))dlsym(RTLD_NEXT, "pwrite");
  int fail;
  const size_t n = allowed(fd, count, &fail);
  if (fail) {
    errno = fail;
    return -1;
  }
  return next(fd, buf, n, offset);
}

ssize_t pwrite64(int fd, const void* buf, size_t count, off_t offset) { return pwrite(fd, buf, count, offset); }

static int fsync_fault(int fd) {
  const char* e = getenv("SOKUDO_FAULT_FSYNC");
  if (e && *e && matches(fd)) {
    errno = errno_named(e, EIO);
    return -1;
  }
  return 0;
}

int fsync(int fd) {
  static int (*next)(int);
  if (!next) next = (int (*)(int))dlsym(RTLD_NEXT, "fsync");
  return fsync_fault(fd) ? -1 : next(fd);
}

int fdatasync(int fd) {
  static int (*next)(int);
  if (!next) next = (int (*)(int))dlsym(RTLD_NEXT, "fdatasync");
  return fsync_fault(fd) ? -1 : next(fd);
}
