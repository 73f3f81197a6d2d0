// The entry point of libsokudo_vdb.so (formats/io/vdb_module.h).
#include "formats/io/vdb_module.h"

extern "C" __attribute__((visibility("default"))) const sokudo::VdbModuleApi* sokudo_vdb_module() {
  static const sokudo::VdbModuleApi api{sokudo::VdbModuleAbi{}, sokudo::vdb_module_open_volume,
                                        sokudo::vdb_module_write_volume};
  return &api;
}
