// Deep verification of an archive: every payload checksum, every brick and mesh page decoded,
// every payload range (volume bricks, mesh pages) and table section inside the payload area and
// disjoint from every other (a volume brick may share the payload of the same brick in the
// previous time step, described alike), mesh tables in range. Used by `sokudo verify` and by batch --resume.
#pragma once

#include <string>
#include <vector>

#include "formats/archive/archive_reader.h"

namespace sokudo {

struct VerifyReport {
  uint64_t bricks_checked = 0, payload_bytes = 0;  // payload_bytes: each payload once
  uint64_t shared_bricks = 0;                      // stored bricks sharing the previous step's payload
  std::vector<std::string> problems;               // one line each, naming object, time, level, brick
  bool ok() const { return problems.empty(); }
};

// A byte range of the file that one payload or table occupies, for the overlap check.
struct PayloadSpan {
  uint64_t begin, end;
  std::string what;
};

VerifyReport verify_archive(const Archive& archive);
// Mesh objects (tools/mesh_verify.cpp): appends every page's payload range to `spans`.
void verify_mesh_object(const Archive& archive, size_t object, VerifyReport& report, std::vector<PayloadSpan>& spans);

}  // namespace sokudo
