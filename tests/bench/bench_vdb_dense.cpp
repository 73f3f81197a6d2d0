// The OpenVDB peer for a dense volume, set up as a user would at OpenVDB's best: load the raw
// u16 volume as floats (VDB has no 16-bit grid; float is what its tools use), tools::copyFromDense
// into a FloatGrid with background 0 and a tolerance (voxels within it of the background stay
// inactive: with the converter's --empty-below V, tolerance V keeps the same content voxels
// sokudo keeps), and write it with the library's default compression (blosc with active-mask
// compression in Debian's libopenvdb 10). Reports time, peak memory and the active voxel count.
// This is what a user without sokudo does to get a sparse, compressed volume.
//   bench_vdb_dense IN.raw X Y Z OUT.vdb [TOLERANCE]   -> one JSON line
#include <openvdb/openvdb.h>
#include <openvdb/tools/Dense.h>

#include <sys/resource.h>

#include <chrono>
#include <cstdio>
#include <vector>
#include "tools/peak_memory.h"

int main(int argc, char** argv) {
  if (argc != 6 && argc != 7) {
    std::fprintf(stderr, "usage: bench_vdb_dense IN.raw X Y Z OUT.vdb [TOLERANCE]\n");
    return 1;
  }
  const int X = std::atoi(argv[2]), Y = std::atoi(argv[3]), Z = std::atoi(argv[4]);
  const auto t0 = std::chrono::steady_clock::now();
  openvdb::initialize();
  // Dense<float, LayoutXYZ> is x-major (z fastest); our file is z-major (x fastest), so map the
  // file's x,y,z onto the dense grid's z,y,x. The copy cost is the same.
  openvdb::CoordBBox box(openvdb::Coord(0, 0, 0), openvdb::Coord(Z - 1, Y - 1, X - 1));
  openvdb::tools::Dense<float, openvdb::tools::LayoutXYZ> dense(box, 0.f);
  FILE* f = std::fopen(argv[1], "rb");
  if (!f) return 2;
  std::vector<uint16_t> row(static_cast<size_t>(X));
  float* d = dense.data();
  for (size_t i = 0; i < size_t(Y) * size_t(Z); ++i) {
    if (std::fread(row.data(), 2, row.size(), f) != row.size()) return 2;
    for (int x = 0; x < X; ++x) d[i * size_t(X) + size_t(x)] = float(row[size_t(x)]);
  }
  std::fclose(f);
  const auto t1 = std::chrono::steady_clock::now();
  auto grid = openvdb::FloatGrid::create(0.f);
  const float tolerance = argc == 7 ? float(std::atof(argv[6])) : 0.f;
  openvdb::tools::copyFromDense(dense, *grid, tolerance);
  grid->setName("density");
  openvdb::io::File out(argv[5]);
  out.write({grid});  // the default compression: no setCompression call
  out.close();
  const auto t2 = std::chrono::steady_clock::now();
  std::printf(
      "{\"seconds\": %.4f, \"load_seconds\": %.4f, \"convert_write_seconds\": %.4f, \"peak_rss_bytes\": %llu, "
      "\"active_voxels\": %llu, \"compression\": \"%s\"}\n",
      std::chrono::duration<double>(t2 - t0).count(), std::chrono::duration<double>(t1 - t0).count(),
      std::chrono::duration<double>(t2 - t1).count(), (unsigned long long)process_peak_rss_bytes(),
      (unsigned long long)grid->activeVoxelCount(), openvdb::io::compressionToString(out.compression()).c_str());
  return 0;
}
