// Bad inputs through the built binary: each must end in a clear error naming the file and the
// cause, a non-zero exit (never a signal), and nothing published at the destination. Hostile
// NIfTI / HDF5 / TIFF files come from tests/scripts/write_hostile_inputs.py (nibabel, h5py,
// Pillow, then byte patches). The full table of cases and where each is tested: tests/README.md.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cstdlib>
#include <limits>
#include <map>
#include <sstream>

#include "tests/support/test_support.h"

using sokudo::test::TempDir;
namespace test = sokudo::test;

namespace {

#if defined(__SANITIZE_ADDRESS__)
bool sanitized() { return true; }  // built with -fsanitize=address (SOKUDO_SANITIZE)
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
bool sanitized() { return true; }
#else
bool sanitized() { return false; }
#endif
#else
bool sanitized() { return false; }
#endif

// Checks the rule for a run that must fail: exactly the documented exit code (2: the input could
// not be read; 1: the command line), `needle` (and the input's name when given) in stderr, no
// output and no temporary in `dir`. A sanitizer finding exits 86 and fails here.
void expect_refused(const test::RunResult& r, const std::string& dir, const std::string& name,
                    const std::string& needle, const std::string& what, int code = 2) {
  EXPECT_EQ(r.exit_code, code) << what << "\n" << r.err;
  if (!name.empty()) {
    EXPECT_NE(r.err.find(name), std::string::npos) << what << ": stderr does not name " << name << "\n" << r.err;
  }
  if (!needle.empty()) {
    EXPECT_NE(r.err.find(needle), std::string::npos) << what << ": expected '" << needle << "'\n" << r.err;
  }
  for (const auto& n : test::list_dir(dir)) {
    EXPECT_EQ(n.find(".sok"), std::string::npos) << what << ": left " << n;
  }
}

test::RunResult volume(const std::vector<std::string>& args, const std::string& out) {
  std::vector<std::string> a = {"volume"};
  a.insert(a.end(), args.begin(), args.end());
  a.insert(a.end(), {"-q", "-o", out});
  return test::run_sokudo(a);
}

// Runs the hostile-input writer once per test binary; returns file name -> path.
const std::map<std::string, std::string>& hostile() {
  static TempDir dir;
  static std::map<std::string, std::string> files = [] {
    std::map<std::string, std::string> m;
    auto r = test::run_python("write_hostile_inputs.py", {dir.path()});
    EXPECT_EQ(r.exit_code, 0) << r.err;
    std::istringstream lines(r.out);
    std::string line;
    while (std::getline(lines, line)) m[line.substr(0, line.find('\t'))] = dir.file(line.substr(0, line.find('\t')));
    for (int z = 0; z < 3; ++z)
      m["tiff_ok_00" + std::to_string(z) + ".tif"] = dir.file("tiff_ok_00" + std::to_string(z) + ".tif");
    return m;
  }();
  return files;
}

}  // namespace

// ---- raw: the header is the command line

TEST(BadInputs, RawDimsZeroIsRefused) {
  TempDir d;
  test::write_file(d.file("in.raw"), "0123456789abcdef", 16);
  // A raw file's header is its command line: a zero extent is a bad argument (exit 1).
  expect_refused(volume({d.file("in.raw"), "--dims", "0,4,4", "--dtype", "u8"}, d.file("a.sok")), d.path(), "in.raw",
                 "zero", "dims 0", 1);
  expect_refused(volume({d.file("in.raw"), "--dims", "4,4,1,0", "--dtype", "u8"}, d.file("a.sok")), d.path(), "in.raw",
                 "zero", "t 0", 1);
}

TEST(BadInputs, RawDimsNegativeOrMalformedAreUsageErrors) {
  TempDir d;
  test::write_file(d.file("in.raw"), "0123456789abcdef", 16);
  for (const char* dims : {"-4,4,1", "4,4", "4,,4", "4,4,1,1,1x", "a,b,c", "4.5,4,1"}) {
    auto r = volume({d.file("in.raw"), "--dims", dims, "--dtype", "u8"}, d.file("a.sok"));
    EXPECT_EQ(r.exit_code, 1) << dims << ": " << r.err;
    EXPECT_NE(r.err.find("--dims"), std::string::npos) << dims << ": " << r.err;
  }
}

