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

#include "tools/volume_engine.h"

namespace sokudo {

namespace {

// A level-0 band's buffers (input, tile and the coarser levels' tiles) aim at this size: reads
// large enough to run at the file's speed, far below the machine's memory.
constexpr double kBandTargetBytes = 64.0 * 1048576;

}  // namespace

// Whole slabs unless --tile-rows asks for bands, or two slabs and a stored layer would take more
// than half the machine's memory and the reader can read bands. A band of R brick rows holds its
// input (file dtype) and one tile per level (stored dtype, the coarser ones at most as much again).
Status VolumeEngine::choose_tiles(uint32_t parts, uint64_t depth) {
  const VolumeInfo& info = r_.info();
  const size_t fes = dtype_size(info.dtype), ses = std::max<size_t>(fes, 2);
  const double memory = double(physical_memory());
  const double whole = double(dims0_[0]) * double(dims0_[1]) * double(2 * depth * fes + sok::kBrickZ * ses);
  const double per_row = double(dims0_[0]) * sok::kBrickY * sok::kBrickZ * double(fes + 2 * ses);
  const uint64_t grid_y = (dims0_[1] + sok::kBrickY - 1) / sok::kBrickY;
  if (o_.tile_rows)
    tile_rows_ = std::min(o_.tile_rows, grid_y);
  else if (parts == 1 && memory > 0 && whole > memory / 2 && r_.reads_bands())  // a split keeps whole slabs
    tile_rows_ = std::clamp<uint64_t>(uint64_t(kBandTargetBytes / per_row), 1, grid_y);
  if (!tile_rows_) return Status::ok();
  char b[320];
  if (!r_.reads_bands()) {
    return error(ErrorCode::kUnsupported,
                 info.description + ": --tile-rows: " + r_.format_name() + " input cannot be read in bands of rows");
  }
  if (parts > 1) {
    std::snprintf(b, sizeof b,
                  ": bands of %llu brick rows (--tile-rows, or slices too large for whole slabs) are not supported in "
                  "a split (MPI) conversion yet",
                  (unsigned long long)tile_rows_);
    return error(ErrorCode::kUnsupported, info.description + b);
  }
  if (memory > 0 && per_row * double(tile_rows_) > memory / 2) {
    std::snprintf(b, sizeof b,
                  ": rows of %llu voxels need %.1f GiB of conversion buffers even in bands of %llu brick rows, more "
                  "than half this machine's %.1f GiB of memory%s",
                  (unsigned long long)dims0_[0], per_row * double(tile_rows_) / 1073741824.0,
                  (unsigned long long)tile_rows_, memory / 1073741824.0,
                  o_.tile_rows > 1 ? " (a smaller --tile-rows needs less)" : "");
    return error(ErrorCode::kUnsupported, info.description + b);
  }
  return Status::ok();
}

uint64_t VolumeEngine::band_count(uint32_t level) const {
  const uint64_t rows = tile_rows_ * sok::kBrickY;
  return (schedule_->level_dims(level)[1] + rows - 1) / rows;
}

uint64_t VolumeEngine::band_rows(uint32_t level, uint64_t band) const {
  const uint64_t rows = tile_rows_ * sok::kBrickY;
  return std::min(rows, schedule_->level_dims(level)[1] - band * rows);
}

Status VolumeEngine::run_tiles(uint32_t t, LayerSink& sink) {
  const uint32_t top = levels_ - 1;
  tiles_.resize(levels_);
  const VolumeInfo& info = r_.info();
  const size_t stored_es = dtype_size(map_.stored_dtype);
  for (uint32_t k = 0; k < levels_; ++k)
    tiles_[k].resize(size_t(schedule_->level_dims(k)[0] * tile_rows_ * sok::kBrickY * sok::kBrickZ * stored_es));
  tile_input_.resize(size_t(dims0_[0] * tile_rows_ * sok::kBrickY * sok::kBrickZ * dtype_size(info.dtype)));
  note_peak();
  for (uint64_t j = 0; j < schedule_->layers(top); ++j)
    for (uint64_t b = 0; b < band_count(top); ++b) SOKUDO_TRY(make_tile(t, top, j, b, sink));
  return Status::ok();
}

// Fills tiles_[level] with tile (level, layer, band) and hands its bricks to the sink.
Status VolumeEngine::make_tile(uint32_t t, uint32_t level, uint64_t layer, uint64_t band, LayerSink& sink) {
  const LodSchedule& S = *schedule_;
  const uint64_t nx = S.level_dims(level)[0], ny = band_rows(level, band);
  const uint32_t depth = S.layer_depth(level, layer);
  const size_t es = dtype_size(map_.stored_dtype), slice = size_t(nx * ny) * es;
  if (level == 0) {
    {
      StageClock clock(times_, Stage::kRead);
      SOKUDO_TRY(
          r_.read_band(t, layer * sok::kBrickZ, depth, band * tile_rows_ * sok::kBrickY, ny, tile_input_.data()));
    }
    const uint64_t rows = uint64_t(depth) * ny;
    map_rows(t, tile_input_.data(), tiles_[0].data(), rows);
    done_voxels_ += rows * nx;
    if (o_.progress) o_.progress(done_voxels_, dims0_[0] * dims0_[1] * dims0_[2] * r_.info().timesteps);
  } else {
    for (uint32_t h = 0; h < 2; ++h) {
      if (h == 1 && S.child_count(level, layer) < 2) break;
      for (uint32_t v = 0; v < 2; ++v) {
        const uint64_t cb = 2 * band + v;
        if (cb >= band_count(level - 1)) break;
        SOKUDO_TRY(make_tile(t, level - 1, 2 * layer + h, cb, sink));
        unsigned char* quarter = tiles_[level].data() + size_t(h) * (sok::kBrickZ / 2) * slice +
                                 size_t(v) * (tile_rows_ * sok::kBrickY / 2) * size_t(nx) * es;
        reduce_layer(tiles_[level - 1].data(), S.level_dims(level - 1)[0], band_rows(level - 1, cb),
                     S.layer_depth(level - 1, 2 * layer + h), quarter, slice);
      }
    }
  }
  return encode_bricks(t, {level, layer}, {tiles_[level].data(), map_.stored_dtype, nx, ny, depth}, band * tile_rows_,
                       sink);
}

// The bound of the tiled path: the input band, one tile per level and two batches of bricks.
void VolumeEngine::note_peak() {
  uint64_t held = tile_input_.capacity();
  for (const auto& b : tiles_) held += b.capacity();
  peak_ = std::max(peak_, held + 2 * kBatchBricks * (sok::kBrickVoxels * dtype_size(map_.stored_dtype) * 2));
}

}  // namespace sokudo
