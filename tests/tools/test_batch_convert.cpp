// Batch mode without MPI: --output-dir, job-array parts (--part I/N) and --resume.
#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include "tests/support/test_support.h"

using sokudo::test::TempDir;
namespace test = sokudo::test;

namespace {

void write_scan(const std::string& path, uint32_t seed) {
  std::mt19937 rng(seed);
  std::vector<unsigned char> v(64 * 32 * 40);
  for (auto& x : v) x = (unsigned char)(rng() % 200);
  test::write_file(path, v.data(), v.size());
}

std::vector<std::string> batch_args(const TempDir& d, const std::vector<std::string>& names) {
  std::vector<std::string> a = {"volume"};
  for (const auto& n : names) a.push_back(d.file(n + ".raw"));
  for (const char* s : {"--dims", "64,32,40", "--dtype", "u8", "--output-dir"}) a.push_back(s);
  a.push_back(d.file("out"));
  return a;
}

}  // namespace

TEST(BatchConvert, PartsOfAJobArrayCoverEveryInputOnce) {
  TempDir d;
  const std::vector<std::string> names = {"s0", "s1", "s2", "s3", "s4"};
  for (size_t i = 0; i < names.size(); ++i) write_scan(d.file(names[i] + ".raw"), uint32_t(i));
  test::run_command("mkdir " + test::shell_quote(d.file("out")));
  for (const char* part : {"0/2", "1/2"}) {
    auto a = batch_args(d, names);
    a.insert(a.end(), {"--part", part, "-q"});
    auto r = test::run_sokudo(a);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    if (std::string(part) == "0/2") {
      auto names_out = test::list_dir(d.file("out"));
      std::sort(names_out.begin(), names_out.end());
      EXPECT_EQ(names_out, (std::vector<std::string>{"s0.sok", "s2.sok", "s4.sok"}));
    }
  }
  EXPECT_EQ(test::list_dir(d.file("out")).size(), 5u);
  // Each archive equals a plain conversion of its input.
  auto r = test::run_sokudo(
      {"volume", d.file("s3.raw"), "--dims", "64,32,40", "--dtype", "u8", "-q", "-o", d.file("ref.sok")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(test::read_file(d.file("ref.sok")) == test::read_file(d.file("out/s3.sok")));
}

TEST(BatchConvert, ResumeSkipsVerifiedArchivesAndRedoesDamagedOnes) {
  TempDir d;
  const std::vector<std::string> names = {"a", "b"};
  for (size_t i = 0; i < names.size(); ++i) write_scan(d.file(names[i] + ".raw"), uint32_t(10 + i));
  test::run_command("mkdir " + test::shell_quote(d.file("out")));
  auto a = batch_args(d, names);
  ASSERT_EQ(test::run_sokudo(a).exit_code, 0);
  const auto good_b = test::read_file(d.file("out/b.sok"));
  auto damaged = good_b;
  damaged[damaged.size() / 2] ^= 0xff;
  test::write_file(d.file("out/b.sok"), damaged.data(), damaged.size());
  a.push_back("--resume");
  auto r = test::run_sokudo(a);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("a.sok exists and verifies"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("b.sok exists and verifies"), std::string::npos) << r.out;
  EXPECT_TRUE(test::read_file(d.file("out/b.sok")) == good_b);
}

TEST(BatchConvert, RejectsAMalformedPart) {
  TempDir d;
  write_scan(d.file("a.raw"), 1);
  auto a = batch_args(d, {"a"});
  a.insert(a.end(), {"--part", "2/2"});
  test::run_command("mkdir " + test::shell_quote(d.file("out")));
  auto r = test::run_sokudo(a);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("--part"), std::string::npos) << r.err;
}
