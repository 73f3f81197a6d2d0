#include "player/transfer_function.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

namespace sokudo {

TransferFunction::ClearEnds TransferFunction::clear_ends() const {
  const int n = int(rgba.size());
  int first = 0, last = n - 1;
  while (first < n && rgba[size_t(first)][3] <= 0.0f) ++first;
  while (last >= 0 && rgba[size_t(last)][3] <= 0.0f) --last;
  if (first == n) return {1e30, -1e30};  // transparent everywhere
  // Between entries the filter blends both; a position a hundredth of an entry short of the first
  // opaque one reads the transparent neighbours only, and clamping makes w <= 0 read entry 0.
  ClearEnds c{-1e30, 1e30};
  if (first > 0) c.below = std::max(0.0, (first - 1 - 0.01) / (n - 1));
  if (last < n - 1) c.above = std::min(1.0, (last + 1 + 0.01) / (n - 1));
  return c;
}

float TransferFunction::max_alpha(double w0, double w1) const {
  auto idx = [](double w) { return std::clamp(w, 0.0, 1.0) * 255.0; };
  int i0 = int(std::floor(idx(std::min(w0, w1)))), i1 = int(std::ceil(idx(std::max(w0, w1))));
  float a = 0;
  for (int i = std::max(0, i0); i <= std::min(255, i1); ++i) a = std::max(a, rgba[size_t(i)][3]);
  return a;
}

const std::vector<std::string>& transfer_presets() {
  static const std::vector<std::string> names = {"grey", "hot", "bone", "cool-warm", "steps"};
  return names;
}

Result<TransferFunction> transfer_preset(const std::string& name) {
  TransferFunction tf;
  tf.name = name;
  for (int i = 0; i < 256; ++i) {
    const float x = float(i) / 255.0f;
    std::array<float, 4> c{x, x, x, x};
    if (name == "grey") {
      c = {x, x, x, x * 0.5f};
    } else if (name == "hot") {
      c = {std::min(1.0f, 3 * x), std::clamp(3 * x - 1, 0.0f, 1.0f), std::clamp(3 * x - 2, 0.0f, 1.0f), x * x};
    } else if (name == "bone") {
      // Transparent below 30%: air and soft tissue vanish, so empty-space skipping has work.
      const float a = x < 0.3f ? 0.0f : (x - 0.3f) / 0.7f;
      c = {0.9f * x + 0.1f, 0.85f * x + 0.1f, 0.75f * x + 0.1f, a * 0.8f};
    } else if (name == "cool-warm") {
      c = {x, 0.3f + 0.4f * (1 - std::abs(2 * x - 1)), 1 - x, 0.6f * x};
    } else if (name == "steps") {
      const float a = (i / 32) % 2 ? 0.6f : 0.05f;
      c = {x, 1 - x, 0.5f, x < 0.1f ? 0.0f : a};
    } else {
      std::string all;
      for (auto& n : transfer_presets()) all += (all.empty() ? "" : ", ") + n;
      return error(ErrorCode::kInvalidArgument, "unknown transfer-function preset '" + name + "' (have " + all + ")");
    }
    tf.rgba[size_t(i)] = c;
  }
  return tf;
}

Result<TransferFunction> load_transfer_lut(const std::string& path) {
  std::ifstream in(path);
  if (!in) return error(ErrorCode::kNotFound, path + ": cannot open LUT file");
  std::vector<std::array<float, 4>> rows;
  std::string line;
  int lineno = 0;
  bool scaled = false;
  while (std::getline(in, line)) {
    ++lineno;
    if (auto h = line.find('#'); h != std::string::npos) line.resize(h);
    std::istringstream ls(line);
    std::array<float, 4> c;
    if (!(ls >> c[0])) continue;
    if (!(ls >> c[1] >> c[2] >> c[3]))
      return error(ErrorCode::kFormat, path + ":" + std::to_string(lineno) + ": expected 4 numbers 'r g b a'");
    for (float v : c) {
      if (!std::isfinite(v) || v < 0)
        return error(ErrorCode::kFormat, path + ":" + std::to_string(lineno) + ": values must be finite and >= 0");
      if (v > 1) scaled = true;
    }
    rows.push_back(c);
  }
  if (rows.size() < 2) return error(ErrorCode::kFormat, path + ": a LUT needs at least 2 entries");
  for (auto& r : rows)
    for (float& v : r) {
      if (scaled) v /= 255.0f;
      if (v > 1) return error(ErrorCode::kFormat, path + ": values above 255");
    }
  TransferFunction tf;
  tf.name = path;
  for (int i = 0; i < 256; ++i) {
    const double x = double(i) / 255.0 * double(rows.size() - 1);
    const size_t j = std::min(size_t(x), rows.size() - 2);
    const float f = float(x - double(j));
    for (int k = 0; k < 4; ++k)
      tf.rgba[size_t(i)][size_t(k)] = rows[j][size_t(k)] * (1 - f) + rows[j + 1][size_t(k)] * f;
  }
  return tf;
}

}  // namespace sokudo
