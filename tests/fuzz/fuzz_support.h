// Shared pieces of the fuzz targets (tests/fuzz/fuzz_*.cpp).
//
// Each target defines LLVMFuzzerTestOneInput. Built with SOKUDO_FUZZ (clang) it links
// libFuzzer's main; in every other build it links fuzz_replay_main.cpp, which runs the function
// over each file of the target's seed corpus (tests/fuzz/<target>/) as an ordinary ctest test,
// the way zstd and meshoptimizer replay theirs.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);

namespace sokudo::fuzz {

// Writes `size` bytes to this process's scratch file ending in `suffix` (readers that go by the
// extension see the right one) and returns its path. The file is rewritten for every input and
// removed at exit; it lives in /dev/shm when that exists so runs do not wear a disk.
std::string write_scratch(const void* data, size_t size, const std::string& suffix);

// A second scratch file (TIFF stacks take several), same rules.
std::string write_scratch_n(int n, const void* data, size_t size, const std::string& suffix);

}  // namespace sokudo::fuzz
