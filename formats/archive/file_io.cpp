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
    const std::string where = path + ": write failed at offset " + std::to_string(offset) + context;
    if (n < 0) return error(ErrorCode::kIo, where + ": " + std::strerror(errno));
    if (n == 0) return error(ErrorCode::kIo, where + ": write returned 0 bytes");
    p += n;
    size -= size_t(n);
    offset += uint64_t(n);
  }
  return Status::ok();
}

}  // namespace sokudo
