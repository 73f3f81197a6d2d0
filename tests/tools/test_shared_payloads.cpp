// Payloads shared across time steps (tools/payload_sharing.h, archive_format.md "Shared
// payloads"), through the built binary: a 4D volume whose steps repeat in part stores each
// repeated brick once, extracts exactly, is the same for any thread count, passes verify, exports
// and imports back; a share that records other bytes, or one between different bricks, is found
// by verify.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <random>

#include "formats/archive/archive_reader.h"
#include "formats/archive/volume_view.h"
#include "tests/support/archive_surgery.h"
#include "tests/support/test_support.h"

using namespace sokudo;
using sokudo::test::TempDir;

namespace {

constexpr uint64_t X = 130, Y = 70, Z = 96, T = 4, kStep = X * Y * Z;  // 3 x 3 x 3 level-0 bricks

// u16 noise in four steps: step 1 replaces slices 0..47 of step 0 (level-0 brick layers 0 and 1
// change, layer 2 repeats), step 2 repeats step 1, step 3 changes one voxel of step 2.
std::vector<uint16_t> repeating_steps() {
  std::mt19937_64 rng(7);
  std::uniform_int_distribution<int> u(0, 65535);
  std::vector<uint16_t> v(kStep * T);
  for (uint64_t i = 0; i < kStep; ++i) v[i] = uint16_t(u(rng));
  std::copy(v.begin(), v.begin() + kStep, v.begin() + kStep);
  for (uint64_t i = 0; i < 48 * X * Y; ++i) v[kStep + i] = uint16_t(u(rng));
  std::copy(v.begin() + kStep, v.begin() + 2 * kStep, v.begin() + 2 * kStep);
  std::copy(v.begin() + 2 * kStep, v.begin() + 3 * kStep, v.begin() + 3 * kStep);
  v[3 * kStep] ^= 1;
  return v;
}

std::vector<std::string> convert_args(const TempDir& d) {
  return {"volume", d.file("in.raw"), "--dims", "130,70,96,4", "--dtype", "u16", "-q"};
}

// Level-0 bricks of steps 1..3 whose entry points at the previous step's payload.
uint64_t shared_at_level0(const std::string& path) {
  auto a = Archive::open(path);
  EXPECT_TRUE(a) << a.status().message();
  auto v = VolumeView::open(**a, 0);
  uint64_t n = 0;
  for (uint32_t t = 1; t < v->timesteps(); ++t) {
    const auto now = v->bricks(t, 0), before = v->bricks(t - 1, 0);
    for (size_t i = 0; i < now.size(); ++i) n += now[i].offset != 0 && now[i].offset == before[i].offset;
  }
  return n;
}

class SharedPayloads : public ::testing::Test {
 protected:
  void SetUp() override {
    data_ = repeating_steps();
    test::write_file(d_.file("in.raw"), data_.data(), data_.size() * 2);
    auto args = convert_args(d_);
    args.insert(args.end(), {"-o", d_.file("a.sok"), "--summary-json", d_.file("s.json")});
    auto r = test::run_sokudo(args);
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }
  TempDir d_;
  std::vector<uint16_t> data_;
};

}  // namespace

TEST_F(SharedPayloads, RepeatedBricksAreStoredOnceAndEveryStepExtractsExactly) {
  // 9 repeated bricks in step 1, all 27 in step 2, 26 in step 3.
  EXPECT_EQ(shared_at_level0(d_.file("a.sok")), 9u + 27u + 26u);
  const auto s = nlohmann::json::parse(test::read_file(d_.file("s.json")))["objects"][0];
  auto info = nlohmann::json::parse(test::run_sokudo({"info", d_.file("a.sok"), "--json"}).out)["objects"][0];
  EXPECT_EQ(info["shared_payloads"]["bricks"], s["shared_bricks"]);
  EXPECT_EQ(info["shared_payloads"]["bytes_saved"], s["shared_bytes"]);
  EXPECT_GE(s["shared_bricks"].get<uint64_t>(), 62u);
  // What was written is what the levels hold, less what they share.
  EXPECT_EQ(s["payload_bytes"].get<uint64_t>() + s["shared_bytes"].get<uint64_t>(), info["bytes_stored"]);
  const std::vector<unsigned char> bytes(reinterpret_cast<const unsigned char*>(data_.data()),
                                         reinterpret_cast<const unsigned char*>(data_.data() + data_.size()));
  ASSERT_EQ(test::run_sokudo({"extract", d_.file("a.sok"), "-o", d_.file("all.raw")}).exit_code, 0);
  EXPECT_TRUE(test::read_file(d_.file("all.raw")) == bytes);
  auto r = test::run_sokudo({"verify", d_.file("a.sok")});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("bricks share the previous time step's payload"), std::string::npos) << r.out;
}

