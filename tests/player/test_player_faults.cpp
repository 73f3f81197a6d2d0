// Player faults through the built sokudo-play on lavapipe: a damaged brick is shown as missing,
// logged once, and rendering goes on; the archive replaced on disk while the player has it
// open keeps rendering from the old mapping; an out-of-memory allocation or a lost device
// (injected through SOKUDO_PLAY_FAULT, player/vk_resources.cpp) ends the run with exit code 5,
// the failing call and a plain explanation, and no image; a volume with more bricks than the
// page table addresses is refused (exit 3). Budgets smaller than the data:
// test_player_render.cpp (PlayerBudget.*).
#include <gtest/gtest.h>

#include <chrono>
#include <thread>

#include "formats/archive/archive_format.h"
#include "tests/player/player_test_env.h"
#include "tests/support/archive_surgery.h"
#include "tests/support/test_support.h"

using sokudo::test::play;
using sokudo::test::RunResult;
using sokudo::test::TempDir;
namespace test = sokudo::test;
namespace sok = sokudo::sok;

namespace {

size_t count(const std::string& s, const std::string& needle) {
  size_t n = 0;
  for (size_t p = s.find(needle); p != std::string::npos; p = s.find(needle, p + 1)) ++n;
  return n;
}

}  // namespace

TEST(PlayerFaults, DamagedBrickIsShownMissingLoggedOnceAndRenderingGoesOn) {
  TempDir d;
  const std::string path = test::generated_archive(d, "random", 128, 64, 64);
  auto a = test::load_archive(path);
  // Damage the first stored payload of the coarsest level, which the player always loads (its
  // checksum no longer matches).
  const uint32_t dir = a.sections_of_type(uint32_t(sok::SectionType::kBrickDirectory)).back();
  uint64_t bad = UINT64_MAX;
  for (uint64_t i = 0; i < a.section(dir).count && bad == UINT64_MAX; ++i) {
    if (a.brick(dir, i).state == uint8_t(sok::BrickState::kStored)) bad = i;
  }
  ASSERT_NE(bad, UINT64_MAX);
  a.bytes[a.brick(dir, bad).offset + 17] ^= 0xff;
  test::save_archive(path, a);
  auto r = play({"--headless", path, "--size", "32x32", "--frames", "6", "--orbit", "6", "--mode", "mip", "--out",
                 d.file("m.png")});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(count(r.err, "unreadable"), 1u) << r.err;
  EXPECT_NE(r.err.find("#" + std::to_string(bad)), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("checksum"), std::string::npos) << r.err;
  EXPECT_TRUE(test::file_exists(d.file("m.png")));
}

TEST(PlayerFaults, ArchiveReplacedWhileOpenKeepsRendering) {
  TempDir d;
  const std::string path = test::generated_archive(d, "smooth", 128, 64, 64);
  const std::string other = test::generated_archive(d, "random", 96, 64, 32);
  RunResult r;
  std::thread player([&] {
    r = play({"--headless", path, "--size", "32x32", "--frames", "40", "--orbit", "40", "--budget", "4", "--mode",
              "mip", "--out", d.file("m.png")});
  });
  // Publish another archive over the path while the player runs (rename onto it, as every
  // writer does): the player keeps its mapping of the old file.
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  auto c = test::run_sokudo({"volume", d.file("random.raw"), "--dims", "96,64,32", "--dtype", "u8", "-q", "-o", path});
  player.join();
  EXPECT_EQ(c.exit_code, 0) << c.err;
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(count(r.err, "unreadable"), 0u) << r.err;
  EXPECT_TRUE(test::file_exists(d.file("m.png")));
  (void)other;
}

TEST(PlayerFaults, OutOfDeviceMemoryIsReportedClearlyAndExitsFive) {
  TempDir d;
  const std::string path = test::generated_archive(d, "smooth", 64, 64, 64);
  // The first allocation (at start-up) and a later one (after the first resources exist).
  for (const char* fault : {"oom:1", "oom:3"}) {
    SCOPED_TRACE(fault);
    auto r = play({"--headless", path, "--size", "32x32", "--frames", "4", "--mode", "mip", "--out", d.file("m.png")},
                  fault);
    EXPECT_EQ(r.exit_code, 5) << r.err;
    EXPECT_NE(r.err.find("vkAllocateMemory"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("VK_ERROR_OUT_OF_DEVICE_MEMORY"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("out of GPU memory"), std::string::npos) << r.err;
    EXPECT_FALSE(test::file_exists(d.file("m.png")));
  }
}

TEST(PlayerFaults, DeviceLostIsReportedClearlyAndExitsFive) {
  TempDir d;
  const std::string path = test::generated_archive(d, "smooth", 64, 64, 64);
  // The first submission, and one after frames have been drawn.
  for (const char* fault : {"lost:1", "lost:4"}) {
    SCOPED_TRACE(fault);
    auto r = play({"--headless", path, "--size", "32x32", "--frames", "8", "--orbit", "8", "--mode", "mip", "--out",
                   d.file("m.png")},
                  fault);
    EXPECT_EQ(r.exit_code, 5) << r.err;
    EXPECT_NE(r.err.find("vkQueueSubmit"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("VK_ERROR_DEVICE_LOST"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("device was lost"), std::string::npos) << r.err;
    EXPECT_FALSE(test::file_exists(d.file("m.png")));
  }
}

// A paged archive of 65536^3 voxels (an unallocated HDF5 dataset: 4.9e9 bricks over its levels,
// nearly all absent) is more than the player's 32-bit page table addresses: refused with the
// count and exit 3, not wrapped into a wrong table.
TEST(PlayerFaults, AVolumeBeyondThePageTableIsRefusedWithItsBrickCount) {
  TempDir d;
  auto r = test::run_python("write_hdf5_volume.py", {d.file("huge.h5"), "--shape", "65536,65536,65536", "--dtype", "u1",
                                                     "--chunks", "64,64,64", "--unwritten"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = test::run_sokudo({"volume", d.file("huge.h5"), "-o", d.file("huge.sok"), "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = play({"--headless", d.file("huge.sok"), "--size", "32x32", "--out", d.file("m.png")});
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_NE(r.err.find("bricks over its levels"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("at most 4294967294"), std::string::npos) << r.err;
  EXPECT_FALSE(test::file_exists(d.file("m.png")));
}
