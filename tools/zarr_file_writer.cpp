#include "tools/zarr_file_writer.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>

#include "formats/archive/file_io.h"

namespace sokudo {

namespace {

// Copies [src, src + n) of `in` to `at` of `out` in the kernel; false when the file system
// cannot (the caller writes the bytes itself), with *done the bytes copied so far.
bool kernel_copy(int in, int out, uint64_t src, uint64_t at, size_t n, size_t* done) {
  loff_t s = loff_t(src), d = loff_t(at);
  *done = 0;
  while (*done < n) {
    const ssize_t r = ::copy_file_range(in, &s, out, &d, n - *done, 0);
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) return false;
    *done += size_t(r);
  }
  return true;
}

Status put(int fd, int archive_fd, const FilePiece& p, const std::string& path) {
  size_t done = 0;
  if (p.archive_offset >= 0 && archive_fd >= 0 &&
      kernel_copy(archive_fd, fd, uint64_t(p.archive_offset), p.at, p.size, &done))
    return Status::ok();
  return pwrite_all(fd, p.data + done, p.size - done, p.at + done, path);
}

}  // namespace

Status write_pieces(const std::string& path, const std::vector<FilePiece>& pieces, int archive_fd) {
  std::error_code ec;
  std::filesystem::create_directories(std::filesystem::path(path).parent_path(), ec);
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return error(ErrorCode::kIo, path + ": cannot create: " + std::strerror(errno));
  Status s = Status::ok();
  uint64_t end = 0;
  for (size_t i = 0; i < pieces.size() && s;) {
    FilePiece run = pieces[i++];
    // Archive ranges laid out alike in both files (the gaps are the archive's alignment padding)
    // become one copy.
    while (run.archive_offset >= 0 && i < pieces.size() && pieces[i].archive_offset >= 0 &&
           pieces[i].archive_offset - run.archive_offset == int64_t(pieces[i].at - run.at) &&
           pieces[i].archive_offset >= run.archive_offset + int64_t(run.size)) {
      run.size = size_t(pieces[i].at + pieces[i].size - run.at);
      ++i;
    }
    s = put(fd, archive_fd, run, path);
    end = std::max<uint64_t>(end, run.at + run.size);
  }
  if (s && ::ftruncate(fd, off_t(end)) != 0)
    s = error(ErrorCode::kIo, path + ": ftruncate failed: " + std::strerror(errno));
  if (::close(fd) != 0 && s) s = error(ErrorCode::kIo, path + ": close failed: " + std::strerror(errno));
  return s;
}

}  // namespace sokudo
