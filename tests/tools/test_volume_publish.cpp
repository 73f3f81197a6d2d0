// Crash safety and bounded memory of `sokudo volume`, through the built binary.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <random>
#include <thread>

#include "tests/support/test_support.h"

using namespace sokudo;
using sokudo::test::TempDir;

namespace {

// Writes a u16 volume of X*Y*Z with CT-like content (noise plus a bright slab) one slice at a time.
void write_ct_like(const std::string& path, uint64_t X, uint64_t Y, uint64_t Z) {
  FILE* f = std::fopen(path.c_str(), "wb");
  ASSERT_TRUE(f);
  std::mt19937 rng(9);
  // 37 distinct slices (not a divisor of the brick depth) repeated through the depth.
  std::vector<uint16_t> block(X * Y * 37);
  for (uint64_t i = 0; i < block.size(); ++i) {
    const int64_t x = int64_t(i % X), y = int64_t((i / X) % Y);
    const bool inside =
        (x - int64_t(X) / 2) * (x - int64_t(X) / 2) + (y - int64_t(Y) / 2) * (y - int64_t(Y) / 2) < int64_t(X * Y / 8);
    block[i] = uint16_t((inside ? 2000 : 100) + (rng() & 63));
  }
  for (uint64_t z = 0; z < Z; ++z) {
    const uint16_t* slice = block.data() + (z % 37) * X * Y;
    ASSERT_EQ(std::fwrite(slice, 2, X * Y, f), X * Y);
  }
  std::fclose(f);
}

bool has_temporary(const std::string& dir) {
  for (const auto& n : test::list_dir(dir)) {
    if (n.find(".tmp.") != std::string::npos) return true;
  }
  return false;
}

}  // namespace

TEST(Publish, SigkillDuringConversionLeavesNothingAtTheDestination) {
  TempDir d;
  write_ct_like(d.file("in.raw"), 256, 256, 256);
  const std::string out = d.file("a.sok");
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    const std::string bin = test::sokudo_bin();
    execl(bin.c_str(), bin.c_str(), "volume", d.file("in.raw").c_str(), "--dims", "256,256,256", "--dtype", "u16",
          "--zstd-level", "19", "-q", "-o", out.c_str(), (char*)nullptr);
    _exit(127);
  }
  // Kill it once the temporary file exists, i.e. in the middle of writing.
  bool seen = false;
  for (int i = 0; i < 2000 && !seen; ++i) {
    seen = has_temporary(d.path());
    if (!seen) std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  kill(pid, SIGKILL);
  int st = 0;
  waitpid(pid, &st, 0);
  ASSERT_TRUE(seen) << "the conversion finished before it could be killed";
  ASSERT_TRUE(WIFSIGNALED(st));
  EXPECT_FALSE(test::file_exists(out));
  // The next run publishes and removes the dead run's temporary.
  auto r = test::run_sokudo({"volume", d.file("in.raw"), "--dims", "256,256,256", "--dtype", "u16", "-q", "-o", out});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(test::file_exists(out));
  EXPECT_FALSE(has_temporary(d.path()));
  EXPECT_EQ(test::run_sokudo({"verify", out, "-q"}).exit_code, 0);
}

TEST(Publish, FileSizeLimitGivesAClearErrorAndLeavesNoFile) {
  TempDir d;
  write_ct_like(d.file("in.raw"), 128, 128, 64);
  // ulimit -f counts 1 KiB blocks: 64 KiB is far less than the archive needs.
  auto r = test::run_command("ulimit -f 64; " + test::shell_quote(test::sokudo_bin()) + " volume " +
                             test::shell_quote(d.file("in.raw")) + " --dims 128,128,64 --dtype u16 --codec none -o " +
                             test::shell_quote(d.file("a.sok")));
  EXPECT_EQ(r.exit_code, 4) << r.err;
  EXPECT_NE(r.err.find("a.sok"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("File too large"), std::string::npos) << r.err;
  EXPECT_EQ(test::list_dir(d.path()), std::vector<std::string>{"in.raw"});
}

TEST(Publish, FailedConversionKeepsThePreviousArchive) {
  TempDir d;
  write_ct_like(d.file("in.raw"), 64, 64, 64);
  const std::string out = d.file("a.sok");
  ASSERT_EQ(
      test::run_sokudo({"volume", d.file("in.raw"), "--dims", "64,64,64", "--dtype", "u16", "-q", "-o", out}).exit_code,
      0);
  const auto before = test::read_file(out);
  auto r = test::run_command("ulimit -f 16; " + test::shell_quote(test::sokudo_bin()) + " volume " +
                             test::shell_quote(d.file("in.raw")) + " --dims 64,64,64 --dtype u16 --codec none -q -o " +
                             test::shell_quote(out));
  EXPECT_EQ(r.exit_code, 4) << r.err;
  EXPECT_EQ(test::read_file(out), before);
  EXPECT_FALSE(has_temporary(d.path()));
}

// Under ASan freed memory waits in a quarantine (256 MiB by default) before reuse, so the peak RSS
// grows with the bytes a run has freed, not with what it holds: the memory test turns the
// quarantine off for the converter it measures (other ASan checks stay on).
static std::string asan_without_quarantine() {
#if defined(__SANITIZE_ADDRESS__)
  const std::string asan = test::env_or("ASAN_OPTIONS", "");
  return "ASAN_OPTIONS=" +
         test::shell_quote((asan.empty() ? "" : asan + ":") +
                           "quarantine_size_mb=0:thread_local_quarantine_size_kb=0") +
         " ";
#else
  return "";
#endif
}

TEST(Memory, PeakDoesNotGrowWithTheVolumeDepth) {
  TempDir d;
  write_ct_like(d.file("short.raw"), 512, 512, 256);
  write_ct_like(d.file("deep.raw"), 512, 512, 2048);
  uint64_t peak[2] = {0, 0};
  const char* names[2] = {"short", "deep"};
  const char* depth[2] = {"512,512,256", "512,512,2048"};
  for (int i = 0; i < 2; ++i) {
    const std::string js = d.file(std::string(names[i]) + ".json");
    std::string cmd = test::shell_quote(test::sokudo_bin());
    for (const std::string& a :
         {std::string("volume"), d.file(std::string(names[i]) + ".raw"), std::string("--dims"), std::string(depth[i]),
          std::string("--dtype"), std::string("u16"), std::string("-q"), std::string("-o"),
          d.file(std::string(names[i]) + ".sok"), std::string("--summary-json"), js})
      cmd += " " + test::shell_quote(a);
    auto r = test::run_command(asan_without_quarantine() + cmd);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const auto bytes = test::read_file(js);
    peak[i] = nlohmann::json::parse(std::string(bytes.begin(), bytes.end()))["peak_rss_bytes"];
  }
  // 8x the depth (1 GiB of input) within the shallow run's peak plus 16 MiB.
  EXPECT_LE(peak[1], peak[0] + (16u << 20)) << "short " << peak[0] << " deep " << peak[1];
  std::printf("peak RSS: 512x512x256 %llu bytes, 512x512x2048 %llu bytes\n", (unsigned long long)peak[0],
              (unsigned long long)peak[1]);
}
