// WorkQueue: worker threads that turn wanted keys into items (a brick's apron slot, a decoded
// mesh page) for the frame loop, which only posts wishes and takes what is finished; it never
// waits on the work. want() replaces the queue (highest priority first); a key already queued,
// being worked on or finished but not taken is not queued again. The owner declares its queue
// last, so the workers stop before anything they use is destroyed.
#pragma once

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <functional>
#include <mutex>
#include <thread>
#include <unordered_set>
#include <utility>
#include <vector>

namespace sokudo {

template <class Key, class Item, class Hash = std::hash<Key>>
class WorkQueue {
 public:
  // work(key) runs on one of max(1, threads) workers.
  WorkQueue(int threads, std::function<Item(const Key&)> work) : work_(std::move(work)) {
    for (int i = 0; i < std::max(1, threads); ++i) threads_.emplace_back([this] { worker(); });
  }
  ~WorkQueue() {
    {
      std::lock_guard<std::mutex> l(mu_);
      stop_ = true;
    }
    cv_.notify_all();
    for (auto& t : threads_) t.join();
  }
  WorkQueue(const WorkQueue&) = delete;
  WorkQueue& operator=(const WorkQueue&) = delete;

  void want(const std::vector<Key>& keys) {
    {
      std::lock_guard<std::mutex> l(mu_);
      for (const auto& k : queue_) in_flight_.erase(k);
      queue_.clear();
      for (const auto& k : keys)
        if (in_flight_.insert(k).second) queue_.push_back(k);
    }
    cv_.notify_all();
  }

  // Finished items, at most max, oldest first, without blocking.
  std::vector<Item> take(size_t max) {
    std::lock_guard<std::mutex> l(mu_);
    const size_t n = std::min(max, done_.size());
    std::vector<Item> out;
    out.reserve(n);
    for (size_t i = 0; i < n; ++i) {
      in_flight_.erase(done_[i].first);
      out.push_back(std::move(done_[i].second));
    }
    done_.erase(done_.begin(), done_.begin() + long(n));
    return out;
  }

  // Waits up to ms for a finished item (headless idle only; the window loop never calls it).
  void wait_ready(int ms) {
    std::unique_lock<std::mutex> l(mu_);
    ready_cv_.wait_for(l, std::chrono::milliseconds(ms), [&] { return !done_.empty(); });
  }

  size_t busy() const {  // queued + in work + finished not taken
    std::lock_guard<std::mutex> l(mu_);
    return in_flight_.size();
  }

 private:
  void worker() {
    for (;;) {
      Key k;
      {
        std::unique_lock<std::mutex> l(mu_);
        cv_.wait(l, [&] { return stop_ || !queue_.empty(); });
        if (stop_) return;
        k = queue_.front();
        queue_.pop_front();
      }
      Item item = work_(k);
      {
        std::lock_guard<std::mutex> l(mu_);
        done_.emplace_back(k, std::move(item));
      }
      ready_cv_.notify_all();
    }
  }

  std::function<Item(const Key&)> work_;
  mutable std::mutex mu_;
  std::condition_variable cv_, ready_cv_;
  std::deque<Key> queue_;
  std::unordered_set<Key, Hash> in_flight_;
  std::vector<std::pair<Key, Item>> done_;
  bool stop_ = false;
  std::vector<std::thread> threads_;
};

}  // namespace sokudo
