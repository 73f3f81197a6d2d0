// Transfer functions: a 256-entry RGBA lookup table over the density window [LO, HI] (source
// units; values below LO use entry 0, above HI entry 255). Presets, or a LUT file: text, one
// "r g b a" line per entry (values in 0..1, or 0..255 when any exceeds 1), 2 or more lines,
// resampled linearly to 256; '#' starts a comment.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "formats/archive/status.h"

namespace sokudo {

struct TransferFunction {
  std::string name;
  std::array<std::array<float, 4>, 256> rgba{};
  // Largest alpha the shader can read for window positions in [w0, w1] (window units, clamped):
  // includes both neighbouring entries because the LUT is linearly filtered.
  float max_alpha(double w0, double w1) const;
  // Window positions at or below `below` and at or above `above` read alpha exactly 0 through
  // the filtered LUT (-1e30 / 1e30 where no end is transparent).
  struct ClearEnds {
    double below, above;
  };
  ClearEnds clear_ends() const;
};

const std::vector<std::string>& transfer_presets();  // "grey", "hot", "bone", "cool-warm", "steps"
Result<TransferFunction> transfer_preset(const std::string& name);
Result<TransferFunction> load_transfer_lut(const std::string& path);

}  // namespace sokudo
