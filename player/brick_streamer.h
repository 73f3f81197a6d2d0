// BrickStreamer: worker threads that read bricks from the memory-mapped archive, decompress
// them, convert them to 16-bit unorm of the volume's value range, and assemble apron-sized slot
// blocks from each brick and its 26 neighbours (decoded neighbours are kept in a small LRU cache,
// so a region costs about one decode per brick). The frame loop only posts wishes and takes
// finished blocks; it never waits on I/O.
#pragma once

#include <atomic>
#include <cstdint>
#include <list>
#include <memory>
#include <mutex>
#include <string>
#include <unordered_map>
#include <vector>

#include "formats/archive/archive_reader.h"
#include "formats/archive/volume_view.h"
#include "player/residency.h"
#include "player/work_queue.h"

namespace sokudo {

struct ValueRange {
  double lo = 0, hi = 1;  // physical values mapped to unorm 0 and 1
  uint16_t to_unorm(double v) const;
};
ValueRange value_range_of(const VolumeView& v);

struct StreamedBrick {
  BrickKey key;
  std::vector<uint16_t> voxels;  // SOKUDO_SLOT_X * _Y * _Z, x fastest
  std::vector<uint32_t> cells;   // brick_cell_ranges(voxels)
  uint32_t range2 = 0;           // packed unorm range (min | max << 16) of the voxels and two around
  bool failed = false;
  std::string error;
};

class BrickStreamer {
 public:
  BrickStreamer(const VolumeView& view, ValueRange range, int threads, size_t cache_bricks = 256);
  ~BrickStreamer();

  // Replaces the queue of wanted bricks (highest priority first). Bricks already in flight or
  // finished but not taken are not queued again.
  void want(const std::vector<BrickKey>& keys) { queue_.want(keys); }
  // Finished blocks, at most max, without blocking.
  std::vector<StreamedBrick> take(size_t max) { return queue_.take(max); }
  // Waits up to ms for a finished block (headless idle only; the window loop never calls it).
  void wait_ready(int ms) { queue_.wait_ready(ms); }
  size_t busy() const { return queue_.busy(); }  // queued + in flight + finished not taken
  uint64_t bytes_streamed() const { return bytes_.load(); }
  uint64_t bricks_decoded() const { return decoded_.load(); }

  // Assembles the slot block of one brick synchronously (used by the workers and by tests).
  StreamedBrick assemble(const BrickKey& key);

 private:
  std::shared_ptr<const std::vector<uint16_t>> decoded(const BrickKey& key, std::string* err);
  std::shared_ptr<std::vector<uint16_t>> unorm_of_stored(const BrickKey& key, std::string* err) const;

  const VolumeView& view_;
  ValueRange range_;
  std::atomic<uint64_t> bytes_{0}, decoded_{0};

  std::mutex cache_mu_;
  size_t cache_cap_;
  std::list<BrickKey> lru_;
  std::unordered_map<BrickKey, std::pair<std::shared_ptr<const std::vector<uint16_t>>, std::list<BrickKey>::iterator>,
                     BrickKeyHash>
      cache_;
  static constexpr size_t kSharedConstants = 16;
  std::unordered_map<uint16_t, std::shared_ptr<const std::vector<uint16_t>>> constant_;  // by unorm value
  WorkQueue<BrickKey, StreamedBrick, BrickKeyHash> queue_;                               // last: its workers stop first
};

}  // namespace sokudo
