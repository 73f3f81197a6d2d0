#include "formats/io/zarr_chunk_source.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "formats/archive/file_io.h"

namespace sokudo {

namespace {

constexpr size_t kMaxCachedIndexes = 4096;

struct Fd {
  int fd = -1;
  ~Fd() {
    if (fd >= 0) ::close(fd);
  }
};

// Opens path; false in *exists when there is no such file.
Result<uint64_t> open_sized(const std::string& path, Fd& f, bool* exists, const std::string& what) {
  f.fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);  // a FIFO must not block us
  *exists = f.fd >= 0;
  if (f.fd < 0) {
    if (errno == ENOENT) return uint64_t(0);
    return error(ErrorCode::kIo, what + ": cannot open: " + std::strerror(errno));
  }
  struct stat st {};
  if (::fstat(f.fd, &st) != 0 || !S_ISREG(st.st_mode)) return error(ErrorCode::kFormat, what + ": not a regular file");
  return uint64_t(st.st_size);
}

}  // namespace

std::string ZarrChunkSource::where(const std::vector<uint64_t>& coords) const {
  if (m_.shard_shape.empty()) return "array " + dir_ + " chunk " + zarr_file_key(m_, coords);
  std::vector<uint64_t> shard(coords.size());
  std::string inner;
  for (size_t i = 0; i < coords.size(); ++i) {
    const uint64_t per = m_.shard_shape[i] / m_.chunk_shape[i];
    shard[i] = coords[i] / per;
    inner += (i ? "," : "") + std::to_string(coords[i] % per);
  }
  return "array " + dir_ + " shard " + zarr_file_key(m_, shard) + " inner chunk (" + inner + ")";
}

uint64_t ZarrChunkSource::max_stored_bytes() const {
  uint64_t n = dtype_size(m_.dtype);
  for (uint64_t c : m_.chunk_shape) n *= c;  // at most 2 GiB (parse_zarr_*_array checked it)
  return n + n / 8 + 65536 + 4 * m_.codecs.byte_codecs.size();
}

Status ZarrChunkSource::check_stored_size(uint64_t n, const std::vector<uint64_t>& coords) const {
  if (n <= max_stored_bytes()) return Status::ok();
  return error(ErrorCode::kFormat,
               where(coords) + ": " + std::to_string(n) + " stored bytes, more than any encoding of the chunk takes");
}

Result<ZarrChunkSource::Index> ZarrChunkSource::shard_index(const std::vector<uint64_t>& shard,
                                                            const std::string& path) {
  {
    std::lock_guard lock(mu_);
    if (auto it = indexes_.find(shard); it != indexes_.end()) return it->second;
  }
  size_t chunks = 1;
  for (size_t i = 0; i < m_.shape.size(); ++i) chunks *= m_.shard_shape[i] / m_.chunk_shape[i];
  const std::string what = "array " + dir_ + " shard " + zarr_file_key(m_, shard);
  Fd f;
  bool exists = false;
  auto size = open_sized(path, f, &exists, what);
  if (!size) return size.status();
  Index index;
  if (exists) {
    const size_t n = zarr_shard_index_bytes(chunks, m_.index_crc);
    if (*size < n)
      return error(ErrorCode::kFormat, what + ": " + std::to_string(*size) + " bytes, shorter than its index");
    std::vector<unsigned char> raw(n);
    if (auto s = pread_all(f.fd, raw.data(), n, m_.index_at_start ? 0 : *size - n, what); !s) return s;
    bytes_ += n;
    auto e = decode_zarr_shard_index(raw, chunks, *size, what, m_.index_crc, m_.index_at_start);
    if (!e) return e.status();
    index = std::make_shared<const std::vector<ZarrShardEntry>>(std::move(*e));
  }
  std::lock_guard lock(mu_);
  if (indexes_.size() >= kMaxCachedIndexes) indexes_.clear();
  indexes_[shard] = index;
  return index;
}

Status ZarrChunkSource::read(const std::vector<uint64_t>& coords, std::vector<unsigned char>& out, bool* present) {
  *present = false;
  if (m_.shard_shape.empty()) {
    const std::string what = where(coords);
    Fd f;
    bool exists = false;
    auto size = open_sized(dir_ + "/" + zarr_file_key(m_, coords), f, &exists, what);
    if (!size) return size.status();
    if (!exists) return Status::ok();
    if (auto s = check_stored_size(*size, coords); !s) return s;
    out.resize(*size);
    if (auto s = pread_all(f.fd, out.data(), out.size(), 0, what); !s) return s;
    bytes_ += out.size();
    *present = true;
    return Status::ok();
  }
  std::vector<uint64_t> shard(coords.size());
  uint64_t inner = 0;
  for (size_t i = 0; i < coords.size(); ++i) {
    const uint64_t per = m_.shard_shape[i] / m_.chunk_shape[i];
    shard[i] = coords[i] / per;
    inner = inner * per + coords[i] % per;  // C order over the shard's chunk grid
  }
  const std::string path = dir_ + "/" + zarr_file_key(m_, shard);
  auto index = shard_index(shard, path);
  if (!index) return index.status();
  if (!*index || (**index)[inner].missing()) return Status::ok();
  const auto& e = (**index)[inner];
  if (auto s = check_stored_size(e.nbytes, coords); !s) return s;
  Fd f;
  bool exists = false;
  if (auto size = open_sized(path, f, &exists, where(coords)); !size || !exists)
    return size ? error(ErrorCode::kIo, where(coords) + ": shard vanished while reading") : size.status();
  out.resize(e.nbytes);
  if (auto s = pread_all(f.fd, out.data(), out.size(), e.offset, where(coords)); !s) return s;
  bytes_ += out.size();
  *present = true;
  return Status::ok();
}

}  // namespace sokudo
