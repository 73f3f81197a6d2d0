// Numerical stress tests of the ray marcher, through sokudo-play --headless on lavapipe, against
// analytic values and numpy references (tests/scripts/numerics_reference.py):
//  - compositing: opacity correction keeps a homogeneous medium within one grey level of the
//    analytic transmittance for every step from 1/16 to 4 voxels;
//  - a 60000 x 60000 x 32 volume with a few stored bricks 30000 voxels from the origin: MIP
//    pixels exact inside and outside each box, no cracks between bricks;
//  - the same volume seen obliquely: a plate across brick borders shows no crack;
//  - rays 60000 voxels long: samples on voxel centres, nothing skipped;
//  - spacing from 1e-6 to 1e6: recorded, extracted, and without effect on the pixels.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include "formats/archive/archive_writer.h"
#include "formats/archive/brick_codec.h"
#include "formats/archive/checksum.h"
#include "formats/io/volume_reader.h"
#include "tests/player/player_test_env.h"
#include "tests/support/test_support.h"
#include "tools/volume_engine.h"

using namespace sokudo;
using sokudo::test::play;
using sokudo::test::RunResult;
using sokudo::test::TempDir;

namespace {

RunResult reference(const std::vector<std::string>& args) { return test::run_python("numerics_reference.py", args); }

std::string fmt(double v) {
  char b[64];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}

// A u8 volume of one value everywhere but voxel (0,0,0), which holds `corner` (so the value
// range is not a single point), converted losslessly.
std::string constant_archive(const TempDir& d, int x, int y, int z, uint8_t value, uint8_t corner) {
  std::vector<uint8_t> v(size_t(x) * y * z, value);
  v[0] = corner;
  test::write_file(d.file("c.raw"), v.data(), v.size());
  auto r = test::run_sokudo({"volume", d.file("c.raw"), "--dims",
                             std::to_string(x) + "," + std::to_string(y) + "," + std::to_string(z), "--dtype", "u8",
                             "-o", d.file("c.sok"), "-q"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  return d.file("c.sok");
}

}  // namespace

// Emission-absorption of a slab 64 voxels deep, LUT colour c and opacity a per voxel everywhere
// (a = 1/64 gives the largest error per voxel of depth; 0.1 reaches early termination):
// the image is c * (1 - (1 - a)^64) for any step, jittered or not, at level 0 and at level 1.
TEST(PlayerNumerics, HomogeneousMediumMatchesAnalyticTransmittanceAtEveryStep) {
  TempDir d;
  const std::string sok = constant_archive(d, 32, 32, 64, 200, 201);
  const double colour[3] = {1.0, 0.6, 0.25};
  for (double alpha : {1.0 / 64, 0.05, 0.1}) {
    {
      std::ofstream lut(d.file("lut.txt"));
      lut << "# constant colour and opacity\n";
      for (int i = 0; i < 2; ++i) lut << colour[0] << " " << colour[1] << " " << colour[2] << " " << fmt(alpha) << "\n";
    }
    for (double step : {1.0 / 16, 1.0 / 8, 0.25, 0.5, 1.0, 2.0, 4.0}) {
      for (bool jitter : {false, true}) {
        // 32x32 pixels: one voxel per pixel, level 0; 16x16: two voxels per pixel, level 1.
        for (const char* size : {"32x32", "16x16"}) {
          std::vector<std::string> args = {"--headless", sok,     "--view",          "+z",     "--ortho", "--mode",
                                           "dvr",        "--lut", d.file("lut.txt"), "--step", fmt(step), "--size",
                                           size,         "--out", d.file("m.png")};
          if (!jitter) args.push_back("--no-jitter");
          auto r = play(args);
          ASSERT_EQ(r.exit_code, 0) << r.err;
          // Pixel (0,0) sees the corner voxel's column, which has the same colour (constant LUT).
          r = reference({"transmittance", d.file("m.png"), "64", fmt(alpha), fmt(colour[0]), fmt(colour[1]),
                         fmt(colour[2]), "1"});
          EXPECT_EQ(r.exit_code, 0) << "alpha " << alpha << " step " << step << (jitter ? " jittered " : " ") << size
                                    << ": " << r.out << r.err;
          std::printf("alpha %.4g step %.4g%s %s: %s", alpha, step, jitter ? " jittered" : "", size, r.out.c_str());
        }
      }
    }
  }
}

namespace {

struct Box {
  uint64_t lo[3], hi[3];
  uint8_t value;
};

// A volume described only by its boxes (the engine builds the tables from its info; no slab is
// ever read).
class BoxesInfo : public VolumeReader {
 public:
  explicit BoxesInfo(std::array<uint64_t, 3> dims) {
    info_.dims = dims;
    info_.dtype = DType::kU8;
    info_.description = "boxes";
  }
  const VolumeInfo& info() const override { return info_; }
  const char* format_name() const override { return "boxes"; }
  Status read_slab(uint32_t, uint64_t, uint64_t, void*) override {
    return error(ErrorCode::kInternal, "not read: the test writes the bricks itself");
  }

 private:
  VolumeInfo info_;
};

// Writes a volume of `dims` that is zero except in `boxes`, storing exactly the level-0 bricks
// the boxes touch (values clamp-to-edge past the extent) and, at every coarser level, the bricks
// over them reduced by max; all other bricks empty. The tables come from the conversion engine.
void write_sparse_archive(const std::string& path, const std::array<uint64_t, 3>& dims, const std::vector<Box>& boxes) {
  BoxesInfo r(dims);
  VolumeConvertOptions o;
  o.empty = VolumeConvertOptions::Empty::kBelow;
  o.empty_hi = 0;
  o.lod_filter = sok::LodFilter::kMax;
  VolumeEngine e(r, o);
  ASSERT_TRUE(e.prepare(1, nullptr).is_ok());
  auto dirs = e.empty_directories();
  auto w = ArchiveWriter::create(path);
  ASSERT_TRUE(w.is_ok());
  BrickEncoder enc(sok::Codec::kZstd, 1);
  for (uint32_t l = 0; l < e.levels(); ++l) {
    const uint64_t* ld = e.schedule().level_dims(l);
    const uint64_t g[3] = {(ld[0] + 63) / 64, (ld[1] + 31) / 32, (ld[2] + 31) / 32};
    ASSERT_EQ(dirs[l].absent().state, uint8_t(sok::BrickState::kEmpty));  // zero lies in the band
    for (const Box& b : boxes) {
      const uint64_t blo[3] = {(b.lo[0] >> l) / 64, (b.lo[1] >> l) / 32, (b.lo[2] >> l) / 32};
      const uint64_t bhi[3] = {((b.hi[0] - 1) >> l) / 64, ((b.hi[1] - 1) >> l) / 32, ((b.hi[2] - 1) >> l) / 32};
      for (uint64_t bz = blo[2]; bz <= bhi[2]; ++bz)
        for (uint64_t by = blo[1]; by <= bhi[1]; ++by)
          for (uint64_t bx = blo[0]; bx <= bhi[0]; ++bx) {
            const uint64_t index = bx + g[0] * (by + g[1] * bz);
            sok::BrickEntry be = dirs[l][index];
            if (be.state == uint8_t(sok::BrickState::kStored)) continue;
            const uint64_t ext[3] = {std::min<uint64_t>(64, ld[0] - bx * 64), std::min<uint64_t>(32, ld[1] - by * 32),
                                     std::min<uint64_t>(32, ld[2] - bz * 32)};
            std::vector<uint8_t> brick(sok::kBrickVoxels);
            uint8_t mn = 255, mx = 0;
            uint32_t occupied = 0;
            double sum = 0;
            const uint64_t f = uint64_t(1) << l;
            for (uint64_t z = 0; z < 32; ++z)
              for (uint64_t y = 0; y < 32; ++y)
                for (uint64_t x = 0; x < 64; ++x) {
                  const uint64_t vx = bx * 64 + std::min(x, ext[0] - 1), vy = by * 32 + std::min(y, ext[1] - 1),
                                 vz = bz * 32 + std::min(z, ext[2] - 1);
                  // The max filter: the largest box value whose box meets the level-0 footprint
                  // [v * 2^l, (v + 1) * 2^l) of this level-l voxel.
                  uint8_t v = 0;
                  for (const Box& c : boxes) {
                    const bool hit = vx * f < c.hi[0] && (vx + 1) * f > c.lo[0] && vy * f < c.hi[1] &&
                                     (vy + 1) * f > c.lo[1] && vz * f < c.hi[2] && (vz + 1) * f > c.lo[2];
                    if (hit) v = std::max(v, c.value);
                  }
                  brick[(z * 32 + y) * 64 + x] = v;
                  if (x < ext[0] && y < ext[1] && z < ext[2]) {
                    mn = std::min(mn, v), mx = std::max(mx, v), sum += v;
                    occupied += v > 0;
                  }
                }
            std::vector<unsigned char> payload;
            be.codec = uint8_t(enc.encode(brick.data(), brick.size(), payload));
            auto off = (*w)->append_payload(payload.data(), payload.size());
            ASSERT_TRUE(off.is_ok());
            be.offset = *off;
            be.stored_size = uint32_t(payload.size());
            be.checksum = checksum64(payload.data(), payload.size());
            be.state = uint8_t(sok::BrickState::kStored);
            for (int i = 0; i < 3; ++i) be.extent[i] = uint16_t(ext[i]);
            be.min = mn, be.max = mx, be.mean = sum / double(ext[0] * ext[1] * ext[2]), be.occupied = occupied;
            dirs[l].set(index, be);
          }
    }
  }
  MappingStats m;
  m.any_finite = true, m.value_min = 0, m.value_max = 0;
  for (const Box& b : boxes) m.value_max = std::max(m.value_max, double(b.value));
  ASSERT_TRUE(e.write_tables(**w, dirs, m, 0, 0).is_ok());
  ASSERT_TRUE((*w)->publish().is_ok());
}

std::string boxes_arg(const std::vector<Box>& boxes) {
  std::string s;
  for (const Box& b : boxes) {
    for (int i = 0; i < 3; ++i) s += std::to_string(b.lo[i]) + ",";
    for (int i = 0; i < 3; ++i) s += std::to_string(b.hi[i]) + ",";
    s += std::to_string(b.value) + ";";
  }
  return s;
}

}  // namespace

// 60000 x 60000 x 32 voxels (3.6e9 on 1.76 million level-0 bricks, 12 levels), stored only
// around the centre, 30000 voxels from the origin: the +z orthographic MIP of a 64 x 64 voxel
// window there (1 and 4 pixels per voxel) is exact inside and outside every box, including
// boxes that straddle brick borders (no cracks) and a one-voxel box.
TEST(PlayerNumerics, FarFromTheOriginInAHugeVolumeMipIsExactAndCrackFree) {
  TempDir d;
  const std::array<uint64_t, 3> dims{60000, 60000, 32};
  // The window [29968, 30032) x [29968, 30032): brick borders at x = 29952 + 64k, y = 32k.
  const std::vector<Box> boxes = {
      {{29970, 29970, 3}, {30020, 29990, 20}, 100},   // across the x border at 30016 and y at 29984
      {{30012, 29980, 0}, {30018, 30010, 32}, 250},   // the full depth, across x 30016 and y 29984
      {{30000, 30020, 10}, {30001, 30021, 11}, 200},  // one voxel
      {{30010, 30000, 5}, {30030, 30030, 6}, 150},    // one slice thick, across x 30016 and y 30016
  };
  write_sparse_archive(d.file("huge.sok"), dims, boxes);
  auto vr = test::run_sokudo({"verify", d.file("huge.sok"), "-q"});
  ASSERT_EQ(vr.exit_code, 0) << vr.out << vr.err;
  for (int scale : {1, 4}) {
    const int px = 64 * scale;
    // zoom: the image spans dims / zoom voxels: 64 voxels here.
    auto r = play({"--headless", d.file("huge.sok"), "--view",   "+z",
                   "--ortho",    "--mode",           "mip",      "--step",
                   "1",          "--no-jitter",      "--window", "0:250",
                   "--zoom",     fmt(60000.0 / 64),  "--size",   std::to_string(px) + "x" + std::to_string(px),
                   "--out",      d.file("m.png"),    "--stats",  d.file("s.json")});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    if (test::suite_driver() == test::Driver::kMesa25) {
      // 60000 x 60000 x 32 R16 texels are far beyond lavapipe's 2 GiB of sparse address space.
      const auto j = test::read_json(d.file("s.json"));
      EXPECT_EQ(j["renderer"], "atlas");
      EXPECT_NE(j.value("renderer_fallback", "").find("MiB of sparse address space, the device has 2048 MiB"),
                std::string::npos)
          << j.dump();
      EXPECT_NE(r.err.find("sparse residency cannot hold this volume"), std::string::npos) << r.err;
    }
    r = reference(
        {"sparse-mip", d.file("m.png"), "29968", "29968", "64", "64", std::to_string(scale), boxes_arg(boxes)});
    EXPECT_EQ(r.exit_code, 0) << "scale " << scale << ": " << r.out << r.err;
    std::printf("scale %d: %s", scale, r.out.c_str());
  }
}

// The same 60000 x 60000 x 32 volume seen obliquely (iso view, orthographic and perspective,
// jittered and not, steps 1 and 1/2): a plate 3 voxels thick and 200 x 120 voxels wide, 30000
// voxels from the origin, across 3 brick borders in x (64-voxel bricks) and 4 in y (32). Rays
// cross it at a slant, so every sample position, brick entry and exit and skip lies off the voxel lattice; a sample
// step of at most one voxel always puts a sample where the plate's trilinear value is exact (the 2 voxels between the
// centres of its outer layers), so every pixel whose ray crosses the plate away from its rim must be exactly the
// plate's value: a crack between bricks, a skipped brick that was not empty or a sample position off by more than half
// a voxel shows as a darker pixel.
TEST(PlayerNumerics, FarFromTheOriginObliqueRaysCrossBrickBordersWithoutCracks) {
  TempDir d;
  const std::array<uint64_t, 3> dims{60000, 60000, 32};
  const std::vector<Box> plate = {{{29900, 29940, 15}, {30100, 30060, 18}, 200}};
  write_sparse_archive(d.file("plate.sok"), dims, plate);
  for (const char* projection : {"--ortho", ""})
    for (const char* step : {"1", "0.5"})
      for (const char* jitter : {"--no-jitter", ""}) {
        std::vector<std::string> args = {
            "--headless", d.file("plate.sok"), "--view",  "iso",           "--mode",           "mip",    "--step",
            step,         "--window",          "0:200",   "--zoom",        fmt(60000.0 / 160), "--size", "160x160",
            "--out",      d.file("p.png"),     "--stats", d.file("p.json")};
        if (*projection) args.push_back(projection);
        if (*jitter) args.push_back(jitter);
        auto r = play(args);
        ASSERT_EQ(r.exit_code, 0) << r.err;
        EXPECT_EQ(sokudo::test::read_json(d.file("p.json"))["lod_bias"].get<double>(), 0.0);
        r = reference({"solid-interior", d.file("p.png"), "3", "2000"});
        EXPECT_EQ(r.exit_code, 0) << projection << " step " << step << " " << jitter << ": " << r.out << r.err;
        std::printf("%s step %s %s: %s", projection, step, jitter, r.out.c_str());
      }
}

// Voxel sizes from 1e-6 to 1e6 (and an origin 1e9 away): the archive records them exactly, extract
// writes them back (nibabel reads the same zooms and values), and the player, whose camera works
// in physical units and whose rays sample in voxel space, draws the numpy max over z at voxel
// centres exactly for every spacing (an axis view with --ortho maps each visible extent onto the image).
TEST(PlayerNumerics, SpacingFromMicroToMegaKeepsMetadataAndPixels) {
  TempDir d;
  for (const char* spacing : {"1e-06,1e-06,1e-06", "1000000,1000000,1000000", "1e-06,1,1000000", "1,1,1"}) {
    const std::string nii = d.file("in.nii");
    auto r = test::run_python("nifti_reference.py", {"write", nii, "--dtype", "u1", "--shape", "70,40,33", "--version",
                                                     "2", "--spacing", spacing, "--origin", "1e9,-1e9,0.5"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    r = test::run_sokudo({"volume", nii, "-o", d.file("s.sok"), "-q"});
    ASSERT_EQ(r.exit_code, 0) << spacing << r.err;
    r = test::run_sokudo({"info", d.file("s.sok"), "--json"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const auto o = nlohmann::json::parse(r.out)["objects"][0];
    double want[3];
    ASSERT_EQ(std::sscanf(spacing, "%lf,%lf,%lf", &want[0], &want[1], &want[2]), 3);
    for (int a = 0; a < 3; ++a) EXPECT_EQ(o["spacing"][a].get<double>(), want[a]) << spacing << " axis " << a;
    // The corner of voxel 0: the file's centre of voxel 0 minus half a voxel.
    EXPECT_DOUBLE_EQ(o["origin"][0].get<double>(), 1e9 - want[0] / 2) << spacing;
    EXPECT_DOUBLE_EQ(o["origin"][1].get<double>(), -1e9 - want[1] / 2) << spacing;
    EXPECT_DOUBLE_EQ(o["origin"][2].get<double>(), 0.5 - want[2] / 2) << spacing;
    ASSERT_EQ(test::run_sokudo({"extract", d.file("s.sok"), "-o", d.file("o.nii")}).exit_code, 0);
    ASSERT_EQ(test::run_sokudo({"extract", d.file("s.sok"), "-o", d.file("o.raw")}).exit_code, 0);
    r = test::run_python("nifti_reference.py", {"check", nii, d.file("o.nii"), d.file("o.raw"), "u1"});
    EXPECT_EQ(r.exit_code, 0) << spacing << ": " << r.out << r.err;
    const std::string png = d.file("m.png");
    r = play({"--headless", d.file("s.sok"), "--view", "+z", "--ortho", "--mode", "mip", "--step", "1", "--no-jitter",
              "--window", "0:255", "--size", "70x40", "--out", png});
    ASSERT_EQ(r.exit_code, 0) << spacing << r.err;
    const bool uniform = std::string(spacing) != "1e-06,1,1000000";
    if (uniform) {  // the image has the extent's aspect: one voxel per pixel, exactly
      r = test::run_python("player_images.py", {"mip", d.file("o.raw"), "70", "40", "33", png, "0", "255", "1", "0"});
    } else {  // a slab 70 um wide and 40 units high: a line, and black beside it (not stretched)
      r = test::run_python("world_reference.py", {"aniso-mip", d.file("o.raw"), "70", "40", "33", "1e-06", "1",
                                                  "1000000", "+z", png, "0", "255", "1", "0"});
    }
    EXPECT_EQ(r.exit_code, 0) << spacing << ": " << r.out << r.err;
  }
}

// Rays 60000 voxels long (a 64 x 60000 x 32 volume seen along y, both ways; 1875 bricks on each
// ray, almost all skipped): the MIP equals numpy's max over y exactly at every pixel, so a
// one-voxel wall 10 voxels before the far end is sampled at its centre and nothing is skipped.
TEST(PlayerNumerics, SixtyThousandVoxelRaysSampleVoxelCentresAndSkipNothing) {
  TempDir d;
  auto r = reference({"long-volume", d.file("l.raw"), "64", "60000", "32"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = test::run_sokudo({"volume", d.file("l.raw"), "--dims", "64,60000,32", "--dtype", "u8", "--empty-below", "0", "-o",
                        d.file("l.sok"), "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* view : {"+y", "-y"}) {
    r = play({"--headless", d.file("l.sok"), "--view", view, "--ortho", "--mode", "mip", "--step", "1", "--no-jitter",
              "--window", "0:255", "--size", "64x32", "--out", d.file("m.png")});
    ASSERT_EQ(r.exit_code, 0) << view << r.err;
    // +y looks along +y with x to the left (right = -x); -y with x to the right.
    r = reference(
        {"mip-y", d.file("l.raw"), "64", "60000", "32", d.file("m.png"), std::string(view) == "+y" ? "1" : "0"});
    EXPECT_EQ(r.exit_code, 0) << view << ": " << r.out << r.err;
    std::printf("%s: %s", view, r.out.c_str());
  }
}
