// Split conversion under mpirun: archives byte-identical for 1, 2 and 3 ranks and to the serial
// conversion (odd dims, several levels, 4D, automatic window and empty threshold); a failing rank
// fails the whole job with nothing published; batch mode over ranks, --part and --resume.
// Skips when the build has no MPI or mpirun is missing (SOKUDO_MPIRUN empty).
#include <gtest/gtest.h>

#include <cstring>
#include <random>

#include "formats/archive/dtype.h"
#include "tests/support/test_support.h"

using namespace sokudo;
using sokudo::test::TempDir;

namespace {

std::string mpirun() { return test::env_or("SOKUDO_MPIRUN", SOKUDO_MPIRUN); }

#define SKIP_WITHOUT_MPI() \
  if (mpirun().empty()) FAIL() << "no MPI in this build or no mpirun (libopenmpi-dev, openmpi-bin: run scripts/setup)"

// Open MPI 4.1 (Debian 12) leaks in MPI_Init / MPI_Finalize, mostly inside MCA plugins it has
// unloaded by exit, so LeakSanitizer cannot name them for a suppression: in sanitizer builds the
// ranks run with leak detection off (ASan and UBSan stay on). The conversion engine they run is
// leak-checked by the serial tests.
std::string rank_sanitizer_env() {
  const std::string asan = test::env_or("ASAN_OPTIONS", "");
  return "ASAN_OPTIONS=" + test::shell_quote(asan.empty() ? "detect_leaks=0" : asan + ":detect_leaks=0") + " ";
}

test::RunResult run_mpi(int ranks, const std::vector<std::string>& args, const std::string& env = "") {
  std::string cmd = "OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_rmaps_base_oversubscribe=1 " +
                    rank_sanitizer_env() + env + " " + test::shell_quote(mpirun()) +
                    " --allow-run-as-root --oversubscribe -np " + std::to_string(ranks) + " " +
                    test::shell_quote(test::env_or("SOKUDO_BIN", SOKUDO_BIN_PATH));
  for (const auto& a : args) cmd += " " + test::shell_quote(a);
  return test::run_command(cmd);
}

std::vector<unsigned char> make_volume(DType t, uint64_t n, uint32_t seed, double mean, double sd) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> dist(mean, sd);
  std::vector<unsigned char> v(n * dtype_size(t));
  for (uint64_t i = 0; i < n; ++i)
    store_from_double(t, v.data(), i, std::max(dtype_is_float(t) ? -1e30 : 0.0, dist(rng)));
  // A constant slab (constant or empty bricks) and a zero slab.
  for (uint64_t i = 0; i < n / 4; ++i) std::memcpy(&v[i * dtype_size(t)], &v[0], dtype_size(t));
  for (uint64_t i = n / 2; i < n / 2 + n / 8; ++i) store_from_double(t, v.data(), i, 0);
  return v;
}

struct Case {
  const char* name;
  DType dtype;
  std::array<uint64_t, 4> dims;  // x, y, z, t
  std::vector<std::string> options;
};

// `sokudo ARGS -o serial.sok` once, then under mpirun with 1, 2 and 3 ranks: every archive equal
// to the serial one. Returns the serial archive.
std::vector<unsigned char> expect_ranks_match_serial(const TempDir& d, const std::vector<std::string>& args,
                                                     const std::string& what) {
  auto serial = args;
  serial.insert(serial.end(), {"-o", d.file("serial.sok")});
  auto r = test::run_sokudo(serial);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  const auto expected = test::read_file(d.file("serial.sok"));
  for (int ranks : {1, 2, 3}) {
    const std::string out = d.file("np" + std::to_string(ranks) + ".sok");
    auto a = args;
    a.insert(a.end(), {"-o", out});
    r = run_mpi(ranks, a);
    EXPECT_EQ(r.exit_code, 0) << ranks << " ranks\n" << r.out << r.err;
    EXPECT_TRUE(test::read_file(out) == expected) << what << ": " << ranks << " ranks differ from the serial archive";
  }
  return expected;
}

void expect_identical_for_any_rank_count(const Case& c) {
  TempDir d;
  const uint64_t n = c.dims[0] * c.dims[1] * c.dims[2] * c.dims[3];
  const auto data = make_volume(c.dtype, n, 11, 1000, 300);
  test::write_file(d.file("in.raw"), data.data(), data.size());
  std::vector<std::string> args = {"volume",
                                   d.file("in.raw"),
                                   "--dtype",
                                   dtype_name(c.dtype),
                                   "--dims",
                                   std::to_string(c.dims[0]) + "," + std::to_string(c.dims[1]) + "," +
                                       std::to_string(c.dims[2]) + "," + std::to_string(c.dims[3]),
                                   "-q"};
  args.insert(args.end(), c.options.begin(), c.options.end());
  expect_ranks_match_serial(d, args, c.name);
  ASSERT_EQ(test::run_sokudo({"verify", d.file("np3.sok")}).exit_code, 0);
}

}  // namespace

