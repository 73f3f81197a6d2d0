// OpenVDB float and double grids as dense volumes (Museth, "VDB: High-resolution sparse
// volumes with dynamic topology", ACM TOG 32(3), 2013; Debian's libopenvdb 10).
//
// Grid choice: ReaderOptions::grid by name; otherwise the only float/double grid, else the
// first one (the file's order). Other value types (vectors, ints, bools, points) are refused.
// The volume is the grid's active voxel bounding box: dims = its extent, and index (i, j, k)
// of the volume is VDB index bbox.min + (i, j, k). Geometry needs a linear transform:
// spacing = voxelSize(), origin = world position of the corner of voxel bbox.min (VDB puts
// voxel centres at integer index coordinates, so the corner is at bbox.min - 0.5).
// The grid's background goes to VolumeInfo::background, so voxels equal to it (inactive
// space outside a level set's band, a fog volume's zero) become empty bricks; a level set's
// inside is the constant -background, which stores as constant bricks and reads back exactly.
//
// The grid is read whole on open, without OpenVDB's delayed loading: a leaf whose delayed load
// fails (a corrupt blosc or zip payload) is left with its value array where libopenvdb 10
// expects its file record, and destroying the tree then frees the array as that record (a
// fuzz find, tests/fuzz/vdb/crash-delayed-load-then-destroy.vdb); read on open, the failure is an
// exception from readGrid and the tree is freed cleanly. The conversion touches every leaf
// anyway, so the memory at the end is the same. read_slab() copies a sub-box with
// tools::copyToDense straight into the caller's slab (LayoutXYZ is x fastest, as the slab is).
//
// libopenvdb trusts the file's lengths, counts and masks; check_vdb_file
// (formats/io/vdb_file_check.cpp) walks the file first and refuses what its bytes cannot back.
// Without delayed loading libopenvdb reads every leaf buffer the way that walk does (it never
// seeks by the file's "file_delayed_load" metadata).
#include <openvdb/openvdb.h>
#include <openvdb/tools/Dense.h>

#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <memory>
#include <mutex>

#include "formats/io/vdb_file_check.h"
#include "formats/io/vdb_module.h"

namespace sokudo {

namespace {

void init_openvdb() {
  static std::once_flag once;
  std::call_once(once, [] { openvdb::initialize(); });
}

class VdbReader final : public VolumeReader {
 public:
  const VolumeInfo& info() const override { return info_; }
  const char* format_name() const override { return "vdb"; }
  uint64_t preferred_slab_depth() const override { return 32; }
  uint64_t bytes_read() const override { return bytes_read_; }

  Status read_slab(uint32_t t, uint64_t z0, uint64_t nz, void* dst) override {
    assert(t == 0 && z0 + nz <= info_.dims[2]);
    (void)t;
    const openvdb::Coord lo = bbox_.min().offsetBy(0, 0, int(z0));
    const openvdb::Coord hi(bbox_.max().x(), bbox_.max().y(), lo.z() + int(nz) - 1);
    const openvdb::CoordBBox sub(lo, hi);
    try {
      if (float_grid_) {
        openvdb::tools::Dense<float, openvdb::tools::LayoutXYZ> dense(sub, static_cast<float*>(dst));
        openvdb::tools::copyToDense(*float_grid_, dense);
      } else {
        openvdb::tools::Dense<double, openvdb::tools::LayoutXYZ> dense(sub, static_cast<double*>(dst));
        openvdb::tools::copyToDense(*double_grid_, dense);
      }
    } catch (const std::exception& e) {
      return error(ErrorCode::kFormat, path_ + ": grid '" + grid_name_ + "': reading z " + std::to_string(z0) + ".." +
                                           std::to_string(z0 + nz) + " failed: " + e.what());
    }
    bytes_read_ += nz * info_.dims[0] * info_.dims[1] * dtype_size(info_.dtype);
    return Status::ok();
  }

