// Private to formats/io/: OpenVDB support lives in a module, libsokudo_vdb.so, loaded on first
// use. libopenvdb is linked with BIND_NOW and ~52,000 relocations: linked into every binary it
// cost ~40 ms of every command's start (`sokudo info` 70 ms -> 30 ms without it), though only
// .vdb input and output need it.
//
// The module (vdb_reader.cpp, vdb_writer.cpp, vdb_file_check.cpp, vdb_module_entry.cpp, with a
// private copy of sokudo_archive, every symbol hidden but the entry point) exports
// sokudo_vdb_module(); vdb_module.cpp in sokudo_io finds it ($SOKUDO_VDB_MODULE alone when set,
// else beside the executable, then the build tree's copy), checks its ABI and forwards open_vdb_volume and
// write_vdb_volume to it. A missing or mismatched module is a clear kUnsupported error naming
// the .vdb file and each place looked at.
#pragma once

#include <cstdint>
#include <memory>

#include "formats/io/volume_readers_builtin.h"
#include "formats/io/volume_writer.h"

namespace sokudo {

// Changes whenever a type crossing the boundary changes shape; the sizes catch a forgotten bump.
struct VdbModuleAbi {
  uint32_t version = 1;
  uint32_t reader_options = sizeof(ReaderOptions);
  uint32_t volume_info = sizeof(VolumeInfo);
  uint32_t write_request = sizeof(VolumeWriteRequest);
  uint32_t status = sizeof(Status);
  bool operator==(const VdbModuleAbi&) const = default;
};

struct VdbModuleApi {
  VdbModuleAbi abi;
  Result<std::unique_ptr<VolumeReader>> (*open_volume)(const PathList& paths, const ReaderOptions& options);
  Status (*write_volume)(const VolumeWriteRequest& request);
};

// Inside the module: the implementations behind the table.
Result<std::unique_ptr<VolumeReader>> vdb_module_open_volume(const PathList& paths, const ReaderOptions& options);
Status vdb_module_write_volume(const VolumeWriteRequest& request);

}  // namespace sokudo

// The module's one exported symbol.
extern "C" const sokudo::VdbModuleApi* sokudo_vdb_module();
