#include "tools/zarr_file_writer.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>

#include "formats/archive/checksum.h"
#include "formats/archive/file_io.h"

namespace sokudo {

namespace {

// Bytes read, checked and written at a time: small enough to stay in the core's cache between
// the read, the hashing and the write.
constexpr uint64_t kCheckWindow = 256 << 10;

// The end of the run starting at pieces[i]: archive ranges laid out alike in both files (the gaps
// are the archive's alignment padding).
size_t run_end(const std::vector<FilePiece>& pieces, size_t i) {
  const FilePiece& first = pieces[i];
  size_t j = i + 1;
  if (first.archive_offset < 0) return j;
  while (j < pieces.size() && pieces[j].archive_offset >= 0 &&
         pieces[j].archive_offset - first.archive_offset == int64_t(pieces[j].at - first.at) &&
         pieces[j].archive_offset >= pieces[j - 1].archive_offset + int64_t(pieces[j - 1].size))
    ++j;
  return j;
}

uint64_t span(const std::vector<FilePiece>& pieces, size_t i, size_t j) {
  return pieces[j - 1].at + pieces[j - 1].size - pieces[i].at;
}

// Checks pieces[a, b) of one run, whose bytes start at `bytes` (pieces[a]'s), against their
// checksums: a kChecksum error naming the first that fails.
Status check_run(const std::vector<FilePiece>& pieces, size_t a, size_t b, const unsigned char* bytes,
                 const std::string& path) {
  for (size_t k = a; k < b; ++k)
    if (checksum64(bytes + (pieces[k].at - pieces[a].at), pieces[k].size) != pieces[k].checksum)
      return error(ErrorCode::kChecksum, path + ": the payload at archive offset " +
                                             std::to_string(pieces[k].archive_offset) + " fails its checksum");
  return Status::ok();
}

// pieces[i, j), one run of archive ranges, read through a buffer a window at a time; each checked
// piece's checksum compared there before the window is written.
Status copy_checked(int fd, int archive_fd, const std::vector<FilePiece>& pieces, size_t i, size_t j,
                    const std::string& path) {
  thread_local std::vector<unsigned char> buf;
  for (size_t a = i; a < j;) {
    size_t b = a + 1;
    while (b < j && span(pieces, a, b + 1) <= kCheckWindow) ++b;
    const uint64_t n = span(pieces, a, b);
    if (buf.size() < n) buf.resize(n);
    if (auto s = pread_all(archive_fd, buf.data(), n, uint64_t(pieces[a].archive_offset), path + " (archive)"); !s)
      return s;
    if (auto s = check_run(pieces, a, b, buf.data(), path); !s) return s;
    if (auto s = pwrite_all(fd, buf.data(), n, pieces[a].at, path); !s) return s;
    a = b;
  }
  return Status::ok();
}

Status put_run(int fd, int archive_fd, const std::vector<FilePiece>& pieces, size_t i, size_t j, bool check,
               const std::string& path) {
  const FilePiece& p = pieces[i];
  if (p.archive_offset >= 0 && archive_fd < 0 && check)  // no descriptor: checked in the mapping
    if (auto s = check_run(pieces, i, j, p.data, path); !s) return s;
  if (p.archive_offset < 0 || archive_fd < 0) return pwrite_all(fd, p.data, span(pieces, i, j), p.at, path);
  if (check) return copy_checked(fd, archive_fd, pieces, i, j, path);
  return copy_range(archive_fd, uint64_t(p.archive_offset), fd, p.at, span(pieces, i, j), path);
}

}  // namespace

Status write_pieces(const std::string& path, const std::vector<FilePiece>& pieces, int archive_fd, bool check) {
  std::error_code ec;
  std::filesystem::create_directories(std::filesystem::path(path).parent_path(), ec);
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return error(ErrorCode::kIo, path + ": cannot create: " + std::strerror(errno));
  Status s = Status::ok();
  uint64_t end = 0;
  for (size_t i = 0; i < pieces.size() && s;) {
    const size_t j = run_end(pieces, i);
    s = put_run(fd, archive_fd, pieces, i, j, check, path);
    end = std::max<uint64_t>(end, pieces[j - 1].at + pieces[j - 1].size);
    i = j;
  }
  if (s && ::ftruncate(fd, off_t(end)) != 0)
    s = error(ErrorCode::kIo, path + ": ftruncate failed: " + std::strerror(errno));
  if (::close(fd) != 0 && s) s = error(ErrorCode::kIo, path + ": close failed: " + std::strerror(errno));
  return s;
}

}  // namespace sokudo
