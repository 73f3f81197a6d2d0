// The read floor of an input: every slab read through its VolumeReader with the slab depth the
// converter would use (chunk-aligned, chunk cache sized to the slab), nothing else done.
//   bench_read_floor INPUT [--dataset P] [--dims X,Y,Z --dtype T]   -> one JSON line
#include <sys/resource.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "formats/io/volume_reader.h"
#include "tools/peak_memory.h"

using namespace sokudo;

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: bench_read_floor INPUT [--dataset P] [--dims X,Y,Z --dtype T]\n");
    return 1;
  }
  ReaderOptions o;
  for (int i = 2; i + 1 < argc; i += 2) {
    const std::string k = argv[i], v = argv[i + 1];
    if (k == "--dataset")
      o.dataset = v;
    else if (k == "--dtype")
      o.raw_dtype = dtype_from_name(v);
    else if (k == "--dims") {
      std::array<uint64_t, 4> d{0, 0, 0, 1};
      std::sscanf(v.c_str(), "%lu,%lu,%lu", &d[0], &d[1], &d[2]);
      o.raw_dims = d;
    }
  }
  const auto t0 = std::chrono::steady_clock::now();
  auto r = open_volume({argv[1]}, o);
  if (!r) {
    std::fprintf(stderr, "%s\n", r.status().to_string().c_str());
    return 2;
  }
  auto& reader = **r;
  const auto& info = reader.info();
  uint64_t depth = std::max<uint64_t>(reader.preferred_slab_depth(), 32);
  depth = std::min<uint64_t>((depth + 31) / 32 * 32, 256);
  reader.set_slab_depth(depth);
  std::vector<unsigned char> buf(info.dims[0] * info.dims[1] * depth * dtype_size(info.dtype));
  uint64_t bytes = 0;
  for (uint32_t t = 0; t < info.timesteps; ++t)
    for (uint64_t z = 0; z < info.dims[2]; z += depth) {
      const uint64_t nz = std::min(depth, info.dims[2] - z);
      Status s = reader.read_slab(t, z, nz, buf.data());
      if (!s.is_ok()) {
        std::fprintf(stderr, "%s\n", s.to_string().c_str());
        return 2;
      }
      bytes += nz * info.dims[0] * info.dims[1] * dtype_size(info.dtype);
    }
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("{\"seconds\": %.4f, \"bytes\": %llu, \"slab_depth\": %llu, \"peak_rss_bytes\": %llu}\n", secs,
              (unsigned long long)bytes, (unsigned long long)depth, (unsigned long long)process_peak_rss_bytes());
  return 0;
}
