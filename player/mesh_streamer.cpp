#include "player/mesh_streamer.h"

#include <algorithm>
#include <chrono>

namespace sokudo {

MeshPageStreamer::MeshPageStreamer(const MeshView& mesh, int threads) : mesh_(mesh) {
  for (int i = 0; i < std::max(1, threads); ++i) threads_.emplace_back([this] { worker(); });
}

MeshPageStreamer::~MeshPageStreamer() {
  {
    std::lock_guard<std::mutex> l(mu_);
    stop_ = true;
  }
  cv_.notify_all();
  for (auto& t : threads_) t.join();
}

void MeshPageStreamer::want(const std::vector<uint32_t>& pages) {
  {
    std::lock_guard<std::mutex> l(mu_);
    for (uint32_t p : queue_) in_flight_.erase(p);
    queue_.clear();
    for (uint32_t p : pages)
      if (in_flight_.insert(p).second) queue_.push_back(p);
  }
  cv_.notify_all();
}

std::vector<StreamedPage> MeshPageStreamer::take(size_t max) {
  std::lock_guard<std::mutex> l(mu_);
  const size_t n = std::min(max, done_.size());
  std::vector<StreamedPage> out;
  out.reserve(n);
  for (size_t i = 0; i < n; ++i) {
    in_flight_.erase(done_[i].page);
    out.push_back(std::move(done_[i]));
  }
  done_.erase(done_.begin(), done_.begin() + long(n));
  return out;
}

void MeshPageStreamer::wait_ready(int ms) {
  std::unique_lock<std::mutex> l(mu_);
  ready_cv_.wait_for(l, std::chrono::milliseconds(ms), [&] { return !done_.empty(); });
}

size_t MeshPageStreamer::busy() const {
  std::lock_guard<std::mutex> l(mu_);
  return in_flight_.size();
}

void MeshPageStreamer::worker() {
  for (;;) {
    uint32_t page;
    {
      std::unique_lock<std::mutex> l(mu_);
      cv_.wait(l, [&] { return stop_ || !queue_.empty(); });
      if (stop_) return;
      page = queue_.front();
      queue_.pop_front();
    }
    StreamedPage out;
    out.page = page;
    DecodedPage d;
    Status st = mesh_.decode_page(page, d);
    if (st) {
      out.bytes = std::move(d.bytes);
      bytes_ += mesh_.pages()[page].stored_size;
    } else {
      out.failed = true;
      out.error = st.to_string();
    }
    {
      std::lock_guard<std::mutex> l(mu_);
      done_.push_back(std::move(out));
    }
    ready_cv_.notify_all();
  }
}

}  // namespace sokudo
