// Bands of brick rows: the converter's path for slices too large to hold whole (a 32-slice slab of
// a 65536 x 65536 u8 stack is 128 GiB).
//
// A tile is one band of R = tile_rows_ brick rows of one layer of one level: tile (k, j, b) covers
// slices [32j, 32j + 32) and rows [32Rb, 32R(b + 1)) of level k, clipped to the level. Its
// children are the tiles (k - 1, 2j + h, 2b + v), h, v in {0, 1}, that exist: the tiles of a time
// step form a quadtree over (z, y) whose roots are the coarsest level's tiles. A tile is made by
// making its children first, depth first, and reducing each into its quarter, so every level holds
// one tile at a time: memory is bounded by the input band, the level-0 tile and at most as much
// again for the coarser levels' tiles (each level's is half the finer one's), whatever the slice
// size.
//
// Every brick is the one the whole-slab path makes: the same voxels are cut, classified and
// compressed, and the reduction is the same, since a 2x2x2 block never straddles two bands (their
// heights are even) and the clipping at the level's edge is the whole layer's. Only the order in
// which payloads reach the sink differs (the quadtree's post-order, roots in (layer, band) order);
// it depends on R alone, never on the thread count.
#include <algorithm>
#include <cstdio>
#include <cstring>
#include <vector>

#include "tools/volume_engine.h"

