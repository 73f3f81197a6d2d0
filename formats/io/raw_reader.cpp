// Raw voxel files: dims, dtype, byte order and a header offset given on the command line.
#include <fcntl.h>
#include <sys/mman.h>
#ifndef MADV_POPULATE_READ
#define MADV_POPULATE_READ 22  // Linux 5.14 (older kernels refuse it: EINVAL, then pread)
#endif
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <vector>

#include "formats/archive/file_io.h"
#include "formats/io/volume_readers_builtin.h"

namespace sokudo {

namespace {

class RawReader final : public VolumeReader {
 public:
  ~RawReader() override {
    for (const Mapping& m : mappings_) ::munmap(m.base, m.len);
    if (fd_ >= 0) ::close(fd_);
  }
  const VolumeInfo& info() const override { return info_; }
  const char* format_name() const override { return "raw"; }
  uint64_t preferred_slab_depth() const override { return 32; }
  uint64_t bytes_read() const override { return bytes_read_; }

  Status read_slab(uint32_t t, uint64_t z0, uint64_t nz, void* dst) override {
    assert(t < info_.timesteps && z0 + nz <= info_.dims[2]);
    const uint64_t slice = info_.dims[0] * info_.dims[1] * elem_;
    const uint64_t pos = offset_ + (uint64_t(t) * info_.dims[2] + z0) * slice;
    const uint64_t n = nz * slice;
    if (auto s = pread_all(fd_, dst, size_t(n), pos, path_); !s) return s;
    bytes_read_ += n;
    if (big_endian_) byteswap_inplace(dst, size_t(nz * info_.dims[0] * info_.dims[1]), elem_);
    return Status::ok();
  }

  // Host byte order: a slab is the file's bytes where they are mapped (one mapping per slab,
  // unmapped on release), page tables filled on the caller's read-ahead thread
  // (MADV_POPULATE_READ); no copy. Where the kernel cannot fill them (before Linux 5.14, or an
  // I/O error: the file shrank, a bad sector) the slab is read with pread instead, which reports
  // the error by name rather than a SIGBUS in a worker.
  const void* mapped_slab(uint32_t t, uint64_t z0, uint64_t nz) override {
    if (!map_slabs_) return nullptr;
    const uint64_t slice = info_.dims[0] * info_.dims[1] * elem_;
    const uint64_t pos = offset_ + (uint64_t(t) * info_.dims[2] + z0) * slice, at = pos / page_ * page_;
    const size_t len = size_t(pos + nz * slice - at);
    void* base = ::mmap(nullptr, len, PROT_READ, MAP_SHARED, fd_, off_t(at));
    if (base == MAP_FAILED) return nullptr;
    if (::madvise(base, len, MADV_POPULATE_READ) != 0) {
      ::munmap(base, len);
      return nullptr;
    }
    bytes_read_ += nz * slice;
    const void* p = static_cast<const unsigned char*>(base) + (pos - at);
    mappings_.push_back({p, base, len});
    return p;
  }
  void release_mapped(const void* data, uint64_t /*nz*/) override {
    for (size_t i = 0; i < mappings_.size(); ++i)
      if (mappings_[i].data == data) {
        ::munmap(mappings_[i].base, mappings_[i].len);
        mappings_.erase(mappings_.begin() + long(i));
        return;
      }
  }
  bool reads_bands() const override { return true; }
  // One read per slice: the band's rows of a slice are contiguous in the file.
  Status read_band(uint32_t t, uint64_t z0, uint64_t nz, uint64_t y0, uint64_t ny, void* dst) override {
    assert(t < info_.timesteps && z0 + nz <= info_.dims[2] && y0 + ny <= info_.dims[1]);
    const uint64_t row = info_.dims[0] * elem_, slice = row * info_.dims[1], n = row * ny;
    for (uint64_t z = 0; z < nz; ++z) {
      const uint64_t pos = offset_ + (uint64_t(t) * info_.dims[2] + z0 + z) * slice + y0 * row;
      if (auto s = pread_all(fd_, static_cast<unsigned char*>(dst) + z * n, size_t(n), pos, path_); !s) return s;
    }
    bytes_read_ += nz * n;
    if (big_endian_) byteswap_inplace(dst, size_t(nz * info_.dims[0] * ny), elem_);
    return Status::ok();
  }

