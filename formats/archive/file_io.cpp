#include "formats/archive/file_io.h"

#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace sokudo {

Status pwrite_all(int fd, const void* data, size_t size, uint64_t offset, const std::string& path,
                  const std::string& context) {
  const auto* p = static_cast<const unsigned char*>(data);
  while (size > 0) {
    const ssize_t n = ::pwrite(fd, p, size, off_t(offset));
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

}  // namespace sokudo
