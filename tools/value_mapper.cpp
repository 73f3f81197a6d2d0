#include "tools/value_mapper.h"

#include <tbb/enumerable_thread_specific.h>

#include "tools/value_table.h"

namespace sokudo {

struct ValueMapper::Impl {
  struct Acc {
    MappingStats stats;               // kCopy, kGeneral
    ValueTable::Occurrence occurred;  // kTable
  };
  ValueMapping mapping;
  std::unique_ptr<ValueTable> table;
  tbb::enumerable_thread_specific<Acc> acc;
};

ValueMapper::ValueMapper(const ValueMapping& m) : impl_(std::make_unique<Impl>()) {
  impl_->mapping = m;
  if (m.mode == StoreMode::kNative && !m.file_is_scaled() && m.file_dtype != DType::kF16) {
    kernel_ = Kernel::kCopy;  // map_values' own copy path
  } else if ((impl_->table = ValueTable::build(m))) {
    kernel_ = Kernel::kTable;
  }
}

ValueMapper::~ValueMapper() = default;

const char* ValueMapper::kernel_name(Kernel k) {
  switch (k) {
    case Kernel::kCopy:
      return "copy";
    case Kernel::kTable:
      return "table";
    case Kernel::kGeneral:
      return "general";
  }
  return "?";
}

void ValueMapper::map(const void* src, void* dst, size_t n) {
  Impl::Acc& a = impl_->acc.local();
  if (kernel_ == Kernel::kTable)
    impl_->table->map(src, dst, n, a.occurred);
  else
    map_values(impl_->mapping, src, dst, n, a.stats);
}

MappingStats ValueMapper::take() {
  MappingStats st;
  ValueTable::Occurrence all;
  for (Impl::Acc& a : impl_->acc) {
    st.merge(a.stats);
    all.merge(a.occurred);
    a = Impl::Acc{};
  }
  if (kernel_ == Kernel::kTable) st.merge(impl_->table->stats(all));
  return st;
}

}  // namespace sokudo
