#include "formats/archive/file_io.h"

#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <vector>

namespace sokudo {

namespace {

constexpr size_t kMaxCall = size_t(1) << 30;  // Linux moves at most ~2 GiB per call

}  // namespace

Status pwrite_all(int fd, const void* data, size_t size, uint64_t offset, const std::string& path,
                  const std::string& context) {
  const auto* p = static_cast<const unsigned char*>(data);
  while (size > 0) {
    const ssize_t n = ::pwrite(fd, p, std::min(size, kMaxCall), off_t(offset));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const char* why = n < 0 ? std::strerror(errno) : "write returned 0 bytes";
      return error(ErrorCode::kIo, path + ": write failed at offset " + std::to_string(offset) + context + ": " + why);
    }
    p += n;
    size -= size_t(n);
    offset += uint64_t(n);
  }
  return Status::ok();
}

Status pread_all(int fd, void* dst, size_t size, uint64_t offset, const std::string& path) {
  auto* p = static_cast<unsigned char*>(dst);
  while (size > 0) {
    const ssize_t n = ::pread(fd, p, std::min(size, kMaxCall), off_t(offset));
    if (n < 0 && errno == EINTR) continue;
    if (n < 0)
      return error(ErrorCode::kIo,
                   path + ": read failed at offset " + std::to_string(offset) + ": " + std::strerror(errno));
    if (n == 0)
      return error(ErrorCode::kFormat, path + ": file ends at offset " + std::to_string(offset) + " (truncated?)");
    p += n;
    size -= size_t(n);
    offset += uint64_t(n);
  }
  return Status::ok();
}

Status copy_range(int in, uint64_t from, int out, uint64_t to, uint64_t size, const std::string& path) {
  while (size > 0) {
    loff_t a = loff_t(from), b = loff_t(to);
    const ssize_t n = ::copy_file_range(in, &a, out, &b, size_t(std::min<uint64_t>(size, kMaxCall)), 0);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;  // not here (another file system, a special file): through a buffer
    from += uint64_t(n);
    to += uint64_t(n);
    size -= uint64_t(n);
  }
  std::vector<unsigned char> buf(size_t(std::min<uint64_t>(size, 8 << 20)));
  while (size > 0) {
    const size_t n = size_t(std::min<uint64_t>(size, buf.size()));
    if (auto s = pread_all(in, buf.data(), n, from, "the source of " + path); !s)
      return error(ErrorCode::kIo, s.message());
    if (auto s = pwrite_all(out, buf.data(), n, to, path); !s) return s;
    from += n;
    to += n;
    size -= n;
  }
  return Status::ok();
}

}  // namespace sokudo
