// Split conversion: one volume converted by every process of a ProcessGroup (MPI ranks) into one
// archive, byte-identical to the serial convert_volume() for any number of processes.
//
//   1. Every process opens the input itself; process p reads only the level-0 layers
//      [first_layer(p), first_layer(p+1)) of every time step (tools/lod_schedule.h). The histogram
//      pre-pass (automatic window / empty threshold) is split the same way and merged exactly.
//   2. Each process classifies and compresses its layers and the coarser layers it owns; the
//      reduced half of a coarse layer's first child travels up from the lower process that made it.
//      Payloads go to an unlinked spool file beside the output, each layer laid out as it will be
//      in the archive (payloads at 4 KiB boundaries).
//   3. The stored size of every layer is summed over processes; every process replays the serial
//      layer order to find each layer's offset, and copies its layers into the shared temporary
//      file (positional writes to disjoint ranges; the output directory must be visible to every
//      process, as cluster scratch file systems are).
//   4. Directory entries, fill sums and mapping statistics are gathered on process 0, merged in
//      serial order (so even floating-point sums and signed zeros match), and process 0 writes the
//      tables; the caller publishes. A failure anywhere is agreed on by every process, which then
//      returns an error: nothing is published and the temporaries are removed.
#pragma once

#include <string>

#include "formats/archive/archive_writer.h"
#include "tools/process_group.h"
#include "tools/volume_converter.h"

namespace sokudo {

// writer: the archive on process 0 (null elsewhere); temp_path: its temporary file, on every
// process. Returns the complete summary on process 0; elsewhere only input_bytes and bytes read.
Result<VolumeConvertSummary> convert_volume_split(VolumeReader& reader, const VolumeConvertOptions& options,
                                                  ProcessGroup& group, ArchiveWriter* writer,
                                                  const std::string& temp_path);

}  // namespace sokudo
