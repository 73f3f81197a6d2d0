#include "formats/archive/brick_codec.h"

#include <zstd.h>

#include <algorithm>
#include <cstring>
#include <memory>

namespace sokudo {

BrickEncoder::BrickEncoder(sok::Codec codec, int zstd_level) : codec_(codec), level_(zstd_level) {
  if (codec_ == sok::Codec::kZstd) cctx_ = ZSTD_createCCtx();
}

BrickEncoder::~BrickEncoder() { ZSTD_freeCCtx(static_cast<ZSTD_CCtx*>(cctx_)); }

sok::Codec BrickEncoder::encode(const void* src, size_t n, std::vector<unsigned char>& out, bool always_compress) {
  if (codec_ == sok::Codec::kZstd) {
    // Compress into a scratch buffer of the bound, then copy the result: resizing `out` up to the
    // bound each time would zero-fill it.
    scratch_.resize(std::max(scratch_.size(), ZSTD_compressBound(n)));
    const size_t r =
        ZSTD_compressCCtx(static_cast<ZSTD_CCtx*>(cctx_), scratch_.data(), scratch_.size(), src, n, level_);
    if (!ZSTD_isError(r) && (r < n || always_compress)) {
      out.assign(scratch_.data(), scratch_.data() + r);
      return sok::Codec::kZstd;
    }
  }
  const auto* p = static_cast<const unsigned char*>(src);
  out.assign(p, p + n);
  return sok::Codec::kNone;
}

Status decode_payload(sok::Codec codec, const void* src, size_t stored_size, void* dst, size_t expected,
                      const std::string& what) {
  switch (codec) {
    case sok::Codec::kNone:
      if (stored_size != expected) {
        return error(ErrorCode::kFormat, what + ": raw payload is " + std::to_string(stored_size) +
                                             " bytes, expected " + std::to_string(expected));
      }
      std::memcpy(dst, src, expected);
      return Status::ok();
    case sok::Codec::kZstd: {
      const unsigned long long declared = ZSTD_getFrameContentSize(src, stored_size);
      if (declared == ZSTD_CONTENTSIZE_ERROR || declared == ZSTD_CONTENTSIZE_UNKNOWN) {
        return error(ErrorCode::kFormat, what + ": not a zstd frame with a content size");
      }
      if (declared != expected) {
        return error(ErrorCode::kFormat, what + ": zstd frame declares " + std::to_string(declared) +
                                             " bytes, expected " + std::to_string(expected));
      }
      const size_t frame = ZSTD_findFrameCompressedSize(src, stored_size);
      if (ZSTD_isError(frame) || frame != stored_size) {
        return error(ErrorCode::kFormat, what + ": zstd frame is truncated or has trailing bytes");
      }
      // One context per thread, freed when the thread ends (player streamer threads come and go).
      struct FreeDCtx {
        void operator()(ZSTD_DCtx* c) const { ZSTD_freeDCtx(c); }
      };
      thread_local std::unique_ptr<ZSTD_DCtx, FreeDCtx> dctx(ZSTD_createDCtx());
      if (!dctx) return error(ErrorCode::kInternal, what + ": zstd: cannot create a decompression context");
      const size_t r = ZSTD_decompressDCtx(dctx.get(), dst, expected, src, stored_size);
      if (ZSTD_isError(r) || r != expected) {
        return error(ErrorCode::kFormat, what + ": zstd: " + (ZSTD_isError(r) ? ZSTD_getErrorName(r) : "short output"));
      }
      return Status::ok();
    }
  }
  return error(ErrorCode::kUnsupported, what + ": unknown codec " + std::to_string(int(codec)));
}

}  // namespace sokudo
