// SlabStream: the converter's input side. Reads slabs of z-slices of one time step one ahead of
// the consumer on its own thread, reusing two buffers (the memory bound counts both); with a
// worker pool of one thread (--threads 1) it reads inline, one slab at a time, so the conversion
// uses one core as asked. Read time is charged to Stage::kRead.
#pragma once

#include <tbb/task_arena.h>

#include <algorithm>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <thread>

#include "formats/archive/huge_pages.h"
#include "formats/archive/status.h"
#include "formats/io/volume_reader.h"
#include "tools/stage_times.h"

namespace sokudo {

// Reads slabs of slices [z_begin, z_end) one ahead of the consumer on its own thread, reusing
// two buffers. With a worker pool of one thread (--threads 1) it reads inline instead, one slab
// at a time, so that the conversion uses one core, as asked.
class SlabStream {
 public:
  SlabStream(VolumeReader& r, uint32_t t, uint64_t depth, uint64_t z_begin, uint64_t z_end, StageTimes& times)
      : r_(r),
        t_(t),
        depth_(depth),
        z_begin_(z_begin),
        z_end_(z_end),
        times_(times),
        inline_(tbb::this_task_arena::max_concurrency() <= 1) {
    const auto& info = r.info();
    bytes_ = size_t(info.dims[0] * info.dims[1] * depth * dtype_size(info.dtype));
    if (!inline_) {
      thread_ = std::thread([this] { run(); });
    }
  }
  ~SlabStream() {
    if (!inline_) {
      {
        std::lock_guard<std::mutex> l(m_);
        stop_ = true;
      }
      cv_.notify_all();
      thread_.join();
    }
    for (int k = 0; k < 2; ++k)  // the last mapped slabs leave the resident set too
      if (mapped_[k]) r_.release_mapped(mapped_[k], mapped_nz_[k]);
  }
  // Next slab: (z0, nz, data) or nz = 0 at the end. The data stays valid until the next call.
  Status next(uint64_t& z0, uint64_t& nz, const void*& data) {
    if (inline_) return next_inline(z0, nz, data);
    std::unique_lock<std::mutex> l(m_);
    if (consumed_ > 0) {  // release the previous slab
      --ready_;
      cv_.notify_all();
    }
    cv_.wait(l, [&] { return ready_ > 0 || done_; });
    if (ready_ == 0) {
      nz = 0;
      return status_;
    }
    const uint64_t i = consumed_++;
    z0 = z_begin_ + i * depth_;
    nz = std::min(depth_, z_end_ - z0);
    data = mapped_[i % 2] ? mapped_[i % 2] : buf_[i % 2].data();
    return Status::ok();
  }
  // Two slabs (one inline), in buffers or mapped: mapped pages are resident too.
  uint64_t bytes_held() const { return (inline_ ? 1 : 2) * uint64_t(bytes_); }

 private:
  Status next_inline(uint64_t& z0, uint64_t& nz, const void*& data) {
    z0 = z_begin_ + consumed_ * depth_;
    if (z0 >= z_end_) {
      nz = 0;
      return Status::ok();
    }
    ++consumed_;
    nz = std::min(depth_, z_end_ - z0);
    StageClock clock(times_, Stage::kRead);
    SOKUDO_TRY(take(0, z0, nz));
    data = mapped_[0] ? mapped_[0] : buf_[0].data();
    return Status::ok();
  }

  // Slab k of the two: where the reader has it mapped (releasing the range it held before), else
  // read into buffer k, allocated on first use.
  Status take(int k, uint64_t z0, uint64_t nz) {
    if (mapped_[k]) r_.release_mapped(mapped_[k], mapped_nz_[k]);
    mapped_[k] = r_.mapped_slab(t_, z0, nz);
    mapped_nz_[k] = nz;
    if (mapped_[k]) return Status::ok();
    if (buf_[k].size() < bytes_) buf_[k].resize(bytes_);
    return r_.read_slab(t_, z0, nz, buf_[k].data());
  }

  void run() {
    for (uint64_t i = 0; z_begin_ + i * depth_ < z_end_; ++i) {
      {
        std::unique_lock<std::mutex> l(m_);
        cv_.wait(l, [&] { return ready_ < 2 || stop_; });  // a buffer is free
        if (stop_) return;
      }
      const uint64_t z0 = z_begin_ + i * depth_, nz = std::min(depth_, z_end_ - z0);
      Status s;
      {
        StageClock clock(times_, Stage::kRead);
        s = take(int(i % 2), z0, nz);
      }
      std::lock_guard<std::mutex> l(m_);
      if (!s.is_ok()) {
        status_ = s;
        done_ = true;
        cv_.notify_all();
        return;
      }
      ++ready_;
      cv_.notify_all();
    }
    std::lock_guard<std::mutex> l(m_);
    done_ = true;
    cv_.notify_all();
  }

  VolumeReader& r_;
  uint32_t t_;
  uint64_t depth_, z_begin_, z_end_;
  StageTimes& times_;
  const bool inline_;
  size_t bytes_ = 0;  // one slab
  PageBuffer buf_[2];
  const void* mapped_[2] = {nullptr, nullptr};  // the slab where the reader has it mapped
  uint64_t mapped_nz_[2] = {0, 0};
  std::thread thread_;
  std::mutex m_;
  std::condition_variable cv_;
  int ready_ = 0;  // filled buffers not yet released (the one being consumed included)
  uint64_t consumed_ = 0;
  bool done_ = false, stop_ = false;
  Status status_;
};

}  // namespace sokudo
