// HDF5 volume reader: DXchange (/exchange/data), MINC2 (/minc-2.0/image/0/image) or any 3D/4D
// numeric dataset, read in chunk-aligned slabs through a chunk cache sized to the slab.
//
// HDF5 dims are C order: (z, y, x) or (t, z, y, x); x is fastest, matching read_slab's layout, so
// each slab is one hyperslab H5Dread straight into the caller's buffer. Stored types of either
// byte order are read with the native memory type of the same size and signedness, so HDF5
// converts byte order.
//
// Speed (see BUILD-NOTES.md, "HDF5 reading speed"): the default 1 MiB chunk cache is 70-130x
// slower on chunked files, so set_slab_depth() reopens the dataset with a cache that holds every
// chunk a slab touches. HDF5's chunk cache is a hash table that evicts on collision (H5Dchunk.c,
// H5D__chunk_hash_val: the hash is the chunk's coordinates packed into power-of-two bit fields,
// modulo nslots), so nslots is a prime above the span of hash values one slab's chunks cover.
//
// Sources: HDF5 1.10 reference manual (H5Pset_chunk_cache, H5Ovisit2, H5Dread); DXchange format
// (De Carlo et al., J. Synchrotron Rad. 21, 2014); MINC2 file layout (McConnell Brain Imaging
// Centre, minc-2.0 group structure).
#include <hdf5.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <thread>
#include <utility>

#include "formats/io/hdf5_chunks.h"
#include "formats/io/hdf5_geometry.h"
#include "formats/io/hdf5_util.h"
#include "formats/io/volume_readers_builtin.h"

