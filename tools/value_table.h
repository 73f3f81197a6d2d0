// ValueTable: the value mapping of an 8- or 16-bit integer source as a table over every bit
// pattern of the source type. For such a source the stored value, the physical value, the error
// extract will make and whether the value is clamped are functions of the value alone, so they
// are computed once per pattern by the general path (map_values, tools/value_mapping.h) and the
// per-voxel work becomes one lookup of the stored value and one of the error's rank (errors
// sorted, so the largest error that occurred is the largest rank seen). The physical value is
// monotonic in the source value, so the range comes from the source's min and max (a vectorised
// pass), and clamping happens at the ends of the range, so the clamped voxels are counted by
// range. Every statistic equals what the general path measures voxel by voxel.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "tools/value_mapping.h"

namespace sokudo {

class ValueTable {
 public:
  // What one thread accumulates while mapping.
  struct Occurrence {
    bool any = false;
    int32_t min = 0, max = 0;  // source values seen (numeric, not patterns)
    uint16_t max_rank = 0;     // rank of the largest error seen
    uint64_t clamped = 0;
    void merge(const Occurrence& o);
  };

  // A table for `m`, or null where the mapping is not a function of a small integer value (float
  // or wider sources), produces non-finite physical values, or clamps values that do not lie
  // at the ends of the source range (then the clamped count could not be taken by range).
  static std::unique_ptr<ValueTable> build(const ValueMapping& m);

  // Maps n source values into stored values and marks what occurred. Thread-safe (const); each
  // thread passes its own Occurrence.
  void map(const void* src, void* dst, size_t n, Occurrence& occ) const;
  // Statistics of everything marked in `occ`: min, max, max error, clamped.
  MappingStats stats(const Occurrence& occ) const;

 private:
  ValueTable() = default;
  DType file_dtype_ = DType::kU8, stored_dtype_ = DType::kU8;
  uint32_t patterns_ = 0;
  std::vector<unsigned char> stored_;  // patterns_ stored values of stored_dtype_
  std::vector<double> physical_;       // per pattern
  std::vector<uint16_t> rank_;         // per pattern: index of its error in errors_
  std::vector<double> errors_;         // distinct errors, ascending
  // Source values (as int) outside [keep_lo, keep_hi] are clamped; none when !any_clamped_.
  bool any_clamped_ = false;
  int32_t keep_lo_ = 0, keep_hi_ = 0;
};

}  // namespace sokudo
