#include "tools/zarr_export.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <mutex>

#include "formats/archive/archive_reader.h"
#include "formats/archive/atomic_file.h"
#include "formats/io/zarr_shard.h"
#include "tools/bdv_xml.h"
#include "tools/zarr_brick_chunks.h"
#include "tools/zarr_file_writer.h"

namespace sokudo {

namespace fs = std::filesystem;

namespace {

// One output file: a v3 shard or a v2 chunk, by its chunk-grid coordinates (t, z, y, x bricks;
// a v3 shard's are in shards).
struct FileTask {
  uint32_t t, level;
  uint64_t z, y, x;
};

struct Counters {
  std::atomic<uint64_t> copied{0}, encoded{0}, missing{0}, files{0}, bytes{0};
  std::mutex mu;
  Status first_error = Status::ok();
  void fail(Status s) {
    std::lock_guard lock(mu);
    if (first_error) first_error = std::move(s);
  }
  bool failed() {
    std::lock_guard lock(mu);
    return !first_error;
  }
};

Status io_error(const std::string& path, const std::string& what) {
  return error(ErrorCode::kIo, path + ": " + what + ": " + std::strerror(errno));
}

Status write_json(const std::string& path, const nlohmann::json& j) {
  const std::string text = j.dump(2) + "\n";
  return write_pieces(path, {FilePiece{reinterpret_cast<const unsigned char*>(text.data()), text.size()}}, -1);
}

void count(Counters& c, const ChunkBytes& b) {
  if (b.kind == ChunkKind::kCopied) ++c.copied;
  if (b.kind == ChunkKind::kEncoded) ++c.encoded;
  if (b.kind == ChunkKind::kMissing) ++c.missing;
}

class Exporter {
 public:
  Exporter(const VolumeView& v, const ZarrExportPlan& plan, const ZarrExportOptions& o, std::string root)
      : v_(v), plan_(plan), o_(o), root_(std::move(root)), chunkers_([&] {
          return BrickChunker(v, plan, o.zstd_level, o.verify);
        }) {}

  Status run();
  Counters counters;

 private:
  std::vector<FileTask> tasks() const;
  Status write_shard(const FileTask& f, BrickChunker& chunker);
  Status write_chunk(const FileTask& f, BrickChunker& chunker);
  std::string file_path(const FileTask& f) const;
  FilePiece piece(const ChunkBytes& c, const std::vector<unsigned char>& arena, uint64_t at) const {
    if (c.kind == ChunkKind::kCopied) return {c.data, c.size, at, int64_t(c.data - v_.archive().data())};
    return {arena.data() + c.arena_offset, c.size, at};
  }
  uint64_t shard_bricks(uint32_t level, int zyx) const {
    return plan_.levels[level].shard_shape.empty() ? 1 : plan_.levels[level].shard_shape[shard_axis(zyx)] / chunk(zyx);
  }
  size_t shard_axis(int zyx) const { return plan_.levels[0].shape.size() - 3 + size_t(zyx); }
  static uint64_t chunk(int zyx) { return zyx == 0 ? sok::kBrickZ : zyx == 1 ? sok::kBrickY : sok::kBrickX; }

