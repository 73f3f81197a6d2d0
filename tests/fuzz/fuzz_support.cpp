#include "tests/fuzz/fuzz_support.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>

namespace sokudo::fuzz {

namespace {

struct Scratch {
  std::string dir;
  Scratch() {
    const char* base =
        access("/dev/shm", W_OK) == 0 ? "/dev/shm" : (std::getenv("TMPDIR") ? std::getenv("TMPDIR") : "/tmp");
    std::string tmpl = std::string(base) + "/sokudo-fuzz-XXXXXX";
    if (!mkdtemp(tmpl.data())) {
      std::perror("mkdtemp");
      std::abort();
    }
    dir = tmpl;
  }
  ~Scratch() {
    std::error_code ec;
    std::filesystem::remove_all(dir, ec);
  }
};

Scratch& scratch() {
  static Scratch s;
  return s;
}

}  // namespace

std::string write_scratch_n(int n, const void* data, size_t size, const std::string& suffix) {
  const std::string path = scratch().dir + "/input" + std::to_string(n) + suffix;
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0600);
  if (fd < 0) {
    std::perror(path.c_str());
    std::abort();
  }
  const auto* p = static_cast<const unsigned char*>(data);
  while (size > 0) {
    const ssize_t w = ::write(fd, p, size);
    if (w <= 0) {
      std::perror(path.c_str());
      std::abort();
    }
    p += w;
    size -= size_t(w);
  }
  ::close(fd);
  return path;
}

std::string write_scratch(const void* data, size_t size, const std::string& suffix) {
  return write_scratch_n(0, data, size, suffix);
}

}  // namespace sokudo::fuzz
