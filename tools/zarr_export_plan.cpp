#include "tools/zarr_export_plan.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>

namespace sokudo {

namespace {

constexpr uint64_t kDefaultShard[3] = {256, 256, 512};  // z, y, x: 8 x 8 x 8 bricks
constexpr uint64_t kChunk[3] = {sok::kBrickZ, sok::kBrickY, sok::kBrickX};

Status check_shard(std::array<uint64_t, 3> shard) {
  for (int a = 0; a < 3; ++a)
    if (shard[a] != 0 && shard[a] % kChunk[a] != 0)
      return error(ErrorCode::kInvalidArgument, "--shard must be multiples of 32x32x64 (z x y x x voxels), got " +
                                                    std::to_string(shard[0]) + "x" + std::to_string(shard[1]) + "x" +
                                                    std::to_string(shard[2]));
  return Status::ok();
}

// Signed per-axis voxel size (x, y, z): the diagonal of the voxel-to-world map, or nothing when
// the map rotates or shears (OME-NGFF 0.5 has no rotation).
bool diagonal_axes(const sok::VolumeParams& p, double out[3]) {
  if (!sok::has_axes(p)) {
    for (int a = 0; a < 3; ++a) out[a] = p.spacing[a];
    return true;
  }
  for (int c = 0; c < 3; ++c)
    for (int r = 0; r < 3; ++r)
      if (r != c && p.axes[3 * c + r] != 0) return false;
  for (int a = 0; a < 3; ++a) out[a] = p.axes[3 * a + a];
  return true;
}

OmeMultiscale make_multiscale(const VolumeView& v, const std::string& name, std::vector<std::string>& notes) {
  const auto& p = v.params();
  double step[3];
  if (!diagonal_axes(p, step)) {
    for (int a = 0; a < 3; ++a) step[a] = p.spacing[a];
    notes.push_back(
        "the voxel-to-world map rotates or shears the volume, which OME-NGFF 0.5 cannot say: the "
        "multiscales carry the spacing alone, the full map is in attributes sokudo.axes");
  }
  OmeMultiscale m;
  m.name = name;
  m.type = p.lod_filter == uint8_t(sok::LodFilter::kMax) ? "max" : "mean";
  const bool four_d = p.timesteps > 1;
  if (four_d) m.axes.push_back({"t", "time", p.time_step > 0 ? "second" : ""});
  const std::string unit = ome_space_unit(std::string(p.units, strnlen(p.units, sizeof(p.units))));
  for (const char* axis : {"z", "y", "x"}) m.axes.push_back({axis, "space", unit});
  for (uint32_t l = 0; l < p.levels; ++l) {
    const double f = std::ldexp(1.0, int(l));  // a level-l voxel spans 2^l level-0 voxels
    OmeDataset d{std::to_string(l), {}, {}};
    if (four_d) {
      d.scale.push_back(p.time_step > 0 ? p.time_step : 1.0);
      d.translation.push_back(0.0);
    }
    for (int a = 2; a >= 0; --a) {
      d.scale.push_back(step[a] * f);
      d.translation.push_back(p.origin[a] + 0.5 * step[a] * f);  // centre of voxel 0
    }
    m.datasets.push_back(d);
  }
  return m;
}

std::string num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.9g", v);
  return b;
}

std::string band_text(double lo, double hi) {
  if (std::isinf(lo) && lo < 0) return "every voxel <= " + num(hi);
  if (std::isinf(hi) && hi > 0) return "every voxel >= " + num(lo);
  return "every voxel in [" + num(lo) + ", " + num(hi) + "]";
}

nlohmann::json value_attributes(const VolumeView& v, const ZarrExportPlan& plan) {
  const auto& p = v.params();
  nlohmann::json j = {
      {"physical_value", "stored * scale + offset"},
      {"scale", p.scale},
      {"offset", p.offset},
      {"stored_dtype", dtype_name(v.stored_dtype())},
      {"source_dtype", dtype_name(v.source_dtype())},
      {"value_range", {p.value_min, p.value_max}},
      {"error_bound", p.error_bound},
      {"exported_dtype", dtype_name(plan.dtype)},
  };
  if (p.empty_rule == uint8_t(sok::EmptyRule::kBand)) j["empty_band"] = {p.empty_lo, p.empty_hi};
  if (sok::has_axes(p)) j["axes"] = std::vector<double>(p.axes, p.axes + 9);
  j["origin"] = std::vector<double>(p.origin, p.origin + 3);
  return j;
}

void add_value_notes(const VolumeView& v, const ZarrExportPlan& plan, std::vector<std::string>& notes) {
  const auto& p = v.params();
  if (p.scale != 1.0 || p.offset != 0.0)
    notes.push_back(std::string("values are the stored ") + dtype_name(plan.dtype) + " integers: physical = stored * " +
                    num(p.scale) + " + " + num(p.offset) + " (attributes sokudo.scale, sokudo.offset)");
  if (plan.widen_f16) notes.push_back("f16 bricks widened to float32 (exact): most viewers cannot read float16");
  uint64_t empty = 0;
  for (uint32_t t = 0; t < p.timesteps; ++t) empty += v.level(t, 0).empty_count;
  if (empty > 0 && p.empty_rule == uint8_t(sok::EmptyRule::kBand))
    notes.push_back(std::to_string(empty) + " level-0 bricks were culled as empty (" +
                    band_text(p.empty_lo, p.empty_hi) +
                    ") and are missing chunks reading as the fill value, as in the archive; the archive's error "
                    "bound against its source is " +
                    num(p.error_bound));
}

}  // namespace

