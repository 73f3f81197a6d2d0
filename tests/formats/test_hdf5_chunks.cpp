// The HDF5 direct chunk path (formats/io/hdf5_chunks.h) against libhdf5's own H5Dread and against
// the arrays h5py wrote: every slab byte-identical on every filter combination the path decodes
// (deflate, shuffle, fletcher32; lz4 and bitshuffle through Debian's plugins, which libhdf5
// reads them with; zstd, for which Debian has no plugin, against the array alone), big-endian
// and 4D data, edge chunks, unallocated chunks with a fill value and a user block; archives
// byte-identical across the two paths and thread counts; damaged chunks refused naming the
// chunk; filters it cannot decode left to H5Dread, said so.
#include <gtest/gtest.h>

#include <cstdlib>
#include <cstring>

#include "formats/io/hdf5_filters.h"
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

// Writes `name` with h5py (args of write_hdf5_volume.py), opens it on the default path, and
// expects its description to say `says` and every slab (depth 8 from z 0, depth 5 from z 2) to
// equal the written array. Returns the reader, or null after a failed expectation.
std::unique_ptr<VolumeReader> expect_exact(const TempDir& d, const std::string& name, std::vector<std::string> args,
                                           const std::string& says) {
  const std::string ref = d.file(name + ".raw");
  args.insert(args.end(), {"--ref", ref});
  EXPECT_TRUE(test::write_hdf5(d.file(name), args));
  auto v = open_with(d.file(name), "");
  if (!v) return nullptr;
  EXPECT_NE(v->info().description.find(says), std::string::npos) << v->info().description;
  for (auto [dep, first] : std::vector<std::pair<uint64_t, uint64_t>>{{8, 0}, {5, 2}})
    EXPECT_TRUE(read_all(*v, dep, first) == test::read_file(ref)) << name << " depth " << dep;
  return v;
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
             {"--shape", "20,20,20", "--dtype", "u2", "--chunks", "8,8,8", "--gzip", "1", "--userblock", "512"}},
        // Plugin filters, written and read back by libhdf5 through Debian's plugins.
        Case{"lz4_u16", {"--shape", "37,29,31", "--dtype", "u2", "--chunks", "16,16,16", "--lz4"}},
        Case{"lz4_many_blocks_i32",
             {"--shape", "20,30,40", "--dtype", "i4", "--chunks", "10,10,10", "--lz4", "--lz4-block", "1000"}},
        Case{"lz4_shuffle_fletcher32_f32",
             {"--shape", "17,18,19", "--dtype", "f4", "--chunks", "8,8,8", "--lz4", "--shuffle", "--fletcher32"}},
        // 9x17x33 = 5049 elements: one default block of 4096, then 952, then one raw element.
        Case{"bitshuffle_lz4_u16_blocks_and_leftover",
             {"--shape", "20,40,70", "--dtype", "u2", "--chunks", "9,17,33", "--bitshuffle", "lz4"}},
        Case{"bitshuffle_lz4_u8_block_64",
             {"--shape", "25,23,21", "--dtype", "u1", "--chunks", "10,10,11", "--bitshuffle", "lz4",
              "--bitshuffle-block", "64"}},
        Case{"bitshuffle_uncompressed_f32",
             {"--shape", "11,12,13", "--dtype", "f4", "--chunks", "5,7,9", "--bitshuffle", "none"}},
        Case{"bitshuffle_lz4_big_endian_i32",
             {"--shape", "12,13,14", "--dtype", ">i4", "--chunks", "5,6,7", "--bitshuffle", "lz4"}},
        Case{"bitshuffle_lz4_f64_four_d",
             {"--shape", "3,9,10,11", "--dtype", "f8", "--chunks", "2,4,10,6", "--bitshuffle", "lz4"}},
        Case{"bitshuffle_lz4_unallocated_fill",
             {"--shape", "30,30,30", "--dtype", "u2", "--chunks", "16,16,16", "--bitshuffle", "lz4", "--sparse",
              "--fill", "9"}}),
    [](const auto& p) { return std::string(p.param.name); });

// Debian has no zstd plugin: libhdf5 cannot read these chunks at all, the direct path reads them
// exactly (each chunk one frame from numcodecs' Zstd), and H5Dread, asked for, is a clear refusal.
TEST(Hdf5Direct, ZstdChunksDecodeWithoutAPluginAndH5DreadRefusesThem) {
  TempDir d;
  ASSERT_TRUE(expect_exact(d, "in.h5", {"--shape", "19,21,23", "--dtype", "i2", "--chunks", "8,8,8", "--zstd", "3"},
                           "zstd; chunks decoded in parallel (libhdf5 itself lacks a plugin"));
  setenv("SOKUDO_HDF5_READ", "h5dread", 1);
  auto h5 = open_volume({d.file("in.h5")}, ReaderOptions{});
  unsetenv("SOKUDO_HDF5_READ");
  ASSERT_FALSE(h5);
  EXPECT_NE(h5.status().to_string().find("is compressed with zstd, which this HDF5 library cannot decode"),
            std::string::npos)
      << h5.status().to_string();
}