namespace sokudo {

namespace {

// HDF5 prints its error stack to stderr by default; we report through Status instead. The
// library is built thread-safe, which makes this setting per thread: every entry point calls it.
void silence_hdf5() { H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr); }

// The outermost and innermost descriptions of the current error stack, e.g. "unable to open
// file: file signature not found"; clears the stack.
std::string h5_error_text() {
  std::vector<std::string> descs;
  H5Ewalk2(
      H5E_DEFAULT, H5E_WALK_DOWNWARD,
      [](unsigned, const H5E_error2_t* e, void* data) -> herr_t {
        auto& v = *static_cast<std::vector<std::string>*>(data);
        std::string d = e->desc ? e->desc : "";
        char minor[128] = {};
        if (d.empty() && H5Eget_msg(e->min_num, nullptr, minor, sizeof minor) > 0) d = minor;
        v.push_back(std::move(d));
        return 0;
      },
      &descs);
  H5Eclear2(H5E_DEFAULT);
  if (descs.empty()) return "HDF5 call failed";
  if (descs.size() == 1 || descs.front() == descs.back()) return descs.front();
  return descs.front() + ": " + descs.back();
}

struct ElementType {
  DType dtype;
  hid_t memtype;  // a library-owned native type, or `owned`
  bool big_endian;
  H5Id owned;  // the memory type where it is not a library constant (enums)
};

const char* class_name(H5T_class_t c) {
  switch (c) {
    case H5T_INTEGER:
      return "integer";
    case H5T_FLOAT:
      return "float";
    case H5T_TIME:
      return "time";
    case H5T_STRING:
      return "string";
    case H5T_BITFIELD:
      return "bitfield";
    case H5T_OPAQUE:
      return "opaque";
    case H5T_COMPOUND:
      return "compound";
    case H5T_REFERENCE:
      return "reference";
    case H5T_ENUM:
      return "enum";
    case H5T_VLEN:
      return "variable-length";
    case H5T_ARRAY:
      return "array";
    default:
      return "unknown";
  }
}

// Maps a stored datatype to the DType and native memory type read_slab delivers; an error names
// the stored type.
Result<ElementType> element_type(hid_t type) {
  const H5T_class_t c = H5Tget_class(type);
  const size_t size = H5Tget_size(type);
  const bool be = (c == H5T_INTEGER || c == H5T_FLOAT) && H5Tget_order(type) == H5T_ORDER_BE;
  if (c == H5T_INTEGER) {
    const bool sign = H5Tget_sign(type) == H5T_SGN_2;
    switch (size) {
      case 1:
        return ElementType{sign ? DType::kI8 : DType::kU8, sign ? H5T_NATIVE_INT8 : H5T_NATIVE_UINT8, be, {}};
      case 2:
        return ElementType{sign ? DType::kI16 : DType::kU16, sign ? H5T_NATIVE_INT16 : H5T_NATIVE_UINT16, be, {}};
      case 4:
        return ElementType{sign ? DType::kI32 : DType::kU32, sign ? H5T_NATIVE_INT32 : H5T_NATIVE_UINT32, be, {}};
      case 8:
        return ElementType{sign ? DType::kI64 : DType::kU64, sign ? H5T_NATIVE_INT64 : H5T_NATIVE_UINT64, be, {}};
      default:
        break;
    }
    return error(ErrorCode::kUnsupported, std::to_string(size) + "-byte integers are not supported");
  }
  if (c == H5T_FLOAT) {
    if (size == 4) return ElementType{DType::kF32, H5T_NATIVE_FLOAT, be, {}};
    if (size == 8) return ElementType{DType::kF64, H5T_NATIVE_DOUBLE, be, {}};
    return error(ErrorCode::kUnsupported, std::to_string(size) + "-byte floats are not supported (only 32 and 64 bit)");
  }
  if (c == H5T_ENUM) {
    // An enum of integers (h5py writes numpy bool this way) delivers its integer values. HDF5
    // converts enums only to enums, matching members by name, so the memory type is the native
    // form of the same enum.
    H5Id base(H5Tget_super(type), H5Tclose);
    if (base.valid() && H5Tget_class(base.get()) == H5T_INTEGER) {
      auto b = element_type(base.get());
      H5Id native(H5Tget_native_type(type, H5T_DIR_ASCEND), H5Tclose);
      if (b && native.valid()) {
        const hid_t m = native.get();
        return ElementType{b->dtype, m, b->big_endian, std::move(native)};
      }
    }
    H5Eclear2(H5E_DEFAULT);
    return error(ErrorCode::kUnsupported, "element type is an enum whose base is not a 1 to 8 byte integer");
  }
  return error(ErrorCode::kUnsupported,
               std::string("element type is ") + class_name(c) + ", not a number (integer or float of 8 to 64 bits)");
}

bool is_numeric(hid_t type) { return bool(element_type(type)); }

// "3D (20, 30, 40) u16" in HDF5's own (C) order, as h5dump and h5py show it.
std::string describe_dataset(hid_t dset) {
  H5Id space(H5Dget_space(dset), H5Sclose);
  H5Id type(H5Dget_type(dset), H5Tclose);
  if (!space.valid() || !type.valid()) return "unreadable";
  const int rank = H5Sget_simple_extent_ndims(space.get());
  std::string s;
  if (rank >= 0 && rank <= H5S_MAX_RANK) {
    hsize_t d[H5S_MAX_RANK] = {};
    H5Sget_simple_extent_dims(space.get(), d, nullptr);
    s = std::to_string(rank) + "D (";
    for (int i = 0; i < rank; ++i) s += (i ? ", " : "") + std::to_string(d[i]);
    s += ")";
  }
  auto et = element_type(type.get());
  s += " ";
  s += et ? dtype_name(et->dtype) : class_name(H5Tget_class(type.get()));
  return s;
}

struct DatasetScan {
  std::vector<std::string> candidates;  // 3D/4D numeric datasets
  std::vector<std::string> others;      // every other dataset, described
  bool complete = true;                 // false: libhdf5 failed part-way through the file's objects
};

DatasetScan scan_datasets(hid_t file) {
  DatasetScan scan;
  const herr_t visited = H5Ovisit2(
      file, H5_INDEX_NAME, H5_ITER_INC,
      [](hid_t obj, const char* name, const H5O_info_t* info, void* data) -> herr_t {
        if (info->type != H5O_TYPE_DATASET) return 0;
        auto& sc = *static_cast<DatasetScan*>(data);
        const std::string path = std::string("/") + name;
        H5Id d(H5Dopen2(obj, name, H5P_DEFAULT), H5Dclose);
        if (!d.valid()) {
          H5Eclear2(H5E_DEFAULT);
          sc.others.push_back(path + " (unreadable)");
          return 0;
        }
        H5Id space(H5Dget_space(d.get()), H5Sclose);
        H5Id type(H5Dget_type(d.get()), H5Tclose);
        const int rank = space.valid() ? H5Sget_simple_extent_ndims(space.get()) : -1;
        if ((rank == 3 || rank == 4) && type.valid() && is_numeric(type.get())) {
          sc.candidates.push_back(path);
        } else {
          sc.others.push_back(path + " " + describe_dataset(d.get()));
        }
        return 0;
      },
      &scan, H5O_INFO_BASIC);
  scan.complete = visited >= 0;
  H5Eclear2(H5E_DEFAULT);
  return scan;
}

// The error for a file whose object tree libhdf5 could not walk (damaged metadata: a mutated
// file made its metadata cache ask malloc for 2^48 bytes, which failed), instead of a misleading
// "no datasets".
Status incomplete_scan(const std::string& path, const DatasetScan& scan) {
  const size_t found = scan.candidates.size() + scan.others.size();
  return error(ErrorCode::kFormat,
               path + ": libhdf5 failed while listing the file's objects (damaged metadata)" +
                   (found ? "; " + std::to_string(found) + " dataset(s) were listed before that" : ""));
}

std::string join_described(hid_t file, const std::vector<std::string>& paths) {
  std::string s;
  for (const auto& p : paths) {
    H5Id d(H5Dopen2(file, p.c_str(), H5P_DEFAULT), H5Dclose);
    s += (s.empty() ? "" : ", ") + p + (d.valid() ? " " + describe_dataset(d.get()) : "");
  }
  H5Eclear2(H5E_DEFAULT);
  return s;
}

std::string join(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : ", ") + x;
  return s;
}

