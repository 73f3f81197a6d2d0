// OME-Zarr and Zarr input (formats/io/volume_readers_builtin.h): an OME-Zarr image group (v0.4
// on Zarr v2, v0.5 on Zarr v3; --level picks the multiscales dataset) or a bare array. Axes:
// the last three are z, y, x; before them at most one time axis (size > 1) and any number of
// size-1 axes (a single channel). Slabs are assembled from the chunks they cross, decoded in
// parallel (TBB); memory is one slab plus a chunk per thread. Geometry comes from the dataset's
// scale and translation (OME-NGFF places voxel centres; sokudo's origin is voxel 0's corner).
#include <sys/stat.h>

#include <tbb/parallel_for.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <mutex>

#include "formats/io/ome_ngff.h"
#include "formats/io/volume_readers_builtin.h"
#include "formats/io/zarr_chunk_source.h"

namespace sokudo {

namespace {

bool exists(const std::string& p) {
  struct stat st {};
  return ::stat(p.c_str(), &st) == 0;
}

Result<nlohmann::json> read_json(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0 || !S_ISREG(st.st_mode) || st.st_size > (64 << 20))
    return error(ErrorCode::kFormat, path + ": not a regular JSON file of at most 64 MiB");
  std::ifstream f(path);
  if (!f) return error(ErrorCode::kNotFound, path + ": cannot open");
  auto j = nlohmann::json::parse(f, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return error(ErrorCode::kFormat, path + ": not valid JSON");
  return j;
}

struct Located {
  std::string array_dir;
  ZarrArrayMeta meta;
  std::optional<OmeMultiscale> ms;  // when opened through an OME-Zarr group
  std::string ome_version;
};

Result<ZarrArrayMeta> read_array(const std::string& dir) {
  if (exists(dir + "/zarr.json")) {
    auto j = read_json(dir + "/zarr.json");
    if (!j) return j.status();
    return parse_zarr_v3_array(*j, dir);
  }
  if (exists(dir + "/.zarray")) {
    auto j = read_json(dir + "/.zarray");
    if (!j) return j.status();
    return parse_zarr_v2_array(*j, dir);
  }
  return error(ErrorCode::kNotFound, dir + ": no Zarr array here (neither zarr.json nor .zarray)");
}

bool safe_relative(const std::string& p) {
  if (p.empty() || p[0] == '/') return false;
  size_t start = 0;
  while (start <= p.size()) {
    const size_t slash = p.find('/', start);
    const std::string part = p.substr(start, slash == std::string::npos ? std::string::npos : slash - start);
    if (part == ".." || part.empty()) return false;
    if (slash == std::string::npos) break;
    start = slash + 1;
  }
  return true;
}

Result<Located> locate(const std::string& dir, uint32_t level) {
  nlohmann::json attrs;
  if (exists(dir + "/zarr.json")) {
    auto j = read_json(dir + "/zarr.json");
    if (!j) return j.status();
    if (j->value("node_type", "") == "array") {
      auto m = read_array(dir);
      if (!m) return m.status();
      return Located{dir, *m, {}, ""};
    }
    attrs = j->value("attributes", nlohmann::json::object());
  } else if (exists(dir + "/.zarray")) {
    auto m = read_array(dir);
    if (!m) return m.status();
    return Located{dir, *m, {}, ""};
  } else if (exists(dir + "/.zgroup") || exists(dir + "/.zattrs")) {
    if (exists(dir + "/.zattrs")) {
      auto j = read_json(dir + "/.zattrs");
      if (!j) return j.status();
      attrs = *j;
    }
  } else {
    return error(ErrorCode::kFormat, dir + ": not a Zarr store (no zarr.json, .zarray or .zgroup)");
  }
  Located l;
  auto ms = parse_ome_multiscales(attrs, l.ome_version, dir);
  if (!ms) return ms.status();
  if (level >= ms->datasets.size())
    return error(ErrorCode::kInvalidArgument, dir + ": --level " + std::to_string(level) + ", but the image has " +
                                                  std::to_string(ms->datasets.size()) + " levels");
  const std::string& path = ms->datasets[level].path;
  if (!safe_relative(path)) return error(ErrorCode::kFormat, dir + ": dataset path '" + path + "' leaves the store");
  l.array_dir = dir + "/" + path;
  auto m = read_array(l.array_dir);
  if (!m) return m.status();
  l.meta = *m;
  l.ms = *ms;
  return l;
}

// locate(), with a document of the wrong shape (nlohmann throws on it) an error naming the store.
Result<Located> locate_checked(const std::string& dir, uint32_t level) {
  try {
    return locate(dir, level);
  } catch (const nlohmann::json::exception& e) {
    return error(ErrorCode::kFormat, dir + ": malformed Zarr metadata (" + e.what() + ")");
  }
}

// Which array axis is t, z, y, x (t: -1 when there is none); the others have size 1.
struct AxisRoles {
  int t = -1, z = -1, y = -1, x = -1;
};

Result<AxisRoles> assign_axes(const Located& l) {
  const auto& shape = l.meta.shape;
  const int n = int(shape.size());
  const std::string what = l.array_dir;
  if (n < 2) return error(ErrorCode::kUnsupported, what + ": a " + std::to_string(n) + "-D array is not a volume");
  AxisRoles r;
  r.x = n - 1;
  r.y = n - 2;
  r.z = n >= 3 ? n - 3 : -1;
  for (int i = 0; i < n - 3; ++i) {
    const bool named_time = l.ms && size_t(i) < l.ms->axes.size() &&
                            (l.ms->axes[size_t(i)].type == "time" || l.ms->axes[size_t(i)].name == "t");
    if (shape[size_t(i)] == 1) continue;
    const bool unnamed = !l.ms || size_t(i) >= l.ms->axes.size() || l.ms->axes[size_t(i)].type.empty();
    if (r.t < 0 && (named_time || unnamed)) {
      r.t = i;
      continue;
    }
    const std::string name = l.ms && size_t(i) < l.ms->axes.size() ? l.ms->axes[size_t(i)].name : std::to_string(i);
    return error(ErrorCode::kUnsupported,
                 what + ": axis '" + name + "' has " + std::to_string(shape[size_t(i)]) +
                     " entries; a sokudo volume holds one channel (and at most one time axis)");
  }
  if (l.ms && l.ms->axes.size() != shape.size())
    return error(ErrorCode::kFormat, what + ": " + std::to_string(l.ms->axes.size()) + " axes in multiscales for a " +
                                         std::to_string(n) + "-D array");
  return r;
}

void set_geometry(const Located& l, const AxisRoles& r, uint32_t level, VolumeInfo& info) {
  if (!l.ms) return;
  const auto& d = l.ms->datasets[level];
  const int roles[3] = {r.x, r.y, r.z};
  for (int a = 0; a < 3; ++a) {
    if (roles[a] < 0) continue;
    const double s = d.scale[size_t(roles[a])];
    info.spacing[size_t(a)] = std::fabs(s);
    info.origin[size_t(a)] = d.translation[size_t(roles[a])] - 0.5 * std::fabs(s);
    if (s < 0)
      info.warnings.push_back("negative scale on axis " + l.ms->axes[size_t(roles[a])].name +
                              ": its magnitude is used");
  }
  const std::string unit = l.ms->axes[size_t(r.x)].unit;
  info.units = short_space_unit(unit);
  if (!unit.empty() && info.units.empty())
    info.warnings.push_back("spatial unit '" + unit +
                            "' is not one of meter, millimeter, micrometer, nanometer: left unknown");
  if (r.t >= 0) {
    const std::string tu = l.ms->axes[size_t(r.t)].unit;
    const double ts = d.scale[size_t(r.t)];
    info.time_step = tu == "second" ? ts : tu == "millisecond" ? ts / 1000 : 0;
  }
  info.geometry_from = "OME-NGFF " + l.ome_version + " multiscales, dataset " + d.path;
}

class ZarrVolumeReader final : public VolumeReader {
 public:
  ZarrVolumeReader(Located l, AxisRoles r, VolumeInfo info)
      : roles_(r), info_(std::move(info)), src_(l.array_dir, l.meta), m_(l.meta) {
    elem_ = dtype_size(m_.dtype);
    strides_ = zarr_chunk_strides(m_.chunk_shape, m_.codecs.order);
    chunk_bytes_ = elem_;
    for (uint64_t c : m_.chunk_shape) chunk_bytes_ *= c;
    fill_.resize(elem_);
    store_from_double(m_.dtype, fill_.data(), 0, m_.fill);
  }
  const VolumeInfo& info() const override { return info_; }
  const char* format_name() const override { return "zarr"; }
  uint64_t preferred_slab_depth() const override { return roles_.z >= 0 ? m_.chunk_shape[size_t(roles_.z)] : 1; }
  uint64_t bytes_read() const override { return src_.bytes_read(); }
  Status read_slab(uint32_t t, uint64_t z0, uint64_t nz, void* dst) override;

