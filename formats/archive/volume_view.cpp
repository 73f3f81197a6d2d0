#include "formats/archive/volume_view.h"

#include <algorithm>
#include <cstring>

#include "formats/archive/brick_codec.h"
#include "formats/archive/checksum.h"

namespace sokudo {

namespace {

// Why one listed entry is invalid ("" when it is not).
std::string check_entry(const Archive& archive, const sok::BrickEntry& e, size_t esize) {
  if (e.state > 2 || e.codec > 1) return "unknown state or codec";
  if (e.extent[0] == 0 || e.extent[0] > sok::kBrickX || e.extent[1] == 0 || e.extent[1] > sok::kBrickY ||
      e.extent[2] == 0 || e.extent[2] > sok::kBrickZ) {
    return "extent out of range";
  }
  if (e.state == uint8_t(sok::BrickState::kStored)) {
    if (e.offset % sok::kPayloadAlignment != 0 || e.offset < sok::kPayloadAlignment ||
        !range_ok(e.offset, e.stored_size, archive.header().toc_offset)) {
      return "payload at offset " + std::to_string(e.offset) + " size " + std::to_string(e.stored_size) +
             " lies outside the payload area";
    }
    if (e.codec == uint8_t(sok::Codec::kNone) && e.stored_size != sok::kBrickVoxels * esize) {
      return "raw payload has the wrong size";
    }
  }
  return {};
}

bool all_zero(const sok::BrickEntry& e) {
  const auto* b = reinterpret_cast<const unsigned char*>(&e);
  return std::all_of(b, b + sizeof e, [](unsigned char c) { return c == 0; });
}

std::string check_absent_entry(const sok::BrickEntry& a) {
  if (a.state != uint8_t(sok::BrickState::kEmpty) && a.state != uint8_t(sok::BrickState::kConstant))
    return "the absent entry is neither empty nor constant";
  if (a.offset || a.checksum || a.stored_size || a.codec || a.extent[0] || a.extent[1] || a.extent[2])
    return "the absent entry has a payload or an extent";
  if (a.occupied != 0 && a.occupied != sok::kOccupiedAll) return "the absent entry's occupied count is not 0 or all";
  return {};
}

// A paged directory: the table's size, every page referenced once, the absent entry, every listed
// entry, and the slots outside the grid zero.
std::string check_pages(const Archive& archive, const sok::LevelRecord& L, const PageGrid& g, size_t esize) {
  const auto& ts = archive.sections()[L.directory_section];
  if (!(archive.header().incompat_flags & sok::kIncompatPagedDirectory))
    return "paged brick directory in a file that does not declare the feature";
  if (ts.stride != sizeof(uint32_t) || ts.count != g.page_count()) return "page table has the wrong size";
  if (L.directory_section + 1 >= archive.sections().size()) return "page table without pages";
  const auto& ps = archive.sections()[L.directory_section + 1];
  if (ps.object != ts.object || ps.type != uint32_t(sok::SectionType::kBrickPages) ||
      ps.stride != sizeof(sok::BrickEntry) || ps.count < 1 || (ps.count - 1) % sok::kPageEntries != 0) {
    return "brick pages have the wrong type or size";
  }
  const auto table = archive.section_as<uint32_t>(L.directory_section);
  const auto pages = archive.section_as<sok::BrickEntry>(L.directory_section + 1);
  const uint64_t stored = (ps.count - 1) / sok::kPageEntries;
  std::vector<bool> seen(size_t(stored), false);
  for (uint64_t p = 0; p < table.size(); ++p) {
    if (table[p] == sok::kAbsentPage) continue;
    if (table[p] >= stored || seen[table[p]])
      return "page table entry " + std::to_string(p) + " is out of range or repeated";
    seen[table[p]] = true;
  }
  if (std::count(seen.begin(), seen.end(), false)) return "a stored page is not in the page table";
  if (auto why = check_absent_entry(pages[0]); !why.empty()) return why;
  const BrickDirectory d = BrickDirectory::paged(table, pages, g);
  std::string why;
  d.for_each_listed([&](uint64_t i, const sok::BrickEntry& e) {
    if (why.empty()) {
      why = check_entry(archive, e, esize);
      if (!why.empty()) why = "brick " + std::to_string(i) + ": " + why;
    }
  });
  if (!why.empty()) return why;
  for (uint64_t p = 0; p < table.size(); ++p) {
    if (table[p] == sok::kAbsentPage) continue;
    const uint64_t px = p % g.pages[0], py = p / g.pages[0] % g.pages[1], pz = p / (g.pages[0] * g.pages[1]);
    const sok::BrickEntry* page = pages.data() + 1 + uint64_t(table[p]) * sok::kPageEntries;
    for (uint64_t s = 0; s < sok::kPageEntries; ++s) {
      const uint64_t x = px * 16 + s % 16, y = py * 16 + s / 16 % 16, z = pz * 16 + s / 256;
      if ((x >= g.grid[0] || y >= g.grid[1] || z >= g.grid[2]) && !all_zero(page[s]))
        return "page " + std::to_string(p) + ": a slot outside the brick grid is not zero";
    }
  }
  return {};
}

// Why the directory of level record L is invalid ("" when it is not).
std::string check_directory(const Archive& archive, size_t object, const sok::LevelRecord& L) {
  const auto& p = *reinterpret_cast<const sok::VolumeParams*>(archive.object(object).params);
  const size_t esize = dtype_size(DType(p.stored_dtype));
  const PageGrid g = PageGrid::of(L.dims);
  const auto& ds = archive.sections()[L.directory_section];
  if (ds.object != object) return "brick directory has the wrong type or size";
  if (ds.type == uint32_t(sok::SectionType::kBrickPageTable)) return check_pages(archive, L, g, esize);
  if (ds.type != uint32_t(sok::SectionType::kBrickDirectory) || ds.stride != sizeof(sok::BrickEntry) ||
      ds.count != g.bricks()) {
    return "brick directory has the wrong type or size";
  }
  auto entries = archive.section_as<sok::BrickEntry>(L.directory_section);
  for (uint64_t i = 0; i < entries.size(); ++i)
    if (auto why = check_entry(archive, entries[i], esize); !why.empty())
      return "brick " + std::to_string(i) + ": " + why;
  return {};
}

}  // namespace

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
  // 2^48 voxels per axis at most, so the brick grid's extents cannot wrap (the product is checked
  // below): a crafted grid whose brick count wraps to a small number would pass the directory's
  // size checks and be read past its end.
  constexpr uint64_t kMaxDim = uint64_t(1) << 48;
  if (p.dims[0] == 0 || p.dims[1] == 0 || p.dims[2] == 0 || p.dims[0] > kMaxDim || p.dims[1] > kMaxDim ||
      p.dims[2] > kMaxDim || p.timesteps == 0 || p.levels == 0 || p.levels > 64) {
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
        if (__builtin_mul_overflow(count, L.grid[a], &count)) return fail(at + ": brick count overflows 64 bits");
        dims[a] = (dims[a] + 1) / 2;
      }
      if (L.brick_count != count) return fail(at + ": brick count does not match the grid");
      if (L.directory_section >= archive.sections().size()) return fail(at + ": directory section out of range");
      if (auto why = check_directory(archive, object, L); !why.empty()) return fail(at + ": " + why);
    }
  }
  return v;
}

BrickDirectory VolumeView::bricks(uint32_t t, uint32_t l) const {
  const auto& L = level(t, l);
  const PageGrid g = PageGrid::of(L.dims);
  if (archive_->sections()[L.directory_section].type == uint32_t(sok::SectionType::kBrickDirectory))
    return BrickDirectory::dense(archive_->section_as<sok::BrickEntry>(L.directory_section), g);
  return BrickDirectory::paged(archive_->section_as<uint32_t>(L.directory_section),
                               archive_->section_as<sok::BrickEntry>(L.directory_section + 1), g);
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
  const sok::BrickEntry e = entries[index];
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
