#include "player/png_writer.h"

#include <png.h>

#include <cstdio>
#include <vector>

namespace sokudo {

Status write_png_rgba(const std::string& path, const uint8_t* rgba, uint32_t w, uint32_t h) {
  FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) return error(ErrorCode::kIo, path + ": cannot open for writing");
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png ? png_create_info_struct(png) : nullptr;
  if (!png || !info) {
    std::fclose(f);
    png_destroy_write_struct(&png, &info);
    return error(ErrorCode::kInternal, path + ": libpng initialisation failed");
  }
  std::vector<png_bytep> rows(h);
  for (uint32_t y = 0; y < h; ++y) rows[y] = const_cast<png_bytep>(rgba + size_t(y) * w * 4);
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    std::fclose(f);
    return error(ErrorCode::kIo, path + ": writing PNG failed");
  }
  png_init_io(png, f);
  png_set_IHDR(png, info, w, h, 8, PNG_COLOR_TYPE_RGBA, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT,
               PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  png_write_image(png, rows.data());
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  if (std::fclose(f) != 0) return error(ErrorCode::kIo, path + ": close failed");
  return Status::ok();
}

}  // namespace sokudo