uint64_t next_prime(uint64_t n) {
  auto prime = [](uint64_t v) {
    if (v < 2) return false;
    for (uint64_t d = 2; d * d <= v; ++d) {
      if (v % d == 0) return false;
    }
    return true;
  };
  while (!prime(n)) ++n;
  return n;
}

// The smallest power of two >= v, or cap if that is larger.
uint64_t power2_up(uint64_t v, uint64_t cap) {
  uint64_t p = 1;
  while (p < v && p < cap) p <<= 1;
  return p;
}

class Hdf5Reader final : public VolumeReader {
 public:
  ~Hdf5Reader() override {
    dset_.reset();
    file_.reset();
  }
  const VolumeInfo& info() const override { return info_; }
  const char* format_name() const override { return "hdf5"; }
  uint64_t preferred_slab_depth() const override { return chunked_ ? chunk_[rank_ - 3] : 1; }
  uint64_t bytes_read() const override { return bytes_read_; }

  void set_slab_depth(uint64_t depth) override {
    depth_ = depth;
    size_cache(depth, 0);
  }
  void set_band_rows(uint64_t rows) override { size_cache(depth_, rows); }

  // Sizes the chunk cache for slabs of `depth` slices, read whole (rows 0) or in bands of `rows`.
  void size_cache(uint64_t depth, uint64_t rows) {
    silence_hdf5();
    if (!chunked_ || depth == 0) return;
    // Chunks one slab touches: a full layer in x and y, times the chunk layers in z that one of
    // the slabs [i * depth, (i + 1) * depth) meets: depth / cz where chunks tile the slab, 1
    // where a slab lies inside one chunk layer, else at most ceil(depth / cz) + 1. A 4D chunk
    // may also span time steps, which makes it larger, not more numerous. A band of rows meets
    // the chunk rows the same way in y. Chunks larger than that footprint are decoded again for
    // each later band (in the quadtree order of tools/volume_tiles.cpp) that meets them after
    // they were evicted: slower, never wrong.
    const uint64_t cx = chunk_[rank_ - 1], cy = chunk_[rank_ - 2], cz = chunk_[rank_ - 3];
    const auto meets = [](uint64_t n, uint64_t c) { return n % c == 0 ? n / c : c % n == 0 ? 1 : n / c + 2; };
    const uint64_t nx = (info_.dims[0] + cx - 1) / cx, ny_all = (info_.dims[1] + cy - 1) / cy;
    // Bands: the chunks that the four bands of one level-1 tile meet (two bands of rows, two
    // layers), which the quadtree reads one after another.
    const uint64_t ny = rows ? std::min(ny_all, meets(2 * rows, cy)) : ny_all;
    const uint64_t layers = (info_.dims[2] + cz - 1) / cz;
    const uint64_t nz = std::min(layers, meets(rows ? 2 * depth : depth, cz));
    if (direct_) direct_->set_cache_chunks(rows ? size_t(nx * ny * nz) : 0);
    // No overflow: nx * ny * nz <= x * y * z elements, which checked_volume_bytes bounded.
    const uint64_t chunks = nx * ny * nz;
    uint64_t chunk_bytes = elem_size_;  // HDF5 keeps a chunk under 4 GiB: no overflow either
    for (int i = 0; i < rank_; ++i) chunk_bytes *= chunk_[i];
    const uint64_t bytes = chunks > UINT64_MAX / chunk_bytes ? UINT64_MAX : chunks * chunk_bytes;
    // The hash of a chunk packs its (t, z, y, x) chunk coordinates into power-of-two fields; one
    // slab covers nz * 2^by * 2^bx consecutive hash values, all distinct modulo nslots when
    // nslots is at least that span. Past 2^24 slots (128 MiB of table) collisions are accepted.
    const uint64_t cap = 1ull << 24;
    const uint64_t layer_span = power2_up(ny_all, cap) * power2_up(nx, cap);  // <= 2^48
    const uint64_t span = layer_span >= cap ? cap : std::min(cap, layer_span * std::min(nz, cap));
    const uint64_t slots = next_prime(std::min(cap, std::max<uint64_t>({span + 1, std::min(cap, chunks) * 10, 521})));
    H5Id dapl(H5Pcreate(H5P_DATASET_ACCESS), H5Pclose);
    // w0 = 1: chunks read in full are evicted first; those straddling two slabs stay.
    if (!dapl.valid() ||
        H5Pset_chunk_cache(dapl.get(), size_t(slots), size_t(std::min<uint64_t>(bytes, SIZE_MAX)), 1.0) < 0) {
      H5Eclear2(H5E_DEFAULT);
      return;
    }
    // Close first: opening a dataset that is already open shares its cache and ignores dapl.
    dset_.reset();
    dset_ = H5Id(H5Dopen2(file_.get(), dataset_.c_str(), dapl.get()), H5Dclose);
    if (!dset_.valid()) {  // fall back to the default cache; reads still work, slower
      H5Eclear2(H5E_DEFAULT);
      dset_ = H5Id(H5Dopen2(file_.get(), dataset_.c_str(), H5P_DEFAULT), H5Dclose);
      return;
    }
    cache_bytes_ = bytes;
  }

