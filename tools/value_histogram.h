// A pre-pass over the input for the automatic choices: the global histogram of physical values,
// its percentiles (--window auto) and Otsu's threshold (--empty auto; N. Otsu, "A threshold
// selection method from gray-level histograms", IEEE SMC 1979). Runs only when one of them is
// asked for: it reads the input once more (twice for float and 32/64-bit inputs: range, then
// bins).
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include "formats/io/volume_reader.h"
#include "tools/value_mapping.h"

namespace sokudo {

struct ValueHistogram {
  double lo = 0, hi = 0;       // physical range covered by the bins
  std::vector<uint64_t> bins;  // equal width
  uint64_t total = 0;          // finite values counted
  double bin_width() const { return (hi - lo) / double(bins.size()); }
  double bin_center(size_t i) const { return lo + (double(i) + 0.5) * bin_width(); }
  // Value below which fraction p (0..1) of the values lie (bin edge, interpolated).
  double percentile(double p) const;
  // Otsu's threshold: the value separating the two classes with the largest between-class
  // variance; voxels <= it form the background class.
  double otsu_threshold() const;
};

// A pre-pass split over processes (tools/distributed_converter.cpp): this process scans slices
// [z_begin, z_end) of every time step and the merge functions combine the partial results of all
// processes (min/max of the range, sums of the bins: the histogram is the same for any split).
// They also agree on failure: they return false when any process failed.
struct HistogramSplit {
  uint64_t z_begin = 0, z_end = UINT64_MAX;
  std::function<bool(bool ok, double& lo, double& hi)> merge_range;
  std::function<bool(bool ok, std::vector<uint64_t>& bins, uint64_t& total)> merge_bins;
};

// What the pre-pass reads at a time: whole slabs (rows 0), bands of `rows` rows
// (VolumeReader::read_band), or, with columns > 0 as well, boxes of that many columns of a band
// (VolumeReader::read_box), as the conversion's tiles (tools/volume_tiles.cpp).
struct HistogramTiles {
  uint64_t rows = 0, columns = 0;
};

Result<ValueHistogram> scan_histogram(VolumeReader& reader, const ValueMapping& mapping, uint64_t slab_depth,
                                      const HistogramSplit* split = nullptr, const HistogramTiles& tiles = {});

}  // namespace sokudo
