// Builds without MPI: there is never a process group; every conversion runs in this process.
#include "tools/process_group.h"

namespace sokudo {

std::unique_ptr<ProcessGroup> join_process_group(int*, char***) { return nullptr; }

}  // namespace sokudo
