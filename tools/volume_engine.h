// VolumeEngine: the conversion steps shared by the serial converter (convert_volume) and the split
// one (tools/distributed_converter.cpp): value mapping and empty band from the options (with the
// histogram pre-pass), slab reading, level-0 mapping, brick classification and compression, the
// partitioned LOD cascade (tools/lod_schedule.h) and the volume's tables. The serial converter is
// the one-part case: it runs the same code, and writes each brick's payload as soon as it is made.
// Slices too large for whole slabs are read in bands of brick rows (tools/volume_tiles.cpp), in
// the serial converter only.
#pragma once

#include <tbb/task_group.h>

#include <chrono>
#include <functional>
#include <map>
#include <memory>
#include <vector>

#include "formats/archive/archive_writer.h"
#include "formats/archive/huge_pages.h"
#include "formats/io/volume_reader.h"
#include "tools/brick_classifier.h"
#include "tools/lod_schedule.h"
#include "tools/stage_times.h"
#include "tools/value_histogram.h"
#include "tools/value_mapper.h"
#include "tools/value_mapping.h"
#include "tools/volume_converter.h"

namespace sokudo {

// One classified (and, when stored, compressed) brick.
struct BrickSlot {
  std::vector<unsigned char> raw, payload;
  sok::BrickEntry entry{};
  uint64_t brick = 0;  // index within its layer
  double fill_sum = 0;
  uint64_t fill_count = 0;
};

// Receives every brick of every completed layer, layer by layer, bricks in directory order.
class LayerSink {
 public:
  virtual ~LayerSink() = default;
  virtual Status take(uint32_t t, LayerId layer, uint64_t brick, BrickSlot& slot) = 0;
};

// Moves reduced half layers between parts. Data flows from lower to higher parts only.
class HalfExchange {
 public:
  virtual ~HalfExchange() = default;
  // Hands over the reduced half of child layer `child` of level child.level for its parent,
  // owned by part `to`.
  virtual void send(uint32_t to, uint32_t t, LayerId child, const void* data, size_t bytes) = 0;
  // Receives that half from part `from` (an error when that part failed).
  virtual Status receive(uint32_t from, uint32_t t, LayerId child, void* data, size_t bytes) = 0;
};

class VolumeEngine {
 public:
  VolumeEngine(VolumeReader& reader, const VolumeConvertOptions& options);

  // Chooses the mapping and empty band; `histogram` runs the pre-pass when the options need one
  // (null: the whole input in this process).
  using HistogramScan = std::function<Result<ValueHistogram>(VolumeReader&, const ValueMapping&, uint64_t depth)>;
  Status prepare(uint32_t parts, const HistogramScan& histogram);

  // Converts this part's layers of time step t. `exchange` may be null with one part.
  Status run_timestep(uint32_t t, uint32_t part, LayerSink& sink, HalfExchange* exchange);

  // Appends the object, its directories and level table to `writer`, and completes the summary.
  // dirs: [t * levels + level], complete. fill: the sums of empty level-0 bricks, in serial order.
  Status write_tables(ArchiveWriter& writer, const std::vector<DirectoryBuilder>& dirs, const MappingStats& stats,
                      double fill_sum, uint64_t fill_count);

  const LodSchedule& schedule() const { return *schedule_; }
  uint32_t levels() const { return levels_; }
  const ValueMapping& mapping() const { return map_; }
  // Mapping statistics of this part, per time step.
  const std::vector<MappingStats>& stats_per_timestep() const { return stats_; }
  VolumeConvertSummary& summary() { return sum_; }
  uint64_t peak_buffer_bytes() const { return peak_; }
  // Brick rows per band when the slabs are cut into bands, 0 for whole slabs; brick columns per
  // tile of a band (the level-0 grid's width: whole rows).
  uint64_t tile_rows() const { return tile_rows_; }
  uint64_t tile_columns() const { return tile_cols_; }
  // Empty directories, one per (t, level), whose absent entry is absent_entry().
  std::vector<DirectoryBuilder> empty_directories() const;
  // The entry of a brick whose input voxels are all zero bytes (the background of a sparse file):
  // the same at every level and for every extent when zero_tiles_skip() (bands the reader knows to
  // be zero are then never read, and their bricks never set).
  const sok::BrickEntry& absent_entry() const { return absent_; }
  bool zero_tiles_skip() const { return skip_zero_; }
  // The fill sum and count one level-0 brick of `voxels` zero input voxels adds when empty.
  double zero_fill_sum(uint64_t voxels) const;

