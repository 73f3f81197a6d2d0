// sokudo export: a volume of an archive as OME-Zarr (tools/zarr_export.h), with a summary of
// what was copied, encoded and left out.
#include <tbb/global_control.h>

#include <cstdio>
#include <memory>

#include "tools/commands.h"
#include "tools/zarr_export.h"

namespace sokudo {

namespace {

Result<std::array<uint64_t, 3>> parse_shard(const std::string& s) {
  std::array<uint64_t, 3> out{0, 0, 0};
  if (s.empty()) return out;
  size_t pos = 0;
  for (int a = 0; a < 3; ++a) {
    const size_t x = s.find('x', pos);
    const std::string part = s.substr(pos, x == std::string::npos ? std::string::npos : x - pos);
    if (part.empty() || part.find_first_not_of("0123456789") != std::string::npos || part.size() > 12 ||
        (a < 2 && x == std::string::npos) || (a == 2 && x != std::string::npos))
      return error(ErrorCode::kInvalidArgument, "--shard expects ZxYxX in voxels, e.g. 256x256x512; got '" + s + "'");
    out[a] = std::stoull(part);
    if (out[a] == 0) return error(ErrorCode::kInvalidArgument, "--shard: a shard side cannot be 0");
    pos = x + 1;
  }
  return out;
}

void print_summary(const ZarrExportSummary& s, const ExportCommand& cmd) {
  std::printf("%s: volume '%s' -> OME-Zarr %s (Zarr v%d), %u level%s, %u time step%s, %s\n", cmd.output.c_str(),
              s.object.c_str(), cmd.zarr == 3 ? "0.5" : "0.4", cmd.zarr, s.levels, s.levels == 1 ? "" : "s",
              s.timesteps, s.timesteps == 1 ? "" : "s", s.dtype.c_str());
  std::printf("  chunks: %llu copied as stored, %llu encoded, %llu missing (fill value)\n",
              (unsigned long long)s.chunks_copied, (unsigned long long)s.chunks_encoded,
              (unsigned long long)s.chunks_missing);
  std::printf("  wrote %llu %s, %s in %.2f s\n", (unsigned long long)s.files, cmd.zarr == 3 ? "shards" : "chunk files",
              human_bytes(double(s.bytes)).c_str(), s.seconds);
  if (!s.bdv_xml.empty()) std::printf("  BigDataViewer XML: %s\n", s.bdv_xml.c_str());
  for (const auto& n : s.notes) std::printf("  note: %s\n", n.c_str());
}

}  // namespace

int run_export(const ExportCommand& cmd) {
  auto shard = parse_shard(cmd.shard);
  if (!shard) {
    print_error(shard.status());
    return kExitUsage;
  }
  std::unique_ptr<tbb::global_control> threads;
  if (cmd.threads > 0)
    threads = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, size_t(cmd.threads));
  ZarrExportOptions o;
  o.archive = cmd.archive;
  o.output = cmd.output;
  o.object = cmd.object;
  o.zarr_format = cmd.zarr;
  o.shard = *shard;
  o.zstd_level = cmd.zstd_level;
  o.force = cmd.force;
  o.pack = cmd.pack;
  o.verify = !cmd.no_verify;
  o.bdv_xml = !cmd.no_bdv;
  auto s = export_zarr(o);
  if (!s) {
    print_error(s.status());
    return exit_code_for(s.status(), s.status().code() == ErrorCode::kIo);
  }
  if (!cmd.quiet) print_summary(*s, cmd);
  return kExitOk;
}

}  // namespace sokudo
