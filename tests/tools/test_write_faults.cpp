// Write faults through the built binary: disk full, I/O errors, short writes and fsync failures
// injected by tests/support/fault_inject.c (LD_PRELOAD), SIGKILL at many points, and two
// conversions racing to one destination. Single kill and `ulimit -f`: test_volume_publish.cpp.
//
// The rule under test: a run either publishes one complete archive or leaves the destination
// as it was (absent, or the previous complete archive, byte for byte), says why naming the file,
// exits non-zero, and never leaves a temporary behind that the next run does not clean up.
#include <gtest/gtest.h>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <random>
#include <thread>

#include "tests/support/test_support.h"

using sokudo::test::TempDir;
namespace test = sokudo::test;

namespace {

constexpr const char* kDims = "96,96,80";

// A u16 volume with structure (a sphere over a gradient, a little noise) so bricks are a mix of
// constant and compressed ones; `seed` changes the content.
void write_input(const std::string& path, unsigned seed) {
  const int X = 96, Y = 96, Z = 80;
  std::vector<uint16_t> v(size_t(X) * Y * Z);
  std::mt19937 rng(seed);
  for (int z = 0; z < Z; ++z)
    for (int y = 0; y < Y; ++y)
      for (int x = 0; x < X; ++x) {
        const int dx = x - 48, dy = y - 48, dz = z - 40;
        const bool in = dx * dx + dy * dy + dz * dz < 30 * 30;
        v[(size_t(z) * Y + y) * X + x] = uint16_t(in ? 3000 + (rng() & 255) + seed : (z < 32 ? 0 : 100 + x));
      }
  test::write_file(path, v.data(), v.size() * 2);
}

// "env LD_PRELOAD=<shim> " (plus, in ASan builds, the option that lets the shim come first).
std::string preload() {
  std::string asan;
  if (const char* o = std::getenv("ASAN_OPTIONS")) asan = o;
  return "env ASAN_OPTIONS=" + test::shell_quote(asan + (asan.empty() ? "" : ":") + "verify_asan_link_order=0") +
         " LD_PRELOAD=" + test::shell_quote(SOKUDO_FAULT_SHIM) + " ";
}

// `sokudo volume in -o out` with the fault shim preloaded and `env` (VAR=value ...) set.
test::RunResult convert_with_faults(const std::string& env, const std::string& in, const std::string& out,
                                    const std::string& extra = "") {
  return test::run_command(preload() + env + " " + test::shell_quote(test::sokudo_bin()) + " volume " +
                           test::shell_quote(in) + " --dims " + kDims + " --dtype u16 -q " + extra + " -o " +
                           test::shell_quote(out));
}

test::RunResult convert(const std::string& in, const std::string& out) {
  return test::run_sokudo({"volume", in, "--dims", kDims, "--dtype", "u16", "-q", "-o", out});
}

bool has_temporary(const std::string& dir) {
  for (const auto& n : test::list_dir(dir)) {
    if (n.find(".tmp.") != std::string::npos) return true;
  }
  return false;
}

}  // namespace