namespace sokudo {

namespace {

// Pieces of `width` that cover `extent`, and the size of piece i (the last may be short).
uint64_t piece_count(uint64_t extent, uint64_t width) { return (extent + width - 1) / width; }
uint64_t piece_size(uint64_t extent, uint64_t width, uint64_t i) { return std::min(width, extent - i * width); }

// A level-0 band's buffers (input, tile and the coarser levels' tiles) aim at this size: reads
// large enough to run at the file's speed, far below the machine's memory.
constexpr double kBandTargetBytes = 64.0 * 1048576;

}  // namespace

// Whole slabs unless --tile-rows asks for bands, or the reader can read bands and either two slabs
// and a stored layer would take more than half the machine's memory or the input is sparse (bands
// of zeros are then skipped unread). A band of R brick rows holds its
// input (file dtype) and one tile per level (stored dtype, the coarser ones at most as much again).
Status VolumeEngine::choose_tiles(uint32_t parts, uint64_t depth) {
  const VolumeInfo& info = r_.info();
  const size_t fes = dtype_size(info.dtype), ses = std::max<size_t>(fes, 2);
  const double memory = double(physical_memory());
  const double whole = double(dims0_[0]) * double(dims0_[1]) * double(2 * depth * fes + sok::kBrickZ * ses);
  const double per_brick = double(sok::kBrickVoxels) * double(fes + 2 * ses);  // one brick column of a band row
  const uint64_t grid_x = (dims0_[0] + sok::kBrickX - 1) / sok::kBrickX;
  const uint64_t grid_y = (dims0_[1] + sok::kBrickY - 1) / sok::kBrickY;
  const bool automatic = parts == 1 && r_.reads_bands() && ((memory > 0 && whole > memory / 2) || r_.sparse_input());
  if (!o_.tile_rows && !o_.tile_columns && !automatic) return Status::ok();  // a split keeps whole slabs
  // Columns: as asked, or, when even one brick row of the full width exceeds the band target and
  // the reader reads boxes, as many as make a tile of about that size.
  tile_cols_ = grid_x;
  if (o_.tile_columns)
    tile_cols_ = std::min(o_.tile_columns, grid_x);
  else if (!o_.tile_rows && r_.reads_boxes() && per_brick * double(grid_x) > kBandTargetBytes)
    tile_cols_ = std::clamp<uint64_t>(uint64_t(kBandTargetBytes / per_brick), 1, grid_x);
  tile_rows_ = o_.tile_rows
                   ? std::min(o_.tile_rows, grid_y)
                   : std::clamp<uint64_t>(uint64_t(kBandTargetBytes / (per_brick * double(tile_cols_))), 1, grid_y);
  return check_tiles(parts, per_brick, memory);
}

// The tiles chosen can be read by this reader and process count, and fit half the memory.
Status VolumeEngine::check_tiles(uint32_t parts, double per_brick, double memory) const {
  const VolumeInfo& info = r_.info();
  char b[320];
  if (!r_.reads_bands()) {
    return error(ErrorCode::kUnsupported,
                 info.description + ": --tile-rows: " + r_.format_name() + " input cannot be read in bands of rows");
  }
  const uint64_t grid_x = (dims0_[0] + sok::kBrickX - 1) / sok::kBrickX;
  if (tile_cols_ < grid_x && !r_.reads_boxes()) {
    return error(ErrorCode::kUnsupported,
                 info.description + ": --tile-columns: " + r_.format_name() + " input cannot be read in columns");
  }
  if (parts > 1) {
    std::snprintf(b, sizeof b,
                  ": bands of %llu brick rows (--tile-rows, or slices too large for whole slabs) are not supported in "
                  "a split (MPI) conversion yet",
                  (unsigned long long)tile_rows_);
    return error(ErrorCode::kUnsupported, info.description + b);
  }
  const double tile = per_brick * double(tile_cols_) * double(tile_rows_);
  if (memory > 0 && tile > memory / 2) {
    std::snprintf(b, sizeof b,
                  ": rows of %llu voxels need %.1f GiB of conversion buffers even in bands of %llu brick rows, more "
                  "than half this machine's %.1f GiB of memory%s",
                  (unsigned long long)dims0_[0], tile / 1073741824.0, (unsigned long long)tile_rows_,
                  memory / 1073741824.0,
                  o_.tile_rows > 1 ? " (a smaller --tile-rows needs less)" : " (--tile-columns needs less)");
    return error(ErrorCode::kUnsupported, info.description + b);
  }
  return Status::ok();
}

uint64_t VolumeEngine::band_count(uint32_t level) const {
  return piece_count(schedule_->level_dims(level)[1], tile_rows_ * sok::kBrickY);
}

uint64_t VolumeEngine::band_rows(uint32_t level, uint64_t band) const {
  return piece_size(schedule_->level_dims(level)[1], tile_rows_ * sok::kBrickY, band);
}

uint64_t VolumeEngine::column_count(uint32_t level) const {
  return piece_count(schedule_->level_dims(level)[0], tile_cols_ * sok::kBrickX);
}

uint64_t VolumeEngine::column_width(uint32_t level, uint64_t column) const {
  return piece_size(schedule_->level_dims(level)[0], tile_cols_ * sok::kBrickX, column);
}

Status VolumeEngine::run_tiles(uint32_t t, LayerSink& sink) {
  const uint32_t top = levels_ - 1;
  tiles_.resize(levels_);
  const VolumeInfo& info = r_.info();
  const size_t stored_es = dtype_size(map_.stored_dtype);
  for (uint32_t k = 0; k < levels_; ++k)
    tiles_[k].resize(size_t(column_width(k, 0) * tile_rows_ * sok::kBrickY * sok::kBrickZ * stored_es));
  tile_input_.resize(size_t(column_width(0, 0) * tile_rows_ * sok::kBrickY * sok::kBrickZ * dtype_size(info.dtype)));
  note_peak();
  for (uint64_t j = 0; j < schedule_->layers(top); ++j)
    for (uint64_t b = 0; b < band_count(top); ++b)
      for (uint64_t c = 0; c < column_count(top); ++c) {
        bool zero = false;
        SOKUDO_TRY(make_tile(t, {top, j, b, c}, sink, zero));
      }
  return Status::ok();
}

// Fills tiles_[level] with a tile and hands its bricks to the sink. A tile of zero input (a
// level-0 box the reader knows to be zero, or a tile whose children all are) is neither read nor
// made when zero_tiles_skip(): its bricks keep the directory's absent entry, which is what they
// would be, and `zero` tells the parent to fill that part with the zero value.
Status VolumeEngine::make_tile(uint32_t t, const Tile& T, LayerSink& sink, bool& zero) {
  const uint64_t nx = column_width(T.level, T.column), ny = band_rows(T.level, T.band);
  const uint32_t depth = schedule_->layer_depth(T.level, T.layer);
  zero = false;
  if (T.level == 0) {
    SOKUDO_TRY(read_level0_tile(t, T, zero));
  } else {
    SOKUDO_TRY(make_children(t, T, sink, zero));
  }
  if (zero) return Status::ok();
  return encode_bricks(t, {T.level, T.layer}, {tiles_[T.level].data(), map_.stored_dtype, nx, ny, depth},
                       T.band * tile_rows_, sink, T.column * tile_cols_);
}

// Reads and maps a level-0 tile into tiles_[0], unless the reader knows it to be zero.
Status VolumeEngine::read_level0_tile(uint32_t t, const Tile& T, bool& zero) {
  const uint64_t nx = column_width(0, T.column), ny = band_rows(0, T.band);
  const uint32_t depth = schedule_->layer_depth(0, T.layer);
  const uint64_t z0 = T.layer * sok::kBrickZ, y0 = T.band * tile_rows_ * sok::kBrickY;
  const uint64_t x0 = T.column * tile_cols_ * sok::kBrickX, rows = uint64_t(depth) * ny;
  done_voxels_ += rows * nx;
  if (o_.progress) o_.progress(done_voxels_, dims0_[0] * dims0_[1] * dims0_[2] * r_.info().timesteps);
  if (skip_zero_ && r_.box_is_zero(t, z0, depth, y0, ny, x0, nx)) {
    zero = true;
    MappingStats z = zero_stats_;
    z.clamped *= rows * nx;
    stats_[t].merge(z);
    ++sum_.zero_tiles;
    sum_.zero_voxels += rows * nx;
    return Status::ok();
  }
  {
    StageClock clock(times_, Stage::kRead);
    if (nx == dims0_[0])
      SOKUDO_TRY(r_.read_band(t, z0, depth, y0, ny, tile_input_.data()));
    else
      SOKUDO_TRY(r_.read_box(t, z0, depth, y0, ny, x0, nx, tile_input_.data()));
  }
  map_rows(t, tile_input_.data(), tiles_[0].data(), rows, nx);
  return Status::ok();
}

// Makes the (up to eight) children of tile T at the finer level and reduces each into its part
// of tiles_[T.level]: slices h, rows v, columns u. All children zero: T is zero.
Status VolumeEngine::make_children(uint32_t t, const Tile& T, LayerSink& sink, bool& zero) {
  const LodSchedule& S = *schedule_;
  const uint32_t k = T.level;
  const uint64_t nx = column_width(k, T.column), ny = band_rows(k, T.band);
  const size_t es = dtype_size(map_.stored_dtype), slice = size_t(nx * ny) * es, row = size_t(nx) * es;
  struct Part {
    unsigned char* at;
    uint64_t nx, ny, slices;
  };
  std::vector<Part> zero_parts;  // filled only when some sibling is not zero
  bool all_zero = true;
  for (uint32_t h = 0; h < 2; ++h) {
    if (h == 1 && S.child_count(k, T.layer) < 2) break;
    for (uint32_t v = 0; v < 2 && 2 * T.band + v < band_count(k - 1); ++v)
      for (uint32_t u = 0; u < 2 && 2 * T.column + u < column_count(k - 1); ++u) {
        const Tile C{k - 1, 2 * T.layer + h, 2 * T.band + v, 2 * T.column + u};
        bool child_zero = false;
        SOKUDO_TRY(make_tile(t, C, sink, child_zero));
        all_zero = all_zero && child_zero;
        unsigned char* part = tiles_[k].data() + size_t(h) * (sok::kBrickZ / 2) * slice +
                              size_t(v) * (tile_rows_ * sok::kBrickY / 2) * row +
                              size_t(u) * (tile_cols_ * sok::kBrickX / 2) * es;
        const uint64_t cx = column_width(k - 1, C.column), cy = band_rows(k - 1, C.band);
        const uint32_t cd = S.layer_depth(k - 1, C.layer);
        if (child_zero)
          zero_parts.push_back({part, (cx + 1) / 2, (cy + 1) / 2, (cd + 1) / 2});
        else
          reduce_into(tiles_[k - 1].data(), cx, cy, cd, part, slice, row);
      }
  }
  zero = all_zero;
  if (!all_zero)
    for (const Part& q : zero_parts) fill_zero_quarter(q.nx, q.ny, q.slices, q.at, slice, row);
  return Status::ok();
}

// reduce_layer into a part of a tile whose rows are `row` bytes apart: directly when the part is
// the tile's whole width, else through a packed scratch copied row by row.
void VolumeEngine::reduce_into(const void* child, uint64_t cx, uint64_t cy, uint32_t cd, unsigned char* part,
                               size_t slice, size_t row) {
  const size_t es = dtype_size(map_.stored_dtype);
  const uint64_t ox = (cx + 1) / 2, oy = (cy + 1) / 2, oz = (cd + 1) / 2;
  if (ox * es == row) return reduce_layer(child, cx, cy, cd, part, slice);
  reduce_scratch_.resize(size_t(ox * oy * oz) * es);
  reduce_layer(child, cx, cy, cd, reduce_scratch_.data());
  for (uint64_t z = 0; z < oz; ++z)
    for (uint64_t y = 0; y < oy; ++y)
      std::memcpy(part + z * slice + y * row, reduce_scratch_.data() + size_t((z * oy + y) * ox) * es, size_t(ox) * es);
}

// What reduce_layer writes for a child of zero input: the zero's stored value (the mean or max of
// equal values is that value, exactly, for every store zero_tiles_skip() allows).
void VolumeEngine::fill_zero_quarter(uint64_t nx, uint64_t ny, uint64_t slices, unsigned char* dst, size_t slice,
                                     size_t row) {
  const size_t es = zero_stored_.size(), bytes = size_t(nx) * es;
  std::vector<unsigned char> line(bytes);
  for (size_t x = 0; x < bytes; x += es) std::memcpy(line.data() + x, zero_stored_.data(), es);
  for (uint64_t z = 0; z < slices; ++z)
    for (uint64_t y = 0; y < ny; ++y) std::memcpy(dst + z * slice + y * row, line.data(), bytes);
}

// The bound of the tiled path: the input band, one tile per level and two batches of bricks.
void VolumeEngine::note_peak() {
  uint64_t held = tile_input_.capacity();
  for (const auto& b : tiles_) held += b.capacity();
  peak_ = std::max(peak_, held + 2 * kBatchBricks * (sok::kBrickVoxels * dtype_size(map_.stored_dtype) * 2));
}

}  // namespace sokudo
