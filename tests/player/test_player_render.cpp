// sokudo-play --headless through the built binary on lavapipe, checked against independent numpy
// references (tests/scripts/player_images.py). Images are small: lavapipe ray-marches on the CPU.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <fstream>
#include <map>
#include <string>
#include <vector>

#include "tests/player/player_test_env.h"
#include "tests/support/test_support.h"

using sokudo::test::generated_archive;
using sokudo::test::play;
using sokudo::test::read_json;
using sokudo::test::RunResult;
using sokudo::test::TempDir;

namespace {

RunResult images(const std::vector<std::string>& args) { return sokudo::test::run_python("player_images.py", args); }

void expect_same(const std::string& a, const std::string& b, int tol) {
  auto r = images({"diff", a, b, std::to_string(tol)});
  EXPECT_EQ(r.exit_code, 0) << r.out << r.err;
}

const std::vector<std::string> kMipTopDown = {"--headless", "--view", "+z", "--ortho",    "--mode",
                                              "mip",        "--step", "1",  "--no-jitter"};

}  // namespace

TEST(PlayerMip, MatchesMaxOverZAtVoxelCentres) {
  TempDir d;
  const std::string sok = generated_archive(d, "random", 150, 80, 70);  // 3x3x3 bricks, partial edges
  auto args = kMipTopDown;
  args.insert(args.end(), {sok, "--size", "150x80", "--window", "0:255", "--out", d.file("m.png")});
  auto r = play(args);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = images({"mip", d.file("random.raw"), "150", "80", "70", d.file("m.png"), "0", "255", "1", "1"});
  EXPECT_EQ(r.exit_code, 0) << r.out << r.err;
}

TEST(PlayerMip, IsSeamlessBetweenVoxelsAndAcrossBrickBorders) {
  TempDir d;
  const std::string sok = generated_archive(d, "smooth", 200, 100, 90);
  auto args = kMipTopDown;
  args.insert(args.end(), {sok, "--size", "400x200", "--window", "20:230", "--out", d.file("m.png")});
  auto r = play(args);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = images({"mip", d.file("smooth.raw"), "200", "100", "90", d.file("m.png"), "20", "230", "2", "2"});
  EXPECT_EQ(r.exit_code, 0) << r.out << r.err;
}

