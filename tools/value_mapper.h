// ValueMapper: the converter's per-voxel value mapping (tools/value_mapping.h) at memory speed.
// It picks, once per conversion, the fastest exact kernel for the mapping:
//   - a copy plus min/max in the source's own type for unscaled native stores;
//   - a table over every bit pattern (tools/value_table.h) for 8- and 16-bit integer sources;
//   - the general path (map_values) for everything else.
// Each kernel gives the same stored bytes and the same statistics (min, max, max error, clamped,
// non-finite) as the general path: tests/tools/test_value_mapper.cpp compares them.
// map() may be called from many threads at once; each thread accumulates on its own, and take()
// merges what they accumulated (call it when no map() is running).
#pragma once

#include <cstddef>
#include <memory>

#include "tools/value_mapping.h"

namespace sokudo {

class ValueMapper {
 public:
  enum class Kernel { kCopy, kTable, kGeneral };

  explicit ValueMapper(const ValueMapping& m);
  ~ValueMapper();
  ValueMapper(const ValueMapper&) = delete;
  ValueMapper& operator=(const ValueMapper&) = delete;

  void map(const void* src, void* dst, size_t n);
  // The statistics of everything mapped since the last take(), and a fresh start.
  MappingStats take();
  Kernel kernel() const { return kernel_; }
  static const char* kernel_name(Kernel k);

 private:
  struct Impl;
  Kernel kernel_ = Kernel::kGeneral;
  std::unique_ptr<Impl> impl_;
};

}  // namespace sokudo