  std::string path_, grid_name_;
  openvdb::FloatGrid::Ptr float_grid_;
  openvdb::DoubleGrid::Ptr double_grid_;
  openvdb::CoordBBox bbox_;
  VolumeInfo info_;
  uint64_t bytes_read_ = 0;
};

bool is_scalar_float(const openvdb::GridBase& g) {
  return g.isType<openvdb::FloatGrid>() || g.isType<openvdb::DoubleGrid>();
}

// A rotated, flipped or sheared linear map is kept whole (VolumeInfo::axes) with the spacing its
// columns' lengths; a positive diagonal one stays axis-aligned with the voxel size.
void set_linear_map(const openvdb::math::Transform& xf, const openvdb::Vec3d& vs, VolumeInfo& info) {
  const openvdb::Vec3d o = xf.indexToWorld(openvdb::Vec3d(0.0));
  bool diagonal = true;
  for (int c = 0; c < 3; ++c) {
    openvdb::Vec3d e(0.0);
    e[c] = 1;
    const openvdb::Vec3d col = xf.indexToWorld(e) - o;
    for (int row = 0; row < 3; ++row) {
      info.axes[c * 3 + row] = col[row];
      diagonal = diagonal && (row == c ? col[row] > 0 : col[row] == 0);
    }
    info.spacing[c] = col.length();
  }
  if (diagonal) {
    info.axes = {};
    for (int a = 0; a < 3; ++a) info.spacing[a] = vs[a];
  }
}

Result<std::unique_ptr<VolumeReader>> open_vdb(const std::string& path, const ReaderOptions& options) {
  openvdb::io::File file(path);
  file.open(/*delayLoad=*/false);
  openvdb::GridPtrVecPtr grids = file.readAllGridMetadata();
  std::string all, floats;
  std::vector<std::string> float_names;
  for (const auto& g : *grids) {
    const std::string label = "'" + g->getName() + "' (" + g->valueType() + ")";
    all += (all.empty() ? "" : ", ") + label;
    if (is_scalar_float(*g)) float_names.push_back(g->getName());
  }
  if (all.empty()) all = "none";
  std::string name = options.grid;
  if (name.empty()) {
    if (float_names.empty()) {
      return error(ErrorCode::kUnsupported, path + ": no float or double grid to read; grids: " + all);
    }
    name = float_names.front();
  } else if (!file.hasGrid(name)) {
    return error(ErrorCode::kNotFound, path + ": no grid named '" + name + "'; grids: " + all);
  }
  // Refused by its metadata, before its tree is read: check_vdb_file walks only the trees of
  // float and double grids.
  for (const auto& g : *grids) {
    if (g->getName() == name && !is_scalar_float(*g)) {
      return error(ErrorCode::kUnsupported, path + ": grid '" + name + "' holds " + g->valueType() +
                                                " values; only float and double grids are read (grids: " + all + ")");
    }
  }
  openvdb::GridBase::Ptr base = file.readGrid(name);
  file.close();
  if (!is_scalar_float(*base)) {
    return error(ErrorCode::kUnsupported, path + ": grid '" + name + "' holds " + base->valueType() +
                                              " values; only float and double grids are read (grids: " + all + ")");
  }
  const openvdb::math::Transform& xf = base->transform();
  if (!xf.isLinear()) {
    return error(ErrorCode::kUnsupported, path + ": grid '" + name + "' has a non-linear (" + xf.mapType() +
                                              ") transform; only linear transforms are read");
  }
  auto r = std::make_unique<VdbReader>();
  r->path_ = path;
  r->grid_name_ = name;
  double background = 0;
  if (base->isType<openvdb::FloatGrid>()) {
    r->float_grid_ = openvdb::gridPtrCast<openvdb::FloatGrid>(base);
    r->bbox_ = r->float_grid_->evalActiveVoxelBoundingBox();
    background = r->float_grid_->background();
    r->info_.dtype = DType::kF32;
  } else {
    r->double_grid_ = openvdb::gridPtrCast<openvdb::DoubleGrid>(base);
    r->bbox_ = r->double_grid_->evalActiveVoxelBoundingBox();
    background = r->double_grid_->background();
    r->info_.dtype = DType::kF64;
  }
  if (r->bbox_.empty()) return error(ErrorCode::kFormat, path + ": grid '" + name + "' has no active voxels");
  VolumeInfo& info = r->info_;
  const openvdb::Coord dim = r->bbox_.dim();
  info.dims = {uint64_t(dim.x()), uint64_t(dim.y()), uint64_t(dim.z())};
  const openvdb::Vec3d vs = xf.voxelSize();
  const openvdb::Vec3d corner = xf.indexToWorld(r->bbox_.min().asVec3d() - openvdb::Vec3d(0.5));
  for (int a = 0; a < 3; ++a) {
    info.spacing[a] = vs[a];
    info.origin[a] = corner[a];
  }
  info.geometry_from = "OpenVDB transform";
  if (xf.isLinear()) set_linear_map(xf, vs, info);
  info.background = background;
  const openvdb::GridClass cls = base->getGridClass();
  info.description = "OpenVDB grid '" + name + "' (" + base->valueType() + ", " +
                     openvdb::GridBase::gridClassToString(cls) + "), active bbox " +
                     std::to_string(r->bbox_.min().x()) + "," + std::to_string(r->bbox_.min().y()) + "," +
                     std::to_string(r->bbox_.min().z()) + " .. " + std::to_string(r->bbox_.max().x()) + "," +
                     std::to_string(r->bbox_.max().y()) + "," + std::to_string(r->bbox_.max().z()) + ", background " +
                     std::to_string(background);
  if (float_names.size() > 1 && options.grid.empty()) {
    info.description += " (first of the float grids: ";
    for (size_t i = 0; i < float_names.size(); ++i) info.description += (i ? ", " : "") + float_names[i];
    info.description += ")";
  }
  return std::unique_ptr<VolumeReader>(std::move(r));
}

}  // namespace

Result<std::unique_ptr<VolumeReader>> vdb_module_open_volume(const PathList& paths, const ReaderOptions& options) {
  if (paths.size() != 1) return error(ErrorCode::kInvalidArgument, "OpenVDB input takes exactly one file");
  init_openvdb();
  struct stat st {};
  if (stat(paths[0].c_str(), &st) != 0) {
    return error(errno == ENOENT ? ErrorCode::kNotFound : ErrorCode::kIo,
                 paths[0] + ": cannot open: " + std::strerror(errno));
  }
  SOKUDO_TRY(check_vdb_file(paths[0], uint64_t(st.st_size)));
  try {
    return open_vdb(paths[0], options);
  } catch (const openvdb::IoError& e) {
    return error(ErrorCode::kFormat, paths[0] + ": cannot read as OpenVDB: " + e.what());
  } catch (const std::exception& e) {
    return error(ErrorCode::kFormat, paths[0] + ": cannot read as OpenVDB: " + e.what());
  }
}

}  // namespace sokudo