TEST(MpiConvert, OddDimsSeveralLevelsAreIdenticalForOneTwoThreeRanks) {
  SKIP_WITHOUT_MPI();
  // 5 levels; 10 level-0 layers split 3/3/4, so coarse layers straddle rank borders.
  expect_identical_for_any_rank_count({"u16 odd", DType::kU16, {257, 131, 300, 1}, {}});
}

TEST(MpiConvert, DeepVolumeWithEmptyBandIsIdenticalForOneTwoThreeRanks) {
  SKIP_WITHOUT_MPI();
  // 32 layers, 6 levels along z: halves of coarse layers travel over every border.
  expect_identical_for_any_rank_count(
      {"i16 deep", DType::kI16, {65, 33, 1000, 1}, {"--empty-band", "0:10", "--lod-filter", "max"}});
}

TEST(MpiConvert, FourDFloatWithAutomaticWindowAndEmptyIsIdenticalForOneTwoThreeRanks) {
  SKIP_WITHOUT_MPI();
  // The histogram pre-pass is split too; fill means and value ranges merge in serial order.
  expect_identical_for_any_rank_count(
      {"f32 4D", DType::kF32, {77, 45, 70, 3}, {"--store", "u8", "--window", "auto", "--empty", "auto"}});
}

TEST(MpiConvert, PagedDirectoriesAreIdenticalForOneTwoThreeRanks) {
  SKIP_WITHOUT_MPI();
  // 18 bricks across x: two pages per level-0 layer row; every level paged, as asked.
  expect_identical_for_any_rank_count(
      {"u16 paged", DType::kU16, {1100, 40, 300, 1}, {"--directory", "paged", "--empty-below", "1400"}});
}