TEST(BadInputs, RawDimsBeyond64BitsAreUsageErrorsNotCrashes) {
  TempDir d;
  test::write_file(d.file("in.raw"), "0123456789abcdef", 16);
  for (const char* dims :
       {"99999999999999999999,1,1", "1,1,1,18446744073709551616", "1,340282366920938463463374607431768211456,1"}) {
    auto r = volume({d.file("in.raw"), "--dims", dims, "--dtype", "u8"}, d.file("a.sok"));
    EXPECT_EQ(r.exit_code, 1) << dims << ": " << r.err;
    EXPECT_NE(r.err.find("--dims"), std::string::npos) << dims << ": " << r.err;
  }
  auto r = test::run_sokudo(
      {"extract", d.file("in.raw"), "--region", "0,0,0,99999999999999999999,1,1", "-o", d.file("x.raw")});
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("--region"), std::string::npos) << r.err;
}

TEST(BadInputs, RawDimsTimesElementSizeOverflowing64BitsAreRefused) {
  TempDir d;
  test::write_file(d.file("in.raw"), "0123456789abcdef", 16);
  // Sizes past 64 bits are out of range for the file (2); 2^32 time steps exceed what --dims
  // may say (1).
  struct Case {
    const char* dims;
    const char* dtype;
    int code;
  };
  const Case cases[] = {{"4294967296,4294967296,2", "u8", 2},
                        {"18446744073709551615,1,1", "u16", 2},
                        {"4294967296,4294967296,1", "f64", 2},
                        {"2097152,2097152,2097152,8", "u8", 2},
                        {"1,1,1,4294967296", "u8", 1}};
  for (const auto& c : cases) {
    auto r = volume({d.file("in.raw"), "--dims", c.dims, "--dtype", c.dtype}, d.file("a.sok"));
    expect_refused(r, d.path(), "in.raw", "", std::string(c.dims) + " " + c.dtype, c.code);
  }
}

TEST(BadInputs, RawAbsurdDimsAreRefusedWithoutAllocating) {
  TempDir d;
  test::write_file(d.file("in.raw"), "0123456789abcdef", 16);
  // 10^15 voxels: a reader that sized anything by the dims before checking the file would die
  // under this address-space limit (not applied under ASan, which reserves terabytes of shadow).
  const std::string limit = sanitized() ? "" : "ulimit -v 4000000; ";
  auto r = test::run_command(limit + test::shell_quote(test::sokudo_bin()) + " volume " +
                             test::shell_quote(d.file("in.raw")) + " --dims 100000,100000,100000 --dtype u16 -q -o " +
                             test::shell_quote(d.file("a.sok")));
  expect_refused(r, d.path(), "in.raw", "bytes", "absurd dims");
}

TEST(BadInputs, RawOffsetPastTheEndIsRefused) {
  TempDir d;
  test::write_file(d.file("in.raw"), "0123456789abcdef", 16);
  expect_refused(volume({d.file("in.raw"), "--dims", "2,2,2", "--dtype", "u8", "--offset", "9"}, d.file("a.sok")),
                 d.path(), "in.raw", "need", "offset");
  expect_refused(volume({d.file("in.raw"), "--dims", "2,2,2", "--dtype", "u8", "--offset", "18446744073709551615"},
                        d.file("a.sok")),
                 d.path(), "in.raw", "", "offset overflowing");
}

TEST(BadInputs, UnsupportedDtypesAreUsageErrors) {
  TempDir d;
  test::write_file(d.file("in.raw"), "0123456789abcdef", 16);
  for (const char* t : {"f16", "q7", "", "u128", "complex64"}) {
    auto r = volume({d.file("in.raw"), "--dims", "2,2,2", "--dtype", t}, d.file("a.sok"));
    EXPECT_EQ(r.exit_code, 1) << t << ": " << r.err;
    EXPECT_NE(r.err.find("--dtype"), std::string::npos) << t << ": " << r.err;
  }
}

