// Fuzz target: the raw reader's header — the dims, element type, byte order and offset that
// describe a raw file, checked against the file (open_raw_volume), then bounded slab reads.
//
// Input: 13 bytes of description, then the file:
//   u16 x, y, z, t (little-endian); u8 shift (dims x, y, z are shifted left by shift & 63, so
//   absurd and overflowing sizes occur); u8 dtype (any value, valid or not); u8 flags (bit 0:
//   big-endian); u16 header offset.
#include <algorithm>
#include <cstring>
#include <vector>

#include "formats/io/volume_readers_builtin.h"
#include "tests/fuzz/fuzz_support.h"

using namespace sokudo;

namespace {
uint16_t u16(const uint8_t* p) { return uint16_t(p[0] | (p[1] << 8)); }
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 13) return 0;
  const unsigned shift = data[8] & 63;
  ReaderOptions o;
  std::array<uint64_t, 4> dims{u16(data), u16(data + 2), u16(data + 4), u16(data + 6)};
  for (int a = 0; a < 3; ++a) dims[a] = shift < 48 ? dims[a] << shift : dims[a] * 0xffffffffffffull;
  o.raw_dims = dims;
  o.raw_dtype = DType(data[9]);
  if (!dtype_valid(data[9])) o.raw_dtype = DType(1 + data[9] % 11);  // the CLI only passes valid types
  o.raw_big_endian = data[10] & 1;
  o.raw_offset = u16(data + 11);
  const std::string path = fuzz::write_scratch(data + 13, size - 13, ".raw");
  auto r = open_raw_volume({path}, o);
  if (!r) return 0;
  VolumeReader& reader = **r;
  const VolumeInfo& info = reader.info();
  const size_t es = dtype_size(info.dtype);
  const uint64_t slice = info.dims[0] * info.dims[1] * es;  // fits: the file holds the volume
  if (slice == 0 || slice > (1u << 20)) return 0;
  const uint64_t nz = std::min<uint64_t>(info.dims[2], std::max<uint64_t>(1, (1u << 20) / slice));
  static std::vector<unsigned char> buf;
  buf.resize(size_t(slice * nz));
  for (uint32_t t : {0u, info.timesteps - 1}) {
    (void)reader.read_slab(t, 0, nz, buf.data());
    (void)reader.read_slab(t, info.dims[2] - 1, 1, buf.data());
  }
  return 0;
}