 private:
  Status copy_chunk(const std::vector<uint64_t>& coords, uint32_t t, uint64_t z0, uint64_t nz, unsigned char* dst);
  void copy_rows(const unsigned char* chunk, const std::vector<uint64_t>& coords, uint32_t t, uint64_t z0, uint64_t nz,
                 unsigned char* dst) const;

  AxisRoles roles_;
  VolumeInfo info_;
  ZarrChunkSource src_;
  ZarrArrayMeta m_;
  size_t elem_ = 1;
  uint64_t chunk_bytes_ = 0;
  std::vector<uint64_t> strides_;
  std::vector<unsigned char> fill_;
};

uint64_t chunk_coord(int axis, uint64_t v, const ZarrArrayMeta& m) {
  return axis < 0 ? 0 : v / m.chunk_shape[size_t(axis)];
}

// Copies the part of one decoded chunk (nullptr: missing, the fill value) that lies in the slab.
void ZarrVolumeReader::copy_rows(const unsigned char* chunk, const std::vector<uint64_t>& coords, uint32_t t,
                                 uint64_t z0, uint64_t nz, unsigned char* dst) const {
  const uint64_t X = info_.dims[0], Y = info_.dims[1];
  auto span = [&](int axis, uint64_t lo, uint64_t hi, uint64_t& a, uint64_t& b) {
    const uint64_t c = axis < 0 ? 1 : m_.chunk_shape[size_t(axis)], base = axis < 0 ? 0 : coords[size_t(axis)] * c;
    a = std::max(lo, base);
    b = std::min(hi, base + c);
  };
  uint64_t za, zb, ya, yb, xa, xb;
  span(roles_.z, z0, z0 + nz, za, zb);
  span(roles_.y, 0, Y, ya, yb);
  span(roles_.x, 0, X, xa, xb);
  auto local = [&](int axis, uint64_t v) {
    return axis < 0 ? 0 : (v - coords[size_t(axis)] * m_.chunk_shape[size_t(axis)]) * strides_[size_t(axis)];
  };
  const uint64_t toff = local(roles_.t, t), xs = strides_[size_t(roles_.x)];
  for (uint64_t z = za; z < zb; ++z)
    for (uint64_t y = ya; y < yb; ++y) {
      unsigned char* out = dst + (((z - z0) * Y + y) * X + xa) * elem_;
      const uint64_t n = xb - xa;
      if (!chunk) {
        for (uint64_t i = 0; i < n; ++i) std::memcpy(out + i * elem_, fill_.data(), elem_);
        continue;
      }
      const unsigned char* in = chunk + (toff + local(roles_.z, z) + local(roles_.y, y) + local(roles_.x, xa)) * elem_;
      if (xs == 1)
        std::memcpy(out, in, n * elem_);
      else
        for (uint64_t i = 0; i < n; ++i) std::memcpy(out + i * elem_, in + i * xs * elem_, elem_);
    }
}

Status ZarrVolumeReader::copy_chunk(const std::vector<uint64_t>& coords, uint32_t t, uint64_t z0, uint64_t nz,
                                    unsigned char* dst) {
  std::vector<unsigned char> stored, decoded;  // per chunk: no worker keeps chunk-sized buffers
  bool present = false;
  if (auto s = src_.read(coords, stored, &present); !s) return s;
  if (!present) {
    copy_rows(nullptr, coords, t, z0, nz, dst);
    return Status::ok();
  }
  decoded.resize(chunk_bytes_);
  if (auto s = decode_zarr_chunk(m_.codecs, stored.data(), stored.size(), elem_, decoded.data(), chunk_bytes_,
                                 src_.where(coords));
      !s)
    return s;
  copy_rows(decoded.data(), coords, t, z0, nz, dst);
  return Status::ok();
}

Status ZarrVolumeReader::read_slab(uint32_t t, uint64_t z0, uint64_t nz, void* dst) {
  std::vector<std::vector<uint64_t>> chunks;
  std::vector<uint64_t> c(m_.shape.size(), 0);
  if (roles_.t >= 0) c[size_t(roles_.t)] = chunk_coord(roles_.t, t, m_);
  const uint64_t zc0 = chunk_coord(roles_.z, z0, m_), zc1 = chunk_coord(roles_.z, z0 + nz - 1, m_);
  const uint64_t ny = (info_.dims[1] + m_.chunk_shape[size_t(roles_.y)] - 1) / m_.chunk_shape[size_t(roles_.y)];
  const uint64_t nx = (info_.dims[0] + m_.chunk_shape[size_t(roles_.x)] - 1) / m_.chunk_shape[size_t(roles_.x)];
  for (uint64_t zc = zc0; zc <= zc1; ++zc)
    for (uint64_t yc = 0; yc < ny; ++yc)
      for (uint64_t xc = 0; xc < nx; ++xc) {
        if (roles_.z >= 0) c[size_t(roles_.z)] = zc;
        c[size_t(roles_.y)] = yc;
        c[size_t(roles_.x)] = xc;
        chunks.push_back(c);
      }
  std::mutex mu;
  Status first = Status::ok();
  auto* out = static_cast<unsigned char*>(dst);
  tbb::parallel_for(size_t(0), chunks.size(), [&](size_t i) {
    Status s = copy_chunk(chunks[i], t, z0, nz, out);
    if (!s) {
      std::lock_guard lock(mu);
      if (first) first = std::move(s);
    }
  });
  return first;
}

}  // namespace

Result<std::unique_ptr<VolumeReader>> open_zarr_volume(const PathList& paths, const ReaderOptions& options) {
  if (paths.size() != 1) return error(ErrorCode::kInvalidArgument, "a Zarr input is one directory");
  std::string dir = paths[0];
  while (dir.size() > 1 && dir.back() == '/') dir.pop_back();
  if (!is_directory(dir)) return error(ErrorCode::kNotFound, dir + ": not a directory (a Zarr store is one)");
  auto l = locate_checked(dir, options.zarr_level);
  if (!l) return l.status();
  auto r = assign_axes(*l);
  if (!r) return r.status();
  VolumeInfo info;
  const auto& shape = l->meta.shape;
  info.dims = {shape[size_t(r->x)], shape[size_t(r->y)], r->z >= 0 ? shape[size_t(r->z)] : 1};
  info.timesteps = r->t >= 0 ? uint32_t(shape[size_t(r->t)]) : 1;
  if (r->t >= 0 && shape[size_t(r->t)] > UINT32_MAX)
    return error(ErrorCode::kUnsupported, dir + ": too many time steps");
  info.dtype = l->meta.dtype;
  set_geometry(*l, *r, options.zarr_level, info);
  info.description =
      l->ms ? "OME-Zarr " + l->ome_version + " level " + std::to_string(options.zarr_level) + ", " + l->meta.description
            : l->meta.description;
  auto reader = std::make_unique<ZarrVolumeReader>(*l, *r, std::move(info));
  return std::unique_ptr<VolumeReader>(std::move(reader));
}

bool is_zarr_store(const std::string& path) {
  return is_directory(path) && (exists(path + "/zarr.json") || exists(path + "/.zarray") || exists(path + "/.zgroup"));
}

}  // namespace sokudo