  // A slab is the band of every row.
  Status read_slab(uint32_t t, uint64_t z0, uint64_t nz, void* dst) override {
    return read_band(t, z0, nz, 0, info_.dims[1], dst);
  }

  // Through the direct chunk path where it applies (for bands, decoded chunks kept for the next
  // bands that meet them), else H5Dread with the chunk cache sized to the slab or band.
  bool reads_bands() const override { return true; }
  bool sparse_input() override { return direct_ && direct_->mostly_unallocated(dset_.get()); }
  bool box_is_zero(uint32_t t, uint64_t z0, uint64_t nz, uint64_t y0, uint64_t ny, uint64_t x0, uint64_t nx) override {
    return direct_ && direct_->box_is_zero(dset_.get(), t, z0, nz, y0, ny, x0, nx);
  }
  // Columns through the direct chunk path only (H5Dread keeps full-width bands).
  bool reads_boxes() const override { return direct_ != nullptr; }
  Status read_box(uint32_t t, uint64_t z0, uint64_t nz, uint64_t y0, uint64_t ny, uint64_t x0, uint64_t nx,
                  void* dst) override {
    if (!direct_ || (x0 == 0 && nx == info_.dims[0])) return VolumeReader::read_box(t, z0, nz, y0, ny, x0, nx, dst);
    silence_hdf5();
    SOKUDO_TRY(direct_->read_box(dset_.get(), t, z0, nz, y0, ny, dst, path_ + ": dataset " + dataset_, x0, nx));
    bytes_read_ += nz * ny * nx * elem_size_;
    return Status::ok();
  }
  Status read_band(uint32_t t, uint64_t z0, uint64_t nz, uint64_t y0, uint64_t ny, void* dst) override {
    assert(t < info_.timesteps && z0 + nz <= info_.dims[2] && y0 + ny <= info_.dims[1]);
    silence_hdf5();
    if (nz == 0 || ny == 0) return Status::ok();
    if (direct_) {
      SOKUDO_TRY(direct_->read_box(dset_.get(), t, z0, nz, y0, ny, dst, path_ + ": dataset " + dataset_));
      bytes_read_ += nz * ny * info_.dims[0] * elem_size_;
      return Status::ok();
    }
    return read_hyperslab(t, z0, nz, y0, ny, dst);
  }

