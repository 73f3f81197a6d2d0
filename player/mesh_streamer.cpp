#include "player/mesh_streamer.h"
#include "formats/archive/mesh_view.h"

namespace sokudo {

MeshPageStreamer::MeshPageStreamer(const MeshView& mesh, int threads)
    : mesh_(mesh), queue_(threads, [this](const uint32_t& page) { return decode(page); }) {}

MeshPageStreamer::~MeshPageStreamer() = default;

StreamedPage MeshPageStreamer::decode(uint32_t page) {
  StreamedPage out;
  out.page = page;
  DecodedPage d;
  Status st = mesh_.decode_page(page, d);
  if (st) {
    out.bytes = std::move(d.bytes);
    bytes_ += mesh_.pages()[page].stored_size;
  } else {
    out.failed = true;
    out.error = st.to_string();
  }
  return out;
}

}  // namespace sokudo
