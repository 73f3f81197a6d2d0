// CellSpill: fixed-size records filed under bucket numbers, kept on disk so that memory holds one
// batch, then read back one bucket at a time (the out-of-core mesh path's spatial cells,
// tools/mesh_out_of_core.h).
//
// Records collect in a batch of at most `batch_bytes`; a full batch is sorted by bucket (stable:
// records of a bucket keep the order they were added in) and written as one run to an unlinked
// scratch file beside the output. A bucket is read back as one contiguous range of every run, in
// run order, so its records come back in the order they were added. Memory: the batch, and per
// run one index entry per bucket the run holds.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "formats/archive/status.h"

namespace sokudo {

class CellSpill {
 public:
  // The scratch file goes beside `destination` (its directory must hold about the input's size).
  static Result<std::unique_ptr<CellSpill>> create(const std::string& destination, size_t record_size,
                                                   size_t batch_bytes);
  ~CellSpill();
  CellSpill(const CellSpill&) = delete;
  CellSpill& operator=(const CellSpill&) = delete;

  Status add(uint32_t bucket, const void* record);  // writes a run when the batch is full
  Status finish();                                  // writes the last run; no add() after it
  // Every record of `bucket`, in the order they were added (record_size bytes each).
  Status read(uint32_t bucket, std::vector<unsigned char>& out) const;
  // The buckets that hold records, ascending (after finish()).
  std::vector<uint32_t> buckets() const;
  uint64_t bytes_written() const { return end_; }
  size_t runs() const { return runs_.size(); }

 private:
  struct Range {
    uint32_t bucket;
    uint64_t offset, count;
  };
  CellSpill(int fd, std::string path, size_t record_size, size_t batch_records);
  Status write_run();

  int fd_;
  std::string path_;  // for messages
  size_t record_size_, batch_records_;
  std::vector<unsigned char> batch_;
  std::vector<uint64_t> keys_;  // bucket << 32 | index in the batch
  std::vector<std::vector<Range>> runs_;
  uint64_t end_ = 0;
};

}  // namespace sokudo
