// 8-bit RGBA PNG output (libpng).
#pragma once

#include <cstdint>
#include <string>

#include "formats/archive/status.h"

namespace sokudo {

Status write_png_rgba(const std::string& path, const uint8_t* rgba, uint32_t width, uint32_t height);

}  // namespace sokudo