TEST_F(SharedPayloads, TheArchiveIsTheSameForAnyThreadCount) {
  const auto expected = test::read_file(d_.file("a.sok"));
  for (const char* threads : {"1", "2", "3"}) {
    auto args = convert_args(d_);
    args.insert(args.end(), {"--threads", threads, "-o", d_.file("t.sok")});
    ASSERT_EQ(test::run_sokudo(args).exit_code, 0);
    EXPECT_TRUE(test::read_file(d_.file("t.sok")) == expected) << threads << " threads";
  }
}

TEST_F(SharedPayloads, AnExportOfSharedPayloadsImportsBackExactly) {
  auto r = test::run_sokudo({"export", d_.file("a.sok"), "-o", d_.file("e.zarr")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = test::run_sokudo({"volume", d_.file("e.zarr"), "-o", d_.file("b.sok"), "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  ASSERT_EQ(test::run_sokudo({"extract", d_.file("a.sok"), "-o", d_.file("a.raw")}).exit_code, 0);
  ASSERT_EQ(test::run_sokudo({"extract", d_.file("b.sok"), "-o", d_.file("b.raw")}).exit_code, 0);
  EXPECT_TRUE(test::read_file(d_.file("a.raw")) == test::read_file(d_.file("b.raw")));
  EXPECT_EQ(shared_at_level0(d_.file("b.sok")), 9u + 27u + 26u) << "the import shares the same payloads";
}

TEST_F(SharedPayloads, VerifyFindsAShareThatRecordsOtherBytesAndOneBetweenBricks) {
  auto a = test::load_archive(d_.file("a.sok"));
  const auto dirs = a.sections_of_type(uint32_t(sok::SectionType::kBrickDirectory));
  const uint32_t levels = uint32_t(dirs.size() / T);
  // Step 2's brick 0 shares step 1's payload: give it another checksum.
  auto bad = a;
  sok::BrickEntry e = bad.brick(dirs[2 * levels], 0);
  ASSERT_EQ(e.offset, bad.brick(dirs[1 * levels], 0).offset);
  e.checksum ^= 1;
  bad.set_brick(dirs[2 * levels], 0, e);
  bad.rehash();
  test::save_archive(d_.file("bad.sok"), bad);
  auto r = test::run_sokudo({"verify", d_.file("bad.sok")});
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_NE(r.err.find("time 2 level 0 brick 0 shares the payload of time 1 but records another size, codec or "
                       "checksum"),
            std::string::npos)
      << r.err;
  // Step 0's brick 1 pointed at brick 0's payload, described alike: not a share the format allows.
  auto foreign = a;
  const sok::BrickEntry first = foreign.brick(dirs[0], 0);
  sok::BrickEntry second = foreign.brick(dirs[0], 1);
  second.offset = first.offset;
  second.stored_size = first.stored_size;
  second.checksum = first.checksum;
  second.codec = first.codec;
  foreign.set_brick(dirs[0], 1, second);
  foreign.rehash();
  test::save_archive(d_.file("foreign.sok"), foreign);
  r = test::run_sokudo({"verify", d_.file("foreign.sok")});
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_NE(r.err.find("payload overlaps"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("time 0 level 0 brick 1"), std::string::npos) << r.err;
}
