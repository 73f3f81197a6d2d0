// Archive: a read-only, memory-mapped .sok file, validated on open.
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

// A volume object inside an Archive. The Archive must outlive it.
class VolumeView {
 public:
  static Result<VolumeView> open(const Archive& archive, size_t object);

  const Archive& archive() const { return *archive_; }
  size_t object_index() const { return object_; }
  const sok::VolumeParams& params() const { return params_; }
  DType stored_dtype() const { return DType(params_.stored_dtype); }
  DType source_dtype() const { return DType(params_.source_dtype); }
  uint32_t timesteps() const { return params_.timesteps; }
  uint32_t levels() const { return params_.levels; }
  const sok::LevelRecord& level(uint32_t t, uint32_t l) const { return levels_[size_t(t) * params_.levels + l]; }
  std::span<const sok::BrickEntry> bricks(uint32_t t, uint32_t l) const;
  size_t brick_bytes() const { return sok::kBrickVoxels * dtype_size(stored_dtype()); }
  double to_physical(double stored) const { return stored * params_.scale + params_.offset; }

  // Decodes one brick (all 64x32x32 voxels, stored dtype) into dst of brick_bytes(). Empty
  // bricks read as empty_fill, constant ones as their value. Fails (kChecksum / kFormat) on a
  // payload that does not match its checksum or does not decode to exactly brick_bytes().
  Status decode_brick(uint32_t t, uint32_t level, uint64_t index, void* dst,
                      bool verify_checksum = true) const;

  // Reads voxels [x0,x1) x [y0,y1) x [z0,z1) of a level into dst (stored dtype, x fastest).
  Status read_region(uint32_t t, uint32_t level, const uint64_t lo[3], const uint64_t hi[3],
                     void* dst) const;

 private:
  const Archive* archive_ = nullptr;
  size_t object_ = 0;
  sok::VolumeParams params_{};
  std::vector<sok::LevelRecord> levels_;
};

// Fills n stored-type elements at dst with the stored representation of physical value v.
void fill_stored(DType stored, double scale, double offset, double physical, void* dst, size_t n);

}  // namespace sokudo
