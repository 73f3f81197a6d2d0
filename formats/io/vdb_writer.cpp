// OpenVDB writer for `sokudo extract`: one FloatGrid (DoubleGrid for f64 data) named
// "density", built from the dense volume with tools::copyFromDense (tolerance 0).
//
// Activity rule: voxels equal to the background (request.background, else 0) are inactive;
// when the background is non-zero, voxels equal to -background are inactive too, which is the
// level-set convention (outside +background, inside -background, both inactive). Inactive
// voxels keep their values, so reading the grid densely gives back exactly the extracted
// values; tools::prune (tolerance 0, lossless) then folds constant nodes into tiles.
// Geometry: index (i, j, k) = voxel (i, j, k) of the extract, transform = scale by spacing,
// translate so the centre of voxel (0,0,0) is at origin + spacing / 2 (see vdb_reader.cpp).
// Published atomically through a temporary file.
#include <algorithm>
#include <openvdb/openvdb.h>
#include <openvdb/tools/Activate.h>
#include <openvdb/tools/Dense.h>
#include <openvdb/tools/Prune.h>

#include <climits>
#include <mutex>
#include <vector>

#include "formats/archive/atomic_file.h"
#include "formats/io/vdb_module.h"

namespace sokudo {

namespace {

template <typename GridT>
Result<typename GridT::Ptr> build_grid(const VolumeWriteRequest& q, std::vector<typename GridT::ValueType>& values) {
  using V = typename GridT::ValueType;
  const V bg = V(q.background.value_or(0.0));
  auto grid = GridT::create(bg);
  const openvdb::CoordBBox box(openvdb::Coord(0, 0, 0),
                               openvdb::Coord(int(q.dims[0]) - 1, int(q.dims[1]) - 1, int(q.dims[2]) - 1));
  openvdb::tools::Dense<V, openvdb::tools::LayoutXYZ> dense(box, values.data());
  openvdb::tools::copyFromDense(dense, *grid, V(0));
  if (bg != V(0)) openvdb::tools::deactivate(*grid, V(-bg));
  openvdb::tools::prune(grid->tree());
  // OpenVDB maps row vectors (index * m): row c is the world step of index axis c, the last row
  // voxel 0's centre.
  const bool axes = std::any_of(q.axes.begin(), q.axes.end(), [](double a) { return a != 0; });
  openvdb::math::Mat4d m = openvdb::math::Mat4d::identity();
  double centre[3] = {q.origin[0], q.origin[1], q.origin[2]};
  for (int c = 0; c < 3; ++c)
    for (int r = 0; r < 3; ++r) {
      m(c, r) = axes ? q.axes[c * 3 + r] : (r == c ? q.spacing[r] : 0.0);
      centre[r] += 0.5 * m(c, r);
    }
  m.setTranslation(openvdb::Vec3d(centre[0], centre[1], centre[2]));
  grid->setTransform(openvdb::math::Transform::createLinearTransform(m));
  grid->setName("density");
  return grid;
}

template <typename GridT>
Status write_grid(const VolumeWriteRequest& q) {
  using V = typename GridT::ValueType;
  const uint64_t n = q.dims[0] * q.dims[1] * q.dims[2];
  std::vector<V> values(static_cast<size_t>(n));
  if (q.dtype == (sizeof(V) == 4 ? DType::kF32 : DType::kF64)) {
    SOKUDO_TRY(q.fetch(0, values.data()));
  } else {
    std::vector<unsigned char> buf(static_cast<size_t>(n * dtype_size(q.dtype)));
    SOKUDO_TRY(q.fetch(0, buf.data()));
    for (uint64_t i = 0; i < n; ++i) values[size_t(i)] = V(load_as_double(q.dtype, buf.data(), size_t(i)));
  }
  TemporaryFile tmp(temporary_name_for(q.path, ".vdb"));
  try {
    auto grid = build_grid<GridT>(q, values);
    if (!grid) return grid.status();
    std::vector<V>().swap(values);
    openvdb::io::File file(tmp.path());
    openvdb::GridCPtrVec grids;
    grids.push_back(grid.value());
    file.write(grids);
    file.close();
  } catch (const std::exception& e) {
    return error(ErrorCode::kIo, q.path + ": writing OpenVDB failed: " + e.what() + "; nothing published");
  }
  return tmp.publish(q.path);
}

}  // namespace

Status vdb_module_write_volume(const VolumeWriteRequest& q) {
  static std::once_flag once;
  std::call_once(once, [] { openvdb::initialize(); });
  for (int a = 0; a < 3; ++a) {
    if (q.dims[a] == 0 || q.dims[a] > uint64_t(INT_MAX)) {
      return error(ErrorCode::kOutOfRange,
                   q.path + ": extent " + std::to_string(q.dims[a]) + " does not fit OpenVDB coordinates");
    }
  }
  if (q.timesteps != 1) {
    return error(ErrorCode::kInvalidArgument,
                 q.path + ": an OpenVDB output holds one time step (choose one with --time)");
  }
  return q.dtype == DType::kF64 ? write_grid<openvdb::DoubleGrid>(q) : write_grid<openvdb::FloatGrid>(q);
}

}  // namespace sokudo
