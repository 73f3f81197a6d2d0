// sokudo extract: voxels back in source units and source dtype (.raw, .nii, .vdb), or a mesh
// back to triangles (.ply, .obj; tools/mesh_extract.cpp).
#include <signal.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <vector>

#include "formats/archive/archive_reader.h"
#include "formats/archive/volume_view.h"
#include "formats/io/volume_writer.h"
#include "tools/commands.h"
#include "tools/mesh_extract.h"

namespace sokudo {

namespace {

int extract_volume(const Archive& a, size_t object, const ExtractCommand& cmd) {
  auto v = VolumeView::open(a, object);
  if (!v) {
    print_error(v.status());
    return kExitInput;
  }
  const auto& p = v->params();
  if (cmd.level >= p.levels) {
    print_error(error(ErrorCode::kInvalidArgument, "--level " + std::to_string(cmd.level) + ": the volume has " +
                                                       std::to_string(p.levels) + " levels"));
    return kExitUsage;
  }
  if (cmd.time && *cmd.time >= p.timesteps) {
    print_error(error(ErrorCode::kInvalidArgument, "--time " + std::to_string(*cmd.time) + ": the volume has " +
                                                       std::to_string(p.timesteps) + " time steps"));
    return kExitUsage;
  }
  const auto& L = v->level(0, cmd.level);
  uint64_t lo[3] = {0, 0, 0}, hi[3] = {L.dims[0], L.dims[1], L.dims[2]};
  if (cmd.region) {
    for (int a3 = 0; a3 < 3; ++a3) {
      lo[a3] = (*cmd.region)[a3];
      hi[a3] = (*cmd.region)[3 + a3];
      if (lo[a3] >= hi[a3] || hi[a3] > L.dims[a3]) {
        print_error(error(ErrorCode::kInvalidArgument, "--region must satisfy 0 <= lo < hi <= level dims (" +
                                                           std::to_string(L.dims[0]) + "," + std::to_string(L.dims[1]) +
                                                           "," + std::to_string(L.dims[2]) + ")"));
        return kExitUsage;
      }
    }
  }
  const bool nifti = cmd.output.ends_with(".nii") || cmd.output.ends_with(".nii.gz");
  const bool vdb = cmd.output.ends_with(".vdb");
  const DType stored = v->stored_dtype();
  // NIfTI keeps integer stored values with their scaling as scl_slope/scl_inter: lossless.
  const bool keep_stored = nifti && !dtype_is_float(stored) && (p.scale != 1.0 || p.offset != 0.0) &&
                           stored != DType::kU64 && stored != DType::kI64;
  VolumeWriteRequest q;
  q.path = cmd.output;
  q.dims = {hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]};
  const uint32_t t0 = cmd.time.value_or(0);
  q.timesteps = cmd.time || vdb ? 1 : p.timesteps;
  q.dtype = vdb ? DType::kF32 : keep_stored ? stored : v->source_dtype();
  if (keep_stored) {
    q.scl_slope = p.scale;
    q.scl_inter = p.offset;
  }
  const double f = std::ldexp(1.0, int(cmd.level));
  const bool rotated = sok::has_axes(p);
  for (int a3 = 0; a3 < 3; ++a3) {
    q.spacing[a3] = p.spacing[a3] * f;
    q.origin[a3] = p.origin[a3] + double(lo[a3]) * q.spacing[a3];
  }
  if (rotated) {  // the region's corner through the map; a level's voxels are f level-0 voxels
    for (int r = 0; r < 3; ++r) {
      q.origin[r] = p.origin[r];
      for (int c = 0; c < 3; ++c) q.origin[r] += p.axes[c * 3 + r] * f * double(lo[c]);
    }
    for (int k = 0; k < 9; ++k) q.axes[k] = p.axes[k] * f;
  }
  q.time_step = p.time_step;
  q.units = std::string(p.units, strnlen(p.units, sizeof p.units));
  if (vdb && p.empty_rule == uint8_t(sok::EmptyRule::kBand)) q.background = p.empty_fill;
  const uint64_t n = q.dims[0] * q.dims[1] * q.dims[2];
  std::vector<unsigned char> buf(size_t(n * dtype_size(stored)));
  q.fetch = [&](uint32_t t, void* dst) -> Status {
    const uint32_t tt = cmd.time ? t0 : t;
    SOKUDO_TRY(v->read_region(tt, cmd.level, lo, hi, buf.data()));
    if (q.dtype == stored && (keep_stored || (p.scale == 1.0 && p.offset == 0.0))) {
      std::memcpy(dst, buf.data(), buf.size());
      return Status::ok();
    }
    for (uint64_t i = 0; i < n; ++i) {
      store_from_double(q.dtype, dst, size_t(i), v->to_physical(load_as_double(stored, buf.data(), size_t(i))));
    }
    return Status::ok();
  };
  Status s = write_volume(q);
  if (!s.is_ok()) {
    print_error(s);
    return exit_code_for(s, s.code() == ErrorCode::kIo);
  }
  return kExitOk;
}

}  // namespace

int run_extract(const ExtractCommand& cmd) {
  signal(SIGXFSZ, SIG_IGN);
  auto a = Archive::open(cmd.archive);
  if (!a) {
    print_error(a.status());
    return exit_code_for(a.status(), false);
  }
  const bool mesh_out = cmd.output.ends_with(".ply") || cmd.output.ends_with(".obj");
  auto obj = (*a)->default_object(mesh_out ? uint32_t(sok::ObjectKind::kMesh) : uint32_t(sok::ObjectKind::kVolume),
                                  cmd.object);
  if (!obj) {
    print_error(obj.status());
    return exit_code_for(obj.status(), false);
  }
  if (mesh_out) return extract_mesh(**a, *obj, cmd);
  return extract_volume(**a, *obj, cmd);
}

}  // namespace sokudo
