// ProcessGroup: the few collective and point-to-point operations a split conversion needs, without
// MPI types, so the split converter (tools/distributed_converter.cpp) builds everywhere. The MPI
// build implements it in tools/mpi_process_group.cpp; elsewhere join_process_group() returns null.
//
// MPI is started only when the process was launched by an MPI launcher (mpirun / srun set
// OMPI_COMM_WORLD_SIZE, PMI_SIZE or PMIX_RANK): a plain `sokudo` never initializes MPI, so it runs
// on machines where MPI's runtime cannot start (no daemon, no network) exactly as the non-MPI build.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace sokudo {

class ProcessGroup {
 public:
  virtual ~ProcessGroup() = default;
  virtual int rank() const = 0;
  virtual int size() const = 0;
  // True on every process iff `ok` is true on every process.
  virtual bool all_ok(bool ok) = 0;
  virtual void all_sum(uint64_t* v, size_t n) = 0;
  virtual void all_min(double* v, size_t n) = 0;
  virtual void all_max(double* v, size_t n) = 0;
  virtual int all_max(int v) = 0;
  virtual void broadcast(void* data, size_t bytes, int root) = 0;
  // Every process's bytes, in rank order, on `root` (empty elsewhere).
  virtual std::vector<std::vector<unsigned char>> gather(const void* data, size_t bytes, int root) = 0;
  // Point to point. send() returns at once (the bytes are copied); an empty message is legal and
  // reads as "the sender failed". receive() blocks until the message with this tag arrives.
  virtual void send(int to, int tag, const void* data, size_t bytes) = 0;
  virtual std::vector<unsigned char> receive(int from, int tag) = 0;
  // Waits until every send has been delivered.
  virtual void finish_sends() = 0;
  virtual int max_tag() const = 0;
};

// The process group of this run, or null when not launched by an MPI launcher (or built without
// MPI). Call once, first thing in main(); the group finalizes MPI when destroyed.
std::unique_ptr<ProcessGroup> join_process_group(int* argc, char*** argv);

}  // namespace sokudo
