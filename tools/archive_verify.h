// Deep verification of an archive: every payload checksum, every brick decoded, payload ranges
// disjoint, mesh tables in range. Used by `sokudo verify` and by batch --resume.
#pragma once

#include <string>
#include <vector>

#include "formats/archive_reader.h"

namespace sokudo {

struct VerifyReport {
  uint64_t bricks_checked = 0, payload_bytes = 0;
  std::vector<std::string> problems;  // one line each, naming object, time, level, brick
  bool ok() const { return problems.empty(); }
};

VerifyReport verify_archive(const Archive& archive);
// Mesh objects (tools/mesh_verify.cpp).
void verify_mesh_object(const Archive& archive, size_t object, VerifyReport& report);

}  // namespace sokudo
