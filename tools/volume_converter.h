// VolumeConverter: input reader -> slab stream -> value mapping -> bricker / classifier ->
// LOD cascade -> zstd -> ArchiveWriter, in one pass over the input.
//
// Memory bound (documented in docs/architecture.md): two input slabs (read-ahead), one stored
// layer of 32 slices, one layer per coarser level (< 1/3 of a layer in all), and the payload
// buffers of two batches of bricks (kBatchBricks each: one is encoded while the sink writes the
// other); independent of the volume's depth. Slices too large for that are cut into bands of
// brick rows (tools/volume_tiles.cpp): then one band per level, independent of the slice size.
// Output is byte-identical for any thread count: bricks are classified and compressed in
// parallel but written in directory order, and every reduction is order-independent.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "formats/archive/archive_format.h"
#include "formats/archive/archive_writer.h"
#include "formats/archive/directory_builder.h"
#include "formats/io/volume_reader.h"
#include "tools/brick_classifier.h"
#include "tools/stage_times.h"
#include "tools/value_mapping.h"

namespace sokudo {

struct VolumeConvertOptions {
  std::string object_name = "volume";
  StoreMode store = StoreMode::kNative;
  std::optional<std::array<double, 2>> window;  // quantized modes; absent: auto
  enum class Empty { kNone, kBelow, kBand, kAuto } empty = Empty::kNone;
  double empty_lo = 0, empty_hi = 0;  // kBelow: hi = V (lo = -inf); kBand: [lo, hi]
  sok::LodFilter lod_filter = sok::LodFilter::kMean;
  sok::Codec codec = sok::Codec::kZstd;
  int zstd_level = 1;
  uint32_t max_levels = 0;  // 0: down to one brick
  // Brick rows per band of a slab (tools/volume_tiles.cpp); 0: whole slabs, unless two of them
  // would take more than half the machine's memory, then bands sized by the converter.
  uint64_t tile_rows = 0;
  // Brick columns per tile of a band (0: whole rows, unless one brick row of the full width is
  // too large, then columns sized by the converter where the reader reads boxes).
  uint64_t tile_columns = 0;
  // Brick directories dense or paged (formats/archive/directory_builder.h); auto: the smaller.
  DirectoryLayout directory = DirectoryLayout::kAuto;
  // Progress: voxels of level 0 done, voxels in all.
  std::function<void(uint64_t done, uint64_t total)> progress;
  // Notes for the user (automatic choices), one line each.
  std::function<void(const std::string&)> note;
};

struct LevelSummary {
  uint64_t total = 0, empty = 0, constant = 0, stored = 0, stored_bytes = 0;
};

struct VolumeConvertSummary {
  std::string object_name, input_description, reader;
  std::array<uint64_t, 3> dims{};
  std::array<double, 3> spacing{1, 1, 1}, origin{0, 0, 0};
  std::string units, geometry_from;  // geometry_from: where the reader found it (empty: nowhere)
  uint32_t timesteps = 1, levels = 0;
  DType source_dtype = DType::kU8, stored_dtype = DType::kU8;
  double scale = 1, offset = 0, error_bound = 0, step_error = 0;
  double value_min = 0, value_max = 0;
  std::optional<double> auto_threshold;
  std::optional<std::array<double, 2>> window;
  uint64_t nonfinite = 0, clamped = 0;
  std::vector<LevelSummary> per_level;          // summed over time steps
  uint64_t input_bytes = 0, payload_bytes = 0;  // payload_bytes: as written (shared ones once)
  // Stored bricks of time steps t > 0 that share the same brick's payload of step t - 1, and the
  // payload bytes that saved (tools/payload_sharing.h).
  uint64_t shared_bricks = 0, shared_bytes = 0;
  uint64_t peak_buffer_bytes = 0;  // bytes held by the converter's own buffers
  uint64_t tile_rows = 0;          // brick rows per band, 0: whole slabs
  uint64_t tile_columns = 0;       // brick columns per tile, 0: whole slabs
  // Directories written paged, of levels x time steps; tiles never read because the reader knew
  // them to be all zero (VolumeReader::box_is_zero), and the level-0 voxels they held.
  uint64_t paged_directories = 0, zero_tiles = 0, zero_voxels = 0;
  uint64_t directory_bytes = 0;  // the directories' sections as written
  // Input bytes each process read (VolumeReader::bytes_read), one entry per process.
  std::vector<uint64_t> bytes_read_per_process;
  double seconds = 0;
  // Thread-seconds per stage (tools/stage_times.h) and the value-mapping kernel used.
  std::array<double, kStageCount> stage_seconds{};
  std::string map_kernel;
};

// Converts every time step of `reader` into one volume object of `writer`.
Result<VolumeConvertSummary> convert_volume(VolumeReader& reader, const VolumeConvertOptions& options,
                                            ArchiveWriter& writer);

// Bricks per parallel batch (two are in flight): bounds payload buffer memory.
inline constexpr size_t kBatchBricks = 128;

}  // namespace sokudo
