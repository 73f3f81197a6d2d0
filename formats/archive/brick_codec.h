// Brick payload codecs: none or zstd. A payload that zstd does not shrink is stored raw.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "formats/archive/archive_format.h"
#include "formats/archive/status.h"

namespace sokudo {

// One per thread: owns a reusable zstd compression context.
class BrickEncoder {
 public:
  BrickEncoder(sok::Codec codec, int zstd_level);
  ~BrickEncoder();
  BrickEncoder(const BrickEncoder&) = delete;
  BrickEncoder& operator=(const BrickEncoder&) = delete;
  // Encodes n bytes into out (resized); returns the codec actually used: raw when zstd does not
  // shrink them, unless always_compress (a Zarr chunk must be a zstd frame whatever its size).
  sok::Codec encode(const void* src, size_t n, std::vector<unsigned char>& out, bool always_compress = false);

 private:
  sok::Codec codec_;
  int level_;
  void* cctx_ = nullptr;
  std::vector<unsigned char> scratch_;
};

// Decodes a payload into dst of exactly `expected` bytes. A frame that declares another content
// size, is truncated, or has trailing bytes is an error (kFormat); `what` names the brick.
Status decode_payload(sok::Codec codec, const void* src, size_t stored_size, void* dst, size_t expected,
                      const std::string& what);

}  // namespace sokudo