TEST(BadInputs, UnknownFormatNamesTheFile) {
  TempDir d;
  test::write_file(d.file("mystery.xyz"), "not a volume at all", 19);
  expect_refused(volume({d.file("mystery.xyz")}, d.file("a.sok")), d.path(), "mystery.xyz", "", "unknown format");
  test::write_file(d.file("empty.nii"), "", 0);
  expect_refused(volume({d.file("empty.nii")}, d.file("a.sok")), d.path(), "empty.nii", "", "empty .nii");
}

// ---- hostile NIfTI, HDF5 and TIFF files

TEST(BadInputs, HostileNiftiHeadersAreRefused) {
  TempDir d;
  for (const char* name : {"nifti_dims_zero.nii", "nifti_dims_negative.nii", "nifti_dims_absurd.nii",
                           "nifti_dim0_bad.nii", "nifti_sizeof_hdr_bad.nii", "nifti_datatype_complex.nii",
                           "nifti_datatype_unknown.nii", "nifti_vox_offset_past_end.nii", "nifti_magic_bad.nii",
                           "nifti_data_truncated.nii", "nifti2_dims_overflow.nii", "nifti2_dims_negative.nii"}) {
    const std::string& p = hostile().at(name);
    expect_refused(volume({p, "--format", "nifti"}, d.file("a.sok")), d.path(), name, "", name);
  }
}

TEST(BadInputs, HostileHdf5FilesAreRefused) {
  TempDir d;
  for (const char* name : {"hdf5_2d_only.h5", "hdf5_zero_extent.h5", "hdf5_compound.h5", "hdf5_strings.h5",
                           "hdf5_5d.h5", "hdf5_garbage.h5"}) {
    expect_refused(volume({hostile().at(name)}, d.file("a.sok")), d.path(), name, "", name);
  }
}

// A mutated header (a fuzz find, tests/fuzz/hdf5/oom-h5c-protect-huge-malloc.h5) makes libhdf5's
// metadata cache ask malloc for 2^48 bytes. Without a sanitizer the request returns NULL, libhdf5
// fails the object walk, and the file is refused as damaged. Under ASan the CLI runs with
// allocator_may_return_null=1 (as the fuzz target and its replay do), so it sees the same NULL
// instead of aborting on the request; other builds ignore the variable.
TEST(BadInputs, Hdf5MetadataAskingForAnImpossibleAllocationIsRefused) {
  const std::string in = test::test_scripts_dir() + "/../fuzz/hdf5/oom-h5c-protect-huge-malloc.h5";
  ASSERT_TRUE(test::file_exists(in)) << in;
  TempDir d;
  for (const bool by_name : {false, true}) {
    std::string cmd = "ASAN_OPTIONS=${ASAN_OPTIONS:+$ASAN_OPTIONS:}allocator_may_return_null=1 " +
                      test::shell_quote(test::sokudo_bin()) + " volume " + test::shell_quote(in) + " -q -o " +
                      test::shell_quote(d.file("a.sok"));
    if (by_name) cmd += " --dataset /data";
    expect_refused(test::run_command(cmd), d.path(), "oom-h5c-protect-huge-malloc.h5",
                   "libhdf5 failed while listing the file's objects", by_name ? "--dataset /data" : "default dataset");
  }
}

// A chunk larger than a fixed dimension (libhdf5 never writes one; a fuzz find made from a valid
// file, tests/fuzz/hdf5/crash-chunk-larger-than-fixed-dims.h5): libhdf5 would copy a whole chunk
// out of a shorter decompressed buffer, so the file is refused before any read.
TEST(BadInputs, Hdf5ChunkLargerThanAFixedDimensionIsRefused) {
  const std::string in = test::test_scripts_dir() + "/../fuzz/hdf5/crash-chunk-larger-than-fixed-dims.h5";
  ASSERT_TRUE(test::file_exists(in)) << in;
  TempDir d;
  expect_refused(volume({in}, d.file("a.sok")), d.path(), "crash-chunk-larger-than-fixed-dims.h5",
                 "chunk extent 10 in dimension 0 exceeds the fixed dataset extent 6", "chunk past the extent");
}

