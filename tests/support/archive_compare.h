// Comparing two archives of the same input made different ways (bands against whole slabs, paged
// directories against dense ones): every brick alike, wherever its payload lies.
#pragma once

#include <cstdint>
#include <string>

namespace sokudo::test {

// Everything but where payloads lie: params, level records (their directory section aside),
// entries (their offset aside), payload bytes, and which entries share their predecessor's payload
// (their number in shared_out). Fails the current test on the first difference.
void expect_same_bricks(const std::string& a_path, const std::string& b_path, uint64_t& shared_out);

}  // namespace sokudo::test
