// An archive's volume as a read-only OME-Zarr v0.5 store, without copying it: the group and
// array zarr.json documents, and every shard laid out on demand (tools/zarr_export_files.h:
// the same bytes `sokudo export` writes) and kept in a bounded cache. Keys are exactly those
// of the export ("zarr.json", "0/zarr.json", "0/c/1/2/3"); anything else is not in the store.
// Safe to use from several threads.
#pragma once

#include <tbb/enumerable_thread_specific.h>

#include <cstdint>
#include <list>
#include <memory>
#include <mutex>
#include <string>
#include <unordered_map>
#include <variant>

#include "tools/zarr_export_files.h"
#include "tools/zarr_export_plan.h"

namespace sokudo {

// A value of the store: a JSON document or a laid-out shard (its pieces point into the archive
// mapping and the shard's own buffers, which live as long as the value).
struct StoreValue {
  std::string text;                        // JSON documents
  std::shared_ptr<const ExportFile> file;  // shards
  uint64_t size() const { return file ? file->size : text.size(); }
  // Copies bytes [pos, pos + n) into dst (gaps between pieces read as zeros).
  void read(uint64_t pos, unsigned char* dst, size_t n) const;
};

class ZarrStoreView {
 public:
  ZarrStoreView(const VolumeView& v, ZarrExportPlan plan, size_t cache_bytes = size_t(256) << 20);

  // The value at key, or nothing (not in the store; also every shard whose chunks are all
  // missing). A damaged payload is an error (its checksum is checked when the shard is laid out).
  Result<std::optional<StoreValue>> get(const std::string& key);
  uint64_t cached_bytes() const;

 private:
  const VolumeView& v_;
  ZarrExportPlan plan_;
  ExportLayout layout_;
  std::unordered_map<std::string, std::string> documents_;
  tbb::enumerable_thread_specific<BrickChunker> chunkers_;
  size_t cache_limit_;
  mutable std::mutex mu_;
  std::list<std::pair<std::string, std::shared_ptr<const ExportFile>>> lru_;  // front: most recent
  std::unordered_map<std::string, decltype(lru_)::iterator> where_;
  uint64_t cache_bytes_ = 0;
};

}  // namespace sokudo
