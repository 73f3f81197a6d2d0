// The raw reader on sparse files (formats/io/raw_reader.cpp): box_is_zero is sound (a box it names
// zero holds only zero bytes, also where a box's rows run from a hole into data and the reader
// remembers the hole it found last), it names the boxes in holes where the file system has holes,
// and read_box returns the file's bytes for any column range, walked in the converter's order and
// in others.
#include <gtest/gtest.h>

#include <fcntl.h>
#include <unistd.h>

#include <cstring>
#include <vector>

#include "formats/io/volume_reader.h"
#include "tests/support/test_support.h"

using namespace sokudo;
using sokudo::test::TempDir;

namespace {

constexpr uint64_t kX = 8192, kY = 4, kZ = 2;  // u8: rows of two 4 KiB blocks, 64 KiB in all

struct Voxel {
  uint64_t x, y, z;
  uint8_t value;
};

// A file of kX x kY x kZ bytes, zero (holes) but for `voxels`; returns its bytes.
std::vector<uint8_t> write_sparse(const std::string& path, const std::vector<Voxel>& voxels) {
  std::vector<uint8_t> v(kX * kY * kZ, 0);
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  EXPECT_GE(fd, 0);
  EXPECT_EQ(::ftruncate(fd, off_t(v.size())), 0);
  for (const Voxel& p : voxels) {
    const uint64_t at = (p.z * kY + p.y) * kX + p.x;
    v[at] = p.value;
    EXPECT_EQ(::pwrite(fd, &p.value, 1, off_t(at)), 1);
  }
  ::close(fd);
  return v;
}

std::unique_ptr<VolumeReader> open_raw(const std::string& path) {
  ReaderOptions o;
  o.raw_dims = std::array<uint64_t, 4>{kX, kY, kZ, 1};
  o.raw_dtype = DType::kU8;
  auto r = open_volume({path}, o);
  EXPECT_TRUE(r) << r.status().to_string();
  return r ? std::move(*r) : nullptr;
}

bool box_holds_only_zero(const std::vector<uint8_t>& v, uint64_t z0, uint64_t nz, uint64_t y0, uint64_t ny, uint64_t x0,
                         uint64_t nx) {
  for (uint64_t z = z0; z < z0 + nz; ++z)
    for (uint64_t y = y0; y < y0 + ny; ++y)
      for (uint64_t x = x0; x < x0 + nx; ++x)
        if (v[(z * kY + y) * kX + x]) return false;
  return true;
}

}  // namespace

// Row 0 of columns [4000, 6000) lies in the hole that ends at the block holding (5000, 1, 0); the
// box of rows 0 and 1 runs from that hole into the data and must not be named zero.
TEST(RawHoles, BoxesRunningFromAHoleIntoDataAreNotZero) {
  TempDir d;
  const auto v = write_sparse(d.file("a.raw"), {{5000, 1, 0, 9}, {100, 3, 1, 4}});
  auto r = open_raw(d.file("a.raw"));
  ASSERT_TRUE(r);
  EXPECT_TRUE(r->reads_boxes());
  (void)r->box_is_zero(0, 0, 1, 0, 1, 4000, 2000);  // remembers the hole it lies in
  EXPECT_FALSE(r->box_is_zero(0, 0, 1, 0, 2, 4000, 2000));
  EXPECT_FALSE(r->box_is_zero(0, 0, 2, 0, 4, 0, kX));
  std::vector<uint8_t> box(2000 * 2);
  ASSERT_TRUE(r->read_box(0, 0, 1, 0, 2, 4000, 2000, box.data()).is_ok());
  EXPECT_EQ(box[2000 + 1000], 9);
}

// Boxes of every size walked x fastest (the converter's order within a band) and backwards: each
// one named zero holds only zero bytes, read_box gives the file's bytes, and where the file
// system keeps holes the boxes far from the data are named zero.
TEST(RawHoles, BoxIsZeroIsSoundAndReadBoxMatchesTheFileInAnyOrder) {
  TempDir d;
  const auto v = write_sparse(d.file("a.raw"), {{5000, 1, 0, 9}, {100, 3, 1, 4}, {8191, 0, 1, 2}});
  const int fd = ::open(d.file("a.raw").c_str(), O_RDONLY);
  ASSERT_GE(fd, 0);
  const bool has_holes = ::lseek(fd, 0, SEEK_DATA) > 0;
  ::close(fd);
  for (const uint64_t nx : {uint64_t(1000), uint64_t(2000), uint64_t(3000), kX})
    for (const uint64_t ny : {uint64_t(1), uint64_t(2), kY})
      for (const bool backwards : {false, true}) {
        SCOPED_TRACE(std::to_string(nx) + " x " + std::to_string(ny) + (backwards ? " backwards" : ""));
        auto r = open_raw(d.file("a.raw"));
        ASSERT_TRUE(r);
        uint64_t named_zero = 0;
        std::vector<uint8_t> box(nx * ny);
        const uint64_t cols = (kX + nx - 1) / nx, rows = (kY + ny - 1) / ny, n = kZ * rows * cols;
        for (uint64_t k = 0; k < n; ++k) {
          const uint64_t i = backwards ? n - 1 - k : k;
          const uint64_t z = i / (rows * cols), y0 = i / cols % rows * ny, x0 = i % cols * nx;
          const uint64_t h = std::min(ny, kY - y0), w = std::min(nx, kX - x0);
          if (r->box_is_zero(0, z, 1, y0, h, x0, w)) {
            ++named_zero;
            EXPECT_TRUE(box_holds_only_zero(v, z, 1, y0, h, x0, w)) << "box " << x0 << "," << y0 << "," << z;
          }
          ASSERT_TRUE(r->read_box(0, z, 1, y0, h, x0, w, box.data()).is_ok());
          for (uint64_t y = 0; y < h; ++y)
            ASSERT_EQ(std::memcmp(box.data() + y * w, v.data() + (z * kY + y0 + y) * kX + x0, w), 0)
                << "box " << x0 << "," << y0 << "," << z << " row " << y;
        }
        if (has_holes && ny == 1 && nx <= 2000) {
          EXPECT_GT(named_zero, 0u) << "boxes in holes are found";
        }
      }
}
