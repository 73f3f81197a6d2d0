// sokudo verify: every checksum and every brick; exit 3 with the list of problems.
#include <cstdio>

#include "tools/archive_verify.h"
#include "tools/commands.h"

namespace sokudo {

int run_verify(const VerifyCommand& cmd) {
  auto a = Archive::open(cmd.archive);
  if (!a) {
    print_error(a.status());
    return a.status().code() == ErrorCode::kNotFound ? kExitInput : kExitDamaged;
  }
  const VerifyReport rep = verify_archive(**a);
  if (!rep.ok()) {
    for (const auto& p : rep.problems) std::fprintf(stderr, "BAD %s\n", p.c_str());
    std::fprintf(stderr, "sokudo: %s: %zu problem(s) found in %llu bricks\n", cmd.archive.c_str(), rep.problems.size(),
                 (unsigned long long)rep.bricks_checked);
    return kExitDamaged;
  }
  if (!cmd.quiet) {
    std::printf("%s: OK, %zu object(s), %llu bricks decoded, %llu payload bytes checked", cmd.archive.c_str(),
                (*a)->object_count(), (unsigned long long)rep.bricks_checked, (unsigned long long)rep.payload_bytes);
    if (rep.shared_bricks)
      std::printf(", %llu bricks share the previous time step's payload", (unsigned long long)rep.shared_bricks);
    std::printf("\n");
  }
  return kExitOk;
}

}  // namespace sokudo
