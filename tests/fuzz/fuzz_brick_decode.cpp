// Fuzz target: brick payload decoding (formats/archive/brick_codec.h decode_payload), the step every
// reader of an archive (verify, extract, the player) runs on bytes from the file.
//
// Input: byte 0 picks the codec (bit 0: zstd) and the stored element size (bits 1-2: 1, 2, 4
// or 8 bytes, so the expected size is one 64x32x32 brick of it); the rest is the payload.
#include <vector>

#include "formats/archive/archive_format.h"
#include "formats/archive/brick_codec.h"
#include "tests/fuzz/fuzz_support.h"

using namespace sokudo;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const auto codec = (data[0] & 1) ? sok::Codec::kZstd : sok::Codec::kNone;
  const size_t expected = sok::kBrickVoxels << ((data[0] >> 1) & 3);
  static std::vector<unsigned char> dst(sok::kBrickVoxels * 8);
  // The payload in its own allocation, so ASan sees a read past its end.
  const std::vector<unsigned char> payload(data + 1, data + size);
  (void)decode_payload(codec, payload.data(), payload.size(), dst.data(), expected, "fuzz brick");
  return 0;
}
