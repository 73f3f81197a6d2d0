#include "tools/volume_engine.h"

#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <chrono>
#include <cmath>
#include <cstring>

#include <unistd.h>

#include "formats/archive/archive_reader.h"
#include "formats/archive/brick_codec.h"
#include "formats/archive/checksum.h"
#include "formats/archive/volume_view.h"
#include "tools/lod_pyramid.h"
#include "tools/payload_sharing.h"
#include "tools/peak_memory.h"
#include "tools/slab_stream.h"
#include "tools/value_histogram.h"

namespace sokudo {

VolumeEngine::VolumeEngine(VolumeReader& reader, const VolumeConvertOptions& options) : r_(reader), o_(options) {}

Status VolumeEngine::prepare(uint32_t parts, const HistogramScan& histogram) {
  start_ = std::chrono::steady_clock::now();
  const VolumeInfo& info = r_.info();
  for (int a = 0; a < 3; ++a) {
    dims0_[a] = info.dims[a];
    if (dims0_[a] == 0) return error(ErrorCode::kFormat, info.description + ": a dimension is zero");
  }
  const uint64_t bx = (dims0_[0] + sok::kBrickX - 1) / sok::kBrickX, by = (dims0_[1] + sok::kBrickY - 1) / sok::kBrickY;
  if (bx > UINT32_MAX || by > UINT32_MAX || (dims0_[2] + sok::kBrickZ - 1) / sok::kBrickZ > UINT32_MAX) {
    return error(ErrorCode::kOutOfRange, "volume too large: brick grid exceeds 2^32 per axis");
  }
  levels_ = level_count(dims0_);
  if (o_.max_levels) levels_ = std::min(levels_, o_.max_levels);
  schedule_ = std::make_unique<LodSchedule>(dims0_, levels_, parts);

  // Slab depth: the reader's preference rounded up to whole layers, at most 8 layers.
  uint64_t depth = std::max<uint64_t>(r_.preferred_slab_depth(), sok::kBrickZ);
  depth = std::min<uint64_t>((depth + sok::kBrickZ - 1) / sok::kBrickZ * sok::kBrickZ, 8 * sok::kBrickZ);
  SOKUDO_TRY(choose_tiles(parts, depth));
  if (tile_rows_) depth = sok::kBrickZ;
  r_.set_slab_depth(depth);
  if (tile_rows_) r_.set_band_rows(tile_rows_ * sok::kBrickY);
  depth_ = depth;

  // Value mapping, with the automatic choices from a pre-pass where asked for.
  const bool quantized = o_.store == StoreMode::kU8 || o_.store == StoreMode::kU16;
  ValueMapping probe = ValueMapping::make(info.dtype, info.value_scale, info.value_offset, StoreMode::kNative, 0, 1);
  std::array<double, 2> window{0, 1};
  std::optional<ValueHistogram> hist;
  if ((quantized && !o_.window) || o_.empty == VolumeConvertOptions::Empty::kAuto) {
    if (!tile_rows_) SOKUDO_TRY(buffers_fit(depth, 0));  // the pre-pass reads slabs too
    const HistogramTiles tiles{tile_rows_ * sok::kBrickY, tile_cols_ * sok::kBrickX};
    auto h = histogram ? histogram(r_, probe, depth) : scan_histogram(r_, probe, depth, nullptr, tiles);
    if (!h) return h.status();
    hist = std::move(*h);
  }
  if (quantized) {
    if (o_.window) {
      window = *o_.window;
    } else {
      window = {hist->percentile(0.001), hist->percentile(0.999)};
      sum_.window = window;
      if (o_.note) {
        char b[160];
        std::snprintf(b, sizeof b, "window auto: [%.6g, %.6g] (0.1%% and 99.9%% percentiles)", window[0], window[1]);
        o_.note(b);
      }
    }
    if (!(window[1] > window[0])) {
      return error(ErrorCode::kInvalidArgument, "--window: HI must be greater than LO");
    }
    sum_.window = window;
  }
  map_ = ValueMapping::make(info.dtype, info.value_scale, info.value_offset, o_.store, window[0], window[1]);
  mapper_ = std::make_unique<ValueMapper>(map_);
  switch (o_.empty) {
    case VolumeConvertOptions::Empty::kNone:
      if (info.background) band_ = {true, *info.background, *info.background};
      break;
    case VolumeConvertOptions::Empty::kBelow:
      band_ = {true, -INFINITY, o_.empty_hi};
      break;
    case VolumeConvertOptions::Empty::kBand:
      band_ = {true, o_.empty_lo, o_.empty_hi};
      break;
    case VolumeConvertOptions::Empty::kAuto: {
      const double th = hist->otsu_threshold();
      band_ = {true, -INFINITY, th};
      sum_.auto_threshold = th;
      if (o_.note) {
        char b[160];
        std::snprintf(b, sizeof b, "empty auto: bricks with every voxel <= %.6g are empty (Otsu threshold)", th);
        o_.note(b);
      }
      break;
    }
  }
  choose_absent_entry();
  slots_.resize(2 * kBatchBricks);
  pending_.assign(levels_, {});
  spare_.assign(levels_, {});
  stats_.assign(info.timesteps, {});
  return Status::ok();
}

std::vector<DirectoryBuilder> VolumeEngine::empty_directories() const {
  std::vector<DirectoryBuilder> dirs;
  dirs.reserve(size_t(r_.info().timesteps) * levels_);
  for (uint32_t t = 0; t < r_.info().timesteps; ++t)
    for (uint32_t l = 0; l < levels_; ++l) dirs.emplace_back(schedule_->level_dims(l), absent_);
  return dirs;
}

// The entry of a brick of zero input voxels, classified as encode_bricks would. Bands of zeros
// may skip their bricks only when that entry is the same for every extent and every level: an
// integer store (its statistics are exact), or a float store whose zero is +0 stored and physical.
void VolumeEngine::choose_absent_entry() {
  const size_t ses = dtype_size(map_.stored_dtype);
  const std::vector<unsigned char> zero(dtype_size(r_.info().dtype), 0);
  zero_stored_.assign(ses, 0);
  mapper_->map(zero.data(), zero_stored_.data(), 1);
  zero_stats_ = mapper_->take();
  std::vector<unsigned char> brick(sok::kBrickVoxels * ses);
  for (size_t i = 0; i < sok::kBrickVoxels; ++i) std::memcpy(brick.data() + i * ses, zero_stored_.data(), ses);
  const uint16_t full[3] = {sok::kBrickX, sok::kBrickY, sok::kBrickZ};
  const BrickStats st = classify_brick(brick.data(), map_.stored_dtype, full, map_.scale, map_.offset, band_);
  absent_ = {};
  if (st.state == sok::BrickState::kStored) {  // never matches a real entry: every page is stored
    absent_.state = uint8_t(sok::BrickState::kEmpty);
    absent_.min = absent_.max = absent_.mean = NAN;
    skip_zero_ = false;
    return;
  }
  absent_.state = uint8_t(st.state);
  absent_.min = st.min;
  absent_.max = st.max;
  absent_.mean = st.mean;
  absent_.constant_bits = st.constant_bits;
  absent_.occupied = st.occupied ? sok::kOccupiedAll : 0;
  const bool zero_bits = std::all_of(zero_stored_.begin(), zero_stored_.end(), [](unsigned char c) { return c == 0; });
  const double phys = map_.physical_from_stored(load_as_double(map_.stored_dtype, zero_stored_.data(), 0));
  skip_zero_ = !dtype_is_float(map_.stored_dtype) || (zero_bits && phys == 0 && !std::signbit(phys));
}

double VolumeEngine::zero_fill_sum(uint64_t voxels) const {
  if (absent_.state != uint8_t(sok::BrickState::kEmpty)) return 0;
  return absent_.mean * double(voxels);
}

Status VolumeEngine::encode_layer(uint32_t t, LayerId id, const void* data, LayerSink& sink) {
  const uint64_t* dims = schedule_->level_dims(id.level);
  return encode_bricks(t, id, {data, map_.stored_dtype, dims[0], dims[1], schedule_->layer_depth(id.level, id.layer)},
                       0, sink);
}

// The bricks of `layer` (a whole layer of level id.level, or a tile of it: brick rows from
// `first_row`, brick columns from `first_column`), in batches of kBatchBricks handed to the sink
// in directory order.
Status VolumeEngine::encode_bricks(uint32_t t, LayerId id, const LayerView& layer, uint64_t first_row, LayerSink& sink,
                                   uint64_t first_column) {
  const uint64_t gx = (layer.dims_x + sok::kBrickX - 1) / sok::kBrickX;
  const uint64_t level_gx = (schedule_->level_dims(id.level)[0] + sok::kBrickX - 1) / sok::kBrickX;
  const uint64_t count = gx * ((layer.dims_y + sok::kBrickY - 1) / sok::kBrickY);
  const size_t es = dtype_size(map_.stored_dtype);
  const bool level0 = id.level == 0;
  for (uint64_t first = 0; first < count; first += kBatchBricks) {
    const size_t n = size_t(std::min<uint64_t>(kBatchBricks, count - first));
    const size_t base = batch_half_ * kBatchBricks;
    tbb::parallel_for(size_t(0), n, [&](size_t i) {
      thread_local std::unique_ptr<BrickEncoder> enc;
      thread_local std::pair<int, int> enc_key{-1, -1};
      if (!enc || enc_key != std::pair<int, int>(int(o_.codec), o_.zstd_level)) {
        enc = std::make_unique<BrickEncoder>(o_.codec, o_.zstd_level);
        enc_key = {int(o_.codec), o_.zstd_level};
      }
      BrickSlot& s = slots_[base + i];
      s.raw.resize(sok::kBrickVoxels * es);
      const uint64_t b = first + i;
      s.brick = (first_row + b / gx) * level_gx + first_column + b % gx;
      sok::BrickEntry e{};
      {
        StageClock clock(times_, Stage::kCut);
        cut_brick(layer, b % gx, b / gx, s.raw.data(), e.extent);
      }
      BrickStats st;
      {
        StageClock clock(times_, Stage::kClassify);
        st = classify_brick(s.raw.data(), map_.stored_dtype, e.extent, map_.scale, map_.offset, band_);
      }
      e.state = uint8_t(st.state);
      e.min = st.min;
      e.max = st.max;
      e.mean = st.mean;
      e.occupied = st.occupied;
      e.constant_bits = st.constant_bits;
      s.fill_sum = st.state == sok::BrickState::kEmpty && level0 ? st.sum_for_fill : 0;
      s.fill_count = st.state == sok::BrickState::kEmpty && level0 ? st.count_for_fill : 0;
      if (st.state == sok::BrickState::kStored) {
        {
          StageClock clock(times_, Stage::kCompress);
          e.codec = uint8_t(enc->encode(s.raw.data(), s.raw.size(), s.payload));
        }
        e.stored_size = uint32_t(s.payload.size());
        StageClock clock(times_, Stage::kChecksum);
        e.checksum = checksum64(s.payload.data(), s.payload.size());
      }
      s.entry = e;
    });
    SOKUDO_TRY(finish_take());
    start_take(t, id, n, base, sink);
    batch_half_ ^= 1;
  }
  return Status::ok();
}

void VolumeEngine::start_take(uint32_t t, LayerId id, size_t n, size_t base, LayerSink& sink) {
  takes_.run([this, t, id, n, base, &sink] {
    StageClock clock(times_, Stage::kWrite);
    for (size_t i = 0; i < n && take_status_.is_ok(); ++i)
      take_status_ = sink.take(t, id, slots_[base + i].brick, slots_[base + i]);
  });
}

Status VolumeEngine::finish_take() {
  takes_.wait();
  return take_status_;
}

// Maps `rows` rows of level-0 voxels (file dtype) into dst (stored dtype), in parallel over rows;
// the mapper's statistics merge order-independently into time step t's.
void VolumeEngine::map_rows(uint32_t t, const unsigned char* src, unsigned char* dst, uint64_t rows,
                            uint64_t row_voxels) {
  const size_t file_es = dtype_size(r_.info().dtype), stored_es = dtype_size(map_.stored_dtype);
  const uint64_t nx = row_voxels;
  const uint64_t chunks = std::min<uint64_t>(rows, 1024), per = (rows + chunks - 1) / chunks;
  tbb::parallel_for(uint64_t(0), chunks, [&](uint64_t c) {
    const uint64_t r0 = c * per, r1 = std::min(rows, r0 + per);
    if (r0 >= r1) return;
    StageClock clock(times_, Stage::kMap);
    mapper_->map(src + r0 * nx * file_es, dst + r0 * nx * stored_es, size_t((r1 - r0) * nx));
  });
  stats_[t].merge(mapper_->take());
}

Status VolumeEngine::complete(uint32_t t, LayerId id, const void* data, uint32_t part, LayerSink& sink,
                              HalfExchange* exchange) {
  SOKUDO_TRY(encode_layer(t, id, data, sink));
  if (id.level + 1 >= levels_) return Status::ok();
  return add_half(t, {id.level + 1, id.layer / 2}, uint32_t(id.layer % 2), data, id, part, sink, exchange);
}

// The next level's (depth + 1) / 2 slices of a child layer, one output slice per task: each reads
// only its own pair of input slices, so the result does not depend on the thread count.
void VolumeEngine::reduce_layer(const void* child, uint64_t nx, uint64_t ny, uint32_t depth, void* out,
                                size_t out_slice) {
  const size_t es = dtype_size(map_.stored_dtype);
  const size_t in_slice = size_t(nx * ny) * es;
  if (out_slice == 0) out_slice = size_t(((nx + 1) / 2) * ((ny + 1) / 2)) * es;
  tbb::parallel_for(uint32_t(0), (depth + 1) / 2, [&](uint32_t k) {
    StageClock clock(times_, Stage::kLod);
    reduce_slices(map_.stored_dtype, o_.lod_filter, static_cast<const unsigned char*>(child) + 2 * size_t(k) * in_slice,
                  nx, ny, std::min(2u, depth - 2 * k), static_cast<unsigned char*>(out) + size_t(k) * out_slice);
  });
}

Status VolumeEngine::add_half(uint32_t t, LayerId parent, uint32_t half, const void* child_data, LayerId child,
                              uint32_t part, LayerSink& sink, HalfExchange* exchange) {
  const LodSchedule& S = *schedule_;
  const uint64_t* cd = S.level_dims(child.level);
  const uint32_t cdepth = S.layer_depth(child.level, child.layer);
  const uint64_t* pd = S.level_dims(parent.level);
  const size_t slice = size_t(pd[0] * pd[1] * dtype_size(map_.stored_dtype));
  const uint32_t owner = S.owner(parent.level, parent.layer);
  if (owner != part) {
    assert(exchange && owner > part);
    half_.resize(slice * ((cdepth + 1) / 2));
    reduce_layer(child_data, cd[0], cd[1], cdepth, half_.data());
    exchange->send(owner, t, child, half_.data(), half_.size());
    return Status::ok();
  }
  Pending& P = pending_[parent.level][parent.layer];
  if (P.data.empty()) P.data = take_spare(parent.level, slice * sok::kBrickZ);
  reduce_layer(child_data, cd[0], cd[1], cdepth, P.data.data() + size_t(half) * (sok::kBrickZ / 2) * slice);
  P.children |= 1u << half;
  if (P.children != (S.child_count(parent.level, parent.layer) == 2 ? 3u : 1u)) return Status::ok();
  PageBuffer data = std::move(P.data);
  pending_[parent.level].erase(parent.layer);
  const Status s = complete(t, parent, data.data(), part, sink, exchange);
  spare_[parent.level].push_back(std::move(data));
  return s;
}

// A layer buffer of `bytes` for `level`, reused when one is spare: fresh pages fault in slowly
// (BUILD-NOTES: 0.2-0.4 GB/s), and every coarse layer is filled completely before it is read.
PageBuffer VolumeEngine::take_spare(uint32_t level, size_t bytes) {
  PageBuffer b;
  if (!spare_[level].empty()) {
    b = std::move(spare_[level].back());
    spare_[level].pop_back();
  }
  b.resize(bytes);
  return b;
}

uint64_t VolumeEngine::physical_memory() { return physical_memory_bytes(); }

// The converter holds two input slabs and one stored layer of the full x-y extent: refuse,
// before allocating, a volume whose slices make those larger than the machine's memory
// (65536 x 65536 u8 needs 384 GiB), instead of dying of bad_alloc or the OOM killer.
Status VolumeEngine::buffers_fit(uint64_t depth, size_t stored_es) const {
  const VolumeInfo& info = r_.info();
  const unsigned __int128 need =
      (unsigned __int128)dims0_[0] * dims0_[1] * (2 * depth * dtype_size(info.dtype) + sok::kBrickZ * stored_es);
  const uint64_t memory = physical_memory();
  if (memory > 0 && need > memory) {
    char b[256];
    std::snprintf(
        b, sizeof b,
        ": slices of %llu x %llu voxels need %.1f GiB of conversion buffers (two %llu-slice input slabs and one "
        "32-slice layer), more than this machine's %.1f GiB of memory",
        (unsigned long long)dims0_[0], (unsigned long long)dims0_[1], double(need) / 1073741824.0,
        (unsigned long long)depth, double(memory) / 1073741824.0);
    return error(ErrorCode::kUnsupported, info.description + b);
  }
  return Status::ok();
}

Status VolumeEngine::run_timestep(uint32_t t, uint32_t part, LayerSink& sink, HalfExchange* exchange) {
  Status s = tile_rows_ ? run_tiles(t, sink) : run_layers(t, part, sink, exchange);
  const Status taken = finish_take();  // the last batch, and the one in flight when a step failed
  return s.is_ok() ? taken : s;
}

Status VolumeEngine::run_layers(uint32_t t, uint32_t part, LayerSink& sink, HalfExchange* exchange) {
  const LodSchedule& S = *schedule_;
  const VolumeInfo& info = r_.info();
  const uint64_t L0 = S.first_layer(part), L1 = S.first_layer(part + 1);
  const size_t file_es = dtype_size(info.dtype), stored_es = dtype_size(map_.stored_dtype);
  const uint64_t slice = dims0_[0] * dims0_[1];
  const uint64_t z_end = std::min(L1 * sok::kBrickZ, dims0_[2]);
  const uint64_t part_voxels = (z_end - std::min(z_end, L0 * sok::kBrickZ)) * slice * info.timesteps;
  SOKUDO_TRY(buffers_fit(depth_, stored_es));
  if (L0 < L1) {
    PageBuffer layer(size_t(slice * sok::kBrickZ * stored_es));
    SlabStream stream(r_, t, depth_, L0 * sok::kBrickZ, z_end, times_);
    for (;;) {
      uint64_t z0 = 0, nz = 0;
      const void* slab = nullptr;
      SOKUDO_TRY(stream.next(z0, nz, slab));
      if (nz == 0) break;
      for (uint64_t lz = 0; lz < nz; lz += sok::kBrickZ) {
        const uint32_t d = uint32_t(std::min<uint64_t>(sok::kBrickZ, nz - lz));
        const auto* src = static_cast<const unsigned char*>(slab) + lz * slice * file_es;
        map_rows(t, src, layer.data(), uint64_t(d) * dims0_[1], dims0_[0]);
        SOKUDO_TRY(complete(t, {0, (z0 + lz) / sok::kBrickZ}, layer.data(), part, sink, exchange));
        done_voxels_ += uint64_t(d) * slice;
        if (o_.progress) o_.progress(done_voxels_, part_voxels);
      }
      uint64_t held = 0;
      for (const auto& lv : pending_)
        for (const auto& [j, p] : lv) held += p.data.capacity();
      for (const auto& lv : spare_)
        for (const auto& b : lv) held += b.capacity();
      peak_ = std::max(peak_, stream.bytes_held() + layer.capacity() + held + half_.capacity() +
                                  2 * kBatchBricks * (sok::kBrickVoxels * stored_es * 2));
    }
  }
  // Coarse layers whose first child belongs to a lower part, finest level first: their halves
  // come from below, so completing them never waits on a higher part.
  for (uint32_t k = 1; k < levels_; ++k) {
    while (!pending_[k].empty()) {
      auto it = pending_[k].begin();
      const LayerId parent{k, it->first};
      const uint32_t need = S.child_count(k, parent.layer) == 2 ? 3u : 1u;
      for (uint32_t h = 0; h < 2; ++h) {
        if (!(need & (1u << h)) || (it->second.children & (1u << h))) continue;
        const LayerId child{k - 1, 2 * parent.layer + h};
        const uint32_t from = S.owner(child.level, child.layer);
        assert(exchange && from < part);
        const uint64_t* pd = S.level_dims(k);
        const size_t ps = size_t(pd[0] * pd[1] * stored_es);
        const uint32_t half = (S.layer_depth(child.level, child.layer) + 1) / 2;
        SOKUDO_TRY(
            exchange->receive(from, t, child, it->second.data.data() + size_t(h) * (sok::kBrickZ / 2) * ps, ps * half));
        it->second.children |= 1u << h;
      }
      PageBuffer data = std::move(it->second.data);
      pending_[k].erase(it);
      SOKUDO_TRY(complete(t, parent, data.data(), part, sink, exchange));
      spare_[k].push_back(std::move(data));
    }
  }
  return Status::ok();
}

Status VolumeEngine::write_tables(ArchiveWriter& w, const std::vector<DirectoryBuilder>& dirs,
                                  const MappingStats& mstats, double fill_sum, uint64_t fill_count) {
  const VolumeInfo& info = r_.info();
  const bool quantized = o_.store == StoreMode::kU8 || o_.store == StoreMode::kU16;
  sok::VolumeParams p{};
  for (int a = 0; a < 3; ++a) {
    p.dims[a] = dims0_[a];
    p.spacing[a] = info.spacing[a];
    p.origin[a] = info.origin[a];
  }
  std::memcpy(p.units, info.units.data(), std::min(info.units.size(), sizeof p.units - 1));
  for (int k = 0; k < 9; ++k) p.axes[k] = info.axes[k];
  p.timesteps = info.timesteps;
  p.levels = levels_;
  p.brick[0] = sok::kBrickX;
  p.brick[1] = sok::kBrickY;
  p.brick[2] = sok::kBrickZ;
  p.source_dtype = uint8_t(map_.source_dtype);
  p.stored_dtype = uint8_t(map_.stored_dtype);
  p.lod_filter = uint8_t(o_.lod_filter);
  p.empty_rule = uint8_t(band_.enabled ? sok::EmptyRule::kBand : sok::EmptyRule::kNone);
  p.time_step = info.time_step;
  p.scale = map_.scale;
  p.offset = map_.offset;
  p.value_min = mstats.any_finite ? mstats.value_min : 0;
  p.value_max = mstats.any_finite ? mstats.value_max : 0;
  p.error_bound = mstats.max_error;
  p.empty_lo = band_.lo;
  p.empty_hi = band_.hi;
  // Empty bricks read back as the mean of the voxels they replaced, snapped to a stored value.
  double fill = fill_count ? fill_sum / double(fill_count)
                           : (band_.enabled ? std::max(band_.lo, std::min(band_.hi, p.value_min)) : 0);
  {
    unsigned char b[8];
    fill_stored(map_.stored_dtype, map_.scale, map_.offset, fill, b, 1);
    p.empty_fill = map_.physical_from_stored(load_as_double(map_.stored_dtype, b, 0));
  }
  p.nonfinite_count = mstats.nonfinite;
  p.clamped_count = mstats.clamped;
  std::strncpy(p.units, info.units.c_str(), sizeof p.units - 1);

  auto obj = w.add_object(o_.object_name, sok::ObjectKind::kVolume, &p, sizeof p);
  if (!obj) return obj.status();
  std::vector<sok::LevelRecord> table(size_t(info.timesteps) * levels_);
  sum_.per_level.assign(levels_, {});
  // Directory sections follow the object; the level table is the last section.
  for (uint32_t t = 0; t < info.timesteps; ++t)
    for (uint32_t l = 0; l < levels_; ++l) {
      const DirectoryBuilder& dir = dirs[size_t(t) * levels_ + l];
      const uint64_t before = w.bytes_written();
      sum_.paged_directories += dir.writes_paged(o_.directory);
      auto sec = dir.write(w, o_.directory);
      if (!sec) return sec.status();
      sum_.directory_bytes += w.bytes_written() - before;
      sok::LevelRecord& L = table[size_t(t) * levels_ + l];
      L.time = t;
      L.level = l;
      level_dims(dims0_, l, L.dims);
      L.grid[0] = uint32_t((L.dims[0] + 63) / 64);
      L.grid[1] = uint32_t((L.dims[1] + 31) / 32);
      L.grid[2] = uint32_t((L.dims[2] + 31) / 32);
      L.directory_section = *sec;
      L.brick_count = dir.size();
      count_states(dir, L);
      LevelSummary& ls = sum_.per_level[l];
      ls.total += L.brick_count;
      ls.empty += L.empty_count;
      ls.constant += L.constant_count;
      ls.stored += L.stored_count;
      ls.stored_bytes += L.stored_bytes;
    }
  auto sec =
      w.add_section(uint32_t(sok::SectionType::kLevelTable), table.data(), table.size(), sizeof(sok::LevelRecord));
  if (!sec) return sec.status();

  sum_.object_name = o_.object_name;
  sum_.input_description = info.description;
  sum_.reader = r_.format_name();
  sum_.spacing = info.spacing;
  sum_.origin = info.origin;
  sum_.units = info.units;
  sum_.geometry_from = info.geometry_from;
  sum_.dims = {dims0_[0], dims0_[1], dims0_[2]};
  sum_.timesteps = info.timesteps;
  sum_.levels = levels_;
  sum_.source_dtype = map_.source_dtype;
  sum_.stored_dtype = map_.stored_dtype;
  sum_.scale = map_.scale;
  sum_.offset = map_.offset;
  sum_.error_bound = mstats.max_error;
  sum_.step_error = quantized ? map_.scale / 2 : 0;
  sum_.value_min = p.value_min;
  sum_.value_max = p.value_max;
  sum_.nonfinite = mstats.nonfinite;
  sum_.clamped = mstats.clamped;
  sum_.input_bytes = dims0_[0] * dims0_[1] * dims0_[2] * info.timesteps * dtype_size(info.dtype);
  const SharedPayloads shared =
      count_shared(info.timesteps, levels_,
                   [&](uint32_t t, uint32_t l) -> const DirectoryBuilder& { return dirs[size_t(t) * levels_ + l]; });
  sum_.shared_bricks = shared.bricks;
  sum_.shared_bytes = shared.bytes;
  sum_.payload_bytes = 0;
  for (const auto& l : sum_.per_level) sum_.payload_bytes += l.stored_bytes;
  sum_.payload_bytes -= shared.bytes;
  sum_.peak_buffer_bytes = std::max(sum_.peak_buffer_bytes, peak_);
  sum_.tile_rows = tile_rows_;
  sum_.tile_columns = tile_rows_ ? tile_cols_ : 0;
  sum_.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  sum_.stage_seconds = times_.seconds();
  sum_.map_kernel = ValueMapper::kernel_name(mapper_->kernel());
  return Status::ok();
}

}  // namespace sokudo