// The 8x8 bit transpose and the block inverse, against their definitions bit by bit.
TEST(Hdf5Filters, BitTransposeAndBitunshuffleMatchTheirDefinitions) {
  uint64_t x = 0x0123456789abcdefull;
  for (int round = 0; round < 200; ++round) {
    x = x * 6364136223846793005ull + 1442695040888963407ull;
    const uint64_t y = transpose_bits_8x8(x);
    for (int r = 0; r < 8; ++r)
      for (int c = 0; c < 8; ++c) ASSERT_EQ((y >> (8 * c + r)) & 1, (x >> (8 * r + c)) & 1) << r << "," << c;
  }
  for (size_t es : {1, 2, 4, 8}) {
    const size_t count = 24;
    std::vector<unsigned char> elems(count * es), shuffled(count * es, 0), back(count * es);
    for (size_t i = 0; i < elems.size(); ++i) elems[i] = uint8_t(i * 37 + es);
    // Bit b of byte j of element e goes to bit row 8j + b (count / 8 bytes each), bit e.
    for (size_t e = 0; e < count; ++e)
      for (size_t j = 0; j < es; ++j)
        for (size_t b = 0; b < 8; ++b)
          if (elems[e * es + j] >> b & 1) shuffled[(8 * j + b) * (count / 8) + e / 8] |= uint8_t(1u << (e % 8));
    bitunshuffle_block(shuffled.data(), back.data(), count, es);
    EXPECT_EQ(back, elems) << "element size " << es;
  }
}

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
  EXPECT_TRUE(expect_exact(d, "in.h5", {"--shape", "20,20,20", "--dtype", "u2", "--chunks", "8,8,8", "--szip"},
                           "read with H5Dread (filter "));
  // A Fletcher-32 checksum taken before deflate sits inside the deflate stream: libhdf5 sizes
  // that stage, so the dataset stays with H5Dread and reads exactly.
  EXPECT_TRUE(expect_exact(d, "f.h5",
                           {"--shape", "20,20,20", "--dtype", "u2", "--chunks", "8,8,8", "--fletcher32-first"},
                           "read with H5Dread (fletcher32 is applied before another filter)"));
}

// Bytes flipped inside a stored chunk: in a deflate stream, a Fletcher-32 checksum, the first
// block length of an LZ4 or bitshuffle-LZ4 chunk, a zstd frame's magic number. A clear error
// naming the file, the chunk and the cause, exit 2, nothing published.
TEST(Hdf5Direct, DamagedChunksAreRefusedNamingTheChunk) {
  struct Damage {
    std::vector<std::string> filter;
    long at;  // from the chunk's start; -1: its middle, -2: its last byte
    const char* says;
  };
  const std::vector<Damage> cases = {
      {{"--gzip", "1"}, -1, "(a damaged file)"},
      {{"--gzip", "1", "--fletcher32"}, -2, "fails its Fletcher-32 checksum"},
      {{"--lz4"}, 12, "has an LZ4 block longer than the chunk"},
      {{"--bitshuffle", "lz4"}, 12, "has a bitshuffle block longer than the chunk"},
      {{"--zstd", "1"}, 0, "does not decompress (zstd) to its 8192 bytes"},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.filter[0]);
    TempDir d;
    std::vector<std::string> args = {d.file("in.h5"), "--shape",  "32,32,32",      "--dtype", "u2",
                                     "--chunks",      "16,16,16", "--print-chunk", "5"};
    args.insert(args.end(), c.filter.begin(), c.filter.end());
    auto w = test::run_python("write_hdf5_volume.py", args);
    ASSERT_EQ(w.exit_code, 0) << w.err;
    const long offset = std::stol(w.out), size = std::stol(w.out.substr(w.out.find(' ')));
    auto bytes = test::read_file(d.file("in.h5"));
    ASSERT_LE(size_t(offset + size), bytes.size());
    // Chunk 5 of the 2x2x2 grid in storage order is (z 16, y 0, x 16).
    bytes[size_t(offset + (c.at == -1 ? size / 2 : c.at == -2 ? size - 1 : c.at))] ^= 0x5a;
    test::write_file(d.file("bad.h5"), bytes.data(), bytes.size());
    auto r = test::run_sokudo({"volume", d.file("bad.h5"), "-q", "-o", d.file("a.sok")});
    EXPECT_EQ(r.exit_code, 2) << r.err;
    EXPECT_NE(r.err.find("bad.h5: dataset /exchange/data: the chunk at z 16, y 0, x 16"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(c.says), std::string::npos) << r.err;
    EXPECT_FALSE(test::file_exists(d.file("a.sok")));
  }
}

}  // namespace
