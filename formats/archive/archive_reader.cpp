#include "formats/archive/archive_reader.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

#include "formats/archive/brick_codec.h"
#include "formats/archive/checksum.h"

namespace sokudo {

namespace {

std::string hex(uint64_t v) {
  char b[24];
  std::snprintf(b, sizeof b, "%016llx", static_cast<unsigned long long>(v));
  return b;
}

}  // namespace

Result<std::unique_ptr<Archive>> Archive::open(const std::string& path) {
  std::unique_ptr<Archive> a(new Archive());
  a->path_ = path;
  a->fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (a->fd_ < 0) {
    return error(errno == ENOENT ? ErrorCode::kNotFound : ErrorCode::kIo,
                 path + ": cannot open: " + std::strerror(errno));
  }
  struct stat st {};
  if (fstat(a->fd_, &st) != 0) return error(ErrorCode::kIo, path + ": stat failed: " + std::strerror(errno));
  if (!S_ISREG(st.st_mode)) return error(ErrorCode::kFormat, path + ": not a regular file");
  a->size_ = uint64_t(st.st_size);
  if (a->size_ < sizeof(sok::FileHeader)) {
    return error(ErrorCode::kFormat,
                 path + ": file is " + std::to_string(a->size_) + " bytes, too short for a .sok header (truncated?)");
  }
  void* m = mmap(nullptr, size_t(a->size_), PROT_READ, MAP_SHARED, a->fd_, 0);
  if (m == MAP_FAILED) return error(ErrorCode::kIo, path + ": mmap failed: " + std::strerror(errno));
  a->base_ = static_cast<const unsigned char*>(m);
  SOKUDO_TRY(a->validate());
  return a;
}

Archive::~Archive() {
  if (base_) munmap(const_cast<unsigned char*>(base_), size_t(size_));
  if (fd_ >= 0) ::close(fd_);
}

Status Archive::validate() {
  std::memcpy(&header_, base_, sizeof header_);
  if (std::memcmp(header_.magic, sok::kMagic, sizeof sok::kMagic) != 0) {
    return error(ErrorCode::kFormat, where("not a sokudo archive (bad magic at offset 0)"));
  }
  if (header_.version_major != sok::kVersionMajor) {
    return error(ErrorCode::kUnsupported,
                 where("archive format version " + std::to_string(header_.version_major) + "." +
                       std::to_string(header_.version_minor) + " is not supported (this build reads " +
                       std::to_string(sok::kVersionMajor) + ".x)"));
  }
  if (header_.header_size != sizeof(sok::FileHeader)) {
    return error(ErrorCode::kFormat, where("header size field is " + std::to_string(header_.header_size)));
  }
  sok::FileHeader h = header_;
  h.header_checksum = 0;
  const uint64_t hc = checksum64(&h, sizeof h);
  if (hc != header_.header_checksum) {
    return error(ErrorCode::kChecksum, where("header checksum mismatch (stored " + hex(header_.header_checksum) +
                                             ", computed " + hex(hc) + ")"));
  }
  if (header_.incompat_flags & ~sok::kIncompatKnown) {
    return error(ErrorCode::kUnsupported, where("archive uses unknown incompatible features (flags " +
                                                hex(header_.incompat_flags & ~sok::kIncompatKnown) + ")"));
  }
  if (header_.file_size != size_) {
    return error(ErrorCode::kFormat, where("file is " + std::to_string(size_) + " bytes but its header says " +
                                           std::to_string(header_.file_size) + " (truncated or appended to)"));
  }
  const uint64_t obj_bytes = uint64_t(header_.object_count) * sizeof(sok::ObjectRecord);
  const uint64_t sec_bytes = uint64_t(header_.section_count) * sizeof(sok::SectionRecord);
  if (header_.toc_size != obj_bytes + sec_bytes || !range_ok(header_.toc_offset, header_.toc_size, size_) ||
      header_.toc_offset < sizeof(sok::FileHeader)) {
    return error(ErrorCode::kFormat, where("table of contents at offset " + std::to_string(header_.toc_offset) +
                                           " size " + std::to_string(header_.toc_size) + " does not fit the file"));
  }
  const unsigned char* toc = base_ + header_.toc_offset;
  const uint64_t tc = checksum64(toc, size_t(header_.toc_size));
  if (tc != header_.toc_checksum) {
    return error(ErrorCode::kChecksum,
                 where("table of contents checksum mismatch at offset " + std::to_string(header_.toc_offset)));
  }
  objects_.resize(header_.object_count);
  sections_.resize(header_.section_count);
  if (obj_bytes) std::memcpy(objects_.data(), toc, size_t(obj_bytes));
  if (sec_bytes) std::memcpy(sections_.data(), toc + obj_bytes, size_t(sec_bytes));

  for (size_t i = 0; i < sections_.size(); ++i) {
    const auto& s = sections_[i];
    const std::string what = "section " + std::to_string(i);
    if (s.object >= objects_.size())
      return error(ErrorCode::kFormat, where(what + " names object " + std::to_string(s.object)));
    if (s.stride == 0 || s.count > UINT64_MAX / s.stride || s.count * s.stride != s.size) {
      return error(ErrorCode::kFormat, where(what + ": count x stride does not equal its size"));
    }
    if (!range_ok(s.offset, s.size, header_.toc_offset) || s.offset < sizeof(sok::FileHeader)) {
      return error(ErrorCode::kFormat, where(what + " at offset " + std::to_string(s.offset) + " size " +
                                             std::to_string(s.size) + " lies outside the file's table area"));
    }
    // Tables are read in place as arrays of 8-byte-aligned records (section_as).
    if (s.offset % sok::kTableAlignment != 0) {
      return error(ErrorCode::kFormat, where(what + " at offset " + std::to_string(s.offset) +
                                             " is not a multiple of " + std::to_string(sok::kTableAlignment)));
    }
    if (checksum64(base_ + s.offset, size_t(s.size)) != s.checksum) {
      return error(ErrorCode::kChecksum, where(what + " (type " + std::to_string(s.type) + ", offset " +
                                               std::to_string(s.offset) + ") checksum mismatch"));
    }
  }
  for (size_t i = 0; i < objects_.size(); ++i) {
    auto& o = objects_[i];
    if (o.name[sizeof o.name - 1] != 0 || o.name[0] == 0) {
      return error(ErrorCode::kFormat, where("object " + std::to_string(i) + " has no valid name"));
    }
    if (o.first_section > sections_.size() || o.section_count > sections_.size() - o.first_section) {
      return error(ErrorCode::kFormat, where("object '" + std::string(o.name) + "' section range is out of bounds"));
    }
    for (uint32_t s = o.first_section; s < o.first_section + o.section_count; ++s) {
      if (sections_[s].object != i)
        return error(ErrorCode::kFormat, where("section " + std::to_string(s) + " owner mismatch"));
    }
  }
  return Status::ok();
}

std::string Archive::format_version() const {
  return std::to_string(header_.version_major) + "." + std::to_string(header_.version_minor);
}

std::string Archive::object_name(size_t i) const { return std::string(objects_[i].name); }

std::optional<size_t> Archive::find_object(std::string_view name) const {
  for (size_t i = 0; i < objects_.size(); ++i) {
    if (name == objects_[i].name) return i;
  }
  return std::nullopt;
}

Result<size_t> Archive::default_object(uint32_t kind, const std::string& requested) const {
  if (!requested.empty()) {
    auto i = find_object(requested);
    if (!i) return error(ErrorCode::kNotFound, where("no object named '" + requested + "'"));
    if (kind != 0 && objects_[*i].kind != kind) {
      return error(ErrorCode::kInvalidArgument, where("object '" + requested + "' is not of the kind this needs"));
    }
    return *i;
  }
  std::vector<size_t> match;
  std::string names;
  for (size_t i = 0; i < objects_.size(); ++i) {
    if (kind == 0 || objects_[i].kind == kind) match.push_back(i);
    names += (names.empty() ? "" : ", ") + object_name(i);
  }
  if (match.size() == 1) return match[0];
  if (match.empty()) return error(ErrorCode::kNotFound, where("holds no object of the kind this needs"));
  return error(ErrorCode::kInvalidArgument, where("holds several objects (" + names + "); choose one with --object"));
}

std::span<const unsigned char> Archive::section_bytes(uint32_t section) const {
  assert(section < sections_.size());
  const auto& s = sections_[section];
  return {base_ + s.offset, size_t(s.size)};
}

std::vector<uint32_t> Archive::object_sections(size_t object, uint32_t type) const {
  std::vector<uint32_t> out;
  const auto& o = objects_[object];
  for (uint32_t s = o.first_section; s < o.first_section + o.section_count; ++s) {
    if (sections_[s].type == type) out.push_back(s);
  }
  return out;
}

}  // namespace sokudo
