#include "formats/archive/volume_view.h"

#include <algorithm>
#include <cstring>

#include "formats/archive/brick_codec.h"
#include "formats/archive/checksum.h"

namespace sokudo {

Result<VolumeView> VolumeView::open(const Archive& archive, size_t object) {
  VolumeView v;
  v.archive_ = &archive;
  v.object_ = object;
  const auto& rec = archive.object(object);
  const std::string name = archive.object_name(object);
  auto fail = [&](const std::string& why) {
    return error(ErrorCode::kFormat, archive.where("volume '" + name + "': " + why));
  };
  if (rec.kind != uint32_t(sok::ObjectKind::kVolume)) return fail("object is not a volume");
  std::memcpy(&v.params_, rec.params, sizeof v.params_);
  const auto& p = v.params_;
  if (!dtype_valid(p.stored_dtype) || !dtype_valid(p.source_dtype)) return fail("unknown element type");
  if (p.brick[0] != sok::kBrickX || p.brick[1] != sok::kBrickY || p.brick[2] != sok::kBrickZ) {
    return fail("brick size is not 64x32x32");
  }
  if (p.dims[0] == 0 || p.dims[1] == 0 || p.dims[2] == 0 || p.timesteps == 0 || p.levels == 0 || p.levels > 64) {
    return fail("dims, time steps or levels are zero or absurd");
  }
  if (p.lod_filter > 1 || p.empty_rule > 1) return fail("unknown LOD filter or empty rule");
  auto tables = archive.object_sections(object, uint32_t(sok::SectionType::kLevelTable));
  if (tables.size() != 1) return fail("needs exactly one level table");
  const auto& ts = archive.sections()[tables[0]];
  if (ts.stride != sizeof(sok::LevelRecord) || ts.count != uint64_t(p.timesteps) * p.levels) {
    return fail("level table has the wrong size");
  }
  auto lt = archive.section_as<sok::LevelRecord>(tables[0]);
  v.levels_.assign(lt.begin(), lt.end());
  for (uint32_t t = 0; t < p.timesteps; ++t) {
    uint64_t dims[3] = {p.dims[0], p.dims[1], p.dims[2]};
    for (uint32_t l = 0; l < p.levels; ++l) {
      const auto& L = v.level(t, l);
      const std::string at = "level " + std::to_string(l) + " time " + std::to_string(t);
      if (L.time != t || L.level != l) return fail(at + ": level table out of order");
      const uint32_t bdim[3] = {sok::kBrickX, sok::kBrickY, sok::kBrickZ};
      uint64_t count = 1;
      for (int a = 0; a < 3; ++a) {
        if (L.dims[a] != dims[a]) return fail(at + ": dims do not halve from the previous level");
        if (L.grid[a] != (dims[a] + bdim[a] - 1) / bdim[a]) return fail(at + ": brick grid does not match dims");
        count *= L.grid[a];
        dims[a] = (dims[a] + 1) / 2;
      }
      if (L.brick_count != count) return fail(at + ": brick count does not match the grid");
      if (L.directory_section >= archive.sections().size()) return fail(at + ": directory section out of range");
      const auto& ds = archive.sections()[L.directory_section];
      if (ds.object != object || ds.type != uint32_t(sok::SectionType::kBrickDirectory) ||
          ds.stride != sizeof(sok::BrickEntry) || ds.count != count) {
        return fail(at + ": brick directory has the wrong type or size");
      }
      const size_t esize = dtype_size(DType(p.stored_dtype));
      auto entries = archive.section_as<sok::BrickEntry>(L.directory_section);
      for (uint64_t i = 0; i < count; ++i) {
        const auto& e = entries[i];
        const std::string bw = at + " brick " + std::to_string(i);
        if (e.state > 2 || e.codec > 1) return fail(bw + ": unknown state or codec");
        if (e.extent[0] == 0 || e.extent[0] > sok::kBrickX || e.extent[1] == 0 || e.extent[1] > sok::kBrickY ||
            e.extent[2] == 0 || e.extent[2] > sok::kBrickZ) {
          return fail(bw + ": extent out of range");
        }
        if (e.state == uint8_t(sok::BrickState::kStored)) {
          if (e.offset % sok::kPayloadAlignment != 0 || e.offset < sok::kPayloadAlignment ||
              !range_ok(e.offset, e.stored_size, archive.header().toc_offset)) {
            return fail(bw + ": payload at offset " + std::to_string(e.offset) + " size " +
                        std::to_string(e.stored_size) + " lies outside the payload area");
          }
          if (e.codec == uint8_t(sok::Codec::kNone) && e.stored_size != sok::kBrickVoxels * esize) {
            return fail(bw + ": raw payload has the wrong size");
          }
        }
      }
    }
  }
  return v;
}

std::span<const sok::BrickEntry> VolumeView::bricks(uint32_t t, uint32_t l) const {
  return archive_->section_as<sok::BrickEntry>(level(t, l).directory_section);
}

void fill_stored(DType stored, double scale, double offset, double physical, void* dst, size_t n) {
  const size_t es = dtype_size(stored);
  const double sv = scale != 0 ? (physical - offset) / scale : 0;
  store_from_double(stored, dst, 0, sv);
  auto* p = static_cast<unsigned char*>(dst);
  for (size_t i = 1; i < n; ++i) std::memcpy(p + i * es, p, es);
}

Status VolumeView::decode_brick(uint32_t t, uint32_t l, uint64_t index, void* dst, bool verify_checksum) const {
  assert(t < params_.timesteps && l < params_.levels);
  const auto entries = bricks(t, l);
  assert(index < entries.size());
  const auto& e = entries[index];
  const size_t es = dtype_size(stored_dtype());
  switch (sok::BrickState(e.state)) {
    case sok::BrickState::kEmpty:
      fill_stored(stored_dtype(), params_.scale, params_.offset, params_.empty_fill, dst, sok::kBrickVoxels);
      return Status::ok();
    case sok::BrickState::kConstant: {
      auto* p = static_cast<unsigned char*>(dst);
      std::memcpy(p, &e.constant_bits, es);
      for (size_t i = 1; i < sok::kBrickVoxels; ++i) std::memcpy(p + i * es, p, es);
      return Status::ok();
    }
    case sok::BrickState::kStored:
      break;
  }
  const unsigned char* src = archive_->data() + e.offset;
  const std::string what = archive_->where("volume '" + archive_->object_name(object_) + "' time " + std::to_string(t) +
                                           " level " + std::to_string(l) + " brick " + std::to_string(index));
  if (verify_checksum && checksum64(src, e.stored_size) != e.checksum) {
    return error(ErrorCode::kChecksum, what + ": payload checksum mismatch at offset " + std::to_string(e.offset));
  }
  return decode_payload(sok::Codec(e.codec), src, e.stored_size, dst, brick_bytes(), what);
}

Status VolumeView::read_region(uint32_t t, uint32_t l, const uint64_t lo[3], const uint64_t hi[3], void* dst) const {
  const auto& L = level(t, l);
  for (int a = 0; a < 3; ++a) {
    if (lo[a] >= hi[a] || hi[a] > L.dims[a]) {
      return error(ErrorCode::kOutOfRange,
                   archive_->where("region is empty or outside level " + std::to_string(l) + " (dims " +
                                   std::to_string(L.dims[0]) + "x" + std::to_string(L.dims[1]) + "x" +
                                   std::to_string(L.dims[2]) + ")"));
    }
  }
  const size_t es = dtype_size(stored_dtype());
  const uint64_t nx = hi[0] - lo[0], ny = hi[1] - lo[1];
  std::vector<unsigned char> brick(brick_bytes());
  auto* out = static_cast<unsigned char*>(dst);
  const uint64_t B[3] = {sok::kBrickX, sok::kBrickY, sok::kBrickZ};
  for (uint64_t bz = lo[2] / B[2]; bz <= (hi[2] - 1) / B[2]; ++bz)
    for (uint64_t by = lo[1] / B[1]; by <= (hi[1] - 1) / B[1]; ++by)
      for (uint64_t bx = lo[0] / B[0]; bx <= (hi[0] - 1) / B[0]; ++bx) {
        const uint64_t index = bx + uint64_t(L.grid[0]) * (by + uint64_t(L.grid[1]) * bz);
        SOKUDO_TRY(decode_brick(t, l, index, brick.data()));
        const uint64_t x0 = std::max(lo[0], bx * B[0]), x1 = std::min(hi[0], (bx + 1) * B[0]);
        const uint64_t y0 = std::max(lo[1], by * B[1]), y1 = std::min(hi[1], (by + 1) * B[1]);
        const uint64_t z0 = std::max(lo[2], bz * B[2]), z1 = std::min(hi[2], (bz + 1) * B[2]);
        for (uint64_t z = z0; z < z1; ++z)
          for (uint64_t y = y0; y < y1; ++y) {
            const uint64_t src = ((z - bz * B[2]) * B[1] + (y - by * B[1])) * B[0] + (x0 - bx * B[0]);
            const uint64_t d = ((z - lo[2]) * ny + (y - lo[1])) * nx + (x0 - lo[0]);
            std::memcpy(out + d * es, brick.data() + src * es, size_t((x1 - x0) * es));
          }
      }
  return Status::ok();
}

}  // namespace sokudo