uint64_t export_bits(const ZarrExportPlan& plan, uint64_t stored_bits) {
  if (!plan.widen_f16) return stored_bits;
  const float f = half_to_float(uint16_t(stored_bits));
  uint32_t b;
  std::memcpy(&b, &f, 4);
  return b;
}

Result<ZarrExportPlan> plan_zarr_export(const VolumeView& v, const std::string& object_name, int zarr_format,
                                        std::array<uint64_t, 3> shard, int zstd_level) {
  if (auto s = check_shard(shard); !s) return s;
  const auto& p = v.params();
  ZarrExportPlan plan;
  plan.widen_f16 = v.stored_dtype() == DType::kF16;
  plan.dtype = plan.widen_f16 ? DType::kF32 : v.stored_dtype();
  uint64_t stored_fill = 0;
  fill_stored(v.stored_dtype(), p.scale, p.offset, p.empty_fill, &stored_fill, 1);
  plan.fill_bits = export_bits(plan, stored_fill);
  plan.multiscale = make_multiscale(v, object_name, plan.notes);
  plan.sokudo_attributes = value_attributes(v, plan);
  add_value_notes(v, plan, plan.notes);
  const bool four_d = p.timesteps > 1;
  for (uint32_t l = 0; l < p.levels; ++l) {
    const auto& L = v.level(0, l);
    ZarrArraySpec s;
    s.dtype = plan.dtype;
    s.fill_bits = plan.fill_bits;
    s.zstd_level = zstd_level;
    if (four_d) {
      s.shape.push_back(p.timesteps);
      s.chunk_shape.push_back(1);
      s.dimension_names.push_back("t");
    }
    for (int a = 2; a >= 0; --a) {
      s.shape.push_back(L.dims[a]);
      s.chunk_shape.push_back(kChunk[2 - a]);
    }
    for (const char* n : {"z", "y", "x"}) s.dimension_names.push_back(n);
    if (zarr_format == 3) {
      if (four_d) s.shard_shape.push_back(1);
      for (int i = 0; i < 3; ++i) {
        const uint64_t want = shard[i] ? shard[i] : kDefaultShard[i];
        s.shard_shape.push_back(std::min(want, L.grid[2 - i] * kChunk[i]));
      }
    }
    plan.levels.push_back(std::move(s));
  }
  return plan;
}

}  // namespace sokudo