  Status read_hyperslab(uint32_t t, uint64_t z0, uint64_t nz, uint64_t y0, uint64_t ny, void* dst) {
    H5Id fspace(H5Dget_space(dset_.get()), H5Sclose);
    hsize_t start[4] = {}, count[4] = {};
    int a = 0;
    if (rank_ == 4) {
      start[a] = t;
      count[a++] = 1;
    }
    start[a] = z0;
    count[a++] = nz;
    start[a] = y0;
    count[a++] = ny;
    count[a++] = info_.dims[0];
    const hsize_t n = hsize_t(nz * ny * info_.dims[0]);
    // The memory space has the selection's own shape: with any other shape (a flat 1D one, say)
    // HDF5 maps chunks to memory element by element, ~100x slower on chunked datasets.
    H5Id mspace(H5Screate_simple(rank_, count, nullptr), H5Sclose);
    if (!fspace.valid() || !mspace.valid() ||
        H5Sselect_hyperslab(fspace.get(), H5S_SELECT_SET, start, nullptr, count, nullptr) < 0 ||
        H5Dread(dset_.get(), memtype_, mspace.get(), fspace.get(), H5P_DEFAULT, dst) < 0) {
      return error(
          ErrorCode::kFormat,
          path_ + ": dataset " + dataset_ + ": reading z " + std::to_string(z0) + ".." + std::to_string(z0 + nz - 1) +
              (ny < info_.dims[1] ? ", y " + std::to_string(y0) + ".." + std::to_string(y0 + ny - 1) : std::string()) +
              (rank_ == 4 ? " of time step " + std::to_string(t) : "") + " failed: " + h5_error_text());
    }
    bytes_read_ += n * elem_size_;
    return Status::ok();
  }

  std::string path_, dataset_;
  uint64_t depth_ = 0;  // slab depth the caller reads in (set_slab_depth)
  H5Id file_, dset_;
  VolumeInfo info_;
  int rank_ = 3;
  bool chunked_ = false;
  hsize_t chunk_[4] = {1, 1, 1, 1};
  hid_t memtype_ = H5I_INVALID_HID;
  H5Id owned_memtype_;
  size_t elem_size_ = 1;
  uint64_t bytes_read_ = 0;
  uint64_t cache_bytes_ = 0;
  std::unique_ptr<Hdf5DirectChunks> direct_;  // null: every slab through H5Dread
};

// The dataset to read: the one asked for, else /exchange/data, else MINC2's image, else the only
// 3D/4D numeric dataset.
Result<std::string> pick_dataset(hid_t file, const std::string& path, const std::string& asked) {
  if (!asked.empty()) {
    const std::string p = asked[0] == '/' ? asked : "/" + asked;
    if (is_dataset_at(file, p)) return p;
    const DatasetScan scan = scan_datasets(file);
    if (!scan.complete) return incomplete_scan(path, scan);
    std::vector<std::string> all = scan.candidates;
    all.insert(all.end(), scan.others.begin(), scan.others.end());
    return error(ErrorCode::kNotFound,
                 path + ": no dataset '" + p + "' (--dataset)" +
                     (link_path_exists(file, p) ? ": that path is a group" : "") +
                     (all.empty() ? "; the file has no datasets" : "; datasets in the file: " + join(all)));
  }
  for (const char* p : {"/exchange/data", "/minc-2.0/image/0/image"}) {
    if (is_dataset_at(file, p)) return std::string(p);
  }
  const DatasetScan scan = scan_datasets(file);
  if (!scan.complete) return incomplete_scan(path, scan);
  if (scan.candidates.size() == 1) return scan.candidates[0];
  if (scan.candidates.empty()) {
    return error(ErrorCode::kNotFound, path + ": no 3D or 4D numeric dataset (and no /exchange/data)" +
                                           (scan.others.empty() ? std::string("; the file has no datasets")
                                                                : "; datasets in the file: " + join(scan.others)));
  }
  return error(ErrorCode::kNotFound, path +
                                         ": several 3D/4D datasets and no /exchange/data; choose one with --dataset: " +
                                         join_described(file, scan.candidates));
}

