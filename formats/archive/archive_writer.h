// ArchiveWriter: builds a .sok file in a temporary file beside the destination and publishes
// it atomically (fsync, rename, fsync of the directory). Until publish() succeeds nothing exists
// at the destination; on destruction without publish the temporary file is removed. Stale
// temporary files of killed runs (their process gone) are removed by the next create().
//
// Order of use: create -> append_payload* -> add_object / add_section* -> publish.
// Payloads and sections may interleave; section indices are assigned in call order, and an
// object's sections must be added contiguously, right after add_object.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "formats/archive/archive_format.h"
#include "formats/archive/huge_pages.h"
#include "formats/archive/status.h"

namespace sokudo {

class ArchiveWriter {
 public:
  static Result<std::unique_ptr<ArchiveWriter>> create(const std::string& destination);
  ~ArchiveWriter();
  ArchiveWriter(const ArchiveWriter&) = delete;
  ArchiveWriter& operator=(const ArchiveWriter&) = delete;

  const std::string& destination() const { return destination_; }
  const std::string& temp_path() const { return temp_path_; }

  // Writes a payload at the next kPayloadAlignment boundary; returns its offset.
  Result<uint64_t> append_payload(const void* data, size_t size);
  // Reserves `size` bytes at the next payload boundary without writing them (a writer elsewhere,
  // e.g. another MPI rank, fills them); returns the offset.
  Result<uint64_t> reserve_payload(uint64_t size);
  // Writes bytes at an offset already reserved.
  Status write_at(uint64_t offset, const void* data, size_t size);
  // Reads back `size` bytes appended earlier at `offset` (the buffered tail included).
  Status read_back(uint64_t offset, void* dst, size_t size) const;

  // Starts an object; its sections follow. Returns the object index.
  Result<uint32_t> add_object(const std::string& name, sok::ObjectKind kind, const void* params, size_t params_size);
  // Adds a table section for the latest object; returns the section index.
  Result<uint32_t> add_section(uint32_t type, const void* data, uint64_t count, uint32_t stride);
  // The same for a section whose bytes are the concatenation of `parts` (count * stride in all).
  Result<uint32_t> add_section_parts(uint32_t type, std::span<const std::span<const unsigned char>> parts,
                                     uint64_t count, uint32_t stride);
  uint32_t section_count() const { return uint32_t(sections_.size()); }
  void set_compat_flags(uint64_t flags) { compat_flags_ |= flags; }

  // Writes the table of contents and header, syncs and renames onto the destination.
  Status publish();
  // Removes the temporary file now (publish() not called or failed).
  void abandon();

  uint64_t bytes_written() const { return end_; }
  int fd() const { return fd_; }

 private:
  ArchiveWriter() = default;
  static constexpr size_t kWriteBuffer = size_t(8) << 20;
  Status write_fully(uint64_t offset, const void* data, size_t size);
  Status append(const void* data, size_t size);  // buffered, at end_
  Status flush();                                // writes the buffered tail
  Status pad_to(uint64_t alignment);
  uint64_t incompat_flags() const;

  std::string destination_, temp_path_;
  int fd_ = -1;
  uint64_t end_ = 0;  // bytes in the file so far, the buffered tail included
  PageBuffer tail_;   // the last tail_.size() bytes before end_, not yet written
  bool published_ = false;
  uint64_t compat_flags_ = 0;
  std::vector<sok::ObjectRecord> objects_;
  std::vector<sok::SectionRecord> sections_;
};

// Removes temporary files "<dir>/.<name>.tmp.<pid>.*" left by dead processes; returns how many.
int remove_stale_temporaries(const std::string& destination);

}  // namespace sokudo
