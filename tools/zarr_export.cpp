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
#include "tools/bdv_xml.h"
#include "tools/zarr_export_files.h"

namespace sokudo {

namespace fs = std::filesystem;

namespace {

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

class Exporter {
 public:
  Exporter(const VolumeView& v, const ZarrExportPlan& plan, const ZarrExportOptions& o, std::string root)
      : v_(v), plan_(plan), o_(o), root_(std::move(root)), layout_(v, plan, o.zarr_format, o.pack), chunkers_([&] {
          return BrickChunker(v, plan, o.zstd_level, /*verify=*/false);  // the writer checks as it copies
        }) {}

  Status run();
  Counters counters;

 private:
  Status write(const ExportFileKey& f, BrickChunker& chunker);

  const VolumeView& v_;
  const ZarrExportPlan& plan_;
  const ZarrExportOptions& o_;
  std::string root_;
  ExportLayout layout_;
  tbb::enumerable_thread_specific<BrickChunker> chunkers_;
};

Status Exporter::write(const ExportFileKey& f, BrickChunker& chunker) {
  ExportFile file;
  if (auto s = layout_.lay_out(f, chunker, file); !s) return s;
  counters.copied += file.copied;
  counters.encoded += file.encoded;
  counters.missing += file.missing;
  if (file.size == 0) return Status::ok();
  ++counters.files;
  counters.bytes += file.size;
  Status s = write_pieces(root_ + "/" + layout_.key(f), file.pieces, v_.archive().fd(), o_.verify);
  if (s.code() != ErrorCode::kChecksum) return s;
  // Name the damaged brick: lay the file out again, checking each payload at the layout.
  BrickChunker checking(v_, plan_, o_.zstd_level, /*verify=*/true);
  Status named = layout_.lay_out(f, checking, file);
  return named ? s : named;
}

Status Exporter::run() {
  for (uint32_t l = 0; l < v_.levels(); ++l) {
    const auto& spec = plan_.levels[l];
    const std::string dir = root_ + "/" + std::to_string(l);
    auto s = o_.zarr_format == 3 ? write_json(dir + "/zarr.json", zarr_v3_array_metadata(spec))
                                 : write_json(dir + "/.zarray", zarr_v2_array_metadata(spec));
    if (!s) return s;
  }
  const auto work = layout_.files();
  tbb::parallel_for(size_t(0), work.size(), [&](size_t i) {
    if (counters.failed()) return;
    Status s = write(work[i], chunkers_.local());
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
  if (::rename(temp.c_str(), dest.c_str()) != 0) {
    Status s = io_error(dest, "cannot publish");
    if (!old.empty()) ::rename(old.c_str(), dest.c_str());  // put the old export back
    return s;
  }
  if (!old.empty()) fs::remove_all(old, ec);
  const int dfd = ::open(directory_of(dest).c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
  return Status::ok();
}

// Removes temporary trees of earlier exports to `dest` whose process is gone (a killed export).
void remove_stale_trees(const std::string& dest) {
  std::error_code ec;
  for (const auto& path : stale_temporaries(dest)) {
    // An old export a killed --force run had moved aside goes back where it was, if nothing took
    // its place; anything else of a dead run is removed.
    if (path.ends_with(".old") && !fs::exists(dest, ec) && ::rename(path.c_str(), dest.c_str()) == 0) continue;
    fs::remove_all(path, ec);
  }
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
  remove_stale_trees(o.output);  // first: it may put back an old export a killed run moved aside
  const bool sidecar = o.bdv_xml && o.zarr_format == 2;
  for (const std::string& p : {o.output, sidecar ? bdv_sidecar_path(o.output) : std::string()})
    if (!o.force && !p.empty() && fs::exists(p))
      return error(ErrorCode::kIo, p + ": exists; pass --force to replace it (nothing written)");
  TreeGuard tree{temporary_name_for(o.output)};
  if (::mkdir(tree.path.c_str(), 0755) != 0) return io_error(tree.path, "cannot create the export directory");
  if (auto s = write_group(tree.path, *plan, o.zarr_format); !s) return s;
  Exporter ex(*v, *plan, o, tree.path);
  if (auto s = ex.run(); !s) return s;
  sum.notes = plan->notes;
  std::unique_ptr<TemporaryFile> xml;  // written before the tree is published, renamed after it
  if (o.bdv_xml) {
    auto x = prepare_bdv_sidecar(*v, *plan, o.output, o.zarr_format, sum.notes);
    if (!x) return x.status();
    xml = std::move(*x);
  }
  if (auto s = publish_tree(tree.path, o.output, o.force); !s) return s;
  tree.path.clear();
  if (xml) {
    if (auto s = xml->publish(bdv_sidecar_path(o.output)); !s) return s;
    sum.bdv_xml = bdv_sidecar_path(o.output);
  }
  sum.dtype = dtype_name(plan->dtype);
  sum.levels = v->levels();
  sum.timesteps = v->timesteps();
  sum.chunks_copied = ex.counters.copied;
  sum.chunks_encoded = ex.counters.encoded;
  sum.chunks_missing = ex.counters.missing;
  sum.files = ex.counters.files;
  sum.bytes = ex.counters.bytes;
  sum.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return sum;
}

}  // namespace sokudo
