// MeshView: a mesh object of an open Archive: its parts, pages and meshlets (validated on open)
// and page decoding. VolumeView (formats/archive/volume_view.h) is its volume counterpart; the
// records themselves are laid out in formats/archive/mesh_format.h.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "formats/archive/archive_reader.h"
#include "formats/archive/mesh_format.h"

namespace sokudo {

// A decoded page, with accessors that apply the page's decoding rules.
struct DecodedPage {
  const sok::MeshPageRecord* record = nullptr;
  sok::PositionFormat position_format{};
  sok::NormalFormat normal_format{};
  std::vector<unsigned char> bytes;
  void position(uint32_t vertex, float out[3]) const;
  void normal(uint32_t vertex, float out[3]) const;
  const uint8_t* indices() const { return bytes.data() + record->indices_offset; }
};

// A mesh object inside an Archive, every table validated on open: section strides and counts
// against MeshParams, parts / pages / meshlets ranges contiguous and in order, every meshlet's
// vertex and triangle range inside its page, counts within the limits, payload ranges inside the
// file and 4 KiB aligned. Payload checksums and local indices are checked by decode_page (and
// so by verify). The Archive must outlive it.
class MeshView {
 public:
  static Result<MeshView> open(const Archive& archive, size_t object);

  const Archive& archive() const { return *archive_; }
  size_t object_index() const { return object_; }
  const sok::MeshParams& params() const { return params_; }
  std::span<const sok::MeshPartRecord> parts() const { return parts_; }
  std::span<const sok::MeshPageRecord> pages() const { return pages_; }
  std::span<const sok::MeshletRecord> meshlets() const { return meshlets_; }
  std::string part_name(uint32_t part) const;

  // Decodes page `page` (checksum, codec, exact size) and checks every local index of its
  // meshlets against the meshlet's vertex count.
  Status decode_page(uint32_t page, DecodedPage& out, bool verify_checksum = true) const;

 private:
  const Archive* archive_ = nullptr;
  size_t object_ = 0;
  sok::MeshParams params_{};
  std::span<const sok::MeshPartRecord> parts_;
  std::span<const sok::MeshPageRecord> pages_;
  std::span<const sok::MeshletRecord> meshlets_;
};

}  // namespace sokudo
