#include "player/brick_streamer.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "formats/archive/dtype.h"
#include "formats/archive/volume_view.h"
#include "player/brick_cells.h"
#include "shaders/config.h"

namespace sokudo {

namespace {

// Calls fn with each voxel of the brick at `base` (level voxels) and `apron` voxels around it, x
// fastest, from its 3x3x3 decoded neighbourhood, coordinates clamped to the level's dims
// (clamp-to-edge filtering).
template <typename Fn>
void for_each_around(const std::shared_ptr<const std::vector<uint16_t>> nb[27], const int64_t base[3],
                     const int64_t dims[3], int apron, Fn&& fn) {
  const int64_t B[3] = {SOKUDO_BRICK_X, SOKUDO_BRICK_Y, SOKUDO_BRICK_Z};
  int64_t n[3];
  std::vector<int> which[3];
  std::vector<int64_t> local[3];
  for (int a = 0; a < 3; ++a) {
    n[a] = B[a] + 2 * apron;
    which[a].resize(size_t(n[a])), local[a].resize(size_t(n[a]));
    for (int64_t i = 0; i < n[a]; ++i) {
      const int64_t g = std::clamp<int64_t>(base[a] + i - apron, 0, dims[a] - 1), b = g / B[a];
      which[a][size_t(i)] = int(b - base[a] / B[a]);  // -1, 0, 1
      local[a][size_t(i)] = g - b * B[a];
    }
  }
  for (size_t z = 0; z < size_t(n[2]); ++z)
    for (size_t y = 0; y < size_t(n[1]); ++y)
      for (size_t x = 0; x < size_t(n[0]); ++x) {
        const auto& src = nb[(which[2][z] + 1) * 9 + (which[1][y] + 1) * 3 + (which[0][x] + 1)];
        fn((*src)[size_t(local[0][x] + B[0] * (local[1][y] + B[1] * local[2][z]))]);
      }
}

}  // namespace

uint16_t ValueRange::to_unorm(double v) const {
  if (!(hi > lo)) return 0;
  double n = (v - lo) / (hi - lo);
  if (!(n > 0)) n = 0;  // NaN reads as the low end
  if (n > 1) n = 1;
  return uint16_t(std::lround(n * 65535.0));
}

ValueRange value_range_of(const VolumeView& v) {
  const auto& p = v.params();
  ValueRange r;
  r.lo = std::min(p.value_min, p.empty_fill);
  r.hi = std::max(p.value_max, p.empty_fill);
  if (!(r.hi > r.lo)) r.hi = r.lo + 1;
  return r;
}

BrickStreamer::BrickStreamer(const VolumeView& view, ValueRange range, int threads, size_t cache_bricks)
    : view_(view),
      range_(range),
      cache_cap_(cache_bricks),
      queue_(threads, [this](const BrickKey& k) { return assemble(k); }) {}

BrickStreamer::~BrickStreamer() = default;

std::shared_ptr<const std::vector<uint16_t>> BrickStreamer::decoded(const BrickKey& key, std::string* err) {
  {
    std::lock_guard<std::mutex> l(cache_mu_);
    auto it = cache_.find(key);
    if (it != cache_.end()) {
      lru_.splice(lru_.begin(), lru_, it->second.second);
      return it->second.first;
    }
  }
  const auto& e = view_.bricks(key.t, key.level)[key.index];
  std::shared_ptr<std::vector<uint16_t>> out;
  if (e.state != uint8_t(sok::BrickState::kStored)) {
    const double v = e.state == uint8_t(sok::BrickState::kConstant) ? e.min : view_.params().empty_fill;
    const uint16_t u = range_.to_unorm(v);
    {
      // A few values (the empty fill first) get one shared brick each, outside the LRU: the
      // empty neighbours of content would otherwise push the stored bricks out of it.
      std::lock_guard<std::mutex> l(cache_mu_);
      auto it = constant_.find(u);
      if (it != constant_.end()) return it->second;
      if (constant_.size() < kSharedConstants)
        return constant_[u] = std::make_shared<const std::vector<uint16_t>>(sok::kBrickVoxels, u);
    }
    out = std::make_shared<std::vector<uint16_t>>(sok::kBrickVoxels, u);
  } else {
    out = unorm_of_stored(key, err);
    if (!out) return nullptr;
    bytes_ += e.stored_size;
    ++decoded_;
  }
  std::lock_guard<std::mutex> l(cache_mu_);
  if (!cache_.count(key)) {
    lru_.push_front(key);
    cache_[key] = {out, lru_.begin()};
    while (cache_.size() > cache_cap_) {
      cache_.erase(lru_.back());
      lru_.pop_back();
    }
  }
  return out;
}

std::shared_ptr<std::vector<uint16_t>> BrickStreamer::unorm_of_stored(const BrickKey& key, std::string* err) const {
  auto out = std::make_shared<std::vector<uint16_t>>(sok::kBrickVoxels);
  std::vector<unsigned char> raw(view_.brick_bytes());
  Status s = view_.decode_brick(key.t, key.level, key.index, raw.data());
  if (!s) {
    *err = s.to_string();
    return nullptr;
  }
  const DType t = view_.stored_dtype();
  const auto& p = view_.params();
  if (t == DType::kU8 || t == DType::kU16) {
    // Common lossless case: a lookup table of all stored values.
    const size_t n = t == DType::kU8 ? 256 : 65536;
    std::vector<uint16_t> lut(n);
    for (size_t i = 0; i < n; ++i) lut[i] = range_.to_unorm(double(i) * p.scale + p.offset);
    if (t == DType::kU8)
      for (size_t i = 0; i < out->size(); ++i) (*out)[i] = lut[raw[i]];
    else
      for (size_t i = 0; i < out->size(); ++i) (*out)[i] = lut[reinterpret_cast<const uint16_t*>(raw.data())[i]];
  } else {
    for (size_t i = 0; i < out->size(); ++i)
      (*out)[i] = range_.to_unorm(load_as_double(t, raw.data(), i) * p.scale + p.offset);
  }
  return out;
}

StreamedBrick BrickStreamer::assemble(const BrickKey& key) {
  StreamedBrick sb;
  sb.key = key;
  const auto& lr = view_.level(key.t, key.level);
  const uint32_t gx = lr.grid[0], gy = lr.grid[1], gz = lr.grid[2];
  const int64_t bx = int64_t(key.index % gx), by = int64_t((key.index / gx) % gy),
                bz = int64_t(key.index / (uint64_t(gx) * gy));
  const int64_t B[3] = {SOKUDO_BRICK_X, SOKUDO_BRICK_Y, SOKUDO_BRICK_Z};
  const int64_t dims[3] = {int64_t(lr.dims[0]), int64_t(lr.dims[1]), int64_t(lr.dims[2])};
  // The 3x3x3 neighbourhood; a neighbour outside the grid is never read (coordinates clamp).
  std::shared_ptr<const std::vector<uint16_t>> nb[27];
  for (int dz = -1; dz <= 1; ++dz)
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        int64_t x = bx + dx, y = by + dy, z = bz + dz;
        if (x < 0 || y < 0 || z < 0 || x >= gx || y >= gy || z >= gz) continue;
        // Only neighbours that hold voxels inside the volume are needed.
        if (x * B[0] >= dims[0] || y * B[1] >= dims[1] || z * B[2] >= dims[2]) continue;
        BrickKey k{key.t, key.level, uint64_t(x + gx * (y + int64_t(gy) * z))};
        std::string err;
        nb[(dz + 1) * 9 + (dy + 1) * 3 + (dx + 1)] = decoded(k, &err);
        if (!nb[(dz + 1) * 9 + (dy + 1) * 3 + (dx + 1)]) {
          sb.failed = true;
          sb.error = err;
          return sb;
        }
      }
  const int64_t base[3] = {bx * B[0], by * B[1], bz * B[2]};
  sb.voxels.resize(size_t(SOKUDO_SLOT_X) * SOKUDO_SLOT_Y * SOKUDO_SLOT_Z);
  uint16_t* o = sb.voxels.data();
  for_each_around(nb, base, dims, SOKUDO_APRON, [&](uint16_t v) { *o++ = v; });
  sb.cells = brick_cell_ranges(sb.voxels.data());
  // Two voxels around: all a gradient one voxel off a sample near the brick can read.
  uint16_t mn = 0xffff, mx = 0;
  for_each_around(nb, base, dims, 2, [&](uint16_t v) { mn = std::min(mn, v), mx = std::max(mx, v); });
  sb.range2 = uint32_t(mn) | uint32_t(mx) << 16;
  return sb;
}

}  // namespace sokudo
