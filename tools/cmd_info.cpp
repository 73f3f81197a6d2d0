// sokudo info: what an archive holds, as text or JSON.
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>

#include "formats/archive/archive_reader.h"
#include "tools/archive_summary.h"
#include "tools/commands.h"

namespace sokudo {

int run_info(const InfoCommand& cmd) {
  auto a = Archive::open(cmd.archive);
  if (!a) {
    print_error(a.status());
    return exit_code_for(a.status(), false);
  }
  auto j = summarize_archive(**a);
  if (!j) {
    print_error(j.status());
    return exit_code_for(j.status(), false);
  }
  if (cmd.json) {
    std::printf("%s\n", j->dump(2).c_str());
    return kExitOk;
  }
  std::printf("%s", describe_archive(*j).c_str());
  return kExitOk;
}

}  // namespace sokudo
