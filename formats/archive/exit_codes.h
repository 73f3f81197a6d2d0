// Exit codes of both executables, in one place (README.md "Exit codes" lists them). 0, 1, 2, 4
// and 5 mean the same for sokudo and sokudo-play; 3 and 6 are each one executable's own, so a
// script can tell which program it ran but never needs two tables for the shared ones.
#pragma once

namespace sokudo {

enum ExitCode : int {
  kExitOk = 0,
  kExitUsage = 1,       // bad command line
  kExitInput = 2,       // an input could not be read: missing, malformed, unsupported
  kExitDamaged = 3,     // sokudo verify: the archive is damaged (checksums, undecodable bricks, bad tables)
  kExitNoDevice = 3,    // sokudo-play: the Vulkan device lacks a feature the run needs (or there is none)
  kExitOutput = 4,      // the output could not be written; nothing was published
  kExitInternal = 5,    // sokudo: internal error; sokudo-play: the Vulkan device failed (memory, lost)
  kExitIncomplete = 6,  // sokudo-play --headless: no complete frame within --max-frames
};

}  // namespace sokudo