  // Sparse: under half of the voxels' bytes have blocks on disk.
  bool sparse_input() override {
    struct stat st {};
    return ::fstat(fd_, &st) == 0 && uint64_t(st.st_blocks) * 512 < (uint64_t(st.st_size) - offset_) / 2;
  }
  // One read per row of the box (the box's rows are contiguous in the file, its slices are not).
  bool reads_boxes() const override { return true; }
  Status read_box(uint32_t t, uint64_t z0, uint64_t nz, uint64_t y0, uint64_t ny, uint64_t x0, uint64_t nx,
                  void* dst) override {
    assert(x0 + nx <= info_.dims[0]);
    if (x0 == 0 && nx == info_.dims[0]) return read_band(t, z0, nz, y0, ny, dst);
    const uint64_t row = info_.dims[0] * elem_, slice = row * info_.dims[1], n = nx * elem_;
    auto* out = static_cast<unsigned char*>(dst);
    for (uint64_t z = 0; z < nz; ++z)
      for (uint64_t y = 0; y < ny; ++y) {
        const uint64_t pos = offset_ + (uint64_t(t) * info_.dims[2] + z0 + z) * slice + (y0 + y) * row + x0 * elem_;
        if (auto s = pread_all(fd_, out + (z * ny + y) * n, size_t(n), pos, path_); !s) return s;
      }
    bytes_read_ += nz * ny * n;
    if (big_endian_) byteswap_inplace(dst, size_t(nz * ny * nx), elem_);
    return Status::ok();
  }
  // A hole of a sparse file reads as zeros: a box whose bytes lie in holes (no data before the end
  // of each of its byte ranges: a slice's rows for a full-width box, else each row) is zero
  // without being read.
  bool box_is_zero(uint32_t t, uint64_t z0, uint64_t nz, uint64_t y0, uint64_t ny, uint64_t x0, uint64_t nx) override {
    const uint64_t row = info_.dims[0] * elem_, slice = row * info_.dims[1];
    const bool full = x0 == 0 && nx == info_.dims[0];
    const uint64_t ranges = full ? 1 : ny, n = full ? row * ny : nx * elem_;
    for (uint64_t z = 0; z < nz; ++z)
      for (uint64_t r = 0; r < ranges; ++r) {
        const uint64_t pos = offset_ + (uint64_t(t) * info_.dims[2] + z0 + z) * slice + (y0 + r) * row + x0 * elem_;
        if (!in_hole(pos, n)) return false;
      }
    return true;
  }
  // True when bytes [pos, pos + n) lie in one hole. SEEK_DATA from pos names where the hole that
  // holds pos ends; that hole is remembered, so boxes walked in file order cost one lseek per hole
  // rather than one per row (a 2 TiB file of holes: one call, not 10^8).
  bool in_hole(uint64_t pos, uint64_t n) {
    if (pos >= hole_begin_ && pos + n <= hole_end_) return true;
    const off_t data = ::lseek(fd_, off_t(pos), SEEK_DATA);
    if (data < 0 && errno != ENXIO) return false;
    hole_begin_ = pos;
    hole_end_ = data < 0 ? UINT64_MAX : uint64_t(data);  // ENXIO: no data from pos to the end
    return pos + n <= hole_end_;
  }

  std::string path_;
  int fd_ = -1;
  struct Mapping {
    const void* data;  // the slab's first byte
    void* base;        // the page it lies on
    size_t len;
  };
  bool map_slabs_ = false;
  uint64_t page_ = 4096;
  std::vector<Mapping> mappings_;  // the slabs mapped and not yet released (at most two)
  VolumeInfo info_;
  uint64_t offset_ = 0;
  size_t elem_ = 1;
  bool big_endian_ = false;
  uint64_t bytes_read_ = 0;
  uint64_t hole_begin_ = 0, hole_end_ = 0;  // a hole found by in_hole (empty at first)
};

}  // namespace

bool is_directory(const std::string& path) {
  struct stat st {};
  return stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode);
}

Result<std::unique_ptr<VolumeReader>> open_raw_volume(const PathList& paths, const ReaderOptions& o) {
  if (paths.size() != 1) return error(ErrorCode::kInvalidArgument, "raw input takes exactly one file");
  const std::string& path = paths[0];
  if (!o.raw_dims || !o.raw_dtype) {
    return error(ErrorCode::kInvalidArgument, path + ": raw input needs --dims X,Y,Z[,T] and --dtype");
  }
  if (dtype_is_float(*o.raw_dtype) && *o.raw_dtype == DType::kF16) {
    return error(ErrorCode::kUnsupported, path + ": f16 raw input is not supported");
  }
  auto r = std::make_unique<RawReader>();
  r->path_ = path;
  const auto& d = *o.raw_dims;
  for (int a = 0; a < 4; ++a) {
    if (d[a] == 0) return error(ErrorCode::kInvalidArgument, path + ": --dims has a zero extent");
  }
  if (d[3] > UINT32_MAX) return error(ErrorCode::kInvalidArgument, path + ": too many time steps");
  r->info_.dims = {d[0], d[1], d[2]};
  r->info_.timesteps = uint32_t(d[3]);
  r->info_.dtype = *o.raw_dtype;
  r->elem_ = dtype_size(*o.raw_dtype);
  r->offset_ = o.raw_offset;
  r->big_endian_ = o.raw_big_endian;
  auto bytes = checked_volume_bytes(r->info_.dims, d[2], r->elem_, path);
  if (!bytes) return bytes.status();
  if (*bytes > UINT64_MAX / d[3] || *bytes * d[3] > UINT64_MAX - o.raw_offset) {
    return error(ErrorCode::kOutOfRange, path + ": dims x dtype size overflow 64 bits");
  }
  const uint64_t need = o.raw_offset + *bytes * d[3];
  r->fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (r->fd_ < 0) {
    return error(errno == ENOENT ? ErrorCode::kNotFound : ErrorCode::kIo,
                 path + ": cannot open: " + std::strerror(errno));
  }
  struct stat st {};
  if (fstat(r->fd_, &st) != 0) return error(ErrorCode::kIo, path + ": stat failed");
  if (uint64_t(st.st_size) < need) {
    return error(ErrorCode::kFormat, path + ": file has " + std::to_string(st.st_size) +
                                         " bytes but --dims, --dtype and --offset need " + std::to_string(need));
  }
  // Mapped where the bytes need no swap and every element lies aligned (the header offset a
  // multiple of the element size); else read_slab copies. The file must not shrink meanwhile.
  if ((!o.raw_big_endian || r->elem_ == 1) && o.raw_offset % r->elem_ == 0) {
    r->map_slabs_ = true;
    r->page_ = uint64_t(sysconf(_SC_PAGESIZE));
  }
  r->info_.description = "raw " + std::string(dtype_name(*o.raw_dtype)) +
                         (o.raw_big_endian ? " big-endian" : " little-endian") +
                         (o.raw_offset ? ", offset " + std::to_string(o.raw_offset) : "");
  return std::unique_ptr<VolumeReader>(std::move(r));
}

}  // namespace sokudo
