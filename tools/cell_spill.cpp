#include "tools/cell_spill.h"

#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

#include "formats/archive/atomic_file.h"

namespace sokudo {

namespace {

Status io_failure(const std::string& path, const char* what) {
  return error(ErrorCode::kIo, path + ": " + what + ": " + std::strerror(errno));
}

Status write_all(int fd, const unsigned char* p, size_t n, uint64_t offset, const std::string& path) {
  while (n > 0) {
    const ssize_t w = ::pwrite(fd, p, n, off_t(offset));
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) return io_failure(path, "cannot write the cell spill");
    p += w;
    n -= size_t(w);
    offset += uint64_t(w);
  }
  return Status::ok();
}

}  // namespace

Result<std::unique_ptr<CellSpill>> CellSpill::create(const std::string& destination, size_t record_size,
                                                     size_t batch_bytes) {
  auto fd = open_scratch_file(destination, "the mesh cell spill");
  if (!fd) return fd.status();
  const size_t records = std::max<size_t>(1024, batch_bytes / (record_size + sizeof(uint64_t)));
  return std::unique_ptr<CellSpill>(
      new CellSpill(*fd, destination + " (cell spill)", record_size, std::min<size_t>(records, 0xffffffffu)));
}

CellSpill::CellSpill(int fd, std::string path, size_t record_size, size_t batch_records)
    : fd_(fd), path_(std::move(path)), record_size_(record_size), batch_records_(batch_records) {
  batch_.reserve(batch_records_ * record_size_);
  keys_.reserve(batch_records_);
}

CellSpill::~CellSpill() { ::close(fd_); }

Status CellSpill::add(uint32_t bucket, const void* record) {
  keys_.push_back(uint64_t(bucket) << 32 | keys_.size());
  const auto* p = static_cast<const unsigned char*>(record);
  batch_.insert(batch_.end(), p, p + record_size_);
  return keys_.size() == batch_records_ ? write_run() : Status::ok();
}

Status CellSpill::finish() {
  if (!keys_.empty()) SOKUDO_TRY(write_run());
  std::vector<unsigned char>().swap(batch_);
  std::vector<uint64_t>().swap(keys_);
  return Status::ok();
}

// Sorts the batch by bucket and writes it in 8 MiB pieces, noting each bucket's range.
Status CellSpill::write_run() {
  std::sort(keys_.begin(), keys_.end());
  std::vector<Range> index;
  std::vector<unsigned char> out;
  const size_t piece = std::max<size_t>(1, (size_t(8) << 20) / record_size_);
  out.reserve(piece * record_size_);
  uint64_t at = end_;
  for (size_t i = 0; i < keys_.size(); ++i) {
    const uint32_t bucket = uint32_t(keys_[i] >> 32);
    if (index.empty() || index.back().bucket != bucket) index.push_back({bucket, end_ + i * record_size_, 0});
    ++index.back().count;
    const unsigned char* r = &batch_[size_t(keys_[i] & 0xffffffffu) * record_size_];
    out.insert(out.end(), r, r + record_size_);
    if (out.size() >= piece * record_size_ || i + 1 == keys_.size()) {
      SOKUDO_TRY(write_all(fd_, out.data(), out.size(), at, path_));
      at += out.size();
      out.clear();
    }
  }
  end_ = at;
  runs_.push_back(std::move(index));
  batch_.clear();
  keys_.clear();
  return Status::ok();
}

Status CellSpill::read(uint32_t bucket, std::vector<unsigned char>& out) const {
  out.clear();
  for (const auto& run : runs_) {
    const auto it =
        std::lower_bound(run.begin(), run.end(), bucket, [](const Range& r, uint32_t b) { return r.bucket < b; });
    if (it == run.end() || it->bucket != bucket) continue;
    const size_t at = out.size(), n = size_t(it->count) * record_size_;
    out.resize(at + n);
    size_t done = 0;
    while (done < n) {
      const ssize_t r = ::pread(fd_, out.data() + at + done, n - done, off_t(it->offset + done));
      if (r < 0 && errno == EINTR) continue;
      if (r <= 0) return io_failure(path_, "cannot read the cell spill back");
      done += size_t(r);
    }
  }
  return Status::ok();
}

std::vector<uint32_t> CellSpill::buckets() const {
  std::vector<uint32_t> all;
  for (const auto& run : runs_)
    for (const auto& r : run) all.push_back(r.bucket);
  std::sort(all.begin(), all.end());
  all.erase(std::unique(all.begin(), all.end()), all.end());
  return all;
}

}  // namespace sokudo