std::string filter_list(hid_t dcpl, Status& unavailable, const std::string& where) {
  std::string s;
  const int n = H5Pget_nfilters(dcpl);
  for (int i = 0; i < n; ++i) {
    unsigned flags = 0, cd[8] = {}, filter_config = 0;
    size_t ncd = 8;
    char name[64] = {};
    const H5Z_filter_t id = H5Pget_filter2(dcpl, unsigned(i), &flags, &ncd, cd, sizeof name, name, &filter_config);
    std::string label;
    switch (id) {
      case H5Z_FILTER_DEFLATE:
        label = "gzip " + std::to_string(ncd > 0 ? cd[0] : 0);
        break;
      case H5Z_FILTER_SHUFFLE:
        label = "shuffle";
        break;
      case H5Z_FILTER_SZIP:
        label = "szip";
        break;
      case H5Z_FILTER_FLETCHER32:
        label = "fletcher32";
        break;
      case H5Z_FILTER_NBIT:
        label = "nbit";
        break;
      case H5Z_FILTER_SCALEOFFSET:
        label = "scaleoffset";
        break;
      case 32001:
        label = "blosc";
        break;
      case 32004:
        label = "lz4";
        break;
      case 32008:
        label = ncd > 4 && cd[4] == 2 ? "bitshuffle-lz4" : "bitshuffle";
        break;
      case 32015:
        label = "zstd";
        break;
      default:
        label = name[0] ? std::string(name) + " (filter " + std::to_string(id) + ")" : "filter " + std::to_string(id);
    }
    if (unavailable.is_ok() && H5Zfilter_avail(id) <= 0) {
      unavailable =
          error(ErrorCode::kUnsupported,
                where + " is compressed with " + label + ", which this HDF5 library cannot decode (it has " +
                    "deflate/gzip, shuffle, szip, fletcher32, nbit and scaleoffset; plugins such as Blosc, LZ4 or " +
                    "Zstandard are not installed)");
    }
    s += (s.empty() ? "" : "+") + label;
  }
  H5Eclear2(H5E_DEFAULT);
  return s;
}

}  // namespace

bool probe_hdf5(const unsigned char* head, size_t n) {
  // The superblock signature sits at offset 0, or 512, 1024, ... after a user block.
  static const unsigned char sig[8] = {0x89, 'H', 'D', 'F', '\r', '\n', 0x1a, '\n'};
  for (size_t off = 0; off + 8 <= n; off = off ? off * 2 : 512) {
    if (std::memcmp(head + off, sig, 8) == 0) return true;
  }
  return false;
}

namespace {

Result<std::unique_ptr<VolumeReader>> open_in_process(const std::string& path, const ReaderOptions& options);

// libhdf5 trusts the metadata it parses: a damaged or hostile file can make it crash (a fuzz find:
// a local heap at an undefined address makes it memcpy to address 0, tests/fuzz/hdf5/) where no
// check of ours can reach first, since the metadata is parsed lazily inside its cache. So the file
// is opened once in a child process (fork) that does everything opening does (superblock, object
// walk, dataset, dataspace, type, layout, filters) and exits; only if the child finished is the
// file opened here. A child killed by a signal, or still busy after kMetadataSeconds, makes the
// file a clear error instead of a crash or a hang. (At open no other thread is inside libhdf5,
// whose global lock the child inherits.)
constexpr int kMetadataSeconds = 120;
constexpr int kChildOpenFailed = 3;  // the child's exit status when opening returned an error

Status open_in_child(const std::string& path, const ReaderOptions& options) {
  const pid_t pid = fork();
  if (pid < 0) return Status();  // cannot fork: open in process as before
  if (pid == 0) {
    // The default action for faults, so a crash ends the child quietly (MPI runtimes install
    // handlers that print a backtrace) and the parent reports it once.
    for (int sig : {SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGABRT}) signal(sig, SIG_DFL);
    const rlimit no_core{0, 0};  // a crash on a hostile file leaves no core file behind
    setrlimit(RLIMIT_CORE, &no_core);
    prctl(PR_SET_PDEATHSIG, SIGKILL);  // and no child outlives a killed conversion
    auto r = open_in_process(path, options);
    // Not 1: a sanitizer reporting a crash exits with 1. No atexit handlers, no stdio flushing:
    // the parent owns both.
    _exit(r ? 0 : kChildOpenFailed);
  }
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(kMetadataSeconds);
  int status = 0;
  for (auto wait = std::chrono::microseconds(200);; wait = std::min(wait * 2, std::chrono::microseconds(100000))) {
    const pid_t w = waitpid(pid, &status, WNOHANG);
    if (w == pid) break;
    if (w < 0 && errno != EINTR) return Status();
    if (std::chrono::steady_clock::now() > deadline) {
      kill(pid, SIGKILL);
      waitpid(pid, &status, 0);
      return error(ErrorCode::kFormat, path + ": libhdf5 did not finish reading the file's metadata within " +
                                           std::to_string(kMetadataSeconds) + " s (a damaged file?)");
    }
    std::this_thread::sleep_for(wait);
  }
  // Only a signal is libhdf5 crashing: any exit status (0, kChildOpenFailed, or a sanitizer's
  // report of a bug in sokudo's own code, which must not pass for a damaged file) is reproduced
  // by opening in process.
  if (WIFSIGNALED(status)) {
    const int sig = WTERMSIG(status);
    return error(ErrorCode::kFormat, path + ": libhdf5 crashed reading the file's metadata (signal " +
                                         std::to_string(sig) + ", " + strsignal(sig) + "): the file is damaged" +
                                         (sig == SIGKILL ? ", or the machine ran out of memory" : ""));
  }
  return Status();  // it finished: opening here gives the same result, and the same error if any
}

}  // namespace

