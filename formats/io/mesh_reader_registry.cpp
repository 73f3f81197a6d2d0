// The table of built-in mesh readers and the picking rule (magic bytes, then extension).
#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <zlib.h>

#include "formats/io/mesh_reader.h"

namespace sokudo {

const std::vector<MeshReaderEntry>& mesh_readers() {
  static const std::vector<MeshReaderEntry> table = {
      {"ply", {".ply", ".ply.gz"}, probe_ply, read_ply},
      {"stl", {".stl", ".stl.gz"}, probe_stl, read_stl},
      {"obj", {".obj", ".obj.gz"}, nullptr, read_obj},
  };
  return table;
}

Status read_mesh_file(const std::string& path, const std::string& stem, MeshInput& mesh) {
  struct stat s {};
  if (stat(path.c_str(), &s) != 0) return error(ErrorCode::kNotFound, path + ": cannot open: " + std::strerror(errno));
  if (!S_ISREG(s.st_mode)) return error(ErrorCode::kInvalidArgument, path + ": not a regular file");
  // The first bytes after gzip decoding (gzread passes plain files through).
  unsigned char head[512] = {};
  int n = 0;
  if (gzFile f = gzopen(path.c_str(), "rb")) {
    n = gzread(f, head, sizeof head);
    gzclose(f);
  }
  if (n < 0) n = 0;
  for (const auto& e : mesh_readers()) {
    if (e.probe && e.probe(head, size_t(n), uint64_t(s.st_size))) return e.read(path, stem, mesh);
  }
  std::string lower = path;
  std::transform(lower.begin(), lower.end(), lower.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  for (const auto& e : mesh_readers()) {
    for (const auto& ext : e.extensions) {
      if (lower.size() >= ext.size() && lower.compare(lower.size() - ext.size(), ext.size(), ext) == 0)
        return e.read(path, stem, mesh);
    }
  }
  return error(ErrorCode::kUnsupported,
               path + ": unknown mesh format (not PLY or STL by its first bytes, no .obj/.ply/.stl extension)");
}

}  // namespace sokudo
