// MeshPageStreamer: worker threads that decode meshlet pages (zstd, checksum, local-index check)
// from the memory-mapped archive for the draw pass. Like BrickStreamer, the frame loop only posts
// the pages it wants (nearest first) and takes finished ones; it never waits on I/O. A page that
// fails to decode comes back flagged so the player can log it once and draw without it.
#pragma once

#include <atomic>
#include <cstdint>
#include <string>
#include <vector>

#include "formats/archive/mesh_format.h"
#include "formats/archive/mesh_view.h"
#include "player/work_queue.h"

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
  void want(const std::vector<uint32_t>& pages) { queue_.want(pages); }
  std::vector<StreamedPage> take(size_t max) { return queue_.take(max); }
  void wait_ready(int ms) { queue_.wait_ready(ms); }
  size_t busy() const { return queue_.busy(); }
  uint64_t bytes_streamed() const { return bytes_.load(); }

 private:
  StreamedPage decode(uint32_t page);
  const MeshView& mesh_;
  std::atomic<uint64_t> bytes_{0};
  WorkQueue<uint32_t, StreamedPage> queue_;  // last: its workers stop first
};

}  // namespace sokudo
