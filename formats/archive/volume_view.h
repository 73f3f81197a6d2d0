// VolumeView: a volume object of an open Archive: its parameters, level records and brick
// directories (validated on open), brick decoding and region reads. MeshView
// (formats/archive/mesh_view.h) is its mesh counterpart.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "formats/archive/archive_reader.h"
#include "formats/archive/brick_directory.h"

namespace sokudo {

// A volume object inside an Archive. The Archive must outlive it.
class VolumeView {
 public:
  static Result<VolumeView> open(const Archive& archive, size_t object);

  const Archive& archive() const { return *archive_; }
  size_t object_index() const { return object_; }
  const sok::VolumeParams& params() const { return params_; }
  DType stored_dtype() const { return DType(params_.stored_dtype); }
  DType source_dtype() const { return DType(params_.source_dtype); }
  uint32_t timesteps() const { return params_.timesteps; }
  uint32_t levels() const { return params_.levels; }
  const sok::LevelRecord& level(uint32_t t, uint32_t l) const { return levels_[size_t(t) * params_.levels + l]; }
  // The brick directory of (t, l), dense or paged; a view into the mapped archive.
  BrickDirectory bricks(uint32_t t, uint32_t l) const;
  size_t brick_bytes() const { return sok::kBrickVoxels * dtype_size(stored_dtype()); }
  double to_physical(double stored) const { return stored * params_.scale + params_.offset; }

  // Decodes one brick (all 64x32x32 voxels, stored dtype) into dst of brick_bytes(). Empty
  // bricks read as empty_fill, constant ones as their value. Fails (kChecksum / kFormat) on a
  // payload that does not match its checksum or does not decode to exactly brick_bytes().
  Status decode_brick(uint32_t t, uint32_t level, uint64_t index, void* dst, bool verify_checksum = true) const;

  // Reads voxels [x0,x1) x [y0,y1) x [z0,z1) of a level into dst (stored dtype, x fastest).
  Status read_region(uint32_t t, uint32_t level, const uint64_t lo[3], const uint64_t hi[3], void* dst) const;

 private:
  const Archive* archive_ = nullptr;
  size_t object_ = 0;
  sok::VolumeParams params_{};
  std::vector<sok::LevelRecord> levels_;
};

// Fills n stored-type elements at dst with the stored representation of physical value v.
void fill_stored(DType stored, double scale, double offset, double physical, void* dst, size_t n);

}  // namespace sokudo
