// The pipeline cache kept on disk (player/vk_pipeline_cache.h): the file's wrapper refuses every
// damage it names (in-process, no device), and through the built sokudo-play a first launch
// writes the cache, a second loads it, a damaged or foreign file is set aside with the reason in
// the stats and rewritten, --no-pipeline-cache writes nothing, and an unwritable cache directory
// (or a directory where the file should be) costs a note on stderr, never the picture. Images
// are the same byte for byte in every case.
#include <gtest/gtest.h>

#include <cstdlib>
#include <cstring>
#include <filesystem>

#include "player/vk_pipeline_cache.h"
#include "tests/player/player_test_env.h"
#include "tests/support/test_support.h"

using sokudo::test::TempDir;
namespace test = sokudo::test;
namespace vk = sokudo::vk;

namespace {

VkPhysicalDeviceProperties fake_props() {
  VkPhysicalDeviceProperties p{};
  p.vendorID = 0x10005, p.deviceID = 7, p.driverVersion = 0x2503;
  for (uint32_t i = 0; i < VK_UUID_SIZE; ++i) p.pipelineCacheUUID[i] = uint8_t(0xa0 + i);
  return p;
}

// A driver's cache blob for `p`: the Vulkan header, then `extra` bytes.
std::vector<uint8_t> driver_blob(const VkPhysicalDeviceProperties& p, size_t extra) {
  std::vector<uint8_t> b(32 + extra, 0x5a);
  const uint32_t head[4] = {32, VK_PIPELINE_CACHE_HEADER_VERSION_ONE, p.vendorID, p.deviceID};
  std::memcpy(b.data(), head, 16);
  std::memcpy(b.data() + 16, p.pipelineCacheUUID, VK_UUID_SIZE);
  return b;
}

std::string why_refused(const std::vector<uint8_t>& file, const VkPhysicalDeviceProperties& p) {
  std::vector<uint8_t> out;
  std::string why;
  return vk::unwrap_pipeline_cache(file, p, &out, &why) ? "accepted" : why;
}

std::vector<uint8_t> bytes_of(const std::string& path) {
  auto v = test::read_file(path);
  return std::vector<uint8_t>(v.begin(), v.end());
}

void write_bytes(const std::string& path, const std::vector<uint8_t>& b) {
  FILE* f = std::fopen(path.c_str(), "wb");
  ASSERT_TRUE(f);
  std::fwrite(b.data(), 1, b.size(), f);
  std::fclose(f);
}

// Runs the player on `sok` with XDG_CACHE_HOME=cache; returns its stats.
nlohmann::json play_cached(const TempDir& d, const std::string& sok, const std::string& cache, const std::string& png,
                           const std::vector<std::string>& extra = {}, std::string* err = nullptr) {
  setenv("XDG_CACHE_HOME", cache.c_str(), 1);
  std::vector<std::string> args = {"--headless", sok, "--size", "48x40", "--out", png, "--stats", d.file("s.json")};
  args.insert(args.end(), extra.begin(), extra.end());
  auto r = test::play(args);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  if (err) *err = r.err;
  return test::read_json(d.file("s.json"));
}

// The one cache file under cache/sokudo ("" when there is none).
std::string cache_file(const std::string& cache) {
  std::string found;
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator(cache + "/sokudo", ec))
    if (e.path().extension() == ".bin") found = e.path().string();
  return found;
}

}  // namespace

TEST(PipelineCacheFile, RoundTripsAndRefusesEveryDamage) {
  const auto p = fake_props();
  const auto blob = driver_blob(p, 100);
  const auto file = vk::wrap_pipeline_cache(blob);
  std::vector<uint8_t> out;
  std::string why;
  ASSERT_TRUE(vk::unwrap_pipeline_cache(file, p, &out, &why)) << why;
  EXPECT_EQ(out, blob);

  auto flipped = file;
  flipped[file.size() - 3] ^= 1;
  EXPECT_EQ(why_refused(flipped, p), "checksum mismatch");
  EXPECT_EQ(why_refused({file.begin(), file.end() - 1}, p), "truncated or padded");
  auto padded = file;
  padded.push_back(0);
  EXPECT_EQ(why_refused(padded, p), "truncated or padded");
  EXPECT_EQ(why_refused({file.begin(), file.begin() + 10}, p), "not a sokudo cache");
  auto magic = file;
  magic[0] = 'X';
  EXPECT_EQ(why_refused(magic, p), "not a sokudo cache");
  EXPECT_EQ(why_refused(vk::wrap_pipeline_cache(std::vector<uint8_t>(16, 0)), p), "no Vulkan cache header");
  auto version = blob;
  version[4] = 9;
  EXPECT_EQ(why_refused(vk::wrap_pipeline_cache(version), p), "unknown header version");
  // Well-formed, but another device's or driver build's: the vendor, device and UUID each count.
  for (int field : {0, 1, 2}) {
    auto other = p;
    if (field == 0) other.vendorID ^= 1;
    if (field == 1) other.deviceID ^= 1;
    if (field == 2) other.pipelineCacheUUID[15] ^= 1;
    EXPECT_EQ(why_refused(file, other), "written by another device or driver") << field;
  }
}

