#include "tools/value_histogram.h"

#include <cmath>

namespace sokudo {

double ValueHistogram::percentile(double p) const {
  if (total == 0) return lo;
  const double target = p * double(total);
  double acc = 0;
  for (size_t i = 0; i < bins.size(); ++i) {
    const double next = acc + double(bins[i]);
    if (next >= target && bins[i] > 0) {
      const double f = (target - acc) / double(bins[i]);
      return lo + (double(i) + std::clamp(f, 0.0, 1.0)) * bin_width();
    }
    acc = next;
  }
  return hi;
}

double ValueHistogram::otsu_threshold() const {
  if (total == 0) return lo;
  double sum_all = 0;
  for (size_t i = 0; i < bins.size(); ++i) sum_all += double(i) * double(bins[i]);
  double w0 = 0, sum0 = 0, best = -1;
  size_t best_i = 0;
  for (size_t i = 0; i + 1 < bins.size(); ++i) {
    w0 += double(bins[i]);
    sum0 += double(i) * double(bins[i]);
    const double w1 = double(total) - w0;
    if (w0 == 0) continue;
    if (w1 == 0) break;
    const double m0 = sum0 / w0, m1 = (sum_all - sum0) / w1;
    const double between = w0 * w1 * (m0 - m1) * (m0 - m1);
    if (between > best) {
      best = between;
      best_i = i;
    }
  }
  return lo + double(best_i + 1) * bin_width();  // upper edge of the last background bin
}

namespace {

// One box of the pre-pass: a whole slab, a band of rows, or a box of columns of a band.
Status read_part(VolumeReader& r, const HistogramTiles& tiles, uint32_t t, uint64_t z, uint64_t nz, uint64_t y,
                 uint64_t ny, uint64_t x, uint64_t nx, void* dst) {
  if (!tiles.rows) return r.read_slab(t, z, nz, dst);
  if (nx == r.info().dims[0]) return r.read_band(t, z, nz, y, ny, dst);
  return r.read_box(t, z, nz, y, ny, x, nx, dst);
}

// Every voxel of the input (this process's share), slab by slab or, with tiles, band by band (and
// box by box with columns); the order does not matter to a histogram. A part the reader knows to
// be zero is not read: the zero value goes to f `count` times at once.
template <typename F>
Status for_each_slab(VolumeReader& r, uint64_t depth, const HistogramSplit* split, const HistogramTiles& tiles,
                     std::vector<unsigned char>& buf, F&& f) {
  const auto& info = r.info();
  const size_t es = dtype_size(info.dtype);
  const uint64_t rows = tiles.rows ? std::min(tiles.rows, info.dims[1]) : info.dims[1];
  const uint64_t cols = tiles.rows && tiles.columns ? std::min(tiles.columns, info.dims[0]) : info.dims[0];
  const uint64_t z_begin = split ? split->z_begin : 0;
  const uint64_t z_end = split ? std::min(split->z_end, info.dims[2]) : info.dims[2];
  buf.resize(size_t(cols * rows * depth * es));
  for (uint32_t t = 0; t < info.timesteps; ++t)
    for (uint64_t z = z_begin; z < z_end; z += depth) {
      const uint64_t nz = std::min(depth, z_end - z);
      for (uint64_t y = 0; y < info.dims[1]; y += rows)
        for (uint64_t x = 0; x < info.dims[0]; x += cols) {
          const uint64_t ny = std::min(rows, info.dims[1] - y), nx = std::min(cols, info.dims[0] - x);
          if (tiles.rows && r.box_is_zero(t, z, nz, y, ny, x, nx)) {
            static const unsigned char zero[16] = {};
            f(zero, 1, nx * ny * nz);
            continue;
          }
          SOKUDO_TRY(read_part(r, tiles, t, z, nz, y, ny, x, nx, buf.data()));
          f(buf.data(), size_t(nx * ny * nz), uint64_t(1));
        }
    }
  return Status::ok();
}

}  // namespace

Result<ValueHistogram> scan_histogram(VolumeReader& reader, const ValueMapping& m, uint64_t depth,
                                      const HistogramSplit* split, const HistogramTiles& tiles) {
  const auto other_failed = [] { return error(ErrorCode::kAborted, "another process of the conversion failed"); };
  ValueHistogram h;
  std::vector<unsigned char> buf;
  const DType t = reader.info().dtype;
  const bool small_int = !dtype_is_float(t) && dtype_size(t) <= 2;
  if (small_int) {
    const double a = m.physical_from_file(dtype_lowest(t)), b = m.physical_from_file(dtype_highest(t));
    h.lo = std::min(a, b);
    h.hi = std::max(a, b) + std::fabs(m.file_scale);  // one bin per file value
    h.bins.assign(size_t(dtype_highest(t) - dtype_lowest(t) + 1), 0);
  } else {
    double lo = INFINITY, hi = -INFINITY;
    Status s = for_each_slab(reader, depth, split, tiles, buf, [&](const void* p, size_t n, uint64_t) {
      for (size_t i = 0; i < n; ++i) {
        const double v = m.physical_from_file(load_as_double(t, p, i));
        if (!std::isfinite(v)) continue;
        lo = std::min(lo, v);
        hi = std::max(hi, v);
      }
    });
    if (split && !split->merge_range(s.is_ok(), lo, hi) && s.is_ok()) return other_failed();
    SOKUDO_TRY(s);
    if (!(lo <= hi)) return h;  // no finite value
    h.lo = lo;
    h.hi = hi > lo ? hi : lo + 1;
    h.bins.assign(65536, 0);
  }
  const double inv = double(h.bins.size()) / (h.hi - h.lo);
  // Each of the n values counts `times` times.
  Status s = for_each_slab(reader, depth, split, tiles, buf, [&](const void* p, size_t n, uint64_t times) {
    for (size_t i = 0; i < n; ++i) {
      const double v = m.physical_from_file(load_as_double(t, p, i));
      if (!std::isfinite(v)) continue;
      const size_t b = std::min(h.bins.size() - 1, size_t(std::max(0.0, (v - h.lo) * inv)));
      h.bins[b] += times;
      h.total += times;
    }
  });
  if (split && !split->merge_bins(s.is_ok(), h.bins, h.total) && s.is_ok()) return other_failed();
  SOKUDO_TRY(s);
  return h;
}

}  // namespace sokudo