 private:
  struct Pending {
    PageBuffer data;        // one layer of the level
    uint32_t children = 0;  // halves present
  };
  // An error when two input slabs of `depth` slices and one stored layer exceed physical memory.
  Status buffers_fit(uint64_t depth, size_t stored_es) const;
  static uint64_t physical_memory();  // bytes, 0 when the system does not say
  Status run_layers(uint32_t t, uint32_t part, LayerSink& sink, HalfExchange* exchange);
  // Bands of brick rows (tools/volume_tiles.cpp).
  Status choose_tiles(uint32_t parts, uint64_t depth);
  Status check_tiles(uint32_t parts, double per_brick, double memory) const;
  Status run_tiles(uint32_t t, LayerSink& sink);
  struct Tile {
    uint32_t level;
    uint64_t layer, band, column;
  };
  Status make_tile(uint32_t t, const Tile& tile, LayerSink& sink, bool& zero);
  Status read_level0_tile(uint32_t t, const Tile& tile, bool& zero);
  Status make_children(uint32_t t, const Tile& tile, LayerSink& sink, bool& zero);
  void reduce_into(const void* child, uint64_t cx, uint64_t cy, uint32_t cd, unsigned char* part, size_t slice,
                   size_t row);
  void fill_zero_quarter(uint64_t nx, uint64_t ny, uint64_t slices, unsigned char* dst, size_t slice, size_t row);
  uint64_t band_count(uint32_t level) const;
  uint64_t band_rows(uint32_t level, uint64_t band) const;
  uint64_t column_count(uint32_t level) const;
  uint64_t column_width(uint32_t level, uint64_t column) const;
  void note_peak();
  void choose_absent_entry();
  void map_rows(uint32_t t, const unsigned char* src, unsigned char* dst, uint64_t rows, uint64_t row_voxels);
  Status encode_layer(uint32_t t, LayerId id, const void* data, LayerSink& sink);
  Status encode_bricks(uint32_t t, LayerId id, const LayerView& layer, uint64_t first_row, LayerSink& sink,
                       uint64_t first_column = 0);
  // The sink takes a batch of bricks (slots_[base, base + n)) on the pool while the next batch is
  // encoded into the other half of slots_; takes stay in order, one at a time.
  void start_take(uint32_t t, LayerId id, size_t n, size_t base, LayerSink& sink);
  Status finish_take();
  Status complete(uint32_t t, LayerId id, const void* data, uint32_t part, LayerSink& sink, HalfExchange* exchange);
  PageBuffer take_spare(uint32_t level, size_t bytes);
  // Writes (depth + 1) / 2 output slices, out_slice bytes apart (0: packed).
  void reduce_layer(const void* child, uint64_t nx, uint64_t ny, uint32_t depth, void* out, size_t out_slice = 0);
  Status add_half(uint32_t t, LayerId parent, uint32_t half, const void* child_data, LayerId child, uint32_t part,
                  LayerSink& sink, HalfExchange* exchange);

  VolumeReader& r_;
  const VolumeConvertOptions& o_;
  ValueMapping map_;
  std::unique_ptr<ValueMapper> mapper_;
  EmptyBand band_;
  uint64_t dims0_[3] = {};
  uint32_t levels_ = 1;
  uint64_t depth_ = sok::kBrickZ;
  std::unique_ptr<LodSchedule> schedule_;
  std::vector<BrickSlot> slots_;  // two batches: one being encoded, one being taken by the sink
  size_t batch_half_ = 0;         // the half of slots_ the next batch is encoded into
  tbb::task_group takes_;
  Status take_status_;
  std::vector<std::map<uint64_t, Pending>> pending_;  // per level
  std::vector<std::vector<PageBuffer>> spare_;        // per level: layer buffers to reuse
  std::vector<unsigned char> half_;                   // scratch for halves sent away
  std::vector<MappingStats> stats_;
  uint64_t done_voxels_ = 0, peak_ = 0;
  uint64_t tile_rows_ = 0;  // brick rows per band, 0: whole slabs
  uint64_t tile_cols_ = 0;  // brick columns per tile
  std::vector<unsigned char> reduce_scratch_;
  std::vector<PageBuffer> tiles_;  // per level: the band being made
  PageBuffer tile_input_;          // a level-0 band as read, in the file's dtype
  sok::BrickEntry absent_{};
  bool skip_zero_ = false;
  std::vector<unsigned char> zero_stored_;  // the stored value of a zero input voxel
  MappingStats zero_stats_;                 // the mapping statistics of one zero input voxel
  StageTimes times_;
  std::chrono::steady_clock::time_point start_;
  VolumeConvertSummary sum_;
};

}  // namespace sokudo
