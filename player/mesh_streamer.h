// MeshPageStreamer: worker threads that decode meshlet pages (zstd, checksum, local-index check)
// from the memory-mapped archive for the draw pass. Like BrickStreamer, the frame loop only posts
// the pages it wants (nearest first) and takes finished ones; it never waits on I/O. A page that
// fails to decode comes back flagged so the player can log it once and draw without it.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <mutex>
#include <string>
#include <thread>
#include <unordered_set>
#include <vector>

#include "formats/archive/mesh_format.h"

namespace sokudo {

struct StreamedPage {
  uint32_t page = 0;
  std::vector<unsigned char> bytes;  // the decoded page (formats/archive/mesh_format.h layout)
  bool failed = false;
  std::string error;
};

class MeshPageStreamer {
 public:
  MeshPageStreamer(const MeshView& mesh, int threads);
  ~MeshPageStreamer();
  // Replaces the queue (highest priority first); pages in flight or finished are not queued again.
  void want(const std::vector<uint32_t>& pages);
  std::vector<StreamedPage> take(size_t max);
  void wait_ready(int ms);
  size_t busy() const;
  uint64_t bytes_streamed() const { return bytes_.load(); }

 private:
  void worker();
  const MeshView& mesh_;
  mutable std::mutex mu_;
  std::condition_variable cv_, ready_cv_;
  std::deque<uint32_t> queue_;
  std::unordered_set<uint32_t> in_flight_;
  std::vector<StreamedPage> done_;
  bool stop_ = false;
  std::vector<std::thread> threads_;
  std::atomic<uint64_t> bytes_{0};
};

}  // namespace sokudo
