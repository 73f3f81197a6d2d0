// ProcessGroup over MPI (MPI_COMM_WORLD). Only the main thread calls MPI (MPI_THREAD_FUNNELED);
// messages larger than 1 GiB travel in chunks so byte counts fit MPI's int counts.
// The C API only: keep OpenMPI from pulling in its deprecated C++ bindings.
#define OMPI_SKIP_MPICXX 1
#define MPICH_SKIP_MPICXX 1
#include <mpi.h>

#include <cstdlib>
#include <cstring>
#include <list>

#include "tools/process_group.h"

namespace sokudo {

namespace {

constexpr size_t kChunk = size_t(1) << 30;

bool launched_by_mpi() {
  for (const char* v : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMI_RANK", "PMIX_RANK"})
    if (std::getenv(v)) return true;
  return false;
}

class MpiProcessGroup : public ProcessGroup {
 public:
  MpiProcessGroup() {
    MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
    MPI_Comm_size(MPI_COMM_WORLD, &size_);
    void* ub = nullptr;
    int flag = 0;
    MPI_Comm_get_attr(MPI_COMM_WORLD, MPI_TAG_UB, &ub, &flag);
    tag_ub_ = flag ? *static_cast<int*>(ub) : 32767;
  }
  ~MpiProcessGroup() override {
    finish_sends();
    MPI_Finalize();
  }
  int rank() const override { return rank_; }
  int size() const override { return size_; }
  int max_tag() const override { return tag_ub_ - 1; }  // tag_ub_ itself is gather's

  bool all_ok(bool ok) override {
    int v = ok ? 1 : 0, r = 0;
    MPI_Allreduce(&v, &r, 1, MPI_INT, MPI_MIN, MPI_COMM_WORLD);
    return r == 1;
  }
  void all_sum(uint64_t* v, size_t n) override {
    for (size_t i = 0; i < n; i += kChunk / 8)
      MPI_Allreduce(MPI_IN_PLACE, v + i, int(std::min(n - i, kChunk / 8)), MPI_UINT64_T, MPI_SUM, MPI_COMM_WORLD);
  }
  void all_min(double* v, size_t n) override {
    MPI_Allreduce(MPI_IN_PLACE, v, int(n), MPI_DOUBLE, MPI_MIN, MPI_COMM_WORLD);
  }
  void all_max(double* v, size_t n) override {
    MPI_Allreduce(MPI_IN_PLACE, v, int(n), MPI_DOUBLE, MPI_MAX, MPI_COMM_WORLD);
  }
  int all_max(int v) override {
    int r = 0;
    MPI_Allreduce(&v, &r, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD);
    return r;
  }
  void broadcast(void* data, size_t bytes, int root) override {
    auto* p = static_cast<unsigned char*>(data);
    for (size_t i = 0; i < bytes; i += kChunk)
      MPI_Bcast(p + i, int(std::min(bytes - i, kChunk)), MPI_BYTE, root, MPI_COMM_WORLD);
  }
  std::vector<std::vector<unsigned char>> gather(const void* data, size_t bytes, int root) override {
    std::vector<std::vector<unsigned char>> all;
    if (rank_ != root) {
      send(root, tag_ub_, data, bytes);
      finish_sends();
      return all;
    }
    all.resize(size_t(size_));
    for (int r = 0; r < size_; ++r) {
      if (r == root)
        all[size_t(r)].assign(static_cast<const unsigned char*>(data), static_cast<const unsigned char*>(data) + bytes);
      else
        all[size_t(r)] = receive(r, tag_ub_);
    }
    return all;
  }
  void send(int to, int tag, const void* data, size_t bytes) override {
    sends_.emplace_back();
    Outgoing& o = sends_.back();
    o.size = bytes;
    o.data.assign(static_cast<const unsigned char*>(data), static_cast<const unsigned char*>(data) + bytes);
    o.requests.emplace_back();
    MPI_Isend(&o.size, 1, MPI_UINT64_T, to, tag, MPI_COMM_WORLD, &o.requests.back());
    for (size_t i = 0; i < bytes; i += kChunk) {
      o.requests.emplace_back();
      MPI_Isend(o.data.data() + i, int(std::min(bytes - i, kChunk)), MPI_BYTE, to, tag, MPI_COMM_WORLD,
                &o.requests.back());
    }
    // Drop the buffers of sends already delivered.
    for (auto it = sends_.begin(); it != sends_.end();) {
      int done = 0;
      MPI_Testall(int(it->requests.size()), it->requests.data(), &done, MPI_STATUSES_IGNORE);
      it = done ? sends_.erase(it) : std::next(it);
    }
  }
  std::vector<unsigned char> receive(int from, int tag) override {
    uint64_t size = 0;
    MPI_Recv(&size, 1, MPI_UINT64_T, from, tag, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
    std::vector<unsigned char> data(static_cast<size_t>(size));
    for (size_t i = 0; i < data.size(); i += kChunk)
      MPI_Recv(data.data() + i, int(std::min(data.size() - i, kChunk)), MPI_BYTE, from, tag, MPI_COMM_WORLD,
               MPI_STATUS_IGNORE);
    return data;
  }
  void finish_sends() override {
    for (auto& o : sends_) MPI_Waitall(int(o.requests.size()), o.requests.data(), MPI_STATUSES_IGNORE);
    sends_.clear();
  }

 private:
  struct Outgoing {
    uint64_t size = 0;
    std::vector<unsigned char> data;
    std::vector<MPI_Request> requests;
  };
  int rank_ = 0, size_ = 1, tag_ub_ = 32767;
  std::list<Outgoing> sends_;  // stable addresses while in flight
};

}  // namespace

std::unique_ptr<ProcessGroup> join_process_group(int* argc, char*** argv) {
  if (!launched_by_mpi()) return nullptr;
  int provided = 0;
  MPI_Init_thread(argc, argv, MPI_THREAD_FUNNELED, &provided);
  return std::make_unique<MpiProcessGroup>();
}

}  // namespace sokudo