TEST(PipelineCacheFile, DirectoryAndNameFollowXdgAndTheDevice) {
  EXPECT_EQ(vk::pipeline_cache_dir("/x/cache", "/home/u"), "/x/cache/sokudo");
  EXPECT_EQ(vk::pipeline_cache_dir(nullptr, "/home/u"), "/home/u/.cache/sokudo");
  EXPECT_EQ(vk::pipeline_cache_dir("relative", "/home/u"), "/home/u/.cache/sokudo");  // invalid per XDG: ignored
  EXPECT_EQ(vk::pipeline_cache_dir("", ""), "");
  auto p = fake_props();
  const std::string a = vk::pipeline_cache_file_name(p);
  EXPECT_EQ(a, "pipelines-10005-0007-00002503-a0a1a2a3a4a5a6a7a8a9aaabacadaeaf.bin");
  p.driverVersion += 1;
  EXPECT_NE(vk::pipeline_cache_file_name(p), a);
}

TEST(PipelineCache, SecondLaunchLoadsWhatTheFirstWrote) {
  TempDir d;
  const std::string sok = test::generated_archive(d, "ball", 64, 48, 40);
  const std::string cache = d.file("cache");
  auto j1 = play_cached(d, sok, cache, d.file("1.png"));
  EXPECT_EQ(j1["pipeline_cache"], "new");
  EXPECT_GE(j1["pipelines_created"].get<int>(), 1);
  EXPECT_GT(j1["pipeline_create_ms"].get<double>(), 0);
  const std::string f = cache_file(cache);
  ASSERT_FALSE(f.empty());
  std::string dev = j1["device"];
  auto j2 = play_cached(d, sok, cache, d.file("2.png"));
  EXPECT_EQ(j2["pipeline_cache"], "loaded");
  EXPECT_EQ(j2["pipeline_cache_loaded_bytes"].get<uint64_t>() + 24, std::filesystem::file_size(f));
  EXPECT_EQ(test::read_file(d.file("1.png")), test::read_file(d.file("2.png")));
}

TEST(PipelineCache, DamagedOrForeignFileIsSetAsideAndRewritten) {
  TempDir d;
  const std::string sok = test::generated_archive(d, "ball", 64, 48, 40);
  const std::string cache = d.file("cache");
  play_cached(d, sok, cache, d.file("ref.png"));
  const std::string f = cache_file(cache);
  ASSERT_FALSE(f.empty());
  const auto good = bytes_of(f);
  struct Case {
    const char* why;
    std::vector<uint8_t> bytes;
  };
  auto flipped = good, foreign = good, cut = good;
  flipped.back() ^= 0x40;
  cut.resize(good.size() / 2);
  // Another device's cache, checksum made right again, so only the header check can catch it.
  std::vector<uint8_t> payload(good.begin() + 24, good.end());
  payload[9] ^= 0x11;
  foreign = vk::wrap_pipeline_cache(payload);
  for (const Case& c : {Case{"rejected: checksum mismatch", flipped}, Case{"rejected: truncated or padded", cut},
                        Case{"rejected: written by another device or driver", foreign},
                        Case{"rejected: not a sokudo cache", std::vector<uint8_t>(4096, 0xff)}}) {
    write_bytes(f, c.bytes);
    auto j = play_cached(d, sok, cache, d.file("x.png"));
    EXPECT_EQ(j["pipeline_cache"], c.why);
    EXPECT_EQ(j["pipeline_cache_loaded_bytes"], 0);
    EXPECT_EQ(test::read_file(d.file("ref.png")), test::read_file(d.file("x.png"))) << c.why;
    // Rewritten whole at the end: the next launch loads it.
    EXPECT_EQ(play_cached(d, sok, cache, d.file("y.png"))["pipeline_cache"], "loaded") << c.why;
  }
}

TEST(PipelineCache, OffWritesNothingAndAnUnwritableDirectoryOnlyCostsANote) {
  TempDir d;
  const std::string sok = test::generated_archive(d, "ball", 64, 48, 40);
  auto j = play_cached(d, sok, d.file("off"), d.file("off.png"), {"--no-pipeline-cache"});
  EXPECT_EQ(j["pipeline_cache"], "memory");
  EXPECT_FALSE(std::filesystem::exists(d.file("off") + "/sokudo"));  // (the driver may keep its own cache there)
  // XDG_CACHE_HOME is a regular file: no directory can be made under it.
  write_bytes(d.file("plain"), {1, 2, 3});
  std::string err;
  j = play_cached(d, sok, d.file("plain"), d.file("bad.png"), {}, &err);
  EXPECT_EQ(j["pipeline_cache"], "new");
  EXPECT_NE(err.find("pipeline cache not saved"), std::string::npos) << err;
  EXPECT_EQ(test::read_file(d.file("off.png")), test::read_file(d.file("bad.png")));
  // A directory where the file should be: read as absent, not written, the picture unchanged.
  const std::string cache = d.file("dircache");
  play_cached(d, sok, cache, d.file("first.png"));
  const std::string f = cache_file(cache);
  ASSERT_FALSE(f.empty());
  std::filesystem::remove(f);
  std::filesystem::create_directories(f);
  j = play_cached(d, sok, cache, d.file("dir.png"), {}, &err);
  EXPECT_EQ(j["pipeline_cache"], "new");
  EXPECT_NE(err.find("pipeline cache not saved"), std::string::npos) << err;
  EXPECT_TRUE(std::filesystem::is_directory(f));
  EXPECT_EQ(test::read_file(d.file("off.png")), test::read_file(d.file("dir.png")));
}
