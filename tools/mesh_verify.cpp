// Mesh objects in `sokudo verify` (being written).
#include "tools/archive_verify.h"

namespace sokudo {
void verify_mesh_object(const Archive&, size_t, VerifyReport&) {}
}  // namespace sokudo
