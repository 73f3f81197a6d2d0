// The HDF5 floor as libhdf5 itself reads: every chunk layer of a 3D dataset (z, y, x) read with
// one H5Dread into a buffer of that layer, the chunk cache sized to hold a whole layer of chunks
// (H5Pset_chunk_cache with a prime slot count above the layer's chunk count), nothing else done.
// No sokudo code is involved: this is what a user's own HDF5 program needs to read the data.
//   bench_h5dread FILE.h5 [DATASET]   -> one JSON line {"seconds", "bytes", "chunk_layer"}
#include <hdf5.h>

#include <chrono>
#include <cstdio>
#include <vector>

namespace {

unsigned long next_prime(unsigned long n) {
  for (;; ++n) {
    bool prime = n > 1;
    for (unsigned long d = 2; d * d <= n && prime; ++d) prime = n % d != 0;
    if (prime) return n;
  }
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: bench_h5dread FILE.h5 [DATASET (default /exchange/data)]\n");
    return 1;
  }
  const char* name = argc > 2 ? argv[2] : "/exchange/data";
  const auto t0 = std::chrono::steady_clock::now();
  const hid_t file = H5Fopen(argv[1], H5F_ACC_RDONLY, H5P_DEFAULT);
  if (file < 0) return 2;
  hid_t dset = H5Dopen2(file, name, H5P_DEFAULT);
  if (dset < 0) return 2;
  const hid_t space = H5Dget_space(dset);
  hsize_t dims[3] = {}, chunk[3] = {1, 1, 1};
  if (H5Sget_simple_extent_ndims(space) != 3) return 2;
  H5Sget_simple_extent_dims(space, dims, nullptr);
  const hid_t dcpl = H5Dget_create_plist(dset);
  if (H5Pget_layout(dcpl) == H5D_CHUNKED) H5Pget_chunk(dcpl, 3, chunk);
  const hid_t type = H5Dget_type(dset);
  const hid_t mem = H5Tget_native_type(type, H5T_DIR_ASCEND);
  const size_t es = H5Tget_size(mem);
  // A cache that holds one layer of chunks: the dataset reopened with it.
  const hsize_t per_layer = ((dims[1] + chunk[1] - 1) / chunk[1]) * ((dims[2] + chunk[2] - 1) / chunk[2]);
  const size_t cache_bytes = size_t(per_layer * chunk[0] * chunk[1] * chunk[2] * es);
  const hid_t dapl = H5Pcreate(H5P_DATASET_ACCESS);
  H5Pset_chunk_cache(dapl, next_prime(10 * per_layer + 521), cache_bytes, 1.0);
  H5Dclose(dset);
  dset = H5Dopen2(file, name, dapl);
  const hsize_t depth = chunk[0];
  std::vector<unsigned char> buf(size_t(depth * dims[1] * dims[2] * es));
  unsigned long long bytes = 0;
  for (hsize_t z = 0; z < dims[0]; z += depth) {
    const hsize_t nz = depth < dims[0] - z ? depth : dims[0] - z;
    hsize_t start[3] = {z, 0, 0}, count[3] = {nz, dims[1], dims[2]};
    const hid_t fs = H5Dget_space(dset), ms = H5Screate_simple(3, count, nullptr);
    H5Sselect_hyperslab(fs, H5S_SELECT_SET, start, nullptr, count, nullptr);
    if (H5Dread(dset, mem, ms, fs, H5P_DEFAULT, buf.data()) < 0) return 2;
    H5Sclose(ms);
    H5Sclose(fs);
    bytes += nz * dims[1] * dims[2] * es;
  }
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("{\"seconds\": %.4f, \"bytes\": %llu, \"chunk_layer\": %llu}\n", secs, bytes, (unsigned long long)depth);
  H5Tclose(mem);
  H5Tclose(type);
  H5Pclose(dapl);
  H5Pclose(dcpl);
  H5Sclose(space);
  H5Dclose(dset);
  H5Fclose(file);
  return 0;
}
