// The HDF5 direct chunk path (formats/io/hdf5_chunks.h) against libhdf5's own H5Dread and against
// the arrays h5py wrote: every slab byte-identical on every filter combination the path decodes
// (deflate, shuffle, fletcher32), big-endian and 4D data, edge chunks, unallocated chunks with a
// fill value and a user block; archives byte-identical across the two paths and thread counts;
// damaged chunks refused naming the chunk; filters it cannot decode left to H5Dread, said so.
#include <gtest/gtest.h>

#include <cstdlib>
#include <cstring>

#include "formats/io/volume_reader.h"
#include "tests/support/test_support.h"

using namespace sokudo;
using sokudo::test::TempDir;

namespace {

// Opens `path` with SOKUDO_HDF5_READ set to `mode` ("" = the default choice).
std::unique_ptr<VolumeReader> open_with(const std::string& path, const char* mode) {
  if (*mode)
    setenv("SOKUDO_HDF5_READ", mode, 1);
  else
    unsetenv("SOKUDO_HDF5_READ");
  auto r = open_volume({path}, ReaderOptions{});
  unsetenv("SOKUDO_HDF5_READ");
  EXPECT_TRUE(r) << r.status().to_string();
  return r ? std::move(*r) : nullptr;
}

// Every time step in slabs of `depth` starting at z `first` (then from 0), as one buffer.
std::vector<unsigned char> read_all(VolumeReader& v, uint64_t depth, uint64_t first) {
  const auto& in = v.info();
  const size_t slice = size_t(in.dims[0] * in.dims[1] * dtype_size(in.dtype));
  std::vector<unsigned char> all(slice * in.dims[2] * in.timesteps, 0xcd);
  v.set_slab_depth(depth);
  for (uint32_t t = 0; t < in.timesteps; ++t) {
    unsigned char* base = all.data() + size_t(t) * in.dims[2] * slice;
    auto read = [&](uint64_t z0, uint64_t z1) {
      for (uint64_t z = z0; z < z1; z += depth) {
        const uint64_t nz = std::min(depth, z1 - z);
        EXPECT_TRUE(v.read_slab(t, z, nz, base + z * slice)) << "t " << t << " z " << z;
      }
    };
    read(first, in.dims[2]);
    read(0, first);
  }
  return all;
}

struct Case {
  const char* name;
  std::vector<std::string> args;
};

class Hdf5Direct : public ::testing::TestWithParam<Case> {};

TEST_P(Hdf5Direct, SlabsEqualH5DreadAndTheH5pyArray) {
  TempDir d;
  auto args = GetParam().args;
  args.insert(args.end(), {"--ref", d.file("ref.raw")});
  ASSERT_TRUE(test::write_hdf5(d.file("in.h5"), args));
  const auto ref = test::read_file(d.file("ref.raw"));
  auto direct = open_with(d.file("in.h5"), "");
  auto h5 = open_with(d.file("in.h5"), "h5dread");
  ASSERT_TRUE(direct && h5);
  EXPECT_NE(direct->info().description.find("chunks decoded in parallel"), std::string::npos)
      << direct->info().description;
  EXPECT_NE(h5->info().description.find("read with H5Dread (SOKUDO_HDF5_READ=h5dread)"), std::string::npos);
  const uint64_t depth = direct->preferred_slab_depth();
  for (auto [dep, first] : std::vector<std::pair<uint64_t, uint64_t>>{{depth, 0}, {7, 3}, {1, 0}}) {
    SCOPED_TRACE("depth " + std::to_string(dep) + " from z " + std::to_string(first));
    const auto a = read_all(*direct, dep, first), b = read_all(*h5, dep, first);
    EXPECT_TRUE(a == b) << "direct chunk reads differ from H5Dread";
    EXPECT_TRUE(a == ref) << "direct chunk reads differ from the array h5py wrote";
  }
}

INSTANTIATE_TEST_SUITE_P(
    Filters, Hdf5Direct,
    ::testing::Values(
        Case{"gzip_u16", {"--shape", "70,33,65", "--dtype", "u2", "--chunks", "16,32,32", "--gzip", "1"}},
        Case{"gzip_shuffle_i16",
             {"--shape", "40,50,130", "--dtype", "i2", "--chunks", "32,16,64", "--gzip", "6", "--shuffle"}},
        Case{"fletcher32_gzip_shuffle_f32",
             {"--shape", "33,20,21", "--dtype", "f4", "--chunks", "8,8,8", "--gzip", "1", "--shuffle", "--fletcher32"}},
        Case{"fletcher32_only_odd_bytes_u8",
             {"--shape", "9,7,5", "--dtype", "u1", "--chunks", "3,3,3", "--fletcher32"}},
        Case{"uncompressed_chunks_f64", {"--shape", "10,11,12", "--dtype", "f8", "--chunks", "4,5,6"}},
        Case{"big_endian_i32_gzip_shuffle",
             {"--shape", "12,13,14", "--dtype", ">i4", "--chunks", "5,5,5", "--gzip", "1", "--shuffle"}},
        Case{"four_d_big_endian_u16",
             {"--shape", "3,9,10,11", "--dtype", ">u2", "--chunks", "2,4,10,6", "--gzip", "1"}},
        Case{"unallocated_chunks_fill_value",
             {"--shape", "40,40,40", "--dtype", "i2", "--chunks", "16,16,16", "--gzip", "1", "--sparse", "--fill",
              "-7"}},
        Case{"unallocated_chunks_big_endian_fill",
             {"--shape", "20,20,20", "--dtype", ">f4", "--chunks", "8,8,8", "--sparse", "--fill", "2.5"}},
        Case{"user_block",
             {"--shape", "20,20,20", "--dtype", "u2", "--chunks", "8,8,8", "--gzip", "1", "--userblock", "512"}}),
    [](const auto& p) { return std::string(p.param.name); });

TEST(Hdf5Direct, ArchivesAreByteIdenticalAcrossReadPathsAndThreadCounts) {
  TempDir d;
  ASSERT_TRUE(test::write_hdf5(
      d.file("in.h5"), {"--shape", "96,100,130", "--dtype", "u2", "--chunks", "32,32,32", "--gzip", "1", "--shuffle"}));
  std::vector<std::vector<unsigned char>> archives;
  for (const char* mode : {"", "h5dread"})
    for (const char* threads : {"1", "2"}) {
      const std::string out = d.file(std::string("a") + mode + threads + ".sok");
      auto r = test::run_command(
          (*mode ? std::string("SOKUDO_HDF5_READ=") + mode + " " : std::string()) +
          test::shell_quote(test::sokudo_bin()) + " volume " + test::shell_quote(d.file("in.h5")) +
          " --store u8 --window 0:40000 --empty-below 100 --threads " + threads + " -q -o " + test::shell_quote(out));
      ASSERT_EQ(r.exit_code, 0) << r.err;
      archives.push_back(test::read_file(out));
    }
  for (size_t i = 1; i < archives.size(); ++i) EXPECT_TRUE(archives[i] == archives[0]) << "archive " << i << " differs";
}

TEST(Hdf5Direct, FiltersItCannotDecodeStayWithH5Dread) {
  TempDir d;
  ASSERT_TRUE(test::write_hdf5(d.file("in.h5"), {"--shape", "20,20,20", "--dtype", "u2", "--chunks", "8,8,8", "--szip",
                                                 "--ref", d.file("ref.raw")}));
  auto v = open_with(d.file("in.h5"), "");
  ASSERT_TRUE(v);
  EXPECT_NE(v->info().description.find("read with H5Dread (filter "), std::string::npos) << v->info().description;
  EXPECT_TRUE(read_all(*v, 8, 0) == test::read_file(d.file("ref.raw")));
}

// Bytes flipped inside a stored deflate chunk, or in its Fletcher-32 checksum: a clear error
// naming the file and the chunk, exit 2, nothing published.
TEST(Hdf5Direct, DamagedChunksAreRefusedNamingTheChunk) {
  for (const bool fletcher : {false, true}) {
    TempDir d;
    std::vector<std::string> args = {"--shape", "32,32,32", "--dtype",       "u2", "--chunks", "16,16,16",
                                     "--gzip",  "1",        "--print-chunk", "5"};
    if (fletcher) args.push_back("--fletcher32");
    args.insert(args.begin(), d.file("in.h5"));
    auto w = test::run_python("write_hdf5_volume.py", args);
    ASSERT_EQ(w.exit_code, 0) << w.err;
    const long offset = std::stol(w.out), size = std::stol(w.out.substr(w.out.find(' ')));
    auto bytes = test::read_file(d.file("in.h5"));
    ASSERT_LE(size_t(offset + size), bytes.size());
    // Chunk 5 of the 2x2x2 grid in storage order is (z 16, y 0, x 16). Flip a byte in the middle
    // of its deflate stream, or the last byte of its checksum.
    bytes[size_t(fletcher ? offset + size - 1 : offset + size / 2)] ^= 0x5a;
    test::write_file(d.file("bad.h5"), bytes.data(), bytes.size());
    auto r = test::run_sokudo({"volume", d.file("bad.h5"), "-q", "-o", d.file("a.sok")});
    EXPECT_EQ(r.exit_code, 2) << r.err;
    EXPECT_NE(r.err.find("bad.h5: dataset /exchange/data: the chunk at z 16, y 0, x 16"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(fletcher ? "fails its Fletcher-32 checksum" : "(a damaged file)"), std::string::npos) << r.err;
    EXPECT_FALSE(test::file_exists(d.file("a.sok")));
  }
}

}  // namespace