TEST(WriteFaults, DiskFullGivesAClearErrorAndPublishesNothing) {
  TempDir d;
  write_input(d.file("in.raw"), 1);
  auto r = convert_with_faults("SOKUDO_FAULT_AFTER=20000 SOKUDO_FAULT_ERRNO=ENOSPC", d.file("in.raw"), d.file("a.sok"));
  EXPECT_EQ(r.exit_code, 4) << r.err;
  EXPECT_NE(r.err.find("a.sok"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("No space left on device"), std::string::npos) << r.err;
  EXPECT_EQ(test::list_dir(d.path()), std::vector<std::string>{"in.raw"});
}

TEST(WriteFaults, DiskFullKeepsThePreviousArchive) {
  TempDir d;
  write_input(d.file("in.raw"), 1);
  write_input(d.file("in2.raw"), 2);
  ASSERT_EQ(convert(d.file("in.raw"), d.file("a.sok")).exit_code, 0);
  const auto before = test::read_file(d.file("a.sok"));
  for (const char* after : {"0", "4096", "70000"}) {
    auto r = convert_with_faults(std::string("SOKUDO_FAULT_AFTER=") + after, d.file("in2.raw"), d.file("a.sok"));
    EXPECT_EQ(r.exit_code, 4) << "after " << after << ": " << r.err;
    EXPECT_NE(r.err.find("No space left on device"), std::string::npos) << r.err;
    EXPECT_EQ(test::read_file(d.file("a.sok")), before) << "after " << after;
    EXPECT_FALSE(has_temporary(d.path()));
  }
}

TEST(WriteFaults, FileTooLargeAndIoErrorsNameTheCause) {
  TempDir d;
  write_input(d.file("in.raw"), 1);
  const std::pair<const char*, const char*> cases[] = {
      {"EFBIG", "File too large"}, {"EIO", "Input/output error"}, {"EDQUOT", "quota exceeded"}};
  for (const auto& [name, text] : cases) {
    auto r = convert_with_faults(std::string("SOKUDO_FAULT_AFTER=50000 SOKUDO_FAULT_ERRNO=") + name, d.file("in.raw"),
                                 d.file("a.sok"));
    EXPECT_EQ(r.exit_code, 4) << name << ": " << r.err;
    EXPECT_NE(r.err.find(text), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("a.sok"), std::string::npos) << r.err;
    EXPECT_EQ(test::list_dir(d.path()), std::vector<std::string>{"in.raw"}) << name;
  }
}

TEST(WriteFaults, ShortWritesAreCompletedAndGiveTheSameArchive) {
  TempDir d;
  write_input(d.file("in.raw"), 3);
  ASSERT_EQ(convert(d.file("in.raw"), d.file("ref.sok")).exit_code, 0);
  auto r = convert_with_faults("SOKUDO_FAULT_SHORT=777", d.file("in.raw"), d.file("a.sok"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(test::read_file(d.file("a.sok")), test::read_file(d.file("ref.sok")));
  EXPECT_EQ(test::run_sokudo({"verify", d.file("a.sok"), "-q"}).exit_code, 0);
}

TEST(WriteFaults, ShortWriteThenDiskFullIsAnError) {
  TempDir d;
  write_input(d.file("in.raw"), 3);
  auto r = convert_with_faults("SOKUDO_FAULT_SHORT=1000 SOKUDO_FAULT_AFTER=30500", d.file("in.raw"), d.file("a.sok"));
  EXPECT_EQ(r.exit_code, 4) << r.err;
  EXPECT_NE(r.err.find("No space left on device"), std::string::npos) << r.err;
  EXPECT_EQ(test::list_dir(d.path()), std::vector<std::string>{"in.raw"});
}

TEST(WriteFaults, FsyncFailureNeverPublishes) {
  TempDir d;
  write_input(d.file("in.raw"), 1);
  write_input(d.file("in2.raw"), 2);
  auto r = convert_with_faults("SOKUDO_FAULT_FSYNC=EIO", d.file("in.raw"), d.file("a.sok"));
  EXPECT_EQ(r.exit_code, 4) << r.err;
  EXPECT_NE(r.err.find("fsync"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("a.sok"), std::string::npos) << r.err;
  EXPECT_FALSE(test::file_exists(d.file("a.sok")));
  EXPECT_FALSE(has_temporary(d.path()));
  // Over a previous archive: it stays as it was.
  ASSERT_EQ(convert(d.file("in.raw"), d.file("a.sok")).exit_code, 0);
  const auto before = test::read_file(d.file("a.sok"));
  r = convert_with_faults("SOKUDO_FAULT_FSYNC=EIO", d.file("in2.raw"), d.file("a.sok"));
  EXPECT_EQ(r.exit_code, 4) << r.err;
  EXPECT_EQ(test::read_file(d.file("a.sok")), before);
  EXPECT_FALSE(has_temporary(d.path()));
}

TEST(WriteFaults, ExtractFsyncFailureNeverPublishes) {
  TempDir d;
  write_input(d.file("in.raw"), 1);
  ASSERT_EQ(convert(d.file("in.raw"), d.file("a.sok")).exit_code, 0);
  auto r =
      test::run_command(preload() + "SOKUDO_FAULT_FSYNC=EIO " + test::shell_quote(test::sokudo_bin()) + " extract " +
                        test::shell_quote(d.file("a.sok")) + " -o " + test::shell_quote(d.file("out.raw")));
  EXPECT_EQ(r.exit_code, 4) << r.err;
  EXPECT_NE(r.err.find("out.raw"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("fsync"), std::string::npos) << r.err;
  EXPECT_FALSE(test::file_exists(d.file("out.raw")));
  EXPECT_FALSE(has_temporary(d.path()));
}

TEST(WriteFaults, SigkillAtManyPointsLeavesNothingOrTheLastCompleteArchive) {
  TempDir d;
  write_input(d.file("a.raw"), 1);
  write_input(d.file("b.raw"), 2);
  ASSERT_EQ(convert(d.file("a.raw"), d.file("ref_a.sok")).exit_code, 0);
  ASSERT_EQ(convert(d.file("b.raw"), d.file("ref_b.sok")).exit_code, 0);
  const auto ref_a = test::read_file(d.file("ref_a.sok")), ref_b = test::read_file(d.file("ref_b.sok"));
  // How long one conversion takes here, to spread the kill points over it (and a bit past it).
  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_EQ(convert(d.file("a.raw"), d.file("timing.sok")).exit_code, 0);
  const auto span_us =
      std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::steady_clock::now() - t0).count();
  const std::string out = d.file("out.sok");
  std::mt19937 rng(12345);
  int killed = 0;
  const std::vector<unsigned char>* expect = nullptr;  // what `out` must hold: nothing yet
  for (int i = 0; i < 12; ++i) {
    const bool second = i % 2;
    const std::string in = d.file(second ? "b.raw" : "a.raw");
    const pid_t pid = fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      const std::string bin = test::sokudo_bin();
      execl(bin.c_str(), bin.c_str(), "volume", in.c_str(), "--dims", kDims, "--dtype", "u16", "-q", "-o", out.c_str(),
            (char*)nullptr);
      _exit(127);
    }
    std::this_thread::sleep_for(std::chrono::microseconds(rng() % uint64_t(span_us * 11 / 10 + 1)));
    kill(pid, SIGKILL);
    int st = 0;
    waitpid(pid, &st, 0);
    if (WIFSIGNALED(st)) {
      ++killed;
    } else {
      ASSERT_EQ(WEXITSTATUS(st), 0);  // finished before the kill: a complete new archive
      expect = second ? &ref_b : &ref_a;
    }
    if (!expect) {
      // Nothing yet, unless this run was killed after its rename: then its complete archive.
      const auto& fresh = second ? ref_b : ref_a;
      if (test::file_exists(out)) {
        EXPECT_TRUE(test::read_file(out) == fresh) << "kill " << i << ": destination is not a complete archive";
        expect = &fresh;
      }
    } else {
      const auto now = test::read_file(out);
      // Either the previous complete archive or, when the kill came after the rename, the new one.
      const auto& fresh = second ? ref_b : ref_a;
      EXPECT_TRUE(now == *expect || now == fresh) << "kill " << i << ": destination is neither complete archive";
      if (now == fresh) expect = &fresh;
    }
  }
  EXPECT_GT(killed, 0) << "no run was killed before it finished";
  // The next run publishes and cleans up every dead run's temporary.
  ASSERT_EQ(convert(d.file("a.raw"), out).exit_code, 0);
  EXPECT_EQ(test::read_file(out), ref_a);
  EXPECT_FALSE(has_temporary(d.path()));
}

TEST(WriteFaults, TwoConversionsToOneDestinationEndWithOneCompleteArchive) {
  TempDir d;
  write_input(d.file("a.raw"), 1);
  write_input(d.file("b.raw"), 2);
  ASSERT_EQ(convert(d.file("a.raw"), d.file("ref_a.sok")).exit_code, 0);
  ASSERT_EQ(convert(d.file("b.raw"), d.file("ref_b.sok")).exit_code, 0);
  const auto ref_a = test::read_file(d.file("ref_a.sok")), ref_b = test::read_file(d.file("ref_b.sok"));
  for (int round = 0; round < 3; ++round) {
    const std::string out = d.file("out" + std::to_string(round) + ".sok");
    test::RunResult ra, rb;
    std::thread ta([&] { ra = convert(d.file("a.raw"), out); });
    std::thread tb([&] { rb = convert(d.file("b.raw"), out); });
    ta.join();
    tb.join();
    EXPECT_EQ(ra.exit_code, 0) << ra.err;
    EXPECT_EQ(rb.exit_code, 0) << rb.err;
    const auto got = test::read_file(out);
    EXPECT_TRUE(got == ref_a || got == ref_b) << "round " << round << ": not one complete archive";
    EXPECT_EQ(test::run_sokudo({"verify", out, "-q"}).exit_code, 0);
  }
  EXPECT_FALSE(has_temporary(d.path()));
}