Result<std::unique_ptr<VolumeReader>> open_hdf5_volume(const PathList& paths, const ReaderOptions& options) {
  if (paths.size() != 1) return error(ErrorCode::kInvalidArgument, "HDF5 input takes exactly one file");
  silence_hdf5();
  const std::string& path = paths[0];
  struct stat st {};
  if (stat(path.c_str(), &st) != 0) {
    return error(errno == ENOENT ? ErrorCode::kNotFound : ErrorCode::kIo,
                 path + ": cannot open: " + std::strerror(errno));
  }
  SOKUDO_TRY(open_in_child(path, options));
  return open_in_process(path, options);
}

namespace {

// Chooses the direct chunk path (formats/io/hdf5_chunks.h) where it can decode every filter, unless
// SOKUDO_HDF5_READ=h5dread asks for libhdf5's own reads; returns what the summary says of it.
std::string direct_read_path(Hdf5Reader& r, hid_t dcpl, bool big_endian) {
  const char* env = std::getenv("SOKUDO_HDF5_READ");
  if (env && std::strcmp(env, "h5dread") == 0) return "; read with H5Dread (SOKUDO_HDF5_READ=h5dread)";
  Hdf5ChunkLayout L;
  L.rank = r.rank_;
  for (int i = 0; i < r.rank_; ++i) L.chunk[i] = r.chunk_[i];
  L.dims[r.rank_ - 1] = r.info_.dims[0];
  L.dims[r.rank_ - 2] = r.info_.dims[1];
  L.dims[r.rank_ - 3] = r.info_.dims[2];
  if (r.rank_ == 4) L.dims[0] = r.info_.timesteps;
  L.elem_size = r.elem_size_;
  L.big_endian = big_endian;
  std::string why_not;
  r.direct_ = Hdf5DirectChunks::make(r.dset_.get(), dcpl, r.memtype_, L, why_not);
  H5Eclear2(H5E_DEFAULT);
  return r.direct_ ? "; chunks decoded in parallel" : "; read with H5Dread (" + why_not + ")";
}

Result<std::unique_ptr<VolumeReader>> open_in_process(const std::string& path, const ReaderOptions& options) {
  silence_hdf5();
  auto r = std::make_unique<Hdf5Reader>();
  r->path_ = path;
  r->file_ = H5Id(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  if (!r->file_.valid()) return error(ErrorCode::kFormat, path + ": not a readable HDF5 file: " + h5_error_text());
  const hid_t file = r->file_.get();

  auto picked = pick_dataset(file, path, options.dataset);
  if (!picked) return picked.status();
  r->dataset_ = *picked;
  const std::string where = path + ": dataset " + r->dataset_;
  r->dset_ = H5Id(H5Dopen2(file, r->dataset_.c_str(), H5P_DEFAULT), H5Dclose);
  if (!r->dset_.valid()) return error(ErrorCode::kFormat, where + ": cannot open: " + h5_error_text());
  const hid_t dset = r->dset_.get();

  H5Id space(H5Dget_space(dset), H5Sclose);
  if (!space.valid()) return error(ErrorCode::kFormat, where + ": cannot read its dataspace: " + h5_error_text());
  if (H5Sget_simple_extent_type(space.get()) != H5S_SIMPLE) {
    return error(ErrorCode::kUnsupported, where + ": has a scalar or null dataspace, not a 3D or 4D array");
  }
  const int rank = H5Sget_simple_extent_ndims(space.get());
  if (rank != 3 && rank != 4) {
    return error(ErrorCode::kUnsupported, where + ": is " + describe_dataset(dset) +
                                              "; only 3D (z, y, x) and 4D (t, z, y, x) datasets are volumes");
  }
  hsize_t dims[4] = {}, maxdims[4] = {};
  H5Sget_simple_extent_dims(space.get(), dims, maxdims);
  for (int i = 0; i < rank; ++i) {
    if (dims[i] == 0)
      return error(ErrorCode::kFormat,
                   where + ": is " + describe_dataset(dset) + ", an empty dataset (a dimension is 0)");
  }
  r->rank_ = rank;
  r->info_.dims = {dims[rank - 1], dims[rank - 2], dims[rank - 3]};
  if (rank == 4) {
    if (dims[0] > UINT32_MAX)
      return error(ErrorCode::kOutOfRange, where + ": " + std::to_string(dims[0]) + " time steps is too many");
    r->info_.timesteps = uint32_t(dims[0]);
  }

  H5Id type(H5Dget_type(dset), H5Tclose);
  if (!type.valid()) return error(ErrorCode::kFormat, where + ": cannot read its datatype: " + h5_error_text());
  auto et = element_type(type.get());
  if (!et) return error(et.status().code(), where + ": " + et.status().message());
  r->info_.dtype = et->dtype;
  r->memtype_ = et->memtype;
  r->owned_memtype_ = std::move(et->owned);
  r->elem_size_ = dtype_size(et->dtype);
  auto bytes = checked_volume_bytes(r->info_.dims, r->info_.dims[2], r->elem_size_, where);
  if (!bytes) return bytes.status();
  if (*bytes > UINT64_MAX / r->info_.timesteps) {
    return error(ErrorCode::kOutOfRange, where + ": " + std::to_string(r->info_.timesteps) + " time steps x " +
                                             std::to_string(*bytes) + " bytes overflow 64 bits");
  }

  H5Id dcpl(H5Dget_create_plist(dset), H5Pclose);
  std::string layout = "contiguous";
  Status unavailable;
  if (dcpl.valid() && H5Pget_layout(dcpl.get()) == H5D_CHUNKED) {
    if (H5Pget_chunk(dcpl.get(), rank, r->chunk_) != rank) {
      return error(ErrorCode::kFormat, where + ": cannot read its chunk shape: " + h5_error_text());
    }
    for (int i = 0; i < rank; ++i) {
      if (r->chunk_[i] == 0) return error(ErrorCode::kFormat, where + ": has a zero chunk extent");
      // libhdf5 never creates such a chunk along a fixed-size dimension, and reading one from a
      // damaged file overruns its own buffer (the decompressed chunk is shorter than it assumes;
      // a fuzz find, tests/fuzz/hdf5/crash-chunk-larger-than-fixed-dims.h5).
      if (maxdims[i] != H5S_UNLIMITED && r->chunk_[i] > maxdims[i]) {
        return error(ErrorCode::kFormat, where + ": chunk extent " + std::to_string(r->chunk_[i]) + " in dimension " +
                                             std::to_string(i) + " exceeds the fixed dataset extent " +
                                             std::to_string(maxdims[i]) + " (a damaged file)");
      }
    }
    r->chunked_ = true;
    layout = "chunks ";
    for (int i = rank - 1; i >= 0; --i) layout += std::to_string(r->chunk_[i]) + (i ? "x" : "");
    layout += rank == 4 ? " (x,y,z,t)" : " (x,y,z)";
    const std::string filters = filter_list(dcpl.get(), unavailable, where);
    if (!filters.empty()) layout += ", " + filters;
    layout += direct_read_path(*r, dcpl.get(), et->big_endian);
    // A filter libhdf5 has no plugin for is no obstacle where we decode every chunk ourselves.
    if (r->direct_ && !unavailable.is_ok()) {
      unavailable = Status::ok();
      layout += " (libhdf5 itself lacks a plugin for it)";
    }
  } else if (dcpl.valid() && H5Pget_layout(dcpl.get()) == H5D_COMPACT) {
    layout = "compact";
  }
  H5Eclear2(H5E_DEFAULT);
  if (!unavailable.is_ok()) return unavailable;

  // MINC2 stores real values as voxel values scaled per slice by image-min/image-max; we deliver
  // the stored voxel values as they are and leave that mapping out.
  Hdf5Geometry geo = read_hdf5_geometry(file, dset, r->dataset_);
  r->info_.spacing = geo.spacing;
  r->info_.origin = geo.origin;
  r->info_.axes = geo.axes;
  r->info_.units = geo.units;
  r->info_.geometry_from = geo.from;
  for (const std::string& w : geo.warnings) r->info_.warnings.push_back(path + ": " + w);
  r->info_.description = "HDF5 " + r->dataset_ + " " + dtype_name(et->dtype) +
                         (et->big_endian ? " (stored big-endian)" : "") + ", " + layout;
  return std::unique_ptr<VolumeReader>(std::move(r));
}

}  // namespace

}  // namespace sokudo