// A local heap at an undefined address (a fuzz find, tests/fuzz/hdf5/crash-local-heap-null-memcpy.h5)
// makes libhdf5 1.10 memcpy to address 0 while it looks the dataset up: no check of ours sees that
// heap first, so the metadata is read in a child process, whose crash becomes this error.
TEST(BadInputs, Hdf5MetadataThatCrashesLibhdf5IsRefusedWithoutACrash) {
  const std::string in = test::test_scripts_dir() + "/../fuzz/hdf5/crash-local-heap-null-memcpy.h5";
  ASSERT_TRUE(test::file_exists(in)) << in;
  TempDir d;
  for (const bool by_name : {false, true}) {
    std::vector<std::string> args = {in};
    auto r = by_name ? test::run_sokudo({"volume", in, "--dataset", "/exchange/data", "-q", "-o", d.file("a.sok")})
                     : volume(args, d.file("a.sok"));
    expect_refused(r, d.path(), "crash-local-heap-null-memcpy.h5", "the file is damaged",
                   by_name ? "--dataset" : "default dataset");
    EXPECT_NE(r.err.find("libhdf5 crashed reading the file's metadata"), std::string::npos) << r.err;
  }
}

TEST(BadInputs, HostileTiffFilesAreRefused) {
  TempDir d;
  for (const char* name : {"tiff_garbage.tif", "tiff_ifd_loop.tif"}) {
    expect_refused(volume({hostile().at(name)}, d.file("a.sok")), d.path(), name, "", name);
  }
}

TEST(BadInputs, TiffStackWithAMissingSliceIsRefused) {
  TempDir d;
  const auto& h = hostile();
  const std::string missing = d.file("tiff_ok_001_missing.tif");
  expect_refused(volume({h.at("tiff_ok_000.tif"), missing, h.at("tiff_ok_002.tif")}, d.file("a.sok")), d.path(),
                 "tiff_ok_001_missing.tif", "", "missing slice");
}

TEST(BadInputs, TiffStackWithAMismatchedSliceIsRefused) {
  TempDir d;
  const auto& h = hostile();
  for (const char* odd : {"tiff_other_size.tif", "tiff_other_type.tif"}) {
    expect_refused(volume({h.at("tiff_ok_000.tif"), h.at(odd), h.at("tiff_ok_002.tif")}, d.file("a.sok")), d.path(),
                   odd, "", odd);
  }
}

// Truncation of valid files at many offsets: refused (or, where a reader can tell the file is
// still whole, converted), never a crash, never a partial archive.
TEST(BadInputs, TruncatedInputsAtManyOffsetsNeverCrashOrPublishPartially) {
  TempDir d;
  for (const char* name : {"nifti_ok.nii", "nifti2_ok.nii", "hdf5_ok.h5", "tiff_ok_000.tif"}) {
    const auto full = test::read_file(hostile().at(name));
    ASSERT_FALSE(full.empty()) << name;
    std::string ext = std::string(name).substr(std::string(name).rfind('.'));
    const std::string cut = d.file("cut" + ext);
    for (size_t n = 0; n < full.size(); n += std::max<size_t>(1, full.size() / 23)) {
      test::write_file(cut, full.data(), n);
      auto r = volume({cut}, d.file("a.sok"));
      EXPECT_LT(r.exit_code, 128) << name << " cut to " << n << " crashed\n" << r.err;
      if (r.exit_code == 0) {
        EXPECT_EQ(test::run_sokudo({"verify", d.file("a.sok"), "-q"}).exit_code, 0) << name << " cut to " << n;
        std::remove(d.file("a.sok").c_str());
      } else {
        expect_refused(r, d.path(), "cut" + ext, "", std::string(name) + " cut to " + std::to_string(n));
      }
    }
  }
}

