// The files of an OME-Zarr export below each level's array: Zarr v3 shards or v2 chunk files,
// their keys ("0/c/1/2/3"), and each one laid out as pieces (copied brick payloads, encoded
// chunks, the shard index) without writing it. `sokudo export` writes the pieces to disk
// (tools/zarr_export.cpp); `sokudo serve` sends them over HTTP (tools/zarr_http_server.cpp),
// so both produce the same bytes.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "tools/zarr_brick_chunks.h"
#include "tools/zarr_file_writer.h"

namespace sokudo {

struct ExportFileKey {
  uint32_t t = 0, level = 0;
  uint64_t z = 0, y = 0, x = 0;  // in shards (v3) or bricks (v2)
};

struct ExportFile {
  std::vector<FilePiece> pieces;  // in file order; point into arena, index and the archive mapping
  std::vector<unsigned char> arena, index;
  uint64_t size = 0;  // 0: every chunk is missing, there is no file
  uint64_t copied = 0, encoded = 0, missing = 0;
};

class ExportLayout {
 public:
  // pack: chunks back to back; else copied payloads start on 4 KiB, as in the archive.
  ExportLayout(const VolumeView& v, const ZarrExportPlan& plan, int zarr_format, bool pack)
      : v_(v), plan_(plan), format_(zarr_format), pack_(pack) {}

  std::vector<ExportFileKey> files() const;
  std::string key(const ExportFileKey& f) const;
  // The inverse of key(): nothing for any string key() does not produce.
  std::optional<ExportFileKey> parse_key(const std::string& key) const;
  Status lay_out(const ExportFileKey& f, BrickChunker& chunker, ExportFile& out) const;

 private:
  uint64_t per_file(uint32_t level, int zyx) const;  // bricks per file along z, y or x
  uint64_t files_along(uint32_t level, int zyx) const;
  Status lay_out_shard(const ExportFileKey& f, BrickChunker& chunker, ExportFile& out) const;

  const VolumeView& v_;
  const ZarrExportPlan& plan_;
  int format_;
  bool pack_;
};

}  // namespace sokudo