  const VolumeView& v_;
  const ZarrExportPlan& plan_;
  const ZarrExportOptions& o_;
  std::string root_;
  tbb::enumerable_thread_specific<BrickChunker> chunkers_;
};

std::vector<FileTask> Exporter::tasks() const {
  std::vector<FileTask> out;
  for (uint32_t l = 0; l < v_.levels(); ++l) {
    const auto& L = v_.level(0, l);
    const uint64_t n[3] = {L.grid[2], L.grid[1], L.grid[0]};  // z, y, x bricks
    uint64_t per[3];
    for (int a = 0; a < 3; ++a) per[a] = (n[a] + shard_bricks(l, a) - 1) / shard_bricks(l, a);
    for (uint32_t t = 0; t < v_.timesteps(); ++t)
      for (uint64_t z = 0; z < per[0]; ++z)
        for (uint64_t y = 0; y < per[1]; ++y)
          for (uint64_t x = 0; x < per[2]; ++x) out.push_back({t, l, z, y, x});
  }
  return out;
}

std::string Exporter::file_path(const FileTask& f) const {
  std::vector<uint64_t> key;
  if (v_.timesteps() > 1) key.push_back(f.t);
  key.insert(key.end(), {f.z, f.y, f.x});
  return root_ + "/" + std::to_string(f.level) + "/" + zarr_chunk_key(o_.zarr_format, key);
}

Status Exporter::write_shard(const FileTask& f, BrickChunker& chunker) {
  const auto& L = v_.level(f.t, f.level);
  const uint64_t nz = shard_bricks(f.level, 0), ny = shard_bricks(f.level, 1), nx = shard_bricks(f.level, 2);
  std::vector<ZarrShardEntry> index(nz * ny * nx);
  std::vector<ChunkBytes> parts(index.size());
  std::vector<unsigned char> arena;
  for (uint64_t iz = 0; iz < nz; ++iz)
    for (uint64_t iy = 0; iy < ny; ++iy)
      for (uint64_t ix = 0; ix < nx; ++ix) {
        const uint64_t bz = f.z * nz + iz, by = f.y * ny + iy, bx = f.x * nx + ix;
        if (bz >= L.grid[2] || by >= L.grid[1] || bx >= L.grid[0]) continue;  // beyond the array: missing
        auto c = chunker.chunk(f.t, f.level, bx + uint64_t(L.grid[0]) * (by + uint64_t(L.grid[1]) * bz), arena);
        if (!c) return c.status();
        count(counters, *c);
        parts[ix + nx * (iy + ny * iz)] = *c;
      }
  std::vector<FilePiece> pieces;
  uint64_t offset = 0;
  for (size_t i = 0; i < parts.size(); ++i) {
    if (parts[i].kind == ChunkKind::kMissing) continue;
    // Copied payloads start on 4 KiB, as in the archive, so the kernel copies whole pages.
    if (parts[i].kind == ChunkKind::kCopied && !o_.pack) offset = (offset + 4095) & ~uint64_t(4095);
    pieces.push_back(piece(parts[i], arena, offset));
    index[i] = {offset, parts[i].size};
    offset += parts[i].size;
  }
  if (pieces.empty()) return Status::ok();  // every chunk missing: no shard file
  std::vector<unsigned char> tail(zarr_shard_index_bytes(index.size()));
  encode_zarr_shard_index(index, tail.data());
  pieces.push_back({tail.data(), tail.size(), offset});
  ++counters.files;
  counters.bytes += offset + tail.size();
  return write_pieces(file_path(f), pieces, v_.archive().fd());
}

Status Exporter::write_chunk(const FileTask& f, BrickChunker& chunker) {
  const auto& L = v_.level(f.t, f.level);
  std::vector<unsigned char> arena;
  auto c = chunker.chunk(f.t, f.level, f.x + uint64_t(L.grid[0]) * (f.y + uint64_t(L.grid[1]) * f.z), arena);
  if (!c) return c.status();
  count(counters, *c);
  if (c->kind == ChunkKind::kMissing) return Status::ok();
  ++counters.files;
  counters.bytes += c->size;
  return write_pieces(file_path(f), {piece(*c, arena, 0)}, v_.archive().fd());
}

Status Exporter::run() {
  for (uint32_t l = 0; l < v_.levels(); ++l) {
    const auto& spec = plan_.levels[l];
    const std::string dir = root_ + "/" + std::to_string(l);
    auto s = o_.zarr_format == 3 ? write_json(dir + "/zarr.json", zarr_v3_array_metadata(spec))
                                 : write_json(dir + "/.zarray", zarr_v2_array_metadata(spec));
    if (!s) return s;
  }
  const auto work = tasks();
  tbb::parallel_for(size_t(0), work.size(), [&](size_t i) {
    if (counters.failed()) return;
    auto& chunker = chunkers_.local();
    Status s = o_.zarr_format == 3 ? write_shard(work[i], chunker) : write_chunk(work[i], chunker);
    if (!s) counters.fail(std::move(s));
  });
  return counters.first_error;
}

Status write_group(const std::string& root, const ZarrExportPlan& plan, int zarr_format) {
  if (zarr_format == 3) {
    nlohmann::json attrs = ome_v05_attributes(plan.multiscale);
    attrs["sokudo"] = plan.sokudo_attributes;
    return write_json(root + "/zarr.json", {{"zarr_format", 3}, {"node_type", "group"}, {"attributes", attrs}});
  }
  if (auto s = write_json(root + "/.zgroup", {{"zarr_format", 2}}); !s) return s;
  return write_json(root + "/.zattrs",
                    {{"multiscales", ome_multiscales(plan.multiscale, "0.4")}, {"sokudo", plan.sokudo_attributes}});
}

// Renames the finished tree onto the destination (replacing it under --force), then syncs the
// parent directory. The chunk files are not fsynced one by one (as cp does not).
Status publish_tree(const std::string& temp, const std::string& dest, bool force) {
  std::error_code ec;
  std::string old;
  if (fs::exists(dest, ec)) {
    if (!force) return error(ErrorCode::kIo, dest + ": exists; pass --force to replace it (nothing written)");
    old = temporary_name_for(dest, ".old");
    if (::rename(dest.c_str(), old.c_str()) != 0) return io_error(dest, "cannot move the old export aside");
  }
  if (::rename(temp.c_str(), dest.c_str()) != 0) return io_error(dest, "cannot publish");
  if (!old.empty()) fs::remove_all(old, ec);
  const int dfd = ::open(directory_of(dest).c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
  return Status::ok();
}

struct TreeGuard {  // removes the temporary tree unless released
  std::string path;
  ~TreeGuard() {
    std::error_code ec;
    if (!path.empty()) fs::remove_all(path, ec);
  }
};

}  // namespace

Result<ZarrExportSummary> export_zarr(const ZarrExportOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  if (o.zarr_format != 2 && o.zarr_format != 3) return error(ErrorCode::kInvalidArgument, "--zarr must be 2 or 3");
  auto a = Archive::open(o.archive);
  if (!a) return a.status();
  auto obj = (*a)->default_object(uint32_t(sok::ObjectKind::kVolume), o.object);
  if (!obj) return obj.status();
  auto v = VolumeView::open(**a, *obj);
  if (!v) return v.status();
  ZarrExportSummary sum;
  sum.object = (*a)->object_name(*obj);
  auto plan = plan_zarr_export(*v, sum.object, o.zarr_format, o.shard, o.zstd_level);
  if (!plan) return plan.status();
  if (!o.force && fs::exists(o.output))
    return error(ErrorCode::kIo, o.output + ": exists; pass --force to replace it (nothing written)");
  TreeGuard tree{temporary_name_for(o.output)};
  if (::mkdir(tree.path.c_str(), 0755) != 0) return io_error(tree.path, "cannot create the export directory");
  if (auto s = write_group(tree.path, *plan, o.zarr_format); !s) return s;
  Exporter ex(*v, *plan, o, tree.path);
  if (auto s = ex.run(); !s) return s;
  if (auto s = publish_tree(tree.path, o.output, o.force); !s) return s;
  tree.path.clear();
  sum.dtype = dtype_name(plan->dtype);
  sum.levels = v->levels();
  sum.timesteps = v->timesteps();
  sum.chunks_copied = ex.counters.copied;
  sum.chunks_encoded = ex.counters.encoded;
  sum.chunks_missing = ex.counters.missing;
  sum.files = ex.counters.files;
  sum.bytes = ex.counters.bytes;
  sum.notes = plan->notes;
  if (o.bdv_xml) {
    auto x = write_bdv_sidecar(*v, *plan, o.output, o.zarr_format, sum.notes);
    if (!x) return x.status();
    sum.bdv_xml = *x;
  }
  sum.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return sum;
}

}  // namespace sokudo
