// Archive: a read-only, memory-mapped .sok file, validated on open. Its objects are read through
// VolumeView (formats/archive/volume_view.h) and MeshView (formats/archive/mesh_view.h).
//
// open() checks, before anything is dereferenced: magic, major version, incompatible flags,
// header checksum, file size, table-of-contents bounds and checksum, every section's bounds,
// stride and checksum, and every brick entry's payload bounds (overflow-checked). After a
// successful open every offset the accessors hand out lies inside the mapping.
// Payload checksums are checked when a brick is decoded (decode_brick) or by verify.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "formats/archive/archive_format.h"
#include "formats/archive/dtype.h"
#include "formats/archive/status.h"

namespace sokudo {

// offset + size <= limit, computed without overflow: the check every offset read from a file
// passes before it is used.
inline bool range_ok(uint64_t offset, uint64_t size, uint64_t limit) {
  return offset <= limit && size <= limit - offset;
}

class Archive {
 public:
  static Result<std::unique_ptr<Archive>> open(const std::string& path);
  ~Archive();
  Archive(const Archive&) = delete;
  Archive& operator=(const Archive&) = delete;

  const std::string& path() const { return path_; }
  uint64_t file_size() const { return size_; }
  const unsigned char* data() const { return base_; }
  // The open file (read-only), for in-kernel copies of payload ranges (copy_file_range).
  int fd() const { return fd_; }
  const sok::FileHeader& header() const { return header_; }
  std::string format_version() const;  // "1.0"

  size_t object_count() const { return objects_.size(); }
  const sok::ObjectRecord& object(size_t i) const { return objects_[i]; }
  std::string object_name(size_t i) const;
  std::optional<size_t> find_object(std::string_view name) const;
  // The object to use when the user named none: the only object of `kind` (any kind when
  // kind is 0), else an error listing the names.
  Result<size_t> default_object(uint32_t kind, const std::string& requested) const;

  std::span<const sok::SectionRecord> sections() const { return sections_; }
  std::span<const unsigned char> section_bytes(uint32_t section) const;
  // The sections of object `object` of a type, in order.
  std::vector<uint32_t> object_sections(size_t object, uint32_t type) const;
  // Typed view of a section (stride checked on open against sizeof(T) by the object's viewer).
  template <typename T>
  std::span<const T> section_as(uint32_t section) const {
    auto b = section_bytes(section);
    return {reinterpret_cast<const T*>(b.data()), b.size() / sizeof(T)};
  }

  // "<path>: <what>" helper for messages.
  std::string where(const std::string& what) const { return path_ + ": " + what; }

 private:
  Archive() = default;
  Status validate();

  std::string path_;
  int fd_ = -1;
  const unsigned char* base_ = nullptr;
  uint64_t size_ = 0;
  sok::FileHeader header_{};
  std::vector<sok::ObjectRecord> objects_;
  std::vector<sok::SectionRecord> sections_;
};

}  // namespace sokudo
