#include "tools/zarr_export_files.h"

#include <charconv>

#include "formats/io/zarr_shard.h"

namespace sokudo {

namespace {

uint64_t grid_along(const sok::LevelRecord& L, int zyx) { return L.grid[2 - zyx]; }

void count(ExportFile& f, const ChunkBytes& c) {
  f.copied += c.kind == ChunkKind::kCopied;
  f.encoded += c.kind == ChunkKind::kEncoded;
  f.missing += c.kind == ChunkKind::kMissing;
}

bool parse_u64(const std::string& s, uint64_t& v) {
  if (s.empty() || s.size() > 19 || (s.size() > 1 && s[0] == '0')) return false;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  return ec == std::errc() && end == s.data() + s.size();
}

}  // namespace

uint64_t ExportLayout::per_file(uint32_t level, int zyx) const {
  const auto& spec = plan_.levels[level];  // its chunk shape is the brick's, t first when 4D
  const size_t a = spec.chunk_shape.size() - 3 + size_t(zyx);
  return spec.shard_shape.empty() ? 1 : spec.shard_shape[a] / spec.chunk_shape[a];
}

uint64_t ExportLayout::files_along(uint32_t level, int zyx) const {
  const uint64_t n = grid_along(v_.level(0, level), zyx);
  return (n + per_file(level, zyx) - 1) / per_file(level, zyx);
}

std::vector<ExportFileKey> ExportLayout::files() const {
  std::vector<ExportFileKey> out;
  for (uint32_t l = 0; l < v_.levels(); ++l)
    for (uint32_t t = 0; t < v_.timesteps(); ++t)
      for (uint64_t z = 0; z < files_along(l, 0); ++z)
        for (uint64_t y = 0; y < files_along(l, 1); ++y)
          for (uint64_t x = 0; x < files_along(l, 2); ++x) out.push_back({t, l, z, y, x});
  return out;
}

std::string ExportLayout::key(const ExportFileKey& f) const {
  std::vector<uint64_t> c;
  if (v_.timesteps() > 1) c.push_back(f.t);
  c.insert(c.end(), {f.z, f.y, f.x});
  return std::to_string(f.level) + "/" + zarr_chunk_key(format_, c);
}

std::optional<ExportFileKey> ExportLayout::parse_key(const std::string& key) const {
  std::vector<std::string> parts;
  for (size_t pos = 0;;) {
    const size_t slash = key.find('/', pos);
    parts.push_back(key.substr(pos, slash == std::string::npos ? std::string::npos : slash - pos));
    if (slash == std::string::npos) break;
    pos = slash + 1;
  }
  const size_t coords = v_.timesteps() > 1 ? 4 : 3, prefix = format_ == 3 ? 2 : 1;
  if (parts.size() != prefix + coords || (format_ == 3 && parts[1] != "c")) return std::nullopt;
  uint64_t v[5];
  if (!parse_u64(parts[0], v[0]) || v[0] >= v_.levels()) return std::nullopt;
  for (size_t i = 0; i < coords; ++i)
    if (!parse_u64(parts[prefix + i], v[1 + i])) return std::nullopt;
  ExportFileKey f;
  f.level = uint32_t(v[0]);
  const uint64_t* zyx = v + (coords == 4 ? 2 : 1);
  if (coords == 4) {
    if (v[1] >= v_.timesteps()) return std::nullopt;
    f.t = uint32_t(v[1]);
  }
  f.z = zyx[0];
  f.y = zyx[1];
  f.x = zyx[2];
  if (f.z >= files_along(f.level, 0) || f.y >= files_along(f.level, 1) || f.x >= files_along(f.level, 2))
    return std::nullopt;
  return f;
}

Status ExportLayout::lay_out_shard(const ExportFileKey& f, BrickChunker& chunker, ExportFile& out) const {
  const auto& L = v_.level(f.t, f.level);
  const uint64_t nz = per_file(f.level, 0), ny = per_file(f.level, 1), nx = per_file(f.level, 2);
  std::vector<ZarrShardEntry> index(nz * ny * nx);
  std::vector<ChunkBytes> parts(index.size());
  for (uint64_t iz = 0; iz < nz; ++iz)
    for (uint64_t iy = 0; iy < ny; ++iy)
      for (uint64_t ix = 0; ix < nx; ++ix) {
        const uint64_t bz = f.z * nz + iz, by = f.y * ny + iy, bx = f.x * nx + ix;
        if (bz >= L.grid[2] || by >= L.grid[1] || bx >= L.grid[0]) continue;  // beyond the array: missing
        auto c = chunker.chunk(f.t, f.level, bx + uint64_t(L.grid[0]) * (by + uint64_t(L.grid[1]) * bz), out.arena);
        if (!c) return c.status();
        count(out, *c);
        parts[ix + nx * (iy + ny * iz)] = *c;
      }
  uint64_t offset = 0;
  for (size_t i = 0; i < parts.size(); ++i) {
    const ChunkBytes& c = parts[i];
    if (c.kind == ChunkKind::kMissing) continue;
    // Copied payloads start on 4 KiB, as in the archive, so the kernel copies whole pages.
    if (c.kind == ChunkKind::kCopied && !pack_) offset = (offset + 4095) & ~uint64_t(4095);
    if (c.kind == ChunkKind::kCopied)
      out.pieces.push_back({c.data, c.size, offset, int64_t(c.data - v_.archive().data()), c.checksum});
    else
      out.pieces.push_back({out.arena.data() + c.arena_offset, c.size, offset});
    index[i] = {offset, c.size};
    offset += c.size;
  }
  if (out.pieces.empty()) return Status::ok();  // every chunk missing: no shard file
  out.index.resize(zarr_shard_index_bytes(index.size()));
  encode_zarr_shard_index(index, out.index.data());
  out.pieces.push_back({out.index.data(), out.index.size(), offset});
  out.size = offset + out.index.size();
  return Status::ok();
}

Status ExportLayout::lay_out(const ExportFileKey& f, BrickChunker& chunker, ExportFile& out) const {
  out = ExportFile{};
  if (format_ == 3) return lay_out_shard(f, chunker, out);
  const auto& L = v_.level(f.t, f.level);
  auto c = chunker.chunk(f.t, f.level, f.x + uint64_t(L.grid[0]) * (f.y + uint64_t(L.grid[1]) * f.z), out.arena);
  if (!c) return c.status();
  count(out, *c);
  if (c->kind == ChunkKind::kMissing) return Status::ok();
  if (c->kind == ChunkKind::kCopied)
    out.pieces.push_back({c->data, c->size, 0, int64_t(c->data - v_.archive().data()), c->checksum});
  else
    out.pieces.push_back({out.arena.data() + c->arena_offset, c->size, 0});
  out.size = c->size;
  return Status::ok();
}

}  // namespace sokudo