TEST(MpiConvert, TimeStepsThatRepeatShareTheSamePayloadsForOneTwoThreeRanks) {
  SKIP_WITHOUT_MPI();
  // Step 1 repeats the upper half of step 0 and step 2 repeats step 1: each rank shares the
  // payloads of its own layers, and the layout is the serial one (tools/payload_sharing.h).
  TempDir d;
  const uint64_t n = 100 * 40 * 130;
  const auto step0 = make_volume(DType::kU16, n, 5, 1000, 300), other = make_volume(DType::kU16, n, 6, 1000, 300);
  auto step1 = step0;
  std::copy(other.begin(), other.begin() + long(other.size() / 2), step1.begin());
  std::vector<unsigned char> v = step0;
  v.insert(v.end(), step1.begin(), step1.end());
  v.insert(v.end(), step1.begin(), step1.end());
  test::write_file(d.file("in.raw"), v.data(), v.size());
  expect_ranks_match_serial(d, {"volume", d.file("in.raw"), "--dtype", "u16", "--dims", "100,40,130,3", "-q"},
                            "repeating steps");
  auto r = test::run_sokudo({"verify", d.file("np3.sok")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("bricks share the previous time step's payload"), std::string::npos) << r.out;
}

// A gzip + shuffle chunked HDF5 file: every rank decodes its chunks on the direct path; the
// archive equals the serial one and the one libhdf5's own H5Dread path makes.
TEST(MpiConvert, DirectHdf5ChunksAreIdenticalForOneTwoThreeRanksAndToH5Dread) {
  SKIP_WITHOUT_MPI();
  TempDir d;
  auto w = test::run_python("write_hdf5_volume.py", {d.file("in.h5"), "--shape", "130,70,90", "--dtype", "u2",
                                                     "--chunks", "32,32,32", "--gzip", "1", "--shuffle"});
  ASSERT_EQ(w.exit_code, 0) << w.err;
  const std::vector<std::string> args = {"volume", d.file("in.h5"), "--store", "u8", "--window", "0:60000", "-q"};
  const auto expected = expect_ranks_match_serial(d, args, "direct HDF5 chunks");
  auto r = test::run_command(
      "SOKUDO_HDF5_READ=h5dread " + test::shell_quote(test::env_or("SOKUDO_BIN", SOKUDO_BIN_PATH)) + " volume " +
      test::shell_quote(d.file("in.h5")) + " --store u8 --window 0:60000 -q -o " + test::shell_quote(d.file("h5.sok")));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(test::read_file(d.file("h5.sok")) == expected) << "the H5Dread path differs";
}

TEST(MpiConvert, EveryInputByteIsReadOnce) {
  SKIP_WITHOUT_MPI();
  TempDir d;
  const auto data = make_volume(DType::kU8, 100 * 60 * 200, 5, 100, 30);
  test::write_file(d.file("in.raw"), data.data(), data.size());
  auto r = run_mpi(3, {"volume", d.file("in.raw"), "--dims", "100,60,200", "--dtype", "u8", "-o", d.file("a.sok")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto at = r.out.find("input bytes read by each:");
  ASSERT_NE(at, std::string::npos) << r.out;
  std::istringstream in(r.out.substr(at + std::strlen("input bytes read by each:")));
  uint64_t total = 0, b = 0;
  int ranks = 0;
  while (ranks < 3 && in >> b) {
    total += b;
    ++ranks;
  }
  EXPECT_EQ(ranks, 3);
  EXPECT_EQ(total, data.size()) << r.out;
}

// Bands of rows are serial only for now: asked for under mpirun, every rank refuses with one clear
// message (exit 2) and nothing is published.
TEST(MpiConvert, BandsOfRowsAreRefusedAndNothingPublished) {
  SKIP_WITHOUT_MPI();
  TempDir d;
  const auto data = make_volume(DType::kU8, 100 * 60 * 200, 5, 100, 30);
  test::write_file(d.file("in.raw"), data.data(), data.size());
  auto r = run_mpi(2, {"volume", d.file("in.raw"), "--dims", "100,60,200", "--dtype", "u8", "--tile-rows", "1", "-o",
                       d.file("a.sok"), "-q"});
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("not supported in a split (MPI) conversion yet"), std::string::npos) << r.err;
  EXPECT_EQ(test::list_dir(d.path()), std::vector<std::string>{"in.raw"});
}

TEST(MpiConvert, AFailingRankFailsTheJobAndPublishesNothing) {
  SKIP_WITHOUT_MPI();
  TempDir d;
  const auto data = make_volume(DType::kU16, 257 * 131 * 300, 3, 1000, 300);
  test::write_file(d.file("in.raw"), data.data(), data.size());
  for (const char* rank : {"1", "0", "2"}) {
    auto r =
        run_mpi(3, {"volume", d.file("in.raw"), "--dims", "257,131,300", "--dtype", "u16", "-o", d.file("a.sok"), "-q"},
                std::string("SOKUDO_TEST_FAIL_RANK=") + rank);
    EXPECT_EQ(r.exit_code, 4) << "rank " << rank << ": " << r.err;  // an injected write failure
    EXPECT_NE(r.err.find("SOKUDO_TEST_FAIL_RANK"), std::string::npos) << r.err;
    EXPECT_EQ(test::list_dir(d.path()), std::vector<std::string>{"in.raw"}) << "rank " << rank;
  }
}

TEST(MpiConvert, BatchOverRanksMatchesSerialArchivesAndResumeSkipsThem) {
  SKIP_WITHOUT_MPI();
  TempDir d;
  std::vector<std::string> inputs;
  for (int i = 0; i < 3; ++i) {
    const auto data = make_volume(DType::kU8, 70 * 40 * (30 + 20 * i), 20 + i, 100, 40);
    inputs.push_back(d.file("scan" + std::to_string(i) + ".raw"));
    test::write_file(inputs.back(), data.data(), data.size());
  }
  // Raw needs dims; every input here has its own depth, so convert each with its dims serially
  // as the reference, and batch the ones sharing dims.
  for (int i = 0; i < 3; ++i) {
    auto r = test::run_sokudo({"volume", inputs[size_t(i)], "--dims", "70,40," + std::to_string(30 + 20 * i), "--dtype",
                               "u8", "-q", "-o", d.file("ref" + std::to_string(i) + ".sok")});
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }
  // Same-dims batch: copies of scan0 under three names.
  test::run_command("mkdir -p " + test::shell_quote(d.file("in")) + " " + test::shell_quote(d.file("out")));
  for (const char* n : {"a", "b", "c"})
    test::run_command("cp " + test::shell_quote(inputs[0]) + " " +
                      test::shell_quote(d.file(std::string("in/") + n + ".raw")));
  std::vector<std::string> args = {"volume",       d.file("in/a.raw"), d.file("in/b.raw"), d.file("in/c.raw"),
                                   "--dims",       "70,40,30",         "--dtype",          "u8",
                                   "--output-dir", d.file("out")};
  auto r = run_mpi(2, args);
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  const auto ref = test::read_file(d.file("ref0.sok"));
  for (const char* n : {"a", "b", "c"})
    EXPECT_TRUE(test::read_file(d.file(std::string("out/") + n + ".sok")) == ref) << n;
  args.push_back("--resume");
  r = run_mpi(2, args);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  size_t skipped = 0;
  for (size_t p = r.out.find("skipped"); p != std::string::npos; p = r.out.find("skipped", p + 1)) ++skipped;
  EXPECT_EQ(skipped, 3u) << r.out;
}
