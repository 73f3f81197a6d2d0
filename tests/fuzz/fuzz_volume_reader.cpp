// Fuzz target template for the volume input readers that parse a file themselves (NIfTI-1/2,
// TIFF through libtiff, HDF5 through the HDF5 library, OpenVDB): the input is written to a file
// with the format's extension and opened through open_volume with the format forced, the way
// `sokudo volume --format NAME` does; a reader that accepts it then reads a few bounded slabs.
// Compiled once per format with SOKUDO_FUZZ_FORMAT / SOKUDO_FUZZ_SUFFIX (tests/fuzz/CMakeLists.txt).
//
// With SOKUDO_FUZZ_STACK the input is a stack of files: the first byte k (1..4 files), then
// u32 lengths of the first k-1 files, then the files' bytes (the last one takes the rest), so
// missing and mismatched slices of a TIFF stack are reached.
#include <algorithm>
#include <cstring>
#include <vector>

#include "formats/io/volume_reader.h"
#include "tests/fuzz/fuzz_support.h"

using namespace sokudo;

namespace {

std::vector<std::string> write_inputs(const uint8_t* data, size_t size) {
#ifdef SOKUDO_FUZZ_STACK
  if (size < 1) return {};
  const size_t k = 1 + data[0] % 4;
  size_t pos = 1 + 4 * (k - 1);
  if (pos > size) return {};
  std::vector<std::string> paths;
  for (size_t i = 0; i < k; ++i) {
    size_t n = size - pos;
    if (i + 1 < k) {
      uint32_t len;
      std::memcpy(&len, data + 1 + 4 * i, 4);
      n = std::min<size_t>(n, len);
    }
    paths.push_back(
        fuzz::write_scratch_n(int(i), data + pos, n, std::string(".") + std::to_string(i) + SOKUDO_FUZZ_SUFFIX));
    pos += n;
  }
  return paths;
#else
  return {fuzz::write_scratch(data, size, SOKUDO_FUZZ_SUFFIX)};
#endif
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto paths = write_inputs(data, size);
  if (paths.empty()) return 0;
  ReaderOptions o;
  o.format = SOKUDO_FUZZ_FORMAT;
  auto r = open_volume(paths, o);
  if (!r) return 0;
  VolumeReader& reader = **r;
  const VolumeInfo& info = reader.info();
  if (info.dims[0] == 0 || info.dims[1] == 0 || info.dims[2] == 0 || info.timesteps == 0) {
    __builtin_trap();  // a reader must refuse an empty volume, not hand it on
  }
  auto slice = checked_volume_bytes(info.dims, 1, dtype_size(info.dtype), "fuzz");
  if (!slice || *slice > (4u << 20)) return 0;  // valid but too large to read here
  const uint64_t nz = std::min<uint64_t>({info.dims[2], std::max<uint64_t>(1, (4u << 20) / *slice), 64});
  reader.set_slab_depth(nz);
  static std::vector<unsigned char> buf;
  buf.resize(size_t(*slice * nz));
  (void)reader.read_slab(0, 0, nz, buf.data());
  (void)reader.read_slab(info.timesteps - 1, info.dims[2] - 1, 1, buf.data());
  return 0;
}