TEST(PlayerMip, MatchesRealNiftiVolume) {
  const std::string nii = sokudo::test::test_data("volumes/itk_KmeansTest_T1.nii.gz");
  if (nii.empty() || !sokudo::test::file_exists(nii)) FAIL() << "tests/data missing";
  TempDir d;
  auto r = sokudo::test::run_sokudo({"volume", nii, "-o", d.file("k.sok"), "-q"});
  ASSERT_EQ(r.exit_code, 0) << "the real NIfTI volume did not convert: " << r.err;
  r = images({"nifti-raw", nii, d.file("k.f32")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  int x, y, z;
  double lo, hi;
  ASSERT_EQ(std::sscanf(r.out.c_str(), "%d %d %d %lf %lf", &x, &y, &z, &lo, &hi), 5);
  const std::string win = std::to_string(lo) + ":" + std::to_string(hi);
  // The file's sform is a coronal one (world x = -2 voxel x, world y = 3 voxel z - 254, world z =
  // 2 voxel y): the world +y view looks along voxel +z with columns = voxel +x and rows = voxel +y,
  // each world pixel one voxel, so the picture is numpy's max over voxel z exactly.
  for (int scale : {1, 2}) {
    std::vector<std::string> args = {"--headless", "--view", "+y", "--ortho",    "--mode",
                                     "mip",        "--step", "1",  "--no-jitter"};
    const std::string size = std::to_string(x * scale) + "x" + std::to_string(y * scale);
    args.insert(args.end(), {d.file("k.sok"), "--size", size, "--window", win, "--out", d.file("k.png")});
    r = play(args);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    r = images({"mip", d.file("k.f32"), std::to_string(x), std::to_string(y), std::to_string(z), d.file("k.png"),
                std::to_string(lo), std::to_string(hi), std::to_string(scale), scale == 1 ? "1" : "2"});
    EXPECT_EQ(r.exit_code, 0) << "scale " << scale << ": " << r.out << r.err;
  }
}

TEST(PlayerMip, PlaysTheRequestedTimeStepOf4DArchive) {
  TempDir d;
  // Two time steps: t=0 from one generated volume, t=1 from another.
  ASSERT_EQ(images({"volume", "random", "70", "40", "33", d.file("t0.raw")}).exit_code, 0);
  ASSERT_EQ(images({"volume", "smooth", "70", "40", "33", d.file("t1.raw")}).exit_code, 0);
  auto a = sokudo::test::read_file(d.file("t0.raw")), b = sokudo::test::read_file(d.file("t1.raw"));
  a.insert(a.end(), b.begin(), b.end());
  sokudo::test::write_file(d.file("4d.raw"), a.data(), a.size());
  auto r = sokudo::test::run_sokudo(
      {"volume", d.file("4d.raw"), "--dims", "70,40,33,2", "--dtype", "u8", "-o", d.file("4d.sok"), "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto args = kMipTopDown;
  args.insert(args.end(),
              {d.file("4d.sok"), "--time", "1", "--size", "70x40", "--window", "0:255", "--out", d.file("m.png")});
  r = play(args);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = images({"mip", d.file("t1.raw"), "70", "40", "33", d.file("m.png"), "0", "255", "1", "1"});
  EXPECT_EQ(r.exit_code, 0) << r.out << r.err;
}

TEST(PlayerMip, PlaybackStreamsABrickRepeatedAcrossTimeStepsOnce) {
  // Four time steps of the same voxels: the converter stores each payload once
  // (tools/payload_sharing.h) and the player keys every brick by the first step, so playing all
  // four (one per view, --play) uploads what one step needs; four different steps upload more.
  TempDir d;
  ASSERT_EQ(images({"volume", "random", "140", "40", "33", d.file("t0.raw")}).exit_code, 0);
  ASSERT_EQ(images({"volume", "smooth", "140", "40", "33", d.file("t1.raw")}).exit_code, 0);
  const auto a = sokudo::test::read_file(d.file("t0.raw")), b = sokudo::test::read_file(d.file("t1.raw"));
  std::vector<unsigned char> same, varied;
  for (int t = 0; t < 4; ++t) {
    same.insert(same.end(), a.begin(), a.end());
    varied.insert(varied.end(), (t % 2 ? b : a).begin(), (t % 2 ? b : a).end());
  }
  varied[varied.size() - 1] ^= 1;  // step 3 differs from step 1 in one voxel (one brick)
  std::map<std::string, uint64_t> uploaded;
  for (const auto& [name, data] :
       {std::pair<std::string, const std::vector<unsigned char>&>{"same", same}, {"varied", varied}}) {
    sokudo::test::write_file(d.file(name + ".raw"), data.data(), data.size());
    auto r = sokudo::test::run_sokudo(
        {"volume", d.file(name + ".raw"), "--dims", "140,40,33,4", "--dtype", "u8", "-o", d.file(name + ".sok"), "-q"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    auto args = kMipTopDown;
    args.insert(args.end(), {d.file(name + ".sok"), "--frames", "4", "--play", "--settle", "--size", "140x40",
                             "--window", "0:255", "--out", d.file(name + ".png"), "--stats", d.file(name + ".json")});
    r = play(args);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    uploaded[name] = read_json(d.file(name + ".json"))["bricks_uploaded"].get<uint64_t>();
  }
  // One step alone, for what a single step needs.
  auto args = kMipTopDown;
  args.insert(args.end(), {d.file("same.sok"), "--frames", "4", "--settle", "--size", "140x40", "--window", "0:255",
                           "--stats", d.file("one.json")});
  ASSERT_EQ(play(args).exit_code, 0);
  const uint64_t one = read_json(d.file("one.json"))["bricks_uploaded"].get<uint64_t>();
  EXPECT_GT(one, 0u);
  EXPECT_EQ(uploaded["same"], one) << "a brick repeated in every step is streamed once";
  EXPECT_GT(uploaded["varied"], 2 * one) << "steps 0/2 and 1 differ: their bricks are streamed each";
  // The last view shows step 3, which is step 0's voxels.
  auto r = images({"mip", d.file("t0.raw"), "140", "40", "33", d.file("same.png"), "0", "255", "1", "1"});
  EXPECT_EQ(r.exit_code, 0) << r.out << r.err;
}

class PlayerSkip : public ::testing::TestWithParam<std::vector<std::string>> {};

// base with skipping (skip.png, skip.json) and with --no-skip (noskip.*): both complete, images
// equal within one grey level.
void play_with_and_without_skipping(const TempDir& d, const std::vector<std::string>& base) {
  auto with = base, without = base;
  with.insert(with.end(), {"--out", d.file("skip.png"), "--stats", d.file("skip.json")});
  without.insert(without.end(), {"--no-skip", "--out", d.file("noskip.png"), "--stats", d.file("noskip.json")});
  auto r = play(with);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = play(without);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  expect_same(d.file("skip.png"), d.file("noskip.png"), 1);
}

TEST_P(PlayerSkip, ImagesWithAndWithoutSkippingAgree) {
  TempDir d;
  // 6 x 6 x 6 bricks: the corners' bricks and all their neighbours are air, so there is
  // something to skip (a brick's range is dilated by its neighbours'; at 3 x 3 x 3 bricks every
  // brick touches the shell and nothing could be skipped).
  const std::string sok = generated_archive(d, "sphere", 384, 192, 192, {"--empty-below", "0"});
  std::vector<std::string> base = {"--headless", sok, "--size", "96x96"};
  base.insert(base.end(), GetParam().begin(), GetParam().end());
  ASSERT_NO_FATAL_FAILURE(play_with_and_without_skipping(d, base));
  // The sphere's corners are air: skipping must have had bricks to leap over, and --no-skip none.
  EXPECT_GT(read_json(d.file("skip.json"))["bricks_skippable"].get<uint64_t>(), 0u);
  EXPECT_EQ(read_json(d.file("noskip.json"))["bricks_skippable"].get<uint64_t>(), 0u);
  auto nonblank = images({"nonblank", d.file("skip.png")});
  EXPECT_EQ(nonblank.exit_code, 0) << nonblank.out;
}

INSTANTIATE_TEST_SUITE_P(
    Modes, PlayerSkip,
    ::testing::Values(std::vector<std::string>{"--mode", "dvr", "--tf", "bone", "--window", "0:255"},
                      std::vector<std::string>{"--mode", "dvr", "--tf", "grey", "--shade", "on", "--window", "0:255"},
                      std::vector<std::string>{"--mode", "mip", "--window", "60:255"},
                      std::vector<std::string>{"--mode", "iso", "--iso", "120", "--window", "0:255"},
                      std::vector<std::string>{"--mode", "dvr", "--tf", "hot", "--view", "+x", "--ortho", "--no-jitter",
                                               "--window", "0:255"}),
    [](const auto& p) { return p.param[1] + std::to_string(p.index); });

// Bricks whose own range is clear but whose neighbours' is not: kept by the ranges, then skipped
// (and not uploaded) once their voxels with the one-voxel apron show them clear, or two voxels
// around when gradients are taken (shading, iso). The "step" volume has content up to a brick
// border in x (the next brick's apron holds content: it must stay), two voxels short of one in y
// (the next brick goes in every mode) and one voxel short in z (the next brick goes unshaded, but
// a gradient one voxel off a lit sample reads it: it must stay with shading). Skipping them must
// change nothing, and every frame must complete.
class PlayerSkipByVoxels : public ::testing::TestWithParam<std::vector<std::string>> {};

TEST_P(PlayerSkipByVoxels, ImagesEqualTheUnskippedOnesWithFewerBricksUploaded) {
  TempDir d;
  const std::string sok = generated_archive(d, "step", 384, 192, 192);
  std::vector<std::string> base = {"--headless", sok, "--size", "160x160", "--zoom", "3"};
  base.insert(base.end(), GetParam().begin(), GetParam().end());
  ASSERT_NO_FATAL_FAILURE(play_with_and_without_skipping(d, base));
  const auto skip = read_json(d.file("skip.json")), noskip = read_json(d.file("noskip.json"));
  EXPECT_GT(skip["bricks_clear_by_voxels"].get<uint64_t>(), 0u);
  EXPECT_EQ(noskip["bricks_clear_by_voxels"].get<uint64_t>(), 0u);
  const uint64_t up = skip["bricks_uploaded"].get<uint64_t>(), all = noskip["bricks_uploaded"].get<uint64_t>();
  if (skip["residency"] == "atlas")
    EXPECT_LT(up, all);
  else  // a contiguous residency keeps them for its neighbours' filtering; the rays leap them
    EXPECT_LE(up, all);
}

INSTANTIATE_TEST_SUITE_P(
    Modes, PlayerSkipByVoxels,
    ::testing::Values(std::vector<std::string>{"--mode", "dvr", "--tf", "bone", "--shade", "on", "--window", "0:255"},
                      std::vector<std::string>{"--mode", "iso", "--iso", "120", "--shade", "on", "--window", "0:255",
                                               "--view", "+x"},
                      std::vector<std::string>{"--mode", "mip", "--window", "60:255", "--view", "-y"}),
    [](const auto& p) { return p.param[1] + std::to_string(p.index); });

// iso compares each sample with the one before, which a leap forgets: with steps longer than a
// voxel the sample before a leap can lie beyond what the skip rules looked at (seen: up to 404
// pixels of the step volume differed at --step 3 and 4). Such steps draw without leaps.
TEST(PlayerSkip, IsoWithStepsLongerThanAVoxelLeapsNothing) {
  TempDir d;
  const std::string sok = generated_archive(d, "step", 384, 192, 192);
  ASSERT_NO_FATAL_FAILURE(play_with_and_without_skipping(
      d, {"--headless", sok, "--size", "160x160", "--zoom", "3", "--mode", "iso", "--iso", "120", "--step", "4",
          "--shade", "off", "--window", "0:255", "--view", "-z"}));
  EXPECT_EQ(read_json(d.file("skip.json"))["bricks_skippable"].get<uint64_t>(), 0u);
  EXPECT_EQ(read_json(d.file("skip.json"))["bricks_clear_by_voxels"].get<uint64_t>(), 0u);
}

TEST(PlayerStreaming, EvictionAndRestreamingChangeNothing) {
  TempDir d;
  const std::string sok = generated_archive(d, "smooth", 256, 128, 128);
  // A close full turn under a small budget evicts bricks on the far side and re-streams them on
  // the way back. --settle completes every view before the camera moves, so what streams follows
  // the camera, not the speed of the machine.
  std::vector<std::string> path = {"--headless", sok,  "--size", "64x64", "--zoom", "2.5",       "--frames", "25",
                                   "--orbit",    "15", "--mode", "dvr",   "--tf",   "cool-warm", "--settle"};
  auto small = path, big = path;
  small.insert(small.end(),
               {"--budget", "11", "--evict-after", "2", "--out", d.file("small.png"), "--stats", d.file("small.json")});
  big.insert(big.end(), {"--budget", "256", "--out", d.file("big.png"), "--stats", d.file("big.json")});
  auto r = play(small);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = play(big);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  expect_same(d.file("small.png"), d.file("big.png"), 1);
  auto s = read_json(d.file("small.json")), b = read_json(d.file("big.json"));
  EXPECT_LE(s["gpu_bytes_peak"].get<uint64_t>(), s["budget_bytes"].get<uint64_t>());
  // The small budget had to upload bricks again after evicting them; the big one never did.
  EXPECT_GT(s["bricks_reuploaded"].get<uint64_t>(), 0u) << s.dump();
  EXPECT_EQ(b["bricks_reuploaded"].get<uint64_t>(), 0u) << b.dump();
}

TEST(PlayerBudget, PeakStaysWithinEveryBudgetOverAnOrbit) {
  TempDir d;
  const std::string sok = generated_archive(d, "smooth", 256, 128, 128);
  for (const char* mib : {"4", "8", "32"}) {
    auto r = play({"--headless", sok, "--size", "48x48", "--frames", "60", "--orbit", "6", "--budget", mib, "--stats",
                   d.file("s.json"), "--mode", "mip"});
    ASSERT_EQ(r.exit_code, 0) << mib << " MiB: " << r.err;
    auto j = read_json(d.file("s.json"));
    EXPECT_EQ(j["frames"].get<int>() >= 60, true);
    EXPECT_LE(j["gpu_bytes_peak"].get<uint64_t>(), j["budget_bytes"].get<uint64_t>()) << mib << " MiB";
  }
}

TEST(PlayerBudget, RendersAnArchiveTenTimesLargerThanTheBudget) {
  TempDir d;
  const std::string sok = generated_archive(d, "random", 512, 256, 256);  // 32 MiB of incompressible voxels
  auto r = play({"--headless", sok, "--size", "64x64", "--budget", "3", "--mode", "mip", "--out", d.file("m.png"),
                 "--stats", d.file("s.json")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto j = read_json(d.file("s.json"));
  EXPECT_GE(sokudo::test::read_file(sok).size(), 10 * j["budget_bytes"].get<uint64_t>());
  EXPECT_LE(j["gpu_bytes_peak"].get<uint64_t>(), j["budget_bytes"].get<uint64_t>());
  EXPECT_GE(j["first_complete_frame_ms"].get<double>(), 0.0);
  EXPECT_EQ(images({"nonblank", d.file("m.png")}).exit_code, 0);
}

TEST(PlayerStats, JsonHasEveryField) {
  TempDir d;
  const std::string sok = generated_archive(d, "smooth", 100, 60, 40);
  auto r = play({"--headless", sok, "--size", "32x32", "--frames", "3", "--stats", d.file("s.json")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto j = read_json(d.file("s.json"));
  for (const char* k :
       {"renderer", "residency", "frames", "frame_ms_p50", "frame_ms_p95", "first_complete_frame_ms", "bricks_visible",
        "bricks_resident", "bricks_uploaded", "bricks_reuploaded", "bytes_streamed", "gpu_bytes_peak", "budget_bytes"})
    EXPECT_TRUE(j.contains(k)) << k;
  EXPECT_GE(j["frames"].get<int>(), 3);
  EXPECT_GT(j["bytes_streamed"].get<uint64_t>(), 0u);
  EXPECT_EQ(j["renderer"], j["residency"]);
}

// Headless, a view that must end complete is streamed before it is drawn (PlayerSession::prefetch):
// the first complete frame is the first render, although the view needs several staging batches
// (140 level-0 bricks, 32 per batch), and it is the picture several streaming frames reach.
TEST(PlayerFirstFrame, AViewNeedingManyBatchesIsCompleteAtItsFirstRender) {
  TempDir d;
  const std::string sok = generated_archive(d, "smooth", 300, 200, 100);
  auto one = play({"--headless", sok, "--size", "256x256", "--stats", d.file("one.json"), "--out", d.file("one.png")});
  ASSERT_EQ(one.exit_code, 0) << one.err;
  auto j = read_json(d.file("one.json"));
  EXPECT_EQ(j["frames"].get<int>(), 1);
  EXPECT_GT(j["bricks_uploaded"].get<uint64_t>(), 64u) << "the view must need more than two staging batches";
  // Two frames drawn while the bricks stream in, then the same view completed.
  auto three = play({"--headless", sok, "--size", "256x256", "--frames", "3", "--stats", d.file("three.json"), "--out",
                     d.file("three.png")});
  ASSERT_EQ(three.exit_code, 0) << three.err;
  EXPECT_EQ(read_json(d.file("three.json"))["frames"].get<int>(), 3);
  EXPECT_EQ(sokudo::test::read_file(d.file("one.png")), sokudo::test::read_file(d.file("three.png")));
}

// Mesa 22.3's lavapipe has neither sparse binding nor mesh shaders, Mesa 25.0's has both: the
// list says so, with the reason, for the driver the suite runs on.
namespace {
// The line of `out` that starts with `name` followed by two spaces ("" if none).
std::string line_of(const std::string& out, const std::string& name) {
  for (size_t at = 0; at < out.size();) {
    size_t end = out.find('\n', at);
    if (end == std::string::npos) end = out.size();
    if (out.compare(at, name.size() + 2, name + "  ") == 0) return out.substr(at, end - at);
    at = end + 1;
  }
  return "";
}
}  // namespace

TEST(PlayerRenderers, ListSaysWhetherEachIsSupportedAndWhy) {
  auto r = play({"--list-renderers"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("atlas  priority 10  supported: yes"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("meshlet-compute  priority 10  supported: yes  - meshes:"), std::string::npos) << r.out;
  if (sokudo::test::suite_driver() == sokudo::test::Driver::kMesa25) {
    EXPECT_NE(r.out.find("Mesa 25.0"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("sparse  priority 20  supported: yes"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("meshlet-mesh-shader  priority 20  supported: yes"), std::string::npos) << r.out;
  } else {
    // lavapipe is a CPU device: the hardware entries are listed after the portable ones, saying so.
    const std::string sparse = line_of(r.out, "sparse"), mesh = line_of(r.out, "meshlet-mesh-shader");
    EXPECT_NE(sparse.find("priority 20 (CPU device: after the portable ones)"), std::string::npos) << r.out;
    EXPECT_NE(sparse.find("supported: no (no sparseBinding)"), std::string::npos) << r.out;
    EXPECT_NE(mesh.find("supported: no (no VK_EXT_mesh_shader"), std::string::npos) << r.out;
    EXPECT_LT(r.out.find("\natlas  "), r.out.find("\nsparse  ")) << r.out;
  }
}

// Forcing sparse: it renders where the device has sparse residency, and fails cleanly (exit 3,
// "not supported") where it has not.
TEST(PlayerRenderers, ForcedSparseRendersOrFailsCleanly) {
  TempDir d;
  const std::string sok = generated_archive(d, "smooth", 64, 32, 32);
  auto r = play({"--headless", sok, "--renderer", "sparse", "--size", "16x16", "--stats", d.file("s.json")});
  if (sokudo::test::suite_driver() == sokudo::test::Driver::kMesa25) {
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_EQ(read_json(d.file("s.json"))["renderer"], "sparse");
  } else {
    EXPECT_EQ(r.exit_code, 3) << r.err;
    EXPECT_NE(r.err.find("not supported"), std::string::npos) << r.err;
  }
}

TEST(PlayerCli, RejectsBadArgumentsAndMissingArchives) {
  TempDir d;
  auto r = play({"--headless", d.file("missing.sok")});
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("missing.sok"), std::string::npos) << r.err;
  r = play({"--headless", d.file("missing.sok"), "--size", "12by3"});
  EXPECT_EQ(r.exit_code, 1) << r.err;
  r = play({"--help"});
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find("Window controls"), std::string::npos);
  sokudo::test::write_file(d.file("bad.lut"), "1 0 0\n", 6);
  const std::string sok = generated_archive(d, "smooth", 64, 32, 32);
  r = play({"--headless", sok, "--lut", d.file("bad.lut")});
  EXPECT_EQ(r.exit_code, 2) << r.err;  // a bad --lut file is a bad input
  EXPECT_NE(r.err.find("bad.lut:1"), std::string::npos) << r.err;
}

TEST(PlayerTransfer, LutFileDrivesTheColours) {
  TempDir d;
  const std::string sok = generated_archive(d, "smooth", 64, 32, 32);
  const std::string lut = "# red ramp\n0 0 0 0\n255 0 0 128\n";
  sokudo::test::write_file(d.file("red.lut"), lut.data(), lut.size());
  auto r = play({"--headless", sok, "--size", "32x32", "--lut", d.file("red.lut"), "--out", d.file("r.png")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(images({"nonblank", d.file("r.png")}).exit_code, 0);
}

TEST(PlayerSpacing, AnisotropicVoxelsKeepTheirProportions) {
  // The same physical ball sampled with cubic voxels and with voxels twice as deep: the rays
  // are cast in physical units, so both pictures show the same round silhouette (up to the
  // boundary pixels the coarser z sampling moves).
  TempDir d;
  ASSERT_EQ(images({"ball-nifti", "64", "64", "64", "1", d.file("iso.nii")}).exit_code, 0);
  ASSERT_EQ(images({"ball-nifti", "64", "64", "32", "2", d.file("ani.nii")}).exit_code, 0);
  for (const std::string n : {"iso", "ani"}) {
    auto r = sokudo::test::run_sokudo({"volume", d.file(n + ".nii"), "-o", d.file(n + ".sok"), "-q"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }
  for (const std::vector<std::string>& view :
       {std::vector<std::string>{"--view", "iso"}, std::vector<std::string>{"--view", "+x", "--ortho"},
        std::vector<std::string>{"--view", "-y"}}) {
    for (const std::string n : {"iso", "ani"}) {
      std::vector<std::string> args = {"--headless", d.file(n + ".sok"), "--size", "96x96", "--mode",
                                       "mip",        "--window",         "0:255",  "--out", d.file(n + ".png")};
      args.insert(args.end(), view.begin(), view.end());
      auto r = play(args);
      ASSERT_EQ(r.exit_code, 0) << r.err;
    }
    auto r = images({"silhouettes", d.file("iso.png"), d.file("ani.png"), "0.05"});
    EXPECT_EQ(r.exit_code, 0) << view[1] << ": " << r.out << r.err;
  }
}

TEST(PlayerLod, AVolumeThatFitsUsesTheViewsOwnLevelAndLodBiasCoarsens) {
  TempDir d;
  const std::string sok = generated_archive(d, "smooth", 128, 128, 128);  // 2 x 4 x 4 bricks, 3 levels
  auto r = play({"--headless", sok, "--size", "128x128", "--stats", d.file("b0.json"), "--out", d.file("b0.png")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto b0 = read_json(d.file("b0.json"));
  // Every brick fits the default budget: no headroom rule may coarsen the view.
  EXPECT_EQ(b0["lod_bias"].get<double>(), 0.0);
  r = play({"--headless", sok, "--size", "128x128", "--lod-bias", "1", "--stats", d.file("b1.json"), "--out",
            d.file("b1.png")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto b1 = read_json(d.file("b1.json"));
  EXPECT_EQ(b1["lod_bias"].get<double>(), 1.0);
  EXPECT_LT(b1["bricks_visible"].get<uint64_t>(), b0["bricks_visible"].get<uint64_t>());
  EXPECT_NE(images({"diff", d.file("b0.png"), d.file("b1.png"), "0"}).exit_code, 0)
      << "a coarser level looks different";
}
