#include "formats/io/volume_geometry.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "formats/io/volume_reader.h"

namespace sokudo {

std::optional<LengthUnit> canonical_length_unit(const std::string& unit) {
  std::string u;
  for (unsigned char c : unit)
    if (!std::isspace(c)) u += char(std::tolower(c));
  // The micro sign (U+00B5) and the Greek mu (U+03BC) in UTF-8, and ImageJ's escaped "\u00b5".
  for (const char* micro : {"\xc2\xb5", "\xce\xbc", "\\u00b5"}) {
    const std::string m = micro;
    if (u.rfind(m, 0) == 0) u = "u" + u.substr(m.size());
  }
  if (u == "m" || u == "meter" || u == "meters" || u == "metre" || u == "metres") return LengthUnit{"m", 1};
  if (u == "inch" || u == "inches" || u == "in") return LengthUnit{"mm", 25.4};
  if (u == "cm" || u == "centimeter" || u == "centimeters") return LengthUnit{"mm", 10};
  if (u == "mm" || u == "millimeter" || u == "millimeters" || u == "millimetre") return LengthUnit{"mm", 1};
  if (u == "um" || u == "micron" || u == "microns" || u == "micrometer" || u == "micrometers" || u == "micrometre")
    return LengthUnit{"um", 1};
  if (u == "nm" || u == "nanometer" || u == "nanometers" || u == "nanometre") return LengthUnit{"nm", 1};
  if (u == "\xc3\x85" || u == "\xe2\x84\xab" || u == "angstrom") return LengthUnit{"nm", 0.1};
  return std::nullopt;
}

Result<std::array<double, 3>> parse_triple(const std::string& text, const char* flag, bool positive) {
  std::array<double, 3> v{};
  const char* p = text.c_str();
  for (int i = 0; i < 3; ++i) {
    char* end = nullptr;
    v[i] = std::strtod(p, &end);
    const bool sep_ok = i < 2 ? *end == ',' : *end == '\0';
    if (end == p || !sep_ok || !std::isfinite(v[i]) || (positive && !(v[i] > 0))) {
      return error(ErrorCode::kInvalidArgument, std::string(flag) + " expects X,Y,Z (three " +
                                                    (positive ? "positive " : "") + "finite numbers), got '" + text +
                                                    "'");
    }
    p = end + 1;
  }
  return v;
}

void keep_valid_geometry(VolumeInfo& info, const std::string& file) {
  const char* axis = "xyz";
  const auto& m = info.axes;
  const double det =
      m[0] * (m[4] * m[8] - m[7] * m[5]) - m[3] * (m[1] * m[8] - m[7] * m[2]) + m[6] * (m[1] * m[5] - m[4] * m[2]);
  const bool any = std::any_of(m.begin(), m.end(), [](double v) { return v != 0; });
  if (any && !(std::isfinite(det) && det != 0)) {
    info.warnings.push_back(file + ": " + (info.geometry_from.empty() ? "" : info.geometry_from + ": ") +
                            "the voxel-to-world map is singular or not finite; stored axis-aligned");
    info.axes = {};
  }
  for (int a = 0; a < 3; ++a) {
    const double s = info.spacing[a];
    if (!(std::isfinite(s) && s > 0)) {
      char msg[160];
      std::snprintf(msg, sizeof msg, "the spacing along %c is %g; using 1 (give --spacing to set it)", axis[a], s);
      info.warnings.push_back(file + ": " + (info.geometry_from.empty() ? "" : info.geometry_from + ": ") + msg);
      info.spacing[a] = 1;
    }
    if (!std::isfinite(info.origin[a])) {
      info.warnings.push_back(file + ": the origin along " + std::string(1, axis[a]) +
                              " is not finite; using 0 (give --origin to set it)");
      info.origin[a] = 0;
    }
  }
}

std::string describe_spacing(const std::array<double, 3>& s, const std::string& units) {
  char b[128];
  std::snprintf(b, sizeof b, "%.6g x %.6g x %.6g", s[0], s[1], s[2]);
  return std::string(b) + (units.empty() ? " (no unit)" : " " + units);
}

namespace {

// A reader whose geometry the user set; everything else is the wrapped reader's.
class GeometryOverrideReader final : public VolumeReader {
 public:
  GeometryOverrideReader(std::unique_ptr<VolumeReader> inner, const GeometryOverride& g, VolumeInfo base)
      : inner_(std::move(inner)), info_(std::move(base)) {
    if (!g.any()) return;
    std::string was;
    if (g.spacing) {
      was += "spacing " + describe_spacing(info_.spacing, info_.units);
      for (int c = 0; c < 3; ++c) {  // a rotated map keeps its directions at the new lengths
        const double k = info_.spacing[c] > 0 ? (*g.spacing)[c] / info_.spacing[c] : 0.0;
        for (int r = 0; r < 3; ++r) info_.axes[c * 3 + r] *= k;
      }
      info_.spacing = *g.spacing;
    }
    if (g.origin) {
      char b[128];
      std::snprintf(b, sizeof b, "origin %.6g, %.6g, %.6g", info_.origin[0], info_.origin[1], info_.origin[2]);
      was += (was.empty() ? "" : ", ") + std::string(b);
      info_.origin = *g.origin;
    }
    if (!g.units.empty()) {
      was += (was.empty() ? "units " : ", units ") + (info_.units.empty() ? std::string("none") : info_.units);
      info_.units = g.units;
    }
    std::string given = g.spacing ? "--spacing" : "";
    if (g.origin) given += (given.empty() ? "" : ", ") + std::string("--origin");
    if (!g.units.empty()) given += (given.empty() ? "" : ", ") + std::string("--units");
    info_.geometry_from =
        given + (info_.geometry_from.empty() ? std::string(" (the input carries none)")
                                             : " (instead of " + info_.geometry_from + ": " + was + ")");
  }
  const VolumeInfo& info() const override { return info_; }
  const char* format_name() const override { return inner_->format_name(); }
  uint64_t preferred_slab_depth() const override { return inner_->preferred_slab_depth(); }
  void set_slab_depth(uint64_t depth) override { inner_->set_slab_depth(depth); }
  void set_band_rows(uint64_t rows) override { inner_->set_band_rows(rows); }
  Status read_slab(uint32_t t, uint64_t z0, uint64_t nz, void* dst) override {
    return inner_->read_slab(t, z0, nz, dst);
  }
  const void* mapped_slab(uint32_t t, uint64_t z0, uint64_t nz) override { return inner_->mapped_slab(t, z0, nz); }
  void release_mapped(const void* data, uint64_t nz) override { inner_->release_mapped(data, nz); }
  bool reads_bands() const override { return inner_->reads_bands(); }
  Status read_band(uint32_t t, uint64_t z0, uint64_t nz, uint64_t y0, uint64_t ny, void* dst) override {
    return inner_->read_band(t, z0, nz, y0, ny, dst);
  }
  bool sparse_input() override { return inner_->sparse_input(); }
  bool reads_boxes() const override { return inner_->reads_boxes(); }
  Status read_box(uint32_t t, uint64_t z0, uint64_t nz, uint64_t y0, uint64_t ny, uint64_t x0, uint64_t nx,
                  void* dst) override {
    return inner_->read_box(t, z0, nz, y0, ny, x0, nx, dst);
  }
  bool box_is_zero(uint32_t t, uint64_t z0, uint64_t nz, uint64_t y0, uint64_t ny, uint64_t x0, uint64_t nx) override {
    return inner_->box_is_zero(t, z0, nz, y0, ny, x0, nx);
  }
  uint64_t bytes_read() const override { return inner_->bytes_read(); }

 private:
  std::unique_ptr<VolumeReader> inner_;
  VolumeInfo info_;
};

}  // namespace

std::unique_ptr<VolumeReader> with_geometry(std::unique_ptr<VolumeReader> reader, const GeometryOverride& g,
                                            VolumeInfo base) {
  return std::make_unique<GeometryOverrideReader>(std::move(reader), g, std::move(base));
}

}  // namespace sokudo
