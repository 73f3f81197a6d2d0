#include "formats/archive/archive_writer.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "formats/archive/atomic_file.h"
#include "formats/archive/checksum.h"
#include "formats/archive/file_io.h"

namespace sokudo {

namespace {

Status io_error(const std::string& what, const std::string& path, int err) {
  return error(ErrorCode::kIo, path + ": " + what + ": " + std::strerror(err));
}

uint64_t align_up(uint64_t v, uint64_t a) { return (v + a - 1) / a * a; }

}  // namespace

int remove_stale_temporaries(const std::string& destination) {
  int removed = 0;
  for (const auto& path : stale_temporaries(destination)) removed += unlink(path.c_str()) == 0;
  return removed;
}

Result<std::unique_ptr<ArchiveWriter>> ArchiveWriter::create(const std::string& destination) {
  if (destination.empty()) return error(ErrorCode::kInvalidArgument, "no output path given");
  struct stat st {};
  if (stat(destination.c_str(), &st) == 0 && S_ISDIR(st.st_mode)) {
    return error(ErrorCode::kInvalidArgument, destination + ": is a directory");
  }
  remove_stale_temporaries(destination);
  std::unique_ptr<ArchiveWriter> w(new ArchiveWriter());
  w->destination_ = destination;
  for (int attempt = 0; attempt < 16 && w->fd_ < 0; ++attempt) {
    w->temp_path_ = temporary_name_for(destination);
    w->fd_ = ::open(w->temp_path_.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
    if (w->fd_ < 0 && errno != EEXIST) {
      return io_error("cannot create temporary file", w->temp_path_, errno);
    }
  }
  if (w->fd_ < 0) return error(ErrorCode::kIo, destination + ": cannot create a temporary file");
  // Header placeholder (one payload unit); the real header is written by publish().
  static const unsigned char zeros[sok::kPayloadAlignment] = {};
  SOKUDO_TRY(w->write_fully(0, zeros, sizeof zeros));
  w->end_ = sizeof zeros;
  return w;
}

ArchiveWriter::~ArchiveWriter() {
  if (!published_) abandon();
}

void ArchiveWriter::abandon() {
  if (fd_ >= 0) {
    ::close(fd_);
    fd_ = -1;
  }
  if (!published_ && !temp_path_.empty()) {
    ::unlink(temp_path_.c_str());
    temp_path_.clear();
  }
}

Status ArchiveWriter::write_fully(uint64_t offset, const void* data, size_t size) {
  if (fd_ < 0) return error(ErrorCode::kIo, destination_ + ": writer is closed");
  return pwrite_all(fd_, data, size, offset, temp_path_, " (destination " + destination_ + ")");
}

// Appends go through one buffer written in large sequential writes (kWriteBuffer), so a
// conversion makes a few hundred syscalls, not two per brick. Anything that writes elsewhere
// (write_at, reserve_payload, publish) flushes first; a write error surfaces at the flush.
Status ArchiveWriter::append(const void* data, size_t size) {
  if (tail_.empty()) tail_.reserve(kWriteBuffer);
  const auto* p = static_cast<const unsigned char*>(data);
  while (size > 0) {
    const size_t n = std::min(size, kWriteBuffer - tail_.size());
    tail_.insert(tail_.end(), p, p + n);
    end_ += n;
    p += n;
    size -= n;
    if (tail_.size() == kWriteBuffer) SOKUDO_TRY(flush());
  }
  return Status::ok();
}

Status ArchiveWriter::flush() {
  if (tail_.empty()) return Status::ok();
  const uint64_t at = end_ - tail_.size();
  const Status s = write_fully(at, tail_.data(), tail_.size());
  tail_.clear();
  return s;
}

Status ArchiveWriter::pad_to(uint64_t alignment) {
  const uint64_t target = align_up(end_, alignment);
  static const unsigned char zeros[4096] = {};
  while (end_ < target) SOKUDO_TRY(append(zeros, size_t(std::min<uint64_t>(target - end_, sizeof zeros))));
  return Status::ok();
}

Result<uint64_t> ArchiveWriter::append_payload(const void* data, size_t size) {
  SOKUDO_TRY(pad_to(sok::kPayloadAlignment));
  const uint64_t offset = end_;
  SOKUDO_TRY(append(data, size));
  return offset;
}

Status ArchiveWriter::read_back(uint64_t offset, void* dst, size_t size) const {
  const uint64_t tail_start = end_ - tail_.size();
  if (offset > end_ || size > end_ - offset) {
    return error(ErrorCode::kInvalidArgument, temp_path_ + ": read back past the end of what was written");
  }
  auto* out = static_cast<unsigned char*>(dst);
  const size_t in_file = offset < tail_start ? size_t(std::min<uint64_t>(size, tail_start - offset)) : 0;
  if (in_file) SOKUDO_TRY(pread_all(fd_, out, in_file, offset, temp_path_));
  if (size > in_file) std::memcpy(out + in_file, tail_.data() + (offset + in_file - tail_start), size - in_file);
  return Status::ok();
}

Result<uint64_t> ArchiveWriter::reserve_payload(uint64_t size) {
  SOKUDO_TRY(pad_to(sok::kPayloadAlignment));
  SOKUDO_TRY(flush());
  const uint64_t offset = end_;
  end_ += size;
  return offset;
}

Status ArchiveWriter::write_at(uint64_t offset, const void* data, size_t size) {
  assert(offset + size <= end_);
  SOKUDO_TRY(flush());
  return write_fully(offset, data, size);
}

Result<uint32_t> ArchiveWriter::add_object(const std::string& name, sok::ObjectKind kind, const void* params,
                                           size_t params_size) {
  sok::ObjectRecord rec{};
  if (name.empty() || name.size() >= sizeof rec.name) {
    return error(ErrorCode::kInvalidArgument,
                 "object name '" + name + "' must have 1 to " + std::to_string(sizeof rec.name - 1) + " bytes");
  }
  for (const auto& o : objects_) {
    if (name == o.name) return error(ErrorCode::kInvalidArgument, "object name '" + name + "' is used twice");
  }
  assert(params_size <= sizeof rec.params);
  std::memcpy(rec.name, name.data(), name.size());
  rec.kind = uint32_t(kind);
  rec.first_section = uint32_t(sections_.size());
  std::memcpy(rec.params, params, params_size);
  objects_.push_back(rec);
  return uint32_t(objects_.size() - 1);
}

Result<uint32_t> ArchiveWriter::add_section(uint32_t type, const void* data, uint64_t count, uint32_t stride) {
  const std::span<const unsigned char> part(static_cast<const unsigned char*>(data), size_t(count * stride));
  return add_section_parts(type, {&part, 1}, count, stride);
}

Result<uint32_t> ArchiveWriter::add_section_parts(uint32_t type, std::span<const std::span<const unsigned char>> parts,
                                                  uint64_t count, uint32_t stride) {
  assert(!objects_.empty());
  auto& obj = objects_.back();
  assert(obj.first_section + obj.section_count == sections_.size());
  SOKUDO_TRY(pad_to(sok::kTableAlignment));
  sok::SectionRecord s{};
  s.object = uint32_t(objects_.size() - 1);
  s.type = type;
  s.offset = end_;
  s.size = count * stride;
  s.count = count;
  s.stride = stride;
  Checksum64Stream sum;
  uint64_t bytes = 0;
  for (const auto& p : parts) {
    sum.add(p.data(), p.size());
    SOKUDO_TRY(append(p.data(), p.size()));
    bytes += p.size();
  }
  assert(bytes == s.size);
  (void)bytes;
  s.checksum = sum.value();
  sections_.push_back(s);
  ++obj.section_count;
  return uint32_t(sections_.size() - 1);
}

// The features a reader must understand to read what was added: paged brick directories.
uint64_t ArchiveWriter::incompat_flags() const {
  for (const auto& s : sections_)
    if (s.type == uint32_t(sok::SectionType::kBrickPageTable)) return sok::kIncompatPagedDirectory;
  return 0;
}

Status ArchiveWriter::publish() {
  assert(!published_);
  SOKUDO_TRY(pad_to(sok::kTableAlignment));
  std::vector<unsigned char> toc(objects_.size() * sizeof(sok::ObjectRecord) +
                                 sections_.size() * sizeof(sok::SectionRecord));
  if (!objects_.empty()) std::memcpy(toc.data(), objects_.data(), objects_.size() * sizeof(sok::ObjectRecord));
  if (!sections_.empty()) {
    std::memcpy(toc.data() + objects_.size() * sizeof(sok::ObjectRecord), sections_.data(),
                sections_.size() * sizeof(sok::SectionRecord));
  }
  sok::FileHeader h{};
  std::memcpy(h.magic, sok::kMagic, sizeof h.magic);
  h.version_major = sok::kVersionMajor;
  h.version_minor = sok::kVersionMinor;
  h.header_size = sizeof(sok::FileHeader);
  h.incompat_flags = incompat_flags();
  h.compat_flags = compat_flags_;
  h.toc_offset = end_;
  h.toc_size = toc.size();
  h.toc_checksum = checksum64(toc.data(), toc.size());
  h.object_count = uint32_t(objects_.size());
  h.section_count = uint32_t(sections_.size());
  SOKUDO_TRY(append(toc.data(), toc.size()));
  SOKUDO_TRY(flush());
  h.file_size = end_;
  h.header_checksum = 0;
  h.header_checksum = checksum64(&h, sizeof h);
  SOKUDO_TRY(write_fully(0, &h, sizeof h));
  if (::fsync(fd_) != 0) return io_error("fsync failed; nothing published", temp_path_, errno);
  if (::close(fd_) != 0) {
    fd_ = -1;
    return io_error("close failed; nothing published", temp_path_, errno);
  }
  fd_ = -1;
  if (::rename(temp_path_.c_str(), destination_.c_str()) != 0) {
    return io_error("cannot rename onto " + destination_, temp_path_, errno);
  }
  published_ = true;
  const std::string dir = directory_of(destination_);
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    const int r = ::fsync(dfd);
    const int err = errno;
    ::close(dfd);
    if (r != 0) return io_error("directory fsync failed after publishing", dir, err);
  }
  return Status::ok();
}

}  // namespace sokudo