TEST(BadInputs, DamagedArchiveGivenToInfoAndExtractIsRefused) {
  TempDir d;
  test::write_file(d.file("fake.sok"), "\x89SOK\r\n\x1a\n garbage that is not an archive", 40);
  // info cannot read it (2); verify reports it as damage (3).
  for (auto [cmd, code] : {std::pair<const char*, int>{"info", 2}, {"verify", 3}}) {
    auto r = test::run_sokudo({cmd, d.file("fake.sok")});
    EXPECT_EQ(r.exit_code, code) << cmd << ": " << r.err;
    EXPECT_NE(r.err.find("fake.sok"), std::string::npos) << r.err;
  }
  auto r = test::run_sokudo({"extract", d.file("fake.sok"), "-o", d.file("out.raw")});
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_FALSE(test::file_exists(d.file("out.raw")));
}

// ---- meshes through `sokudo mesh`: counts that do not match the file, indices out of range,
// non-finite coordinates; each refused naming the file (and the line or element), nothing written.

namespace {

std::string binary_stl(uint32_t claimed, const std::vector<std::array<float, 9>>& facets) {
  std::string s(80, ' ');
  s.append(reinterpret_cast<const char*>(&claimed), 4);
  for (const auto& f : facets) {
    const float n[3] = {0, 0, 1};
    s.append(reinterpret_cast<const char*>(n), 12);
    s.append(reinterpret_cast<const char*>(f.data()), 36);
    s.append(2, '\0');
  }
  return s;
}

}  // namespace

TEST(BadInputs, MeshInputsThatLieOrHoldNonFiniteValuesAreRefused) {
  TempDir d;
  const std::array<float, 9> a = {0, 0, 0, 1, 0, 0, 0, 1, 0}, b = {1, 0, 0, 1, 1, 0, 0, 1, 0};
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const std::array<float, 9> with_nan = {0, 0, 0, nan, 0, 0, 0, 1, 0};
  struct Case {
    const char* name;
    std::string bytes;
    const char* needle;
  };
  const Case cases[] = {
      // A binary STL whose face count says more / fewer facets than the file holds.
      {"more_facets.stl", binary_stl(3, {a, b}),
       "face count 3 needs a file of 84 + 50 x 3 = 234 bytes, the file has 184"},
      {"fewer_facets.stl", binary_stl(1, {a, b}),
       "face count 1 needs a file of 84 + 50 x 1 = 134 bytes, the file has 184"},
      {"absurd_facets.stl", binary_stl(0xffffffffu, {a}), "= 214748364834 bytes, the file has 134"},
      {"nan.stl", binary_stl(2, {a, with_nan}), "facet 1 (byte 134) vertex 1 has a non-finite coordinate"},
      {"index.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", "index.obj:4: vertex index 4 out of range (3 vertices"},
      {"zero.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n",
       "zero.obj:4: vertex index 0 out of range (3 vertices defined so far)"},
      {"negative.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -4\n",
       "negative.obj:4: vertex index -4 out of range (3 vertices defined so far)"},
      {"nan.obj", "v 0 0 0\nv 1 nan 0\nv 0 1 0\nf 1 2 3\n", "nan.obj:2: vertex 2 has a non-finite coordinate (nan)"},
      {"inf.ply",
       "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
       "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 -inf\n0 1 0\n3 0 1 2\n",
       "vertex 1 has a non-finite coordinate"},
      {"index.ply",
       "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
       "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n",
       "index.ply: line 13: face 0: vertex index 3 out of range (3 vertices)"},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.name);
    const std::string in = d.file(c.name);
    test::write_file(in, c.bytes.data(), c.bytes.size());
    auto r = test::run_sokudo({"mesh", in, "-q", "-o", d.file("out.sok")});
    expect_refused(r, d.path(), c.name, c.needle, c.name);
    EXPECT_FALSE(test::file_exists(d.file("out.sok")));
  }
}
