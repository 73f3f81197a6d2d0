#include "formats/io/hdf5_chunks.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cstring>
#include <mutex>
#include <vector>

#include "formats/archive/dtype.h"
#include "formats/io/hdf5_filters.h"

namespace sokudo {

struct Hdf5DirectChunks::Chunk {
  hsize_t offset[4] = {};  // first element, dataset coordinates
  bool allocated = false;
  uint32_t mask = 0;  // bit i set: filter i was not applied to this chunk
  // The chunk's bytes as stored in the file. Not a vector: H5Dread_chunk overwrites them, so a
  // zero fill on every growth would be wasted work.
  std::unique_ptr<unsigned char[]> stored;
  size_t size = 0, capacity = 0;
  void resize(size_t n) {
    if (n > capacity) {
      stored.reset(new unsigned char[n]);
      capacity = n;
    }
    size = n;
  }
};

namespace {

// Chunks fetched, then decoded in parallel, per batch: bounds the compressed bytes held at once.
constexpr size_t kBatchChunks = 64;

}  // namespace

Hdf5DirectChunks::~Hdf5DirectChunks() = default;

std::unique_ptr<Hdf5DirectChunks> Hdf5DirectChunks::make(hid_t dset, hid_t dcpl, hid_t memtype,
                                                         const Hdf5ChunkLayout& layout, std::string& why_not) {
  std::unique_ptr<Hdf5DirectChunks> d(new Hdf5DirectChunks());
  d->L_ = layout;
  d->chunk_bytes_ = layout.elem_size;
  for (int i = 0; i < layout.rank; ++i) d->chunk_bytes_ *= layout.chunk[i];
  const int n = H5Pget_nfilters(dcpl);
  for (int i = 0; i < n; ++i) {
    unsigned flags = 0, cd[16] = {}, config = 0;
    size_t ncd = 16;
    char name[64] = {};
    const int id = H5Pget_filter2(dcpl, unsigned(i), &flags, &ncd, cd, sizeof name, name, &config);
    auto f = hdf5_filter_for(id, name, cd, std::min<size_t>(ncd, 16), layout.elem_size, &why_not);
    if (!f) return nullptr;
    d->filters_.push_back(*f);
  }
  // Every stage but Fletcher-32 decodes to the chunk's size; a checksum taken before another
  // filter sits inside its output, which libhdf5 alone sizes.
  for (size_t i = 0; i + 1 < d->filters_.size(); ++i)
    if (d->filters_[i].kind == Hdf5FilterKind::kFletcher32) {
      why_not = "fletcher32 is applied before another filter";
      return nullptr;
    }
  // Only types whose stored bytes are the delivered value up to byte order: full-precision
  // integers and IEEE floats (libhdf5 converts anything else, e.g. 12-bit integers in 16 bits).
  const hid_t type = H5Dget_type(dset);
  const H5T_class_t c = type >= 0 ? H5Tget_class(type) : H5T_NO_CLASS;
  bool plain = false;
  if (c == H5T_INTEGER) {
    plain = H5Tget_precision(type) == 8 * H5Tget_size(type) && H5Tget_offset(type) == 0;
  } else if (c == H5T_FLOAT) {
    for (hid_t ieee : {H5T_IEEE_F32LE, H5T_IEEE_F32BE, H5T_IEEE_F64LE, H5T_IEEE_F64BE})
      plain |= H5Tequal(type, ieee) > 0;
  }
  if (type >= 0) H5Tclose(type);
  H5Eclear2(H5E_DEFAULT);
  if (!plain) {
    why_not = "elements that are not full-precision integers or IEEE floats are converted by libhdf5";
    return nullptr;
  }
  d->fill_.assign(layout.elem_size, 0);
  H5D_fill_value_t fv = H5D_FILL_VALUE_UNDEFINED;
  if (H5Pfill_value_defined(dcpl, &fv) < 0 ||
      (fv != H5D_FILL_VALUE_UNDEFINED && H5Pget_fill_value(dcpl, memtype, d->fill_.data()) < 0)) {
    H5Eclear2(H5E_DEFAULT);
    why_not = "its fill value cannot be read";
    return nullptr;
  }
  // read_box swaps whole boxes of a big-endian dataset at the end: keep the fill in stored order.
  if (layout.big_endian) byteswap_inplace(d->fill_.data(), 1, layout.elem_size);
  return d;
}

void Hdf5DirectChunks::list_allocated(hid_t dset) {
  const int r = L_.rank;
  hsize_t n = 0;
  const hid_t space = H5Dget_space(dset);  // HDF5 1.10 refuses H5S_ALL here
  listed_ = space >= 0 && H5Dget_num_chunks(dset, space, &n) >= 0 && n <= kMaxListedChunks ? 1 : -1;
  for (hsize_t i = 0; i < n && listed_ == 1; ++i) {
    hsize_t off[4] = {};
    unsigned mask = 0;
    haddr_t addr = HADDR_UNDEF;
    hsize_t size = 0;
    if (H5Dget_chunk_info(dset, space, i, off, &mask, &addr, &size) < 0) {
      listed_ = -1;
      break;
    }
    if (addr == HADDR_UNDEF || size == 0) continue;
    ++allocated_;
    // Chunk indices on every axis (a 4D dataset's chunks may hold several time steps).
    allocated_chunks_.insert({r == 4 ? off[0] / L_.chunk[0] : 0, off[r - 3] / L_.chunk[r - 3],
                              off[r - 2] / L_.chunk[r - 2], off[r - 1] / L_.chunk[r - 1]});
  }
  if (space >= 0) H5Sclose(space);
  H5Eclear2(H5E_DEFAULT);
}

bool Hdf5DirectChunks::mostly_unallocated(hid_t dset) {
  if (std::any_of(fill_.begin(), fill_.end(), [](unsigned char c) { return c != 0; })) return false;
  if (listed_ == 0) list_allocated(dset);
  if (listed_ != 1) return false;
  double chunks = 1;
  for (int a = 0; a < L_.rank; ++a) chunks *= double((L_.dims[a] + L_.chunk[a] - 1) / L_.chunk[a]);
  return double(allocated_) < chunks / 2;
}

bool Hdf5DirectChunks::box_is_zero(hid_t dset, uint32_t t, uint64_t z0, uint64_t nz, uint64_t y0, uint64_t ny,
                                   uint64_t x0, uint64_t nx) {
  if (std::any_of(fill_.begin(), fill_.end(), [](unsigned char c) { return c != 0; })) return false;
  if (listed_ == 0) list_allocated(dset);
  if (listed_ != 1) return false;
  const int r = L_.rank;
  const hsize_t cz = L_.chunk[r - 3], cy = L_.chunk[r - 2], cx = L_.chunk[r - 1];
  const hsize_t ct = r == 4 ? hsize_t(t) / L_.chunk[0] : 0;  // the time chunk holding step t
  for (uint64_t z = z0 / cz; z <= (z0 + nz - 1) / cz; ++z)
    for (uint64_t y = y0 / cy; y <= (y0 + ny - 1) / cy; ++y) {
      // The first allocated chunk of this chunk row at or after the box's first column.
      auto it = allocated_chunks_.lower_bound({ct, z, y, x0 / cx});
      if (it != allocated_chunks_.end() && (*it)[0] == ct && (*it)[1] == z && (*it)[2] == y &&
          (*it)[3] <= (x0 + nx - 1) / cx)
        return false;
    }
  return true;
}

Status Hdf5DirectChunks::fetch(hid_t dset, const hsize_t offset[4], Chunk& c, const std::string& where) const {
  std::copy(offset, offset + L_.rank, c.offset);
  unsigned mask = 0;
  haddr_t addr = HADDR_UNDEF;
  hsize_t size = 0;
  if (H5Dget_chunk_info_by_coord(dset, offset, &mask, &addr, &size) < 0) {
    H5Eclear2(H5E_DEFAULT);
    return error(ErrorCode::kFormat, where + ": cannot look up the chunk at z " + std::to_string(offset[L_.rank - 3]) +
                                         ", y " + std::to_string(offset[L_.rank - 2]) + ", x " +
                                         std::to_string(offset[L_.rank - 1]) + " (a damaged chunk index)");
  }
  c.allocated = addr != HADDR_UNDEF && size > 0;
  if (!c.allocated) return Status::ok();
  // A stored chunk can exceed its decoded size only by filter overhead; far more is damage.
  if (size > 2 * chunk_bytes_ + 4096) {
    return error(ErrorCode::kFormat, where + ": a chunk claims " + std::to_string(size) + " stored bytes for " +
                                         std::to_string(chunk_bytes_) + " decoded (a damaged file)");
  }
  c.resize(size_t(size));
  uint32_t filters = 0;
  if (H5Dread_chunk(dset, H5P_DEFAULT, offset, &filters, c.stored.get()) < 0) {
    H5Eclear2(H5E_DEFAULT);
    return error(ErrorCode::kFormat,
                 where + ": reading the chunk at z " + std::to_string(offset[L_.rank - 3]) + " failed");
  }
  c.mask = filters;
  return Status::ok();
}

Status Hdf5DirectChunks::decode(Chunk& c, std::vector<unsigned char>& out, std::vector<unsigned char>& tmp,
                                const std::string& where) const {
  unsigned char* data = c.stored.get();
  size_t n = c.size;
  auto damaged = [&](const std::string& what) {
    return error(ErrorCode::kFormat, where + ": the chunk at z " + std::to_string(c.offset[L_.rank - 3]) + ", y " +
                                         std::to_string(c.offset[L_.rank - 2]) + ", x " +
                                         std::to_string(c.offset[L_.rank - 1]) + " " + what + " (a damaged file)");
  };
  for (size_t i = filters_.size(); i-- > 0;) {
    if (c.mask & (1u << i)) continue;
    std::vector<unsigned char>& dst = data == out.data() ? tmp : out;
    bool in_place = false;
    const std::string what = undo_hdf5_filter(filters_[i], data, &n, dst, L_.elem_size, chunk_bytes_, &in_place);
    if (!what.empty()) return damaged(what);
    if (!in_place) data = dst.data();
  }
  if (n != chunk_bytes_)
    return damaged("decodes to " + std::to_string(n) + " bytes, not " + std::to_string(chunk_bytes_));
  if (data != out.data()) out.assign(data, data + n);
  return Status::ok();
}

void Hdf5DirectChunks::place(const Chunk& c, const unsigned char* data, const Box& b, unsigned char* dst) const {
  const int a = L_.rank - 3;
  const hsize_t cz = L_.chunk[a], cy = L_.chunk[a + 1], cx = L_.chunk[a + 2];
  const hsize_t tt = a ? b.t - c.offset[0] : 0;
  const hsize_t zb = std::max<hsize_t>(b.z0, c.offset[a]), ze = std::min<hsize_t>(b.z0 + b.nz, c.offset[a] + cz);
  const hsize_t cy0 = c.offset[a + 1], yb = std::max<hsize_t>(b.y0, cy0);
  const hsize_t ye = std::min<hsize_t>({L_.dims[a + 1], cy0 + cy, b.y0 + b.ny});
  const hsize_t cx0 = c.offset[a + 2], xb = std::max<hsize_t>(b.x0, cx0);
  const hsize_t xe = std::min<hsize_t>({L_.dims[a + 2], cx0 + cx, b.x0 + b.nx});
  const size_t es = L_.elem_size, row = size_t(xe - xb) * es;
  const bool zero_fill = std::all_of(fill_.begin(), fill_.end(), [](unsigned char v) { return v == 0; });
  for (hsize_t z = zb; z < ze; ++z)
    for (hsize_t y = yb; y < ye; ++y) {
      const size_t from = size_t(((tt * cz + (z - c.offset[a])) * cy + (y - cy0)) * cx + (xb - cx0)) * es;
      const size_t to = size_t(((z - b.z0) * b.ny + (y - b.y0)) * b.nx + (xb - b.x0)) * es;
      if (data)
        std::memcpy(dst + to, data + from, row);
      else if (zero_fill)
        std::memset(dst + to, 0, row);
      else
        for (size_t k = 0; k < row; k += es) std::memcpy(dst + to + k, fill_.data(), es);
    }
}

// The first element of each chunk that box b meets, z-major.
std::vector<hsize_t> Hdf5DirectChunks::chunks_meeting(const Box& b) const {
  const int a = L_.rank - 3;
  const hsize_t cz = L_.chunk[a], cy = L_.chunk[a + 1], cx = L_.chunk[a + 2];
  std::vector<hsize_t> firsts;
  for (hsize_t z = b.z0 / cz * cz; z < b.z0 + b.nz; z += cz)
    for (hsize_t y = b.y0 / cy * cy; y < b.y0 + b.ny; y += cy)
      for (hsize_t x = b.x0 / cx * cx; x < b.x0 + b.nx; x += cx)
        firsts.insert(firsts.end(), {a ? b.t / L_.chunk[0] * L_.chunk[0] : 0, z, y, x});
  return firsts;
}

Status Hdf5DirectChunks::read_box(hid_t dset, uint32_t t, uint64_t z0, uint64_t nz, uint64_t y0, uint64_t ny, void* dst,
                                  const std::string& where, uint64_t x0, uint64_t nx) {
  const int a = L_.rank - 3;
  const Box b{t, z0, nz, y0, ny, x0, nx ? nx : L_.dims[a + 2] - x0};
  const std::vector<hsize_t> firsts = chunks_meeting(b);
  const size_t count = firsts.size() / 4;
  auto* out = static_cast<unsigned char*>(dst);
  for (size_t first = 0; first < count; first += kBatchChunks) {
    const size_t n = std::min(kBatchChunks, count - first);
    batch_.resize(std::max(batch_.size(), n));
    std::vector<const std::vector<unsigned char>*> cached(n, nullptr);
    for (size_t i = 0; i < n; ++i) {
      const hsize_t* f = &firsts[(first + i) * 4];
      const ChunkKey key{f[0], f[1], f[2], f[3]};
      const hsize_t* o = a ? f : f + 1;  // 3D: (z, y, x)
      if (auto it = cache_.find(key); it != cache_.end()) {
        cached[i] = &it->second;
        std::copy(o, o + L_.rank, batch_[i].offset);  // where place() puts it
        continue;
      }
      SOKUDO_TRY(fetch(dset, o, batch_[i], where));
    }
    SOKUDO_TRY(decode_and_place(b, n, cached, out, where));
  }
  if (L_.big_endian && L_.elem_size > 1) byteswap_inplace(dst, size_t(nz * ny * b.nx), L_.elem_size);
  return Status::ok();
}

// Decodes the batch's fetched chunks on the pool and places every chunk of the batch (cached ones
// from the cache); with a cache, the decoded chunks are kept, the oldest dropped first.
Status Hdf5DirectChunks::decode_and_place(const Box& b, size_t n,
                                          const std::vector<const std::vector<unsigned char>*>& cached,
                                          unsigned char* out, const std::string& where) {
  const bool keep = cache_limit_ > 0;
  if (keep) decoded_.resize(std::max(decoded_.size(), n));
  std::mutex m;
  Status failed;
  tbb::parallel_for(size_t(0), n, [&](size_t i) {
    if (cached[i]) return place(batch_[i], cached[i]->empty() ? nullptr : cached[i]->data(), b, out);
    thread_local std::vector<unsigned char> own, tmp;
    std::vector<unsigned char>& decoded = keep ? decoded_[i] : own;
    Chunk& c = batch_[i];
    if (!c.allocated) {
      decoded.clear();
      return place(c, nullptr, b, out);
    }
    const Status s = decode(c, decoded, tmp, where);
    if (!s.is_ok()) {
      std::lock_guard<std::mutex> l(m);
      if (failed.is_ok()) failed = s;
      return;
    }
    place(c, decoded.data(), b, out);
  });
  SOKUDO_TRY(failed);
  if (!keep) return Status::ok();
  for (size_t i = 0; i < n; ++i) {
    if (cached[i]) continue;
    const Chunk& c = batch_[i];
    const ChunkKey key{L_.rank == 4 ? c.offset[0] : 0, c.offset[L_.rank - 3], c.offset[L_.rank - 2],
                       c.offset[L_.rank - 1]};
    cache_[key] = std::move(decoded_[i]);
    order_.push_back(key);
    while (order_.size() > cache_limit_) {
      cache_.erase(order_.front());
      order_.pop_front();
    }
  }
  return Status::ok();
}

void Hdf5DirectChunks::set_cache_chunks(size_t n) {
  cache_limit_ = n;
  cache_.clear();
  order_.clear();
}

}  // namespace sokudo
