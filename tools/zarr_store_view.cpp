#include "tools/zarr_store_view.h"

#include <algorithm>
#include <cstring>

namespace sokudo {

namespace {

// Bytes a cached shard holds in memory (copied payloads stay in the archive's mapping).
uint64_t held_bytes(const ExportFile& f) { return f.arena.size() + f.index.size() + 64 * f.pieces.size() + 256; }

}  // namespace

void StoreValue::read(uint64_t pos, unsigned char* dst, size_t n) const {
  if (!file) {
    std::memcpy(dst, text.data() + pos, n);
    return;
  }
  std::memset(dst, 0, n);
  const auto& p = file->pieces;
  auto it = std::upper_bound(p.begin(), p.end(), pos, [](uint64_t v, const FilePiece& x) { return v < x.at; });
  if (it != p.begin()) --it;
  for (; it != p.end() && it->at < pos + n; ++it) {
    const uint64_t lo = std::max(pos, it->at), hi = std::min(pos + n, it->at + it->size);
    if (lo < hi) std::memcpy(dst + (lo - pos), it->data + (lo - it->at), hi - lo);
  }
}

ZarrStoreView::ZarrStoreView(const VolumeView& v, ZarrExportPlan plan, size_t cache_bytes)
    : v_(v),
      plan_(std::move(plan)),
      layout_(v, plan_, 3, /*pack=*/false),
      chunkers_([this] { return BrickChunker(v_, plan_, /*zstd_level=*/3, /*verify=*/true); }),
      cache_limit_(cache_bytes) {
  nlohmann::json attrs = ome_v05_attributes(plan_.multiscale);
  attrs["sokudo"] = plan_.sokudo_attributes;
  documents_["zarr.json"] =
      nlohmann::json({{"zarr_format", 3}, {"node_type", "group"}, {"attributes", attrs}}).dump(2) + "\n";
  for (size_t l = 0; l < plan_.levels.size(); ++l)
    documents_[std::to_string(l) + "/zarr.json"] = zarr_v3_array_metadata(plan_.levels[l]).dump(2) + "\n";
}

uint64_t ZarrStoreView::cached_bytes() const {
  std::lock_guard lock(mu_);
  return cache_bytes_;
}

Result<std::optional<StoreValue>> ZarrStoreView::get(const std::string& key) {
  if (auto d = documents_.find(key); d != documents_.end()) return std::optional<StoreValue>(StoreValue{d->second, {}});
  const auto f = layout_.parse_key(key);
  if (!f) return std::optional<StoreValue>();
  {
    std::lock_guard lock(mu_);
    if (auto w = where_.find(key); w != where_.end()) {
      lru_.splice(lru_.begin(), lru_, w->second);
      return std::optional<StoreValue>(StoreValue{{}, w->second->second});
    }
  }
  auto file = std::make_shared<ExportFile>();
  if (auto s = layout_.lay_out(*f, chunkers_.local(), *file); !s) return s;
  if (file->size == 0) return std::optional<StoreValue>();
  std::lock_guard lock(mu_);
  if (where_.find(key) == where_.end()) {  // another thread may have laid it out meanwhile
    lru_.emplace_front(key, file);
    where_[key] = lru_.begin();
    cache_bytes_ += held_bytes(*file);
    while (cache_bytes_ > cache_limit_ && lru_.size() > 1) {
      cache_bytes_ -= held_bytes(*lru_.back().second);
      where_.erase(lru_.back().first);
      lru_.pop_back();
    }
  }
  return std::optional<StoreValue>(StoreValue{{}, file});
}

}  // namespace sokudo
