#include "formats/mesh_format.h"

namespace sokudo {

Status relocate_mesh_section(const Archive&, const sok::SectionRecord&, std::vector<unsigned char>&, ArchiveWriter&) {
  return Status::ok();
}

}  // namespace sokudo
