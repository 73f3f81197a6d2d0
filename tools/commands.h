// The `sokudo` CLI, table of contents. cli_main.cpp parses the command line (CLI11 lives only
// there) and calls one of these; each returns the process exit code:
//   cmd_volume.cpp   sokudo volume   input volume(s) -> .sok      (volume_converter.h)
//   cmd_info.cpp     sokudo info     summary of an archive, text or --json
//   cmd_verify.cpp   sokudo verify   every checksum, every brick decoded
//   cmd_extract.cpp  sokudo extract  voxels back to .raw/.nii/.vdb (meshes to .ply/.obj)
//   cmd_mesh.cpp     sokudo mesh     OBJ/PLY/STL -> meshlets in .sok (mesh_converter.h)
//   cmd_export.cpp   sokudo export   a volume as OME-Zarr, v3 sharded or v2 (zarr_export.h)
//   cmd_serve.cpp    sokudo serve    a volume as an OME-Zarr store over HTTP (zarr_http_server.h)
//   progress.cpp     the progress bar and summary helpers
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "formats/archive/exit_codes.h"
#include "formats/archive/status.h"
#include "formats/io/volume_reader.h"
#include "tools/process_group.h"
#include "tools/volume_converter.h"

namespace sokudo {

// The exit code (formats/archive/exit_codes.h) for an error of a command that reads, or writes.
int exit_code_for(const Status& s, bool writing);
// Prints "sokudo: <message>" to stderr.
void print_error(const Status& s);

struct VolumeCommand {
  std::vector<std::string> inputs;
  std::string output;
  bool append = false;
  ReaderOptions reader;
  VolumeConvertOptions convert;
  std::string store = "native", window, empty, empty_band;
  std::optional<double> empty_below;
  int threads = 0;
  bool quiet = false;
  std::string name;
  std::string summary_json;  // write the summary as JSON here
  bool profile = false;      // print the time per stage and the stage that bounds the run
  // Batch mode: one archive per input in output_dir; part "I/N" of a job array; skip archives
  // that exist and verify.
  std::string output_dir, part;
  bool resume = false;
  ProcessGroup* group = nullptr;  // set when launched by mpirun (tools/process_group.h)
};
int run_volume(VolumeCommand& cmd);

struct InfoCommand {
  std::string archive;
  bool json = false;
};
int run_info(const InfoCommand& cmd);

struct VerifyCommand {
  std::string archive;
  bool quiet = false;
};
int run_verify(const VerifyCommand& cmd);

struct ExtractCommand {
  std::string archive, output, object;
  uint32_t level = 0;
  std::optional<uint32_t> time;
  std::optional<std::array<uint64_t, 6>> region;
};
int run_extract(const ExtractCommand& cmd);

struct ExportCommand {
  std::string archive, output, object, shard;  // shard: "ZxYxX" voxels
  int zarr = 3;
  int zstd_level = 3;
  int threads = 0;
  bool force = false, quiet = false, no_bdv = false, pack = false, no_verify = false;
};
int run_export(const ExportCommand& cmd);

struct ServeCommand {
  std::string archive, object, bind = "127.0.0.1";
  uint16_t port = 8000;
  unsigned threads = 4, max_connections = 64, cache_mib = 256;
};
int run_serve(const ServeCommand& cmd);

// Peak resident set size of this process, bytes.
uint64_t peak_rss_bytes();
std::string human_bytes(double bytes);

}  // namespace sokudo
